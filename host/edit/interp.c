/* As-rigid-as-possible shape interpolation (Alexa, Cohen-Or, Levin 2000) for
 * triangle meshes in the plane and tetrahedral meshes in space: per element
 * the affine map A = Q P^-1 from source to target, A = R S by polar
 * decomposition, A(t) = R(t) ((1-t) I + t S) with R(t) by angle (2D) or
 * quaternion (3D) interpolation, then the vertices minimising
 * sum_e w_e |B_e(x) - A_e(t)|_F^2 (B_e the affine map of the unknown
 * element), vertex 0 on the straight line between its two positions. The
 * normal matrix does not depend on t: assembled and uploaded once, each t
 * is one right-hand side and a CG solve. docs/algorithms.md. */
#include "edit/editing.h"
#include "ref/xform.h"
#include "solve/spmat.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct df_interp {
  df_context *ctx;
  df_interp_options opt;
  int dim, k;          /* 2 / 3 (triangles), 3 / 4 (tets) */
  size_t n, ne;
  double *pa, *pb;     /* n x 3 */
  double *g;           /* ne x k x dim gradient coefficients */
  double *w;           /* ne element weights (rest area / volume) */
  double *S;           /* ne x 9 stretch (polar) */
  double *rot;         /* ne x 4: 2D angle in [0], 3D unit quaternion (x y z w), w >= 0 */
  uint32_t *elems;     /* ne x k */
  df_csr K, Kff;
  uint32_t *free_list, *free_of;
  df_spmat *sp;
  double *rhs, *bf, *xf, *x; /* n x 3, nf x 3, nf x 3, n x 3 */
};

void df_interp_destroy(df_interp *ip) {
  if (!ip) return;
  df_spmat_destroy(ip->sp);
  df_csr_free(&ip->K);
  df_csr_free(&ip->Kff);
  free(ip->pa), free(ip->pb), free(ip->g), free(ip->w), free(ip->S), free(ip->rot), free(ip->elems);
  free(ip->free_list), free(ip->free_of), free(ip->rhs), free(ip->bf), free(ip->xf), free(ip->x);
  free(ip);
}

/* dim x dim inverse (row-major); returns the determinant (0: singular). */
static double invert(int dim, const double *a, double *inv) {
  if (dim == 2) {
    double d = a[0] * a[3] - a[1] * a[2];
    if (d == 0) return 0;
    inv[0] = a[3] / d, inv[1] = -a[1] / d, inv[2] = -a[2] / d, inv[3] = a[0] / d;
    return d;
  }
  double d = df_det3(a), c[9];
  if (d == 0) return 0;
  df_cofactor3(a, c); /* a^-1 = cof(a)^T / det */
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) inv[3 * i + j] = c[3 * j + i] / d;
  return d;
}

/* Element e's edge matrix [x_1 - x_0, ...] (columns) from positions x. */
static void edges(const df_interp *ip, const double *x, size_t e, double *m) {
  const uint32_t *el = ip->elems + (size_t)ip->k * e;
  for (int r = 0; r < ip->dim; ++r)
    for (int c = 0; c < ip->dim; ++c) m[ip->dim * r + c] = x[3 * (size_t)el[c + 1] + (size_t)r] - x[3 * (size_t)el[0] + (size_t)r];
}

