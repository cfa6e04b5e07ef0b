/* Supernodal left-looking Cholesky (supernodal.h has the method). */
#include "solve/supernodal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Columns per supernode at most: a longer run of nested columns is cut
 * (any cut keeps the patterns nested), which bounds the dense block at
 * rows x SN_MAX_COLS doubles. */
#define SN_MAX_COLS 256

/* C (mr x nt by columns) = T T^T's first nt columns, T (mr x K by
 * columns), at and below the diagonal (above it: whatever the blocks give).
 * Blocks of 4 rows x 2 columns in eight running sums over K: each T entry
 * loaded serves two products, and no sum waits on the one before. */
static void update_block(const double *T, size_t mr, size_t nt, size_t K, double *C) {
  for (size_t c = 0; c < nt; c += 2) {
    const int two = c + 1 < nt;
    size_t q = c;
    for (; q + 4 <= mr; q += 4) {
      double s00 = 0, s10 = 0, s20 = 0, s30 = 0, s01 = 0, s11 = 0, s21 = 0, s31 = 0;
      for (size_t k = 0; k < K; ++k) {
        const double *t = T + k * mr;
        const double b0 = t[c], b1 = two ? t[c + 1] : 0, a0 = t[q], a1 = t[q + 1], a2 = t[q + 2], a3 = t[q + 3];
        s00 += a0 * b0, s10 += a1 * b0, s20 += a2 * b0, s30 += a3 * b0;
        s01 += a0 * b1, s11 += a1 * b1, s21 += a2 * b1, s31 += a3 * b1;
      }
      double *c0 = C + c * mr + q;
      c0[0] = s00, c0[1] = s10, c0[2] = s20, c0[3] = s30;
      if (two) c0[mr] = s01, c0[mr + 1] = s11, c0[mr + 2] = s21, c0[mr + 3] = s31;
    }
    for (; q < mr; ++q) {
      double s0 = 0, s1 = 0;
      for (size_t k = 0; k < K; ++k) s0 += T[k * mr + q] * T[k * mr + c], s1 += two ? T[k * mr + q] * T[k * mr + c + 1] : 0;
      C[c * mr + q] = s0;
      if (two) C[(c + 1) * mr + q] = s1;
    }
  }
}

df_ref_code df_supernodal_factor(const df_ref_csr *a, const uint32_t *perm, df_ref_cholesky *out, df_ref_where *where) {
  return df_supernodal_factor_cut(a, perm, SN_MAX_COLS, out, where);
}

