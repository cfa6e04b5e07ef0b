/* Free-form deformation (Sederberg & Parry 1986), one point per work-item.
 * The host has already put every point in the lattice's local coordinates
 * (s, t, u) (in double, at create) with w = 1 for points to move and 0 for
 * points kept in place (outside the lattice, DF_FFD_OUTSIDE_KEEP). Per
 * frame only the control points change:
 *   X' = sum_i B_i(s) sum_j B_j(t) sum_k B_k(u) P_ijk,
 * summed innermost along u. With JACOBIAN the same nest also sums the
 * partial derivatives D_s, D_t, D_u of X'; normals are then
 * cof(D) m with m = sign(det F) F^T n precomputed, tangents D q with
 * q = F^-1 t (ref/ffd.c derives both).
 *
 * Bernstein (default): degrees DL, DM, DN fixed at build time (the loops
 * unroll); ctrl is the (DL+1)(DM+1)(DN+1) grid. BSPLINE: uniform cubic,
 * segs = (L, M, N) segments, 4 taps per axis; ctrl is the grid grown by
 * one phantom layer on every side ((L+3)(M+3)(N+3), phantoms filled by the
 * host as 2 P_0 - P_1).
 *
 * ffd_eval_lanes (Bernstein): eight points per work-item in float8 lanes, the
 * control points broadcast. PoCL does not vectorise across work-items, so
 * the one-point kernel runs scalar code (docs/perf.md: 64x the floor at
 * 1M points, 3 x 3 x 3); the lanes kernel is what a CPU device runs. */

#ifdef BSPLINE
#define TS 4
#define TT 4
#define TU 4
#else
#define TS (DL + 1)
#define TT (DM + 1)
#define TU (DN + 1)
#endif

#ifndef BSPLINE
/* B_i^deg(x) for i = 0..deg into b, and with db their derivatives
 * deg (B_{i-1}^{deg-1} - B_i^{deg-1}). */
inline void bernstein(int deg, float x, float *b, float *db) {
  float lo[DF_TAPS], hi[DF_TAPS]; /* x^i and (1 - x)^i */
  lo[0] = hi[0] = 1.0f;
  for (int i = 1; i <= deg; ++i) lo[i] = lo[i - 1] * x, hi[i] = hi[i - 1] * (1.0f - x);
  float c = 1.0f;
  for (int i = 0; i <= deg; ++i) {
    b[i] = c * lo[i] * hi[deg - i];
    c = c * (float)(deg - i) / (float)(i + 1);
  }
#ifdef JACOBIAN
  float c1 = 1.0f, prev = 0.0f;
  for (int i = 0; i <= deg; ++i) {
    const float cur = i < deg ? c1 * lo[i] * hi[deg - 1 - i] : 0.0f; /* B_i^{deg-1} */
    db[i] = (float)deg * (prev - cur);
    prev = cur;
    if (i < deg) c1 = c1 * (float)(deg - 1 - i) / (float)(i + 1);
  }
#endif
}
#else
/* The four uniform cubic B-spline weights of segment *first + 1 at x (in
 * units of the lattice, 0..1 over segs segments); past either end the end
 * segment is extended. *first is the grid index (phantom layer included)
 * of the first tap. */
inline void bspline(uint segs, float x, float *b, float *db, int *first) {
  const float p = x * (float)segs;
  /* clamped as a float first: converting a float past int's range is
   * undefined (host/ref/ffd.c, found by fuzz_lattice) */
  const int j = (int)clamp(floor(p), 0.0f, (float)segs - 1.0f);
  const float r = p - (float)j, q = 1.0f - r, fs = (float)segs;
  b[0] = q * q * q / 6.0f;
  b[1] = (3.0f * r * r * r - 6.0f * r * r + 4.0f) / 6.0f;
  b[2] = (-3.0f * r * r * r + 3.0f * r * r + 3.0f * r + 1.0f) / 6.0f;
  b[3] = r * r * r / 6.0f;
#ifdef JACOBIAN
  db[0] = -q * q * 0.5f * fs;
  db[1] = (3.0f * r * r - 4.0f * r) * 0.5f * fs;
  db[2] = (-3.0f * r * r + 2.0f * r + 1.0f) * 0.5f * fs;
  db[3] = r * r * 0.5f * fs;
#endif
  *first = j; /* grid index of tap 0 is (j - 1) + 1 with the phantom layer */
}
#endif

/* Both kernels' arguments: n, segs, (s, t, u, move) per point, the control
 * grid, rest and output positions, then per asked attribute its
 * precomputed vector, rest values and output. */
#ifdef NORMALS
#define FFD_NORMAL_ARGS , __global const float4 *restrict m4, __global const float *restrict rest_n, __global float *restrict out_n
#else
#define FFD_NORMAL_ARGS
#endif
#ifdef TANGENTS
#define FFD_TANGENT_ARGS , __global const float4 *restrict q4, __global const float4 *restrict rest_t, __global float4 *restrict out_t
#else
#define FFD_TANGENT_ARGS
#endif
#define FFD_ARGS                                                                                                      \
  uint n, uint4 segs, __global const float4 *restrict stu, __global const float4 *restrict ctrl,                      \
      __global const float *restrict rest_p, __global float *restrict out_p FFD_NORMAL_ARGS FFD_TANGENT_ARGS

