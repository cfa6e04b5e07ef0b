/* libFuzzer target for the point tables of `deform rbf` and `deform psd`
 * (cli_read_table, host/cli/common.c, compiled in): what parses is a
 * rectangular table of finite numbers. Build and run with `make fuzz`. */
#include "fuzz_common.h"
#include "../../host/cli/common.c"

#include <math.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  char path[128];
  if (fuzz_input_file("points", "txt", data, size, path, sizeof path)) return 0;
  size_t rows = 0, cols = 0;
  float *t = NULL;
  /* the reader prints its message to stderr: muted, or a campaign's log
   * grows by a line per input (glibc's stderr is assignable) */
  FILE *saved = stderr;
  stderr = fopen("/dev/null", "w");
  const int rc = cli_read_table("fuzz", path, &rows, &cols, &t);
  if (stderr) fclose(stderr);
  stderr = saved;
  if (rc == 0) {
    if (!t || rows == 0 || cols == 0) abort();
    for (size_t i = 0; i < rows * cols; ++i)
      if (!isfinite(t[i])) abort();
  } else if (t) {
    abort(); /* a refused table leaves nothing */
  }
  free(t);
  remove(path);
  return 0;
}
