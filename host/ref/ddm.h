/* Reference direct delta mush (Le & Lewis 2019, variant 0 and its
 * alpha / kappa blend), in double, from the paper's closed form
 * (docs/algorithms.md, "Direct delta mush"):
 *   Psi_ij = sum_k B_ki w_kj u_k u_k^T,   u_k = (p_k, 1),
 *   B^T = ((1 + lambda) I - lambda P)^-iterations, P the row-normalised
 *   smoothing weights of the delta mush topology (ref/dmush.h);
 *   Omega_ij = (1 - alpha) Psi_ij + alpha w'_ij P_i with w' the weights
 *   smoothed with kappa and P_i = (p_i, 1)(p_i, 1)^T, p_i = sum_j Psi_ij's
 *   translation column;
 * then per frame Q_i = sum_j M_j Omega_ij and x_i = R_i p_i' + t_i from its
 * rigid fit (R_i the closest rotation of the cross-covariance block). */
#ifndef LIBDEFORM_REF_DDM_H
#define LIBDEFORM_REF_DDM_H

#include "parallel.h"
#include "dmush.h"

#include <stddef.h>
#include <stdint.h>

/* Per vertex `keep` entries (joint, Omega as 10 floats: 00 01 02 03 11 12
 * 13 22 23 33 of the symmetric 4x4), the joints with the largest smoothed
 * weight Omega_33 first; a vertex with fewer joints pads with joint 0 and
 * a zero Omega. */
typedef struct df_ref_ddm {
  size_t vertex_count;
  uint32_t keep;
  uint16_t *joints; /* vertex_count x keep */
  float *omega;     /* vertex_count x keep x 10 */
  double max_dropped; /* the largest smoothed-weight mass a vertex lost to `keep` */
  int sweeps;         /* the most fixed-point sweeps one solve took */
} df_ref_ddm;


/* d: the skin's rest data (normalised weights); m: the topology (only its
 * rows and weights are read). Joints are smoothed in batches of 8 through
 * `parallel` and merged in joint order, so the result does not depend on
 * it. 0, or -1 out of memory. */
int df_ref_ddm_precompute(const df_ref_skin_data *d, uint32_t joint_count, const df_ref_dm_mesh *m, uint32_t iterations,
                          double lambda, double kappa, double alpha, uint32_t keep, df_ref_parallel parallel,
                          df_ref_ddm *out);
void df_ref_ddm_free(df_ref_ddm *o);

/* One frame: positions (and normals / tangents by R_i when both the rest
 * data and out have them). A vertex whose Omega_33 sum is not positive
 * (no weight reached it) keeps its rest position. Returns 0. */
int df_ref_skin_ddm(const df_ref_skin_data *d, const float *mats, const df_ref_ddm *o, const df_ref_skin_out *out);

#endif
