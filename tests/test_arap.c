/* ARAP: the closest-rotation kernel and the reference against LAPACK's SVD;
 * the local-step and right-hand-side kernels against the reference; the
 * global solve against LAPACK's dense Cholesky; the properties (energy
 * never increases, rigid motions reproduced exactly, zero displacement is
 * the identity); stopping rules; bad input. */
#include "test_util.h"
#include "edit/editing.h"
#include "ref/arap.h"
#include "ref/xform.h"
#include "solve/spmat.h"

#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>



/* Handles: the bottom ring and the top ring of a tube. */
static size_t ring_handles(uint32_t rings, uint32_t segments, uint32_t *h) {
  size_t k = 0;
  for (uint32_t s = 0; s < segments; ++s) h[k++] = s, h[k++] = (rings - 1) * segments + s;
  return k;
}

/* --------------------------------------------------- rotations vs LAPACK */

/* R = V U^T from LAPACK's SVD with the reflection fix; returns sigma. */
static void lapack_rotation(const double s[9], double r[9], double sigma[3]) {
  double a[9], u[9], vt[9], superb[2];
  memcpy(a, s, sizeof a);
  assert_int_equal(LAPACKE_dgesvd(LAPACK_ROW_MAJOR, 'A', 'A', 3, 3, a, 3, sigma, u, 3, vt, 3, superb), 0);
  double d[3] = {1, 1, 1};
  /* det(V U^T) = det(V) det(U) */
  if (df_det3(u) * df_det3(vt) < 0) d[2] = -1;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double x = 0;
      for (int k = 0; k < 3; ++k) x += vt[3 * k + i] * d[k] * u[3 * j + k]; /* V = vt^T */
      r[3 * i + j] = x;
    }
}

static double trace_rs(const double r[9], const double s[9]) {
  double t = 0;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) t += r[3 * i + k] * s[3 * k + i];
  return t;
}

/* Test matrices: random, rank 2, rank 1, reflected, near identity, zero. */
static void make_matrix(int kind, double s[9]) {
  double rot[9], a[9];
  tu_random_rotation(rot);
  for (int k = 0; k < 9; ++k) a[k] = tu_uniform(-1, 1);
  switch (kind) {
    case 0: memcpy(s, a, sizeof a); break;
    case 1: { /* rank 2: sum of two outer products */
      double u[3], v[3], w[3], z[3];
      for (int i = 0; i < 3; ++i) u[i] = tu_uniform(-1, 1), v[i] = tu_uniform(-1, 1), w[i] = tu_uniform(-1, 1), z[i] = tu_uniform(-1, 1);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) s[3 * i + j] = u[i] * v[j] + w[i] * z[j];
      break;
    }
    case 2: { /* rank 1 */
      double u[3], v[3];
      for (int i = 0; i < 3; ++i) u[i] = tu_uniform(-1, 1), v[i] = tu_uniform(-1, 1);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) s[3 * i + j] = u[i] * v[j];
      break;
    }
    case 3: /* a reflection times a positive diagonal */
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) s[3 * i + j] = rot[3 * i + j] * (j == 2 ? -0.3 : 1.0 + j);
      break;
    case 4: /* near identity (covariance of a barely moved ring) */
      for (int k = 0; k < 9; ++k) s[k] = (k % 4 == 0 ? 1.0 : 0.0) + 1e-4 * a[k];
      break;
    default: memset(s, 0, sizeof(double) * 9);
  }
}

static void assert_rotation(const double r[9], double tol) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double d = r[i] * r[j] + r[3 + i] * r[3 + j] + r[6 + i] * r[6 + j];
      if (fabs(d - (i == j)) > tol) fail_msg("R^T R - I = %g at (%d,%d)", d - (i == j), i, j);
    }
  assert_float_equal(df_det3(r), 1.0, tol);
}

