/* Rigs: morph targets + pose correctives + linear blend skinning in one
 * fused kernel (kernels/morph_skin.cl) for batches of bodies; the unfused
 * stages (df_blendshapes, then df_skin) and the double-precision reference
 * check it. The influences are validated and packed by a df_skin the rig
 * owns, so the rules are exactly df_skin_create's. */
#include "skin/skin_internal.h"
#include "ref/morph.h"
#include "ref/skin.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define RIG_BODIES 8            /* bodies per work-item of morph_skin_lbs (BODIES in the kernel) */
#define RIG_VBLOCK 64           /* vertices per work-item of morph_skin_block, one body */
/* ... and with several bodies: RIG_BLOCK_BODIES x RIG_VBLOCK_WIDE. On the
 * 2-vCPU EPYC (PoCL, AVX-512), batch 64 of the synthetic body, best of 5
 * interleaved runs: 8 x 16 36.5 ms, 8 x 24 16.2, 16 x 24 12.4, 32 x 24
 * 13.7, 16 x 16 19.5, 32 x 8 17.5 (docs/perf.md, "Bodies") */
#define RIG_BLOCK_BODIES 16
#define RIG_VBLOCK_WIDE 24
#define RIG_BLOCK_GROUP 4       /* work-group size of the block kernels */
#define RIG_LAUNCH_FLOATS (1u << 26) /* output floats per launch at most (256 MiB) */

struct df_rig {
  df_context *ctx;
  df_skin *skin;                 /* influences, rest data, the unfused skinning stage */
  df_blendshapes *unfused;       /* created on the first unfused run */
  df_ref_skin_data ref;          /* the skin's packed data (positions: the rest shape) */
  int csr;
  cl_mem skin_dev[3];            /* joints, weights, offsets */
  size_t n;
  uint32_t T, J;
  int normals;
  float *base_p, *base_n;        /* the rest shape (n x 3), the rig's own copy: the unfused
                                    path moves the skin's */
  float *dp, *dn;                /* T x n x 3 */
  df_rig_info info;
  /* per-run host tables */
  uint32_t *act;                 /* T */
  float *wtab, *mtab;            /* active x bodies, bodies x J x 16 */
  size_t wcap, mcap;
  float *scratch;                /* reference / unfused: n x 3 x 2 doubles' worth */
  /* OpenCL */
  cl_mem c_rest_p, c_rest_n, c_dp, c_dn, c_act, c_w, c_m, c_out_p, c_out_n;
  size_t c_wcap, c_mcap, c_outcap;
  cl_kernel k[2][4];             /* [normals][variant: 0/1 a vertex per work-item, 1/RIG_BODIES
                                    bodies; 2/3 vertex blocks, 1/RIG_BLOCK_BODIES bodies] */
  int block;                     /* vertex blocks (CPU devices) */
};

void df_rig_destroy(df_rig *r) {
  if (!r) return;
  cl_mem *m[] = {&r->c_rest_p, &r->c_rest_n, &r->c_dp,    &r->c_dn,   &r->c_act,
                 &r->c_w,      &r->c_m,      &r->c_out_p, &r->c_out_n};
  for (size_t i = 0; i < sizeof m / sizeof m[0]; ++i) dfcl_mem_release(m[i]);
  for (int i = 0; i < 8; ++i) dfcl_kernel_release(&r->k[i / 4][i % 4]);
  df_skin_destroy(r->skin);
  df_blendshapes_destroy(r->unfused);
  free(r->base_p), free(r->base_n), free(r->dp), free(r->dn), free(r->act), free(r->wtab), free(r->mtab), free(r->scratch);
  free(r);
}

