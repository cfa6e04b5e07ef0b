/* Supernodal sparse Cholesky: the numeric factorisation of
 * ref/cholesky.c's A = P^T L L^T P by dense blocks. Consecutive columns of
 * L whose patterns nest (column j's rows are column j + 1's and j itself:
 * the separators of nested dissection, where the fill is) form a
 * supernode, factored left-looking (Ng & Peyton 1993): the updates from
 * every earlier supernode whose rows reach it, as dense products gathered
 * once per pair and scattered by a row map, then a dense Cholesky of the
 * block. The analysis (elimination tree, pattern) is the reference's, and
 * the factor comes out in its layout (df_ref_cholesky: by columns, the
 * diagonal first), so df_ref_cholesky_solve serves both; the two factors
 * agree to rounding (tests/test_geodesic.c checks it).
 *
 * Reads row perm[j] of a for column j's entries at and below j: a must be
 * symmetric (both triangles stored), as every caller's is. */
#ifndef LIBDEFORM_SOLVE_SUPERNODAL_H
#define LIBDEFORM_SOLVE_SUPERNODAL_H

#include "ref/cholesky.h"

/* As df_ref_cholesky_factor: DF_REF_OK, DF_REF_OUT_OF_MEMORY, or
 * DF_REF_NOT_SPD with where->row the row of a whose pivot was where->value
 * <= 0 (out freed on failure). */
df_ref_code df_supernodal_factor(const df_ref_csr *a, const uint32_t *perm, df_ref_cholesky *out, df_ref_where *where);

/* The same with supernodes cut at max_cols columns (1..256; others: 256),
 * for the tests: every cut gives the same factor to rounding. */
df_ref_code df_supernodal_factor_cut(const df_ref_csr *a, const uint32_t *perm, size_t max_cols, df_ref_cholesky *out,
                                     df_ref_where *where);

#endif
