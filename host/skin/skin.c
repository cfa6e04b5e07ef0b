/* Skinning jobs: validation and packing at create, per-frame dispatch to the
 * OpenCL kernels (kernels/skin_lbs.cl, kernels/skin_dqs.cl) or the reference
 * (host/ref/skin.c), and check mode comparing the two. */
#include "core/internal.h"
#include "ref/skin.h"
#include "ref/xform.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_FIXED_INFLUENCES 8
#define SUM_TOLERANCE 1e-4
#define CHECK_POSITION_TOL 1e-4
#define CHECK_UNIT_TOL 1e-3

enum { VARIANT_LBS, VARIANT_DQS, VARIANT_DQS_TWO_PHASE, VARIANT_COUNT };

struct df_skin {
  df_context *ctx;
  df_skin_method method;
  size_t n;
  uint32_t influences, joint_count;
  int csr;             /* variable-length layout */
  size_t slot_count;   /* entries in joints/weights */
  float *pos, *nrm, *tan;
  uint16_t *joints;
  float *weights;
  uint32_t *offsets;   /* csr only: n + 1 */
  df_skin_info info;
  float *check_buf;      /* check mode: n * (3 + 3 + 4) floats */
  /* DQS dominant-joint pairs (built on the first DQS run on OpenCL): slot k
   * of a vertex indexes pair (its dominant joint, its joint k). */
  int pairs_state;        /* 0 not built, 1 paired, -1 too many pairs: kernel flips itself */
  uint32_t pair_count;
  uint16_t *pair_slots;   /* slot_count */
  uint16_t *pair_dominant, *pair_joint; /* pair_count each */
  /* Per-frame kernel tables (host side), sized for max(joint_count, pair_count). */
  float *table;           /* LBS: 16 floats per joint; DQS: 8 per entry */
  float *scale_table;     /* two-phase: 16 floats per entry */
  double *frame_dq;       /* 8 per joint */
  double *frame_scale;    /* 9 per joint */
  /* OpenCL */
  cl_mem b_pos, b_nrm, b_tan, b_joints, b_weights, b_offsets, b_pair_slots, b_table, b_scale;
  size_t b_table_size, b_scale_size;
  cl_mem b_out_pos, b_out_nrm, b_out_tan;
  cl_kernel kernels[VARIANT_COUNT][2][2]; /* [variant][normals][tangents] */
};

/* --------------------------------------------------------------- create */

static int finite3(const float *p, int count) {
  for (int i = 0; i < count; ++i)
    if (!isfinite(p[i])) return 0;
  return 1;
}

static const void *elem(const df_view *v, size_t stride, size_t i) { return (const char *)v->data + stride * i; }

/* Copies a strided float attribute into a packed array, rejecting non-finite values. */
static df_status pack_floats(df_context *ctx, const char *name, const df_view *v, size_t stride, size_t n,
                             int comps, float **out) {
  float *dst = malloc(sizeof(float) * (size_t)comps * (n ? n : 1));
  if (!dst) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory packing %zu vertices", name, n);
  for (size_t i = 0; i < n; ++i) {
    const float *src = elem(v, stride, i);
    memcpy(dst + (size_t)comps * i, src, sizeof(float) * (size_t)comps);
    if (!finite3(dst + (size_t)comps * i, comps)) {
      int c = 0;
      while (isfinite(dst[(size_t)comps * i + (size_t)c])) ++c;
      float bad = dst[(size_t)comps * i + (size_t)c];
      free(dst);
      return df_fail(ctx, DF_ERR_NON_FINITE, "%s[vertex %zu][%d] is %s", name, i, c, isnan(bad) ? "NaN" : "Inf");
    }
  }
  *out = dst;
  return DF_OK;
}

typedef struct influence {
  uint16_t joint;
  float weight;
} influence;

/* Sort by weight descending, then joint ascending: the dominant influence first. */
static void sort_influences(influence *a, uint32_t k) {
  for (uint32_t i = 1; i < k; ++i) {
    influence x = a[i];
    uint32_t j = i;
    while (j > 0 && (a[j - 1].weight < x.weight || (a[j - 1].weight == x.weight && a[j - 1].joint > x.joint))) {
      a[j] = a[j - 1];
      --j;
    }
    a[j] = x;
  }
}

