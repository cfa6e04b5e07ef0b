/* Iterative solves (CG, Jacobi-PCG, Jacobi) on OpenCL and in the reference,
 * against a dense Cholesky solve. */
#include "test_util.h"
#include "support/fixtures.h"

#include "solve/spmat.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define ctx tu_cl_ctx

/* A = L (cotan or uniform, of the procedural cylinder) + shift * diag, SPD. */
static df_csr system_matrix(uint32_t rings, uint32_t segments, df_laplacian_kind kind, double shift) {
  df_cylinder c;
  assert_int_equal(df_cylinder_create(rings, segments, 0.5f, 2.0f, 1, 0.0f, &c), DF_OK);
  df_mesh m = {c.vertex_count, c.triangle_count, c.positions, NULL, NULL, c.triangles};
  m.face_offsets = malloc(sizeof(uint32_t) * (c.triangle_count + 1));
  for (size_t f = 0; f <= c.triangle_count; ++f) m.face_offsets[f] = (uint32_t)(3 * f);
  df_csr L;
  assert_int_equal(df_laplacian(NULL, &m, kind, &L, NULL), DF_OK);
  for (size_t r = 0; r < L.rows; ++r)
    for (uint32_t k = L.row_offsets[r]; k < L.row_offsets[r + 1]; ++k)
      if (L.col_indices[k] == r) L.values[k] += shift;
  free(m.face_offsets);
  df_cylinder_free(&c);
  return L;
}

/* Dense Cholesky solve of A x = b (3 rhs interleaved); n small. */
static void dense_solve(const df_csr *A, const double *b, double *x) {
  size_t n = A->rows;
  double *M = calloc(n * n, sizeof(double));
  for (size_t r = 0; r < n; ++r)
    for (uint32_t k = A->row_offsets[r]; k < A->row_offsets[r + 1]; ++k) M[r * n + A->col_indices[k]] = A->values[k];
  for (size_t j = 0; j < n; ++j) { /* M = L L^T in place (lower) */
    double d = M[j * n + j];
    for (size_t k = 0; k < j; ++k) d -= M[j * n + k] * M[j * n + k];
    assert_true(d > 0);
    M[j * n + j] = sqrt(d);
    for (size_t i = j + 1; i < n; ++i) {
      double s = M[i * n + j];
      for (size_t k = 0; k < j; ++k) s -= M[i * n + k] * M[j * n + k];
      M[i * n + j] = s / M[j * n + j];
    }
  }
  for (int c = 0; c < 3; ++c) {
    double *y = malloc(sizeof(double) * n);
    for (size_t i = 0; i < n; ++i) {
      double s = b[3 * i + c];
      for (size_t k = 0; k < i; ++k) s -= M[i * n + k] * y[k];
      y[i] = s / M[i * n + i];
    }
    for (size_t i = n; i-- > 0;) {
      double s = y[i];
      for (size_t k = i + 1; k < n; ++k) s -= M[k * n + i] * x[3 * k + c];
      x[3 * i + c] = s / M[i * n + i];
    }
    free(y);
  }
  free(M);
}

static double rel_diff(const double *a, const double *b, size_t n) {
  double num = 0, den = 0;
  for (size_t i = 0; i < n; ++i) num += (a[i] - b[i]) * (a[i] - b[i]), den += b[i] * b[i];
  return sqrt(num / (den > 0 ? den : 1));
}

/* The reductions' two kernel shapes (host/sparse.c, DF_SPARSE_KERNEL):
 * every device solve below runs in both. */
static const char *const shapes[2] = {"chunks", "groups"};

/* One solver of A per shape, both created before either solves and kept
 * alive to the end of the test: Oclgrind 21.10's uninitialised-value
 * checker reports false positives in a solve whose buffers reuse a
 * released solver's memory (nothing when either solver runs alone, or
 * both stay alive). */
/* A context per shape (contexts read DF_SPARSE_KERNEL once, at creation),
 * made once for the whole group. */
static df_context *shape_ctx[2];

static void spmats_shaped(const df_csr *A, df_spmat *m[2]) {
  for (int shape = 0; shape < 2; ++shape) {
    if (!shape_ctx[shape]) {
      setenv("DF_SPARSE_KERNEL", shapes[shape], 1);
      shape_ctx[shape] = tu_context(DF_BACKEND_OPENCL, 0);
      unsetenv("DF_SPARSE_KERNEL");
    }
    assert_int_equal(df_spmat_create(shape_ctx[shape], A, 0, &m[shape]), DF_OK);
  }
}

