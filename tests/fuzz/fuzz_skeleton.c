/* libFuzzer target for skeleton files (df_skeleton_read, docs/cli.md):
 * what parses makes handles, and is written and read back bit for bit.
 * Build and run with `make fuzz`. */
#include "fuzz_common.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  df_context *ctx = fuzz_context();
  char path[128], out[128];
  snprintf(out, sizeof out, "/tmp/libdeform-fuzz-skeleton-%d-out.txt", (int)getpid());
  if (fuzz_input_file("skeleton", "txt", data, size, path, sizeof path)) return 0;
  df_skeleton s, back;
  if (df_skeleton_read(ctx, path, &s) == DF_OK) {
    for (uint32_t j = 0; j < s.joint_count; ++j)
      if (s.parents[j] >= (int32_t)j || s.parents[j] < -1 || !isfinite(s.heads[3 * j])) abort();
    df_weight_handles h;
    if (df_weight_handles_from_skeleton(ctx, &s, &h) != DF_OK || h.handle_count != s.joint_count) abort();
    df_weight_handles_free(&h);
    if (df_skeleton_write(ctx, out, &s) != DF_OK || df_skeleton_read(ctx, out, &back) != DF_OK) abort();
    if (back.joint_count != s.joint_count || memcmp(back.parents, s.parents, 4 * (size_t)s.joint_count) ||
        memcmp(back.heads, s.heads, 12 * (size_t)s.joint_count))
      abort();
    for (uint32_t j = 0; j < s.joint_count; ++j)
      if (strcmp(back.names[j], s.names[j])) abort();
    df_skeleton_free(&back);
    df_skeleton_free(&s);
    remove(out);
  }
  remove(path);
  return 0;
}
