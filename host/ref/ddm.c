/* Reference direct delta mush. See ddm.h. */
#include "ddm.h"

#include "xform.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define SOLVE_TOL 1e-12
#define SOLVE_MAX_SWEEPS 2000

/* y = ((1 + lambda) I - lambda P)^-1 x for `cols` interleaved columns, by
 * the fixed point y = (x + lambda P y) / (1 + lambda), which contracts by
 * lambda / (1 + lambda) (P's rows sum to 1). A vertex without neighbours
 * has P_ii = 1 (y_i = x_i). Returns the sweeps taken. */
static int solve(const df_ref_dm_mesh *m, double lambda, size_t cols, const double *x, double *y, double *tmp) {
  size_t n = m->vertex_count;
  double scale = 0;
  for (size_t i = 0; i < n * cols; ++i) scale = fmax(scale, fabs(x[i]));
  memcpy(y, x, sizeof(double) * n * cols);
  int sweep = 0;
  for (; sweep < SOLVE_MAX_SWEEPS; ++sweep) {
    double change = 0;
    for (size_t v = 0; v < n; ++v) {
      uint32_t b = m->adj_offsets[v], e = m->adj_offsets[v + 1];
      for (size_t c = 0; c < cols; ++c) {
        double py = 0;
        if (e > b)
          for (uint32_t i = b; i < e; ++i) py += m->adj_w[i] * y[cols * m->adj[i] + c];
        else
          py = y[cols * v + c];
        double nv = (x[cols * v + c] + lambda * py) / (1 + lambda);
        change = fmax(change, fabs(nv - y[cols * v + c]));
        tmp[cols * v + c] = nv;
      }
    }
    memcpy(y, tmp, sizeof(double) * n * cols);
    if (!(change > SOLVE_TOL * scale)) break;
  }
  return sweep + 1;
}

/* y = B^T x: `iterations` solves. */
static int smooth(const df_ref_dm_mesh *m, double lambda, uint32_t iterations, size_t cols, double *x, double *y,
                  double *tmp) {
  int worst = 0;
  for (uint32_t it = 0; it < iterations; ++it) {
    int s = solve(m, lambda, cols, x, y, tmp);
    if (s > worst) worst = s;
    memcpy(x, y, sizeof(double) * m->vertex_count * cols);
  }
  return worst;
}

static const int SYM[10][2] = {{0, 0}, {0, 1}, {0, 2}, {0, 3}, {1, 1}, {1, 2}, {1, 3}, {2, 2}, {2, 3}, {3, 3}};

/* One joint's smoothed columns: Psi_ij (10 per vertex) into psi, w'_ij into
 * wk (n), with its own scratch; *sweeps the most a step took, *any whether
 * the joint weighs anything. */
typedef struct joint_job {
  const df_ref_skin_data *d;
  const df_ref_dm_mesh *m;
  uint32_t base, count, iterations;
  double lambda, kappa;
  double *out;     /* count x n x 11: Psi (10) then w' */
  double *scratch; /* count x n x 23 */
  int *sweeps, *any;
} joint_job;

static void one_joint(void *ctx, size_t b) {
  const joint_job *jb = ctx;
  const df_ref_skin_data *d = jb->d;
  size_t n = d->vertex_count;
  uint32_t j = jb->base + (uint32_t)b;
  double *sc = jb->scratch + 23 * n * b, *x = sc, *y = sc + 10 * n, *wk = sc + 20 * n;
  double *tmp = jb->out + 11 * n * b; /* the output doubles as the solves' scratch until the end */
  int any = 0;
  for (size_t k = 0; k < n; ++k) {
    double w = 0;
    size_t s0 = d->offsets ? d->offsets[k] : k * d->influences, e = d->offsets ? d->offsets[k + 1] : s0 + d->influences;
    for (size_t s = s0; s < e; ++s)
      if (d->joints[s] == j) w += d->weights[s];
    double u[4] = {d->positions[3 * k], d->positions[3 * k + 1], d->positions[3 * k + 2], 1};
    for (int c = 0; c < 10; ++c) x[10 * k + (size_t)c] = w * u[SYM[c][0]] * u[SYM[c][1]];
    wk[k] = w;
    any |= w > 0;
  }
  jb->any[b] = any;
  jb->sweeps[b] = 0;
  if (!any) return;
  int s1 = smooth(jb->m, jb->lambda, jb->iterations, 10, x, y, tmp);
  int s2 = smooth(jb->m, jb->kappa, jb->iterations, 1, wk, wk + n, wk + 2 * n);
  jb->sweeps[b] = s1 > s2 ? s1 : s2;
  double *o = jb->out + 11 * n * b;
  for (size_t k = 0; k < n; ++k) {
    memcpy(o + 11 * k, y + 10 * k, sizeof(double) * 10);
    o[11 * k + 10] = wk[n + k];
  }
}

