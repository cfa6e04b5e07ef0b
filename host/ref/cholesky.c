/* Sparse Cholesky: nested dissection order, elimination tree, column
 * counts and pattern (the analysis host/solve/supernodal.c shares),
 * up-looking numeric factorisation, triangular solves. */
#include "cholesky.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct keyed {
  float key;
  uint32_t id;
} keyed;

static int by_key(const void *pa, const void *pb) {
  const keyed *a = pa, *b = pb;
  return a->key < b->key ? -1 : a->key > b->key ? 1 : (a->id > b->id) - (a->id < b->id);
}

typedef struct nd_state {
  const df_ref_csr *a;
  const float *points;
  uint32_t *perm, *tag, stamp;
  size_t filled;
  keyed *keys;
} nd_state;

/* Orders ids[0..count) into perm: the two halves of a median cut, then the
 * vertices of the first half that touch the second (the separator). */
static void nd(nd_state *s, uint32_t *ids, size_t count) {
  if (count <= 8) { /* measured at 10^5 vertices: 64 gave 10% more fill */
    memcpy(s->perm + s->filled, ids, sizeof(uint32_t) * count);
    s->filled += count;
    return;
  }
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < count; ++i)
    for (int c = 0; c < 3; ++c) {
      const float x = s->points[3 * (size_t)ids[i] + c];
      lo[c] = x < lo[c] ? x : lo[c], hi[c] = x > hi[c] ? x : hi[c];
    }
  int axis = 0;
  for (int c = 1; c < 3; ++c)
    if (hi[c] - lo[c] > hi[axis] - lo[axis]) axis = c;
  for (size_t i = 0; i < count; ++i) s->keys[i] = (keyed){s->points[3 * (size_t)ids[i] + axis], ids[i]};
  qsort(s->keys, count, sizeof *s->keys, by_key);
  const size_t half = count / 2;
  for (size_t i = 0; i < count; ++i) ids[i] = s->keys[i].id;
  const uint32_t right = ++s->stamp;
  for (size_t i = half; i < count; ++i) s->tag[ids[i]] = right;
  /* the first half's vertices next to the second go to the end of it */
  size_t kept = 0, sep = half;
  uint32_t *scratch = (uint32_t *)s->keys; /* free again: keys are not read below */
  for (size_t i = 0; i < half; ++i) {
    const uint32_t v = ids[i];
    int touches = 0;
    for (uint32_t p = s->a->row_offsets[v]; p < s->a->row_offsets[v + 1] && !touches; ++p)
      touches = s->tag[s->a->col_indices[p]] == right;
    if (touches)
      scratch[--sep] = v;
    else
      ids[kept++] = v;
  }
  const size_t nsep = half - sep;
  uint32_t *sepv = malloc(sizeof(uint32_t) * (nsep ? nsep : 1));
  if (!sepv) { /* keep going unordered: correct, just more fill */
    memcpy(s->perm + s->filled, ids, sizeof(uint32_t) * kept);
    s->filled += kept;
    memcpy(s->perm + s->filled, scratch + sep, sizeof(uint32_t) * nsep);
    s->filled += nsep;
    memcpy(s->perm + s->filled, ids + half, sizeof(uint32_t) * (count - half));
    s->filled += count - half;
    return;
  }
  memcpy(sepv, scratch + sep, sizeof(uint32_t) * nsep);
  nd(s, ids, kept);
  nd(s, ids + half, count - half);
  memcpy(s->perm + s->filled, sepv, sizeof(uint32_t) * nsep);
  s->filled += nsep;
  free(sepv);
}

int df_ref_nd_order(const df_ref_csr *a, const float *points, uint32_t *perm) {
  const size_t n = a->rows;
  nd_state s = {a, points, perm, calloc(n ? n : 1, sizeof(uint32_t)), 0, 0, malloc(sizeof(keyed) * (n ? n : 1))};
  uint32_t *ids = malloc(sizeof(uint32_t) * (n ? n : 1));
  const int ok = s.tag && s.keys && ids;
  if (ok) {
    for (size_t i = 0; i < n; ++i) ids[i] = (uint32_t)i;
    nd(&s, ids, n);
  }
  free(s.tag), free(s.keys), free(ids);
  return ok ? 0 : -1;
}

