/* Shared by the benchmarks: clock, median, and the STREAM-style triad that
 * gives the bandwidth floor. */
#include "common.h"
#include "deform.h"
#include "core/internal.h"
#include "dfcl.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

double now_ms(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

double median(double *v, int n) {
  qsort(v, (size_t)n, sizeof *v, cmp_double);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* ------------------------------------------------------------- triad */

typedef struct triad_job {
  double *a, *b, *c;
  size_t begin, end;
  pthread_barrier_t *barrier;
  int reps;
  double *times; /* filled by thread 0 */
} triad_job;

static void *triad_worker(void *p) {
  triad_job *j = p;
  for (int r = 0; r < j->reps; ++r) {
    pthread_barrier_wait(j->barrier);
    double t0 = now_ms();
    const double s = 3.0;
    for (size_t i = j->begin; i < j->end; ++i) j->a[i] = j->b[i] + s * j->c[i];
    pthread_barrier_wait(j->barrier);
    if (j->times) j->times[r] = now_ms() - t0;
  }
  return NULL;
}

/* Best-of-reps triad bandwidth in GB/s (24 bytes per element, as STREAM counts). */
double triad_gbps(int threads, size_t n) {
  double *a = malloc(n * sizeof *a), *b = malloc(n * sizeof *b), *c = malloc(n * sizeof *c);
  if (!a || !b || !c) return 0;
  const int reps = 10;
  double times[10];
  pthread_barrier_t bar;
  pthread_barrier_init(&bar, NULL, (unsigned)threads);
  pthread_t tid[64];
  triad_job jobs[64];
  for (int t = 0; t < threads; ++t) {
    size_t lo = n * (size_t)t / (size_t)threads, hi = n * (size_t)(t + 1) / (size_t)threads;
    for (size_t i = lo; i < hi; ++i) a[i] = 0, b[i] = 1, c[i] = 2; /* first touch by the owner's range */
    jobs[t] = (triad_job){a, b, c, lo, hi, &bar, reps, t == 0 ? times : NULL};
  }
  for (int t = 1; t < threads; ++t) pthread_create(&tid[t], NULL, triad_worker, &jobs[t]);
  triad_worker(&jobs[0]);
  for (int t = 1; t < threads; ++t) pthread_join(tid[t], NULL);
  pthread_barrier_destroy(&bar);
  double best = times[1];
  for (int r = 1; r < reps; ++r) best = fmin(best, times[r]);
  free(a);
  free(b);
  free(c);
  return 24.0 * (double)n / (best * 1e-3) / 1e9;
}

double device_copy_gbps(df_context *ctx, size_t bytes) {
  if (!ctx || !ctx->cl) return 0;
  cl_int rc = CL_SUCCESS;
  cl_mem a = dfcl_buffer(ctx->cl, CL_MEM_READ_WRITE, bytes, NULL, &rc);
  cl_mem b = dfcl_buffer(ctx->cl, CL_MEM_READ_WRITE, bytes, NULL, &rc);
  double best = 0;
  dfcl_copy(ctx->cl, a, b, 0, 0, bytes, &rc); /* first touch: allocation, page faults */
  dfcl_finish(ctx->cl, &rc);
  for (int r = 0; r < 10 && rc == CL_SUCCESS; ++r) {
    double t0 = now_ms();
    for (int k = 0; k < 4; ++k) dfcl_copy(ctx->cl, k % 2 ? b : a, k % 2 ? a : b, 0, 0, bytes, &rc);
    dfcl_finish(ctx->cl, &rc);
    double gbps = 4 * 2.0 * (double)bytes / ((now_ms() - t0) * 1e-3) / 1e9;
    if (rc == CL_SUCCESS && gbps > best) best = gbps;
  }
  dfcl_mem_release(&a);
  dfcl_mem_release(&b);
  return rc == CL_SUCCESS ? best : 0;
}

int device_is_cpu(df_context *ctx) {
  return !ctx || !ctx->cl || (dfcl_device_type(ctx->cl) & CL_DEVICE_TYPE_CPU) != 0;
}

void bench_check(int status, const char *what) {
  if (status == 0) return;
  fprintf(stderr, "bench: %s: %s: %s\n", what, df_status_string((df_status)status), df_last_error(NULL));
  exit(1);
}
