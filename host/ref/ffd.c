/* Reference FFD (ref/ffd.h). Written for clarity, not speed. */
#include "ffd.h"

#include <math.h>

static void cross(const double a[3], const double b[3], double o[3]) {
  o[0] = a[1] * b[2] - a[2] * b[1], o[1] = a[2] * b[0] - a[0] * b[2], o[2] = a[0] * b[1] - a[1] * b[0];
}
static double dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

void df_ref_ffd_local(const double origin[3], const double frame[3][3], const double x[3], double stu[3]) {
  /* Sederberg & Parry: s = (T x U).(X - X0) / (T x U).S, and cyclically */
  const double d[3] = {x[0] - origin[0], x[1] - origin[1], x[2] - origin[2]};
  for (int a = 0; a < 3; ++a) {
    double c[3];
    cross(frame[(a + 1) % 3], frame[(a + 2) % 3], c);
    stu[a] = dot(c, d) / dot(c, frame[a]);
  }
}

static double binomial(uint32_t n, uint32_t k) {
  double c = 1;
  for (uint32_t i = 1; i <= k; ++i) c = c * (n - k + i) / i;
  return c;
}

/* Bernstein basis B_i^n(x) and its derivative n (B_{i-1}^{n-1} - B_i^{n-1}). */
static double bernstein(uint32_t n, int i, double x) {
  if (i < 0 || (uint32_t)i > n) return 0;
  return binomial(n, (uint32_t)i) * pow(x, i) * pow(1 - x, (double)n - i);
}
static double bernstein_d(uint32_t n, int i, double x) {
  return n * (bernstein(n - 1, i - 1, x) - bernstein(n - 1, i, x));
}

/* Uniform cubic B-spline over `segs` segments: the four weights (and their
 * derivatives in x) of control points first..first+3 (first may be -1: a
 * phantom). Past either end the end segment's polynomial is extended. */
static int bspline(uint32_t segs, double x, double w[4], double dw[4]) {
  const double p = x * segs;
  /* clamped before the conversion: a point far outside (EXTEND) has a p
   * past int's range (fuzz_lattice found -2e10) */
  const int j = (int)fmin(fmax(floor(p), 0), (double)segs - 1);
  const double r = p - j, q = 1 - r;
  w[0] = q * q * q / 6, w[1] = (3 * r * r * r - 6 * r * r + 4) / 6, w[2] = (-3 * r * r * r + 3 * r * r + 3 * r + 1) / 6,
  w[3] = r * r * r / 6;
  dw[0] = -q * q / 2 * segs, dw[1] = (3 * r * r - 4 * r) / 2 * segs, dw[2] = (-3 * r * r + 2 * r + 1) / 2 * segs,
  dw[3] = r * r / 2 * segs;
  return j - 1;
}

/* Control point (i, j, k), with B-spline phantoms past the ends:
 * P_-1 = 2 P_0 - P_1, P_L+1 = 2 P_L - P_L-1, along each axis in turn. */
static void control(const uint32_t dims[3], const float *points, int i, int j, int k, double out[3]) {
  const int idx[3] = {i, j, k};
  for (int a = 0; a < 3; ++a) {
    const int L = (int)dims[a];
    if (idx[a] < 0 || idx[a] > L) {
      int near[3] = {i, j, k}, next[3] = {i, j, k};
      near[a] = idx[a] < 0 ? 0 : L, next[a] = idx[a] < 0 ? 1 : L - 1;
      double p0[3], p1[3];
      control(dims, points, near[0], near[1], near[2], p0);
      control(dims, points, next[0], next[1], next[2], p1);
      for (int c = 0; c < 3; ++c) out[c] = 2 * p0[c] - p1[c];
      return;
    }
  }
  const float *p = points + 3 * (((size_t)i * (dims[1] + 1) + (size_t)j) * (dims[2] + 1) + (size_t)k);
  for (int c = 0; c < 3; ++c) out[c] = p[c];
}