static df_status copy_targets(df_rig *r, const float *src, float **dst, const char *what) {
  size_t count;
  if (!df_mul_ok(r->n * 3, r->T, &count))
    return df_fail(r->ctx, DF_ERR_SIZE_OVERFLOW, "df_rig_create: %u targets x %zu vertices overflow", r->T, r->n);
  if (!(*dst = malloc(sizeof(float) * (count ? count : 1))))
    return df_fail(r->ctx, DF_ERR_OUT_OF_MEMORY, "df_rig_create: out of memory for %u targets", r->T);
  memcpy(*dst, src, sizeof(float) * count);
  for (size_t i = 0; i < count; ++i)
    if (!isfinite((*dst)[i]))
      return df_fail(r->ctx, DF_ERR_NON_FINITE, "df_rig_create: target %zu %s delta of vertex %zu [%zu] is %s",
                     i / (3 * r->n), what, i / 3 % r->n, i % 3, isnan((*dst)[i]) ? "NaN" : "Inf");
  return DF_OK;
}

df_status df_rig_create(df_context *ctx, const df_rig_desc *d, df_rig **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rig_create: out is NULL");
  *out = NULL;
  if (!ctx || !d) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rig_create: NULL argument");
  if (d->skin.tangents.data)
    return df_fail(ctx, DF_ERR_UNSUPPORTED, "df_rig_create: tangents are not supported by rigs (positions and normals only)");
  if (d->target_count && !d->target_positions)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rig_create: %u targets but target_positions is NULL", d->target_count);
  if (d->target_normals && !d->skin.normals.data)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rig_create: target normals given but the rest shape has no normals");
  if (d->skin.vertex_count > UINT32_MAX / 3)
    return df_fail(ctx, DF_ERR_UNSUPPORTED, "df_rig_create: %zu vertices (at most %u)", d->skin.vertex_count, UINT32_MAX / 3);
  df_rig *r = calloc(1, sizeof *r);
  if (!r) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_rig_create: out of memory");
  r->ctx = ctx;
  df_skin_desc sd = d->skin;
  sd.method = DF_SKIN_LBS;
  df_status st = df_skin_create(ctx, &sd, &r->skin);
  if (st) {
    free(r);
    return st;
  }
  df_skin_packed(r->skin, &r->ref, &r->csr, r->skin_dev);
  r->n = d->skin.vertex_count, r->T = d->target_count, r->J = d->skin.joint_count, r->normals = r->ref.normals != NULL;
  r->base_p = malloc(sizeof(float) * 3 * r->n);
  r->base_n = r->normals ? malloc(sizeof(float) * 3 * r->n) : NULL;
  if (!r->base_p || (r->normals && !r->base_n)) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_rig_create: out of memory");
    goto fail;
  }
  memcpy(r->base_p, r->ref.positions, sizeof(float) * 3 * r->n);
  if (r->normals) memcpy(r->base_n, r->ref.normals, sizeof(float) * 3 * r->n);
  r->ref.positions = r->base_p, r->ref.normals = r->base_n, r->ref.tangents = NULL;
  if (d->target_count > 0 && (st = copy_targets(r, d->target_positions, &r->dp, "position"))) goto fail;
  if (r->normals) {
    if (d->target_normals) {
      if ((st = copy_targets(r, d->target_normals, &r->dn, "normal"))) goto fail;
    } else if (r->T && !(r->dn = calloc(3 * r->n * r->T, sizeof(float)))) {
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_rig_create: out of memory");
      goto fail;
    }
  }
  r->act = malloc(sizeof(uint32_t) * (r->T ? r->T : 1));
  r->scratch = malloc(sizeof(float) * 6 * r->n);
  if (!r->act || !r->scratch) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_rig_create: out of memory");
    goto fail;
  }
  r->info.vertex_count = r->n, r->info.targets = r->T, r->info.joint_count = r->J;
  if (ctx->backend == DF_BACKEND_OPENCL) {
    cl_int rc = CL_SUCCESS;
    size_t bytes = sizeof(float) * 3 * r->n * (r->T ? r->T : 1);
    r->c_rest_p = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(float) * 3 * r->n, r->base_p, &rc);
    if (r->normals) r->c_rest_n = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(float) * 3 * r->n, r->base_n, &rc);
    r->c_dp = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, bytes, r->T ? r->dp : NULL, &rc);
    if (r->normals) r->c_dn = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, bytes, r->T ? r->dn : NULL, &rc);
    r->c_act = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(uint32_t) * (r->T ? r->T : 1), NULL, &rc);
    /* CPU devices: vertex blocks for small batches (contiguous streams per
       target); others: a vertex per work-item. DF_RIG_KERNEL=block|vertex
       overrides (the tests run both). */
    r->block = df_use_cpu_kernel(ctx, DF_SHAPE_RIG, "vertex");
    if (rc != CL_SUCCESS) {
      st = df_cl_fail(ctx, rc, "df_rig_create", "clCreateBuffer");
      goto fail;
    }
  }
  *out = r;
  return DF_OK;
