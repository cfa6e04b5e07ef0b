/* df_fit_skin: checks, the decomposition (ref/fitskin.c) with its weight
 * step and error on the device where it has doubles (kernels/fitskin.cl;
 * elsewhere, and on the reference backend, the worker threads run them),
 * and the fitted rig posed by LBS on the context's backend for the error
 * it reports. */
#include "weights/weights.h"
#include "ref/fitskin.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static df_status check(df_context *ctx, const df_fit_skin_desc *d, const df_fit_skin_output *o, uint32_t *k,
                       uint32_t *cand) {
  static const char *who = "df_fit_skin";
  if (!d || !o || !d->rest || !d->examples || !o->transforms || !o->joints || !o->weights)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  const size_t n = d->vertex_count;
  if (n == 0 || d->example_count == 0 || d->example_count > DF_FIT_SKIN_MAX_EXAMPLES)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %zu vertices, %u examples (1..%u)", who, n, d->example_count,
                   DF_FIT_SKIN_MAX_EXAMPLES);
  if (d->bones == 0 || d->bones > DF_FIT_SKIN_MAX_BONES || d->bones > n)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %u bones (1..%u, at most the %zu vertices)", who, d->bones,
                   DF_FIT_SKIN_MAX_BONES, n);
  *k = d->influences ? d->influences : (d->bones < DF_FIT_SKIN_DEFAULT_INFLUENCES ? d->bones : DF_FIT_SKIN_DEFAULT_INFLUENCES);
  if (*k > 8 || *k > d->bones)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %u influences (1..8, at most the %u bones)", who, *k, d->bones);
  *cand = d->candidates;
  if (!*cand) {
    *cand = 2 * *k > 8 ? 2 * *k : 8;
    if (*cand > d->bones) *cand = d->bones;
  }
  if (*cand < *k || *cand > DF_FIT_SKIN_MAX_CANDIDATES || *cand > d->bones)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %u candidates (%u..%u, at most the bones)", who, *cand, *k,
                   DF_FIT_SKIN_MAX_CANDIDATES);
  if (n > SIZE_MAX / 12 / d->example_count)
    return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "%s: %zu vertices x %u examples overflow", who, n, d->example_count);
  for (size_t i = 0; i < 3 * n; ++i)
    if (!isfinite(d->rest[i])) return df_fail(ctx, DF_ERR_NON_FINITE, "%s: rest vertex %zu is not finite", who, i / 3);
  for (size_t i = 0; i < 3 * n * d->example_count; ++i)
    if (!isfinite(d->examples[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "%s: example %zu vertex %zu is not finite", who, i / (3 * n), i / 3 % n);
  return DF_OK;
}

/* ------------------------------------------------ the device's hooks */

#define FIT_ERR_BLOCK 256 /* vertices per partial sum of fitskin_error (ERR_BLOCK in the kernel) */

typedef struct fit_device {
  df_context *ctx;
  size_t n, blocks;
  uint32_t E, B, k;
  cl_mem rest, examples, T, joints, weights, sq, mx;
  cl_kernel kw, ke;
  double *sq_h, *mx_h; /* E x blocks */
  df_status st;        /* the first failure (its message is the context's) */
} fit_device;

static void fit_device_free(fit_device *f) {
  cl_mem *m[] = {&f->rest, &f->examples, &f->T, &f->joints, &f->weights, &f->sq, &f->mx};
  for (size_t i = 0; i < sizeof m / sizeof *m; ++i) dfcl_mem_release(m[i]);
  dfcl_kernel_release(&f->kw), dfcl_kernel_release(&f->ke);
  free(f->sq_h), free(f->mx_h);
}

static int fit_cl_fail(fit_device *f, cl_int rc, const char *what) {
  if (!f->st) f->st = df_cl_fail(f->ctx, rc, "df_fit_skin", what);
  return -1;
}

static int fit_device_weights(void *user, const double *transforms, uint16_t *joints, float *weights) {
  fit_device *f = user;
  dfcl_runtime *rt = f->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, f->T, 0, 0, sizeof(double) * 12 * f->E * f->B, transforms, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, f->joints, sizeof(uint16_t) * f->n * f->k); /* DF_POISON */
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, f->weights, sizeof(float) * f->n * f->k);
  /* small work-groups: a work-item's private arrays are kilobytes at 32
     candidates (PoCL's own choice overflowed its work-item stack on such
     a kernel: host/space/cage.c) */
  dfcl_launch(rt, f->kw, f->n, 8, NULL, &rc);
  dfcl_read(rt, f->joints, 0, 0, sizeof(uint16_t) * f->n * f->k, joints, &rc);
  dfcl_read(rt, f->weights, 1, 0, sizeof(float) * f->n * f->k, weights, &rc);
  return rc == CL_SUCCESS ? 0 : fit_cl_fail(f, rc, "the weight step (fitskin_weights)");
}

