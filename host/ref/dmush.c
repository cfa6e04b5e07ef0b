/* Reference delta mush. See dmush.h. */
#include "dmush.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static int cmp_u32(const void *a, const void *b) {
  uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
  return (x > y) - (x < y);
}

/* cot of the angle at o between o->a and o->b. */
static double cot_at(const float *o, const float *a, const float *b) {
  double u[3], v[3];
  for (int i = 0; i < 3; ++i) u[i] = (double)a[i] - o[i], v[i] = (double)b[i] - o[i];
  double c[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  double s = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
  return s > 0 ? (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) / s : 0.0;
}

/* Topology of the triangles as given (build), before welding. */
static int build(size_t n, const float *p, const uint32_t *tris, size_t ntris, int cotan, df_ref_dm_mesh *m) {
  memset(m, 0, sizeof *m);
  m->vertex_count = n, m->triangle_count = ntris;
  m->adj_offsets = calloc(n + 1, sizeof(uint32_t));
  m->vf_offsets = calloc(n + 1, sizeof(uint32_t));
  m->tris = malloc(sizeof(uint32_t) * 3 * (ntris ? ntris : 1));
  uint32_t *pairs = malloc(sizeof(uint32_t) * 12 * (ntris ? ntris : 1)); /* (v, neighbour) both ways */
  if (!m->adj_offsets || !m->vf_offsets || !m->tris || !pairs) goto oom;
  memcpy(m->tris, tris, sizeof(uint32_t) * 3 * ntris);
  for (size_t t = 0; t < ntris; ++t)
    for (int c = 0; c < 3; ++c) {
      uint32_t a = tris[3 * t + (size_t)c], b = tris[3 * t + (size_t)(c + 1) % 3];
      pairs[12 * t + 4 * (size_t)c] = a, pairs[12 * t + 4 * (size_t)c + 1] = b;
      pairs[12 * t + 4 * (size_t)c + 2] = b, pairs[12 * t + 4 * (size_t)c + 3] = a;
      m->vf_offsets[a + 1]++;
    }
  qsort(pairs, 6 * ntris, 2 * sizeof(uint32_t), cmp_u32); /* by v (first word), ties unordered */
  /* per vertex: sort its neighbours, drop repeats and itself */
  m->adj = malloc(sizeof(uint32_t) * (6 * ntris + 1));
  m->adj_w = malloc(sizeof(double) * (6 * ntris + 1));
  m->vf = malloc(sizeof(uint32_t) * (3 * ntris + 1));
  if (!m->adj || !m->adj_w || !m->vf) goto oom;
  size_t at = 0, k = 0;
  for (size_t v = 0; v < n; ++v) {
    size_t b = k;
    while (k < 6 * ntris && pairs[2 * k] == v) ++k;
    size_t cnt = k - b;
    uint32_t *nb = malloc(sizeof(uint32_t) * (cnt ? cnt : 1));
    if (!nb) goto oom;
    for (size_t i = 0; i < cnt; ++i) nb[i] = pairs[2 * (b + i) + 1];
    qsort(nb, cnt, sizeof(uint32_t), cmp_u32);
    m->adj_offsets[v] = (uint32_t)at;
    for (size_t i = 0; i < cnt; ++i)
      if (nb[i] != v && (i == 0 || nb[i] != nb[i - 1])) m->adj[at] = nb[i], m->adj_w[at] = 0, at++;
    free(nb);
  }
  m->adj_offsets[n] = (uint32_t)at;
  for (size_t v = 0; v < n; ++v) m->vf_offsets[v + 1] += m->vf_offsets[v];
  uint32_t *fill = calloc(n ? n : 1, sizeof(uint32_t));
  if (!fill) goto oom;
  for (size_t t = 0; t < ntris; ++t)
    for (int c = 0; c < 3; ++c) {
      uint32_t a = tris[3 * t + (size_t)c];
      m->vf[m->vf_offsets[a] + fill[a]++] = (uint32_t)t;
    }
  free(fill);
  /* weights: cotangent, accumulated per (v, neighbour) */
  if (cotan)
    for (size_t t = 0; t < ntris; ++t)
      for (int c = 0; c < 3; ++c) {
        uint32_t o = tris[3 * t + (size_t)c], a = tris[3 * t + (size_t)(c + 1) % 3], b = tris[3 * t + (size_t)(c + 2) % 3];
        double w = 0.5 * cot_at(p + 3 * (size_t)o, p + 3 * (size_t)a, p + 3 * (size_t)b); /* edge a-b */
        for (int side = 0; side < 2; ++side) {
          uint32_t x = side ? b : a, y = side ? a : b;
          for (uint32_t i = m->adj_offsets[x]; i < m->adj_offsets[x + 1]; ++i)
            if (m->adj[i] == y) m->adj_w[i] += w;
        }
      }
  for (size_t v = 0; v < n; ++v) {
    uint32_t b = m->adj_offsets[v], e = m->adj_offsets[v + 1];
    double sum = 0;
    for (uint32_t i = b; i < e; ++i) m->adj_w[i] = fmax(m->adj_w[i], 0.0), sum += m->adj_w[i];
    if (cotan && e > b && !(sum > 0)) m->clamped_rows++;
    for (uint32_t i = b; i < e; ++i) m->adj_w[i] = sum > 0 ? m->adj_w[i] / sum : 1.0 / (e - b);
  }
  free(pairs);
  return 0;
oom:
  free(pairs);
  df_ref_dm_mesh_free(m);
  return -1;
}

/* A vertex's position bits and index, sorted to find coincident ones
 * (the comparator needs no global: the reference is called from any thread). */
typedef struct keyed {
  uint32_t bits[3], index;
} keyed;
static int cmp_keyed(const void *a, const void *b) {
  const keyed *x = a, *y = b;
  for (int k = 0; k < 3; ++k)
    if (x->bits[k] != y->bits[k]) return x->bits[k] < y->bits[k] ? -1 : 1;
  return (x->index > y->index) - (x->index < y->index);
}

int df_ref_dm_mesh_build(size_t n, const float *p, const uint32_t *tris, size_t ntris, int cotan, df_ref_dm_mesh *m) {
  /* rep[v]: the lowest vertex at v's bit-identical position */
  keyed *order = malloc(sizeof(keyed) * (n ? n : 1));
  uint32_t *rep = malloc(sizeof(uint32_t) * (n ? n : 1));
  uint32_t *mapped = malloc(sizeof(uint32_t) * 3 * (ntris ? ntris : 1));
  df_ref_dm_mesh w;
  int rc = -1;
  if (!order || !rep || !mapped) goto done;
  for (size_t v = 0; v < n; ++v) {
    memcpy(order[v].bits, p + 3 * v, 12);
    order[v].index = (uint32_t)v;
  }
  qsort(order, n, sizeof(keyed), cmp_keyed);
  for (size_t i = 0; i < n; ++i)
    rep[order[i].index] = i > 0 && !memcmp(order[i].bits, order[i - 1].bits, 12) ? rep[order[i - 1].index] : order[i].index;
  for (size_t k = 0; k < 3 * ntris; ++k) mapped[k] = rep[tris[k]];
  if (build(n, p, mapped, ntris, cotan, &w)) goto done;
  /* every vertex takes its representative's rows */
  memset(m, 0, sizeof *m);
  m->vertex_count = n, m->triangle_count = ntris;
  m->tris = w.tris, w.tris = NULL;
  size_t na = 0, nf = 0;
  for (size_t v = 0; v < n; ++v)
    na += w.adj_offsets[rep[v] + 1] - w.adj_offsets[rep[v]], nf += w.vf_offsets[rep[v] + 1] - w.vf_offsets[rep[v]];
  m->adj_offsets = malloc(sizeof(uint32_t) * (n + 1));
  m->vf_offsets = malloc(sizeof(uint32_t) * (n + 1));
  m->adj = malloc(sizeof(uint32_t) * (na ? na : 1));
  m->adj_w = malloc(sizeof(double) * (na ? na : 1));
  m->vf = malloc(sizeof(uint32_t) * (nf ? nf : 1));
  if (na > UINT32_MAX || nf > UINT32_MAX || !m->adj_offsets || !m->vf_offsets || !m->adj || !m->adj_w || !m->vf) {
    df_ref_dm_mesh_free(m);
    df_ref_dm_mesh_free(&w);
    goto done;
  }
  na = nf = 0;
  for (size_t v = 0; v < n; ++v) {
    uint32_t r = rep[v];
    m->adj_offsets[v] = (uint32_t)na, m->vf_offsets[v] = (uint32_t)nf;
    for (uint32_t i = w.adj_offsets[r]; i < w.adj_offsets[r + 1]; ++i) m->adj[na] = w.adj[i], m->adj_w[na++] = w.adj_w[i];
    for (uint32_t i = w.vf_offsets[r]; i < w.vf_offsets[r + 1]; ++i) m->vf[nf++] = w.vf[i];
  }
  m->adj_offsets[n] = (uint32_t)na, m->vf_offsets[n] = (uint32_t)nf;
  m->clamped_rows = w.clamped_rows; /* per position */
  df_ref_dm_mesh_free(&w);
  rc = 0;
done:
  free(order), free(rep), free(mapped);
  return rc;
}

void df_ref_dm_mesh_free(df_ref_dm_mesh *m) {
  if (!m) return;
  free(m->adj_offsets);
  free(m->adj);
  free(m->adj_w);
  free(m->vf_offsets);
  free(m->vf);
  free(m->tris);
  free(m->frame_neighbour);
  memset(m, 0, sizeof *m);
}

void df_ref_dm_smooth(const df_ref_dm_mesh *m, double step, uint32_t iterations, double *x, double *tmp) {
  for (uint32_t it = 0; it < iterations; ++it) {
    for (size_t v = 0; v < m->vertex_count; ++v) {
      double avg[3] = {0, 0, 0};
      uint32_t b = m->adj_offsets[v], e = m->adj_offsets[v + 1];
      for (uint32_t i = b; i < e; ++i)
        for (int c = 0; c < 3; ++c) avg[c] += m->adj_w[i] * x[3 * (size_t)m->adj[i] + (size_t)c];
      for (int c = 0; c < 3; ++c)
        tmp[3 * v + (size_t)c] = e > b ? (1 - step) * x[3 * v + (size_t)c] + step * avg[c] : x[3 * v + (size_t)c];
    }
    memcpy(x, tmp, sizeof(double) * 3 * m->vertex_count);
  }
}

static int unit(double v[3]) {
  double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(l > 0)) return 0;
  for (int i = 0; i < 3; ++i) v[i] /= l;
  return 1;
}

