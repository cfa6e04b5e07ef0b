/* Rigid-transform math in double precision, straight from the definitions:
 * 3x3 polar decomposition, rotation matrix <-> quaternion, quaternion and
 * dual-quaternion products. Quaternions are (x, y, z, w); dual quaternions
 * are (real[4], dual[4]). Used by the reference path and by the host when it
 * prepares per-joint data for the kernels. */
#ifndef LIBDEFORM_REF_XFORM_H
#define LIBDEFORM_REF_XFORM_H

/* Eigen-decomposition of a symmetric 3x3 matrix (row-major) by cyclic Jacobi
 * rotations: a = V diag(lambda) V^T, eigenvalues sorted descending, V's
 * columns the eigenvectors. */
void df_sym3_eigen(const double a[9], double lambda[3], double v[9]);

/* Polar decomposition a = r s (row-major 3x3), r a rotation (det +1), s
 * symmetric. A reflection in `a` ends up in s (a negative eigenvalue);
 * a singular `a` still gives a rotation. */
void df_polar3(const double a[9], double r[9], double s[9]);

double df_det3(const double a[9]);
/* Cofactor matrix (= det(a) * a^-T), defined for singular a too. */
void df_cofactor3(const double a[9], double c[9]);

/* Unit quaternion (x,y,z,w) of a rotation matrix (Shepperd's method), w >= 0. */
void df_quat_from_mat3(const double r[9], double q[4]);
/* Hamilton product a*b. */
void df_quat_mul(const double a[4], const double b[4], double out[4]);

/* Unit dual quaternion of x -> r x + t: real = q(r), dual = 1/2 (t,0) q. */
void df_dq_from_rigid(const double r[9], const double t[3], double dq[8]);
/* Dual-quaternion product a*b. */
void df_dq_mul(const double a[8], const double b[8], double out[8]);

/* 3x4 row-major float affine -> double 3x3 + translation. */
void df_affine_split(const float m[12], double a[9], double t[3]);

/* |a^T a - I|_max > tol: the linear part is not a rotation (scale/shear). */
int df_has_scale_or_shear(const double a[9], double tol);

#endif
