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
  size_t ncol;      /* weights per point: nc, or nc + nf for Green coordinates (vertices, then face normals) */
  float *rest;      /* n x 3 */
  float *weights;   /* n x ncol */
  float *aug;       /* ncol x 3: the deformed cage, then (Green) each face's stretch s_t times its unit normal */
  float *stage;     /* 3 x ncol: aug as x, y, z rows for the device */
  float *rest_cage; /* Green: nc x 3, the rest cage (the stretch factors) */
  uint32_t K;       /* max_influences (0: dense) */
  uint32_t *tris;   /* Green: nf x 3 */
  cl_mem c_w, c_cage, c_rest, c_out, c_idx, c_val; /* c_idx, c_val: n x K when truncated */
  cl_kernel k_apply;
  df_cage_info info;
};

void df_cage_destroy(df_cage *c) {
  if (!c) return;
  cl_mem *b[] = {&c->c_w, &c->c_cage, &c->c_rest, &c->c_out, &c->c_idx, &c->c_val};
  for (int i = 0; i < 6; ++i) dfcl_mem_release(b[i]);
  dfcl_kernel_release(&c->k_apply);
  free(c->rest), free(c->weights), free(c->aug), free(c->stage), free(c->rest_cage), free(c->tris);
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

/* 2D mean value, Wachspress and discrete harmonic weights by
 * kernels/cage.cl's cage2_weights (double), after the host's check that
 * every point is inside a convex cage where the method needs it; the rows
 * come back in the polygon's order and are put in the mesh's. */
static df_status weights_device2(df_cage *c, const df_mesh *m, const double *poly, double area) {
  dfcl_runtime *rt = c->ctx->cl;
  const size_t n = c->n, nc = c->nc;
  const int P = c->coords == DF_CAGE_MEAN_VALUE ? -1 : c->coords == DF_CAGE_WACHSPRESS ? 0 : 2;
  for (size_t p = 0; P >= 0 && p < n; ++p) {
    const double x[2] = {c->rest[3 * p], c->rest[3 * p + 1]};
    if (!inside_convex(poly, nc, area, x))
      return df_fail(c->ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_cage_create: point %zu (%g, %g) is outside the cage: %s coordinates are defined inside a "
                     "convex cage",
                     p, x[0], x[1], P == 0 ? "Wachspress" : "discrete harmonic");
  }
  float *pts = malloc(16 * n), *tmp = malloc(sizeof(float) * n * nc);
  double *sums = malloc(sizeof(double) * n);
  df_status st = DF_OK;
  if (!pts || !tmp || !sums) {
    st = df_fail(c->ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
    goto done;
  }
  for (size_t p = 0; p < n; ++p)
    for (int k = 0; k < 4; ++k) pts[4 * p + k] = k < 3 ? c->rest[3 * p + k] : 0;
  cl_int rc = CL_SUCCESS;
  cl_mem b_pts = dfcl_buffer(rt, CL_MEM_READ_ONLY, 16 * n, pts, &rc),
         b_poly = dfcl_buffer(rt, CL_MEM_READ_ONLY, 16 * nc, (void *)poly, &rc),
         b_sum = dfcl_buffer(rt, CL_MEM_WRITE_ONLY, sizeof(double) * n, NULL, &rc);
  cl_kernel k = NULL;
  char err[DF_CL_ERR_CAPACITY];
  const char *names[1] = {"cage.cl"};
  if (rc != CL_SUCCESS) {
    st = df_cl_fail(c->ctx, rc, "df_cage_create", "clCreateBuffer");
  } else if ((rc = dfcl_kernel(rt, names, 1, "-cl-std=CL1.2", "cage2_weights", &k, err, sizeof err)) != CL_SUCCESS) {
    st = df_cl_fail_err(c->ctx, rc, "cage", err);
  } else {
    DFCL_ARGS(k, &rc, DFCL_UINT(n), DFCL_UINT(nc), DFCL_INT(P), DFCL_MEM(b_pts), DFCL_MEM(b_poly), DFCL_MEM(c->c_w),
              DFCL_MEM(b_sum));
    dfcl_launch(rt, k, n, 64, NULL, &rc);
    dfcl_read(rt, c->c_w, 1, 0, sizeof(float) * n * nc, tmp, &rc);
    dfcl_read(rt, b_sum, 1, 0, sizeof(double) * n, sums, &rc);
    if (rc != CL_SUCCESS) st = df_cl_fail(c->ctx, rc, "df_cage_create", "cage2_weights");
  }
  dfcl_kernel_release(&k);
  dfcl_mem_release(&b_pts), dfcl_mem_release(&b_poly), dfcl_mem_release(&b_sum);
  for (size_t p = 0; p < n && !st; ++p)
    if (!(fabs(sums[p]) > 0) || !isfinite(sums[p]))
      st = df_fail(c->ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: point %zu: the weights sum to 0", p);
  if (st) goto done;
  int identity = 1;
  for (size_t k2 = 0; k2 < nc; ++k2) identity &= m->face_indices[k2] == k2;
  for (size_t p = 0; p < n; ++p)
    for (size_t k2 = 0; k2 < nc; ++k2) c->weights[p * nc + m->face_indices[k2]] = tmp[p * nc + k2];
  if (!identity) { /* the device's rows in the mesh's order too */
    dfcl_write(rt, c->c_w, 1, 0, sizeof(float) * n * nc, c->weights, &rc);
    if (rc != CL_SUCCESS) st = df_cl_fail(c->ctx, rc, "df_cage_create", "uploading the weights");
  }
done:
  free(pts), free(tmp), free(sums);
  return st;
}

/* Green coordinates are built for interior points: each point's winding
 * number must pass 1/2. */
static df_status green_inside(df_cage *c, const df_mesh *m) {
  double *cv = malloc(sizeof(double) * 3 * c->nc);
  if (!cv) return df_fail(c->ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
  for (size_t i = 0; i < 3 * c->nc; ++i) cv[i] = m->positions[i];
  df_status st = DF_OK;
  for (size_t p = 0; p < c->n && !st; ++p) {
    const double x[3] = {c->rest[3 * p], c->rest[3 * p + 1], c->rest[3 * p + 2]};
    if (!(df_ref_cage3_winding(cv, m->face_indices, m->face_count, x) > 0.5))
      st = df_fail(c->ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_cage_create: point %zu (%g, %g, %g) is not inside the cage: Green coordinates are built for "
                   "interior points (the exterior extension is not)",
                   p, x[0], x[1], x[2]);
  }
  free(cv);
  return st;
}

/* The weights on the host, in double. */
static df_status weights_host(df_cage *c, const df_mesh *m, const double *poly, double area) {
  const size_t nc = c->nc;
  double *w = malloc(sizeof(double) * c->ncol), *cv = malloc(sizeof(double) * 3 * nc);
  if (!w || !cv) {
    free(w), free(cv);
    return df_fail(c->ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
  }
  for (size_t i = 0; i < 3 * nc; ++i) cv[i] = m->positions[i];
  df_status st = c->coords == DF_CAGE_GREEN ? green_inside(c, m) : DF_OK;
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
    } else if (c->coords == DF_CAGE_GREEN) {
      df_ref_cage3_green(cv, nc, m->face_indices, m->face_count, x, w, w + nc);
    } else {
      bad = df_ref_cage3_mvc(cv, nc, m->face_indices, m->face_count, x, CAGE_EPS, w);
    }
    if (!st && bad) st = df_fail(c->ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: point %zu: the weights sum to 0", p);
    if (st) break;
    /* the polygon's order back to the mesh's vertex numbers */
    for (size_t k = 0; k < c->ncol; ++k) {
      const size_t j = c->dim == 2 ? m->face_indices[k] : k;
      c->weights[p * c->ncol + j] = (float)w[k];
    }
  }
  free(w), free(cv);
  return st;
}

/* The weights by `kernel` (mvc3_weights or green3_weights): rows of
 * c->ncol floats. */
static df_status weights_device(df_cage *c, const df_mesh *m, const char *kernel) {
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
  } else if ((rc = dfcl_kernel(rt, names, 1, "-cl-std=CL1.2", kernel, &k, err, sizeof err)) != CL_SUCCESS) {
    st = df_cl_fail_err(c->ctx, rc, "cage", err);
  } else {
    const cl_double eps = CAGE_EPS;
    DFCL_ARGS(k, &rc, DFCL_UINT(n), DFCL_UINT(nc), DFCL_UINT(nf), DFCL_VALUE(eps), DFCL_MEM(b_pts), DFCL_MEM(b_cage),
              DFCL_MEM(b_tris), DFCL_MEM(c->c_w));
    /* an explicit work-group: with the runtime's choice PoCL 3.1 ran out of
     * work-item stack on this kernel's private arrays at 20 000 points (a
     * segfault; docs/perf.md) */
    dfcl_launch(rt, k, n, 64, NULL, &rc);
    dfcl_read(rt, c->c_w, 1, 0, sizeof(float) * n * c->ncol, c->weights, &rc);
    if (rc != CL_SUCCESS) st = df_cl_fail(c->ctx, rc, "df_cage_create", kernel);
  }
  dfcl_kernel_release(&k);
  dfcl_mem_release(&b_pts), dfcl_mem_release(&b_cage), dfcl_mem_release(&b_tris);
  for (size_t p = 0; p < n && !st; ++p)
    for (size_t j = 0; j < c->ncol; ++j)
      if (!isfinite(c->weights[p * c->ncol + j])) {
        st = df_fail(c->ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: point %zu: its %s weights are not finite", p,
                     c->coords == DF_CAGE_GREEN ? "Green" : "mean value");
        break;
      }
done:
  free(pts), free(cg), free(tris);
  return st;
}

/* Keeps each point's K largest |w| (ties: the lower column), renormalised
 * to sum 1; the dropped ones become 0 in the dense rows. The indices and
 * values in idx / val (n x K, padded with index 0 and weight 0). Returns
 * the largest distance of a rest point from its reproduction by the kept
 * weights and the rest cage. */
static double truncate_weights(df_cage *c, const float *cage_pos, uint32_t *idx, float *val) {
  const size_t K = c->K, nc = c->ncol;
  double worst = 0;
  for (size_t p = 0; p < c->n; ++p) {
    float *row = c->weights + p * nc;
    uint32_t *ri = idx + p * K;
    float *rv = val + p * K;
    size_t kept = 0;
    for (size_t k = 0; k < K; ++k) ri[k] = 0, rv[k] = 0;
    for (size_t j = 0; j < nc; ++j) { /* insertion into the K largest |w| */
      const float a = fabsf(row[j]);
      if (a == 0 || (kept == K && !(a > fabsf(rv[K - 1])))) continue;
      size_t at = kept < K ? kept++ : K - 1;
      while (at > 0 && a > fabsf(rv[at - 1])) ri[at] = ri[at - 1], rv[at] = rv[at - 1], --at;
      ri[at] = (uint32_t)j, rv[at] = row[j];
    }
    double sum = 0;
    for (size_t k = 0; k < kept; ++k) sum += rv[k];
    memset(row, 0, sizeof(float) * nc);
    double x[3] = {0, 0, 0};
    for (size_t k = 0; k < kept; ++k) {
      rv[k] = (float)(rv[k] / sum), row[ri[k]] = rv[k];
      for (int a = 0; a < 3; ++a) x[a] += (double)rv[k] * cage_pos[3 * (size_t)ri[k] + (size_t)a];
    }
    double e = 0;
    for (int a = 0; a < c->dim; ++a) e += (x[a] - c->rest[3 * p + (size_t)a]) * (x[a] - c->rest[3 * p + (size_t)a]);
    worst = fmax(worst, sqrt(e));
  }
  return worst;
}

df_status df_cage_create(df_context *ctx, const df_cage_desc *d, df_cage **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: out is NULL");
  *out = NULL;
  if (!ctx || !d || !d->cage) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: NULL argument");
  if (d->dim != 2 && d->dim != 3)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: dim %d (2 or 3)", d->dim);
  if ((unsigned)d->coords > DF_CAGE_HARMONIC)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cage_create: desc.coords: unknown value %d", (int)d->coords);
  if (d->dim == 3 && (d->coords == DF_CAGE_WACHSPRESS || d->coords == DF_CAGE_DISCRETE_HARMONIC))
    return df_fail(ctx, DF_ERR_UNSUPPORTED,
                   "df_cage_create: in 3D, mean value, Green or (tetrahedron) barycentric coordinates");
  if (d->max_influences && d->coords == DF_CAGE_GREEN)
    return df_fail(ctx, DF_ERR_UNSUPPORTED, "df_cage_create: max_influences: Green coordinates are not truncated");
  if (d->dim == 2 && (d->coords == DF_CAGE_GREEN || d->coords == DF_CAGE_HARMONIC))
    return df_fail(ctx, DF_ERR_UNSUPPORTED, "df_cage_create: %s coordinates are built for 3D cages",
                   d->coords == DF_CAGE_GREEN ? "Green" : "harmonic");
  if (d->grid > DF_CAGE_MAX_GRID)
    return df_fail(ctx, DF_ERR_LIMIT, "df_cage_create: grid %u (at most %d)", d->grid, DF_CAGE_MAX_GRID);
  const df_mesh *m = d->cage;
  df_status st = df_check_mesh(ctx, "df_cage_create: desc.cage", m, d->dim == 3, 1);
  if (st) return st;
  const size_t nc = m->vertex_count, n = d->point_count;
  if (nc < 3 || nc > DF_CAGE_MAX_VERTICES)
    return df_fail(ctx, DF_ERR_LIMIT, "df_cage_create: a cage of %zu vertices (3..%d)", nc, DF_CAGE_MAX_VERTICES);
  if ((st = df_check_index32(ctx, "df_cage_create", "points x weights", n, nc + m->face_count))) return st;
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
  c->ncol = nc + (d->coords == DF_CAGE_GREEN ? m->face_count : 0);
  c->K = d->max_influences < c->ncol ? d->max_influences : 0; /* k >= the cage: nothing to drop */
  c->rest = malloc(12 * (n ? n : 1)), c->weights = malloc(sizeof(float) * (n ? n : 1) * c->ncol);
  c->aug = malloc(12 * c->ncol), c->stage = malloc(12 * c->ncol);
  if (d->coords == DF_CAGE_GREEN) {
    c->rest_cage = malloc(12 * nc), c->tris = malloc(12 * m->face_count);
    if (c->rest_cage) memcpy(c->rest_cage, m->positions, 12 * nc);
    if (c->tris) memcpy(c->tris, m->face_indices, 12 * m->face_count);
  }
  if (!c->rest || !c->weights || !c->aug || !c->stage || (d->coords == DF_CAGE_GREEN && (!c->rest_cage || !c->tris))) {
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
    c->c_w = dfcl_buffer(ctx->cl, CL_MEM_READ_WRITE, sizeof(float) * n * c->ncol, NULL, &rc);
    c->c_cage = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, 12 * c->ncol, NULL, &rc);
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
  if (!st && d->coords == DF_CAGE_HARMONIC) {
    /* points inside, then the grid solve */
    double *cv = malloc(sizeof(double) * 3 * nc);
    if (!cv) st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory");
    for (size_t i = 0; cv && i < 3 * nc; ++i) cv[i] = m->positions[i];
    for (size_t p = 0; !st && p < n; ++p) {
      const double x[3] = {c->rest[3 * p], c->rest[3 * p + 1], c->rest[3 * p + 2]};
      if (!(df_ref_cage3_winding(cv, m->face_indices, m->face_count, x) > 0.5))
        st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_cage_create: point %zu (%g, %g, %g) is not inside the cage: harmonic coordinates are built "
                     "for interior points",
                     p, x[0], x[1], x[2]);
    }
    free(cv);
    df_harmonic_report hr;
    if (!st) st = df_harmonic_coords(ctx, m, d->grid ? d->grid : DF_CAGE_DEFAULT_GRID, c->rest, n, c->weights, &hr);
    if (!st) {
      memcpy(c->info.grid_dims, hr.dims, sizeof hr.dims);
      c->info.grid_unknowns = hr.unknowns, c->info.solver_iterations = hr.max_iterations,
      c->info.solver_residual = hr.max_residual;
    }
    if (!st && ctx->backend == DF_BACKEND_OPENCL && n) {
      cl_int rc = CL_SUCCESS;
      dfcl_write(ctx->cl, c->c_w, 1, 0, sizeof(float) * n * c->ncol, c->weights, &rc);
      if (rc != CL_SUCCESS) st = df_cl_fail(ctx, rc, "df_cage_create", "uploading the weights");
    }
  } else if (ctx->backend == DF_BACKEND_OPENCL && n && d->dim == 3 && d->coords == DF_CAGE_MEAN_VALUE &&
             dfcl_device_info(ctx->cl)->has_fp64) { /* the kernel is double: without doubles, the host's weights */
    st = weights_device(c, m, "mvc3_weights");
  } else if (ctx->backend == DF_BACKEND_OPENCL && n && d->dim == 2 && d->coords != DF_CAGE_BARYCENTRIC &&
             dfcl_device_info(ctx->cl)->has_fp64) {
    st = weights_device2(c, m, poly, area);
  } else if (ctx->backend == DF_BACKEND_OPENCL && n && d->coords == DF_CAGE_GREEN &&
             dfcl_device_info(ctx->cl)->has_fp64) {
    st = green_inside(c, m); /* the host's winding numbers, then the kernel */
    if (!st) st = weights_device(c, m, "green3_weights");
  } else {
    st = weights_host(c, m, poly, area);
    if (!st && ctx->backend == DF_BACKEND_OPENCL && n) {
      cl_int rc = CL_SUCCESS;
      dfcl_write(ctx->cl, c->c_w, 1, 0, sizeof(float) * n * c->ncol, c->weights, &rc);
      if (rc != CL_SUCCESS) st = df_cl_fail(ctx, rc, "df_cage_create", "uploading the weights");
    }
  }
  if (st) goto fail;
  if (c->K) {
    uint32_t *idx = malloc(sizeof(uint32_t) * (n ? n : 1) * c->K);
    float *val = malloc(sizeof(float) * (n ? n : 1) * c->K);
    if (!idx || !val) {
      free(idx), free(val);
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: out of memory for the truncated weights");
      goto fail;
    }
    c->info.truncation_error = truncate_weights(c, m->positions, idx, val);
    if (ctx->backend == DF_BACKEND_OPENCL && n) {
      cl_int rc = CL_SUCCESS;
      c->c_idx = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(uint32_t) * n * c->K, idx, &rc);
      c->c_val = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(float) * n * c->K, val, &rc);
      dfcl_kernel_release(&c->k_apply);
      char err[DF_CL_ERR_CAPACITY];
      const char *names[1] = {"cage.cl"};
      if (rc != CL_SUCCESS)
        st = df_cl_fail(ctx, rc, "df_cage_create", "clCreateBuffer (truncated weights)");
      else if ((rc =
                    dfcl_kernel(ctx->cl, names, 1, "-cl-std=CL1.2", "cage_apply_sparse", &c->k_apply, err, sizeof err)))
        st = df_cl_fail_err(ctx, rc, "cage", err);
    }
    free(idx), free(val);
    if (st) goto fail;
  }
  c->info.max_influences = d->max_influences;
  c->info.weights_ms = df_now_ms() - t0;
  c->info.point_count = n, c->info.cage_vertices = nc, c->info.dim = c->dim, c->info.coords = c->coords;
  c->info.min_weight = n ? INFINITY : 0, c->info.max_weight = n ? -INFINITY : 0;
  for (size_t i = 0; i < n * c->ncol; ++i)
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
  if (count < c->n * c->ncol)
    return df_fail(c->ctx, DF_ERR_BUFFER_TOO_SMALL, "df_cage_weights: room for %zu floats, %zu needed", count,
                   c->n * c->ncol);
  memcpy(out, c->weights, sizeof(float) * c->n * c->ncol);
  return DF_OK;
}