int df_ref_dm_frame(const df_ref_dm_mesh *m, const double *x, size_t v, double f[9]) {
  double nrm[3] = {0, 0, 0};
  for (uint32_t i = m->vf_offsets[v]; i < m->vf_offsets[v + 1]; ++i) {
    const uint32_t *t = m->tris + 3 * (size_t)m->vf[i];
    const double *a = x + 3 * (size_t)t[0], *b = x + 3 * (size_t)t[1], *c = x + 3 * (size_t)t[2];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    nrm[0] += u[1] * w[2] - u[2] * w[1], nrm[1] += u[2] * w[0] - u[0] * w[2], nrm[2] += u[0] * w[1] - u[1] * w[0];
  }
  double tan[3] = {0, 0, 0};
  uint32_t nb = m->frame_neighbour ? m->frame_neighbour[v] : DF_REF_DM_IDENTITY;
  int ok = nb != DF_REF_DM_IDENTITY && unit(nrm);
  if (ok) {
    const double *q = x + 3 * (size_t)nb;
    for (int i = 0; i < 3; ++i) tan[i] = q[i] - x[3 * v + (size_t)i];
    double d = tan[0] * nrm[0] + tan[1] * nrm[1] + tan[2] * nrm[2];
    for (int i = 0; i < 3; ++i) tan[i] -= d * nrm[i];
    ok = unit(tan);
  }
  if (!ok) {
    static const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    memcpy(f, id, sizeof id);
    return 0;
  }
  double bit[3] = {nrm[1] * tan[2] - nrm[2] * tan[1], nrm[2] * tan[0] - nrm[0] * tan[2], nrm[0] * tan[1] - nrm[1] * tan[0]};
  for (int i = 0; i < 3; ++i) f[i] = tan[i], f[3 + i] = bit[i], f[6 + i] = nrm[i];
  return 1;
}

