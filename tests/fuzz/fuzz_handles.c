/* libFuzzer target for handles files (df_handles_read, the editing verbs'
 * input) against a 100-vertex mesh; what parses has every vertex in range
 * and finite targets. Build and run with `make fuzz`. */
#include "fuzz_common.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  static float pos[300];
  df_context *ctx = fuzz_context();
  for (int i = 0; i < 300; ++i) pos[i] = (float)(i % 7) - 3.0f;
  char path[128];
  if (fuzz_input_file("handles", "txt", data, size, path, sizeof path)) return 0;
  df_mesh m = {100, 0, pos, NULL, NULL, NULL};
  df_handles h;
  if (df_handles_read(ctx, path, &m, &h) == DF_OK) {
    for (size_t k = 0; k < h.count; ++k) {
      if (h.vertices[k] >= 100) abort();
      for (int c = 0; c < 3; ++c)
        if (!isfinite(h.targets[3 * k + c])) abort();
    }
    df_handles_free(&h);
  }
  remove(path);
  return 0;
}
