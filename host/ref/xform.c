/* Rigid-transform math in double. See xform.h. */
#include "xform.h"

#include <math.h>
#include <string.h>

void df_sym3_eigen(const double a_in[9], double lambda[3], double v[9]) {
  double a[9];
  memcpy(a, a_in, sizeof a);
  for (int i = 0; i < 9; ++i) v[i] = (i % 4 == 0) ? 1.0 : 0.0;
  for (int sweep = 0; sweep < 50; ++sweep) {
    double off = a[1] * a[1] + a[2] * a[2] + a[5] * a[5];
    double diag = a[0] * a[0] + a[4] * a[4] + a[8] * a[8];
    if (off <= 1e-30 * diag || off == 0.0) break;
    static const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    for (int k = 0; k < 3; ++k) {
      int p = pairs[k][0], q = pairs[k][1];
      double apq = a[p * 3 + q];
      if (apq == 0.0) continue;
      double app = a[p * 3 + p], aqq = a[q * 3 + q];
      /* Rotation that zeroes a[p][q] (Golub & Van Loan, Sym. Schur 2x2). */
      double tau = (aqq - app) / (2.0 * apq);
      double t = (tau >= 0 ? 1.0 : -1.0) / (fabs(tau) + sqrt(1.0 + tau * tau));
      double c = 1.0 / sqrt(1.0 + t * t), s = t * c;
      for (int r = 0; r < 3; ++r) { /* a = a J */
        double arp = a[r * 3 + p], arq = a[r * 3 + q];
        a[r * 3 + p] = c * arp - s * arq;
        a[r * 3 + q] = s * arp + c * arq;
      }
      for (int r = 0; r < 3; ++r) { /* a = J^T a */
        double apr = a[p * 3 + r], aqr = a[q * 3 + r];
        a[p * 3 + r] = c * apr - s * aqr;
        a[q * 3 + r] = s * apr + c * aqr;
      }
      for (int r = 0; r < 3; ++r) { /* v = v J */
        double vrp = v[r * 3 + p], vrq = v[r * 3 + q];
        v[r * 3 + p] = c * vrp - s * vrq;
        v[r * 3 + q] = s * vrp + c * vrq;
      }
    }
  }
  double l[3] = {a[0], a[4], a[8]};
  int idx[3] = {0, 1, 2};
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j)
      if (l[idx[j]] > l[idx[i]]) {
        int tmp = idx[i];
        idx[i] = idx[j];
        idx[j] = tmp;
      }
  double vs[9];
  for (int c = 0; c < 3; ++c) {
    lambda[c] = l[idx[c]];
    for (int r = 0; r < 3; ++r) vs[r * 3 + c] = v[r * 3 + idx[c]];
  }
  memcpy(v, vs, sizeof vs);
}

double df_det3(const double a[9]) {
  return a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6]) +
         a[2] * (a[3] * a[7] - a[4] * a[6]);
}

void df_cofactor3(const double a[9], double c[9]) {
  c[0] = a[4] * a[8] - a[5] * a[7];
  c[1] = a[5] * a[6] - a[3] * a[8];
  c[2] = a[3] * a[7] - a[4] * a[6];
  c[3] = a[2] * a[7] - a[1] * a[8];
  c[4] = a[0] * a[8] - a[2] * a[6];
  c[5] = a[1] * a[6] - a[0] * a[7];
  c[6] = a[1] * a[5] - a[2] * a[4];
  c[7] = a[2] * a[3] - a[0] * a[5];
  c[8] = a[0] * a[4] - a[1] * a[3];
}

static void cross3(const double a[3], const double b[3], double o[3]) {
  o[0] = a[1] * b[2] - a[2] * b[1];
  o[1] = a[2] * b[0] - a[0] * b[2];
  o[2] = a[0] * b[1] - a[1] * b[0];
}

static double norm3(const double a[3]) { return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }

/* Any unit vector orthogonal to unit u. */
static void orthogonal3(const double u[3], double o[3]) {
  double e[3] = {0, 0, 0};
  int m = fabs(u[0]) < fabs(u[1]) ? (fabs(u[0]) < fabs(u[2]) ? 0 : 2) : (fabs(u[1]) < fabs(u[2]) ? 1 : 2);
  e[m] = 1.0;
  cross3(u, e, o);
  double n = norm3(o);
  for (int i = 0; i < 3; ++i) o[i] /= n;
}

