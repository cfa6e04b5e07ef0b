/* Handle files for the editing solvers (format in docs/cli.md):
 *   fixed V...               vertices kept at their rest position
 *   move V x y z             vertex V moved to (x, y, z)
 *   offset V... dx dy dz     vertices moved by (dx, dy, dz)
 *   rotate V... ax ay az deg ox oy oz
 *                            vertices rotated by deg degrees about the axis
 *                            (ax, ay, az) through (ox, oy, oz)
 * V is an index or a range A-B (inclusive); '#' starts a comment. */
#include "core/internal.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void df_handles_free(df_handles *h) {
  if (!h) return;
  free(h->vertices);
  free(h->targets);
  memset(h, 0, sizeof *h);
}

typedef struct parser {
  df_context *ctx;
  const char *path;
  size_t line;
  const df_mesh *mesh;
  df_handles *h;
  size_t cap;
  int32_t *slot; /* vertex -> handle index or -1 */
  size_t *first_line; /* per handle */
} parser;

static df_status add(parser *p, uint32_t v, const float t[3]) {
  if (p->slot[v] >= 0)
    return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "%s:%zu: vertex %u is given twice (first on line %zu)", p->path,
                   p->line, v, p->first_line[p->slot[v]]);
  if (p->h->count == p->cap) {
    size_t cap = p->cap ? 2 * p->cap : 64;
    uint32_t *vv = realloc(p->h->vertices, sizeof(uint32_t) * cap);
    if (!vv) return df_fail(p->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", p->path);
    p->h->vertices = vv;
    float *tt = realloc(p->h->targets, sizeof(float) * 3 * cap);
    if (!tt) return df_fail(p->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", p->path);
    p->h->targets = tt;
    size_t *fl = realloc(p->first_line, sizeof(size_t) * cap);
    if (!fl) return df_fail(p->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", p->path);
    p->first_line = fl;
    p->cap = cap;
  }
  p->slot[v] = (int32_t)p->h->count;
  p->first_line[p->h->count] = p->line;
  p->h->vertices[p->h->count] = v;
  memcpy(p->h->targets + 3 * p->h->count, t, 12);
  ++p->h->count;
  return DF_OK;
}

/* A vertex index or range "A-B" at *s; advances. 0 on success. */
static int parse_range(const char **s, unsigned long *a, unsigned long *b) {
  char *end;
  if (!isdigit((unsigned char)**s)) return -1;
  *a = strtoul(*s, &end, 10);
  *b = *a;
  if (*end == '-' && isdigit((unsigned char)end[1])) *b = strtoul(end + 1, &end, 10);
  if (*end && !isspace((unsigned char)*end)) return -1;
  *s = end;
  return 0;
}

static int parse_floats(const char **s, int count, double *out) {
  for (int k = 0; k < count; ++k) {
    char *end;
    while (isspace((unsigned char)**s)) ++*s;
    out[k] = strtod(*s, &end);
    if (end == *s || !isfinite(out[k]) || (*end && !isspace((unsigned char)*end))) return -1;
    *s = end;
  }
  return 0;
}

static df_status parse_line(parser *p, char *line) {
  char *hash = strchr(line, '#');
  if (hash) *hash = '\0';
  const char *s = line;
  while (isspace((unsigned char)*s)) ++s;
  if (!*s) return DF_OK;
  char word[16];
  size_t wl = 0;
  while (s[wl] && !isspace((unsigned char)s[wl]) && wl < sizeof word - 1) word[wl] = s[wl], ++wl;
  word[wl] = '\0';
  s += wl;
  int kind = !strcmp(word, "fixed") ? 0 : !strcmp(word, "move") ? 1 : !strcmp(word, "offset") ? 2 : !strcmp(word, "rotate") ? 3 : -1;
  if (kind < 0) {
    char shown[80];
    return df_fail(p->ctx, DF_ERR_IO, "%s:%zu: unknown directive '%s' (expected fixed, move, offset or rotate)", p->path,
                   p->line, df_printable(word, wl, shown, sizeof shown));
  }
  /* the vertex list: every range token before the numbers */
  unsigned long ranges[256][2];
  int nr = 0;
  const int want_numbers = kind == 0 ? 0 : kind == 3 ? 7 : 3;
  for (;;) {
    while (isspace((unsigned char)*s)) ++s;
    if (!*s) break;
    /* count the remaining tokens: the last want_numbers are numbers */
    int left = 0;
    for (const char *q = s; *q;) {
      while (isspace((unsigned char)*q)) ++q;
      if (!*q) break;
      ++left;
      while (*q && !isspace((unsigned char)*q)) ++q;
    }
    if (left <= want_numbers) break;
    if (nr == 256) return df_fail(p->ctx, DF_ERR_IO, "%s:%zu: more than 256 vertex ranges on one line", p->path, p->line);
    if (parse_range(&s, &ranges[nr][0], &ranges[nr][1])) {
      char shown[96];
      size_t n = 0;
      while (s[n] && !isspace((unsigned char)s[n]) && n < 20) ++n;
      return df_fail(p->ctx, DF_ERR_IO, "%s:%zu: '%s' is not a vertex index or range A-B", p->path, p->line,
                     df_printable(s, n, shown, sizeof shown));
    }
    ++nr;
  }
  if (nr == 0)
    return df_fail(p->ctx, DF_ERR_IO, "%s:%zu: %s needs at least one vertex%s", p->path, p->line, word,
                   kind == 0 ? "" : kind == 3 ? " and 7 numbers (axis, degrees, origin)" : " and 3 numbers");
  if (kind == 1 && (nr != 1 || ranges[0][0] != ranges[0][1]))
    return df_fail(p->ctx, DF_ERR_IO, "%s:%zu: move takes one vertex (use offset for several)", p->path, p->line);
  double num[7] = {0};
  if (parse_floats(&s, want_numbers, num))
    return df_fail(p->ctx, DF_ERR_IO, "%s:%zu: %s needs %d finite numbers after the vertices", p->path, p->line, word,
                   want_numbers);
  float rot[12];
  if (kind == 3) {
    float axis[3] = {(float)num[0], (float)num[1], (float)num[2]}, origin[3] = {(float)num[4], (float)num[5], (float)num[6]};
    if (axis[0] == 0 && axis[1] == 0 && axis[2] == 0)
      return df_fail(p->ctx, DF_ERR_IO, "%s:%zu: rotate: the axis is zero", p->path, p->line);
    if (df_affine_rotation(rot, axis, (float)(num[3] * M_PI / 180.0), origin))
      return df_fail(p->ctx, DF_ERR_IO, "%s:%zu: rotate: the axis, angle or origin is out of range", p->path, p->line);
  }
  for (int r = 0; r < nr; ++r) {
    if (ranges[r][1] < ranges[r][0] || ranges[r][1] >= p->mesh->vertex_count)
      return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "%s:%zu: vertex %lu%s is not below the vertex count %zu", p->path,
                     p->line, ranges[r][1] < ranges[r][0] ? ranges[r][0] : ranges[r][1],
                     ranges[r][1] < ranges[r][0] ? " (empty range)" : "", p->mesh->vertex_count);
    for (unsigned long v = ranges[r][0]; v <= ranges[r][1]; ++v) {
      const float *x = p->mesh->positions + 3 * v;
      float t[3];
      for (int c = 0; c < 3; ++c) {
        if (kind == 0) t[c] = x[c];
        else if (kind == 1) t[c] = (float)num[c];
        else if (kind == 2) t[c] = (float)(x[c] + num[c]);
        else t[c] = rot[4 * c] * x[0] + rot[4 * c + 1] * x[1] + rot[4 * c + 2] * x[2] + rot[4 * c + 3];
        /* finite doubles can leave float's range (offset 0 0 1e67): found by fuzz_handles */
        if (!isfinite(t[c]))
          return df_fail(p->ctx, DF_ERR_NON_FINITE, "%s:%zu: %s: vertex %lu's target coordinate %d is not finite in float",
                         p->path, p->line, word, v, c);
      }
      df_status st = add(p, (uint32_t)v, t);
      if (st) return st;
    }
  }
  return DF_OK;
}

df_status df_handles_read(df_context *ctx, const char *path, const df_mesh *mesh, df_handles *out) {
  if (!path || !mesh || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_handles_read: NULL argument");
  memset(out, 0, sizeof *out);
  if (!mesh->positions && mesh->vertex_count)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_handles_read: the mesh has no positions");
  char *data;
  size_t size;
  df_status st = df_read_file(ctx, path, &data, &size);
  if (st) return st;
  parser p = {ctx, path, 0, mesh, out, 0, malloc(sizeof(int32_t) * (mesh->vertex_count ? mesh->vertex_count : 1)), NULL};
  if (!p.slot) {
    free(data);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", path);
  }
  for (size_t i = 0; i < mesh->vertex_count; ++i) p.slot[i] = -1;
  char *s = data;
  while (!st && s < data + size) {
    char *e = memchr(s, '\n', (size_t)(data + size - s));
    if (!e) e = data + size;
    *e = '\0';
    if (memchr(s, '\0', (size_t)(e - s))) st = df_fail(ctx, DF_ERR_IO, "%s:%zu: NUL byte in a text file", path, p.line + 1);
    ++p.line;
    if (!st) st = parse_line(&p, s);
    s = e + 1;
  }
  free(data);
  free(p.slot);
  free(p.first_line);
  if (!st && out->count == 0) st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: no handles in the file", path);
  if (st) df_handles_free(out);
  return st;
}