static void rotation_vs_lapack(void) {
  const size_t per = tu_small() ? 101 : 2001, kinds = 6, n = per * kinds; /* not whole lanes of 8 */
  double *s = malloc(sizeof(double) * 9 * n);
  float *sf = malloc(sizeof(float) * 9 * n), *rf = malloc(sizeof(float) * 9 * n);
  for (size_t i = 0; i < n; ++i) {
    make_matrix((int)(i / per), s + 9 * i);
    for (int k = 0; k < 9; ++k) sf[9 * i + (size_t)k] = (float)s[9 * i + (size_t)k];
  }
  assert_int_equal(df_closest_rotations_cl(tu_cl_ctx, sf, rf, n), DF_OK);
  double worst_ref = 0, worst_cl = 0;
  for (size_t i = 0; i < n; ++i) {
    int kind = (int)(i / per);
    double rl[9], rr[9], rc[9], sig[3], sd[9];
    for (int k = 0; k < 9; ++k) sd[k] = sf[9 * i + (size_t)k]; /* the matrix the kernel saw */
    lapack_rotation(sd, rl, sig);
    df_ref_closest_rotation(sd, rr);
    for (int k = 0; k < 9; ++k) rc[k] = rf[9 * i + (size_t)k];
    assert_rotation(rr, 1e-10);
    assert_rotation(rc, 2e-5);
    /* the objective tr(R S) is maximal for both (unique value even when R is not) */
    double best = trace_rs(rl, sd), scale = sig[0] > 0 ? sig[0] : 1;
    /* The reference goes through S^T S in double, which cannot see singular
     * values below sqrt(eps) sigma1 ~ 1.5e-8 sigma1: the "rank-1" inputs,
     * rounded to float, have sigma2 ~ 1e-8 and the reference's objective
     * misses about that much (seen 4e-9). */
    if (fabs(trace_rs(rr, sd) - best) > 1e-7 * scale)
      fail_msg("kind %d matrix %zu: reference tr(RS) %.17g, LAPACK %.17g", kind, i, trace_rs(rr, sd), best);
    if (fabs(trace_rs(rc, sd) - best) > 1e-5 * scale)
      fail_msg("kind %d matrix %zu: kernel tr(RS) %.9g, LAPACK %.9g", kind, i, trace_rs(rc, sd), best);
    /* R itself is unique when the second singular value is well away from 0 and the
     * two smallest are not (nearly) equal; then compare entries */
    if (kind == 5 || kind == 2 || sig[1] < 1e-3 * sig[0] || fabs(sig[1] - sig[2]) < 1e-3 * sig[0]) continue;
    double gap = fmin(sig[1], sig[1] - sig[2]) / sig[0]; /* conditioning of R as a function of S */
    for (int k = 0; k < 9; ++k) {
      worst_ref = tu_max(worst_ref, fabs(rr[k] - rl[k]));
      double e = fabs(rc[k] - rl[k]) * gap;
      worst_cl = tu_max(worst_cl, e);
    }
  }
  printf("closest rotation vs LAPACK: reference max |dR| %.2e, kernel max |dR| x gap %.2e\n", worst_ref, worst_cl);
  assert_true(worst_ref < 1e-9);
  /* measured ~3e-7 with one-sided Jacobi (4e-3 unweighted when the kernel
   * went through S^T S) */
  assert_true(worst_cl < 2e-6);
  /* S = 0 gives the identity on both */
  for (int k = 0; k < 9; ++k) assert_float_equal(rf[9 * (n - 1) + (size_t)k], (k % 4 == 0 ? 1.0 : 0.0), 0);
  free(s), free(sf), free(rf);
}

/* Both kernel shapes, whatever the device: float8 lanes of 8 matrices
 * (CPUs) and one matrix per work-item. */
static void test_rotation_vs_lapack(void **state) {
  (void)state;
  const char *shapes[2] = {"lanes", "vertex"};
  for (int k = 0; k < 2; ++k) {
    tu_cl_ctx_switch("DF_ARAP_KERNEL", shapes[k]);
    printf("%s: ", shapes[k]);
    rotation_vs_lapack();
  }
  tu_cl_ctx_switch("DF_ARAP_KERNEL", NULL);
}

/* ------------------------------------------- kernels vs the reference */

static void kernels_vs_reference(df_arap_energy energy) {
  const uint32_t rings = 23, segs = 20; /* 460 vertices: a partial lane group of 8 */
  df_mesh m = tu_tube(rings, segs);
  uint32_t h[64];
  size_t hc = ring_handles(rings, segs, h);
  df_arap_options o = {0};
  o.energy = energy;
  df_arap *acl, *aref;
  assert_int_equal(df_arap_create(tu_cl_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &acl), DF_OK);
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &aref), DF_OK);
  size_t n = m.vertex_count;
  double *x = malloc(sizeof(double) * 3 * n), *R1 = malloc(sizeof(double) * 9 * n), *R2 = malloc(sizeof(double) * 9 * n);
  double *b1 = malloc(sizeof(double) * 3 * n), *b2 = malloc(sizeof(double) * 3 * n);
  /* a random rotation of everything plus noise: the rings are not rigid */
  double rot[9];
  tu_random_rotation(rot);
  for (size_t i = 0; i < n; ++i)
    for (int r = 0; r < 3; ++r)
      x[3 * i + (size_t)r] = rot[3 * r] * m.positions[3 * i] + rot[3 * r + 1] * m.positions[3 * i + 1] +
                             rot[3 * r + 2] * m.positions[3 * i + 2] + tu_uniform(-0.02, 0.02);
  assert_int_equal(df_arap_kernel_steps(acl, x, R1, b1), DF_OK);
  assert_int_equal(df_arap_kernel_steps(aref, x, R2, b2), DF_OK);
  double er = 0, eb = 0, bmax = 0;
  for (size_t i = 0; i < 9 * n; ++i) er = tu_max(er, fabs(R1[i] - R2[i]));
  for (size_t i = 0; i < 3 * n; ++i) eb = tu_max(eb, fabs(b1[i] - b2[i])), bmax = tu_max(bmax, fabs(b2[i]));
  printf("%s: kernel vs reference: max |dR| %.2e, max |db| %.2e (max |b| %.2e)\n",
         energy == DF_ARAP_SPOKES ? "spokes" : "rims", er, eb, bmax);
  assert_true(er < 1e-4);
  assert_true(eb < 1e-4 * fmax(1, bmax));
  df_arap_destroy(acl);
  df_arap_destroy(aref);
  free(x), free(R1), free(R2), free(b1), free(b2);
  df_mesh_free(&m);
}

