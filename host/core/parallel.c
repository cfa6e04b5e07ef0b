/* Host work split into fixed blocks over a few threads. The blocks, not
 * the threads, decide what each call of fn computes, so a caller that
 * reduces per block and adds the blocks in order gets the same bits
 * whatever the thread count. The workers are POSIX threads: glibc's C11
 * thrd_create reaches pthread_create past ThreadSanitizer's interceptor,
 * so under TSan every worker crashed on entry (test_solve's host-thread
 * test and direct delta mush's, before this). call_once stays C11. */
#include "core/internal.h"

#include <pthread.h>
#include <stdlib.h>
#include <threads.h>
#include <unistd.h>

#define MAX_HOST_THREADS 8

static int threads = 1, forced = 0; /* forced: df_host_threads_set's count, 0 none */
static once_flag threads_once = ONCE_FLAG_INIT;

static void count_threads(void) {
  int t = 0;
  const char *env = getenv("DF_HOST_THREADS");
  if (env && *env) t = atoi(env);
  if (t <= 0) {
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    t = cores > 0 ? (int)cores : 1;
  }
  threads = t < 1 ? 1 : t > MAX_HOST_THREADS ? MAX_HOST_THREADS : t;
}

int df_host_threads(void) {
  call_once(&threads_once, count_threads);
  return forced > 0 ? forced : threads;
}

void df_host_threads_set(int count) { forced = count < 0 ? 0 : count > MAX_HOST_THREADS ? MAX_HOST_THREADS : count; }

typedef struct span {
  void (*fn)(void *ctx, size_t block);
  void *ctx;
  size_t begin, end;
} span;

static void *run_span(void *arg) {
  const span *s = arg;
  for (size_t k = s->begin; k < s->end; ++k) s->fn(s->ctx, k);
  return NULL;
}

void df_parallel_blocks(size_t nblocks, void (*fn)(void *ctx, size_t block), void *ctx) {
  size_t t = (size_t)df_host_threads();
  if (t > nblocks) t = nblocks;
  if (t <= 1) {
    for (size_t k = 0; k < nblocks; ++k) fn(ctx, k);
    return;
  }
  span spans[MAX_HOST_THREADS];
  pthread_t ids[MAX_HOST_THREADS];
  int started[MAX_HOST_THREADS] = {0};
  for (size_t i = 0; i < t; ++i) spans[i] = (span){fn, ctx, nblocks * i / t, nblocks * (i + 1) / t};
  for (size_t i = 1; i < t; ++i) started[i] = pthread_create(&ids[i], NULL, run_span, &spans[i]) == 0;
  run_span(&spans[0]);
  for (size_t i = 1; i < t; ++i) {
    if (started[i]) pthread_join(ids[i], NULL);
    else run_span(&spans[i]); /* could not start a thread: this one does that share */
  }
}
