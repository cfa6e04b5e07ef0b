/* Blendshapes X = X0 + sum_i beta_i B_i with dense and sparse targets
 * (kernels/blendshape.cl), normals renormalised, zero weights skipped; the
 * reference sums in double. */
#include "core/internal.h"
#include "ref/morph.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* float8s per work-item in blend_dense (kernels/blendshape.cl). With the
 * deltas stored by these blocks, 16 ran 1.75-3.19 ms at 100k x 52, 32
 * 2.04-6.54 and 64 2.23-6.44 (six interleaved runs; docs/perf.md) */
#ifndef BLEND_BLOCK
#define BLEND_BLOCK 16
#endif

struct df_blendshapes {
  df_context *ctx;
  size_t n, stride8;       /* stride8: float8s per target (3n padded) */
  uint32_t targets;
  int normals;             /* base normals given */
  float *base_p, *base_n;  /* n x 3 */
  /* dense: target-major, each padded to stride8 x 8 floats */
  uint32_t *dense_slot;    /* per target: slot in the dense tables or UINT32_MAX (sparse) */
  uint32_t dense_count;
  float *dp, *dn;          /* dense_count x stride8 x 8 (dn only with normals) */
  /* sparse */
  size_t *sp_count;
  uint32_t **sp_idx;
  float **sp_p, **sp_n;    /* sp_n NULL entries: no normal deltas */
  df_blendshapes_info info;
  /* OpenCL */
  cl_mem c_base_p, c_base_n, c_dp, c_dn, c_out_p, c_out_n, c_target, c_w;
  cl_mem *c_sp_idx, *c_sp_p, *c_sp_n;
  cl_kernel k_dense, k_sparse, k_norm;
  uint32_t *act_t;
  float *act_w;
};

void df_blendshapes_destroy(df_blendshapes *b) {
  if (!b) return;
  cl_mem *m[] = {&b->c_base_p, &b->c_base_n, &b->c_dp, &b->c_dn, &b->c_out_p, &b->c_out_n, &b->c_target, &b->c_w};
  for (size_t i = 0; i < sizeof m / sizeof m[0]; ++i) dfcl_mem_release(m[i]);
  for (uint32_t t = 0; t < b->targets; ++t) {
    if (b->c_sp_idx) dfcl_mem_release(&b->c_sp_idx[t]);
    if (b->c_sp_p) dfcl_mem_release(&b->c_sp_p[t]);
    if (b->c_sp_n) dfcl_mem_release(&b->c_sp_n[t]);
    if (b->sp_idx) free(b->sp_idx[t]);
    if (b->sp_p) free(b->sp_p[t]);
    if (b->sp_n) free(b->sp_n[t]);
  }
  dfcl_kernel_release(&b->k_dense);
  dfcl_kernel_release(&b->k_sparse);
  dfcl_kernel_release(&b->k_norm);
  free(b->c_sp_idx), free(b->c_sp_p), free(b->c_sp_n);
  free(b->base_p), free(b->base_n), free(b->dense_slot), free(b->dp), free(b->dn);
  free(b->sp_count), free(b->sp_idx), free(b->sp_p), free(b->sp_n), free(b->act_t), free(b->act_w);
  free(b);
}

