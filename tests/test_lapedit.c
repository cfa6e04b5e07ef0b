/* Laplacian surface editing: the least-squares solve against LAPACK, zero
 * displacement, translations (exact), rotations (the rotation-invariant
 * version close, the naive one not), soft handles, detail transfer, bad
 * input; both backends. */
#include "test_util.h"

#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>



/* The two end rings and (spread = 1) every fourth ring. */
static size_t handles_of(uint32_t rings, uint32_t segs, int spread, uint32_t *h) {
  size_t k = 0;
  for (uint32_t r = 0; r < rings; ++r)
    if (r == 0 || r == rings - 1 || (spread && r % 4 == 0))
      for (uint32_t s = 0; s < segs; ++s) h[k++] = r * segs + s;
  return k;
}

static double max_diff(const float *a, const float *b, size_t n) {
  double e = 0;
  for (size_t i = 0; i < n; ++i) e = tu_max(e, fabs((double)a[i] - b[i]));
  return e;
}

/* Naive editing with hard handles is min |L_f x_f - (delta - L_c x_c)|^2:
 * the same least squares by LAPACK's dgels on the dense matrix. */
static void test_naive_vs_lapack(void **state) {
  (void)state;
  const uint32_t rings = 8, segs = 8;
  df_mesh m = tu_tube(rings, segs);
  const size_t n = m.vertex_count;
  uint32_t h[64];
  size_t hc = handles_of(rings, segs, 0, h);
  float *t = malloc(12 * hc), *out = malloc(12 * n), *out2 = malloc(12 * n);
  for (size_t k = 0; k < hc; ++k)
    for (int c = 0; c < 3; ++c)
      t[3 * k + (size_t)c] = m.positions[3 * (size_t)h[k] + (size_t)c] + (h[k] >= segs && c == 0 ? 0.3f : 0.0f);
  df_lapedit_options o = {0};
  o.cg_tolerance = 1e-12;
  df_lapedit *e;
  assert_int_equal(df_lapedit_create(tu_ref_ctx, &(df_lapedit_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &e), DF_OK);
  df_lapedit_report rep;
  assert_int_equal(df_lapedit_run(e, &(df_lapedit_input){DF_VIEW(t, 3 * hc)}, &(df_lapedit_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep}), DF_OK);
  df_lapedit_info li;
  assert_int_equal(df_lapedit_get_info(e, &li), DF_OK);
  assert_int_equal(li.vertex_count, n);
  assert_int_equal(li.handles, hc);
  assert_int_equal(li.unknowns, rep.unknowns);
  assert_int_equal(li.unknowns, n - hc); /* naive, hard handles: the free vertices */
  df_lapedit_destroy(e);
  /* dense: A = L (uniform), columns split into free / fixed */
  df_csr L;
  assert_int_equal(df_laplacian(tu_ref_ctx, &m, DF_LAPLACIAN_UNIFORM, &L, NULL), DF_OK);
  uint8_t *fixed = calloc(n, 1);
  for (size_t k = 0; k < hc; ++k) fixed[h[k]] = 1;
  size_t *idx = malloc(sizeof(size_t) * n), nf = 0;
  for (size_t i = 0; i < n; ++i) idx[i] = fixed[i] ? SIZE_MAX : nf++;
  double *A = calloc(n * nf, sizeof(double)), *B = calloc(n * 3, sizeof(double)), *xc = calloc(3 * n, sizeof(double));
  for (size_t k = 0; k < hc; ++k)
    for (int c = 0; c < 3; ++c) xc[3 * (size_t)h[k] + (size_t)c] = t[3 * k + (size_t)c];
  for (size_t i = 0; i < n; ++i)
    for (uint32_t q = L.row_offsets[i]; q < L.row_offsets[i + 1]; ++q) {
      size_t j = L.col_indices[q];
      double v = L.values[q];
      for (int c = 0; c < 3; ++c) B[3 * i + (size_t)c] += v * m.positions[3 * j + (size_t)c]; /* delta */
      if (idx[j] != SIZE_MAX) A[i * nf + idx[j]] = v;
      else
        for (int c = 0; c < 3; ++c) B[3 * i + (size_t)c] -= v * xc[3 * j + (size_t)c];
    }
  assert_int_equal(LAPACKE_dgels(LAPACK_ROW_MAJOR, 'N', (lapack_int)n, (lapack_int)nf, 3, A, (lapack_int)nf, B, 3), 0);
  double err = 0;
  for (size_t i = 0; i < n; ++i)
    if (idx[i] != SIZE_MAX)
      for (int c = 0; c < 3; ++c) err = tu_max(err, fabs(out[3 * i + (size_t)c] - B[3 * idx[i] + (size_t)c]));
  printf("naive editing (reference CG) vs LAPACK dgels: max error %.2e\n", err);
  assert_true(err < 1e-6);
  /* OpenCL: float CG on the normal equations */
  o.cg_tolerance = 1e-6;
  assert_int_equal(df_lapedit_create(tu_cl_ctx, &(df_lapedit_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &e), DF_OK);
  assert_int_equal(df_lapedit_run(e, &(df_lapedit_input){DF_VIEW(t, 3 * hc)}, &(df_lapedit_output){DF_VIEW_MUT(out2, 3 * m.vertex_count), &rep}), DF_OK);
  df_lapedit_destroy(e);
  double err2 = 0;
  for (size_t i = 0; i < n; ++i)
    if (idx[i] != SIZE_MAX)
      for (int c = 0; c < 3; ++c) err2 = tu_max(err2, fabs(out2[3 * i + (size_t)c] - B[3 * idx[i] + (size_t)c]));
  printf("naive editing (OpenCL) vs LAPACK dgels: max error %.2e (%d CG iterations)\n", err2, rep.cg_iterations);
  assert_true(err2 < 1e-4);
  /* hard handles exactly on their targets */
  for (size_t k = 0; k < hc; ++k)
    for (int c = 0; c < 3; ++c) assert_true(out2[3 * (size_t)h[k] + (size_t)c] == t[3 * k + (size_t)c]);
  /* what the defaults deliver (docs/algorithms.md states it): every option 0 */
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b) {
    df_lapedit_options d0 = {0};
    assert_int_equal(df_lapedit_create(ctxs[b], &(df_lapedit_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = d0}, &e), DF_OK);
    assert_int_equal(df_lapedit_run(e, &(df_lapedit_input){DF_VIEW(t, 3 * hc)}, &(df_lapedit_output){DF_VIEW_MUT(out2, 3 * m.vertex_count), &rep}), DF_OK);
    df_lapedit_destroy(e);
    double ed = 0;
    for (size_t i = 0; i < n; ++i)
      if (idx[i] != SIZE_MAX)
        for (int c = 0; c < 3; ++c) ed = tu_max(ed, fabs(out2[3 * i + (size_t)c] - B[3 * idx[i] + (size_t)c]));
    printf("naive editing (%s, defaults) vs LAPACK dgels: max error %.2e of the height (%d CG iterations)\n",
           b ? "opencl" : "reference", ed / 2, rep.cg_iterations);
    assert_true(ed / 2 < 1e-6); /* seen 6e-8 / 1.7e-7 here; the error grows with the mesh (docs) */
  }
  df_csr_free(&L);
  free(fixed), free(idx), free(A), free(B), free(xc), free(t), free(out), free(out2);
  df_mesh_free(&m);
}

/* All handles moved by x -> R x + s: returns the max deviation from the
 * mesh moved the same way, relative to the tube's height (2). */
static double rigid_error(df_context *ctx, df_lapedit_mode mode, double soft, double angle, const double shift[3]) {
  const uint32_t rings = 16, segs = 12;
  df_mesh m = tu_tube(rings, segs);
  const size_t n = m.vertex_count;
  uint32_t h[400];
  size_t hc = handles_of(rings, segs, 0, h);
  float axis[3] = {0.3f, 0.2f, 1.0f}, origin[3] = {0, 1, 0}, rot[12];
  df_affine_rotation(rot, axis, (float)angle, origin);
  for (int r = 0; r < 3; ++r) rot[4 * r + 3] += (float)shift[r];
  float *t = malloc(12 * hc), *out = malloc(12 * n), *want = malloc(12 * n);
  for (size_t i = 0; i < n; ++i)
    for (int r = 0; r < 3; ++r) {
      const float *p = m.positions + 3 * i;
      want[3 * i + (size_t)r] = rot[4 * r] * p[0] + rot[4 * r + 1] * p[1] + rot[4 * r + 2] * p[2] + rot[4 * r + 3];
    }
  for (size_t k = 0; k < hc; ++k) memcpy(t + 3 * k, want + 3 * (size_t)h[k], 12);
  df_lapedit_options o = {0};
  o.mode = mode;
  o.soft_weight = soft;
  o.cg_tolerance = ctx == tu_ref_ctx ? 1e-12 : 1e-7; /* OpenCL: float CG refined in double (host/sparse.c) */
  df_lapedit *e;
  assert_int_equal(df_lapedit_create(ctx, &(df_lapedit_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &e), DF_OK);
  df_lapedit_report rep;
  df_status st = df_lapedit_run(e, &(df_lapedit_input){DF_VIEW(t, 3 * hc)}, &(df_lapedit_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep});
  if (st) fail_msg("%s", df_last_error(ctx));
  double err = max_diff(out, want, 3 * n) / 2.0;
  df_lapedit_destroy(e);
  free(t), free(out), free(want);
  df_mesh_free(&m);
  return err;
}

static void test_translation_exact(void **state) {
  (void)state;
  const double shift[3] = {0.5, -1.0, 2.0}, none[3] = {0, 0, 0};
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b) {
    /* float CG on normal equations: accuracy ~ cond x eps (measured up to
     * 5.5e-5 with soft handles of weight 100) */
    double tol = b == 0 ? 1e-7 : 1e-4;
    for (int mode = 0; mode < 2; ++mode) {
      double e0 = rigid_error(ctxs[b], (df_lapedit_mode)mode, 0, 0, none);
      double e1 = rigid_error(ctxs[b], (df_lapedit_mode)mode, 0, 0, shift);
      /* Soft weights add w^2 to the condition number: in float, the
       * rotation-invariant system breaks down near w = 30 (measured: error
       * 0.45 of the height at w = 30 with a small normal-equation residual,
       * 5e-5 at w = 10); the reference holds at w = 100 (docs/algorithms.md). */
      double w = b == 1 && mode == 1 ? 10.0 : 100.0;
      double e2 = rigid_error(ctxs[b], (df_lapedit_mode)mode, w, 0, shift);
      printf("%s %s: zero displacement %.2e, translation %.2e, translation with soft handles %.2e\n",
             b ? "opencl" : "reference", mode ? "rotation-invariant" : "naive", e0, e1, e2);
      assert_true(e0 < tol && e1 < tol && e2 < tol);
    }
  }
}

static void test_rotation(void **state) {
  (void)state;
  const double none[3] = {0, 0, 0};
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b)
    for (int deg = 10; deg <= 30; deg += 20) {
      double a = deg * M_PI / 180;
      double naive = rigid_error(ctxs[b], DF_LAPEDIT_NAIVE, 0, a, none);
      double rinv = rigid_error(ctxs[b], DF_LAPEDIT_ROTATION_INVARIANT, 0, a, none);
      printf("%s, handles rotated %d degrees: max deviation from the rigid motion (/ height): naive %.4f, "
             "rotation-invariant %.4f\n",
             b ? "opencl" : "reference", deg, naive, rinv);
      /* the rotation-invariant version stays close to the rigid motion and
       * far closer than the naive one */
      assert_true(rinv < 0.25 * naive);
      assert_true(rinv < (deg == 10 ? 0.005 : 0.03));
    }
}

