/* Helpers shared by the benchmarks (perf/common.c). */
#ifndef DF_PERF_COMMON_H
#define DF_PERF_COMMON_H

#include <stddef.h>

double now_ms(void);
/* Median of v[0..n) (sorts v). */
double median(double *v, int n);
/* Best-of-10 triad a[i] = b[i] + 3 c[i] over n doubles per array with
 * `threads` threads, in GB/s (24 bytes per element, as STREAM counts). */
double triad_gbps(int threads, size_t n);
/* A failed run is never timed: for a non-zero status prints "bench: WHAT:
 * STATUS: MESSAGE" and exits 1. */
void bench_check(int status, const char *what);

#endif
