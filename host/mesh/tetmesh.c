/* Tetrahedral meshes: a small documented text format (docs/cli.md) and a
 * generator for test boxes. Written through a temporary file. */
#include "core/internal.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void df_tetmesh_free(df_tetmesh *t) {
  if (!t) return;
  free(t->positions);
  free(t->tets);
  memset(t, 0, sizeof *t);
}

df_status df_tetmesh_read(df_context *ctx, const char *path, df_tetmesh *out) {
  if (!path || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_tetmesh_read: NULL argument");
  memset(out, 0, sizeof *out);
  char *data;
  size_t size, line = 0;
  df_status st = df_read_file(ctx, path, &data, &size);
  if (st) return st;
  char *p = data, *end = data + size, *s;
  unsigned long nv = 0, nt = 0;
  int version = 0;
  if (!(s = df_next_line(&p, end, &line)) || sscanf(s, "tet %d", &version) != 1 || version != 1) {
    st = df_fail(ctx, DF_ERR_IO, "%s:%zu: expected the header 'tet 1'", path, line);
    goto done;
  }
  if (!(s = df_next_line(&p, end, &line)) || sscanf(s, "vertices %lu", &nv) != 1 || nv == 0 || nv > UINT32_MAX / 4) {
    st = df_fail(ctx, DF_ERR_IO, "%s:%zu: expected 'vertices N' with N >= 1", path, line);
    goto done;
  }
  if (nv > size / 6) { /* each vertex line needs at least "0 0 0\n" */
    st = df_fail(ctx, DF_ERR_IO, "%s:%zu: %lu vertices cannot fit in a %zu-byte file", path, line, nv, size);
    goto done;
  }
  out->vertex_count = nv;
  out->positions = malloc(sizeof(float) * 3 * nv);
  if (!out->positions) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %lu vertices", path, nv);
    goto done;
  }
  for (unsigned long v = 0; v < nv; ++v) {
    double x[3];
    char tail;
    if (!(s = df_next_line(&p, end, &line)) || sscanf(s, "%lf %lf %lf %c", &x[0], &x[1], &x[2], &tail) != 3) {
      st = df_fail(ctx, DF_ERR_IO, "%s:%zu: vertex %lu: expected three numbers", path, line, v);
      goto done;
    }
    for (int c = 0; c < 3; ++c) {
      if (!isfinite(x[c]) || fabs(x[c]) > 3.4e38) {
        st = df_fail(ctx, DF_ERR_NON_FINITE, "%s:%zu: vertex %lu is not finite", path, line, v);
        goto done;
      }
      out->positions[3 * v + (unsigned long)c] = (float)x[c];
    }
  }
  if (!(s = df_next_line(&p, end, &line)) || sscanf(s, "tets %lu", &nt) != 1 || nt == 0 || nt > size / 8) {
    st = df_fail(ctx, DF_ERR_IO, "%s:%zu: expected 'tets M' with 1 <= M and M lines to follow", path, line);
    goto done;
  }
  out->tet_count = nt;
  out->tets = malloc(sizeof(uint32_t) * 4 * nt);
  if (!out->tets) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %lu tets", path, nt);
    goto done;
  }
  for (unsigned long t = 0; t < nt; ++t) {
    long a[4];
    char tail;
    if (!(s = df_next_line(&p, end, &line)) || sscanf(s, "%ld %ld %ld %ld %c", &a[0], &a[1], &a[2], &a[3], &tail) != 4) {
      st = df_fail(ctx, DF_ERR_IO, "%s:%zu: tet %lu: expected four vertex indices", path, line, t);
      goto done;
    }
    for (int c = 0; c < 4; ++c) {
      if (a[c] < 0 || (unsigned long)a[c] >= nv) {
        st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s:%zu: tet %lu: vertex %ld is not below the vertex count %lu", path,
                     line, t, a[c], nv);
        goto done;
      }
      out->tets[4 * t + (unsigned long)c] = (uint32_t)a[c];
    }
  }
  if ((s = df_next_line(&p, end, &line))) st = df_fail(ctx, DF_ERR_IO, "%s:%zu: unexpected text after the last tet", path, line);
done:
  free(data);
  if (st) df_tetmesh_free(out);
  return st;
}

