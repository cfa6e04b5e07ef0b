/* Free-form deformation (Sederberg & Parry 1986) over Bernstein and
 * uniform cubic B-spline lattices: local coordinates in double at create,
 * then per frame the control points up and kernels/ffd.cl, or the double
 * reference (ref/ffd.c). */
#include "space/space.h"
#include "ref/ffd.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct df_ffd {
  df_context *ctx;
  df_lattice frame; /* dims, basis, origin, frame; points NULL */
  df_ffd_outside outside;
  size_t n, ncp, ngrid;            /* points; control points; device grid (phantoms included) */
  float *rest_p, *rest_n, *rest_t; /* n x 3, n x 3, n x 4 (NULL when absent) */
  float *stu4, *m4, *q4;           /* n x 4: (s, t, u, move), sign(det F) F^T n, (F^-1 t, w) */
  float *grid;                     /* ngrid x 4 staging */
  cl_mem c_stu, c_grid, c_rest_p, c_out_p, c_m, c_rest_n, c_out_n, c_q, c_rest_t, c_out_t;
  cl_kernel k[4]; /* by (normals, tangents) asked: 0 positions, 1 +n, 2 +t, 3 both */
  int lanes;      /* ffd_eval_lanes: 8 points per work-item (Bernstein on CPU devices), else 0 */
  df_ffd_info info;
};

void df_ffd_destroy(df_ffd *f) {
  if (!f) return;
  cl_mem *b[] = {&f->c_stu,    &f->c_grid,  &f->c_rest_p, &f->c_out_p,  &f->c_m,
                 &f->c_rest_n, &f->c_out_n, &f->c_q,      &f->c_rest_t, &f->c_out_t};
  for (size_t i = 0; i < sizeof b / sizeof b[0]; ++i) dfcl_mem_release(b[i]);
  for (int i = 0; i < 4; ++i) dfcl_kernel_release(&f->k[i]);
  free(f->rest_p), free(f->rest_n), free(f->rest_t), free(f->stu4), free(f->m4), free(f->q4), free(f->grid);
  free(f);
}

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void cross3(const double *a, const double *b, double *o) {
  o[0] = a[1] * b[2] - a[2] * b[1], o[1] = a[2] * b[0] - a[0] * b[2], o[2] = a[0] * b[1] - a[1] * b[0];
}

/* What the kernel needs per point, from the rest data, in double. */
static size_t precompute(df_ffd *f) {
  const double(*F)[3] = f->frame.frame;
  double rows[3][3]; /* rows of F^-1 times det F */
  cross3(F[1], F[2], rows[0]), cross3(F[2], F[0], rows[1]), cross3(F[0], F[1], rows[2]);
  const double det = dot3(F[0], rows[0]), sgn = det < 0 ? -1 : 1;
  size_t outside = 0;
  for (size_t v = 0; v < f->n; ++v) {
    const double x[3] = {f->rest_p[3 * v], f->rest_p[3 * v + 1], f->rest_p[3 * v + 2]};
    double stu[3];
    df_ref_ffd_local(f->frame.origin, F, x, stu);
    int out = 0;
    for (int a = 0; a < 3; ++a) out |= !(stu[a] >= -1e-9 && stu[a] <= 1 + 1e-9);
    outside += (size_t)out;
    float *c = f->stu4 + 4 * v;
    c[0] = (float)stu[0], c[1] = (float)stu[1], c[2] = (float)stu[2];
    c[3] = out && f->outside == DF_FFD_OUTSIDE_KEEP ? 0.0f : 1.0f;
    if (f->rest_n) {
      const double n[3] = {f->rest_n[3 * v], f->rest_n[3 * v + 1], f->rest_n[3 * v + 2]};
      float *m = f->m4 + 4 * v;
      for (int a = 0; a < 3; ++a) m[a] = (float)(sgn * dot3(F[a], n));
      m[3] = 0;
    }
    if (f->rest_t) {
      const double t[3] = {f->rest_t[4 * v], f->rest_t[4 * v + 1], f->rest_t[4 * v + 2]};
      float *q = f->q4 + 4 * v;
      for (int a = 0; a < 3; ++a) q[a] = (float)(dot3(rows[a], t) / det);
      q[3] = f->rest_t[4 * v + 3];
    }
  }
  return outside;
}

/* Builds the four variants' kernels (positions; + normals; + tangents; both)
 * that the rest data allows. */
