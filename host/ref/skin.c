/* Reference LBS and DQS in double. See skin.h. */
#include "skin.h"

#include "xform.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define SCALE_TOL 1e-5

static void slots(const df_ref_skin_data *d, size_t v, size_t *begin, size_t *end) {
  if (d->offsets) {
    *begin = d->offsets[v];
    *end = d->offsets[v + 1];
  } else {
    *begin = v * d->influences;
    *end = *begin + d->influences;
  }
}

static float *at(float *base, size_t stride, size_t v) { return (float *)((char *)base + stride * v); }

static void mat3_vec(const double a[9], const double x[3], double o[3]) {
  for (int i = 0; i < 3; ++i) o[i] = a[i * 3] * x[0] + a[i * 3 + 1] * x[1] + a[i * 3 + 2] * x[2];
}

static void store_unit(float *dst, const double x[3]) {
  double n = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
  double s = n > 0 ? 1.0 / n : 0.0; /* degenerate: zero vector, never NaN */
  for (int i = 0; i < 3; ++i) dst[i] = (float)(x[i] * s);
}

/* The inverse transpose of `a` applied to n, up to a positive factor:
 * cofactor(a) n * sign(det a). Defined (possibly zero) for singular a. */
static void normal_transform(const double a[9], const double n[3], double o[3]) {
  double c[9];
  df_cofactor3(a, c);
  mat3_vec(c, n, o);
  if (df_det3(a) < 0)
    for (int i = 0; i < 3; ++i) o[i] = -o[i];
}

double df_ref_lbs_det_ratio(const df_ref_skin_data *d, const float *mats, size_t v) {
  size_t b, e;
  slots(d, v, &b, &e);
  double a[9] = {0}, f = 0;
  for (size_t k = b; k < e; ++k) {
    const float *mj = mats + 12 * (size_t)d->joints[k];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) a[3 * i + j] += d->weights[k] * (double)mj[4 * i + j];
  }
  for (int i = 0; i < 9; ++i) f += a[i] * a[i];
  return f > 0 ? fabs(df_det3(a)) / (f * sqrt(f)) : 0.0;
}

void df_ref_skin_lbs(const df_ref_skin_data *d, const float *mats, const df_ref_skin_out *out) {
  for (size_t v = 0; v < d->vertex_count; ++v) {
    size_t b, e;
    slots(d, v, &b, &e);
    double m[12] = {0};
    for (size_t k = b; k < e; ++k) {
      double w = d->weights[k];
      const float *mj = mats + 12 * (size_t)d->joints[k];
      for (int i = 0; i < 12; ++i) m[i] += w * mj[i];
    }
    double a[9], t[3];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) a[i * 3 + j] = m[i * 4 + j];
      t[i] = m[i * 4 + 3];
    }
    double x[3] = {d->positions[3 * v], d->positions[3 * v + 1], d->positions[3 * v + 2]}, y[3];
    mat3_vec(a, x, y);
    float *p = at(out->positions, out->position_stride, v);
    for (int i = 0; i < 3; ++i) p[i] = (float)(y[i] + t[i]);
    if (d->normals && out->normals) {
      double n[3] = {d->normals[3 * v], d->normals[3 * v + 1], d->normals[3 * v + 2]}, o[3];
      normal_transform(a, n, o);
      store_unit(at(out->normals, out->normal_stride, v), o);
    }
    if (d->tangents && out->tangents) {
      double tg[3] = {d->tangents[4 * v], d->tangents[4 * v + 1], d->tangents[4 * v + 2]}, o[3];
      mat3_vec(a, tg, o);
      float *dst = at(out->tangents, out->tangent_stride, v);
      store_unit(dst, o);
      dst[3] = d->tangents[4 * v + 3];
    }
  }
}

int df_ref_needs_two_phase(const float *mats, uint32_t joint_count) {
  for (uint32_t j = 0; j < joint_count; ++j) {
    double a[9], t[3];
    df_affine_split(mats + 12 * (size_t)j, a, t);
    if (df_has_scale_or_shear(a, SCALE_TOL)) return 1;
  }
  return 0;
}

/* v' = q v q-bar* with v = 1 + e(0, x): the vector part of the dual part. */
static void dq_transform_point(const double q[8], const double x[3], double o[3]) {
  double vq[8] = {0, 0, 0, 1, x[0], x[1], x[2], 0};
  double conj[8] = {-q[0], -q[1], -q[2], q[3], q[4], q[5], q[6], -q[7]}; /* q* (conjugation III) */
  double t1[8], t2[8];
  df_dq_mul(q, vq, t1);
  df_dq_mul(t1, conj, t2);
  o[0] = t2[4], o[1] = t2[5], o[2] = t2[6];
}

static void quat_rotate(const double q[4], const double x[3], double o[3]) {
  double xq[4] = {x[0], x[1], x[2], 0}, qc[4] = {-q[0], -q[1], -q[2], q[3]}, t[4], r[4];
  df_quat_mul(q, xq, t);
  df_quat_mul(t, qc, r);
  o[0] = r[0], o[1] = r[1], o[2] = r[2];
}

