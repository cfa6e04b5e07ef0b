/* Skinning methods past LBS: the centers-of-rotation and direct delta
 * mush precomputes and the per-frame cost of LBS, DQS, CoR, delta mush
 * and direct delta mush on the same mesh, with the bandwidth floor from a triad measured in
 * the same run.
 *
 *   bench_methods [--vertices N,N..] [--bones B] [--influences K]
 *                 [--jitter J] [--epsilon E] [--precompute-max N]
 *                 [--reps R] [--csv FILE]
 *
 * The mesh is a cylinder of N vertices (250 around, N / 250 rings; about
 * 2N triangles) skinned to a chain of B joints with K influences per
 * vertex (df_cylinder_chain_weights: Gaussian falloff along the axis,
 * varied around it by J so that vertices do not share weight vectors).
 * The CoR centers are computed for meshes up to --precompute-max vertices
 * (default 100000: the precompute is O(terms), minutes beyond); above, the
 * rest positions stand in for them, which costs the runtime the same.
 * Positions only per frame. Bytes per vertex, with neighbours' rows
 * counted once (the cache's best case): 24 + 6K (LBS, DQS); 36 + 6K (CoR
 * reads its center too); delta mush LBS's 24 + 6K, the pack 28, per
 * smoothing iteration 92 (a float4 row read and written, the row offset,
 * 7 column-value pairs at valence 6) and the frames pass 144 (its row, 6
 * faces' ids and corners, the frame neighbour, the delta, the output);
 * direct delta mush 12 + 8 x 50 + 12 (its rest position, 8 Omegas of 12
 * floats and their joints, the output). Kernel
 * times from profiling (delta mush: the sum of its launches), medians after warm-up. */
#include "deform.h"
#include "common.h"
#include "support/fixtures.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* Joint j bends about z by a frame-dependent angle at its own height. */
static void chain_pose(const df_cylinder *c, uint32_t bones, int frame, float *mats) {
  for (uint32_t j = 0; j < bones; ++j) {
    const float axis[3] = {0, 0, 1};
    const float at[3] = {0, (float)(j * c->height / bones), 0};
    df_affine_rotation(mats + 12 * (size_t)j, axis, (float)(0.3 * sin(0.7 * frame + j)), at);
  }
}

static double frame_ms(df_skin *s, const df_cylinder *c, uint32_t bones, float *mats, float *out, int reps) {
  double *t = malloc(sizeof(double) * (size_t)reps);
  if (!t) bench_check(DF_ERR_OUT_OF_MEMORY, "frame times");
  df_skin_output o = {{out, c->vertex_count * 12, 0}, {NULL, 0, 0}, {NULL, 0, 0}};
  for (int r = -3; r < reps; ++r) {
    chain_pose(c, bones, r, mats);
    bench_check(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, 12 * (size_t)bones)}, &o), "df_skin_run");
    df_skin_info info;
    df_skin_get_info(s, &info);
    if (r >= 0) t[r] = info.last_kernel_ms;
  }
  double m = median(t, reps);
  free(t);
  return m;
}

static int parse_sizes(const char *t, size_t *out, int max) {
  int k = 0;
  while (*t && k < max) {
    char *end;
    out[k++] = (size_t)strtoull(t, &end, 10);
    if (end == t) return -1;
    t = *end == ',' ? end + 1 : end;
  }
  return k;
}

