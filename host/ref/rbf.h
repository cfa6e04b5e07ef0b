/* Reference RBF evaluation in double (checks kernels/rbf.cl). */
#ifndef LIBDEFORM_REF_RBF_H
#define LIBDEFORM_REF_RBF_H

#include <stddef.h>
#include <stdint.h>

/* phi(r) for kernel 0 Gaussian, 1 inverse multiquadric, 2 r^power (odd),
 * 3 r^power log r (even), shape eps. */
double df_ref_rbf_phi(int kernel, int power, double eps, double r);

/* out (q x m) = sum_k w_k phi(|x - c_k|) + tail, tail -1 / 0 / 1 with
 * coefficients (1 + dim) x m as in kernels/rbf.cl. */
void df_ref_rbf_eval(int kernel, int power, double eps, int tail, uint32_t dim, uint32_t m, size_t nc,
                     const double *centers, const double *weights, const double *tail_coef, size_t nq,
                     const float *queries, float *out);

#endif
