/* Free-form deformation benchmark: 1M points in a lattice of Bernstein
 * degree 3 x 3 x 3 (the case) and a cubic B-spline 8 x 8 x 8,
 * positions only and with normals, against the bandwidth floor: the
 * smallest traffic of a deformation is a point in and a point out (24 bytes;
 * 48 with normals) over the triad measured in the same run. Kernel time from
 * profiling events, median of 15 after warm-up; the reference (double, one
 * thread) on a slice for comparison.
 *
 *   bench_ffd [--points N] [--csv FILE] [--threads T] */
#include "deform.h"
#include "common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

int main(int argc, char **argv) {
  size_t n = 1000000;
  const char *csv = NULL;
  int threads = (int)sysconf(_SC_NPROCESSORS_ONLN);
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--points") && i + 1 < argc)
      n = strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--csv") && i + 1 < argc)
      csv = argv[++i];
    else if (!strcmp(argv[i], "--threads") && i + 1 < argc)
      threads = atoi(argv[++i]);
    else {
      fprintf(stderr, "usage: bench_ffd [--points N] [--csv FILE] [--threads T]\n");
      return 2;
    }
  }
  if (n < 1 || threads < 1 || threads > 64) return 2;
  df_context *cl, *ref;
  df_context_options oc = {DF_BACKEND_OPENCL, NULL, DF_CONTEXT_QUIET},
                     orf = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
  bench_check(df_context_create(&oc, &cl), "OpenCL context");
  bench_check(df_context_create(&orf, &ref), "reference context");
  float *p = malloc(12 * n), *nrm = malloc(12 * n), *out = malloc(12 * n), *out_n = malloc(12 * n);
  if (!p || !nrm || !out || !out_n) return 1;
  for (size_t i = 0; i < n; ++i) /* a scrambled cloud in the unit cube, points in random order */
    for (int c = 0; c < 3; ++c) {
      p[3 * i + c] = (float)(((i * 2654435761u + (size_t)c * 40503u) % 100003) / 100003.0);
      nrm[3 * i + c] = c == 2 ? 1.0f : 0.0f;
    }
  FILE *f = csv ? fopen(csv, "w") : NULL;
  if (f) fprintf(f, "case,points,normals,kernel_ms,wall_ms,bytes,floor_ms,x_floor,triad_gbps,reference_ms\n");
  const double triad = triad_gbps(threads, (size_t)1 << 24);
  printf("device: %s\ntriad %.1f GB/s (%d threads)\n", df_context_device_name(cl), triad, threads);
  static const struct {
    const char *name;
    df_ffd_basis basis;
    uint32_t dims;
  } cases[] = {{"bernstein-3x3x3", DF_FFD_BERNSTEIN, 3}, {"bspline-8x8x8", DF_FFD_BSPLINE, 8}};
  for (int c = 0; c < 2; ++c)
    for (int with_n = 0; with_n < 2; ++with_n) {
      df_lattice l;
      const uint32_t dims[3] = {cases[c].dims, cases[c].dims, cases[c].dims};
      bench_check(df_lattice_make(cl, p, n, dims, cases[c].basis, 0.05, &l), "lattice");
      const size_t ncp = (size_t)(dims[0] + 1) * (dims[1] + 1) * (dims[2] + 1);
      for (size_t i = 0; i < 3 * ncp; ++i) l.points[i] += 0.02f * (float)((i * 7919) % 13) - 0.12f; /* a bend */
      df_ffd_desc d = {&l, n, DF_VIEW(p, 3 * n), with_n ? DF_VIEW(nrm, 3 * n) : (df_view){0}, {0}, DF_FFD_OUTSIDE_KEEP};
      df_ffd *fc, *fr;
      bench_check(df_ffd_create(cl, &d, &fc), "ffd create (OpenCL)");
      const df_ffd_input in = {DF_VIEW(l.points, 3 * ncp)};
      const df_ffd_output o = {DF_VIEW_MUT(out, 3 * n), with_n ? DF_VIEW_MUT(out_n, 3 * n) : (df_view_mut){0}, {0}};
      double k[15], wall[15];
      for (int r = -1; r < 15; ++r) { /* one warm-up: the kernel build */
        bench_check(df_ffd_run(fc, &in, &o), "ffd (OpenCL)");
        df_ffd_info info;
        df_ffd_get_info(fc, &info);
        if (r >= 0) k[r] = info.last_kernel_ms, wall[r] = info.last_run_ms;
      }
      const double kms = median(k, 15), wms = median(wall, 15);
      /* the reference on a slice */
      const size_t slice = n < 20000 ? n : 20000;
      d.point_count = slice, d.positions = DF_VIEW(p, 3 * slice),
      d.normals = with_n ? DF_VIEW(nrm, 3 * slice) : (df_view){0};
      bench_check(df_ffd_create(ref, &d, &fr), "ffd create (reference)");
      const df_ffd_output ro = {
          DF_VIEW_MUT(out, 3 * slice), with_n ? DF_VIEW_MUT(out_n, 3 * slice) : (df_view_mut){0}, {0}};
      double t0 = now_ms();
      bench_check(df_ffd_run(fr, &in, &ro), "ffd (reference)");
      const double rms = (now_ms() - t0) * (double)n / (double)slice;
      const double bytes = (with_n ? 48.0 : 24.0) * (double)n, floor_ms = bytes / (triad * 1e9) * 1e3;
      printf(
          "%-16s %zu points%s: kernel %.3f ms (wall %.3f ms with the transfers), floor %.3f ms: %.2fx the floor; "
          "reference %.0f ms (x%.0f)\n",
          cases[c].name, n, with_n ? " + normals" : "", kms, wms, floor_ms, kms / floor_ms, rms, rms / kms);
      if (f)
        fprintf(f, "%s,%zu,%d,%.4f,%.4f,%.0f,%.4f,%.3f,%.2f,%.2f\n", cases[c].name, n, with_n, kms, wms, bytes,
                floor_ms, kms / floor_ms, triad, rms);
      df_ffd_destroy(fc), df_ffd_destroy(fr), df_lattice_free(&l);
    }
  if (f) fclose(f);
  free(p), free(nrm), free(out), free(out_n);
  df_context_destroy(cl), df_context_destroy(ref);
  return 0;
}
