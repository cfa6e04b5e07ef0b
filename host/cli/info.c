/* deform info FILE: what a mesh file holds and what would trouble a solver. */
#include "cli.h"

#include <stdio.h>
#include <string.h>
#include <strings.h>

int cli_info(int argc, char **argv) {
  cli_common common = {0};
  int weld = 0;
  const char *args[1];
  const cli_opt opts[] = {{.name = "--weld",
                           .kind = CLI_FLAG,
                           .target = &weld,
                           .help = "merge bit-identical positions first (STL stores every\n"
                                   "triangle's corners separately)"},
                          {0}};
  const cli_spec spec = {.name = "info",
                         .synopsis = "MESH.{obj,off,ply,stl} | FILE.{gltf,glb} [options]",
                         .about =
                             "Prints vertices, faces (triangles / polygons), whether normals are present, edges, and\n"
                             "a topology report: boundary edges, non-manifold edges and vertices, isolated vertices\n"
                             "and degenerate faces, each with its first index.\n"
                             "For glTF: scene, nodes, each drawn mesh primitive (vertices, triangles, skin, joints,\n"
                             "influences per vertex, morph targets and their names), animations with their time\n"
                             "ranges, and the loader's warnings.\n",
                         .opts = opts,
                         .common = CLI_COMMON_GLTF,
                         .min_args = 1,
                         .max_args = 1,
                         .args = args,
                         .arg_what = "file"};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  const char *path = args[0];
  const uint32_t flags = weld ? DF_MESH_WELD : 0;
  const char *dot = strrchr(path, '.');
  if (dot && (!strcasecmp(dot, ".gltf") || !strcasecmp(dot, ".glb"))) return cli_info_gltf(path);
  df_mesh m;
  df_mesh_read_stats stats;
  df_status st = df_mesh_read(NULL, path, flags, &m, &stats);
  if (st) {
    fprintf(stderr, "deform info: %s: %s\n", df_status_string(st), df_last_error(NULL));
    return cli_exit_code(st);
  }
  size_t tris = 0, maxk = 0;
  for (size_t f = 0; f < m.face_count; ++f) {
    size_t k = m.face_offsets[f + 1] - m.face_offsets[f];
    tris += k == 3;
    if (k > maxk) maxk = k;
  }
  df_topology t;
  if ((st = df_mesh_topology(NULL, &m, &t))) {
    fprintf(stderr, "deform info: %s: %s\n", df_status_string(st), df_last_error(NULL));
    df_mesh_free(&m);
    return cli_exit_code(st);
  }
  printf("%s\n", path);
  printf("  vertices            %zu%s\n", m.vertex_count, m.normals ? " (with normals)" : "");
  if (flags & DF_MESH_WELD) printf("  welded away         %zu\n", stats.welded_vertices);
  printf("  faces               %zu (%zu triangles, %zu polygons, largest %zu corners)\n", m.face_count, tris,
         m.face_count - tris, maxk);
  printf("  edges               %zu (%zu on a boundary)\n", t.edge_count, t.boundary_edges);
  struct {
    const char *what;
    size_t count, first;
  } rows[] = {{"non-manifold edges", t.nonmanifold_edges, t.first_nonmanifold_edge},
              {"non-manifold verts", t.nonmanifold_vertices, t.first_nonmanifold_vertex},
              {"isolated vertices", t.isolated_vertices, t.first_isolated_vertex},
              {"degenerate faces", t.degenerate_faces, t.first_degenerate_face}};
  int warnings = 0;
  for (int i = 0; i < 4; ++i) {
    if (rows[i].count == 0) {
      printf("  %-19s 0\n", rows[i].what);
      continue;
    }
    ++warnings;
    if (i == 0)
      printf("  %-19s %zu (first: edge %u-%u)\n", rows[i].what, rows[i].count, t.edges[2 * rows[i].first],
             t.edges[2 * rows[i].first + 1]);
    else
      printf("  %-19s %zu (first: %s %zu)\n", rows[i].what, rows[i].count, i == 3 ? "face" : "vertex", rows[i].first);
  }
  if (warnings) printf("  warning: %d kind(s) of defect above; solvers may refuse or mis-handle them\n", warnings);
  df_topology_free(&t);
  df_mesh_free(&m);
  return 0;
}

int cli_info_gltf(const char *path) {
  df_context_options o = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
  df_context *ctx;
  df_status st = df_context_create(&o, &ctx);
  if (st) {
    fprintf(stderr, "deform info: %s: %s\n", df_status_string(st), df_last_error(NULL));
    return cli_exit_code(st);
  }
  df_gltf *g;
  if ((st = cli_read_gltf(ctx, path, &g))) {
    fprintf(stderr, "deform info: %s: %s\n", df_status_string(st), df_last_error(ctx));
    df_context_destroy(ctx);
    return cli_exit_code(st);
  }
  df_gltf_info in;
  df_gltf_get_info(g, &in);
  printf("%s\n", path);
  printf("  scene        %d of %u; %u nodes, %u meshes, %u skins, %u materials\n", in.scene, in.scene_count,
         in.node_count, in.mesh_count, in.skin_count, in.material_count);
  printf("  draws        %zu (%zu vertices, %zu triangles)\n", in.draw_count, in.vertex_count, in.triangle_count);
  for (size_t k = 0; k < in.draw_count; ++k) {
    df_gltf_draw d;
    df_gltf_get_draw(g, k, &d);
    printf("    node %u '%s' mesh %u '%s' primitive %u: %zu vertices, %zu triangles", d.node, d.node_name, d.mesh,
           d.mesh_name, d.primitive, d.vertex_count, d.triangle_count);
    if (d.skin >= 0) printf(", skin %d (%u joints, %u influences per vertex)", d.skin, d.joint_count, d.influences);
    if (d.morph_targets) printf(", %u morph targets", d.morph_targets);
    printf("\n");
    if (d.morph_targets && d.primitive == 0 && *df_gltf_target_name(g, d.mesh, 0)) {
      printf("      targets:");
      for (uint32_t t = 0; t < d.morph_targets; ++t) printf(" %s", df_gltf_target_name(g, d.mesh, t));
      printf("\n");
    }
  }
  printf("  animations   %u\n", in.animation_count);
  for (uint32_t a = 0; a < in.animation_count; ++a) {
    df_gltf_animation_info ai;
    df_gltf_get_animation(g, a, &ai);
    printf("    %u '%s': %.3f .. %.3f s (%.3f s), %u channels\n", a, ai.name, ai.start, ai.end, ai.end - ai.start,
           ai.channels);
  }
  printf("  warnings     %zu\n", in.warning_count);
  for (size_t k = 0; k < in.warning_count; ++k) printf("    %s\n", df_gltf_warning(g, k));
  /* the checks `deform skin` runs beyond loading (the skin's weights and
     joints, the morph, the rest pose): a file skin refuses is not fine here */
  int bad = 0;
  if ((st = df_gltf_reset_pose(g)) || (st = df_gltf_pose(g, DF_SKIN_LBS))) {
    printf("  posing       refused: %s: %s\n", df_status_string(st), df_last_error(ctx));
    fprintf(stderr, "deform info: %s: %s: %s\n", path, df_status_string(st), df_last_error(ctx));
    bad = cli_exit_code(st);
  } else {
    printf("  posing       the rest pose skins and morphs cleanly\n");
  }
  df_gltf_destroy(g);
  df_context_destroy(ctx);
  if (bad) return bad;
  return 0;
}
