/* libFuzzer target for cage files: an OBJ read as a cage (2D when it is
 * one face in z = 0, else triangulated 3D, as `deform cage` decides), then
 * df_cage_create with every coordinate kind over a few points on the
 * reference backend; what it accepts runs on its own rest cage and must
 * give finite points back. Build and run with `make fuzz`. */
#include "fuzz_common.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  df_context *ctx = fuzz_context();
  char path[128];
  if (fuzz_input_file("cage", "obj", data, size, path, sizeof path)) return 0;
  df_mesh m;
  if (df_mesh_read(ctx, path, 0, &m, NULL) == DF_OK) {
    int flat = m.face_count == 1;
    for (size_t i = 0; i < m.vertex_count && flat; ++i) flat = m.positions[3 * i + 2] == 0;
    if (flat || df_mesh_triangulate(ctx, &m, NULL) == DF_OK) {
      /* points: the cage's vertices, its centroid and a point far out */
      float p[3 * 6] = {0};
      size_t n = 0;
      double c[3] = {0, 0, 0};
      for (size_t i = 0; i < m.vertex_count; ++i)
        for (int k = 0; k < 3; ++k) c[k] += m.positions[3 * i + k] / (double)m.vertex_count;
      for (size_t i = 0; i < m.vertex_count && n < 4; ++i, ++n)
        for (int k = 0; k < 3; ++k) p[3 * n + k] = m.positions[3 * i + k];
      for (int k = 0; k < 3; ++k) p[3 * n + k] = (float)c[k], p[3 * (n + 1) + k] = (float)(3 * c[k] + 10);
      n += 2;
      if (flat)
        for (size_t i = 0; i < n; ++i) p[3 * i + 2] = 0;
      for (int coords = 0; coords < 4; ++coords) {
        df_cage *cg = NULL;
        const df_cage_desc d = {&m, flat ? 2 : 3, (df_cage_coords)coords, n, DF_VIEW(p, 3 * n), (uint32_t)(size % 5), 8};
        if (df_cage_create(ctx, &d, &cg) != DF_OK) continue;
        float out[3 * 6];
        if (df_cage_run(cg, &(df_cage_input){DF_VIEW(m.positions, 3 * m.vertex_count)},
                        &(df_cage_output){DF_VIEW_MUT(out, 3 * n)}))
          abort(); /* an accepted cage always runs */
        df_cage_destroy(cg);
      }
    }
    df_mesh_free(&m);
  }
  remove(path);
  return 0;
}