df_status df_tetmesh_write(df_context *ctx, const char *path, const df_tetmesh *t) {
  if (!path || !t || !t->positions || !t->tets) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_tetmesh_write: NULL argument");
  for (size_t k = 0; k < 4 * t->tet_count; ++k)
    if (t->tets[k] >= t->vertex_count)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_tetmesh_write: tet %zu: vertex %u is not below the vertex count %zu",
                     k / 4, t->tets[k], t->vertex_count);
  df_output out;
  df_status st = df_output_open(ctx, path, &out);
  if (st) return st;
  FILE *f = out.f;
  fprintf(f, "tet 1\n# written by libdeform\nvertices %zu\n", t->vertex_count);
  for (size_t v = 0; v < t->vertex_count; ++v)
    fprintf(f, "%.9g %.9g %.9g\n", t->positions[3 * v], t->positions[3 * v + 1], t->positions[3 * v + 2]);
  fprintf(f, "tets %zu\n", t->tet_count);
  for (size_t k = 0; k < t->tet_count; ++k)
    fprintf(f, "%u %u %u %u\n", t->tets[4 * k], t->tets[4 * k + 1], t->tets[4 * k + 2], t->tets[4 * k + 3]);
  return df_output_commit(ctx, &out);
}

df_status df_tetmesh_box(uint32_t nx, uint32_t ny, uint32_t nz, float size, df_tetmesh *out) {
  if (!out) return DF_ERR_INVALID_ARGUMENT;
  memset(out, 0, sizeof *out);
  if (nx < 1 || ny < 1 || nz < 1 || nx > 1000 || ny > 1000 || nz > 1000 || !(size > 0)) return DF_ERR_INVALID_ARGUMENT;
  size_t vx = nx + 1, vy = ny + 1, vz = nz + 1, nv = vx * vy * vz, nt = (size_t)6 * nx * ny * nz;
  out->positions = malloc(sizeof(float) * 3 * nv);
  out->tets = malloc(sizeof(uint32_t) * 4 * nt);
  if (!out->positions || !out->tets) {
    df_tetmesh_free(out);
    return DF_ERR_OUT_OF_MEMORY;
  }
  out->vertex_count = nv, out->tet_count = nt;
  for (size_t k = 0; k < vz; ++k)
    for (size_t j = 0; j < vy; ++j)
      for (size_t i = 0; i < vx; ++i) {
        float *p = out->positions + 3 * (i + vx * (j + vy * k));
        p[0] = size * (float)i, p[1] = size * (float)j, p[2] = size * (float)k;
      }
  /* each cube into 6 tets around its main diagonal (corner 0 -> corner 7),
   * every tet positively oriented */
  static const int six[6][4] = {{0, 1, 3, 7}, {0, 3, 2, 7}, {0, 2, 6, 7}, {0, 6, 4, 7}, {0, 4, 5, 7}, {0, 5, 1, 7}};
  size_t t = 0;
  for (size_t k = 0; k < nz; ++k)
    for (size_t j = 0; j < ny; ++j)
      for (size_t i = 0; i < nx; ++i) {
        uint32_t c[8];
        for (int q = 0; q < 8; ++q)
          c[q] = (uint32_t)((i + (size_t)(q & 1)) + vx * ((j + (size_t)((q >> 1) & 1)) + vy * (k + (size_t)((q >> 2) & 1))));
        for (int q = 0; q < 6; ++q) {
          uint32_t *d = out->tets + 4 * t++;
          for (int r = 0; r < 4; ++r) d[r] = c[six[q][r]];
          /* orient: swap two corners when the volume is negative */
          const float *p0 = out->positions + 3 * (size_t)d[0], *p1 = out->positions + 3 * (size_t)d[1],
                      *p2 = out->positions + 3 * (size_t)d[2], *p3 = out->positions + 3 * (size_t)d[3];
          double a[3], b[3], e[3];
          for (int r = 0; r < 3; ++r) a[r] = p1[r] - p0[r], b[r] = p2[r] - p0[r], e[r] = p3[r] - p0[r];
          double vol = a[0] * (b[1] * e[2] - b[2] * e[1]) - a[1] * (b[0] * e[2] - b[2] * e[0]) + a[2] * (b[0] * e[1] - b[1] * e[0]);
          if (vol < 0) {
            uint32_t sw = d[1];
            d[1] = d[2], d[2] = sw;
          }
        }
      }
  return DF_OK;
}
