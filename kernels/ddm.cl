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

__kernel void ddm_skin(uint n, __global const float *restrict rest, __global const ushort *restrict joints,
                       __global const float4 *restrict omega, __global const float4 *restrict rows,
                       __global float *restrict out_positions
#if HAS_NORMALS
                       , __global const float *restrict rest_normals, __global float *restrict out_normals
#endif
#if HAS_TANGENTS
                       , __global const float *restrict rest_tangents, __global float *restrict out_tangents
#endif
) {
  uint v = get_global_id(0);
  if (v >= n) return;
  /* Omega is centred on the rest position x (host/ref/ddm.c): a joint maps
   * local rest coordinates by [A | A x + t - t0], t0 the first entry's
   * A x + t, added back at the end; float then carries the neighbourhood's
   * spread, not the coordinates' size */
  float4 x = (float4)(vload3(v, rest), 1.0f);
  __global const float4 *m0p = rows + 3 * (size_t)joints[(size_t)v * KEEP];
  float4 t0 = (float4)(dot(m0p[0], x), dot(m0p[1], x), dot(m0p[2], x), 0.0f);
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
  float s = q3.w;
  mat3 r;
  r.r0 = (float4)(1.0f, 0.0f, 0.0f, 0.0f), r.r1 = (float4)(0.0f, 1.0f, 0.0f, 0.0f), r.r2 = (float4)(0.0f, 0.0f, 1.0f, 0.0f);
  float4 t = (float4)(0.0f);
  if (s > 0.0f) {
    float inv = 1.0f / s;
    float4 p = (float4)(q3.xyz * inv, 0.0f), q = (float4)(q0.w, q1.w, q2.w, 0.0f) * inv;
    /* A = Q_xx / s - q p^T; closest_rotation(S) fits S^T's rotation, so pass A^T */
    float4 a0 = (float4)(q0.xyz * inv, 0.0f) - q.x * p, a1 = (float4)(q1.xyz * inv, 0.0f) - q.y * p,
           a2 = (float4)(q2.xyz * inv, 0.0f) - q.z * p;
    mat3 at;
    at.r0 = (float4)(a0.x, a1.x, a2.x, 0.0f);
    at.r1 = (float4)(a0.y, a1.y, a2.y, 0.0f);
    at.r2 = (float4)(a0.z, a1.z, a2.z, 0.0f);
    r = closest_rotation(at);
    t = q - mat3_vec(r, p);
  }
  /* the vertex is the local origin: x' = R 0 + t + t0; nothing to fit: the rest position */
  vstore3((s > 0.0f ? t + t0 : x).xyz, v, out_positions);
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