static df_status finite_or_fail(df_context *ctx, const float *v, size_t count, const char *what, uint32_t t) {
  for (size_t i = 0; i < count; ++i)
    if (!isfinite(v[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_blendshapes_create: target %u %s[%zu][%zu] is not finite", t, what, i / 3,
                     i % 3);
  return DF_OK;
}

static df_status upload(df_blendshapes *b) {
  dfcl_runtime *rt = b->ctx->cl;
  cl_int rc = CL_SUCCESS;
  const size_t n = b->n, padded = b->stride8 * 8;
  float *tmp = calloc(padded ? padded : 8, sizeof(float));
  if (!tmp) return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "df_blendshapes_create: out of memory");
  memcpy(tmp, b->base_p, sizeof(float) * 3 * n);
  b->c_base_p = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * padded, tmp, &rc);
  if (b->normals) {
    memcpy(tmp, b->base_n, sizeof(float) * 3 * n);
    b->c_base_n = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * padded, tmp, &rc);
    b->c_out_n = dfcl_buffer(rt, CL_MEM_READ_WRITE, sizeof(float) * padded, NULL, &rc);
  }
  free(tmp);
  b->c_out_p = dfcl_buffer(rt, CL_MEM_READ_WRITE, sizeof(float) * padded, NULL, &rc);
  /* the device's deltas by blocks of BLEND_BLOCK float8s, every target's
     block g together (kernels/blendshape.cl) */
  const size_t blk = 8 * BLEND_BLOCK, blocks = padded / blk, D = b->dense_count;
  float *byblock = malloc(sizeof(float) * padded * (D ? D : 1));
  if (!byblock) return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "df_blendshapes_create: out of memory");
  for (int pass = 0; pass < (b->normals ? 2 : 1); ++pass) {
    const float *src = pass ? b->dn : b->dp;
    for (size_t g = 0; g < blocks; ++g)
      for (size_t t = 0; t < D; ++t) memcpy(byblock + (g * D + t) * blk, src + t * padded + g * blk, sizeof(float) * blk);
    cl_mem *dst = pass ? &b->c_dn : &b->c_dp;
    *dst = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * padded * D, D ? byblock : NULL, &rc);
  }
  free(byblock);
  b->c_target = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(uint32_t) * (b->targets ? b->targets : 1), NULL, &rc);
  b->c_w = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * (b->targets ? b->targets : 1), NULL, &rc);
  b->c_sp_idx = calloc(b->targets ? b->targets : 1, sizeof(cl_mem));
  b->c_sp_p = calloc(b->targets ? b->targets : 1, sizeof(cl_mem));
  b->c_sp_n = calloc(b->targets ? b->targets : 1, sizeof(cl_mem));
  if (!b->c_sp_idx || !b->c_sp_p || !b->c_sp_n) return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "df_blendshapes_create: out of memory");
  for (uint32_t t = 0; t < b->targets; ++t) {
    if (b->dense_slot[t] != UINT32_MAX || b->sp_count[t] == 0) continue;
    b->c_sp_idx[t] = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(uint32_t) * b->sp_count[t], b->sp_idx[t], &rc);
    b->c_sp_p[t] = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * 3 * b->sp_count[t], b->sp_p[t], &rc);
    if (b->normals && b->sp_n[t]) b->c_sp_n[t] = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * 3 * b->sp_count[t], b->sp_n[t], &rc);
  }
  if (rc != CL_SUCCESS)
    return df_cl_fail(b->ctx, rc, "df_blendshapes_create", "clCreateBuffer");
  const char *names[] = {"blendshape.cl"};
  const char *kernels[] = {"blend_dense", "blend_sparse", "normalize3"};
  cl_kernel *slots[] = {&b->k_dense, &b->k_sparse, &b->k_norm};
  char err[DF_CL_ERR_CAPACITY];
  char opts[64];
  snprintf(opts, sizeof opts, "-cl-std=CL1.2 -DBLOCK=%d", BLEND_BLOCK);
  rc = dfcl_kernels(rt, names, 1, opts, kernels, 3, slots, err, sizeof err);
  if (rc != CL_SUCCESS) return df_cl_fail_err(b->ctx, rc, "blendshapes", err);
  return DF_OK;
}