static void kernels_both_shapes(df_arap_energy energy) {
  tu_cl_ctx_switch("DF_ARAP_KERNEL", "lanes");
  kernels_vs_reference(energy);
  tu_cl_ctx_switch("DF_ARAP_KERNEL", "vertex");
  kernels_vs_reference(energy);
  tu_cl_ctx_switch("DF_ARAP_KERNEL", NULL);
}

static void test_kernels_spokes(void **state) {
  (void)state;
  kernels_both_shapes(DF_ARAP_SPOKES);
}

static void test_kernels_rims(void **state) {
  (void)state;
  kernels_both_shapes(DF_ARAP_SPOKES_AND_RIMS);
}

/* ------------------------------------- global step vs a dense solve */

static void test_global_vs_lapack(void **state) {
  (void)state;
  const uint32_t rings = 10, segs = 12;
  df_mesh m = tu_tube(rings, segs);
  uint32_t h[32];
  size_t hc = ring_handles(rings, segs, h);
  df_arap_options o = {0};
  o.iterations = 1;
  o.cg_tolerance = 1e-12;
  df_arap *a;
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
  size_t n = m.vertex_count;
  /* targets: the top ring shifted sideways */
  float *t = malloc(sizeof(float) * 3 * hc), *out = malloc(sizeof(float) * 3 * n);
  for (size_t k = 0; k < hc; ++k)
    for (int c = 0; c < 3; ++c) t[3 * k + (size_t)c] = m.positions[3 * (size_t)h[k] + (size_t)c] + (c == 0 && m.positions[3 * (size_t)h[k] + 1] > 1 ? 0.4f : 0.0f);
  df_arap_report rep;
  assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep}), DF_OK);
  assert_int_equal(rep.iterations, 1);
  /* The same global step densely: R from the rest shape with the handles
   * moved, b from R, L_ff from the cotan Laplacian, LAPACK dposv. */
  const uint8_t *fixed;
  const df_arap_data *d = df_arap_tables(a, &fixed);
  double *x0 = malloc(sizeof(double) * 3 * n), *R = malloc(sizeof(double) * 9 * n), *b = malloc(sizeof(double) * 3 * n);
  for (size_t i = 0; i < 3 * n; ++i) x0[i] = m.positions[i];
  for (size_t k = 0; k < hc; ++k)
    for (int c = 0; c < 3; ++c) x0[3 * (size_t)h[k] + (size_t)c] = t[3 * k + (size_t)c];
  df_ref_arap_local(d, x0, R);
  df_ref_arap_rhs(d, fixed, x0, R, b);
  df_csr L;
  assert_int_equal(df_laplacian(tu_ref_ctx, &m, DF_LAPLACIAN_COTAN, &L, NULL), DF_OK);
  size_t nf = 0, *idx = malloc(sizeof(size_t) * n);
  for (size_t i = 0; i < n; ++i) idx[i] = fixed[i] ? SIZE_MAX : nf++;
  double *A = calloc(nf * nf, sizeof(double)), *B = malloc(sizeof(double) * 3 * nf);
  for (size_t i = 0; i < n; ++i) {
    if (idx[i] == SIZE_MAX) continue;
    for (uint32_t q = L.row_offsets[i]; q < L.row_offsets[i + 1]; ++q)
      if (idx[L.col_indices[q]] != SIZE_MAX) A[idx[i] * nf + idx[L.col_indices[q]]] = L.values[q];
    for (int c = 0; c < 3; ++c) B[3 * idx[i] + (size_t)c] = b[3 * i + (size_t)c];
  }
  assert_int_equal(LAPACKE_dposv(LAPACK_ROW_MAJOR, 'U', (lapack_int)nf, 3, A, (lapack_int)nf, B, 3), 0);
  double err = 0;
  for (size_t i = 0; i < n; ++i)
    if (idx[i] != SIZE_MAX)
      for (int c = 0; c < 3; ++c) err = tu_max(err, fabs(out[3 * i + (size_t)c] - B[3 * idx[i] + (size_t)c]));
  printf("one ARAP iteration (reference CG) vs LAPACK dposv: max error %.2e\n", err);
  assert_true(err < 1e-6);
  /* and the OpenCL solver agrees to float precision (float CG: 1e-6) */
  df_arap *acl;
  o.cg_tolerance = 1e-6;
  assert_int_equal(df_arap_create(tu_cl_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &acl), DF_OK);
  float *out2 = malloc(sizeof(float) * 3 * n);
  assert_int_equal(df_arap_run(acl, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out2, 3 * m.vertex_count), &rep}), DF_OK);
  double err2 = 0;
  for (size_t i = 0; i < n; ++i)
    if (idx[i] != SIZE_MAX)
      for (int c = 0; c < 3; ++c) err2 = tu_max(err2, fabs(out2[3 * i + (size_t)c] - B[3 * idx[i] + (size_t)c]));
  printf("one ARAP iteration (OpenCL) vs LAPACK dposv: max error %.2e\n", err2);
  assert_true(err2 < 1e-4);
  df_arap_destroy(acl);
  df_csr_free(&L);
  free(A), free(B), free(idx), free(x0), free(R), free(b), free(t), free(out), free(out2);
  df_arap_destroy(a);
  df_mesh_free(&m);
}

