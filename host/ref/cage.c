/* Reference cage coordinates (ref/cage.h). Written for clarity. */
#include "cage.h"

#include <math.h>
#include <string.h>

#define EPS2 1e-12 /* 2D: relative tolerance of "at a vertex" and "on an edge" */

static void normalize_weights(double *w, size_t n) {
  double s = 0;
  for (size_t i = 0; i < n; ++i) s += w[i];
  for (size_t i = 0; i < n; ++i) w[i] /= s;
}

/* At a vertex: the Lagrange weights; on an edge (between its ends): the
 * linear interpolation of the edge. 1 when x is there. */
static int on_boundary2(const double *v, size_t n, const double x[2], double *w) {
  double scale = 0;
  for (size_t i = 0; i < n; ++i) scale = fmax(scale, fmax(fabs(v[2 * i] - x[0]), fabs(v[2 * i + 1] - x[1])));
  memset(w, 0, sizeof(double) * n);
  for (size_t i = 0; i < n; ++i) {
    const double dx = v[2 * i] - x[0], dy = v[2 * i + 1] - x[1];
    if (sqrt(dx * dx + dy * dy) <= EPS2 * scale) return w[i] = 1, 1;
  }
  for (size_t i = 0; i < n; ++i) {
    const size_t j = (i + 1) % n;
    const double ax = v[2 * i] - x[0], ay = v[2 * i + 1] - x[1], bx = v[2 * j] - x[0], by = v[2 * j + 1] - x[1];
    const double ra = sqrt(ax * ax + ay * ay), rb = sqrt(bx * bx + by * by);
    const double det = ax * by - ay * bx, dot = ax * bx + ay * by;
    if (fabs(det) <= EPS2 * ra * rb && dot < 0) { /* between the ends, on the segment */
      w[i] = rb / (ra + rb), w[j] = ra / (ra + rb);
      return 1;
    }
  }
  return 0;
}

int df_ref_cage2_family(const double *v, size_t n, const double x[2], int p, double *w) {
  if (on_boundary2(v, n, x, w)) return 0;
  for (size_t i = 0; i < n; ++i) {
    const size_t h = (i + n - 1) % n, j = (i + 1) % n;
    const double sh[2] = {v[2 * h] - x[0], v[2 * h + 1] - x[1]}, si[2] = {v[2 * i] - x[0], v[2 * i + 1] - x[1]},
                 sj[2] = {v[2 * j] - x[0], v[2 * j + 1] - x[1]};
    const double Ah = 0.5 * (sh[0] * si[1] - sh[1] * si[0]), Ai = 0.5 * (si[0] * sj[1] - si[1] * sj[0]),
                 B = 0.5 * (sh[0] * sj[1] - sh[1] * sj[0]);
    const double rh = hypot(sh[0], sh[1]), ri = hypot(si[0], si[1]), rj = hypot(sj[0], sj[1]);
    w[i] = (pow(rj, p) * Ah - pow(ri, p) * B + pow(rh, p) * Ai) / (Ah * Ai);
  }
  double s = 0;
  for (size_t i = 0; i < n; ++i) s += w[i];
  if (!(fabs(s) > 0) || !isfinite(s)) return -1;
  normalize_weights(w, n);
  return 0;
}

void df_ref_cage2_mvc(const double *v, size_t n, const double x[2], double *w) {
  if (on_boundary2(v, n, x, w)) return;
  /* tan(alpha_i / 2) = det(s_i, s_i+1) / (r_i r_i+1 + s_i . s_i+1): signed,
   * so it holds outside and in concave polygons, and 0 (not 0/0) where x is
   * on an edge's line beyond its ends */
  double tan_half[4096]; /* df_cage_create caps cages at DF_CAGE_MAX_VERTICES = 4096 */
  if (n > 4096) return;
  for (size_t i = 0; i < n; ++i) {
    const size_t j = (i + 1) % n;
    const double ax = v[2 * i] - x[0], ay = v[2 * i + 1] - x[1], bx = v[2 * j] - x[0], by = v[2 * j + 1] - x[1];
    tan_half[i] = (ax * by - ay * bx) / (hypot(ax, ay) * hypot(bx, by) + ax * bx + ay * by);
  }
  for (size_t i = 0; i < n; ++i)
    w[i] = (tan_half[(i + n - 1) % n] + tan_half[i]) / hypot(v[2 * i] - x[0], v[2 * i + 1] - x[1]);
  normalize_weights(w, n);
}