void df_ref_cholesky_free(df_ref_cholesky *c) {
  free(c->perm), free(c->pinv), free(c->col_offsets), free(c->row_indices), free(c->values);
  memset(c, 0, sizeof *c);
}

/* The pattern of row k of L, topologically ordered in s[top..n): the
 * elimination-tree paths from the upper entries of C's column k, each
 * stopped where an earlier one went (marks: w[i] == k). */
static size_t ereach(const df_ref_csr *a, const uint32_t *perm, const uint32_t *pinv, size_t k, const uint32_t *parent,
                     uint32_t *s, uint32_t *w, uint32_t *stack) {
  const size_t n = a->rows;
  size_t top = n;
  w[k] = (uint32_t)k;
  const uint32_t row = perm[k];
  for (uint32_t p = a->row_offsets[row]; p < a->row_offsets[row + 1]; ++p) {
    uint32_t i = pinv[a->col_indices[p]];
    if (i > k) continue;
    size_t len = 0;
    for (; w[i] != k; i = parent[i]) stack[len++] = i, w[i] = (uint32_t)k;
    while (len > 0) s[--top] = stack[--len];
  }
  return top;
}

df_ref_code df_ref_cholesky_analyse(const df_ref_csr *a, const uint32_t *perm_in, df_ref_cholesky *out,
                                    uint32_t *parent) {
  const size_t n = a->rows;
  memset(out, 0, sizeof *out);
  out->n = n;
  const size_t n1 = n ? n : 1;
  uint32_t *pinv = out->pinv = malloc(sizeof(uint32_t) * n1), *anc = malloc(sizeof(uint32_t) * n1),
           *s = malloc(sizeof(uint32_t) * n1), *stack = malloc(sizeof(uint32_t) * n1), *w = malloc(sizeof(uint32_t) * n1);
  size_t *next = malloc(sizeof(size_t) * n1);
  out->perm = malloc(sizeof(uint32_t) * n1);
  out->col_offsets = calloc(n + 1, sizeof(size_t));
  df_ref_code rc = DF_REF_OK;
  if (!pinv || !anc || !s || !stack || !w || !next || !out->perm || !out->col_offsets) {
    rc = DF_REF_OUT_OF_MEMORY;
    goto done;
  }
  memcpy(out->perm, perm_in, sizeof(uint32_t) * n);
  for (size_t k = 0; k < n; ++k) pinv[out->perm[k]] = (uint32_t)k;
  /* the elimination tree, with path compression through anc */
  const uint32_t none = UINT32_MAX;
  for (size_t k = 0; k < n; ++k) {
    parent[k] = none, anc[k] = none;
    const uint32_t row = out->perm[k];
    for (uint32_t p = a->row_offsets[row]; p < a->row_offsets[row + 1]; ++p) {
      uint32_t i = pinv[a->col_indices[p]], inext;
      for (; i != none && i < k; i = inext) {
        inext = anc[i], anc[i] = (uint32_t)k;
        if (inext == none) parent[i] = (uint32_t)k;
      }
    }
  }
  /* column counts: row k's pattern puts one entry in each column it names.
     A root's parent is `none`, never reached: ereach stops at k first. */
  for (size_t k = 0; k < n; ++k) w[k] = none;
  size_t *cnt = out->col_offsets + 1;
  for (size_t k = 0; k < n; ++k) {
    cnt[k] += 1;
    for (size_t t = ereach(a, out->perm, pinv, k, parent, s, w, stack); t < n; ++t) cnt[s[t]] += 1;
  }
  for (size_t k = 0; k < n; ++k) out->col_offsets[k + 1] += out->col_offsets[k];
  const size_t nnz = out->col_offsets[n];
  out->row_indices = malloc(sizeof(uint32_t) * (nnz ? nnz : 1));
  out->values = malloc(sizeof(double) * (nnz ? nnz : 1));
  if (!out->row_indices || !out->values) {
    rc = DF_REF_OUT_OF_MEMORY;
    goto done;
  }
  /* the pattern, row by row: each column's rows come ascending, its
     diagonal first (row k reaches columns i < k only) */
  for (size_t k = 0; k < n; ++k) w[k] = none, next[k] = out->col_offsets[k];
  for (size_t k = 0; k < n; ++k) {
    for (size_t t = ereach(a, out->perm, pinv, k, parent, s, w, stack); t < n; ++t)
      out->row_indices[next[s[t]]++] = (uint32_t)k;
    out->row_indices[next[k]++] = (uint32_t)k;
  }
done:
  free(anc), free(s), free(stack), free(w), free(next);
  if (rc) df_ref_cholesky_free(out);
  return rc;
}