/* The slot of the largest weight among [b, e) (the first of equals). */
static size_t dominant_slot(const df_ref_skin_data *d, size_t b, size_t e) {
  size_t dom = b;
  for (size_t k = b; k < e; ++k)
    if (d->weights[k] > d->weights[dom]) dom = k;
  return dom;
}

int df_ref_skin_dqs(const df_ref_skin_data *d, const float *mats, uint32_t joint_count, const df_ref_skin_out *out,
                    int *two_phase_out) {
  int two_phase = df_ref_needs_two_phase(mats, joint_count);
  if (two_phase_out) *two_phase_out = two_phase;
  double *dq = malloc(sizeof(double) * 8 * (joint_count ? joint_count : 1));
  double *sc = malloc(sizeof(double) * 9 * (joint_count ? joint_count : 1));
  if (!dq || !sc) {
    free(dq);
    free(sc);
    return -1;
  }
  for (uint32_t j = 0; j < joint_count; ++j) {
    double a[9], t[3], r[9];
    df_affine_split(mats + 12 * (size_t)j, a, t);
    if (two_phase) {
      df_polar3(a, r, sc + 9 * (size_t)j);
      df_dq_from_rigid(r, t, dq + 8 * (size_t)j);
    } else {
      df_dq_from_rigid(a, t, dq + 8 * (size_t)j);
    }
  }
  for (size_t v = 0; v < d->vertex_count; ++v) {
    size_t b, e;
    slots(d, v, &b, &e);
    /* Antipodality: flip each dual quaternion into the hemisphere of the
     * vertex's dominant (largest-weight) influence. */
    const double *q0 = dq + 8 * (size_t)d->joints[dominant_slot(d, b, e)];
    double bq[8] = {0}, s[9] = {0};
    for (size_t k = b; k < e; ++k) {
      double w = d->weights[k];
      const double *qj = dq + 8 * (size_t)d->joints[k];
      double dot = q0[0] * qj[0] + q0[1] * qj[1] + q0[2] * qj[2] + q0[3] * qj[3];
      double ws = dot < 0 ? -w : w;
      for (int i = 0; i < 8; ++i) bq[i] += ws * qj[i];
      if (two_phase)
        for (int i = 0; i < 9; ++i) s[i] += w * sc[9 * (size_t)d->joints[k] + i];
    }
    /* Normalise as a dual number: q / |q| with |q| = |r| + e (r.d)/|r|. */
    double nr = sqrt(bq[0] * bq[0] + bq[1] * bq[1] + bq[2] * bq[2] + bq[3] * bq[3]);
    double rd = bq[0] * bq[4] + bq[1] * bq[5] + bq[2] * bq[6] + bq[3] * bq[7];
    double u[8];
    for (int i = 0; i < 4; ++i) {
      u[i] = bq[i] / nr;
      u[4 + i] = bq[4 + i] / nr - bq[i] * rd / (nr * nr * nr);
    }
    double x[3] = {d->positions[3 * v], d->positions[3 * v + 1], d->positions[3 * v + 2]}, y[3];
    if (two_phase) {
      double xs[3];
      mat3_vec(s, x, xs);
      memcpy(x, xs, sizeof xs);
    }
    dq_transform_point(u, x, y);
    float *p = at(out->positions, out->position_stride, v);
    for (int i = 0; i < 3; ++i) p[i] = (float)y[i];
    if (d->normals && out->normals) {
      double n[3] = {d->normals[3 * v], d->normals[3 * v + 1], d->normals[3 * v + 2]}, ns[3], o[3];
      if (two_phase) normal_transform(s, n, ns);
      else memcpy(ns, n, sizeof n);
      quat_rotate(u, ns, o);
      store_unit(at(out->normals, out->normal_stride, v), o);
    }
    if (d->tangents && out->tangents) {
      double tg[3] = {d->tangents[4 * v], d->tangents[4 * v + 1], d->tangents[4 * v + 2]}, ts[3], o[3];
      if (two_phase) mat3_vec(s, tg, ts);
      else memcpy(ts, tg, sizeof tg);
      quat_rotate(u, ts, o);
      float *dst = at(out->tangents, out->tangent_stride, v);
      store_unit(dst, o);
      dst[3] = d->tangents[4 * v + 3];
    }
  }
  free(dq);
  free(sc);
  return 0;
}

void df_ref_dqs_rotations(const float *mats, uint32_t joint_count, double *q) {
  const int two_phase = df_ref_needs_two_phase(mats, joint_count);
  for (uint32_t j = 0; j < joint_count; ++j) {
    double a[9], t[3], r[9], s[9];
    df_affine_split(mats + 12 * (size_t)j, a, t);
    if (two_phase) df_polar3(a, r, s);
    else memcpy(r, a, sizeof r);
    df_quat_from_mat3(r, q + 4 * (size_t)j);
  }
}

