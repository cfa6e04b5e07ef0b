/* Skinning jobs: validation and packing at create, per-frame dispatch to the
 * OpenCL path (skin_cl.c) or the reference (host/ref/skin.c), then check
 * mode (skin_check.c). */
#include "skin/skin_internal.h"
#include "ref/skin.h"
#include "ref/xform.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

df_status df_skin_cl_fail(df_skin *s, cl_int rc, const char *what) { return df_cl_fail(s->ctx, rc, "skin", what); }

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
  if (rc != CL_SUCCESS) return df_skin_cl_fail(s, rc, "clCreateBuffer (uploading rest data)");
  return DF_OK;
}

df_status df_skin_create(df_context *ctx, const df_skin_desc *d, df_skin **out) {
  if (!ctx) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "df_skin_create: ctx is NULL");
  if (!d || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_create: %s is NULL", d ? "out" : "desc");
  *out = NULL;
  if (d->method == DF_SKIN_DM || d->method == DF_SKIN_DDM)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "desc.method is %s: create with another method, call %s, then df_skin_set_method",
                   d->method == DF_SKIN_DM ? "DF_SKIN_DM" : "DF_SKIN_DDM",
                   d->method == DF_SKIN_DM ? "df_skin_delta_mush" : "df_skin_direct_delta_mush");
  if (d->method != DF_SKIN_LBS && d->method != DF_SKIN_DQS && d->method != DF_SKIN_COR)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.method: unknown value %d", (int)d->method);
  if (d->method == DF_SKIN_COR && !d->centers.data)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "desc.method is DF_SKIN_COR but desc.centers is NULL (create with another method and call "
                   "df_skin_cor_centers, or pass cached centers)");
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
  size_t cs = 0;
  if (d->centers.data &&
      (st = df_check_view(ctx, "desc.centers", d->centers.data, d->centers.size, d->centers.stride, n, 12, &cs)))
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
  s->table_floats = 16 * (size_t)s->joint_count;
  s->table = malloc(sizeof(float) * s->table_floats);
  s->frame_dq = malloc(sizeof(double) * 8 * s->joint_count);
  s->frame_scale = malloc(sizeof(double) * 9 * s->joint_count);
  if (!s->table || !s->frame_dq || !s->frame_scale) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_create: out of memory for %u joints", s->joint_count);
    goto fail;
  }
  if (ctx->backend == DF_BACKEND_OPENCL && n > 0 && (st = upload(s))) goto fail;
  if (d->centers.data && (st = df_skin_store_centers(s, d->centers.data, cs, "desc.centers"))) goto fail;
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
                    &s->b_pair_slots, &s->b_table, &s->b_scale, &s->b_out_pos, &s->b_out_nrm, &s->b_out_tan, &s->b_centers};
  for (size_t i = 0; i < sizeof bufs / sizeof bufs[0]; ++i) dfcl_mem_release(bufs[i]);
  free(s->pos);
  free(s->nrm);
  free(s->tan);
  free(s->joints);
  free(s->weights);
  free(s->offsets);
  free(s->centers);
  df_skin_dm_free(s->dm);
  df_skin_ddm_free(s->ddm);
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
  if (method != DF_SKIN_LBS && method != DF_SKIN_DQS && method != DF_SKIN_COR && method != DF_SKIN_DM &&
      method != DF_SKIN_DDM)
    return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_set_method: unknown method %d", (int)method);
  if (method == DF_SKIN_DM && !s->dm)
    return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_set_method: DF_SKIN_DM needs df_skin_delta_mush first");
  if (method == DF_SKIN_DDM && !s->ddm)
    return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_skin_set_method: DF_SKIN_DDM needs df_skin_direct_delta_mush first");
  if (method == DF_SKIN_COR && !s->centers)
    return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_skin_set_method: DF_SKIN_COR needs centers of rotation (df_skin_cor_centers or desc.centers)");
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
    if (rc != CL_SUCCESS) return df_skin_cl_fail(s, rc, "clEnqueueWriteBuffer (rest data)");
  }
  if (s->dm && (st = df_skin_dm_rest_changed(s))) return st;
  return s->ddm ? df_skin_ddm_rest_changed(s) : DF_OK;
}

