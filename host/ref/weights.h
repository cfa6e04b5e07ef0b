/* Reference skinning weights in double, straight from the definitions:
 * the distance from a point to a handle (its nearest segment), nearest
 * handle and Shepard's inverse distance weights. The device kernel
 * (kernels/weights.cl) is checked against these. */
#ifndef LIBDEFORM_REF_WEIGHTS_H
#define LIBDEFORM_REF_WEIGHTS_H

#include <stddef.h>
#include <stdint.h>

/* Distance from x to the segment a..b (a point when a == b). */
double df_ref_segment_distance(const double x[3], const float a[3], const float b[3]);

/* Handles as in deform.h's df_weight_handles: segments (6 floats each)
 * sorted by handle, handle_offsets[h] .. handle_offsets[h + 1] those of
 * handle h. */
typedef struct df_ref_handles {
  uint32_t count;
  const float *segments;
  const uint32_t *offsets; /* count + 1 */
} df_ref_handles;

/* The distance from x to each handle (count doubles). */
void df_ref_handle_distances(const df_ref_handles *h, const float x[3], double *d);

/* One row of weights (count floats) for point x: nearest (1 for the
 * nearest handle, the lower index on ties) or, with nearest 0,
 * w_h = 1 / ((d_h * inv_scale)^power + eps) normalised to sum 1. */
void df_ref_distance_weights(const df_ref_handles *h, const float x[3], int nearest, double power, double eps,
                             double inv_scale, float *w);

#endif