/* Validates every vertex's influences and fills the packed layout. */
static df_status pack_influences(df_skin *s, const df_skin_desc *d, size_t jstride, size_t wstride) {
  df_context *ctx = s->ctx;
  uint32_t K = s->influences;
  size_t cap;
  if (!df_mul_ok(s->n, K, &cap) || cap > UINT32_MAX)
    return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "vertex_count %zu x influences %u exceeds 2^32 slots", s->n, K);
  influence *tmp = malloc(sizeof *tmp * K);
  if (!tmp) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  size_t slots = 0;
  if (s->csr) {
    s->offsets = malloc(sizeof(uint32_t) * (s->n + 1));
    if (!s->offsets) {
      free(tmp);
      return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for %zu influence offsets", s->n + 1);
    }
  }
  s->joints = malloc(sizeof(uint16_t) * (cap ? cap : 1));
  s->weights = malloc(sizeof(float) * (cap ? cap : 1));
  if (!s->joints || !s->weights) {
    free(tmp);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for %zu influences", cap);
  }
  for (size_t v = 0; v < s->n; ++v) {
    const uint16_t *jv = elem(&d->joints, jstride, v);
    const float *wv = elem(&d->weights, wstride, v);
    double sum = 0.0;
    for (uint32_t k = 0; k < K; ++k) {
      uint16_t j;
      float w;
      memcpy(&j, jv + k, sizeof j);
      memcpy(&w, wv + k, sizeof w);
      if (!isfinite(w)) {
        free(tmp);
        return df_fail(ctx, DF_ERR_NON_FINITE, "weights[vertex %zu][influence %u] is %s", v, k, isnan(w) ? "NaN" : "Inf");
      }
      if (w < 0.0f) {
        free(tmp);
        return df_fail(ctx, DF_ERR_NEGATIVE_WEIGHT, "weights[vertex %zu][influence %u] = %g is negative", v, k, (double)w);
      }
      if (j >= s->joint_count) {
        free(tmp);
        return df_fail(ctx, DF_ERR_JOINT_INDEX, "joints[vertex %zu][influence %u] = %u is not below joint_count %u", v, k,
                       (unsigned)j, s->joint_count);
      }
      for (uint32_t p = 0; p < k; ++p)
        if (tmp[p].joint == j && w > 0.0f && tmp[p].weight > 0.0f) {
          free(tmp);
          return df_fail(ctx, DF_ERR_DUPLICATE_JOINT,
                         "joints[vertex %zu]: joint %u appears at influences %u and %u, both with non-zero weight", v,
                         (unsigned)j, p, k);
        }
      tmp[k].joint = j;
      tmp[k].weight = w;
      sum += w;
    }
    if (sum <= 0.0) {
      free(tmp);
      return df_fail(ctx, DF_ERR_ZERO_WEIGHTS, "weights[vertex %zu]: all %u weights are zero", v, K);
    }
    if (fabs(sum - 1.0) > SUM_TOLERANCE) {
      if (s->info.renormalized_vertices == 0) s->info.first_renormalized_vertex = v;
      s->info.renormalized_vertices++;
    }
    for (uint32_t k = 0; k < K; ++k) tmp[k].weight = (float)(tmp[k].weight / sum);
    sort_influences(tmp, K);
    if (s->csr) s->offsets[v] = (uint32_t)slots;
    for (uint32_t k = 0; k < K; ++k) {
      if (s->csr && tmp[k].weight == 0.0f) break; /* sorted: the rest are zero too */
      s->joints[slots] = tmp[k].joint;
      s->weights[slots] = tmp[k].weight;
      slots++;
    }
  }
  if (s->csr) s->offsets[s->n] = (uint32_t)slots;
  s->slot_count = slots;
  free(tmp);
  return DF_OK;
}

static df_status cl_fail(df_skin *s, cl_int rc, const char *what) { return df_cl_fail(s->ctx, rc, "skin", what); }