static void one_size(df_context *ctx, size_t want, long bones, long K, double jitter, double epsilon, size_t pre_max,
                     long reps, double triad, FILE *csv) {
  const uint32_t segments = 250, rings = (uint32_t)(want / segments);
  df_cylinder c;
  bench_check(df_cylinder_create(rings, segments, 0.25f, 4.0f, 2, 0.25f, &c), "cylinder");
  size_t n = c.vertex_count;
  uint16_t *joints = malloc(sizeof(uint16_t) * n * (size_t)K);
  float *weights = malloc(sizeof(float) * n * (size_t)K), *out = malloc(12 * n), *mats = malloc(48 * (size_t)bones);
  if (!joints || !weights || !out || !mats) bench_check(DF_ERR_OUT_OF_MEMORY, "rig");
  df_cylinder_chain_weights(&c, (uint32_t)bones, (uint32_t)K, 4.0 / bones, jitter, joints, weights);
  printf("\nmesh: %zu vertices, %zu triangles, %ld joints, %ld influences, jitter %g\n", n, c.triangle_count, bones, K,
         jitter);
  df_skin_desc d = {.vertex_count = n,
                    .influences = (uint32_t)K,
                    .joint_count = (uint32_t)bones,
                    .positions = {c.positions, n * 12, 0},
                    .joints = {joints, n * (size_t)K * 2, 0},
                    .weights = {weights, n * (size_t)K * 4, 0},
                    .method = DF_SKIN_LBS};
  if (n > pre_max) d.centers = (df_view){c.positions, n * 12, 0}; /* stand-ins: the runtime costs the same */
  df_skin *s = NULL;
  bench_check(df_skin_create(ctx, &d, &s), "df_skin_create");
  if (n <= pre_max) {
    df_cor_desc cd = {c.triangle_count, {c.triangles, c.triangle_count * 12, 0}, 0, epsilon};
    df_cor_report rep;
    /* once to build the kernel, once timed */
    bench_check(df_skin_cor_centers(s, &cd, NULL, &rep), "df_skin_cor_centers");
    bench_check(df_skin_cor_centers(s, &cd, NULL, &rep), "df_skin_cor_centers");
    printf("CoR precompute: %.1f ms (kernel %.1f ms); %zu sub-triangles, %zu distinct weights, %zu pair entries, "
           "%.3g evaluations (%.2f G/s), %zu fallback\n",
           rep.ms, rep.kernel_ms, rep.subdivided_triangles, rep.distinct_weights, rep.pair_entries, rep.evaluations,
           rep.evaluations / (rep.kernel_ms * 1e6), rep.fallback_vertices);
    if (csv) fprintf(csv, "cor_precompute,%zu,%zu,%ld,%.3f,,,,%.2f\n", n, c.triangle_count, K, rep.ms, triad);
  } else {
    printf("CoR precompute: skipped above --precompute-max %zu (rest positions as centers)\n", pre_max);
  }
  df_dm_desc dd = {c.triangle_count, {c.triangles, c.triangle_count * 12, 0}, 0, 0, DF_SMOOTH_UNIFORM};
  bench_check(df_skin_delta_mush(s, &dd, NULL), "df_skin_delta_mush");
  /* direct delta mush: its precompute timed up to --precompute-max; above, one smoothing
     iteration stands in (the per-frame kernel costs the same) */
  df_ddm_desc ddd = {c.triangle_count, {c.triangles, c.triangle_count * 12, 0}, n <= pre_max ? 0 : 1, 0, 0, 0, 0,
                     DF_SMOOTH_UNIFORM};
  df_ddm_report drep;
  bench_check(df_skin_direct_delta_mush(s, &ddd, &drep), "df_skin_direct_delta_mush");
  printf("DDM precompute: %.1f ms (%s, host, double), %d sweeps per step, mass dropped %.2e\n", drep.ms,
         n <= pre_max ? "10 iterations" : "1 iteration, a stand-in", drep.sweeps, drep.max_dropped);
  if (csv && n <= pre_max) fprintf(csv, "ddm_precompute,%zu,%zu,%ld,%.3f,,,,%.2f\n", n, c.triangle_count, K, drep.ms, triad);
  const df_skin_method ms[5] = {DF_SKIN_LBS, DF_SKIN_DQS, DF_SKIN_COR, DF_SKIN_DM, DF_SKIN_DDM};
  const char *names[5] = {"lbs", "dqs", "cor", "dm", "ddm"};
  /* DDM reads its rest position, 8 x (12 floats of Omega + a joint index) and writes 12 */
  const double per_vertex[5] = {24.0 + 6.0 * K, 24.0 + 6.0 * K, 36.0 + 6.0 * K,
                                24.0 + 6.0 * K + 28 + DF_DM_DEFAULT_ITERATIONS * 92.0 + 144,
                                12.0 + DF_DDM_DEFAULT_INFLUENCES * (48.0 + 2.0) + 12};
  double t[5];
  for (int m = 0; m < 5; ++m) {
    bench_check(df_skin_set_method(s, ms[m]), "df_skin_set_method");
    t[m] = frame_ms(s, &c, (uint32_t)bones, mats, out, (int)reps);
    double floor_ms = (double)n * per_vertex[m] / (triad * 1e9) * 1e3;
    printf("%-3s %9.3f ms/frame (kernel), floor %8.3f ms (%5.2fx), %5.2fx LBS\n", names[m], t[m], floor_ms,
           t[m] / floor_ms, t[m] / t[0]);
    if (csv)
      fprintf(csv, "%s,%zu,%zu,%ld,%.4f,%.4f,%.3f,%.3f,%.2f\n", names[m], n, c.triangle_count, K, t[m], floor_ms,
              t[m] / floor_ms, t[m] / t[0], triad);
  }
  df_skin_destroy(s);
  free(joints), free(weights), free(out), free(mats);
  df_cylinder_free(&c);
}

