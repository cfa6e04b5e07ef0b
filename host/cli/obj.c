/* Text outputs written through a temporary file renamed into place, and
 * the minimal OBJ writer of the demo (the full mesh I/O goes through
 * OpenMesh). */
#include "cli.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

FILE *cli_output_open(const char *cmd, const char *path, df_output *o) {
  df_context_options opt = {.backend = DF_BACKEND_REFERENCE, .flags = DF_CONTEXT_QUIET};
  df_context *ctx = NULL;
  df_status st = df_context_create(&opt, &ctx);
  if (!st) st = df_output_open(ctx, path, o);
  if (st) fprintf(stderr, "%s: %s\n", cmd, ctx ? df_last_error(ctx) : df_last_error(NULL));
  df_context_destroy(ctx);
  return st ? NULL : o->f;
}

int cli_output_commit(const char *cmd, df_output *o) {
  df_context_options opt = {.backend = DF_BACKEND_REFERENCE, .flags = DF_CONTEXT_QUIET};
  df_context *ctx = NULL;
  df_status st = df_context_create(&opt, &ctx);
  if (st) {
    df_output_abort(o);
    fprintf(stderr, "%s: %s\n", cmd, df_last_error(NULL));
    return -1;
  }
  st = df_output_commit(ctx, o);
  if (st) fprintf(stderr, "%s: %s\n", cmd, df_last_error(ctx));
  df_context_destroy(ctx);
  return st ? -1 : 0;
}

int cli_write_obj(const char *path, const float *p, const float *n, size_t vc, const uint32_t *tri, size_t tc) {
  df_output tmp;
  FILE *f = cli_output_open("deform", path, &tmp);
  if (!f) return -1;
  fprintf(f, "# written by libdeform\n");
  for (size_t v = 0; v < vc; ++v) fprintf(f, "v %.9g %.9g %.9g\n", p[3 * v], p[3 * v + 1], p[3 * v + 2]);
  if (n)
    for (size_t v = 0; v < vc; ++v) fprintf(f, "vn %.9g %.9g %.9g\n", n[3 * v], n[3 * v + 1], n[3 * v + 2]);
  for (size_t t = 0; t < tc; ++t) {
    uint32_t a = tri[3 * t] + 1, b = tri[3 * t + 1] + 1, c = tri[3 * t + 2] + 1;
    if (n)
      fprintf(f, "f %u//%u %u//%u %u//%u\n", a, a, b, b, c, c);
    else
      fprintf(f, "f %u %u %u\n", a, b, c);
  }
  return cli_output_commit("deform", &tmp);
}
