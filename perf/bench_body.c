/* SMPL-style batch benchmark: bodies per second at batch sizes 1, 64 and
 * 1024 on the synthetic 24-joint body (7168 vertices, 10 shape and 207 pose
 * directions), random (beta, theta) per body, against the reference
 * (double, one thread). Wall time per df_body_run (host preparation,
 * transfers and read-back included) and the fused kernel's own time, median
 * of the repeats. Arithmetic per body: 2 x 3 x 217 flops of morph and
 * about 2 x 12 x 3 + 2 x 12 of skinning per vertex.
 *
 * Second part: the fusion itself, on a character frame of --rig-vertices
 * (100k) vertices, 52 dense targets, 4 influences: the fused kernel's time
 * against the unfused stages' kernels (blend_dense, then skin_lbs), and
 * both against the bandwidth floor (bytes each must move over the triad).
 *
 *   bench_body [--batches 1,64,1024] [--rings R] [--rig-vertices N] [--csv FILE] [--frame-csv FILE] */
#include "deform.h"
#include "common.h"
#include "support/fixtures.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>


static int fused_vs_unfused(df_context *cl, size_t n, const char *csv) {
  const uint32_t T = 52, K = 4, J = 32;
  float *base = malloc(12 * n), *d = malloc(12 * n * T), *w = malloc(4 * T), *wt = malloc(4 * n * K), *out = malloc(12 * n);
  uint16_t *jt = malloc(2 * n * K);
  float mats[12 * 32];
  df_blendshape_target *tg = calloc(T, sizeof *tg);
  if (!base || !d || !w || !wt || !out || !jt || !tg) return 1;
  for (size_t i = 0; i < 3 * n; ++i) base[i] = (float)(i % 101) * 0.01f;
  for (size_t i = 0; i < 3 * n * T; ++i) d[i] = (float)((i * 2654435761u) % 1000) * 1e-4f;
  for (size_t v = 0; v < n; ++v)
    for (uint32_t k = 0; k < K; ++k) jt[K * v + k] = (uint16_t)((v / 64 + 7 * k) % J), wt[K * v + k] = 0.25f;
  for (uint32_t t = 0; t < T; ++t) w[t] = 0.01f * (float)(t + 1), tg[t].positions = d + 3 * n * t;
  for (uint32_t j = 0; j < J; ++j) {
    float *m = mats + 12 * j;
    memset(m, 0, 48);
    m[0] = m[5] = m[10] = 1, m[3] = 0.01f * (float)j;
  }
  df_skin_desc sd = {n, K, J, {base, 12 * n, 0}, {NULL, 0, 0}, {NULL, 0, 0}, {jt, 2 * n * K, 0}, {wt, 4 * n * K, 0}, DF_SKIN_LBS, {NULL, 0, 0}};
  df_rig_desc rd = {sd, T, d, NULL};
  df_blendshapes_desc bd = {n, T, base, NULL, tg};
  df_rig *rig;
  df_blendshapes *bs;
  df_skin *skin;
  if (df_rig_create(cl, &rd, &rig) || df_blendshapes_create(cl, &bd, &bs) || df_skin_create(cl, &sd, &skin)) {
    fprintf(stderr, "bench_body: %s\n", df_last_error(cl));
    return 1;
  }
  df_fixture_rig_batch fr = {1, w, mats, out, NULL};
  df_skin_output so = {{out, 12 * n, 0}, {NULL, 0, 0}, {NULL, 0, 0}};
  double fk[15], bk[15], sk[15];
  /* warm-up (kernel builds), then every timed run checked */
  for (int r = -1; r < 15; ++r) {
    df_rig_info ri;
    df_blendshapes_info bi;
    df_skin_info si;
    bench_check(df_fixture_rig_run(rig, &fr, 1, DF_SKIN_LBS), "fused rig");
    bench_check(df_blendshapes_run(bs, &(df_blendshapes_input){DF_VIEW(w, T)}, &(df_blendshapes_output){DF_VIEW_MUT(out, 3 * n), {0}}),
                "blendshapes");
    bench_check(df_skin_run(skin, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &so), "skin");
    if (r < 0) continue;
    df_rig_get_info(rig, &ri), fk[r] = ri.last_kernel_ms;
    df_blendshapes_get_info(bs, &bi), bk[r] = bi.last_kernel_ms;
    df_skin_get_info(skin, &si), sk[r] = si.last_kernel_ms;
  }
  double f_ms = median(fk, 15), b_ms = median(bk, 15), s_ms = median(sk, 15), triad = triad_gbps(2, (size_t)1 << 24);
  printf("triad %.1f GB/s (2 threads)\n", triad);
  /* bytes: fused reads rest + deltas + influences, writes the output; unfused adds the
     morphed shape written by the blend and read by the skin */
  double infl = (double)K * 6, fused_b = (double)n * (12.0 * (T + 2) + infl), unfused_b = fused_b + 24.0 * (double)n;
  printf("character frame %zu vertices x %u targets, %u influences: fused %.3f ms (%.2fx its floor); unfused blend %.3f + "
         "skin %.3f = %.3f ms (%.2fx its floor); floors at %.1f GB/s triad\n",
         n, T, K, f_ms, f_ms / (fused_b / (triad * 1e6)), b_ms, s_ms, b_ms + s_ms, (b_ms + s_ms) / (unfused_b / (triad * 1e6)),
         triad);
  FILE *f = csv ? fopen(csv, "w") : NULL;
  if (f) {
    fprintf(f, "vertices,targets,influences,fused_ms,fused_floor_ms,unfused_ms,unfused_floor_ms,triad_gbps\n");
    fprintf(f, "%zu,%u,%u,%.4f,%.4f,%.4f,%.4f,%.2f\n", n, T, K, f_ms, fused_b / (triad * 1e6), b_ms + s_ms,
            unfused_b / (triad * 1e6), triad);
    fclose(f);
  }
  df_rig_destroy(rig), df_blendshapes_destroy(bs), df_skin_destroy(skin);
  free(base), free(d), free(w), free(wt), free(out), free(jt), free(tg);
  return 0;
}