void df_ref_ffd_eval(const uint32_t dims[3], int bspline_basis, const float *points, const double stu[3], double X[3],
                     double D[3][3]) {
  /* per axis: the indices that contribute, their weights and derivatives */
  int first[3], count[3];
  double w[3][DF_REF_FFD_TAPS], dw[3][DF_REF_FFD_TAPS];
  for (int a = 0; a < 3; ++a) {
    if (bspline_basis) {
      first[a] = bspline(dims[a], stu[a], w[a], dw[a]), count[a] = 4;
    } else {
      first[a] = 0, count[a] = (int)dims[a] + 1;
      for (int i = 0; i < count[a]; ++i)
        w[a][i] = bernstein(dims[a], i, stu[a]), dw[a][i] = bernstein_d(dims[a], i, stu[a]);
    }
  }
  for (int c = 0; c < 3; ++c) {
    X[c] = 0;
    if (D) D[0][c] = D[1][c] = D[2][c] = 0;
  }
  for (int i = 0; i < count[0]; ++i)
    for (int j = 0; j < count[1]; ++j)
      for (int k = 0; k < count[2]; ++k) {
        double p[3];
        control(dims, points, first[0] + i, first[1] + j, first[2] + k, p);
        const double b = w[0][i] * w[1][j] * w[2][k];
        const double db[3] = {dw[0][i] * w[1][j] * w[2][k], w[0][i] * dw[1][j] * w[2][k], w[0][i] * w[1][j] * dw[2][k]};
        for (int c = 0; c < 3; ++c) {
          X[c] += b * p[c];
          if (D)
            for (int a = 0; a < 3; ++a) D[a][c] += db[a] * p[c];
        }
      }
}

static void normalize(double v[3]) {
  const double l = sqrt(dot(v, v));
  if (l > 0) v[0] /= l, v[1] /= l, v[2] /= l;
}

int df_ref_ffd_point(const uint32_t dims[3], int bspline_basis, const double origin[3], const double frame[3][3],
                     const float *points, int outside_keep, const float *x, const float *n, const float *t, float *xo,
                     float *no, float *to) {
  const double xd[3] = {x[0], x[1], x[2]};
  double stu[3];
  df_ref_ffd_local(origin, frame, xd, stu);
  int outside = 0;
  for (int a = 0; a < 3; ++a) outside |= !(stu[a] >= -1e-9 && stu[a] <= 1 + 1e-9);
  if (outside && outside_keep) {
    for (int c = 0; c < 3; ++c) xo[c] = x[c];
    if (n && no)
      for (int c = 0; c < 3; ++c) no[c] = n[c];
    if (t && to)
      for (int c = 0; c < 4; ++c) to[c] = t[c];
    return 1;
  }
  double X[3], D[3][3];
  df_ref_ffd_eval(dims, bspline_basis, points, stu, X, D);
  for (int c = 0; c < 3; ++c) xo[c] = (float)X[c];
  /* J = D F^-1 with D's columns dX'/ds, dX'/dt, dX'/du; F^-1 has rows
   * (T x U, U x S, S x T) / det F */
  double rows[3][3], detF;
  cross(frame[1], frame[2], rows[0]), cross(frame[2], frame[0], rows[1]), cross(frame[0], frame[1], rows[2]);
  detF = dot(frame[0], rows[0]);
  double J[3][3]; /* J[r][c] */
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) J[r][c] = (D[0][r] * rows[0][c] + D[1][r] * rows[1][c] + D[2][r] * rows[2][c]) / detF;
  if (n && no) {
    /* cof(J) n = (J_col1 x J_col2) n0 + (J_col2 x J_col0) n1 + (J_col0 x J_col1) n2 */
    const double c0[3] = {J[0][0], J[1][0], J[2][0]}, c1[3] = {J[0][1], J[1][1], J[2][1]},
                 c2[3] = {J[0][2], J[1][2], J[2][2]};
    double a[3], b[3], e[3], v[3];
    cross(c1, c2, a), cross(c2, c0, b), cross(c0, c1, e);
    for (int c = 0; c < 3; ++c) v[c] = a[c] * n[0] + b[c] * n[1] + e[c] * n[2];
    normalize(v);
    for (int c = 0; c < 3; ++c) no[c] = (float)v[c];
  }
  if (t && to) {
    double v[3];
    for (int r = 0; r < 3; ++r) v[r] = J[r][0] * t[0] + J[r][1] * t[1] + J[r][2] * t[2];
    normalize(v);
    for (int c = 0; c < 3; ++c) to[c] = (float)v[c];
    to[3] = t[3];
  }
  return outside;
}
