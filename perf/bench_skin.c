/* Skinning benchmark: LBS and DQS on OpenCL and on the reference path, for
 * several vertex counts and influence counts, against a STREAM-style triad
 * measured in the same process (the bandwidth floor).
 *
 *   bench_skin [--csv FILE] [--sizes N,N,...] [--influences K,K,...]
 *              [--reps R] [--no-reference] [--threads T]
 *
 * The triad (a[i] = b[i] + 3 c[i] over three 128 MiB double arrays, best of
 * 10, T threads) runs again before each configuration; its GB/s is in the
 * triad_gbps column.
 *
 * Positions only (no normals): bytes moved per vertex = 12 (rest position)
 * + 2K (uint16 joints) + 4K (float weights) + 12 (output) = 24 + 6K; the
 * floor is that over the triad bandwidth. Kernel time comes from OpenCL
 * profiling events; wall time includes the joint upload and the read-back.
 * Medians after warm-up. */
#include "deform.h"
#include "common.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* --------------------------------------------------------------- rig */

typedef struct rig {
  size_t n;
  uint32_t k, joints;
  float *pos;
  uint16_t *jnt;
  float *w;
  float *mats;
} rig;

static uint64_t rng = 0x9E3779B97F4A7C15ULL;
static double frand(void) {
  rng ^= rng >> 12, rng ^= rng << 25, rng ^= rng >> 27;
  return (double)((rng * 0x2545F4914F6CDD1DULL) >> 11) / 9007199254740992.0;
}

static int rig_make(rig *r, size_t n, uint32_t k, uint32_t joints) {
  r->n = n, r->k = k, r->joints = joints;
  r->pos = malloc(n * 12);
  r->jnt = malloc(n * k * 2);
  r->w = malloc(n * k * 4);
  r->mats = malloc((size_t)joints * 48);
  if (!r->pos || !r->jnt || !r->w || !r->mats) return -1;
  for (size_t v = 0; v < n; ++v) {
    for (int i = 0; i < 3; ++i) r->pos[3 * v + i] = (float)(2 * frand() - 1);
    uint32_t base = (uint32_t)(frand() * (joints - k)); /* neighbouring joints, distinct */
    double sum = 0;
    for (uint32_t i = 0; i < k; ++i) {
      r->jnt[v * k + i] = (uint16_t)(base + i);
      r->w[v * k + i] = (float)(0.1 + frand());
      sum += r->w[v * k + i];
    }
    for (uint32_t i = 0; i < k; ++i) r->w[v * k + i] = (float)(r->w[v * k + i] / sum);
  }
  for (uint32_t j = 0; j < joints; ++j) {
    float axis[3] = {(float)frand(), (float)frand(), 1}, origin[3] = {(float)frand(), (float)frand(), 0};
    df_affine_rotation(r->mats + 12 * j, axis, (float)(2 * frand()), origin);
  }
  return 0;
}

static void rig_free(rig *r) {
  free(r->pos);
  free(r->jnt);
  free(r->w);
  free(r->mats);
}

/* ------------------------------------------------------------- bench */

typedef struct result {
  double kernel_ms, wall_ms;
} result;

static int bench_one(df_context *ctx, const rig *r, df_skin_method m, int reps, int warmup, result *res) {
  df_skin_desc d = {.vertex_count = r->n,
                    .influences = r->k,
                    .joint_count = r->joints,
                    .positions = {r->pos, r->n * 12, 0},
                    .joints = {r->jnt, r->n * r->k * 2, 0},
                    .weights = {r->w, r->n * r->k * 4, 0},
                    .method = m};
  df_skin *s;
  df_status st = df_skin_create(ctx, &d, &s);
  if (st) {
    fprintf(stderr, "bench_skin: create: %s: %s\n", df_status_string(st), df_last_error(ctx));
    return -1;
  }
  float *out = malloc(r->n * 12);
  double *kt = malloc(sizeof(double) * (size_t)reps), *wt = malloc(sizeof(double) * (size_t)reps);
  df_skin_output o = {{out, r->n * 12, 0}, {0}, {0}};
  int rc = 0;
  for (int i = 0; i < warmup + reps; ++i) {
    double t0 = now_ms();
    if ((st = df_skin_run(s, &(df_skin_input){DF_VIEW(r->mats, 12 * (size_t)r->joints)}, &o))) {
      fprintf(stderr, "bench_skin: run: %s: %s\n", df_status_string(st), df_last_error(ctx));
      rc = -1;
      break;
    }
    double t1 = now_ms();
    if (i >= warmup) {
      df_skin_info info;
      df_skin_get_info(s, &info);
      kt[i - warmup] = info.last_kernel_ms > 0 ? info.last_kernel_ms : t1 - t0;
      wt[i - warmup] = t1 - t0;
    }
  }
  if (rc == 0) {
    res->kernel_ms = median(kt, reps);
    res->wall_ms = median(wt, reps);
  }
  free(kt);
  free(wt);
  free(out);
  df_skin_destroy(s);
  return rc;
}

static int parse_list(const char *s, size_t *out, int max) {
  int n = 0;
  while (*s && n < max) {
    char *end;
    double v = strtod(s, &end);
    if (end == s) return -1;
    if (*end == 'k' || *end == 'K') v *= 1e3, ++end;
    else if (*end == 'M' || *end == 'm') v *= 1e6, ++end;
    out[n++] = (size_t)v;
    if (*end == ',') ++end;
    else if (*end) return -1;
    s = end;
  }
  return n;
}

