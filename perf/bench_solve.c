/* Solver benchmark: SpMV, CG iterations and ARAP steps on cotan Laplacians of
 * generated tubes (about 10k, 100k, 1M vertices), against the triad floor,
 * with peers measured in the same run: ViennaCL's CG on the same matrix
 * (a separate program, --peer) and a prefactored CHOLMOD solve (when built
 * with CHOLMOD), the direct approach libigl-style ARAP uses.
 *
 *   bench_solve [--csv FILE] [--sizes N,N,...] [--peer PATH] [--gap-max N] [--cg-cap N] [--threads T]
 *               [--estar E] [--step-runs K] [--peer-dir DIR] [--energy spokes|spokes-and-rims]
 *
 * --energy picks every ARAP run's energy (default spokes; the sweep and
 * issue 13's row use spokes-and-rims, libigl's SPOKES_AND_RIMS).
 *
 * --peer-dir DIR writes each size's ARAP problem for perf/peer_arap.py
 * (libigl): DIR/arap-N.obj, DIR/arap-N-handles.txt (index x y z per
 * handle) and DIR/arap-N-ours10.f32 (our positions after the 10 fixed
 * iterations, float32 x 3N), so both time one problem and their results
 * can be compared.
 *
 * --step-runs K times K single ARAP iterations after a 10-iteration
 * warm-up and prints the global step's minimum and median (a noisy
 * machine's mean hides a change that the minimum and median show).
 *
 * --cg-cap N caps the CG iterations of each ARAP global step in the
 * time-to-gap runs (inexact steps; 0: the library default of 2000).
 *
 * Bytes per SpMV (CSR, three right-hand sides): nnz x (4 column + 4 value)
 * + (rows + 1) x 4 offsets + rows x 16 (x, each row once) + rows x 16 (y):
 * the floor if every x entry were read once. One CG iteration adds 7
 * float4 vector passes (dot p.q, x, r, update p, r.z; reads + writes).
 * Energy gaps: (E_k - E*) / E* with E* from a converged reference (double)
 * ARAP run, for meshes up to --gap-max vertices (default 150000). */
#include "deform.h"
#include "support/fixtures.h"
#include "common.h"
#include "core/internal.h"
#include "edit/editing.h"
#include "solve/spmat.h"
#include "ref/arap.h"

#ifdef HAVE_CHOLMOD
#include <cholmod.h>
#endif

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static df_mesh tube(uint32_t rings, uint32_t segs) {
  df_cylinder c;
  df_mesh m = {0};
  if (df_cylinder_create(rings, segs, 0.5f, 2.0f, 1, 0.0f, &c)) return m;
  m.vertex_count = c.vertex_count, m.face_count = c.triangle_count;
  m.positions = c.positions, c.positions = NULL;
  m.face_indices = c.triangles, c.triangles = NULL;
  m.face_offsets = malloc(sizeof(uint32_t) * (m.face_count + 1));
  for (size_t f = 0; f <= m.face_count; ++f) m.face_offsets[f] = (uint32_t)(3 * f);
  df_cylinder_free(&c);
  return m;
}

/* Bottom ring fixed, top ring turned 60 degrees about z through (0, 2, 0). */
static size_t bend_handles(uint32_t rings, uint32_t segs, const df_mesh *m, uint32_t *h, float *t) {
  float axis[3] = {0, 0, 1}, origin[3] = {0, 2, 0}, rot[12];
  df_affine_rotation(rot, axis, (float)(M_PI / 3), origin);
  size_t k = 0;
  for (uint32_t s = 0; s < segs; ++s) {
    h[k] = s, memcpy(t + 3 * k, m->positions + 3 * s, 12), ++k;
    uint32_t v = (rings - 1) * segs + s;
    const float *p = m->positions + 3 * (size_t)v;
    h[k] = v;
    for (int r = 0; r < 3; ++r) t[3 * k + (size_t)r] = rot[4 * r] * p[0] + rot[4 * r + 1] * p[1] + rot[4 * r + 2] * p[2] + rot[4 * r + 3];
    ++k;
  }
  return k;
}