inline float3 unit(float3 v) {
  const float l2 = dot(v, v);
  return l2 > 0.0f ? v * rsqrt(l2) : v;
}

__kernel void ffd_eval(FFD_ARGS) {
  const uint v = get_global_id(0);
  if (v >= n) return;
  const float4 c = stu[v];
  if (c.w == 0.0f) { /* kept in place */
    vstore3(vload3(v, rest_p), v, out_p);
#ifdef NORMALS
    vstore3(vload3(v, rest_n), v, out_n);
#endif
#ifdef TANGENTS
    out_t[v] = rest_t[v];
#endif
    return;
  }
  float bs[TS], bt[TT], bu[TU], ds[TS], dt[TT], du[TU];
#ifdef BSPLINE
  int fs, ft, fu;
  bspline(segs.x, c.x, bs, ds, &fs);
  bspline(segs.y, c.y, bt, dt, &ft);
  bspline(segs.z, c.z, bu, du, &fu);
  const uint NT = segs.y + 3, NU = segs.z + 3; /* grid with the phantom layers */
#else
  bernstein(DL, c.x, bs, ds);
  bernstein(DM, c.y, bt, dt);
  bernstein(DN, c.z, bu, du);
  const int fs = 0, ft = 0, fu = 0;
  const uint NT = DM + 1, NU = DN + 1;
#endif
  float3 x = 0.0f;
#ifdef JACOBIAN
  float3 xs = 0.0f, xt = 0.0f, xu = 0.0f;
#endif
  for (int i = 0; i < TS; ++i) {
    float3 b = 0.0f;
#ifdef JACOBIAN
    float3 bdt = 0.0f, bdu = 0.0f;
#endif
    for (int j = 0; j < TT; ++j) {
      __global const float4 *row = ctrl + ((size_t)(fs + i) * NT + (size_t)(ft + j)) * NU + (size_t)fu;
      float3 a = 0.0f;
#ifdef JACOBIAN
      float3 adu = 0.0f;
#endif
      for (int k = 0; k < TU; ++k) {
        const float3 p = row[k].xyz;
        a = fma((float3)(bu[k]), p, a);
#ifdef JACOBIAN
        adu = fma((float3)(du[k]), p, adu);
#endif
      }
      b = fma((float3)(bt[j]), a, b);
#ifdef JACOBIAN
      bdt = fma((float3)(dt[j]), a, bdt);
      bdu = fma((float3)(bt[j]), adu, bdu);
#endif
    }
    x = fma((float3)(bs[i]), b, x);
#ifdef JACOBIAN
    xs = fma((float3)(ds[i]), b, xs);
    xt = fma((float3)(bs[i]), bdt, xt);
    xu = fma((float3)(bs[i]), bdu, xu);
#endif
  }
  vstore3(x, v, out_p);
#ifdef NORMALS
  const float4 m = m4[v];
  vstore3(unit(m.x * cross(xt, xu) + m.y * cross(xu, xs) + m.z * cross(xs, xt)), v, out_n);
#endif
#ifdef TANGENTS
  const float4 q = q4[v];
  out_t[v] = (float4)(unit(q.x * xs + q.y * xt + q.z * xu), q.w);
#endif
}

#ifndef BSPLINE
/* LANES points per work-item: 8 (float8) or 16 (float16, AVX-512 CPUs). */
#ifndef LANES
#define LANES 8
#endif
#if LANES == 16
#define VEC float16
#define VLOAD vload16
#define VSTORE vstore16
#else
#define VEC float8
#define VLOAD vload8
#define VSTORE vstore8
#endif
/* The Bernstein basis of LANES points at once (bernstein() above, in lanes). */
inline void bernstein_lanes(int deg, VEC x, VEC *b, VEC *db) {
  VEC lo[DF_TAPS], hi[DF_TAPS];
  lo[0] = hi[0] = (VEC)(1.0f);
  #pragma unroll
  for (int i = 1; i <= deg; ++i) lo[i] = lo[i - 1] * x, hi[i] = hi[i - 1] * ((VEC)(1.0f) - x);
  float c = 1.0f;
  #pragma unroll
  for (int i = 0; i <= deg; ++i) {
    b[i] = c * lo[i] * hi[deg - i];
    c = c * (float)(deg - i) / (float)(i + 1);
  }
#ifdef JACOBIAN
  float c1 = 1.0f;
  VEC prev = (VEC)(0.0f);
  #pragma unroll
  for (int i = 0; i <= deg; ++i) {
    const VEC cur = i < deg ? c1 * lo[i] * hi[deg - 1 - i] : (VEC)(0.0f);
    db[i] = (float)deg * (prev - cur);
    prev = cur;
    if (i < deg) c1 = c1 * (float)(deg - 1 - i) / (float)(i + 1);
  }
#endif
}

