/* Optimised centers of rotation, the precompute (deform.h,
 * df_skin_cor_centers): sub-triangles from the reference's splitter, then
 * the joint-pair lists and one device kernel (kernels/cor_centers.cl) over
 * the distinct weight vectors; the reference (host/ref/cor.c) on the
 * reference backend and in check mode. */
#include "skin/skin_internal.h"
#include "ref/cor.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* (sub-triangle, joint pair) entries beyond this are DF_ERR_LIMIT (24 bytes each). */
#define MAX_ENTRIES ((size_t)1 << 26)
/* Check mode runs the O(V T) reference on at most this many vertex x
 * sub-triangle products, sampling the distinct weight vectors evenly. */
#define CHECK_BUDGET 4e8
#define CHECK_TOL 1e-4

static void slot_range(const df_skin *s, size_t v, size_t *b, size_t *e) {
  *b = s->csr ? s->offsets[v] : v * s->influences;
  *e = s->csr ? s->offsets[v + 1] : *b + s->influences;
}

/* ------------------------------------------------ hashing (open addressing) */

typedef struct table {
  size_t cap, used;
  uint64_t *keys; /* UINT64_MAX: empty */
  uint32_t *vals;
} table;

static uint64_t mix(uint64_t x) {
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdull;
  x ^= x >> 33;
  x *= 0xc4ceb9fe1a85ec53ull;
  return x ^ (x >> 33);
}

static int table_init(table *t, size_t cap) {
  t->cap = 16;
  while (t->cap < cap) t->cap *= 2;
  t->used = 0;
  t->keys = malloc(sizeof(uint64_t) * t->cap);
  t->vals = malloc(sizeof(uint32_t) * t->cap);
  if (!t->keys || !t->vals) return -1;
  memset(t->keys, 0xff, sizeof(uint64_t) * t->cap);
  return 0;
}

static void table_free(table *t) {
  free(t->keys);
  free(t->vals);
}

/* The slot of `key` (found or empty). */
static size_t table_slot(const table *t, uint64_t key) {
  size_t h = (size_t)mix(key) & (t->cap - 1);
  while (t->keys[h] != UINT64_MAX && t->keys[h] != key) h = (h + 1) & (t->cap - 1);
  return h;
}

/* The value of a pair key, inserting `next` when absent (*inserted = 1). */
static int table_get(table *t, uint64_t key, uint32_t next, uint32_t *val, int *inserted) {
  size_t h = table_slot(t, key);
  *inserted = 0;
  if (t->keys[h] == key) {
    *val = t->vals[h];
    return 0;
  }
  if (2 * (t->used + 1) > t->cap) { /* grow, rehash */
    table g;
    if (table_init(&g, 2 * t->cap)) {
      table_free(&g);
      return -1;
    }
    for (size_t i = 0; i < t->cap; ++i)
      if (t->keys[i] != UINT64_MAX) {
        size_t s = table_slot(&g, t->keys[i]);
        g.keys[s] = t->keys[i], g.vals[s] = t->vals[i];
      }
    g.used = t->used;
    table_free(t);
    *t = g;
    h = table_slot(t, key);
  }
  t->keys[h] = key, t->vals[h] = next, t->used++;
  *val = next, *inserted = 1;
  return 0;
}

static uint64_t pair_key(uint16_t j, uint16_t k) { return j < k ? ((uint64_t)j << 16) | k : ((uint64_t)k << 16) | j; }

/* ------------------------------------------------ distinct weight vectors */

/* rep[u]: a vertex of distinct influence set u; of_vertex[v]: v's set. */
typedef struct distinct {
  size_t count;
  size_t *rep;
  uint32_t *of_vertex;
} distinct;

static uint64_t influence_hash(const df_skin *s, size_t v) {
  size_t b, e;
  slot_range(s, v, &b, &e);
  uint64_t h = 0x9E3779B97F4A7C15ull ^ (e - b);
  for (size_t k = b; k < e; ++k) {
    uint32_t wb;
    memcpy(&wb, &s->weights[k], sizeof wb);
    h = mix(h ^ (((uint64_t)s->joints[k] << 32) | wb));
  }
  return h;
}