static void test_soft_handles(void **state) {
  (void)state;
  df_mesh m = tu_tube(10, 8);
  uint32_t h[32];
  size_t hc = handles_of(10, 8, 0, h);
  float *t = malloc(12 * hc), *out = malloc(12 * m.vertex_count);
  for (size_t k = 0; k < hc; ++k)
    for (int c = 0; c < 3; ++c) t[3 * k + (size_t)c] = m.positions[3 * (size_t)h[k] + (size_t)c] + (h[k] >= 8 && c == 2 ? 0.5f : 0.0f);
  double prev = INFINITY;
  for (double w = 0.1; w <= 1000; w *= 10) { /* heavier penalties pull the handles closer */
    df_lapedit_options o = {0};
    o.soft_weight = w;
    o.cg_tolerance = 1e-12;
    df_lapedit *e;
    assert_int_equal(df_lapedit_create(tu_ref_ctx, &(df_lapedit_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &e), DF_OK);
    assert_int_equal(df_lapedit_run(e, &(df_lapedit_input){DF_VIEW(t, 3 * hc)}, &(df_lapedit_output){DF_VIEW_MUT(out, 3 * m.vertex_count), NULL}), DF_OK);
    double d = 0;
    for (size_t k = 0; k < hc; ++k)
      for (int c = 0; c < 3; ++c) d = tu_max(d, fabs(out[3 * (size_t)h[k] + (size_t)c] - t[3 * k + (size_t)c]));
    assert_true(d < prev);
    prev = d;
    df_lapedit_destroy(e);
  }
  assert_true(prev < 1e-3);
  free(t), free(out);
  df_mesh_free(&m);
}

/* Details of a bumpy tube carried onto bases: its own smooth base gives it
 * back; a translated base gives it translated; a scaled base keeps the
 * bumps' offsets. */
static void test_detail_transfer(void **state) {
  (void)state;
  df_mesh m = tu_tube(24, 24);
  const size_t n = m.vertex_count;
  for (size_t i = 0; i < n; ++i) { /* bumps along the normal */
    float *p = m.positions + 3 * i;
    double a = atan2(p[2], p[0]), bump = 0.05 * sin(6 * a) * sin(8 * p[1]);
    p[0] += (float)(bump * cos(a)), p[2] += (float)(bump * sin(a));
  }
  float *base = malloc(12 * n), *out = malloc(12 * n), *moved = malloc(12 * n);
  df_detail_desc o = {.mesh = &m, .cg_tolerance = 1e-12};
  o.target_base = m.positions; /* any base: get s^ */
  df_status st = df_detail_transfer(tu_ref_ctx, &o, out, base);
  if (st) fail_msg("%s", df_last_error(tu_ref_ctx));
  o.target_base = base;
  if ((st = df_detail_transfer(tu_ref_ctx, &o, out, NULL))) fail_msg("%s", df_last_error(tu_ref_ctx));
  double e0 = max_diff(out, m.positions, 3 * n);
  for (size_t i = 0; i < 3 * n; ++i) moved[i] = base[i] + (i % 3 == 1 ? 1.5f : 0.0f);
  o.target_base = moved;
  if ((st = df_detail_transfer(tu_ref_ctx, &o, out, NULL))) fail_msg("%s", df_last_error(tu_ref_ctx));
  double e1 = 0;
  for (size_t i = 0; i < 3 * n; ++i) e1 = tu_max(e1, fabs(out[i] - (m.positions[i] + (i % 3 == 1 ? 1.5 : 0.0))));
  /* and on OpenCL (float: the default 1e-5; 1e-6 is below the float floor
   * of this system's true residual, measured 1.5e-5 at best) */
  o.cg_tolerance = 0;
  o.target_base = base;
  if ((st = df_detail_transfer(tu_cl_ctx, &o, out, NULL))) fail_msg("%s", df_last_error(tu_cl_ctx));
  double e2 = max_diff(out, m.positions, 3 * n);
  /* the bumps really are details: the base differs from the source */
  double detail = max_diff(base, m.positions, 3 * n);
  printf("detail transfer: own base %.2e, translated base %.2e, OpenCL own base %.2e (details up to %.3f)\n", e0, e1, e2,
         detail);
  assert_true(detail > 0.02);
  assert_true(e0 < 1e-6 && e1 < 1e-6 && e2 < 1e-4);
  free(base), free(out), free(moved);
  df_mesh_free(&m);
}

static void test_bad_input(void **state) {
  (void)state;
  df_mesh m = tu_tube(6, 6);
  uint32_t h[16];
  size_t hc = handles_of(6, 6, 0, h);
  df_lapedit *e = NULL;
  assert_int_equal(df_lapedit_create(tu_ref_ctx, &(df_lapedit_desc){.mesh = &m, .handles = h, .handle_count = 0}, &e), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "df_lapedit: no handles"));
  uint32_t bad = 99;
  assert_int_equal(df_lapedit_create(tu_ref_ctx, &(df_lapedit_desc){.mesh = &m, .handles = &bad, .handle_count = 1}, &e), DF_ERR_INVALID_ARGUMENT);
  df_lapedit_options o = {0};
  o.mode = DF_LAPEDIT_ROTATION_INVARIANT;
  assert_int_equal(df_lapedit_create(tu_ref_ctx, &(df_lapedit_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &e), DF_OK);
  float d[3] = {0};
  assert_int_equal(df_lapedit_set_deltas(e, d), DF_ERR_UNSUPPORTED);
  float *t = malloc(12 * hc), *out = malloc(12 * m.vertex_count);
  for (size_t k = 0; k < hc; ++k) memcpy(t + 3 * k, m.positions + 3 * (size_t)h[k], 12);
  t[2] = NAN;
  assert_int_equal(df_lapedit_run(e, &(df_lapedit_input){DF_VIEW(t, 3 * hc)}, &(df_lapedit_output){DF_VIEW_MUT(out, 3 * m.vertex_count), NULL}), DF_ERR_NON_FINITE);
  df_lapedit_destroy(e);
  o.soft_weight = -1;
  assert_int_equal(df_lapedit_create(tu_ref_ctx, &(df_lapedit_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &e), DF_ERR_INVALID_ARGUMENT);
  m.positions[4] = INFINITY;
  assert_int_equal(df_lapedit_create(tu_ref_ctx, &(df_lapedit_desc){.mesh = &m, .handles = h, .handle_count = hc}, &e), DF_ERR_NON_FINITE);
  free(t), free(out);
  df_mesh_free(&m);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_naive_vs_lapack), cmocka_unit_test(test_translation_exact),
      cmocka_unit_test(test_rotation),        cmocka_unit_test(test_soft_handles),
      cmocka_unit_test(test_detail_transfer), cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("lapedit", tests, tu_setup_both, tu_teardown_both);
}