static void mul(const double f[9], const float *x, float *o) { /* o = F x */
  for (int r = 0; r < 3; ++r) o[r] = (float)(f[3 * r] * x[0] + f[3 * r + 1] * x[1] + f[3 * r + 2] * x[2]);
}

/* The frame neighbour of v on the smoothed surface x (see dmush.h); p the
 * rest positions, whose edges measure how far smoothing shrank the ring. */
static uint32_t pick_neighbour(const df_ref_dm_mesh *m, const double *x, const float *p, size_t v, double scale) {
  double nrm[3] = {0, 0, 0}, total = 0, longest_edge = 0;
  for (uint32_t i = m->vf_offsets[v]; i < m->vf_offsets[v + 1]; ++i) {
    const uint32_t *t = m->tris + 3 * (size_t)m->vf[i];
    const double *a = x + 3 * (size_t)t[0], *b = x + 3 * (size_t)t[1], *c = x + 3 * (size_t)t[2];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double cr[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    for (int k = 0; k < 3; ++k) nrm[k] += cr[k];
    total += sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
    double z[3] = {c[0] - b[0], c[1] - b[1], c[2] - b[2]};
    longest_edge = fmax(longest_edge, sqrt(fmax(u[0] * u[0] + u[1] * u[1] + u[2] * u[2],
                                                fmax(w[0] * w[0] + w[1] * w[1] + w[2] * w[2], z[0] * z[0] + z[1] * z[1] + z[2] * z[2]))));
  }
  double len = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
  /* |N| / longest edge is a height of the ring's triangles: it must be resolvable too */
  if (!(len > DF_REF_DM_CONDITION * total) || !(len > DF_REF_DM_RESOLVE * scale * longest_edge)) return DF_REF_DM_IDENTITY;
  for (int k = 0; k < 3; ++k) nrm[k] /= len;
  uint32_t best = DF_REF_DM_IDENTITY;
  double best_len = 0, longest = 0;
  for (uint32_t i = m->adj_offsets[v]; i < m->adj_offsets[v + 1]; ++i) {
    const double *q = x + 3 * (size_t)m->adj[i];
    double e[3] = {q[0] - x[3 * v], q[1] - x[3 * v + 1], q[2] - x[3 * v + 2]};
    double d = e[0] * nrm[0] + e[1] * nrm[1] + e[2] * nrm[2];
    const float *r = p + 3 * (size_t)m->adj[i], *o = p + 3 * v;
    double full = sqrt(((double)r[0] - o[0]) * ((double)r[0] - o[0]) + ((double)r[1] - o[1]) * ((double)r[1] - o[1]) +
                       ((double)r[2] - o[2]) * ((double)r[2] - o[2]));
    for (int k = 0; k < 3; ++k) e[k] -= d * nrm[k];
    double l = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    longest = fmax(longest, full); /* the rest edge */
    if (l > best_len) best_len = l, best = m->adj[i];
  }
  return best_len > DF_REF_DM_CONDITION * longest && best_len > DF_REF_DM_RESOLVE * scale ? best : DF_REF_DM_IDENTITY;
}

int df_ref_dm_rest(df_ref_dm_mesh *m, const float *p, const float *normals, const float *tangents, double step,
                   uint32_t iterations, float *deltas, float *local_normals, float *local_tangents, size_t *degenerate) {
  size_t n = m->vertex_count;
  double *s = malloc(sizeof(double) * 3 * (n ? n : 1)), *tmp = malloc(sizeof(double) * 3 * (n ? n : 1));
  if (!s || !tmp) {
    free(s);
    free(tmp);
    return -1;
  }
  for (size_t i = 0; i < 3 * n; ++i) s[i] = p[i];
  df_ref_dm_smooth(m, step, iterations, s, tmp);
  if (!m->frame_neighbour && !(m->frame_neighbour = malloc(sizeof(uint32_t) * (n ? n : 1)))) {
    free(s);
    free(tmp);
    return -1;
  }
  double scale = 0; /* the largest coordinate: float resolves about 6e-8 of it */
  for (size_t i = 0; i < 3 * n; ++i) scale = fmax(scale, fabs(p[i]));
  for (size_t v = 0; v < n; ++v) m->frame_neighbour[v] = pick_neighbour(m, s, p, v, scale);
  size_t bad = 0;
  for (size_t v = 0; v < n; ++v) {
    double f[9];
    bad += !df_ref_dm_frame(m, s, v, f);
    /* F (p - s), in double */
    for (int r = 0; r < 3; ++r)
      deltas[3 * v + (size_t)r] = (float)(f[3 * r] * ((double)p[3 * v] - s[3 * v]) +
                                          f[3 * r + 1] * ((double)p[3 * v + 1] - s[3 * v + 1]) +
                                          f[3 * r + 2] * ((double)p[3 * v + 2] - s[3 * v + 2]));
    if (local_normals) mul(f, normals + 3 * v, local_normals + 3 * v);
    if (local_tangents) mul(f, tangents + 4 * v, local_tangents + 3 * v);
  }
  if (degenerate) *degenerate = bad;
  free(s);
  free(tmp);
  return 0;
}

/* The rotation (row-major) of v's blended joint quaternions q (J x 4), each
 * in the hemisphere of the dominant (first) influence's. */
static void blended_rotation(const df_ref_skin_data *d, const double *q, size_t v, double f[9]) {
  size_t b = d->offsets ? d->offsets[v] : v * d->influences, e = d->offsets ? d->offsets[v + 1] : b + d->influences;
  const double *q0 = q + 4 * (size_t)d->joints[b];
  double r[4] = {0, 0, 0, 0};
  for (size_t k = b; k < e; ++k) {
    const double *qj = q + 4 * (size_t)d->joints[k];
    double w = d->weights[k], dot = qj[0] * q0[0] + qj[1] * q0[1] + qj[2] * q0[2] + qj[3] * q0[3];
    for (int i = 0; i < 4; ++i) r[i] += (dot < 0 ? -w : w) * qj[i];
  }
  double l = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
  double x = r[0] / l, y = r[1] / l, z = r[2] / l, w = r[3] / l;
  /* F = R^T: the frame's rows are R's columns, so F^T delta = R delta */
  f[0] = 1 - 2 * (y * y + z * z), f[3] = 2 * (x * y - z * w), f[6] = 2 * (x * z + y * w);
  f[1] = 2 * (x * y + z * w), f[4] = 1 - 2 * (x * x + z * z), f[7] = 2 * (y * z - x * w);
  f[2] = 2 * (x * z - y * w), f[5] = 2 * (y * z + x * w), f[8] = 1 - 2 * (x * x + y * y);
}

int df_ref_skin_dm(const df_ref_skin_data *d, const float *mats, uint32_t joint_count, const df_ref_dm_mesh *m,
                   double step, uint32_t iterations, const float *deltas, const float *local_normals,
                   const float *local_tangents, const df_ref_skin_out *out) {
  size_t n = d->vertex_count;
  double *q = malloc(sizeof(double) * 4 * (joint_count ? joint_count : 1));
  if (!q) return -1;
  df_ref_dqs_rotations(mats, joint_count, q);
  float *lbs = malloc(sizeof(float) * 3 * (n ? n : 1));
  double *x = malloc(sizeof(double) * 3 * (n ? n : 1)), *tmp = malloc(sizeof(double) * 3 * (n ? n : 1));
  if (!lbs || !x || !tmp) {
    free(lbs), free(x), free(tmp), free(q);
    return -1;
  }
  df_ref_skin_data pd = *d;
  pd.normals = NULL, pd.tangents = NULL;
  df_ref_skin_out lo = {lbs, 12, NULL, 0, NULL, 0};
  df_ref_skin_lbs(&pd, mats, &lo);
  for (size_t i = 0; i < 3 * n; ++i) x[i] = lbs[i];
  df_ref_dm_smooth(m, step, iterations, x, tmp);
  for (size_t v = 0; v < n; ++v) {
    double f[9];
    if (!df_ref_dm_frame(m, x, v, f)) blended_rotation(d, q, v, f);
    const float *dl = deltas + 3 * v;
    float *o = (float *)((char *)out->positions + out->position_stride * v);
    for (int i = 0; i < 3; ++i) /* x + F^T delta */
      o[i] = (float)(x[3 * v + (size_t)i] + f[i] * dl[0] + f[3 + i] * dl[1] + f[6 + i] * dl[2]);
    if (out->normals && local_normals) {
      const float *ln = local_normals + 3 * v;
      float *on = (float *)((char *)out->normals + out->normal_stride * v);
      double nn[3];
      for (int i = 0; i < 3; ++i) nn[i] = f[i] * ln[0] + f[3 + i] * ln[1] + f[6 + i] * ln[2];
      unit(nn);
      for (int i = 0; i < 3; ++i) on[i] = (float)nn[i];
    }
    if (out->tangents && local_tangents) {
      const float *lt = local_tangents + 3 * v;
      float *ot = (float *)((char *)out->tangents + out->tangent_stride * v);
      double tt[3];
      for (int i = 0; i < 3; ++i) tt[i] = f[i] * lt[0] + f[3 + i] * lt[1] + f[6 + i] * lt[2];
      unit(tt);
      for (int i = 0; i < 3; ++i) ot[i] = (float)tt[i];
      ot[3] = d->tangents[4 * v + 3];
    }
  }
  free(lbs), free(x), free(tmp), free(q);
  return 0;
}
