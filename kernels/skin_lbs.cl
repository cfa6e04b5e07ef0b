/* Linear blend skinning: x' = (sum_j w_j M_j) x (skin_common.clh for the
 * macros). One work-item per vertex. mats: four float4 columns per joint,
 * (m00 m10 m20 0 | m01 m11 m21 0 | m02 m12 m22 0 | t 0). */

__kernel void skin_lbs(uint vertex_count, __global const float *restrict rest_positions,
                       __global const ushort *restrict joints, __global const float *restrict weights,
                       __global const float4 *restrict mats, __global float *restrict out_positions
                       OFFSETS_PARAM NORMALS_PARAM TANGENTS_PARAM) {
  uint v = get_global_id(0);
  if (v >= vertex_count) return;
  cols4 a = cols_zero();
  SLOT_LOOP(k, v) { a = cols_madd(a, weights[k], mats + 4 * (size_t)joints[k]); }
  vstore3(affine_apply(a, load_vec3(v, rest_positions)).xyz, v, out_positions);
#if HAS_NORMALS
  vstore3(safe_normalize(normal_apply(a, load_vec3(v, rest_normals))).xyz, v, out_normals);
#endif
#if HAS_TANGENTS
  float4 t = vload4(v, rest_tangents);
  store_tangent(linear_apply(a, (float4)(t.xyz, 0.0f)), t.w, v, out_tangents);
#endif
}
