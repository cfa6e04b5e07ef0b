/* MEDIT .mesh tetrahedral meshes (ASCII; the format TetGen, fTetWild,
 * Gmsh and CGAL write): vertices and tetrahedra kept, the other sections
 * read past. Keywords and numbers are whitespace-separated tokens, '#'
 * starts a comment, a section's count may follow on the same line or the
 * next. Indices are 1-based in the file. */
#include "mesh/mesh_internal.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct tokens {
  char *p, *end;
  size_t line, at; /* the current line; the last token's */
} tokens;

/* The next token (NUL-terminated in place), or NULL at the end. */
static char *next_token(tokens *t) {
  for (;;) {
    while (t->p < t->end && isspace((unsigned char)*t->p)) t->line += *t->p++ == '\n';
    if (t->p < t->end && *t->p == '#') {
      while (t->p < t->end && *t->p != '\n') ++t->p;
      continue;
    }
    break;
  }
  if (t->p >= t->end) return NULL;
  t->at = t->line;
  char *s = t->p;
  while (t->p < t->end && !isspace((unsigned char)*t->p)) ++t->p;
  if (t->p < t->end) {
    t->line += *t->p == '\n';
    *t->p++ = '\0';
  } else {
    *t->p = '\0'; /* end[0] is the read buffer's NUL */
  }
  return s;
}

static int parse_count(const char *s, unsigned long max, unsigned long *out) {
  char *e;
  errno = 0;
  if (!s || !isdigit((unsigned char)*s)) return -1;
  const unsigned long v = strtoul(s, &e, 10);
  if (*e || errno || v > max) return -1;
  *out = v;
  return 0;
}

/* The numbers per entry of the sections read past. */
static int skip_width(const char *k) {
  static const struct {
    const char *name;
    int width;
  } known[] = {{"Edges", 3},   {"Triangles", 4},        {"Quadrilaterals", 5},    {"Hexahedra", 9},
               {"Prisms", 7},  {"Corners", 1},          {"Ridges", 1},            {"RequiredVertices", 1},
               {"RequiredEdges", 1}, {"RequiredTriangles", 1}, {"Normals", 3},     {"NormalAtVertices", 2},
               {"Tangents", 3}, {"TangentAtVertices", 2}, {"Identifier", 0}, {"Geometry", 0}};
  for (size_t i = 0; i < sizeof known / sizeof known[0]; ++i)
    if (!strcmp(k, known[i].name)) return known[i].width;
  return -1;
}