static df_status upload(df_skin *s) {
  cl_int rc = CL_SUCCESS;
  const cl_mem_flags ro = CL_MEM_READ_ONLY;
  size_t n = s->n;
  s->b_pos = dfcl_buffer(s->ctx->cl, ro, n * 12, s->pos, &rc);
  if (s->nrm) s->b_nrm = dfcl_buffer(s->ctx->cl, ro, n * 12, s->nrm, &rc);
  if (s->tan) s->b_tan = dfcl_buffer(s->ctx->cl, ro, n * 16, s->tan, &rc);
  s->b_joints = dfcl_buffer(s->ctx->cl, ro, s->slot_count * 2, s->joints, &rc);
  s->b_weights = dfcl_buffer(s->ctx->cl, ro, s->slot_count * 4, s->weights, &rc);
  if (s->csr) s->b_offsets = dfcl_buffer(s->ctx->cl, ro, (n + 1) * 4, s->offsets, &rc);
  s->b_out_pos = dfcl_buffer(s->ctx->cl, CL_MEM_WRITE_ONLY, n * 12, NULL, &rc);
  if (s->nrm) s->b_out_nrm = dfcl_buffer(s->ctx->cl, CL_MEM_WRITE_ONLY, n * 12, NULL, &rc);
  if (s->tan) s->b_out_tan = dfcl_buffer(s->ctx->cl, CL_MEM_WRITE_ONLY, n * 16, NULL, &rc);
  if (rc != CL_SUCCESS) return cl_fail(s, rc, "clCreateBuffer (uploading rest data)");
  return DF_OK;
}

df_status df_skin_create(df_context *ctx, const df_skin_desc *d, df_skin **out) {
  if (!ctx) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "df_skin_create: ctx is NULL");
  if (!d || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_create: %s is NULL", d ? "out" : "desc");
  *out = NULL;
  if (d->method != DF_SKIN_LBS && d->method != DF_SKIN_DQS)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.method: unknown value %d", (int)d->method);
  if (d->influences == 0) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.influences is 0 (need >= 1)");
  if (d->joint_count == 0 || d->joint_count > 65536u)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.joint_count = %u: need 1..65536 (uint16 joint indices)",
                   d->joint_count);
  if (d->vertex_count > UINT32_MAX - 1)
    return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "desc.vertex_count = %zu exceeds 2^32 - 2", d->vertex_count);
  size_t n = d->vertex_count, jelem, welem, ps, ns = 0, ts = 0, js, ws;
  if (!df_mul_ok(d->influences, sizeof(uint16_t), &jelem) || !df_mul_ok(d->influences, sizeof(float), &welem))
    return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "desc.influences = %u overflows an element size", d->influences);
  df_status st;
  if ((st = df_check_view(ctx, "desc.positions", d->positions.data, d->positions.size, d->positions.stride, n, 12, &ps)))
    return st;
  if (d->normals.data &&
      (st = df_check_view(ctx, "desc.normals", d->normals.data, d->normals.size, d->normals.stride, n, 12, &ns)))
    return st;
  if (d->tangents.data &&
      (st = df_check_view(ctx, "desc.tangents", d->tangents.data, d->tangents.size, d->tangents.stride, n, 16, &ts)))
    return st;
  if ((st = df_check_view(ctx, "desc.joints", d->joints.data, d->joints.size, d->joints.stride, n, jelem, &js)))
    return st;
  if ((st = df_check_view(ctx, "desc.weights", d->weights.data, d->weights.size, d->weights.stride, n, welem, &ws)))
    return st;

  df_skin *s = calloc(1, sizeof *s);
  if (!s) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_create: out of memory");
  s->ctx = ctx;
  s->method = d->method;
  s->n = n;
  s->influences = d->influences;
  s->joint_count = d->joint_count;
  s->csr = d->influences > MAX_FIXED_INFLUENCES;
  s->info.vertex_count = n;
  s->info.influences = d->influences;
  s->info.joint_count = d->joint_count;
  s->info.variable_length = s->csr;
  if ((st = pack_floats(ctx, "desc.positions", &d->positions, ps, n, 3, &s->pos))) goto fail;
  if (d->normals.data && (st = pack_floats(ctx, "desc.normals", &d->normals, ns, n, 3, &s->nrm))) goto fail;
  if (d->tangents.data && (st = pack_floats(ctx, "desc.tangents", &d->tangents, ts, n, 4, &s->tan))) goto fail;
  if ((st = pack_influences(s, d, js, ws))) goto fail;
  s->table = malloc(sizeof(float) * 16 * s->joint_count);
  s->frame_dq = malloc(sizeof(double) * 8 * s->joint_count);
  s->frame_scale = malloc(sizeof(double) * 9 * s->joint_count);
  if (!s->table || !s->frame_dq || !s->frame_scale) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_create: out of memory for %u joints", s->joint_count);
    goto fail;
  }
  if (ctx->backend == DF_BACKEND_OPENCL && n > 0 && (st = upload(s))) goto fail;
  *out = s;
  return DF_OK;