/* ------------------------------------------------------ properties */

static void bend_targets(const df_mesh *m, const uint32_t *h, size_t hc, float angle, float *t) {
  float axis[3] = {0, 0, 1}, origin[3] = {0, 1.0f, 0}, rot[12];
  df_affine_rotation(rot, axis, angle, origin);
  for (size_t k = 0; k < hc; ++k) {
    const float *p = m->positions + 3 * (size_t)h[k];
    int top = p[1] > 1.0f;
    for (int r = 0; r < 3; ++r)
      t[3 * k + (size_t)r] = top ? rot[4 * r] * p[0] + rot[4 * r + 1] * p[1] + rot[4 * r + 2] * p[2] + rot[4 * r + 3] + (r == 0 ? 0.5f : 0.0f)
                                 : p[r];
  }
}

static void energy_decreases(df_context *ctx, df_arap_energy energy) {
  const uint32_t rings = 20, segs = 16;
  df_mesh m = tu_tube(rings, segs);
  uint32_t h[64];
  size_t hc = ring_handles(rings, segs, h);
  df_arap_options o = {0};
  o.energy = energy;
  o.iterations = 30;
  o.cg_tolerance = ctx == tu_ref_ctx ? 1e-12 : 1e-6;
  df_arap *a;
  assert_int_equal(df_arap_create(ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
  float *t = malloc(sizeof(float) * 3 * hc), *out = malloc(sizeof(float) * 3 * m.vertex_count);
  bend_targets(&m, h, hc, 1.2f, t);
  df_arap_report rep;
  df_status st = df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep});
  if (st) fail_msg("%s", df_last_error(ctx));
  assert_int_equal(rep.iterations, 30);
  /* Float rounding in the OpenCL path: allow a relative rise of 1e-5 of
   * the starting energy (the reference, in double, must not rise at all
   * beyond 1e-12). */
  double slack = (ctx == tu_ref_ctx ? 1e-12 : 1e-5) * rep.initial_energy;
  for (int k = 1; k <= rep.iterations; ++k)
    if (rep.energies[k] > rep.energies[k - 1] + slack)
      fail_msg("%s %s: energy rose from %.9g to %.9g at iteration %d", ctx == tu_ref_ctx ? "reference" : "opencl",
               energy == DF_ARAP_SPOKES ? "spokes" : "rims", rep.energies[k - 1], rep.energies[k], k);
  assert_true(rep.energy < 0.5 * rep.initial_energy);
  for (size_t i = 0; i < 3 * m.vertex_count; ++i) assert_true(isfinite(out[i]));
  printf("%s %s: energy %.4g -> %.4g in %d iterations (%d CG iterations)\n", ctx == tu_ref_ctx ? "reference" : "opencl",
         energy == DF_ARAP_SPOKES ? "spokes" : "rims", rep.initial_energy, rep.energy, rep.iterations, rep.cg_iterations);
  df_arap_destroy(a);
  free(t), free(out);
  df_mesh_free(&m);
}

static void test_energy_decreases(void **state) {
  (void)state;
  energy_decreases(tu_ref_ctx, DF_ARAP_SPOKES);
  energy_decreases(tu_ref_ctx, DF_ARAP_SPOKES_AND_RIMS);
  energy_decreases(tu_cl_ctx, DF_ARAP_SPOKES);
  energy_decreases(tu_cl_ctx, DF_ARAP_SPOKES_AND_RIMS);
}

/* The host's passes (energy, rotations, the solve's double work) run in
 * blocks over threads: 1, 2 or 5 of them give the same energies and
 * positions, bit for bit, on a tube of several blocks (both backends). */
