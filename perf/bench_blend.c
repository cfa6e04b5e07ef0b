/* Blendshape benchmark: 100k vertices x 52 dense targets (the ARKit face
 * count), positions only, every weight non-zero, against the bandwidth
 * floor: bytes = (52 deltas + base + output) x 12 per vertex over the triad
 * measured in the same run. Kernel time from profiling events, median of
 * 15 after warm-up; the reference (double, one thread) for comparison.
 *
 *   bench_blend [--vertices N] [--targets T] [--csv FILE] [--threads T] */
#include "deform.h"
#include "common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

int main(int argc, char **argv) {
  size_t n = 100000;
  uint32_t T = 52;
  const char *csv = NULL;
  int threads = (int)sysconf(_SC_NPROCESSORS_ONLN);
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--vertices") && i + 1 < argc) n = strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--targets") && i + 1 < argc) T = (uint32_t)strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--csv") && i + 1 < argc) csv = argv[++i];
    else if (!strcmp(argv[i], "--threads") && i + 1 < argc) threads = atoi(argv[++i]);
    else {
      fprintf(stderr, "usage: bench_blend [--vertices N] [--targets T] [--csv FILE] [--threads T]\n");
      return 2;
    }
  }
  if (n < 1 || T < 1 || threads < 1 || threads > 64) return 2;
  df_context *cl, *ref;
  df_context_options oc = {DF_BACKEND_OPENCL, NULL, DF_CONTEXT_QUIET}, orf = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
  if (df_context_create(&oc, &cl) || df_context_create(&orf, &ref)) {
    fprintf(stderr, "bench_blend: %s\n", df_last_error(NULL));
    return 1;
  }
  float *base = malloc(12 * n), *deltas = malloc(12 * n * T), *w = malloc(sizeof(float) * T), *out = malloc(12 * n);
  df_blendshape_target *tg = calloc(T, sizeof *tg);
  for (size_t i = 0; i < 3 * n; ++i) base[i] = (float)(i % 97) * 0.01f;
  for (size_t i = 0; i < 3 * n * T; ++i) deltas[i] = (float)((i * 2654435761u) % 1000) * 1e-4f;
  for (uint32_t t = 0; t < T; ++t) tg[t].positions = deltas + 3 * n * t, w[t] = 0.01f * (float)(t + 1);
  df_blendshapes_desc d = {n, T, base, NULL, tg};
  df_blendshapes *bc, *br;
  if (df_blendshapes_create(cl, &d, &bc) || df_blendshapes_create(ref, &d, &br)) {
    fprintf(stderr, "bench_blend: %s\n", df_last_error(cl));
    return 1;
  }
  double triad = triad_gbps(threads, (size_t)1 << 24), k[15], wall[15];
  bench_check(df_blendshapes_run(bc, &(df_blendshapes_input){DF_VIEW(w, T)}, &(df_blendshapes_output){DF_VIEW_MUT(out, 3 * n), {0}}),
              "warm-up"); /* kernel build */
  for (int r = 0; r < 15; ++r) {
    bench_check(df_blendshapes_run(bc, &(df_blendshapes_input){DF_VIEW(w, T)}, &(df_blendshapes_output){DF_VIEW_MUT(out, 3 * n), {0}}),
                "blendshapes (OpenCL)");
    df_blendshapes_info info;
    df_blendshapes_get_info(bc, &info);
    k[r] = info.last_kernel_ms, wall[r] = info.last_run_ms;
  }
  double kms = median(k, 15), wms = median(wall, 15);
  double t0 = now_ms();
  bench_check(df_blendshapes_run(br, &(df_blendshapes_input){DF_VIEW(w, T)}, &(df_blendshapes_output){DF_VIEW_MUT(out, 3 * n), {0}}),
              "blendshapes (reference)");
  double rms = now_ms() - t0;
  double bytes = 12.0 * (double)n * (T + 2), floor_ms = bytes / (triad * 1e9) * 1e3;
  printf("device: %s\n", df_context_device_name(cl));
  printf("blendshapes %zu vertices x %u dense targets: kernel %.3f ms (wall %.3f ms with the read-back), %.1f MB moved, "
         "floor %.3f ms at %.1f GB/s triad: %.2fx the floor; reference %.1f ms\n",
         n, T, kms, wms, bytes / 1e6, floor_ms, triad, kms / floor_ms, rms);
  if (csv) {
    FILE *f = fopen(csv, "w");
    if (f) {
      fprintf(f, "vertices,targets,kernel_ms,wall_ms,bytes,floor_ms,x_floor,triad_gbps,reference_ms\n");
      fprintf(f, "%zu,%u,%.4f,%.4f,%.0f,%.4f,%.3f,%.2f,%.2f\n", n, T, kms, wms, bytes, floor_ms, kms / floor_ms, triad, rms);
      fclose(f);
    }
  }
  df_blendshapes_destroy(bc), df_blendshapes_destroy(br);
  free(base), free(deltas), free(w), free(out), free(tg);
  df_context_destroy(cl), df_context_destroy(ref);
  return 0;
}
