/* The cotan Laplacian and the lumped mass of a tetrahedral mesh, from the
 * formulas (docs/algorithms.md, "Laplacians"), in double precision. */
#include "mesh/mesh_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static df_status check_tets(df_context *ctx, const char *who, const df_tetmesh *t) {
  if (!t) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: tet mesh is NULL", who);
  df_status st = df_check_index32(ctx, who, "vertices", t->vertex_count, DF_MESH_INDEX_STRIDE);
  if (st) return st;
  if ((t->vertex_count && !t->positions) || (t->tet_count && !t->tets))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL arrays", who);
  if (t->tet_count > UINT32_MAX / 12) return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "%s: %zu tets", who, t->tet_count);
  for (size_t i = 0; i < 4 * t->tet_count; ++i)
    if (t->tets[i] >= t->vertex_count)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: tet %zu: vertex index %u is not below vertex_count %zu", who,
                     i / 4, t->tets[i], t->vertex_count);
  for (size_t i = 0; i < 3 * t->vertex_count; ++i)
    if (!isfinite(t->positions[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "%s: vertex %zu is not finite", who, i / 3);
  return DF_OK;
}

static void sub3(const float *a, const float *b, double o[3]) {
  for (int i = 0; i < 3; ++i) o[i] = (double)a[i] - b[i];
}
static void cross3(const double a[3], const double b[3], double c[3]) {
  c[0] = a[1] * b[2] - a[2] * b[1], c[1] = a[2] * b[0] - a[0] * b[2], c[2] = a[0] * b[1] - a[1] * b[0];
}

/* 6 x the signed volume of tet v. */
static double det6(const df_tetmesh *t, size_t v) {
  const uint32_t *q = t->tets + 4 * v;
  double a[3], b[3], c[3], x[3];
  sub3(t->positions + 3 * (size_t)q[1], t->positions + 3 * (size_t)q[0], a);
  sub3(t->positions + 3 * (size_t)q[2], t->positions + 3 * (size_t)q[0], b);
  sub3(t->positions + 3 * (size_t)q[3], t->positions + 3 * (size_t)q[0], c);
  cross3(b, c, x);
  return a[0] * x[0] + a[1] * x[1] + a[2] * x[2];
}

df_status df_tetmesh_laplacian(df_context *ctx, const df_tetmesh *t, df_csr *out, size_t *degenerate) {
  static const char *who = "df_tetmesh_laplacian";
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: out is NULL", who);
  memset(out, 0, sizeof *out);
  if (degenerate) *degenerate = 0;
  df_status st = check_tets(ctx, who, t);
  if (st) return st;
  const size_t n = t->vertex_count, cap = 12 * t->tet_count + n;
  triplet *tr = malloc(sizeof *tr * (cap ? cap : 1));
  if (!tr) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %zu entries", who, cap);
  static const int edges[6][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}, {1, 2, 0, 3}, {1, 3, 0, 2}, {2, 3, 0, 1}};
  size_t k = 0, bad = 0;
  for (size_t v = 0; v < t->tet_count; ++v) {
    const uint32_t *q = t->tets + 4 * v;
    const double d = fabs(det6(t, v));
    for (int e = 0; e < 6; ++e) {
      /* edge (i, j) and its opposite edge (k, l): w_ij = |e_kl| cot(theta_kl) / 6, theta_kl
         the dihedral angle at kl; with n1 = e_kl x (p_i - p_k), n2 = e_kl x (p_j - p_k),
         cot theta = n1.n2 / (|e_kl| 6V), so w_ij = n1.n2 / (6 |6V|) */
      const uint32_t i = q[edges[e][0]], j = q[edges[e][1]], a = q[edges[e][2]], b = q[edges[e][3]];
      double ekl[3], ui[3], uj[3], n1[3], n2[3];
      sub3(t->positions + 3 * (size_t)b, t->positions + 3 * (size_t)a, ekl);
      sub3(t->positions + 3 * (size_t)i, t->positions + 3 * (size_t)a, ui);
      sub3(t->positions + 3 * (size_t)j, t->positions + 3 * (size_t)a, uj);
      cross3(ekl, ui, n1), cross3(ekl, uj, n2);
      const double dot = n1[0] * n2[0] + n1[1] * n2[1] + n1[2] * n2[2];
      const double len = sqrt(ekl[0] * ekl[0] + ekl[1] * ekl[1] + ekl[2] * ekl[2]);
      double w;
      if (!(d * len * DF_COT_MAX > fabs(dot) / len)) { /* |cot| past the bound (or 0/0): a sliver */
        w = (dot >= 0 ? DF_COT_MAX : -DF_COT_MAX) * len / 6;
        ++bad;
      } else {
        w = dot / (6 * d);
      }
      if (i == j) continue;
      tr[k++] = (triplet){i, j, -w};
      tr[k++] = (triplet){j, i, -w};
    }
  }
  if (degenerate) *degenerate = bad;
  return df_laplacian_assemble(ctx, who, n, tr, k, 0, out);
}

df_status df_tetmesh_mass(df_context *ctx, const df_tetmesh *t, double *mass) {
  static const char *who = "df_tetmesh_mass";
  if (!mass) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: mass is NULL", who);
  df_status st = check_tets(ctx, who, t);
  if (st) return st;
  memset(mass, 0, sizeof(double) * t->vertex_count);
  for (size_t v = 0; v < t->tet_count; ++v) {
    const double q = fabs(det6(t, v)) / 24; /* a quarter of the volume */
    for (int c = 0; c < 4; ++c) mass[t->tets[4 * v + (size_t)c]] += q;
  }
  return DF_OK;
}