static int fit_device_errors(void *user, const double *transforms, const uint16_t *joints, const float *weights,
                             double *sq, double *max_sq) {
  fit_device *f = user;
  dfcl_runtime *rt = f->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, f->T, 0, 0, sizeof(double) * 12 * f->E * f->B, transforms, &rc);
  dfcl_write(rt, f->joints, 0, 0, sizeof(uint16_t) * f->n * f->k, joints, &rc);
  dfcl_write(rt, f->weights, 0, 0, sizeof(float) * f->n * f->k, weights, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, f->sq, sizeof(double) * f->E * f->blocks); /* DF_POISON */
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, f->mx, sizeof(double) * f->E * f->blocks);
  const size_t global[2] = {f->blocks, f->E};
  dfcl_launch2(rt, f->ke, global, NULL, NULL, &rc);
  dfcl_read(rt, f->sq, 0, 0, sizeof(double) * f->E * f->blocks, f->sq_h, &rc);
  dfcl_read(rt, f->mx, 1, 0, sizeof(double) * f->E * f->blocks, f->mx_h, &rc);
  if (rc != CL_SUCCESS) return fit_cl_fail(f, rc, "the error (fitskin_error)");
  for (uint32_t e = 0; e < f->E; ++e) { /* the blocks in order: the same sum for any device */
    double s = 0, m = 0;
    for (size_t b = 0; b < f->blocks; ++b) {
      s += f->sq_h[e * f->blocks + b];
      if (f->mx_h[e * f->blocks + b] > m) m = f->mx_h[e * f->blocks + b];
    }
    sq[e] = s, max_sq[e] = m;
  }
  return 0;
}

/* The device's buffers and kernels for this fit; DF_OK with f->ctx NULL
 * where the weight step stays on the host (no OpenCL, no doubles, or the
 * examples larger than the device's largest buffer). */
static df_status fit_device_create(df_context *ctx, const df_fit_skin_desc *d, uint32_t k, uint32_t cand,
                                   fit_device *f) {
  memset(f, 0, sizeof *f);
  if (ctx->backend != DF_BACKEND_OPENCL || !dfcl_device_info(ctx->cl)->has_fp64) return DF_OK;
  dfcl_runtime *rt = ctx->cl;
  const size_t n = d->vertex_count, E = d->example_count, B = d->bones;
  *f = (fit_device){.ctx = ctx, .n = n, .blocks = (n + FIT_ERR_BLOCK - 1) / FIT_ERR_BLOCK, .E = d->example_count,
                    .B = d->bones, .k = k};
  f->sq_h = malloc(sizeof(double) * E * f->blocks), f->mx_h = malloc(sizeof(double) * E * f->blocks);
  if (!f->sq_h || !f->mx_h) {
    fit_device_free(f);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_fit_skin: out of memory");
  }
  cl_int rc = CL_SUCCESS;
  const cl_mem_flags ro = CL_MEM_READ_ONLY, rw = CL_MEM_READ_WRITE;
  f->rest = dfcl_buffer(rt, ro, sizeof(float) * 3 * n, d->rest, &rc);
  f->examples = dfcl_buffer(rt, ro, sizeof(float) * 3 * n * E, d->examples, &rc);
  f->T = dfcl_buffer(rt, ro, sizeof(double) * 12 * E * B, NULL, &rc);
  f->joints = dfcl_buffer(rt, rw, sizeof(uint16_t) * n * k, NULL, &rc);
  f->weights = dfcl_buffer(rt, rw, sizeof(float) * n * k, NULL, &rc);
  f->sq = dfcl_buffer(rt, rw, sizeof(double) * E * f->blocks, NULL, &rc);
  f->mx = dfcl_buffer(rt, rw, sizeof(double) * E * f->blocks, NULL, &rc);
  df_status st = DF_OK;
  if (rc == DFCL_TOO_LARGE) { /* examples beyond the device's largest buffer: the host's steps, as without doubles */
    fit_device_free(f), memset(f, 0, sizeof *f);
    return DF_OK;
  }
  if (rc != CL_SUCCESS) {
    st = df_cl_fail(ctx, rc, "df_fit_skin", "clCreateBuffer");
  } else {
    char opts[96], err[DF_CL_ERR_CAPACITY];
    const char *names[1] = {"fitskin.cl"};
    snprintf(opts, sizeof opts, "-cl-std=CL1.2 -DCAND=%u -DK=%u", cand, k);
    if ((rc = dfcl_kernel(rt, names, 1, opts, "fitskin_weights", &f->kw, err, sizeof err)) != CL_SUCCESS ||
        (rc = dfcl_kernel(rt, names, 1, opts, "fitskin_error", &f->ke, err, sizeof err)) != CL_SUCCESS) {
      st = df_cl_fail_err(ctx, rc, "df_fit_skin", err);
    } else {
      DFCL_ARGS(f->kw, &rc, DFCL_UINT(n), DFCL_UINT(E), DFCL_UINT(B), DFCL_MEM(f->rest), DFCL_MEM(f->examples),
                DFCL_MEM(f->T), DFCL_MEM(f->joints), DFCL_MEM(f->weights));
      DFCL_ARGS(f->ke, &rc, DFCL_UINT(n), DFCL_UINT(B), DFCL_MEM(f->rest), DFCL_MEM(f->examples), DFCL_MEM(f->T),
                DFCL_MEM(f->joints), DFCL_MEM(f->weights), DFCL_MEM(f->sq), DFCL_MEM(f->mx));
      if (rc != CL_SUCCESS) st = df_cl_fail(ctx, rc, "df_fit_skin", "clSetKernelArg");
    }
  }
  if (st) fit_device_free(f), memset(f, 0, sizeof *f);
  return st;
}