fail:
  df_rig_destroy(r);
  return st;
}

/* ------------------------------------------------------------------ run */

/* A batch as packed arrays (df_rig_run's views, packed). */
typedef struct rig_batch {
  size_t count;
  const float *target_weights; /* count x T */
  const float *joint_matrices; /* count x J x 12 */
  float *positions;            /* count x n x 3 */
  float *normals;              /* NULL or count x n x 3 */
} rig_batch;

static df_status check_frames(df_rig *r, const rig_batch *f, const char *fn) {
  if (!f || !f->positions || !f->joint_matrices || (r->T && !f->target_weights))
    return df_fail(r->ctx, DF_ERR_INVALID_ARGUMENT, "%s: frames, positions, joint_matrices or target_weights is NULL", fn);
  if (f->count == 0) return df_fail(r->ctx, DF_ERR_INVALID_ARGUMENT, "%s: a batch of 0 bodies", fn);
  if (f->normals && !r->normals)
    return df_fail(r->ctx, DF_ERR_INVALID_ARGUMENT, "%s: normals requested but the rest shape has none", fn);
  size_t tmp;
  if (!df_mul_ok(f->count, 3 * r->n, &tmp) || !df_mul_ok(f->count, (size_t)r->J * 16, &tmp) ||
      !df_mul_ok(f->count, r->T ? r->T : 1, &tmp))
    return df_fail(r->ctx, DF_ERR_SIZE_OVERFLOW, "%s: a batch of %zu bodies overflows", fn, f->count);
  for (size_t b = 0; b < f->count; ++b) {
    for (uint32_t t = 0; t < r->T; ++t)
      if (!isfinite(f->target_weights[b * r->T + t]))
        return df_fail(r->ctx, DF_ERR_NON_FINITE, "%s: body %zu target weight %u is not finite", fn, b, t);
    for (size_t i = 0; i < 12 * (size_t)r->J; ++i)
      if (!isfinite(f->joint_matrices[b * 12 * r->J + i]))
        return df_fail(r->ctx, DF_ERR_NON_FINITE, "%s: body %zu joint %zu matrix entry %zu is not finite", fn, b, i / 12,
                       i % 12);
  }
  return DF_OK;
}

/* The reference: the morph in double (rounded to float once, as a mesh),
 * then df_ref_skin_lbs. */
static void run_reference(df_rig *r, const rig_batch *f, size_t b, float *pos, float *nrm) {
  const size_t n = r->n;
  float *mp = r->scratch, *mn = r->scratch + 3 * n;
  const float *w = f->target_weights + b * r->T;
  df_ref_morph_dense(3 * n, r->ref.positions, r->T, w, r->dp, 3 * n, NULL, mp);
  if (nrm) df_ref_morph_dense(3 * n, r->ref.normals, r->T, w, r->dn, 3 * n, NULL, mn);
  df_ref_skin_data d = r->ref;
  d.positions = mp, d.normals = nrm ? mn : NULL, d.tangents = NULL;
  df_ref_skin_out o = {pos, 12, nrm, 12, NULL, 0};
  df_ref_skin_lbs(&d, f->joint_matrices + b * 12 * r->J, &o);
}

static df_status grow(df_rig *r, void **host, size_t *cap, size_t bytes) {
  if (*cap >= bytes) return DF_OK;
  void *p = realloc(*host, bytes);
  if (!p) return df_fail(r->ctx, DF_ERR_OUT_OF_MEMORY, "df_rig_run: out of memory for %zu bytes of tables", bytes);
  *host = p, *cap = bytes;
  return DF_OK;
}

