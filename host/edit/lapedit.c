/* Laplacian surface editing (Sorkine et al. 2004): keep the differential
 * coordinates delta = L p while the handles move, as least squares
 * min |A x - r|^2 solved through the normal equations by CG (OpenCL or the
 * double reference). Naive: A = L per coordinate (three right-hand sides).
 * Rotation-invariant: A x = L x - T(x) delta, with T_i the linearised
 * similarity fitted to vertex i's one-ring, one 3n x 3n system. Handles are
 * hard (eliminated) or soft (weighted penalty rows). Also detail (coating)
 * transfer. docs/algorithms.md has the equations. */
#include "edit/editing.h"
#include "solve/spmat.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct df_lapedit {
  df_context *ctx;
  df_lapedit_options opt;
  size_t n;
  double *rest, *delta; /* n x 3 */
  df_csr L, A;          /* A: L (naive) or the 3n x 3n rotation-invariant operator */
  uint32_t *component;
  df_constraints con;
  df_csr M;             /* normal matrix over the unknowns */
  df_spmat *sp;
  size_t unknowns;      /* rows of M */
  double *x;            /* n x 3: the current solution (warm start) */
  double *b, *xu;       /* unknowns x 3 */
  uint32_t *umap;       /* n: the unknown (vertex) index of each vertex, UINT32_MAX when known */
};

static int ri(const df_lapedit *e) { return e->opt.mode == DF_LAPEDIT_ROTATION_INVARIANT; }

/* Where coordinate c of unknown vertex u lives in the solver's b / x
 * (rows x 3 interleaved): naive, row u column c; rotation-invariant (one
 * 3n system solved as the first of the three columns), row 3u + c column 0. */
static size_t slot(const df_lapedit *e, uint32_t u, int c) {
  return ri(e) ? 3 * (3 * (size_t)u + (size_t)c) : 3 * (size_t)u + (size_t)c;
}

void df_lapedit_destroy(df_lapedit *e) {
  if (!e) return;
  df_spmat_destroy(e->sp);
  df_csr_free(&e->L);
  df_csr_free(&e->A);
  df_csr_free(&e->M);
  df_constraints_free(&e->con);
  free(e->rest), free(e->delta), free(e->component), free(e->x), free(e->b), free(e->xu), free(e->umap);
  free(e);
}

/* Solves the 7x7 symmetric positive definite system a x = b in place
 * (Cholesky); returns -1 when not positive definite. */
static int chol7(double a[49], double *b, int nrhs) {
  for (int j = 0; j < 7; ++j) {
    double d = a[7 * j + j];
    for (int k = 0; k < j; ++k) d -= a[7 * j + k] * a[7 * j + k];
    if (!(d > 0)) return -1;
    a[7 * j + j] = sqrt(d);
    for (int i = j + 1; i < 7; ++i) {
      double s = a[7 * i + j];
      for (int k = 0; k < j; ++k) s -= a[7 * i + k] * a[7 * j + k];
      a[7 * i + j] = s / a[7 * j + j];
    }
  }
  for (int r = 0; r < nrhs; ++r) {
    double *y = b + 7 * r;
    for (int i = 0; i < 7; ++i) {
      for (int k = 0; k < i; ++k) y[i] -= a[7 * i + k] * y[k];
      y[i] /= a[7 * i + i];
    }
    for (int i = 6; i >= 0; --i) {
      for (int k = i + 1; k < 7; ++k) y[i] -= a[7 * k + i] * y[k];
      y[i] /= a[7 * i + i];
    }
  }
  return 0;
}

/* The rotation-invariant operator (Sorkine et al. 2004, section 4): for
 * vertex i with neighbourhood N = {i} + ring(i) of k points, the similarity
 * T_i = [s -h3 h2 tx; h3 s -h1 ty; -h2 h1 s tz] minimising
 * sum_{j in N} |T_i p_j - x_j|^2 is linear in x_N: (s, h) = P4 x_N with P4
 * the first four rows of (C^T C)^-1 C^T. Then T_i delta_i = D_i P4 x_N and
 * row block i of A is L_i x - D_i P4 x_N. */
