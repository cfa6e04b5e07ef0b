/* deform arap MESH --handles FILE --out OUT: as-rigid-as-possible
 * modelling from the command line. */
#include "edit.h"

#include <stdio.h>
#include <string.h>

static void arap_progress(void *user, int iteration, double energy) {
  (void)user;
  fprintf(stderr, "  iteration %3d  energy %.9g\n", iteration, energy);
}

static df_status arap_solver(const edit_args *e, df_context *ctx, const df_mesh *m, const df_handles *h,
                             const void *opts, float *res, char *summary, size_t cap) {
  const df_arap_options *o = opts;
  df_arap *a;
  df_status st = df_arap_create(
      ctx, &(df_arap_desc){.mesh = m, .handles = h->vertices, .handle_count = h->count, .options = *(o)}, &a);
  if (st) return st;
  df_arap_info info;
  df_arap_get_info(a, &info);
  if (!e->common.quiet) {
    fprintf(stderr, "deform arap: %zu vertices (%zu free, %zu handles) on %s\n", info.vertex_count, info.free_vertices,
            info.handles, df_context_device_name(ctx));
    if (info.isolated_vertices)
      fprintf(stderr, "deform arap: warning: %zu isolated vertices are kept at their rest position\n",
              info.isolated_vertices);
    if (info.clamped_cotangents)
      fprintf(stderr, "deform arap: warning: %zu cotangents clamped to +-%g (%zu degenerate triangles)\n",
              info.clamped_cotangents, DF_COT_MAX, info.degenerate_triangles);
  }
  df_arap_report rep;
  if (!(st = df_arap_run(a, &(df_arap_input){DF_VIEW(h->targets, 3 * h->count)},
                         &(df_arap_output){DF_VIEW_MUT(res, 3 * m->vertex_count), &rep}))) {
    if (!e->common.quiet && rep.inexact_steps)
      fprintf(stderr, "deform arap: note: %d of %d global steps stopped at --cg-iters before --cg-tol\n",
              rep.inexact_steps, rep.iterations);
    snprintf(summary, cap, "%d iterations (%s), energy %.6g -> %.6g, %d CG iterations, local %.1f ms, global %.1f ms",
             rep.iterations, o->iterations ? "fixed count" : "energy change below tolerance", rep.initial_energy,
             rep.energy, rep.cg_iterations, rep.local_ms, rep.global_ms);
  }
  df_arap_destroy(a);
  return st;
}

static const char *const energy_names[] = {"spokes", "rims", NULL};
static const int energy_values[] = {DF_ARAP_SPOKES, DF_ARAP_SPOKES_AND_RIMS};

int cli_arap(int argc, char **argv) {
  edit_args e = {.cmd = "arap"};
  df_arap_options o = {0};
  long iters = 0, max_iters = 0, cg_iters = 0;
  int energy = DF_ARAP_SPOKES;
  const cli_opt opts[] = {EDIT_OPTIONS(e),
                          {.name = "--iters",
                           .arg = "N",
                           .kind = CLI_INT,
                           .target = &iters,
                           .help = "exactly N local/global iterations (libigl's rule)",
                           .lo = 1,
                           .hi = 1e9},
                          {.name = "--tol",
                           .arg = "E",
                           .kind = CLI_POSITIVE,
                           .target = &o.energy_tolerance,
                           .help = "iterate until the energy changes by <= E relative (CGAL's rule)",
                           .def = CLI_STR(DF_ARAP_DEFAULT_ENERGY_TOLERANCE)},
                          {.name = "--max-iters",
                           .arg = "N",
                           .kind = CLI_INT,
                           .target = &max_iters,
                           .help = "at most N iterations under --tol",
                           .def = CLI_STR(DF_ARAP_DEFAULT_MAX_ITERATIONS),
                           .lo = 1,
                           .hi = 1e9},
                          {.name = "--energy",
                           .kind = CLI_CHOICE,
                           .target = &energy,
                           .help = "spokes, or spokes and rims (Chao et al. 2010)",
                           .def = "spokes",
                           .choices = energy_names,
                           .values = energy_values},
                          {.name = "--cg-tol",
                           .arg = "E",
                           .kind = CLI_POSITIVE,
                           .target = &o.cg_tolerance,
                           .help = "each global step ends at |r| <= max(E |b|, R |r0|)",
                           .def = CLI_STR(DF_ARAP_DEFAULT_CG_TOLERANCE)},
                          {.name = "--cg-reduction",
                           .arg = "R",
                           .kind = CLI_POSITIVE,
                           .target = &o.cg_reduction,
                           .help = "R of --cg-tol (r0: the warm start's residual)",
                           .def = CLI_STR(DF_ARAP_DEFAULT_CG_REDUCTION),
                           .hi = 1},
                          {.name = "--cg-iters",
                           .arg = "N",
                           .kind = CLI_INT,
                           .target = &cg_iters,
                           .help = "at most N CG iterations per global step; a step cut short is inexact\n"
                                   "(counted; the energy still does not increase)",
                           .def = CLI_STR(DF_ARAP_DEFAULT_CG_MAX_ITERATIONS),
                           .lo = 1,
                           .hi = 1e9},
                          {0}};
  const char *args[1];
  const cli_spec spec = {.name = "arap",
                         .synopsis = "MESH --handles FILE --out OUT [options]",
                         .about =
                             "As-rigid-as-possible modelling (Sorkine & Alexa 2007): the handles of FILE move,\n"
                             "every one-ring stays as rigid as possible (cotan weights, local SVD + global CG).\n"
                             "Progress (iteration and energy) goes to stderr unless --quiet.\n",
                         .opts = opts,
                         .common = CLI_COMMON_ALL,
                         .max_args = 1,
                         .args = args,
                         .arg_what = "mesh",
                         .footer =
                             "Handles file: lines 'fixed V...', 'move V x y z', 'offset V... dx dy dz',\n"
                             "'rotate V... ax ay az degrees ox oy oz'; V an index or a range A-B; '#' comments.\n"};
  const int pr = cli_parse(&spec, argc, argv, &e.common);
  if (pr != CLI_GO) return pr;
  e.mesh = args[0];
  o.iterations = (int)iters, o.max_iterations = (int)max_iters, o.cg_max_iterations = (int)cg_iters;
  o.energy = (df_arap_energy)energy;
  if (edit_check_paths(&e, &spec)) return 2;
  if (o.iterations && o.energy_tolerance) {
    fprintf(stderr, "deform arap: --iters and --tol exclude each other\n");
    return 2;
  }
  if (!e.common.quiet) o.progress = arap_progress;
  return edit_main(&e, arap_solver, &o);
}