static df_status grow_dev(df_rig *r, cl_mem *buf, size_t *cap, size_t bytes, cl_mem_flags flags, cl_mem *second) {
  if (*buf && *cap >= bytes) return DF_OK;
  dfcl_mem_release(buf);
  if (second) dfcl_mem_release(second);
  cl_int rc = CL_SUCCESS;
  *buf = dfcl_buffer(r->ctx->cl, flags, bytes, NULL, &rc);
  if (second && rc == CL_SUCCESS) *second = dfcl_buffer(r->ctx->cl, flags, bytes, NULL, &rc);
  if (rc != CL_SUCCESS) {
    *cap = 0;
    return df_cl_fail(r->ctx, rc, "df_rig_run", "clCreateBuffer (per-batch tables)");
  }
  *cap = bytes;
  return DF_OK;
}

/* variant 0: a vertex of one body per work-item, 1: of RIG_BODIES bodies,
   2: a block of RIG_VBLOCK vertices of one body, 3: RIG_VBLOCK_WIDE vertices
   of RIG_BLOCK_BODIES bodies */
static df_status get_kernel(df_rig *r, int normals, int variant, cl_kernel *out) {
  cl_kernel *slot = &r->k[normals][variant];
  if (*slot) {
    *out = *slot;
    return DF_OK;
  }
  char opts[160];
  const int bodies = variant == 1 ? RIG_BODIES : variant == 3 ? RIG_BLOCK_BODIES : 1;
  snprintf(opts, sizeof opts, "-cl-std=CL1.2 -DINFLUENCES=%u -DHAS_NORMALS=%d -DHAS_TANGENTS=0 -DBODIES=%d -DVBLOCK=%d",
           r->csr ? 0u : r->ref.influences, normals, bodies, variant == 3 ? RIG_VBLOCK_WIDE : RIG_VBLOCK);
  const char *names[2] = {"skin_common.clh", "morph_skin.cl"};
  char err[DF_CL_ERR_CAPACITY];
  cl_int rc = dfcl_kernel(r->ctx->cl, names, 2, opts, variant >= 2 ? "morph_skin_block" : "morph_skin_lbs", slot, err,
                          sizeof err);
  if (rc != CL_SUCCESS) return df_cl_fail_err(r->ctx, rc, "rig", err);
  *out = *slot;
  return DF_OK;
}

/* One launch for bodies [b0, b0 + nb). */
/* Bodies per work-item of the wide variant on this rig's device. */
static size_t bodies_of(const df_rig *r) { return r->block ? RIG_BLOCK_BODIES : RIG_BODIES; }

