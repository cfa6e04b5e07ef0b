/* Text outputs written through a temporary file renamed into place, and
 * the minimal OBJ writer of the demo (the full mesh I/O goes through
 * OpenMesh). */
#include "cli.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

FILE *cli_output_open(const char *cmd, const char *path, char *tmp, size_t cap) {
  if (snprintf(tmp, cap, "%s.tmp", path) >= (int)cap) {
    fprintf(stderr, "%s: output path too long: %s\n", cmd, path);
    return NULL;
  }
  FILE *f = fopen(tmp, "w");
  if (!f) fprintf(stderr, "%s: cannot create %s: %s\n", cmd, tmp, strerror(errno));
  return f;
}

int cli_output_commit(const char *cmd, FILE *f, const char *tmp, const char *path) {
  int bad = ferror(f);
  if (fclose(f) != 0 || bad) {
    fprintf(stderr, "%s: writing %s failed: %s\n", cmd, tmp, strerror(errno));
    remove(tmp);
    return -1;
  }
  if (rename(tmp, path) != 0) {
    fprintf(stderr, "%s: cannot rename %s to %s: %s\n", cmd, tmp, path, strerror(errno));
    remove(tmp);
    return -1;
  }
  return 0;
}

int cli_write_obj(const char *path, const float *p, const float *n, size_t vc, const uint32_t *tri, size_t tc) {
  char tmp[4096];
  FILE *f = cli_output_open("deform", path, tmp, sizeof tmp);
  if (!f) return -1;
  fprintf(f, "# written by libdeform\n");
  for (size_t v = 0; v < vc; ++v) fprintf(f, "v %.7g %.7g %.7g\n", p[3 * v], p[3 * v + 1], p[3 * v + 2]);
  if (n)
    for (size_t v = 0; v < vc; ++v) fprintf(f, "vn %.6g %.6g %.6g\n", n[3 * v], n[3 * v + 1], n[3 * v + 2]);
  for (size_t t = 0; t < tc; ++t) {
    uint32_t a = tri[3 * t] + 1, b = tri[3 * t + 1] + 1, c = tri[3 * t + 2] + 1;
    if (n) fprintf(f, "f %u//%u %u//%u %u//%u\n", a, a, b, b, c, c);
    else fprintf(f, "f %u %u %u\n", a, b, c);
  }
  return cli_output_commit("deform", f, tmp, path);
}