df_ref_code df_ref_cholesky_factor(const df_ref_csr *a, const uint32_t *perm_in, df_ref_cholesky *out,
                                   df_ref_where *where) {
  const size_t n = a->rows, n1 = n ? n : 1;
  uint32_t *parent = malloc(sizeof(uint32_t) * n1);
  if (!parent) return memset(out, 0, sizeof *out), DF_REF_OUT_OF_MEMORY;
  df_ref_code rc = df_ref_cholesky_analyse(a, perm_in, out, parent);
  if (rc) return free(parent), rc;
  const uint32_t *pinv = out->pinv;
  uint32_t *s = malloc(sizeof(uint32_t) * n1), *stack = malloc(sizeof(uint32_t) * n1), *w = malloc(sizeof(uint32_t) * n1);
  size_t *next = malloc(sizeof(size_t) * n1);
  double *x = calloc(n1, sizeof(double));
  if (!s || !stack || !w || !next || !x) {
    rc = DF_REF_OUT_OF_MEMORY;
    goto done;
  }
  for (size_t k = 0; k < n; ++k) w[k] = UINT32_MAX, next[k] = out->col_offsets[k];
  size_t *Lp = out->col_offsets;
  uint32_t *Li = out->row_indices;
  double *Lx = out->values;
  for (size_t k = 0; k < n; ++k) {
    size_t top = ereach(a, out->perm, pinv, k, parent, s, w, stack);
    const uint32_t row = out->perm[k];
    for (uint32_t p = a->row_offsets[row]; p < a->row_offsets[row + 1]; ++p) {
      const uint32_t i = pinv[a->col_indices[p]];
      if (i <= k) x[i] += a->values[p];
    }
    double d = x[k];
    x[k] = 0;
    for (; top < n; ++top) { /* L(k, i) for i in the pattern, by a sparse triangular solve */
      const uint32_t i = s[top];
      const double lki = x[i] / Lx[Lp[i]];
      x[i] = 0;
      for (size_t p = Lp[i] + 1; p < next[i]; ++p) x[Li[p]] -= Lx[p] * lki;
      d -= lki * lki;
      Lx[next[i]++] = lki; /* at row k of column i: the analysis put it there */
    }
    if (!(d > 0)) {
      rc = DF_REF_NOT_SPD;
      if (where) *where = (df_ref_where){0, row, k, d};
      goto done;
    }
    Lx[next[k]++] = sqrt(d);
  }
done:
  free(parent), free(s), free(stack), free(w), free(next), free(x);
  if (rc) df_ref_cholesky_free(out);
  return rc;
}

/* Column j of the forward solve L y' = y. */
static inline void forward_col(const df_ref_cholesky *c, const size_t k, size_t j, double *y) {
  const size_t *Lp = c->col_offsets;
  const uint32_t *Li = c->row_indices;
  const double *Lx = c->values;
  double *yj = y + k * j;
  const double inv = 1.0 / Lx[Lp[j]];
  for (size_t r = 0; r < k; ++r) yj[r] *= inv;
  for (size_t p = Lp[j] + 1; p < Lp[j + 1]; ++p) {
    double *yi = y + k * (size_t)Li[p];
    const double l = Lx[p];
    for (size_t r = 0; r < k; ++r) yi[r] -= l * yj[r];
  }
}

