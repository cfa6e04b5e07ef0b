/* Direct delta mush (Le & Lewis 2019), per frame: vertex i sums
 * Q_i = sum_e M_j(e) Omega_e over its kept entries (host/skin/ddm.c), fits
 * the rigid motion of its smoothed neighbourhood from Q_i (Kabsch: the
 * closest rotation of the cross-covariance block) and moves its rest
 * position by it. rotation.clh comes first.
 *   omega: per entry three float4s (00 01 02 03 | 11 12 13 22 | 23 33 - -)
 *          of the symmetric 4x4, KEEP entries per vertex;
 *   rows:  per joint the 3x4 matrix's rows, three float4s. */
#ifndef KEEP
#define KEEP 8
#endif
#ifndef HAS_NORMALS
#define HAS_NORMALS 0
#endif
#ifndef HAS_TANGENTS
#define HAS_TANGENTS 0
#endif

DF_INLINE float4 safe_unit(float4 v) {
  float l = dot(v, v);
  return l > 0.0f ? v * rsqrt(l) : (float4)(0.0f);
}

/* Vertex v's fit, up to the rotation: `at` the transposed cross-covariance
 * block A^T (closest_rotation's input), p and q the neighbourhood's
 * centroids, t0 the offset the coordinates are centred by; fit == 0 when
 * the vertex has nothing to fit (its output is then its rest position). */
typedef struct ddm_fit {
  mat3 at;
  float4 x, p, q, t0;
  int fit;
} ddm_fit;

DF_INLINE ddm_fit ddm_prepare(uint v, __global const float *rest, __global const ushort *joints,
                              __global const float4 *omega, __global const float4 *rows) {
  ddm_fit f;
  /* Omega is centred on the rest position x (host/ref/ddm.c): a joint maps
   * local rest coordinates by [A | A x + t - t0], t0 the first entry's
   * A x + t, added back at the end; float then carries the neighbourhood's
   * spread, not the coordinates' size */
  const float4 x = (float4)(vload3(v, rest), 1.0f);
  __global const float4 *m0p = rows + 3 * (size_t)joints[(size_t)v * KEEP];
  const float4 t0 = (float4)(dot(m0p[0], x), dot(m0p[1], x), dot(m0p[2], x), 0.0f);
  float4 q0 = (float4)(0.0f), q1 = q0, q2 = q0, q3 = q0; /* Q's rows */
  for (uint e = 0; e < KEEP; ++e) {
    size_t at = (size_t)v * KEEP + e;
    float4 a = omega[3 * at], b = omega[3 * at + 1], c = omega[3 * at + 2];
    float4 o0 = a, o1 = (float4)(a.y, b.x, b.y, b.z), o2 = (float4)(a.z, b.y, b.w, c.x), o3 = (float4)(a.w, b.z, c.x, c.y);
    __global const float4 *m = rows + 3 * (size_t)joints[at];
    float4 m0 = m[0], m1 = m[1], m2 = m[2];
    m0.w = dot(m0, x) - t0.x, m1.w = dot(m1, x) - t0.y, m2.w = dot(m2, x) - t0.z;
    q0 += m0.x * o0 + m0.y * o1 + m0.z * o2 + m0.w * o3;
    q1 += m1.x * o0 + m1.y * o1 + m1.z * o2 + m1.w * o3;
    q2 += m2.x * o0 + m2.y * o1 + m2.z * o2 + m2.w * o3;
    q3 += o3;
  }
  const float s = q3.w;
  f.x = x, f.t0 = t0, f.fit = s > 0.0f;
  f.p = f.q = (float4)(0.0f);
  f.at = mat3_zero();
  if (f.fit) {
    float inv = 1.0f / s;
    f.p = (float4)(q3.xyz * inv, 0.0f), f.q = (float4)(q0.w, q1.w, q2.w, 0.0f) * inv;
    /* A = Q_xx / s - q p^T; closest_rotation(S) fits S^T's rotation, so pass A^T */
    float4 a0 = (float4)(q0.xyz * inv, 0.0f) - f.q.x * f.p, a1 = (float4)(q1.xyz * inv, 0.0f) - f.q.y * f.p,
           a2 = (float4)(q2.xyz * inv, 0.0f) - f.q.z * f.p;
    f.at.r0 = (float4)(a0.x, a1.x, a2.x, 0.0f);
    f.at.r1 = (float4)(a0.y, a1.y, a2.y, 0.0f);
    f.at.r2 = (float4)(a0.z, a1.z, a2.z, 0.0f);
  }
  return f;
}

