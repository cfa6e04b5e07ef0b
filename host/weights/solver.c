/* The weights' linear solves behind one shape: a matrix set once (per BBW
 * penalty), then X = A^-1 B for every handle's column at once.
 *
 * DIRECT factors A by solve/supernodal.c (ref/cholesky.c's nested
 * dissection over the free vertices' positions and analysis, dense blocks
 * for the supernodes, in double) and solves the columns in as many
 * groups as there are host threads (up to GROUP columns each), one pass
 * over the factor per group, the groups on the worker threads. The matrices here are
 * fixed and have many right-hand sides (one per handle, and BBW solves
 * them again every ADMM iteration), the case a factorisation wins: at 50k
 * vertices the biharmonic Q_FF took multigrid CG 1500 iterations per three
 * handles (docs/perf.md). CG is the context's backend's
 * multigrid-preconditioned CG (the device's on OpenCL), three columns at a
 * time, warm-started from X. */
#include "weights/weights.h"
#include "ref/cholesky.h"
#include "solve/supernodal.h"
#include "solve/spmat.h"

#include <math.h>

#define GROUP 16 /* the most columns per pass over the factor */

df_status df_weights_lsolve_init(df_context *ctx, const df_weights_desc *d, const df_weights_system *sys,
                                 df_weights_lsolve *s) {
  memset(s, 0, sizeof *s);
  s->ctx = ctx, s->sys = sys, s->nf = sys->nf;
  s->direct = d->solver != DF_WEIGHTS_SOLVER_CG;
  s->fallback = d->solver == DF_WEIGHTS_SOLVER_AUTO;
  if (!s->direct || !sys->nf) return DF_OK;
  /* the free vertices' points, for the order */
  const float *pos = d->tets ? d->tets->positions : d->mesh->positions;
  float *pts = malloc(sizeof(float) * 3 * sys->nf);
  s->order = malloc(sizeof(uint32_t) * sys->nf);
  if (!pts || !s->order) {
    free(pts);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory ordering %zu unknowns", sys->nf);
  }
  for (size_t v = 0; v < sys->n; ++v)
    if (sys->fixed[v] < 0) memcpy(pts + 3 * (size_t)sys->unk[v], pos + 3 * v, sizeof(float) * 3);
  const df_ref_csr a = {sys->Qff.rows, sys->Qff.cols, sys->Qff.row_offsets, sys->Qff.col_indices, sys->Qff.values};
  const int rc = df_ref_nd_order(&a, pts, s->order);
  free(pts);
  if (rc) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory ordering %zu unknowns", sys->nf);
  return DF_OK;
}

df_status df_weights_lsolve_set(df_weights_lsolve *s, const df_csr *a) {
  s->a = a;
  df_spmat_destroy(s->sp), s->sp = NULL;
  df_ref_cholesky_free(&s->chol);
  if (!s->nf) return DF_OK;
  if (s->direct) {
    const df_ref_csr ra = {a->rows, a->cols, a->row_offsets, a->col_indices, a->values};
    df_ref_where where = {0};
    const df_ref_code rc = df_supernodal_factor(&ra, s->order, &s->chol, &where);
    if (rc == DF_REF_NOT_SPD) {
      size_t v = 0; /* the mesh's vertex of that free row */
      while (v < s->sys->n && s->sys->unk[v] != where.row) ++v;
      return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_weights: the system is not positive definite at vertex %zu (pivot %g): degenerate "
                     "faces or tets around it?",
                     v, where.value);
    }
    if (rc == DF_REF_OK) return DF_OK;
    if (!s->fallback)
      return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory factoring %zu unknowns", s->nf);
    s->direct = 0; /* AUTO: a factor that does not fit falls back to CG */
  }
  if (s->ctx->backend == DF_BACKEND_OPENCL) return df_spmat_create(s->ctx, a, 0, &s->sp);
  return DF_OK;
}

typedef struct group_job {
  const df_weights_lsolve *s;
  uint32_t H, per; /* columns, columns per group */
  const double *B;
  double *X, *work; /* 2 nf GROUP doubles per group */
} group_job;

static void solve_group(void *arg, size_t g) {
  const group_job *j = arg;
  const size_t nf = j->s->nf, h0 = j->per * g, k = j->H - h0 < j->per ? j->H - h0 : j->per;
  double *b = j->work + 2 * j->per * nf * g, *y = b + j->per * nf;
  for (size_t i = 0; i < nf; ++i) memcpy(b + k * i, j->B + i * j->H + h0, sizeof(double) * k);
  df_ref_cholesky_solve(&j->s->chol, k, b, b, y);
  for (size_t i = 0; i < nf; ++i) memcpy(j->X + i * j->H + h0, b + k * i, sizeof(double) * k);
}

df_status df_weights_lsolve_solve(df_weights_lsolve *s, uint32_t H, const double *B, double *X,
                                  const df_solve_options *so, df_weights_report *rep) {
  const size_t nf = s->nf;
  if (!nf || !H) return DF_OK;
  if (s->direct) {
    /* as many groups as threads, when that keeps them to GROUP columns:
       each group is one pass over the factor (a column's arithmetic is the
       same in any group) */
    const uint32_t t = (uint32_t)df_host_threads(), want = (H + t - 1) / t;
    const uint32_t per = want < GROUP ? want : GROUP, groups = (H + per - 1) / per;
    double *work = malloc(sizeof(double) * 2 * per * nf * groups);
    if (!work) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory for %zu x %u solves", nf, H);
    const group_job j = {s, H, per, B, X, work};
    df_parallel_blocks(groups, solve_group, (void *)&j);
    free(work);
    return DF_OK;
  }
  double *b = malloc(sizeof(double) * 3 * nf), *x = malloc(sizeof(double) * 3 * nf);
  df_status st = DF_OK;
  if (!b || !x) st = df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory for %zu unknowns", nf);
  for (uint32_t h0 = 0; !st && h0 < H; h0 += 3) {
    for (size_t i = 0; i < nf; ++i)
      for (uint32_t e = 0; e < 3; ++e) {
        b[3 * i + e] = h0 + e < H ? B[i * H + h0 + e] : 0;
        x[3 * i + e] = h0 + e < H ? X[i * H + h0 + e] : 0;
      }
    df_solve_report sr;
    st = s->sp ? df_spmat_solve(s->sp, s->a, b, x, so, &sr) : df_solve_reference(s->ctx, s->a, b, x, so, &sr);
    if (st) break;
    if (sr.iterations > rep->solver_iterations) rep->solver_iterations = sr.iterations;
    rep->solver_residual = fmax(rep->solver_residual, sr.true_residual);
    for (size_t i = 0; i < nf; ++i)
      for (uint32_t e = 0; e < 3 && h0 + e < H; ++e) X[i * H + h0 + e] = x[3 * i + e];
  }
  free(b), free(x);
  return st;
}

void df_weights_lsolve_check(const df_weights_lsolve *s, uint32_t H, const double *B, const double *X,
                             df_weights_report *rep) {
  if (!s->direct || !s->nf || !H) return; /* CG reported its own with each solve */
  const df_ref_csr a = {s->a->rows, s->a->cols, s->a->row_offsets, s->a->col_indices, s->a->values};
  rep->solver_residual = fmax(rep->solver_residual, df_ref_relative_residual_k(&a, (int)H, B, X, NULL));
}

void df_weights_lsolve_free(df_weights_lsolve *s) {
  df_spmat_destroy(s->sp);
  df_ref_cholesky_free(&s->chol);
  free(s->order);
  memset(s, 0, sizeof *s);
}