df_status df_blendshapes_create(df_context *ctx, const df_blendshapes_desc *d, df_blendshapes **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_create: out is NULL");
  *out = NULL;
  if (!ctx || !d || !d->base_positions || (d->target_count && !d->targets))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_create: NULL argument");
  const size_t n = d->vertex_count;
  if (n == 0) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_create: vertex_count is 0");
  /* 3n floats padded to whole float8 blocks stay below 2^32 */
  df_status st0 = df_check_index32(ctx, "df_blendshapes_create", "vertices", n, DF_MESH_INDEX_STRIDE);
  if (st0) return st0;
  df_blendshapes *b = calloc(1, sizeof *b);
  if (!b) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_blendshapes_create: out of memory");
  b->ctx = ctx, b->n = n, b->targets = d->target_count, b->normals = d->base_normals != NULL;
  b->stride8 = ((3 * n + 7) / 8 + BLEND_BLOCK - 1) / BLEND_BLOCK * BLEND_BLOCK; /* float8s, a multiple of BLOCK */
  const size_t T = d->target_count, padded = b->stride8 * 8;
  df_status st = DF_OK;
  b->base_p = malloc(sizeof(float) * 3 * n);
  b->base_n = b->normals ? malloc(sizeof(float) * 3 * n) : NULL;
  b->dense_slot = malloc(sizeof(uint32_t) * (T ? T : 1));
  b->sp_count = calloc(T ? T : 1, sizeof(size_t));
  b->sp_idx = calloc(T ? T : 1, sizeof(uint32_t *));
  b->sp_p = calloc(T ? T : 1, sizeof(float *));
  b->sp_n = calloc(T ? T : 1, sizeof(float *));
  b->act_t = malloc(sizeof(uint32_t) * (T ? T : 1));
  b->act_w = malloc(sizeof(float) * (T ? T : 1));
  if (!b->base_p || (b->normals && !b->base_n) || !b->dense_slot || !b->sp_count || !b->sp_idx || !b->sp_p || !b->sp_n ||
      !b->act_t || !b->act_w) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_blendshapes_create: out of memory");
    goto fail;
  }
  memcpy(b->base_p, d->base_positions, sizeof(float) * 3 * n);
  if ((st = finite_or_fail(ctx, b->base_p, 3 * n, "base positions", 0))) goto fail;
  if (b->normals) memcpy(b->base_n, d->base_normals, sizeof(float) * 3 * n);
  for (uint32_t t = 0; t < T; ++t) {
    const df_blendshape_target *tg = &d->targets[t];
    if (!tg->positions && !tg->indices) {
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_create: target %u has neither dense nor sparse deltas", t);
      goto fail;
    }
    if ((tg->normals || tg->sparse_normals) && !b->normals) {
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_create: target %u has normal deltas but the base has no normals", t);
      goto fail;
    }
    b->dense_slot[t] = tg->positions ? b->dense_count++ : UINT32_MAX;
  }
  b->dp = calloc(padded * (b->dense_count ? b->dense_count : 1), sizeof(float));
  if (b->normals) b->dn = calloc(padded * (b->dense_count ? b->dense_count : 1), sizeof(float));
  if (!b->dp || (b->normals && !b->dn)) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_blendshapes_create: out of memory for %u dense targets", b->dense_count);
    goto fail;
  }
  uint8_t *seen = calloc(n, 1);
  if (!seen) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_blendshapes_create: out of memory");
    goto fail;
  }
  for (uint32_t t = 0; t < T && !st; ++t) {
    const df_blendshape_target *tg = &d->targets[t];
    if (tg->positions) {
      float *dst = b->dp + padded * b->dense_slot[t];
      memcpy(dst, tg->positions, sizeof(float) * 3 * n);
      if ((st = finite_or_fail(ctx, dst, 3 * n, "position delta", t))) break;
      if (tg->normals) {
        float *dn = b->dn + padded * b->dense_slot[t];
        memcpy(dn, tg->normals, sizeof(float) * 3 * n);
        if ((st = finite_or_fail(ctx, dn, 3 * n, "normal delta", t))) break;
      }
      continue;
    }
    size_t c = tg->sparse_count;
    if (!tg->sparse_positions && c) {
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_create: sparse target %u has no position deltas", t);
      break;
    }
    b->sp_count[t] = c;
    b->sp_idx[t] = malloc(sizeof(uint32_t) * (c ? c : 1));
    b->sp_p[t] = malloc(sizeof(float) * 3 * (c ? c : 1));
    if (tg->sparse_normals) b->sp_n[t] = malloc(sizeof(float) * 3 * (c ? c : 1));
    if (!b->sp_idx[t] || !b->sp_p[t] || (tg->sparse_normals && !b->sp_n[t])) {
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_blendshapes_create: out of memory");
      break;
    }
    for (size_t k = 0; k < c && !st; ++k) {
      uint32_t v = tg->indices[k];
      if (v >= n)
        st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_create: target %u entry %zu: vertex %u is not below %zu",
                     t, k, v, n);
      else if (seen[v])
        st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_create: target %u entry %zu: vertex %u appears twice", t,
                     k, v);
      else
        seen[v] = 1;
    }
    for (size_t k = 0; k < c; ++k)
      if (tg->indices[k] < n) seen[tg->indices[k]] = 0;
    if (st) break;
    memcpy(b->sp_idx[t], tg->indices, sizeof(uint32_t) * c);
    memcpy(b->sp_p[t], tg->sparse_positions, sizeof(float) * 3 * c);
    if ((st = finite_or_fail(ctx, b->sp_p[t], 3 * c, "sparse position delta", t))) break;
    if (tg->sparse_normals) {
      memcpy(b->sp_n[t], tg->sparse_normals, sizeof(float) * 3 * c);
      if ((st = finite_or_fail(ctx, b->sp_n[t], 3 * c, "sparse normal delta", t))) break;
    }
  }
  free(seen);
  if (st) goto fail;
  b->info.vertex_count = n, b->info.targets = b->targets, b->info.dense_targets = b->dense_count;
  if (ctx->backend == DF_BACKEND_OPENCL && (st = upload(b))) goto fail;
  *out = b;
  return DF_OK;