static df_status build_rotation_invariant(df_lapedit *e) {
  const size_t n = e->n;
  const df_csr *L = &e->L;
  size_t nnz = 0;
  for (size_t i = 0; i < n; ++i) {
    size_t k = L->row_offsets[i + 1] - L->row_offsets[i]; /* the row of L holds i and its ring */
    nnz += 3 * 3 * k;
  }
  df_csr *A = &e->A;
  A->rows = A->cols = 3 * n;
  A->row_offsets = calloc(3 * n + 1, sizeof(uint32_t));
  A->col_indices = malloc(sizeof(uint32_t) * (nnz ? nnz : 1));
  A->values = malloc(sizeof(double) * (nnz ? nnz : 1));
  size_t kmax = 1;
  for (size_t i = 0; i < n; ++i)
    if (L->row_offsets[i + 1] - L->row_offsets[i] > kmax) kmax = L->row_offsets[i + 1] - L->row_offsets[i];
  double *C = malloc(sizeof(double) * 21 * kmax), *P = malloc(sizeof(double) * 7 * 3 * kmax);
  if (!A->row_offsets || !A->col_indices || !A->values || !C || !P) {
    free(C), free(P);
    return df_fail(e->ctx, DF_ERR_OUT_OF_MEMORY, "df_lapedit: out of memory for the rotation-invariant system");
  }
  size_t q = 0;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t b0 = L->row_offsets[i], k = L->row_offsets[i + 1] - b0;
    /* C: 3k x 7, rows (x, y, z) of each neighbourhood point (columns ascending, as in L) */
    for (uint32_t m = 0; m < k; ++m) {
      const double *p = e->rest + 3 * (size_t)L->col_indices[b0 + m];
      double *c0 = C + 21 * m, *c1 = c0 + 7, *c2 = c1 + 7;
      const double r0[7] = {p[0], 0, p[2], -p[1], 1, 0, 0};
      const double r1[7] = {p[1], -p[2], 0, p[0], 0, 1, 0};
      const double r2[7] = {p[2], p[1], -p[0], 0, 0, 0, 1};
      memcpy(c0, r0, sizeof r0), memcpy(c1, r1, sizeof r1), memcpy(c2, r2, sizeof r2);
    }
    double ctc[49] = {0};
    for (uint32_t r = 0; r < 3 * k; ++r)
      for (int a = 0; a < 7; ++a)
        for (int b = 0; b < 7; ++b) ctc[7 * a + b] += C[7 * r + (uint32_t)a] * C[7 * r + (uint32_t)b];
    double tr = 0;
    for (int a = 0; a < 7; ++a) tr += ctc[8 * a];
    for (int a = 0; a < 7; ++a) ctc[8 * a] += 1e-12 * tr + 1e-300; /* colinear rings stay solvable */
    /* P = (C^T C)^-1 C^T, 7 x 3k: solve with the 3k columns of C^T as right-hand sides */
    for (uint32_t r = 0; r < 3 * k; ++r)
      for (int a = 0; a < 7; ++a) P[7 * r + (uint32_t)a] = C[7 * r + (uint32_t)a];
    if (chol7(ctc, P, (int)(3 * k))) {
      free(C), free(P);
      return df_fail(e->ctx, DF_ERR_INVALID_ARGUMENT, "df_lapedit: vertex %zu: its neighbourhood fits no similarity", i);
    }
    const double *d = e->delta + 3 * i;
    /* D_i (3 x 4) applied to (s, h1, h2, h3) */
    const double D[12] = {d[0], 0, d[2], -d[1], d[1], -d[2], 0, d[0], d[2], d[1], -d[0], 0};
    for (int c = 0; c < 3; ++c) {
      for (uint32_t m = 0; m < k; ++m) {
        uint32_t j = L->col_indices[b0 + m];
        for (int dd = 0; dd < 3; ++dd) {
          /* coefficient of x_j,dd in (D P4 x_N)_c; P column (3m + dd) */
          const double *pc = P + 7 * (3 * m + (uint32_t)dd);
          double v = D[4 * c] * pc[0] + D[4 * c + 1] * pc[1] + D[4 * c + 2] * pc[2] + D[4 * c + 3] * pc[3];
          double lv = dd == c ? L->values[b0 + m] : 0.0;
          A->col_indices[q] = 3 * j + (uint32_t)dd;
          A->values[q] = lv - v;
          ++q;
        }
      }
      A->row_offsets[3 * i + (size_t)c + 1] = (uint32_t)q;
    }
  }
  free(C), free(P);
  return DF_OK;
}

