/* Test fixtures: the procedural cylinder rig that the demo, the tests and
 * the benchmarks skin, solve and write as glTF. Not part of the library's
 * API (deform.h): built into build/CONFIG/libdfsupport.a, which the CLI,
 * the tests and the benchmarks link before libdeform. */
#ifndef LIBDEFORM_SUPPORT_FIXTURES_H
#define LIBDEFORM_SUPPORT_FIXTURES_H

#include "deform.h"

#ifdef __cplusplus
extern "C" {
#endif

/* -------------------------------------------------------- procedural rigs */

/* A cylinder along +y with `rings` x `segments` vertices (rings >= 2,
 * segments >= 3), radius r, height h, skinned to a chain of `bones` bones
 * (1..8) that split the height evenly; each vertex has two influences with
 * weights blending linearly across each joint over +-blend*h/bones.
 * Arrays are malloc'ed; free with df_cylinder_free. Used by the demo, the
 * tests and the benchmarks. */
typedef struct df_cylinder {
  size_t vertex_count, triangle_count;
  uint32_t bones;
  float radius, height;
  float *positions;   /* vertex_count x 3 */
  float *normals;     /* vertex_count x 3 */
  uint16_t *joints;   /* vertex_count x 2 */
  float *weights;     /* vertex_count x 2 */
  uint32_t *triangles; /* triangle_count x 3 */
  float *bone_origins; /* bones x 3: where each bone starts (its joint), on the axis */
  uint32_t rings, segments; /* vertex v = ring * segments + k */
} df_cylinder;

df_status df_cylinder_create(uint32_t rings, uint32_t segments, float radius, float height, uint32_t bones,
                             float blend, df_cylinder *out);
void df_cylinder_free(df_cylinder *cyl);

/* The cylinder as an animated, skinned, morphing glTF asset (node 0 draws
 * it, nodes 1..bones are the joint chain), written through tinygltf with
 * interleaved positions + normals (byteStride 24), UNSIGNED_BYTE joints,
 * a sparse morph target "bulge" (extras.targetNames) and one animation
 * "bend": LINEAR rotations about z, a STEP root translation, a LINEAR morph
 * weight, `keys` keys over `duration` seconds. The mesh node has a
 * translation of its own, which skinning must ignore. */
typedef struct df_cylinder_gltf_options {
  uint32_t keys;   /* >= 2 */
  float duration;  /* seconds, > 0 */
  float bend;      /* peak bend of bone 1 in radians (bone b bends bend / b) */
  int morph;       /* add the bulge target */
} df_cylinder_gltf_options;

df_status df_cylinder_write_gltf(df_context *ctx, const df_cylinder *cyl, const df_cylinder_gltf_options *options,
                                 const char *path);

/* The generator's own pose at time t, computed from its key values (not
 * from the file): bones x 12 joint matrices (rest to world) and the bulge
 * weight (may be NULL). */
df_status df_cylinder_gltf_pose(const df_cylinder *cyl, const df_cylinder_gltf_options *options, double t,
                                float *joint_matrices, float *morph_weight);

/* The bulge target's position deltas (vertex_count x 3). */
void df_cylinder_bulge(const df_cylinder *cyl, float *deltas);

/* The volume inside `positions` (the cylinder's vertices, posed): the
 * tube closed by a fan from each end ring's centroid, wound against the
 * tube's triangles. */
double df_cylinder_volume(const df_cylinder *cyl, const float *positions);

/* Smooth weights over a chain of `bones` joints at heights (j + 0.5) h /
 * bones, in place of the cylinder's own two: w_j ~ exp(-((y - y_j) /
 * spread)^2) (1 + jitter sin(3 theta + j)), theta the angle about the
 * axis (jitter 0: weights depend on the height alone), the K largest kept
 * and normalised. joints / weights: vertex_count x K. */
void df_cylinder_chain_weights(const df_cylinder *cyl, uint32_t bones, uint32_t K, double spread, double jitter,
                               uint16_t *joints, float *weights);

/* A batch of rig frames or body parameters as packed arrays (NULL: an
 * absent optional input or output), run through df_rig_run /
 * df_rig_run_unfused (fused = 0) or df_body_run with view sizes taken
 * from the object's info (host/support/batches.c). */
typedef struct df_fixture_rig_batch {
  size_t count;
  const float *target_weights, *joint_matrices;
  float *positions, *normals;
} df_fixture_rig_batch;
df_status df_fixture_rig_run(df_rig *r, const df_fixture_rig_batch *b, int fused, df_skin_method method);

typedef struct df_fixture_body_batch {
  size_t count;
  const float *betas, *poses, *translations;
  float *positions, *joints;
  df_skin_method method;
} df_fixture_body_batch;
df_status df_fixture_body_run(df_body *b, const df_fixture_body_batch *p);

#ifdef __cplusplus
}
#endif
#endif