static int teardown(void **state) {
  for (int shape = 0; shape < 2; ++shape) df_context_destroy(shape_ctx[shape]), shape_ctx[shape] = NULL;
  return tu_teardown_cl(state);
}

static void spmats_destroy(df_spmat *m[2]) { df_spmat_destroy(m[0]), df_spmat_destroy(m[1]); }

static double *random_rhs(size_t n) {
  double *b = malloc(sizeof(double) * 3 * n);
  for (size_t i = 0; i < 3 * n; ++i) b[i] = tu_uniform(-1, 1);
  return b;
}

/* CG and PCG, device and reference, reach the dense solution. */
static void test_cg_matches_direct(void **state) {
  (void)state;
  df_csr A = system_matrix(9, 16, DF_LAPLACIAN_COTAN, 0.5); /* 144 unknowns x 3 */
  size_t n = A.rows;
  double *b = random_rhs(n), *xd = malloc(sizeof(double) * 3 * n), *x = malloc(sizeof(double) * 3 * n);
  dense_solve(&A, b, xd);
  df_spmat *kept[2];
  spmats_shaped(&A, kept);
  for (int shape = 0; shape < 2; ++shape) {
  df_spmat *m = kept[shape];
  for (int method = 0; method < 3; ++method) {
    const df_solve_method ms[3] = {DF_SOLVE_CG, DF_SOLVE_PCG_JACOBI, DF_SOLVE_PCG_AMG};
    df_solve_options o = {.method = ms[method], .tolerance = 1e-10, .max_iterations = 2000};
    memset(x, 0, sizeof(double) * 3 * n);
    df_solve_report rep;
    assert_int_equal(df_solve_reference(NULL, &A, b, x, &o, &rep), DF_OK);
    assert_true(rep.true_residual <= 1e-10);
    assert_true(rel_diff(x, xd, 3 * n) < 1e-8);
    o.tolerance = 1e-5;
    memset(x, 0, sizeof(double) * 3 * n);
    df_status st = df_spmat_solve(m, &A, b, x, &o, &rep);
    if (st) print_error("%s\n", df_last_error(ctx));
    assert_int_equal(st, DF_OK);
    assert_true(rep.converged && rep.true_residual <= 1e-5);
    assert_true(rep.iterations > 0 && rep.iterations < 2000);
    assert_true(rel_diff(x, xd, 3 * n) < 1e-3); /* residual 1e-5 and a modest condition number */
  }
  }
  spmats_destroy(kept);
  free(b), free(x), free(xd);
  df_csr_free(&A);
}

/* Larger system: device CG agrees with the reference CG in double. */
static void test_cg_large(void **state) {
  (void)state;
  df_csr A = system_matrix(tu_small() ? 12 : 160, tu_small() ? 24 : 128, DF_LAPLACIAN_COTAN, 0.05);
  size_t n = A.rows;
  double *b = random_rhs(n), *xr = calloc(3 * n, sizeof(double)), *x = calloc(3 * n, sizeof(double));
  df_solve_options o = {.method = DF_SOLVE_PCG_JACOBI, .tolerance = 1e-5, .max_iterations = 5000, .check_every = 5};
  df_solve_report rr, rd;
  assert_int_equal(df_solve_reference(NULL, &A, b, xr, &o, &rr), DF_OK);
  df_spmat *kept[2];
  spmats_shaped(&A, kept);
  for (int shape = 0; shape < 2; ++shape) {
  df_spmat *m = kept[shape];
  memset(x, 0, sizeof(double) * 3 * n);
  df_status st = df_spmat_solve(m, &A, b, x, &o, &rd);
  if (st) print_error("%s\n", df_last_error(ctx));
  assert_int_equal(st, DF_OK);
  assert_true(rd.true_residual <= 1e-5);
  assert_true(rel_diff(x, xr, 3 * n) < 1e-3);
  /* warm start from the solution: done at the first check */
  df_solve_report warm;
  assert_int_equal(df_spmat_solve(m, &A, b, xr, &o, &warm), DF_OK);
  assert_int_equal(warm.iterations, 0);
  }
  spmats_destroy(kept);
  free(b), free(x), free(xr);
  df_csr_free(&A);
}

