/* Reference ARAP in double (host/ref/arap.h). */
#include "arap.h"
#include "xform.h"

#include <math.h>
#include <string.h>

void df_ref_closest_rotation(const double s[9], double r[9]) {
  double m = 0;
  for (int k = 0; k < 9; ++k) m = fmax(m, fabs(s[k]));
  memset(r, 0, sizeof(double) * 9);
  r[0] = r[4] = r[8] = 1;
  if (!(m > 1e-300)) return;
  double a[9], ss[9];
  for (int k = 0; k < 9; ++k) ss[k] = s[k] / m;
  /* A = S^T S; its eigenvectors are the right singular vectors V */
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) a[3 * i + j] = ss[i] * ss[j] + ss[3 + i] * ss[3 + j] + ss[6 + i] * ss[6 + j];
  double lambda[3], v[9];
  df_sym3_eigen(a, lambda, v); /* descending, columns */
  if (df_det3(v) < 0)
    for (int i = 0; i < 3; ++i) v[3 * i + 2] = -v[3 * i + 2];
  /* u_k = S v_k / |S v_k| by Gram-Schmidt, u3 = u1 x u2 (det U = +1) */
  double u[3][3], b[2][3];
  for (int k = 0; k < 2; ++k)
    for (int i = 0; i < 3; ++i) b[k][i] = ss[3 * i] * v[k] + ss[3 * i + 1] * v[3 + k] + ss[3 * i + 2] * v[6 + k];
  double n0 = sqrt(b[0][0] * b[0][0] + b[0][1] * b[0][1] + b[0][2] * b[0][2]);
  for (int i = 0; i < 3; ++i) u[0][i] = n0 > 1e-12 ? b[0][i] / n0 : v[3 * i];
  double d = u[0][0] * b[1][0] + u[0][1] * b[1][1] + u[0][2] * b[1][2], w[3];
  for (int i = 0; i < 3; ++i) w[i] = b[1][i] - d * u[0][i];
  double n1 = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  if (!(n1 > 1e-12)) { /* rank 1: any unit vector perpendicular to u0 */
    double e[3] = {fabs(u[0][0]) < 0.9 ? 1.0 : 0.0, fabs(u[0][0]) < 0.9 ? 0.0 : 1.0, 0.0};
    double de = e[0] * u[0][0] + e[1] * u[0][1];
    for (int i = 0; i < 3; ++i) w[i] = e[i] - de * u[0][i];
    n1 = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  }
  for (int i = 0; i < 3; ++i) u[1][i] = w[i] / n1;
  u[2][0] = u[0][1] * u[1][2] - u[0][2] * u[1][1];
  u[2][1] = u[0][2] * u[1][0] - u[0][0] * u[1][2];
  u[2][2] = u[0][0] * u[1][1] - u[0][1] * u[1][0];
  /* R = V U^T */
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r[3 * i + j] = v[3 * i] * u[0][j] + v[3 * i + 1] * u[1][j] + v[3 * i + 2] * u[2][j];
}

/* s += w a b^T */
static void add_outer(double s[9], double w, const double a[3], const double b[3]) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) s[3 * i + j] += w * a[i] * b[j];
}

static void diff(const double *p, size_t i, size_t j, double o[3]) {
  for (int c = 0; c < 3; ++c) o[c] = p[3 * i + (size_t)c] - p[3 * j + (size_t)c];
}

/* Edge k (opposite corner k) of triangle t: its ends (a, b) and weight. */
static void tri_edge(const df_arap_data *d, size_t t, int k, size_t *a, size_t *b, double *w) {
  *a = d->tris[3 * t + (size_t)(k + 1) % 3];
  *b = d->tris[3 * t + (size_t)(k + 2) % 3];
  *w = d->tw[3 * t + (size_t)k];
}

/* The edges of vertex i's energy term: its spokes (i, j, w_ij), or with
 * rims every edge of every triangle around i (a, b, w^t_ab). edge_count
 * gives how many; vertex_edge the k-th. */
static size_t edge_count(const df_arap_data *d, size_t i) {
  return d->rims ? 3u * (d->vt_offsets[i + 1] - d->vt_offsets[i]) : d->ring_offsets[i + 1] - d->ring_offsets[i];
}

