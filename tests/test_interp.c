/* ARAP shape interpolation: t = 0 / 1 reproduce the inputs; a rigid motion
 * is interpolated rigidly (half the angle at t = 1/2, areas / volumes kept),
 * unlike linear interpolation; tets stay positive through a twist; both
 * backends; the tet file format; bad input. */
#include "test_util.h"
#include "ref/xform.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* An nx x ny grid of unit squares in z = 0, two triangles each. */
static df_mesh grid(uint32_t nx, uint32_t ny) {
  df_mesh m = {0};
  m.vertex_count = (size_t)(nx + 1) * (ny + 1);
  m.face_count = (size_t)2 * nx * ny;
  m.positions = calloc(3 * m.vertex_count, sizeof(float));
  m.face_offsets = malloc(sizeof(uint32_t) * (m.face_count + 1));
  m.face_indices = malloc(sizeof(uint32_t) * 3 * m.face_count);
  for (uint32_t j = 0; j <= ny; ++j)
    for (uint32_t i = 0; i <= nx; ++i) m.positions[3 * (j * (nx + 1) + i)] = (float)i, m.positions[3 * (j * (nx + 1) + i) + 1] = (float)j;
  size_t f = 0;
  for (uint32_t j = 0; j < ny; ++j)
    for (uint32_t i = 0; i < nx; ++i) {
      uint32_t a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      uint32_t t[6] = {a, b, d, a, d, c};
      memcpy(m.face_indices + 3 * f, t, sizeof t);
      f += 2;
    }
  for (size_t k = 0; k <= m.face_count; ++k) m.face_offsets[k] = (uint32_t)(3 * k);
  return m;
}

/* x -> R x + s for a 3x3 row-major R. */
static void apply(const double R[9], const double s[3], const float *in, float *out, size_t n) {
  for (size_t i = 0; i < n; ++i)
    for (int r = 0; r < 3; ++r)
      out[3 * i + (size_t)r] = (float)(R[3 * r] * in[3 * i] + R[3 * r + 1] * in[3 * i + 1] + R[3 * r + 2] * in[3 * i + 2] + s[r]);
}

/* max |a - b| after removing each one's centroid */
static double diff_centered(const float *a, const float *b, size_t n) {
  double ca[3] = {0}, cb[3] = {0}, e = 0;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) ca[c] += a[3 * i + (size_t)c] / (double)n, cb[c] += b[3 * i + (size_t)c] / (double)n;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) e = tu_max(e, fabs((a[3 * i + (size_t)c] - ca[c]) - (b[3 * i + (size_t)c] - cb[c])));
  return e;
}

static void axis_rotation(const double axis[3], double angle, double R[9]) {
  float m[12], ax[3] = {(float)axis[0], (float)axis[1], (float)axis[2]}, o[3] = {0, 0, 0};
  df_affine_rotation(m, ax, (float)angle, o);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R[3 * r + c] = m[4 * r + c];
}

