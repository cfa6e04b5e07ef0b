/* Tetrahedral meshes: a small documented text format (docs/cli.md) and a
 * generator for test boxes. Written through a temporary file. */
#include "mesh/mesh_internal.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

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
  const char *dot = strrchr(path, '.');
  if (dot && !strcasecmp(dot, ".mesh")) {
    st = df_medit_read(ctx, path, data, size, out);
    free(data);
    if (st) df_tetmesh_free(out);
    return st;
  }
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

typedef struct face_key {
  uint32_t s[3]; /* sorted */
  uint32_t f[3]; /* outward, as the tet has it */
} face_key;

static int cmp_face(const void *a, const void *b) {
  return memcmp(((const face_key *)a)->s, ((const face_key *)b)->s, sizeof(uint32_t) * 3);
}

df_status df_tetmesh_boundary(df_context *ctx, const df_tetmesh *t, df_mesh *out) {
  static const char *who = "df_tetmesh_boundary";
  if (!t || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  memset(out, 0, sizeof *out);
  if (t->tet_count > SIZE_MAX / 4 / sizeof(face_key)) return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "%s: %zu tets", who, t->tet_count);
  for (size_t i = 0; i < 4 * t->tet_count; ++i)
    if (t->tets[i] >= t->vertex_count)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: tet %zu: vertex index %u is not below vertex_count %zu", who,
                     i / 4, t->tets[i], t->vertex_count);
  face_key *k = malloc(sizeof *k * 4 * (t->tet_count ? t->tet_count : 1));
  if (!k) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  /* outward faces of a positively oriented tet (0 1 2 3) */
  static const int faces[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  for (size_t q = 0; q < t->tet_count; ++q) {
    const uint32_t *v = t->tets + 4 * q;
    double e[3][3];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) e[r][c] = (double)t->positions[3 * (size_t)v[r + 1] + (size_t)c] - t->positions[3 * (size_t)v[0] + (size_t)c];
    const double det = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) - e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                       e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
    for (int f = 0; f < 4; ++f) {
      face_key *fk = k + 4 * q + (size_t)f;
      for (int c = 0; c < 3; ++c) fk->f[c] = v[faces[f][det < 0 ? 2 - c : c]];
      memcpy(fk->s, fk->f, sizeof fk->s);
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2 - a; ++b)
          if (fk->s[b] > fk->s[b + 1]) {
            const uint32_t x = fk->s[b];
            fk->s[b] = fk->s[b + 1], fk->s[b + 1] = x;
          }
    }
  }
  const size_t nf = 4 * t->tet_count;
  qsort(k, nf, sizeof *k, cmp_face);
  size_t kept = 0;
  for (size_t i = 0; i < nf;) {
    size_t j = i + 1;
    while (j < nf && !cmp_face(k + i, k + j)) ++j;
    if (j == i + 1) k[kept++] = k[i]; /* in one tet only: on the boundary */
    i = j;
  }
  out->vertex_count = t->vertex_count, out->face_count = kept;
  out->positions = malloc(12 * (t->vertex_count ? t->vertex_count : 1));
  out->face_offsets = malloc(sizeof(uint32_t) * (kept + 1));
  out->face_indices = malloc(sizeof(uint32_t) * 3 * (kept ? kept : 1));
  if (!out->positions || !out->face_offsets || !out->face_indices) {
    free(k);
    df_mesh_free(out);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  }
  if (t->vertex_count) memcpy(out->positions, t->positions, 12 * t->vertex_count);
  for (size_t f = 0; f <= kept; ++f) out->face_offsets[f] = (uint32_t)(3 * f);
  for (size_t f = 0; f < kept; ++f) memcpy(out->face_indices + 3 * f, k[f].f, sizeof(uint32_t) * 3);
  free(k);
  return DF_OK;
}
