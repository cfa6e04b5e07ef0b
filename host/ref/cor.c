/* Reference centers of rotation. See cor.h. */
#include "cor.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static void slot_range(const df_ref_skin_data *d, size_t v, size_t *b, size_t *e) {
  *b = d->offsets ? d->offsets[v] : v * d->influences;
  *e = d->offsets ? d->offsets[v + 1] : *b + d->influences;
}

/* Growing output of df_ref_cor_subdivide. */
typedef struct builder {
  df_ref_cor_tris *t;
  size_t cap_tris, cap_slots;
} builder;

static int reserve(builder *b, size_t slots) {
  df_ref_cor_tris *t = b->t;
  if (t->count + 1 > b->cap_tris) {
    size_t cap = b->cap_tris ? 2 * b->cap_tris : 1024;
    double *a = realloc(t->area, sizeof(double) * cap);
    if (a) t->area = a;
    double *c = realloc(t->centroid, sizeof(double) * 3 * cap);
    if (c) t->centroid = c;
    size_t *o = realloc(t->offsets, sizeof(size_t) * (cap + 1));
    if (o) t->offsets = o;
    if (!a || !c || !o) return -1;
    if (b->cap_tris == 0) o[0] = 0;
    b->cap_tris = cap;
  }
  size_t used = t->offsets[t->count];
  if (used + slots > b->cap_slots) {
    size_t cap = b->cap_slots ? 2 * b->cap_slots : 4096;
    while (cap < used + slots) cap *= 2;
    uint16_t *j = realloc(t->joints, sizeof(uint16_t) * cap);
    if (j) t->joints = j;
    double *w = realloc(t->weights, sizeof(double) * cap);
    if (w) t->weights = w;
    if (!j || !w) return -1;
    b->cap_slots = cap;
  }
  return 0;
}

/* One sub-triangle: corners p[0..2], weights w[0..2] dense over `support`
 * (m joints ascending). */
static int emit(builder *b, const double *p[3], const double *w[3], const uint16_t *support, size_t m) {
  double e1[3], e2[3];
  for (int i = 0; i < 3; ++i) e1[i] = p[1][i] - p[0][i], e2[i] = p[2][i] - p[0][i];
  double cx = e1[1] * e2[2] - e1[2] * e2[1], cy = e1[2] * e2[0] - e1[0] * e2[2], cz = e1[0] * e2[1] - e1[1] * e2[0];
  double area = 0.5 * sqrt(cx * cx + cy * cy + cz * cz);
  if (!(area > 0)) return 0; /* weighs nothing */
  if (reserve(b, m)) return -1;
  df_ref_cor_tris *t = b->t;
  size_t k = t->count, s = t->offsets[k];
  t->area[k] = area;
  for (int i = 0; i < 3; ++i) t->centroid[3 * k + i] = (p[0][i] + p[1][i] + p[2][i]) / 3.0;
  for (size_t j = 0; j < m; ++j) {
    double mean = (w[0][j] + w[1][j] + w[2][j]) / 3.0;
    if (mean > 0) t->joints[s] = support[j], t->weights[s] = mean, s++;
  }
  t->offsets[k + 1] = s;
  t->count = k + 1;
  return 0;
}

static double dist2(const double *a, const double *b, size_t m) {
  double s = 0;
  for (size_t j = 0; j < m; ++j) s += (a[j] - b[j]) * (a[j] - b[j]);
  return s;
}

/* Weights are linear over a triangle, so each of the four halves' edges
 * differs by exactly half of a parent edge's difference: a triangle whose
 * largest edge difference is D splits to the uniform depth
 * min(max_depth, smallest k with D / 2^k <= epsilon). */
static int split_depth(const double *w[3], size_t m, double epsilon, int max_depth) {
  double worst = sqrt(fmax(dist2(w[0], w[1], m), fmax(dist2(w[1], w[2], m), dist2(w[2], w[0], m))));
  int k = 0;
  while (k < max_depth && worst > epsilon) worst *= 0.5, ++k;
  return k;
}

/* Midpoint split, `levels` more times. scratch holds, per level, three
 * midpoint positions and weight vectors. */
static int split(builder *b, const double *p[3], const double *w[3], const uint16_t *support, size_t m, int levels,
                 double *scratch) {
  if (levels == 0) return emit(b, p, w, support, m);
  double *mp = scratch, *mw = scratch + 9; /* midpoints of edges 01, 12, 20 */
  for (int e = 0; e < 3; ++e) {
    int a = e, c = (e + 1) % 3;
    for (int i = 0; i < 3; ++i) mp[3 * e + i] = 0.5 * (p[a][i] + p[c][i]);
    for (size_t j = 0; j < m; ++j) mw[m * (size_t)e + j] = 0.5 * (w[a][j] + w[c][j]);
  }
  const double *m01 = mp, *m12 = mp + 3, *m20 = mp + 6;
  const double *w01 = mw, *w12 = mw + m, *w20 = mw + 2 * m;
  const double *cp[4][3] = {{p[0], m01, m20}, {m01, p[1], m12}, {m20, m12, p[2]}, {m01, m12, m20}};
  const double *cw[4][3] = {{w[0], w01, w20}, {w01, w[1], w12}, {w20, w12, w[2]}, {w01, w12, w20}};
  double *next = scratch + 9 + 3 * m;
  for (int c = 0; c < 4; ++c) {
    int rc = split(b, cp[c], cw[c], support, m, levels - 1, next);
    if (rc) return rc;
  }
  return 0;
}