fail:
  df_skin_destroy(s);
  return st;
}

void df_skin_destroy(df_skin *s) {
  if (!s) return;
  for (int a = 0; a < VARIANT_COUNT; ++a)
    for (int b = 0; b < 2; ++b)
      for (int c = 0; c < 2; ++c)
        dfcl_kernel_release(&s->kernels[a][b][c]);
  cl_mem *bufs[] = {&s->b_pos,        &s->b_nrm,   &s->b_tan,   &s->b_joints,  &s->b_weights,  &s->b_offsets,
                    &s->b_pair_slots, &s->b_table, &s->b_scale, &s->b_out_pos, &s->b_out_nrm, &s->b_out_tan};
  for (size_t i = 0; i < sizeof bufs / sizeof bufs[0]; ++i) dfcl_mem_release(bufs[i]);
  free(s->pos);
  free(s->nrm);
  free(s->tan);
  free(s->joints);
  free(s->weights);
  free(s->offsets);
  free(s->pair_slots);
  free(s->pair_dominant);
  free(s->pair_joint);
  free(s->table);
  free(s->scale_table);
  free(s->frame_dq);
  free(s->frame_scale);
  free(s->check_buf);
  free(s);
}

df_status df_skin_set_method(df_skin *s, df_skin_method method) {
  if (!s) return DF_ERR_INVALID_ARGUMENT;
  if (method != DF_SKIN_LBS && method != DF_SKIN_DQS)
    return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_set_method: unknown method %d", (int)method);
  s->method = method;
  return DF_OK;
}

df_status df_skin_set_rest(df_skin *s, const df_skin_rest *r) {
  if (!s) return DF_ERR_INVALID_ARGUMENT;
  if (!r) return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_set_rest: rest is NULL");
  if (!r->normals.data != !s->nrm || !r->tangents.data != !s->tan)
    return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_set_rest: rest.%s must be given exactly when the skin has it",
                   !r->normals.data != !s->nrm ? "normals" : "tangents");
  size_t n = s->n, ps, ns = 0, ts = 0;
  df_status st;
  if ((st = df_check_view(s->ctx, "rest.positions", r->positions.data, r->positions.size, r->positions.stride, n, 12, &ps)))
    return st;
  if (s->nrm &&
      (st = df_check_view(s->ctx, "rest.normals", r->normals.data, r->normals.size, r->normals.stride, n, 12, &ns)))
    return st;
  if (s->tan &&
      (st = df_check_view(s->ctx, "rest.tangents", r->tangents.data, r->tangents.size, r->tangents.stride, n, 16, &ts)))
    return st;
  float *pos = NULL, *nrm = NULL, *tan = NULL;
  if ((st = pack_floats(s->ctx, "rest.positions", &r->positions, ps, n, 3, &pos)) ||
      (s->nrm && (st = pack_floats(s->ctx, "rest.normals", &r->normals, ns, n, 3, &nrm))) ||
      (s->tan && (st = pack_floats(s->ctx, "rest.tangents", &r->tangents, ts, n, 4, &tan)))) {
    free(pos);
    free(nrm);
    return st;
  }
  free(s->pos), s->pos = pos;
  if (nrm) free(s->nrm), s->nrm = nrm;
  if (tan) free(s->tan), s->tan = tan;
  if (s->ctx->backend == DF_BACKEND_OPENCL && n > 0) {
    dfcl_runtime *rt = s->ctx->cl;
    cl_int rc = CL_SUCCESS;
    dfcl_write(rt, s->b_pos, 0, 0, n * 12, s->pos, &rc);
    if (s->nrm) dfcl_write(rt, s->b_nrm, 0, 0, n * 12, s->nrm, &rc);
    if (s->tan) dfcl_write(rt, s->b_tan, 0, 0, n * 16, s->tan, &rc);
    dfcl_finish(rt, &rc);
    if (rc != CL_SUCCESS) return cl_fail(s, rc, "clEnqueueWriteBuffer (rest data)");
  }
  return DF_OK;
}

