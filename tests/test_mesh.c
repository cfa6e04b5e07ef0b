/* In-memory mesh operations and topology (host/mesh.c, host/topology.c). */
#include "test_util.h"
#include "support/fixtures.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Builds a df_mesh (malloc'ed copies) from literal arrays. */
static df_mesh make_mesh(const float *pos, size_t nv, const uint32_t *sizes, const uint32_t *idx, size_t nf) {
  df_mesh m = {0};
  m.vertex_count = nv;
  m.face_count = nf;
  m.positions = malloc(sizeof(float) * 3 * nv);
  memcpy(m.positions, pos, sizeof(float) * 3 * nv);
  m.face_offsets = malloc(sizeof(uint32_t) * (nf + 1));
  m.face_offsets[0] = 0;
  for (size_t f = 0; f < nf; ++f) m.face_offsets[f + 1] = m.face_offsets[f] + sizes[f];
  m.face_indices = malloc(sizeof(uint32_t) * (m.face_offsets[nf] ? m.face_offsets[nf] : 1));
  memcpy(m.face_indices, idx, sizeof(uint32_t) * m.face_offsets[nf]);
  return m;
}

/* A closed cube of 6 quads. */
static const float cube_pos[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
static const uint32_t cube_sizes[] = {4, 4, 4, 4, 4, 4};
static const uint32_t cube_idx[] = {0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6, 3, 0, 4, 7};

static void test_cube_topology(void **state) {
  (void)state;
  df_mesh m = make_mesh(cube_pos, 8, cube_sizes, cube_idx, 6);
  df_topology t;
  assert_int_equal(df_mesh_topology(NULL, &m, &t), DF_OK);
  assert_int_equal(t.edge_count, 12);
  assert_int_equal(t.boundary_edges, 0);
  assert_int_equal(t.nonmanifold_edges, 0);
  assert_int_equal(t.nonmanifold_vertices, 0);
  assert_int_equal(t.isolated_vertices, 0);
  assert_int_equal(t.degenerate_faces, 0);
  for (int v = 0; v < 8; ++v) {
    assert_int_equal(t.ring_offsets[v + 1] - t.ring_offsets[v], 3); /* every cube corner has 3 neighbours */
    assert_int_equal(t.boundary[v], 0);
    for (uint32_t k = t.ring_offsets[v] + 1; k < t.ring_offsets[v + 1]; ++k) assert_true(t.ring[k - 1] < t.ring[k]);
  }
  /* vertex 0's neighbours: 1, 3, 4 */
  assert_int_equal(t.ring[t.ring_offsets[0]], 1);
  assert_int_equal(t.ring[t.ring_offsets[0] + 1], 3);
  assert_int_equal(t.ring[t.ring_offsets[0] + 2], 4);
  for (size_t e = 0; e < t.edge_count; ++e) assert_true(t.edges[2 * e] < t.edges[2 * e + 1]);
  df_topology_free(&t);
  df_mesh_free(&m);
}

/* An open 3x3 grid of quads: the 12 border vertices are boundary, the 4 inner not. */
static void test_grid_boundary(void **state) {
  (void)state;
  float pos[16 * 3];
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) pos[3 * (4 * y + x)] = (float)x, pos[3 * (4 * y + x) + 1] = (float)y, pos[3 * (4 * y + x) + 2] = 0;
  uint32_t sizes[9], idx[36];
  for (int y = 0, f = 0; y < 3; ++y)
    for (int x = 0; x < 3; ++x, ++f) {
      sizes[f] = 4;
      uint32_t a = (uint32_t)(4 * y + x);
      idx[4 * f] = a, idx[4 * f + 1] = a + 1, idx[4 * f + 2] = a + 5, idx[4 * f + 3] = a + 4;
    }
  df_mesh m = make_mesh(pos, 16, sizes, idx, 9);
  df_topology t;
  assert_int_equal(df_mesh_topology(NULL, &m, &t), DF_OK);
  assert_int_equal(t.edge_count, 24);
  assert_int_equal(t.boundary_edges, 12);
  int inner[16] = {0};
  inner[5] = inner[6] = inner[9] = inner[10] = 1;
  for (int v = 0; v < 16; ++v) assert_int_equal(t.boundary[v], !inner[v]);
  assert_int_equal(t.nonmanifold_vertices, 0);
  df_topology_free(&t);
  df_mesh_free(&m);
}

/* Three triangles on one edge; a bow-tie (two triangles touching at a
 * vertex); an isolated vertex; a degenerate (repeated index) and a
 * zero-area (collinear) face: each reported with its first index. */
