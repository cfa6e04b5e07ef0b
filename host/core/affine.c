/* df_affine_rotation: Rodrigues' rotation about an axis through a point,
 * as a 3x4 row-major affine (the handles file's `rotate`, the demo's bones). */
#include "deform.h"

#include <math.h>

df_status df_affine_rotation(float out[12], const float axis[3], float angle, const float origin[3]) {
  if (!out || !axis || !origin) return DF_ERR_INVALID_ARGUMENT;
  double x = axis[0], y = axis[1], z = axis[2];
  double n = sqrt(x * x + y * y + z * z);
  if (!(n > 0) || !isfinite(n) || !isfinite(angle) || !isfinite(origin[0]) || !isfinite(origin[1]) ||
      !isfinite(origin[2]))
    return DF_ERR_INVALID_ARGUMENT;
  x /= n, y /= n, z /= n;
  double c = cos(angle), s = sin(angle), k = 1.0 - c;
  double r[9] = {c + x * x * k,     x * y * k - z * s, x * z * k + y * s,
                 y * x * k + z * s, c + y * y * k,     y * z * k - x * s,
                 z * x * k - y * s, z * y * k + x * s, c + z * z * k};
  for (int i = 0; i < 3; ++i) {
    double ro = r[3 * i] * origin[0] + r[3 * i + 1] * origin[1] + r[3 * i + 2] * origin[2];
    for (int j = 0; j < 3; ++j) out[4 * i + j] = (float)r[3 * i + j];
    out[4 * i + 3] = (float)(origin[i] - ro);
  }
  return DF_OK;
}