/* Writes a CSR matrix for the ViennaCL peer: rows, nnz (u64), offsets
 * (u32), columns (u32), values (double). */
static int write_csr(const char *path, const df_csr *a) {
  FILE *f = fopen(path, "wb");
  if (!f) return -1;
  uint64_t hdr[2] = {a->rows, a->row_offsets[a->rows]};
  fwrite(hdr, 8, 2, f);
  fwrite(a->row_offsets, 4, a->rows + 1, f);
  fwrite(a->col_indices, 4, hdr[1], f);
  fwrite(a->values, 8, hdr[1], f);
  return fclose(f);
}

static double peer_viennacl(const char *peer, const char *matrix) {
  if (!peer || access(peer, X_OK) != 0) return NAN;
  char cmd[2048];
  snprintf(cmd, sizeof cmd, "%s %s 60 2>/dev/null", peer, matrix);
  FILE *p = popen(cmd, "r");
  if (!p) return NAN;
  double ms = NAN;
  if (fscanf(p, "%lf", &ms) != 1) ms = NAN;
  pclose(p);
  return ms;
}

typedef struct row {
  size_t n, nnz;
  double spmv_csr_ms, spmv_ell_ms, spmv_bytes, cg_iter_ms, cg_bytes, triad;
  double vcl_iter_ms;
  double cg1_iter_ms;           /* our CG with one right-hand side, like ViennaCL's */
  double setup_ms;              /* --step-runs: ARAP set-up for a new handle set */
  double local_ms, global_ms;   /* the first 10 iterations (multigrid setup included) */
  double global_mean_ms;        /* mean over the whole gap run (steady state, warm-started) */
  double step_min_ms, step_median_ms; /* --step-runs: single steps after the 10 */
  double iter_wall_ms;          /* --step-runs: the wall time an iteration adds to a run, everything included */
  double cg_per_step;
  int it_1e3, it_1e6;
  double ms_1e3, ms_1e6;
  double chol_factor_ms, chol_solve_ms, chol_arap_1e3_ms;
} row;

#ifdef HAVE_CHOLMOD
/* CHOLMOD on L_ff: factorisation and a three-column solve (best of 5). */
static void cholmod_peer(const df_csr *a, row *r, cholmod_common *cc, cholmod_factor **Lout, cholmod_sparse **Aout) {
  size_t n = a->rows, nnz = a->row_offsets[n];
  /* lower triangle, CSC (= upper CSR of the symmetric matrix) */
  size_t lower = 0;
  for (size_t i = 0; i < n; ++i)
    for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k) lower += a->col_indices[k] >= i;
  cholmod_sparse *A = cholmod_allocate_sparse(n, n, lower, 1, 1, -1, CHOLMOD_REAL, cc);
  int *cp = A->p, *ri = A->i;
  double *x = A->x;
  size_t q = 0;
  for (size_t i = 0; i < n; ++i) { /* column i of the lower triangle = row i's entries with col >= i */
    cp[i] = (int)q;
    for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k)
      if (a->col_indices[k] >= i) ri[q] = (int)a->col_indices[k], x[q] = a->values[k], ++q;
  }
  cp[n] = (int)q;
  (void)nnz;
  double t0 = now_ms();
  cholmod_factor *L = cholmod_analyze(A, cc);
  cholmod_factorize(A, L, cc);
  r->chol_factor_ms = now_ms() - t0;
  cholmod_dense *B = cholmod_ones(n, 3, CHOLMOD_REAL, cc);
  double best = INFINITY;
  for (int rep = 0; rep < 5; ++rep) {
    t0 = now_ms();
    cholmod_dense *X = cholmod_solve(CHOLMOD_A, L, B, cc);
    best = fmin(best, now_ms() - t0);
    cholmod_free_dense(&X, cc);
  }
  r->chol_solve_ms = best;
  cholmod_free_dense(&B, cc);
  *Lout = L;
  *Aout = A;
}
#endif