df_status df_skin_get_info(const df_skin *s, df_skin_info *info) {
  if (!s || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = s->info;
  return DF_OK;
}

/* ------------------------------------------------------------------ run */

static df_ref_skin_data ref_data(const df_skin *s) {
  df_ref_skin_data d = {s->n, s->influences, s->offsets, s->joints, s->weights, s->pos, s->nrm, s->tan};
  return d;
}

void df_skin_packed(const df_skin *s, df_ref_skin_data *ref, int *csr, cl_mem dev[3]) {
  *ref = ref_data(s);
  *csr = s->csr;
  dev[0] = s->b_joints, dev[1] = s->b_weights, dev[2] = s->b_offsets;
}

/* Distinct (dominant joint, joint) pairs over all influence slots, so the
 * host can flip each dual quaternion into its dominant joint's hemisphere
 * once per pair and frame instead of the kernel doing it per slot. More
 * than 65536 pairs (uint16 slot indices) leaves the kernel to do it. */
static df_status build_pairs(df_skin *s) {
  size_t cap = 16;
  size_t want = s->slot_count < 65537 ? s->slot_count : 65537;
  while (cap < 2 * want) cap *= 2;
  uint64_t *keys = malloc(sizeof(uint64_t) * cap);
  uint16_t *vals = malloc(sizeof(uint16_t) * cap);
  s->pair_slots = malloc(sizeof(uint16_t) * (s->slot_count ? s->slot_count : 1));
  s->pair_dominant = malloc(sizeof(uint16_t) * 65536);
  s->pair_joint = malloc(sizeof(uint16_t) * 65536);
  if (!keys || !vals || !s->pair_slots || !s->pair_dominant || !s->pair_joint) {
    free(keys);
    free(vals);
    return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "skin: out of memory building DQS joint pairs");
  }
  memset(keys, 0xff, sizeof(uint64_t) * cap); /* UINT64_MAX: empty (keys are below 2^32) */
  uint32_t count = 0;
  int overflow = 0;
  for (size_t v = 0; v < s->n && !overflow; ++v) {
    size_t b = s->csr ? s->offsets[v] : v * s->influences;
    size_t e = s->csr ? s->offsets[v + 1] : b + s->influences;
    uint16_t dom = s->joints[b];
    for (size_t k = b; k < e; ++k) {
      uint64_t key = ((uint64_t)dom << 16) | s->joints[k];
      size_t h = (size_t)((key * 0x9E3779B97F4A7C15ull) >> 40) & (cap - 1);
      while (keys[h] != UINT64_MAX && keys[h] != key) h = (h + 1) & (cap - 1);
      if (keys[h] != key) {
        if (count == 65536) {
          overflow = 1;
          break;
        }
        keys[h] = key;
        vals[h] = (uint16_t)count;
        s->pair_dominant[count] = dom;
        s->pair_joint[count] = s->joints[k];
        count++;
      }
      s->pair_slots[k] = vals[h];
    }
  }
  free(keys);
  free(vals);
  if (overflow) {
    free(s->pair_slots);
    s->pair_slots = NULL;
    s->pairs_state = -1;
    return DF_OK;
  }
  s->pair_count = count;
  s->pairs_state = 1;
  s->info.dqs_pairs = count;
  float *t = realloc(s->table, sizeof(float) * 16 * (count > s->joint_count ? count : s->joint_count));
  if (!t) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "skin: out of memory for %u DQS pairs", count);
  s->table = t;
  cl_int rc = CL_SUCCESS;
  s->b_pair_slots = dfcl_buffer(s->ctx->cl, CL_MEM_READ_ONLY, s->slot_count * 2, s->pair_slots, &rc);
  if (rc != CL_SUCCESS) return cl_fail(s, rc, "clCreateBuffer (DQS pair slots)");
  return DF_OK;
}

/* A 3x3 (row-major, double) and a translation as a float16 of columns. */
static void store_columns(float *dst, const double a[9], const double t[3]) {
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 3; ++r) dst[4 * c + r] = (float)a[3 * r + c];
    dst[4 * c + 3] = 0.0f;
  }
  for (int r = 0; r < 3; ++r) dst[12 + r] = t ? (float)t[r] : 0.0f;
  dst[15] = 0.0f;
}