static void test_host_threads(void **state) {
  (void)state;
  const uint32_t rings = 80, segs = 128; /* 10k vertices: three blocks */
  df_mesh m = tu_tube(rings, segs);
  uint32_t h[256];
  size_t hc = ring_handles(rings, segs, h);
  float *t = malloc(sizeof(float) * 3 * hc), *out[3];
  bend_targets(&m, h, hc, 1.2f, t);
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b) {
    df_arap_report rep[3];
    double e0[16]; /* the first run's energies (a report's go with its solver) */
    const int counts[3] = {1, 2, 5};
    for (int k = 0; k < 3; ++k) {
      df_arap_options o = {0};
      o.iterations = tu_small() ? 3 : 8;
      df_arap *a;
      assert_int_equal(df_arap_create(ctxs[b], &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
      out[k] = malloc(sizeof(float) * 3 * m.vertex_count);
      df_host_threads_set(counts[k]);
      assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out[k], 3 * m.vertex_count), &rep[k]}), DF_OK);
      df_host_threads_set(0);
      if (!k) memcpy(e0, rep[0].energies, sizeof(double) * (size_t)(rep[0].iterations + 1));
      else {
        assert_int_equal(rep[k].iterations, rep[0].iterations);
        for (int i = 0; i <= rep[0].iterations; ++i) assert_true(rep[k].energies[i] == e0[i]);
        assert_memory_equal(out[k], out[0], sizeof(float) * 3 * m.vertex_count);
      }
      df_arap_destroy(a);
    }
    for (int k = 0; k < 3; ++k) free(out[k]);
  }
  free(t);
  df_mesh_free(&m);
}

/* All handles moved by one rigid motion: the exact ARAP solution is the
 * mesh moved rigidly (energy 0). Handles spread over the whole tube. */
/* Both end rings of a tube moved by one random rigid motion; the result
 * must be that motion to within `bound` of the bounding box's diagonal.
 * Tight options (the default run: every option 0). */
static void rigid_motion(df_context *ctx, df_arap_energy energy, int defaults, double bound) {
  const uint32_t rings = 12, segs = 12;
  df_mesh m = tu_tube(rings, segs);
  uint32_t h[64];
  size_t hc = ring_handles(rings, segs, h);
  df_arap_options o = {0};
  o.energy = energy;
  if (!defaults) {
    o.energy_tolerance = 1e-10;
    o.max_iterations = 500;
    o.cg_tolerance = ctx == tu_ref_ctx ? 1e-12 : 1e-6;
  }
  df_arap *a;
  assert_int_equal(df_arap_create(ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
  double rot[9];
  tu_random_rotation(rot);
  const double shift[3] = {0.3, -1.1, 2.0};
  float *t = malloc(sizeof(float) * 3 * hc), *out = malloc(sizeof(float) * 3 * m.vertex_count);
  for (size_t k = 0; k < hc; ++k) {
    const float *p = m.positions + 3 * (size_t)h[k];
    for (int r = 0; r < 3; ++r) t[3 * k + (size_t)r] = (float)(rot[3 * r] * p[0] + rot[3 * r + 1] * p[1] + rot[3 * r + 2] * p[2] + shift[r]);
  }
  df_arap_report rep;
  /* the energy reaches its rounding floor (DF_ARAP_ENERGY_FLOOR_ULPS), where
     the relative-change rule alone never settled on OpenCL */
  if (df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep})) fail_msg("%s: %s", ctx == tu_ref_ctx ? "reference" : "opencl", df_last_error(ctx));
  double err = 0, lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < m.vertex_count; ++i) {
    const float *p = m.positions + 3 * i;
    for (int r = 0; r < 3; ++r) {
      lo[r] = fmin(lo[r], p[r]), hi[r] = fmax(hi[r], p[r]);
      err = tu_max(err, fabs(out[3 * i + (size_t)r] - (rot[3 * r] * p[0] + rot[3 * r + 1] * p[1] + rot[3 * r + 2] * p[2] + shift[r])));
    }
  }
  double diag = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
  printf("%s %s%s: rigid motion to %.2e of the diagonal after %d iterations\n", ctx == tu_ref_ctx ? "reference" : "opencl",
         energy == DF_ARAP_SPOKES ? "spokes" : "rims", defaults ? " (defaults)" : "", err / diag, rep.iterations);
  assert_true(err < bound * diag);
  df_arap_destroy(a);
  free(t), free(out);
  df_mesh_free(&m);
}

/* Tight settings: the reference to 1e-6 of the diagonal (seen 6e-8), OpenCL
 * to 4e-5 (seen 8e-6 at its energy floor). */
static void test_rigid_motion(void **state) {
  (void)state;
  rigid_motion(tu_ref_ctx, DF_ARAP_SPOKES, 0, 1e-6);
  rigid_motion(tu_ref_ctx, DF_ARAP_SPOKES_AND_RIMS, 0, 1e-6);
  rigid_motion(tu_cl_ctx, DF_ARAP_SPOKES, 0, 4e-5);
  rigid_motion(tu_cl_ctx, DF_ARAP_SPOKES_AND_RIMS, 0, 4e-5);
}