static int cg_cap; /* --cg-cap: CG iterations per ARAP global step (0: the library's default) */
static int step_runs; /* --step-runs: single ARAP iterations timed after the first 10 (0: none) */
static double given_estar = NAN; /* --estar: E* given (from an earlier run at the same size): the peer's ARAP is skipped */
static double cg_tol_opt, cg_red_opt; /* --cg-tol / --cg-reduction: ARAP's global-step stopping rule (0: defaults) */
static const char *peer_dir; /* --peer-dir: where the ARAP problem goes for perf/peer_arap.py */
static df_arap_energy arap_energy = DF_ARAP_SPOKES; /* --energy */

/* The ARAP problem and our 10-iteration result for perf/peer_arap.py. */
static void write_arap_problem(df_context *cl, const df_mesh *m, const uint32_t *h, const float *t, size_t hc,
                               const float *out) {
  char path[1024];
  snprintf(path, sizeof path, "%s/arap-%zu.obj", peer_dir, m->vertex_count);
  bench_check(df_mesh_write(cl, path, m, 0), "write the ARAP mesh");
  snprintf(path, sizeof path, "%s/arap-%zu-handles.txt", peer_dir, m->vertex_count);
  FILE *f = fopen(path, "w");
  if (f) fprintf(f, "# energy %s\n", arap_energy == DF_ARAP_SPOKES ? "spokes" : "spokes-and-rims");
  for (size_t k = 0; f && k < hc; ++k) fprintf(f, "%u %.9g %.9g %.9g\n", h[k], t[3 * k], t[3 * k + 1], t[3 * k + 2]);
  int bad = !f || fclose(f) != 0;
  snprintf(path, sizeof path, "%s/arap-%zu-ours10.f32", peer_dir, m->vertex_count);
  f = bad ? NULL : fopen(path, "wb");
  if (!f || fwrite(out, 12, m->vertex_count, f) != m->vertex_count || fclose(f) != 0) {
    fprintf(stderr, "bench_solve: cannot write %s\n", path);
    exit(1);
  }
}

typedef struct gap_track {
  double estar, t0;
  int it_1e3, it_1e6;
  double ms_1e3, ms_1e6, gap;
  int last_it;
} gap_track;

static void track_gap(void *user, int it, double energy) {
  gap_track *t = user;
  t->gap = (energy - t->estar) / t->estar, t->last_it = it;
  double ms = now_ms() - t->t0;
  if (t->it_1e3 < 0 && t->gap <= 1e-3) t->it_1e3 = it, t->ms_1e3 = ms;
  if (t->it_1e6 < 0 && t->gap <= 1e-6) t->it_1e6 = it, t->ms_1e6 = ms;
}