/* Fills the per-frame kernel tables; returns their entry count. */
static uint32_t prepare_tables(df_skin *s, int variant, const float *mats) {
  uint32_t J = s->joint_count;
  for (uint32_t j = 0; j < J; ++j) {
    double a[9], t[3], r[9];
    df_affine_split(mats + 12 * (size_t)j, a, t);
    if (variant == VARIANT_LBS) {
      store_columns(s->table + 16 * (size_t)j, a, t);
    } else if (variant == VARIANT_DQS_TWO_PHASE) {
      df_polar3(a, r, s->frame_scale + 9 * (size_t)j);
      df_dq_from_rigid(r, t, s->frame_dq + 8 * (size_t)j);
    } else {
      df_dq_from_rigid(a, t, s->frame_dq + 8 * (size_t)j);
    }
  }
  if (variant == VARIANT_LBS) return J;
  uint32_t entries = s->pairs_state == 1 ? s->pair_count : J;
  for (uint32_t p = 0; p < entries; ++p) {
    uint32_t j = s->pairs_state == 1 ? s->pair_joint[p] : p;
    const double *q = s->frame_dq + 8 * (size_t)j;
    double sign = 1.0;
    if (s->pairs_state == 1) {
      const double *q0 = s->frame_dq + 8 * (size_t)s->pair_dominant[p];
      /* the reference's test, in double */
      if (q0[0] * q[0] + q0[1] * q[1] + q0[2] * q[2] + q0[3] * q[3] < 0.0) sign = -1.0;
    }
    for (int i = 0; i < 8; ++i) s->table[8 * (size_t)p + i] = (float)(sign * q[i]);
    if (variant == VARIANT_DQS_TWO_PHASE) store_columns(s->scale_table + 16 * (size_t)p, s->frame_scale + 9 * (size_t)j, NULL);
  }
  return entries;
}

/* Grows a device buffer to at least `bytes`. */
static df_status ensure_buffer(df_skin *s, cl_mem *buf, size_t *cap, size_t bytes) {
  if (*buf && *cap >= bytes) return DF_OK;
  dfcl_mem_release(buf);
  cl_int rc = CL_SUCCESS;
  *buf = dfcl_buffer(s->ctx->cl, CL_MEM_READ_ONLY, bytes, NULL, &rc);
  *cap = bytes;
  if (rc != CL_SUCCESS) {
    *buf = NULL;
    *cap = 0;
    return cl_fail(s, rc, "clCreateBuffer (per-frame joint table)");
  }
  return DF_OK;
}

static df_status get_kernel(df_skin *s, int variant, int normals, int tangents, cl_kernel *out) {
  cl_kernel *slot = &s->kernels[variant][normals][tangents];
  if (*slot) {
    *out = *slot;
    return DF_OK;
  }
  char opts[256];
  snprintf(opts, sizeof opts,
           "-cl-std=CL1.2 -DINFLUENCES=%u -DHAS_NORMALS=%d -DHAS_TANGENTS=%d -DTWO_PHASE=%d -DPAIRED=%d",
           s->csr ? 0u : s->influences, normals, tangents, variant == VARIANT_DQS_TWO_PHASE,
           variant != VARIANT_LBS && s->pairs_state == 1);
  const char *names[2] = {"skin_common.clh", variant == VARIANT_LBS ? "skin_lbs.cl" : "skin_dqs.cl"};
  char err[DF_CL_ERR_CAPACITY];
  cl_int rc = dfcl_kernel(s->ctx->cl, names, 2, opts, variant == VARIANT_LBS ? "skin_lbs" : "skin_dqs", slot, err,
                          sizeof err);
  if (rc != CL_SUCCESS) return df_cl_fail_err(s->ctx, rc, "skin", err);
  *out = *slot;
  return DF_OK;
}

