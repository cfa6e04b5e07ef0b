/* Delta mush on a skin (deform.h, df_skin_delta_mush): the smoothing
 * weights and rest deltas from the reference (host/ref/dmush.c), then per
 * frame on OpenCL the skin's LBS kernel, `iterations` sparse products with
 * (1 - step) I + step W (kernels/sparse.cl, csr_spmv3) and the frames
 * (kernels/delta_mush.cl), all on the device; one read-back. */
#include "skin/skin_internal.h"
#include "ref/dmush.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct df_skin_dm {
  df_ref_dm_mesh mesh;
  double step;
  uint32_t iterations;
  float *deltas, *local_normals, *local_tangents; /* n x 3 each (the last two when the skin has them) */
  size_t degenerate;
  /* OpenCL */
  cl_mem b_rows, b_cols, b_vals, b_vfo, b_vf, b_tris, b_first, b_deltas, b_ln, b_lt, b_s[2], b_rot;
  float *rot; /* per frame: the joints' quaternions, J x 4 */
  cl_kernel k_pack, k_spmv, k_apply[2][2];
};

void df_skin_dm_free(df_skin_dm *dm) {
  if (!dm) return;
  df_ref_dm_mesh_free(&dm->mesh);
  free(dm->deltas);
  free(dm->local_normals);
  free(dm->local_tangents);
  free(dm->rot);
  cl_mem *bufs[] = {&dm->b_rows, &dm->b_cols, &dm->b_vals, &dm->b_vfo, &dm->b_vf,   &dm->b_tris,
                    &dm->b_first, &dm->b_deltas, &dm->b_ln, &dm->b_lt, &dm->b_s[0], &dm->b_s[1], &dm->b_rot};
  for (size_t i = 0; i < sizeof bufs / sizeof bufs[0]; ++i) dfcl_mem_release(bufs[i]);
  dfcl_kernel_release(&dm->k_pack);
  dfcl_kernel_release(&dm->k_spmv);
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) dfcl_kernel_release(&dm->k_apply[a][b]);
  free(dm);
}

/* Rest deltas (and frame coordinates of the rest normals / tangents) from
 * the skin's current rest data; re-uploaded on OpenCL. */
static df_status derive_rest(df_skin *s, df_skin_dm *dm) {
  if (df_ref_dm_rest(&dm->mesh, s->pos, s->nrm, s->tan, dm->step, dm->iterations, dm->deltas, dm->local_normals,
                     dm->local_tangents, &dm->degenerate))
    return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "delta mush: out of memory for the rest deltas");
  if (s->ctx->backend != DF_BACKEND_OPENCL || s->n == 0 || !dm->b_deltas) return DF_OK;
  dfcl_runtime *rt = s->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, dm->b_deltas, 0, 0, s->n * 12, dm->deltas, &rc);
  dfcl_write(rt, dm->b_first, 0, 0, s->n * 4, dm->mesh.frame_neighbour, &rc);
  if (dm->local_normals) dfcl_write(rt, dm->b_ln, 0, 0, s->n * 12, dm->local_normals, &rc);
  if (dm->local_tangents) dfcl_write(rt, dm->b_lt, 0, 0, s->n * 12, dm->local_tangents, &rc);
  dfcl_finish(rt, &rc);
  return rc == CL_SUCCESS ? DF_OK : df_skin_cl_fail(s, rc, "uploading the delta mush rest deltas");
}

df_status df_skin_dm_rest_changed(df_skin *s) { return derive_rest(s, s->dm); }

/* The smoothing matrix (1 - step) I + step W as CSR with the diagonal in
 * each row (a row without neighbours: the identity), and the device data. */
