/* Laplacians and mass matrices (host/laplacian.c): properties from the math. */
#include "test_util.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* A planar (z = 0) triangulated grid of (nx+1) x (ny+1) vertices on [0,nx]x[0,ny],
 * interior vertices jittered by up to `jitter`. */
static df_mesh grid(int nx, int ny, double jitter) {
  df_mesh m = {0};
  m.vertex_count = (size_t)(nx + 1) * (ny + 1);
  m.face_count = (size_t)2 * nx * ny;
  m.positions = malloc(sizeof(float) * 3 * m.vertex_count);
  m.face_offsets = malloc(sizeof(uint32_t) * (m.face_count + 1));
  m.face_indices = malloc(sizeof(uint32_t) * 3 * m.face_count);
  for (int y = 0; y <= ny; ++y)
    for (int x = 0; x <= nx; ++x) {
      size_t v = (size_t)y * (nx + 1) + x;
      int interior = x > 0 && x < nx && y > 0 && y < ny;
      m.positions[3 * v] = (float)(x + (interior ? tu_uniform(-jitter, jitter) : 0));
      m.positions[3 * v + 1] = (float)(y + (interior ? tu_uniform(-jitter, jitter) : 0));
      m.positions[3 * v + 2] = 0;
    }
  size_t f = 0;
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      uint32_t a = (uint32_t)(y * (nx + 1) + x), b = a + 1, c = a + (uint32_t)(nx + 1), d = c + 1;
      uint32_t t[6] = {a, b, d, a, d, c};
      memcpy(m.face_indices + 3 * f, t, sizeof t);
      f += 2;
    }
  for (size_t i = 0; i <= m.face_count; ++i) m.face_offsets[i] = (uint32_t)(3 * i);
  return m;
}

static double entry(const df_csr *L, uint32_t r, uint32_t c) {
  for (uint32_t i = L->row_offsets[r]; i < L->row_offsets[r + 1]; ++i)
    if (L->col_indices[i] == c) return L->values[i];
  return 0.0;
}

static void mul(const df_csr *L, const double *x, double *y) {
  for (size_t r = 0; r < L->rows; ++r) {
    double s = 0;
    for (uint32_t i = L->row_offsets[r]; i < L->row_offsets[r + 1]; ++i) s += L->values[i] * x[L->col_indices[i]];
    y[r] = s;
  }
}

/* Symmetric, rows sum to zero, columns ascending, x^T L x >= 0. */
static void check_basic(const df_csr *L) {
  for (size_t r = 0; r < L->rows; ++r) {
    double s = 0;
    for (uint32_t i = L->row_offsets[r]; i < L->row_offsets[r + 1]; ++i) {
      if (i > L->row_offsets[r]) assert_true(L->col_indices[i - 1] < L->col_indices[i]);
      assert_true(isfinite(L->values[i]));
      assert_true(fabs(L->values[i] - entry(L, L->col_indices[i], (uint32_t)r)) < 1e-12);
      s += L->values[i];
    }
    assert_true(fabs(s) < 1e-9);
  }
  double *x = malloc(sizeof(double) * L->rows), *y = malloc(sizeof(double) * L->rows);
  for (int it = 0; it < 20; ++it) {
    for (size_t i = 0; i < L->rows; ++i) x[i] = tu_uniform(-1, 1);
    mul(L, x, y);
    double q = 0;
    for (size_t i = 0; i < L->rows; ++i) q += x[i] * y[i];
    assert_true(q >= -1e-9);
  }
  free(x);
  free(y);
}

static void test_uniform(void **state) {
  (void)state;
  df_mesh m = grid(4, 3, 0.0);
  df_csr L;
  assert_int_equal(df_laplacian(NULL, &m, DF_LAPLACIAN_UNIFORM, &L, NULL), DF_OK);
  check_basic(&L);
  /* an interior vertex of this grid has 6 neighbours, a corner 2 or 3 */
  assert_true(entry(&L, 6, 6) == 6.0);
  assert_true(entry(&L, 0, 0) == 3.0); /* (0,0): neighbours (1,0), (0,1), (1,1) */
  assert_true(entry(&L, 0, 1) == -1.0);
  assert_true(entry(&L, 4, 4) == 2.0); /* (4,0): neighbours (3,0), (4,1) */
  df_csr_free(&L);
  df_mesh_free(&m);
}