void df_polar3(const double a[9], double r[9], double s[9]) {
  /* SVD through the eigen-decomposition of a^T a = V S^2 V^T; U's columns are
   * a v_i / sigma_i, completed by cross products where sigma_i vanishes. */
  double ata[9];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) ata[i * 3 + j] = a[0 * 3 + i] * a[0 * 3 + j] + a[1 * 3 + i] * a[1 * 3 + j] + a[2 * 3 + i] * a[2 * 3 + j];
  double lam[3], v[9];
  df_sym3_eigen(ata, lam, v);
  /* u_c = a v_c / |a v_c| for the two largest singular values. |a v_c| is
   * the singular value, computed more accurately than sqrt(lambda_c) (which
   * carries an error of about sqrt(eps) sigma_0 from squaring). */
  double amax = 0;
  for (int i = 0; i < 9; ++i) amax = fmax(amax, fabs(a[i]));
  double u[3][3]; /* u[c] = column c */
  int rank = 0;
  for (int c = 0; c < 2; ++c) {
    for (int i = 0; i < 3; ++i) u[c][i] = a[i * 3 + 0] * v[0 * 3 + c] + a[i * 3 + 1] * v[1 * 3 + c] + a[i * 3 + 2] * v[2 * 3 + c];
    if (c == 1) { /* Gram-Schmidt against u0 */
      double d01 = u[1][0] * u[0][0] + u[1][1] * u[0][1] + u[1][2] * u[0][2];
      for (int i = 0; i < 3; ++i) u[1][i] -= d01 * u[0][i];
    }
    double n = norm3(u[c]);
    if (!(n > 1e-9 * amax)) break;
    for (int i = 0; i < 3; ++i) u[c][i] /= n;
    rank++;
  }
  if (rank == 0) u[0][0] = 1, u[0][1] = 0, u[0][2] = 0;
  if (rank < 2) orthogonal3(u[0], u[1]);
  /* r = U V^T must be a rotation: choose u2 = sign(det V) (u0 x u1) so that
   * det U = det V. Any reflection in `a` then lands in s = r^T a as a
   * negative eigenvalue (for the smallest singular value). */
  double c2[3];
  cross3(u[0], u[1], c2);
  double sgn = df_det3(v) < 0 ? -1.0 : 1.0;
  for (int i = 0; i < 3; ++i) u[2][i] = sgn * c2[i];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r[i * 3 + j] = u[0][i] * v[j * 3 + 0] + u[1][i] * v[j * 3 + 1] + u[2][i] * v[j * 3 + 2];
  /* A reflection sits on the smallest singular value's direction. When that
   * value is repeated (a mirror matrix has three equal ones) any unit n in
   * the tied subspace E serves, and the eigen-solver's basis picks one at
   * random: a mirror in x came out as a turn of 180 degrees about y. Take
   * the n that brings r closest to the identity (largest trace), the n in
   * E minimising n^T a n; a pure mirror then gives r = I, s = a. */
  if (df_det3(a) < 0 && rank == 2) {
    double sig[3];
    for (int c = 0; c < 3; ++c) sig[c] = sqrt(fmax(lam[c], 0.0));
    int first = 2;
    while (first > 0 && sig[first - 1] - sig[2] <= 1e-6 * sig[0]) --first;
    if (first < 2 && sig[2] > 1e-9 * sig[0]) {
      /* m = B^T sym(a) B over E's basis B (columns first..2 of v), padded
       * with a large diagonal so its smallest eigenvector stays in E */
      double m[9] = {0}, big = 1.0;
      for (int i = 0; i < 9; ++i) big += fabs(a[i]);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          if (i < first || j < first) {
            m[3 * i + j] = i == j ? big : 0.0;
            continue;
          }
          double acc = 0;
          for (int p = 0; p < 3; ++p)
            for (int q = 0; q < 3; ++q) acc += v[3 * p + i] * 0.5 * (a[3 * p + q] + a[3 * q + p]) * v[3 * q + j];
          m[3 * i + j] = acc;
        }
      double ml[3], mv[9], n[3] = {0, 0, 0};
      df_sym3_eigen(m, ml, mv);
      for (int i = first; i < 3; ++i)
        for (int p = 0; p < 3; ++p) n[p] += mv[3 * i + 2] * v[3 * p + i];
      double nn = norm3(n);
      for (int p = 0; p < 3; ++p) n[p] /= nn;
      /* r_n = a s_n^-1, s_n^-1 = sum_{c<first} v_c v_c^T / sig_c + (P_E - 2 n n^T) / sig_2:
       * orthogonal up to the tie's width, then made exact by its own polar
       * decomposition (det > 0 there, so no recursion into this branch) */
      double inv[9];
      for (int p = 0; p < 3; ++p)
        for (int q = 0; q < 3; ++q) {
          double acc = -2.0 * n[p] * n[q] / sig[2];
          for (int c = 0; c < 3; ++c) acc += v[3 * p + c] * v[3 * q + c] / (c < first ? sig[c] : sig[2]);
          inv[3 * p + q] = acc;
        }
      double rn[9], rs[9];
      for (int p = 0; p < 3; ++p)
        for (int q = 0; q < 3; ++q) rn[3 * p + q] = a[3 * p] * inv[q] + a[3 * p + 1] * inv[3 + q] + a[3 * p + 2] * inv[6 + q];
      if (df_det3(rn) > 0) {
        df_polar3(rn, r, rs);
      }
    }
  }
  /* s = r^T a: symmetric up to round-off, and r s reproduces a exactly
   * (no symmetrisation, which would break that). */
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) s[i * 3 + j] = r[0 * 3 + i] * a[0 * 3 + j] + r[1 * 3 + i] * a[1 * 3 + j] + r[2 * 3 + i] * a[2 * 3 + j];
}