static int same_influences(const df_skin *s, size_t a, size_t c) {
  size_t ab, ae, cb, ce;
  slot_range(s, a, &ab, &ae);
  slot_range(s, c, &cb, &ce);
  if (ae - ab != ce - cb) return 0;
  return !memcmp(s->joints + ab, s->joints + cb, sizeof(uint16_t) * (ae - ab)) &&
         !memcmp(s->weights + ab, s->weights + cb, sizeof(float) * (ae - ab));
}

static int find_distinct(const df_skin *s, distinct *out) {
  size_t n = s->n, cap = 16;
  while (cap < 2 * n) cap *= 2;
  uint64_t *hk = malloc(sizeof(uint64_t) * cap);
  uint32_t *hv = malloc(sizeof(uint32_t) * cap);
  out->rep = malloc(sizeof(size_t) * (n ? n : 1));
  out->of_vertex = malloc(sizeof(uint32_t) * (n ? n : 1));
  out->count = 0;
  if (!hk || !hv || !out->rep || !out->of_vertex) {
    free(hk);
    free(hv);
    return -1;
  }
  for (size_t i = 0; i < cap; ++i) hv[i] = UINT32_MAX;
  for (size_t v = 0; v < n; ++v) {
    uint64_t key = influence_hash(s, v);
    size_t h = (size_t)key & (cap - 1);
    while (hv[h] != UINT32_MAX && !(hk[h] == key && same_influences(s, out->rep[hv[h]], v))) h = (h + 1) & (cap - 1);
    if (hv[h] == UINT32_MAX) {
      hk[h] = key, hv[h] = (uint32_t)out->count;
      out->rep[out->count++] = v;
    }
    out->of_vertex[v] = hv[h];
  }
  free(hk);
  free(hv);
  return 0;
}

/* ------------------------------------------------ the device path */

typedef struct pair_lists {
  size_t pair_count, entry_count, group_count;
  size_t lanes;            /* sub-triangles per group */
  uint32_t *group_offsets; /* pair_count + 1 */
  float *groups;           /* group_count x 6 lanes: w_tj, w_tk, area, cx, cy, cz */
  table ids;               /* pair key -> pair id */
} pair_lists;

static void pair_lists_free(pair_lists *p) {
  free(p->group_offsets);
  free(p->groups);
  table_free(&p->ids);
}

/* Lists every sub-triangle under each joint pair of its mean weights,
 * `lanes` per group, centroids relative to `origin`. */
