/* Shared by the editing solvers (arap.c, lapedit.c). Internal.
 *  - handle sets: validation against the mesh's connected components and
 *    the free / fixed split of the vertices;
 *  - host-side CSR algebra in double: restriction to rows / columns,
 *    transpose, A^T A. */
#ifndef LIBDEFORM_EDITING_H
#define LIBDEFORM_EDITING_H

#include "core/internal.h"

typedef struct df_constraints {
  size_t n, nfree, handle_count, isolated;
  uint8_t *fixed;      /* n: 1 handle, 2 isolated (kept at rest), 0 free */
  uint32_t *handles;   /* handle_count, in the caller's order */
  uint32_t *free_of;   /* n: index among the free vertices, UINT32_MAX when fixed */
  uint32_t *free_list; /* nfree: the free vertices, ascending */
} df_constraints;

/* Connected components of the graph of `L`'s off-diagonal pattern:
 * component[i] = smallest vertex index of i's component. */
df_status df_components(df_context *ctx, const df_csr *L, uint32_t **component);

/* Validates `handles` (in range, not repeated, at least one, one in every
 * component with an edge) and splits the vertices. Vertices with no
 * off-diagonal in L (isolated) are fixed at rest unless they are handles.
 * Messages start with `who`. */
df_status df_constraints_build(df_context *ctx, const char *who, const df_csr *L, const uint32_t *component,
                               const uint32_t *handles, size_t count, df_constraints *out);
void df_constraints_free(df_constraints *c);

/* Rows `rows[0..nrows)` of `a` with column j kept as col_map[j] when that
 * is not UINT32_MAX (col_map NULL keeps every column); out has `ncols`
 * columns. */
df_status df_csr_restrict(df_context *ctx, const df_csr *a, const uint32_t *rows, size_t nrows, const uint32_t *col_map,
                          size_t ncols, df_csr *out);

/* out = a^T. */
df_status df_csr_transpose(df_context *ctx, const df_csr *a, df_csr *out);

/* out = a^T a (symmetric, ascending columns), by rows of a^T (Gustavson). */
df_status df_csr_ata(df_context *ctx, const df_csr *a, df_csr *out);

/* Test hooks of host/edit/arap.c: the local step and right-hand side of the
 * context's backend for positions x (n x 3) -> R (n x 9), b (n x 3); the
 * tables both paths use; and the OpenCL closest-rotation kernel on count
 * row-major 3x3 matrices. */
struct df_arap_data;
df_status df_arap_kernel_steps(df_arap *a, const double *x, double *R, double *b);
const struct df_arap_data *df_arap_tables(const df_arap *a, const uint8_t **fixed);
df_status df_closest_rotations_cl(df_context *ctx, const float *S, float *R, size_t count);

#endif
