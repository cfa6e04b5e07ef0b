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
          "                   [--energy spokes|rims] [--cg-tol E] [--cg-reduction R] --out OUT [common options]\n"
          "As-rigid-as-possible modelling (Sorkine & Alexa 2007): the handles of FILE move,\n"
          "every one-ring stays as rigid as possible (cotan weights, local SVD + global CG).\n"
          "  --iters N       exactly N local/global iterations (libigl's rule)\n"
          "  --tol E         iterate until the energy changes by <= E relative (CGAL's rule;\n"
          "                  default 1e-4, at most --max-iters, default 100)\n"
          "  --energy        spokes (default) or rims (spokes and rims, Chao et al. 2010)\n"
          "  --cg-tol E      each global step ends at |r| <= max(E |b|, R |r0|) (default 1e-6)\n"
          "  --cg-reduction R  (default 0.3; r0: the warm start's residual)\n"
          "  --cg-iters N    at most N CG iterations per global step (default 2000); a step cut\n"
          "                  short is inexact (counted; the energy still does not increase)\n"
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

/* What both editing commands take: MESH, --handles, --out, the common options. */
typedef struct edit_args {
  const char *cmd;
  cli_common common;
  const char *mesh, *handles, *out;
} edit_args;

/* Consumes a shared argument at argv[*i]: 1 consumed, 0 not shared, -1 usage error. */
static int edit_parse(int argc, char **argv, int *i, edit_args *e) {
  int r = cli_parse_common(argc, argv, i, &e->common);
  if (r) return r;
  const char *a = argv[*i];
  int more = *i + 1 < argc;
  if (!strcmp(a, "--handles") && more) return e->handles = argv[++*i], 1;
  if (!strcmp(a, "--out") && more) return e->out = argv[++*i], 1;
  if (a[0] == '-') return 0;
  if (e->mesh) {
    fprintf(stderr, "deform %s: one mesh at a time ('%s' and '%s')\n", e->cmd, e->mesh, a);
    return -1;
  }
  e->mesh = a;
  return 1;
}

/* Reads the mesh and the handles (exit status on failure, message printed). */
static int edit_load(const edit_args *e, df_context *ctx, df_mesh *m, df_handles *h) {
  df_status st;
  if ((st = df_mesh_read(ctx, e->mesh, DF_MESH_TRIANGULATE, m, NULL)) || (st = df_handles_read(ctx, e->handles, m, h))) {
    fprintf(stderr, "deform %s: %s: %s\n", e->cmd, df_status_string(st), df_last_error(ctx));
    return cli_exit_code(st);
  }
  return 0;
}

static int edit_check_paths(const edit_args *e, void (*usage)(FILE *)) {
  if (e->mesh && e->handles && e->out) {
    char who[64];
    snprintf(who, sizeof who, "deform %s", e->cmd);
    return cli_check_out(who, e->out, 0);
  }
  if (e->mesh) fprintf(stderr, "deform %s: %s is required\n", e->cmd, !e->handles ? "--handles FILE" : "--out OUT");
  usage(stderr);
  return 2;
}

/* Writes MESH's faces with the new positions to --out. */
static int edit_write(const edit_args *e, df_context *ctx, df_mesh *m, const float *positions) {
  memcpy(m->positions, positions, sizeof(float) * 3 * m->vertex_count);
  free(m->normals); /* the rest normals no longer fit */
  m->normals = NULL;
  df_status st = df_mesh_write(ctx, e->out, m, 0);
  if (st) fprintf(stderr, "deform %s: %s: %s\n", e->cmd, df_status_string(st), df_last_error(ctx));
  return st ? cli_exit_code(st) : 0;
}

static int edit_fail(const edit_args *e, df_context *ctx, df_status st) {
  fprintf(stderr, "deform %s: %s: %s\n", e->cmd, df_status_string(st), df_last_error(ctx));
  return cli_exit_code(st);
}

/* One edit: fills res (vertex_count x 3) and, on success, a summary line. */
typedef df_status (*edit_solver)(const edit_args *e, df_context *ctx, const df_mesh *m, const df_handles *h,
                                 const void *opts, float *res, char *summary, size_t cap);