/* Linear precision: on a planar mesh the cotan Laplacian of any linear
 * function vanishes at interior vertices, whatever the triangulation. */
static void test_cotan_linear_precision(void **state) {
  (void)state;
  /* Jitter 0.2 keeps every triangle positively oriented (a vertex moves at
   * most 0.2 sqrt 2 = 0.28, three of them change a height of 0.71 by at
   * most 0.57). With 0.3, seed 3725533942010 folded a triangle (signed
   * area -0.023), outside the property's premise, and the test failed. */
  df_mesh m = grid(7, 6, 0.2);
  df_csr L;
  df_laplacian_stats st;
  assert_int_equal(df_laplacian(NULL, &m, DF_LAPLACIAN_COTAN, &L, &st), DF_OK);
  assert_int_equal(st.clamped_cotangents, 0);
  check_basic(&L);
  double minarea = INFINITY;
  for (size_t t = 0; t < m.face_count; ++t) {
    const uint32_t *q = m.face_indices + 3 * t;
    const float *p0 = m.positions + 3 * q[0], *p1 = m.positions + 3 * q[1], *p2 = m.positions + 3 * q[2];
    double ar = 0.5 * ((p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0]));
    if (ar < minarea) minarea = ar;
  }
  assert_true(minarea > 0); /* the premise: a valid planar triangulation */
  double *f = malloc(sizeof(double) * m.vertex_count), *g = malloc(sizeof(double) * m.vertex_count);
  double a = tu_uniform(-2, 2), b = tu_uniform(-2, 2), c = tu_uniform(-2, 2);
  for (size_t v = 0; v < m.vertex_count; ++v) f[v] = a * m.positions[3 * v] + b * m.positions[3 * v + 1] + c;
  mul(&L, f, g);
  for (int y = 1; y < 6; ++y)
    for (int x = 1; x < 7; ++x) assert_true(fabs(g[y * 8 + x]) < 1e-5);
  free(f);
  free(g);
  df_csr_free(&L);
  df_mesh_free(&m);
}

/* Right isosceles triangles of the unjittered grid: cot 45 = 1, cot 90 = 0. */
static void test_cotan_known_weights(void **state) {
  (void)state;
  df_mesh m = grid(2, 2, 0.0);
  df_csr L;
  assert_int_equal(df_laplacian(NULL, &m, DF_LAPLACIAN_COTAN, &L, NULL), DF_OK);
  /* centre vertex 4: axis edges have cot 45 on both sides -> 1; diagonals (4,0),(4,8) cot 90 -> 0 */
  assert_true(fabs(entry(&L, 4, 1) + 1.0) < 1e-12);
  assert_true(fabs(entry(&L, 4, 3) + 1.0) < 1e-12);
  assert_true(fabs(entry(&L, 4, 0)) < 1e-12);
  assert_true(fabs(entry(&L, 4, 4) - 4.0) < 1e-12);
  df_csr_free(&L);
  df_mesh_free(&m);
}

/* Both mass matrices sum to the area; Voronoi-mixed equals the Voronoi
 * cell of an interior vertex on a regular grid (the unit square). */
static void test_mass(void **state) {
  (void)state;
  df_mesh m = grid(5, 4, 0.35);
  double area = 0;
  for (size_t f = 0; f < m.face_count; ++f) {
    const float *p = m.positions + 3 * (size_t)m.face_indices[3 * f], *q = m.positions + 3 * (size_t)m.face_indices[3 * f + 1],
                *r = m.positions + 3 * (size_t)m.face_indices[3 * f + 2];
    area += 0.5 * fabs(((double)q[0] - p[0]) * ((double)r[1] - p[1]) - ((double)q[1] - p[1]) * ((double)r[0] - p[0]));
  }
  double *mass = malloc(sizeof(double) * m.vertex_count);
  for (int k = 0; k < 2; ++k) {
    assert_int_equal(df_mass_matrix(NULL, &m, k ? DF_MASS_VORONOI_MIXED : DF_MASS_BARYCENTRIC, mass), DF_OK);
    double s = 0;
    for (size_t v = 0; v < m.vertex_count; ++v) {
      assert_true(mass[v] >= 0);
      s += mass[v];
    }
    assert_true(fabs(s - area) < 1e-9 * area + 1e-12);
  }
  df_mesh_free(&m);
  m = grid(2, 2, 0.0);
  assert_int_equal(df_mass_matrix(NULL, &m, DF_MASS_VORONOI_MIXED, mass), DF_OK);
  assert_true(fabs(mass[4] - 1.0) < 1e-12); /* the centre's Voronoi cell is the unit square around it */
  free(mass);
  df_mesh_free(&m);
}