int main(int argc, char **argv) {
  const char *csv_path = NULL;
  size_t sizes[16] = {10000, 100000, 1000000, 4000000}, ks[8] = {4, 8};
  int nsizes = 4, nks = 2, reps = 15, with_ref = 1;
  int threads = (int)sysconf(_SC_NPROCESSORS_ONLN);
  if (threads < 1) threads = 1;
  if (threads > 64) threads = 64;
  for (int i = 1; i < argc; ++i) {
    if (strcmp(argv[i], "--csv") == 0 && i + 1 < argc) csv_path = argv[++i];
    else if (strcmp(argv[i], "--sizes") == 0 && i + 1 < argc) nsizes = parse_list(argv[++i], sizes, 16);
    else if (strcmp(argv[i], "--influences") == 0 && i + 1 < argc) nks = parse_list(argv[++i], ks, 8);
    else if (strcmp(argv[i], "--reps") == 0 && i + 1 < argc) reps = atoi(argv[++i]);
    else if (strcmp(argv[i], "--threads") == 0 && i + 1 < argc) threads = atoi(argv[++i]);
    else if (strcmp(argv[i], "--no-reference") == 0) with_ref = 0;
    else {
      fprintf(stderr, "usage: bench_skin [--csv FILE] [--sizes N,N..] [--influences K,K..] [--reps R] "
                      "[--threads T] [--no-reference]\n");
      return 2;
    }
  }
  if (nsizes <= 0 || nks <= 0 || reps < 1 || threads < 1 || threads > 64) {
    fprintf(stderr, "bench_skin: bad --sizes, --influences, --reps or --threads\n");
    return 2;
  }
  for (int i = 0; i < nks; ++i)
    if (ks[i] < 1 || ks[i] > 64) {
      fprintf(stderr, "bench_skin: influences must be 1..64\n");
      return 2;
    }

  double triad = triad_gbps(threads, (size_t)1 << 24);
  df_context *cl = NULL, *ref = NULL;
  df_context_options oc = {.backend = DF_BACKEND_OPENCL}, orf = {.backend = DF_BACKEND_REFERENCE};
  if (df_context_create(&oc, &cl)) {
    fprintf(stderr, "bench_skin: no OpenCL device: %s\n", df_last_error(NULL));
    return 3;
  }
  df_context_create(&orf, &ref);
  /* A GPU's floor is its own memory, measured by a device copy; a CPU
   * device's is the host triad (its copy runs through PoCL's memcpy). */
  const int on_cpu = device_is_cpu(cl);
  double copy = device_copy_gbps(cl, (size_t)256 << 20);
  printf("device: %s\ntriad (%d threads, host): %.1f GB/s\ndevice copy (read + write): %.1f GB/s; floor from the %s\n",
         df_context_device_name(cl), threads, triad, copy, on_cpu ? "triad (CPU device)" : "device copy");
  FILE *csv = NULL;
  if (csv_path) {
    csv = fopen(csv_path, "w");
    if (!csv) {
      perror(csv_path);
      return 1;
    }
    fprintf(csv, "method,backend,vertices,influences,kernel_ms,wall_ms,bytes,gbps,floor_ms,x_floor,fraction_of_triad,"
                 "triad_gbps,device_copy_gbps,fraction_of_copy\n");
  }
  printf("%-4s %-9s %9s %3s %10s %10s %8s %9s %7s\n", "meth", "backend", "vertices", "K", "kernel_ms", "wall_ms",
         "GB/s", "floor_ms", "x_floor");
  for (int si = 0; si < nsizes; ++si) {
    for (int ki = 0; ki < nks; ++ki) {
      rig r;
      if (rig_make(&r, sizes[si], (uint32_t)ks[ki], 64 + (uint32_t)ks[ki])) {
        fprintf(stderr, "bench_skin: out of memory for %zu vertices\n", sizes[si]);
        return 1;
      }
      /* The floor is re-measured next to each configuration: on a shared
       * machine bandwidth drifts by tens of percent within a minute. */
      triad = triad_gbps(threads, (size_t)1 << 24);
      if (!on_cpu) copy = device_copy_gbps(cl, (size_t)256 << 20);
      double bytes = (double)r.n * (24.0 + 6.0 * r.k);
      double floor_ms = bytes / ((on_cpu || copy <= 0 ? triad : copy) * 1e9) * 1e3;
      for (int m = 0; m < 2; ++m) {
        for (int b = 0; b < (with_ref ? 2 : 1); ++b) {
          result res;
          int rr = b ? (reps < 3 ? reps : 3) : reps; /* the reference is slow: fewer runs */
          if (bench_one(b ? ref : cl, &r, m ? DF_SKIN_DQS : DF_SKIN_LBS, rr, b ? 1 : 3, &res)) return 1;
          double gbps = bytes / (res.kernel_ms * 1e-3) / 1e9;
          const char *mn = m ? "dqs" : "lbs", *bn = b ? "reference" : "opencl";
          printf("%-4s %-9s %9zu %3u %10.3f %10.3f %8.1f %9.3f %7.2f\n", mn, bn, r.n, r.k, res.kernel_ms, res.wall_ms,
                 gbps, floor_ms, res.kernel_ms / floor_ms);
          if (csv)
            fprintf(csv, "%s,%s,%zu,%u,%.4f,%.4f,%.0f,%.2f,%.4f,%.3f,%.3f,%.2f,%.2f,%.3f\n", mn, bn, r.n, r.k,
                    res.kernel_ms, res.wall_ms, bytes, gbps, floor_ms, res.kernel_ms / floor_ms, gbps / triad, triad,
                    copy, copy > 0 ? gbps / copy : 0.0);
          fflush(stdout);
        }
      }
      rig_free(&r);
    }
  }
  if (csv) fclose(csv);
  df_context_destroy(cl);
  df_context_destroy(ref);
  return 0;
}