static df_status build_kernels(df_ffd *f) {
  const uint32_t *d = f->frame.dims;
  const int bs = f->frame.basis == DF_FFD_BSPLINE;
  /* PoCL runs one point per work-item as scalar code: CPU devices take 8
   * points per work-item in float8 lanes (Bernstein only: B-spline taps
   * differ per point). float16 lanes ran 1.5-2x faster but PoCL 3.1 wrote
   * garbage past the first 24 points (docs/perf.md).
   * DF_FFD_KERNEL=lanes|point overrides. */
  f->lanes = !bs && df_use_cpu_kernel(f->ctx, DF_SHAPE_FFD, "point") ? 8 : 0;
  uint32_t taps = 4;
  if (!bs) taps = (d[0] > d[1] ? (d[0] > d[2] ? d[0] : d[2]) : (d[1] > d[2] ? d[1] : d[2])) + 1;
  for (int v = 0; v < 4; ++v) {
    const int nrm = v & 1, tan = (v & 2) != 0;
    if ((nrm && !f->rest_n) || (tan && !f->rest_t)) continue;
    char opts[192], err[DF_CL_ERR_CAPACITY];
    snprintf(opts, sizeof opts, "-cl-std=CL1.2 -DDF_TAPS=%u%s -DDL=%u -DDM=%u -DDN=%u%s%s%s", taps,
             bs ? " -DBSPLINE" : "", d[0], d[1], d[2], nrm || tan ? " -DJACOBIAN" : "", nrm ? " -DNORMALS" : "",
             tan ? " -DTANGENTS" : "");
    const char *names[1] = {"ffd.cl"};
    cl_int rc = dfcl_kernel(f->ctx->cl, names, 1, opts, f->lanes ? "ffd_eval_lanes" : "ffd_eval", &f->k[v], err, sizeof err);
    if (rc != CL_SUCCESS) return df_cl_fail_err(f->ctx, rc, "ffd", err);
  }
  return DF_OK;
}

static df_status upload(df_ffd *f) {
  dfcl_runtime *rt = f->ctx->cl;
  const cl_mem_flags ro = CL_MEM_READ_ONLY, wo = CL_MEM_WRITE_ONLY;
  const size_t n = f->n;
  cl_int rc = CL_SUCCESS;
  f->c_stu = dfcl_buffer(rt, ro, 16 * n, f->stu4, &rc);
  f->c_grid = dfcl_buffer(rt, ro, 16 * f->ngrid, NULL, &rc);
  f->c_rest_p = dfcl_buffer(rt, ro, 12 * n, f->rest_p, &rc);
  f->c_out_p = dfcl_buffer(rt, wo, 12 * n, NULL, &rc);
  if (f->rest_n) {
    f->c_m = dfcl_buffer(rt, ro, 16 * n, f->m4, &rc);
    f->c_rest_n = dfcl_buffer(rt, ro, 12 * n, f->rest_n, &rc);
    f->c_out_n = dfcl_buffer(rt, wo, 12 * n, NULL, &rc);
  }
  if (f->rest_t) {
    f->c_q = dfcl_buffer(rt, ro, 16 * n, f->q4, &rc);
    f->c_rest_t = dfcl_buffer(rt, ro, 16 * n, f->rest_t, &rc);
    f->c_out_t = dfcl_buffer(rt, wo, 16 * n, NULL, &rc);
  }
  if (rc != CL_SUCCESS) return df_cl_fail(f->ctx, rc, "df_ffd_create", "clCreateBuffer");
  return build_kernels(f);
}

