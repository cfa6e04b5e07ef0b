/* deform cage: cage-based deformation of a mesh by a rest cage and its
 * deformed copy (2D polygon or 3D closed triangle cage). */
#include "cli.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* A cage in the plane: one face, every z = 0. */
static int planar(const df_mesh *m) {
  if (m->face_count != 1) return 0;
  for (size_t i = 0; i < m->vertex_count; ++i)
    if (m->positions[3 * i + 2] != 0) return 0;
  return 1;
}

/* nc columns: the cage vertices, then for Green coordinates its faces. */
static int write_weights(df_context *ctx, const char *path, const df_cage *cg, size_t n, size_t nc, int green) {
  float *w = malloc(sizeof(float) * (n ? n : 1) * nc);
  if (!w) return fprintf(stderr, "deform cage: out of memory for the weights\n"), -1;
  if (df_cage_weights(cg, w, n * nc)) return fprintf(stderr, "deform cage: %s\n", df_last_error(ctx)), free(w), -1;
  df_output o;
  FILE *f = cli_output_open("deform cage", path, &o);
  if (!f) return free(w), -1;
  fprintf(f, "# cage coordinates: %zu points x %zu columns (%s)\n", n, nc,
          green ? "the cage vertices' phi, then the cage faces' psi" : "one per cage vertex");
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < nc; ++j) fprintf(f, "%.9g%c", w[i * nc + j], j + 1 < nc ? ' ' : '\n');
  free(w);
  return cli_output_commit("deform cage", &o);
}

