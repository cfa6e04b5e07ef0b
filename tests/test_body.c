/* SMPL-style bodies: beta = theta = 0 gives the template; shape alone is
 * T0 + S beta with joints W_reg (T0 + S beta); a root rotation with a
 * translation moves the body rigidly; bending one joint of a model without
 * pose correctives rotates the vertices bound only to it about the joint;
 * the batched kernel equals the reference and single evaluations; the file
 * format round-trips and rejects wrong versions, truncation and garbage. */
#include "test_util.h"
#include "support/fixtures.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>


static df_body *synthetic(df_context *ctx, uint32_t rings, uint32_t segs, int no_pose) {
  df_body_synthetic_options o = {rings, segs, 10, no_pose};
  df_body *b = NULL;
  assert_int_equal(df_body_synthetic(ctx, &o, &b), DF_OK);
  return b;
}

static double max_diff(const float *a, const float *b, size_t n) {
  double e = 0;
  for (size_t i = 0; i < n; ++i) e = tu_max(e, fabs((double)a[i] - b[i]));
  return e;
}

static void test_structure_and_rest(void **state) {
  (void)state;
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int c = 0; c < 2; ++c) {
    df_body *b = synthetic(ctxs[c], 16, 16, 0);
    df_body_info in;
    assert_int_equal(df_body_get_info(b, &in), DF_OK);
    assert_int_equal(in.joint_count, 24);
    assert_int_equal(in.pose_count, 207);
    assert_int_equal(in.vertex_count, 28 * 16 * 16);
    float *p = tu_poisoned(3 * in.vertex_count), *jt = tu_poisoned(72);
    df_fixture_body_batch prm = {1, NULL, NULL, NULL, p, jt, DF_SKIN_LBS};
    assert_int_equal(df_fixture_body_run(b, &prm), DF_OK);
    double e = max_diff(p, in.template_positions, 3 * in.vertex_count);
    if (!(e < 1e-6)) fail_msg("backend %d: beta = theta = 0 is %.3g from the template", c, e);
    /* the regressed rest joints are SMPL-like: the pelvis at 0.95 m, the head above the neck */
    assert_true(fabs(jt[1] - 0.95f) < 1e-5 && jt[3 * 15 + 1] > jt[3 * 12 + 1]);
    df_body_destroy(b);
    free(p), free(jt);
  }
}

/* T0 + S beta computed here from the model's own arrays (a model built
 * through df_body_create from arrays this test owns). */
