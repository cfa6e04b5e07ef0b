/* RBF evaluation benchmark: Q queries x K centers in 3D (default 1M x 1000,
 * one output), Gaussian and thin plate, on OpenCL, against the device's
 * measured FMA rate (kernels/rbf.cl: fma_peak scalar and on float8) and
 * against the reference path (double, single thread; timed on a slice of
 * the queries and scaled).
 *
 *   bench_rbf [--queries Q] [--centers K] [--csv FILE]
 *
 * Flops per (query, center) are counted as 2 dim (differences and the
 * squared distance) + 2 (the kernel: scale and exp / log) + 2 outputs
 * (the weighted sum), i.e. 10 in 3D with one output; the tail is ignored. */
#include "deform.h"
#include "common.h"
#include "core/internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The peer (perf/peer_rbf.c, its own flags). */
void peer_rbf(const float *c, const float *w, size_t K, const float *q, size_t Q, int thin, float e2, const float tail[4],
              float *out);

static double peak_gflops(df_context *ctx, const char *name, double flops_per_iter) {
  char err[4096];
  const char *names[] = {"rbf.cl"};
  dfcl_runtime *rt = ctx->cl;
  cl_kernel k = NULL;
  cl_int rc = dfcl_kernel(rt, names, 1, "-cl-std=CL1.2", name, &k, err, sizeof err);
  if (rc != CL_SUCCESS) return NAN;
  size_t n = 1 << 16;
  const cl_uint it = 4096;
  cl_mem out = dfcl_buffer(rt, CL_MEM_WRITE_ONLY, n * 4, NULL, &rc);
  DFCL_ARGS(k, &rc, DFCL_UINT(it), DFCL_FLOAT(0.999f), DFCL_MEM(out));
  double best = INFINITY;
  for (int r = 0; r < 5 && rc == CL_SUCCESS; ++r) {
    cl_event ev = NULL;
    dfcl_launch(rt, k, n, 0, &ev, &rc);
    best = fmin(best, dfcl_event_wait_ms(&ev));
  }
  dfcl_mem_release(&out);
  dfcl_kernel_release(&k);
  return rc == CL_SUCCESS ? (double)n * it * flops_per_iter / (best * 1e-3) / 1e9 : NAN;
}