/* Jacobi on a diagonally dominant system (uniform Laplacian + 7 I). */
static void test_jacobi(void **state) {
  (void)state;
  df_csr A = system_matrix(7, 12, DF_LAPLACIAN_UNIFORM, 7.0);
  size_t n = A.rows;
  double *b = random_rhs(n), *xd = malloc(sizeof(double) * 3 * n), *x = calloc(3 * n, sizeof(double));
  dense_solve(&A, b, xd);
  df_solve_options o = {.method = DF_SOLVE_JACOBI, .tolerance = 1e-5, .max_iterations = 500};
  df_solve_report rep;
  df_spmat *m;
  assert_int_equal(df_spmat_create(ctx, &A, 0, &m), DF_OK);
  assert_int_equal(df_spmat_solve(m, &A, b, x, &o, &rep), DF_OK);
  assert_true(rel_diff(x, xd, 3 * n) < 1e-4);
  memset(x, 0, sizeof(double) * 3 * n);
  assert_int_equal(df_solve_reference(NULL, &A, b, x, &o, &rep), DF_OK);
  assert_true(rel_diff(x, xd, 3 * n) < 1e-4);
  df_spmat_destroy(m);
  free(b), free(x), free(xd);
  df_csr_free(&A);
}

/* The iteration cap: DF_ERR_NOT_CONVERGED with the true residual, x the last iterate. */
static void test_not_converged(void **state) {
  (void)state;
  df_csr A = system_matrix(9, 16, DF_LAPLACIAN_COTAN, 0.01);
  size_t n = A.rows;
  double *b = random_rhs(n), *x = calloc(3 * n, sizeof(double));
  df_solve_options o = {.method = DF_SOLVE_CG, .tolerance = 1e-9, .max_iterations = 3, .check_every = 1};
  df_solve_report rep;
  df_spmat *m;
  assert_int_equal(df_spmat_create(ctx, &A, 0, &m), DF_OK);
  assert_int_equal(df_spmat_solve(m, &A, b, x, &o, &rep), DF_ERR_NOT_CONVERGED);
  assert_int_equal(rep.iterations, 3);
  assert_false(rep.converged);
  assert_true(rep.true_residual > 1e-9 && isfinite(rep.true_residual));
  assert_non_null(strstr(df_last_error(ctx), "after 3 iterations is above the tolerance"));
  for (size_t i = 0; i < 3 * n; ++i) assert_true(isfinite(x[i]));
  memset(x, 0, sizeof(double) * 3 * n);
  assert_int_equal(df_solve_reference(NULL, &A, b, x, &o, &rep), DF_ERR_NOT_CONVERGED);
  /* non-finite input, named: with x from the last solve (its A x reused)
     and with an x of its own */
  memset(x, 0, sizeof(double) * 3 * n);
  assert_int_equal(df_spmat_solve(m, &A, b, x, &o, &rep), DF_ERR_NOT_CONVERGED);
  const double b5 = b[5];
  b[5] = NAN;
  assert_int_equal(df_spmat_solve(m, &A, b, x, &o, &rep), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(ctx), "solve: b[1][2] is not finite"));
  b[5] = b5, x[7] = INFINITY;
  assert_int_equal(df_spmat_solve(m, &A, b, x, &o, &rep), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(ctx), "solve: x[2][1] is not finite"));
  x[7] = 0, b[3 * n - 1] = -INFINITY;
  assert_int_equal(df_spmat_solve(m, &A, b, x, &o, &rep), DF_ERR_NON_FINITE);
  char want[64];
  snprintf(want, sizeof want, "solve: b[%zu][2] is not finite", n - 1);
  assert_non_null(strstr(df_last_error(ctx), want));
  df_spmat_destroy(m);
  free(b), free(x);
  df_csr_free(&A);
}

/* One right-hand side: the device CG solves like the three-rhs one does
 * for each of x, y, z (the same system as three scalar solves). */
