/* df_weights_prune: the k largest weights per vertex, renormalised and
 * optionally quantised so the integers sum exactly to the format's one,
 * and the position error that costs in a test pose. */
#include "weights/weights.h"

#include <math.h>

/* LBS of one vertex with `count` (joint, weight) pairs. */
static void blend(const float *pose, const float x[3], const uint16_t *j, const float *w, size_t count, double out[3]) {
  out[0] = out[1] = out[2] = 0;
  for (size_t i = 0; i < count; ++i) {
    const float *m = pose + 12 * (size_t)j[i];
    for (int r = 0; r < 3; ++r)
      out[r] += w[i] * ((double)m[4 * r] * x[0] + (double)m[4 * r + 1] * x[1] + (double)m[4 * r + 2] * x[2] + m[4 * r + 3]);
  }
}

df_status df_weights_prune(df_context *ctx, const df_weights_prune_desc *d, uint16_t *joints, float *weights,
                           df_weights_prune_report *report) {
  static const char *who = "df_weights_prune";
  if (!d || !joints || !weights || (d->vertex_count && !d->weights))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  const size_t n = d->vertex_count;
  const uint32_t H = d->handle_count, K = d->influences;
  if (H == 0 || H > DF_WEIGHTS_MAX_HANDLES || K == 0 || K > 8 || (unsigned)d->quantise > DF_QUANTISE_UNORM16)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %u handles (1..%u), %u influences (1..8), quantise %d", who, H,
                   DF_WEIGHTS_MAX_HANDLES, K, (int)d->quantise);
  const float *pose = d->pose;
  if (pose && d->rest_positions)
    for (size_t i = 0; i < 12 * (size_t)H; ++i)
      if (!isfinite(pose[i])) return df_fail(ctx, DF_ERR_NON_FINITE, "%s: pose matrix %zu is not finite", who, i / 12);
  const double one = d->quantise == DF_QUANTISE_UNORM8 ? 255.0 : d->quantise == DF_QUANTISE_UNORM16 ? 65535.0 : 0;
  df_weights_prune_report rep = {0, 0, 0};
  double se = 0;
  for (size_t v = 0; v < n; ++v) {
    const float *row = d->weights + v * H;
    uint16_t *jv = joints + v * K;
    float *wv = weights + v * K;
    double total = 0, kept = 0;
    for (uint32_t h = 0; h < H; ++h) {
      if (!isfinite(row[h])) return df_fail(ctx, DF_ERR_NON_FINITE, "%s: weight %u of vertex %zu is not finite", who, h, v);
      if (row[h] > 0) total += row[h];
    }
    /* selection of the K largest, ties to the lower handle */
    uint32_t got = 0;
    for (; got < K && got < H; ++got) {
      int best = -1;
      for (uint32_t h = 0; h < H; ++h) {
        int taken = 0;
        for (uint32_t q = 0; q < got && !taken; ++q) taken = jv[q] == h;
        if (!taken && (best < 0 || row[h] > row[best])) best = (int)h;
      }
      jv[got] = (uint16_t)best;
      wv[got] = row[best] > 0 ? row[best] : 0;
      kept += wv[got];
    }
    for (uint32_t q = got; q < K; ++q) jv[q] = 0, wv[q] = 0;
    if (!(kept > 0)) wv[0] = 1, kept = 1; /* every weight <= 0: all on the largest */
    rep.max_dropped = fmax(rep.max_dropped, total > 0 ? (total - kept) / total : 0);
    double q[8];
    for (uint32_t i = 0; i < K; ++i) q[i] = wv[i] / kept;
    if (one > 0) {
      /* integers summing to `one`: floors, then the largest remainders round up */
      double units[8], left = one;
      for (uint32_t i = 0; i < K; ++i) units[i] = floor(q[i] * one), left -= units[i];
      while (left > 0.5) {
        uint32_t a = 0;
        double r = -1;
        for (uint32_t i = 0; i < K; ++i)
          if (q[i] * one - units[i] > r) r = q[i] * one - units[i], a = i;
        units[a] += 1, left -= 1;
        q[a] = units[a] / one; /* its remainder is now spent */
      }
      for (uint32_t i = 0; i < K; ++i) q[i] = units[i] / one;
    }
    for (uint32_t i = 0; i < K; ++i) wv[i] = (float)q[i];
    if (pose && d->rest_positions) {
      uint16_t all[DF_WEIGHTS_MAX_HANDLES];
      for (uint32_t h = 0; h < H; ++h) all[h] = (uint16_t)h;
      double a[3], b[3];
      blend(pose, d->rest_positions + 3 * v, all, row, H, a);
      blend(pose, d->rest_positions + 3 * v, jv, wv, K, b);
      const double e2 = (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]);
      se += e2, rep.max_error = fmax(rep.max_error, sqrt(e2));
    }
  }
  rep.rms_error = n ? sqrt(se / (double)n) : 0;
  if (report) *report = rep;
  return DF_OK;
}
