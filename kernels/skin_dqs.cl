/* Dual quaternion skinning (Kavan et al. 2008); skin_common.clh for the
 * shared macros, plus:
 *   PAIRED    1: `joints` holds, per slot, an index into a per-frame table
 *                of dual quaternions already flipped into the hemisphere of
 *                the vertex's dominant joint (one entry per distinct
 *                (dominant joint, joint) pair, built by the host), so the
 *                blend is a plain weighted sum;
 *             0: `joints` holds joint indices and the kernel flips each
 *                dual quaternion against the dominant one itself.
 *   TWO_PHASE 1: joints carry scale/shear; x_s = (sum w_j S_j) x first
 *                (S_j as four float4 columns in `scales`, indexed like `dq`),
 *                then DQS of the rigid parts.
 * dq entries: two float4s, (real xyzw, dual xyzw) of a unit dual quaternion. */
#ifndef PAIRED
#define PAIRED 0
#endif
#if TWO_PHASE
#define SCALE_PARAM , __global const float4 *restrict scales
#else
#define SCALE_PARAM
#endif

__kernel void skin_dqs(uint vertex_count, __global const float *restrict rest_positions,
                       __global const ushort *restrict joints, __global const float *restrict weights,
                       __global const float4 *restrict dq, __global float *restrict out_positions
                       OFFSETS_PARAM NORMALS_PARAM TANGENTS_PARAM SCALE_PARAM) {
  uint v = get_global_id(0);
  if (v >= vertex_count) return;
  float4 r = (float4)(0.0f), d = (float4)(0.0f);
#if PAIRED
  SLOT_LOOP(k, v) {
    __global const float4 *q = dq + 2 * (size_t)joints[k];
    float w = weights[k];
    r += w * q[0];
    d += w * q[1];
  }
#else
  /* Antipodality: blend in the hemisphere of the dominant influence. */
  float4 q0 = dq[2 * (size_t)joints[SLOT_BEGIN(v)]];
  SLOT_LOOP(k, v) {
    __global const float4 *q = dq + 2 * (size_t)joints[k];
    float w = weights[k];
    float4 qr = q[0];
    w = dot(qr, q0) < 0.0f ? -w : w;
    r += w * qr;
    d += w * q[1];
  }
#endif
  /* r . q_dominant >= w_dominant > 0, so the norm never vanishes. The
   * translation 2 vec(d r*) = 2 (rw dv - dw rv + rv x dv) ignores the part
   * of d along r, so dividing by |r| is the whole unit normalisation here. */
  float inv = rsqrt(dot(r, r));
  r *= inv;
  d *= inv;
  /* w lane: 2 (rw dw - dw rw + 0) = 0 */
  float4 t = 2.0f * (r.w * d - d.w * r + cross4(r, d));
  float4 x = load_vec3(v, rest_positions);
#if TWO_PHASE
  cols4 s = cols_zero();
  SLOT_LOOP(k, v) { s = cols_madd(s, weights[k], scales + 4 * (size_t)joints[k]); }
  x = linear_apply(s, x);
#endif
  vstore3((quat_rotate(r, x) + t).xyz, v, out_positions);
  STORE_ROTATED_FRAME(r, v);
}