/* Normal matrix and its upload for the current handle set. Unknowns:
 * the free vertices (hard handles) or every vertex but the isolated ones
 * (soft handles), b3 per vertex (3 for the rotation-invariant system). */
static df_status build_system(df_lapedit *e) {
  df_context *ctx = e->ctx;
  const int b3 = ri(e) ? 3 : 1, soft = e->opt.soft_weight > 0;
  const size_t n = e->n;
  df_csr M = {0}, Af = {0};
  df_spmat *sp = NULL;
  uint32_t *umap = malloc(sizeof(uint32_t) * (n ? n : 1)), *map = malloc(sizeof(uint32_t) * b3 * (n ? n : 1));
  uint32_t *rows = malloc(sizeof(uint32_t) * (e->A.rows ? e->A.rows : 1));
  double *b = NULL, *xu = NULL;
  df_status st = DF_OK;
  if (!umap || !map || !rows) goto nomem;
  size_t u = 0;
  for (size_t i = 0; i < n; ++i)
    umap[i] = (soft ? e->con.fixed[i] == 2 : e->con.fixed[i] != 0) ? UINT32_MAX : (uint32_t)u++;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < b3; ++c)
      map[(size_t)b3 * i + (size_t)c] = umap[i] == UINT32_MAX ? UINT32_MAX : (uint32_t)(b3 * umap[i] + (uint32_t)c);
  for (size_t r = 0; r < e->A.rows; ++r) rows[r] = (uint32_t)r;
  const size_t unknowns = (size_t)b3 * u;
  if ((st = df_csr_restrict(ctx, &e->A, rows, e->A.rows, map, unknowns, &Af)) || (st = df_csr_ata(ctx, &Af, &M)))
    goto done;
  if (soft) { /* + w^2 on the handles' diagonal entries */
    const double w2 = e->opt.soft_weight * e->opt.soft_weight;
    for (size_t k = 0; k < e->con.handle_count; ++k)
      for (int c = 0; c < b3; ++c) {
        size_t r = (size_t)b3 * umap[e->con.handles[k]] + (size_t)c;
        for (uint32_t q = M.row_offsets[r]; q < M.row_offsets[r + 1]; ++q)
          if (M.col_indices[q] == r) M.values[q] += w2;
      }
  }
  if (ctx->backend == DF_BACKEND_OPENCL && (st = df_spmat_create(ctx, &M, 0, &sp))) goto done;
  b = malloc(sizeof(double) * 3 * (unknowns ? unknowns : 1));
  xu = calloc(3 * (unknowns ? unknowns : 1), sizeof(double));
  if (!b || !xu) goto nomem;
  df_spmat_destroy(e->sp);
  df_csr_free(&e->M);
  free(e->b), free(e->xu), free(e->umap);
  e->M = M, e->sp = sp, e->unknowns = unknowns, e->b = b, e->xu = xu, e->umap = umap;
  memset(&M, 0, sizeof M);
  sp = NULL, b = xu = NULL, umap = NULL;
  goto done;
nomem:
  st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_lapedit: out of memory for the normal equations");
done:
  df_spmat_destroy(sp);
  df_csr_free(&Af);
  df_csr_free(&M);
  free(umap), free(map), free(rows), free(b), free(xu);
  return st;
}

df_status df_lapedit_set_handles(df_lapedit *e, const uint32_t *handles, size_t count) {
  if (!e) return DF_ERR_INVALID_ARGUMENT;
  df_constraints con;
  df_status st = df_constraints_build(e->ctx, "df_lapedit", &e->L, e->component, handles, count, &con);
  if (st) return st;
  df_constraints old = e->con;
  e->con = con;
  if ((st = build_system(e))) {
    e->con = old;
    df_constraints_free(&con);
    return st;
  }
  df_constraints_free(&old);
  for (size_t i = 0; i < e->n; ++i)
    if (e->con.fixed[i] == 2) memcpy(e->x + 3 * i, e->rest + 3 * i, sizeof(double) * 3);
  return DF_OK;
}

