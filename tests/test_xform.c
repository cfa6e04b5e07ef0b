/* Rigid-transform math of the reference path (host/ref/xform.c). */
#include "test_util.h"

#include "ref/xform.h"

#include <math.h>
#include <string.h>

static void matmul3(const double a[9], const double b[9], double o[9]) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) o[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
}

static void assert_rotation(const double r[9]) {
  double rt[9], p[9];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) rt[3 * i + j] = r[3 * j + i];
  matmul3(rt, r, p);
  for (int i = 0; i < 9; ++i) assert_true(fabs(p[i] - (i % 4 == 0)) < 1e-9);
  assert_true(fabs(df_det3(r) - 1.0) < 1e-9);
}

static void check_polar(const double a[9]) {
  double r[9], s[9], rs[9];
  df_polar3(a, r, s);
  assert_rotation(r);
  matmul3(r, s, rs);
  double scale = 0;
  for (int i = 0; i < 9; ++i) scale = fmax(scale, fabs(a[i]));
  for (int i = 0; i < 9; ++i) assert_true(fabs(rs[i] - a[i]) <= 1e-9 * fmax(scale, 1));
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) assert_true(fabs(s[3 * i + j] - s[3 * j + i]) <= 1e-8 * fmax(scale, 1));
}

static void test_polar_random(void **state) {
  (void)state;
  for (int it = 0; it < 2000; ++it) {
    double a[9];
    for (int i = 0; i < 9; ++i) a[i] = tu_uniform(-3, 3);
    check_polar(a);
  }
}

static void test_polar_special(void **state) {
  (void)state;
  double zero[9] = {0};
  check_polar(zero);
  double mirror[9] = {-1, 0, 0, 0, 1, 0, 0, 0, 1};
  check_polar(mirror);
  double rank1[9] = {1, 2, 3, 2, 4, 6, -1, -2, -3};
  check_polar(rank1);
  double rank2[9] = {1, 0, 0, 0, 2, 0, 0, 0, 0};
  check_polar(rank2);
  double r[9];
  tu_random_rotation(r);
  double rr[9], s[9];
  df_polar3(r, rr, s);
  for (int i = 0; i < 9; ++i) assert_true(fabs(rr[i] - r[i]) < 1e-12 && fabs(s[i] - (i % 4 == 0)) < 1e-12);
}

/* Negative determinants: the reflection stays in s (one negative
 * eigenvalue, on the smallest singular value), r is a proper rotation,
 * and where that singular value is repeated r is the rotation closest to
 * the identity (largest trace): a mirror about any plane gives r = I (a
 * mirror in x gave a 180-degree turn about y). */
static void test_polar_reflections(void **state) {
  (void)state;
  for (int it = 0; it < 500; ++it) {
    double q[9], a[9], r[9], s[9], n[3], nn = 0;
    tu_random_rotation(q);
    for (int i = 0; i < 3; ++i) n[i] = tu_uniform(-1, 1), nn += n[i] * n[i];
    nn = sqrt(nn);
    /* a = q h scale, h = I - 2 n n^T a mirror about a random plane */
    double scale = it % 2 ? 1.0 : tu_uniform(0.1, 10), h[9];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) h[3 * i + j] = scale * ((i == j) - 2 * n[i] * n[j] / (nn * nn));
    matmul3(q, h, a);
    check_polar(a);
    df_polar3(a, r, s);
    /* q h = (q h h') h' for every mirror h': r is the one with the largest
       trace, so at least q's; and s is a scaled mirror (eigenvalues
       scale, scale, -scale) */
    if (r[0] + r[4] + r[8] < q[0] + q[4] + q[8] - 1e-9)
      fail_msg("turned mirror %d: tr r = %.12g below the turn's %.12g", it, r[0] + r[4] + r[8], q[0] + q[4] + q[8]);
    double lam[3], v[9];
    df_sym3_eigen(s, lam, v);
    assert_true(fabs(lam[0] - scale) < 1e-9 * scale && fabs(lam[1] - scale) < 1e-9 * scale &&
                fabs(lam[2] + scale) < 1e-9 * scale);
    /* an untouched mirror: r = I exactly where a identity turn exists */
    df_polar3(h, r, s);
    for (int i = 0; i < 9; ++i) assert_true(fabs(r[i] - (i % 4 == 0)) < 1e-9 && fabs(s[i] - h[i]) < 1e-9 * scale);
    /* distinct singular values: the sign goes to the smallest */
    double d[9] = {2.5, 0, 0, 0, -0.4, 0, 0, 0, 1.25}, qd[9];
    matmul3(q, d, qd);
    check_polar(qd);
    df_polar3(qd, r, s);
    df_sym3_eigen(s, lam, v);
    assert_true(fabs(lam[0] - 2.5) < 1e-9 && fabs(lam[1] - 1.25) < 1e-9 && fabs(lam[2] + 0.4) < 1e-9);
  }
  /* the plain mirror in x: r = I */
  double mirror[9] = {-1, 0, 0, 0, 1, 0, 0, 0, 1}, r[9], s[9];
  df_polar3(mirror, r, s);
  for (int i = 0; i < 9; ++i) assert_true(fabs(r[i] - (i % 4 == 0)) < 1e-12 && fabs(s[i] - mirror[i]) < 1e-12);
}