/* A zero-area triangle and a sliver: finite weights, counted. */
static void test_degenerate_no_nan(void **state) {
  (void)state;
  const float pos[] = {0, 0, 0, 1, 0, 0, 2, 0, 0, 0, 1, 0, 1, 1e-7f, 0};
  const uint32_t idx[] = {0, 1, 2, 0, 1, 3, 0, 4, 1};
  const uint32_t off[] = {0, 3, 6, 9};
  df_mesh m = {5, 3, (float *)pos, NULL, (uint32_t *)off, (uint32_t *)idx};
  df_csr L;
  df_laplacian_stats st;
  assert_int_equal(df_laplacian(NULL, &m, DF_LAPLACIAN_COTAN, &L, &st), DF_OK);
  assert_true(st.degenerate_triangles >= 1);
  assert_true(st.clamped_cotangents >= 1);
  for (size_t i = 0; i < L.row_offsets[L.rows]; ++i) {
    assert_true(isfinite(L.values[i]));
    assert_true(fabs(L.values[i]) <= 4 * DF_COT_MAX);
  }
  df_csr_free(&L);
  double mass[5];
  assert_int_equal(df_mass_matrix(NULL, &m, DF_MASS_VORONOI_MIXED, mass), DF_OK);
  for (int v = 0; v < 5; ++v) assert_true(isfinite(mass[v]) && mass[v] >= 0);
}

