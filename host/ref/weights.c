/* Reference skinning weights (ref/weights.h). Written for clarity. */
#include "weights.h"

#include <math.h>

double df_ref_segment_distance(const double x[3], const float a[3], const float b[3]) {
  double ab[3], ax[3], ll = 0, t = 0;
  for (int c = 0; c < 3; ++c) ab[c] = (double)b[c] - a[c], ax[c] = x[c] - a[c], ll += ab[c] * ab[c];
  if (ll > 0) {
    for (int c = 0; c < 3; ++c) t += ax[c] * ab[c];
    t /= ll;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
  }
  double d2 = 0;
  for (int c = 0; c < 3; ++c) {
    const double e = ax[c] - t * ab[c];
    d2 += e * e;
  }
  return sqrt(d2);
}

static double handle_distance(const df_ref_handles *h, uint32_t k, const double x[3]) {
  double best = INFINITY;
  for (uint32_t s = h->offsets[k]; s < h->offsets[k + 1]; ++s) {
    const double e = df_ref_segment_distance(x, h->segments + 6 * (size_t)s, h->segments + 6 * (size_t)s + 3);
    if (e < best) best = e;
  }
  return best;
}

void df_ref_handle_distances(const df_ref_handles *h, const float x[3], double *d) {
  const double xd[3] = {x[0], x[1], x[2]};
  for (uint32_t k = 0; k < h->count; ++k) d[k] = handle_distance(h, k, xd);
}

/* Two passes (the sum, then the row), as the kernel does: no row buffer. */
void df_ref_distance_weights(const df_ref_handles *h, const float x[3], int nearest, double power, double eps,
                             double inv_scale, float *w) {
  const double xd[3] = {x[0], x[1], x[2]};
  double sum = 0, best = INFINITY;
  uint32_t arg = 0;
  for (uint32_t k = 0; k < h->count; ++k) {
    const double d = handle_distance(h, k, xd);
    if (d < best) best = d, arg = k;
    sum += 1.0 / (pow(d * inv_scale, power) + eps);
  }
  for (uint32_t k = 0; k < h->count; ++k)
    w[k] = nearest ? (float)(k == arg) : (float)(1.0 / (pow(handle_distance(h, k, xd) * inv_scale, power) + eps) / sum);
}
