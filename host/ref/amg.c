/* Smoothed-aggregation algebraic multigrid (Vanek, Mandel & Brezina 1996)
 * as a preconditioner for CG on the symmetric positive definite Laplacian
 * systems of the editing solvers: the hierarchy is built on the host in
 * double (aggregation, prolongators, Galerkin products, a dense inverse on
 * the coarsest level); one V(1,1)-cycle with weighted Jacobi smoothing is
 * the preconditioner, in double here (the reference) and as kernels in
 * host/solve/. docs/algorithms.md, "Multigrid-preconditioned CG". */
#include "amg.h"

#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define AMG_MAX_COARSE 300 /* a level this small is solved directly */
#define AMG_STALL 0.85     /* stop coarsening when a level keeps more than this fraction */
#define AMG_THETA 0.08     /* strength of connection on the finest level */

static void csr_zero(df_ref_csr *m) { memset(m, 0, sizeof *m); }

static int csr_alloc(df_ref_csr *m, size_t rows, size_t cols, size_t nnz) {
  m->rows = rows, m->cols = cols;
  m->row_offsets = calloc(rows + 1, sizeof(uint32_t));
  m->col_indices = malloc(sizeof(uint32_t) * (nnz ? nnz : 1));
  m->values = malloc(sizeof(double) * (nnz ? nnz : 1));
  return m->row_offsets && m->col_indices && m->values ? 0 : -1;
}

/* C = A B (Gustavson: a dense accumulator and a marker per output row,
 * columns sorted within each row). */
static int csr_mul(const df_ref_csr *A, const df_ref_csr *B, df_ref_csr *C) {
  csr_zero(C);
  double *acc = calloc(B->cols ? B->cols : 1, sizeof(double));
  uint32_t *mark = malloc(sizeof(uint32_t) * (B->cols ? B->cols : 1)), *list = malloc(sizeof(uint32_t) * (B->cols ? B->cols : 1));
  size_t cap = A->row_offsets[A->rows] + B->row_offsets[B->rows] + 16, nnz = 0;
  if (!acc || !mark || !list || csr_alloc(C, A->rows, B->cols, cap)) goto fail;
  for (size_t j = 0; j < B->cols; ++j) mark[j] = UINT32_MAX;
  for (size_t i = 0; i < A->rows; ++i) {
    size_t cnt = 0;
    for (uint32_t k = A->row_offsets[i]; k < A->row_offsets[i + 1]; ++k) {
      const uint32_t r = A->col_indices[k];
      const double a = A->values[k];
      for (uint32_t q = B->row_offsets[r]; q < B->row_offsets[r + 1]; ++q) {
        const uint32_t j = B->col_indices[q];
        if (mark[j] != i) mark[j] = (uint32_t)i, acc[j] = 0, list[cnt++] = j;
        acc[j] += a * B->values[q];
      }
    }
    /* insertion sort: rows are short */
    for (size_t x = 1; x < cnt; ++x) {
      uint32_t v = list[x];
      size_t y = x;
      while (y > 0 && list[y - 1] > v) list[y] = list[y - 1], --y;
      list[y] = v;
    }
    if (nnz + cnt > cap) {
      cap = 2 * (nnz + cnt);
      uint32_t *nc = realloc(C->col_indices, sizeof(uint32_t) * cap);
      if (nc) C->col_indices = nc;
      double *nv = realloc(C->values, sizeof(double) * cap);
      if (nv) C->values = nv;
      if (!nc || !nv) goto fail;
    }
    for (size_t x = 0; x < cnt; ++x) C->col_indices[nnz] = list[x], C->values[nnz++] = acc[list[x]];
    C->row_offsets[i + 1] = (uint32_t)nnz;
  }
  free(acc), free(mark), free(list);
  return 0;
fail:
  free(acc), free(mark), free(list);
  df_ref_csr_free(C);
  return -1;
}

static double diag_of(const df_ref_csr *a, size_t i) {
  for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k)
    if (a->col_indices[k] == i) return a->values[k];
  return 0;
}

/* rho(D^-1 A) by power iteration on D^-1/2 A D^-1/2 (symmetric), 20 steps,
 * 10% over the estimate (power iteration approaches rho from below). */