int main(int argc, char **argv) {
  size_t sizes[8] = {100000, 1000000}, pre_max = 100000;
  int nsizes = 2;
  long bones = 20, K = 4, reps = 15;
  double jitter = 0.2, epsilon = 0;
  const char *csv_path = NULL;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--vertices") && i + 1 < argc) nsizes = parse_sizes(argv[++i], sizes, 8);
    else if (!strcmp(argv[i], "--bones") && i + 1 < argc) bones = atol(argv[++i]);
    else if (!strcmp(argv[i], "--influences") && i + 1 < argc) K = atol(argv[++i]);
    else if (!strcmp(argv[i], "--jitter") && i + 1 < argc) jitter = atof(argv[++i]);
    else if (!strcmp(argv[i], "--epsilon") && i + 1 < argc) epsilon = atof(argv[++i]);
    else if (!strcmp(argv[i], "--precompute-max") && i + 1 < argc) pre_max = (size_t)atol(argv[++i]);
    else if (!strcmp(argv[i], "--reps") && i + 1 < argc) reps = atol(argv[++i]);
    else if (!strcmp(argv[i], "--csv") && i + 1 < argc) csv_path = argv[++i];
    else {
      fprintf(stderr, "usage: bench_methods [--vertices N,N..] [--bones B] [--influences K] [--jitter J] "
                      "[--epsilon E] [--precompute-max N] [--reps R] [--csv FILE]\n");
      return 2;
    }
  }
  int bad = nsizes <= 0 || bones < 2 || bones > 64 || K < 1 || K > 8 || reps < 1;
  for (int i = 0; i < nsizes && !bad; ++i) bad = sizes[i] < 1000;
  if (bad) {
    fprintf(stderr, "bench_methods: need --vertices >= 1000 each, --bones 2..64, --influences 1..8, --reps >= 1\n");
    return 2;
  }
  df_context *ctx = NULL;
  df_context_options oc = {.backend = DF_BACKEND_OPENCL};
  bench_check(df_context_create(&oc, &ctx), "OpenCL context");
  int threads = (int)sysconf(_SC_NPROCESSORS_ONLN);
  FILE *csv = csv_path ? fopen(csv_path, "w") : NULL;
  if (csv_path && !csv) {
    perror(csv_path);
    return 1;
  }
  if (csv) fprintf(csv, "what,vertices,triangles,influences,ms,floor_ms,x_floor,x_lbs,triad_gbps\n");
  printf("device: %s\n", df_context_device_name(ctx));
  for (int i = 0; i < nsizes; ++i) {
    /* the floor is re-measured next to each size: bandwidth drifts on a shared machine */
    double triad = triad_gbps(threads < 1 ? 1 : threads, (size_t)1 << 24);
    printf("triad: %.1f GB/s\n", triad);
    one_size(ctx, sizes[i], bones, K, jitter, epsilon, pre_max, reps, triad, csv);
  }
  if (csv) fclose(csv);
  df_context_destroy(ctx);
  return 0;
}
