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
 *   BLOCK     1: VB vertices per work-item, the tail in lanes (skin_common.clh).
 * dq entries: two float4s, (real xyzw, dual xyzw) of a unit dual quaternion. */
#ifndef PAIRED
#define PAIRED 0
#endif
#if TWO_PHASE
#define SCALE_PARAM , __global const float4 *restrict scales
#define SCALE_FN , __global const float4 *scales
#define SCALE_ARG , scales
#else
#define SCALE_PARAM
#define SCALE_FN
#define SCALE_ARG
#endif

/* The block form (BLOCK 1, CPU devices): a work-item takes VB
 * vertices, blends each one's tables in float4 as above, then runs the
 * quaternion tail (normalisation, rotation, the stores' normalisations) on
 * all VB at once in float8 lanes, one lane per vertex. One vertex's tail is
 * a chain of dependent shuffles and a square root that the out-of-order
 * window overlaps for only a few vertices (docs/perf.md); in lanes it is
 * plain full-width arithmetic. */
#ifndef BLOCK
#define BLOCK 0
#endif
#define VB 8
/* lanes.clh (concatenated before skin_common.clh) has vec8 and its arithmetic */
typedef struct quat8 {
  float8 x, y, z, w;
} quat8;

#define LANES8(a, c) (float8)(a[0].c, a[1].c, a[2].c, a[3].c, a[4].c, a[5].c, a[6].c, a[7].c)
DF_INLINE vec8 vec8_of(const float4 a[VB]) {
  vec8 r = {LANES8(a, x), LANES8(a, y), LANES8(a, z)};
  return r;
}
DF_INLINE quat8 quat8_of(const float4 a[VB]) {
  quat8 r = {LANES8(a, x), LANES8(a, y), LANES8(a, z), LANES8(a, w)};
  return r;
}
/* lane i of a back into a[i].xyz (w = 0) */
#define UNLANE8(a, o, i) a[i] = (float4)((o).x.s##i, (o).y.s##i, (o).z.s##i, 0.0f)
DF_INLINE void vec8_to(vec8 o, float4 a[VB]) {
  UNLANE8(a, o, 0);
  UNLANE8(a, o, 1);
  UNLANE8(a, o, 2);
  UNLANE8(a, o, 3);
  UNLANE8(a, o, 4);
  UNLANE8(a, o, 5);
  UNLANE8(a, o, 6);
  UNLANE8(a, o, 7);
}
/* the vector part */
DF_INLINE vec8 quat8_vec(quat8 q) {
  vec8 r = {q.x, q.y, q.z};
  return r;
}
/* quat_rotate in lanes: x + 2 r x (r x x + r.w x) */
DF_INLINE vec8 quat8_rotate(quat8 r, vec8 x) {
  const vec8 rv = quat8_vec(r);
  vec8 c = vec8_madd(r.w, x, cross8(rv, x));
  return vec8_madd((float8)(2.0f), cross8(rv, c), x);
}
DF_INLINE quat8 quat8_scale(quat8 q, float8 s) {
  quat8 r = {q.x * s, q.y * s, q.z * s, q.w * s};
  return r;
}
DF_INLINE float8 quat8_norm2(quat8 q) { return q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w; }

