/* SMPL-style batch benchmark: bodies per second at batch sizes 1, 64 and
 * 1024 on the synthetic 24-joint body (7168 vertices, 10 shape and 207 pose
 * directions), random (beta, theta) per body, against the reference
 * (double, one thread). Wall time per df_body_eval (host preparation,
 * transfers and read-back included) and the fused kernel's own time, median
 * of the repeats. Arithmetic per body: 2 x 3 x 217 flops of morph and
 * about 2 x 12 x 3 + 2 x 12 of skinning per vertex.
 *
 *   bench_body [--batches 1,64,1024] [--rings R] [--csv FILE] */
#include "deform.h"
#include "common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv) {
  const char *csv = NULL, *list = "1,64,1024";
  uint32_t rings = 16;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--batches") && i + 1 < argc) list = argv[++i];
    else if (!strcmp(argv[i], "--rings") && i + 1 < argc) rings = (uint32_t)strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--csv") && i + 1 < argc) csv = argv[++i];
    else {
      fprintf(stderr, "usage: bench_body [--batches 1,64,1024] [--rings R] [--csv FILE]\n");
      return 2;
    }
  }
  df_context *cl, *ref;
  df_context_options oc = {DF_BACKEND_OPENCL, NULL, DF_CONTEXT_QUIET}, orf = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
  if (df_context_create(&oc, &cl) || df_context_create(&orf, &ref)) {
    fprintf(stderr, "bench_body: %s\n", df_last_error(NULL));
    return 1;
  }
  df_body_synthetic_options so = {rings, 16, 10, 0};
  df_body *bc, *br;
  if (df_body_synthetic(cl, &so, &bc) || df_body_synthetic(ref, &so, &br)) {
    fprintf(stderr, "bench_body: %s\n", df_last_error(cl));
    return 1;
  }
  df_body_info in;
  df_body_get_info(bc, &in);
  const size_t V = in.vertex_count;
  printf("device: %s\nbody: %zu vertices, %u joints, %u shape + %u pose directions\n", df_context_device_name(cl), V,
         in.joint_count, in.shape_count, in.pose_count);
  FILE *f = csv ? fopen(csv, "w") : NULL;
  if (f) fprintf(f, "batch,wall_ms,kernel_ms,bodies_per_s,kernel_bodies_per_s,reference_bodies_per_s,speedup,gflops\n");
  const double flops_per_body = (double)V * (2.0 * 3 * (in.shape_count + in.pose_count) + 2.0 * 12 * 4 + 2.0 * 12);
  for (const char *p = list; *p;) {
    char *end;
    size_t B = strtoul(p, &end, 10);
    if (end == p || B == 0) return 2;
    p = *end == ',' ? end + 1 : end;
    float *beta = malloc(sizeof(float) * 10 * B), *pose = malloc(sizeof(float) * 72 * B), *out = malloc(12 * V * B);
    if (!beta || !pose || !out) return 1;
    srand(7);
    for (size_t i = 0; i < 10 * B; ++i) beta[i] = (float)rand() / RAND_MAX * 4 - 2;
    for (size_t i = 0; i < 72 * B; ++i) pose[i] = (float)rand() / RAND_MAX * 1.2f - 0.6f;
    df_body_params prm = {B, beta, pose, NULL, out, NULL, DF_SKIN_LBS};
    const int reps = B >= 1024 ? 5 : B >= 64 ? 9 : 31;
    double wall[31], kern[31];
    df_body_eval(bc, &prm); /* warm-up (kernel build, buffers) */
    for (int r = 0; r < reps; ++r) {
      double t0 = now_ms();
      if (df_body_eval(bc, &prm)) {
        fprintf(stderr, "bench_body: %s\n", df_last_error(cl));
        return 1;
      }
      wall[r] = now_ms() - t0;
      df_body_get_info(bc, &in);
      kern[r] = in.last_kernel_ms;
    }
    double wms = median(wall, reps), kms = median(kern, reps);
    size_t RB = B < 16 ? B : 16; /* the reference on a slice of the batch */
    df_body_params rp = {RB, beta, pose, NULL, out, NULL, DF_SKIN_LBS};
    double t0 = now_ms();
    df_body_eval(br, &rp);
    double rps = RB / ((now_ms() - t0) / 1e3);
    double bps = B / (wms / 1e3), kbps = B / (kms / 1e3);
    printf("batch %5zu: %9.3f ms wall (%8.0f bodies/s), kernel %9.3f ms (%8.0f bodies/s, %.1f GFLOP/s); reference %6.1f "
           "bodies/s; %.0fx\n",
           B, wms, bps, kms, kbps, flops_per_body * B / (kms * 1e6), rps, bps / rps);
    if (f) fprintf(f, "%zu,%.4f,%.4f,%.1f,%.1f,%.2f,%.1f,%.2f\n", B, wms, kms, bps, kbps, rps, bps / rps, flops_per_body * B / (kms * 1e6));
    free(beta), free(pose), free(out);
  }
  if (f) fclose(f);
  df_body_destroy(bc), df_body_destroy(br);
  df_context_destroy(cl), df_context_destroy(ref);
  return 0;
}
