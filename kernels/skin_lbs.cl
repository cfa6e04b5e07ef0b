/* Linear blend skinning: x' = (sum_j w_j M_j) x (skin_common.clh for the
 * macros). One work-item per vertex. joint_rows: 3 float4 rows per joint. */

__kernel void skin_lbs(uint vertex_count, __global const float *restrict rest_positions,
                       __global const ushort *restrict joints, __global const float *restrict weights,
                       __global const float4 *restrict joint_rows, __global float *restrict out_positions
                       OFFSETS_PARAM NORMALS_PARAM TANGENTS_PARAM) {
  uint v = get_global_id(0);
  if (v >= vertex_count) return;
  float4 r0 = (float4)(0.0f), r1 = (float4)(0.0f), r2 = (float4)(0.0f);
  SLOT_LOOP(k, v) {
    uint j = 3u * joints[k];
    float w = weights[k];
    r0 += w * joint_rows[j];
    r1 += w * joint_rows[j + 1];
    r2 += w * joint_rows[j + 2];
  }
  vstore3(affine_point(r0, r1, r2, vload3(v, rest_positions)), v, out_positions);
#if HAS_NORMALS
  vstore3(safe_normalize(normal_vec(r0, r1, r2, vload3(v, rest_normals))), v, out_normals);
#endif
#if HAS_TANGENTS
  float4 t = vload4(v, rest_tangents);
  store_tangent(linear_vec(r0, r1, r2, t.xyz), t.w, v, out_tangents);
#endif
}