static void test_cg_one_rhs(void **state) {
  (void)state;
  df_csr A = system_matrix(tu_small() ? 10 : 60, tu_small() ? 12 : 64, DF_LAPLACIAN_COTAN, 0.05);
  const size_t n = A.rows;
  double *b3 = random_rhs(n), *x3 = calloc(3 * n, sizeof(double)), *b = malloc(sizeof(double) * n),
         *x = calloc(n, sizeof(double));
  df_solve_options o = {.method = DF_SOLVE_CG, .tolerance = 1e-6, .max_iterations = 5000, .check_every = 5};
  df_solve_report r3, r1;
  assert_int_equal(df_solve_reference(NULL, &A, b3, x3, &o, &r3), DF_OK);
  df_spmat *kept[2];
  spmats_shaped(&A, kept);
  for (int shape = 0; shape < 2; ++shape) {
  df_spmat *m = kept[shape];
  for (int c = 0; c < 3; ++c) {
    for (size_t i = 0; i < n; ++i) b[i] = b3[3 * i + (size_t)c], x[i] = 0;
    df_status st = df_spmat_solve1(m, &A, b, x, &o, &r1);
    if (st) print_error("%s\n", df_last_error(ctx));
    assert_int_equal(st, DF_OK);
    assert_true(r1.converged && r1.true_residual <= 1e-6 && r1.iterations > 0);
    double num = 0, den = 0;
    for (size_t i = 0; i < n; ++i) num += (x[i] - x3[3 * i + (size_t)c]) * (x[i] - x3[3 * i + (size_t)c]), den += x[i] * x[i];
    if (!(sqrt(num / den) < 1e-4)) fail_msg("component %d: %.3g from the reference", c, sqrt(num / den));
    /* warm start at the solution: no iteration */
    assert_int_equal(df_spmat_solve1(m, &A, b, x, &o, &r1), DF_OK);
    assert_int_equal(r1.iterations, 0);
  }
  o.method = DF_SOLVE_PCG_JACOBI;
  assert_int_equal(df_spmat_solve1(m, &A, b, x, &o, &r1), DF_ERR_UNSUPPORTED);
  o.method = DF_SOLVE_CG;
  }
  spmats_destroy(kept);
  free(b3), free(x3), free(b), free(x);
  df_csr_free(&A);
}

/* The device iterates follow the reference's (double) iteration by
 * iteration: after a few iterations from zero, short of convergence, x
 * agrees to float's accuracy. A solve's final answer cannot show a wrong
 * reduction (CG with slightly wrong alpha or beta still converges, and
 * the restarts in double mend the rest); the iterates do. Both shapes;
 * three right-hand sides (CG, Jacobi-PCG, multigrid-PCG) and one. */
static void test_cg_iterates(void **state) {
  (void)state;
  df_csr A = system_matrix(24, 24, DF_LAPLACIAN_COTAN, 0.05); /* two multigrid levels */
  const size_t n = A.rows;
  double *b = random_rhs(n), *xr = malloc(sizeof(double) * 3 * n), *x = malloc(sizeof(double) * 3 * n);
  double *b1 = malloc(sizeof(double) * n), *x1 = malloc(sizeof(double) * n), *xr1 = malloc(sizeof(double) * n);
  const df_solve_method ms[3] = {DF_SOLVE_CG, DF_SOLVE_PCG_JACOBI, DF_SOLVE_PCG_AMG};
  df_spmat *kept[2];
  spmats_shaped(&A, kept);
  for (int shape = 0; shape < 2; ++shape) {
    df_spmat *m = kept[shape];
    for (int k = 0; k < 3; ++k) {
      df_solve_options o = {.method = ms[k], .tolerance = 1e-12, .max_iterations = 8, .check_every = 1};
      df_solve_report rep;
      memset(xr, 0, sizeof(double) * 3 * n), memset(x, 0, sizeof(double) * 3 * n);
      assert_int_equal(df_solve_reference(NULL, &A, b, xr, &o, &rep), DF_ERR_NOT_CONVERGED);
      assert_int_equal(df_spmat_solve(m, &A, b, x, &o, &rep), DF_ERR_NOT_CONVERGED);
      assert_int_equal(rep.iterations, 8);
      double e = rel_diff(x, xr, 3 * n);
      if (!(e < 1e-4)) fail_msg("%s, method %d: iterate 8 is %.3g from the reference's", shapes[shape], k, e);
      if (k == 0)
        for (size_t c = 0; c < 3; ++c) { /* one right-hand side: column c of the same iteration */
          for (size_t i = 0; i < n; ++i) b1[i] = b[3 * i + c], xr1[i] = xr[3 * i + c], x1[i] = 0;
          assert_int_equal(df_spmat_solve1(m, &A, b1, x1, &o, &rep), DF_ERR_NOT_CONVERGED);
          e = rel_diff(x1, xr1, n);
          if (!(e < 1e-4)) fail_msg("%s, one rhs, column %zu: iterate 8 is %.3g from the reference's", shapes[shape], c, e);
        }
    }
  }
  spmats_destroy(kept);
  free(b), free(xr), free(x), free(b1), free(x1), free(xr1);
  df_csr_free(&A);
}

