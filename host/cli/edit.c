/* deform arap / deform laplacian: interactive-editing solvers from the
 * command line: a mesh, a handles file (docs/cli.md), a result mesh. */
#include "cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static void arap_usage(FILE *f) {
  fprintf(f,
          "usage: deform arap MESH --handles FILE [--iters N | --tol E] [--max-iters N]\n"
          "                   [--energy spokes|rims] [--cg-tol E] --out OUT [common options]\n"
          "As-rigid-as-possible modelling (Sorkine & Alexa 2007): the handles of FILE move,\n"
          "every one-ring stays as rigid as possible (cotan weights, local SVD + global CG).\n"
          "  --iters N       exactly N local/global iterations (libigl's rule)\n"
          "  --tol E         iterate until the energy changes by <= E relative (CGAL's rule;\n"
          "                  default 1e-4, at most --max-iters, default 100)\n"
          "  --energy        spokes (default) or rims (spokes and rims, Chao et al. 2010)\n"
          "  --cg-tol E      relative residual of each global step (default 1e-5)\n"
          "  --out OUT       result mesh (.obj .off .ply .stl), same faces as MESH\n"
          "Progress (iteration and energy) goes to stderr unless --quiet.\n"
          "Handles file: lines 'fixed V...', 'move V x y z', 'offset V... dx dy dz',\n"
          "'rotate V... ax ay az degrees ox oy oz'; V an index or a range A-B; '#' comments.\n");
}

static int parse_int(const char *s, int lo, int hi, int *out) {
  char *end;
  long v = strtol(s, &end, 10);
  if (end == s || *end || v < lo || v > hi) return -1;
  *out = (int)v;
  return 0;
}

static int parse_pos(const char *s, double *out) {
  char *end;
  *out = strtod(s, &end);
  return end == s || *end || !(*out > 0) || !isfinite(*out) ? -1 : 0;
}

static void arap_progress(void *user, int iteration, double energy) {
  (void)user;
  fprintf(stderr, "  iteration %3d  energy %.9g\n", iteration, energy);
}

int cli_arap(int argc, char **argv) {
  cli_common common = {0};
  const char *mesh_path = NULL, *handles_path = NULL, *out = NULL;
  df_arap_options o = {0};
  for (int i = 1; i < argc; ++i) {
    int r = cli_parse_common(argc, argv, &i, &common);
    if (r < 0) return 2;
    if (r > 0) continue;
    const char *a = argv[i];
    int more = i + 1 < argc;
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      arap_usage(stdout);
      return 0;
    } else if (!strcmp(a, "--handles") && more) {
      handles_path = argv[++i];
    } else if (!strcmp(a, "--out") && more) {
      out = argv[++i];
    } else if (!strcmp(a, "--iters") && more) {
      if (parse_int(argv[++i], 1, 1000000, &o.iterations)) {
        fprintf(stderr, "deform arap: --iters '%s': expected a whole number >= 1\n", argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--max-iters") && more) {
      if (parse_int(argv[++i], 1, 1000000, &o.max_iterations)) {
        fprintf(stderr, "deform arap: --max-iters '%s': expected a whole number >= 1\n", argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--tol") && more) {
      if (parse_pos(argv[++i], &o.energy_tolerance)) {
        fprintf(stderr, "deform arap: --tol '%s': expected a positive number\n", argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--cg-tol") && more) {
      if (parse_pos(argv[++i], &o.cg_tolerance)) {
        fprintf(stderr, "deform arap: --cg-tol '%s': expected a positive number\n", argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--energy") && more) {
      const char *e = argv[++i];
      if (!strcmp(e, "spokes")) o.energy = DF_ARAP_SPOKES;
      else if (!strcmp(e, "rims")) o.energy = DF_ARAP_SPOKES_AND_RIMS;
      else {
        fprintf(stderr, "deform arap: --energy '%s': expected spokes or rims\n", e);
        return 2;
      }
    } else if (a[0] == '-') {
      fprintf(stderr, "deform arap: unknown option or missing value '%s'\n", a);
      arap_usage(stderr);
      return 2;
    } else if (!mesh_path) {
      mesh_path = a;
    } else {
      fprintf(stderr, "deform arap: one mesh at a time ('%s' and '%s')\n", mesh_path, a);
      return 2;
    }
  }
  if (!mesh_path || !handles_path || !out) {
    if (mesh_path) fprintf(stderr, "deform arap: %s is required\n", !handles_path ? "--handles FILE" : "--out OUT");
    arap_usage(stderr);
    return 2;
  }
  if (o.iterations && o.energy_tolerance) {
    fprintf(stderr, "deform arap: --iters and --tol exclude each other\n");
    return 2;
  }
  if (!common.quiet) o.progress = arap_progress;
  df_context *ctx;
  df_status st = df_context_create(&common.options, &ctx);
  if (st) {
    fprintf(stderr, "deform arap: %s: %s\n", df_status_string(st), df_last_error(NULL));
    return cli_exit_code(st);
  }
  int rc = 0;
  df_mesh m = {0};
  df_handles h = {0};
  df_arap *a = NULL;
  float *res = NULL;
  if ((st = df_mesh_read(ctx, mesh_path, DF_MESH_TRIANGULATE, &m, NULL)) ||
      (st = df_handles_read(ctx, handles_path, &m, &h)) ||
      (st = df_arap_create(ctx, &m, h.vertices, h.count, &o, &a))) {
    fprintf(stderr, "deform arap: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  df_arap_info info;
  df_arap_get_info(a, &info);
  if (!common.quiet) {
    fprintf(stderr, "deform arap: %zu vertices (%zu free, %zu handles) on %s\n", info.vertex_count, info.free_vertices,
            info.handles, df_context_device_name(ctx));
    if (info.isolated_vertices)
      fprintf(stderr, "deform arap: warning: %zu isolated vertices are kept at their rest position\n",
              info.isolated_vertices);
    if (info.clamped_cotangents)
      fprintf(stderr, "deform arap: warning: %zu cotangents clamped to +-%g (%zu degenerate triangles)\n",
              info.clamped_cotangents, DF_COT_MAX, info.degenerate_triangles);
  }
  res = malloc(sizeof(float) * 3 * (m.vertex_count ? m.vertex_count : 1));
  if (!res) {
    fprintf(stderr, "deform arap: out of memory\n");
    rc = 1;
    goto done;
  }
  df_arap_report rep;
  st = df_arap_solve(a, h.targets, res, &rep);
  if (st) {
    fprintf(stderr, "deform arap: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  memcpy(m.positions, res, sizeof(float) * 3 * m.vertex_count);
  free(m.normals); /* the rest normals no longer fit */
  m.normals = NULL;
  if ((st = df_mesh_write(ctx, out, &m, 0))) {
    fprintf(stderr, "deform arap: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  if (!common.quiet)
    printf("%s: %d iterations (%s), energy %.6g -> %.6g, %d CG iterations, local %.1f ms, global %.1f ms; wrote %s\n",
           mesh_path, rep.iterations, o.iterations ? "fixed count" : "energy change below tolerance",
           rep.initial_energy, rep.energy, rep.cg_iterations, rep.local_ms, rep.global_ms, out);
done:
  free(res);
  df_arap_destroy(a);
  df_handles_free(&h);
  df_mesh_free(&m);
  df_context_destroy(ctx);
  return rc;
}