static df_status build_pair_lists(df_context *ctx, const df_ref_cor_tris *t, const double origin[3], size_t lanes,
                                  pair_lists *p) {
  memset(p, 0, sizeof *p);
  p->lanes = lanes;
  const size_t gf = 6 * lanes; /* floats per group */
  uint32_t *count = NULL, *fill = NULL;
  size_t count_cap = 0;
  df_status st = DF_OK;
  if (table_init(&p->ids, 1024)) goto oom;
  /* pass 1: pair ids and entries per pair */
  for (size_t s = 0; s < t->count; ++s)
    for (size_t a = t->offsets[s]; a < t->offsets[s + 1]; ++a)
      for (size_t c = a + 1; c < t->offsets[s + 1]; ++c) {
        uint32_t id;
        int fresh;
        if (table_get(&p->ids, pair_key(t->joints[a], t->joints[c]), (uint32_t)p->pair_count, &id, &fresh)) goto oom;
        if (fresh) {
          if (p->pair_count == count_cap) {
            size_t cap = count_cap ? 2 * count_cap : 1024;
            uint32_t *g = realloc(count, sizeof(uint32_t) * cap);
            if (!g) goto oom;
            count = g, count_cap = cap;
          }
          count[p->pair_count++] = 0;
        }
        count[id]++;
        if (++p->entry_count > MAX_ENTRIES) {
          st = df_fail(ctx, DF_ERR_LIMIT,
                       "df_skin_cor_centers: more than %zu (sub-triangle, joint pair) entries; raise desc.epsilon or "
                       "prune the weights to fewer influences",
                       MAX_ENTRIES);
          goto done;
        }
      }
  p->group_offsets = malloc(sizeof(uint32_t) * (p->pair_count + 1));
  fill = malloc(sizeof(uint32_t) * (p->pair_count ? p->pair_count : 1));
  if (!p->group_offsets || !fill) goto oom;
  p->group_offsets[0] = 0;
  for (size_t i = 0; i < p->pair_count; ++i)
    p->group_offsets[i + 1] = p->group_offsets[i] + (count[i] + lanes - 1) / lanes;
  p->group_count = p->group_offsets[p->pair_count];
  p->groups = calloc(gf * (p->group_count ? p->group_count : 1), sizeof(float)); /* padding lanes: area 0 */
  if (!p->groups) goto oom;
  for (size_t i = 0; i < p->pair_count; ++i) fill[i] = 0;
  /* pass 2: lanes */
  for (size_t s = 0; s < t->count; ++s)
    for (size_t a = t->offsets[s]; a < t->offsets[s + 1]; ++a)
      for (size_t c = a + 1; c < t->offsets[s + 1]; ++c) {
        uint32_t id;
        int fresh;
        table_get(&p->ids, pair_key(t->joints[a], t->joints[c]), 0, &id, &fresh); /* present: cannot fail */
        size_t lane = fill[id]++;
        float *g = p->groups + gf * ((size_t)p->group_offsets[id] + lane / lanes);
        size_t l = lane % lanes;
        g[l] = (float)t->weights[a]; /* joints ascending: a is the lower joint */
        g[lanes + l] = (float)t->weights[c];
        g[2 * lanes + l] = (float)t->area[s];
        for (int i = 0; i < 3; ++i)
          g[(3 + (size_t)i) * lanes + l] = (float)(t->centroid[3 * s + (size_t)i] - origin[i]);
      }
  goto done;
oom:
  st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_cor_centers: out of memory for the joint-pair lists");
done:
  free(count);
  free(fill);
  if (st) pair_lists_free(p);
  return st;
}

/* Per distinct weight vector, its joint pairs that some list has. */
typedef struct vertex_pairs {
  uint32_t *offsets; /* count + 1 */
  uint32_t *ids;
  float *w; /* 2 per pair: the lower joint's weight, the higher's */
  size_t total;
  double evaluations;
} vertex_pairs;

static df_status build_vertex_pairs(df_skin *s, const distinct *ds, pair_lists *p, vertex_pairs *vp) {
  memset(vp, 0, sizeof *vp);
  size_t cap = 0;
  vp->offsets = malloc(sizeof(uint32_t) * (ds->count + 1));
  if (!vp->offsets) goto oom;
  vp->offsets[0] = 0;
  for (size_t u = 0; u < ds->count; ++u) {
    size_t b, e;
    slot_range(s, ds->rep[u], &b, &e);
    for (size_t a = b; a < e; ++a)
      for (size_t c = a + 1; c < e; ++c) {
        if (!(s->weights[a] > 0) || !(s->weights[c] > 0)) continue;
        uint64_t key = pair_key(s->joints[a], s->joints[c]);
        size_t h = table_slot(&p->ids, key);
        if (p->ids.keys[h] != key) continue; /* no sub-triangle has this pair */
        if (vp->total == cap) {
          cap = cap ? 2 * cap : 4096;
          uint32_t *i2 = realloc(vp->ids, sizeof(uint32_t) * cap);
          if (i2) vp->ids = i2;
          float *w2 = realloc(vp->w, sizeof(float) * 2 * cap);
          if (w2) vp->w = w2;
          if (!i2 || !w2) goto oom;
        }
        uint32_t id = p->ids.vals[h];
        int lower_first = s->joints[a] < s->joints[c];
        vp->ids[vp->total] = id;
        vp->w[2 * vp->total] = lower_first ? s->weights[a] : s->weights[c];
        vp->w[2 * vp->total + 1] = lower_first ? s->weights[c] : s->weights[a];
        vp->evaluations += (double)p->lanes * (p->group_offsets[id + 1] - p->group_offsets[id]);
        vp->total++;
      }
    if (vp->total > UINT32_MAX) goto oom;
    vp->offsets[u + 1] = (uint32_t)vp->total;
  }
  return DF_OK;
oom:
  free(vp->offsets);
  free(vp->ids);
  free(vp->w);
  memset(vp, 0, sizeof *vp);
  return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_cor_centers: out of memory for the vertices' joint pairs");
}