df_status df_ffd_create(df_context *ctx, const df_ffd_desc *d, df_ffd **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_ffd_create: out is NULL");
  *out = NULL;
  if (!ctx || !d || !d->lattice) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_ffd_create: NULL argument");
  if (d->outside != DF_FFD_OUTSIDE_KEEP && d->outside != DF_FFD_OUTSIDE_EXTEND)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_ffd_create: desc.outside: unknown value %d", (int)d->outside);
  const df_lattice shape = *d->lattice;
  df_status st = df_lattice_check_shape(ctx, "df_ffd_create: desc.lattice", &shape);
  if (st) return st;
  const size_t ncp = df_lattice_point_count(shape.dims, shape.basis);
  size_t ngrid = 1;
  for (int a = 0; a < 3; ++a) ngrid *= (size_t)shape.dims[a] + (shape.basis == DF_FFD_BSPLINE ? 3 : 1);
  const size_t n = d->point_count;
  if ((st = df_check_index32(ctx, "df_ffd_create", "points", n, 4))) return st;
  const void *pp = NULL, *pn = NULL, *pt = NULL;
  void *cp = NULL, *cn = NULL, *ct = NULL;
  if ((st = df_view_in(ctx, "desc.positions", &d->positions, n, 12, &pp, &cp))) return st;
  if (d->normals.data && (st = df_view_in(ctx, "desc.normals", &d->normals, n, 12, &pn, &cn))) goto views;
  if (d->tangents.data && (st = df_view_in(ctx, "desc.tangents", &d->tangents, n, 16, &pt, &ct))) goto views;
  {
    const float *arrays[3] = {pp, pn, pt};
    const size_t width[3] = {3, 3, 4};
    static const char *names[3] = {"positions", "normals", "tangents"};
    for (int a = 0; a < 3 && !st; ++a)
      for (size_t i = 0; arrays[a] && i < width[a] * n; ++i)
        if (!isfinite(arrays[a][i])) {
          st = df_fail(ctx, DF_ERR_NON_FINITE, "df_ffd_create: desc.%s[%zu] is not finite", names[a], i / width[a]);
          break;
        }
  }
  if (st) goto views;
  df_ffd *f = calloc(1, sizeof *f);
  if (!f) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_ffd_create: out of memory");
    goto views;
  }
  f->ctx = ctx, f->frame = shape, f->frame.points = NULL, f->outside = d->outside, f->n = n, f->ncp = ncp,
  f->ngrid = ngrid;
  const size_t n1 = n ? n : 1;
  f->rest_p = malloc(12 * n1), f->stu4 = malloc(16 * n1), f->grid = calloc(ngrid, 16);
  if (pn) f->rest_n = malloc(12 * n1), f->m4 = malloc(16 * n1);
  if (pt) f->rest_t = malloc(16 * n1), f->q4 = malloc(16 * n1);
  if (!f->rest_p || !f->stu4 || !f->grid || (pn && (!f->rest_n || !f->m4)) || (pt && (!f->rest_t || !f->q4))) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_ffd_create: out of memory for %zu points", n);
    goto fail;
  }
  memcpy(f->rest_p, pp, 12 * n);
  if (pn) memcpy(f->rest_n, pn, 12 * n);
  if (pt) memcpy(f->rest_t, pt, 16 * n);
  f->info.point_count = n, f->info.control_points = ncp, f->info.basis = shape.basis, f->info.outside = d->outside;
  memcpy(f->info.dims, shape.dims, sizeof f->info.dims);
  f->info.outside_count = precompute(f);
  if (ctx->backend == DF_BACKEND_OPENCL && n && (st = upload(f))) goto fail;
  *out = f;
  f = NULL;
fail:
  df_ffd_destroy(f);
views:
  free(cp), free(cn), free(ct);
  return st;
}

df_status df_ffd_get_info(const df_ffd *f, df_ffd_info *info) {
  if (!f || !info) return df_fail(f ? f->ctx : NULL, DF_ERR_INVALID_ARGUMENT, "df_ffd_get_info: NULL argument");
  *info = f->info;
  return DF_OK;
}

/* The device grid: the control points as float4, for B-splines inside one
 * phantom layer per side, extrapolated along each axis in turn (corners
 * from edges from faces), exactly as ref/ffd.c's control(). */
static void stage_grid(df_ffd *f, const float *cp) {
  const uint32_t *d = f->frame.dims;
  const int bs = f->frame.basis == DF_FFD_BSPLINE, g = bs ? 1 : 0;
  const size_t G[3] = {(size_t)d[0] + 1 + 2 * g, (size_t)d[1] + 1 + 2 * g, (size_t)d[2] + 1 + 2 * g};
#define GRID(i, j, k) (f->grid + 4 * (((size_t)(i)*G[1] + (size_t)(j)) * G[2] + (size_t)(k)))
  for (uint32_t i = 0; i <= d[0]; ++i)
    for (uint32_t j = 0; j <= d[1]; ++j)
      for (uint32_t k = 0; k <= d[2]; ++k) {
        const float *p = cp + 3 * (((size_t)i * (d[1] + 1) + j) * (d[2] + 1) + k);
        float *o = GRID(i + g, j + g, k + g);
        o[0] = p[0], o[1] = p[1], o[2] = p[2], o[3] = 0;
      }
  if (!bs) return;
  /* along s over the inner (j, k), then t over every i, then u over every (i, j) */
  for (size_t j = 1; j + 1 < G[1]; ++j)
    for (size_t k = 1; k + 1 < G[2]; ++k)
      for (int c = 0; c < 3; ++c) {
        GRID(0, j, k)[c] = 2 * GRID(1, j, k)[c] - GRID(2, j, k)[c];
        GRID(G[0] - 1, j, k)[c] = 2 * GRID(G[0] - 2, j, k)[c] - GRID(G[0] - 3, j, k)[c];
      }
  for (size_t i = 0; i < G[0]; ++i)
    for (size_t k = 1; k + 1 < G[2]; ++k)
      for (int c = 0; c < 3; ++c) {
        GRID(i, 0, k)[c] = 2 * GRID(i, 1, k)[c] - GRID(i, 2, k)[c];
        GRID(i, G[1] - 1, k)[c] = 2 * GRID(i, G[1] - 2, k)[c] - GRID(i, G[1] - 3, k)[c];
      }
  for (size_t i = 0; i < G[0]; ++i)
    for (size_t j = 0; j < G[1]; ++j)
      for (int c = 0; c < 3; ++c) {
        GRID(i, j, 0)[c] = 2 * GRID(i, j, 1)[c] - GRID(i, j, 2)[c];
        GRID(i, j, G[2] - 1)[c] = 2 * GRID(i, j, G[2] - 2)[c] - GRID(i, j, G[2] - 3)[c];
      }
#undef GRID
}