/* The solve for a compile-time k (the dispatcher below passes constants:
 * the loops over right-hand sides unroll into vector registers); the
 * forward solve over cols[0..ncols) ascending, or every column (cols NULL). */
static inline void solve_k(const df_ref_cholesky *c, const size_t k, const double *b, double *x, double *y,
                           const uint32_t *cols, size_t ncols) {
  const size_t n = c->n;
  const size_t *Lp = c->col_offsets;
  const uint32_t *Li = c->row_indices;
  const double *Lx = c->values;
  for (size_t i = 0; i < n; ++i) memcpy(y + k * i, b + k * (size_t)c->perm[i], sizeof(double) * k);
  for (size_t q = 0, nq = cols ? ncols : n; q < nq; ++q) forward_col(c, k, cols ? cols[q] : q, y);
  for (size_t j = n; j-- > 0;) { /* L^T z = y' */
    double *yj = y + k * j;
    for (size_t p = Lp[j] + 1; p < Lp[j + 1]; ++p) {
      const double *yi = y + k * (size_t)Li[p];
      const double l = Lx[p];
      for (size_t r = 0; r < k; ++r) yj[r] -= l * yi[r];
    }
    const double inv = 1.0 / Lx[Lp[j]];
    for (size_t r = 0; r < k; ++r) yj[r] *= inv;
  }
  for (size_t i = 0; i < n; ++i) memcpy(x + k * (size_t)c->perm[i], y + k * i, sizeof(double) * k);
}

/* The solve's dispatch on k (constants for the common counts). */
static void solve_any(const df_ref_cholesky *c, size_t k, const double *b, double *x, double *y, const uint32_t *cols,
                      size_t ncols) {
  switch (k) {
    case 1: solve_k(c, 1, b, x, y, cols, ncols); break;
    case 2: solve_k(c, 2, b, x, y, cols, ncols); break;
    case 3: solve_k(c, 3, b, x, y, cols, ncols); break;
    case 4: solve_k(c, 4, b, x, y, cols, ncols); break;
    case 5: solve_k(c, 5, b, x, y, cols, ncols); break;
    case 6: solve_k(c, 6, b, x, y, cols, ncols); break;
    case 7: solve_k(c, 7, b, x, y, cols, ncols); break;
    case 8: solve_k(c, 8, b, x, y, cols, ncols); break;
    case 9: solve_k(c, 9, b, x, y, cols, ncols); break;
    case 10: solve_k(c, 10, b, x, y, cols, ncols); break;
    case 11: solve_k(c, 11, b, x, y, cols, ncols); break;
    case 12: solve_k(c, 12, b, x, y, cols, ncols); break;
    case 16: solve_k(c, 16, b, x, y, cols, ncols); break;
    default: solve_k(c, k, b, x, y, cols, ncols); break;
  }
}

void df_ref_cholesky_solve(const df_ref_cholesky *c, size_t k, const double *b, double *x, double *y) {
  solve_any(c, k, b, x, y, NULL, 0);
}

static int by_u32(const void *pa, const void *pb) {
  const uint32_t a = *(const uint32_t *)pa, b = *(const uint32_t *)pb;
  return (a > b) - (a < b);
}

void df_ref_cholesky_solve_sparse(const df_ref_cholesky *c, size_t k, const uint32_t *rows, size_t nrows,
                                  const double *b, double *x, double *work, uint8_t *mark, uint32_t *cols) {
  size_t nc = 0;
  for (size_t q = 0; q < nrows; ++q) /* each row's tree path, up to where an earlier one went */
    for (uint32_t j = c->pinv[rows[q]]; !mark[j];) {
      mark[j] = 1, cols[nc++] = j;
      const size_t p = c->col_offsets[j] + 1;
      if (p == c->col_offsets[j + 1]) break; /* a root */
      j = c->row_indices[p];
    }
  qsort(cols, nc, sizeof *cols, by_u32);
  for (size_t q = 0; q < nc; ++q) mark[cols[q]] = 0;
  solve_any(c, k, b, x, work, cols, nc);
}