static void test_eigen(void **state) {
  (void)state;
  for (int it = 0; it < 500; ++it) {
    double q[9], a[9], l[3], v[9];
    tu_random_rotation(q);
    double want[3] = {tu_uniform(-5, 5), tu_uniform(-5, 5), tu_uniform(-5, 5)};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) a[3 * i + j] = q[3 * i] * want[0] * q[3 * j] + q[3 * i + 1] * want[1] * q[3 * j + 1] + q[3 * i + 2] * want[2] * q[3 * j + 2];
    df_sym3_eigen(a, l, v);
    assert_true(l[0] >= l[1] && l[1] >= l[2]);
    for (int c = 0; c < 3; ++c) { /* a v_c = l_c v_c */
      for (int i = 0; i < 3; ++i) {
        double av = a[3 * i] * v[c] + a[3 * i + 1] * v[3 + c] + a[3 * i + 2] * v[6 + c];
        assert_true(fabs(av - l[c] * v[3 * i + c]) < 1e-9);
      }
    }
  }
}

static void test_dual_quaternion_transform(void **state) {
  (void)state;
  for (int it = 0; it < 500; ++it) {
    double r[9], t[3] = {tu_uniform(-5, 5), tu_uniform(-5, 5), tu_uniform(-5, 5)}, dq[8], q[4];
    tu_random_rotation(r);
    df_quat_from_mat3(r, q);
    assert_true(q[3] >= 0);
    assert_true(fabs(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - 1) < 1e-12);
    df_dq_from_rigid(r, t, dq);
    /* unit dual quaternion: real . dual = 0 */
    assert_true(fabs(dq[0] * dq[4] + dq[1] * dq[5] + dq[2] * dq[6] + dq[3] * dq[7]) < 1e-12);
    double x[3] = {tu_uniform(-1, 1), tu_uniform(-1, 1), tu_uniform(-1, 1)};
    double v[8] = {0, 0, 0, 1, x[0], x[1], x[2], 0}, c[8] = {-dq[0], -dq[1], -dq[2], dq[3], dq[4], dq[5], dq[6], -dq[7]};
    double t1[8], t2[8];
    df_dq_mul(dq, v, t1);
    df_dq_mul(t1, c, t2);
    for (int i = 0; i < 3; ++i) {
      double want = r[3 * i] * x[0] + r[3 * i + 1] * x[1] + r[3 * i + 2] * x[2] + t[i];
      assert_true(fabs(t2[4 + i] - want) < 1e-12);
    }
  }
}

static void test_cofactor_is_det_times_inverse_transpose(void **state) {
  (void)state;
  double a[9], c[9];
  for (int i = 0; i < 9; ++i) a[i] = tu_uniform(-2, 2);
  df_cofactor3(a, c);
  /* a^T c = det I */
  double at[9], p[9];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) at[3 * i + j] = a[3 * j + i];
  matmul3(at, c, p);
  double d = df_det3(a);
  for (int i = 0; i < 9; ++i) assert_true(fabs(p[i] - (i % 4 == 0 ? d : 0)) < 1e-12);
}

int main(void) {
  tu_seed_init();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_polar_random),
      cmocka_unit_test(test_polar_special),
      cmocka_unit_test(test_polar_reflections),
      cmocka_unit_test(test_eigen),
      cmocka_unit_test(test_dual_quaternion_transform),
      cmocka_unit_test(test_cofactor_is_det_times_inverse_transpose),
  };
  return TU_RUN_GROUP("xform", tests, NULL, NULL);
}