void df_ref_cage2_barycentric(const double *v, const double x[2], double w[3]) {
  const double area = (v[2] - v[0]) * (v[5] - v[1]) - (v[3] - v[1]) * (v[4] - v[0]);
  for (int i = 0; i < 3; ++i) {
    const double *a = v + 2 * ((i + 1) % 3), *b = v + 2 * ((i + 2) % 3);
    w[i] = ((a[0] - x[0]) * (b[1] - x[1]) - (a[1] - x[1]) * (b[0] - x[0])) / area;
  }
}

static double det3(const double a[3], const double b[3], const double c[3]) {
  return a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
}

void df_ref_cage3_barycentric(const double *v, const double x[3], double w[4]) {
  double e[3][3];
  for (int k = 0; k < 3; ++k)
    for (int c = 0; c < 3; ++c) e[k][c] = v[3 * (k + 1) + c] - v[c];
  const double vol = det3(e[0], e[1], e[2]);
  const double d[3] = {x[0] - v[0], x[1] - v[1], x[2] - v[2]};
  w[1] = det3(d, e[1], e[2]) / vol, w[2] = det3(e[0], d, e[2]) / vol, w[3] = det3(e[0], e[1], d) / vol;
  w[0] = 1 - w[1] - w[2] - w[3];
}

int df_ref_cage3_mvc(const double *v, size_t nv, const uint32_t *tris, size_t nt, const double x[3], double eps,
                     double *w) {
  memset(w, 0, sizeof(double) * nv);
  /* at a vertex: Lagrange */
  double scale = 0;
  for (size_t j = 0; j < nv; ++j)
    for (int c = 0; c < 3; ++c) scale = fmax(scale, fabs(v[3 * j + c] - x[c]));
  for (size_t j = 0; j < nv; ++j) {
    const double dx = v[3 * j] - x[0], dy = v[3 * j + 1] - x[1], dz = v[3 * j + 2] - x[2];
    if (sqrt(dx * dx + dy * dy + dz * dz) <= eps * scale) return w[j] = 1, 0;
  }
  for (size_t f = 0; f < nt; ++f) {
    const uint32_t *t = tris + 3 * f;
    double d[3], u[3][3];
    for (int i = 0; i < 3; ++i) {
      const double *p = v + 3 * (size_t)t[i];
      const double s[3] = {p[0] - x[0], p[1] - x[1], p[2] - x[2]};
      d[i] = sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
      for (int c = 0; c < 3; ++c) u[i][c] = s[c] / d[i];
    }
    double theta[3], h = 0;
    for (int i = 0; i < 3; ++i) {
      const double *a = u[(i + 1) % 3], *b = u[(i + 2) % 3];
      const double l =
          sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
      theta[i] = 2 * asin(fmin(1, l / 2));
      h += theta[i] / 2;
    }
    if (M_PI - h < eps) { /* x on this face: its 2D barycentric coordinates */
      memset(w, 0, sizeof(double) * nv);
      for (int i = 0; i < 3; ++i) w[t[i]] = sin(theta[i]) * d[(i + 2) % 3] * d[(i + 1) % 3];
      double s = 0;
      for (int i = 0; i < 3; ++i) s += w[t[i]];
      for (int i = 0; i < 3; ++i) w[t[i]] /= s;
      return 0;
    }
    const double sgn = det3(u[0], u[1], u[2]) < 0 ? -1 : 1;
    double c[3], s[3];
    int skip = 0;
    for (int i = 0; i < 3; ++i) {
      c[i] = 2 * sin(h) * sin(h - theta[i]) / (sin(theta[(i + 1) % 3]) * sin(theta[(i + 2) % 3])) - 1;
      s[i] = sgn * sqrt(fmax(0, 1 - c[i] * c[i]));
      skip |= fabs(s[i]) <= eps;
    }
    if (skip) continue; /* x in the face's plane, outside it: no contribution */
    for (int i = 0; i < 3; ++i) {
      const int a = (i + 1) % 3, b = (i + 2) % 3;
      w[t[i]] += (theta[i] - c[a] * theta[b] - c[b] * theta[a]) / (d[i] * sin(theta[a]) * s[b]);
    }
  }
  double sum = 0;
  for (size_t j = 0; j < nv; ++j) sum += w[j];
  if (!(fabs(sum) > 0) || !isfinite(sum)) return -1;
  normalize_weights(w, nv);
  return 0;
}

