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

/* Reference: y = A x in double, nrhs interleaved as above. */
void df_ref_csr_mul(const df_csr *a, int nrhs, const double *x, double *y);

#endif