/* Vertex v's outputs from its fit and rotation r (the identity when
 * nothing was fitted). */
DF_INLINE void ddm_store(uint v, const ddm_fit *f, mat3 r, __global float *out_positions
#if HAS_NORMALS
                         , __global const float *rest_normals, __global float *out_normals
#endif
#if HAS_TANGENTS
                         , __global const float *rest_tangents, __global float *out_tangents
#endif
) {
  /* the vertex is the local origin: x' = R 0 + t + t0; nothing to fit: the rest position */
  vstore3((f->fit ? f->q - mat3_vec(r, f->p) + f->t0 : f->x).xyz, v, out_positions);
#if HAS_NORMALS
  vstore3(safe_unit(mat3_vec(r, (float4)(vload3(v, rest_normals), 0.0f))).xyz, v, out_normals);
#endif
#if HAS_TANGENTS
  float4 tg = vload4(v, rest_tangents);
  float4 ot = safe_unit(mat3_vec(r, (float4)(tg.xyz, 0.0f)));
  ot.w = tg.w;
  vstore4(ot, v, out_tangents);
#endif
}

#if HAS_NORMALS
#define DDM_NORMALS_PARAM , __global const float *restrict rest_normals, __global float *restrict out_normals
#define DDM_NORMALS_ARG , rest_normals, out_normals
#else
#define DDM_NORMALS_PARAM
#define DDM_NORMALS_ARG
#endif
#if HAS_TANGENTS
#define DDM_TANGENTS_PARAM , __global const float *restrict rest_tangents, __global float *restrict out_tangents
#define DDM_TANGENTS_ARG , rest_tangents, out_tangents
#else
#define DDM_TANGENTS_PARAM
#define DDM_TANGENTS_ARG
#endif

__kernel void ddm_skin(uint n, __global const float *restrict rest, __global const ushort *restrict joints,
                       __global const float4 *restrict omega, __global const float4 *restrict rows,
                       __global float *restrict out_positions DDM_NORMALS_PARAM DDM_TANGENTS_PARAM) {
  uint v = get_global_id(0);
  if (v >= n) return;
  const ddm_fit f = ddm_prepare(v, rest, joints, omega, rows);
  ddm_store(v, &f, f.fit ? closest_rotation(f.at) : mat3_identity(), out_positions DDM_NORMALS_ARG DDM_TANGENTS_ARG);
}

/* 8 vertices per work-item (CPU devices; host/skin/ddm.c picks it,
 * DF_SKIN_KERNEL=block|vertex overrides): the 8 rotations in the lanes of
 * closest_rotation8 (rotation.clh), ARAP's local step's SVD. A vertex
 * with nothing to fit puts a zero matrix in its lane, whose rotation is
 * the identity, as above. */
__kernel void ddm_skin8(uint n, __global const float *restrict rest, __global const ushort *restrict joints,
                        __global const float4 *restrict omega, __global const float4 *restrict rows,
                        __global float *restrict out_positions DDM_NORMALS_PARAM DDM_TANGENTS_PARAM) {
  const uint v0 = get_global_id(0) * 8;
  if (v0 >= n) return;
  ddm_fit f[8];
  float sv[9][8], (*svp)[8] = sv;
  zero_lanes(svp);
  for (uint l = 0; l < 8 && v0 + l < n; ++l) {
    f[l] = ddm_prepare(v0 + l, rest, joints, omega, rows);
    put_lane(svp, l, f[l].at);
  }
  float8 s[9], r[9];
  for (int k = 0; k < 9; ++k) s[k] = vload8(0, sv[k]);
  closest_rotation8(s, r);
  for (int k = 0; k < 9; ++k) vstore8(r[k], 0, sv[k]);
  for (uint l = 0; l < 8 && v0 + l < n; ++l)
    ddm_store(v0 + l, &f[l], get_lane(svp, l), out_positions DDM_NORMALS_ARG DDM_TANGENTS_ARG);
}