static df_status run_opencl(df_skin *s, int variant, const float *mats, int normals, int tangents,
                            const df_skin_output *o, size_t ps, size_t nst, size_t tst) {
  df_status st;
  if (variant != VARIANT_LBS && s->pairs_state == 0 && (st = build_pairs(s))) return st;
  if (variant == VARIANT_DQS_TWO_PHASE && !s->scale_table) {
    uint32_t m = s->pair_count > s->joint_count ? s->pair_count : s->joint_count;
    if (!(s->scale_table = malloc(sizeof(float) * 16 * m)))
      return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "skin: out of memory for the scale table");
  }
  cl_kernel k;
  if ((st = get_kernel(s, variant, normals, tangents, &k))) return st;
  dfcl_runtime *rt = s->ctx->cl;
  uint32_t entries = prepare_tables(s, variant, mats);
  size_t tbytes = (size_t)entries * (variant == VARIANT_LBS ? 64 : 32), sbytes = (size_t)entries * 64;
  if ((st = ensure_buffer(s, &s->b_table, &s->b_table_size, tbytes))) return st;
  if (variant == VARIANT_DQS_TWO_PHASE && (st = ensure_buffer(s, &s->b_scale, &s->b_scale_size, sbytes))) return st;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, s->b_table, 0, 0, tbytes, s->table, &rc);
  if (variant == VARIANT_DQS_TWO_PHASE) dfcl_write(rt, s->b_scale, 0, 0, sbytes, s->scale_table, &rc);
  if (rc != CL_SUCCESS) return cl_fail(s, rc, "clEnqueueWriteBuffer (joint data)");
  cl_mem slots = (variant != VARIANT_LBS && s->pairs_state == 1) ? s->b_pair_slots : s->b_joints;
  dfcl_arg args[12];
  unsigned na = 0;
  args[na++] = DFCL_UINT(s->n);
  args[na++] = DFCL_MEM(s->b_pos);
  args[na++] = DFCL_MEM(slots);
  args[na++] = DFCL_MEM(s->b_weights);
  args[na++] = DFCL_MEM(s->b_table);
  args[na++] = DFCL_MEM(s->b_out_pos);
  if (s->csr) args[na++] = DFCL_MEM(s->b_offsets);
  if (normals) args[na++] = DFCL_MEM(s->b_nrm), args[na++] = DFCL_MEM(s->b_out_nrm);
  if (tangents) args[na++] = DFCL_MEM(s->b_tan), args[na++] = DFCL_MEM(s->b_out_tan);
  if (variant == VARIANT_DQS_TWO_PHASE) args[na++] = DFCL_MEM(s->b_scale);
  dfcl_set_args(k, args, na, &rc);
  if (rc != CL_SUCCESS) return cl_fail(s, rc, "clSetKernelArg");
  if (s->ctx->local_size_bad)
    return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT, "DF_LOCAL_SIZE='%s': expected a work-group size 0..%d",
                   s->ctx->local_size_text, DF_MAX_LOCAL_SIZE);
  const size_t local = s->ctx->local_size;
  cl_event ev = NULL;
  dfcl_launch(rt, k, s->n, local, &ev, &rc);
  if (rc != CL_SUCCESS) return cl_fail(s, rc, "launching the skin kernel");
  dfcl_read_strided(rt, s->b_out_pos, 12, s->n, o->positions.data, ps, &rc);
  if (normals) dfcl_read_strided(rt, s->b_out_nrm, 12, s->n, o->normals.data, nst, &rc);
  if (tangents) dfcl_read_strided(rt, s->b_out_tan, 16, s->n, o->tangents.data, tst, &rc);
  dfcl_finish(rt, &rc);
  if (rc == CL_SUCCESS) s->info.last_kernel_ms = dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  if (rc != CL_SUCCESS) return cl_fail(s, rc, "skinning run (kernel or read-back)");
  return DF_OK;
}

static double dist(const float *a, const float *b, int c) {
  double d2 = 0;
  for (int i = 0; i < c; ++i) d2 += ((double)a[i] - b[i]) * ((double)a[i] - b[i]);
  return sqrt(d2);
}

