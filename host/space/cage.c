/* Cage coordinates (df_cage): the cage checked (2D: one simple polygon in
 * z = 0; 3D: closed, manifold, consistently oriented), the weights once at
 * create (3D mean value coordinates by kernels/cage.cl on OpenCL, the rest
 * by the double reference in ref/cage.c), then per frame x = sum_j w_j c_j
 * by kernels/cage.cl with the weights on the device. */
#include "space/space.h"
#include "ref/cage.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* 3D mean value coordinates' tolerance, in double on the host and the
 * device alike: a point within eps of the cage's extent from a vertex is
 * that vertex, a face whose solid angle is within 2 eps of 2 pi holds the
 * point, |sin| below eps puts it in a face's plane. */
#define CAGE_EPS 1e-9

struct df_cage {
  df_context *ctx;
  int dim;
  df_cage_coords coords;
  size_t n, nc, nf;
  float *rest;    /* n x 3 */
  float *weights; /* n x nc */
  float *stage;   /* 3 x nc: the deformed cage's x, y, z rows */
  cl_mem c_w, c_cage, c_rest, c_out;
  cl_kernel k_apply;
  df_cage_info info;
};

void df_cage_destroy(df_cage *c) {
  if (!c) return;
  cl_mem *b[] = {&c->c_w, &c->c_cage, &c->c_rest, &c->c_out};
  for (int i = 0; i < 4; ++i) dfcl_mem_release(b[i]);
  dfcl_kernel_release(&c->k_apply);
  free(c->rest), free(c->weights), free(c->stage);
  free(c);
}

/* 3D: every edge used by exactly two faces, once in each direction. */
static df_status check_cage3(df_context *ctx, const df_mesh *m) {
  const size_t nf = m->face_count, ne = 3 * nf;
  if (nf < 4)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: a 3D cage needs at least 4 faces (has %zu)", nf);
  uint64_t *e = malloc(sizeof(uint64_t) * ne);
  if (!e) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
  for (size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const uint64_t a = m->face_indices[3 * f + k], b = m->face_indices[3 * f + (k + 1) % 3];
      e[3 * f + k] = a << 32 | b;
    }
  df_status st = DF_OK;
  /* for each directed edge (a, b): no other (a, b), exactly one (b, a) */
  for (size_t i = 0; i < ne && !st; ++i) {
    const uint64_t a = e[i] >> 32, b = e[i] & 0xffffffffu, rev = b << 32 | a;
    if (a == b) {
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: cage face %zu repeats vertex %u", i / 3, (unsigned)a);
      break;
    }
    size_t same = 0, opposite = 0, other = 0;
    for (size_t j = 0; j < ne; ++j) {
      if (j != i && e[j] == e[i]) ++same, other = j;
      if (e[j] == rev) ++opposite;
    }
    if (same)
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_cage_create: cage edge (%u, %u) runs the same way in faces %zu and %zu: inconsistently oriented "
                   "or not manifold",
                   (unsigned)a, (unsigned)b, i / 3, other / 3);
    else if (opposite == 0)
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_cage_create: cage edge (%u, %u) of face %zu has no other face: the cage is not closed",
                   (unsigned)a, (unsigned)b, i / 3);
    else if (opposite > 1)
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: cage edge (%u, %u) has %zu faces: not manifold",
                   (unsigned)a, (unsigned)b, opposite + 1);
  }
  free(e);
  return st;
}

/* 2D: the polygon of face 0 (each mesh vertex once, z = 0, not
 * self-intersecting) into poly (nc x 2); *convex, *area (signed). */
