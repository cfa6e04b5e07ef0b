/* bench_rbf's peer, the loop a user would write instead (issue 13): the
 * same fitted sum in plain C, OpenMP threads over the queries and SIMD over
 * the centers, built with -O3 -march=native -ffast-math -fopenmp (the
 * Makefile) so expf / logf vectorise through libmvec. thin: r^2 log r as
 * r^2 log(r^2) / 2 (0 at r = 0) plus a linear tail; else exp(-e^2 r^2). */
#include <math.h>
#include <stddef.h>

void peer_rbf(const float *c, const float *w, size_t K, const float *q, size_t Q, int thin, float e2, const float tail[4],
              float *out);

void peer_rbf(const float *c, const float *w, size_t K, const float *q, size_t Q, int thin, float e2, const float tail[4],
              float *out) {
  if (thin) {
#pragma omp parallel for schedule(static)
    for (size_t i = 0; i < Q; ++i) {
      const float x = q[3 * i], y = q[3 * i + 1], z = q[3 * i + 2];
      float s = 0;
#pragma omp simd reduction(+ : s)
      for (size_t k = 0; k < K; ++k) {
        float dx = x - c[3 * k], dy = y - c[3 * k + 1], dz = z - c[3 * k + 2], r2 = dx * dx + dy * dy + dz * dz;
        s += w[k] * 0.5f * r2 * logf(fmaxf(r2, 1e-30f));
      }
      out[i] = s + tail[0] + tail[1] * x + tail[2] * y + tail[3] * z;
    }
    return;
  }
#pragma omp parallel for schedule(static)
  for (size_t i = 0; i < Q; ++i) {
    const float x = q[3 * i], y = q[3 * i + 1], z = q[3 * i + 2];
    float s = 0;
#pragma omp simd reduction(+ : s)
    for (size_t k = 0; k < K; ++k) {
      float dx = x - c[3 * k], dy = y - c[3 * k + 1], dz = z - c[3 * k + 2];
      s += w[k] * expf(-e2 * (dx * dx + dy * dy + dz * dz));
    }
    out[i] = s;
  }
}