df_ref_code df_supernodal_factor_cut(const df_ref_csr *a, const uint32_t *perm, size_t max_cols, df_ref_cholesky *out,
                                     df_ref_where *where) {
  const size_t n = a->rows, n1 = n ? n : 1;
  if (max_cols < 1 || max_cols > SN_MAX_COLS) max_cols = SN_MAX_COLS;
  const uint32_t none = UINT32_MAX;
  uint32_t *parent = malloc(sizeof(uint32_t) * n1);
  if (!parent) return memset(out, 0, sizeof *out), DF_REF_OUT_OF_MEMORY;
  df_ref_code rc = df_ref_cholesky_analyse(a, perm, out, parent);
  if (rc) return free(parent), rc;
  const size_t *Lp = out->col_offsets;
  const uint32_t *Li = out->row_indices;
  double *Lx = out->values;
  uint32_t *first = malloc(sizeof(uint32_t) * (n + 1)), *sn_of = malloc(sizeof(uint32_t) * n1),
           *pinv = malloc(sizeof(uint32_t) * n1), *rmap = malloc(sizeof(uint32_t) * n1);
  uint32_t *head = NULL, *link = NULL;
  size_t *pos = NULL;
  double *W = NULL, *T = NULL, *acc = NULL;
  if (!first || !sn_of || !pinv || !rmap) {
    rc = DF_REF_OUT_OF_MEMORY;
    goto done;
  }
  /* supernodes: column j joins j - 1's when j - 1's pattern is {j - 1} and j's */
  size_t ns = 0, block = 1, rows_max = 1, cols_max = 1;
  for (size_t j = 0; j < n; ++j) {
    const size_t cnt = Lp[j + 1] - Lp[j];
    if (!(j > 0 && parent[j - 1] == j && Lp[j] - Lp[j - 1] == cnt + 1 && j - first[ns - 1] < max_cols))
      first[ns++] = (uint32_t)j;
    sn_of[j] = (uint32_t)(ns - 1);
    pinv[perm[j]] = (uint32_t)j;
  }
  first[ns] = (uint32_t)n;
  for (size_t s = 0; s < ns; ++s) {
    const size_t m = Lp[first[s] + 1] - Lp[first[s]], nc = first[s + 1] - first[s];
    if (m * nc > block) block = m * nc;
    if (m > rows_max) rows_max = m;
    if (nc > cols_max) cols_max = nc;
  }
  head = malloc(sizeof(uint32_t) * (ns ? ns : 1)), link = malloc(sizeof(uint32_t) * (ns ? ns : 1));
  pos = malloc(sizeof(size_t) * (ns ? ns : 1));
  /* acc holds an update's C: a descendant's rows x the target's columns */
  W = malloc(sizeof(double) * block), T = malloc(sizeof(double) * block), acc = malloc(sizeof(double) * rows_max * cols_max);
  if (!head || !link || !pos || !W || !T || !acc) {
    rc = DF_REF_OUT_OF_MEMORY;
    goto done;
  }
  for (size_t s = 0; s < ns; ++s) head[s] = none;
  for (size_t s = 0; s < ns; ++s) {
    const size_t f = first[s], l = first[s + 1] - 1, nc = l - f + 1, m = Lp[f + 1] - Lp[f];
    const uint32_t *rows = Li + Lp[f];
    for (size_t p = 0; p < m; ++p) rmap[rows[p]] = (uint32_t)p;
    /* W (m x nc, by columns): A's columns f..l at and below the diagonal */
    memset(W, 0, sizeof(double) * m * nc);
    for (size_t c = 0; c < nc; ++c) {
      const uint32_t row = perm[f + c];
      for (uint32_t p = a->row_offsets[row]; p < a->row_offsets[row + 1]; ++p) {
        const uint32_t i = pinv[a->col_indices[p]];
        if (i >= f + c) W[m * c + rmap[i]] += a->values[p];
      }
    }
    /* less L_D L_D^T from each earlier supernode D whose rows reach f..l */
    for (uint32_t d = head[s], dn; d != none; d = dn) {
      dn = link[d];
      const size_t fd = first[d], ncd = first[d + 1] - fd, md = Lp[fd + 1] - Lp[fd], p1 = pos[d];
      const uint32_t *rd = Li + Lp[fd];
      size_t p2 = p1;
      while (p2 < md && rd[p2] <= l) ++p2;
      /* D's rows p1.. as a dense block by columns, T[k mr + q - p1] = L(rd[q], fd + k)
         (each a contiguous run of its column); C = T T^T for the target
         columns, then scattered into W by the row map */
      const size_t mr = md - p1, nt = p2 - p1;
      for (size_t k = 0; k < ncd; ++k) memcpy(T + k * mr, Lx + Lp[fd + k] + (p1 - k), sizeof(double) * mr);
      update_block(T, mr, nt, ncd, acc);
      for (size_t cq = 0; cq < nt; ++cq) {
        double *wc = W + m * (rd[p1 + cq] - f);
        const double *cc = acc + cq * mr;
        for (size_t q = cq; q < mr; ++q) wc[rmap[rd[p1 + q]]] -= cc[q];
      }
      pos[d] = p2;
      if (p2 < md) { /* on to the supernode of its next row */
        const uint32_t t = sn_of[rd[p2]];
        link[d] = head[t], head[t] = d;
      }
    }
    /* the block's own Cholesky, right-looking in panels of up to 4
       columns: the panel factored column by column, then the columns
       after it updated by all of its columns in one pass over them */
    for (size_t c = 0; c < nc; c += 4) {
      const size_t pw = nc - c < 4 ? nc - c : 4;
      for (size_t j = c; j < c + pw; ++j) {
        double *wj = W + m * j;
        for (size_t i = c; i < j; ++i) {
          const double *wi = W + m * i, lj = wi[j];
          for (size_t r = j; r < m; ++r) wj[r] -= wi[r] * lj;
        }
        const double dv = wj[j];
        if (!(dv > 0)) {
          rc = DF_REF_NOT_SPD;
          if (where) *where = (df_ref_where){0, perm[f + j], f + j, dv};
          goto done;
        }
        const double piv = sqrt(dv), inv = 1.0 / piv;
        wj[j] = piv;
        for (size_t r = j + 1; r < m; ++r) wj[r] *= inv;
      }
      const double *w0 = W + m * c, *w1 = W + m * (c + (pw > 1)), *w2 = W + m * (c + 2 * (pw > 2)),
                   *w3 = W + m * (c + 3 * (pw > 3));
      for (size_t c2 = c + pw; c2 < nc; ++c2) {
        double *wt = W + m * c2;
        const double l0 = w0[c2], l1 = pw > 1 ? w1[c2] : 0, l2 = pw > 2 ? w2[c2] : 0, l3 = pw > 3 ? w3[c2] : 0;
        for (size_t r = c2; r < m; ++r) wt[r] -= (w0[r] * l0 + w1[r] * l1) + (w2[r] * l2 + w3[r] * l3);
      }
    }
    for (size_t c = 0; c < nc; ++c) memcpy(Lx + Lp[f + c], W + m * c + c, sizeof(double) * (m - c));
    pos[s] = nc;
    if (nc < m) {
      const uint32_t t = sn_of[rows[nc]];
      link[s] = head[t], head[t] = (uint32_t)s;
    }
  }
done:
  free(parent), free(first), free(sn_of), free(pinv), free(rmap), free(head), free(link), free(pos), free(W), free(T), free(acc);
  if (rc) df_ref_cholesky_free(out);
  return rc;
}