static double spectral_radius(const df_ref_csr *a, const double *dinv) {
  const size_t n = a->rows;
  double *v = malloc(sizeof(double) * n), *w = malloc(sizeof(double) * n), *r = malloc(sizeof(double) * n), lam = 2.0;
  if (!v || !w || !r || n == 0) {
    free(v), free(w), free(r);
    return lam;
  }
  /* D^-1/2 A D^-1/2 as r_i a_ij r_j with r = sqrt(dinv) once (a square
     root per entry and iteration was a fifth of an ARAP set-up) */
  for (size_t i = 0; i < n; ++i) r[i] = sqrt(dinv[i]);
  for (size_t i = 0; i < n; ++i) v[i] = 1.0 + 0.37 * sin(1.7 * (double)i); /* not an eigenvector by accident */
  for (int it = 0; it < 20; ++it) {
    double nv = 0;
    for (size_t i = 0; i < n; ++i) nv += v[i] * v[i];
    nv = sqrt(nv);
    for (size_t i = 0; i < n; ++i) v[i] /= nv, w[i] = r[i] * v[i];
    double dot = 0;
    for (size_t i = 0; i < n; ++i) {
      double s = 0;
      for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k) s += a->values[k] * w[a->col_indices[k]];
      s *= r[i];
      dot += s * v[i], v[i] = s; /* v[i] is read by no later row: w holds the scaled copy */
    }
    lam = dot;
  }
  free(v), free(w), free(r);
  return 1.1 * lam;
}

/* Standard aggregation over the strong connections (Vanek, Mandel &
 * Brezina: j is strongly connected to i when |a_ij| >= theta
 * sqrt(a_ii a_jj)): 1) a node whose strong neighbours are all free seeds
 * an aggregate with them; 2) a free node joins a strong neighbour's
 * aggregate; 3) what is left seeds new aggregates with its free strong
 * neighbours. A node without strong neighbours is an aggregate of its own.
 * With theta = 0 every off-diagonal entry is strong, which on anisotropic
 * cotan weights (the 100k tube's cells are 3:1, its couplings ~9:1) makes
 * isotropic aggregates the smoother cannot serve: 53 CG iterations to
 * 1e-6 there, 11 with theta = 0.08. */
static size_t aggregate(const df_ref_csr *a, double theta, uint32_t *agg) {
  const size_t n = a->rows;
  size_t count = 0;
  double *d = malloc(sizeof(double) * (n ? n : 1));
  uint32_t *pass2 = malloc(sizeof(uint32_t) * (n ? n : 1));
  if (!d || !pass2) {
    free(d), free(pass2);
    return 0;
  }
  for (size_t i = 0; i < n; ++i) d[i] = fabs(diag_of(a, i)), agg[i] = UINT32_MAX;
#define STRONG(i, k) \
  (a->col_indices[k] != (i) && fabs(a->values[k]) >= theta * sqrt(d[i] * d[a->col_indices[k]]))
  for (size_t i = 0; i < n; ++i) {
    int free_nbrs = agg[i] == UINT32_MAX;
    for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1] && free_nbrs; ++k)
      if (STRONG(i, k) && agg[a->col_indices[k]] != UINT32_MAX) free_nbrs = 0;
    if (!free_nbrs) continue;
    agg[i] = (uint32_t)count;
    for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k)
      if (STRONG(i, k)) agg[a->col_indices[k]] = (uint32_t)count;
    ++count;
  }
  memcpy(pass2, agg, sizeof(uint32_t) * n);
  for (size_t i = 0; i < n; ++i) {
    if (agg[i] != UINT32_MAX) continue;
    for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k)
      if (STRONG(i, k) && agg[a->col_indices[k]] != UINT32_MAX) {
        pass2[i] = agg[a->col_indices[k]];
        break;
      }
  }
  memcpy(agg, pass2, sizeof(uint32_t) * n);
  for (size_t i = 0; i < n; ++i) {
    if (agg[i] != UINT32_MAX) continue;
    agg[i] = (uint32_t)count;
    for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k)
      if (STRONG(i, k) && agg[a->col_indices[k]] == UINT32_MAX) agg[a->col_indices[k]] = (uint32_t)count;
    ++count;
  }
#undef STRONG
  free(d), free(pass2);
  return count;
}

/* The prolongator smoother S = I - omega_F D_F^-1 A_F (Vanek et al.): A_F
 * is A with its weak entries (as in aggregate) dropped and added to the
 * diagonal, so rows keep their sums (the constant stays in the smoothed
 * range), D_F its diagonal, omega_F = (4/3) / rho(D_F^-1 A_F). Smoothing
 * with A itself spreads the prolongator over the weak directions too, and
 * the coarse matrices grow (docs/perf.md, "Multigrid": the measurements). */
