/* Device-resident sparse matrices, their products and iterative solves
 * (kernels/sparse.cl), checked against ref/sparse.h and ref/amg.h. Internal:
 * the Laplacian, ARAP and interpolation solvers build on it. */
#ifndef LIBDEFORM_SOLVE_SPMAT_H
#define LIBDEFORM_SOLVE_SPMAT_H

#include "core/internal.h"
#include "ref/amg.h"
#include "ref/sparse.h"

/* deform.h's df_csr seen as the reference's df_ref_csr (the same fields)
 * and back; DF_REF_CSR(a) is a pointer valid for the enclosing statement
 * or block. */
static inline const df_ref_csr *df_ref_csr_view(const df_csr *a, df_ref_csr *tmp) {
  *tmp = (df_ref_csr){a->rows, a->cols, a->row_offsets, a->col_indices, a->values};
  return tmp;
}
#define DF_REF_CSR(a) df_ref_csr_view((a), &(df_ref_csr){0})
static inline df_csr df_csr_of_ref(const df_ref_csr *a) {
  return (df_csr){a->rows, a->cols, a->row_offsets, a->col_indices, a->values};
}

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

/* The reference backend's solve (ref/sparse.h's df_ref_solve on `a`),
 * with the message a failure deserves. */
df_status df_solve_reference(df_context *ctx, const df_csr *a, const double *b, double *x,
                             const df_solve_options *opts, df_solve_report *report);

/* The multigrid hierarchy of `a` (ref/amg.h), with the message a failure
 * deserves. */
df_status df_amg_build(df_context *ctx, const df_csr *a, df_amg **out);

/* Turns a reference code into a df_status and a message on ctx; `opts`
 * and `report` (may be NULL) for a solve's figures. */
df_status df_ref_code_status(df_context *ctx, df_ref_code code, const df_ref_where *where,
                             const df_solve_options *opts, const df_solve_report *report);

/* Test hooks: one device V-cycle z = M^-1 r (building the hierarchy of `a`,
 * m's matrix, when needed); the level sizes (returns the level count). */
df_status df_spmat_amg_apply(df_spmat *m, const df_csr *a, const double *r, double *z);
int df_spmat_amg_levels(const df_spmat *m, size_t *sizes);

#endif
