/* Shared inside the space-deformation wing (host/space/). Internal. */
#ifndef LIBDEFORM_SPACE_H
#define LIBDEFORM_SPACE_H

#include "core/internal.h"

/* (L+1)(M+1)(N+1), or 0 when the dims are out of bounds for the basis. */
size_t df_lattice_point_count(const uint32_t dims[3], df_ffd_basis basis);

/* The lattice's basis, dims and frame (not its points), as the reader
 * checks them; messages start with `where`. */
df_status df_lattice_check_shape(df_context *ctx, const char *where, const df_lattice *lattice);

/* Harmonic coordinates (Joshi, Meyer, DeRose, Green & Sanocki 2007) of n
 * points inside a closed triangle cage (cage.c checks it): the Laplace
 * equation on a grid of `grid` cells along the cage's longest side, one
 * right-hand side per cage vertex (three per solve), the cage's hat
 * functions at the grid nodes next to it, then trilinear lookup. Writes w
 * (n x nc). harmonic.c has the details. */
typedef struct df_harmonic_report {
  uint32_t dims[3];     /* grid cells */
  size_t unknowns;      /* interior nodes */
  size_t boundary;      /* nodes given the cage's values */
  int max_iterations;   /* over the solves */
  double max_residual;  /* true relative residual, over the solves */
} df_harmonic_report;
df_status df_harmonic_coords(df_context *ctx, const df_mesh *cage, uint32_t grid, const float *pts, size_t n, float *w,
                             df_harmonic_report *report);
/* Only the grid Laplacian those solves use (for perf/bench_cage's CHOLMOD
 * peer); free with df_csr_free. */
df_status df_harmonic_laplacian(df_context *ctx, const df_mesh *cage, uint32_t grid, df_csr *L, df_harmonic_report *report);

#endif