/* What the defaults deliver (docs/algorithms.md states it): every option
 * 0. Seen at most 1.2e-5 of the diagonal over 80 runs. */
static void test_rigid_motion_defaults(void **state) {
  (void)state;
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b) {
    rigid_motion(ctxs[b], DF_ARAP_SPOKES, 1, 2.5e-5);
    rigid_motion(ctxs[b], DF_ARAP_SPOKES_AND_RIMS, 1, 2.5e-5);
  }
}

static void test_zero_displacement(void **state) {
  (void)state;
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b) {
    df_mesh m = tu_tube(10, 10);
    uint32_t h[32];
    size_t hc = ring_handles(10, 10, h);
    df_arap *a;
    df_arap_options o = {0};
    o.iterations = 5;
    assert_int_equal(df_arap_create(ctxs[b], &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
    float *t = malloc(sizeof(float) * 3 * hc), *out = malloc(sizeof(float) * 3 * m.vertex_count);
    for (size_t k = 0; k < hc; ++k) memcpy(t + 3 * k, m.positions + 3 * (size_t)h[k], 12);
    df_arap_report rep;
    assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep}), DF_OK);
    double err = 0;
    for (size_t i = 0; i < 3 * m.vertex_count; ++i) err = tu_max(err, fabs(out[i] - m.positions[i]));
    assert_true(err < (b == 0 ? 1e-9 : 1e-5));
    assert_true(fabs(rep.energy) < 1e-8);
    df_arap_destroy(a);
    free(t), free(out);
    df_mesh_free(&m);
  }
}

/* The tolerance rule stops early; the fixed count runs exactly. */
static void test_stopping_rules(void **state) {
  (void)state;
  df_mesh m = tu_tube(16, 12);
  uint32_t h[32];
  size_t hc = ring_handles(16, 12, h);
  float *t = malloc(sizeof(float) * 3 * hc), *out = malloc(sizeof(float) * 3 * m.vertex_count);
  bend_targets(&m, h, hc, 0.8f, t);
  df_arap_options o = {0};
  o.energy_tolerance = 1e-3;
  df_arap *a;
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
  df_arap_report rep;
  assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep}), DF_OK);
  assert_true(rep.converged);
  int k = rep.iterations;
  assert_true(k >= 1 && k < 100);
  assert_true(fabs(rep.energies[k] - rep.energies[k - 1]) <= 1e-3 * fabs(rep.energies[k - 1]));
  if (k >= 2) assert_true(fabs(rep.energies[k - 1] - rep.energies[k - 2]) > 1e-3 * fabs(rep.energies[k - 2]));
  /* a second solve warm-starts at the result: it stops at once */
  assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep}), DF_OK);
  assert_true(rep.iterations <= 2);
  /* too few iterations for a tight tolerance */
  df_arap_destroy(a);
  o.energy_tolerance = 1e-12;
  o.max_iterations = 3;
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
  assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep}), DF_ERR_NOT_CONVERGED);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "after 3 iterations"));
  for (size_t i = 0; i < 3 * m.vertex_count; ++i) assert_true(isfinite(out[i]));
  /* global steps whose CG cannot converge in its cap: inexact steps,
   * counted, the energy still not increasing */
  df_arap_destroy(a);
  memset(&o, 0, sizeof o);
  o.iterations = 8;
  o.cg_max_iterations = 2;
  o.cg_tolerance = 1e-9;
  o.cg_reduction = 1e-9; /* neither rule reachable in 2 iterations */
  assert_int_equal(df_arap_create(tu_cl_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
  assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep}), DF_OK);
  assert_int_equal(rep.inexact_steps, 8);
  assert_true(rep.cg_iterations <= 8 * (2 + 1));
  for (int q = 1; q <= rep.iterations; ++q) assert_true(rep.energies[q] <= rep.energies[q - 1] * (1 + 1e-5));
  assert_true(rep.energy < rep.initial_energy);
  /* changing the handle set: only the bottom ring, then the top one moved */
  df_arap_destroy(a);
  memset(&o, 0, sizeof o);
  o.iterations = 3;
  assert_int_equal(df_arap_create(tu_cl_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
  uint32_t bottom[12];
  for (uint32_t s = 0; s < 12; ++s) bottom[s] = s;
  assert_int_equal(df_arap_set_handles(a, bottom, 12), DF_OK);
  df_arap_info info;
  assert_int_equal(df_arap_get_info(a, &info), DF_OK);
  assert_int_equal(info.handles, 12);
  assert_int_equal(info.free_vertices, m.vertex_count - 12);
  for (size_t k2 = 0; k2 < 12; ++k2) memcpy(t + 3 * k2, m.positions + 3 * (size_t)bottom[k2], 12);
  assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep}), DF_OK);
  for (size_t i = 0; i < 3 * m.vertex_count; ++i) assert_float_equal(out[i], m.positions[i], 1e-4);
  df_arap_destroy(a);
  free(t), free(out);
  df_mesh_free(&m);
}

