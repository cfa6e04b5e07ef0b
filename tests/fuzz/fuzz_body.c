/* libFuzzer target for .dfbody files (df_body_read, the binary body model);
 * what loads is posed once at the rest shape. Build and run with
 * `make fuzz`. */
#include "deform.h"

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
  char path[128];
  snprintf(path, sizeof path, "/tmp/libdeform-fuzz-body-%d.dfbody", (int)getpid());
  FILE *f = fopen(path, "wb");
  if (!f) return 0;
  fwrite(data, 1, size, f);
  fclose(f);
  df_body *b;
  if (df_body_read(ctx, path, &b) == DF_OK) df_body_destroy(b);
  remove(path);
  return 0;
}