/* 8 consecutive vertices' xyz (24 floats from p) as lanes, and back. */
DF_INLINE vec8 vec8_load24(__global const float *p) {
  const float8 a = vload8(0, p), b = vload8(1, p), c = vload8(2, p);
  vec8 r = {shuffle2(shuffle2(a, b, (uint8)(0, 3, 6, 9, 12, 15, 0, 0)), c, (uint8)(0, 1, 2, 3, 4, 5, 10, 13)),
            shuffle2(shuffle2(a, b, (uint8)(1, 4, 7, 10, 13, 0, 0, 0)), c, (uint8)(0, 1, 2, 3, 4, 8, 11, 14)),
            shuffle2(shuffle2(a, b, (uint8)(2, 5, 8, 11, 14, 0, 0, 0)), c, (uint8)(0, 1, 2, 3, 4, 9, 12, 15))};
  return r;
}
DF_INLINE void vec8_store24(vec8 o, __global float *p) {
  /* a = x0 y0 z0 x1 y1 z1 x2 y2, b = z2 x3 y3 z3 x4 y4 z4 x5, c = y5 z5 x6 y6 z6 x7 y7 z7 */
  const float8 xy = shuffle2(o.x, o.y, (uint8)(0, 8, 1, 9, 2, 10, 3, 11));  /* x0 y0 x1 y1 x2 y2 x3 y3 */
  const float8 xy2 = shuffle2(o.x, o.y, (uint8)(4, 12, 5, 13, 6, 14, 7, 15)); /* x4 y4 .. x7 y7 */
  vstore8(shuffle2(xy, o.z, (uint8)(0, 1, 8, 2, 3, 9, 4, 5)), 0, p);
  vstore8(shuffle2(shuffle2(xy, o.z, (uint8)(10, 6, 7, 11, 12, 0, 0, 0)), xy2, (uint8)(0, 1, 2, 3, 8, 9, 4, 10)), 1, p);
  vstore8(shuffle2(xy2, o.z, (uint8)(3, 13, 4, 5, 14, 6, 7, 15)), 2, p);
}

/* Block form: the stores of the rotated frame from the lanes' unit
 * quaternion q and the per-vertex inputs nb[] / tb[] (already scaled when
 * TWO_PHASE), tw[] the tangents' handedness. */
#if HAS_NORMALS
#define STORE_ROTATED_NORMALS8(q, v0)                                                      \
  do {                                                                                    \
    float4 o_[VB];                                                                        \
    vec8_to(vec8_safe_normalize(quat8_rotate((q), vec8_of(nb))), o_);                     \
    _Pragma("unroll") for (uint i_ = 0; i_ < VB; ++i_) if ((v0) + i_ < vertex_count)      \
        vstore3(o_[i_].xyz, (v0) + i_, out_normals);                                      \
  } while (0)
#else
#define STORE_ROTATED_NORMALS8(q, v0) (void)0
#endif
#if HAS_TANGENTS
#define STORE_ROTATED_TANGENTS8(q, v0)                                                     \
  do {                                                                                    \
    float4 o_[VB];                                                                        \
    vec8_to(vec8_safe_normalize(quat8_rotate((q), vec8_of(tb))), o_);                     \
    _Pragma("unroll") for (uint i_ = 0; i_ < VB; ++i_) if ((v0) + i_ < vertex_count) {    \
      o_[i_].w = tw[i_];                                                                  \
      vstore4(o_[i_], (v0) + i_, out_tangents);                                           \
    }                                                                                     \
  } while (0)
#else
#define STORE_ROTATED_TANGENTS8(q, v0) (void)0
#endif

/* r, d: vertex v's blended dual quaternion (not normalised). */
#if PAIRED
#define DQS_BLEND(v, r, d)                                    \
  do {                                                        \
    SLOT_LOOP(k, v) {                                         \
      __global const float4 *q_ = dq + 2 * (size_t)joints[k]; \
      float w_ = weights[k];                                  \
      r += w_ * q_[0];                                        \
      d += w_ * q_[1];                                        \
    }                                                         \
  } while (0)
#else
/* Antipodality: blend in the hemisphere of the dominant influence. */
#define DQS_BLEND(v, r, d)                                    \
  do {                                                        \
    float4 q0_ = dq[2 * (size_t)joints[SLOT_BEGIN(v)]];       \
    SLOT_LOOP(k, v) {                                         \
      __global const float4 *q_ = dq + 2 * (size_t)joints[k]; \
      float w_ = weights[k];                                  \
      float4 qr_ = q_[0];                                     \
      w_ = dot(qr_, q0_) < 0.0f ? -w_ : w_;                   \
      r += w_ * qr_;                                          \
      d += w_ * q_[1];                                        \
    }                                                         \
  } while (0)
#endif

#if BLOCK
/* Vertices v0 .. v0 + VB - 1, `full` when all of them exist (a constant
 * after inlining: the last block clamps its reads and guards its stores).
 * No restrict here (the kernel's own parameters have it): Oclgrind 21.10
 * cannot run the noalias scopes that inlining a restrict parameter makes. */