static df_status setup(df_interp *ip) {
  df_context *ctx = ip->ctx;
  const int dim = ip->dim, k = ip->k;
  const size_t n = ip->n, ne = ip->ne;
  ip->g = malloc(sizeof(double) * ne * (size_t)(k * dim));
  ip->w = malloc(sizeof(double) * (ne ? ne : 1));
  ip->S = malloc(sizeof(double) * 9 * (ne ? ne : 1));
  ip->rot = malloc(sizeof(double) * 4 * (ne ? ne : 1));
  if (!ip->g || !ip->w || !ip->S || !ip->rot) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_interp: out of memory");
  /* G: one row per (element, j), sqrt(w) g_vj in the columns of the
   * element's vertices; K = G^T G */
  df_csr G = {ne * (size_t)dim, n, calloc(ne * (size_t)dim + 1, sizeof(uint32_t)),
              malloc(sizeof(uint32_t) * ne * (size_t)(dim * k)), malloc(sizeof(double) * ne * (size_t)(dim * k))};
  if (!G.row_offsets || !G.col_indices || !G.values) {
    df_csr_free(&G);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_interp: out of memory");
  }
  size_t q = 0;
  for (size_t e = 0; e < ne; ++e) {
    double P[9], Pinv[9], Q[9], A[9];
    edges(ip, ip->pa, e, P);
    double det = invert(dim, P, Pinv);
    if (det == 0 || !isfinite(det))
      return df_csr_free(&G), df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_interp: element %zu is degenerate in the source (zero %s)", e,
                                       dim == 2 ? "area" : "volume");
    ip->w[e] = fabs(det) / (dim == 2 ? 2.0 : 6.0);
    double *ge = ip->g + e * (size_t)(k * dim);
    for (int j = 0; j < dim; ++j) {
      double sum = 0;
      for (int v = 1; v < k; ++v) ge[dim * v + j] = Pinv[dim * (v - 1) + j], sum += Pinv[dim * (v - 1) + j];
      ge[j] = -sum;
    }
    /* the target map and its polar decomposition */
    edges(ip, ip->pb, e, Q);
    for (int r = 0; r < dim; ++r)
      for (int c = 0; c < dim; ++c) {
        double s = 0;
        for (int m = 0; m < dim; ++m) s += Q[dim * r + m] * Pinv[dim * m + c];
        A[dim * r + c] = s;
      }
    if (dim == 2) {
      /* In the plane: A = R(theta) S, theta = atan2(c - b, a + d) the rotation
         maximising tr(R^T A), which makes S = R^T A symmetric. A reflection
         stays in S (a negative eigenvalue), so t = 1 gives A back; embedded
         in 3D as [A 0; 0 1], the 3D decomposition moved it into z and kept
         only a 180-degree turn of the plane. For a pure reflection every
         theta is optimal and atan2(0, 0) = 0 keeps R = I. */
      double th = atan2(A[2] - A[1], A[0] + A[3]), cs = cos(th), sn = sin(th);
      double *S = ip->S + 9 * e;
      const double S3[9] = {cs * A[0] + sn * A[2], cs * A[1] + sn * A[3], 0, -sn * A[0] + cs * A[2], -sn * A[1] + cs * A[3],
                            0, 0, 0, 1};
      memcpy(S, S3, sizeof S3);
      ip->rot[4 * e] = th;
    } else {
      double R[9];
      df_polar3(A, R, ip->S + 9 * e); /* a reflection lands in S (df_polar3) */
      df_quat_from_mat3(R, ip->rot + 4 * e);
    }
    const uint32_t *el = ip->elems + (size_t)k * e;
    double sw = sqrt(ip->w[e]);
    for (int j = 0; j < dim; ++j) {
      /* columns ascending within the row */
      int order[4] = {0, 1, 2, 3};
      for (int a = 0; a < k; ++a)
        for (int b = a + 1; b < k; ++b)
          if (el[order[b]] < el[order[a]]) {
            int t = order[a];
            order[a] = order[b], order[b] = t;
          }
      for (int a = 0; a < k; ++a) {
        int v = order[a];
        G.col_indices[q] = el[v], G.values[q] = sw * ge[dim * v + j], ++q;
      }
      G.row_offsets[(size_t)dim * e + (size_t)j + 1] = (uint32_t)q;
    }
  }
  df_status st = df_csr_ata(ctx, &G, &ip->K);
  df_csr_free(&G);
  if (st) return st;
  /* vertex 0 is known (the straight line); the rest free */
  ip->free_list = malloc(sizeof(uint32_t) * (n ? n : 1));
  ip->free_of = malloc(sizeof(uint32_t) * (n ? n : 1));
  ip->rhs = malloc(sizeof(double) * 3 * (n ? n : 1));
  ip->bf = malloc(sizeof(double) * 3 * (n ? n : 1));
  ip->xf = malloc(sizeof(double) * 3 * (n ? n : 1));
  ip->x = malloc(sizeof(double) * 3 * (n ? n : 1));
  if (!ip->free_list || !ip->free_of || !ip->rhs || !ip->bf || !ip->xf || !ip->x)
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_interp: out of memory");
  for (size_t i = 0; i < n; ++i) ip->free_of[i] = i ? (uint32_t)(i - 1) : UINT32_MAX, ip->free_list[i ? i - 1 : 0] = (uint32_t)i;
  if ((st = df_csr_restrict(ctx, &ip->K, ip->free_list, n - 1, ip->free_of, n - 1, &ip->Kff))) return st;
  memcpy(ip->x, ip->pa, sizeof(double) * 3 * n);
  if (ctx->backend == DF_BACKEND_OPENCL && (st = df_spmat_create(ctx, &ip->Kff, 0, &ip->sp))) return st;
  return DF_OK;
}