df_status df_medit_read(df_context *ctx, const char *path, const char *data, size_t size, df_tetmesh *out) {
  char *buf = malloc(size + 1);
  if (!buf) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", path);
  memcpy(buf, data, size);
  buf[size] = '\0';
  tokens t = {buf, buf + size, 1, 1};
  df_status st = DF_OK;
  char *s, shown[48];
  int version = 0, dim = 0, ended = 0;
  const unsigned long max_entries = size / 2 + 1; /* an entry needs at least "0 " */
  while (!st && !ended && (s = next_token(&t))) {
    const size_t at = t.at;
    unsigned long count = 0;
    if (!strcmp(s, "MeshVersionFormatted")) {
      unsigned long v;
      if (parse_count(next_token(&t), 3, &v) || v < 1) st = df_fail(ctx, DF_ERR_IO, "%s:%zu: MeshVersionFormatted 1, 2 or 3", path, at);
      version = (int)v;
    } else if (!strcmp(s, "Dimension")) {
      unsigned long v;
      if (parse_count(next_token(&t), 3, &v) || v != 3)
        st = df_fail(ctx, DF_ERR_IO, "%s:%zu: 'Dimension 3' expected (a 2D mesh has no tetrahedra)", path, at);
      dim = 3;
    } else if (!strcmp(s, "End")) {
      ended = 1;
    } else if (!strcmp(s, "Vertices") || !strcmp(s, "Tetrahedra")) {
      const int vertices = s[0] == 'V';
      if (!version || !dim) {
        st = df_fail(ctx, DF_ERR_IO, "%s:%zu: %s before MeshVersionFormatted and Dimension", path, at, s);
        break;
      }
      if ((vertices ? out->positions != NULL : out->tets != NULL)) {
        st = df_fail(ctx, DF_ERR_IO, "%s:%zu: a second %s section", path, at, s);
        break;
      }
      if (!vertices && !out->positions) {
        st = df_fail(ctx, DF_ERR_IO, "%s:%zu: Tetrahedra before Vertices", path, at);
        break;
      }
      if (parse_count(next_token(&t), vertices ? UINT32_MAX / 4 : UINT32_MAX / 12, &count) || count == 0 ||
          count > max_entries) {
        st = df_fail(ctx, DF_ERR_IO, "%s:%zu: %s: expected a count of 1 or more that fits in the file", path, at, s);
        break;
      }
      if (vertices) {
        out->vertex_count = count;
        if (!(out->positions = malloc(sizeof(float) * 3 * count))) st = DF_ERR_OUT_OF_MEMORY;
      } else {
        out->tet_count = count;
        if (!(out->tets = malloc(sizeof(uint32_t) * 4 * count))) st = DF_ERR_OUT_OF_MEMORY;
      }
      if (st) {
        st = df_fail(ctx, st, "%s: out of memory for %lu %s", path, count, s);
        break;
      }
      for (unsigned long e = 0; e < count && !st; ++e) {
        for (int c = 0; c < 4 && !st; ++c) {
          const char *v = next_token(&t);
          char *end;
          if (!v) {
            st = df_fail(ctx, DF_ERR_IO, "%s:%zu: the file ends inside %s (entry %lu of %lu)", path, t.at, s, e, count);
            break;
          }
          if (vertices) {
            const double x = strtod(v, &end);
            if (*end) st = df_fail(ctx, DF_ERR_IO, "%s:%zu: vertex %lu: '%s' is not a number", path, t.at, e + 1,
                                   df_printable(v, strlen(v), shown, sizeof shown));
            else if (c < 3 && (!isfinite(x) || fabs(x) > 3.4e38))
              st = df_fail(ctx, DF_ERR_NON_FINITE, "%s:%zu: vertex %lu is not a finite float", path, t.at, e + 1);
            else if (c < 3) out->positions[3 * e + (unsigned long)c] = (float)x;
          } else {
            unsigned long ix;
            if (parse_count(v, UINT32_MAX, &ix) || ix < 1 || ix > out->vertex_count)
              st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s:%zu: tetrahedron %lu: vertex '%s' is not in 1..%zu", path,
                           t.at, e + 1, df_printable(v, strlen(v), shown, sizeof shown), out->vertex_count);
            else out->tets[4 * e + (unsigned long)c] = (uint32_t)(ix - 1);
          }
        }
        if (!st && !vertices && !next_token(&t)) /* the tetrahedron's reference */
          st = df_fail(ctx, DF_ERR_IO, "%s:%zu: the file ends inside Tetrahedra", path, t.line);
      }
    } else {
      const int width = skip_width(s);
      if (width < 0) {
        st = df_fail(ctx, DF_ERR_IO, "%s:%zu: unknown keyword '%s'", path, at, df_printable(s, strlen(s), shown, sizeof shown));
        break;
      }
      if (width == 0) { /* a single value */
        if (!next_token(&t)) st = df_fail(ctx, DF_ERR_IO, "%s:%zu: %s without its value", path, at, s);
        continue;
      }
      if (parse_count(next_token(&t), max_entries, &count)) {
        st = df_fail(ctx, DF_ERR_IO, "%s:%zu: %s: expected a count that fits in the file", path, at, s);
        break;
      }
      for (unsigned long e = 0; e < count * (unsigned long)width && !st; ++e)
        if (!next_token(&t)) st = df_fail(ctx, DF_ERR_IO, "%s:%zu: the file ends inside %s", path, t.line, s);
    }
  }
  if (!st && !ended) st = df_fail(ctx, DF_ERR_IO, "%s:%zu: no 'End'", path, t.line);
  if (!st && (!out->positions || !out->tets))
    st = df_fail(ctx, DF_ERR_IO, "%s: no %s section", path, out->positions ? "Tetrahedra" : "Vertices");
  free(buf);
  return st;
}
