/* The fused character kernel (host/rig.c): morph targets (blendshapes and
 * pose correctives alike), then linear blend skinning, for a batch of
 * bodies, reading each vertex's rest data once per BODIES bodies:
 *   y_b,v = (sum_k w_vk M_b,j(v,k)) (X0_v + sum_a W[a][b] D_target[a],v)
 * skin_common.clh (concatenated before) supplies INFLUENCES, HAS_NORMALS
 * and the float4 helpers. Work-item (v, g) owns vertex v of bodies
 * g*BODIES .. g*BODIES + BODIES - 1: every delta it loads is used BODIES
 * times, which turns a batch from a bandwidth-bound stream into an
 * arithmetic-bound one (docs/perf.md).
 *
 * deltas:  targets x vertex_count x 3 floats, target-major;
 * target:  the active targets (non-zero weight in some body of the batch);
 * w:       active x batch weights, the bodies of one target contiguous;
 * mats:    batch x joint_count matrices as four float4 columns;
 * out:     batch x vertex_count x 3. */
#ifndef BODIES
#define BODIES 8
#endif

#if HAS_NORMALS
#define RIG_NORMALS_PARAM , __global const float *restrict rest_normals, __global const float *restrict ndeltas, \
                            __global float *restrict out_normals
#else
#define RIG_NORMALS_PARAM
#endif

__kernel void morph_skin_lbs(uint vertex_count, uint batch, uint active, uint joint_count,
                             __global const float *restrict rest_positions, __global const float *restrict deltas,
                             __global const uint *restrict target, __global const float *restrict w,
                             __global const ushort *restrict joints, __global const float *restrict weights,
                             __global const float4 *restrict mats, __global float *restrict out_positions
                             OFFSETS_PARAM RIG_NORMALS_PARAM) {
  const uint v = get_global_id(0);
  const uint b0 = get_global_id(1) * BODIES;
  if (v >= vertex_count || b0 >= batch) return;
  const uint nb = min((uint)BODIES, batch - b0);
  const size_t tstride = 3 * (size_t)vertex_count;
  float4 x[BODIES];
  const float4 x0 = load_vec3(v, rest_positions);
  for (uint j = 0; j < BODIES; ++j) x[j] = x0;
#if HAS_NORMALS
  float4 n[BODIES];
  const float4 n0 = load_vec3(v, rest_normals);
  for (uint j = 0; j < BODIES; ++j) n[j] = n0;
#endif
  for (uint a = 0; a < active; ++a) {
    const size_t t = target[a] * tstride;
    const float4 d = load_vec3(v, deltas + t);
#if HAS_NORMALS
    const float4 dn = load_vec3(v, ndeltas + t);
#endif
    __global const float *wa = w + (size_t)a * batch + b0;
    for (uint j = 0; j < BODIES; ++j)
      if (j < nb) {
        x[j] += wa[j] * d;
#if HAS_NORMALS
        n[j] += wa[j] * dn;
#endif
      }
  }
  for (uint j = 0; j < BODIES; ++j) {
    if (j >= nb) break;
    __global const float4 *mb = mats + 4 * (size_t)joint_count * (b0 + j);
    cols4 m = cols_zero();
    SLOT_LOOP(k, v) { m = cols_madd(m, weights[k], mb + 4 * (size_t)joints[k]); }
    const size_t o = (b0 + j) * tstride;
    vstore3(affine_apply(m, x[j]).xyz, v, out_positions + o);
#if HAS_NORMALS
    vstore3(safe_normalize(normal_apply(m, n[j])).xyz, v, out_normals + o);
#endif
  }
}
