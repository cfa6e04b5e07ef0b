/* libFuzzer target for the lattice file (df_lattice_read_memory): what
 * parses is finite, deforms a few points on the reference backend (finite,
 * or refused as an overflow), and
 * survives a write and read back bit for bit. Build and run with
 * `make fuzz`. */
#include "fuzz_common.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  df_context *ctx = fuzz_context();
  df_lattice l;
  if (df_lattice_read_memory(ctx, (const char *)data, size, "fuzz", &l) != DF_OK) {
    if (l.points) abort(); /* a refused file leaves nothing */
    return 0;
  }
  const size_t n = (size_t)(l.dims[0] + 1) * (l.dims[1] + 1) * (l.dims[2] + 1);
  for (size_t i = 0; i < 3 * n; ++i)
    if (!isfinite(l.points[i])) abort();
  /* the frame's corners and centre, deformed by the file's points */
  float x[9 * 3];
  for (int q = 0; q < 9; ++q)
    for (int c = 0; c < 3; ++c) {
      double v = l.origin[c];
      for (int a = 0; a < 3; ++a) v += (q == 8 ? 0.5 : (q >> a) & 1) * l.frame[a][c];
      x[3 * q + c] = (float)v;
    }
  df_ffd_desc d = {&l, 9, DF_VIEW(x, 27), {0}, {0}, DF_FFD_OUTSIDE_EXTEND};
  df_ffd *f = NULL;
  if (df_ffd_create(ctx, &d, &f) == DF_OK) {
    float y[27];
    const df_status st =
        df_ffd_run(f, &(df_ffd_input){DF_VIEW(l.points, 3 * n)}, &(df_ffd_output){DF_VIEW_MUT(y, 27), {0}, {0}});
    if (st != DF_OK && st != DF_ERR_NON_FINITE) abort(); /* runs, or names a float overflow */
    for (int i = 0; st == DF_OK && i < 27; ++i)
      if (!isfinite(y[i])) abort(); /* a success is finite */
    df_ffd_destroy(f);
  }
  char path[128];
  snprintf(path, sizeof path, "/tmp/libdeform-fuzz-lattice-%d.lat", (int)getpid());
  if (df_lattice_write(ctx, path, &l) == DF_OK) {
    df_lattice b;
    if (df_lattice_read(ctx, path, &b) != DF_OK || memcmp(b.dims, l.dims, sizeof b.dims) || b.basis != l.basis ||
        memcmp(b.origin, l.origin, sizeof b.origin) || memcmp(b.frame, l.frame, sizeof b.frame) ||
        memcmp(b.points, l.points, 12 * n))
      abort(); /* %.17g / %.9g round-trip every double and float */
    df_lattice_free(&b);
    remove(path);
  }
  df_lattice_free(&l);
  return 0;
}