static df_status check_cage2(df_context *ctx, const df_mesh *m, double *poly, int *convex, double *area) {
  const size_t nc = m->vertex_count;
  if (m->face_count != 1 || m->face_offsets[1] != nc)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_cage_create: a 2D cage is one polygon face over all its vertices (%zu faces, %zu vertices)",
                   m->face_count, nc);
  uint8_t *seen = calloc(nc, 1);
  if (!seen) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
  df_status st = DF_OK;
  for (size_t k = 0; k < nc && !st; ++k) {
    const uint32_t v = m->face_indices[k];
    if (seen[v]++)
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: the cage polygon visits vertex %u twice", v);
    if (m->positions[3 * v + 2] != 0)
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: 2D cage vertex %u has z = %g (must be 0)", v,
                   m->positions[3 * v + 2]);
    poly[2 * k] = m->positions[3 * v], poly[2 * k + 1] = m->positions[3 * v + 1];
  }
  free(seen);
  if (st) return st;
  double a = 0;
  int pos = 0, neg = 0;
  for (size_t i = 0; i < nc; ++i) {
    const double *p = poly + 2 * i, *q = poly + 2 * ((i + 1) % nc), *r = poly + 2 * ((i + 2) % nc);
    a += 0.5 * (p[0] * q[1] - p[1] * q[0]);
    const double turn = (q[0] - p[0]) * (r[1] - q[1]) - (q[1] - p[1]) * (r[0] - q[0]);
    pos += turn > 0, neg += turn < 0;
  }
  /* edges that cross (not neighbours): not a simple polygon */
  for (size_t i = 0; i < nc; ++i)
    for (size_t j = i + 2; j < nc; ++j) {
      if (i == 0 && j == nc - 1) continue;
      const double *p = poly + 2 * i, *q = poly + 2 * ((i + 1) % nc), *r = poly + 2 * j, *s = poly + 2 * ((j + 1) % nc);
      const double d1 = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
      const double d2 = (q[0] - p[0]) * (s[1] - p[1]) - (q[1] - p[1]) * (s[0] - p[0]);
      const double d3 = (s[0] - r[0]) * (p[1] - r[1]) - (s[1] - r[1]) * (p[0] - r[0]);
      const double d4 = (s[0] - r[0]) * (q[1] - r[1]) - (s[1] - r[1]) * (q[0] - r[0]);
      if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0)))
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                       "df_cage_create: cage edges %zu and %zu cross: not a simple polygon", i, j);
    }
  if (!(fabs(a) > 0)) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: the cage polygon has no area");
  *convex = !(pos && neg), *area = a;
  return DF_OK;
}

/* Inside or on a convex polygon (signed area `area`): no edge sees x on
 * its outer side beyond rounding. */
static int inside_convex(const double *poly, size_t nc, double area, const double x[2]) {
  for (size_t i = 0; i < nc; ++i) {
    const double *p = poly + 2 * i, *q = poly + 2 * ((i + 1) % nc);
    const double cr = (q[0] - p[0]) * (x[1] - p[1]) - (q[1] - p[1]) * (x[0] - p[0]);
    const double len = hypot(q[0] - p[0], q[1] - p[1]) * hypot(x[0] - p[0], x[1] - p[1]);
    if ((area > 0 ? cr : -cr) < -1e-12 * len) return 0;
  }
  return 1;
}