fail:
  df_blendshapes_destroy(b);
  return st;
}

/* The reference (ref/morph.h): dense targets in double per vertex, then the
 * sparse ones target by target, as the kernels add them. */
static void run_reference(const df_blendshapes *b, const float *w, float *pos, float *nrm) {
  const size_t n = b->n, padded = b->stride8 * 8;
  df_ref_morph_dense(3 * n, b->base_p, b->targets, w, b->dp, padded, b->dense_slot, pos);
  if (nrm) df_ref_morph_dense(3 * n, b->base_n, b->targets, w, b->dn, padded, b->dense_slot, nrm);
  for (uint32_t t = 0; t < b->targets; ++t) {
    if (w[t] == 0 || b->dense_slot[t] != UINT32_MAX) continue;
    df_ref_morph_sparse(b->sp_count[t], b->sp_idx[t], w[t], b->sp_p[t], pos);
    if (nrm && b->sp_n[t]) df_ref_morph_sparse(b->sp_count[t], b->sp_idx[t], w[t], b->sp_n[t], nrm);
  }
  if (nrm) df_ref_normalize3(nrm, n);
}

static df_status cl_run(df_blendshapes *b, const float *w, float *pos, float *nrm) {
  dfcl_runtime *rt = b->ctx->cl;
  cl_uint active = 0;
  for (uint32_t t = 0; t < b->targets; ++t)
    if (w[t] != 0 && b->dense_slot[t] != UINT32_MAX) b->act_t[active] = b->dense_slot[t], b->act_w[active] = w[t], ++active;
  b->info.last_active = active;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, b->c_target, 0, 0, sizeof(uint32_t) * active, b->act_t, &rc);
  dfcl_write(rt, b->c_w, 0, 0, sizeof(float) * active, b->act_w, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, b->c_out_p, sizeof(float) * 8 * b->stride8);
  if (rc == CL_SUCCESS && nrm) rc = dfcl_poison(rt, b->c_out_n, sizeof(float) * 8 * b->stride8);
  size_t g = b->stride8 / BLEND_BLOCK; /* one work-item per BLOCK float8s */
  double kms = 0;
  for (int pass = 0; pass < (nrm ? 2 : 1) && rc == CL_SUCCESS; ++pass) {
    cl_mem base = pass ? b->c_base_n : b->c_base_p, del = pass ? b->c_dn : b->c_dp, o = pass ? b->c_out_n : b->c_out_p;
    DFCL_ARGS(b->k_dense, &rc, DFCL_UINT(b->stride8), DFCL_UINT(b->dense_count), DFCL_UINT(active), DFCL_MEM(b->c_target),
              DFCL_MEM(b->c_w), DFCL_MEM(base), DFCL_MEM(del), DFCL_MEM(o));
    cl_event ev = NULL;
    dfcl_launch(rt, b->k_dense, g, 0, &ev, &rc);
    kms += dfcl_event_wait_ms(&ev);
  }
  for (uint32_t t = 0; t < b->targets && rc == CL_SUCCESS; ++t) {
    if (w[t] == 0 || b->dense_slot[t] != UINT32_MAX || b->sp_count[t] == 0) continue;
    for (int pass = 0; pass < (nrm && b->c_sp_n[t] ? 2 : 1) && rc == CL_SUCCESS; ++pass) {
      cl_mem d = pass ? b->c_sp_n[t] : b->c_sp_p[t], o = pass ? b->c_out_n : b->c_out_p;
      DFCL_ARGS(b->k_sparse, &rc, DFCL_UINT(b->sp_count[t]), DFCL_FLOAT(w[t]), DFCL_MEM(b->c_sp_idx[t]), DFCL_MEM(d),
                DFCL_MEM(o));
      dfcl_launch(rt, b->k_sparse, b->sp_count[t], 0, NULL, &rc);
    }
  }
  if (nrm) {
    DFCL_ARGS(b->k_norm, &rc, DFCL_UINT(b->n), DFCL_MEM(b->c_out_n));
    dfcl_launch(rt, b->k_norm, b->n, 0, NULL, &rc);
  }
  dfcl_read(rt, b->c_out_p, 0, 0, sizeof(float) * 3 * b->n, pos, &rc);
  if (nrm) dfcl_read(rt, b->c_out_n, 0, 0, sizeof(float) * 3 * b->n, nrm, &rc);
  dfcl_finish(rt, &rc);
  b->info.last_kernel_ms = kms;
  return rc == CL_SUCCESS ? DF_OK : df_cl_fail(b->ctx, rc, "df_blendshapes_run", "the blend");
}