/* A warm start from the x a solve returned reuses its A x (host/sparse.c);
 * from any other x it must not. Either way the answer is the one a fresh
 * solver gives from the same x and b. */
static void test_warm_start_cache(void **state) {
  (void)state;
  df_csr A = system_matrix(12, 16, DF_LAPLACIAN_COTAN, 0.05);
  const size_t n = A.rows;
  double *b = random_rhs(n), *x = calloc(3 * n, sizeof(double)), *y = malloc(sizeof(double) * 3 * n);
  df_solve_options o = {.method = DF_SOLVE_PCG_AMG, .tolerance = 1e-6, .max_iterations = 500, .check_every = 1};
  df_solve_report rep;
  df_spmat *m;
  assert_int_equal(df_spmat_create(ctx, &A, 0, &m), DF_OK);
  assert_int_equal(df_spmat_solve(m, &A, b, x, &o, &rep), DF_OK);
  df_spmat *fresh[2];
  for (int round = 0; round < 2; ++round) {
    for (size_t i = 0; i < 3 * n; ++i) b[i] += 0.1 * tu_uniform(-1, 1); /* the next step's right-hand side */
    if (round == 1) x[7] += 0.25;                                      /* not the returned x any more */
    memcpy(y, x, sizeof(double) * 3 * n);
    assert_int_equal(df_spmat_solve(m, &A, b, x, &o, &rep), DF_OK);
    df_solve_report rf;
    assert_int_equal(df_spmat_create(ctx, &A, 0, &fresh[round]), DF_OK); /* alive to the end (Oclgrind, spmats_shaped) */
    assert_int_equal(df_spmat_solve(fresh[round], &A, b, y, &o, &rf), DF_OK);
    assert_int_equal(rep.iterations, rf.iterations);
    assert_memory_equal(x, y, sizeof(double) * 3 * n);
  }
  /* x_from_last: the caller's word instead of the comparison, the same
     answer bit for bit; a checking context compares anyway and names a
     broken promise */
  for (size_t i = 0; i < 3 * n; ++i) b[i] += 0.1 * tu_uniform(-1, 1);
  memcpy(y, x, sizeof(double) * 3 * n);
  df_solve_report rf;
  df_solve_options of = o;
  of.x_from_last = 1;
  assert_int_equal(df_spmat_solve(m, &A, b, x, &of, &rep), DF_OK);
  assert_int_equal(df_spmat_solve(fresh[0], &A, b, y, &o, &rf), DF_OK);
  assert_int_equal(rep.iterations, rf.iterations);
  assert_memory_equal(x, y, sizeof(double) * 3 * n);
  df_context *check = tu_context(DF_BACKEND_OPENCL, DF_CONTEXT_CHECK | DF_CONTEXT_QUIET);
  df_spmat *mc;
  assert_int_equal(df_spmat_create(check, &A, 0, &mc), DF_OK);
  assert_int_equal(df_spmat_solve(mc, &A, b, x, &o, &rep), DF_OK);
  assert_int_equal(df_spmat_solve(mc, &A, b, x, &of, &rep), DF_OK); /* kept: fine */
  x[4] += 1e-3;
  assert_int_equal(df_spmat_solve(mc, &A, b, x, &of, &rep), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(check), "x_from_last is set but x is not the last solve's answer"));
  df_spmat_destroy(mc);
  df_context_destroy(check);
  df_spmat_destroy(fresh[0]), df_spmat_destroy(fresh[1]);
  df_spmat_destroy(m);
  free(b), free(x), free(y);
  df_csr_free(&A);
}

/* The host's double passes run in blocks over threads: any thread count
 * gives the same answer, bit for bit (a system of several blocks). */