static df_status create(df_context *ctx, const df_mesh *m, const uint32_t *handles, size_t count,
                        const df_lapedit_options *options, df_lapedit **out);

df_status df_lapedit_create(df_context *ctx, const df_lapedit_desc *desc, df_lapedit **out) {
  if (!desc) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lapedit_create: desc is NULL");
  return create(ctx, desc->mesh, desc->handles, desc->handle_count, &desc->options, out);
}

static df_status create(df_context *ctx, const df_mesh *m, const uint32_t *handles, size_t count,
                        const df_lapedit_options *options, df_lapedit **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lapedit_create: out is NULL");
  *out = NULL;
  if (!ctx) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "df_lapedit_create: ctx is NULL");
  df_status st = df_check_mesh(ctx, "df_lapedit_create", m, 1, 1);
  if (st) return st;
  df_lapedit_options o = options ? *options : (df_lapedit_options){0};
  if (o.mode != DF_LAPEDIT_NAIVE && o.mode != DF_LAPEDIT_ROTATION_INVARIANT)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lapedit_create: options.mode: unknown value %d", (int)o.mode);
  if (o.laplacian != DF_LAPLACIAN_UNIFORM && o.laplacian != DF_LAPLACIAN_COTAN)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lapedit_create: options.laplacian: unknown value %d", (int)o.laplacian);
  if (!(o.soft_weight >= 0) || !isfinite(o.soft_weight) || !(o.cg_tolerance >= 0) || o.cg_max_iterations < 0)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lapedit_create: negative or non-finite option");
  if (o.cg_tolerance == 0) o.cg_tolerance = DF_LAPEDIT_DEFAULT_CG_TOLERANCE;
  if (o.cg_max_iterations == 0) o.cg_max_iterations = DF_LAPEDIT_DEFAULT_CG_MAX_ITERATIONS;
  df_lapedit *e = calloc(1, sizeof *e);
  if (!e) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_lapedit_create: out of memory");
  e->ctx = ctx, e->opt = o, e->n = m->vertex_count;
  const size_t n = e->n;
  e->rest = malloc(sizeof(double) * 3 * (n ? n : 1));
  e->delta = malloc(sizeof(double) * 3 * (n ? n : 1));
  e->x = malloc(sizeof(double) * 3 * (n ? n : 1));
  if (!e->rest || !e->delta || !e->x) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_lapedit_create: out of memory");
    goto fail;
  }
  for (size_t i = 0; i < 3 * n; ++i) e->rest[i] = e->x[i] = m->positions[i];
  if ((st = df_laplacian(ctx, m, o.laplacian, &e->L, NULL))) goto fail;
  df_ref_csr_mul(DF_REF_CSR(&e->L), 3, e->rest, e->delta); /* delta = L p */
  if ((st = df_components(ctx, &e->L, &e->component))) goto fail;
  if (ri(e)) {
    if ((st = build_rotation_invariant(e))) goto fail;
  } else {
    /* A = L: share the pattern (copy) */
    size_t nnz = e->L.row_offsets[n];
    e->A.rows = e->A.cols = n;
    e->A.row_offsets = malloc(sizeof(uint32_t) * (n + 1));
    e->A.col_indices = malloc(sizeof(uint32_t) * (nnz ? nnz : 1));
    e->A.values = malloc(sizeof(double) * (nnz ? nnz : 1));
    if (!e->A.row_offsets || !e->A.col_indices || !e->A.values) {
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_lapedit_create: out of memory");
      goto fail;
    }
    memcpy(e->A.row_offsets, e->L.row_offsets, sizeof(uint32_t) * (n + 1));
    memcpy(e->A.col_indices, e->L.col_indices, sizeof(uint32_t) * nnz);
    memcpy(e->A.values, e->L.values, sizeof(double) * nnz);
  }
  if ((st = df_lapedit_set_handles(e, handles, count))) goto fail;
  *out = e;
  return DF_OK;
fail:
  df_lapedit_destroy(e);
  return st;
}

