/* Device-resident sparse matrices and their products (kernels/sparse.cl),
 * with the reference in double. Internal for now: the Laplacian / ARAP
 * solvers will build on it. */
#ifndef LIBDEFORM_SPARSE_H
#define LIBDEFORM_SPARSE_H

#include "internal.h"

typedef enum df_sparse_layout { DF_SPARSE_CSR = 0, DF_SPARSE_ELL } df_sparse_layout;

typedef struct df_spmat df_spmat;

/* Uploads `a` (converted to float) in CSR and, when `ell` is set, also in
 * ELL (width = the longest row). OpenCL contexts only. */
df_status df_spmat_create(df_context *ctx, const df_csr *a, int ell, df_spmat **out);
void df_spmat_destroy(df_spmat *m);

/* y = A x for `nrhs` right-hand sides (1: CSR only; 3: x and y hold x, y, z
 * interleaved per row, rows x 3 floats). x has a->cols entries per rhs, y
 * a->rows. *kernel_ms (may be NULL) receives the kernel time. */
df_status df_spmat_mul(df_spmat *m, df_sparse_layout layout, int nrhs, const float *x, float *y, double *kernel_ms);

typedef enum df_solve_method {
  DF_SOLVE_CG = 0,      /* conjugate gradients */
  DF_SOLVE_PCG_JACOBI,  /* CG preconditioned by the diagonal */
  DF_SOLVE_JACOBI,      /* Jacobi iteration (needs a diagonally dominant matrix) */
  DF_SOLVE_PCG_AMG      /* CG preconditioned by one smoothed-aggregation multigrid V(1,1)-cycle
                           (host/amg.c; residuals in the plain norm) */
} df_solve_method;

/* Zero means default for every field. */
typedef struct df_solve_options {
  df_solve_method method;
  int max_iterations; /* default 1000 */
  double tolerance;   /* relative residual |b - A x| / |b|; default 1e-5. PCG measures both in the
                         D^-1 norm (|v|^2 = sum v_i^2 / a_ii), which stays meaningful when rows are
                         scaled very differently (soft constraints with large weights) */
  int check_every;    /* read the residual back every k iterations; default 10 */
  double reduction;   /* > 0: also done once |r| <= reduction |r0|, r0 the warm start's residual (a
                         warm-started outer iteration then still moves when the warm start already
                         meets tolerance x |b|); the reported residuals are then relative to
                         max(|b|, reduction |r0| / tolerance). 0: off */
  int x_from_last;    /* 3 rhs: x is the x the last solve on this solver returned, unchanged since
                         (ARAP's consecutive global steps): that solve's A x is reused without
                         comparing x (a context with DF_CONTEXT_CHECK compares anyway and fails
                         when they differ). 0: x is compared with it */
} df_solve_options;

typedef struct df_solve_report {
  int iterations;
  double recurrence_residual; /* the solver's own estimate (max over the three systems, relative) */
  double true_residual;       /* |b - A x| / |b| recomputed in double at the end (max over the three) */
  int converged;
  int restarts;               /* CG: restarts from the true residual (float drift) */
} df_solve_report;

/* Solves A x = b for three right-hand sides (rows x 3, interleaved) with A
 * symmetric positive definite (CG / PCG) or diagonally dominant (Jacobi).
 * `a` is the double matrix `m` was made from (for the true residual). x is
 * the warm start on entry and the solution on exit. Ends when the
 * recurrence residual (checked every check_every iterations) is below
 * tolerance; CG then computes the true residual in double and, when it is
 * above the tolerance, restarts from there (residual replacement, at most
 * 4 times, within the iteration cap); finally checks the true residual: DF_ERR_NOT_CONVERGED when that
 * or the cap says no (x then holds the last iterate). */
df_status df_spmat_solve(df_spmat *m, const df_csr *a, const double *b, double *x, const df_solve_options *opts,
                         df_solve_report *report);

/* df_spmat_solve with b as rows x float4 (x, y, z, the fourth ignored):
 * a right-hand side a kernel made (ARAP's), read back and used as it is. */
df_status df_spmat_solve_b4(df_spmat *m, const df_csr *a, const float *b4, double *x, const df_solve_options *opts,
                            df_solve_report *report);

/* The same for one right-hand side (b, x: rows doubles), plain CG only
 * (DF_ERR_UNSUPPORTED otherwise): scalar problems such as harmonic
 * weights, and the like-for-like comparison with ViennaCL's CG. */
df_status df_spmat_solve1(df_spmat *m, const df_csr *a, const double *b, double *x, const df_solve_options *opts,
                          df_solve_report *report);

/* Reference: the same methods in double on the host, and |b - A x| / |b|. */
df_status df_ref_solve(df_context *ctx, const df_csr *a, const double *b, double *x, const df_solve_options *opts,
                       df_solve_report *report);
double df_ref_relative_residual(const df_csr *a, const double *b, const double *x);
/* The same in the weighted norm |v|_W^2 = sum_i w_i v_i^2 (w NULL: plain). */
double df_ref_relative_residual_w(const df_csr *a, const double *b, const double *x, const double *w);

/* Reference: y = A x in double, nrhs interleaved as above. */
void df_ref_csr_mul(const df_csr *a, int nrhs, const double *x, double *y);

/* Smoothed-aggregation multigrid (host/amg.c): per level the matrix, the
 * prolongator P (to this level from the next), R = P^T, and the Jacobi
 * smoother's weights omega / a_ii; the coarsest level's inverse, dense, as
 * a full CSR matrix (so the device applies it with the SpMV kernel). */
#define DF_AMG_MAX_LEVELS 12
typedef struct df_amg_level {
  df_csr A, P, R;  /* level 0's A is borrowed from the caller */
  double *wdinv;
} df_amg_level;
typedef struct df_amg {
  int levels;
  df_amg_level lv[DF_AMG_MAX_LEVELS];
  df_csr coarse_inverse;
} df_amg;
/* Builds the hierarchy of a symmetric positive definite `a` (which must
 * outlive it). */
df_status df_amg_build(df_context *ctx, const df_csr *a, df_amg **out);
void df_amg_destroy(df_amg *amg);
/* z = M^-1 r, one V(1,1)-cycle, 3 interleaved right-hand sides, in double;
 * work: df_amg_work_size(amg) doubles. */
size_t df_amg_work_size(const df_amg *amg);
/* Test hooks: one device V-cycle z = M^-1 r (building the hierarchy of `a`,
 * m's matrix, when needed); the level sizes (returns the level count). */
df_status df_spmat_amg_apply(df_spmat *m, const df_csr *a, const double *r, double *z);
int df_spmat_amg_levels(const df_spmat *m, size_t *sizes);
void df_ref_amg_apply(const df_amg *amg, const double *r, double *z, double *work);

#endif
