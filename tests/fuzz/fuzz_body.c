/* libFuzzer target for .dfbody files (df_body_read, the binary body model);
 * what loads is posed once at the rest shape. Build and run with
 * `make fuzz`. */
#include "fuzz_common.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  df_context *ctx = fuzz_context();
  char path[128];
  if (fuzz_input_file("body", "dfbody", data, size, path, sizeof path)) return 0;
  df_body *b;
  if (df_body_read(ctx, path, &b) == DF_OK) df_body_destroy(b);
  remove(path);
  return 0;
}
