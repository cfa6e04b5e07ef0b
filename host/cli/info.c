/* deform info FILE: what a mesh file holds and what would trouble a solver. */
#include "cli.h"

#include <stdio.h>
#include <string.h>

static void info_usage(FILE *f) {
  fprintf(f, "usage: deform info [--weld] MESH.{obj,off,ply,stl}\n"
             "Prints vertices, faces (triangles / polygons), whether normals are present, edges, and\n"
             "a topology report: boundary edges, non-manifold edges and vertices, isolated vertices\n"
             "and degenerate faces, each with its first index. --weld merges bit-identical\n"
             "positions first (STL stores every triangle's corners separately).\n");
}

int cli_info(int argc, char **argv) {
  const char *path = NULL;
  uint32_t flags = 0;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
      info_usage(stdout);
      return 0;
    } else if (!strcmp(argv[i], "--weld")) {
      flags |= DF_MESH_WELD;
    } else if (argv[i][0] == '-') {
      fprintf(stderr, "deform info: unknown option '%s'\n", argv[i]);
      return 2;
    } else if (!path) {
      path = argv[i];
    } else {
      fprintf(stderr, "deform info: one file at a time ('%s' and '%s')\n", path, argv[i]);
      return 2;
    }
  }
  if (!path) {
    info_usage(stderr);
    return 2;
  }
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