static void test_shape_only_and_rigid_root(void **state) {
  (void)state;
  const uint32_t V = 60, J = 3, S = 2, K = 2;
  int32_t parents[3] = {-1, 0, 1};
  float *T0 = malloc(12 * V), *Sd = malloc(12 * V * S), *Pd = calloc(3 * V * 9 * (J - 1), 4), *reg = calloc(V * J, 4),
        *w = malloc(4 * V * K);
  uint16_t *jn = malloc(2 * V * K);
  for (uint32_t v = 0; v < V; ++v) {
    for (int k = 0; k < 3; ++k) T0[3 * v + k] = (float)tu_uniform(-1, 1);
    for (uint32_t s = 0; s < S; ++s)
      for (int k = 0; k < 3; ++k) Sd[3 * V * s + 3 * v + k] = (float)tu_uniform(-0.1, 0.1);
    for (int k = 0; k < 9 * 2 * 3; ++k) Pd[(size_t)k * V + v] = (float)tu_uniform(-0.05, 0.05);
    reg[(v % J) * V + v] = 1.0f / 20; /* joint j: the mean of vertices v = j mod 3 */
    jn[K * v] = (uint16_t)(v % J), jn[K * v + 1] = (uint16_t)((v + 1) % J);
    w[K * v] = 0.7f, w[K * v + 1] = 0.3f;
  }
  df_body_desc d = {V, J, S, 0, K, parents, T0, NULL, Sd, Pd, reg, jn, w};
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int c = 0; c < 2; ++c) {
    df_body *b;
    assert_int_equal(df_body_create(ctxs[c], &d, &b), DF_OK);
    float beta[2] = {0.8f, -1.3f}, p[180], jt[9];
    df_fixture_body_batch prm = {1, beta, NULL, NULL, p, jt, DF_SKIN_LBS};
    assert_int_equal(df_fixture_body_run(b, &prm), DF_OK);
    double e = 0, ej = 0;
    double want_j[9] = {0};
    for (uint32_t v = 0; v < V; ++v)
      for (int k = 0; k < 3; ++k) {
        double x = T0[3 * v + k] + beta[0] * Sd[3 * v + k] + beta[1] * Sd[3 * V + 3 * v + k];
        e = tu_max(e, fabs(p[3 * v + k] - x));
        want_j[3 * (v % J) + k] += x / 20;
      }
    for (int k = 0; k < 9; ++k) ej = tu_max(ej, fabs(jt[k] - want_j[k]));
    if (!(e < 1e-5) || !(ej < 1e-5)) fail_msg("backend %d: shape-only vertices off by %.3g, joints by %.3g", c, e, ej);
    /* root rotation + translation: the shaped body moved rigidly about joint 0 */
    float pose[9] = {0.3f, -0.5f, 0.9f, 0, 0, 0, 0, 0, 0}, tr[3] = {1, 2, -3}, q[180];
    df_fixture_body_batch rot = {1, beta, pose, tr, q, NULL, DF_SKIN_LBS};
    assert_int_equal(df_fixture_body_run(b, &rot), DF_OK);
    double th = sqrt(0.09 + 0.25 + 0.81), ax[3] = {0.3 / th, -0.5 / th, 0.9 / th}, cs = cos(th), sn = sin(th);
    e = 0;
    for (uint32_t v = 0; v < V; ++v) {
      double x[3], o[3];
      for (int k = 0; k < 3; ++k) x[k] = p[3 * v + k] - want_j[k];
      double dt = ax[0] * x[0] + ax[1] * x[1] + ax[2] * x[2];
      double cr[3] = {ax[1] * x[2] - ax[2] * x[1], ax[2] * x[0] - ax[0] * x[2], ax[0] * x[1] - ax[1] * x[0]};
      for (int k = 0; k < 3; ++k) o[k] = x[k] * cs + cr[k] * sn + ax[k] * dt * (1 - cs) + want_j[k] + tr[k];
      for (int k = 0; k < 3; ++k) e = tu_max(e, fabs(q[3 * v + k] - o[k]));
    }
    if (!(e < 2e-5)) fail_msg("backend %d: a root rotation is not rigid: %.3g", c, e);
    df_body_destroy(b);
  }
  free(T0), free(Sd), free(Pd), free(reg), free(w), free(jn);
}

/* Elbow (joint 18) bent by 90 degrees about z, no pose correctives: the
 * vertices bound only to the elbow rotate about the elbow's joint. */
static void test_joint_bend(void **state) {
  (void)state;
  df_body *b = synthetic(tu_cl_ctx, 16, 12, 1);
  df_body_info in;
  df_body_get_info(b, &in);
  const size_t V = in.vertex_count;
  float pose[72] = {0}, *p = malloc(12 * V), jt[72], rest_j[72];
  df_fixture_body_batch rest = {1, NULL, NULL, NULL, p, rest_j, DF_SKIN_LBS};
  assert_int_equal(df_fixture_body_run(b, &rest), DF_OK);
  pose[3 * 18 + 2] = (float)(M_PI / 2);
  df_fixture_body_batch prm = {1, NULL, pose, NULL, p, jt, DF_SKIN_LBS};
  assert_int_equal(df_fixture_body_run(b, &prm), DF_OK);
  /* the forearm tube is bone 18 -> 20, the tube after bones 1..17: tube index 19 */
  const size_t per = 16 * 12, t = 19;
  const float *x0 = in.template_positions;
  const float *e = rest_j + 3 * 18;
  size_t checked = 0;
  for (size_t v = t * per + 5 * 12; v < t * per + 11 * 12; ++v, ++checked) { /* rings 5..10: weight 1 on joint 18 */
    double dx = x0[3 * v] - e[0], dy = x0[3 * v + 1] - e[1];
    double want[3] = {e[0] - dy, e[1] + dx, x0[3 * v + 2]};
    for (int k = 0; k < 3; ++k)
      if (!(fabs(p[3 * v + k] - want[k]) < 1e-5)) fail_msg("vertex %zu [%d]: %g, want %g", v, k, p[3 * v + k], want[k]);
  }
  assert_true(checked == 72);
  /* the wrist joint moved to elbow + R (wrist - elbow) */
  assert_true(fabs(jt[3 * 20] - e[0]) < 1e-5 && fabs(jt[3 * 20 + 1] - (e[1] + (rest_j[3 * 20] - e[0]))) < 1e-5);
  df_body_destroy(b);
  free(p);
}