int main(int argc, char **argv) {
  size_t Q = 1000000, K = 1000;
  const char *csv = NULL;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--queries") && i + 1 < argc) Q = strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--centers") && i + 1 < argc) K = strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--csv") && i + 1 < argc) csv = argv[++i];
    else {
      fprintf(stderr, "usage: bench_rbf [--queries Q] [--centers K] [--csv FILE]\n");
      return 2;
    }
  }
  if (Q < 1 || K < 4) {
    fprintf(stderr, "bench_rbf: need Q >= 1 and K >= 4\n");
    return 2;
  }
  df_context *cl, *ref;
  df_context_options oc = {DF_BACKEND_OPENCL, NULL, DF_CONTEXT_QUIET}, orf = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
  if (df_context_create(&oc, &cl) || df_context_create(&orf, &ref)) {
    fprintf(stderr, "bench_rbf: %s\n", df_last_error(NULL));
    return 1;
  }
  const uint32_t dim = 3;
  float *c = malloc(sizeof(float) * K * dim), *v = malloc(sizeof(float) * K), *q = malloc(sizeof(float) * Q * dim);
  float *out = malloc(sizeof(float) * Q), *out_ref = malloc(sizeof(float) * Q);
  uint64_t s = 88172645463325252ULL;
  for (size_t i = 0; i < K * dim; ++i) s ^= s << 13, s ^= s >> 7, s ^= s << 17, c[i] = (float)((s >> 11) * 0x1.0p-53 * 2 - 1);
  for (size_t i = 0; i < K; ++i) v[i] = sinf(3 * c[3 * i]) * cosf(2 * c[3 * i + 1]) + c[3 * i + 2];
  for (size_t i = 0; i < Q * dim; ++i) s ^= s << 13, s ^= s >> 7, s ^= s << 17, q[i] = (float)((s >> 11) * 0x1.0p-53 * 2 - 1);
  double p1 = peak_gflops(cl, "fma_peak", 16), p8 = peak_gflops(cl, "fma_peak8", 64);
  printf("device: %s\n", df_context_device_name(cl));
  printf("FMA peak: %.1f GFLOP/s scalar, %.1f GFLOP/s on float8\n", p1, p8);
  FILE *f = csv ? fopen(csv, "w") : NULL;
  if (f)
    fprintf(f, "kernel,queries,centers,kernel_ms,gflops,fraction_scalar_peak,fraction_vector_peak,reference_ms,speedup,"
               "max_rel_diff,peer_ms,peer_max_rel_diff\n");
  const struct {
    df_rbf_kernel k;
    uint32_t power;
    double shape;
    df_rbf_tail tail;
    const char *name;
  } ks[] = {{DF_RBF_GAUSSIAN, 0, 2.0, DF_RBF_TAIL_NONE, "gaussian"}, {DF_RBF_POLYHARMONIC_LOG, 2, 0, DF_RBF_TAIL_LINEAR, "thin-plate"}};
  const double flops = (double)Q * K * (2.0 * dim + 2 + 2);
  for (int t = 0; t < 2; ++t) {
    df_rbf_desc d = {dim, 1, K, c, v, ks[t].k, ks[t].shape, ks[t].power, ks[t].tail, 1e-8};
    df_rbf *rc, *rr;
    if (df_rbf_fit(cl, &d, &rc) || df_rbf_fit(ref, &d, &rr)) {
      fprintf(stderr, "bench_rbf: %s\n", df_last_error(cl));
      return 1;
    }
    double kt[5];
    for (int r = 0; r < 5; ++r) {
      bench_check(df_rbf_run(rc, &(df_rbf_input){Q, DF_VIEW(q, Q * 3)}, &(df_rbf_output){DF_VIEW_MUT(out, Q * 1)}),
                  "rbf (OpenCL)");
      df_rbf_info info;
      df_rbf_get_info(rc, &info);
      kt[r] = info.last_kernel_ms;
    }
    double kms = median(kt, 5);
    size_t slice = Q < 20000 ? Q : 20000;
    double t0 = now_ms();
    bench_check(df_rbf_run(rr, &(df_rbf_input){slice, DF_VIEW(q, slice * 3)}, &(df_rbf_output){DF_VIEW_MUT(out_ref, slice * 1)}),
                "rbf (reference)");
    double rms = (now_ms() - t0) * (double)Q / (double)slice;
    double diff = 0, scale = 1e-30;
    for (size_t i = 0; i < slice; ++i) diff = fmax(diff, fabs((double)out[i] - out_ref[i])), scale = fmax(scale, fabs(out_ref[i]));
    /* the peer on the same weights (float, as it would be written) */
    double *wd = malloc(sizeof(double) * K), td[4] = {0, 0, 0, 0};
    float *wf = malloc(sizeof(float) * K), tf[4], *pout = malloc(sizeof(float) * Q);
    bench_check(df_rbf_get_weights(rc, wd, td), "rbf weights");
    for (size_t k = 0; k < K; ++k) wf[k] = (float)wd[k];
    for (int k = 0; k < 4; ++k) tf[k] = (float)td[k];
    const int thin = ks[t].k == DF_RBF_POLYHARMONIC_LOG;
    double pt[5];
    for (int r = 0; r < 5; ++r) {
      double p0 = now_ms();
      peer_rbf(c, wf, K, q, Q, thin, (float)(ks[t].shape * ks[t].shape), tf, pout);
      pt[r] = now_ms() - p0;
    }
    double peer_ms = median(pt, 5), pdiff = 0;
    for (size_t i = 0; i < slice; ++i) pdiff = fmax(pdiff, fabs((double)pout[i] - out_ref[i]));
    printf("%-10s peer (OpenMP SIMD C loop, fast-math): %.1f ms; ours / peer = %.2f; its max difference %.1e\n",
           ks[t].name, peer_ms, kms / peer_ms, pdiff / scale);
    free(wd), free(wf), free(pout);
    double gf = flops / (kms * 1e-3) / 1e9;
    printf("%-10s %zu queries x %zu centers: %.1f ms, %.1f GFLOP/s (%.0f%% of the scalar peak, %.0f%% of the float8 peak); "
           "reference %.0f ms (x%.0f); max difference %.1e of max |s|\n",
           ks[t].name, Q, K, kms, gf, 100 * gf / p1, 100 * gf / p8, rms, rms / kms, diff / scale);
    if (f)
      fprintf(f, "%s,%zu,%zu,%.3f,%.2f,%.3f,%.3f,%.1f,%.1f,%.2e,%.3f,%.2e\n", ks[t].name, Q, K, kms, gf, gf / p1, gf / p8, rms,
              rms / kms, diff / scale, peer_ms, pdiff / scale);
    df_rbf_destroy(rc), df_rbf_destroy(rr);
  }
  if (f) fclose(f);
  free(c), free(v), free(q), free(out), free(out_ref);
  df_context_destroy(cl), df_context_destroy(ref);
  return 0;
}