/* Every vertex in some element and one connected piece: else K_ff is singular. */
static df_status check_connected(df_interp *ip) {
  uint32_t *comp;
  df_status st = df_components(ip->ctx, &ip->K, &comp);
  if (st) return st;
  for (size_t i = 0; i < ip->n; ++i)
    if (comp[i] != 0) {
      free(comp);
      return df_fail(ip->ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_interp: vertex %zu is not connected to vertex 0 through elements (only vertex 0 is pinned, "
                     "so every piece must be connected)",
                     i);
    }
  free(comp);
  return DF_OK;
}

static df_status create(df_context *ctx, int dim, size_t n, const float *a, const float *b, const uint32_t *elems,
                        size_t ne, const df_interp_options *options, df_interp **out) {
  *out = NULL;
  if (n < 2 || ne == 0) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_interp: need at least 2 vertices and 1 element");
  df_status st0 = df_check_index32(ctx, "df_interp_create", "vertices", n, DF_MESH_INDEX_STRIDE);
  if (!st0) st0 = df_check_index32(ctx, "df_interp_create", "elements", ne, 4);
  if (st0) return st0;
  for (size_t i = 0; i < 3 * n; ++i)
    if (!isfinite(a[i]) || !isfinite(b[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_interp: %s vertex %zu is not finite", isfinite(a[i]) ? "target" : "source",
                     i / 3);
  const int k = dim + 1;
  for (size_t q = 0; q < ne * (size_t)k; ++q)
    if (elems[q] >= n)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_interp: element %zu: vertex %u is not below the vertex count %zu",
                     q / (size_t)k, elems[q], n);
  df_interp *ip = calloc(1, sizeof *ip);
  if (!ip) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_interp: out of memory");
  ip->ctx = ctx, ip->dim = dim, ip->k = k, ip->n = n, ip->ne = ne;
  ip->opt = options ? *options : (df_interp_options){0};
  if (ip->opt.cg_tolerance <= 0)
    ip->opt.cg_tolerance = ctx->backend == DF_BACKEND_OPENCL ? DF_INTERP_DEFAULT_CG_TOLERANCE
                                                             : DF_INTERP_DEFAULT_CG_TOLERANCE_REFERENCE;
  if (ip->opt.cg_max_iterations <= 0) ip->opt.cg_max_iterations = DF_INTERP_DEFAULT_CG_MAX_ITERATIONS;
  ip->pa = malloc(sizeof(double) * 3 * n);
  ip->pb = malloc(sizeof(double) * 3 * n);
  ip->elems = malloc(sizeof(uint32_t) * ne * (size_t)k);
  df_status st;
  if (!ip->pa || !ip->pb || !ip->elems) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_interp: out of memory");
    goto fail;
  }
  for (size_t i = 0; i < 3 * n; ++i) ip->pa[i] = a[i], ip->pb[i] = b[i];
  memcpy(ip->elems, elems, sizeof(uint32_t) * ne * (size_t)k);
  if ((st = setup(ip)) || (st = check_connected(ip))) goto fail;
  *out = ip;
  return DF_OK;
fail:
  df_interp_destroy(ip);
  return st;
}

static df_status create_2d(df_context *ctx, const df_mesh *a, const float *b, const df_interp_options *options,
                           df_interp **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_interp_create: out is NULL");
  *out = NULL;
  if (!ctx || !b) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_interp_create: NULL argument");
  df_status st = df_check_mesh(ctx, "df_interp_create", a, 1, 1);
  if (st) return st;
  double extent = 0;
  for (size_t i = 0; i < 3 * a->vertex_count; ++i) extent = fmax(extent, fabs(a->positions[i]));
  for (size_t i = 0; i < a->vertex_count; ++i)
    if (fabs(a->positions[3 * i + 2]) > 1e-6 * fmax(extent, 1e-30) || fabs(b[3 * i + 2]) > 1e-6 * fmax(extent, 1e-30))
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_interp_create: vertex %zu is off the z = 0 plane (z = %g in the %s); triangle "
                     "interpolation is planar, use tetrahedra for 3D",
                     i, fabs(a->positions[3 * i + 2]) > 0 ? a->positions[3 * i + 2] : b[3 * i + 2],
                     fabs(a->positions[3 * i + 2]) > 1e-6 * fmax(extent, 1e-30) ? "source" : "target");
  return create(ctx, 2, a->vertex_count, a->positions, b, a->face_indices, a->face_count, options, out);
}

