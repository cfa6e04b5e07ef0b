/* Weights and bones from examples (Le & Deng 2012; host/ref/fitskin.c is
 * the reference and has the method): the weight step and the error of a
 * fit, in double, a vertex per work-item. host/weights/fitskin.c runs them
 * on devices with doubles; elsewhere the host's threads run the
 * reference's. The steps and their order are the reference's: the CAND
 * best single-bone fits (ties: the lower bone), the candidates' normal
 * equations over the examples, an active-set NNLS with the affinity row,
 * the K largest kept and solved again, normalised, sorted by weight.
 *
 * CAND (candidates) and K (influences) come as -D options, so the private
 * arrays have their exact sizes.
 *   rest      n x 3 floats
 *   examples  E x n x 3 floats
 *   T         E x B x 12 doubles: bone b's 3x4 row-major map in example e
 * fitskin_weights writes joints (n x K) and weights (n x K); fitskin_error
 * writes, for example e and the block of ERR_BLOCK vertices `blk`, the
 * block's sum of squared errors and its largest at [e * blocks + blk]. */
#pragma OPENCL EXTENSION cl_khr_fp64 : enable

#define DF_INLINE inline __attribute__((always_inline))
#define ERR_BLOCK 256

DF_INLINE double3 apply(__global const double *t, double3 p) {
  return (double3)(t[0] * p.x + t[1] * p.y + t[2] * p.z + t[3], t[4] * p.x + t[5] * p.y + t[6] * p.z + t[7],
                   t[8] * p.x + t[9] * p.y + t[10] * p.z + t[11]);
}

DF_INLINE double3 load3(__global const float *a, size_t i) {
  return (double3)((double)a[3 * i], (double)a[3 * i + 1], (double)a[3 * i + 2]);
}

/* G_SS z = h_S for the ns indices set[] of the m x m system (m <= CAND), by
 * Gaussian elimination with partial pivoting; -1 when singular. */
DF_INLINE int solve_set(const double *g, const double *h, const int *set, int ns, int m, double *z) {
  double a[CAND * (CAND + 1)];
  for (int r = 0; r < ns; ++r) {
    for (int c = 0; c < ns; ++c) a[r * (ns + 1) + c] = g[set[r] * m + set[c]];
    a[r * (ns + 1) + ns] = h[set[r]];
  }
  for (int c = 0; c < ns; ++c) {
    int piv = c;
    for (int r = c + 1; r < ns; ++r)
      if (fabs(a[r * (ns + 1) + c]) > fabs(a[piv * (ns + 1) + c])) piv = r;
    if (!(fabs(a[piv * (ns + 1) + c]) > 1e-300)) return -1;
    if (piv != c)
      for (int k = 0; k <= ns; ++k) {
        double t = a[c * (ns + 1) + k];
        a[c * (ns + 1) + k] = a[piv * (ns + 1) + k], a[piv * (ns + 1) + k] = t;
      }
    for (int r = c + 1; r < ns; ++r) {
      double f = a[r * (ns + 1) + c] / a[c * (ns + 1) + c];
      for (int k = c; k <= ns; ++k) a[r * (ns + 1) + k] -= f * a[c * (ns + 1) + k];
    }
  }
  for (int r = ns - 1; r >= 0; --r) {
    double x = a[r * (ns + 1) + ns];
    for (int k = r + 1; k < ns; ++k) x -= a[r * (ns + 1) + k] * z[k];
    z[r] = x / a[r * (ns + 1) + r];
  }
  return 0;
}

/* Active-set NNLS (Lawson & Hanson) of min w^T G w / 2 - h^T w, w >= 0. */
DF_INLINE void nnls(const double *g, const double *h, int m, double *w) {
  int in[CAND], set[CAND];
  double z[CAND];
  for (int j = 0; j < m; ++j) w[j] = 0, in[j] = 0;
  for (int outer = 0; outer < 3 * m; ++outer) {
    int best = -1;
    double gb = 0;
    for (int j = 0; j < m; ++j) {
      if (in[j]) continue;
      double gj = h[j];
      for (int k = 0; k < m; ++k) gj -= g[j * m + k] * w[k];
      if (gj > gb * (1 + 1e-12) + 1e-14 * fabs(h[j])) gb = gj, best = j;
    }
    if (best < 0) return;
    in[best] = 1;
    for (int inner = 0; inner < 3 * m; ++inner) {
      int ns = 0;
      for (int j = 0; j < m; ++j)
        if (in[j]) set[ns++] = j;
      if (solve_set(g, h, set, ns, m, z)) {
        in[best] = 0;
        return;
      }
      double alpha = 2;
      for (int k = 0; k < ns; ++k)
        if (z[k] <= 0) {
          double a = w[set[k]] / (w[set[k]] - z[k]);
          if (a < alpha) alpha = a;
        }
      if (alpha > 1) {
        for (int k = 0; k < ns; ++k) w[set[k]] = z[k];
        break;
      }
      for (int k = 0; k < ns; ++k) {
        w[set[k]] += alpha * (z[k] - w[set[k]]);
        if (w[set[k]] <= 1e-15) w[set[k]] = 0, in[set[k]] = 0;
      }
    }
  }
}

/* The weights over the m candidates pick[] of the CAND x CAND equations:
 * those equations plus the affinity row (sum w = 1, weighted 1e4 x the
 * mean diagonal), NNLS. */
DF_INLINE void fit_weights(const double *g0, const double *h0, const int *pick, int m, double *w) {
  double g[CAND * CAND], h[CAND], tr = 0;
  for (int a = 0; a < m; ++a) {
    h[a] = h0[pick[a]];
    for (int b = 0; b < m; ++b) g[a * m + b] = g0[pick[a] * CAND + pick[b]];
    tr += g[a * m + a];
  }
  double lambda = 1e4 * (tr / m + 1e-30);
  for (int a = 0; a < m; ++a) {
    h[a] += lambda;
    for (int b = 0; b < m; ++b) g[a * m + b] += lambda;
  }
  nnls(g, h, m, w);
}