DF_INLINE void dqs_block(const int full, const uint v0, uint vertex_count, __global const float *rest_positions,
                         __global const ushort *joints, __global const float *weights, __global const float4 *dq,
                         __global float *out_positions OFFSETS_FN NORMALS_FN TANGENTS_FN SCALE_FN) {
  float4 rb[VB], db[VB];
#if TWO_PHASE
  float4 xb[VB];
#endif
#if HAS_NORMALS
  float4 nb[VB];
#endif
#if HAS_TANGENTS
  float4 tb[VB];
  float tw[VB];
#endif
  /* The lanes past the end repeat the last vertex and are not stored. */
  _Pragma("unroll") for (uint i = 0; i < VB; ++i) {
    const uint v = full ? v0 + i : min(v0 + i, vertex_count - 1u);
    float4 r = (float4)(0.0f), d = (float4)(0.0f);
    DQS_BLEND(v, r, d);
    rb[i] = r;
    db[i] = d;
#if TWO_PHASE
    cols4 s = cols_zero();
    SLOT_LOOP(k, v) { s = cols_madd(s, weights[k], scales + 4 * (size_t)joints[k]); }
    xb[i] = linear_apply(s, load_vec3(v, rest_positions));
#endif
#if HAS_NORMALS
    nb[i] = SCALED_NORMAL(load_vec3(v, rest_normals));
#endif
#if HAS_TANGENTS
    float4 tg = vload4(v, rest_tangents);
    tb[i] = SCALED_TANGENT((float4)(tg.xyz, 0.0f));
    tw[i] = tg.w;
#endif
  }
#if TWO_PHASE
  const vec8 x = vec8_of(xb);
#else
  vec8 x;
  if (full) {
    x = vec8_load24(rest_positions + 3 * (size_t)v0);
  } else {
    float4 xl[VB];
    _Pragma("unroll") for (uint i = 0; i < VB; ++i) xl[i] = load_vec3(min(v0 + i, vertex_count - 1u), rest_positions);
    x = vec8_of(xl);
  }
#endif
  /* the tail of the vertex form, lane by lane */
  quat8 r = quat8_of(rb), d = quat8_of(db);
  const float8 inv = rsqrt(quat8_norm2(r));
  r = quat8_scale(r, inv);
  d = quat8_scale(d, inv);
  vec8 t = {r.w * d.x - d.w * r.x, r.w * d.y - d.w * r.y, r.w * d.z - d.w * r.z};
  t = vec8_add(t, cross8(quat8_vec(r), quat8_vec(d)));
  const vec8 o = vec8_madd((float8)(2.0f), t, quat8_rotate(r, x));
  if (full) {
    vec8_store24(o, out_positions + 3 * (size_t)v0);
  } else {
    float4 ob[VB];
    vec8_to(o, ob);
    _Pragma("unroll") for (uint i = 0; i < VB; ++i) if (v0 + i < vertex_count) vstore3(ob[i].xyz, v0 + i, out_positions);
  }
  STORE_ROTATED_NORMALS8(r, v0);
  STORE_ROTATED_TANGENTS8(r, v0);
}
#endif

__kernel void skin_dqs(uint vertex_count, __global const float *restrict rest_positions,
                       __global const ushort *restrict joints, __global const float *restrict weights,
                       __global const float4 *restrict dq, __global float *restrict out_positions
                       OFFSETS_PARAM NORMALS_PARAM TANGENTS_PARAM SCALE_PARAM) {
#if !BLOCK
  uint v = get_global_id(0);
  if (v >= vertex_count) return;
  float4 r = (float4)(0.0f), d = (float4)(0.0f);
  DQS_BLEND(v, r, d);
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
#else
  const uint v0 = get_global_id(0) * VB;
  if (v0 >= vertex_count) return;
#define DQS_BLOCK_ARGS \
  vertex_count, rest_positions, joints, weights, dq, out_positions OFFSETS_ARG NORMALS_ARG TANGENTS_ARG SCALE_ARG
  if (v0 + VB <= vertex_count) dqs_block(1, v0, DQS_BLOCK_ARGS);
  else dqs_block(0, v0, DQS_BLOCK_ARGS);
#endif
}
