/* Direct delta mush on a skin (deform.h, df_skin_direct_delta_mush): the
 * Omega matrices from the reference's precompute (host/ref/ddm.c, on the
 * delta mush topology of ref/dmush.c), then per frame one kernel
 * (kernels/ddm.cl after rotation.clh). */
#include "skin/skin_internal.h"
#include "ref/ddm.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct df_skin_ddm {
  df_ddm_desc desc; /* the options in force (defaults resolved), triangles copied below */
  uint32_t *tris;
  df_ref_ddm omega;
  cl_mem b_joints, b_omega, b_rows;
  cl_kernel kernels[2][2];
};

void df_skin_ddm_free(df_skin_ddm *d) {
  if (!d) return;
  free(d->tris);
  df_ref_ddm_free(&d->omega);
  dfcl_mem_release(&d->b_joints);
  dfcl_mem_release(&d->b_omega);
  dfcl_mem_release(&d->b_rows);
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) dfcl_kernel_release(&d->kernels[a][b]);
  free(d);
}

/* The precompute on the skin's current rest data, and its upload. */
static df_status precompute(df_skin *s, df_skin_ddm *d) {
  df_ref_dm_mesh m;
  const df_ddm_desc *o = &d->desc;
  if (df_ref_dm_mesh_build(s->n, s->pos, d->tris, o->triangle_count, o->weights == DF_SMOOTH_COTAN, &m))
    return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "direct delta mush: out of memory for the mesh topology");
  df_ref_ddm_free(&d->omega);
  df_ref_skin_data rd = df_skin_ref_data(s);
  int rc = df_ref_ddm_precompute(&rd, s->joint_count, &m, o->iterations, o->lambda, o->kappa, o->alpha, o->influences,
                                 df_parallel_blocks, &d->omega);
  df_ref_dm_mesh_free(&m);
  if (rc) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "direct delta mush: out of memory for the Omega matrices");
  if (s->ctx->backend != DF_BACKEND_OPENCL || s->n == 0) return DF_OK;
  size_t entries = s->n * o->influences;
  float *packed = calloc(entries * 12, sizeof(float)); /* 10 floats in three float4s */
  if (!packed) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "direct delta mush: out of memory");
  for (size_t e = 0; e < entries; ++e) memcpy(packed + 12 * e, d->omega.omega + 10 * e, sizeof(float) * 10);
  dfcl_runtime *rt = s->ctx->cl;
  cl_int err = CL_SUCCESS;
  if (!d->b_omega) {
    d->b_omega = dfcl_buffer(rt, CL_MEM_READ_ONLY, entries * 48, NULL, &err);
    d->b_joints = dfcl_buffer(rt, CL_MEM_READ_ONLY, entries * 2, NULL, &err);
    d->b_rows = dfcl_buffer(rt, CL_MEM_READ_ONLY, (size_t)s->joint_count * 48, NULL, &err);
  }
  dfcl_write(rt, d->b_omega, 0, 0, entries * 48, packed, &err);
  dfcl_write(rt, d->b_joints, 0, 0, entries * 2, d->omega.joints, &err);
  dfcl_finish(rt, &err);
  free(packed);
  return err == CL_SUCCESS ? DF_OK : df_skin_cl_fail(s, err, "uploading the direct delta mush matrices");
}

df_status df_skin_ddm_rest_changed(df_skin *s) { return precompute(s, s->ddm); }