__kernel void fitskin_weights(uint n, uint E, uint B, __global const float *restrict rest,
                              __global const float *restrict examples, __global const double *restrict T,
                              __global ushort *restrict joints, __global float *restrict weights) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const double3 p = load3(rest, i);
  /* the CAND best single-bone fits, kept sorted by (error, bone) */
  double err[CAND];
  uint order[CAND];
  uint have = 0;
  for (uint b = 0; b < B; ++b) {
    double e2 = 0;
    for (uint e = 0; e < E; ++e) {
      double3 d = apply(T + 12 * ((size_t)e * B + b), p) - load3(examples, (size_t)e * n + i);
      e2 += d.x * d.x + d.y * d.y + d.z * d.z;
    }
    if (have == CAND && !(e2 < err[CAND - 1])) continue; /* equal: the lower bone stays */
    uint at = have < CAND ? have++ : CAND - 1;
    while (at > 0 && e2 < err[at - 1]) err[at] = err[at - 1], order[at] = order[at - 1], --at;
    err[at] = e2, order[at] = b;
  }
  /* the candidates' normal equations G = U^T U, h = U^T v over the examples */
  double g[CAND * CAND], h[CAND];
  for (int a = 0; a < CAND * CAND; ++a) g[a] = 0;
  for (int a = 0; a < CAND; ++a) h[a] = 0;
  for (uint e = 0; e < E; ++e) {
    double3 x[CAND];
    const double3 v = load3(examples, (size_t)e * n + i);
    for (int c = 0; c < CAND; ++c) x[c] = apply(T + 12 * ((size_t)e * B + order[c]), p);
    for (int a = 0; a < CAND; ++a) {
      h[a] += x[a].x * v.x + x[a].y * v.y + x[a].z * v.z;
      for (int b = 0; b <= a; ++b) g[a * CAND + b] += x[a].x * x[b].x + x[a].y * x[b].y + x[a].z * x[b].z;
    }
  }
  for (int a = 0; a < CAND; ++a)
    for (int b = a + 1; b < CAND; ++b) g[a * CAND + b] = g[b * CAND + a];
  double w[CAND];
  int all[CAND];
  for (int c = 0; c < CAND; ++c) all[c] = c;
  fit_weights(g, h, all, CAND, w);
  /* the K largest, solved again */
  uint keep[K];
  int keep_c[K], nk = 0;
  for (int pass = 0; pass < K; ++pass) {
    int bi = -1;
    for (int c = 0; c < CAND; ++c) {
      int taken = 0;
      for (int q = 0; q < nk; ++q) taken |= keep[q] == order[c];
      if (!taken && w[c] > 0 && (bi < 0 || w[c] > w[bi])) bi = c;
    }
    if (bi < 0) break;
    keep_c[nk] = bi, keep[nk++] = order[bi];
  }
  double wk[K];
  for (int q = 0; q < K; ++q) wk[q] = 0;
  if (nk == 0) keep[0] = order[0], wk[0] = 1, nk = 1;
  else fit_weights(g, h, keep_c, nk, wk);
  double sum = 0;
  for (int q = 0; q < nk; ++q) sum += wk[q];
  if (!(sum > 0)) {
    for (int q = 0; q < K; ++q) wk[q] = 0;
    wk[0] = 1, sum = 1;
  }
  /* by weight, descending (ties: the lower bone) */
  for (int a = 0; a < nk; ++a)
    for (int b = a + 1; b < nk; ++b)
      if (wk[b] > wk[a] || (wk[b] == wk[a] && keep[b] < keep[a])) {
        double t = wk[a];
        wk[a] = wk[b], wk[b] = t;
        uint tb = keep[a];
        keep[a] = keep[b], keep[b] = tb;
      }
  for (int q = 0; q < K; ++q) {
    joints[(size_t)i * K + q] = (ushort)(q < nk ? keep[q] : 0);
    weights[(size_t)i * K + q] = q < nk ? (float)(wk[q] / sum) : 0.0f;
  }
}

/* Work-item (blk, e): vertices [blk ERR_BLOCK, (blk + 1) ERR_BLOCK) posed
 * by the fit's LBS in example e, against the example. */
__kernel void fitskin_error(uint n, uint B, __global const float *restrict rest, __global const float *restrict examples,
                            __global const double *restrict T, __global const ushort *restrict joints,
                            __global const float *restrict weights, __global double *restrict sq,
                            __global double *restrict mx) {
  const uint blk = get_global_id(0), e = get_global_id(1), blocks = (n + ERR_BLOCK - 1) / ERR_BLOCK;
  if (blk >= blocks) return;
  double s = 0, m = 0;
  for (uint i = blk * ERR_BLOCK, end = min(n, (blk + 1) * ERR_BLOCK); i < end; ++i) {
    const double3 p = load3(rest, i);
    double3 acc = (double3)(0.0);
    for (int q = 0; q < K; ++q) {
      double w = weights[(size_t)i * K + q];
      if (w <= 0) continue;
      acc += w * apply(T + 12 * ((size_t)e * B + joints[(size_t)i * K + q]), p);
    }
    double3 d = acc - load3(examples, (size_t)e * n + i);
    double d2 = d.x * d.x + d.y * d.y + d.z * d.z;
    s += d2;
    if (d2 > m) m = d2;
  }
  sq[(size_t)e * blocks + blk] = s, mx[(size_t)e * blocks + blk] = m;
}
