/* Three right-hand sides (df_spmat_solve, df_spmat_solve_b4): CG, PCG
 * (Jacobi or multigrid) and Jacobi on the device, with residual
 * replacement from the true residual computed in double. */
#include "solve/spmat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* df_spmat_solve and df_spmat_solve_b4: b is b, or the float4 rows b4
 * when b is NULL (Jacobi, which iterates on b itself, takes a double copy) */
static df_status solve3(df_spmat *m, const df_csr *a, const double *b, const float *b4, double *x,
                        const df_solve_options *o, df_solve_report *rep) {
  if (!m || !a || !(b || b4) || !x) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = m->ctx;
  if (m->rows != m->cols || a->rows != m->rows)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "solve: needs the square matrix the solver was made from");
  df_solve_options opt = o ? *o : (df_solve_options){0};
  if (opt.max_iterations <= 0) opt.max_iterations = DF_SOLVE_DEFAULT_MAX_ITERATIONS;
  if (!(opt.tolerance > 0)) opt.tolerance = DF_SOLVE_DEFAULT_TOLERANCE;
  if (opt.check_every <= 0) opt.check_every = DF_SOLVE_DEFAULT_CHECK_EVERY;
  if (opt.method != DF_SOLVE_CG && opt.method != DF_SOLVE_PCG_JACOBI && opt.method != DF_SOLVE_JACOBI &&
      opt.method != DF_SOLVE_PCG_AMG)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "solve: unknown method %d", (int)opt.method);
  size_t n = m->rows;
  df_solve_report report = {0};
  if (n == 0) { /* every vertex a handle: nothing to solve, and nothing to enqueue */
    if (rep) *rep = (df_solve_report){.converged = 1};
    return DF_OK;
  }
  /* host staging padded like the device vectors, and written whole:
   * Oclgrind 21.10 forgets that the rest of a buffer was initialised when
   * only part of it is written */
  size_t padded = (n + DOT_WG - 1) / DOT_WG * DOT_WG;
  if (!m->h_buf) m->h_buf = calloc(4 * (padded ? padded : 1), sizeof(float));
  if (!m->last_x) m->last_x = malloc(sizeof(double) * 3 * (n ? n : 1));
  if (!m->last_ax) m->last_ax = malloc(sizeof(double) * 3 * (n ? n : 1));
  if (!m->h_sums) m->h_sums = malloc(sizeof(double) * 6 * (df_block_count(n) + 1));
  if (!m->h_buf || !m->last_x || !m->last_ax || !m->h_sums) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory");
  double *ax = m->last_ax; /* A x of the current x, when it is computed */
  float *buf = m->h_buf;
  /* PCG measures residuals in the D^-1 norm (sparse.h) */
  double *w = NULL;
  if (opt.method == DF_SOLVE_PCG_JACOBI) {
    w = malloc(sizeof(double) * (n ? n : 1));
    if (!w) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory");
    for (size_t i = 0; i < n; ++i) {
      double d = 0;
      for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k)
        if (a->col_indices[k] == i) d = a->values[k];
      w[i] = d != 0 ? (double)(float)(1.0 / d) : 0.0; /* the device's float D^-1 */
    }
  }
  /* r0 = b - A x in double (the warm start may already be close), as
     float4 for the device, with |b| and |r0| (weighted for Jacobi-PCG), in
     one pass; A x kept from the last solve when x is its answer */
  int cached = m->have_last && (opt.x_from_last || !memcmp(m->last_x, x, sizeof(double) * 3 * n));
  if (cached && opt.x_from_last && df_check_mode(ctx) && memcmp(m->last_x, x, sizeof(double) * 3 * n))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "solve: x_from_last is set but x is not the last solve's answer");
  m->have_last = 0; /* x changes from here */
  double bnorm[3], r0n[3];
  df_sp_residual3(a, b, b4, x, w, !cached, !cached, ax, r0n, buf, bnorm, m->h_sums); /* a reused x was probed when it was returned */
  if (!isfinite(r0n[0] + r0n[1] + r0n[2] + bnorm[0] + bnorm[1] + bnorm[2]))
    for (size_t i = 0; i < 3 * n; ++i) /* name the first non-finite input (the sums may only overflow) */
      if (!isfinite(b ? b[i] : b4[4 * (i / 3) + i % 3]) || !isfinite(x[i])) {
        free(w);
        return df_fail(ctx, DF_ERR_NON_FINITE, "solve: %s[%zu][%zu] is not finite", isfinite(x[i]) ? "b" : "x", i / 3, i % 3);
      }
  for (int c = 0; c < 3; ++c) {
    bnorm[c] = bnorm[c] > 0 ? sqrt(bnorm[c]) : 1.0;
    if (opt.reduction > 0) /* the stopping scale: |r| <= max(tol |b|, reduction |r0|) */
      bnorm[c] = fmax(bnorm[c], opt.reduction * sqrt(r0n[c]) / opt.tolerance);
  }
  double start_rel = df_sp_worst_of(r0n, bnorm); /* the relative residual a CG run starts from, in double */
  df_status st = df_sp_solver_setup(m, a);
  if (!st && opt.method == DF_SOLVE_PCG_AMG) st = df_sp_amg_setup(m, a);
  if (st) {
    free(w);
    return st;
  }
  dfcl_runtime *q = ctx->cl;
  cl_int rc = CL_SUCCESS;
  cl_uint rows = (cl_uint)n;
  dfcl_write(q, m->s_r, 1, 0, 16 * padded, buf, &rc);
  if (rc == CL_SUCCESS && opt.method == DF_SOLVE_JACOBI) { /* Jacobi iterates on x itself, from b; CG needs only r0 */
    df_sp_to_float4(x, buf, n);
    dfcl_write(q, m->s_x2, 1, 0, 16 * padded, buf, &rc);
    dfcl_copy(q, m->s_x2, m->b_x, 0, 0, 16 * n, &rc);
    df_sp_to_float4(b, buf, n);
    dfcl_write(q, m->s_b, 1, 0, 16 * padded, buf, &rc);
  }
  /* CG solves for the correction d (A d = r0, d from 0 on the device) and
     adds it to x in double on the host: mixed-precision iterative
     refinement, so float limits each solve's accuracy relative to its own
     r0, not to |b| (a warm start close to the answer is not stuck at
     float's floor) */
  /* d = 0: copied from zeros written at setup (Oclgrind 21.10 does not
     count clEnqueueFillBuffer as initialising; a copy it follows) */
  if (rc == CL_SUCCESS && opt.method != DF_SOLVE_JACOBI)
    dfcl_copy(q, m->s_zero, m->b_x, 0, 0, 16 * n, &rc);
  const int pre = opt.method == DF_SOLVE_PCG_JACOBI, amg = opt.method == DF_SOLVE_PCG_AMG;
  cl_mem *z = pre || amg ? &m->s_z : &m->s_r; /* plain CG: z is r */
  int it = 0;
  double rel = 0, known_true = NAN;
  if (opt.method == DF_SOLVE_JACOBI) {
    cl_mem *cur = &m->b_x, *nxt = &m->s_x2;
    for (; rc == CL_SUCCESS && it <= opt.max_iterations; ++it) {
      if (it % opt.check_every == 0 || it == opt.max_iterations) {
        dfcl_read(q, *cur, 1, 0, 16 * n, buf, &rc);
        for (size_t i = 0; i < n; ++i)
          for (int c = 0; c < 3; ++c) x[3 * i + c] = buf[4 * i + c];
        rel = df_ref_relative_residual(DF_REF_CSR(a), b, x);
        if (rel <= opt.tolerance || it == opt.max_iterations) break;
      }
      DFCL_ARGS(m->k_jacobi, &rc, DFCL_UINT(rows), DFCL_MEM(m->b_offsets), DFCL_MEM(m->b_cols), DFCL_MEM(m->b_vals), DFCL_MEM(m->s_dinv), DFCL_MEM(m->s_b), DFCL_MEM(*cur), DFCL_MEM(*nxt));
      if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_jacobi, n, 0);
      cl_mem *t = cur;
      cur = nxt;
      nxt = t;
    }
  } else {
    /* CG with residual replacement: float's recurrence residual drifts from
     * the true one, so when the recurrence says "converged" the true
     * residual is computed in double; above the tolerance, CG restarts from
     * the current x with r = b - A x from double (at most DF_CG_MAX_RESTARTS). */
    for (int restart = 0;; ++restart) {
      /* the residual from the recurrence's r . z: |r|^2 for CG, |r|^2 in
         the D^-1 norm for Jacobi PCG; with multigrid r . z is the M^-1
         norm, so |r|^2 is a dot of its own, taken as soon as r is updated:
         a solve that is done then skips the V-cycle that would follow (ARAP's
         steps, 1-2 iterations each, ran 2.8 V-cycles for 1.8 iterations) */
      int done = 0;
      cl_uint fused = 0; /* partials a fused kernel left in s_partial (the chunked shape), 0: none */
      if (amg) { /* r0's residual is known here, in double */
        rel = start_rel;
        done = rel <= opt.tolerance;
      }
      if (!done && pre) {
        DFCL_ARGS(m->k_pre, &rc, DFCL_UINT(rows), DFCL_MEM(m->s_dinv), DFCL_MEM(m->s_r), DFCL_MEM(m->s_z));
        if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_pre, n, 0);
      } else if (!done && amg && rc == CL_SUCCESS)
        rc = df_sp_amg_cycle(m, q, &m->s_r, &m->s_z, &fused);
      if (!done && rc == CL_SUCCESS) dfcl_copy(q, *z, m->s_p, 0, 0, 16 * padded, &rc);
      if (!done && rc == CL_SUCCESS)
        rc = fused ? df_sp_reduce_into(m, q, fused, m->k_init, &m->s_scal) : df_sp_dot_then(m, q, &m->s_r, z, m->k_init);
      for (int first = 1; !done && rc == CL_SUCCESS; ++it, first = 0) {
        if (!amg && (it % opt.check_every == 0 || it == opt.max_iterations || first)) {
          rc = df_sp_read_residual(m, q, 0, bnorm, &rel);
          if (rel <= opt.tolerance || it == opt.max_iterations) break;
        }
        /* q = A p; alpha = rz / p.q; x += alpha p; r -= alpha q; z = M^-1 r; beta; p = z + beta p.
           The chunked shape fuses each dot into the pass before it (p . q into
           the SpMV, r . r into the update, r . z into the V-cycle's last sweep) */
        if (m->chunked) {
          DFCL_ARGS(m->k_spmvdot, &rc, DFCL_UINT(rows), DFCL_MEM(m->b_offsets), DFCL_MEM(m->b_cols), DFCL_MEM(m->b_vals), DFCL_MEM(m->s_p), DFCL_MEM(m->s_q), DFCL_MEM(m->s_partial));
          if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_spmvdot, df_sp_chunks_of(m), 0);
          if (rc == CL_SUCCESS) rc = df_sp_reduce_into(m, q, df_sp_chunks_of(m), m->k_alpha, &m->s_scal);
        } else {
          DFCL_ARGS(m->k_csr3, &rc, DFCL_UINT(rows), DFCL_MEM(m->b_offsets), DFCL_MEM(m->b_cols), DFCL_MEM(m->b_vals), DFCL_MEM(m->s_p), DFCL_MEM(m->s_q));
          if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_csr3, n, 0);
          if (rc == CL_SUCCESS) rc = df_sp_dot_then(m, q, &m->s_p, &m->s_q, m->k_alpha);
        }
        const int check = amg && ((it + 1) % opt.check_every == 0 || it + 1 == opt.max_iterations);
        fused = 0;
        if (m->chunked && (check || !(pre || amg))) { /* r . r: the residual check's, or plain CG's r . z */
          DFCL_ARGS(m->k_xrdot, &rc, DFCL_UINT(rows), DFCL_MEM(m->s_scal), DFCL_MEM(m->s_p), DFCL_MEM(m->s_q), DFCL_MEM(m->b_x), DFCL_MEM(m->s_r), DFCL_MEM(m->s_partial));
          if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_xrdot, df_sp_chunks_of(m), 0);
          fused = df_sp_chunks_of(m);
        } else {
          DFCL_ARGS(m->k_xr, &rc, DFCL_UINT(rows), DFCL_MEM(m->s_scal), DFCL_MEM(m->s_p), DFCL_MEM(m->s_q), DFCL_MEM(m->b_x), DFCL_MEM(m->s_r));
          if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_xr, n, 0);
        }
        if (check && rc == CL_SUCCESS) {
          rc = fused ? df_sp_reduce_into(m, q, fused, m->k_init, &m->s_scal2) : df_sp_dot_into(m, q, &m->s_r, &m->s_r, m->k_init, &m->s_scal2);
          if (rc == CL_SUCCESS) rc = df_sp_read_scal(q, m->s_scal2, bnorm, &rel);
          if (rel <= opt.tolerance || it + 1 == opt.max_iterations) {
            ++it;
            break;
          }
          fused = 0;
        }
        if (pre) {
          DFCL_ARGS(m->k_pre, &rc, DFCL_UINT(rows), DFCL_MEM(m->s_dinv), DFCL_MEM(m->s_r), DFCL_MEM(m->s_z));
          if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_pre, n, 0);
        } else if (amg && rc == CL_SUCCESS)
          rc = df_sp_amg_cycle(m, q, &m->s_r, &m->s_z, &fused);
        if (rc == CL_SUCCESS) rc = fused ? df_sp_reduce_into(m, q, fused, m->k_beta, &m->s_scal) : df_sp_dot_then(m, q, &m->s_r, z, m->k_beta);
        DFCL_ARGS(m->k_p, &rc, DFCL_UINT(rows), DFCL_MEM(m->s_scal), DFCL_MEM(*z), DFCL_MEM(m->s_p));
        if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_p, n, 0);
      }
      dfcl_read(q, m->b_x, 1, 0, 16 * n, buf, &rc);
      if (rc != CL_SUCCESS) break;
      df_sp_add_correction(n, x, m->last_x, buf); /* x += d in double; last_x follows x */
      if (it >= opt.max_iterations || restart == DF_CG_MAX_RESTARTS) break;
      /* the true residual in double, and r0 for a restart as float4 */
      double rn[3];
      df_sp_residual3(a, b, b4, x, w, 1, 1, ax, rn, buf, NULL, m->h_sums);
      const double worst = df_sp_worst_of(rn, bnorm);
      if (worst <= opt.tolerance) {
        known_true = worst; /* the true residual of this x, in double: no need to compute it again */
        break;
      }
      start_rel = worst;
      ++report.restarts;
      dfcl_write(q, m->s_r, 1, 0, 16 * padded, buf, &rc);
      dfcl_copy(q, m->s_zero, m->b_x, 0, 0, 16 * n, &rc);
      if (rc != CL_SUCCESS) break;
    }
  }
  if (rc != CL_SUCCESS) {
    free(w);
    return df_cl_fail(ctx, rc, "solve", "an iteration");
  }
  report.iterations = it;
  report.recurrence_residual = rel;
  if (isnan(known_true)) { /* |b - A x| over the stopping scale, in double */
    double rn[3];
    df_sp_residual3(a, b, b4, x, w, 1, 1, ax, rn, NULL, NULL, m->h_sums);
    known_true = df_sp_worst_of(rn, bnorm);
  }
  report.true_residual = known_true;
  if (opt.method == DF_SOLVE_JACOBI) memcpy(m->last_x, x, sizeof(double) * 3 * n); /* CG's add pass keeps it */
  m->have_last = isfinite(known_true); /* ax is A x of this x, and x was finite */
  free(w);
  report.converged = report.true_residual <= opt.tolerance;
  if (rep) *rep = report;
  if (!report.converged)
    return df_fail(ctx, DF_ERR_NOT_CONVERGED,
                   "solve: true relative residual %.3g after %d iterations is above the tolerance %.3g (recurrence "
                   "estimate %.3g)",
                   report.true_residual, it, opt.tolerance, rel);
  return DF_OK;
}

df_status df_spmat_solve(df_spmat *m, const df_csr *a, const double *b, double *x, const df_solve_options *o,
                         df_solve_report *rep) {
  return b ? solve3(m, a, b, NULL, x, o, rep) : DF_ERR_INVALID_ARGUMENT;
}

df_status df_spmat_solve_b4(df_spmat *m, const df_csr *a, const float *b4, double *x, const df_solve_options *o,
                            df_solve_report *rep) {
  if (!m || !a || !b4 || !x) return DF_ERR_INVALID_ARGUMENT;
  if (!(o && o->method == DF_SOLVE_JACOBI)) return solve3(m, a, NULL, b4, x, o, rep);
  double *b = malloc(sizeof(double) * 3 * (m->rows ? m->rows : 1)); /* Jacobi iterates on b itself */
  if (!b) return df_fail(m->ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory");
  for (size_t i = 0; i < 3 * m->rows; ++i) b[i] = b4[4 * (i / 3) + i % 3];
  df_status st = solve3(m, a, b, NULL, x, o, rep);
  free(b);
  return st;
}