static df_status run_chunk(df_rig *r, const rig_batch *f, size_t b0, size_t nb, double *kms) {
  const size_t n = r->n;
  const int normals = f->normals != NULL;
  /* a batch below the wide variant's bodies runs one body per work-item:
     its unused lanes would cost as much as used ones */
  const int blocks = r->block, wide = nb >= bodies_of(r);
  const size_t bodies = wide ? bodies_of(r) : 1, vblock = !blocks ? 1 : wide ? RIG_VBLOCK_WIDE : RIG_VBLOCK;
  cl_kernel k;
  df_status st = get_kernel(r, normals, 2 * blocks + wide, &k);
  if (st) return st;
  /* active targets: non-zero in some body of the chunk */
  cl_uint active = 0;
  for (uint32_t t = 0; t < r->T; ++t)
    for (size_t b = b0; b < b0 + nb; ++b)
      if (f->target_weights[b * r->T + t] != 0) {
        r->act[active++] = t;
        break;
      }
  r->info.last_active = active;
  size_t wbytes = sizeof(float) * nb * (active ? active : 1), mbytes = sizeof(float) * 16 * r->J * nb;
  if ((st = grow(r, (void **)&r->wtab, &r->wcap, wbytes)) || (st = grow(r, (void **)&r->mtab, &r->mcap, mbytes))) return st;
  for (cl_uint a = 0; a < active; ++a)
    for (size_t b = 0; b < nb; ++b) r->wtab[a * nb + b] = f->target_weights[(b0 + b) * r->T + r->act[a]];
  for (size_t b = 0; b < nb; ++b)
    for (uint32_t j = 0; j < r->J; ++j) {
      const float *m = f->joint_matrices + ((b0 + b) * r->J + j) * 12;
      float *c = r->mtab + (b * r->J + j) * 16;
      for (int col = 0; col < 4; ++col)
        c[4 * col] = m[col], c[4 * col + 1] = m[4 + col], c[4 * col + 2] = m[8 + col], c[4 * col + 3] = 0;
    }
  size_t obytes = sizeof(float) * 3 * n * nb;
  if ((st = grow_dev(r, &r->c_w, &r->c_wcap, wbytes, CL_MEM_READ_ONLY, NULL)) ||
      (st = grow_dev(r, &r->c_m, &r->c_mcap, mbytes, CL_MEM_READ_ONLY, NULL)) ||
      (st = grow_dev(r, &r->c_out_p, &r->c_outcap, obytes, CL_MEM_READ_WRITE, r->normals ? &r->c_out_n : NULL)))
    return st;
  dfcl_runtime *rt = r->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, r->c_act, 0, 0, sizeof(uint32_t) * active, r->act, &rc);
  if (active) dfcl_write(rt, r->c_w, 0, 0, wbytes, r->wtab, &rc);
  dfcl_write(rt, r->c_m, 0, 0, mbytes, r->mtab, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, r->c_out_p, obytes);
  if (rc == CL_SUCCESS && normals) rc = dfcl_poison(rt, r->c_out_n, obytes);
  dfcl_arg args[16];
  unsigned na = 0;
  args[na++] = DFCL_UINT(n);
  args[na++] = DFCL_UINT(nb);
  args[na++] = DFCL_UINT(active);
  args[na++] = DFCL_UINT(r->J);
  args[na++] = DFCL_MEM(r->c_rest_p);
  args[na++] = DFCL_MEM(r->c_dp);
  args[na++] = DFCL_MEM(r->c_act);
  args[na++] = DFCL_MEM(r->c_w);
  args[na++] = DFCL_MEM(r->skin_dev[0]);
  args[na++] = DFCL_MEM(r->skin_dev[1]);
  args[na++] = DFCL_MEM(r->c_m);
  args[na++] = DFCL_MEM(r->c_out_p);
  if (r->csr) args[na++] = DFCL_MEM(r->skin_dev[2]);
  if (normals) args[na++] = DFCL_MEM(r->c_rest_n), args[na++] = DFCL_MEM(r->c_dn), args[na++] = DFCL_MEM(r->c_out_n);
  dfcl_set_args(k, args, na, &rc);
  size_t global[2] = {(n + vblock - 1) / vblock, (nb + bodies - 1) / bodies}, local[2] = {RIG_BLOCK_GROUP, 1};
  /* The block kernels' private arrays are kilobytes per work-item, and
     PoCL may keep a whole work-group's on one thread's stack: small groups
     (a group size PoCL picks itself crashed at 1876 x 2). */
  if (blocks) global[0] = (global[0] + RIG_BLOCK_GROUP - 1) / RIG_BLOCK_GROUP * RIG_BLOCK_GROUP;
  cl_event ev = NULL;
  dfcl_launch2(rt, k, global, blocks ? local : NULL, &ev, &rc);
  dfcl_read(rt, r->c_out_p, 0, 0, obytes, f->positions + 3 * n * b0, &rc);
  if (normals) dfcl_read(rt, r->c_out_n, 0, 0, obytes, f->normals + 3 * n * b0, &rc);
  dfcl_finish(rt, &rc);
  if (rc == CL_SUCCESS && ev) *kms += dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  return rc == CL_SUCCESS ? DF_OK : df_cl_fail(r->ctx, rc, "df_rig_run", "the fused kernel");
}