/* The rows the weights multiply: the deformed cage, then for Green
 * coordinates each face's stretch s_t (Lipman et al.: sqrt(|u'|^2 |v|^2 -
 * 2 (u'.v')(u.v) + |v'|^2 |u|^2) / (sqrt(8) area_t), u, v two edges of the
 * rest face, u', v' of the deformed one) times its deformed unit normal. */
static double dot3d(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void augment(df_cage *c, const float *cg) {
  memcpy(c->aug, cg, 12 * c->nc);
  if (c->coords != DF_CAGE_GREEN) return;
  for (size_t t = 0; t < c->nf; ++t) {
    const uint32_t *f = c->tris + 3 * t;
    double u[3], v[3], u2[3], v2[3];
    for (int k = 0; k < 3; ++k) {
      u[k] = (double)c->rest_cage[3 * f[1] + (size_t)k] - c->rest_cage[3 * f[0] + (size_t)k];
      v[k] = (double)c->rest_cage[3 * f[2] + (size_t)k] - c->rest_cage[3 * f[0] + (size_t)k];
      u2[k] = (double)cg[3 * f[1] + (size_t)k] - cg[3 * f[0] + (size_t)k];
      v2[k] = (double)cg[3 * f[2] + (size_t)k] - cg[3 * f[0] + (size_t)k];
    }
    const double n2[3] = {u2[1] * v2[2] - u2[2] * v2[1], u2[2] * v2[0] - u2[0] * v2[2], u2[0] * v2[1] - u2[1] * v2[0]};
    const double n0[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    const double area = 0.5 * sqrt(dot3d(n0, n0)), len2 = sqrt(dot3d(n2, n2));
    const double st =
        sqrt(fmax(0, dot3d(u2, u2) * dot3d(v, v) - 2 * dot3d(u2, v2) * dot3d(u, v) + dot3d(v2, v2) * dot3d(u, u))) /
        (sqrt(8.0) * area);
    for (int k = 0; k < 3; ++k) c->aug[3 * (c->nc + t) + (size_t)k] = (float)(len2 > 0 ? st * n2[k] / len2 : 0);
  }
}

/* x = sum_j w_j aug_j in double (2D: z kept). */
static void run_reference(const df_cage *c, float *p) {
  for (size_t i = 0; i < c->n; ++i) {
    double x[3] = {0, 0, 0};
    for (size_t j = 0; j < c->ncol; ++j)
      for (int k = 0; k < 3; ++k) x[k] += (double)c->weights[i * c->ncol + j] * c->aug[3 * j + (size_t)k];
    for (int k = 0; k < 3; ++k) p[3 * i + (size_t)k] = (float)x[k];
    if (c->dim == 2) p[3 * i + 2] = c->rest[3 * i + 2];
  }
}

static df_status run_packed(df_cage *c, const float *cg, float *p) {
  for (size_t i = 0; i < 3 * c->nc; ++i)
    if (!isfinite(cg[i]))
      return df_fail(c->ctx, DF_ERR_NON_FINITE, "df_cage_run: cage vertex %zu is not finite", i / 3);
  if (c->n == 0) return DF_OK;
  augment(c, cg);
  if (c->ctx->backend != DF_BACKEND_OPENCL) {
    run_reference(c, p);
    return DF_OK;
  }
  for (size_t j = 0; j < c->ncol; ++j)
    for (size_t k = 0; k < 3; ++k) c->stage[k * c->ncol + j] = c->aug[3 * j + k];
  dfcl_runtime *rt = c->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, c->c_cage, 0, 0, 12 * c->ncol, c->stage, &rc);
  dfcl_out out = {.dev = c->c_out, .dst = p, .elem = 12, .rows = c->n, .stride = 12};
  dfcl_outs_bind(rt, &out, 1, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, out.mem, 12 * c->n);
  if (c->K)
    DFCL_ARGS(c->k_apply, &rc, DFCL_UINT(c->n), DFCL_UINT(c->K), DFCL_UINT(c->ncol), DFCL_MEM(c->c_idx),
              DFCL_MEM(c->c_val), DFCL_MEM(c->c_cage), DFCL_MEM(c->c_rest), DFCL_UINT(c->dim == 2), DFCL_MEM(out.mem));
  else
    DFCL_ARGS(c->k_apply, &rc, DFCL_UINT(c->n), DFCL_UINT(c->ncol), DFCL_MEM(c->c_w), DFCL_MEM(c->c_cage),
              DFCL_MEM(c->c_rest), DFCL_UINT(c->dim == 2), DFCL_MEM(out.mem));
  cl_event ev = NULL;
  dfcl_launch(rt, c->k_apply, c->n, 0, &ev, &rc);
  dfcl_outs_finish(rt, &out, 1, &rc);
  if (rc == CL_SUCCESS && ev) c->info.last_kernel_ms = dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  if (rc != CL_SUCCESS) return df_cl_fail(c->ctx, rc, "df_cage_run", "the cage_apply kernel");
  if (!df_check_mode(c->ctx)) return DF_OK;
  float *ref = malloc(12 * c->n);
  if (!ref) return df_fail(c->ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_run: check mode: out of memory");
  run_reference(c, ref);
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
