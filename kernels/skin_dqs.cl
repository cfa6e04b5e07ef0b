/* Dual quaternion skinning (Kavan et al. 2008), skin_common.clh for the
 * macros, plus:
 *   TWO_PHASE 0/1: joints carry scale/shear; x_s = (sum w_j S_j) x first
 *                  (S_j as 3 float4 rows in `scale_rows`), then DQS.
 * dq: per joint (real xyzw, dual xyzw) as 2 float4, unit, from the rigid
 * part. The dominant influence of each vertex is its first slot (the host
 * sorts influences by weight). */
#ifndef TWO_PHASE
#define TWO_PHASE 0
#endif
#if TWO_PHASE
#define SCALE_PARAM , __global const float4 *restrict scale_rows
#else
#define SCALE_PARAM
#endif

/* Rotation of x by unit quaternion (qv, qw): x + 2 qv x (qv x x + qw x). */
inline float3 quat_rotate(float3 qv, float qw, float3 x) {
  return x + 2.0f * cross(qv, cross(qv, x) + qw * x);
}

__kernel void skin_dqs(uint vertex_count, __global const float *restrict rest_positions,
                       __global const ushort *restrict joints, __global const float *restrict weights,
                       __global const float4 *restrict dq, __global float *restrict out_positions
                       OFFSETS_PARAM NORMALS_PARAM TANGENTS_PARAM SCALE_PARAM) {
  uint v = get_global_id(0);
  if (v >= vertex_count) return;
  float4 q0 = dq[2u * joints[SLOT_BEGIN(v)]];
  float4 br = (float4)(0.0f), bd = (float4)(0.0f);
#if TWO_PHASE
  float4 s0 = (float4)(0.0f), s1 = (float4)(0.0f), s2 = (float4)(0.0f);
#endif
  SLOT_LOOP(k, v) {
    uint j = joints[k];
    float w = weights[k];
    float4 qr = dq[2u * j];
    /* Antipodality: blend in the hemisphere of the dominant influence. */
    float ws = dot(qr, q0) < 0.0f ? -w : w;
    br += ws * qr;
    bd += ws * dq[2u * j + 1u];
#if TWO_PHASE
    s0 += w * scale_rows[3u * j];
    s1 += w * scale_rows[3u * j + 1u];
    s2 += w * scale_rows[3u * j + 2u];
#endif
  }
  /* br . q0 >= w_dominant > 0, so the norm never vanishes. */
  float inv = rsqrt(dot(br, br));
  br *= inv;
  bd *= inv;
  float3 x = vload3(v, rest_positions);
#if TWO_PHASE
  x = linear_vec(s0, s1, s2, x);
#endif
  /* Translation 2 vec(d r*) = 2 (rw dv - dw rv + rv x dv); the component of
   * bd along br drops out of it, so dividing by |br| is the full unit
   * dual-quaternion normalisation for this formula. */
  float3 t = 2.0f * (br.w * bd.xyz - bd.w * br.xyz + cross(br.xyz, bd.xyz));
  vstore3(quat_rotate(br.xyz, br.w, x) + t, v, out_positions);
#if HAS_NORMALS
  float3 n = vload3(v, rest_normals);
#if TWO_PHASE
  n = normal_vec(s0, s1, s2, n);
#endif
  vstore3(safe_normalize(quat_rotate(br.xyz, br.w, n)), v, out_normals);
#endif
#if HAS_TANGENTS
  float4 tg = vload4(v, rest_tangents);
  float3 tv = tg.xyz;
#if TWO_PHASE
  tv = linear_vec(s0, s1, s2, tv);
#endif
  store_tangent(quat_rotate(br.xyz, br.w, tv), tg.w, v, out_tangents);
#endif
}