static df_status upload(df_skin *s, df_skin_dm *dm) {
  const df_ref_dm_mesh *m = &dm->mesh;
  size_t n = s->n, nnz = m->adj_offsets[n] + n;
  uint32_t *rows = malloc(sizeof(uint32_t) * (n + 1)), *cols = malloc(sizeof(uint32_t) * nnz);

  float *vals = malloc(sizeof(float) * nnz);
  df_status st = DF_OK;
  if (!rows || !cols || !vals) {
    st = df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "delta mush: out of memory for the smoothing matrix");
    goto done;
  }
  size_t k = 0;
  for (size_t v = 0; v < n; ++v) {
    uint32_t b = m->adj_offsets[v], e = m->adj_offsets[v + 1];
    rows[v] = (uint32_t)k;
    cols[k] = (uint32_t)v, vals[k++] = e > b ? (float)(1 - dm->step) : 1.0f;
    for (uint32_t i = b; i < e; ++i) cols[k] = m->adj[i], vals[k++] = (float)(dm->step * m->adj_w[i]);
  }
  rows[n] = (uint32_t)k;
  dfcl_runtime *rt = s->ctx->cl;
  cl_int rc = CL_SUCCESS;
  const cl_mem_flags ro = CL_MEM_READ_ONLY;
  size_t nt = m->triangle_count;
  dm->b_rows = dfcl_buffer(rt, ro, sizeof(uint32_t) * (n + 1), rows, &rc);
  dm->b_cols = dfcl_buffer(rt, ro, sizeof(uint32_t) * nnz, cols, &rc);
  dm->b_vals = dfcl_buffer(rt, ro, sizeof(float) * nnz, vals, &rc);
  dm->b_vfo = dfcl_buffer(rt, ro, sizeof(uint32_t) * (n + 1), m->vf_offsets, &rc);
  size_t nvf = m->vf_offsets[n]; /* welded copies repeat their representative's faces */
  dm->b_vf = dfcl_buffer(rt, ro, sizeof(uint32_t) * (nvf ? nvf : 1), nvf ? m->vf : NULL, &rc);
  dm->b_tris = dfcl_buffer(rt, ro, sizeof(uint32_t) * (nt ? 3 * nt : 1), nt ? m->tris : NULL, &rc);
  dm->b_first = dfcl_buffer(rt, ro, sizeof(uint32_t) * n, m->frame_neighbour, &rc); /* 0xffffffff: identity */
  dm->b_deltas = dfcl_buffer(rt, ro, n * 12, dm->deltas, &rc);
  if (dm->local_normals) dm->b_ln = dfcl_buffer(rt, ro, n * 12, dm->local_normals, &rc);
  if (dm->local_tangents) dm->b_lt = dfcl_buffer(rt, ro, n * 12, dm->local_tangents, &rc);
  /* the LBS output is this pipeline's input: readable (the skin made it write-only) */
  dfcl_mem_release(&s->b_out_pos);
  s->b_out_pos = dfcl_buffer(rt, CL_MEM_READ_WRITE, n * 12, NULL, &rc);
  dm->b_s[0] = dfcl_buffer(rt, CL_MEM_READ_WRITE, n * 16, NULL, &rc);
  dm->b_s[1] = dfcl_buffer(rt, CL_MEM_READ_WRITE, n * 16, NULL, &rc);
  dm->b_rot = dfcl_buffer(rt, ro, (size_t)s->joint_count * 16, NULL, &rc);
  if (!(dm->rot = malloc(sizeof(float) * 4 * s->joint_count)))
    st = df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "delta mush: out of memory for the joint rotations");
  if (rc != CL_SUCCESS && !st) st = df_skin_cl_fail(s, rc, "clCreateBuffer (delta mush data)");
done:
  free(rows), free(cols), free(vals);
  return st;
}