df_status df_lapedit_set_deltas(df_lapedit *e, const float *deltas) {
  if (!e) return DF_ERR_INVALID_ARGUMENT;
  if (ri(e))
    return df_fail(e->ctx, DF_ERR_UNSUPPORTED,
                   "df_lapedit_set_deltas: the rotation-invariant operator is built from the rest deltas");
  if (!deltas) {
    df_ref_csr_mul(DF_REF_CSR(&e->L), 3, e->rest, e->delta);
    return DF_OK;
  }
  for (size_t i = 0; i < 3 * e->n; ++i)
    if (!isfinite(deltas[i]))
      return df_fail(e->ctx, DF_ERR_NON_FINITE, "df_lapedit_set_deltas: deltas[%zu][%zu] is not finite", i / 3, i % 3);
  for (size_t i = 0; i < 3 * e->n; ++i) e->delta[i] = deltas[i];
  return DF_OK;
}

/* The right-hand side A^T (r - A x~) of the normal equations over the
 * unknowns, with x~ the known values (handle targets when hard, isolated
 * vertices at rest) and r = delta (naive) or 0 (rotation-invariant); for
 * soft handles + w^2 targets. */
static df_status build_rhs(df_lapedit *e, const float *targets) {
  const size_t n = e->n, rows = e->A.rows;
  const int rinv = ri(e), soft = e->opt.soft_weight > 0;
  /* known values as a vector over A's columns */
  double *xk = calloc(3 * n, sizeof(double)), *r = malloc(sizeof(double) * 3 * rows);
  if (!xk || !r) {
    free(xk), free(r);
    return df_fail(e->ctx, DF_ERR_OUT_OF_MEMORY, "df_lapedit: out of memory");
  }
  for (size_t i = 0; i < n; ++i)
    if (e->con.fixed[i] == 2) memcpy(xk + 3 * i, e->rest + 3 * i, sizeof(double) * 3);
  if (!soft)
    for (size_t k = 0; k < e->con.handle_count; ++k)
      for (int c = 0; c < 3; ++c) xk[3 * (size_t)e->con.handles[k] + (size_t)c] = targets[3 * k + (size_t)c];
  /* r = target rows - A x~ */
  if (rinv) {
    /* one system: A (3n x 3n) times the 3n vector xk; r in column 0 */
    for (size_t q = 0; q < rows; ++q) {
      double s = 0;
      for (uint32_t k = e->A.row_offsets[q]; k < e->A.row_offsets[q + 1]; ++k) s += e->A.values[k] * xk[e->A.col_indices[k]];
      r[3 * q] = -s, r[3 * q + 1] = r[3 * q + 2] = 0;
    }
  } else {
    df_ref_csr_mul(DF_REF_CSR(&e->A), 3, xk, r);
    for (size_t i = 0; i < 3 * n; ++i) r[i] = e->delta[i] - r[i];
  }
  /* b = A_u^T r: scatter each row's entries to the unknowns */
  memset(e->b, 0, sizeof(double) * 3 * e->unknowns);
  const int b3 = rinv ? 3 : 1;
  const uint32_t *umap = e->umap;
  for (size_t q = 0; q < rows; ++q)
    for (uint32_t k = e->A.row_offsets[q]; k < e->A.row_offsets[q + 1]; ++k) {
      uint32_t col = e->A.col_indices[k], v = col / (uint32_t)b3, d = col % (uint32_t)b3;
      if (umap[v] == UINT32_MAX) continue;
      size_t unk = (size_t)b3 * umap[v] + d;
      double a = e->A.values[k];
      if (rinv) e->b[3 * unk] += a * r[3 * q];
      else
        for (int c = 0; c < 3; ++c) e->b[3 * unk + (size_t)c] += a * r[3 * q + (size_t)c];
    }
  if (soft) {
    const double w2 = e->opt.soft_weight * e->opt.soft_weight;
    for (size_t k = 0; k < e->con.handle_count; ++k)
      for (int c = 0; c < 3; ++c) e->b[slot(e, umap[e->con.handles[k]], c)] += w2 * targets[3 * k + (size_t)c];
  }
  /* warm start from the current solution (the rotation-invariant system's
   * other two columns stay 0) */
  for (size_t i = 0; i < n; ++i)
    if (umap[i] != UINT32_MAX)
      for (int c = 0; c < 3; ++c) e->xu[slot(e, umap[i], c)] = e->x[3 * i + (size_t)c];
  free(xk), free(r);
  return DF_OK;
}