void df_quat_from_mat3(const double m[9], double q[4]) {
  double tr = m[0] + m[4] + m[8];
  if (tr > 0) {
    double s = sqrt(tr + 1.0) * 2.0;
    q[3] = 0.25 * s;
    q[0] = (m[7] - m[5]) / s;
    q[1] = (m[2] - m[6]) / s;
    q[2] = (m[3] - m[1]) / s;
  } else if (m[0] > m[4] && m[0] > m[8]) {
    double s = sqrt(1.0 + m[0] - m[4] - m[8]) * 2.0;
    q[3] = (m[7] - m[5]) / s;
    q[0] = 0.25 * s;
    q[1] = (m[1] + m[3]) / s;
    q[2] = (m[2] + m[6]) / s;
  } else if (m[4] > m[8]) {
    double s = sqrt(1.0 + m[4] - m[0] - m[8]) * 2.0;
    q[3] = (m[2] - m[6]) / s;
    q[0] = (m[1] + m[3]) / s;
    q[1] = 0.25 * s;
    q[2] = (m[5] + m[7]) / s;
  } else {
    double s = sqrt(1.0 + m[8] - m[0] - m[4]) * 2.0;
    q[3] = (m[3] - m[1]) / s;
    q[0] = (m[2] + m[6]) / s;
    q[1] = (m[5] + m[7]) / s;
    q[2] = 0.25 * s;
  }
  double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  double sg = q[3] < 0 ? -1.0 : 1.0;
  for (int i = 0; i < 4; ++i) q[i] *= sg / n;
}

void df_quat_mul(const double a[4], const double b[4], double o[4]) {
  double x = a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1];
  double y = a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0];
  double z = a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3];
  double w = a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2];
  o[0] = x, o[1] = y, o[2] = z, o[3] = w;
}

void df_dq_from_rigid(const double r[9], const double t[3], double dq[8]) {
  df_quat_from_mat3(r, dq);
  double tq[4] = {t[0], t[1], t[2], 0.0}, d[4];
  df_quat_mul(tq, dq, d);
  for (int i = 0; i < 4; ++i) dq[4 + i] = 0.5 * d[i];
}

void df_dq_mul(const double a[8], const double b[8], double o[8]) {
  /* (ar + e ad)(br + e bd) = ar br + e (ar bd + ad br) */
  double rr[4], rd[4], dr[4];
  df_quat_mul(a, b, rr);
  df_quat_mul(a, b + 4, rd);
  df_quat_mul(a + 4, b, dr);
  for (int i = 0; i < 4; ++i) {
    o[i] = rr[i];
    o[4 + i] = rd[i] + dr[i];
  }
}

void df_affine_split(const float m[12], double a[9], double t[3]) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) a[i * 3 + j] = m[i * 4 + j];
    t[i] = m[i * 4 + 3];
  }
}

int df_has_scale_or_shear(const double a[9], double tol) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double d = a[0 * 3 + i] * a[0 * 3 + j] + a[1 * 3 + i] * a[1 * 3 + j] + a[2 * 3 + i] * a[2 * 3 + j];
      if (fabs(d - (i == j ? 1.0 : 0.0)) > tol) return 1;
    }
  return 0;
}