/* Compares body b of the OpenCL result with the reference. */
static df_status check_body(df_rig *r, const rig_batch *f, size_t b, float *rp, float *rn) {
  const size_t n = r->n;
  run_reference(r, f, b, rp, rn);
  const float *p = f->positions + 3 * n * b, *q = rn ? f->normals + 3 * n * b : NULL;
  double scale = 1, worst = 0, wn = 0;
  size_t wi = 0;
  for (size_t i = 0; i < 3 * n; ++i) {
    scale = fmax(scale, fabs(rp[i]));
    double e = fabs((double)p[i] - rp[i]);
    if (!(e <= worst)) worst = e, wi = i / 3;
  }
  if (rn) {
    df_ref_skin_data d = r->ref;
    for (size_t v = 0; v < n; ++v) {
      double e = 0;
      for (int c = 0; c < 3; ++c) e = fmax(e, fabs((double)q[3 * v + c] - rn[3 * v + c]));
      if (e != e) e = INFINITY;
      if (!(e <= wn) && df_ref_lbs_det_ratio(&d, f->joint_matrices + b * 12 * r->J, v) >= DF_REF_NORMAL_UNDEFINED) wn = e;
    }
  }
  if (worst > r->info.last_check_error || worst != worst) r->info.last_check_error = worst;
  if (!(worst <= 1e-4 * scale) || !(wn <= 1e-3))
    return df_fail(r->ctx, DF_ERR_CHECK_MISMATCH,
                   "check: rig body %zu vertex %zu differs from the reference by %g (normals by %g)", b, wi, worst, wn);
  return DF_OK;
}

static df_status run_fused(df_rig *r, const rig_batch *f) {
  if (!r) return DF_ERR_INVALID_ARGUMENT;
  df_status st = check_frames(r, f, "df_rig_run");
  if (st) return st;
  double t0 = df_now_ms(), kms = 0;
  r->info.last_batch = f->count, r->info.last_check_error = 0;
  if (r->ctx->backend != DF_BACKEND_OPENCL) {
    for (size_t b = 0; b < f->count; ++b)
      run_reference(r, f, b, f->positions + 3 * r->n * b, f->normals ? f->normals + 3 * r->n * b : NULL);
    r->info.last_run_ms = df_now_ms() - t0;
    return DF_OK;
  }
  size_t per = RIG_LAUNCH_FLOATS / (3 * r->n);
  per = per < bodies_of(r) ? bodies_of(r) : per / bodies_of(r) * bodies_of(r);
  for (size_t b0 = 0; b0 < f->count && !st; b0 += per)
    st = run_chunk(r, f, b0, f->count - b0 < per ? f->count - b0 : per, &kms);
  r->info.last_kernel_ms = kms;
  r->info.last_run_ms = df_now_ms() - t0;
  if (st || !df_check_mode(r->ctx)) return st;
  float *rp = malloc(sizeof(float) * 6 * r->n);
  if (!rp) return df_fail(r->ctx, DF_ERR_OUT_OF_MEMORY, "df_rig_run: check mode: out of memory");
  for (size_t b = 0; b < f->count && !st; ++b) st = check_body(r, f, b, rp, f->normals ? rp + 3 * r->n : NULL);
  free(rp);
  return st;
}

