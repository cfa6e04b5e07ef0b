/* Skinning with optimised centers of rotation (Le & Hodgins 2016):
 * x' = R S (x - p) + (sum_j w_j M_j) p, p the vertex's precomputed center.
 * skin_common.clh for the shared macros, plus PAIRED and TWO_PHASE as in
 * skin_dqs.cl. Table entry e (per joint, or per (dominant, joint) pair
 * when PAIRED, its quaternion then already in the dominant's hemisphere):
 *   table[ENTRY*e + 0]       the rotation quaternion (x y z w)
 *   table[ENTRY*e + 1 .. 4]  the joint's 3x4 matrix as four float4 columns
 *   table[ENTRY*e + 5 .. 7]  TWO_PHASE: its polar scale/shear S_j's columns */
#ifndef PAIRED
#define PAIRED 0
#endif
#if TWO_PHASE
#define ENTRY 8
#else
#define ENTRY 5
#endif

__kernel void skin_cor(uint vertex_count, __global const float *restrict rest_positions,
                       __global const ushort *restrict joints, __global const float *restrict weights,
                       __global const float4 *restrict table, __global float *restrict out_positions,
                       __global const float *restrict centers OFFSETS_PARAM NORMALS_PARAM TANGENTS_PARAM) {
  uint v = get_global_id(0);
  if (v >= vertex_count) return;
  float4 q = (float4)(0.0f);
  cols4 a = cols_zero();
#if TWO_PHASE
  cols4 s = cols_zero();
#endif
#if !PAIRED
  float4 q0 = table[ENTRY * (size_t)joints[SLOT_BEGIN(v)]];
#endif
  SLOT_LOOP(k, v) {
    __global const float4 *e = table + ENTRY * (size_t)joints[k];
    float w = weights[k];
#if PAIRED
    q += w * e[0];
#else
    q += (dot(e[0], q0) < 0.0f ? -w : w) * e[0];
#endif
    a = cols_madd(a, w, e + 1);
#if TWO_PHASE
    s = cols_madd(s, w, e + 5);
#endif
  }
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