static int smoothing_operator(const df_ref_csr *a, double theta, df_ref_csr *S) {
  const size_t n = a->rows;
  csr_zero(S);
  double *d = malloc(sizeof(double) * (n ? n : 1)), *df = malloc(sizeof(double) * (n ? n : 1));
  if (!d || !df || csr_alloc(S, n, n, a->row_offsets[n])) {
    free(d), free(df), df_ref_csr_free(S);
    return -1;
  }
  for (size_t i = 0; i < n; ++i) d[i] = diag_of(a, i);
  /* A_F into S: strong entries and the lumped diagonal */
  size_t q = 0;
  for (size_t i = 0; i < n; ++i) {
    double lumped = 0;
    size_t diag_at = SIZE_MAX;
    for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k) {
      const uint32_t j = a->col_indices[k];
      if (j == i) diag_at = q, S->col_indices[q] = j, S->values[q++] = a->values[k];
      else if (fabs(a->values[k]) >= theta * sqrt(fabs(d[i] * d[j]))) S->col_indices[q] = j, S->values[q++] = a->values[k];
      else lumped += a->values[k];
    }
    if (diag_at != SIZE_MAX) S->values[diag_at] += lumped;
    df[i] = diag_at != SIZE_MAX && S->values[diag_at] != 0 ? 1.0 / S->values[diag_at] : 0.0;
    S->row_offsets[i + 1] = (uint32_t)q;
  }
  const double omega = (4.0 / 3.0) / spectral_radius(S, df);
  for (size_t i = 0; i < n; ++i)
    for (uint32_t k = S->row_offsets[i]; k < S->row_offsets[i + 1]; ++k)
      S->values[k] = (S->col_indices[k] == i ? 1.0 : 0.0) - omega * df[i] * S->values[k];
  free(d), free(df);
  return 0;
}

void df_amg_destroy(df_amg *g) {
  if (!g) return;
  for (int l = 0; l < g->levels; ++l) {
    if (l > 0) df_ref_csr_free(&g->lv[l].A);
    df_ref_csr_free(&g->lv[l].P), df_ref_csr_free(&g->lv[l].R);
    free(g->lv[l].wdinv);
  }
  df_ref_csr_free(&g->coarse_inverse);
  free(g);
}

df_ref_code df_ref_amg_build(const df_ref_csr *a, df_amg **out, df_ref_where *where) {
  *out = NULL;
  df_ref_where here = {-1, 0, 0, 0};
  if (!where) where = &here;
  df_amg *g = calloc(1, sizeof *g);
  if (!g) return where->level = 0, DF_REF_OUT_OF_MEMORY;
  g->lv[0].A = *a; /* borrowed: level 0 is the caller's matrix */
  df_ref_code st = DF_REF_OK;
  int l = 0;
  for (;; ++l) {
    df_amg_level *L = &g->lv[l];
    const size_t n = L->A.rows;
    g->levels = l + 1;
    L->wdinv = malloc(sizeof(double) * (n ? n : 1));
    if (!L->wdinv) goto oom;
    for (size_t i = 0; i < n; ++i) {
      double d = diag_of(&L->A, i);
      if (!(d > 0)) {
        *where = (df_ref_where){l, i, n, d};
        st = DF_REF_NOT_SPD;
        goto fail;
      }
      L->wdinv[i] = 1.0 / d;
    }
    const double omega = (4.0 / 3.0) / spectral_radius(&L->A, L->wdinv);
    if (n <= AMG_MAX_COARSE || l + 1 == DF_AMG_MAX_LEVELS) {
      for (size_t i = 0; i < n; ++i) L->wdinv[i] *= omega;
      break;
    }
    uint32_t *agg = malloc(sizeof(uint32_t) * n);
    if (!agg) goto oom;
    const double theta = AMG_THETA * pow(0.5, l); /* Vanek et al.'s 0.08 (1/2)^l */
    size_t nc = aggregate(&L->A, theta, agg);
    if (nc == 0 || (double)nc > AMG_STALL * (double)n) { /* coarsening stalled: solve this level directly */
      free(agg);
      for (size_t i = 0; i < n; ++i) L->wdinv[i] *= omega;
      if (n > 4 * AMG_MAX_COARSE) {
        *where = (df_ref_where){l, 0, n, 0};
        st = DF_REF_STALLED;
        goto fail;
      }
      break;
    }
    /* tentative prolongator T (piecewise constant, unit columns), then
       P = (I - omega_F D_F^-1 A_F) T with the filtered matrix A_F */
    size_t *size = calloc(nc, sizeof(size_t));
    df_ref_csr T;
    csr_zero(&T);
    if (!size || csr_alloc(&T, n, nc, n)) {
      free(agg), free(size), df_ref_csr_free(&T);
      goto oom;
    }
    for (size_t i = 0; i < n; ++i) size[agg[i]]++;
    for (size_t i = 0; i < n; ++i)
      T.row_offsets[i + 1] = (uint32_t)(i + 1), T.col_indices[i] = agg[i], T.values[i] = 1.0 / sqrt((double)size[agg[i]]);
    free(agg), free(size);
    df_ref_csr S; /* I - omega_F D_F^-1 A_F */
    if (smoothing_operator(&L->A, theta, &S)) {
      df_ref_csr_free(&T);
      goto oom;
    }
    int bad = csr_mul(&S, &T, &L->P);
    df_ref_csr_free(&S), df_ref_csr_free(&T);
    if (bad || df_ref_csr_transpose(&L->P, &L->R)) goto oom;
    df_ref_csr AP;
    if (csr_mul(&L->A, &L->P, &AP)) goto oom;
    bad = csr_mul(&L->R, &AP, &g->lv[l + 1].A);
    df_ref_csr_free(&AP);
    if (bad) goto oom;
    for (size_t i = 0; i < n; ++i) L->wdinv[i] *= omega; /* the smoother's weights */
  }
  /* the coarsest level: its dense inverse, as a (full) CSR matrix */
  {
    const df_ref_csr *A = &g->lv[g->levels - 1].A;
    const size_t n = A->rows;
    double *D = calloc(n ? n * n : 1, sizeof(double));
    if (!D || csr_alloc(&g->coarse_inverse, n, n, n * n)) {
      free(D);
      goto oom;
    }
    for (size_t i = 0; i < n; ++i)
      for (uint32_t k = A->row_offsets[i]; k < A->row_offsets[i + 1]; ++k) D[i * n + A->col_indices[k]] = A->values[k];
    lapack_int info = n ? LAPACKE_dpotrf(LAPACK_ROW_MAJOR, 'L', (lapack_int)n, D, (lapack_int)n) : 0;
    if (info == 0 && n) info = LAPACKE_dpotri(LAPACK_ROW_MAJOR, 'L', (lapack_int)n, D, (lapack_int)n);
    if (info != 0) {
      free(D);
      *where = (df_ref_where){g->levels - 1, 0, n, 0};
      st = DF_REF_COARSE_NOT_SPD;
      goto fail;
    }
    for (size_t i = 0; i < n; ++i) {
      g->coarse_inverse.row_offsets[i + 1] = (uint32_t)((i + 1) * n);
      for (size_t j = 0; j < n; ++j)
        g->coarse_inverse.col_indices[i * n + j] = (uint32_t)j,
        g->coarse_inverse.values[i * n + j] = j <= i ? D[i * n + j] : D[j * n + i]; /* the lower triangle holds it */
    }
    free(D);
  }
  *out = g;
  return DF_REF_OK;
oom:
  *where = (df_ref_where){l + 1, 0, 0, 0};
  st = DF_REF_OUT_OF_MEMORY;
fail:
  df_amg_destroy(g);
  return st;
}