static void test_bad_input(void **state) {
  (void)state;
  const float pos[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const uint32_t quad[] = {0, 1, 2, 3}, qoff[] = {0, 4};
  df_mesh m = {4, 1, (float *)pos, NULL, (uint32_t *)qoff, (uint32_t *)quad};
  df_csr L;
  double mass[4];
  assert_int_equal(df_laplacian(NULL, &m, DF_LAPLACIAN_COTAN, &L, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(NULL), "face 0 is not a triangle"));
  assert_int_equal(df_mass_matrix(NULL, &m, DF_MASS_BARYCENTRIC, mass), DF_ERR_INVALID_ARGUMENT);
  const uint32_t tri[] = {0, 1, 9}, toff[] = {0, 3};
  df_mesh t = {4, 1, (float *)pos, NULL, (uint32_t *)toff, (uint32_t *)tri};
  assert_int_equal(df_laplacian(NULL, &t, DF_LAPLACIAN_UNIFORM, &L, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(NULL), "vertex index 9 is not below vertex_count 4"));
  float bad[12];
  memcpy(bad, pos, sizeof bad);
  bad[7] = NAN;
  const uint32_t ok[] = {0, 1, 2};
  df_mesh nan_mesh = {4, 1, bad, NULL, (uint32_t *)toff, (uint32_t *)ok};
  assert_int_equal(df_laplacian(NULL, &nan_mesh, DF_LAPLACIAN_COTAN, &L, NULL), DF_ERR_NON_FINITE);
  assert_int_equal(df_laplacian(NULL, &nan_mesh, (df_laplacian_kind)5, &L, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_laplacian(NULL, NULL, DF_LAPLACIAN_COTAN, &L, NULL), DF_ERR_INVALID_ARGUMENT);
}

/* The tets' cotan Laplacian: symmetric, rows summing to 0, exact on linear
 * functions at interior vertices, x^T L x the Dirichlet energy |a|^2 V of
 * a linear x = a . p, and PSD; the mass sums to the volume. On a jittered
 * box, so the tets are irregular; and a sliver stays finite. */
static void test_tet_laplacian(void **state) {
  (void)state;
  df_tetmesh t;
  assert_int_equal(df_tetmesh_box(4, 3, 3, 0.5f, &t), DF_OK);
  const size_t n = t.vertex_count;
  uint8_t *interior = calloc(n, 1);
  for (size_t v = 0; v < n; ++v) {
    float *p = t.positions + 3 * v;
    const int in = p[0] > 0 && p[0] < 2.0f - 1e-6f && p[1] > 0 && p[1] < 1.5f - 1e-6f && p[2] > 0 && p[2] < 1.5f - 1e-6f;
    interior[v] = (uint8_t)in;
    for (int c = 0; c < 3 && in; ++c) p[c] += (float)tu_uniform(-0.08, 0.08);
  }
  df_csr L;
  size_t bad = 1;
  assert_int_equal(df_tetmesh_laplacian(NULL, &t, &L, &bad), DF_OK);
  assert_int_equal(bad, 0);
  double *mass = malloc(sizeof(double) * n), vol = 0;
  assert_int_equal(df_tetmesh_mass(NULL, &t, mass), DF_OK);
  for (size_t v = 0; v < n; ++v) vol += mass[v];
  assert_true(fabs(vol - 2.0 * 1.5 * 1.5) < 1e-5); /* the jitter moves interior vertices only */
  const double a[3] = {0.3, -1.1, 0.7};
  double energy = 0, worst = 0, asym = 0;
  for (size_t i = 0; i < n; ++i) {
    double row = 0, lx = 0, sum = 0;
    for (uint32_t p = L.row_offsets[i]; p < L.row_offsets[i + 1]; ++p) {
      const uint32_t j = L.col_indices[p];
      const double xj = a[0] * t.positions[3 * j] + a[1] * t.positions[3 * j + 1] + a[2] * t.positions[3 * j + 2];
      lx += L.values[p] * xj, sum += L.values[p];
      for (uint32_t q = L.row_offsets[j]; q < L.row_offsets[j + 1]; ++q)
        if (L.col_indices[q] == i) asym = fmax(asym, fabs(L.values[q] - L.values[p]));
      row = fmax(row, fabs(L.values[p]));
    }
    const double xi = a[0] * t.positions[3 * i] + a[1] * t.positions[3 * i + 1] + a[2] * t.positions[3 * i + 2];
    energy += xi * lx;
    if (interior[i]) worst = fmax(worst, fabs(lx) / row);
    assert_true(fabs(sum) < 1e-12 * (1 + row));
  }
  assert_true(asym < 1e-12);
  if (!(worst < 1e-10)) fail_msg("L x = %.3g at an interior vertex for linear x", worst);
  const double want = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) * vol;
  if (!(fabs(energy - want) < 1e-9 * want)) fail_msg("Dirichlet energy %.12g, want %.12g", energy, want);
  for (int trial = 0; trial < 5; ++trial) { /* PSD */
    double e = 0;
    double *x = malloc(sizeof(double) * n);
    for (size_t i = 0; i < n; ++i) x[i] = tu_uniform(-1, 1);
    for (size_t i = 0; i < n; ++i)
      for (uint32_t p = L.row_offsets[i]; p < L.row_offsets[i + 1]; ++p) e += x[i] * L.values[p] * x[L.col_indices[p]];
    assert_true(e > 0);
    free(x);
  }
  df_csr_free(&L);
  /* a sliver: four almost coplanar points */
  const float sp[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0.5f, 0.5f, 1e-9f};
  const uint32_t st4[4] = {0, 1, 2, 3};
  df_tetmesh sl = {4, 1, (float *)sp, (uint32_t *)st4};
  assert_int_equal(df_tetmesh_laplacian(NULL, &sl, &L, &bad), DF_OK);
  assert_true(bad > 0);
  for (uint32_t p = 0; p < L.row_offsets[4]; ++p) assert_true(isfinite(L.values[p]));
  df_csr_free(&L);
  const uint32_t oob[4] = {0, 1, 2, 4};
  df_tetmesh bt = {4, 1, (float *)sp, (uint32_t *)oob};
  assert_int_equal(df_tetmesh_laplacian(NULL, &bt, &L, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(NULL), "tet 0: vertex index 4 is not below vertex_count 4"));
  free(mass), free(interior);
  df_tetmesh_free(&t);
}

int main(void) {
  tu_seed_init();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_uniform),     cmocka_unit_test(test_cotan_linear_precision),
      cmocka_unit_test(test_cotan_known_weights), cmocka_unit_test(test_mass),
      cmocka_unit_test(test_degenerate_no_nan),   cmocka_unit_test(test_bad_input),
      cmocka_unit_test(test_tet_laplacian),
  };
  return TU_RUN_GROUP("laplacian", tests, NULL, NULL);
}
