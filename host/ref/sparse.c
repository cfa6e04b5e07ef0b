/* Reference sparse products and iterative solves in double, straight from
 * the textbook (Saad, "Iterative Methods for Sparse Linear Systems",
 * algorithms 6.18 (CG) and 9.1 (PCG)). Three right-hand sides, interleaved.
 * The contracts are in sparse.h. */
#include "sparse.h"
#include "amg.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void df_ref_csr_mul(const df_ref_csr *a, int nrhs, const double *x, double *y) {
  for (size_t r = 0; r < a->rows; ++r)
    for (int c = 0; c < nrhs; ++c) {
      double s = 0.0;
      for (uint32_t k = a->row_offsets[r]; k < a->row_offsets[r + 1]; ++k)
        s += a->values[k] * x[(size_t)nrhs * a->col_indices[k] + (size_t)c];
      y[(size_t)nrhs * r + (size_t)c] = s;
    }
}

/* max over the nrhs interleaved systems of |b - A x|_W / |b|_W (|b| = 0:
 * absolute), |v|_W^2 = sum_i w_i v_i^2 (w NULL: all 1). */
double df_ref_relative_residual_k(const df_ref_csr *a, int nrhs, const double *b, const double *x, const double *w) {
  const size_t k = (size_t)nrhs;
  double *ax = malloc(sizeof(double) * k * (a->rows ? a->rows : 1));
  if (!ax) return INFINITY;
  df_ref_csr_mul(a, nrhs, x, ax);
  double worst = 0;
  for (size_t c = 0; c < k; ++c) {
    double rr = 0, bb = 0;
    for (size_t i = 0; i < a->rows; ++i) {
      double d = b[k * i + c] - ax[k * i + c], wi = w ? w[i] : 1.0;
      rr += wi * d * d;
      bb += wi * b[k * i + c] * b[k * i + c];
    }
    double rel = bb > 0 ? sqrt(rr / bb) : sqrt(rr);
    if (!(rel <= worst)) worst = rel;
  }
  free(ax);
  return worst;
}

double df_ref_relative_residual_w(const df_ref_csr *a, const double *b, const double *x, const double *w) {
  return df_ref_relative_residual_k(a, 3, b, x, w);
}

double df_ref_relative_residual(const df_ref_csr *a, const double *b, const double *x) {
  return df_ref_relative_residual_w(a, b, x, NULL);
}

/* max over the three interleaved systems of |r_c|_W / bnorm_c. */
static double max_relative_norm(const double *r, const double bnorm[3], size_t n, const double *w) {
  double rel = 0;
  for (int c = 0; c < 3; ++c) {
    double rr = 0;
    for (size_t i = 0; i < n; ++i) rr += (w ? w[i] : 1.0) * r[3 * i + c] * r[3 * i + c];
    rel = fmax(rel, sqrt(rr) / bnorm[c]);
  }
  return rel;
}

static double diag_of(const df_ref_csr *a, size_t r) {
  for (uint32_t k = a->row_offsets[r]; k < a->row_offsets[r + 1]; ++k)
    if (a->col_indices[k] == r) return a->values[k];
  return 0.0;
}

void df_ref_csr_free(df_ref_csr *m) {
  if (!m) return;
  free(m->row_offsets);
  free(m->col_indices);
  free(m->values);
  memset(m, 0, sizeof *m);
}

/* T = A^T by counting columns (rows of T ascending, so its columns come
 * out ascending too). */
int df_ref_csr_transpose(const df_ref_csr *A, df_ref_csr *T) {
  const size_t nnz = A->row_offsets[A->rows];
  T->rows = A->cols, T->cols = A->rows;
  T->row_offsets = calloc(A->cols + 1, sizeof(uint32_t));
  T->col_indices = malloc(sizeof(uint32_t) * (nnz ? nnz : 1));
  T->values = malloc(sizeof(double) * (nnz ? nnz : 1));
  if (!T->row_offsets || !T->col_indices || !T->values) {
    df_ref_csr_free(T);
    return -1;
  }
  for (size_t k = 0; k < nnz; ++k) T->row_offsets[A->col_indices[k] + 1]++;
  for (size_t j = 0; j < A->cols; ++j) T->row_offsets[j + 1] += T->row_offsets[j];
  uint32_t *next = malloc(sizeof(uint32_t) * (A->cols ? A->cols : 1));
  if (!next) {
    df_ref_csr_free(T);
    return -1;
  }
  memcpy(next, T->row_offsets, sizeof(uint32_t) * A->cols);
  for (size_t i = 0; i < A->rows; ++i)
    for (uint32_t k = A->row_offsets[i]; k < A->row_offsets[i + 1]; ++k) {
      uint32_t d = next[A->col_indices[k]]++;
      T->col_indices[d] = (uint32_t)i, T->values[d] = A->values[k];
    }
  free(next);
  return 0;
}

