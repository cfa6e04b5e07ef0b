/* Skinning decomposition (ref/fitskin.h has the method). Double precision
 * throughout; pieces that are independent (vertices in the weight step,
 * examples in the transform step) go through p->parallel, each writing
 * only its own outputs, so the result does not depend on it. */
#include "fitskin.h"
#include "arap.h" /* df_ref_closest_rotation */

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static void apply(const double *t, const float *p, double o[3]) {
  for (int r = 0; r < 3; ++r) o[r] = t[4 * r] * p[0] + t[4 * r + 1] * p[1] + t[4 * r + 2] * p[2] + t[4 * r + 3];
}

static void identity(double *t) {
  memset(t, 0, 12 * sizeof *t);
  t[0] = t[5] = t[10] = 1;
}

/* The rigid T minimising sum_i |w_i T p_i - q_i|^2 over the n items
 * (w_i > 0): t = Q - R P with P = sum w^2 p / sum w^2, Q = sum w q /
 * sum w^2, R the closest rotation to S = sum (w (p - P)) (q - w Q)^T.
 * One pass: S = sum w p q^T - sum w^2 P Q^T, with p taken about the
 * first item's point o (S does not change with o; it keeps the two terms
 * small where a bone lies far from the origin). The two-pass form cost
 * the transform step a second sweep over every bone's vertices. */
typedef struct procrustes {
  double sw2, p[3], q[3], s[9], o[3];
  int started;
} procrustes;

static void pc_add(procrustes *a, double w, const float *p, const double q[3]) {
  if (!a->started)
    for (int d = 0; d < 3; ++d) a->o[d] = p[d], a->started = 1;
  double pp[3];
  for (int d = 0; d < 3; ++d) pp[d] = p[d] - a->o[d];
  a->sw2 += w * w;
  for (int d = 0; d < 3; ++d) a->p[d] += w * w * pp[d], a->q[d] += w * q[d];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a->s[3 * r + c] += w * pp[r] * q[c];
}

/* The means, S about them, and P back about the origin. */
static void pc_finish(procrustes *a) {
  for (int d = 0; d < 3; ++d) a->p[d] /= a->sw2, a->q[d] /= a->sw2;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a->s[3 * r + c] -= a->sw2 * a->p[r] * a->q[c];
  for (int d = 0; d < 3; ++d) a->p[d] += a->o[d];
}

static void pc_solve(const procrustes *a, double *t) {
  double r[9];
  df_ref_closest_rotation(a->s, r);
  for (int i = 0; i < 3; ++i) {
    t[4 * i] = r[3 * i], t[4 * i + 1] = r[3 * i + 1], t[4 * i + 2] = r[3 * i + 2];
    t[4 * i + 3] = a->q[i] - (r[3 * i] * a->p[0] + r[3 * i + 1] * a->p[1] + r[3 * i + 2] * a->p[2]);
  }
}

typedef struct state {
  const df_ref_fitskin *p;
  df_ref_fitskin_result *r;
  uint32_t k, E, B, C;
  size_t n;
  int *label;          /* init: the cluster of each vertex */
  size_t *bone_start;  /* B + 1: CSR of the vertices each bone influences */
  uint32_t *bone_vertex;
  float *bone_weight;
  double *bone_wp;          /* 3 per entry: w (p - o_b), o_b the bone's first point */
  struct bone_rest *bone_r; /* B: the rest-side sums of the transform step */
  int failed;
} state;

/* A bone's Procrustes sums that do not depend on the example (weights
 * and rest points only), formed once per weight step: with the residual
 * r = v - rec and q = r + w T p~ (p~ = (p, 1)), the one-pass sums become
 *   sum w q = sum w r + T N,  sum w (p - o) q^T = sum w (p - o) r^T + M T^T
 * so the per-example pass over a bone's vertices reads r and w (p - o)
 * only (12 multiply-adds a vertex instead of an affine map and 30). */
typedef struct bone_rest {
  double o[3], sw2, swp[3]; /* swp = sum w^2 (p - o) */
  double M[12];             /* sum w^2 (p - o) p~^T, 3 x 4 */
  double N[4];              /* sum w^2 p~ */
} bone_rest;

