/* libFuzzer target for the .tet text format (df_tetmesh_read); what parses
 * has its indices in range and is written back. Build and run with
 * `make fuzz`. */
#include "deform.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  static df_context *ctx;
  if (!ctx) {
    df_context_options o = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
    if (df_context_create(&o, &ctx)) abort();
  }
  char path[128], out[128];
  snprintf(path, sizeof path, "/tmp/libdeform-fuzz-tet-%d.tet", (int)getpid());
  snprintf(out, sizeof out, "/tmp/libdeform-fuzz-tet-%d-out.tet", (int)getpid());
  FILE *f = fopen(path, "wb");
  if (!f) return 0;
  fwrite(data, 1, size, f);
  fclose(f);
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