df_status df_skin_direct_delta_mush(df_skin *s, const df_ddm_desc *desc, df_ddm_report *report) {
  if (!s) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = s->ctx;
  if (!desc) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_direct_delta_mush: desc is NULL");
  double t0 = df_now_ms();
  df_ddm_desc o = *desc;
  if (!o.iterations) o.iterations = DF_DDM_DEFAULT_ITERATIONS;
  if (o.lambda == 0) o.lambda = DF_DDM_DEFAULT_LAMBDA;
  if (o.kappa == 0) o.kappa = 0.5 * o.lambda;
  if (!o.influences) o.influences = DF_DDM_DEFAULT_INFLUENCES;
  if (o.iterations > DF_DM_MAX_ITERATIONS)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.iterations = %u: need 1..%u (0 for %u)", desc->iterations,
                   DF_DM_MAX_ITERATIONS, DF_DDM_DEFAULT_ITERATIONS);
  if (!(o.lambda > 0) || !isfinite(o.lambda) || !(o.kappa > 0) || !isfinite(o.kappa))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.%s = %g: need a finite value > 0 (0 for the default)",
                   !(o.lambda > 0) || !isfinite(o.lambda) ? "lambda" : "kappa",
                   !(o.lambda > 0) || !isfinite(o.lambda) ? desc->lambda : desc->kappa);
  if (!(o.alpha >= 0 && o.alpha < 1)) /* at 1 every Omega is rank one: no rotation to fit */
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.alpha = %g: need 0 <= alpha < 1", desc->alpha);
  if (o.influences > 16)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.influences = %u: need 1..16 (0 for %u)", desc->influences,
                   DF_DDM_DEFAULT_INFLUENCES);
  if (o.weights != DF_SMOOTH_UNIFORM && o.weights != DF_SMOOTH_COTAN)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.weights: unknown value %d", (int)o.weights);
  size_t ts;
  df_status st = df_check_view(ctx, "desc.triangles", o.triangles.data, o.triangles.size, o.triangles.stride,
                               o.triangle_count, 12, &ts);
  if (st) return st;
  if (o.triangle_count > UINT32_MAX / 6)
    return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "desc.triangle_count = %zu exceeds %u", o.triangle_count, UINT32_MAX / 6);
  df_skin_ddm *d = calloc(1, sizeof *d);
  if (!d || !(d->tris = malloc(sizeof(uint32_t) * 3 * (o.triangle_count ? o.triangle_count : 1)))) {
    df_skin_ddm_free(d);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_direct_delta_mush: out of memory");
  }
  for (size_t t = 0; t < o.triangle_count; ++t) {
    memcpy(d->tris + 3 * t, (const char *)o.triangles.data + ts * t, 12);
    for (int c = 0; c < 3; ++c)
      if (d->tris[3 * t + (size_t)c] >= s->n) {
        st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.triangles[%zu][%d] = %u is not below the skin's vertex count %zu",
                     t, c, d->tris[3 * t + (size_t)c], s->n);
        df_skin_ddm_free(d);
        return st;
      }
  }
  o.triangles = (df_view){NULL, 0, 0}; /* the copy in d->tris stands for them */
  d->desc = o;
  if ((st = precompute(s, d))) {
    df_skin_ddm_free(d);
    return st;
  }
  df_skin_ddm_free(s->ddm);
  s->ddm = d;
  if (report) {
    report->max_dropped = d->omega.max_dropped;
    report->sweeps = d->omega.sweeps;
    report->ms = df_now_ms() - t0;
  }
  return DF_OK;
}

int df_skin_ddm_reference(const df_skin *s, const float *mats, const df_ref_skin_out *out) {
  df_ref_skin_data d = df_skin_ref_data(s);
  return df_ref_skin_ddm(&d, mats, &s->ddm->omega, out);
}

df_status df_skin_run_ddm(df_skin *s, const float *mats, int normals, int tangents, const df_skin_output *o,
                          size_t ps, size_t nst, size_t tst) {
  df_skin_ddm *d = s->ddm;
  dfcl_runtime *rt = s->ctx->cl;
  cl_kernel *k = &d->kernels[normals][tangents];
  /* CPU devices: 8 vertices per work-item, their SVDs in float8 lanes
     (kernels/ddm.cl); the context's shape never changes */
  const int lanes = df_use_cpu_kernel(s->ctx, DF_SHAPE_SKIN, "vertex");
  if (!*k) {
    char opts[128], err[DF_CL_ERR_CAPACITY];
    snprintf(opts, sizeof opts, "-cl-std=CL1.2 -DKEEP=%u -DHAS_NORMALS=%d -DHAS_TANGENTS=%d", d->desc.influences,
             normals, tangents);
    const char *src[3] = {"lanes.clh", "rotation.clh", "ddm.cl"};
    cl_int rc = dfcl_kernel(rt, src, 3, opts, lanes ? "ddm_skin8" : "ddm_skin", k, err, sizeof err);
    if (rc != CL_SUCCESS) return df_cl_fail_err(s->ctx, rc, "direct delta mush", err);
  }
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, d->b_rows, 0, 0, (size_t)s->joint_count * 48, mats, &rc); /* 3x4 row-major: three float4 rows */
  dfcl_arg args[10];
  unsigned na = 0;
  args[na++] = DFCL_UINT(s->n);
  args[na++] = DFCL_MEM(s->b_pos);
  args[na++] = DFCL_MEM(d->b_joints);
  args[na++] = DFCL_MEM(d->b_omega);
  args[na++] = DFCL_MEM(d->b_rows);
  dfcl_out out[3];
  df_skin_outs_bind(s, o, normals, tangents, ps, nst, tst, out, &rc);
  args[na++] = DFCL_MEM(out[0].mem);
  if (normals) args[na++] = DFCL_MEM(s->b_nrm), args[na++] = DFCL_MEM(out[1].mem);
  if (tangents) args[na++] = DFCL_MEM(s->b_tan), args[na++] = DFCL_MEM(out[2].mem);
  if (rc == CL_SUCCESS) dfcl_set_args(*k, args, na, &rc);
  cl_event ev = NULL;
  if (rc == CL_SUCCESS) dfcl_launch(rt, *k, lanes ? (s->n + 7) / 8 : s->n, s->ctx->local_size, &ev, &rc);
  dfcl_outs_finish(rt, out, 3, &rc);
  if (rc == CL_SUCCESS) s->info.last_kernel_ms = dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  return rc == CL_SUCCESS ? DF_OK : df_skin_cl_fail(s, rc, "direct delta mush run (kernel or read-back)");
}
