/* Handle sets and host CSR algebra for the editing solvers (editing.h). */
#include "edit/editing.h"
#include "solve/spmat.h"

#include <stdlib.h>
#include <string.h>

static uint32_t find(uint32_t *p, uint32_t i) {
  while (p[i] != i) p[i] = p[p[i]], i = p[i];
  return i;
}

df_status df_components(df_context *ctx, const df_csr *L, uint32_t **out) {
  size_t n = L->rows;
  uint32_t *c = malloc(sizeof(uint32_t) * (n ? n : 1));
  if (!c) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for components");
  for (size_t i = 0; i < n; ++i) c[i] = (uint32_t)i;
  for (size_t i = 0; i < n; ++i)
    for (uint32_t k = L->row_offsets[i]; k < L->row_offsets[i + 1]; ++k) {
      uint32_t r1 = find(c, (uint32_t)i), r2 = find(c, L->col_indices[k]);
      if (r1 != r2) c[r1 > r2 ? r1 : r2] = r1 < r2 ? r1 : r2;
    }
  for (size_t i = 0; i < n; ++i) c[i] = find(c, (uint32_t)i);
  *out = c;
  return DF_OK;
}

void df_constraints_free(df_constraints *c) {
  if (!c) return;
  free(c->fixed), free(c->handles), free(c->free_of), free(c->free_list);
  memset(c, 0, sizeof *c);
}

static int has_edge(const df_csr *L, size_t i) {
  for (uint32_t k = L->row_offsets[i]; k < L->row_offsets[i + 1]; ++k)
    if (L->col_indices[k] != i) return 1;
  return 0;
}

df_status df_constraints_build(df_context *ctx, const char *who, const df_csr *L, const uint32_t *component,
                               const uint32_t *handles, size_t count, df_constraints *out) {
  memset(out, 0, sizeof *out);
  const size_t n = L->rows;
  if (count == 0 || !handles)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "%s: no handles: with nothing fixed the system is singular (the mesh could translate freely)", who);
  df_constraints c = {n, 0, count, 0, calloc(n ? n : 1, 1), malloc(sizeof(uint32_t) * count),
                      malloc(sizeof(uint32_t) * (n ? n : 1)), malloc(sizeof(uint32_t) * (n ? n : 1))};
  uint8_t *covered = calloc(n ? n : 1, 1);
  if (!c.fixed || !c.handles || !c.free_of || !c.free_list || !covered) {
    free(covered);
    df_constraints_free(&c);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for the handles", who);
  }
  df_status st = DF_OK;
  for (size_t k = 0; k < count && !st; ++k) {
    if (handles[k] >= n)
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: handle %zu is vertex %u, not below the vertex count %zu", who, k,
                   handles[k], n);
    else if (c.fixed[handles[k]])
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: handle %zu: vertex %u is listed twice", who, k, handles[k]);
    else
      c.fixed[handles[k]] = 1, covered[component[handles[k]]] = 1, c.handles[k] = handles[k];
  }
  for (size_t i = 0; i < n && !st; ++i) {
    if (!has_edge(L, i)) {
      if (!c.fixed[i]) c.fixed[i] = 2, ++c.isolated;
      continue;
    }
    if (!covered[component[i]]) {
      size_t size = 0;
      for (size_t j = 0; j < n; ++j) size += component[j] == component[i];
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "%s: the connected component of vertex %zu (%zu vertices) has no handle: the system is singular "
                   "there",
                   who, i, size);
    }
  }
  free(covered);
  if (st) {
    df_constraints_free(&c);
    return st;
  }
  for (size_t i = 0; i < n; ++i) {
    c.free_of[i] = c.fixed[i] ? UINT32_MAX : (uint32_t)c.nfree;
    if (!c.fixed[i]) c.free_list[c.nfree++] = (uint32_t)i;
  }
  *out = c;
  return DF_OK;
}