int cli_cage(int argc, char **argv) {
  cli_common common = {0};
  const char *out = NULL, *cage_path = NULL, *deformed_path = NULL, *weights_out = NULL, *args[1];
  int coords = DF_CAGE_MEAN_VALUE;
  long max_inf = 0, grid = 0;
  static const char *const names[] = {"mvc", "barycentric", "wachspress", "dh", "green", "harmonic", NULL};
  const cli_opt opts[] = {
      {.name = "--cage",
       .arg = "CAGE",
       .kind = CLI_TEXT,
       .target = &cage_path,
       .help = "the rest cage: one polygon face in z = 0 (2D), or a closed, consistently\noriented triangle mesh (3D)"},
      {.name = "--deformed",
       .arg = "CAGE",
       .kind = CLI_TEXT,
       .target = &deformed_path,
       .help = "the deformed cage: the same vertices (count and order) and faces"},
      {.name = "--coords",
       .arg = "mvc|barycentric|wachspress|dh|green|harmonic",
       .kind = CLI_CHOICE,
       .target = &coords,
       .choices = names,
       .help = "mean value (any cage), barycentric (a triangle or tetrahedron), Wachspress or\ndiscrete harmonic (2D, "
               "convex)",
       .def = "mvc"},
      {.name = "--max-influences",
       .arg = "K",
       .kind = CLI_INT,
       .target = &max_inf,
       .help = "keep each vertex's K largest weights, renormalised (0: all; not for green)",
       .def = "0",
       .lo = 0,
       .hi = DF_CAGE_MAX_VERTICES},
      {.name = "--grid",
       .arg = "N",
       .kind = CLI_INT,
       .target = &grid,
       .help = "harmonic: grid cells along the cage's longest side (0: " CLI_STR(DF_CAGE_DEFAULT_GRID) ")",
       .def = "0",
       .lo = 0,
       .hi = DF_CAGE_MAX_GRID},
      {.name = "--weights-out",
       .arg = "FILE",
       .kind = CLI_TEXT,
       .target = &weights_out,
       .help = "also write the coordinates: a line per mesh vertex, a column per cage vertex"},
      {.name = "--out",
       .arg = "OUT",
       .kind = CLI_TEXT,
       .target = &out,
       .help = "the deformed mesh (.obj .off .ply .stl)"},
      {0}};
  const cli_spec spec = {
      .name = "cage",
      .synopsis = "MESH --cage CAGE --deformed CAGE2 --out OUT [options]",
      .about =
          "Cage-based deformation: each vertex of MESH is a fixed combination of the rest cage's vertices\n"
          "(its coordinates), re-applied to the deformed cage. The cage is 2D when it is one face in z = 0\n"
          "(MESH's z is kept), else 3D.\n",
      .opts = opts,
      .common = CLI_COMMON_ALL,
      .min_args = 1,
      .max_args = 1,
      .args = args,
      .arg_what = "mesh"};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  if (!out || !cage_path || !deformed_path) {
    fprintf(stderr, "deform cage: give --cage, --deformed and --out\n");
    cli_help(stderr, &spec);
    return 2;
  }
  if (cli_check_out("deform cage", out, 1)) return 2;
  df_context *ctx = NULL;
  int crc = cli_context("deform cage", &common, &ctx);
  if (crc) return crc;
  df_mesh m = {0}, rest = {0}, moved = {0}, res = {0};
  df_cage *cg = NULL;
  int rc = 1;
  df_gltf *gltf = NULL;
  df_status st = cli_read_mesh_keep(ctx, args[0], 0, &m, &gltf);
  if (!st && !gltf && cli_is_gltf(out)) st = df_mesh_triangulate(ctx, &m, NULL);
  if (!st) st = df_mesh_read(ctx, cage_path, 0, &rest, NULL);
  if (!st) st = df_mesh_read(ctx, deformed_path, 0, &moved, NULL);
  const int dim = !st && planar(&rest) ? 2 : 3;
  if (!st && dim == 3 && rest.face_count != 1) {
    int flat = 1;
    for (size_t i = 0; i < rest.vertex_count && flat; ++i) flat = rest.positions[3 * i + 2] == 0;
    if (flat) {
      fprintf(stderr, "deform cage: %s is flat (z = 0) with %zu faces: a 2D cage is one polygon face\n", cage_path,
              rest.face_count);
      goto done;
    }
  }
  if (!st && dim == 3) st = df_mesh_triangulate(ctx, &rest, NULL);
  if (!st && dim == 3) st = df_mesh_triangulate(ctx, &moved, NULL);
  if (!st && (moved.vertex_count != rest.vertex_count || moved.face_count != rest.face_count ||
              memcmp(moved.face_indices, rest.face_indices, sizeof(uint32_t) * rest.face_offsets[rest.face_count]))) {
    fprintf(stderr,
            "deform cage: %s and %s must have the same vertices and faces (%zu / %zu vertices, %zu / %zu faces)\n",
            cage_path, deformed_path, rest.vertex_count, moved.vertex_count, rest.face_count, moved.face_count);
    goto done;
  }
  if (!st) {
    const df_cage_desc d = {&rest,
                            dim,
                            (df_cage_coords)coords,
                            m.vertex_count,
                            DF_VIEW(m.positions, 3 * m.vertex_count),
                            (uint32_t)max_inf,
                            (uint32_t)grid};
    st = df_cage_create(ctx, &d, &cg);
  }
  if (!st) {
    res = m, res.normals = NULL;
    res.positions = malloc(12 * (m.vertex_count ? m.vertex_count : 1));
    if (!res.positions) {
      fprintf(stderr, "deform cage: out of memory\n");
      goto done;
    }
    st = df_cage_run(cg, &(df_cage_input){DF_VIEW(moved.positions, 3 * moved.vertex_count)},
                     &(df_cage_output){DF_VIEW_MUT(res.positions, 3 * m.vertex_count)});
  }
  /* the deformed mesh's normals: recomputed from its faces when MESH had normals */
  if (!st && m.normals) {
    res.normals = malloc(12 * (m.vertex_count ? m.vertex_count : 1));
    if (!res.normals) {
      fprintf(stderr, "deform cage: out of memory\n");
      goto done;
    }
    st = df_mesh_compute_normals(ctx, &res);
  }
  if (!st && weights_out &&
      write_weights(ctx, weights_out, cg, m.vertex_count,
                    rest.vertex_count + (coords == DF_CAGE_GREEN ? rest.face_count : 0), coords == DF_CAGE_GREEN))
    goto done;
  if (!st) st = cli_write_deformed(ctx, out, gltf, &res, "cage");
  if (!st) {
    df_cage_info info;
    df_cage_get_info(cg, &info);
    if (!common.quiet)
      printf("deform cage: %s: %zu vertices by a %dD cage of %zu vertices (%s), weights in [%.3g, %.3g], %.1f ms%s",
             out, m.vertex_count, dim, rest.vertex_count, names[coords], info.min_weight, info.max_weight,
             info.weights_ms, max_inf ? "" : "\n");
    if (!common.quiet && max_inf)
      printf("; the %ld largest kept, rest points reproduced to %.3g\n", max_inf, info.truncation_error);
    rc = 0;
  }
done:
  if (st) {
    fprintf(stderr, "deform cage: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
  }
  free(res.positions), free(res.normals);
  df_cage_destroy(cg);
  df_gltf_destroy(gltf);
  df_mesh_free(&m), df_mesh_free(&rest), df_mesh_free(&moved);
  df_context_destroy(ctx);
  return rc;
}
