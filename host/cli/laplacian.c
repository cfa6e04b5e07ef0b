/* deform laplacian MESH --handles FILE --out OUT: Laplacian surface
 * editing from the command line. */
#include "edit.h"

#include <stdio.h>
#include <string.h>

static df_status lapedit_solver(const edit_args *e, df_context *ctx, const df_mesh *m, const df_handles *h,
                                const void *opts, float *res, char *summary, size_t cap) {
  (void)e;
  const df_lapedit_options *o = opts;
  df_lapedit *le;
  df_status st = df_lapedit_create(
      ctx, &(df_lapedit_desc){.mesh = m, .handles = h->vertices, .handle_count = h->count, .options = *(o)}, &le);
  if (st) return st;
  df_lapedit_report rep;
  if (!(st = df_lapedit_run(le, &(df_lapedit_input){DF_VIEW(h->targets, 3 * h->count)},
                            &(df_lapedit_output){DF_VIEW_MUT(res, 3 * m->vertex_count), &rep})))
    snprintf(summary, cap, "%s %s editing, %s handles; %zu unknowns, %d CG iterations (residual %.2g), %.1f ms",
             o->laplacian == DF_LAPLACIAN_COTAN ? "cotan" : "uniform",
             o->mode == DF_LAPEDIT_ROTATION_INVARIANT ? "rotation-invariant" : "naive",
             o->soft_weight > 0 ? "soft" : "hard", rep.unknowns, rep.cg_iterations, rep.residual, rep.solve_ms);
  df_lapedit_destroy(le);
  return st;
}

int cli_laplacian(int argc, char **argv) {
  edit_args e = {.cmd = "laplacian"};
  df_lapedit_options o = {0};
  int rotation_invariant = 0, cotan = 0;
  long cg_iters = 0;
  const cli_opt opts[] = {
      EDIT_OPTIONS(e),
      {.name = "--rotation-invariant",
       .kind = CLI_FLAG,
       .target = &rotation_invariant,
       .help = "transform each vertex's coordinates by the similarity fitted to its new\n"
               "one-ring (linearised rotation): details follow rotations"},
      {.name = "--cotan", .kind = CLI_FLAG, .target = &cotan, .help = "cotangent instead of uniform weights"},
      {.name = "--soft",
       .arg = "W",
       .kind = CLI_POSITIVE,
       .target = &o.soft_weight,
       .help = "soft handles (penalty rows of weight W)",
       .def = "hard handles"},
      {.name = "--cg-tol",
       .arg = "E",
       .kind = CLI_POSITIVE,
       .target = &o.cg_tolerance,
       .help = "relative residual of the normal equations",
       .def = CLI_STR(DF_LAPEDIT_DEFAULT_CG_TOLERANCE)},
      {.name = "--cg-iters",
       .arg = "N",
       .kind = CLI_INT,
       .target = &cg_iters,
       .help = "at most N CG iterations",
       .def = CLI_STR(DF_LAPEDIT_DEFAULT_CG_MAX_ITERATIONS),
       .lo = 1,
       .hi = 1e9},
      {0}};
  const char *args[1];
  const cli_spec spec = {
      .name = "laplacian",
      .synopsis = "MESH --handles FILE --out OUT [options]",
      .about =
          "Laplacian surface editing (Sorkine et al. 2004): the handles of FILE move and the surface\n"
          "keeps its differential coordinates in the least-squares sense.\n",
      .opts = opts,
      .common = CLI_COMMON_ALL,
      .max_args = 1,
      .args = args,
      .arg_what = "mesh",
      .footer = "The handles file is the one of 'deform arap' (docs/cli.md).\n"};
  const int pr = cli_parse(&spec, argc, argv, &e.common);
  if (pr != CLI_GO) return pr;
  e.mesh = args[0];
  if (rotation_invariant) o.mode = DF_LAPEDIT_ROTATION_INVARIANT;
  if (cotan) o.laplacian = DF_LAPLACIAN_COTAN;
  o.cg_max_iterations = (int)cg_iters;
  if (edit_check_paths(&e, &spec)) return 2;
  return edit_main(&e, lapedit_solver, &o);
}
