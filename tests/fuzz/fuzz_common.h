/* What the file-reading fuzz targets share: one quiet reference context
 * per process, and the input written to a temporary file of the process's
 * own (the readers take paths). */
#ifndef DF_FUZZ_COMMON_H
#define DF_FUZZ_COMMON_H

#include "deform.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

static inline df_context *fuzz_context(void) {
  static df_context *ctx;
  if (!ctx) {
    df_context_options o = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
    if (df_context_create(&o, &ctx)) abort();
  }
  return ctx;
}

/* /tmp/libdeform-fuzz-NAME-PID.EXT holding the input into path (cap
 * bytes); 0, or -1 when it cannot be written. */
static inline int fuzz_input_file(const char *name, const char *ext, const uint8_t *data, size_t size, char *path,
                                  size_t cap) {
  snprintf(path, cap, "/tmp/libdeform-fuzz-%s-%d.%s", name, (int)getpid(), ext);
  FILE *f = fopen(path, "wb");
  if (!f) return -1;
  const size_t put = fwrite(data, 1, size, f);
  return fclose(f) == 0 && put == size ? 0 : -1;
}

#endif