df_status df_skin_delta_mush(df_skin *s, const df_dm_desc *d, df_dm_report *report) {
  if (!s) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = s->ctx;
  if (!d) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skin_delta_mush: desc is NULL");
  double t0 = df_now_ms();
  uint32_t iterations = d->iterations ? d->iterations : DF_DM_DEFAULT_ITERATIONS;
  double step = d->step == 0 ? DF_DM_DEFAULT_STEP : d->step;
  if (iterations > DF_DM_MAX_ITERATIONS)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.iterations = %u: need 1..%u (0 for %u)", d->iterations,
                   DF_DM_MAX_ITERATIONS, DF_DM_DEFAULT_ITERATIONS);
  if (!(step > 0 && step <= 1))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.step = %g: need 0 < step <= 1 (0 for %g)", d->step,
                   DF_DM_DEFAULT_STEP);
  if (d->weights != DF_SMOOTH_UNIFORM && d->weights != DF_SMOOTH_COTAN)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.weights: unknown value %d", (int)d->weights);
  size_t ts;
  df_status st = df_check_view(ctx, "desc.triangles", d->triangles.data, d->triangles.size, d->triangles.stride,
                               d->triangle_count, 12, &ts);
  if (st) return st;
  if (d->triangle_count > UINT32_MAX / 6)
    return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "desc.triangle_count = %zu exceeds %u", d->triangle_count, UINT32_MAX / 6);
  uint32_t *tris = malloc(sizeof(uint32_t) * 3 * (d->triangle_count ? d->triangle_count : 1));
  df_skin_dm *dm = calloc(1, sizeof *dm);
  if (!tris || !dm) {
    free(tris);
    free(dm);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_delta_mush: out of memory");
  }
  for (size_t t = 0; t < d->triangle_count; ++t) {
    memcpy(tris + 3 * t, (const char *)d->triangles.data + ts * t, 12);
    for (int c = 0; c < 3; ++c)
      if (tris[3 * t + (size_t)c] >= s->n) {
        st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "desc.triangles[%zu][%d] = %u is not below the skin's vertex count %zu",
                     t, c, tris[3 * t + (size_t)c], s->n);
        free(tris);
        free(dm);
        return st;
      }
  }
  dm->step = step, dm->iterations = iterations;
  int rc = df_ref_dm_mesh_build(s->n, s->pos, tris, d->triangle_count, d->weights == DF_SMOOTH_COTAN, &dm->mesh);
  free(tris);
  size_t n3 = 3 * (s->n ? s->n : 1);
  dm->deltas = malloc(sizeof(float) * n3);
  if (s->nrm) dm->local_normals = malloc(sizeof(float) * n3);
  if (s->tan) dm->local_tangents = malloc(sizeof(float) * n3);
  if (rc || !dm->deltas || (s->nrm && !dm->local_normals) || (s->tan && !dm->local_tangents)) {
    df_skin_dm_free(dm);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_skin_delta_mush: out of memory for the mesh topology");
  }
  if ((st = derive_rest(s, dm)) || (ctx->backend == DF_BACKEND_OPENCL && s->n > 0 && (st = upload(s, dm)))) {
    df_skin_dm_free(dm);
    return st;
  }
  df_dm_report rep = {dm->degenerate, dm->mesh.clamped_rows, 0, 0};
  for (size_t v = 0; v < s->n; ++v) {
    const float *x = dm->deltas + 3 * v;
    rep.max_delta = fmax(rep.max_delta, sqrt((double)x[0] * x[0] + (double)x[1] * x[1] + (double)x[2] * x[2]));
  }
  df_skin_dm_free(s->dm);
  s->dm = dm;
  rep.ms = df_now_ms() - t0;
  if (report) *report = rep;
  return DF_OK;
}

int df_skin_dm_reference(const df_skin *s, const float *mats, const df_ref_skin_out *out) {
  const df_skin_dm *dm = s->dm;
  df_ref_skin_data d = df_skin_ref_data(s);
  return df_ref_skin_dm(&d, mats, s->joint_count, &dm->mesh, dm->step, dm->iterations, dm->deltas, dm->local_normals,
                        dm->local_tangents, out);
}

static df_status kernels(df_skin *s, df_skin_dm *dm, int normals, int tangents) {
  dfcl_runtime *rt = s->ctx->cl;
  char err[DF_CL_ERR_CAPACITY];
  cl_int rc = CL_SUCCESS;
  const char *dmsrc[2] = {"skin_common.clh", "delta_mush.cl"}, *spsrc[1] = {"sparse.cl"};
  if (!dm->k_pack && (rc = dfcl_kernel(rt, dmsrc, 2, "-cl-std=CL1.2", "dm_pack", &dm->k_pack, err, sizeof err)))
    return df_cl_fail_err(s->ctx, rc, "delta mush", err);
  if (!dm->k_spmv && (rc = dfcl_kernel(rt, spsrc, 1, "-cl-std=CL1.2", "csr_spmv3", &dm->k_spmv, err, sizeof err)))
    return df_cl_fail_err(s->ctx, rc, "delta mush", err);
  cl_kernel *k = &dm->k_apply[normals][tangents];
  if (!*k) {
    char opts[160];
    snprintf(opts, sizeof opts, "-cl-std=CL1.2 -DINFLUENCES=%u -DHAS_NORMALS=%d -DHAS_TANGENTS=%d",
             s->csr ? 0u : s->influences, normals, tangents);
    const char *apply_src[2] = {"skin_common.clh", "delta_mush.cl"};
    if ((rc = dfcl_kernel(rt, apply_src, 2, opts, "dm_apply", k, err, sizeof err)))
      return df_cl_fail_err(s->ctx, rc, "delta mush", err);
  }
  return DF_OK;
}