df_status df_csr_restrict(df_context *ctx, const df_csr *a, const uint32_t *rows, size_t nrows, const uint32_t *col_map,
                          size_t ncols, df_csr *out) {
  memset(out, 0, sizeof *out);
  size_t nnz = 0;
  for (size_t r = 0; r < nrows; ++r) nnz += a->row_offsets[rows[r] + 1] - a->row_offsets[rows[r]];
  out->rows = nrows, out->cols = ncols;
  out->row_offsets = calloc(nrows + 1, sizeof(uint32_t));
  out->col_indices = malloc(sizeof(uint32_t) * (nnz ? nnz : 1));
  out->values = malloc(sizeof(double) * (nnz ? nnz : 1));
  if (!out->row_offsets || !out->col_indices || !out->values) {
    df_csr_free(out);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "out of memory restricting a %zu-entry matrix", nnz);
  }
  size_t k = 0;
  for (size_t r = 0; r < nrows; ++r) {
    for (uint32_t q = a->row_offsets[rows[r]]; q < a->row_offsets[rows[r] + 1]; ++q) {
      uint32_t c = col_map ? col_map[a->col_indices[q]] : a->col_indices[q];
      if (c != UINT32_MAX) out->col_indices[k] = c, out->values[k] = a->values[q], ++k;
    }
    out->row_offsets[r + 1] = (uint32_t)k;
  }
  return DF_OK;
}

df_status df_csr_transpose(df_context *ctx, const df_csr *a, df_csr *out) {
  df_ref_csr t = {0};
  if (df_ref_csr_transpose(DF_REF_CSR(a), &t)) {
    memset(out, 0, sizeof *out);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "out of memory transposing a %zu-entry matrix",
                   (size_t)a->row_offsets[a->rows]);
  }
  *out = df_csr_of_ref(&t);
  return DF_OK;
}

static int cmp_u32(const void *x, const void *y) {
  uint32_t a = *(const uint32_t *)x, b = *(const uint32_t *)y;
  return (a > b) - (a < b);
}

df_status df_csr_ata(df_context *ctx, const df_csr *a, df_csr *out) {
  memset(out, 0, sizeof *out);
  df_csr at;
  df_status st = df_csr_transpose(ctx, a, &at);
  if (st) return st;
  const size_t n = a->cols;
  double *acc = calloc(n ? n : 1, sizeof(double));
  uint32_t *mark = malloc(sizeof(uint32_t) * (n ? n : 1)), *cols = malloc(sizeof(uint32_t) * (n ? n : 1));
  size_t cap = 16 * (n ? n : 1), nnz = 0;
  out->rows = out->cols = n;
  out->row_offsets = calloc(n + 1, sizeof(uint32_t));
  out->col_indices = malloc(sizeof(uint32_t) * cap);
  out->values = malloc(sizeof(double) * cap);
  if (!acc || !mark || !cols || !out->row_offsets || !out->col_indices || !out->values) goto nomem;
  for (size_t i = 0; i < n; ++i) mark[i] = UINT32_MAX;
  for (size_t i = 0; i < n; ++i) {
    /* row i of a^T a = sum over rows r of a with a_ri != 0 of a_ri * a_r */
    size_t nc = 0;
    for (uint32_t k = at.row_offsets[i]; k < at.row_offsets[i + 1]; ++k) {
      uint32_t r = at.col_indices[k];
      double ari = at.values[k];
      for (uint32_t q = a->row_offsets[r]; q < a->row_offsets[r + 1]; ++q) {
        uint32_t j = a->col_indices[q];
        if (mark[j] != i) mark[j] = (uint32_t)i, acc[j] = 0, cols[nc++] = j;
        acc[j] += ari * a->values[q];
      }
    }
    qsort(cols, nc, sizeof(uint32_t), cmp_u32);
    if (nnz + nc > cap) {
      while (nnz + nc > cap) cap *= 2;
      uint32_t *ci = realloc(out->col_indices, sizeof(uint32_t) * cap);
      if (!ci) goto nomem;
      out->col_indices = ci;
      double *v = realloc(out->values, sizeof(double) * cap);
      if (!v) goto nomem;
      out->values = v;
    }
    for (size_t k = 0; k < nc; ++k) out->col_indices[nnz] = cols[k], out->values[nnz] = acc[cols[k]], ++nnz;
    if (nnz > UINT32_MAX) goto nomem;
    out->row_offsets[i + 1] = (uint32_t)nnz;
  }
  free(acc), free(mark), free(cols);
  df_csr_free(&at);
  return DF_OK;
nomem:
  free(acc), free(mark), free(cols);
  df_csr_free(&at);
  df_csr_free(out);
  return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "out of memory forming A^T A (%zu columns)", n);
}