static void vertex_edge(const df_arap_data *d, size_t i, size_t k, size_t *a, size_t *b, double *w) {
  if (!d->rims) {
    size_t q = d->ring_offsets[i] + k;
    *a = i, *b = d->ring_cols[q], *w = d->ring_w[q];
    return;
  }
  tri_edge(d, d->vt[d->vt_offsets[i] + k / 3], (int)(k % 3), a, b, w);
}

void df_ref_arap_covariance(const df_arap_data *d, const double *x, size_t i, double s[9]) {
  memset(s, 0, sizeof(double) * 9);
  double e[3], f[3], w;
  for (size_t k = 0, m = edge_count(d, i); k < m; ++k) {
    size_t a, b;
    vertex_edge(d, i, k, &a, &b, &w);
    diff(d->rest, a, b, e);
    diff(x, a, b, f);
    add_outer(s, w, e, f);
  }
}

void df_ref_arap_local(const df_arap_data *d, const double *x, double *R) {
  for (size_t i = 0; i < d->n; ++i) {
    double s[9];
    df_ref_arap_covariance(d, x, i, s);
    df_ref_closest_rotation(s, R + 9 * i);
  }
}

static void mat_vec_add(const double *m, double scale, const double v[3], double *o) {
  for (int i = 0; i < 3; ++i) o[i] += scale * (m[3 * i] * v[0] + m[3 * i + 1] * v[1] + m[3 * i + 2] * v[2]);
}

void df_ref_arap_rhs(const df_arap_data *d, const uint8_t *fixed, const double *x, const double *R, double *b) {
  for (size_t i = 0; i < d->n; ++i) {
    double *bi = b + 3 * i;
    bi[0] = bi[1] = bi[2] = 0;
    if (fixed[i]) continue;
    double e[3];
    for (uint32_t k = d->ring_offsets[i]; k < d->ring_offsets[i + 1]; ++k) {
      size_t j = d->ring_cols[k];
      double w = d->ring_w[k];
      if (!d->rims) {
        diff(d->rest, i, j, e);
        mat_vec_add(R + 9 * i, 0.5 * w, e, bi);
        mat_vec_add(R + 9 * j, 0.5 * w, e, bi);
      }
      if (fixed[j])
        for (int c = 0; c < 3; ++c) bi[c] += w * x[3 * j + (size_t)c];
    }
    if (!d->rims) continue;
    for (uint32_t k = d->vt_offsets[i]; k < d->vt_offsets[i + 1]; ++k) {
      size_t t = d->vt[k];
      double rs[9];
      for (int q = 0; q < 9; ++q)
        rs[q] = (R[9 * (size_t)d->tris[3 * t] + (size_t)q] + R[9 * (size_t)d->tris[3 * t + 1] + (size_t)q] +
                 R[9 * (size_t)d->tris[3 * t + 2] + (size_t)q]) / 3.0;
      for (int c = 0; c < 3; ++c) {
        size_t a, bb;
        double w;
        tri_edge(d, t, c, &a, &bb, &w);
        if (a != i && bb != i) continue; /* the edge opposite i */
        size_t other = a == i ? bb : a;
        diff(d->rest, i, other, e);
        mat_vec_add(rs, w, e, bi);
      }
    }
  }
}

double df_ref_arap_energy(const df_arap_data *d, const double *x, const double *R) {
  return df_ref_arap_energy_range(d, x, R, 0, d->n);
}

double df_ref_arap_weight_sum(const df_arap_data *d) {
  double sum = 0, w;
  for (size_t i = 0; i < d->n; ++i)
    for (size_t k = 0, m = edge_count(d, i); k < m; ++k) {
      size_t a, b;
      vertex_edge(d, i, k, &a, &b, &w);
      sum += fabs(w);
    }
  return sum;
}

double df_ref_arap_energy_range(const df_arap_data *d, const double *x, const double *R, size_t v0, size_t v1) {
  double sum = 0, e[3], f[3], w;
  for (size_t i = v0; i < v1; ++i) {
    const double *r = R + 9 * i;
    for (size_t k = 0, m = edge_count(d, i); k < m; ++k) {
      size_t a, b;
      vertex_edge(d, i, k, &a, &b, &w);
      diff(d->rest, a, b, e);
      diff(x, a, b, f);
      double q = 0;
      for (int c = 0; c < 3; ++c) {
        double g = f[c] - (r[3 * c] * e[0] + r[3 * c + 1] * e[1] + r[3 * c + 2] * e[2]);
        q += g * g;
      }
      sum += w * q;
    }
  }
  return sum;
}