static const float *example(const state *s, uint32_t e, size_t i) { return s->p->examples + 3 * ((size_t)e * s->n + i); }
static const float *rest(const state *s, size_t i) { return s->p->rest + 3 * i; }
static double *transform(const state *s, uint32_t e, uint32_t b) { return s->r->transforms + 12 * ((size_t)e * s->B + b); }

/* ---- initialisation: clusters of trajectories */

static double traj_dist(const state *s, size_t i, const double *c) {
  double d = 0;
  for (uint32_t e = 0; e <= s->E; ++e) {
    const float *x = e == 0 ? rest(s, i) : example(s, e - 1, i);
    for (int k = 0; k < 3; ++k) d += (x[k] - c[3 * e + k]) * (x[k] - c[3 * e + k]);
  }
  return d;
}

static void traj_of(const state *s, size_t i, double *c) {
  for (uint32_t e = 0; e <= s->E; ++e) {
    const float *x = e == 0 ? rest(s, i) : example(s, e - 1, i);
    for (int k = 0; k < 3; ++k) c[3 * e + k] = x[k];
  }
}

/* Farthest-point seeds, then Lloyd, in trajectory space (3 (E + 1) numbers). */
static int cluster_trajectories(state *s) {
  size_t n = s->n, D = 3 * ((size_t)s->E + 1);
  double *centers = malloc(sizeof(double) * D * s->B), *near = malloc(sizeof(double) * n), *sum = NULL;
  size_t *count = NULL;
  if (!centers || !near) goto oom;
  double *mean = centers; /* scratch for the first seed */
  memset(mean, 0, sizeof(double) * D);
  for (size_t i = 0; i < n; ++i) {
    for (uint32_t e = 0; e <= s->E; ++e) {
      const float *x = e == 0 ? rest(s, i) : example(s, e - 1, i);
      for (int k = 0; k < 3; ++k) mean[3 * e + k] += x[k] / (double)n;
    }
  }
  size_t seed = 0;
  double best = -1;
  for (size_t i = 0; i < n; ++i) {
    double d = traj_dist(s, i, mean);
    if (d > best) best = d, seed = i;
  }
  traj_of(s, seed, centers);
  for (size_t i = 0; i < n; ++i) near[i] = traj_dist(s, i, centers);
  for (uint32_t b = 1; b < s->B; ++b) {
    seed = 0, best = -1;
    for (size_t i = 0; i < n; ++i)
      if (near[i] > best) best = near[i], seed = i;
    traj_of(s, seed, centers + D * b);
    for (size_t i = 0; i < n; ++i) {
      double d = traj_dist(s, i, centers + D * b);
      if (d < near[i]) near[i] = d;
    }
  }
  sum = malloc(sizeof(double) * D * s->B);
  count = malloc(sizeof(size_t) * s->B);
  if (!sum || !count) goto oom;
  for (int it = 0; it < 8; ++it) {
    for (size_t i = 0; i < n; ++i) {
      double bd = DBL_MAX;
      for (uint32_t b = 0; b < s->B; ++b) {
        double d = traj_dist(s, i, centers + D * b);
        if (d < bd) bd = d, s->label[i] = (int)b;
      }
    }
    memset(sum, 0, sizeof(double) * D * s->B);
    memset(count, 0, sizeof(size_t) * s->B);
    for (size_t i = 0; i < n; ++i) {
      size_t b = (size_t)s->label[i];
      count[b]++;
      for (uint32_t e = 0; e <= s->E; ++e) {
        const float *x = e == 0 ? rest(s, i) : example(s, e - 1, i);
        for (int k = 0; k < 3; ++k) sum[D * b + 3 * e + k] += x[k];
      }
    }
    for (uint32_t b = 0; b < s->B; ++b)
      if (count[b])
        for (size_t d = 0; d < D; ++d) centers[D * b + d] = sum[D * b + d] / (double)count[b];
  }
  free(centers), free(near), free(sum), free(count);
  return 0;
oom:
  free(centers), free(near), free(sum), free(count);
  return -1;
}

