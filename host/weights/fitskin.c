/* df_fit_skin: checks, the decomposition (ref/fitskin.c) on the worker
 * threads, and the fitted rig posed by LBS on the context's backend for
 * the error it reports. */
#include "weights/weights.h"
#include "ref/fitskin.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static df_status check(df_context *ctx, const df_fit_skin_desc *d, const df_fit_skin_output *o, uint32_t *k,
                       uint32_t *cand) {
  static const char *who = "df_fit_skin";
  if (!d || !o || !d->rest || !d->examples || !o->transforms || !o->joints || !o->weights)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  const size_t n = d->vertex_count;
  if (n == 0 || d->example_count == 0 || d->example_count > DF_FIT_SKIN_MAX_EXAMPLES)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %zu vertices, %u examples (1..%u)", who, n, d->example_count,
                   DF_FIT_SKIN_MAX_EXAMPLES);
  if (d->bones == 0 || d->bones > DF_FIT_SKIN_MAX_BONES || d->bones > n)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %u bones (1..%u, at most the %zu vertices)", who, d->bones,
                   DF_FIT_SKIN_MAX_BONES, n);
  *k = d->influences ? d->influences : (d->bones < DF_FIT_SKIN_DEFAULT_INFLUENCES ? d->bones : DF_FIT_SKIN_DEFAULT_INFLUENCES);
  if (*k > 8 || *k > d->bones)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %u influences (1..8, at most the %u bones)", who, *k, d->bones);
  *cand = d->candidates;
  if (!*cand) {
    *cand = 2 * *k > 8 ? 2 * *k : 8;
    if (*cand > d->bones) *cand = d->bones;
  }
  if (*cand < *k || *cand > DF_FIT_SKIN_MAX_CANDIDATES || *cand > d->bones)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %u candidates (%u..%u, at most the bones)", who, *cand, *k,
                   DF_FIT_SKIN_MAX_CANDIDATES);
  if (n > SIZE_MAX / 12 / d->example_count)
    return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "%s: %zu vertices x %u examples overflow", who, n, d->example_count);
  for (size_t i = 0; i < 3 * n; ++i)
    if (!isfinite(d->rest[i])) return df_fail(ctx, DF_ERR_NON_FINITE, "%s: rest vertex %zu is not finite", who, i / 3);
  for (size_t i = 0; i < 3 * n * d->example_count; ++i)
    if (!isfinite(d->examples[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "%s: example %zu vertex %zu is not finite", who, i / (3 * n), i / 3 % n);
  return DF_OK;
}

/* The error of the fit as LBS on the context's backend poses it. */
static df_status pose_error(df_context *ctx, const df_fit_skin_desc *d, uint32_t k, const df_fit_skin_output *o,
                            df_fit_skin_report *r, double *rms, double *mx) {
  const size_t n = d->vertex_count;
  df_skin_desc sd = {.vertex_count = n,
                     .influences = k,
                     .joint_count = d->bones,
                     .positions = {d->rest, n * 12, 0},
                     .joints = {o->joints, n * k * 2, 0},
                     .weights = {o->weights, n * k * 4, 0},
                     .method = DF_SKIN_LBS};
  df_skin *skin;
  df_status st = df_skin_create(ctx, &sd, &skin);
  if (st) return st;
  float *posed = malloc(n * 12);
  if (!posed) {
    df_skin_destroy(skin);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_fit_skin: out of memory");
  }
  double total = 0;
  r->max = 0;
  for (uint32_t e = 0; e < d->example_count && !st; ++e) {
    df_skin_input in = {{o->transforms + (size_t)e * d->bones * 12, (size_t)d->bones * 48, 0}};
    df_skin_output out = {.positions = {posed, n * 12, 0}};
    if ((st = df_skin_run(skin, &in, &out))) break;
    const float *v = d->examples + (size_t)e * n * 3;
    double sq = 0, m = 0;
    for (size_t i = 0; i < 3 * n; i += 3) {
      double d2 = 0;
      for (int c = 0; c < 3; ++c) d2 += ((double)posed[i + c] - v[i + c]) * ((double)posed[i + c] - v[i + c]);
      sq += d2;
      if (d2 > m) m = d2;
    }
    rms[e] = sqrt(sq / (double)n), mx[e] = sqrt(m);
    total += sq;
    if (mx[e] > r->max) r->max = mx[e];
  }
  r->rms = sqrt(total / ((double)n * d->example_count));
  free(posed);
  df_skin_destroy(skin);
  return st;
}

df_status df_fit_skin(df_context *ctx, const df_fit_skin_desc *d, const df_fit_skin_output *o, df_fit_skin_report *report) {
  uint32_t k = 0, cand = 0;
  df_status st = check(ctx, d, o, &k, &cand);
  if (st) return st;
  double t0 = df_now_ms();
  const size_t n = d->vertex_count, E = d->example_count, B = d->bones;
  df_ref_fitskin p = {n, d->example_count, d->bones, k, d->iterations ? d->iterations : DF_FIT_SKIN_DEFAULT_ITERATIONS,
                      cand, d->rest, d->examples, df_parallel_blocks};
  double *transforms = malloc(sizeof(double) * E * B * 12), *heads = malloc(sizeof(double) * B * 3),
         *rms = malloc(sizeof(double) * E * 2), *history = malloc(sizeof(double) * (p.iterations + 1));
  df_ref_fitskin_result r = {transforms, o->joints, o->weights, heads, rms, rms ? rms + E : NULL, history, 0, 0};
  if (!transforms || !heads || !rms || !history || df_ref_fitskin_solve(&p, &r)) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_fit_skin: out of memory (%zu vertices, %zu examples, %zu bones)", n, E, B);
    goto done;
  }
  for (size_t i = 0; i < E * B * 12; ++i) o->transforms[i] = (float)transforms[i];
  if (o->heads)
    for (size_t i = 0; i < B * 3; ++i) o->heads[i] = (float)heads[i];
  df_fit_skin_report rep = {.iterations = r.iterations_run, .empty_bones = r.empty_bones, .initial_rms = history[0],
                            .solver_rms = history[r.iterations_run]};
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) lo[c] = fmin(lo[c], d->rest[3 * i + c]), hi[c] = fmax(hi[c], d->rest[3 * i + c]);
  rep.extent = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
  if ((st = pose_error(ctx, d, k, o, &rep, rms, rms + E))) goto done;
  for (size_t e = 0; e < E; ++e) {
    if (o->example_rms) o->example_rms[e] = (float)rms[e];
    if (o->example_max) o->example_max[e] = (float)rms[E + e];
  }
  rep.ms = df_now_ms() - t0;
  if (report) *report = rep;
done:
  free(transforms), free(heads), free(rms), free(history);
  return st;
}