/* The weights on the host, in double. */
static df_status weights_host(df_cage *c, const df_mesh *m, const double *poly, double area) {
  const size_t nc = c->nc;
  double *w = malloc(sizeof(double) * nc), *cv = malloc(sizeof(double) * 3 * nc);
  if (!w || !cv) {
    free(w), free(cv);
    return df_fail(c->ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
  }
  for (size_t i = 0; i < 3 * nc; ++i) cv[i] = m->positions[i];
  df_status st = DF_OK;
  for (size_t p = 0; p < c->n && !st; ++p) {
    const double x[3] = {c->rest[3 * p], c->rest[3 * p + 1], c->rest[3 * p + 2]};
    int bad = 0;
    if (c->dim == 2) {
      if (c->coords == DF_CAGE_MEAN_VALUE)
        df_ref_cage2_mvc(poly, nc, x, w);
      else if (c->coords == DF_CAGE_BARYCENTRIC)
        df_ref_cage2_barycentric(poly, x, w);
      else if (!inside_convex(poly, nc, area, x))
        st = df_fail(
            c->ctx, DF_ERR_INVALID_ARGUMENT,
            "df_cage_create: point %zu (%g, %g) is outside the cage: %s coordinates are defined inside a convex "
            "cage",
            p, x[0], x[1], c->coords == DF_CAGE_WACHSPRESS ? "Wachspress" : "discrete harmonic");
      else
        bad = df_ref_cage2_family(poly, nc, x, c->coords == DF_CAGE_WACHSPRESS ? 0 : 2, w);
    } else if (c->coords == DF_CAGE_BARYCENTRIC) {
      df_ref_cage3_barycentric(cv, x, w);
    } else {
      bad = df_ref_cage3_mvc(cv, nc, m->face_indices, m->face_count, x, CAGE_EPS, w);
    }
    if (!st && bad) st = df_fail(c->ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: point %zu: the weights sum to 0", p);
    if (st) break;
    /* the polygon's order back to the mesh's vertex numbers */
    for (size_t k = 0; k < nc; ++k) {
      const size_t j = c->dim == 2 ? m->face_indices[k] : k;
      c->weights[p * nc + j] = (float)w[k];
    }
  }
  free(w), free(cv);
  return st;
}

static df_status weights_device(df_cage *c, const df_mesh *m) {
  dfcl_runtime *rt = c->ctx->cl;
  const size_t n = c->n, nc = c->nc, nf = m->face_count;
  float *pts = malloc(16 * n), *cg = malloc(16 * nc);
  uint32_t *tris = malloc(16 * nf);
  df_status st = DF_OK;
  if (!pts || !cg || !tris) {
    st = df_fail(c->ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
    goto done;
  }
  for (size_t p = 0; p < n; ++p)
    for (int k = 0; k < 4; ++k) pts[4 * p + k] = k < 3 ? c->rest[3 * p + k] : 0;
  for (size_t j = 0; j < nc; ++j)
    for (int k = 0; k < 4; ++k) cg[4 * j + k] = k < 3 ? m->positions[3 * j + k] : 0;
  for (size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 4; ++k) tris[4 * f + k] = k < 3 ? m->face_indices[3 * f + k] : 0;
  cl_int rc = CL_SUCCESS;
  cl_mem b_pts = dfcl_buffer(rt, CL_MEM_READ_ONLY, 16 * n, pts, &rc),
         b_cage = dfcl_buffer(rt, CL_MEM_READ_ONLY, 16 * nc, cg, &rc),
         b_tris = dfcl_buffer(rt, CL_MEM_READ_ONLY, 16 * nf, tris, &rc);
  cl_kernel k = NULL;
  char err[DF_CL_ERR_CAPACITY];
  const char *names[1] = {"cage.cl"};
  if (rc != CL_SUCCESS) {
    st = df_cl_fail(c->ctx, rc, "df_cage_create", "clCreateBuffer");
  } else if ((rc = dfcl_kernel(rt, names, 1, "-cl-std=CL1.2", "mvc3_weights", &k, err, sizeof err)) != CL_SUCCESS) {
    st = df_cl_fail_err(c->ctx, rc, "cage", err);
  } else {
    const cl_double eps = CAGE_EPS;
    DFCL_ARGS(k, &rc, DFCL_UINT(n), DFCL_UINT(nc), DFCL_UINT(nf), DFCL_VALUE(eps), DFCL_MEM(b_pts), DFCL_MEM(b_cage),
              DFCL_MEM(b_tris), DFCL_MEM(c->c_w));
    /* an explicit work-group: with the runtime's choice PoCL 3.1 ran out of
     * work-item stack on this kernel's private arrays at 20 000 points (a
     * segfault; docs/perf.md) */
    dfcl_launch(rt, k, n, 64, NULL, &rc);
    dfcl_read(rt, c->c_w, 1, 0, sizeof(float) * n * nc, c->weights, &rc);
    if (rc != CL_SUCCESS) st = df_cl_fail(c->ctx, rc, "df_cage_create", "the mvc3_weights kernel");
  }
  dfcl_kernel_release(&k);
  dfcl_mem_release(&b_pts), dfcl_mem_release(&b_cage), dfcl_mem_release(&b_tris);
  for (size_t p = 0; p < n && !st; ++p)
    for (size_t j = 0; j < nc; ++j)
      if (!isfinite(c->weights[p * nc + j])) {
        st = df_fail(c->ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_cage_create: point %zu: its mean value weights are not finite", p);
        break;
      }
done:
  free(pts), free(cg), free(tris);
  return st;
}

df_status df_cage_create(df_context *ctx, const df_cage_desc *d, df_cage **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: out is NULL");
  *out = NULL;
  if (!ctx || !d || !d->cage) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: NULL argument");
  if (d->dim != 2 && d->dim != 3)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: dim %d (2 or 3)", d->dim);
  if ((unsigned)d->coords > DF_CAGE_DISCRETE_HARMONIC)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: desc.coords: unknown value %d", (int)d->coords);
  if (d->dim == 3 && d->coords != DF_CAGE_MEAN_VALUE && d->coords != DF_CAGE_BARYCENTRIC)
    return df_fail(ctx, DF_ERR_UNSUPPORTED,
                   "df_cage_create: in 3D, mean value or (tetrahedron) barycentric coordinates");
  const df_mesh *m = d->cage;
  df_status st = df_check_mesh(ctx, "df_cage_create: desc.cage", m, d->dim == 3, 1);
  if (st) return st;
  const size_t nc = m->vertex_count, n = d->point_count;
  if (nc < 3 || nc > DF_CAGE_MAX_VERTICES)
    return df_fail(ctx, DF_ERR_LIMIT, "df_cage_create: a cage of %zu vertices (3..%d)", nc, DF_CAGE_MAX_VERTICES);
  if ((st = df_check_index32(ctx, "df_cage_create", "points x cage vertices", n, nc))) return st;
  double *poly = NULL, area = 0;
  int convex = 0;
  if (d->dim == 2) {
    if (!(poly = malloc(sizeof(double) * 2 * nc)))
      return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
    st = check_cage2(ctx, m, poly, &convex, &area);
    if (!st && d->coords == DF_CAGE_BARYCENTRIC && nc != 3)
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_cage_create: barycentric coordinates need a triangle (the cage has %zu vertices)", nc);
    if (!st && !convex && (d->coords == DF_CAGE_WACHSPRESS || d->coords == DF_CAGE_DISCRETE_HARMONIC))
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: %s coordinates need a convex cage",
                   d->coords == DF_CAGE_WACHSPRESS ? "Wachspress" : "discrete harmonic");
  } else {
    st = check_cage3(ctx, m);
    if (!st && d->coords == DF_CAGE_BARYCENTRIC && (nc != 4 || m->face_count != 4))
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_cage_create: barycentric coordinates need a tetrahedron cage (it has %zu vertices)", nc);
  }
  if (st) {
    free(poly);
    return st;
  }
  const void *pp = NULL;
  void *cp = NULL;
  if ((st = df_view_in(ctx, "desc.positions", &d->positions, n, 12, &pp, &cp))) {
    free(poly);
    return st;
  }
  df_cage *c = calloc(1, sizeof *c);
  if (!c) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
    goto views;
  }
  c->ctx = ctx, c->dim = d->dim, c->coords = d->coords, c->n = n, c->nc = nc, c->nf = m->face_count;
  c->rest = malloc(12 * (n ? n : 1)), c->weights = malloc(sizeof(float) * (n ? n : 1) * nc), c->stage = malloc(12 * nc);
  if (!c->rest || !c->weights || !c->stage) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory for %zu x %zu weights", n, nc);
    goto fail;
  }
  memcpy(c->rest, pp, 12 * n);
  for (size_t i = 0; i < 3 * n; ++i)
    if (!isfinite(c->rest[i])) {
      st = df_fail(ctx, DF_ERR_NON_FINITE, "df_cage_create: desc.positions[%zu] is not finite", i / 3);
      goto fail;
    }
  const double t0 = df_now_ms();
  if (ctx->backend == DF_BACKEND_OPENCL && n) {
    cl_int rc = CL_SUCCESS;
    c->c_w = dfcl_buffer(ctx->cl, CL_MEM_READ_WRITE, sizeof(float) * n * nc, NULL, &rc);
    c->c_cage = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, 12 * nc, NULL, &rc);
    c->c_rest = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, 12 * n, c->rest, &rc);
    c->c_out = dfcl_buffer(ctx->cl, CL_MEM_WRITE_ONLY, 12 * n, NULL, &rc);
    char err[DF_CL_ERR_CAPACITY];
    const char *names[1] = {"cage.cl"};
    if (rc == CL_SUCCESS) {
      rc = dfcl_kernel(ctx->cl, names, 1, "-cl-std=CL1.2", "cage_apply", &c->k_apply, err, sizeof err);
      if (rc != CL_SUCCESS) {
        st = df_cl_fail_err(ctx, rc, "cage", err);
        goto fail;
      }
    }
    if (rc != CL_SUCCESS) {
      st = df_cl_fail(ctx, rc, "df_cage_create", "clCreateBuffer");
      goto fail;
    }
  }
  /* the kernel is double: a device without doubles gets the host's weights */
  if (ctx->backend == DF_BACKEND_OPENCL && n && d->dim == 3 && d->coords == DF_CAGE_MEAN_VALUE &&
      dfcl_device_info(ctx->cl)->has_fp64) {
    st = weights_device(c, m);
  } else {
    st = weights_host(c, m, poly, area);
    if (!st && ctx->backend == DF_BACKEND_OPENCL && n) {
      cl_int rc = CL_SUCCESS;
      dfcl_write(ctx->cl, c->c_w, 1, 0, sizeof(float) * n * nc, c->weights, &rc);
      if (rc != CL_SUCCESS) st = df_cl_fail(ctx, rc, "df_cage_create", "uploading the weights");
    }
  }
  if (st) goto fail;
  c->info.weights_ms = df_now_ms() - t0;
  c->info.point_count = n, c->info.cage_vertices = nc, c->info.dim = c->dim, c->info.coords = c->coords;
  c->info.min_weight = n ? INFINITY : 0, c->info.max_weight = n ? -INFINITY : 0;
  for (size_t i = 0; i < n * nc; ++i)
    c->info.min_weight = fmin(c->info.min_weight, c->weights[i]),
    c->info.max_weight = fmax(c->info.max_weight, c->weights[i]);
  *out = c;
  c = NULL;