/* Each cluster's rigid motion per example (unit weights). */
static void cluster_transforms(state *s) {
  procrustes *a = malloc(sizeof *a * s->B);
  if (!a) { s->failed = 1; return; }
  for (uint32_t e = 0; e < s->E; ++e) {
    memset(a, 0, sizeof *a * s->B);
    for (size_t i = 0; i < s->n; ++i) {
      const float *v = example(s, e, i);
      double q[3] = {v[0], v[1], v[2]};
      pc_add(&a[s->label[i]], 1.0, rest(s, i), q);
    }
    for (uint32_t b = 0; b < s->B; ++b) if (a[b].sw2 > 0) pc_finish(&a[b]);
    for (uint32_t b = 0; b < s->B; ++b) {
      if (a[b].sw2 > 0) pc_solve(&a[b], transform(s, e, b));
      else identity(transform(s, e, b));
    }
  }
  free(a);
}

static double single_error(const state *s, size_t i, uint32_t b) {
  double err = 0, x[3];
  for (uint32_t e = 0; e < s->E; ++e) {
    apply(transform(s, e, b), rest(s, i), x);
    const float *v = example(s, e, i);
    for (int k = 0; k < 3; ++k) err += (x[k] - v[k]) * (x[k] - v[k]);
  }
  return err;
}

/* Each vertex to the cluster whose motion fits it best; an emptied cluster
 * takes the worst-fitting vertex of the largest one. */
static void reassign(state *s) {
  size_t *count = calloc(s->B, sizeof *count);
  double *err = malloc(sizeof(double) * s->n);
  if (!count || !err) { free(count), free(err); s->failed = 1; return; }
  for (size_t i = 0; i < s->n; ++i) {
    double bd = DBL_MAX;
    for (uint32_t b = 0; b < s->B; ++b) {
      double d = single_error(s, i, b);
      if (d < bd) bd = d, s->label[i] = (int)b;
    }
    err[i] = bd;
    count[s->label[i]]++;
  }
  for (uint32_t b = 0; b < s->B; ++b) {
    if (count[b]) continue;
    size_t worst = SIZE_MAX;
    for (size_t i = 0; i < s->n; ++i)
      if (count[s->label[i]] > 1 && (worst == SIZE_MAX || err[i] > err[worst])) worst = i;
    if (worst == SIZE_MAX) break;
    count[s->label[worst]]--, count[b]++;
    s->label[worst] = (int)b, err[worst] = 0;
  }
  free(count), free(err);
}

/* ---- the weight step */

/* G_SS z = h_S for the index set S (ns of the m x m system), by Gaussian
 * elimination with partial pivoting; -1 when singular. */