/* Check mode: run the reference into scratch and compare with what the kernel wrote. */
static df_status check_against_reference(df_skin *s, int variant, const float *mats, int normals, int tangents,
                                         const df_skin_output *o, size_t ps, size_t nst, size_t tst) {
  if (!s->check_buf) {
    s->check_buf = malloc(sizeof(float) * 10 * s->n);
    if (!s->check_buf) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "check mode: out of memory");
  }
  float *rp = s->check_buf, *rn = rp + 3 * s->n, *rt = rn + 3 * s->n;
  df_ref_skin_data d = ref_data(s);
  df_ref_skin_out ro = {rp, 12, normals ? rn : NULL, 12, tangents ? rt : NULL, 16};
  if (variant == VARIANT_LBS) df_ref_skin_lbs(&d, mats, &ro);
  else if (df_ref_skin_dqs(&d, mats, s->joint_count, &ro, NULL))
    return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "check mode: out of memory");
  double scale = 1.0;
  for (size_t i = 0; i < 3 * s->n; ++i) scale = fmax(scale, fabs(rp[i]));
  double worst = 0, worst_unit = 0;
  size_t wv = 0, wu = 0;
  const char *wattr = "normal";
  for (size_t v = 0; v < s->n; ++v) {
    double e = dist((const float *)((const char *)o->positions.data + ps * v), rp + 3 * v, 3);
    if (!(e <= worst)) worst = e, wv = v; /* NaN counts as worst */
    if (normals && !(variant == VARIANT_LBS && df_ref_lbs_det_ratio(&d, mats, v) < DF_REF_NORMAL_UNDEFINED)) {
      double en = dist((const float *)((const char *)o->normals.data + nst * v), rn + 3 * v, 3);
      if (!(en <= worst_unit)) worst_unit = en, wu = v, wattr = "normal";
    }
    if (tangents) {
      double et = dist((const float *)((const char *)o->tangents.data + tst * v), rt + 4 * v, 4);
      if (!(et <= worst_unit)) worst_unit = et, wu = v, wattr = "tangent";
    }
  }
  s->info.last_check_error = worst;
  s->info.last_check_worst_vertex = wv;
  if (!(worst <= CHECK_POSITION_TOL * scale))
    return df_fail(s->ctx, DF_ERR_CHECK_MISMATCH,
                   "check: %s position of vertex %zu differs from the reference by %g (tolerance %g = 1e-4 x %g)",
                   variant == VARIANT_LBS ? "LBS" : "DQS", wv, worst, CHECK_POSITION_TOL * scale, scale);
  if (!(worst_unit <= CHECK_UNIT_TOL))
    return df_fail(s->ctx, DF_ERR_CHECK_MISMATCH, "check: %s %s of vertex %zu differs from the reference by %g (tolerance %g)",
                   variant == VARIANT_LBS ? "LBS" : "DQS", wattr, wu, worst_unit, CHECK_UNIT_TOL);
  return DF_OK;
}

df_status df_skin_run(df_skin *s, const float *mats, const df_skin_output *o) {
  if (!s) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = s->ctx;
  if (!mats || !o)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_run: %s is NULL", mats ? "out" : "joint_matrices");
  double t0 = df_now_ms();
  size_t ps = 0, nst = 0, tst = 0;
  df_status st;
  if ((st = df_check_view(ctx, "out.positions", o->positions.data, o->positions.size, o->positions.stride, s->n, 12, &ps)))
    return st;
  int normals = o->normals.data != NULL, tangents = o->tangents.data != NULL;
  if (normals && !s->nrm)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "out.normals: requested but the skin was created without normals");
  if (tangents && !s->tan)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "out.tangents: requested but the skin was created without tangents");
  if (normals && (st = df_check_view(ctx, "out.normals", o->normals.data, o->normals.size, o->normals.stride, s->n, 12, &nst)))
    return st;
  if (tangents &&
      (st = df_check_view(ctx, "out.tangents", o->tangents.data, o->tangents.size, o->tangents.stride, s->n, 16, &tst)))
    return st;
  for (uint32_t j = 0; j < s->joint_count; ++j)
    for (int i = 0; i < 12; ++i)
      if (!isfinite(mats[12 * (size_t)j + i]))
        return df_fail(ctx, DF_ERR_NON_FINITE, "joint_matrices[joint %u][%d] is %s", j, i,
                       isnan(mats[12 * (size_t)j + i]) ? "NaN" : "Inf");
  int variant = VARIANT_LBS;
  if (s->method == DF_SKIN_DQS)
    variant = df_ref_needs_two_phase(mats, s->joint_count) ? VARIANT_DQS_TWO_PHASE : VARIANT_DQS;
  s->info.last_run_two_phase = variant == VARIANT_DQS_TWO_PHASE;
  if (s->n == 0) return DF_OK;
  if (ctx->backend == DF_BACKEND_REFERENCE) {
    df_ref_skin_data d = ref_data(s);
    df_ref_skin_out ro = {o->positions.data, ps, normals ? o->normals.data : NULL, nst,
                          tangents ? o->tangents.data : NULL, tst};
    if (variant == VARIANT_LBS) df_ref_skin_lbs(&d, mats, &ro);
    else if (df_ref_skin_dqs(&d, mats, s->joint_count, &ro, NULL))
      return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "skin: out of memory");
    s->info.last_kernel_ms = 0;
  } else {
    if ((st = run_opencl(s, variant, mats, normals, tangents, o, ps, nst, tst))) return st;
  }
  s->info.last_run_ms = df_now_ms() - t0;
  if (ctx->backend == DF_BACKEND_OPENCL && (ctx->flags & DF_CONTEXT_CHECK))
    return check_against_reference(s, variant, mats, normals, tangents, o, ps, nst, tst);
  return DF_OK;
}