/* sums: per distinct weight vector (sum f c - origin sum f, sum f). */
static df_status run_device(df_skin *s, const distinct *ds, const df_ref_cor_tris *t, double sigma,
                            const double origin[3], float *sums, df_cor_report *rep) {
  pair_lists p;
  vertex_pairs vp;
  /* 16 sub-triangles per work-item step on a CPU device (PoCL widens only
   * explicit vectors: float16 ran 3.7x float4 here, docs/perf.md), 4 on a GPU */
  const size_t lanes = df_use_cpu_kernel(s->ctx, DF_SHAPE_COR, "lanes4") ? 16 : 4;
  df_status st = build_pair_lists(s->ctx, t, origin, lanes, &p);
  if (st) return st;
  if ((st = build_vertex_pairs(s, ds, &p, &vp))) {
    pair_lists_free(&p);
    return st;
  }
  rep->pair_entries = p.entry_count;
  rep->evaluations = vp.evaluations;
  dfcl_runtime *rt = s->ctx->cl;
  cl_int rc = CL_SUCCESS;
  const cl_mem_flags ro = CL_MEM_READ_ONLY;
  cl_mem b_off = dfcl_buffer(rt, ro, sizeof(uint32_t) * (ds->count + 1), vp.offsets, &rc);
  cl_mem b_ids = dfcl_buffer(rt, ro, sizeof(uint32_t) * (vp.total ? vp.total : 1), vp.total ? vp.ids : NULL, &rc);
  cl_mem b_w = dfcl_buffer(rt, ro, sizeof(float) * 2 * (vp.total ? vp.total : 1), vp.total ? vp.w : NULL, &rc);
  cl_mem b_goff = dfcl_buffer(rt, ro, sizeof(uint32_t) * (p.pair_count + 1), p.group_offsets, &rc);
  cl_mem b_groups =
      dfcl_buffer(rt, ro, sizeof(float) * 6 * p.lanes * (p.group_count ? p.group_count : 1), p.groups, &rc);
  cl_mem b_out = dfcl_buffer(rt, CL_MEM_WRITE_ONLY, sizeof(float) * 4 * ds->count, NULL, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, b_out, sizeof(float) * 4 * ds->count); /* DF_POISON */
  cl_kernel k = NULL;
  cl_event ev = NULL;
  char err[DF_CL_ERR_CAPACITY];
  const char *names[1] = {"cor_centers.cl"};
  if (rc != CL_SUCCESS) {
    st = df_skin_cl_fail(s, rc, "clCreateBuffer (centers of rotation tables)");
    goto done;
  }
  char opts[64];
  snprintf(opts, sizeof opts, "-cl-std=CL1.2 -DLANES=%zu", p.lanes);
  if ((rc = dfcl_kernel(rt, names, 1, opts, "cor_centers", &k, err, sizeof err)) != CL_SUCCESS) {
    st = df_cl_fail_err(s->ctx, rc, "skin", err);
    goto done;
  }
  dfcl_arg args[] = {DFCL_UINT(ds->count), DFCL_MEM(b_off), DFCL_MEM(b_ids), DFCL_MEM(b_w), DFCL_MEM(b_goff),
                     DFCL_MEM(b_groups), DFCL_FLOAT(1.0 / (sigma * sigma)), DFCL_MEM(b_out)};
  dfcl_set_args(k, args, sizeof args / sizeof args[0], &rc);
  /* Neighbouring work-items share pair lists; a small group keeps them in cache together. */
  dfcl_launch(rt, k, ds->count, s->ctx->local_size, &ev, &rc);
  dfcl_read(rt, b_out, 1, 0, sizeof(float) * 4 * ds->count, sums, &rc);
  if (rc == CL_SUCCESS) rep->kernel_ms = dfcl_event_ms(ev);
  if (rc != CL_SUCCESS) st = df_skin_cl_fail(s, rc, "the centers of rotation kernel");
done:
  dfcl_event_release(&ev);
  dfcl_kernel_release(&k);
  cl_mem *bufs[] = {&b_off, &b_ids, &b_w, &b_goff, &b_groups, &b_out};
  for (size_t i = 0; i < sizeof bufs / sizeof bufs[0]; ++i) dfcl_mem_release(bufs[i]);
  free(vp.offsets);
  free(vp.ids);
  free(vp.w);
  pair_lists_free(&p);
  return st;
}