static df_status run_unfused(df_rig *r, const rig_batch *f, df_skin_method method) {
  if (!r) return DF_ERR_INVALID_ARGUMENT;
  df_status st = check_frames(r, f, "df_rig_run_unfused");
  if (st) return st;
  if (method != DF_SKIN_LBS && method != DF_SKIN_DQS)
    return df_fail(r->ctx, DF_ERR_INVALID_ARGUMENT, "df_rig_run_unfused: unknown skinning method %d", (int)method);
  double t0 = df_now_ms();
  const size_t n = r->n;
  if (!r->unfused) {
    df_blendshape_target *tg = calloc(r->T ? r->T : 1, sizeof *tg);
    if (!tg) return df_fail(r->ctx, DF_ERR_OUT_OF_MEMORY, "df_rig_run_unfused: out of memory");
    for (uint32_t t = 0; t < r->T; ++t)
      tg[t].positions = r->dp + 3 * n * t, tg[t].normals = r->normals ? r->dn + 3 * n * t : NULL;
    df_blendshapes_desc bd = {n, r->T, r->ref.positions, r->ref.normals, tg};
    st = df_blendshapes_create(r->ctx, &bd, &r->unfused);
    free(tg);
    if (st) return st;
  }
  if ((st = df_skin_set_method(r->skin, method))) return st;
  float *mp = r->scratch, *mn = r->scratch + 3 * n;
  const int want_n = f->normals != NULL;
  for (size_t b = 0; b < f->count && !st; ++b) {
    const df_blendshapes_input bin = {DF_VIEW(f->target_weights + b * r->T, r->T)};
    const df_blendshapes_output bout = {DF_VIEW_MUT(mp, 3 * n), DF_VIEW_MUT(r->normals ? mn : NULL, 3 * n)};
    if ((st = df_blendshapes_run(r->unfused, &bin, &bout))) break;
    df_skin_rest rest = {{mp, 12 * n, 12}, {r->normals ? mn : NULL, r->normals ? 12 * n : 0, 12}, {NULL, 0, 0}};
    if ((st = df_skin_set_rest(r->skin, &rest))) break;
    df_skin_output o = {{f->positions + 3 * n * b, 12 * n, 12},
                        {want_n ? f->normals + 3 * n * b : NULL, want_n ? 12 * n : 0, 12},
                        {NULL, 0, 0}};
    const df_skin_input sin = {DF_VIEW(f->joint_matrices + b * 12 * r->J, 12 * (size_t)r->J)};
    st = df_skin_run(r->skin, &sin, &o);
  }
  r->info.last_run_ms = df_now_ms() - t0;
  return st;
}

/* The batch's views as packed arrays, the run, the strided outputs. */
static df_status run_views(df_rig *r, const df_rig_input *in, const df_rig_output *out, int fused,
                           df_skin_method method, const char *fn) {
  if (!r) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(r->ctx, DF_ERR_INVALID_ARGUMENT, "%s: %s is NULL", fn, in ? "out" : "in");
  const size_t B = in->count;
  size_t tw, vt, mt;
  if (!df_mul_ok(B, r->T, &tw) || !df_mul_ok(B, r->n, &vt) || !df_mul_ok(B, 12 * (size_t)r->J, &mt))
    return df_fail(r->ctx, DF_ERR_SIZE_OVERFLOW, "%s: a batch of %zu bodies overflows", fn, B);
  const void *w, *m;
  void *wc = NULL, *mc = NULL, *p = NULL, *ps = NULL, *nrm = NULL, *ns = NULL;
  df_status st = df_view_in(r->ctx, "in.target_weights", &in->target_weights, tw, 4, &w, &wc);
  if (!st) st = df_view_in(r->ctx, "in.joint_matrices", &in->joint_matrices, B * r->J, 48, &m, &mc);
  if (!st) st = df_view_out(r->ctx, "out.positions", &out->positions, vt, 12, &p, &ps);
  if (!st && out->normals.data) st = df_view_out(r->ctx, "out.normals", &out->normals, vt, 12, &nrm, &ns);
  if (!st) {
    const rig_batch f = {B, w, m, p, nrm};
    st = fused ? run_fused(r, &f) : run_unfused(r, &f, method);
  }
  df_view_out_done(&out->positions, vt, 12, ps, !st);
  df_view_out_done(&out->normals, vt, 12, ns, !st);
  free(wc), free(mc);
  return st;
}

df_status df_rig_run(df_rig *r, const df_rig_input *in, const df_rig_output *out) {
  return run_views(r, in, out, 1, DF_SKIN_LBS, "df_rig_run");
}

df_status df_rig_run_unfused(df_rig *r, const df_rig_input *in, const df_rig_output *out, df_skin_method method) {
  return run_views(r, in, out, 0, method, "df_rig_run_unfused");
}

df_status df_rig_get_info(const df_rig *r, df_rig_info *info) {
  if (!r || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = r->info;
  return DF_OK;
}
