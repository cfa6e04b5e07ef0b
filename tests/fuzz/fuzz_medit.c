/* libFuzzer target for MEDIT .mesh tet meshes (df_tetmesh_read by the
 * extension): what parses has its indices in range, and its boundary and
 * cotan Laplacian are finite whatever its tets' shapes. Build and run with
 * `make fuzz`. */
#include "fuzz_common.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  df_context *ctx = fuzz_context();
  char path[128];
  if (fuzz_input_file("medit", "mesh", data, size, path, sizeof path)) return 0;
  df_tetmesh t;
  if (df_tetmesh_read(ctx, path, &t) == DF_OK) {
    for (size_t k = 0; k < 4 * t.tet_count; ++k)
      if (t.tets[k] >= t.vertex_count) abort();
    df_mesh b;
    if (df_tetmesh_boundary(ctx, &t, &b) != DF_OK || b.vertex_count != t.vertex_count) abort();
    for (size_t k = 0; k < 3 * b.face_count; ++k)
      if (b.face_indices[k] >= b.vertex_count) abort();
    df_mesh_free(&b);
    df_csr L;
    if (df_tetmesh_laplacian(ctx, &t, &L, NULL) == DF_OK) {
      for (uint32_t k = 0; k < L.row_offsets[L.rows]; ++k)
        if (!isfinite(L.values[k])) abort();
      df_csr_free(&L);
    }
    df_tetmesh_free(&t);
  }
  remove(path);
  return 0;
}
