/* Delta mush (Mancewicz et al. 2014), per frame after LBS (host/skin/dmush.c):
 *   dm_pack    the LBS output (packed float3) as float4 rows for the
 *              smoothing, which is csr_spmv3 (sparse.cl) with the matrix
 *              (1 - step) I + step W, `iterations` times;
 *   dm_apply   each vertex's frame on the smoothed surface (normal: the sum
 *              of its faces' cross products; tangent: towards the frame
 *              neighbour the host chose at rest, projected off the normal;
 *              for 0xffffffff, or when either vanishes, the rotation of the
 *              vertex's blended joint quaternions (rot: one per joint, in
 *              the dominant influence's hemisphere, as the reference);
 *              then x = s + F^T delta, normals and tangents F^T of their
 *              rest frame coordinates. */
/* skin_common.clh comes first (INFLUENCES, SLOT_LOOP, cross4, quat_rotate). */

__kernel void dm_pack(uint n, __global const float *restrict in, __global float4 *restrict out) {
  uint v = get_global_id(0);
  if (v >= n) return;
  out[v] = (float4)(vload3(v, in), 0.0f);
}

DF_INLINE float4 frame_apply(float4 t, float4 b, float4 nm, float3 l) { return t * l.x + b * l.y + nm * l.z; }

__kernel void dm_apply(uint n, __global const float4 *restrict s, __global const uint *restrict vf_offsets,
                       __global const uint *restrict vf, __global const uint *restrict tris,
                       __global const uint *restrict frame_neighbour, __global const float *restrict deltas,
                       __global float *restrict out_positions, __global const ushort *restrict joints,
                       __global const float *restrict weights, __global const float4 *restrict rot OFFSETS_PARAM
#if HAS_NORMALS
                       , __global const float *restrict local_normals, __global float *restrict out_normals
#endif
#if HAS_TANGENTS
                       , __global const float *restrict local_tangents, __global const float *restrict rest_tangents,
                       __global float *restrict out_tangents
#endif
) {
  uint v = get_global_id(0);
  if (v >= n) return;
  float4 x = s[v];
  float4 nm = (float4)(0.0f);
  for (uint i = vf_offsets[v], e = vf_offsets[v + 1]; i < e; ++i) {
    uint f = vf[i];
    float4 a = s[tris[3 * f]], b = s[tris[3 * f + 1]], c = s[tris[3 * f + 2]];
    nm += cross4(b - a, c - a);
  }
  float4 t = (float4)(0.0f), bt = (float4)(0.0f);
  uint q = frame_neighbour[v];
  float nl = dot(nm, nm);
  int ok = nl > 0.0f && q != 0xffffffffu;
  if (ok) {
    nm *= rsqrt(nl);
    t = s[q] - x;
    t -= dot(t, nm) * nm;
    float tl = dot(t, t);
    ok = tl > 0.0f;
    if (ok) t *= rsqrt(tl);
  }
  if (ok) {
    bt = cross4(nm, t);
  } else { /* the skinning's own rotation */
    float4 q0 = rot[joints[SLOT_BEGIN(v)]], r = (float4)(0.0f);
    SLOT_LOOP(k, v) {
      float4 qj = rot[joints[k]];
      float w = weights[k];
      r += (dot(qj, q0) < 0.0f ? -w : w) * qj;
    }
    r *= rsqrt(dot(r, r));
    t = quat_rotate(r, (float4)(1.0f, 0.0f, 0.0f, 0.0f));
    bt = quat_rotate(r, (float4)(0.0f, 1.0f, 0.0f, 0.0f));
    nm = quat_rotate(r, (float4)(0.0f, 0.0f, 1.0f, 0.0f));
  }
  vstore3((x + frame_apply(t, bt, nm, vload3(v, deltas))).xyz, v, out_positions);
#if HAS_NORMALS
  float4 on = frame_apply(t, bt, nm, vload3(v, local_normals));
  float ol = dot(on, on);
  vstore3((ol > 0.0f ? on * rsqrt(ol) : (float4)(0.0f)).xyz, v, out_normals);
#endif
#if HAS_TANGENTS
  float4 ot = frame_apply(t, bt, nm, vload3(v, local_tangents));
  float tl2 = dot(ot, ot);
  ot = tl2 > 0.0f ? ot * rsqrt(tl2) : (float4)(0.0f);
  ot.w = rest_tangents[4 * v + 3];
  vstore4(ot, v, out_tangents);
#endif
}
