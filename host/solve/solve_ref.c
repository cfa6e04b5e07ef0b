/* The reference backend's sparse solves and multigrid builds: ref/ computes
 * and returns a code, this file words the message (ref/ knows nothing of
 * contexts or statuses). */
#include "solve/spmat.h"

df_status df_ref_code_status(df_context *ctx, df_ref_code code, const df_ref_where *w, const df_solve_options *o,
                             const df_solve_report *rep) {
  const df_ref_where none = {-1, 0, 0, 0};
  if (!w) w = &none;
  switch (code) {
    case DF_REF_OK: return DF_OK;
    case DF_REF_OUT_OF_MEMORY:
      if (w->level >= 0) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "amg: out of memory building level %d", w->level);
      return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory for %zu rows", w->count);
    case DF_REF_NOT_CONVERGED:
      return df_fail(ctx, DF_ERR_NOT_CONVERGED,
                     "solve: relative residual %.3g after %d iterations is above the tolerance %.3g",
                     rep ? rep->true_residual : 0.0, rep ? rep->iterations : 0,
                     o && o->tolerance > 0 ? o->tolerance : DF_SOLVE_DEFAULT_TOLERANCE);
    case DF_REF_NOT_SPD:
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                     "amg: level %d row %zu has diagonal %g; the matrix must be symmetric positive definite", w->level,
                     w->row, w->value);
    case DF_REF_STALLED:
      return df_fail(ctx, DF_ERR_UNSUPPORTED, "amg: coarsening stalled at %zu unknowns (level %d)", w->count, w->level);
    case DF_REF_COARSE_NOT_SPD:
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "amg: the coarsest level (%zu unknowns) is not positive definite",
                     w->count);
  }
  return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "unknown reference code %d", (int)code);
}

df_status df_solve_reference(df_context *ctx, const df_csr *a, const double *b, double *x,
                             const df_solve_options *opts, df_solve_report *report) {
  df_solve_report rep = {0};
  df_ref_where where;
  df_ref_code code = df_ref_solve(DF_REF_CSR(a), b, x, opts, &rep, &where);
  if (report) *report = rep;
  return df_ref_code_status(ctx, code, &where, opts, &rep);
}

df_status df_amg_build(df_context *ctx, const df_csr *a, df_amg **out) {
  df_ref_where where;
  return df_ref_code_status(ctx, df_ref_amg_build(DF_REF_CSR(a), out, &where), &where, NULL, NULL);
}
