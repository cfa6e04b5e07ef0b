/* deform rbf: scattered-data interpolation from text files. */
#include "cli.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const kernel_names[] = {"gaussian", "imq", "r", "r3", "thin-plate", NULL};
static const char *const tail_names[] = {"none", "constant", "linear", NULL};
static const int tail_values[] = {DF_RBF_TAIL_NONE, DF_RBF_TAIL_CONSTANT, DF_RBF_TAIL_LINEAR};

int cli_rbf(int argc, char **argv) {
  cli_common common = {0};
  const char *pts = NULL, *qs = NULL, *out = NULL;
  double shape = 1, smoothing = 0;
  long dim = 0;
  int kernel = 0, tail = -1;
  const cli_opt opts[] = {{.name = "--points",
                           .arg = "FILE",
                           .kind = CLI_TEXT,
                           .target = &pts,
                           .help = "one point per line: D coordinates, then its values (the same count on every line)"},
                          {.name = "--dim",
                           .arg = "D",
                           .kind = CLI_INT,
                           .target = &dim,
                           .help = "coordinates per point",
                           .lo = 1,
                           .hi = 16},
                          {.name = "--queries",
                           .arg = "FILE",
                           .kind = CLI_TEXT,
                           .target = &qs,
                           .help = "one query per line: D coordinates"},
                          {.name = "--out",
                           .arg = "FILE",
                           .kind = CLI_TEXT,
                           .target = &out,
                           .help = "one line per query with its values (written through a temporary file)"},
                          {.name = "--kernel",
                           .kind = CLI_CHOICE,
                           .target = &kernel,
                           .help = "exp(-(e r)^2), 1/sqrt(1+(e r)^2), r, r^3 or r^2 log r",
                           .def = "gaussian",
                           .choices = kernel_names},
                          {.name = "--shape",
                           .arg = "E",
                           .kind = CLI_REAL,
                           .target = &shape,
                           .help = "e of gaussian and imq",
                           .def = "1",
                           .lo = 0,
                           .hi = INFINITY},
                          {.name = "--tail",
                           .kind = CLI_CHOICE,
                           .target = &tail,
                           .help = "the polynomial tail",
                           .def = "the least the kernel needs: none, constant for r,\nlinear for r3 and thin-plate",
                           .choices = tail_names,
                           .values = tail_values},
                          {.name = "--smoothing",
                           .arg = "L",
                           .kind = CLI_REAL,
                           .target = &smoothing,
                           .help = "least-squares fit with L added to the diagonal",
                           .def = "0: interpolation",
                           .lo = 0,
                           .hi = INFINITY},
                          {0}};
  const cli_spec spec = {.name = "rbf",
                         .synopsis = "--points FILE --dim D --queries FILE --out FILE [options]",
                         .about =
                             "Fits s(x) = sum_k w_k phi(|x - c_k|) + p(x) through the points and evaluates it at the\n"
                             "queries. '#' starts a comment in the input files.\n",
                         .opts = opts,
                         .common = CLI_COMMON_ALL};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  if (!pts || !qs || !out || !dim) {
    cli_help(stderr, &spec);
    return 2;
  }
  df_rbf_desc d = {0};
  d.dim = (uint32_t)dim, d.shape = shape, d.smoothing = smoothing;
  switch (kernel) { /* the kernel, and the least tail it needs */
    case 0: d.kernel = DF_RBF_GAUSSIAN, d.tail = DF_RBF_TAIL_NONE; break;
    case 1: d.kernel = DF_RBF_INVERSE_MULTIQUADRIC, d.tail = DF_RBF_TAIL_NONE; break;
    case 2: d.kernel = DF_RBF_POLYHARMONIC, d.power = 1, d.tail = DF_RBF_TAIL_CONSTANT; break;
    case 3: d.kernel = DF_RBF_POLYHARMONIC, d.power = 3, d.tail = DF_RBF_TAIL_LINEAR; break;
    default: d.kernel = DF_RBF_POLYHARMONIC_LOG, d.power = 2, d.tail = DF_RBF_TAIL_LINEAR; break;
  }
  if (tail >= 0) d.tail = (df_rbf_tail)tail;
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
  if (!st) st = df_rbf_run(rbf, &(df_rbf_input){nq, DF_VIEW(Q, nq * dim)}, &(df_rbf_output){DF_VIEW_MUT(R, nq * m)});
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
    printf(
        "%zu centers in %ldD, %zu values each, %s; rcond %.2e, evaluation condition %.3g; %zu queries in %.2f ms; "
        "wrote %s\n",
        np, dim, m, kernel_names[kernel], info.rcond, info.eval_condition, nq, info.last_run_ms, out);
  rc = 0;
done:
  df_rbf_destroy(rbf);
  df_context_destroy(ctx);
  free(P), free(Q), free(V), free(C), free(R);
  return rc;
}