#define JOINT_BATCH 8

int df_ref_ddm_precompute(const df_ref_skin_data *d, uint32_t J, const df_ref_dm_mesh *m, uint32_t iterations,
                          double lambda, double kappa, double alpha, uint32_t keep, df_ref_parallel parallel,
                          df_ref_ddm *o) {
  size_t n = d->vertex_count;
  memset(o, 0, sizeof *o);
  o->vertex_count = n, o->keep = keep;
  o->joints = calloc(n * keep + 1, sizeof(uint16_t));
  o->omega = calloc(n * keep * 10 + 1, sizeof(float));
  double *out = malloc(sizeof(double) * 11 * JOINT_BATCH * (n ? n : 1));
  double *scratch = malloc(sizeof(double) * 23 * JOINT_BATCH * (n ? n : 1));
  double *best = malloc(sizeof(double) * (n * keep + 1)); /* each kept entry's smoothed weight */
  double *total = calloc(n + 1, sizeof(double));
  double *pvec = calloc(3 * n + 1, sizeof(double)); /* p_i = sum_j Psi_ij's translation column */
  double *full = malloc(sizeof(double) * 11 * (n * keep + 1)); /* kept Psi (10) and w' (1) in double */
  int sweeps[JOINT_BATCH], any[JOINT_BATCH];
  int rc = -1;
  if (!o->joints || !o->omega || !out || !scratch || !best || !total || !pvec || !full) goto done;
  for (size_t i = 0; i < n * keep; ++i) best[i] = -1;
  /* joints in batches, each batch's joints in parallel, merged in joint order (the result does not
     depend on the thread count) */
  for (uint32_t base = 0; base < J; base += JOINT_BATCH) {
    uint32_t count = J - base < JOINT_BATCH ? J - base : JOINT_BATCH;
    joint_job jb = {d, m, base, count, iterations, lambda, kappa, out, scratch, sweeps, any};
    if (parallel) parallel(count, one_joint, &jb);
    else
      for (uint32_t b = 0; b < count; ++b) one_joint(&jb, b);
    for (uint32_t b = 0; b < count; ++b) {
      if (!any[b]) continue;
      if (sweeps[b] > o->sweeps) o->sweeps = sweeps[b];
      const uint32_t j = base + b;
      const double *jo = out + 11 * n * b;
      for (size_t i = 0; i < n; ++i) {
        const double *psi = jo + 11 * i;
        for (int c = 0; c < 3; ++c) pvec[3 * i + (size_t)c] += psi[3 + (c == 0 ? 0 : c == 1 ? 3 : 5)];
        double mass = psi[9];
        total[i] += mass;
        /* keep the `keep` largest smoothed weights */
        size_t slot = 0;
        for (size_t q = 1; q < keep; ++q)
          if (best[i * keep + q] < best[i * keep + slot]) slot = q;
        if (mass > best[i * keep + slot]) {
          best[i * keep + slot] = mass;
          o->joints[i * keep + slot] = (uint16_t)j;
          memcpy(full + 11 * (i * keep + slot), psi, sizeof(double) * 11);
        }
      }
    }
  }
  for (size_t i = 0; i < n; ++i) {
    double kept = 0;
    for (size_t q = 0; q < keep; ++q)
      if (best[i * keep + q] > 0) kept += best[i * keep + q];
    o->max_dropped = fmax(o->max_dropped, total[i] - kept);
    /* in coordinates centred on the vertex's rest position c: Omega <- T Omega T^T,
       T = [I -c; 0 1], so float keeps the neighbourhood's spread, not the
       coordinates' size (the runtime centres the joints likewise) */
    const double cen[3] = {d->positions[3 * i], d->positions[3 * i + 1], d->positions[3 * i + 2]};
    const double *p = pvec + 3 * i;
    const double up[4] = {p[0], p[1], p[2], 1};
    for (size_t q = 0; q < keep; ++q) {
      float *om = o->omega + 10 * (i * keep + q);
      if (!(best[i * keep + q] > 0)) {
        o->joints[i * keep + q] = 0;
        memset(om, 0, sizeof(float) * 10);
        continue;
      }
      const double *psi = full + 11 * (i * keep + q);
      double w[4][4], l[4][4];
      for (int c = 0; c < 10; ++c)
        w[SYM[c][0]][SYM[c][1]] = w[SYM[c][1]][SYM[c][0]] =
            (1 - alpha) * psi[c] + alpha * psi[10] * up[SYM[c][0]] * up[SYM[c][1]];
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) { /* (T W T^T)_rc, T_ab = delta_ab - [a < 3, b = 3] cen_a */
          double sum = 0;
          for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b) {
              double tra = (r == a) - (r < 3 && a == 3 ? cen[r] : 0), tcb = (c == b) - (c < 3 && b == 3 ? cen[c] : 0);
              sum += tra * w[a][b] * tcb;
            }
          l[r][c] = sum;
        }
      for (int c = 0; c < 10; ++c) om[c] = (float)l[SYM[c][0]][SYM[c][1]];
    }
  }
  rc = 0;