static void test_batch_vs_reference(void **state) {
  (void)state;
  const uint32_t rings = tu_small() ? 3 : 16, segs = tu_small() ? 4 : 16;
  df_body *bc = synthetic(tu_cl_ctx, rings, segs, 0), *br = synthetic(tu_ref_ctx, rings, segs, 0);
  df_body_info in;
  df_body_get_info(bc, &in);
  const size_t V = in.vertex_count, B = tu_small() ? 9 : 21;
  float *beta = malloc(4 * 10 * B), *pose = malloc(4 * 72 * B), *tr = malloc(12 * B);
  for (size_t i = 0; i < 10 * B; ++i) beta[i] = (float)tu_uniform(-2, 2);
  for (size_t i = 0; i < 72 * B; ++i) pose[i] = (float)tu_uniform(-0.8, 0.8);
  for (size_t i = 0; i < 3 * B; ++i) tr[i] = (float)tu_uniform(-1, 1);
  float *p1 = tu_poisoned(3 * V * B), *p2 = tu_poisoned(3 * V * B), *one = tu_poisoned(3 * V);
  df_fixture_body_batch a = {B, beta, pose, tr, p1, NULL, DF_SKIN_LBS}, r = {B, beta, pose, tr, p2, NULL, DF_SKIN_LBS};
  assert_int_equal(df_fixture_body_run(bc, &a), DF_OK);
  assert_int_equal(df_fixture_body_run(br, &r), DF_OK);
  double e = max_diff(p1, p2, 3 * V * B);
  if (!(e < 2e-5)) fail_msg("batched kernel vs reference: %.3g", e);
  for (size_t i = 0; i < B; i += 4) {
    df_fixture_body_batch s = {1, beta + 10 * i, pose + 72 * i, tr + 3 * i, one, NULL, DF_SKIN_LBS};
    assert_int_equal(df_fixture_body_run(bc, &s), DF_OK);
    assert_memory_equal(one, p1 + 3 * V * i, 12 * V);
  }
  /* DQS path (blend, then DQS): finite, and equal to LBS for a rest pose */
  df_fixture_body_batch dq = {B, beta, pose, tr, p2, NULL, DF_SKIN_DQS};
  assert_int_equal(df_fixture_body_run(bc, &dq), DF_OK);
  for (size_t i = 0; i < 3 * V * B; ++i) assert_true(isfinite(p2[i]));
  df_fixture_body_batch dq0 = {1, beta, NULL, NULL, one, NULL, DF_SKIN_DQS}, lb0 = {1, beta, NULL, NULL, p1, NULL, DF_SKIN_LBS};
  assert_int_equal(df_fixture_body_run(bc, &dq0), DF_OK);
  assert_int_equal(df_fixture_body_run(bc, &lb0), DF_OK);
  assert_true(max_diff(one, p1, 3 * V) < 1e-5);
  df_body_destroy(bc), df_body_destroy(br);
  free(beta), free(pose), free(tr), free(p1), free(p2), free(one);
}

