/* Skinning decomposition (Le & Deng 2012, "Smooth Skinning Decomposition
 * with Rigid Bones"), in double: from a rest mesh and examples in
 * correspondence, rigid bone transforms per example and sparse convex
 * weights, alternating
 *   weights:    per vertex, min |sum_b w_b T_eb p - v_e|^2 over the
 *               examples, w >= 0, sum w = 1 (a heavily weighted
 *               affinity row), at most k non-zero: an active-set NNLS on
 *               the candidates' normal equations, the k largest kept and
 *               solved again;
 *   transforms: per example, bone by bone, the rigid T_b minimising
 *               sum_i |w_ib T_b p_i - q_i|^2 with q_i the example minus
 *               the other bones' share (weighted Procrustes).
 * Bones start from clusters of vertex trajectories (farthest-point seeds,
 * k-means, then reassignment to the cluster whose rigid motion fits
 * best). Plain arrays in, a code out. */
#ifndef LIBDEFORM_REF_FITSKIN_H
#define LIBDEFORM_REF_FITSKIN_H

#include "parallel.h"

#include <stddef.h>
#include <stdint.h>

#define DF_REF_FITSKIN_MAX_CANDIDATES 32
#define DF_REF_FITSKIN_MAX_INFLUENCES 8

/* Another executor of the weight step and the error (the OpenCL
 * backend's kernels, host/weights/fitskin.c), each the same computation as
 * the reference's own; a NULL hook: the reference's on p->parallel.
 *   weights: every vertex's weight step under the transforms (E x B x 12),
 *            joints and weights (n x k) out;
 *   errors:  for each example e, sq[e] the sum over the vertices of the
 *            fit's squared error and max_sq[e] the largest.
 * Each returns 0, or -1 (its executor keeps why; the solve then fails). */
typedef struct df_ref_fitskin_device {
  void *user;
  int (*weights)(void *user, const double *transforms, uint16_t *joints, float *weights);
  int (*errors)(void *user, const double *transforms, const uint16_t *joints, const float *weights, double *sq,
                double *max_sq);
} df_ref_fitskin_device;

typedef struct df_ref_fitskin {
  size_t vertex_count;
  uint32_t example_count, bones, influences, iterations;
  uint32_t candidates;     /* bones tried per vertex in the weight step (the best single-bone
                              fits), influences..DF_REF_FITSKIN_MAX_CANDIDATES */
  const float *rest;       /* vertex_count x 3 */
  const float *examples;   /* example_count x vertex_count x 3 */
  df_ref_parallel parallel;
  const df_ref_fitskin_device *device; /* NULL: all on the host */
} df_ref_fitskin;

typedef struct df_ref_fitskin_result {
  double *transforms;      /* example_count x bones x 12 (3x4 row-major), filled */
  uint16_t *joints;        /* vertex_count x influences, filled (unused slots: joint 0, weight 0) */
  float *weights;          /* vertex_count x influences, filled */
  double *heads;           /* bones x 3: each bone's rest centroid, filled */
  double *rms, *max;       /* example_count each, filled: the reconstruction error */
  double *history;         /* iterations + 1: the overall RMS after the start and each iteration, or NULL */
  uint32_t iterations_run;
  uint32_t empty_bones;    /* bones no vertex ended up on (their transforms: the identity) */
} df_ref_fitskin_result;

/* 0; -1 out of memory. The result depends on the input only (not on
 * `parallel`). */
int df_ref_fitskin_solve(const df_ref_fitskin *p, df_ref_fitskin_result *r);

#endif