/* ------------------------------------------------ entry point */

static df_status read_triangles(df_skin *s, const df_cor_desc *d, uint32_t **out) {
  size_t ts;
  df_status st = df_check_view(s->ctx, "desc.triangles", d->triangles.data, d->triangles.size, d->triangles.stride,
                               d->triangle_count, 12, &ts);
  if (st) return st;
  uint32_t *tris = malloc(sizeof(uint32_t) * 3 * (d->triangle_count ? d->triangle_count : 1));
  if (!tris) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_cor_centers: out of memory for the triangles");
  for (size_t t = 0; t < d->triangle_count; ++t) {
    memcpy(tris + 3 * t, (const char *)d->triangles.data + ts * t, 12);
    for (int c = 0; c < 3; ++c)
      if (tris[3 * t + (size_t)c] >= s->n) {
        st = df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT,
                     "desc.triangles[%zu][%d] = %u is not below the skin's vertex count %zu", t, c,
                     tris[3 * t + (size_t)c], s->n);
        free(tris);
        return st;
      }
  }
  *out = tris;
  return DF_OK;
}

/* Check mode: the reference at an even sample of the distinct weight
 * vectors (all of them when the O(V T) cost allows). */
static df_status check_centers(df_skin *s, const distinct *ds, const df_ref_cor_tris *t, double sigma,
                               const float *centers, df_cor_report *rep) {
  size_t step = 1;
  double cost = (double)ds->count * (double)(t->count ? t->count : 1);
  if (cost > CHECK_BUDGET) step = (size_t)ceil(cost / CHECK_BUDGET);
  size_t m = (ds->count + step - 1) / step;
  size_t *verts = malloc(sizeof(size_t) * (m ? m : 1));
  float *ref = malloc(sizeof(float) * 3 * (m ? m : 1));
  df_ref_skin_data d = df_skin_ref_data(s);
  if (!verts || !ref) goto oom;
  for (size_t i = 0; i < m; ++i) verts[i] = ds->rep[i * step];
  if (df_ref_cor_centers(&d, s->joint_count, t, sigma, verts, m, ref, NULL)) goto oom;
  double scale = 1.0, worst = 0;
  size_t wv = 0;
  for (size_t i = 0; i < 3 * s->n; ++i) scale = fmax(scale, fabs(s->pos[i]));
  for (size_t i = 0; i < m; ++i) {
    const float *a = centers + 3 * verts[i], *b = ref + 3 * i;
    double e = sqrt(((double)a[0] - b[0]) * ((double)a[0] - b[0]) + ((double)a[1] - b[1]) * ((double)a[1] - b[1]) +
                    ((double)a[2] - b[2]) * ((double)a[2] - b[2]));
    if (!(e <= worst)) worst = e, wv = verts[i];
  }
  free(verts);
  free(ref);
  rep->max_check_error = worst;
  if (!(worst <= CHECK_TOL * scale))
    return df_fail(s->ctx, DF_ERR_CHECK_MISMATCH,
                   "check: the center of rotation of vertex %zu differs from the reference by %g (tolerance %g = 1e-4 "
                   "x %g)",
                   wv, worst, CHECK_TOL * scale, scale);
  return DF_OK;
oom:
  free(verts);
  free(ref);
  return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "check mode: out of memory");
}