double df_ref_dqs_margin(const df_ref_skin_data *d, const double *q, size_t v) {
  size_t b, e;
  slots(d, v, &b, &e);
  const double *q0 = q + 4 * (size_t)d->joints[dominant_slot(d, b, e)];
  double margin = INFINITY;
  for (size_t k = b; k < e; ++k) {
    if (d->weights[k] == 0) continue;
    const double *qj = q + 4 * (size_t)d->joints[k];
    margin = fmin(margin, fabs(q0[0] * qj[0] + q0[1] * qj[1] + q0[2] * qj[2] + q0[3] * qj[3]));
  }
  return margin;
}

/* 3x3 rotation (row-major) of the unit quaternion (x, y, z, w). */
static void quat_to_mat3(const double q[4], double r[9]) {
  double x = q[0], y = q[1], z = q[2], w = q[3];
  r[0] = 1 - 2 * (y * y + z * z), r[1] = 2 * (x * y - z * w), r[2] = 2 * (x * z + y * w);
  r[3] = 2 * (x * y + z * w), r[4] = 1 - 2 * (x * x + z * z), r[5] = 2 * (y * z - x * w);
  r[6] = 2 * (x * z - y * w), r[7] = 2 * (y * z + x * w), r[8] = 1 - 2 * (x * x + y * y);
}

int df_ref_skin_cor(const df_ref_skin_data *d, const float *centers, const float *mats, uint32_t joint_count,
                    const df_ref_skin_out *out) {
  const int two_phase = df_ref_needs_two_phase(mats, joint_count);
  double *q = malloc(sizeof(double) * 4 * (joint_count ? joint_count : 1));
  double *sc = malloc(sizeof(double) * 9 * (joint_count ? joint_count : 1));
  if (!q || !sc) {
    free(q);
    free(sc);
    return -1;
  }
  df_ref_dqs_rotations(mats, joint_count, q); /* the polar rotations' quaternions when two-phase */
  for (uint32_t j = 0; two_phase && j < joint_count; ++j) {
    double a[9], t[3], r[9];
    df_affine_split(mats + 12 * (size_t)j, a, t);
    df_polar3(a, r, sc + 9 * (size_t)j);
  }
  for (size_t v = 0; v < d->vertex_count; ++v) {
    size_t b, e;
    slots(d, v, &b, &e);
    const double *q0 = q + 4 * (size_t)d->joints[dominant_slot(d, b, e)];
    double bq[4] = {0}, s[9] = {0}, m[12] = {0};
    for (size_t k = b; k < e; ++k) {
      double w = d->weights[k];
      const double *qj = q + 4 * (size_t)d->joints[k];
      double dot = q0[0] * qj[0] + q0[1] * qj[1] + q0[2] * qj[2] + q0[3] * qj[3];
      for (int i = 0; i < 4; ++i) bq[i] += (dot < 0 ? -w : w) * qj[i];
      const float *mj = mats + 12 * (size_t)d->joints[k];
      for (int i = 0; i < 12; ++i) m[i] += w * mj[i];
      if (two_phase)
        for (int i = 0; i < 9; ++i) s[i] += w * sc[9 * (size_t)d->joints[k] + i];
    }
    double nq = sqrt(bq[0] * bq[0] + bq[1] * bq[1] + bq[2] * bq[2] + bq[3] * bq[3]), r[9];
    for (int i = 0; i < 4; ++i) bq[i] /= nq;
    quat_to_mat3(bq, r);
    if (!two_phase) s[0] = s[4] = s[8] = 1;
    const float *c = centers + 3 * v;
    double x[3], xs[3], y[3];
    for (int i = 0; i < 3; ++i) x[i] = (double)d->positions[3 * v + (size_t)i] - c[i];
    mat3_vec(s, x, xs);
    mat3_vec(r, xs, y);
    float *p = at(out->positions, out->position_stride, v);
    for (int i = 0; i < 3; ++i) /* LBS at the center */
      p[i] = (float)(y[i] + m[4 * i] * c[0] + m[4 * i + 1] * c[1] + m[4 * i + 2] * c[2] + m[4 * i + 3]);
    if (d->normals && out->normals) {
      double n[3] = {d->normals[3 * v], d->normals[3 * v + 1], d->normals[3 * v + 2]}, ns[3], o[3];
      normal_transform(s, n, ns);
      mat3_vec(r, ns, o);
      store_unit(at(out->normals, out->normal_stride, v), o);
    }
    if (d->tangents && out->tangents) {
      double tg[3] = {d->tangents[4 * v], d->tangents[4 * v + 1], d->tangents[4 * v + 2]}, ts[3], o[3];
      mat3_vec(s, tg, ts);
      mat3_vec(r, ts, o);
      float *dst = at(out->tangents, out->tangent_stride, v);
      store_unit(dst, o);
      dst[3] = d->tangents[4 * v + 3];
    }
  }
  free(q);
  free(sc);
  return 0;
}