int df_ref_cor_subdivide(const df_ref_skin_data *d, const uint32_t *tris, size_t ntris, double epsilon, int max_depth,
                         size_t max_count, df_ref_cor_tris *out) {
  memset(out, 0, sizeof *out);
  builder b = {out, 0, 0};
  if (reserve(&b, 0)) return -1;
  size_t kmax = 0;
  for (size_t v = 0; v < d->vertex_count; ++v) {
    size_t s, e;
    slot_range(d, v, &s, &e);
    if (e - s > kmax) kmax = e - s;
  }
  size_t mmax = 3 * kmax;
  uint16_t *support = malloc(sizeof(uint16_t) * (mmax ? mmax : 1));
  double *corner = malloc(sizeof(double) * 3 * (mmax ? mmax : 1));
  double *scratch = malloc(sizeof(double) * (size_t)(max_depth + 1) * (9 + 3 * (mmax ? mmax : 1)));
  int rc = (!support || !corner || !scratch) ? -1 : 0;
  /* pass 0 counts (nothing is allocated for an input over the limit); pass 1 splits */
  size_t total = 0;
  for (int pass = 0; pass < 2 && !rc; ++pass) {
    for (size_t t = 0; t < ntris && !rc; ++t) {
      /* The union of the corners' joints with non-zero weight, ascending. */
      size_t m = 0;
      for (int c = 0; c < 3; ++c) {
        size_t s, e;
        slot_range(d, tris[3 * t + (size_t)c], &s, &e);
        for (size_t k = s; k < e; ++k) {
          if (!(d->weights[k] > 0)) continue;
          uint16_t j = d->joints[k];
          size_t at = 0;
          while (at < m && support[at] < j) ++at;
          if (at < m && support[at] == j) continue;
          memmove(support + at + 1, support + at, sizeof(uint16_t) * (m - at));
          support[at] = j;
          ++m;
        }
      }
      double pos[9];
      const double *p[3], *w[3];
      for (int c = 0; c < 3; ++c) {
        size_t v = tris[3 * t + (size_t)c], s, e;
        for (int i = 0; i < 3; ++i) pos[3 * c + i] = d->positions[3 * v + (size_t)i];
        double *wc = corner + m * (size_t)c;
        for (size_t j = 0; j < m; ++j) wc[j] = 0;
        slot_range(d, v, &s, &e);
        for (size_t k = s; k < e; ++k)
          for (size_t j = 0; j < m; ++j)
            if (support[j] == d->joints[k] && d->weights[k] > 0) wc[j] += d->weights[k];
        p[c] = pos + 3 * c, w[c] = wc;
      }
      int levels = split_depth(w, m, epsilon, max_depth);
      if (pass == 0) {
        total += (size_t)1 << (2 * levels);
        if (total > max_count) rc = -2;
      } else {
        rc = split(&b, p, w, support, m, levels, scratch);
      }
    }
  }
  free(support);
  free(corner);
  free(scratch);
  if (rc) df_ref_cor_tris_free(out);
  return rc;
}

void df_ref_cor_tris_free(df_ref_cor_tris *t) {
  if (!t) return;
  free(t->area);
  free(t->centroid);
  free(t->offsets);
  free(t->joints);
  free(t->weights);
  memset(t, 0, sizeof *t);
}

int df_ref_cor_centers(const df_ref_skin_data *d, uint32_t joint_count, const df_ref_cor_tris *t, double sigma,
                       const size_t *vertices, size_t count, float *centers, unsigned char *fallback) {
  double *wi = calloc(joint_count ? joint_count : 1, sizeof(double));
  if (!wi) return -1;
  const double inv_s2 = 1.0 / (sigma * sigma);
  for (size_t n = 0; n < count; ++n) {
    size_t v = vertices ? vertices[n] : n, b, e;
    slot_range(d, v, &b, &e);
    for (size_t k = b; k < e; ++k) wi[d->joints[k]] += d->weights[k];
    double num[3] = {0, 0, 0}, den = 0;
    for (size_t s = 0; s < t->count; ++s) {
      /* s(w_i, w_t) = sum over joint pairs j < k of both vectors */
      double sim = 0;
      for (size_t a = t->offsets[s]; a < t->offsets[s + 1]; ++a) {
        double wij = wi[t->joints[a]], wtj = t->weights[a];
        if (!(wij > 0)) continue;
        for (size_t c = a + 1; c < t->offsets[s + 1]; ++c) {
          double wik = wi[t->joints[c]], wtk = t->weights[c];
          if (!(wik > 0)) continue;
          double dd = wij * wtk - wik * wtj;
          sim += wij * wik * wtj * wtk * exp(-dd * dd * inv_s2);
        }
      }
      double f = sim * t->area[s];
      for (int i = 0; i < 3; ++i) num[i] += f * t->centroid[3 * s + (size_t)i];
      den += f;
    }
    float *o = centers + 3 * n;
    for (int i = 0; i < 3; ++i) o[i] = den > 0 ? (float)(num[i] / den) : d->positions[3 * v + (size_t)i];
    if (fallback) fallback[n] = !(den > 0);
    for (size_t k = b; k < e; ++k) wi[d->joints[k]] = 0;
  }
  free(wi);
  return 0;
}
