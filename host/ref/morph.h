/* Reference morphing in double: blendshapes (dense and sparse targets) and
 * the multi-linear skinning models, straight from the definitions of
 * docs/algorithms.md. Check kernels/blendshape.cl, kernels/morph_skin.cl
 * and kernels/multilinear.cl. */
#ifndef LIBDEFORM_REF_MORPH_H
#define LIBDEFORM_REF_MORPH_H

#include <stddef.h>
#include <stdint.h>

/* out[i] = base[i] + sum_t w[t] deltas[stride * slot(t) + i] for i below
 * count, summed in double and rounded to float once; slot(t) = slot[t]
 * (slot NULL: t), and targets with w[t] = 0 or slot UINT32_MAX skipped. */
void df_ref_morph_dense(size_t count, const float *base, uint32_t targets, const float *w, const float *deltas,
                        size_t stride, const uint32_t *slot, float *out);

/* out[3 idx[k] + c] += w delta[3 k + c] for k below count, in double,
 * rounded to float per target (the order the kernel adds sparse targets). */
void df_ref_morph_sparse(size_t count, const uint32_t *idx, float w, const float *delta, float *out);

/* Scales each of n 3-vectors to unit length in double (zero stays zero). */
void df_ref_normalize3(float *v, size_t n);

/* Multi-linear skinning of n vertices with K slots each: y_v = sum_s
 * M_j(v,s) t(v,s), where M is 3x4 row-major (mats: joints x 12) and t is
 * per slot either a 4-vector (animation space: y = M t) or a 3x4 matrix
 * applied entrywise to the rest point (multi-weight enveloping:
 * y_r = sum_c M_rc t_rc x_c, x = (rest, 1)). out: n x 3. */
void df_ref_multilinear(int animation_space, size_t n, uint32_t K, const uint16_t *joints, const double *t,
                        const double *rest, const float *mats, float *out);

#endif
