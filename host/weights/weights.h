/* The weights wing's private header (host/weights/). */
#ifndef LIBDEFORM_WEIGHTS_WEIGHTS_H
#define LIBDEFORM_WEIGHTS_WEIGHTS_H

#include "core/internal.h"
#include "ref/cholesky.h"
#include "ref/weights.h"

/* Checks `h` (sorted, every handle present, finite) and gives its
 * per-handle segment offsets (handle_count + 1, malloc'ed). */
df_status df_weights_handle_offsets(df_context *ctx, const char *who, const df_weight_handles *h, uint32_t **offsets);

/* The k-harmonic system (host/weights/harmonic.c): which handle fixes
 * each vertex (-1: free), the free vertices' numbering, the lumped mass,
 * Q = L (M^-1 L)^(order-1) and its free block Q_FF. */
typedef struct df_weights_system {
  size_t n, nf;
  uint32_t H;
  int32_t *fixed;  /* n */
  uint32_t *unk;   /* n: the free index, UINT32_MAX for a fixed vertex */
  double *mass;    /* n */
  df_csr Q, Qff;
} df_weights_system;
df_status df_weights_system_build(df_context *ctx, const df_weights_desc *desc, const uint32_t *offsets, int order,
                                  df_weights_system *sys, df_weights_report *report);
void df_weights_system_free(df_weights_system *sys);
/* b (nf x H, row-major) = -Q_FC W_C. */
void df_weights_system_rhs(const df_weights_system *sys, double *b);
/* sum_h w_h^T Q w_h / 2 over all vertices (weights: n x H). */
double df_weights_system_energy(const df_weights_system *sys, const float *weights);
/* The fixed vertices' rows of weights: 1 for their handle, 0 elsewhere. */
void df_weights_system_fill_fixed(const df_weights_system *sys, float *weights);

/* The weights' linear solves (host/weights/solver.c): A set once (per BBW
 * penalty), then X = A^-1 B for all H columns at once (B, X: nf x H
 * row-major; X is CG's starting guess). DIRECT factors A on the host;
 * AUTO is DIRECT, falling back to CG when the factor does not fit in
 * memory; CG is the context's backend's. */
typedef struct df_weights_lsolve {
  df_context *ctx;
  const df_weights_system *sys;
  size_t nf;
  int direct, fallback;
  uint32_t *order; /* DIRECT: the nested-dissection order of the free vertices, for every A */
  df_ref_cholesky chol;
  struct df_spmat *sp;
  const df_csr *a;
} df_weights_lsolve;
df_status df_weights_lsolve_init(df_context *ctx, const df_weights_desc *desc, const df_weights_system *sys,
                                 df_weights_lsolve *s);
df_status df_weights_lsolve_set(df_weights_lsolve *s, const df_csr *a);
/* CG's iterations and true residuals go into report with each solve. */
df_status df_weights_lsolve_solve(df_weights_lsolve *s, uint32_t H, const double *B, double *X,
                                  const df_solve_options *so, df_weights_report *report);
/* DIRECT: the true residual of X against B (one product) into
 * report->solver_residual; with CG nothing (it has been reported). */
void df_weights_lsolve_check(const df_weights_lsolve *s, uint32_t H, const double *B, const double *X,
                             df_weights_report *report);
void df_weights_lsolve_free(df_weights_lsolve *s);

/* Which handle fixes each vertex (-1: free; n entries), as deform.h's
 * k-harmonic methods say; every connected component gets one. */
df_status df_weights_fixed_vertices(df_context *ctx, const df_weights_desc *desc, const uint32_t *offsets, int32_t *fixed,
                                    df_weights_report *report);
/* m's topology, refused (message: "WHO: ... NEED needs ...") when an edge
 * has more than two faces or a vertex none (host/weights/geodesic.c). */
df_status df_weights_surface_topology(df_context *ctx, const char *who, const char *need, const df_mesh *m,
                                      df_topology *t);

/* The diagonal of the points' box (1 when it is 0). */
double df_weights_box_diagonal(const float *points, size_t n);

/* The k-harmonic weights (host/weights/harmonic.c), geodesic weights
 * (host/weights/geodesic.c) and bounded biharmonic weights
 * (host/weights/bbw.c): desc checked, the offsets of its handles. */
df_status df_weights_harmonic(df_context *ctx, const df_weights_desc *desc, const uint32_t *offsets, float *weights,
                              df_weights_report *report);
df_status df_weights_geodesic(df_context *ctx, const df_weights_desc *desc, const uint32_t *offsets, float *weights,
                              df_weights_report *report);
df_status df_weights_bbw(df_context *ctx, const df_weights_desc *desc, const uint32_t *offsets, float *weights,
                         df_weights_report *report);

#endif