static void test_defects_reported(void **state) {
  (void)state;
  const float pos[] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1,   /* 0..4: fin of three triangles on edge 0-1 */
                       5, 0, 0, 6, 1, 0, 6, -1, 0, 4, 1, 0, 4, -1, 0, /* 5..9: bow-tie at vertex 5 */
                       9, 9, 9,                                       /* 10: isolated */
                       0, 0, 5, 1, 0, 5, 2, 0, 5};                    /* 11..13: collinear */
  const uint32_t sizes[] = {3, 3, 3, 3, 3, 3, 3};
  const uint32_t idx[] = {0, 1, 2, 1, 0, 3, 0, 1, 4, 5, 6, 7, 5, 8, 9, 11, 12, 11, 11, 12, 13};
  df_mesh m = make_mesh(pos, 14, sizes, idx, 7);
  df_topology t;
  assert_int_equal(df_mesh_topology(NULL, &m, &t), DF_OK);
  assert_int_equal(t.nonmanifold_edges, 1);
  assert_int_equal(t.edges[2 * t.first_nonmanifold_edge], 0);
  assert_int_equal(t.edges[2 * t.first_nonmanifold_edge + 1], 1);
  assert_int_equal(t.nonmanifold_vertices, 1);
  assert_int_equal(t.first_nonmanifold_vertex, 5);
  assert_int_equal(t.isolated_vertices, 1);
  assert_int_equal(t.first_isolated_vertex, 10);
  assert_int_equal(t.degenerate_faces, 2);
  assert_int_equal(t.first_degenerate_face, 5);
  df_topology_free(&t);
  df_mesh_free(&m);
}

static void test_topology_bad_input(void **state) {
  (void)state;
  const uint32_t sizes[] = {3};
  const uint32_t idx[] = {0, 1, 7};
  df_mesh m = make_mesh(cube_pos, 8, sizes, idx, 1);
  m.vertex_count = 3;
  df_topology t;
  assert_int_equal(df_mesh_topology(NULL, &m, &t), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(NULL), "df_mesh_topology: face 0: vertex index 7 is not below vertex_count 3"));
  assert_int_equal(df_mesh_topology(NULL, NULL, &t), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_mesh_triangulate(NULL, &m, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(NULL), "face 0: vertex index 7 is not below vertex_count 3"));
  assert_int_equal(df_mesh_weld(NULL, &m, NULL), DF_ERR_INVALID_ARGUMENT);
  m.vertex_count = 8;
  m.face_offsets[1] = 0; /* offsets going backwards are caught too */
  m.face_offsets[0] = 3;
  assert_int_equal(df_mesh_triangulate(NULL, &m, NULL), DF_ERR_INVALID_ARGUMENT);
  df_mesh_free(&m);
}

/* Fans: a quad and a pentagon become 2 + 3 triangles with the same corners. */
static void test_triangulate(void **state) {
  (void)state;
  const float pos[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 2, 0, 0, 3, 0, 0, 3, 1, 0, 2.5f, 2, 0, 2, 1, 0};
  const uint32_t sizes[] = {4, 5};
  const uint32_t idx[] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
  df_mesh m = make_mesh(pos, 9, sizes, idx, 2);
  size_t split = 99;
  assert_int_equal(df_mesh_triangulate(NULL, &m, &split), DF_OK);
  assert_int_equal(split, 2);
  assert_int_equal(m.face_count, 5);
  const uint32_t want[] = {0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7, 4, 7, 8};
  for (int i = 0; i < 15; ++i) assert_int_equal(m.face_indices[i], want[i]);
  for (int f = 0; f <= 5; ++f) assert_int_equal(m.face_offsets[f], 3 * f);
  assert_int_equal(df_mesh_triangulate(NULL, &m, &split), DF_OK); /* already triangles: no change */
  assert_int_equal(split, 0);
  df_mesh_free(&m);
}

/* Two triangles with their shared edge duplicated (as STL stores them) weld to 4 vertices. */
static void test_weld(void **state) {
  (void)state;
  const float pos[] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const uint32_t sizes[] = {3, 3};
  const uint32_t idx[] = {0, 1, 2, 3, 4, 5};
  df_mesh m = make_mesh(pos, 6, sizes, idx, 2);
  size_t removed = 0;
  assert_int_equal(df_mesh_weld(NULL, &m, &removed), DF_OK);
  assert_int_equal(removed, 2);
  assert_int_equal(m.vertex_count, 4);
  const uint32_t want[] = {0, 1, 2, 1, 3, 2};
  for (int i = 0; i < 6; ++i) assert_int_equal(m.face_indices[i], want[i]);
  assert_true(m.positions[9] == 1.0f && m.positions[10] == 1.0f); /* vertex 3 is the old 4 */
  df_topology t;
  assert_int_equal(df_mesh_topology(NULL, &m, &t), DF_OK);
  assert_int_equal(t.edge_count, 5); /* the shared edge is now one edge */
  assert_int_equal(t.boundary_edges, 4);
  df_topology_free(&t);
  df_mesh_free(&m);
}

/* The procedural cylinder: every vertex has 6 neighbours except on the
 * two boundary rings (4), which are exactly the boundary vertices. */