/* ---------------------------------------------------- the V-cycle (double) */

static void spmv3(const df_ref_csr *a, const double *x, double *y, int add) {
  for (size_t i = 0; i < a->rows; ++i) {
    double s[3] = {0, 0, 0};
    for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k)
      for (int c = 0; c < 3; ++c) s[c] += a->values[k] * x[3 * (size_t)a->col_indices[k] + (size_t)c];
    for (int c = 0; c < 3; ++c) y[3 * i + (size_t)c] = (add ? y[3 * i + (size_t)c] : 0) + s[c];
  }
}

/* x = cycle(l, b): the same sequence of operations as the device cycle in
 * host/solve/. */
static void cycle(const df_amg *g, int l, const double *b, double *x, double *work) {
  if (l == g->levels - 1) {
    spmv3(&g->coarse_inverse, b, x, 0);
    return;
  }
  const df_amg_level *L = &g->lv[l];
  const size_t n = L->A.rows, nc = g->lv[l + 1].A.rows;
  double *r = work, *bc = r + 3 * n, *xc = bc + 3 * nc, *next = xc + 3 * nc;
  for (size_t i = 0; i < n; ++i) /* pre-smoothing: one Jacobi sweep from 0 */
    for (int c = 0; c < 3; ++c) x[3 * i + (size_t)c] = L->wdinv[i] * b[3 * i + (size_t)c];
  spmv3(&L->A, x, r, 0);
  for (size_t i = 0; i < 3 * n; ++i) r[i] = b[i] - r[i];
  spmv3(&L->R, r, bc, 0);
  cycle(g, l + 1, bc, xc, next);
  spmv3(&L->P, xc, x, 1);
  spmv3(&L->A, x, r, 0); /* post-smoothing: x += w D^-1 (b - A x) */
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) x[3 * i + (size_t)c] += L->wdinv[i] * (b[3 * i + (size_t)c] - r[3 * i + (size_t)c]);
}

size_t df_amg_work_size(const df_amg *g) {
  size_t s = 0;
  for (int l = 0; l < g->levels; ++l) s += 9 * g->lv[l].A.rows;
  return s;
}

void df_ref_amg_apply(const df_amg *g, const double *r, double *z, double *work) { cycle(g, 0, r, z, work); }