static df_status create_3d(df_context *ctx, const df_tetmesh *a, const float *b, const df_interp_options *options,
                           df_interp **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_interp_create: out is NULL");
  *out = NULL;
  if (!ctx || !a || !b || !a->positions || !a->tets)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_interp_create: NULL argument");
  return create(ctx, 3, a->vertex_count, a->positions, b, a->tets, a->tet_count, options, out);
}

/* A(t) = R(t) ((1 - t) I + t S) for element e, dim x dim. */
static void target_map(const df_interp *ip, size_t e, double t, double *A) {
  double R[9];
  const double *r = ip->rot + 4 * e;
  if (ip->dim == 2) {
    double th = t * r[0], c = cos(th), s = sin(th);
    double R2[9] = {c, -s, 0, s, c, 0, 0, 0, 1};
    memcpy(R, R2, sizeof R);
  } else {
    /* q(t) = (sin(t phi / 2) axis, cos(t phi / 2)), phi = 2 acos(w): the
     * shorter path from the identity (w >= 0) */
    double w = fmin(1.0, fmax(-1.0, r[3])), phi = 2 * acos(w), sn = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    double ax[3] = {0, 0, 0};
    if (sn > 1e-300)
      for (int c = 0; c < 3; ++c) ax[c] = r[c] / sn;
    double h = 0.5 * t * phi, qs = sin(h), x = ax[0] * qs, y = ax[1] * qs, z = ax[2] * qs, qw = cos(h);
    double R3[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - z * qw),     2 * (x * z + y * qw),
                    2 * (x * y + z * qw),     1 - 2 * (x * x + z * z), 2 * (y * z - x * qw),
                    2 * (x * z - y * qw),     2 * (y * z + x * qw),     1 - 2 * (x * x + y * y)};
    memcpy(R, R3, sizeof R);
  }
  const double *S = ip->S + 9 * e;
  double St[9];
  for (int i = 0; i < 9; ++i) St[i] = t * S[i] + (i % 4 == 0 ? 1.0 - t : 0.0);
  for (int i = 0; i < ip->dim; ++i)
    for (int j = 0; j < ip->dim; ++j) {
      double s = 0;
      for (int m = 0; m < 3; ++m) s += R[3 * i + m] * St[3 * m + j];
      A[ip->dim * i + j] = s;
    }
}