static void bench_size(uint32_t rings, uint32_t segs, const char *peer, size_t gap_max, int threads, row *r,
                       df_context *cl, df_context *ref) {
  memset(r, 0, sizeof *r);
  r->it_1e3 = r->it_1e6 = -1;
  r->vcl_iter_ms = r->chol_factor_ms = r->chol_solve_ms = r->chol_arap_1e3_ms = NAN;
  df_mesh m = tube(rings, segs);
  const size_t n = m.vertex_count;
  r->n = n;
  uint32_t *h = malloc(sizeof(uint32_t) * 2 * segs);
  float *t = malloc(sizeof(float) * 6 * segs), *out = malloc(sizeof(float) * 3 * n);
  size_t hc = bend_handles(rings, segs, &m, h, t);
  /* the global-step matrix L_ff */
  df_csr L, Lff;
  uint32_t *comp;
  df_constraints con;
  df_laplacian(cl, &m, DF_LAPLACIAN_COTAN, &L, NULL);
  df_components(cl, &L, &comp);
  df_constraints_build(cl, "bench", &L, comp, h, hc, &con);
  df_csr_restrict(cl, &L, con.free_list, con.nfree, con.free_of, con.nfree, &Lff);
  const size_t nf = Lff.rows, nnz = Lff.row_offsets[nf];
  r->nnz = nnz;
  r->triad = triad_gbps(threads, (size_t)1 << 24);
  /* SpMV */
  df_spmat *sp;
  df_spmat_create(cl, &Lff, 1, &sp);
  float *xv = malloc(sizeof(float) * 3 * nf), *yv = malloc(sizeof(float) * 3 * nf);
  for (size_t i = 0; i < 3 * nf; ++i) xv[i] = (float)((i * 2654435761u) % 1000) / 1000.0f;
  double ks[15];
  for (int lay = 0; lay < 2; ++lay) {
    for (int rep = 0; rep < 15; ++rep) df_spmat_mul(sp, lay ? DF_SPARSE_ELL : DF_SPARSE_CSR, 3, xv, yv, &ks[rep]);
    double med = median(ks + 1, 14);
    if (lay) r->spmv_ell_ms = med;
    else r->spmv_csr_ms = med;
  }
  r->spmv_bytes = (double)nnz * 8 + (double)(nf + 1) * 4 + (double)nf * 32;
  r->cg_bytes = r->spmv_bytes + 7.0 * 2 * 16 * (double)nf;
  /* CG iterations: 60 iterations from zero with an unreachable tolerance */
  double *b = malloc(sizeof(double) * 3 * nf), *x = calloc(3 * nf, sizeof(double));
  for (size_t i = 0; i < 3 * nf; ++i) b[i] = 1.0 + (double)(i % 7);
  df_solve_options so = {DF_SOLVE_CG, 60, 1e-30, 1000, 0, 0};
  df_solve_report rep;
  df_spmat_solve(sp, &Lff, b, x, &so, &rep); /* warm-up (kernel builds) */
  memset(x, 0, sizeof(double) * 3 * nf);
  double t0 = now_ms();
  df_spmat_solve(sp, &Lff, b, x, &so, &rep);
  r->cg_iter_ms = (now_ms() - t0) / rep.iterations;
  { /* one right-hand side, the like-for-like comparison with ViennaCL */
    double *b1 = malloc(sizeof(double) * nf), *x1 = calloc(nf, sizeof(double));
    for (size_t i = 0; i < nf; ++i) b1[i] = b[3 * i];
    df_spmat_solve1(sp, &Lff, b1, x1, &so, &rep); /* warm-up */
    memset(x1, 0, sizeof(double) * nf);
    t0 = now_ms();
    df_spmat_solve1(sp, &Lff, b1, x1, &so, &rep);
    r->cg1_iter_ms = (now_ms() - t0) / rep.iterations;
    free(b1), free(x1);
  }
  /* ViennaCL's CG on the same matrix (one right-hand side per solve) */
  char mpath[256];
  snprintf(mpath, sizeof mpath, "/tmp/libdeform-bench-%d.csr", (int)getpid());
  if (peer && write_csr(mpath, &Lff) == 0) r->vcl_iter_ms = peer_viennacl(peer, mpath);
  remove(mpath);
  /* ARAP step times (10 fixed iterations) */
  df_arap_options ao = {0};
  ao.energy = arap_energy;
  ao.iterations = 10;
  df_arap *a;
  bench_check(df_arap_create(cl, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = ao}, &a),
              "arap create");
  df_arap_report ar;
  bench_check(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &ar}),
              "arap (10 iterations)");
  r->local_ms = ar.local_ms / (ar.iterations + 1), r->global_ms = ar.global_ms / ar.iterations;
  df_arap_destroy(a);
  if (peer_dir) write_arap_problem(cl, &m, h, t, hc, out);
  r->step_min_ms = r->step_median_ms = r->setup_ms = r->iter_wall_ms = NAN;
  if (step_runs > 0) { /* single iterations, each continuing from the last */
    ao.iterations = 1;
    double *g = malloc(sizeof(double) * (size_t)step_runs), *w1 = malloc(sizeof(double) * (size_t)step_runs);
    bench_check(df_arap_create(cl, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = ao}, &a),
                "arap create");
    for (int k = -10; k < step_runs; ++k) { /* 10 for setup and warm-up */
      double w0 = now_ms();
      bench_check(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &ar}),
                  "arap (one iteration)");
      if (k >= 0) g[k] = ar.global_ms, w1[k] = now_ms() - w0;
    }
    /* A run's wall time is a fixed part (its first local step and energy,
     * the positions in and out) plus its iterations: 11-iteration runs of
     * a second warm solver against the 1-iteration runs above give what
     * one iteration adds, local step, energy and global step included
     * (what libigl's arap_solve with max_iter 1 is timed for). */
    {
      df_arap_options o11 = ao;
      o11.iterations = 11;
      df_arap *a11;
      const int runs = step_runs < 5 ? step_runs : 5;
      double w11[5];
      bench_check(df_arap_create(cl, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = o11}, &a11),
                  "arap create");
      for (int k = -1; k < runs; ++k) {
        double w0 = now_ms();
        bench_check(df_arap_run(a11, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &ar}),
                    "arap (11 iterations)");
        if (k >= 0) w11[k] = now_ms() - w0;
      }
      df_arap_destroy(a11);
      r->iter_wall_ms = (median(w11, runs) - median(w1, step_runs)) / 10;
    }
    r->step_min_ms = g[0];
    for (int k = 1; k < step_runs; ++k) r->step_min_ms = fmin(r->step_min_ms, g[k]);
    r->step_median_ms = median(g, step_runs);
    /* a new handle set (the same vertices, so the cost is the set-up, not a
     * different problem): set_handles + a 1-iteration run, less the median
     * 1-iteration run of a warm solver */
    double s0 = now_ms();
    bench_check(df_arap_set_handles(a, h, hc), "arap set handles");
    bench_check(df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &ar}),
                "arap (after new handles)");
    r->setup_ms = now_ms() - s0 - median(w1, step_runs);
    df_arap_destroy(a);
    free(g), free(w1);
  }