static int solve_spd(const double *g, const double *h, const int *set, int ns, int m, double *z) {
  double a[32 * 33];
  for (int r = 0; r < ns; ++r) {
    for (int c = 0; c < ns; ++c) a[r * (ns + 1) + c] = g[set[r] * m + set[c]];
    a[r * (ns + 1) + ns] = h[set[r]];
  }
  for (int c = 0; c < ns; ++c) { /* Gaussian elimination, partial pivoting */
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

/* Active-set NNLS (Lawson & Hanson) of min w^T G w / 2 - h^T w, w >= 0,
 * on the m x m normal equations (m <= DF_REF_FITSKIN_MAX_CANDIDATES); w out. */
static void nnls(const double *g, const double *h, int m, double *w) {
  int in[32] = {0}, set[32];
  double z[32];
  for (int j = 0; j < m; ++j) w[j] = 0;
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
      for (int j = 0; j < m; ++j) if (in[j]) set[ns++] = j;
      if (solve_spd(g, h, set, ns, m, z)) { in[best] = 0; return; }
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

/* The normal equations of the vertex's fit over candidate bones
 * cand[0..m) (G = U^T U and h = U^T v over the stacked examples, G m x m).
 * cols: every bone's column for this vertex (B x 3E), or NULL: made in u. */
static void gram(const state *s, size_t i, const uint32_t *cand, int m, const double *cols, double *u, double *g,
                 double *h) {
  const uint32_t E = s->E;
  const double *ua[32];
  for (int c = 0; c < m; ++c) {
    if (cols) {
      ua[c] = cols + (size_t)cand[c] * 3 * E;
    } else {
      for (uint32_t e = 0; e < E; ++e) apply(transform(s, e, cand[c]), rest(s, i), u + (size_t)c * 3 * E + 3 * e);
      ua[c] = u + (size_t)c * 3 * E;
    }
  }
  for (int a = 0; a < m; ++a) {
    double ha = 0;
    for (uint32_t e = 0; e < E; ++e) {
      const float *v = example(s, e, i);
      for (int k = 0; k < 3; ++k) ha += ua[a][3 * e + k] * v[k];
    }
    h[a] = ha;
    for (int b = 0; b <= a; ++b) {
      double gab = 0;
      for (size_t k = 0; k < 3 * (size_t)E; ++k) gab += ua[a][k] * ua[b][k];
      g[a * m + b] = g[b * m + a] = gab;
    }
  }
}

/* The weights over the m bones of pick[] (indices into the M x M normal
 * equations g0, h0): those equations plus the affinity row, NNLS. */
static void fit_weights(const double *g0, const double *h0, int M, const int *pick, int m, double *w) {
  double g[32 * 32], h[32], tr = 0;
  for (int a = 0; a < m; ++a) {
    h[a] = h0[pick[a]];
    for (int b = 0; b < m; ++b) g[a * m + b] = g0[pick[a] * M + pick[b]];
    tr += g[a * m + a];
  }
  /* sum w = 1 as a row weighted far above the data (Le & Deng's
   * affinity constraint), scaled to the data so it means the same at any size */
  double lambda = 1e4 * (tr / m + 1e-30);
  for (int a = 0; a < m; ++a) {
    h[a] += lambda;
    for (int b = 0; b < m; ++b) g[a * m + b] += lambda;
  }
  nnls(g, h, m, w);
}

#define WEIGHT_BLOCK 256
#define FITSKIN_TRANSFORM_SWEEPS 3

static void weight_block(void *ctx, size_t block) {
  state *s = ctx;
  const uint32_t C = s->C, k = s->k;
  size_t i0 = block * WEIGHT_BLOCK, i1 = i0 + WEIGHT_BLOCK < s->n ? i0 + WEIGHT_BLOCK : s->n;
  double *u = malloc(sizeof(double) * C * 3 * s->E), *err = malloc(sizeof(double) * s->B);
  uint32_t *order = malloc(sizeof(uint32_t) * s->B);
  /* every bone's column once per vertex, when it fits in 8 MB: the single-bone
   * errors and both solves read it (else each recomputes its columns) */
  const size_t col = 3 * (size_t)s->E;
  double *cols = (size_t)s->B * col <= ((size_t)1 << 20) ? malloc(sizeof(double) * s->B * col) : NULL;
  if (!u || !err || !order) { free(u), free(err), free(order), free(cols); s->failed = 1; return; }
  for (size_t i = i0; i < i1; ++i) {
    for (uint32_t b = 0; b < s->B; ++b) {
      order[b] = b;
      if (!cols) {
        err[b] = single_error(s, i, b);
        continue;
      }
      double e2 = 0, *c = cols + b * col;
      for (uint32_t e = 0; e < s->E; ++e) {
        apply(transform(s, e, b), rest(s, i), c + 3 * e);
        const float *v = example(s, e, i);
        for (int d = 0; d < 3; ++d) e2 += (c[3 * e + d] - v[d]) * (c[3 * e + d] - v[d]);
      }
      err[b] = e2;
    }
    /* the C best single-bone fits (ties: the lower bone) */
    for (uint32_t a = 0; a < C; ++a)
      for (uint32_t b = a + 1; b < s->B; ++b)
        if (err[order[b]] < err[order[a]] || (err[order[b]] == err[order[a]] && order[b] < order[a])) {
          uint32_t t = order[a];
          order[a] = order[b], order[b] = t;
        }
    /* the candidates' normal equations, once: the solve on the kept ones
       reads its rows and columns of them */
    double w[32], g[32 * 32], h[32];
    int all[32];
    for (uint32_t c = 0; c < C; ++c) all[c] = (int)c;
    gram(s, i, order, (int)C, cols, u, g, h);
    fit_weights(g, h, (int)C, all, (int)C, w);
    /* keep the k largest, solve again on them */
    uint32_t keep[8];
    int keep_c[8], nk = 0;
    for (uint32_t pass = 0; pass < k; ++pass) {
      int bi = -1;
      for (uint32_t c = 0; c < C; ++c) {
        int taken = 0;
        for (int q = 0; q < nk; ++q) taken |= keep[q] == order[c];
        if (!taken && w[c] > 0 && (bi < 0 || w[c] > w[bi])) bi = (int)c;
      }
      if (bi < 0) break;
      keep_c[nk] = bi, keep[nk++] = order[bi];
    }
    double wk[8] = {0};
    if (nk == 0) keep[0] = order[0], wk[0] = 1, nk = 1;
    else fit_weights(g, h, (int)C, keep_c, nk, wk);
    double sum = 0;
    for (int q = 0; q < nk; ++q) sum += wk[q];
    if (!(sum > 0)) {
      memset(wk, 0, sizeof wk);
      wk[0] = 1, sum = 1; /* keep[0] is the best single fit among the kept */
    }
    /* out: by weight, descending (ties: the lower bone) */
    for (int a = 0; a < nk; ++a)
      for (int b = a + 1; b < nk; ++b)
        if (wk[b] > wk[a] || (wk[b] == wk[a] && keep[b] < keep[a])) {
          double t = wk[a];
          wk[a] = wk[b], wk[b] = t;
          uint32_t tb = keep[a];
          keep[a] = keep[b], keep[b] = tb;
        }
    for (uint32_t q = 0; q < k; ++q) {
      s->r->joints[i * k + q] = (uint16_t)((int)q < nk ? keep[q] : 0);
      s->r->weights[i * k + q] = (int)q < nk ? (float)(wk[q] / sum) : 0.0f;
    }
  }
  free(u), free(err), free(order), free(cols);
}

/* ---- the transform step */

static int build_bone_lists(state *s) {
  size_t n = s->n, k = s->k;
  memset(s->bone_start, 0, sizeof(size_t) * (s->B + 1));
  for (size_t i = 0; i < n; ++i)
    for (size_t q = 0; q < k; ++q)
      if (s->r->weights[i * k + q] > 0) s->bone_start[s->r->joints[i * k + q] + 1]++;
  for (uint32_t b = 0; b < s->B; ++b) s->bone_start[b + 1] += s->bone_start[b];
  size_t *fill = malloc(sizeof(size_t) * s->B);
  if (!fill) return -1;
  memcpy(fill, s->bone_start, sizeof(size_t) * s->B);
  for (size_t i = 0; i < n; ++i)
    for (size_t q = 0; q < k; ++q) {
      float w = s->r->weights[i * k + q];
      if (w > 0) {
        size_t at = fill[s->r->joints[i * k + q]]++;
        s->bone_vertex[at] = (uint32_t)i, s->bone_weight[at] = w;
      }
    }
  free(fill);
  for (uint32_t b = 0; b < s->B; ++b) {
    bone_rest *br = &s->bone_r[b];
    memset(br, 0, sizeof *br);
    size_t lo = s->bone_start[b], hi = s->bone_start[b + 1];
    if (lo == hi) continue;
    for (int d = 0; d < 3; ++d) br->o[d] = rest(s, s->bone_vertex[lo])[d];
    for (size_t m = lo; m < hi; ++m) {
      const float *pt = rest(s, s->bone_vertex[m]);
      double w = s->bone_weight[m], pp[3], pt4[4] = {pt[0], pt[1], pt[2], 1};
      for (int d = 0; d < 3; ++d) pp[d] = pt[d] - br->o[d], s->bone_wp[3 * m + (size_t)d] = w * pp[d];
      br->sw2 += w * w;
      for (int d = 0; d < 3; ++d) br->swp[d] += w * w * pp[d];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) br->M[4 * r + c] += w * w * pp[r] * pt4[c];
      for (int c = 0; c < 4; ++c) br->N[c] += w * w * pt4[c];
    }
  }
  return 0;
}

static void transform_example(void *ctx, size_t e) {
  state *s = ctx;
  size_t n = s->n, k = s->k;
  /* res: the example minus its running reconstruction, updated by
   * -w (T_b' - T_b) p after each bone (affine in T, so the difference
   * applies at once) and carried from sweep to sweep: an example's sweeps
   * read only its own transforms, so they run here back to back */
  double *res = malloc(sizeof(double) * 3 * n);
  if (!res) {
    s->failed = 1;
    return;
  }
  for (size_t i = 0; i < n; ++i) {
    double acc[3] = {0, 0, 0}, x[3];
    for (size_t q = 0; q < k; ++q) {
      double w = s->r->weights[i * k + q];
      if (w <= 0) continue;
      apply(transform(s, (uint32_t)e, s->r->joints[i * k + q]), rest(s, i), x);
      for (int d = 0; d < 3; ++d) acc[d] += w * x[d];
    }
    const float *v = example(s, (uint32_t)e, i);
    for (int d = 0; d < 3; ++d) res[3 * i + d] = v[d] - acc[d];
  }
  for (int sweep = 0; sweep < FITSKIN_TRANSFORM_SWEEPS; ++sweep)
    for (uint32_t b = 0; b < s->B; ++b) {
      size_t lo = s->bone_start[b], hi = s->bone_start[b + 1];
      if (lo == hi) continue;
      double *t = transform(s, (uint32_t)e, b);
      const bone_rest *br = &s->bone_r[b];
      double swr[3] = {0, 0, 0}, cr[9] = {0}; /* sum w r, sum w (p - o) r^T */
      for (size_t m = lo; m < hi; ++m) {
        size_t i = s->bone_vertex[m];
        double w = s->bone_weight[m];
        const double *wp = s->bone_wp + 3 * m, *r = res + 3 * i;
        for (int d = 0; d < 3; ++d) swr[d] += w * r[d];
        for (int row = 0; row < 3; ++row)
          for (int col = 0; col < 3; ++col) cr[3 * row + col] += wp[row] * r[col];
      }
      procrustes a = {.sw2 = br->sw2, .started = 1};
      for (int d = 0; d < 3; ++d) {
        a.o[d] = br->o[d], a.p[d] = br->swp[d];
        const double *td = t + 4 * d;
        a.q[d] = swr[d] + td[0] * br->N[0] + td[1] * br->N[1] + td[2] * br->N[2] + td[3] * br->N[3];
      }
      for (int row = 0; row < 3; ++row)
        for (int col = 0; col < 3; ++col) {
          double mt = 0;
          for (int k4 = 0; k4 < 4; ++k4) mt += br->M[4 * row + k4] * t[4 * col + k4];
          a.s[3 * row + col] = cr[3 * row + col] + mt;
        }
      pc_finish(&a);
      double t2[12], dt[12];
      pc_solve(&a, t2);
      for (int c = 0; c < 12; ++c) dt[c] = t2[c] - t[c];
      for (size_t m = lo; m < hi; ++m) {
        size_t i = s->bone_vertex[m];
        double w = s->bone_weight[m], y[3];
        apply(dt, rest(s, i), y);
        for (int d = 0; d < 3; ++d) res[3 * i + d] -= w * y[d];
      }
      memcpy(t, t2, sizeof t2);
    }
  free(res);
}

/* ---- the error */

static double evaluate(state *s) {
  double total = 0;
  const df_ref_fitskin_device *dev = s->p->device;
  if (dev && dev->errors) { /* the sums into rms / max, then as below */
    if (dev->errors(dev->user, s->r->transforms, s->r->joints, s->r->weights, s->r->rms, s->r->max)) {
      s->failed = 1;
      return 0;
    }
    for (uint32_t e = 0; e < s->E; ++e) {
      total += s->r->rms[e];
      s->r->rms[e] = sqrt(s->r->rms[e] / (double)s->n), s->r->max[e] = sqrt(s->r->max[e]);
    }
    return sqrt(total / ((double)s->n * s->E));
  }
  for (uint32_t e = 0; e < s->E; ++e) {
    double sq = 0, mx = 0;
    for (size_t i = 0; i < s->n; ++i) {
      double acc[3] = {0, 0, 0}, x[3];
      for (uint32_t q = 0; q < s->k; ++q) {
        double w = s->r->weights[i * s->k + q];
        if (w <= 0) continue;
        apply(transform(s, e, s->r->joints[i * s->k + q]), rest(s, i), x);
        for (int d = 0; d < 3; ++d) acc[d] += w * x[d];
      }
      const float *v = example(s, e, i);
      double d2 = 0;
      for (int d = 0; d < 3; ++d) d2 += (acc[d] - v[d]) * (acc[d] - v[d]);
      sq += d2;
      if (d2 > mx) mx = d2;
    }
    s->r->rms[e] = sqrt(sq / (double)s->n), s->r->max[e] = sqrt(mx);
    total += sq;
  }
  return sqrt(total / ((double)s->n * s->E));
}

static void run(const state *s, size_t count, void (*fn)(void *, size_t)) {
  if (s->p->parallel) s->p->parallel(count, fn, (void *)s);
  else
    for (size_t k = 0; k < count; ++k) fn((void *)s, k);
}

int df_ref_fitskin_solve(const df_ref_fitskin *p, df_ref_fitskin_result *r) {
  state s = {.p = p, .r = r, .k = p->influences, .E = p->example_count, .B = p->bones, .n = p->vertex_count};
  s.C = p->candidates < p->bones ? p->candidates : p->bones;
  if (s.C < s.k) s.C = s.k;
  s.label = malloc(sizeof(int) * s.n);
  s.bone_start = malloc(sizeof(size_t) * (s.B + 1));
  s.bone_vertex = malloc(sizeof(uint32_t) * s.n * s.k);
  s.bone_weight = malloc(sizeof(float) * s.n * s.k);
  s.bone_wp = malloc(sizeof(double) * 3 * s.n * s.k);
  s.bone_r = malloc(sizeof(bone_rest) * (s.B ? s.B : 1));
  int rc = -1;
  if (!s.label || !s.bone_start || !s.bone_vertex || !s.bone_weight || !s.bone_wp || !s.bone_r ||
      cluster_trajectories(&s))
    goto done;
  for (int it = 0; it < 4 && !s.failed; ++it) {
    cluster_transforms(&s);
    reassign(&s);
  }
  cluster_transforms(&s);
  /* one-hot start */
  for (size_t i = 0; i < s.n; ++i)
    for (uint32_t q = 0; q < s.k; ++q) {
      r->joints[i * s.k + q] = (uint16_t)(q == 0 ? s.label[i] : 0);
      r->weights[i * s.k + q] = q == 0 ? 1.0f : 0.0f;
    }
  double prev = evaluate(&s);
  if (r->history) r->history[0] = prev;
  r->iterations_run = 0;
  for (uint32_t it = 0; it < p->iterations && !s.failed; ++it) {
    if (p->device && p->device->weights) {
      if (p->device->weights(p->device->user, r->transforms, r->joints, r->weights)) s.failed = 1;
    } else {
      run(&s, (s.n + WEIGHT_BLOCK - 1) / WEIGHT_BLOCK, weight_block);
    }
    if (s.failed || build_bone_lists(&s)) break;
    run(&s, s.E, transform_example); /* FITSKIN_TRANSFORM_SWEEPS sweeps per example */
    double now = evaluate(&s);
    r->iterations_run = it + 1;
    if (r->history) r->history[it + 1] = now;
    if (!(now < prev * (1 - 1e-7))) break; /* converged (or stalled) */
    prev = now;
  }
  if (s.failed) goto done;
  /* heads: each bone's rest centroid (weighted), for the skeleton written */
  memset(r->heads, 0, sizeof(double) * 3 * s.B);
  double *mass = calloc(s.B, sizeof *mass);
  if (!mass) goto done;
  for (size_t i = 0; i < s.n; ++i)
    for (uint32_t q = 0; q < s.k; ++q) {
      double w = r->weights[i * s.k + q];
      uint32_t b = r->joints[i * s.k + q];
      mass[b] += w;
      for (int d = 0; d < 3; ++d) r->heads[3 * b + d] += w * rest(&s, i)[d];
    }
  r->empty_bones = 0;
  for (uint32_t b = 0; b < s.B; ++b) {
    if (mass[b] > 0)
      for (int d = 0; d < 3; ++d) r->heads[3 * b + d] /= mass[b];
    else {
      r->empty_bones++;
      for (uint32_t e = 0; e < s.E; ++e) identity(transform(&s, e, b));
    }
  }
  free(mass);
  rc = 0;
done:
  free(s.label), free(s.bone_start), free(s.bone_vertex), free(s.bone_weight), free(s.bone_wp), free(s.bone_r);
  return rc;
}
