/* Radial basis function evaluation: out[q] = sum_k w_k phi(|x_q - c_k|)
 * + tail(x_q), for many queries against many centers. Each work-item owns
 * one query; a work-group walks the centers in tiles of TILE staged in
 * local memory (centers and their weights), so each center is read from
 * global memory once per work-group. Specialised at build time:
 *   DIM      point dimension (1..16)        M     outputs per point (1..32)
 *   TILE     centers per tile (= the work-group size)
 *   KERNEL   0 Gaussian exp(-(e r)^2), 1 inverse multiquadric
 *            1/sqrt(1 + (e r)^2), 2 polyharmonic r^POWER (odd POWER),
 *            3 polyharmonic r^POWER log r (even POWER; thin plate: 2)
 *   TAIL     -1 none, 0 constant, 1 linear (coefficients: 1 then DIM per output)
 * Layouts: centers K x DIM, weights K x M, tail (1 + DIM) x M, queries
 * Q x DIM, out Q x M, all row-major floats. */
#ifndef DIM
#define DIM 3
#endif
#ifndef M
#define M 1
#endif
#ifndef TILE
#define TILE 64
#endif
#ifndef KERNEL
#define KERNEL 0
#endif
#ifndef POWER
#define POWER 1
#endif
#ifndef TAIL
#define TAIL -1
#endif

inline float rbf_phi(float r2, float eps) {
#if KERNEL == 0
  return exp(-eps * eps * r2);
#elif KERNEL == 1
  return rsqrt(1.0f + eps * eps * r2);
#elif KERNEL == 2
  float r = sqrt(r2), p = r;
  for (int i = 1; i < POWER; ++i) p *= r;
  return p;
#else
  /* r^k log r = r^k * 0.5 log(r^2), 0 at r = 0 */
  if (r2 <= 0.0f) return 0.0f;
  float p = 1.0f;
  for (int i = 0; i < POWER / 2; ++i) p *= r2;
  return 0.5f * p * log(r2);
#endif
}