#ifdef HAVE_CHOLMOD
  if (n > gap_max) { /* factor and solve times only */
    cholmod_common cc;
    cholmod_start(&cc);
    cholmod_factor *F;
    cholmod_sparse *A;
    cholmod_peer(&Lff, r, &cc, &F, &A);
    cholmod_free_factor(&F, &cc);
    cholmod_free_sparse(&A, &cc);
    cholmod_finish(&cc);
  }
#endif
  /* Energy gaps (E_k - E*) / E* against a converged double-precision
   * solution: with CHOLMOD, libigl-style ARAP (local step and rhs of the
   * reference in double, prefactored direct global step) run until the
   * energy stops changing (1e-12 relative), which is also the peer's
   * time-to-gap; without it the reference backend (small meshes only). */
  if (n <= gap_max) {
    double estar = given_estar;
#ifdef HAVE_CHOLMOD
    int max_it = isnan(given_estar) ? 2000 : 0, ne = 0;
    double *eseq = malloc(sizeof(double) * (size_t)(max_it + 1)), *tseq = malloc(sizeof(double) * (size_t)(max_it + 1));
    cholmod_common cc;
    cholmod_start(&cc);
    cholmod_factor *F;
    cholmod_sparse *A;
    cholmod_peer(&Lff, r, &cc, &F, &A);
    df_arap *ra;
    df_arap_options lo = {0};
  lo.energy = arap_energy;
    lo.iterations = 1;
    df_arap_create(ref, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = lo}, &ra); /* for its tables */
    const uint8_t *fixed;
    const df_arap_data *d = df_arap_tables(ra, &fixed);
    double *xx = malloc(sizeof(double) * 3 * n), *R = malloc(sizeof(double) * 9 * n), *bb = malloc(sizeof(double) * 3 * n);
    for (size_t i = 0; i < 3 * n; ++i) xx[i] = m.positions[i];
    for (size_t k = 0; k < hc; ++k)
      for (int c = 0; c < 3; ++c) xx[3 * (size_t)h[k] + (size_t)c] = t[3 * k + (size_t)c];
    cholmod_dense *B = cholmod_allocate_dense(nf, 3, nf, CHOLMOD_REAL, &cc);
    double el = r->chol_factor_ms;
    t0 = now_ms();
    df_ref_arap_local(d, xx, R);
    el += now_ms() - t0;
    eseq[0] = df_ref_arap_energy(d, xx, R), tseq[0] = el, ne = 1;
    for (int k = 1; k <= max_it; ++k) {
      t0 = now_ms();
      df_ref_arap_rhs(d, fixed, xx, R, bb);
      double *bx = B->x;
      for (size_t q = 0; q < nf; ++q)
        for (int c = 0; c < 3; ++c) bx[(size_t)c * nf + q] = bb[3 * (size_t)con.free_list[q] + (size_t)c];
      cholmod_dense *X = cholmod_solve(CHOLMOD_A, F, B, &cc);
      double *xs = X->x;
      for (size_t q = 0; q < nf; ++q)
        for (int c = 0; c < 3; ++c) xx[3 * (size_t)con.free_list[q] + (size_t)c] = xs[(size_t)c * nf + q];
      cholmod_free_dense(&X, &cc);
      df_ref_arap_local(d, xx, R);
      el += now_ms() - t0;
      eseq[ne] = df_ref_arap_energy(d, xx, R), tseq[ne] = el, ++ne;
      if (fabs(eseq[ne - 1] - eseq[ne - 2]) <= 1e-12 * fabs(eseq[ne - 2])) break;
    }
    if (isnan(given_estar)) {
      estar = eseq[ne - 1];
      fprintf(stderr, "  [%zu vertices: CHOLMOD ARAP ran %d iterations, E* = %.12g (last change %.2g)]\n", n, ne - 1, estar,
              ne > 1 ? fabs(eseq[ne - 1] - eseq[ne - 2]) / fabs(eseq[ne - 2]) : 0.0);
    }
    for (int k = 0; k < ne && isnan(given_estar); ++k)
      if ((eseq[k] - estar) / estar <= 1e-3) {
        r->chol_arap_1e3_ms = tseq[k];
        break;
      }
    cholmod_free_dense(&B, &cc);
    free(xx), free(R), free(bb);
    df_arap_destroy(ra);
    cholmod_free_factor(&F, &cc);
    cholmod_free_sparse(&A, &cc);
    cholmod_finish(&cc);
    free(eseq), free(tseq);
