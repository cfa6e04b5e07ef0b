/* Bounded biharmonic weights (Jacobson, Baran, Popovic & Sorkine 2011) by
 * ADMM: minimise sum_h w_h^T Q w_h / 2 (Q the biharmonic operator) with
 * each vertex's row of weights on the probability simplex (0 <= w <= 1,
 * sum 1) and the handles' vertices fixed. Splitting W = Z with Z on the
 * simplex, in the mass-weighted norm (scaled form, Boyd et al. 2011, 3.1.1):
 *   W <- (Q_FF + rho M)^-1 (rho M (Z - U) - Q_FC W_C)   (every handle at once)
 *   W' = alpha W + (1 - alpha) Z                         (over-relaxation)
 *   Z <- the rows of W' + U projected onto the simplex   (exact, per vertex)
 *   U <- U + W' - Z
 * The residuals are normalised as OSQP does; rho is rebalanced by
 * sqrt(primal / dual) when they are 5 times apart, which refactors the
 * matrix (or rebuilds its multigrid, with CG), at most
 * BBW_MAX_RHO_CHANGES times. */
#include "weights/weights.h"

#include <math.h>

#define BBW_MAX_RHO_CHANGES 12
#define BBW_ALPHA 1.6

/* Euclidean projection of v (k entries) onto {x >= 0, sum x = 1}
 * (Held, Wolfe & Crowder 1974; sort, then the threshold). */
static void project_simplex(double *v, uint32_t k, double *sorted) {
  memcpy(sorted, v, sizeof(double) * k);
  /* insertion sort, descending: rows are handle_count long */
  for (uint32_t i = 1; i < k; ++i)
    for (uint32_t j = i; j > 0 && sorted[j - 1] < sorted[j]; --j) {
      const double t = sorted[j];
      sorted[j] = sorted[j - 1], sorted[j - 1] = t;
    }
  double cum = 0, theta = 0;
  for (uint32_t i = 0; i < k; ++i) {
    cum += sorted[i];
    const double t = (cum - 1) / (i + 1);
    if (sorted[i] - t > 0) theta = t;
  }
  for (uint32_t i = 0; i < k; ++i) v[i] = v[i] > theta ? v[i] - theta : 0;
}

typedef struct bbw {
  df_context *ctx;
  const df_weights_system *sys;
  df_csr A;         /* Q_FF + rho M_F */
  size_t *diag;     /* where each row's diagonal entry sits in values (nf) */
  df_weights_lsolve sv;
  double rho;
} bbw;

static df_status set_rho(bbw *b, double rho) {
  const df_weights_system *s = b->sys;
  b->rho = rho;
  for (size_t i = 0; i < s->nf; ++i) b->A.values[b->diag[i]] = s->Qff.values[b->diag[i]];
  for (size_t v = 0; v < s->n; ++v)
    if (s->fixed[v] < 0) b->A.values[b->diag[s->unk[v]]] += rho * s->mass[v];
  return df_weights_lsolve_set(&b->sv, &b->A);
}