static void sub3(const double *a, const double *b, double *o) {
  o[0] = a[0] - b[0], o[1] = a[1] - b[1], o[2] = a[2] - b[2];
}
static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void cross3(const double *a, const double *b, double *o) {
  o[0] = a[1] * b[2] - a[2] * b[1], o[1] = a[2] * b[0] - a[0] * b[2], o[2] = a[0] * b[1] - a[1] * b[0];
}
static double norm3(const double *a) { return sqrt(dot3(a, a)); }

/* The signed solid angle of the triangle (a, b, c) seen from the origin
 * (Van Oosterom & Strackee 1983). */
static double solid_angle(const double *a, const double *b, const double *c) {
  double bc[3];
  cross3(b, c, bc);
  const double la = norm3(a), lb = norm3(b), lc = norm3(c);
  return 2 * atan2(dot3(a, bc), la * lb * lc + dot3(a, b) * lc + dot3(a, c) * lb + dot3(b, c) * la);
}

/* Green coordinates are the boundary integrals of Green's third identity
 * with piecewise linear x on the cage: for face t (outward unit normal n,
 * q_l = v_l - x, h = q_0 . n, r = |xi - x|)
 *   psi_t = int_t 1 / (4 pi r),   phi_i += int_t Gamma_i h / (4 pi r^3),
 * Gamma_i the face's hat functions. Lipman et al. evaluate them with
 * their GCTriInt; here they are in closed form (as boundary element codes
 * do): int_t h / r^3 = Omega (the solid angle), and with the edges' outward
 * in-plane unit normals m_e and l_e = log((r_a + r_b + L) / (r_a + r_b - L))
 * (the integral of 1 / r along edge e),
 *   int_t 1 / r = sum_e (m_e . q_a) l_e - h Omega,
 *   int_t (xi - x) h / r^3 = h (Omega n - sum_e m_e l_e);
 * phi_i is that vector's coordinate along q_i in the basis (q_0, q_1, q_2).
 * A transcription of the paper's per-face algorithm gave sum phi = -2 on
 * a cube; these give 1 and reproduce x exactly (tests/test_cage.c). */
void df_ref_cage3_green(const double *v, size_t nv, const uint32_t *tris, size_t nt, const double x[3], double *phi,
                        double *psi) {
  memset(phi, 0, sizeof(double) * nv);
  for (size_t j = 0; j < nt; ++j) {
    double q[3][3], n[3], e1[3], e2[3], r[3];
    for (int l = 0; l < 3; ++l) sub3(v + 3 * (size_t)tris[3 * j + l], x, q[l]), r[l] = norm3(q[l]);
    sub3(q[1], q[0], e1), sub3(q[2], q[0], e2), cross3(e1, e2, n);
    const double nn = norm3(n);
    for (int k = 0; k < 3; ++k) n[k] /= nn;
    const double h = dot3(q[0], n), omega = solid_angle(q[0], q[1], q[2]);
    double edge_sum[3] = {0, 0, 0}, scalar = 0;
    for (int l = 0; l < 3; ++l) {
      const int k = (l + 1) % 3;
      double e[3], m[3];
      sub3(q[k], q[l], e), cross3(e, n, m);
      const double L = norm3(e), ml = norm3(m);
      const double le = log((r[l] + r[k] + L) / (r[l] + r[k] - L));
      for (int c = 0; c < 3; ++c) edge_sum[c] += m[c] / ml * le;
      scalar += dot3(m, q[l]) / ml * le;
    }
    psi[j] = (scalar - h * omega) / (4 * M_PI);
    double hw[3];
    for (int c = 0; c < 3; ++c) hw[c] = h / (4 * M_PI) * (omega * n[c] - edge_sum[c]);
    if (h == 0) continue; /* x in the face's plane: no double-layer part */
    for (int l = 0; l < 3; ++l) {
      double N[3];
      cross3(q[(l + 1) % 3], q[(l + 2) % 3], N);
      phi[tris[3 * j + l]] += dot3(N, hw) / dot3(N, q[l]);
    }
  }
}

double df_ref_cage3_winding(const double *v, const uint32_t *tris, size_t nt, const double x[3]) {
  double total = 0;
  for (size_t j = 0; j < nt; ++j) {
    double a[3], b[3], c[3];
    sub3(v + 3 * (size_t)tris[3 * j], x, a), sub3(v + 3 * (size_t)tris[3 * j + 1], x, b),
        sub3(v + 3 * (size_t)tris[3 * j + 2], x, c);
    total += solid_angle(a, b, c);
  }
  return total / (4 * M_PI);
}