fail:
  df_cage_destroy(c);
views:
  free(cp), free(poly);
  return st;
}

df_status df_cage_get_info(const df_cage *c, df_cage_info *info) {
  if (!c || !info) return df_fail(c ? c->ctx : NULL, DF_ERR_INVALID_ARGUMENT, "df_cage_get_info: NULL argument");
  *info = c->info;
  return DF_OK;
}

df_status df_cage_weights(const df_cage *c, float *out, size_t count) {
  if (!c || !out) return df_fail(c ? c->ctx : NULL, DF_ERR_INVALID_ARGUMENT, "df_cage_weights: NULL argument");
  if (count < c->n * c->nc)
    return df_fail(c->ctx, DF_ERR_BUFFER_TOO_SMALL, "df_cage_weights: room for %zu floats, %zu needed", count,
                   c->n * c->nc);
  memcpy(out, c->weights, sizeof(float) * c->n * c->nc);
  return DF_OK;
}

/* x = sum_j w_j c_j in double (2D: z kept). */
static void run_reference(const df_cage *c, const float *cg, float *p) {
  for (size_t i = 0; i < c->n; ++i) {
    double x[3] = {0, 0, 0};
    for (size_t j = 0; j < c->nc; ++j)
      for (int k = 0; k < 3; ++k) x[k] += (double)c->weights[i * c->nc + j] * cg[3 * j + (size_t)k];
    for (int k = 0; k < 3; ++k) p[3 * i + (size_t)k] = (float)x[k];
    if (c->dim == 2) p[3 * i + 2] = c->rest[3 * i + 2];
  }
}