df_status df_skin_run_dm(df_skin *s, const float *mats, int normals, int tangents, const df_skin_output *o, size_t ps,
                         size_t nst, size_t tst) {
  df_skin_dm *dm = s->dm;
  df_status st = kernels(s, dm, normals, tangents);
  if (st) return st;
  /* every launch's event, for the kernel time: LBS, pack, the smoothing, apply */
  const size_t nev = (size_t)dm->iterations + 3;
  cl_event *ev = calloc(nev, sizeof *ev);
  if (!ev) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "delta mush: out of memory");
  if ((st = df_skin_launch(s, VARIANT_LBS, mats, 0, 0, NULL, &ev[0]))) { /* LBS positions into b_out_pos */
    dfcl_event_release(&ev[0]);
    free(ev);
    return st;
  }
  dfcl_runtime *rt = s->ctx->cl;
  cl_int rc = CL_SUCCESS;
  const size_t local = s->ctx->local_size;
  DFCL_ARGS(dm->k_pack, &rc, DFCL_UINT(s->n), DFCL_MEM(s->b_out_pos), DFCL_MEM(dm->b_s[0]));
  dfcl_launch(rt, dm->k_pack, s->n, local, &ev[1], &rc);
  int cur = 0;
  for (uint32_t it = 0; it < dm->iterations && rc == CL_SUCCESS; ++it, cur ^= 1) {
    DFCL_ARGS(dm->k_spmv, &rc, DFCL_UINT(s->n), DFCL_MEM(dm->b_rows), DFCL_MEM(dm->b_cols), DFCL_MEM(dm->b_vals),
              DFCL_MEM(dm->b_s[cur]), DFCL_MEM(dm->b_s[cur ^ 1]));
    dfcl_launch(rt, dm->k_spmv, s->n, local, &ev[2 + it], &rc);
  }
  cl_kernel k = dm->k_apply[normals][tangents];
  dfcl_arg args[20];
  double *q = malloc(sizeof(double) * 4 * s->joint_count);
  if (!q) rc = CL_OUT_OF_HOST_MEMORY;
  else {
    df_ref_dqs_rotations(mats, s->joint_count, q);
    for (size_t i = 0; i < 4 * (size_t)s->joint_count; ++i) dm->rot[i] = (float)q[i];
    free(q);
    dfcl_write(rt, dm->b_rot, 0, 0, (size_t)s->joint_count * 16, dm->rot, &rc);
  }
  unsigned na = 0;
  args[na++] = DFCL_UINT(s->n);
  args[na++] = DFCL_MEM(dm->b_s[cur]);
  args[na++] = DFCL_MEM(dm->b_vfo);
  args[na++] = DFCL_MEM(dm->b_vf);
  args[na++] = DFCL_MEM(dm->b_tris);
  args[na++] = DFCL_MEM(dm->b_first);
  args[na++] = DFCL_MEM(dm->b_deltas);
  dfcl_out out[3];
  df_skin_outs_bind(s, o, normals, tangents, ps, nst, tst, out, &rc);
  args[na++] = DFCL_MEM(out[0].mem); /* LBS was read into b_s[0] already */
  args[na++] = DFCL_MEM(s->b_joints);
  args[na++] = DFCL_MEM(s->b_weights);
  args[na++] = DFCL_MEM(dm->b_rot);
  if (s->csr) args[na++] = DFCL_MEM(s->b_offsets);
  if (normals) args[na++] = DFCL_MEM(dm->b_ln), args[na++] = DFCL_MEM(out[1].mem);
  if (tangents) args[na++] = DFCL_MEM(dm->b_lt), args[na++] = DFCL_MEM(s->b_tan), args[na++] = DFCL_MEM(out[2].mem);
  if (rc == CL_SUCCESS) dfcl_set_args(k, args, na, &rc);
  if (rc == CL_SUCCESS) dfcl_launch(rt, k, s->n, local, &ev[nev - 1], &rc);
  dfcl_outs_finish(rt, out, 3, &rc);
  double ms = 0;
  for (size_t i = 0; i < nev; ++i) {
    if (rc == CL_SUCCESS && ev[i]) ms += dfcl_event_ms(ev[i]);
    dfcl_event_release(&ev[i]);
  }
  free(ev);
  if (rc != CL_SUCCESS) return df_skin_cl_fail(s, rc, "delta mush run (kernels or read-back)");
  s->info.last_kernel_ms = ms; /* the sum of the frame's launches */
  return DF_OK;
}
