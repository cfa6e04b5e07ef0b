/* Reference ARAP (Sorkine & Alexa 2007; spokes-and-rims: Chao et al. 2010)
 * in double precision, straight from the equations of docs/algorithms.md.
 * Checks the kernels of kernels/arap.cl and runs the reference backend. */
#ifndef LIBDEFORM_REF_ARAP_H
#define LIBDEFORM_REF_ARAP_H

#include <stddef.h>
#include <stdint.h>

/* The mesh data both paths use. Ring of i: ring_cols[ring_offsets[i] ..
 * ring_offsets[i+1]) with cotan weights ring_w (w_ij = -L_ij). Triangles
 * tris (3 per triangle) with tw (3 per triangle: half-cotangent of the
 * edge opposite each corner); vertex i's triangles vt[vt_offsets[i] ..
 * vt_offsets[i+1]). */
typedef struct df_arap_data {
  size_t n, triangles;
  const double *rest;  /* n x 3 */
  const uint32_t *ring_offsets, *ring_cols;
  const double *ring_w;
  const uint32_t *tris;
  const double *tw;
  const uint32_t *vt_offsets, *vt;
  int rims; /* 0 spokes, 1 spokes and rims */
} df_arap_data;

/* R = V U^T for S = U Sigma V^T (the rotation maximising tr(R S)), with
 * det R = +1 by flipping the singular vectors of the smallest singular
 * value when needed. Row-major 3x3. Identity for S = 0. */
void df_ref_closest_rotation(const double s[9], double r[9]);

/* Covariance S_i of vertex i (row-major 3x3) for positions x (n x 3). */
void df_ref_arap_covariance(const df_arap_data *d, const double *x, size_t i, double s[9]);

/* Local step: R (n x 9) from the current positions x. */
void df_ref_arap_local(const df_arap_data *d, const double *x, double *R);

/* Right-hand side b (n x 3) for the free vertices (fixed[i] != 0 gives 0),
 * with the fixed vertices' columns moved to the right using x. */
void df_ref_arap_rhs(const df_arap_data *d, const uint8_t *fixed, const double *x, const double *R, double *b);

/* The energy for positions x and rotations R (n x 9); _range: the terms
 * of the cells of vertices [v0, v1) only (the energy in pieces). */
double df_ref_arap_energy(const df_arap_data *d, const double *x, const double *R);
/* The sum of |w| over the energy's terms: with the coordinates' magnitude
 * P, 3 (2 u P)^2 times this is the energy that rounding the positions to a
 * precision u alone gives (an absolute stopping floor). */
double df_ref_arap_weight_sum(const df_arap_data *d);
double df_ref_arap_energy_range(const df_arap_data *d, const double *x, const double *R, size_t v0, size_t v1);

#endif
