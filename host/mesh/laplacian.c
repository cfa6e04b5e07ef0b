/* Differential operators on triangle meshes: uniform and cotangent
 * Laplacians as CSR, lumped mass matrices. Straight from the formulas
 * (docs/algorithms.md, "Laplacians"), in double precision. */
#include "mesh/mesh_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void df_csr_free(df_csr *m) {
  if (!m) return;
  free(m->row_offsets);
  free(m->col_indices);
  free(m->values);
  memset(m, 0, sizeof *m);
}

static void sub3(const float *a, const float *b, double o[3]) {
  for (int i = 0; i < 3; ++i) o[i] = (double)a[i] - b[i];
}
static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static double cross_norm(const double a[3], const double b[3]) {
  double c0 = a[1] * b[2] - a[2] * b[1], c1 = a[2] * b[0] - a[0] * b[2], c2 = a[0] * b[1] - a[1] * b[0];
  return sqrt(c0 * c0 + c1 * c1 + c2 * c2);
}

/* cot of the angle between u and v, clamped to [-DF_COT_MAX, DF_COT_MAX]. */
static double cot_clamped(const double u[3], const double v[3], size_t *clamped) {
  double s = cross_norm(u, v), c = dot3(u, v);
  if (!(s * DF_COT_MAX > fabs(c))) { /* |cot| would exceed the bound (or 0/0) */
    ++*clamped;
    return c >= 0 ? DF_COT_MAX : -DF_COT_MAX;
  }
  return c / s;
}

static int cmp_triplet(const void *a, const void *b) {
  const triplet *x = a, *y = b;
  if (x->r != y->r) return x->r < y->r ? -1 : 1;
  return (x->c > y->c) - (x->c < y->c);
}

df_status df_laplacian_assemble(df_context *ctx, const char *who, size_t n, triplet *t, size_t k, int uniform,
                                df_csr *out) {
  for (size_t v = 0; v < n; ++v) t[k++] = (triplet){(uint32_t)v, (uint32_t)v, 0.0};
  qsort(t, k, sizeof *t, cmp_triplet);
  /* merge the contributions of each (row, column) */
  size_t u = 0;
  for (size_t i = 0; i < k;) {
    size_t j = i;
    double sum = 0.0;
    while (j < k && t[j].r == t[i].r && t[j].c == t[i].c) sum += t[j].v, ++j;
    if (uniform && t[i].r != t[i].c) sum = -1.0; /* one per edge, however many faces */
    t[u].r = t[i].r, t[u].c = t[i].c, t[u].v = sum;
    ++u;
    i = j;
  }
  out->rows = out->cols = n;
  out->row_offsets = calloc(n + 1, sizeof(uint32_t));
  out->col_indices = malloc(sizeof(uint32_t) * (u ? u : 1));
  out->values = malloc(sizeof(double) * (u ? u : 1));
  if (!out->row_offsets || !out->col_indices || !out->values) {
    free(t);
    df_csr_free(out);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %zu entries", who, u);
  }
  for (size_t i = 0; i < u; ++i) {
    out->row_offsets[t[i].r + 1]++;
    out->col_indices[i] = t[i].c;
    out->values[i] = t[i].v;
  }
  for (size_t r = 0; r < n; ++r) out->row_offsets[r + 1] += out->row_offsets[r];
  /* diagonal = -(sum of the row's off-diagonals), so L 1 = 0 exactly */
  for (size_t r = 0; r < n; ++r) {
    double s = 0.0;
    size_t diag = SIZE_MAX;
    for (uint32_t i = out->row_offsets[r]; i < out->row_offsets[r + 1]; ++i) {
      if (out->col_indices[i] == r) diag = i;
      else s += out->values[i];
    }
    out->values[diag] = -s;
  }
  free(t);
  return DF_OK;
}