__kernel __attribute__((reqd_work_group_size(TILE, 1, 1))) void rbf_eval(
    uint nq, uint nc, float eps, __global const float *restrict centers, __global const float *restrict weights,
    __global const float *restrict tail, __global const float *restrict queries, __global float *restrict out) {
  __local float lc[TILE * DIM];
  __local float lw[TILE * M];
  const uint q = get_global_id(0), l = get_local_id(0);
  float x[DIM], acc[M];
  for (int d = 0; d < DIM; ++d) x[d] = q < nq ? queries[(size_t)q * DIM + d] : 0.0f;
  for (int o = 0; o < M; ++o) acc[o] = 0.0f;
  for (uint base = 0; base < nc; base += TILE) {
    /* stage the tile: work-item l copies center base + l (zero weight past the end) */
    uint c = base + l;
    for (int d = 0; d < DIM; ++d) lc[l * DIM + d] = c < nc ? centers[(size_t)c * DIM + d] : 0.0f;
    for (int o = 0; o < M; ++o) lw[l * M + o] = c < nc ? weights[(size_t)c * M + o] : 0.0f;
    barrier(CLK_LOCAL_MEM_FENCE);
    uint count = min((uint)TILE, nc - base);
    for (uint k = 0; k < count; ++k) {
      float r2 = 0.0f;
      for (int d = 0; d < DIM; ++d) {
        float t = x[d] - lc[k * DIM + d];
        r2 = fma(t, t, r2);
      }
      float phi = rbf_phi(r2, eps);
      for (int o = 0; o < M; ++o) acc[o] = fma(phi, lw[k * M + o], acc[o]);
    }
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  if (q >= nq) return;
#if TAIL >= 0
  for (int o = 0; o < M; ++o) {
    float t = tail[o];
#if TAIL >= 1
    for (int d = 0; d < DIM; ++d) t = fma(tail[(1 + d) * M + o], x[d], t);
#endif
    acc[o] += t;
  }
#endif
  for (int o = 0; o < M; ++o) out[(size_t)q * M + o] = acc[o];
}

inline float8 rbf_phi8(float8 r2, float eps) {
#if KERNEL == 0
  return exp(-(eps * eps) * r2);
#elif KERNEL == 1
  return rsqrt(1.0f + (eps * eps) * r2);
#elif KERNEL == 2
  float8 r = sqrt(r2), p = r;
  for (int i = 1; i < POWER; ++i) p *= r;
  return p;
#else
  float8 p = (float8)(1.0f);
  for (int i = 0; i < POWER / 2; ++i) p *= r2;
  float8 v = 0.5f * p * log(r2);
  return select(v, (float8)(0.0f), r2 <= 0.0f);
#endif
}

/* The same sum with 8 queries per work-item in the lanes of float8 and the
 * centers read straight from global memory (every work-item reads the same
 * center at the same time: cached). For CPU devices, where PoCL does not
 * vectorise across work-items and barriers are costly: the SIMD width comes
 * from the float8 lanes. */
__kernel void rbf_eval8(uint nq, uint nc, float eps, __global const float *restrict centers,
                        __global const float *restrict weights, __global const float *restrict tail,
                        __global const float *restrict queries, __global float *restrict out) {
  const uint q0 = get_global_id(0) * 8u;
  if (q0 >= nq) return;
  float tmp[8];
  float8 x[DIM], acc[M];
  for (int d = 0; d < DIM; ++d) {
    for (uint l = 0; l < 8u; ++l) tmp[l] = q0 + l < nq ? queries[(size_t)(q0 + l) * DIM + d] : 0.0f;
    x[d] = vload8(0, tmp);
  }
  for (int o = 0; o < M; ++o) acc[o] = (float8)(0.0f);
  for (uint k = 0; k < nc; ++k) {
    float8 r2 = (float8)(0.0f);
    for (int d = 0; d < DIM; ++d) {
      float8 t = x[d] - centers[(size_t)k * DIM + d];
      r2 = fma(t, t, r2);
    }
    float8 phi = rbf_phi8(r2, eps);
    for (int o = 0; o < M; ++o) acc[o] = fma(phi, (float8)(weights[(size_t)k * M + o]), acc[o]);
  }
#if TAIL >= 0
  for (int o = 0; o < M; ++o) {
    float8 t = (float8)(tail[o]);
#if TAIL >= 1
    for (int d = 0; d < DIM; ++d) t = fma((float8)(tail[(1 + d) * M + o]), x[d], t);
#endif
    acc[o] += t;
  }
#endif
  for (int o = 0; o < M; ++o) {
    vstore8(acc[o], 0, tmp);
    for (uint l = 0; l < 8u && q0 + l < nq; ++l) out[(size_t)(q0 + l) * M + o] = tmp[l];
  }
}

/* For the benchmark: the device's FMA rate, 8 independent chains of
 * `iterations` FMAs per work-item (16 flops each), scalar and on float8
 * (what a kernel gets without / with vector types: PoCL 3.1 does not
 * vectorise across work-items, docs/perf.md). */
__kernel void fma_peak8(uint iterations, float a, __global float *out) {
  float8 x0 = (float8)((float)get_global_id(0)), x1 = x0 + 1, x2 = x0 + 2, x3 = x0 + 3;
  for (uint i = 0; i < iterations; ++i) {
    x0 = fma(x0, (float8)(a), (float8)(0.5f)), x1 = fma(x1, (float8)(a), (float8)(0.5f));
    x2 = fma(x2, (float8)(a), (float8)(0.5f)), x3 = fma(x3, (float8)(a), (float8)(0.5f));
  }
  float8 s = x0 + x1 + x2 + x3;
  out[get_global_id(0)] = s.s0 + s.s1 + s.s2 + s.s3 + s.s4 + s.s5 + s.s6 + s.s7;
}

__kernel void fma_peak(uint iterations, float a, __global float *out) {
  float x0 = (float)get_global_id(0), x1 = x0 + 1, x2 = x0 + 2, x3 = x0 + 3, x4 = x0 + 4, x5 = x0 + 5, x6 = x0 + 6,
        x7 = x0 + 7;
  for (uint i = 0; i < iterations; ++i) {
    x0 = fma(x0, a, 0.5f), x1 = fma(x1, a, 0.5f), x2 = fma(x2, a, 0.5f), x3 = fma(x3, a, 0.5f);
    x4 = fma(x4, a, 0.5f), x5 = fma(x5, a, 0.5f), x6 = fma(x6, a, 0.5f), x7 = fma(x7, a, 0.5f);
  }
  out[get_global_id(0)] = x0 + x1 + x2 + x3 + x4 + x5 + x6 + x7;
}
