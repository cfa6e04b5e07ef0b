/* Multi-linear skinning (host/mls.c): v' = X t, with X the joints' 3x4
 * matrices side by side and t the vertex's parameters. skin_common.clh
 * (concatenated before) supplies the float4 helpers. One work-item per
 * vertex, INFLUENCES fixed slots per vertex, mats as four float4 columns
 * per joint (c0 c1 c2: linear part, c3: translation).
 *   MODEL 0, animation space (Merry et al. 2006): per slot a float4 p,
 *     v' = sum_k M_k p_k = sum_k (p.x c0 + p.y c1 + p.z c2 + p.w c3);
 *   MODEL 1, multi-weight enveloping (Wang & Phillips 2002): per slot four
 *     float4 a_c (the column-c weights of the 3x4 entries, times the rest
 *     coordinate xhat_c; host-premultiplied), v' = sum_k sum_c c_c * a_kc
 *     elementwise. */
#ifndef MODEL
#define MODEL 0
#endif

__kernel void skin_multilinear(uint vertex_count, __global const ushort *restrict joints,
                               __global const float4 *restrict params, __global const float4 *restrict mats,
                               __global float *restrict out_positions) {
  const uint v = get_global_id(0);
  if (v >= vertex_count) return;
  float4 acc = (float4)(0.0f);
  _Pragma("unroll") for (uint s = 0; s < (uint)INFLUENCES; ++s) {
    const uint k = v * (uint)INFLUENCES + s;
    __global const float4 *m = mats + 4 * (size_t)joints[k];
#if MODEL == 0
    const float4 p = params[k];
    acc += p.x * m[0] + p.y * m[1] + p.z * m[2] + p.w * m[3];
#else
    __global const float4 *a = params + 4 * (size_t)k;
    acc += m[0] * a[0] + m[1] * a[1] + m[2] * a[2] + m[3] * a[3];
#endif
  }
  vstore3(acc.xyz, v, out_positions);
}