static void test_host_threads(void **state) {
  (void)state;
  df_csr A = system_matrix(tu_small() ? 60 : 120, 128, DF_LAPLACIAN_COTAN, 0.05); /* 7.7k / 15k rows */
  const size_t n = A.rows;
  double *b = random_rhs(n), *x[3];
  df_solve_options o = {.method = DF_SOLVE_PCG_AMG, .tolerance = 1e-7, .max_iterations = 500, .check_every = 1};
  df_spmat *m;
  assert_int_equal(df_spmat_create(ctx, &A, 0, &m), DF_OK);
  const int counts[3] = {1, 2, 5};
  df_solve_report rep[3];
  for (int k = 0; k < 3; ++k) {
    x[k] = calloc(3 * n, sizeof(double));
    df_host_threads_set(counts[k]);
    assert_int_equal(df_spmat_solve(m, &A, b, x[k], &o, &rep[k]), DF_OK);
  }
  df_host_threads_set(0);
  for (int k = 1; k < 3; ++k) {
    assert_true(rep[k].true_residual == rep[0].true_residual);
    assert_memory_equal(x[k], x[0], sizeof(double) * 3 * n);
  }
  df_spmat_destroy(m);
  free(b), free(x[0]), free(x[1]), free(x[2]);
  df_csr_free(&A);
}

/* b as float4 rows (df_spmat_solve_b4, ARAP's kernel-made right-hand
 * side) solves exactly as the same values in double do: bit for bit, for
 * every method, Jacobi (which takes a double copy) included; a non-finite
 * b4 entry is named. */
static void test_solve_b4(void **state) {
  (void)state;
  df_csr A = system_matrix(10, 16, DF_LAPLACIAN_COTAN, 0.5);
  const size_t n = A.rows;
  float *b4 = malloc(sizeof(float) * 4 * n);
  double *b = malloc(sizeof(double) * 3 * n), *x = malloc(sizeof(double) * 3 * n), *y = malloc(sizeof(double) * 3 * n);
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) b4[4 * i + c] = (float)tu_uniform(-1, 1), b[3 * i + c] = b4[4 * i + c];
    b4[4 * i + 3] = (float)tu_uniform(-1, 1); /* ignored */
  }
  df_spmat *kept[2];
  spmats_shaped(&A, kept);
  const df_solve_method ms[4] = {DF_SOLVE_CG, DF_SOLVE_PCG_JACOBI, DF_SOLVE_PCG_AMG, DF_SOLVE_JACOBI};
  for (int k = 0; k < 8; ++k) { /* 4 methods x 2 shapes; one solver per shape for both */
    df_solve_options o = {.method = ms[k % 4], .tolerance = 1e-6, .max_iterations = 3000, .check_every = 2};
    df_solve_report r1, r2;
    for (size_t i = 0; i < 3 * n; ++i) x[i] = y[i] = 0.01 * (double)(i % 7);
    assert_int_equal(df_spmat_solve(kept[k / 4], &A, b, x, &o, &r1), DF_OK);
    assert_int_equal(df_spmat_solve_b4(kept[k / 4], &A, b4, y, &o, &r2), DF_OK);
    assert_int_equal(r1.iterations, r2.iterations);
    assert_true(r1.true_residual == r2.true_residual);
    assert_memory_equal(x, y, sizeof(double) * 3 * n);
  }
  df_solve_options o = {.method = DF_SOLVE_CG, .tolerance = 1e-6, .max_iterations = 100};
  df_solve_report rep;
  b4[4 * 3 + 1] = NAN;
  assert_int_equal(df_spmat_solve_b4(kept[1], &A, b4, y, &o, &rep), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(shape_ctx[1]), "solve: b[3][1] is not finite"));
  spmats_destroy(kept);
  free(b4), free(b), free(x), free(y);
  df_csr_free(&A);
}

/* Multigrid: the device V-cycle is the reference's; AMG-PCG matches the
 * direct solve; on a 20k-unknown cotan system it needs a fraction of the
 * iterations of Jacobi-PCG, on both paths. */
