/* deform rbf: scattered-data interpolation from text files. */
#include "cli.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void rbf_usage(FILE *f) {
  fprintf(f,
          "usage: deform rbf --points FILE --dim D --queries FILE --out FILE\n"
          "                  [--kernel gaussian|imq|r|r3|thin-plate] [--shape E] [--tail none|constant|linear]\n"
          "                  [--smoothing L] [common options]\n"
          "Fits s(x) = sum_k w_k phi(|x - c_k|) + p(x) through the points and evaluates it at the queries.\n"
          "  --points FILE   one point per line: D coordinates, then its values (the same count on every line)\n"
          "  --queries FILE  one query per line: D coordinates\n"
          "  --out FILE      one line per query with its values (written through a temporary file)\n"
          "  --kernel        gaussian exp(-(e r)^2) (default), imq 1/sqrt(1+(e r)^2), r, r3 (r^3),\n"
          "                  thin-plate (r^2 log r)\n"
          "  --shape E       e for gaussian / imq (default 1)\n"
          "  --tail          polynomial tail; default: the least the kernel needs (none, constant for r,\n"
          "                  linear for r3 and thin-plate)\n"
          "  --smoothing L   least-squares fit with L added to the diagonal (default 0: interpolation)\n"
          "'#' starts a comment in the input files.\n");
}

int cli_rbf(int argc, char **argv) {
  cli_common common = {0};
  const char *pts = NULL, *qs = NULL, *out = NULL, *kernel = "gaussian", *tail = NULL;
  double shape = 1, smoothing = 0;
  long dim = 0;
  for (int i = 1; i < argc; ++i) {
    int r = cli_parse_common(argc, argv, &i, &common);
    if (r < 0) return 2;
    if (r > 0) continue;
    const char *a = argv[i];
    int more = i + 1 < argc;
    char *end;
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      rbf_usage(stdout);
      return 0;
    } else if (!strcmp(a, "--points") && more) pts = argv[++i];
    else if (!strcmp(a, "--queries") && more) qs = argv[++i];
    else if (!strcmp(a, "--out") && more) out = argv[++i];
    else if (!strcmp(a, "--kernel") && more) kernel = argv[++i];
    else if (!strcmp(a, "--tail") && more) tail = argv[++i];
    else if (!strcmp(a, "--dim") && more) {
      dim = strtol(argv[++i], &end, 10);
      if (*end || dim < 1 || dim > 16) {
        fprintf(stderr, "deform rbf: --dim '%s': expected 1..16\n", argv[i]);
        return 2;
      }
    } else if ((!strcmp(a, "--shape") || !strcmp(a, "--smoothing")) && more) {
      double v = strtod(argv[++i], &end);
      if (*end || end == argv[i] || !isfinite(v) || v < 0) {
        fprintf(stderr, "deform rbf: %s '%s': expected a non-negative number\n", a, argv[i]);
        return 2;
      }
      if (a[2] == 's' && a[3] == 'h') shape = v;
      else smoothing = v;
    } else {
      fprintf(stderr, "deform rbf: unknown option or missing value '%s'\n", a);
      rbf_usage(stderr);
      return 2;
    }
  }
  if (!pts || !qs || !out || !dim) {
    rbf_usage(stderr);
    return 2;
  }
  df_rbf_desc d = {0};
  d.dim = (uint32_t)dim, d.shape = shape, d.smoothing = smoothing;
  if (!strcmp(kernel, "gaussian")) d.kernel = DF_RBF_GAUSSIAN, d.tail = DF_RBF_TAIL_NONE;
  else if (!strcmp(kernel, "imq")) d.kernel = DF_RBF_INVERSE_MULTIQUADRIC, d.tail = DF_RBF_TAIL_NONE;
  else if (!strcmp(kernel, "r")) d.kernel = DF_RBF_POLYHARMONIC, d.power = 1, d.tail = DF_RBF_TAIL_CONSTANT;
  else if (!strcmp(kernel, "r3")) d.kernel = DF_RBF_POLYHARMONIC, d.power = 3, d.tail = DF_RBF_TAIL_LINEAR;
  else if (!strcmp(kernel, "thin-plate")) d.kernel = DF_RBF_POLYHARMONIC_LOG, d.power = 2, d.tail = DF_RBF_TAIL_LINEAR;
  else {
    fprintf(stderr, "deform rbf: --kernel '%s': expected gaussian, imq, r, r3 or thin-plate\n", kernel);
    return 2;
  }
  if (tail) {
    if (!strcmp(tail, "none")) d.tail = DF_RBF_TAIL_NONE;
    else if (!strcmp(tail, "constant")) d.tail = DF_RBF_TAIL_CONSTANT;
    else if (!strcmp(tail, "linear")) d.tail = DF_RBF_TAIL_LINEAR;
    else {
      fprintf(stderr, "deform rbf: --tail '%s': expected none, constant or linear\n", tail);
      return 2;
    }
  }
  size_t np, pc, nq, qc;
  float *P = NULL, *Q = NULL, *V = NULL, *C = NULL, *R = NULL;
  df_context *ctx = NULL;
  df_rbf *rbf = NULL;
  int rc = 1;
  if (cli_read_table("deform rbf", pts, &np, &pc, &P) || cli_read_table("deform rbf", qs, &nq, &qc, &Q)) goto done;
  if (pc <= (size_t)dim) {
    fprintf(stderr, "deform rbf: %s: %zu numbers per line leave no values after %ld coordinates\n", pts, pc, dim);
    goto done;
  }
  if (qc != (size_t)dim) {
    fprintf(stderr, "deform rbf: %s: %zu numbers per line, --dim is %ld\n", qs, qc, dim);
    goto done;
  }
  const size_t m = pc - (size_t)dim;
  C = malloc(sizeof(float) * np * (size_t)dim), V = malloc(sizeof(float) * np * m), R = malloc(sizeof(float) * nq * m);
  if (!C || !V || !R) {
    fprintf(stderr, "deform rbf: out of memory\n");
    goto done;
  }
  for (size_t i = 0; i < np; ++i) {
    memcpy(C + i * (size_t)dim, P + i * pc, sizeof(float) * (size_t)dim);
    memcpy(V + i * m, P + i * pc + dim, sizeof(float) * m);
  }
  d.outputs = (uint32_t)m, d.center_count = np, d.centers = C, d.values = V;
  if ((rc = cli_context("deform rbf", &common, &ctx))) goto done;
  rc = 1;
  df_status st = df_rbf_fit(ctx, &d, &rbf);
  if (!st) st = df_rbf_run(rbf, Q, nq, R);
  if (st) {
    fprintf(stderr, "deform rbf: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  df_output tmp;
  FILE *f = cli_output_open("deform rbf", out, &tmp);
  if (!f) goto done;
  for (size_t i = 0; i < nq; ++i)
    for (size_t o = 0; o < m; ++o) fprintf(f, "%.9g%c", R[i * m + o], o + 1 < m ? ' ' : '\n');
  if (cli_output_commit("deform rbf", &tmp)) goto done;
  df_rbf_info info;
  df_rbf_get_info(rbf, &info);
  if (!common.quiet)
    printf("%zu centers in %ldD, %zu values each, %s; rcond %.2e, evaluation condition %.3g; %zu queries in %.2f ms; wrote %s\n",
           np, dim, m, kernel, info.rcond, info.eval_condition, nq, info.last_run_ms, out);
  rc = 0;
done:
  df_rbf_destroy(rbf);
  df_context_destroy(ctx);
  free(P), free(Q), free(V), free(C), free(R);
  return rc;
}