df_status df_interp_create(df_context *ctx, const df_interp_desc *desc, df_interp **out) {
  if (out) *out = NULL;
  if (!desc || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_interp_create: %s is NULL", desc ? "out" : "desc");
  if (!desc->triangles == !desc->tets)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_interp_create: give exactly one of desc.triangles and desc.tets");
  return desc->triangles ? create_2d(ctx, desc->triangles, desc->target, &desc->options, out)
                         : create_3d(ctx, desc->tets, desc->target, &desc->options, out);
}

static df_status run_packed(df_interp *ip, double t, float *positions, df_interp_report *report) {
  if (!ip || !positions) return df_fail(ip ? ip->ctx : NULL, DF_ERR_INVALID_ARGUMENT, "df_interp_run: NULL argument");
  if (!isfinite(t)) return df_fail(ip->ctx, DF_ERR_NON_FINITE, "df_interp_run: t is not finite");
  double t0 = df_now_ms();
  const int dim = ip->dim, k = ip->k;
  const size_t n = ip->n;
  /* rhs_v = sum_e w_e sum_j g_vj A_(.)j(t) */
  memset(ip->rhs, 0, sizeof(double) * 3 * n);
  for (size_t e = 0; e < ip->ne; ++e) {
    double A[9];
    target_map(ip, e, t, A);
    const double *ge = ip->g + e * (size_t)(k * dim);
    const uint32_t *el = ip->elems + (size_t)k * e;
    for (int v = 0; v < k; ++v)
      for (int r = 0; r < dim; ++r) {
        double s = 0;
        for (int j = 0; j < dim; ++j) s += ge[dim * v + j] * A[dim * r + j];
        ip->rhs[3 * (size_t)el[v] + (size_t)r] += ip->w[e] * s;
      }
  }
  /* vertex 0 on the straight line; moved to the right-hand side */
  double x0[3];
  for (int c = 0; c < 3; ++c) x0[c] = (1 - t) * ip->pa[c] + t * ip->pb[c];
  for (size_t r = 0; r + 1 < n; ++r) {
    size_t i = ip->free_list[r];
    double k0 = 0;
    for (uint32_t q = ip->K.row_offsets[i]; q < ip->K.row_offsets[i + 1]; ++q)
      if (ip->K.col_indices[q] == 0) k0 = ip->K.values[q];
    for (int c = 0; c < 3; ++c) {
      ip->bf[3 * r + (size_t)c] = c < dim ? ip->rhs[3 * i + (size_t)c] - k0 * x0[c] : 0.0;
      ip->xf[3 * r + (size_t)c] = c < dim ? ip->x[3 * i + (size_t)c] : 0.0;
    }
  }
  df_solve_options so = {DF_SOLVE_PCG_JACOBI, ip->opt.cg_max_iterations, ip->opt.cg_tolerance, 0, 0, 0};
  df_solve_report rep = {0};
  df_status st = ip->ctx->backend == DF_BACKEND_OPENCL ? df_spmat_solve(ip->sp, &ip->Kff, ip->bf, ip->xf, &so, &rep)
                                                       : df_solve_reference(ip->ctx, &ip->Kff, ip->bf, ip->xf, &so, &rep);
  for (int c = 0; c < 3; ++c) ip->x[c] = x0[c];
  for (size_t r = 0; r + 1 < n; ++r)
    for (int c = 0; c < 3; ++c)
      ip->x[3 * (size_t)ip->free_list[r] + (size_t)c] = c < dim ? ip->xf[3 * r + (size_t)c] : (1 - t) * ip->pa[3 * (size_t)ip->free_list[r] + 2] + t * ip->pb[3 * (size_t)ip->free_list[r] + 2];
  for (size_t i = 0; i < 3 * n; ++i) positions[i] = (float)ip->x[i];
  if (report) {
    report->cg_iterations = rep.iterations;
    report->residual = rep.true_residual;
    report->solve_ms = df_now_ms() - t0;
  }
  if (st) {
    char msg[DF_ERROR_CAPACITY];
    snprintf(msg, sizeof msg, "%s", df_last_error(ip->ctx));
    return df_fail(ip->ctx, st, "df_interp_run: %s", msg);
  }
  return DF_OK;
}

df_status df_interp_run(df_interp *ip, const df_interp_input *in, const df_interp_output *out) {
  if (!ip) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(ip->ctx, DF_ERR_INVALID_ARGUMENT, "df_interp_run: %s is NULL", in ? "out" : "in");
  void *p, *ps = NULL;
  df_status st = df_view_out(ip->ctx, "out.positions", &out->positions, ip->n, 12, &p, &ps);
  if (!st) st = run_packed(ip, in->t, p, out->report);
  df_view_out_done(&out->positions, ip->n, 12, ps, !st || st == DF_ERR_NOT_CONVERGED);
  return st;
}

df_status df_interp_get_info(const df_interp *ip, df_interp_info *info) {
  if (!ip || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = (df_interp_info){ip->n, ip->ne, ip->dim};
  return DF_OK;
}