static df_status run_packed(df_cage *c, const float *cg, float *p) {
  for (size_t i = 0; i < 3 * c->nc; ++i)
    if (!isfinite(cg[i]))
      return df_fail(c->ctx, DF_ERR_NON_FINITE, "df_cage_run: cage vertex %zu is not finite", i / 3);
  if (c->n == 0) return DF_OK;
  if (c->ctx->backend != DF_BACKEND_OPENCL) {
    run_reference(c, cg, p);
    return DF_OK;
  }
  for (size_t j = 0; j < c->nc; ++j)
    for (size_t k = 0; k < 3; ++k) c->stage[k * c->nc + j] = cg[3 * j + k];
  dfcl_runtime *rt = c->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, c->c_cage, 0, 0, 12 * c->nc, c->stage, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, c->c_out, 12 * c->n);
  DFCL_ARGS(c->k_apply, &rc, DFCL_UINT(c->n), DFCL_UINT(c->nc), DFCL_MEM(c->c_w), DFCL_MEM(c->c_cage),
            DFCL_MEM(c->c_rest), DFCL_UINT(c->dim == 2), DFCL_MEM(c->c_out));
  cl_event ev = NULL;
  dfcl_launch(rt, c->k_apply, c->n, 0, &ev, &rc);
  dfcl_read(rt, c->c_out, 1, 0, 12 * c->n, p, &rc);
  if (rc == CL_SUCCESS && ev) c->info.last_kernel_ms = dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  if (rc != CL_SUCCESS) return df_cl_fail(c->ctx, rc, "df_cage_run", "the cage_apply kernel");
  if (!df_check_mode(c->ctx)) return DF_OK;
  float *ref = malloc(12 * c->n);
  if (!ref) return df_fail(c->ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_run: check mode: out of memory");
  run_reference(c, cg, ref);
  double ext = 1e-30, worst = 0;
  size_t wi = 0;
  for (size_t i = 0; i < 3 * c->nc; ++i) ext = fmax(ext, fabs(cg[i]));
  for (size_t i = 0; i < 3 * c->n; ++i)
    if (!(fabs((double)p[i] - ref[i]) <= worst)) worst = fabs((double)p[i] - ref[i]), wi = i / 3;
  free(ref);
  if (!(worst <= 1e-5 * ext))
    return df_fail(c->ctx, DF_ERR_CHECK_MISMATCH, "check: cage point %zu differs from the reference by %g", wi, worst);
  return DF_OK;
}

df_status df_cage_run(df_cage *c, const df_cage_input *in, const df_cage_output *out) {
  if (!c) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(c->ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_run: %s is NULL", in ? "out" : "in");
  const double t0 = df_now_ms();
  const void *cg;
  void *cc = NULL, *p = NULL, *ps = NULL;
  df_status st = df_view_in(c->ctx, "in.cage_positions", &in->cage_positions, c->nc, 12, &cg, &cc);
  if (!st) st = df_view_out(c->ctx, "out.positions", &out->positions, c->n, 12, &p, &ps);
  if (!st) st = run_packed(c, cg, p);
  df_view_out_done(&out->positions, c->n, 12, ps, !st);
  free(cc);
  c->info.last_run_ms = df_now_ms() - t0;
  return st;
}