#else
    if (n <= 20000) {
      df_arap_options ro = {0};
  ro.energy = arap_energy;
      ro.energy_tolerance = 1e-12;
      ro.max_iterations = 3000;
      ro.cg_tolerance = 1e-10;
      ro.cg_max_iterations = 20000;
      df_arap *rr;
      df_arap_report rrep;
      if (!df_arap_create(ref, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = ro}, &rr) && !df_arap_run(rr, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &rrep})) estar = rrep.energy;
      df_arap_destroy(rr);
    }
#endif
    if (isfinite(estar)) {
      /* our ARAP as one continuous solve; the progress callback (after each
         local step) stamps the time and the gap of every iteration */
      gap_track tr = {estar, now_ms(), -1, -1, 0, 0, NAN, 0};
      df_arap_options go = {0};
  go.energy = arap_energy;
      go.iterations = n <= 20000 ? 600 : 2500;
      go.cg_max_iterations = cg_cap;
      go.cg_tolerance = cg_tol_opt, go.cg_reduction = cg_red_opt;
      go.progress = track_gap, go.user = &tr;
      df_status st = df_arap_create(cl, &(df_arap_desc){.mesh = &m, .handles = h, .handle_count = hc, .options = go}, &a);
      if (!st) st = df_arap_run(a, &(df_arap_input){DF_VIEW(t, 3 * hc)}, &(df_arap_output){DF_VIEW_MUT(out, 3 * m.vertex_count), &ar});
      r->it_1e3 = tr.it_1e3, r->ms_1e3 = tr.ms_1e3, r->it_1e6 = tr.it_1e6, r->ms_1e6 = tr.ms_1e6;
      if (!st && ar.iterations > 0)
        r->global_mean_ms = ar.global_ms / ar.iterations, r->cg_per_step = (double)ar.cg_iterations / ar.iterations;
      fprintf(stderr, "  [%zu vertices: our ARAP ran %d iterations (%s), gap %.3g, %.0f ms, %d CG iterations, %d inexact steps]\n",
              n, tr.last_it, st ? df_status_string(st) : "ok", tr.gap, now_ms() - tr.t0, ar.cg_iterations, ar.inexact_steps);
      df_arap_destroy(a);
    }
  }
  df_spmat_destroy(sp);
  df_csr_free(&L), df_csr_free(&Lff);
  df_constraints_free(&con);
  free(comp), free(xv), free(yv), free(b), free(x), free(h), free(t), free(out);
  df_mesh_free(&m);
}

