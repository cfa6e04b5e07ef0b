/* The node transforms of a glTF scene graph in double: TRS and matrix
 * locals, affine products, and the globals, parents before children. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"
#include "ref/xform.h"

#include <math.h>
#include <string.h>

/* Row-major 3x4 of a column-major 4x4 glTF matrix. */
void df_gltf_from_column_major(const double cm[16], double m[12]) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m[4 * r + c] = cm[4 * c + r];
}

/* M = T R S, row-major 3x4, from t, unit-normalised r (x y z w), s. */
void df_gltf_trs_matrix(const float t[3], const float q[4], const float s[3], double m[12]) {
  double x = q[0], y = q[1], z = q[2], w = q[3];
  double n = sqrt(x * x + y * y + z * z + w * w);
  if (n > 0) x /= n, y /= n, z /= n, w /= n;
  else w = 1;
  double r[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),
                 2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                 2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y)};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m[4 * i + j] = r[3 * i + j] * s[j];
    m[4 * i + 3] = t[i];
  }
}

/* c = a * b for 3x4 affine matrices (implicit last row 0 0 0 1). */
void df_gltf_affine_mul(const double a[12], const double b[12], double c[12]) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) {
      double v = a[4 * i] * b[j] + a[4 * i + 1] * b[4 + j] + a[4 * i + 2] * b[8 + j];
      c[4 * i + j] = v + (j == 3 ? a[4 * i + 3] : 0.0);
    }
  }
}

int df_gltf_affine_inverse(const double m[12], double out[12]) {
  const double a[9] = {m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]};
  const double det = df_det3(a);
  if (!(fabs(det) > 1e-300) || !isfinite(det)) return -1;
  double c[9];
  df_cofactor3(a, c); /* a^-1 = c^T / det */
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out[4 * i + j] = c[3 * j + i] / det;
    out[4 * i + 3] = -(out[4 * i] * m[3] + out[4 * i + 1] * m[7] + out[4 * i + 2] * m[11]);
  }
  return 0;
}

void df_gltf_matrix_trs(const double m[12], float t[3], float q[4], float s[3]) {
  const double a[9] = {m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]};
  double r[9], sym[9], qd[4];
  df_polar3(a, r, sym);
  df_quat_from_mat3(r, qd);
  for (int c = 0; c < 3; ++c) t[c] = (float)m[4 * c + 3], s[c] = (float)sym[4 * c];
  for (int c = 0; c < 4; ++c) q[c] = (float)qd[c];
}

void df_gltf_local_matrix(const df_gltf *g, uint32_t i, double m[12]) {
  const gltf_node_state *s = &g->state[i];
  if (s->use_matrix) memcpy(m, s->matrix, sizeof s->matrix);
  else df_gltf_trs_matrix(s->t, s->r, s->s, m);
}

/* Globals of every node, parents before children (g->order). */
void df_gltf_update_globals(df_gltf *g) {
  for (uint32_t k = 0; k < g->doc.node_count; ++k) {
    uint32_t i = g->order[k];
    double l[12];
    df_gltf_local_matrix(g, i, l);
    if (g->parent[i] < 0) memcpy(g->global + 12 * i, l, sizeof l);
    else df_gltf_affine_mul(g->global + 12 * (size_t)g->parent[i], l, g->global + 12 * i);
  }
}
