/* Sparse Cholesky factorisation A = P^T L L^T P in double, for the solves
 * that need every entry of the solution to its own relative accuracy,
 * which no iterative solver stopped on a residual gives: the heat
 * method's screened Poisson solution spans hundreds of orders of
 * magnitude across a mesh, and its far field is what sets the distance's
 * direction there. For an M-matrix (positive diagonal, off-diagonals
 * <= 0) L's off-diagonals are <= 0 and both triangular solves add terms
 * of one sign, so they keep that accuracy.
 *
 * The ordering is geometric nested dissection over the matrix's graph
 * (recursive median splits along the longest axis of the points' box, the
 * near side of each cut its separator, ordered last); the factorisation is
 * the up-looking row-by-row algorithm over the elimination tree (Davis,
 * "Direct Methods for Sparse Linear Systems", 2006, chapter 4). */
#ifndef LIBDEFORM_REF_CHOLESKY_H
#define LIBDEFORM_REF_CHOLESKY_H

#include "sparse.h"

typedef struct df_ref_cholesky {
  size_t n;
  uint32_t *perm;        /* n: row k of L is row perm[k] of A */
  uint32_t *pinv;        /* n: A's row r is L's row pinv[r] */
  size_t *col_offsets;   /* n + 1: L by columns, the diagonal first in each */
  uint32_t *row_indices; /* col_offsets[n] */
  double *values;        /* col_offsets[n] */
} df_ref_cholesky;

/* A fill-reducing order of a's rows (perm[k]: the row placed k-th) from
 * its graph and one point (3 floats) per row. 0, or -1 out of memory. */
int df_ref_nd_order(const df_ref_csr *a, const float *points, uint32_t *perm);

/* Factors the symmetric a (both triangles stored; only the upper one
 * read) in the order perm (copied). DF_REF_OK, DF_REF_OUT_OF_MEMORY, or
 * DF_REF_NOT_SPD with where->row the row of a whose pivot was
 * where->value <= 0. */
df_ref_code df_ref_cholesky_factor(const df_ref_csr *a, const uint32_t *perm, df_ref_cholesky *out,
                                   df_ref_where *where);

/* The symbolic factorisation alone: out->perm, col_offsets and row_indices
 * (each column's rows ascending, its diagonal first) as df_ref_cholesky_factor
 * leaves them, values allocated but not set, and the elimination tree
 * (parent: n entries, UINT32_MAX at a root). DF_REF_OK or
 * DF_REF_OUT_OF_MEMORY (out then freed). */
df_ref_code df_ref_cholesky_analyse(const df_ref_csr *a, const uint32_t *perm, df_ref_cholesky *out, uint32_t *parent);

/* x = A^-1 b for k right-hand sides interleaved (b[k i + r]: row i of
 * right-hand side r; x may be b); work: k n doubles. One pass over L
 * serves all k, which is what a pass costs: it streams the factor. */
void df_ref_cholesky_solve(const df_ref_cholesky *c, size_t k, const double *b, double *x, double *work);

/* The same for a b that is 0 outside rows[0..nrows) in all its columns:
 * L's first off-diagonal row in column j is j's parent in the elimination
 * tree, and the forward solve's non-zeros are the tree paths from those
 * rows (b's reach), so it visits only them; the backward solve is whole.
 * The same x, bit for bit (the skipped entries stay exactly 0). mark: n
 * bytes, all 0 on entry and on return; cols: n entries of scratch. */
void df_ref_cholesky_solve_sparse(const df_ref_cholesky *c, size_t k, const uint32_t *rows, size_t nrows,
                                  const double *b, double *x, double *work, uint8_t *mark, uint32_t *cols);

void df_ref_cholesky_free(df_ref_cholesky *c);

#endif