/* ------------------------------------------------------- bad input */

static void test_bad_input(void **state) {
  (void)state;
  df_mesh m = tu_tube(6, 6);
  uint32_t h[16];
  size_t hc = ring_handles(6, 6, h);
  df_arap *a = NULL;
  uint32_t bad = 1000;
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = &bad, .handle_count = 1}, &a), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "handle 0 is vertex 1000, not below the vertex count 36"));
  assert_null(a);
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = 0}, &a), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "no handles"));
  uint32_t twice[2] = {3, 3};
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = twice, .handle_count = 2}, &a), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "listed twice"));
  df_arap_options o = {0};
  o.energy = (df_arap_energy)7;
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_ERR_INVALID_ARGUMENT);
  /* NaN position */
  float keep = m.positions[7];
  m.positions[7] = NAN;
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc}, &a), DF_ERR_NON_FINITE);
  m.positions[7] = keep;
  /* NaN target */
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc}, &a), DF_OK);
  float *t = malloc(sizeof(float) * 3 * hc), *out = malloc(sizeof(float) * 3 * m.vertex_count);
  for (size_t k = 0; k < hc; ++k) memcpy(t + 3 * k, m.positions + 3 * (size_t)h[k], 12);
  t[4] = INFINITY;
  assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), NULL}), DF_ERR_NON_FINITE);
  df_arap_destroy(a);
  df_mesh_free(&m);

  /* Two tubes, handles on the first only: the second is a free component. */
  df_mesh t1 = tu_tube(4, 4);
  df_mesh two = {0};
  two.vertex_count = 2 * t1.vertex_count;
  two.face_count = 2 * t1.face_count;
  two.positions = malloc(sizeof(float) * 3 * two.vertex_count);
  two.face_offsets = malloc(sizeof(uint32_t) * (two.face_count + 1));
  two.face_indices = malloc(sizeof(uint32_t) * 3 * two.face_count);
  for (size_t i = 0; i < 3 * t1.vertex_count; ++i) two.positions[i] = t1.positions[i], two.positions[3 * t1.vertex_count + i] = t1.positions[i] + 3.0f;
  for (size_t i = 0; i < 3 * t1.face_count; ++i)
    two.face_indices[i] = t1.face_indices[i], two.face_indices[3 * t1.face_count + i] = t1.face_indices[i] + (uint32_t)t1.vertex_count;
  for (size_t f = 0; f <= two.face_count; ++f) two.face_offsets[f] = (uint32_t)(3 * f);
  uint32_t h1[8];
  size_t hc1 = ring_handles(4, 4, h1);
  assert_int_equal(df_arap_create(tu_ref_ctx, &(df_arap_desc){.mesh = &two, .handles = h1, .handle_count = hc1}, &a), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "connected component of vertex 16 (16 vertices) has no handle"));
  df_mesh_free(&two);
  df_mesh_free(&t1);
  free(t), free(out);
}

/* Degenerate faces, a non-manifold fin and an isolated vertex: a finite
 * result, the isolated vertex at rest, the clamping counted. */
static void test_defective_mesh(void **state) {
  (void)state;
  df_mesh m = tu_tube(8, 8);
  size_t n0 = m.vertex_count, f0 = m.face_count;
  /* + a fin vertex (a third triangle on edge 0-1), an isolated vertex, a zero-area triangle */
  m.positions = realloc(m.positions, sizeof(float) * 3 * (n0 + 3));
  const float extra[9] = {0.5f, -0.5f, 0.0f, 9.0f, 9.0f, 9.0f, 0.0f, 0.0f, 0.0f};
  memcpy(m.positions + 3 * n0, extra, sizeof extra);
  m.positions[3 * (n0 + 2)] = m.positions[0], m.positions[3 * (n0 + 2) + 1] = m.positions[1], m.positions[3 * (n0 + 2) + 2] = m.positions[2];
  m.face_indices = realloc(m.face_indices, sizeof(uint32_t) * 3 * (f0 + 2));
  const uint32_t fin[6] = {0, 1, (uint32_t)n0, 0, (uint32_t)(n0 + 2), 1}; /* the second has two coincident corners */
  memcpy(m.face_indices + 3 * f0, fin, sizeof fin);
  m.face_count = f0 + 2;
  m.vertex_count = n0 + 3;
  m.face_offsets = realloc(m.face_offsets, sizeof(uint32_t) * (m.face_count + 1));
  for (size_t f = 0; f <= m.face_count; ++f) m.face_offsets[f] = (uint32_t)(3 * f);
  uint32_t h[32];
  size_t hc = ring_handles(8, 8, h);
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b) {
    df_arap_options o = {0};
    o.iterations = 10;
    df_arap *a;
    assert_int_equal(df_arap_create(ctxs[b], &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o}, &a), DF_OK);
    df_arap_info info;
    df_arap_get_info(a, &info);
    assert_int_equal(info.isolated_vertices, 1);
    assert_true(info.degenerate_triangles >= 1 && info.clamped_cotangents >= 1);
    float *t = malloc(sizeof(float) * 3 * hc), *out = malloc(sizeof(float) * 3 * m.vertex_count);
    bend_targets(&m, h, hc, 0.5f, t);
    df_arap_report rep;
    assert_int_equal(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rep}), DF_OK);
    for (size_t i = 0; i < 3 * m.vertex_count; ++i) assert_true(isfinite(out[i]));
    for (int c = 0; c < 3; ++c) assert_float_equal(out[3 * (n0 + 1) + (size_t)c], 9.0f, 0);
    df_arap_destroy(a);
    free(t), free(out);
  }
  df_mesh_free(&m);
}

