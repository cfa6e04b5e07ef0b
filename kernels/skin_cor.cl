/* Skinning with optimised centers of rotation (Le & Hodgins 2016):
 * x' = R S (x - p) + (sum_j w_j M_j) p, p the vertex's precomputed center.
 * skin_common.clh for the shared macros, plus PAIRED and TWO_PHASE as in
 * skin_dqs.cl. Table entry e (per joint, or per (dominant, joint) pair
 * when PAIRED, its quaternion then already in the dominant's hemisphere):
 *   table[ENTRY*e + 0 .. 3]  the joint's 3x4 matrix as four float4 columns,
 *                            their w lanes the rotation quaternion (x y z w)
 *   table[ENTRY*e + 4 .. 6]  TWO_PHASE: its polar scale/shear S_j's columns
 * With the quaternion in the matrix's unused lanes, one weighted sum of
 * four float4s blends both: an influence costs what it costs LBS. */
#ifndef PAIRED
#define PAIRED 0
#endif
#if TWO_PHASE
#define ENTRY 7
#else
#define ENTRY 4
#endif

__kernel void skin_cor(uint vertex_count, __global const float *restrict rest_positions,
                       __global const ushort *restrict joints, __global const float *restrict weights,
                       __global const float4 *restrict table, __global float *restrict out_positions,
                       __global const float *restrict centers OFFSETS_PARAM NORMALS_PARAM TANGENTS_PARAM) {
  uint v = get_global_id(0);
  if (v >= vertex_count) return;
  cols4 a = cols_zero();
#if TWO_PHASE
  cols4 s = cols_zero();
#endif
#if !PAIRED
  /* the kernel picks each quaternion's hemisphere: a flipped one is
     added with +w by the blend, so 2w of it comes off here */
  __global const float4 *e0 = table + ENTRY * (size_t)joints[SLOT_BEGIN(v)];
  const float4 q0 = (float4)(e0[0].w, e0[1].w, e0[2].w, e0[3].w);
  float4 flip = (float4)(0.0f);
#endif
  SLOT_LOOP(k, v) {
    __global const float4 *e = table + ENTRY * (size_t)joints[k];
    const float w = weights[k];
    a = cols_madd(a, w, e);
#if !PAIRED
    const float4 qj = (float4)(e[0].w, e[1].w, e[2].w, e[3].w);
    flip += (dot(qj, q0) < 0.0f ? 2.0f * w : 0.0f) * qj;
#endif
#if TWO_PHASE
    s = cols_madd(s, w, e + 4);
#endif
  }
  float4 q = (float4)(a.c0.w, a.c1.w, a.c2.w, a.c3.w);
#if !PAIRED
  q -= flip;
#endif
  /* q . q_dominant >= w_dominant > 0: the norm never vanishes */
  q *= rsqrt(dot(q, q));
  float4 p = load_vec3(v, centers);
  float4 x = load_vec3(v, rest_positions) - p;
#if TWO_PHASE
  x = linear_apply(s, x);
#endif
  vstore3((quat_rotate(q, x) + affine_apply(a, p)).xyz, v, out_positions);
  STORE_ROTATED_FRAME(q, v);
}