static df_status run_packed(df_lapedit *e, const float *targets, float *positions, df_lapedit_report *report) {
  if (!e) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = e->ctx;
  if (!targets || !positions)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lapedit_run: %s is NULL", targets ? "positions" : "targets");
  for (size_t k = 0; k < 3 * e->con.handle_count; ++k)
    if (!isfinite(targets[k]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_lapedit_run: targets[handle %zu][%zu] is not finite", k / 3, k % 3);
  double t0 = df_now_ms();
  df_status st = build_rhs(e, targets);
  if (st) return st;
  df_solve_options so = {DF_SOLVE_PCG_JACOBI, e->opt.cg_max_iterations, e->opt.cg_tolerance, 0, 0, 0};
  df_solve_report rep = {0};
  st = ctx->backend == DF_BACKEND_OPENCL ? df_spmat_solve(e->sp, &e->M, e->b, e->xu, &so, &rep)
                                         : df_solve_reference(ctx, &e->M, e->b, e->xu, &so, &rep);
  const int soft = e->opt.soft_weight > 0;
  for (size_t i = 0; i < e->n; ++i) {
    uint32_t u = e->umap[i];
    if (u == UINT32_MAX) continue;
    for (int c = 0; c < 3; ++c) e->x[3 * i + (size_t)c] = e->xu[slot(e, u, c)];
  }
  if (!soft)
    for (size_t k = 0; k < e->con.handle_count; ++k)
      for (int c = 0; c < 3; ++c) e->x[3 * (size_t)e->con.handles[k] + (size_t)c] = targets[3 * k + (size_t)c];
  for (size_t i = 0; i < 3 * e->n; ++i) positions[i] = (float)e->x[i];
  if (report) {
    report->cg_iterations = rep.iterations;
    report->residual = rep.true_residual;
    report->solve_ms = df_now_ms() - t0;
    report->unknowns = e->unknowns;
  }
  if (st) {
    char msg[DF_ERROR_CAPACITY];
    snprintf(msg, sizeof msg, "%s", df_last_error(ctx));
    return df_fail(ctx, st, "df_lapedit_run: %s (positions hold the last iterate)", msg);
  }
  return DF_OK;
}

df_status df_lapedit_run(df_lapedit *e, const df_lapedit_input *in, const df_lapedit_output *out) {
  if (!e) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(e->ctx, DF_ERR_INVALID_ARGUMENT, "df_lapedit_run: %s is NULL", in ? "out" : "in");
  const void *t;
  void *tc, *p, *ps = NULL;
  df_status st = df_view_in(e->ctx, "in.targets", &in->targets, e->con.handle_count, 12, &t, &tc);
  if (!st) st = df_view_out(e->ctx, "out.positions", &out->positions, e->n, 12, &p, &ps);
  if (!st) st = run_packed(e, t, p, out->report);
  df_view_out_done(&out->positions, e->n, 12, ps, !st || st == DF_ERR_NOT_CONVERGED);
  free(tc);
  return st;
}

df_status df_lapedit_reset(df_lapedit *e) {
  if (!e) return DF_ERR_INVALID_ARGUMENT;
  memcpy(e->x, e->rest, sizeof(double) * 3 * e->n);
  return DF_OK;
}

/* ------------------------------------------------------ detail transfer */

df_status df_detail_transfer(df_context *ctx, const df_detail_desc *options, float *out, float *source_base) {
  const df_mesh *m = options ? options->mesh : NULL;
  const float *target_base = options ? options->target_base : NULL;
  if (!ctx || !m || !target_base || !out)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_detail_transfer: NULL argument");
  df_status st = df_check_mesh(ctx, "df_detail_transfer", m, 1, 1);
  if (st) return st;
  df_detail_desc o = options ? *options : (df_detail_desc){0};
  if (o.smoothing_steps < 0 || !(o.smoothing_lambda >= 0) || o.smoothing_lambda > 1 || !(o.anchor_weight >= 0))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_detail_transfer: bad option");
  if (o.smoothing_steps == 0) o.smoothing_steps = DF_DETAIL_DEFAULT_SMOOTHING_STEPS;
  if (o.smoothing_lambda == 0) o.smoothing_lambda = DF_DETAIL_DEFAULT_SMOOTHING_LAMBDA;
  if (o.anchor_weight == 0) o.anchor_weight = DF_DETAIL_DEFAULT_ANCHOR_WEIGHT;
  const size_t n = m->vertex_count;
  for (size_t i = 0; i < 3 * n; ++i)
    if (!isfinite(target_base[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_detail_transfer: target_base[%zu][%zu] is not finite", i / 3, i % 3);
  /* the source's smooth base: umbrella smoothing x <- x - lambda D^-1 L x */
  df_csr U;
  if ((st = df_laplacian(ctx, m, DF_LAPLACIAN_UNIFORM, &U, NULL))) return st;
  double *s = malloc(sizeof(double) * 3 * (n ? n : 1)), *sb = malloc(sizeof(double) * 3 * (n ? n : 1)),
         *t = malloc(sizeof(double) * 3 * (n ? n : 1));
  float *delta = malloc(sizeof(float) * 3 * (n ? n : 1)), *anchor = malloc(sizeof(float) * 3 * (n ? n : 1));
  uint32_t *all = malloc(sizeof(uint32_t) * (n ? n : 1));
  df_lapedit *e = NULL;
  if (!s || !sb || !t || !delta || !anchor || !all) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_detail_transfer: out of memory");
    goto done;
  }
  for (size_t i = 0; i < 3 * n; ++i) s[i] = sb[i] = m->positions[i];
  for (int k = 0; k < o.smoothing_steps; ++k) {
    df_ref_csr_mul(DF_REF_CSR(&U), 3, sb, t);
    for (size_t i = 0; i < n; ++i) {
      double d = 0;
      for (uint32_t q = U.row_offsets[i]; q < U.row_offsets[i + 1]; ++q)
        if (U.col_indices[q] == i) d = U.values[q];
      if (d > 0)
        for (int c = 0; c < 3; ++c) sb[3 * i + (size_t)c] -= o.smoothing_lambda * t[3 * i + (size_t)c] / d;
    }
  }
  if (source_base)
    for (size_t i = 0; i < 3 * n; ++i) source_base[i] = (float)sb[i];
  /* delta* = L b' + (L s - L s^), anchors b' + (s - s^) for every vertex (soft) */
  df_lapedit_options lo = {o.laplacian, DF_LAPEDIT_NAIVE, o.anchor_weight, o.cg_tolerance, o.cg_max_iterations};
  for (uint32_t i = 0; i < n; ++i) all[i] = i;
  df_mesh tm = *m;
  float *tb = malloc(sizeof(float) * 3 * (n ? n : 1));
  if (!tb) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_detail_transfer: out of memory");
    goto done;
  }
  memcpy(tb, target_base, sizeof(float) * 3 * n);
  tm.positions = tb;
  tm.normals = NULL;
  st = df_lapedit_create(ctx, &(df_lapedit_desc){.mesh = &tm, .handles = all, .handle_count = n, .options = lo}, &e);
  free(tb);
  if (st) goto done;
  double *ls = malloc(sizeof(double) * 3 * (n ? n : 1)), *lsb = malloc(sizeof(double) * 3 * (n ? n : 1));
  if (!ls || !lsb) {
    free(ls), free(lsb);
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_detail_transfer: out of memory");
    goto done;
  }
  df_ref_csr_mul(DF_REF_CSR(&e->L), 3, s, ls);
  df_ref_csr_mul(DF_REF_CSR(&e->L), 3, sb, lsb);
  for (size_t i = 0; i < 3 * n; ++i) {
    delta[i] = (float)(e->delta[i] + ls[i] - lsb[i]); /* e->delta = L b' */
    anchor[i] = (float)(target_base[i] + s[i] - sb[i]);
  }
  free(ls), free(lsb);
  if (!(st = df_lapedit_set_deltas(e, delta))) st = run_packed(e, anchor, out, NULL);
done:
  df_lapedit_destroy(e);
  df_csr_free(&U);
  free(s), free(sb), free(t), free(delta), free(anchor), free(all);
  return st;
}

df_status df_lapedit_get_info(const df_lapedit *e, df_lapedit_info *info) {
  if (!e || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = (df_lapedit_info){e->n, e->con.handle_count, e->unknowns};
  return DF_OK;
}