int main(int argc, char **argv) {
  const char *csv = NULL, *frame_csv = NULL, *list = "1,64,1024";
  uint32_t rings = 16;
  size_t rig_n = 100000;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--batches") && i + 1 < argc) list = argv[++i];
    else if (!strcmp(argv[i], "--rings") && i + 1 < argc) rings = (uint32_t)strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--csv") && i + 1 < argc) csv = argv[++i];
    else if (!strcmp(argv[i], "--frame-csv") && i + 1 < argc) frame_csv = argv[++i];
    else if (!strcmp(argv[i], "--rig-vertices") && i + 1 < argc) rig_n = strtoul(argv[++i], NULL, 10);
    else {
      fprintf(stderr, "usage: bench_body [--batches 1,64,1024] [--rings R] [--rig-vertices N] [--csv FILE] [--frame-csv FILE]\n");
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
  const double triad = triad_gbps(2, (size_t)1 << 24);
  /* the bytes of one body when nothing is reused: rest + every direction + influences + output */
  const double body_bytes = (double)V * (12.0 * (in.shape_count + in.pose_count + 2) + 6.0 * in.influences);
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
    df_fixture_body_batch prm = {B, beta, pose, NULL, out, NULL, DF_SKIN_LBS};
    const int reps = B >= 1024 ? 5 : B >= 64 ? 9 : 31;
    double wall[31], kern[31];
    bench_check(df_fixture_body_run(bc, &prm), "body batch (warm-up)"); /* kernel build, buffers */
    for (int r = 0; r < reps; ++r) {
      double t0 = now_ms();
      if (df_fixture_body_run(bc, &prm)) {
        fprintf(stderr, "bench_body: %s\n", df_last_error(cl));
        return 1;
      }
      wall[r] = now_ms() - t0;
      df_body_get_info(bc, &in);
      kern[r] = in.last_kernel_ms;
    }
    double wms = median(wall, reps), kms = median(kern, reps);
    size_t RB = B < 16 ? B : 16; /* the reference on a slice of the batch */
    df_fixture_body_batch rp = {RB, beta, pose, NULL, out, NULL, DF_SKIN_LBS};
    double t0 = now_ms();
    bench_check(df_fixture_body_run(br, &rp), "body batch (reference)");
    double rps = RB / ((now_ms() - t0) / 1e3);
    double bps = B / (wms / 1e3), kbps = B / (kms / 1e3);
    printf("batch %5zu: %9.3f ms wall (%8.0f bodies/s), kernel %9.3f ms (%8.0f bodies/s, %.1f GFLOP/s; %.2fx one body's "
           "bytes over the triad); reference %6.1f bodies/s; %.0fx\n",
           B, wms, bps, kms, kbps, flops_per_body * B / (kms * 1e6), kms / (body_bytes / (triad * 1e6)), rps, bps / rps);
    if (f) fprintf(f, "%zu,%.4f,%.4f,%.1f,%.1f,%.2f,%.1f,%.2f\n", B, wms, kms, bps, kbps, rps, bps / rps, flops_per_body * B / (kms * 1e6));
    free(beta), free(pose), free(out);
  }
  if (f) fclose(f);
  if (rig_n > 0 && fused_vs_unfused(cl, rig_n, frame_csv)) return 1;
  df_body_destroy(bc), df_body_destroy(br);
  df_context_destroy(cl), df_context_destroy(ref);
  return 0;
}