df_status df_laplacian(df_context *ctx, const df_mesh *m, df_laplacian_kind kind, df_csr *out, df_laplacian_stats *stats) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_laplacian: out is NULL");
  memset(out, 0, sizeof *out);
  if (stats) memset(stats, 0, sizeof *stats);
  if (kind != DF_LAPLACIAN_UNIFORM && kind != DF_LAPLACIAN_COTAN)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_laplacian: unknown kind %d", (int)kind);
  df_status st = df_check_mesh(ctx, "df_laplacian", m, 1, 1);
  if (st) return st;
  size_t n = m->vertex_count, nf = m->face_count;
  /* 6 off-diagonal contributions per triangle (each half-edge twice) + n diagonal */
  size_t cap = 6 * nf + n;
  triplet *t = malloc(sizeof *t * (cap ? cap : 1));
  if (!t) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_laplacian: out of memory for %zu entries", cap);
  size_t k = 0, clamped = 0, degenerate = 0;
  for (size_t f = 0; f < nf; ++f) {
    const uint32_t *tri = m->face_indices + 3 * f;
    double w[3] = {1, 1, 1}; /* w[c]: weight of the edge opposite corner c */
    if (kind == DF_LAPLACIAN_COTAN) {
      const float *p[3] = {m->positions + 3 * (size_t)tri[0], m->positions + 3 * (size_t)tri[1],
                           m->positions + 3 * (size_t)tri[2]};
      double e01[3], e02[3];
      sub3(p[1], p[0], e01);
      sub3(p[2], p[0], e02);
      if (cross_norm(e01, e02) == 0.0) ++degenerate;
      for (int c = 0; c < 3; ++c) {
        double u[3], v[3];
        sub3(p[(c + 1) % 3], p[c], u);
        sub3(p[(c + 2) % 3], p[c], v);
        w[c] = 0.5 * cot_clamped(u, v, &clamped); /* half of each of the edge's two cotangents */
      }
    }
    for (int c = 0; c < 3; ++c) {
      uint32_t a = tri[(c + 1) % 3], b = tri[(c + 2) % 3];
      if (a == b) continue;
      double wij = w[c]; /* uniform: replaced by 1 per edge when merging */
      t[k++] = (triplet){a, b, -wij};
      t[k++] = (triplet){b, a, -wij};
    }
  }
  st = df_laplacian_assemble(ctx, "df_laplacian", n, t, k, kind == DF_LAPLACIAN_UNIFORM, out);
  if (st) return st;
  if (stats) {
    stats->clamped_cotangents = clamped;
    stats->degenerate_triangles = degenerate;
  }
  return DF_OK;
}

df_status df_mass_matrix(df_context *ctx, const df_mesh *m, df_mass_kind kind, double *mass) {
  if (!mass) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mass_matrix: mass is NULL");
  if (kind != DF_MASS_BARYCENTRIC && kind != DF_MASS_VORONOI_MIXED)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mass_matrix: unknown kind %d", (int)kind);
  df_status st = df_check_mesh(ctx, "df_mass_matrix", m, 1, 1);
  if (st) return st;
  memset(mass, 0, sizeof(double) * m->vertex_count);
  for (size_t f = 0; f < m->face_count; ++f) {
    const uint32_t *tri = m->face_indices + 3 * f;
    const float *p[3] = {m->positions + 3 * (size_t)tri[0], m->positions + 3 * (size_t)tri[1],
                         m->positions + 3 * (size_t)tri[2]};
    double e01[3], e02[3];
    sub3(p[1], p[0], e01);
    sub3(p[2], p[0], e02);
    double area = 0.5 * cross_norm(e01, e02);
    if (!(area > 0)) continue; /* a zero-area triangle adds no mass */
    if (kind == DF_MASS_BARYCENTRIC) {
      for (int c = 0; c < 3; ++c) mass[tri[c]] += area / 3.0;
      continue;
    }
    /* Meyer et al. 2003, "mixed" area: Voronoi for non-obtuse triangles. */
    double dots[3], l2[3];
    for (int c = 0; c < 3; ++c) {
      double u[3], v[3], opp[3];
      sub3(p[(c + 1) % 3], p[c], u);
      sub3(p[(c + 2) % 3], p[c], v);
      sub3(p[(c + 2) % 3], p[(c + 1) % 3], opp);
      dots[c] = dot3(u, v); /* < 0: obtuse at corner c */
      l2[c] = dot3(opp, opp);
    }
    int obtuse = dots[0] < 0 ? 0 : dots[1] < 0 ? 1 : dots[2] < 0 ? 2 : -1;
    if (obtuse >= 0) {
      for (int c = 0; c < 3; ++c) mass[tri[c]] += c == obtuse ? area / 2.0 : area / 4.0;
      continue;
    }
    /* Voronoi area of corner c: 1/8 (|c-a|^2 cot(angle at b) + |c-b|^2 cot(angle at a));
     * l2[x] is the squared length of the edge opposite corner x. */
    for (int c = 0; c < 3; ++c) {
      int a = (c + 1) % 3, b = (c + 2) % 3;
      double ua[3], va[3], ub[3], vb[3];
      sub3(p[b], p[a], ua), sub3(p[c], p[a], va); /* angle at a, opposite edge c-b */
      sub3(p[c], p[b], ub), sub3(p[a], p[b], vb); /* angle at b, opposite edge c-a */
      double cot_a = dot3(ua, va) / cross_norm(ua, va), cot_b = dot3(ub, vb) / cross_norm(ub, vb);
      mass[tri[c]] += (l2[b] * cot_b + l2[a] * cot_a) / 8.0;
    }
  }
  return DF_OK;
}
