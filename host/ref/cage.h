/* Reference cage coordinates in double, straight from the papers
 * (docs/algorithms.md): 2D barycentric, Wachspress, mean value and
 * discrete harmonic coordinates of a polygon, 3D tetrahedron barycentric
 * and mean value coordinates of a closed triangle cage. Each writes the
 * normalised weights of one point (n values, summing to 1). Checks
 * kernels/cage.cl. */
#ifndef LIBDEFORM_REF_CAGE_H
#define LIBDEFORM_REF_CAGE_H

#include <stddef.h>
#include <stdint.h>

/* Polygon v (n x 2, counter-clockwise), point x. `p` picks the member of
 * Floater, Hormann & Kos's family w_i = (r_{i+1}^p A_{i-1} - r_i^p B_i +
 * r_{i-1}^p A_i) / (A_{i-1} A_i): 0 Wachspress, 2 discrete harmonic (both
 * for convex polygons, evaluated in product form so edges and vertices
 * need no special case). Returns 0, or -1 where the weights sum to 0 (a
 * pole: outside the polygon). */
int df_ref_cage2_family(const double *v, size_t n, const double x[2], int p, double *w);

/* Mean value coordinates (Hormann & Floater 2006: any simple polygon,
 * inside and outside, exact on edges and at vertices). */
void df_ref_cage2_mvc(const double *v, size_t n, const double x[2], double *w);

/* Barycentric coordinates of a triangle (n = 3) or a tetrahedron (the
 * cage's 4 vertices), affine everywhere: ratios of signed areas / volumes. */
void df_ref_cage2_barycentric(const double *v, const double x[2], double w[3]);
void df_ref_cage3_barycentric(const double *v, const double x[3], double w[4]);

/* Mean value coordinates of a closed, consistently oriented triangle cage
 * (Ju, Schaefer & Warren 2005, their robust evaluation): v nv x 3, tris
 * nt x 3. eps: the tolerances of the special cases (a point at a vertex,
 * on a face, in a face's plane outside it), relative to the distances.
 * Returns 0, or -1 when the weights sum to 0. */
int df_ref_cage3_mvc(const double *v, size_t nv, const uint32_t *tris, size_t nt, const double x[3], double eps,
                     double *w);

/* Green coordinates (Lipman, Levin & Cohen-Or 2008): phi (nv, per vertex)
 * and psi (nt, per face normal) of a point inside a closed,
 * outward-oriented triangle cage, so that x = sum phi_i v_i + sum psi_j
 * n_j for the rest cage; the integrals in closed form (ref/cage.c). */
void df_ref_cage3_green(const double *v, size_t nv, const uint32_t *tris, size_t nt, const double x[3], double *phi,
                        double *psi);

/* The generalised winding number of x for the triangle cage: the sum of
 * the faces' signed solid angles over 4 pi (Van Oosterom & Strackee): 1
 * inside an outward cage, 0 outside. */
double df_ref_cage3_winding(const double *v, const uint32_t *tris, size_t nt, const double x[3]);

#endif