static void test_amg(void **state) {
  (void)state;
  const uint32_t rings = tu_small() ? 24 : 160, segs = tu_small() ? 24 : 128; /* small: still two levels */
  df_csr A = system_matrix(rings, segs, DF_LAPLACIAN_COTAN, 1e-3);
  const size_t n = A.rows;
  df_amg *g;
  assert_int_equal(df_amg_build(NULL, &A, &g), DF_OK);
  assert_true(g->levels >= (tu_small() ? 2 : 3));
  for (int l = 1; l < g->levels; ++l) assert_true(g->lv[l].A.rows < g->lv[l - 1].A.rows);
  double *r = random_rhs(n), *z = malloc(sizeof(double) * 3 * n), *zd = malloc(sizeof(double) * 3 * n);
  double *work = malloc(sizeof(double) * df_amg_work_size(g));
  df_ref_amg_apply(g, r, z, work);
  /* symmetric positive: r . M^-1 r > 0, and M^-1 is symmetric (s . M^-1 r = r . M^-1 s) */
  double *s2 = random_rhs(n), *zs = malloc(sizeof(double) * 3 * n), rz = 0, sz = 0, rzs = 0;
  df_ref_amg_apply(g, s2, zs, work);
  for (size_t i = 0; i < 3 * n; ++i) rz += r[i] * z[i], sz += s2[i] * z[i], rzs += r[i] * zs[i];
  assert_true(rz > 0);
  assert_true(fabs(sz - rzs) <= 1e-9 * fabs(sz) + 1e-12);
  df_spmat *m;
  assert_int_equal(df_spmat_create(ctx, &A, 0, &m), DF_OK);
  assert_int_equal(df_spmat_amg_apply(m, &A, r, zd), DF_OK);
  assert_int_equal(df_spmat_amg_levels(m, NULL), g->levels);
  double e = rel_diff(zd, z, 3 * n);
  if (!(e < 1e-4)) fail_msg("device V-cycle vs reference: %.3g", e);
  /* solves */
  df_solve_options oa = {.method = DF_SOLVE_PCG_AMG, .tolerance = 1e-6, .max_iterations = 3000, .check_every = 1};
  df_solve_options oj = oa;
  oj.method = DF_SOLVE_PCG_JACOBI;
  double *b = random_rhs(n), *xa = calloc(3 * n, sizeof(double)), *xj = calloc(3 * n, sizeof(double));
  df_solve_report ra, rj;
  assert_int_equal(df_solve_reference(NULL, &A, b, xa, &oa, &ra), DF_OK);
  assert_int_equal(df_solve_reference(NULL, &A, b, xj, &oj, &rj), DF_OK);
  assert_true(rel_diff(xa, xj, 3 * n) < 1e-4);
  if (!tu_small() && !(5 * ra.iterations <= rj.iterations))
    fail_msg("reference: AMG-PCG %d iterations against Jacobi-PCG %d", ra.iterations, rj.iterations);
  double *xd = calloc(3 * n, sizeof(double));
  oa.tolerance = 1e-5;
  df_spmat *first = m;
  df_spmat *ms[2];
  spmats_shaped(&A, ms);
  for (int shape = 0; shape < 2; ++shape) {
    m = ms[shape];
    memset(xd, 0, sizeof(double) * 3 * n);
    df_solve_report rd;
    df_status st = df_spmat_solve(m, &A, b, xd, &oa, &rd);
    if (st) print_error("%s\n", df_last_error(ctx));
    assert_int_equal(st, DF_OK);
    assert_true(rd.true_residual <= 1e-5);
    assert_true(rel_diff(xd, xa, 3 * n) < 1e-3);
    if (!tu_small() && !(5 * rd.iterations <= rj.iterations))
      fail_msg("device (%s): AMG-PCG %d iterations against Jacobi-PCG %d (reference)", shapes[shape], rd.iterations,
               rj.iterations);
    print_message("amg: %d levels, %zu unknowns; iterations to 1e-6: AMG-PCG %d, Jacobi-PCG %d (reference); device "
                  "AMG-PCG to 1e-5 (%s): %d\n", g->levels, n, ra.iterations, rj.iterations, shapes[shape], rd.iterations);
  }
  spmats_destroy(ms), df_spmat_destroy(first);
  df_amg_destroy(g);
  free(r), free(z), free(zd), free(work), free(s2), free(zs), free(b), free(xa), free(xj), free(xd);
  df_csr_free(&A);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cg_matches_direct),
      cmocka_unit_test(test_amg),
      cmocka_unit_test(test_cg_one_rhs),
      cmocka_unit_test(test_cg_iterates),
      cmocka_unit_test(test_warm_start_cache),
      cmocka_unit_test(test_solve_b4),
      cmocka_unit_test(test_host_threads),
      cmocka_unit_test(test_cg_large),
      cmocka_unit_test(test_jacobi),
      cmocka_unit_test(test_not_converged),
  };
  return TU_RUN_GROUP("solve", tests, tu_setup_cl, teardown);
}
