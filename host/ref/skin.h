/* Reference skinning: LBS and DQS in double precision, written straight
 * from the equations (docs/algorithms.md). Checks every kernel. */
#ifndef LIBDEFORM_REF_SKIN_H
#define LIBDEFORM_REF_SKIN_H

#include <stddef.h>
#include <stdint.h>

/* Rest data, tightly packed. Influences of vertex v are the slots
 * [offsets[v], offsets[v+1]) when offsets is non-NULL, else [v*K, v*K+K). */
typedef struct df_ref_skin_data {
  size_t vertex_count;
  uint32_t influences; /* K, for the fixed layout */
  const uint32_t *offsets;
  const uint16_t *joints;
  const float *weights; /* normalised to sum 1 */
  const float *positions;  /* n x 3 */
  const float *normals;    /* n x 3 or NULL */
  const float *tangents;   /* n x 4 or NULL */
} df_ref_skin_data;

/* Output arrays with byte strides; a NULL pointer skips that attribute. */
typedef struct df_ref_skin_out {
  float *positions;
  size_t position_stride;
  float *normals;
  size_t normal_stride;
  float *tangents;
  size_t tangent_stride;
} df_ref_skin_out;

/* x' = (sum_j w_j M_j) x; n' = normalize(A^-T n) with A the blended 3x3;
 * t' = normalize(A t), w kept. `mats`: joint_count 3x4 row-major. */
void df_ref_skin_lbs(const df_ref_skin_data *d, const float *mats, const df_ref_skin_out *out);

/* |det A| / |A|_F^3 of vertex v's blended 3x3 (LBS): about 0.19 for a
 * rotation, 0 for a singular blend. Below DF_REF_NORMAL_UNDEFINED the sign
 * of det A, and with it the normal's orientation, is not resolved in
 * float arithmetic, so kernels and the reference may legitimately disagree
 * there; check mode and the tests do not compare such normals. */
#define DF_REF_NORMAL_UNDEFINED 1e-5
double df_ref_lbs_det_ratio(const df_ref_skin_data *d, const float *mats, size_t v);

/* Kavan et al. 2008 DQS. When any joint's linear part is not a rotation
 * (|A^T A - I| > 1e-5) the two-phase method is used: M_j = [R_j|t_j] S_j by
 * polar decomposition, x_s = (sum w_j S_j) x, then DQS of the [R_j|t_j].
 * Returns 0, or -1 when out of memory; *two_phase says which path ran. */
/* DQS blends each influence's quaternion in the hemisphere of the
 * vertex's dominant one: the sign of dot(q_dominant, q_j) decides, and the
 * blend jumps where that dot crosses 0. Within float rounding of 0 a kernel
 * and the reference may decide differently, both rightly, so check mode and
 * the tests do not compare vertices whose smallest |dot| is below
 * DF_REF_DQS_SIGN_UNDEFINED (a random 1000-joint pose had one among 60 000:
 * dot -2.2e-8, positions 0.45 apart). df_ref_dqs_rotations writes the
 * joints' unit rotation quaternions as DQS uses them (J x 4, into q),
 * df_ref_dqs_margin the smallest |dot| over vertex v's influences with
 * non-zero weight. */
#define DF_REF_DQS_SIGN_UNDEFINED 1e-6
void df_ref_dqs_rotations(const float *mats, uint32_t joint_count, double *q);
double df_ref_dqs_margin(const df_ref_skin_data *d, const double *q, size_t v);

int df_ref_skin_dqs(const df_ref_skin_data *d, const float *mats, uint32_t joint_count, const df_ref_skin_out *out,
                    int *two_phase);

/* CoR skinning of one frame (deform.h, DF_SKIN_COR), x' = R S (x - p) +
 * sum_j w_j M_j p with p the vertex's center (centers: n x 3): R the
 * rotation of the normalised quaternion blend in the dominant joint's
 * hemisphere (as DQS), S the linear blend of the joints' polar scale/shear
 * parts when df_ref_needs_two_phase (else the identity; the quaternions
 * then come from the polar rotations). Normals: R S^-T n; tangents: R S t.
 * Returns 0, or -1 out of memory. */
int df_ref_skin_cor(const df_ref_skin_data *d, const float *centers, const float *mats, uint32_t joint_count,
                    const df_ref_skin_out *out);

/* Decides the DQS path: 1 when some joint has scale or shear. */
int df_ref_needs_two_phase(const float *mats, uint32_t joint_count);

#endif