/* Normals from faces: a paraboloid z = (x^2 + y^2) / 2 sampled on a fine
 * grid against its analytic normal (-x, -y, 1) / |.|, interior vertices;
 * a vertex on no face gets zero. */
static void test_compute_normals(void **state) {
  (void)state;
  const uint32_t k = 41;
  df_mesh m = {0};
  m.vertex_count = (size_t)k * k + 1, m.face_count = 2 * (size_t)(k - 1) * (k - 1);
  m.positions = malloc(sizeof(float) * 3 * m.vertex_count);
  m.face_offsets = malloc(sizeof(uint32_t) * (m.face_count + 1));
  m.face_indices = malloc(sizeof(uint32_t) * 3 * m.face_count);
  for (uint32_t j = 0; j < k; ++j)
    for (uint32_t i = 0; i < k; ++i) {
      float x = -1 + 2.0f * i / (k - 1), y = -1 + 2.0f * j / (k - 1), *p = m.positions + 3 * (j * k + i);
      p[0] = x, p[1] = y, p[2] = 0.5f * (x * x + y * y);
    }
  float *iso = m.positions + 3 * (size_t)k * k;
  iso[0] = 5, iso[1] = 5, iso[2] = 5;
  size_t f = 0;
  for (uint32_t j = 0; j + 1 < k; ++j)
    for (uint32_t i = 0; i + 1 < k; ++i) {
      uint32_t a = j * k + i, b = a + 1, c = a + k, d = c + 1, t[6] = {a, b, d, a, d, c};
      memcpy(m.face_indices + 3 * f, t, sizeof t);
      f += 2;
    }
  for (size_t q = 0; q <= m.face_count; ++q) m.face_offsets[q] = (uint32_t)(3 * q);
  assert_int_equal(df_mesh_compute_normals(NULL, &m), DF_OK);
  double worst = 0;
  for (uint32_t j = 1; j + 1 < k; ++j)
    for (uint32_t i = 1; i + 1 < k; ++i) {
      const float *p = m.positions + 3 * (j * k + i), *n = m.normals + 3 * (j * k + i);
      double l = sqrt(p[0] * p[0] + p[1] * p[1] + 1.0), e = 0;
      double want[3] = {-p[0] / l, -p[1] / l, 1 / l};
      for (int c = 0; c < 3; ++c) e += (n[c] - want[c]) * (n[c] - want[c]);
      worst = tu_max(worst, sqrt(e));
    }
  printf("paraboloid normals: max error %.2e (grid step %.3f)\n", worst, 2.0 / (k - 1));
  assert_true(worst < 1e-5); /* seen 5e-7: on this symmetric grid the fan sums cancel the curvature terms */
  for (int c = 0; c < 3; ++c) assert_true(m.normals[3 * (size_t)k * k + (size_t)c] == 0);
  m.positions[0] = NAN;
  assert_int_equal(df_mesh_compute_normals(NULL, &m), DF_ERR_NON_FINITE);
  df_mesh_free(&m);
}

static void test_cylinder_topology(void **state) {
  (void)state;
  df_cylinder c;
  assert_int_equal(df_cylinder_create(9, 12, 1.0f, 2.0f, 1, 0.0f, &c), DF_OK);
  df_mesh m = {0};
  m.vertex_count = c.vertex_count;
  m.face_count = c.triangle_count;
  m.positions = c.positions;
  m.face_indices = c.triangles;
  m.face_offsets = malloc(sizeof(uint32_t) * (c.triangle_count + 1));
  for (size_t f = 0; f <= c.triangle_count; ++f) m.face_offsets[f] = (uint32_t)(3 * f);
  df_topology t;
  assert_int_equal(df_mesh_topology(NULL, &m, &t), DF_OK);
  for (size_t v = 0; v < c.vertex_count; ++v) {
    int ring = (int)(v / 12), edge_ring = ring == 0 || ring == 8;
    assert_int_equal(t.boundary[v], edge_ring);
    assert_int_equal(t.ring_offsets[v + 1] - t.ring_offsets[v], edge_ring ? 4 : 6);
  }
  assert_int_equal(t.nonmanifold_vertices + t.nonmanifold_edges + t.isolated_vertices + t.degenerate_faces, 0);
  df_topology_free(&t);
  free(m.face_offsets);
  df_cylinder_free(&c);
}

int main(void) {
  tu_seed_init();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cube_topology),     cmocka_unit_test(test_grid_boundary),
      cmocka_unit_test(test_defects_reported),  cmocka_unit_test(test_topology_bad_input),
      cmocka_unit_test(test_triangulate),       cmocka_unit_test(test_weld),
      cmocka_unit_test(test_compute_normals),
      cmocka_unit_test(test_cylinder_topology),
  };
  return TU_RUN_GROUP("mesh", tests, NULL, NULL);
}