static void test_file_format(void **state) {
  (void)state;
  df_body *b = synthetic(tu_ref_ctx, 4, 5, 0), *c = NULL;
  char path[] = "/tmp/df_test_body_XXXXXX.dfbody";
  int fd = mkstemps(path, 7);
  assert_true(fd >= 0);
  close(fd);
  assert_int_equal(df_body_write(b, path), DF_OK);
  assert_int_equal(df_body_read(tu_cl_ctx, path, &c), DF_OK);
  df_body_info ib, ic;
  df_body_get_info(b, &ib), df_body_get_info(c, &ic);
  assert_int_equal(ib.vertex_count, ic.vertex_count);
  float beta[10] = {1, -1, 0.5f}, pose[72] = {0.1f, 0.2f, 0.3f, 0.4f}, *p = malloc(12 * ib.vertex_count),
        *q = malloc(12 * ib.vertex_count);
  pose[40] = 0.7f;
  df_fixture_body_batch pb = {1, beta, pose, NULL, p, NULL, DF_SKIN_LBS}, pc = {1, beta, pose, NULL, q, NULL, DF_SKIN_LBS};
  assert_int_equal(df_fixture_body_run(b, &pb), DF_OK);
  assert_int_equal(df_fixture_body_run(c, &pc), DF_OK);
  assert_true(max_diff(p, q, 3 * ib.vertex_count) < 1e-5);
  df_body_destroy(c);
  /* damaged copies */
  FILE *f = fopen(path, "rb");
  fseek(f, 0, SEEK_END);
  long size = ftell(f);
  fseek(f, 0, SEEK_SET);
  unsigned char *data = malloc((size_t)size);
  assert_int_equal(fread(data, 1, (size_t)size, f), (size_t)size);
  fclose(f);
  struct {
    long len;
    int byte;
    unsigned char value;
    const char *message;
  } cases[] = {
      {size - 1, -1, 0, "truncated or padded"},
      {200, -1, 0, "truncated or padded"},
      {40, -1, 0, "truncated or bad header"},
      {10, -1, 0, "truncated or bad header"},
      {size, 8, 2, "version 2; this build reads version 1"},
      {size, 0, 'X', "no DFBODY magic"},
      {size, 21, 1, "out of range"},          /* 257 joints */
      {size, 64, 5, "parents[0] = -251"}, /* the root's parent */
  };
  char bad[sizeof path + 8];
  snprintf(bad, sizeof bad, "%s.bad", path);
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
    unsigned char *copy = malloc((size_t)size);
    memcpy(copy, data, (size_t)size);
    if (cases[k].byte >= 0) copy[cases[k].byte] = cases[k].value;
    f = fopen(bad, "wb");
    fwrite(copy, 1, (size_t)cases[k].len, f);
    fclose(f);
    free(copy);
    df_status st = df_body_read(tu_ref_ctx, bad, &c);
    assert_true(st == DF_ERR_IO || st == DF_ERR_INVALID_ARGUMENT);
    assert_null(c);
    if (!strstr(df_last_error(tu_ref_ctx), cases[k].message))
      fail_msg("case %zu: message '%s' lacks '%s'", k, df_last_error(tu_ref_ctx), cases[k].message);
  }
  /* a NaN in the template */
  unsigned char *copy = malloc((size_t)size);
  memcpy(copy, data, (size_t)size);
  float nan = NAN;
  memcpy(copy + 64 + 4 * 24 + 4, &nan, 4);
  f = fopen(bad, "wb");
  fwrite(copy, 1, (size_t)size, f);
  fclose(f);
  assert_int_equal(df_body_read(tu_ref_ctx, bad, &c), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "template[1]"));
  free(copy);
  remove(bad), remove(path);
  free(data), free(p), free(q);
  df_body_destroy(b);
}

static void test_bad_params(void **state) {
  (void)state;
  df_body *b = synthetic(tu_cl_ctx, 3, 4, 0);
  df_body_info in;
  df_body_get_info(b, &in);
  float pose[72] = {0}, *p = tu_poisoned(3 * in.vertex_count);
  pose[50] = NAN;
  df_fixture_body_batch prm = {1, NULL, pose, NULL, p, NULL, DF_SKIN_LBS};
  assert_int_equal(df_fixture_body_run(b, &prm), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(tu_cl_ctx), "pose of joint 16"));
  assert_true(isnan(p[0]));
  prm.count = 0;
  assert_int_equal(df_fixture_body_run(b, &prm), DF_ERR_INVALID_ARGUMENT);
  int32_t parents[2] = {-1, 1};
  float t0[3] = {0}, reg[2] = {1, 1}, w[1] = {1};
  uint16_t j[1] = {0};
  df_body_desc d = {1, 2, 0, 0, 1, parents, t0, NULL, NULL, t0, reg, j, w};
  df_body *c = NULL;
  assert_int_equal(df_body_create(tu_ref_ctx, &d, &c), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "parents[1] = 1"));
  df_body_destroy(b);
  free(p);
}

int main(void) {
  setenv("DF_POISON", "1", 1);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_structure_and_rest), cmocka_unit_test(test_shape_only_and_rigid_root),
      cmocka_unit_test(test_joint_bend),         cmocka_unit_test(test_batch_vs_reference),
      cmocka_unit_test(test_file_format),        cmocka_unit_test(test_bad_params),
  };
  return TU_RUN_GROUP("body", tests, tu_setup_both, tu_teardown_both);
}
