/* Reference delta mush (Mancewicz, Derksen, Rijpkema & Wilson 2014), in
 * double, straight from the method (docs/algorithms.md, "Delta mush"):
 * skin with LBS, smooth the result `iterations` times with
 * x <- (1 - step) x + step sum_j w_ij x_j, and add back each vertex's
 * rest-pose delta (rest position minus smoothed rest position) expressed
 * in a frame of the smoothed surface. Builds the smoothing weights and the
 * frames' topology that the kernels use too. */
#ifndef LIBDEFORM_REF_DMUSH_H
#define LIBDEFORM_REF_DMUSH_H

#include "skin.h"

#include <stddef.h>
#include <stdint.h>

/* Topology and smoothing weights. Neighbours of v: adj[adj_offsets[v] ..
 * adj_offsets[v+1]) ascending, with weights adj_w summing to 1 (no
 * neighbour: an empty row, the vertex stays put). Faces of v:
 * vf[vf_offsets[v] .. vf_offsets[v+1]) into tris (3 per triangle). */
typedef struct df_ref_dm_mesh {
  size_t vertex_count, triangle_count;
  uint32_t *adj_offsets, *adj;
  double *adj_w;
  uint32_t *vf_offsets, *vf;
  uint32_t *tris;
  size_t clamped_rows; /* cotan rows with no positive weight, smoothed uniformly instead */
  uint32_t *frame_neighbour; /* set by df_ref_dm_rest: the neighbour v's tangent aims at,
                                DF_REF_DM_IDENTITY for an identity frame */
} df_ref_dm_mesh;
#define DF_REF_DM_IDENTITY 0xffffffffu
/* A rest frame is the identity where the faces' normals cancel to below
 * this fraction of their summed lengths, or the best neighbour's smoothed
 * edge projects off the normal to below this fraction of the longest rest
 * edge of the ring (smoothing shrinks a small island, a lone triangle, to
 * a point): there float rounding would decide the frame. */
#define DF_REF_DM_CONDITION 1e-2
/* ... or that edge, or the ring's triangle height (|normal sum| / longest
 * smoothed edge), is below this fraction of the mesh's largest coordinate:
 * the device smooths in float, whose rounding (6e-8 of the coordinates,
 * some 10^-6 after the iterations) would then turn the frame by more than
 * the 1e-5 the rest pose is held to. */
#define DF_REF_DM_RESOLVE 1e-3

/* From triangles (indices < n, already checked) over rest positions.
 * cotan 0: uniform weights 1 / valence; 1: cotangent weights
 * (cot a + cot b) / 2 clamped at 0, normalised per row. 0, or -1 out of
 * memory. */
int df_ref_dm_mesh_build(size_t n, const float *positions, const uint32_t *tris, size_t ntris, int cotan,
                         df_ref_dm_mesh *out);
void df_ref_dm_mesh_free(df_ref_dm_mesh *m);

/* `iterations` smoothing steps of x (n x 3, in place); scratch n x 3. */
void df_ref_dm_smooth(const df_ref_dm_mesh *m, double step, uint32_t iterations, double *x, double *scratch);

/* Vertex v's frame on surface x (rows: tangent, bitangent, normal): the
 * normal is the area-weighted mean of its faces' normals, the tangent the
 * direction to frame_neighbour[v] projected off the normal. Returns 0 and
 * the identity when that is DF_REF_DM_IDENTITY or either vanishes. */
int df_ref_dm_frame(const df_ref_dm_mesh *m, const double *x, size_t v, double f[9]);

/* Rest data in the frames of the smoothed rest mesh: each vertex's frame
 * neighbour (the one whose edge projects longest off the normal; the
 * identity where DF_REF_DM_CONDITION fails), deltas (n x 3) = F (p - s(p)),
 * and, when non-NULL, the rest normals (n x 3) and tangent directions
 * (n x 3) in those frames. *degenerate counts identity frames. 0, or -1
 * out of memory. */
int df_ref_dm_rest(df_ref_dm_mesh *m, const float *positions, const float *normals, const float *tangents,
                   double step, uint32_t iterations, float *deltas, float *local_normals, float *local_tangents,
                   size_t *degenerate);

/* One frame: LBS of d (positions only), smoothed, plus F^T delta per
 * vertex; normals F^T n_local, tangents F^T t_local (w kept) when asked.
 * Where the frame is the identity (or vanishes in this pose) F^T is the
 * rotation of the vertex's blended joint quaternions instead (as DQS
 * blends them), so an island that smoothing shrinks to a point still
 * turns with its bones. 0, or -1 out of memory. */
int df_ref_skin_dm(const df_ref_skin_data *d, const float *mats, uint32_t joint_count, const df_ref_dm_mesh *m,
                   double step, uint32_t iterations, const float *deltas, const float *local_normals,
                   const float *local_tangents, const df_ref_skin_out *out);

#endif