typedef struct v3lanes {
  VEC x, y, z;
} v3lanes;
#define V3_FMA(w, p, acc) ((acc).x = fma((w), (VEC)((p).x), (acc).x), (acc).y = fma((w), (VEC)((p).y), (acc).y), \
                           (acc).z = fma((w), (VEC)((p).z), (acc).z))
#define V3_FMAV(w, v, acc) ((acc).x = fma((w), (v).x, (acc).x), (acc).y = fma((w), (v).y, (acc).y), (acc).z = fma((w), (v).z, (acc).z))
#define V3_ZERO ((v3lanes){(VEC)(0.0f), (VEC)(0.0f), (VEC)(0.0f)})

inline VEC lane_gather(__global const float4 *a, uint v0, uint n, int c) {
  float t[LANES];
  #pragma unroll
  for (uint l = 0; l < (uint)LANES; ++l) {
    const float4 q = a[min(v0 + l, n - 1u)];
    t[l] = c == 0 ? q.x : c == 1 ? q.y : c == 2 ? q.z : q.w;
  }
  return VLOAD(0, t);
}

__kernel void ffd_eval_lanes(FFD_ARGS) {
  (void)segs;
  const uint v0 = get_global_id(0) * (uint)LANES;
  if (v0 >= n) return;
  VEC bs[TS], bt[TT], bu[TU], ds[TS], dt[TT], du[TU];
  bernstein_lanes(DL, lane_gather(stu, v0, n, 0), bs, ds);
  bernstein_lanes(DM, lane_gather(stu, v0, n, 1), bt, dt);
  bernstein_lanes(DN, lane_gather(stu, v0, n, 2), bu, du);
  v3lanes x = V3_ZERO;
#ifdef JACOBIAN
  v3lanes xs = V3_ZERO, xt = V3_ZERO, xu = V3_ZERO;
#endif
  #pragma unroll
  for (int i = 0; i < TS; ++i) {
    v3lanes b = V3_ZERO;
#ifdef JACOBIAN
    v3lanes bdt = V3_ZERO, bdu = V3_ZERO;
#endif
    #pragma unroll
    for (int j = 0; j < TT; ++j) {
      __global const float4 *row = ctrl + (i * TT + j) * TU;
      v3lanes a = V3_ZERO;
#ifdef JACOBIAN
      v3lanes adu = V3_ZERO;
#endif
      #pragma unroll
      for (int k = 0; k < TU; ++k) {
        const float4 p = row[k];
        V3_FMA(bu[k], p, a);
#ifdef JACOBIAN
        V3_FMA(du[k], p, adu);
#endif
      }
      V3_FMAV(bt[j], a, b);
#ifdef JACOBIAN
      V3_FMAV(dt[j], a, bdt);
      V3_FMAV(bt[j], adu, bdu);
#endif
    }
    V3_FMAV(bs[i], b, x);
#ifdef JACOBIAN
    V3_FMAV(ds[i], b, xs);
    V3_FMAV(bs[i], bdt, xt);
    V3_FMAV(bs[i], bdu, xu);
#endif
  }
  float px[LANES], py[LANES], pz[LANES];
  VSTORE(x.x, 0, px), VSTORE(x.y, 0, py), VSTORE(x.z, 0, pz);
#ifdef JACOBIAN
  float sx[LANES], sy[LANES], sz[LANES], tx[LANES], ty[LANES], tz[LANES], ux[LANES], uy[LANES], uz[LANES];
  VSTORE(xs.x, 0, sx), VSTORE(xs.y, 0, sy), VSTORE(xs.z, 0, sz);
  VSTORE(xt.x, 0, tx), VSTORE(xt.y, 0, ty), VSTORE(xt.z, 0, tz);
  VSTORE(xu.x, 0, ux), VSTORE(xu.y, 0, uy), VSTORE(xu.z, 0, uz);
#endif
  #pragma unroll
  for (uint l = 0; l < (uint)LANES && v0 + l < n; ++l) {
    const uint v = v0 + l;
    const int keep = stu[v].w == 0.0f;
    vstore3(keep ? vload3(v, rest_p) : (float3)(px[l], py[l], pz[l]), v, out_p);
#ifdef JACOBIAN
    const float3 Ds = (float3)(sx[l], sy[l], sz[l]), Dt = (float3)(tx[l], ty[l], tz[l]), Du = (float3)(ux[l], uy[l], uz[l]);
#endif
#ifdef NORMALS
    const float4 m = m4[v];
    vstore3(keep ? vload3(v, rest_n) : unit(m.x * cross(Dt, Du) + m.y * cross(Du, Ds) + m.z * cross(Ds, Dt)), v, out_n);
#endif
#ifdef TANGENTS
    const float4 q = q4[v];
    out_t[v] = keep ? rest_t[v] : (float4)(unit(q.x * Ds + q.y * Dt + q.z * Du), q.w);
#endif
  }
}
#endif