static void run_reference(const df_ffd *f, const float *cp, float *p, float *n, float *t) {
  const int bs = f->frame.basis == DF_FFD_BSPLINE, keep = f->outside == DF_FFD_OUTSIDE_KEEP;
  for (size_t v = 0; v < f->n; ++v) {
    df_ref_ffd_point(f->frame.dims, bs, f->frame.origin, f->frame.frame, cp, keep, f->rest_p + 3 * v,
                     f->rest_n ? f->rest_n + 3 * v : NULL, f->rest_t ? f->rest_t + 4 * v : NULL, p + 3 * v,
                     n ? n + 3 * v : NULL, t ? t + 4 * v : NULL);
  }
}

static df_status run_device(df_ffd *f, const float *cp, float *p, float *n, float *t) {
  dfcl_runtime *rt = f->ctx->cl;
  const int v = (n ? 1 : 0) | (t ? 2 : 0);
  cl_kernel k = f->k[v];
  stage_grid(f, cp);
  const cl_uint segs[4] = {f->frame.dims[0], f->frame.dims[1], f->frame.dims[2], 0};
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, f->c_grid, 0, 0, 16 * f->ngrid, f->grid, &rc);
  dfcl_out out[3] = {{.dev = f->c_out_p, .dst = p, .elem = 12, .rows = f->n, .stride = 12},
                     {.dev = f->c_out_n, .dst = n, .elem = 12, .rows = f->n, .stride = 12},
                     {.dev = f->c_out_t, .dst = t, .elem = 16, .rows = f->n, .stride = 16}};
  dfcl_outs_bind(rt, out, 3, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, out[0].mem, 12 * f->n);
  if (rc == CL_SUCCESS && n) rc = dfcl_poison(rt, out[1].mem, 12 * f->n);
  if (rc == CL_SUCCESS && t) rc = dfcl_poison(rt, out[2].mem, 16 * f->n);
  dfcl_arg args[12] = {DFCL_UINT(f->n),     DFCL_VALUE(segs),      DFCL_MEM(f->c_stu),
                       DFCL_MEM(f->c_grid), DFCL_MEM(f->c_rest_p), DFCL_MEM(out[0].mem)};
  unsigned na = 6;
  if (n) args[na++] = DFCL_MEM(f->c_m), args[na++] = DFCL_MEM(f->c_rest_n), args[na++] = DFCL_MEM(out[1].mem);
  if (t) args[na++] = DFCL_MEM(f->c_q), args[na++] = DFCL_MEM(f->c_rest_t), args[na++] = DFCL_MEM(out[2].mem);
  dfcl_set_args(k, args, na, &rc);
  cl_event ev = NULL;
  dfcl_launch(rt, k, f->lanes ? (f->n + (size_t)f->lanes - 1) / (size_t)f->lanes : f->n, 0, &ev, &rc);
  dfcl_outs_finish(rt, out, 3, &rc);
  if (rc == CL_SUCCESS && ev) f->info.last_kernel_ms = dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  if (rc != CL_SUCCESS) return df_cl_fail(f->ctx, rc, "df_ffd_run", "the ffd kernel");
  return DF_OK;
}

/* Check mode: the kernel's outputs against the reference, positions to
 * 1e-5 of the control points' extent, normals and tangents to 1e-3. */
