/* Reference free-form deformation in double, straight from the equations
 * (docs/algorithms.md): Bernstein and uniform cubic B-spline lattices,
 * their Jacobians, the local coordinates of a parallelepiped. Checks
 * kernels/ffd.cl. */
#ifndef LIBDEFORM_REF_FFD_H
#define LIBDEFORM_REF_FFD_H

#include <stddef.h>
#include <stdint.h>

/* Most taps per axis: a Bernstein degree of 16, or 4 for the B-spline. */
#define DF_REF_FFD_TAPS 17

/* (s, t, u) = F^-1 (x - origin), F = [S T U] given as frame[0..2] = S, T, U. */
void df_ref_ffd_local(const double origin[3], const double frame[3][3], const double x[3], double stu[3]);

/* X' at (s, t, u) for control points `points` ((L+1)(M+1)(N+1) x 3, i
 * slowest); with D non-NULL also dX'/ds, dX'/dt, dX'/du as D[0..2]. */
void df_ref_ffd_eval(const uint32_t dims[3], int bspline, const float *points, const double stu[3], double X[3],
                     double D[3][3]);

/* One point's deformation: x (3), n (3, or NULL), t (4, or NULL) to their
 * images. outside_keep: a point outside [0,1]^3 (tolerance 1e-9) is left
 * as it is. Returns 1 when the point is outside. */
int df_ref_ffd_point(const uint32_t dims[3], int bspline, const double origin[3], const double frame[3][3],
                     const float *points, int outside_keep, const float *x, const float *n, const float *t, float *xo,
                     float *no, float *to);

#endif
