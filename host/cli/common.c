/* What every `deform` command uses: exit statuses, the context from the
 * common options, output checks, glTF reading, number and table parsing. */
#include "cli.h"

#include <ctype.h>
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

int cli_exit_code(df_status st) {
  switch (st) {
    case DF_OK: return 0;
    case DF_ERR_NO_DEVICE:
    case DF_ERR_OPENCL:
    case DF_ERR_KERNEL_BUILD:
    case DF_ERR_CHECK_MISMATCH: return 3;
    default: return 1;
  }
}

int cli_context(const char *cmd, const cli_common *c, df_context **ctx) {
  df_status st = df_context_create(&c->options, ctx);
  if (!st) return 0;
  fprintf(stderr, "%s: %s: %s\n", cmd, df_status_string(st), df_last_error(NULL));
  /* a bad DF_BACKEND / DF_DEVICE / DF_LOCAL_SIZE is a usage error, like a bad --backend */
  return st == DF_ERR_INVALID_ARGUMENT ? 2 : cli_exit_code(st);
}

int cli_check_out(const char *cmd, const char *out, int gltf) {
  if (!out) return 0;
  size_t n = strlen(out);
  const char *slash = strrchr(out, '/'), *dot = strrchr(out, '.');
  const char *ext = dot && (!slash || dot > slash) ? dot + 1 : "";
  static const char *const mesh[] = {"obj", "off", "ply", "stl"};
  int ok = 0;
  for (size_t k = 0; k < 4; ++k) ok |= !strcasecmp(ext, mesh[k]);
  if (gltf) ok |= !strcasecmp(ext, "gltf") || !strcasecmp(ext, "glb");
  if (n && out[n - 1] == '/') {
    fprintf(stderr, "%s: --out '%s' is a folder; give the output a file name\n", cmd, out);
    return 2;
  }
  if (!ok) {
    fprintf(stderr, "%s: --out '%s': cannot write '.%s' (expected .obj, .off, .ply, .stl%s)\n", cmd, out, ext,
            gltf ? ", .gltf or .glb" : "");
    return 2;
  }
  return 0;
}

/* Set by --allow-outside-paths; every glTF the command reads uses it. */
static uint32_t gltf_read_flags;

void cli_allow_outside_paths(void) { gltf_read_flags |= DF_GLTF_ALLOW_OUTSIDE_PATHS; }

df_status cli_read_gltf(df_context *ctx, const char *path, df_gltf **out) {
  df_gltf_read_options o = {.flags = gltf_read_flags};
  return df_gltf_read_with(ctx, path, &o, out);
}

int cli_parse_long(const char *cmd, const char *opt, const char *text, long lo, long hi, long *out) {
  char *end;
  long v = strtol(text, &end, 10);
  if (end == text || *end || v < lo || v > hi) {
    fprintf(stderr, "%s: %s '%s': expected a whole number in %ld..%ld\n", cmd, opt, text, lo, hi);
    return -1;
  }
  *out = v;
  return 0;
}

int cli_parse_floats(const char *text, float *out, size_t max, size_t *count) {
  size_t n = 0;
  const char *s = text;
  while (*s) {
    char *end;
    double x = strtod(s, &end);
    if (end == s || !isfinite(x) || (*end && *end != ',') || n == max) return -1;
    out[n++] = (float)x;
    s = *end ? end + 1 : end;
  }
  *count = n;
  return n ? 0 : -1;
}

/* Reads whitespace-separated numbers per line; every non-empty line must
 * have the same count. */
int cli_read_table(const char *cmd, const char *path, size_t *rows, size_t *cols, float **out) {
  FILE *f = fopen(path, "r");
  if (!f) {
    fprintf(stderr, "%s: %s: cannot open: %s\n", cmd, path, strerror(errno));
    return -1;
  }
  size_t cap = 1024, n = 0, r = 0, c = 0, line = 0;
  float *v = malloc(sizeof(float) * cap);
  char buf[8192];
  int rc = 0;
  while (v && fgets(buf, sizeof buf, f)) {
    ++line;
    if (!strchr(buf, '\n') && !feof(f)) {
      fprintf(stderr, "%s: %s:%zu: line longer than %zu characters\n", cmd, path, line, sizeof buf - 1);
      rc = -1;
      break;
    }
    char *h = strchr(buf, '#');
    if (h) *h = '\0';
    char *s = buf, *end;
    size_t k = 0;
    for (;;) {
      while (isspace((unsigned char)*s)) ++s;
      if (!*s) break;
      double x = strtod(s, &end);
      /* finite as a double is not enough: the table is float (fuzz_points
       * found 1e39 stored as Inf) */
      if (end == s || !isfinite(x) || fabs(x) > FLT_MAX || (*end && !isspace((unsigned char)*end))) {
        char shown[96];
        size_t k2 = 0;
        while (s[k2] && !isspace((unsigned char)s[k2]) && k2 < 20) ++k2;
        fprintf(stderr, "%s: %s:%zu: '%s' is not a finite float\n", cmd, path, line,
                df_printable(s, k2, shown, sizeof shown));
        rc = -1;
        break;
      }
      if (n == cap) {
        cap *= 2;
        float *nv = realloc(v, sizeof(float) * cap);
        if (!nv) {
          rc = -1;
          break;
        }
        v = nv;
      }
      v[n++] = (float)x, ++k, s = end;
    }
    if (rc) break;
    if (k == 0) continue;
    if (c == 0) c = k;
    if (k != c) {
      fprintf(stderr, "%s: %s:%zu: %zu numbers, earlier lines have %zu\n", cmd, path, line, k, c);
      rc = -1;
      break;
    }
    ++r;
  }
  fclose(f);
  if (!v && !rc) fprintf(stderr, "%s: out of memory\n", cmd), rc = -1;
  if (!rc && r == 0) fprintf(stderr, "%s: %s: no data lines\n", cmd, path), rc = -1;
  if (rc) {
    free(v);
    return -1;
  }
  *rows = r, *cols = c, *out = v;
  return 0;
}

int cli_is_gltf(const char *path) {
  const char *dot = strrchr(path, '.');
  return dot && (!strcasecmp(dot, ".glb") || !strcasecmp(dot, ".gltf"));
}

df_status cli_read_mesh(df_context *ctx, const char *path, uint32_t flags, df_mesh *m) {
  return cli_read_mesh_keep(ctx, path, flags, m, NULL);
}

df_status cli_read_mesh_keep(df_context *ctx, const char *path, uint32_t flags, df_mesh *m, df_gltf **gltf) {
  if (gltf) *gltf = NULL;
  if (!cli_is_gltf(path)) return df_mesh_read(ctx, path, flags, m, NULL);
  df_gltf *g = NULL;
  df_status st = cli_read_gltf(ctx, path, &g);
  if (!st) st = df_gltf_pose(g, DF_SKIN_LBS);
  if (!st) st = df_gltf_posed_mesh(g, m);
  if (!st && gltf) *gltf = g;
  else df_gltf_destroy(g);
  return st;
}

df_status cli_write_deformed(df_context *ctx, const char *out, const df_gltf *from, const df_mesh *m,
                             const char *name) {
  if (!cli_is_gltf(out)) return df_mesh_write(ctx, out, m, 0);
  if (from) return df_gltf_write_deformed(from, out, m->positions, m->normals);
  const df_morph_mesh mm = {name, m->vertex_count, m->face_count, m->positions, m->face_indices, 0, NULL, NULL, NULL};
  return df_morph_mesh_write_gltf(ctx, out, &mm);
}
