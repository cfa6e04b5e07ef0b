/* libFuzzer target for the .tet text format (df_tetmesh_read); what parses
 * has its indices in range and is written back. Build and run with
 * `make fuzz`. */
#include "fuzz_common.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  df_context *ctx = fuzz_context();
  char path[128], out[128];
  snprintf(out, sizeof out, "/tmp/libdeform-fuzz-tet-%d-out.tet", (int)getpid());
  if (fuzz_input_file("tet", "tet", data, size, path, sizeof path)) return 0;
  df_tetmesh t;
  if (df_tetmesh_read(ctx, path, &t) == DF_OK) {
    for (size_t k = 0; k < 4 * t.tet_count; ++k)
      if (t.tets[k] >= t.vertex_count) abort();
    for (size_t k = 0; k < 3 * t.vertex_count; ++k)
      if (!isfinite(t.positions[k])) abort();
    df_tetmesh_write(ctx, out, &t);
    df_tetmesh_free(&t);
    remove(out);
  }
  remove(path);
  return 0;
}
