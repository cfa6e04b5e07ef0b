/* Reference optimised centers of rotation (Le & Hodgins 2016), in double,
 * straight from the definition (deform.h, df_skin_cor_centers): the
 * triangles split at edge midpoints until their corners' weights agree to
 * epsilon, then, per vertex, the similarity-weighted mean of every
 * sub-triangle's centroid. O(vertices x sub-triangles): it checks the
 * kernel, which visits only the triangles sharing a joint pair. */
#ifndef LIBDEFORM_REF_COR_H
#define LIBDEFORM_REF_COR_H

#include "skin.h"

#include <stddef.h>
#include <stdint.h>

/* Sub-triangles: area, centroid and the mean of the corners' weights as a
 * sparse vector (slots offsets[t] .. offsets[t+1], joints ascending, zero
 * weights dropped). Degenerate (zero-area) ones are left out. */
typedef struct df_ref_cor_tris {
  size_t count;
  double *area;      /* count */
  double *centroid;  /* count x 3 */
  size_t *offsets;   /* count + 1 */
  uint16_t *joints;
  double *weights;
} df_ref_cor_tris;

/* Splits every triangle (ntris x 3 vertex indices, already validated)
 * into four at its edge midpoints, recursively, while some edge's corner
 * weights differ by more than epsilon in L2 and the depth is below
 * max_depth. Returns 0; -1 out of memory; -2 when more than max_count
 * sub-triangles would be made. */
int df_ref_cor_subdivide(const df_ref_skin_data *d, const uint32_t *tris, size_t ntris, double epsilon, int max_depth,
                         size_t max_count, df_ref_cor_tris *out);
void df_ref_cor_tris_free(df_ref_cor_tris *t);

/* The center of each vertex in `vertices` (count of them; NULL: every
 * vertex in order), into centers (3 floats per listed vertex):
 * sum_t s(w_i, w_t) a_t c_t / sum_t s(w_i, w_t) a_t, or the vertex itself
 * when the sum of weights is 0 (fallback[n] = 1 then, else 0; may be
 * NULL). joint_count bounds the joint indices. Returns 0, or -1 out of
 * memory. */
int df_ref_cor_centers(const df_ref_skin_data *d, uint32_t joint_count, const df_ref_cor_tris *t, double sigma,
                       const size_t *vertices, size_t count, float *centers, unsigned char *fallback);

#endif