df_status df_skin_cor_centers(df_skin *s, const df_cor_desc *desc, float *centers_out, df_cor_report *report) {
  if (!s) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = s->ctx;
  if (!desc) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_cor_centers: desc is NULL");
  double t0 = df_now_ms();
  df_cor_report rep = {0};
  double sigma = desc->sigma == 0 ? DF_COR_DEFAULT_SIGMA : desc->sigma;
  double eps = desc->epsilon == 0 ? DF_COR_DEFAULT_EPSILON : desc->epsilon;
  if (!(sigma > 0) || !isfinite(sigma))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.sigma = %g: need a finite value > 0 (0 for %g)", desc->sigma,
                   DF_COR_DEFAULT_SIGMA);
  if (!(eps > 0) || !isfinite(eps))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.epsilon = %g: need a finite value > 0 (0 for %g)", desc->epsilon,
                   DF_COR_DEFAULT_EPSILON);
  uint32_t *tris = NULL;
  df_status st = read_triangles(s, desc, &tris);
  if (st) return st;
  df_ref_skin_data d = df_skin_ref_data(s);
  df_ref_cor_tris sub;
  distinct ds = {0, NULL, NULL};
  float *centers = NULL, *sums = NULL;
  unsigned char *fell = NULL;
  int rc = df_ref_cor_subdivide(&d, tris, desc->triangle_count, eps, DF_COR_MAX_DEPTH, DF_COR_MAX_SUBTRIANGLES, &sub);
  free(tris);
  if (rc == -2)
    return df_fail(ctx, DF_ERR_LIMIT,
                   "df_skin_cor_centers: splitting to epsilon %g makes more than %u sub-triangles; raise desc.epsilon",
                   eps, DF_COR_MAX_SUBTRIANGLES);
  if (rc) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_cor_centers: out of memory splitting the triangles");
  rep.subdivided_triangles = sub.count;
  if (find_distinct(s, &ds)) goto oom;
  rep.distinct_weights = ds.count;
  centers = malloc(sizeof(float) * 3 * (s->n ? s->n : 1));
  fell = malloc(ds.count ? ds.count : 1);
  if (!centers || !fell) goto oom;
  if (ctx->backend == DF_BACKEND_REFERENCE) {
    float *c = malloc(sizeof(float) * 3 * (ds.count ? ds.count : 1));
    if (!c || df_ref_cor_centers(&d, s->joint_count, &sub, sigma, ds.rep, ds.count, c, fell)) {
      free(c);
      goto oom;
    }
    for (size_t v = 0; v < s->n; ++v) memcpy(centers + 3 * v, c + 3 * (size_t)ds.of_vertex[v], 12);
    free(c);
  } else if (s->n > 0) {
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY}, origin[3];
    for (size_t v = 0; v < s->n; ++v)
      for (int i = 0; i < 3; ++i) lo[i] = fmin(lo[i], s->pos[3 * v + (size_t)i]), hi[i] = fmax(hi[i], s->pos[3 * v + (size_t)i]);
    for (int i = 0; i < 3; ++i) origin[i] = 0.5 * (lo[i] + hi[i]);
    if (!(sums = malloc(sizeof(float) * 4 * (ds.count ? ds.count : 1)))) goto oom;
    if ((st = run_device(s, &ds, &sub, sigma, origin, sums, &rep))) goto done;
    for (size_t u = 0; u < ds.count; ++u) {
      const float *q = sums + 4 * u;
      fell[u] = !(q[3] > 0) || !isfinite(q[3]);
    }
    for (size_t v = 0; v < s->n; ++v) {
      const float *q = sums + 4 * (size_t)ds.of_vertex[v];
      for (int i = 0; i < 3; ++i)
        centers[3 * v + (size_t)i] = (float)(q[i] / (double)q[3] + origin[i]);
    }
  }
  /* Where nothing shares a pair the center is the vertex itself (CoR = LBS). */
  for (size_t v = 0; v < s->n; ++v)
    if (fell[ds.of_vertex[v]]) {
      memcpy(centers + 3 * v, s->pos + 3 * v, 12);
      rep.fallback_vertices++;
    }
  if (ctx->backend == DF_BACKEND_OPENCL && (ctx->flags & DF_CONTEXT_CHECK) &&
      (st = check_centers(s, &ds, &sub, sigma, centers, &rep)))
    goto done;
  if ((st = df_skin_store_centers(s, centers, 12, "centers"))) goto done;
  if (centers_out) memcpy(centers_out, centers, sizeof(float) * 3 * s->n);
  goto done;
oom:
  st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_cor_centers: out of memory");
done:
  rep.ms = df_now_ms() - t0;
  if (report) *report = rep;
  df_ref_cor_tris_free(&sub);
  free(ds.rep);
  free(ds.of_vertex);
  free(centers);
  free(sums);
  free(fell);
  return st;
}