static df_status check(df_ffd *f, const float *cp, const float *p, const float *n, const float *t) {
  float *rp = malloc(12 * f->n), *rn = n ? malloc(12 * f->n) : NULL, *rtn = t ? malloc(16 * f->n) : NULL;
  df_status st = DF_OK;
  if (!rp || (n && !rn) || (t && !rtn)) {
    st = df_fail(f->ctx, DF_ERR_OUT_OF_MEMORY, "df_ffd_run: check mode: out of memory");
    goto done;
  }
  run_reference(f, cp, rp, rn, rtn);
  double ext = 0, worst = 0, worst_dir = 0;
  size_t wi = 0;
  for (size_t i = 0; i < 3 * f->ncp; ++i) ext = fmax(ext, fabs(cp[i]));
  for (size_t i = 0; i < 3 * f->n; ++i) {
    ext = fmax(ext, fabs(f->rest_p[i]));
    const double e = fabs((double)p[i] - rp[i]);
    if (!(e <= worst)) worst = e, wi = i / 3;
    if (n && !(fabs((double)n[i] - rn[i]) <= worst_dir)) worst_dir = fabs((double)n[i] - rn[i]);
  }
  for (size_t i = 0; t && i < 4 * f->n; ++i)
    if (!(fabs((double)t[i] - rtn[i]) <= worst_dir)) worst_dir = fabs((double)t[i] - rtn[i]);
  f->info.last_check_error = worst;
  if (!(worst <= 1e-5 * fmax(ext, 1e-30)))
    st = df_fail(f->ctx, DF_ERR_CHECK_MISMATCH, "check: ffd point %zu differs from the reference by %g (extent %g)", wi,
                 worst, ext);
  else if (!(worst_dir <= 1e-3))
    st = df_fail(f->ctx, DF_ERR_CHECK_MISMATCH, "check: an ffd normal or tangent differs from the reference by %g",
                 worst_dir);
done:
  free(rp), free(rn), free(rtn);
  return st;
}

static df_status run_packed(df_ffd *f, const float *cp, float *p, float *n, float *t) {
  for (size_t i = 0; i < 3 * f->ncp; ++i)
    if (!isfinite(cp[i]))
      return df_fail(f->ctx, DF_ERR_NON_FINITE, "df_ffd_run: control point %zu is not finite", i / 3);
  if (f->n == 0) return DF_OK;
  if (f->ctx->backend != DF_BACKEND_OPENCL) {
    run_reference(f, cp, p, n, t);
    return DF_OK;
  }
  df_status st = run_device(f, cp, p, n, t);
  if (!st && df_check_mode(f->ctx)) st = check(f, cp, p, n, t);
  return st;
}

/* Huge control points, or points extended far past the lattice, can
 * overflow float: named, never returned as a success. */
static df_status check_finite(df_ffd *f, const float *p) {
  for (size_t i = 0; i < 3 * f->n; ++i)
    if (!isfinite(p[i]))
      return df_fail(f->ctx, DF_ERR_NON_FINITE,
                     "df_ffd_run: point %zu deformed to a non-finite position (the control points, or the polynomials "
                     "extended that far past the lattice, overflow float)",
                     i / 3);
  return DF_OK;
}

df_status df_ffd_run(df_ffd *f, const df_ffd_input *in, const df_ffd_output *out) {
  if (!f) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(f->ctx, DF_ERR_INVALID_ARGUMENT, "df_ffd_run: %s is NULL", in ? "out" : "in");
  if ((out->normals.data && !f->rest_n) || (out->tangents.data && !f->rest_t))
    return df_fail(f->ctx, DF_ERR_INVALID_ARGUMENT, "df_ffd_run: out.%s asked for, but desc had none",
                   out->normals.data && !f->rest_n ? "normals" : "tangents");
  const double t0 = df_now_ms();
  const void *cp;
  void *cc = NULL, *p = NULL, *ps = NULL, *n = NULL, *ns = NULL, *t = NULL, *ts = NULL;
  df_status st = df_view_in(f->ctx, "in.control_points", &in->control_points, f->ncp, 12, &cp, &cc);
  if (!st) st = df_view_out(f->ctx, "out.positions", &out->positions, f->n, 12, &p, &ps);
  if (!st && out->normals.data) st = df_view_out(f->ctx, "out.normals", &out->normals, f->n, 12, &n, &ns);
  if (!st && out->tangents.data) st = df_view_out(f->ctx, "out.tangents", &out->tangents, f->n, 16, &t, &ts);
  if (!st) st = run_packed(f, cp, p, n, t);
  if (!st) st = check_finite(f, p);
  df_view_out_done(&out->positions, f->n, 12, ps, !st);
  if (out->normals.data) df_view_out_done(&out->normals, f->n, 12, ns, !st);
  if (out->tangents.data) df_view_out_done(&out->tangents, f->n, 16, ts, !st);
  free(cc);
  f->info.last_run_ms = df_now_ms() - t0;
  return st;
}
