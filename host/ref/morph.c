/* Reference morphing and multi-linear skinning (contracts in morph.h). */
#include "morph.h"

#include <math.h>

void df_ref_morph_dense(size_t count, const float *base, uint32_t targets, const float *w, const float *deltas,
                        size_t stride, const uint32_t *slot, float *out) {
  for (size_t i = 0; i < count; ++i) {
    double p = base[i];
    for (uint32_t t = 0; t < targets; ++t) {
      const uint32_t s = slot ? slot[t] : t;
      if (w[t] == 0 || s == UINT32_MAX) continue;
      p += (double)w[t] * deltas[stride * s + i];
    }
    out[i] = (float)p;
  }
}

void df_ref_morph_sparse(size_t count, const uint32_t *idx, float w, const float *delta, float *out) {
  for (size_t k = 0; k < count; ++k)
    for (int c = 0; c < 3; ++c) {
      size_t o = 3 * (size_t)idx[k] + (size_t)c;
      out[o] = (float)((double)out[o] + (double)w * delta[3 * k + (size_t)c]);
    }
}

void df_ref_normalize3(float *v, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    double l = sqrt((double)v[3 * i] * v[3 * i] + (double)v[3 * i + 1] * v[3 * i + 1] + (double)v[3 * i + 2] * v[3 * i + 2]);
    if (l > 0)
      for (int c = 0; c < 3; ++c) v[3 * i + (size_t)c] = (float)(v[3 * i + (size_t)c] / l);
  }
}

void df_ref_multilinear(int animation_space, size_t n, uint32_t K, const uint16_t *joints, const double *t,
                        const double *rest, const float *mats, float *out) {
  const size_t P = animation_space ? 4 : 12;
  for (size_t v = 0; v < n; ++v) {
    double y[3] = {0, 0, 0};
    const double xh[4] = {animation_space ? 0 : rest[3 * v], animation_space ? 0 : rest[3 * v + 1],
                          animation_space ? 0 : rest[3 * v + 2], 1.0};
    for (size_t s = 0; s < K; ++s) {
      const float *M = mats + 12 * (size_t)joints[v * K + s];
      const double *ts = t + (v * K + s) * P;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) y[r] += animation_space ? M[4 * r + c] * ts[c] : M[4 * r + c] * ts[4 * r + c] * xh[c];
    }
    for (int r = 0; r < 3; ++r) out[3 * v + (size_t)r] = (float)y[r];
  }
}