df_status df_weights_bbw(df_context *ctx, const df_weights_desc *d, const uint32_t *off, float *weights,
                         df_weights_report *rep) {
  df_weights_system sys;
  df_status st = df_weights_system_build(ctx, d, off, 2, &sys, rep);
  if (st) return st;
  const size_t n = sys.n, nf = sys.nf;
  const uint32_t H = sys.H;
  const size_t cells = nf * H;
  bbw b = {ctx, &sys, {0}, NULL, {0}, 0};
  double *W = calloc(cells ? cells : 1, sizeof(double)), *Z = malloc(sizeof(double) * (cells ? cells : 1)),
         *U = calloc(cells ? cells : 1, sizeof(double)), *Bc = malloc(sizeof(double) * (cells ? cells : 1)),
         *rhs = malloc(sizeof(double) * (cells ? cells : 1)), *row = malloc(sizeof(double) * 2 * H),
         *mf = malloc(sizeof(double) * (nf ? nf : 1));
  if ((st = df_weights_lsolve_init(ctx, d, &sys, &b.sv))) goto done;
  b.diag = malloc(sizeof(size_t) * (nf ? nf : 1));
  b.A = (df_csr){nf, nf, malloc(sizeof(uint32_t) * (nf + 1)), malloc(sizeof(uint32_t) * (sys.Qff.row_offsets[nf] + 1)),
                 malloc(sizeof(double) * (sys.Qff.row_offsets[nf] + 1))};
  if (!W || !Z || !U || !Bc || !rhs || !row || !mf || !b.diag || !b.A.row_offsets || !b.A.col_indices ||
      !b.A.values) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory for %zu x %u bounded biharmonic weights", nf, H);
    goto done;
  }
  df_weights_system_fill_fixed(&sys, weights);
  if (nf == 0) goto done;
  memcpy(b.A.row_offsets, sys.Qff.row_offsets, sizeof(uint32_t) * (nf + 1));
  memcpy(b.A.col_indices, sys.Qff.col_indices, sizeof(uint32_t) * sys.Qff.row_offsets[nf]);
  memcpy(b.A.values, sys.Qff.values, sizeof(double) * sys.Qff.row_offsets[nf]);
  for (size_t v = 0; v < n; ++v)
    if (sys.fixed[v] < 0) mf[sys.unk[v]] = sys.mass[v];
  /* the diagonal positions, and the scale rho starts from: the geometric
     mean of Q_ii / M_ii */
  double scale_sum = 0;
  for (size_t i = 0; i < nf; ++i) {
    b.diag[i] = SIZE_MAX;
    for (uint32_t p = sys.Qff.row_offsets[i]; p < sys.Qff.row_offsets[i + 1]; ++p)
      if (sys.Qff.col_indices[p] == i) b.diag[i] = p;
    if (b.diag[i] == SIZE_MAX || !(sys.Qff.values[b.diag[i]] > 0)) {
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_weights: free vertex %zu has no positive diagonal entry", i);
      goto done;
    }
    scale_sum += log(sys.Qff.values[b.diag[i]] / mf[i]);
  }
  const double scale = exp(scale_sum / (double)nf); /* geometric mean of Q_ii / M_ii */
  df_weights_system_rhs(&sys, Bc);
  const double tol = d->tolerance > 0 ? d->tolerance : 1e-4;
  const int max_it = d->max_iterations > 0 ? d->max_iterations : 1000;
  /* W starts from the unconstrained biharmonic weights (rho = 0: Q_FF
     alone); with CG solved to 1e-4 only: that start is what ADMM
     corrects, and on a 10k-vertex tube 1e-8 cost 3 times the CG
     iterations for the same ADMM iterations and energy. Starting from the
     harmonic weights instead, feasible and far cheaper to solve for, took
     521 ADMM iterations instead of 78 on a 4000-vertex tube
     (perf/bench_weights.c). */
  if ((st = set_rho(&b, 0))) goto done;
  {
    const df_solve_options so = {DF_SOLVE_PCG_AMG, 5000, 1e-4, 0, 0, 0};
    if ((st = df_weights_lsolve_solve(&b.sv, H, Bc, W, &so, rep))) goto done;
  }
  for (size_t i = 0; i < nf; ++i) {
    memcpy(Z + i * H, W + i * H, sizeof(double) * H);
    project_simplex(Z + i * H, H, row);
  }
  if ((st = set_rho(&b, 1e-2 * scale))) goto done;
  int changes = 0, it = 0, converged = 0;
  double rp = INFINITY, rd = INFINITY;
  /* inner solves warm-started from the last W: a reduction of the residual
     by 20 or the absolute floor is enough (inexact ADMM), checked every
     second iteration (they take a few) */
  const df_solve_options so = {DF_SOLVE_PCG_AMG, 2000, 1e-9, 2, 0.05, 0};
  for (it = 1; it <= max_it; ++it) {
    for (size_t i = 0; i < nf; ++i)
      for (uint32_t h = 0; h < H; ++h) rhs[i * H + h] = b.rho * mf[i] * (Z[i * H + h] - U[i * H + h]) + Bc[i * H + h];
    if ((st = df_weights_lsolve_solve(&b.sv, H, rhs, W, &so, rep))) goto done;
    /* over-relaxed (alpha = 1.6, Boyd et al. 3.4.3) projection and dual
       step; the residuals as OSQP normalises them: the primal against the
       iterates, the dual against the larger of Q W, Q_FC W_C and rho M U
       (Q_FF W = rho M (Z - U - W) + b, from the W step, without an SpMV) */
    double pn = 0, wn = 0, zn = 0, dn = 0, un = 0, qn = 0, bn = 0;
    for (size_t i = 0; i < nf; ++i) {
      double *z = Z + i * H, *zo = row + H;
      const double mi = mf[i];
      for (uint32_t h = 0; h < H; ++h) {
        const double bc = Bc[i * H + h];
        const double g = b.rho * mi * (z[h] - U[i * H + h] - W[i * H + h]) + bc;
        qn += g * g / mi, bn += bc * bc / mi;
      }
      memcpy(zo, z, sizeof(double) * H);
      for (uint32_t h = 0; h < H; ++h) z[h] = BBW_ALPHA * W[i * H + h] + (1 - BBW_ALPHA) * zo[h] + U[i * H + h];
      project_simplex(z, H, row);
      for (uint32_t h = 0; h < H; ++h) {
        const double w = W[i * H + h], wr = BBW_ALPHA * w + (1 - BBW_ALPHA) * zo[h], r = w - z[h], dz = z[h] - zo[h];
        U[i * H + h] += wr - z[h];
        pn += mi * r * r, wn += mi * w * w, zn += mi * z[h] * z[h], dn += mi * dz * dz;
        un += mi * U[i * H + h] * U[i * H + h];
      }
    }
    rp = sqrt(pn) / fmax(sqrt(fmax(wn, zn)), 1e-300);
    rd = b.rho * sqrt(dn) / fmax(fmax(sqrt(qn), sqrt(bn)), fmax(b.rho * sqrt(un), 1e-300));
    if (rp <= tol && rd <= tol) {
      converged = 1;
      break;
    }
    /* residual balancing every 10 iterations: rho x sqrt(rp / rd) when they
       are 5 times apart (OSQP's rule); not after the last iteration, whose
       matrix the residual check below still needs */
    if (it % 10 == 0 && it < max_it && changes < BBW_MAX_RHO_CHANGES && (rp > 5 * rd || rd > 5 * rp)) {
      const double f = fmin(fmax(sqrt(rp / rd), 0.1), 10.0);
      for (size_t k = 0; k < cells; ++k) U[k] /= f; /* the scaled dual u = y / rho */
      if ((st = set_rho(&b, b.rho * f))) goto done;
      ++changes;
    }
  }
  /* the last W step's true residual, once (rhs and W are still its) */
  df_weights_lsolve_check(&b.sv, H, rhs, W, rep);
  rep->outer_iterations = converged ? it : max_it;
  rep->primal_residual = rp, rep->dual_residual = rd, rep->rho = b.rho;
  /* how far the unprojected W is from feasible */
  double viol = 0;
  for (size_t i = 0; i < nf; ++i) {
    double s = 0;
    for (uint32_t h = 0; h < H; ++h) {
      const double w = W[i * H + h];
      s += w;
      viol = fmax(viol, fmax(-w, w - 1));
    }
    viol = fmax(viol, fabs(s - 1));
  }
  rep->violation = viol;
  for (size_t v = 0; v < n; ++v)
    if (sys.fixed[v] < 0)
      for (uint32_t h = 0; h < H; ++h) weights[v * H + h] = (float)Z[(size_t)sys.unk[v] * H + h];
  rep->energy = df_weights_system_energy(&sys, weights);
  if (!converged)
    st = df_fail(ctx, DF_ERR_NOT_CONVERGED,
                 "df_weights: bounded biharmonic weights: %d ADMM iterations left the primal residual at %.3g and the "
                 "dual at %.3g (tolerance %.3g); the weights written are the feasible projection",
                 max_it, rp, rd, tol);
done:
  df_weights_lsolve_free(&b.sv);
  df_csr_free(&b.A);
  df_weights_system_free(&sys);
  free(W), free(Z), free(U), free(Bc), free(rhs), free(row), free(mf), free(b.diag);
  return st;
}