/* Context, mesh and handles, the solver, the result file, the summary. */
static int edit_main(const edit_args *e, edit_solver solve, const void *opts) {
  df_context *ctx;
  char who[64];
  snprintf(who, sizeof who, "deform %s", e->cmd);
  int crc = cli_context(who, &e->common, &ctx);
  if (crc) return crc;
  df_status st = DF_OK;
  df_mesh m = {0};
  df_handles h = {0};
  float *res = NULL;
  char summary[1024] = "";
  int rc = edit_load(e, ctx, &m, &h);
  if (rc) goto done;
  res = malloc(sizeof(float) * 3 * (m.vertex_count ? m.vertex_count : 1));
  if (!res) {
    fprintf(stderr, "deform %s: out of memory\n", e->cmd);
    rc = 1;
    goto done;
  }
  if ((st = solve(e, ctx, &m, &h, opts, res, summary, sizeof summary))) {
    rc = edit_fail(e, ctx, st);
    goto done;
  }
  if ((rc = edit_write(e, ctx, &m, res))) goto done;
  if (!e->common.quiet) printf("%s: %s; wrote %s\n", e->mesh, summary, e->out);
done:
  free(res);
  df_handles_free(&h);
  df_mesh_free(&m);
  df_context_destroy(ctx);
  return rc;
}