df_status df_skin_store_centers(df_skin *s, const float *centers, size_t stride, const char *what) {
  float *c = NULL;
  df_view v = {centers, stride * (s->n ? s->n - 1 : 0) + 12, stride};
  df_status st = pack_floats(s->ctx, what, &v, stride, s->n, 3, &c);
  if (st) return st;
  free(s->centers);
  s->centers = c;
  if (s->ctx->backend == DF_BACKEND_OPENCL && s->n > 0) {
    cl_int rc = CL_SUCCESS;
    if (!s->b_centers) s->b_centers = dfcl_buffer(s->ctx->cl, CL_MEM_READ_ONLY, s->n * 12, NULL, &rc);
    if (rc == CL_SUCCESS) dfcl_write(s->ctx->cl, s->b_centers, 0, 0, s->n * 12, s->centers, &rc);
    if (rc == CL_SUCCESS) dfcl_finish(s->ctx->cl, &rc);
    if (rc != CL_SUCCESS) return df_skin_cl_fail(s, rc, "uploading the centers of rotation");
  }
  return DF_OK;
}

df_status df_skin_set_centers(df_skin *s, df_view c) {
  if (!s) return DF_ERR_INVALID_ARGUMENT;
  size_t cs;
  df_status st = df_check_view(s->ctx, "centers", c.data, c.size, c.stride, s->n, 12, &cs);
  return st ? st : df_skin_store_centers(s, c.data, cs, "centers");
}

df_status df_skin_get_info(const df_skin *s, df_skin_info *info) {
  if (!s || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = s->info;
  return DF_OK;
}

/* ------------------------------------------------------------------ run */

df_ref_skin_data df_skin_ref_data(const df_skin *s) {
  df_ref_skin_data d = {s->n, s->influences, s->offsets, s->joints, s->weights, s->pos, s->nrm, s->tan};
  return d;
}

void df_skin_packed(const df_skin *s, df_ref_skin_data *ref, int *csr, cl_mem dev[3]) {
  *ref = df_skin_ref_data(s);
  *csr = s->csr;
  dev[0] = s->b_joints, dev[1] = s->b_weights, dev[2] = s->b_offsets;
}

int df_skin_reference(const df_skin *s, int variant, const float *mats, const df_ref_skin_out *out) {
  df_ref_skin_data d = df_skin_ref_data(s);
  if (variant == VARIANT_LBS) {
    df_ref_skin_lbs(&d, mats, out);
    return 0;
  }
  if (VARIANT_IS_COR(variant)) return df_ref_skin_cor(&d, s->centers, mats, s->joint_count, out);
  if (variant == VARIANT_DM) return df_skin_dm_reference(s, mats, out);
  if (variant == VARIANT_DDM) return df_skin_ddm_reference(s, mats, out);
  return df_ref_skin_dqs(&d, mats, s->joint_count, out, NULL);
}

static df_status run_frame(df_skin *s, const float *mats, const df_skin_output *o) {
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
  else if (s->method == DF_SKIN_COR)
    variant = df_ref_needs_two_phase(mats, s->joint_count) ? VARIANT_COR_TWO_PHASE : VARIANT_COR;
  else if (s->method == DF_SKIN_DM)
    variant = VARIANT_DM;
  else if (s->method == DF_SKIN_DDM)
    variant = VARIANT_DDM;
  s->info.last_run_two_phase = variant == VARIANT_DQS_TWO_PHASE || variant == VARIANT_COR_TWO_PHASE;
  if (s->n == 0) return DF_OK;
  if (ctx->backend == DF_BACKEND_REFERENCE) {
    df_ref_skin_out ro = {o->positions.data, ps, normals ? o->normals.data : NULL, nst,
                          tangents ? o->tangents.data : NULL, tst};
    if (df_skin_reference(s, variant, mats, &ro)) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "skin: out of memory");
    s->info.last_kernel_ms = 0;
  } else {
    st = variant == VARIANT_DM    ? df_skin_run_dm(s, mats, normals, tangents, o, ps, nst, tst)
         : variant == VARIANT_DDM ? df_skin_run_ddm(s, mats, normals, tangents, o, ps, nst, tst)
                                  : df_skin_run_opencl(s, variant, mats, normals, tangents, o, ps, nst, tst);
    if (st) return st;
  }
  s->info.last_run_ms = df_now_ms() - t0;
  if (ctx->backend == DF_BACKEND_OPENCL && (ctx->flags & DF_CONTEXT_CHECK))
    return df_skin_check_against_reference(s, variant, mats, normals, tangents, o, ps, nst, tst);
  return DF_OK;
}

df_status df_skin_run(df_skin *s, const df_skin_input *in, const df_skin_output *o) {
  if (!s) return DF_ERR_INVALID_ARGUMENT;
  if (!in) return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_run: in is NULL");
  const void *mats;
  void *mc;
  df_status st = df_view_in(s->ctx, "in.joint_matrices", &in->joint_matrices, s->joint_count, 48, &mats, &mc);
  if (!st) st = run_frame(s, mats, o);
  free(mc);
  return st;
}