/* The handles file: every directive, ranges, comments, and the errors. */
static void test_handles_file(void **state) {
  (void)state;
  df_mesh m = tu_tube(4, 4);
  char path[] = "/tmp/libdeform-handles-XXXXXX";
  int fd = mkstemp(path);
  assert_true(fd >= 0);
  const char *text = "# comment\nfixed 0-2   # three\nmove 3 1 2 3\noffset 4 5 0 0.5 0\n\nrotate 8-9 0 0 1 90 0 0 0\n";
  assert_int_equal(write(fd, text, strlen(text)), (ssize_t)strlen(text));
  close(fd);
  df_handles h;
  assert_int_equal(df_handles_read(tu_ref_ctx, path, &m, &h), DF_OK);
  assert_int_equal(h.count, 8);
  const uint32_t want[8] = {0, 1, 2, 3, 4, 5, 8, 9};
  for (int k = 0; k < 8; ++k) assert_int_equal(h.vertices[k], want[k]);
  for (int c = 0; c < 3; ++c) assert_float_equal(h.targets[c], m.positions[c], 0);       /* fixed */
  assert_true(h.targets[9] == 1 && h.targets[10] == 2 && h.targets[11] == 3);            /* move */
  assert_float_equal(h.targets[13], m.positions[13] + 0.5f, 1e-6);                        /* offset */
  /* rotate 90 degrees about z: (x, y) -> (-y, x) */
  assert_float_equal(h.targets[18], -m.positions[25], 1e-6);
  assert_float_equal(h.targets[19], m.positions[24], 1e-6);
  df_handles_free(&h);
  const char *bad[][2] = {{"fixed 0\nfrob 1\n", ":2: unknown directive 'frob'"},
                          {"move 1 2\n", ":1: move needs at least one vertex and 3 numbers"},
                          {"move 0-3 1 2 3\n", ":1: move takes one vertex"},
                          {"fixed 3-1\n", ":1: vertex 3 (empty range) is not below"},
                          {"fixed 99\n", ":1: vertex 99 is not below the vertex count 16"},
                          {"fixed 1\noffset 1 0 0 1\n", ":2: vertex 1 is given twice (first on line 1)"},
                          {"rotate 1 0 0 0 45 0 0 0\n", ":1: rotate: the axis is zero"},
                          {"offset 1 nan 0 0\n", ":1: offset needs 3 finite numbers"},
                          {"# only a comment\n", "no handles in the file"}};
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
    FILE *f = fopen(path, "w");
    fputs(bad[k][0], f);
    fclose(f);
    assert_int_not_equal(df_handles_read(tu_ref_ctx, path, &m, &h), DF_OK);
    if (!strstr(df_last_error(tu_ref_ctx), bad[k][1])) fail_msg("'%s': got '%s'", bad[k][0], df_last_error(tu_ref_ctx));
    assert_int_equal(h.count, 0);
  }
  unlink(path);
  df_mesh_free(&m);
}

int main(void) {
  setenv("DF_POISON", "1", 1); /* device outputs filled with NaN before every kernel (cl/dfcl.h) */
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_rotation_vs_lapack), cmocka_unit_test(test_kernels_spokes),
      cmocka_unit_test(test_kernels_rims),       cmocka_unit_test(test_global_vs_lapack),
      cmocka_unit_test(test_energy_decreases),   cmocka_unit_test(test_rigid_motion),
      cmocka_unit_test(test_rigid_motion_defaults),
      cmocka_unit_test(test_zero_displacement),  cmocka_unit_test(test_stopping_rules),
      cmocka_unit_test(test_bad_input),          cmocka_unit_test(test_defective_mesh),
      cmocka_unit_test(test_handles_file),      cmocka_unit_test(test_host_threads),
  };
  return TU_RUN_GROUP("arap", tests, tu_setup_both, tu_teardown_both);
}
