/* Reference sparse algebra in double: the product, the relative residual
 * and the iterative solves (CG, Jacobi-preconditioned CG, Jacobi, and CG
 * preconditioned by the multigrid of ref/amg.h) for three interleaved
 * right-hand sides, straight from the textbook. The bottom layer: plain
 * arrays and structs in, a df_ref_code out; the caller (host/solve/)
 * writes the message and checks the device path against these. */
#ifndef LIBDEFORM_REF_SPARSE_H
#define LIBDEFORM_REF_SPARSE_H

#include <stddef.h>
#include <stdint.h>

/* A CSR matrix, the layout of deform.h's df_csr (host/solve/sparse.h
 * converts with DF_REF_CSR): column indices ascending within each row. */
typedef struct df_ref_csr {
  size_t rows, cols;
  uint32_t *row_offsets; /* rows + 1 */
  uint32_t *col_indices; /* row_offsets[rows] */
  double *values;        /* row_offsets[rows] */
} df_ref_csr;
/* Frees the arrays of a matrix the reference allocated and zeroes it. */
void df_ref_csr_free(df_ref_csr *m);

/* T = A^T (columns of T ascending); 0, or -1 out of memory (T zeroed). */
int df_ref_csr_transpose(const df_ref_csr *a, df_ref_csr *t);

/* What a reference computation ran into, and where (for the message). */
typedef enum df_ref_code {
  DF_REF_OK = 0,
  DF_REF_OUT_OF_MEMORY,  /* where.level: the multigrid level being built, or -1 */
  DF_REF_NOT_CONVERGED,  /* the report says how far it got */
  DF_REF_NOT_SPD,        /* a diagonal entry <= 0: where.level, .row, .value */
  DF_REF_STALLED,        /* multigrid coarsening stopped at where.count unknowns, level where.level */
  DF_REF_COARSE_NOT_SPD  /* the coarsest level (where.count unknowns) failed Cholesky */
} df_ref_code;
typedef struct df_ref_where {
  int level;
  size_t row, count;
  double value;
} df_ref_where;

typedef enum df_solve_method {
  DF_SOLVE_CG = 0,      /* conjugate gradients */
  DF_SOLVE_PCG_JACOBI,  /* CG preconditioned by the diagonal */
  DF_SOLVE_JACOBI,      /* Jacobi iteration (needs a diagonally dominant matrix) */
  DF_SOLVE_PCG_AMG      /* CG preconditioned by one smoothed-aggregation multigrid V(1,1)-cycle
                           (ref/amg.c; residuals in the plain norm) */
} df_solve_method;

#define DF_SOLVE_DEFAULT_MAX_ITERATIONS 1000
#define DF_SOLVE_DEFAULT_TOLERANCE 1e-5
#define DF_SOLVE_DEFAULT_CHECK_EVERY 10

/* Zero means default for every field. */
typedef struct df_solve_options {
  df_solve_method method;
  int max_iterations; /* default DF_SOLVE_DEFAULT_MAX_ITERATIONS */
  double tolerance;   /* relative residual |b - A x| / |b|; default DF_SOLVE_DEFAULT_TOLERANCE. PCG
                         measures both in the D^-1 norm (|v|^2 = sum v_i^2 / a_ii), which stays
                         meaningful when rows are scaled very differently (soft constraints with
                         large weights) */
  int check_every;    /* the device path reads the residual back every k iterations; default
                         DF_SOLVE_DEFAULT_CHECK_EVERY */
  double reduction;   /* > 0: also done once |r| <= reduction |r0|, r0 the warm start's residual (a
                         warm-started outer iteration then still moves when the warm start already
                         meets tolerance x |b|); the reported residuals are then relative to
                         max(|b|, reduction |r0| / tolerance). 0: off */
  int x_from_last;    /* device, 3 rhs: x is the x the last solve on this solver returned, unchanged
                         since (ARAP's consecutive global steps): that solve's A x is reused without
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

/* y = A x in double, nrhs right-hand sides interleaved per row. */
void df_ref_csr_mul(const df_ref_csr *a, int nrhs, const double *x, double *y);

/* max over the three systems of |b - A x| / |b| (|b| = 0: absolute); the
 * _w form in the weighted norm |v|_W^2 = sum_i w_i v_i^2 (w NULL: plain). */
double df_ref_relative_residual(const df_ref_csr *a, const double *b, const double *x);
double df_ref_relative_residual_w(const df_ref_csr *a, const double *b, const double *x, const double *w);
/* The same over nrhs interleaved systems (out of memory: INFINITY). */
double df_ref_relative_residual_k(const df_ref_csr *a, int nrhs, const double *b, const double *x, const double *w);

/* Solves A x = b (rows x 3, interleaved; x the warm start on entry) by the
 * method of `opts` (NULL: defaults), checking the residual every
 * iteration: DF_REF_NOT_CONVERGED when the true residual at the end is
 * above the tolerance (x holds the last iterate). *report (may be NULL)
 * receives the figures either way; *where (may be NULL) the detail of a
 * multigrid failure. */
df_ref_code df_ref_solve(const df_ref_csr *a, const double *b, double *x, const df_solve_options *opts,
                         df_solve_report *report, df_ref_where *where);

#endif