int main(int argc, char **argv) {
  const char *csv_path = NULL, *peer = NULL;
  size_t sizes[8] = {10000, 100000, 1000000}, ns = 3, gap_max = 150000;
  int threads = (int)sysconf(_SC_NPROCESSORS_ONLN);
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--csv") && i + 1 < argc) csv_path = argv[++i];
    else if (!strcmp(argv[i], "--peer") && i + 1 < argc) peer = argv[++i];
    else if (!strcmp(argv[i], "--gap-max") && i + 1 < argc) gap_max = strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--threads") && i + 1 < argc) threads = atoi(argv[++i]);
    else if (!strcmp(argv[i], "--cg-cap") && i + 1 < argc) cg_cap = atoi(argv[++i]);
    else if (!strcmp(argv[i], "--step-runs") && i + 1 < argc) step_runs = atoi(argv[++i]);
    else if (!strcmp(argv[i], "--estar") && i + 1 < argc) given_estar = atof(argv[++i]);
    else if (!strcmp(argv[i], "--cg-tol") && i + 1 < argc) cg_tol_opt = atof(argv[++i]);
    else if (!strcmp(argv[i], "--cg-reduction") && i + 1 < argc) cg_red_opt = atof(argv[++i]);
    else if (!strcmp(argv[i], "--peer-dir") && i + 1 < argc) peer_dir = argv[++i];
    else if (!strcmp(argv[i], "--energy") && i + 1 < argc && !strcmp(argv[i + 1], "spokes")) arap_energy = DF_ARAP_SPOKES, ++i;
    else if (!strcmp(argv[i], "--energy") && i + 1 < argc && !strcmp(argv[i + 1], "spokes-and-rims"))
      arap_energy = DF_ARAP_SPOKES_AND_RIMS, ++i;
    else if (!strcmp(argv[i], "--sizes") && i + 1 < argc) {
      ns = 0;
      for (char *s = strtok(argv[++i], ","); s && ns < 8; s = strtok(NULL, ",")) sizes[ns++] = strtoul(s, NULL, 10);
    } else {
      fprintf(stderr, "usage: bench_solve [--csv FILE] [--sizes N,N,...] [--peer PATH] [--gap-max N] [--cg-cap N] [--threads T] "
                      "[--estar E] [--step-runs K] [--peer-dir DIR] [--energy spokes|spokes-and-rims]\n");
      return 2;
    }
  }
  if (threads < 1 || threads > 64) threads = 2;
  df_context *cl, *ref;
  df_context_options oc = {DF_BACKEND_OPENCL, NULL, DF_CONTEXT_QUIET}, orf = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
  if (df_context_create(&oc, &cl) || df_context_create(&orf, &ref)) {
    fprintf(stderr, "bench_solve: %s\n", df_last_error(NULL));
    return 1;
  }
  FILE *csv = csv_path ? fopen(csv_path, "w") : NULL;
  if (csv)
    fprintf(csv, "vertices,nnz,spmv_csr_ms,spmv_ell_ms,spmv_gbps,spmv_fraction_of_triad,cg_iter_ms,cg_gbps,"
                 "cg_fraction_of_triad,viennacl_iter_ms_1rhs,arap_local_ms,arap_global_ms,it_1e3,ms_1e3,it_1e6,ms_1e6,"
                 "cholmod_factor_ms,cholmod_solve3_ms,cholmod_arap_1e3_ms,triad_gbps,cg1_iter_ms,arap_step_global_ms,"
                 "arap_setup_ms,arap_iter_wall_ms\n");
  printf("device: %s\n", df_context_device_name(cl));
  printf("%9s %9s | %8s %8s %6s | %8s %6s | %9s | %7s %8s | %11s %11s | %9s %9s %9s\n", "vertices", "nnz", "spmvCSR",
         "spmvELL", "%triad", "CG it ms", "%triad", "VCL it ms", "local", "global", "1e-3 it/ms", "1e-6 it/ms", "chol fac",
         "chol sol3", "chol 1e-3");
  printf("(global: mean of the first 10 steps, multigrid setup included; the steady state follows each row)\n");
  for (size_t k = 0; k < ns; ++k) {
    uint32_t segs = (uint32_t)fmax(16, round(sqrt((double)sizes[k] / 2))), rings = (uint32_t)(sizes[k] / segs);
    row r;
    memset(&r, 0, sizeof r);
    r.global_mean_ms = r.cg_per_step = NAN;
    bench_size(rings, segs, peer, gap_max, threads, &r, cl, ref);
    double sg = r.spmv_bytes / (r.spmv_csr_ms * 1e-3) / 1e9, cg = r.cg_bytes / (r.cg_iter_ms * 1e-3) / 1e9;
    char g3[32] = "-", g6[32] = "-";
    if (r.it_1e3 >= 0) snprintf(g3, sizeof g3, "%d/%.0f", r.it_1e3, r.ms_1e3);
    if (r.it_1e6 >= 0) snprintf(g6, sizeof g6, "%d/%.0f", r.it_1e6, r.ms_1e6);
    else if (r.it_1e3 >= 0) snprintf(g6, sizeof g6, "not reached");
    printf("%9zu %9zu | %8.3f %8.3f %5.0f%% | %8.3f %5.0f%% | %9.3f | %7.2f %8.2f | %11s %11s | %9.1f %9.2f %9.1f\n", r.n,
           r.nnz, r.spmv_csr_ms, r.spmv_ell_ms, 100 * sg / r.triad, r.cg_iter_ms, 100 * cg / r.triad, r.vcl_iter_ms,
           r.local_ms, r.global_ms, g3, g6, r.chol_factor_ms, r.chol_solve_ms, r.chol_arap_1e3_ms);
    printf("%9s CG iteration with one right-hand side: %.3f ms%s", "", r.cg1_iter_ms, r.vcl_iter_ms > 0 ? "" : "\n");
    if (r.vcl_iter_ms > 0) printf(", %.2fx ViennaCL's\n", r.cg1_iter_ms / r.vcl_iter_ms);
    if (isfinite(r.global_mean_ms) && r.global_mean_ms > 0)
      printf("%9s global step over the gap run: %.2f ms (%.1f CG iterations per step)%s%.2fx CHOLMOD's 3-column solve\n", "",
             r.global_mean_ms, r.cg_per_step, r.chol_solve_ms > 0 ? ", " : "", r.chol_solve_ms > 0 ? r.global_mean_ms / r.chol_solve_ms : 0.0);
    if (isfinite(r.step_median_ms))
      printf("%9s single steps (%d after 10): global step min %.2f, median %.2f ms%s%.2fx CHOLMOD's 3-column solve\n", "",
             step_runs, r.step_min_ms, r.step_median_ms, r.chol_solve_ms > 0 ? ", median " : "",
             r.chol_solve_ms > 0 ? r.step_median_ms / r.chol_solve_ms : 0.0);
    if (isfinite(r.iter_wall_ms))
      printf("%9s a whole iteration (local step, energy, global step): %.2f ms; a new handle set: %.1f ms\n", "",
             r.iter_wall_ms, r.setup_ms);
    fflush(stdout);
    if (csv)
      fprintf(csv, "%zu,%zu,%.4f,%.4f,%.2f,%.3f,%.4f,%.2f,%.3f,%.4f,%.3f,%.3f,%d,%.1f,%d,%.1f,%.2f,%.3f,%.1f,%.2f,%.4f,%.3f,%.3f,%.3f\n", r.n,
              r.nnz, r.spmv_csr_ms, r.spmv_ell_ms, sg, sg / r.triad, r.cg_iter_ms, cg, cg / r.triad, r.vcl_iter_ms,
              r.local_ms, r.global_ms, r.it_1e3, r.ms_1e3, r.it_1e6, r.ms_1e6, r.chol_factor_ms, r.chol_solve_ms,
              r.chol_arap_1e3_ms, r.triad, r.cg1_iter_ms, r.step_median_ms, r.setup_ms,
              r.iter_wall_ms);
  }
  if (csv) fclose(csv);
  df_context_destroy(cl);
  df_context_destroy(ref);
  return 0;
}