static df_status arap_solver(const edit_args *e, df_context *ctx, const df_mesh *m, const df_handles *h,
                             const void *opts, float *res, char *summary, size_t cap) {
  const df_arap_options *o = opts;
  df_arap *a;
  df_status st = df_arap_create(ctx, &(df_arap_desc){.mesh = m, .handles = h->vertices, .handle_count = h->count, .options = *(o)}, &a);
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
  if (!(st = df_arap_run(a, h->targets, res, &rep))) {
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

static df_status lapedit_solver(const edit_args *e, df_context *ctx, const df_mesh *m, const df_handles *h,
                                const void *opts, float *res, char *summary, size_t cap) {
  (void)e;
  const df_lapedit_options *o = opts;
  df_lapedit *le;
  df_status st = df_lapedit_create(ctx, &(df_lapedit_desc){.mesh = m, .handles = h->vertices, .handle_count = h->count, .options = *(o)}, &le);
  if (st) return st;
  df_lapedit_report rep;
  if (!(st = df_lapedit_run(le, h->targets, res, &rep)))
    snprintf(summary, cap, "%s %s editing, %s handles; %zu unknowns, %d CG iterations (residual %.2g), %.1f ms",
             o->laplacian == DF_LAPLACIAN_COTAN ? "cotan" : "uniform",
             o->mode == DF_LAPEDIT_ROTATION_INVARIANT ? "rotation-invariant" : "naive",
             o->soft_weight > 0 ? "soft" : "hard", rep.unknowns, rep.cg_iterations, rep.residual, rep.solve_ms);
  df_lapedit_destroy(le);
  return st;
}

int cli_arap(int argc, char **argv) {
  edit_args e = {.cmd = "arap"};
  df_arap_options o = {0};
  for (int i = 1; i < argc; ++i) {
    int r = edit_parse(argc, argv, &i, &e);
    if (r < 0) return 2;
    if (r > 0) continue;
    const char *a = argv[i];
    int more = i + 1 < argc;
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      arap_usage(stdout);
      return 0;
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
    } else if (!strcmp(a, "--cg-iters") && more) {
      if (parse_int(argv[++i], 1, 1000000, &o.cg_max_iterations)) {
        fprintf(stderr, "deform arap: --cg-iters '%s': expected a whole number >= 1\n", argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--cg-reduction") && more) {
      if (parse_pos(argv[++i], &o.cg_reduction) || o.cg_reduction >= 1) {
        fprintf(stderr, "deform arap: --cg-reduction '%s': expected a number in (0, 1)\n", argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--energy") && more) {
      const char *en = argv[++i];
      if (!strcmp(en, "spokes")) o.energy = DF_ARAP_SPOKES;
      else if (!strcmp(en, "rims")) o.energy = DF_ARAP_SPOKES_AND_RIMS;
      else {
        fprintf(stderr, "deform arap: --energy '%s': expected spokes or rims\n", en);
        return 2;
      }
    } else {
      fprintf(stderr, "deform arap: unknown option or missing value '%s'\n", a);
      arap_usage(stderr);
      return 2;
    }
  }
  if (edit_check_paths(&e, arap_usage)) return 2;
  if (o.iterations && o.energy_tolerance) {
    fprintf(stderr, "deform arap: --iters and --tol exclude each other\n");
    return 2;
  }
  if (!e.common.quiet) o.progress = arap_progress;
  return edit_main(&e, arap_solver, &o);
}

static void laplacian_usage(FILE *f) {
  fprintf(f,
          "usage: deform laplacian MESH --handles FILE [--rotation-invariant] [--cotan] [--soft W]\n"
          "                        [--cg-tol E] --out OUT [common options]\n"
          "Laplacian surface editing (Sorkine et al. 2004): the handles of FILE move and the surface\n"
          "keeps its differential coordinates in the least-squares sense.\n"
          "  --rotation-invariant  transform each vertex's coordinates by the similarity fitted to\n"
          "                        its new one-ring (linearised rotation): details follow rotations\n"
          "  --cotan               cotangent instead of uniform weights\n"
          "  --soft W              soft handles (penalty rows of weight W) instead of hard ones\n"
          "  --cg-tol E            relative residual of the normal equations (default 1e-5)\n"
          "  --out OUT             result mesh (.obj .off .ply .stl)\n"
          "The handles file is the one of 'deform arap' (docs/cli.md).\n");
}

int cli_laplacian(int argc, char **argv) {
  edit_args e = {.cmd = "laplacian"};
  df_lapedit_options o = {0};
  for (int i = 1; i < argc; ++i) {
    int r = edit_parse(argc, argv, &i, &e);
    if (r < 0) return 2;
    if (r > 0) continue;
    const char *a = argv[i];
    int more = i + 1 < argc;
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      laplacian_usage(stdout);
      return 0;
    } else if (!strcmp(a, "--rotation-invariant")) {
      o.mode = DF_LAPEDIT_ROTATION_INVARIANT;
    } else if (!strcmp(a, "--cotan")) {
      o.laplacian = DF_LAPLACIAN_COTAN;
    } else if (!strcmp(a, "--soft") && more) {
      if (parse_pos(argv[++i], &o.soft_weight)) {
        fprintf(stderr, "deform laplacian: --soft '%s': expected a positive number\n", argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--cg-tol") && more) {
      if (parse_pos(argv[++i], &o.cg_tolerance)) {
        fprintf(stderr, "deform laplacian: --cg-tol '%s': expected a positive number\n", argv[i]);
        return 2;
      }
    } else {
      fprintf(stderr, "deform laplacian: unknown option or missing value '%s'\n", a);
      laplacian_usage(stderr);
      return 2;
    }
  }
  if (edit_check_paths(&e, laplacian_usage)) return 2;
  return edit_main(&e, lapedit_solver, &o);
}

static void interpolate_usage(FILE *f) {
  fprintf(f,
          "usage: deform interpolate A B --t T --out OUT [common options]\n"
          "As-rigid-as-possible shape interpolation (Alexa et al. 2000) between two poses with the\n"
          "same elements: triangle meshes in the z = 0 plane (.obj .off .ply .stl) or tetrahedral\n"
          "meshes (.tet, docs/cli.md). T = 0 gives A, T = 1 gives B; outside [0, 1] extrapolates.\n"
          "OUT has A's format (a mesh file for triangles, .tet for tetrahedra).\n");
}

static int has_ext(const char *p, const char *ext) {
  size_t n = strlen(p), k = strlen(ext);
  return n >= k && !strcmp(p + n - k, ext);
}

int cli_interpolate(int argc, char **argv) {
  cli_common common = {0};
  const char *pa = NULL, *pb = NULL, *out = NULL;
  double t = NAN;
  for (int i = 1; i < argc; ++i) {
    int r = cli_parse_common(argc, argv, &i, &common);
    if (r < 0) return 2;
    if (r > 0) continue;
    const char *a = argv[i];
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      interpolate_usage(stdout);
      return 0;
    } else if (!strcmp(a, "--t") && i + 1 < argc) {
      char *end;
      t = strtod(argv[++i], &end);
      if (end == argv[i] || *end || !isfinite(t)) {
        fprintf(stderr, "deform interpolate: --t '%s': expected a number\n", argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--out") && i + 1 < argc) {
      out = argv[++i];
    } else if (a[0] == '-') {
      fprintf(stderr, "deform interpolate: unknown option or missing value '%s'\n", a);
      interpolate_usage(stderr);
      return 2;
    } else if (!pa) {
      pa = a;
    } else if (!pb) {
      pb = a;
    } else {
      fprintf(stderr, "deform interpolate: two shapes ('%s', '%s', then '%s')\n", pa, pb, a);
      return 2;
    }
  }
  if (!pa || !pb || !out || isnan(t)) {
    if (pb) fprintf(stderr, "deform interpolate: %s is required\n", isnan(t) ? "--t T" : "--out OUT");
    interpolate_usage(stderr);
    return 2;
  }
  const int tets = has_ext(pa, ".tet");
  if (tets != has_ext(pb, ".tet") || tets != has_ext(out, ".tet")) {
    fprintf(stderr, "deform interpolate: A, B and OUT must all be .tet files or all be mesh files\n");
    return 2;
  }
  df_context *ctx;
  int crc = cli_context("deform interpolate", &common, &ctx);
  if (crc) return crc;
  df_status st = DF_OK;
  int rc = 0;
  df_mesh ma = {0}, mb = {0};
  df_tetmesh ta = {0}, tb = {0};
  df_interp *ip = NULL;
  float *x = NULL;
  df_interp_report rep;
  size_t n;
  if (tets) {
    if ((st = df_tetmesh_read(ctx, pa, &ta)) || (st = df_tetmesh_read(ctx, pb, &tb))) goto fail;
    if (ta.vertex_count != tb.vertex_count || ta.tet_count != tb.tet_count ||
        memcmp(ta.tets, tb.tets, sizeof(uint32_t) * 4 * ta.tet_count)) {
      fprintf(stderr, "deform interpolate: %s and %s do not have the same tetrahedra (%zu / %zu vertices, %zu / %zu tets)\n",
              pa, pb, ta.vertex_count, tb.vertex_count, ta.tet_count, tb.tet_count);
      rc = 1;
      goto done;
    }
    n = ta.vertex_count;
    if ((st = df_interp_create(ctx, &(df_interp_desc){.tets = &ta, .target = tb.positions}, &ip))) goto fail;
  } else {
    if ((st = df_mesh_read(ctx, pa, DF_MESH_TRIANGULATE, &ma, NULL)) || (st = df_mesh_read(ctx, pb, DF_MESH_TRIANGULATE, &mb, NULL)))
      goto fail;
    if (ma.vertex_count != mb.vertex_count || ma.face_count != mb.face_count ||
        memcmp(ma.face_indices, mb.face_indices, sizeof(uint32_t) * 3 * ma.face_count)) {
      fprintf(stderr, "deform interpolate: %s and %s do not have the same triangles (%zu / %zu vertices, %zu / %zu faces)\n",
              pa, pb, ma.vertex_count, mb.vertex_count, ma.face_count, mb.face_count);
      rc = 1;
      goto done;
    }
    n = ma.vertex_count;
    if ((st = df_interp_create(ctx, &(df_interp_desc){.triangles = &ma, .target = mb.positions}, &ip))) goto fail;
  }
  x = malloc(sizeof(float) * 3 * (n ? n : 1));
  if (!x) {
    fprintf(stderr, "deform interpolate: out of memory\n");
    rc = 1;
    goto done;
  }
  if ((st = df_interp_run(ip, t, x, &rep))) goto fail;
  if (tets) {
    memcpy(ta.positions, x, sizeof(float) * 3 * n);
    st = df_tetmesh_write(ctx, out, &ta);
  } else {
    memcpy(ma.positions, x, sizeof(float) * 3 * n);
    free(ma.normals);
    ma.normals = NULL;
    st = df_mesh_write(ctx, out, &ma, 0);
  }
  if (st) goto fail;
  if (!common.quiet)
    printf("%s -> %s at t = %g: %zu vertices, %s, %d CG iterations (residual %.2g), %.1f ms; wrote %s\n", pa, pb, t, n,
           tets ? "tetrahedra" : "triangles (2D)", rep.cg_iterations, rep.residual, rep.solve_ms, out);
  goto done;
fail:
  fprintf(stderr, "deform interpolate: %s: %s\n", df_status_string(st), df_last_error(ctx));
  rc = cli_exit_code(st);
done:
  free(x);
  df_interp_destroy(ip);
  df_mesh_free(&ma), df_mesh_free(&mb);
  df_tetmesh_free(&ta), df_tetmesh_free(&tb);
  df_context_destroy(ctx);
  return rc;
}