df_ref_code df_ref_solve(const df_ref_csr *a, const double *b, double *x, const df_solve_options *o,
                         df_solve_report *rep, df_ref_where *where) {
  df_solve_options opt = o ? *o : (df_solve_options){0};
  if (opt.max_iterations <= 0) opt.max_iterations = DF_SOLVE_DEFAULT_MAX_ITERATIONS;
  if (!(opt.tolerance > 0)) opt.tolerance = DF_SOLVE_DEFAULT_TOLERANCE;
  if (where) *where = (df_ref_where){-1, 0, 0, 0};
  df_solve_report report = {0};
  size_t n = a->rows, m = 3 * n;
  double *r = malloc(sizeof(double) * (m ? m : 1)), *z = malloc(sizeof(double) * (m ? m : 1));
  double *p = malloc(sizeof(double) * (m ? m : 1)), *q = malloc(sizeof(double) * (m ? m : 1));
  double *dinv = malloc(sizeof(double) * (n ? n : 1));
  if (!r || !z || !p || !q || !dinv) {
    free(r), free(z), free(p), free(q), free(dinv);
    if (where) where->count = n;
    return DF_REF_OUT_OF_MEMORY;
  }
  for (size_t i = 0; i < n; ++i) {
    double d = diag_of(a, i);
    dinv[i] = d != 0 ? 1.0 / d : 0.0;
  }
  /* PCG measures residuals in the D^-1 norm (as PETSc's default for CG):
   * under badly scaled rows (soft constraints with large weights) the plain
   * norm is blind to the other rows */
  const double *w = opt.method == DF_SOLVE_PCG_JACOBI ? dinv : NULL;
  double bnorm[3] = {0, 0, 0};
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) bnorm[c] += (w ? w[i] : 1.0) * b[3 * i + c] * b[3 * i + c];
  for (int c = 0; c < 3; ++c) bnorm[c] = bnorm[c] > 0 ? sqrt(bnorm[c]) : 1.0;
  df_ref_csr_mul(a, 3, x, q);
  for (size_t i = 0; i < m; ++i) r[i] = b[i] - q[i];
  if (opt.reduction > 0) /* the stopping scale: |r| <= max(tol |b|, reduction |r0|) */
    for (int c = 0; c < 3; ++c) {
      double r0n = 0;
      for (size_t i = 0; i < n; ++i) r0n += (w ? w[i] : 1.0) * r[3 * i + c] * r[3 * i + c];
      bnorm[c] = fmax(bnorm[c], opt.reduction * sqrt(r0n) / opt.tolerance);
    }
  int it = 0;
  double rel = 0;
  if (opt.method == DF_SOLVE_JACOBI) {
    for (; it < opt.max_iterations; ++it) {
      rel = max_relative_norm(r, bnorm, n, w);
      if (rel <= opt.tolerance) break;
      for (size_t i = 0; i < m; ++i) x[i] += dinv[i / 3] * r[i];
      df_ref_csr_mul(a, 3, x, q);
      for (size_t i = 0; i < m; ++i) r[i] = b[i] - q[i];
    }
  } else {
    const int pre = opt.method == DF_SOLVE_PCG_JACOBI, amg = opt.method == DF_SOLVE_PCG_AMG;
    df_amg *mg = NULL;
    double *work = NULL;
    if (amg) {
      df_ref_code st = df_ref_amg_build(a, &mg, where);
      if (st) {
        free(r), free(z), free(p), free(q), free(dinv);
        return st;
      }
      if (!(work = malloc(sizeof(double) * df_amg_work_size(mg)))) {
        df_amg_destroy(mg);
        free(r), free(z), free(p), free(q), free(dinv);
        if (where) where->count = n;
        return DF_REF_OUT_OF_MEMORY;
      }
    }
    /* z = M^-1 r for the three systems at once (the V-cycle takes all three) */
#define PRECONDITION()                                                     \
  do {                                                                     \
    if (amg) df_ref_amg_apply(mg, r, z, work);                             \
    else                                                                   \
      for (size_t i_ = 0; i_ < m; ++i_) z[i_] = pre ? dinv[i_ / 3] * r[i_] : r[i_]; \
  } while (0)
    PRECONDITION();
    memcpy(p, z, sizeof(double) * m);
    double rz[3] = {0, 0, 0};
    for (size_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c) rz[c] += r[3 * i + c] * z[3 * i + c];
    for (; it < opt.max_iterations; ++it) {
      rel = max_relative_norm(r, bnorm, n, w);
      if (rel <= opt.tolerance) break;
      df_ref_csr_mul(a, 3, p, q);
      for (int c = 0; c < 3; ++c) {
        double pq = 0;
        for (size_t i = 0; i < n; ++i) pq += p[3 * i + c] * q[3 * i + c];
        double alpha = pq != 0 ? rz[c] / pq : 0.0;
        for (size_t i = 0; i < n; ++i) {
          x[3 * i + c] += alpha * p[3 * i + c];
          r[3 * i + c] -= alpha * q[3 * i + c];
        }
      }
      PRECONDITION();
      for (int c = 0; c < 3; ++c) {
        double rz_new = 0;
        for (size_t i = 0; i < n; ++i) rz_new += r[3 * i + c] * z[3 * i + c];
        double beta = rz[c] != 0 ? rz_new / rz[c] : 0.0;
        rz[c] = rz_new;
        for (size_t i = 0; i < n; ++i) p[3 * i + c] = z[3 * i + c] + beta * p[3 * i + c];
      }
    }
#undef PRECONDITION
    df_amg_destroy(mg);
    free(work);
  }
  report.iterations = it;
  report.recurrence_residual = rel;
  df_ref_csr_mul(a, 3, x, q); /* |b - A x| over the stopping scale */
  for (size_t i = 0; i < m; ++i) r[i] = b[i] - q[i];
  report.true_residual = max_relative_norm(r, bnorm, n, w);
  report.converged = report.true_residual <= opt.tolerance;
  if (rep) *rep = report;
  free(r), free(z), free(p), free(q), free(dinv);
  return report.converged ? DF_REF_OK : DF_REF_NOT_CONVERGED;
}