done:
  free(out), free(scratch), free(best), free(total), free(pvec), free(full);
  if (rc) df_ref_ddm_free(o);
  return rc;
}

void df_ref_ddm_free(df_ref_ddm *o) {
  if (!o) return;
  free(o->joints);
  free(o->omega);
  memset(o, 0, sizeof *o);
}

int df_ref_skin_ddm(const df_ref_skin_data *d, const float *mats, const df_ref_ddm *o, const df_ref_skin_out *out) {
  size_t n = d->vertex_count;
  for (size_t v = 0; v < n; ++v) {
    /* Omega is centred on c, the rest position: joint j maps local rest
       coordinates by [A_j | A_j c + t_j - t0], t0 that translation of the
       first entry's joint, added back at the end */
    const float *c0 = d->positions + 3 * v;
    double q[4][4] = {{0}}, t0[3];
    const float *m0 = mats + 12 * (size_t)o->joints[(size_t)v * o->keep];
    for (int r = 0; r < 3; ++r) t0[r] = m0[4 * r] * (double)c0[0] + m0[4 * r + 1] * (double)c0[1] + m0[4 * r + 2] * (double)c0[2] + m0[4 * r + 3];
    for (uint32_t e = 0; e < o->keep; ++e) {
      const float *om = o->omega + 10 * ((size_t)v * o->keep + e);
      double w[4][4];
      for (int c = 0; c < 10; ++c) w[SYM[c][0]][SYM[c][1]] = w[SYM[c][1]][SYM[c][0]] = om[c];
      const float *mj = mats + 12 * (size_t)o->joints[(size_t)v * o->keep + e];
      for (int r = 0; r < 3; ++r) {
        double mr[4] = {mj[4 * r], mj[4 * r + 1], mj[4 * r + 2],
                        mj[4 * r] * (double)c0[0] + mj[4 * r + 1] * (double)c0[1] + mj[4 * r + 2] * (double)c0[2] + mj[4 * r + 3] - t0[r]};
        for (int c = 0; c < 4; ++c)
          for (int k = 0; k < 4; ++k) q[r][c] += mr[k] * w[k][c];
      }
      for (int c = 0; c < 4; ++c) q[3][c] += w[3][c];
    }
    float *pos = (float *)((char *)out->positions + out->position_stride * v);
    const double s = q[3][3];
    double r[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, t[3] = {0, 0, 0}; /* nothing to fit: the rest position */
    if (s > 0) {
      double pp[3] = {q[3][0] / s, q[3][1] / s, q[3][2] / s}, qq[3] = {q[0][3] / s, q[1][3] / s, q[2][3] / s};
      double a[9], sym[9];
      for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) a[3 * i + k] = q[i][k] / s - qq[i] * pp[k];
      df_polar3(a, r, sym); /* the closest rotation */
      for (int i = 0; i < 3; ++i) t[i] = qq[i] - (r[3 * i] * pp[0] + r[3 * i + 1] * pp[1] + r[3 * i + 2] * pp[2]);
    }
    /* the vertex is the local origin: x' = R 0 + t + t0; nothing to fit (s <= 0): the rest position */
    for (int i = 0; i < 3; ++i) pos[i] = s > 0 ? (float)(t[i] + t0[i]) : c0[i];
    if (d->normals && out->normals) {
      const float *nn = d->normals + 3 * v;
      float *on = (float *)((char *)out->normals + out->normal_stride * v);
      double y[3], l = 0;
      for (int i = 0; i < 3; ++i) y[i] = r[3 * i] * nn[0] + r[3 * i + 1] * nn[1] + r[3 * i + 2] * nn[2], l += y[i] * y[i];
      l = l > 0 ? 1 / sqrt(l) : 0;
      for (int i = 0; i < 3; ++i) on[i] = (float)(y[i] * l);
    }
    if (d->tangents && out->tangents) {
      const float *tg = d->tangents + 4 * v;
      float *ot = (float *)((char *)out->tangents + out->tangent_stride * v);
      double y[3], l = 0;
      for (int i = 0; i < 3; ++i) y[i] = r[3 * i] * tg[0] + r[3 * i + 1] * tg[1] + r[3 * i + 2] * tg[2], l += y[i] * y[i];
      l = l > 0 ? 1 / sqrt(l) : 0;
      for (int i = 0; i < 3; ++i) ot[i] = (float)(y[i] * l);
      ot[3] = tg[3];
    }
  }
  return 0;
}