static void test_2d(void **state) {
  (void)state;
  df_mesh m = grid(6, 4);
  const size_t n = m.vertex_count;
  float *b = malloc(12 * n), *x = malloc(12 * n), *want = malloc(12 * n);
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int k = 0; k < 2; ++k) {
    const double tol = k == 0 ? 1e-6 : 1e-4;
    /* a rigid rotation by 120 degrees plus a shift */
    double R[9], z[3] = {0, 0, 1}, s[3] = {3, -1, 0};
    axis_rotation(z, 2 * M_PI / 3, R);
    apply(R, s, m.positions, b, n);
    df_interp *ip;
    assert_int_equal(df_interp_create(ctxs[k], &(df_interp_desc){.triangles = &m, .target = b}, &ip), DF_OK);
    df_interp_report rep;
    df_interp_info ii;
    assert_int_equal(df_interp_get_info(ip, &ii), DF_OK);
    assert_int_equal(ii.vertex_count, n);
    assert_int_equal(ii.elements, m.face_count);
    assert_int_equal(ii.dimension, 2);
    assert_int_equal(df_interp_run(ip, &(df_interp_input){0.0}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
    assert_true(diff_centered(x, m.positions, n) < tol && fabs(x[0] - m.positions[0]) < tol);
    assert_int_equal(df_interp_run(ip, &(df_interp_input){1.0}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
    assert_true(diff_centered(x, b, n) < tol);
    for (size_t i = 0; i < 3 * n; ++i) assert_true(fabs(x[i] - b[i]) < tol);
    /* halfway: rotated by 60 degrees (up to translation), not shrunk */
    assert_int_equal(df_interp_run(ip, &(df_interp_input){0.5}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
    double Rh[9], zero[3] = {0, 0, 0};
    axis_rotation(z, M_PI / 3, Rh);
    apply(Rh, zero, m.positions, want, n);
    double e = diff_centered(x, want, n);
    printf("%s 2D rigid 120 degrees: t = 0.5 vs the 60-degree rotation %.2e (%d CG iterations)\n", k ? "opencl" : "reference",
           e, rep.cg_iterations);
    assert_true(e < tol);
    /* linear interpolation would shrink it: the midpoint of the two poses */
    for (size_t i = 0; i < 3 * n; ++i) want[i] = 0.5f * (m.positions[i] + b[i]);
    assert_true(diff_centered(want, x, n) > 0.5);
    df_interp_destroy(ip);
    /* a non-rigid target is reproduced at t = 1 */
    for (size_t i = 0; i < n; ++i) {
      float px = m.positions[3 * i], py = m.positions[3 * i + 1];
      b[3 * i] = px + 0.2f * py * py, b[3 * i + 1] = py * (1.0f + 0.05f * px), b[3 * i + 2] = 0;
    }
    assert_int_equal(df_interp_create(ctxs[k], &(df_interp_desc){.triangles = &m, .target = b}, &ip), DF_OK);
    assert_int_equal(df_interp_run(ip, &(df_interp_input){1.0}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
    for (size_t i = 0; i < 3 * n; ++i) assert_true(fabs(x[i] - b[i]) < tol);
    assert_int_equal(df_interp_run(ip, &(df_interp_input){0.0}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
    for (size_t i = 0; i < 3 * n; ++i) assert_true(fabs(x[i] - m.positions[i]) < tol);
    df_interp_destroy(ip);
  }
  free(b), free(x), free(want);
  df_mesh_free(&m);
}

/* A square and its mirror image (x -> -x): t = 1 is the mirror image, not
 * the square turned by 180 degrees (which the 3D polar decomposition of
 * the embedded map [A 0; 0 1] gave: the reflection went into z). */
static void test_2d_mirror(void **state) {
  (void)state;
  df_mesh m = grid(3, 2);
  const size_t n = m.vertex_count;
  float *b = malloc(12 * n), *x = malloc(12 * n);
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int mirror = 0; mirror < 2; ++mirror)
    for (int k = 0; k < 2; ++k) {
      const double tol = k == 0 ? 1e-6 : 1e-4;
      /* mirror 0: x -> -x; mirror 1: the same turned by 30 degrees, scaled 1.5 */
      double c = cos(M_PI / 6), s = sin(M_PI / 6), f = mirror ? 1.5 : 1.0;
      for (size_t i = 0; i < n; ++i) {
        double px = -m.positions[3 * i], py = m.positions[3 * i + 1];
        b[3 * i] = (float)(mirror ? f * (c * px - s * py) : px);
        b[3 * i + 1] = (float)(mirror ? f * (s * px + c * py) : py);
        b[3 * i + 2] = 0;
      }
      df_interp *ip;
      assert_int_equal(df_interp_create(ctxs[k], &(df_interp_desc){.triangles = &m, .target = b}, &ip), DF_OK);
      df_interp_report rep;
      assert_int_equal(df_interp_run(ip, &(df_interp_input){1.0}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
      double e = 0;
      for (size_t i = 0; i < 3 * n; ++i) e = tu_max(e, fabs(x[i] - b[i]));
      printf("%s mirror %d: t = 1 is the target to %.2e\n", k ? "opencl" : "reference", mirror, e);
      assert_true(e < tol);
      assert_int_equal(df_interp_run(ip, &(df_interp_input){0.0}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
      for (size_t i = 0; i < 3 * n; ++i) assert_true(fabs(x[i] - m.positions[i]) < tol);
      df_interp_destroy(ip);
    }
  free(b), free(x);
  df_mesh_free(&m);
}

static double tet_volume(const float *p, const uint32_t *t) {
  double a[3], b[3], c[3];
  for (int r = 0; r < 3; ++r)
    a[r] = p[3 * t[1] + (uint32_t)r] - p[3 * t[0] + (uint32_t)r], b[r] = p[3 * t[2] + (uint32_t)r] - p[3 * t[0] + (uint32_t)r],
    c[r] = p[3 * t[3] + (uint32_t)r] - p[3 * t[0] + (uint32_t)r];
  return (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])) / 6;
}

static void test_3d(void **state) {
  (void)state;
  df_tetmesh tm;
  assert_int_equal(df_tetmesh_box(3, 2, 2, 0.5f, &tm), DF_OK);
  assert_int_equal(tm.tet_count, 72);
  for (size_t t = 0; t < tm.tet_count; ++t) assert_true(tet_volume(tm.positions, tm.tets + 4 * t) > 0);
  const size_t n = tm.vertex_count;
  float *b = malloc(12 * n), *x = malloc(12 * n), *want = malloc(12 * n);
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int k = 0; k < 2; ++k) {
    const double tol = k == 0 ? 1e-6 : 1e-4;
    double R[9], axis[3] = {1, 2, 0.5}, s[3] = {0.5, 0, -2};
    axis_rotation(axis, 2.0, R); /* 115 degrees */
    apply(R, s, tm.positions, b, n);
    df_interp *ip;
    assert_int_equal(df_interp_create(ctxs[k], &(df_interp_desc){.tets = &tm, .target = b}, &ip), DF_OK);
    df_interp_report rep;
    assert_int_equal(df_interp_run(ip, &(df_interp_input){1.0}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
    for (size_t i = 0; i < 3 * n; ++i) assert_true(fabs(x[i] - b[i]) < tol);
    assert_int_equal(df_interp_run(ip, &(df_interp_input){0.5}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
    double Rh[9], zero[3] = {0, 0, 0};
    axis_rotation(axis, 1.0, Rh);
    apply(Rh, zero, tm.positions, want, n);
    double e = diff_centered(x, want, n), dv = 0;
    for (size_t t = 0; t < tm.tet_count; ++t)
      dv = tu_max(dv, fabs(tet_volume(x, tm.tets + 4 * t) - tet_volume(tm.positions, tm.tets + 4 * t)));
    printf("%s 3D rigid 115 degrees: t = 0.5 vs the half rotation %.2e, max volume change %.2e\n",
           k ? "opencl" : "reference", e, dv);
    assert_true(e < tol);
    assert_true(dv < tol);
    df_interp_destroy(ip);
    /* a twist: t = 0 and 1 reproduce, in between every tet stays positive */
    for (size_t i = 0; i < n; ++i) {
      const float *p = tm.positions + 3 * i;
      double a = 1.2 * p[0], c = cos(a), sn = sin(a);
      b[3 * i] = p[0], b[3 * i + 1] = (float)(c * (p[1] - 0.5) - sn * (p[2] - 0.5)), b[3 * i + 2] = (float)(sn * (p[1] - 0.5) + c * (p[2] - 0.5));
    }
    assert_int_equal(df_interp_create(ctxs[k], &(df_interp_desc){.tets = &tm, .target = b}, &ip), DF_OK);
    assert_int_equal(df_interp_run(ip, &(df_interp_input){1.0}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
    for (size_t i = 0; i < 3 * n; ++i) assert_true(fabs(x[i] - b[i]) < tol);
    assert_int_equal(df_interp_run(ip, &(df_interp_input){0.0}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
    for (size_t i = 0; i < 3 * n; ++i) assert_true(fabs(x[i] - tm.positions[i]) < tol);
    for (double t = 0.25; t < 1; t += 0.25) {
      assert_int_equal(df_interp_run(ip, &(df_interp_input){t}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}), DF_OK);
      for (size_t q = 0; q < tm.tet_count; ++q) assert_true(tet_volume(x, tm.tets + 4 * q) > 0);
    }
    df_interp_destroy(ip);
  }
  free(b), free(x), free(want);
  df_tetmesh_free(&tm);
}

/* path reads back as exactly a. */
static void read_back_equals(const char *path, const df_tetmesh *a) {
  df_tetmesh b;
  assert_int_equal(df_tetmesh_read(tu_ref_ctx, path, &b), DF_OK);
  assert_int_equal(b.vertex_count, a->vertex_count);
  assert_int_equal(b.tet_count, a->tet_count);
  assert_memory_equal(b.positions, a->positions, 12 * a->vertex_count);
  assert_memory_equal(b.tets, a->tets, 16 * a->tet_count);
  df_tetmesh_free(&b);
}

static void test_tet_file(void **state) {
  (void)state;
  char path[] = "/tmp/libdeform-tet-XXXXXX";
  int fd = mkstemp(path);
  assert_true(fd >= 0);
  close(fd);
  df_tetmesh a, b;
  assert_int_equal(df_tetmesh_box(2, 1, 1, 1.0f, &a), DF_OK);
  assert_int_equal(df_tetmesh_write(tu_ref_ctx, path, &a), DF_OK);
  read_back_equals(path, &a);
  const char *bad[][2] = {{"tet 2\n", ":1: expected the header 'tet 1'"},
                          {"tet 1\nvertices 2\n0 0 0\n", ":3: vertex 1: expected three numbers"},
                          {"tet 1\nvertices 1\n0 0 x\n", ":3: vertex 0: expected three numbers"},
                          {"tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 9\n", ":8: tet 0: vertex 9 is not below"},
                          {"tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 2\n0 1 2 3\n", ":8: tet 1: expected four"},
                          {"tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 3\nmore\n", ":9: unexpected text"},
                          {"tet 1\nvertices 99999999\n0 0 0\n", "cannot fit"}};
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
    FILE *f = fopen(path, "w");
    fputs(bad[k][0], f);
    fclose(f);
    assert_int_not_equal(df_tetmesh_read(tu_ref_ctx, path, &b), DF_OK);
    if (!strstr(df_last_error(tu_ref_ctx), bad[k][1])) fail_msg("case %zu: %s", k, df_last_error(tu_ref_ctx));
  }
  unlink(path);
  df_tetmesh_free(&a);
}

/* MEDIT .mesh: a box written in its format (1-based, references,
 * sections to read past, counts on the keyword's line or the next) reads
 * as the box; bad files name the line. */
static void test_medit_file(void **state) {
  (void)state;
  char path[] = "/tmp/libdeform-medit-XXXXXX.mesh";
  int fd = mkstemps(path, 5);
  assert_true(fd >= 0);
  close(fd);
  df_tetmesh a, b;
  assert_int_equal(df_tetmesh_box(2, 1, 1, 0.5f, &a), DF_OK);
  FILE *f = fopen(path, "w");
  fprintf(f, "MeshVersionFormatted 2\n# a comment\nDimension\n3\nVertices\n%zu\n", a.vertex_count);
  for (size_t v = 0; v < a.vertex_count; ++v)
    fprintf(f, "%.9g %.9g %.9g 0\n", a.positions[3 * v], a.positions[3 * v + 1], a.positions[3 * v + 2]);
  fprintf(f, "Triangles 1\n1 2 3 7\nCorners\n1\n1\nTetrahedra %zu\n", a.tet_count);
  for (size_t q = 0; q < a.tet_count; ++q)
    fprintf(f, "%u %u %u %u 1\n", a.tets[4 * q] + 1, a.tets[4 * q + 1] + 1, a.tets[4 * q + 2] + 1, a.tets[4 * q + 3] + 1);
  fprintf(f, "End\n");
  fclose(f);
  read_back_equals(path, &a);
  static const char *head = "MeshVersionFormatted 1\nDimension 3\nVertices 4\n0 0 0 0\n1 0 0 0\n0 1 0 0\n0 0 1 0\n";
  const char *bad[][2] = {{"MeshVersionFormatted 1\nDimension 2\n", ":2: 'Dimension 3' expected"},
                          {"Vertices 1\n0 0 0 0\n", ":1: Vertices before MeshVersionFormatted"},
                          {"TET", ":1: unknown keyword 'TET'"},
                          {"MeshVersionFormatted 1\nDimension 3\nVertices 2\n0 0 0 0\n0 zz 0 0\nEnd\n", ":5: vertex 2: 'zz' is not a number"},
                          {"MeshVersionFormatted 1\nDimension 3\nVertices 1\n0 1e39 0 0\nEnd\n", ":4: vertex 1 is not a finite float"},
                          {"tets", "Tetrahedra 1\n1 2 3 5 0\nEnd\n"},
                          {"tets", "Tetrahedra 1\n1 2 3 0 0\nEnd\n"},
                          {"tets", "Tetrahedra 2\n1 2 3 4 0\nEnd\n"},
                          {"tets", "Tetrahedra 1\n1 2 3 4 0\n"},
                          {"tets", "Tetrahedra 99999999\n1 2 3 4 0\nEnd\n"},
                          {"tets", "End\n"}};
  const char *want[] = {NULL, NULL, NULL, NULL, NULL, ":9: tetrahedron 1: vertex '5' is not in 1..4",
                        ":9: tetrahedron 1: vertex '0' is not in 1..4", ":10: tetrahedron 2: vertex 'End' is not in 1..4",
                        "no 'End'", ":8: Tetrahedra: expected a count", "no Tetrahedra section"};
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
    f = fopen(path, "w");
    if (!strcmp(bad[k][0], "tets")) fputs(head, f), fputs(bad[k][1], f);
    else fputs(bad[k][0], f);
    fclose(f);
    assert_int_not_equal(df_tetmesh_read(tu_ref_ctx, path, &b), DF_OK);
    const char *msg = want[k] ? want[k] : bad[k][1];
    if (!strstr(df_last_error(tu_ref_ctx), msg)) fail_msg("case %zu: '%s' lacks '%s'", k, df_last_error(tu_ref_ctx), msg);
    assert_null(b.positions);
  }
  unlink(path);
  df_tetmesh_free(&a);
}

static void test_bad_input(void **state) {
  (void)state;
  df_mesh m = grid(2, 2);
  const size_t n = m.vertex_count;
  float *b = malloc(12 * n);
  memcpy(b, m.positions, 12 * n);
  df_interp *ip = NULL;
  b[5] = 0.5f; /* vertex 1 off the plane */
  assert_int_equal(df_interp_create(tu_ref_ctx, &(df_interp_desc){.triangles = &m, .target = b}, &ip), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "vertex 1 is off the z = 0 plane"));
  b[5] = 0;
  b[0] = NAN;
  assert_int_equal(df_interp_create(tu_ref_ctx, &(df_interp_desc){.triangles = &m, .target = b}, &ip), DF_ERR_NON_FINITE);
  b[0] = 0;
  /* a zero-area source triangle */
  float keep[3];
  memcpy(keep, m.positions + 3 * 1, 12);
  m.positions[3 * 1] = 0.5f, m.positions[3 * 1 + 1] = 0.5f; /* vertex 1 onto the diagonal 0-4 of triangle (0, 1, 4) */
  assert_int_equal(df_interp_create(tu_ref_ctx, &(df_interp_desc){.triangles = &m, .target = b}, &ip), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "is degenerate in the source (zero area)"));
  memcpy(m.positions + 3 * 1, keep, 12);
  /* a vertex in no triangle */
  m.face_count -= 2;
  assert_int_equal(df_interp_create(tu_ref_ctx, &(df_interp_desc){.triangles = &m, .target = b}, &ip), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "is not connected to vertex 0"));
  m.face_count += 2;
  assert_int_equal(df_interp_create(tu_ref_ctx, &(df_interp_desc){.triangles = &m, .target = b}, &ip), DF_OK);
  float *x = malloc(12 * n);
  assert_int_equal(df_interp_run(ip, &(df_interp_input){NAN}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), NULL}), DF_ERR_NON_FINITE);
  df_interp_destroy(ip);
  free(b), free(x);
  df_mesh_free(&m);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_2d),
      cmocka_unit_test(test_2d_mirror),
      cmocka_unit_test(test_3d),
      cmocka_unit_test(test_tet_file),
      cmocka_unit_test(test_medit_file),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("interp", tests, tu_setup_both, tu_teardown_both);
}