/* The error of the fit as LBS on the context's backend poses it. */
static df_status pose_error(df_context *ctx, const df_fit_skin_desc *d, uint32_t k, const df_fit_skin_output *o,
                            df_fit_skin_report *r, double *rms, double *mx) {
  const size_t n = d->vertex_count;
  df_skin_desc sd = {.vertex_count = n,
                     .influences = k,
                     .joint_count = d->bones,
                     .positions = {d->rest, n * 12, 0},
                     .joints = {o->joints, n * k * 2, 0},
                     .weights = {o->weights, n * k * 4, 0},
                     .method = DF_SKIN_LBS};
  df_skin *skin;
  df_status st = df_skin_create(ctx, &sd, &skin);
  if (st) return st;
  float *posed = malloc(n * 12);
  if (!posed) {
    df_skin_destroy(skin);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_fit_skin: out of memory");
  }
  double total = 0;
  r->max = 0;
  for (uint32_t e = 0; e < d->example_count && !st; ++e) {
    df_skin_input in = {{o->transforms + (size_t)e * d->bones * 12, (size_t)d->bones * 48, 0}};
    df_skin_output out = {.positions = {posed, n * 12, 0}};
    if ((st = df_skin_run(skin, &in, &out))) break;
    const float *v = d->examples + (size_t)e * n * 3;
    double sq = 0, m = 0;
    for (size_t i = 0; i < 3 * n; i += 3) {
      double d2 = 0;
      for (int c = 0; c < 3; ++c) d2 += ((double)posed[i + c] - v[i + c]) * ((double)posed[i + c] - v[i + c]);
      sq += d2;
      if (d2 > m) m = d2;
    }
    rms[e] = sqrt(sq / (double)n), mx[e] = sqrt(m);
    total += sq;
    if (mx[e] > r->max) r->max = mx[e];
  }
  r->rms = sqrt(total / ((double)n * d->example_count));
  free(posed);
  df_skin_destroy(skin);
  return st;
}

df_status df_fit_skin(df_context *ctx, const df_fit_skin_desc *d, const df_fit_skin_output *o, df_fit_skin_report *report) {
  uint32_t k = 0, cand = 0;
  df_status st = check(ctx, d, o, &k, &cand);
  if (st) return st;
  double t0 = df_now_ms();
  const size_t n = d->vertex_count, E = d->example_count, B = d->bones;
  fit_device dev;
  if ((st = fit_device_create(ctx, d, k, cand, &dev))) return st;
  const df_ref_fitskin_device hooks = {&dev, fit_device_weights, fit_device_errors};
  df_ref_fitskin p = {n, d->example_count, d->bones, k, d->iterations ? d->iterations : DF_FIT_SKIN_DEFAULT_ITERATIONS,
                      cand, d->rest, d->examples, df_parallel_blocks, dev.ctx ? &hooks : NULL};
  double *transforms = malloc(sizeof(double) * E * B * 12), *heads = malloc(sizeof(double) * B * 3),
         *rms = malloc(sizeof(double) * E * 2), *history = malloc(sizeof(double) * (p.iterations + 1));
  df_ref_fitskin_result r = {transforms, o->joints, o->weights, heads, rms, rms ? rms + E : NULL, history, 0, 0};
  if (!transforms || !heads || !rms || !history || df_ref_fitskin_solve(&p, &r)) {
    st = dev.st ? dev.st
                : df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_fit_skin: out of memory (%zu vertices, %zu examples, %zu bones)",
                          n, E, B);
    goto done;
  }
  for (size_t i = 0; i < E * B * 12; ++i) o->transforms[i] = (float)transforms[i];
  if (o->heads)
    for (size_t i = 0; i < B * 3; ++i) o->heads[i] = (float)heads[i];
  df_fit_skin_report rep = {.iterations = r.iterations_run, .empty_bones = r.empty_bones, .initial_rms = history[0],
                            .solver_rms = history[r.iterations_run], .on_device = dev.ctx != NULL};
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) lo[c] = fmin(lo[c], d->rest[3 * i + c]), hi[c] = fmax(hi[c], d->rest[3 * i + c]);
  rep.extent = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
  if ((st = pose_error(ctx, d, k, o, &rep, rms, rms + E))) goto done;
  for (size_t e = 0; e < E; ++e) {
    if (o->example_rms) o->example_rms[e] = (float)rms[e];
    if (o->example_max) o->example_max[e] = (float)rms[E + e];
  }
  rep.ms = df_now_ms() - t0;
  if (report) *report = rep;
done:
  if (dev.ctx) fit_device_free(&dev);
  free(transforms), free(heads), free(rms), free(history);
  return st;
}