static df_status run_packed(df_blendshapes *b, const float *weights, float *positions, float *normals) {
  if (!b) return DF_ERR_INVALID_ARGUMENT;
  if ((!weights && b->targets) || !positions)
    return df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_run: %s is NULL", positions ? "weights" : "positions");
  if (normals && !b->normals)
    return df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_run: normals requested but the base has none");
  for (uint32_t t = 0; t < b->targets; ++t)
    if (!isfinite(weights[t])) return df_fail(b->ctx, DF_ERR_NON_FINITE, "df_blendshapes_run: weight %u is not finite", t);
  double t0 = df_now_ms();
  df_status st = DF_OK;
  if (b->ctx->backend == DF_BACKEND_OPENCL) st = cl_run(b, weights, positions, normals);
  else run_reference(b, weights, positions, normals);
  b->info.last_run_ms = df_now_ms() - t0;
  if (st || b->ctx->backend != DF_BACKEND_OPENCL || !df_check_mode(b->ctx)) return st;
  /* check mode */
  float *rp = malloc(sizeof(float) * 3 * b->n), *rn = normals ? malloc(sizeof(float) * 3 * b->n) : NULL;
  if (!rp || (normals && !rn)) {
    free(rp), free(rn);
    return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "df_blendshapes_run: check mode: out of memory");
  }
  run_reference(b, weights, rp, rn);
  double scale = 1, worst = 0, wn = 0;
  size_t wi = 0;
  for (size_t i = 0; i < 3 * b->n; ++i) {
    scale = fmax(scale, fabs(rp[i]));
    if (!(fabs((double)positions[i] - rp[i]) <= worst)) worst = fabs((double)positions[i] - rp[i]), wi = i;
    if (rn && !(fabs((double)normals[i] - rn[i]) <= wn)) wn = fabs((double)normals[i] - rn[i]); /* NaN counts as worst */
  }
  free(rp), free(rn);
  if (!(worst <= 1e-4 * scale) || !(wn <= 1e-3))
    return df_fail(b->ctx, DF_ERR_CHECK_MISMATCH, "check: blendshape vertex %zu differs from the reference by %g (normals %g)",
                   wi / 3, worst, wn);
  return DF_OK;
}

df_status df_blendshapes_run(df_blendshapes *b, const df_blendshapes_input *in, const df_blendshapes_output *out) {
  if (!b) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT, "df_blendshapes_run: %s is NULL", in ? "out" : "in");
  const void *w;
  void *wc, *p, *ps = NULL, *nrm = NULL, *ns = NULL;
  df_status st = df_view_in(b->ctx, "in.weights", &in->weights, b->targets, 4, &w, &wc);
  if (!st) st = df_view_out(b->ctx, "out.positions", &out->positions, b->n, 12, &p, &ps);
  if (!st && out->normals.data) st = df_view_out(b->ctx, "out.normals", &out->normals, b->n, 12, &nrm, &ns);
  if (!st) st = run_packed(b, w, p, nrm);
  df_view_out_done(&out->positions, b->n, 12, ps, !st);
  df_view_out_done(&out->normals, b->n, 12, ns, !st);
  free(wc);
  return st;
}

df_status df_blendshapes_get_info(const df_blendshapes *b, df_blendshapes_info *info) {
  if (!b || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = b->info;
  return DF_OK;
}
