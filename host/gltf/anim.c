/* Keyframe sampling as glTF 2.0 defines it (Appendix C of the spec):
 * STEP, LINEAR (slerp on the shorter arc for rotations) and CUBICSPLINE
 * (cubic Hermite with tangents scaled by the key interval; rotations
 * normalised afterwards). Times outside the keys clamp to the end keys. */
#include "core/internal.h"

#include <math.h>
#include <string.h>

/* The key interval [k, k+1] holding t (times[0] <= t < times[key_count-1]). */
static size_t find_key(const float *times, size_t key_count, double t) {
  size_t lo = 0, hi = key_count - 1; /* times[lo] <= t < times[hi] */
  while (hi - lo > 1) {
    size_t mid = lo + (hi - lo) / 2;
    if ((double)times[mid] <= t) lo = mid;
    else hi = mid;
  }
  return lo;
}

static void normalize4(float *q) {
  double n = sqrt((double)q[0] * q[0] + (double)q[1] * q[1] + (double)q[2] * q[2] + (double)q[3] * q[3]);
  if (n > 0)
    for (int c = 0; c < 4; ++c) q[c] = (float)(q[c] / n);
}

/* Shortest-path slerp in double; falls back to nlerp when nearly parallel. */
static void slerp(const float *a, const float *b, double s, float *out) {
  double d = 0, bb[4];
  for (int c = 0; c < 4; ++c) d += (double)a[c] * b[c];
  double sign = d < 0 ? -1.0 : 1.0;
  d *= sign;
  for (int c = 0; c < 4; ++c) bb[c] = sign * b[c];
  double wa, wb;
  if (d > 0.9995) {
    wa = 1.0 - s, wb = s;
  } else {
    double th = acos(d > 1 ? 1 : d), st = sin(th);
    wa = sin((1.0 - s) * th) / st;
    wb = sin(s * th) / st;
  }
  for (int c = 0; c < 4; ++c) out[c] = (float)(wa * a[c] + wb * bb[c]);
  normalize4(out);
}

df_status df_anim_sample(df_interpolation interp, const float *times, size_t key_count, const float *values,
                         uint32_t comps, int rotation, double t, float *out) {
  if (!times || !values || !out || key_count == 0 || comps == 0 || (rotation && comps != 4) ||
      (interp != DF_INTERP_LINEAR && interp != DF_INTERP_STEP && interp != DF_INTERP_CUBICSPLINE))
    return DF_ERR_INVALID_ARGUMENT;
  const size_t stride = interp == DF_INTERP_CUBICSPLINE ? 3u * comps : comps;
  const size_t vo = interp == DF_INTERP_CUBICSPLINE ? comps : 0; /* the value within a key */
  if (!(t > (double)times[0]) || key_count == 1) { /* at or before the first key (NaN too) */
    memcpy(out, values + vo, sizeof(float) * comps);
    return DF_OK;
  }
  if (t >= (double)times[key_count - 1]) {
    memcpy(out, values + stride * (key_count - 1) + vo, sizeof(float) * comps);
    return DF_OK;
  }
  size_t k = find_key(times, key_count, t);
  const double t0 = times[k], dt = (double)times[k + 1] - t0, s = (t - t0) / dt;
  const float *a = values + stride * k + vo, *b = values + stride * (k + 1) + vo;
  if (interp == DF_INTERP_STEP || t == t0) {
    memcpy(out, a, sizeof(float) * comps); /* exact at key times */
    return DF_OK;
  }
  if (interp == DF_INTERP_LINEAR) {
    if (rotation) {
      slerp(a, b, s, out);
    } else {
      for (uint32_t c = 0; c < comps; ++c) out[c] = (float)((1.0 - s) * a[c] + s * b[c]);
    }
    return DF_OK;
  }
  /* CUBICSPLINE: p(s) = h00 v_k + h10 dt b_k + h01 v_k+1 + h11 dt a_k+1, with
   * b_k the out-tangent of key k and a_k+1 the in-tangent of key k+1. */
  const float *bk = a + comps, *ak1 = b - comps;
  double s2 = s * s, s3 = s2 * s;
  double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2, h11 = s3 - s2;
  for (uint32_t c = 0; c < comps; ++c)
    out[c] = (float)(h00 * a[c] + h10 * dt * bk[c] + h01 * b[c] + h11 * dt * ak1[c]);
  if (rotation) normalize4(out);
  return DF_OK;
}
