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

/* VBLOCK consecutive vertices of BODIES bodies per work-item (CPU
 * devices, where host/rig.c picks it): per target the work-item reads
 * 3 VBLOCK contiguous floats as float8s, so 52 targets are 52 long streams
 * instead of 52 interleaved 12-byte reads per vertex (the blend_dense
 * lesson, docs/perf.md), and uses each float8 for BODIES bodies (a
 * register-blocked product, weights x deltas); then it skins its vertices
 * body by body. A last, partial block takes the scalar path. */
#ifndef VBLOCK
#define VBLOCK 32
#endif
#define VB8 (3 * VBLOCK / 8)

__kernel void morph_skin_block(uint vertex_count, uint batch, uint active, uint joint_count,
                               __global const float *restrict rest_positions, __global const float *restrict deltas,
                               __global const uint *restrict target, __global const float *restrict w,
                               __global const ushort *restrict joints, __global const float *restrict weights,
                               __global const float4 *restrict mats, __global float *restrict out_positions
                               OFFSETS_PARAM RIG_NORMALS_PARAM) {
  const uint v0 = get_global_id(0) * VBLOCK, b0 = get_global_id(1) * BODIES;
  if (v0 >= vertex_count || b0 >= batch) return;
  const uint nv = min((uint)VBLOCK, vertex_count - v0), nb = min((uint)BODIES, batch - b0);
  const size_t tstride = 3 * (size_t)vertex_count, o0 = 3 * (size_t)v0;
  float8 acc[BODIES][VB8];
#if HAS_NORMALS
  float8 nacc[BODIES][VB8];
#endif
  /* A whole block sums in acc, which only constant indices reach (the
   * loops unrolled), so a one-body block keeps it in registers; each body's
   * sums then go to a private array for the skinning loop. A last,
   * partial block sums there directly. */
  const int whole = nv == VBLOCK;
  if (whole) {
    _Pragma("unroll") for (uint i = 0; i < VB8; ++i) {
      const float8 x = vload8(i, rest_positions + o0);
      _Pragma("unroll") for (uint j = 0; j < BODIES; ++j) acc[j][i] = x;
#if HAS_NORMALS
      const float8 y = vload8(i, rest_normals + o0);
      _Pragma("unroll") for (uint j = 0; j < BODIES; ++j) nacc[j][i] = y;
#endif
    }
    for (uint a = 0; a < active; ++a) {
      const size_t t = target[a] * tstride + o0;
      __global const float *wa = w + (size_t)a * batch + b0;
      float8 wj[BODIES];
      _Pragma("unroll") for (uint j = 0; j < BODIES; ++j) wj[j] = (float8)(j < nb ? wa[j] : 0.0f);
      _Pragma("unroll") for (uint i = 0; i < VB8; ++i) {
        const float8 d = vload8(i, deltas + t);
        _Pragma("unroll") for (uint j = 0; j < BODIES; ++j) acc[j][i] = fma(wj[j], d, acc[j][i]);
#if HAS_NORMALS
        const float8 dn = vload8(i, ndeltas + t);
        _Pragma("unroll") for (uint j = 0; j < BODIES; ++j) nacc[j][i] = fma(wj[j], dn, nacc[j][i]);
#endif
      }
    }
  }
  _Pragma("unroll") for (uint j = 0; j < BODIES; ++j) {
    if (j >= nb) break;
    float s[3 * VBLOCK];
#if HAS_NORMALS
    float sn[3 * VBLOCK];
#endif
    if (whole) {
      _Pragma("unroll") for (uint i = 0; i < VB8; ++i) vstore8(acc[j][i], i, s);
#if HAS_NORMALS
      _Pragma("unroll") for (uint i = 0; i < VB8; ++i) vstore8(nacc[j][i], i, sn);
#endif
    } else {
      for (uint i = 0; i < 3 * nv; ++i) s[i] = rest_positions[o0 + i];
#if HAS_NORMALS
      for (uint i = 0; i < 3 * nv; ++i) sn[i] = rest_normals[o0 + i];
#endif
      for (uint a = 0; a < active; ++a) {
        const size_t t = target[a] * tstride + o0;
        const float wa = w[(size_t)a * batch + b0 + j];
        for (uint i = 0; i < 3 * nv; ++i) s[i] = fma(wa, deltas[t + i], s[i]);
#if HAS_NORMALS
        for (uint i = 0; i < 3 * nv; ++i) sn[i] = fma(wa, ndeltas[t + i], sn[i]);
#endif
      }
    }
    __global const float4 *mb = mats + 4 * (size_t)joint_count * (b0 + j);
    __global float *op = out_positions + (b0 + j) * tstride;
#if HAS_NORMALS
    __global float *on = out_normals + (b0 + j) * tstride;
#endif
    for (uint i = 0; i < nv; ++i) {
      const uint v = v0 + i;
      cols4 m = cols_zero();
      SLOT_LOOP(k, v) { m = cols_madd(m, weights[k], mb + 4 * (size_t)joints[k]); }
      const float4 x = (float4)(s[3 * i], s[3 * i + 1], s[3 * i + 2], 0.0f);
      vstore3(affine_apply(m, x).xyz, v, op);
#if HAS_NORMALS
      const float4 nn = (float4)(sn[3 * i], sn[3 * i + 1], sn[3 * i + 2], 0.0f);
      vstore3(safe_normalize(normal_apply(m, nn)).xyz, v, on);
#endif
    }
  }
}
