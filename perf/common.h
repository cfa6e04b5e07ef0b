/* Helpers shared by the benchmarks (perf/common.c). */
#ifndef DF_PERF_COMMON_H
#define DF_PERF_COMMON_H

#include <stddef.h>

typedef struct df_context df_context;

double now_ms(void);
/* Median of v[0..n) (sorts v). */
double median(double *v, int n);
/* Best-of-10 triad a[i] = b[i] + 3 c[i] over n doubles per array with
 * `threads` threads, in GB/s (24 bytes per element, as STREAM counts). */
double triad_gbps(int threads, size_t n);
/* The OpenCL device's own copy bandwidth in GB/s (bytes read + written):
 * best of 10 timings of 4 back-to-back device-to-device copies of `bytes`
 * (one finish each, so a launch's latency is amortised). The floor of a
 * kernel on a GPU, where the host's triad says nothing. 0 on the reference
 * backend or when the buffers do not fit. */
double device_copy_gbps(df_context *ctx, size_t bytes);
/* 1 when ctx runs on an OpenCL CPU device (PoCL): its floor is the host's
 * triad; 0 on a GPU or accelerator, whose floor is device_copy_gbps. */
int device_is_cpu(df_context *ctx);
/* A failed run is never timed: for a non-zero status prints "bench: WHAT:
 * STATUS: MESSAGE" and exits 1. */
void bench_check(int status, const char *what);

#endif
