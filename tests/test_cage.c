/* Cage coordinates on both backends: partition of unity and linear
 * precision (inside, and outside for mean value), the Lagrange property at
 * cage vertices and linear interpolation on the cage, non-negativity where
 * the method promises it and negative mean value weights in concave cages,
 * the 3D robustness cases (at a vertex, on a face, in a face's plane outside
 * it, very near the cage), the kernels against the reference, bad cages. */
#include "test_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static df_context *ctx_of(int c) { return c ? tu_ref_ctx : tu_cl_ctx; }

/* A mesh from positions and one polygon or a triangle list (malloc'ed copies). */
static df_mesh mesh_of(const float *p, size_t nv, const uint32_t *idx, size_t nidx, size_t per_face) {
  df_mesh m = {nv, nidx / per_face, malloc(12 * nv), NULL, malloc(4 * (nidx / per_face + 1)), malloc(4 * nidx)};
  memcpy(m.positions, p, 12 * nv);
  memcpy(m.face_indices, idx, 4 * nidx);
  for (size_t f = 0; f <= m.face_count; ++f) m.face_offsets[f] = (uint32_t)(f * per_face);
  return m;
}

/* 2D cages (z = 0): a regular hexagon, a triangle, a concave arrow (reflex vertex 2) */
static const float hex_p[18] = {1,  0, 0, 0.5f,  0.8660254f,  0, -0.5f, 0.8660254f,  0,
                                -1, 0, 0, -0.5f, -0.8660254f, 0, 0.5f,  -0.8660254f, 0};
static const uint32_t hex_f[6] = {0, 1, 2, 3, 4, 5};
static const float tri_p[9] = {-1, -1, 0, 2, -0.5f, 0, 0, 1.5f, 0};
static const uint32_t tri_f[3] = {0, 1, 2};
static const float arrow_p[15] = {-1, -1, 0, 1, -1, 0, -0.7f, 0, 0, 1, 1, 0, -1, 1, 0};
static const uint32_t arrow_f[5] = {0, 1, 2, 3, 4};
/* 3D cages: a cube (outward triangles), a tetrahedron, and (below) a concave prism */
static const float cube_p[24] = {-1, -1, -1, 1, -1, -1, 1, 1, -1, -1, 1, -1, -1, -1, 1, 1, -1, 1, 1, 1, 1, -1, 1, 1};
static const uint32_t cube_f[36] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                    2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 3, 0, 4, 3, 4, 7};
/* the arrow extruded to z in [-1, 1]: a concave prism, outward triangles */
static const float prism_p[30] = {-1, -1, -1, 1, -1, -1, -0.7f, 0, -1, 1, 1, -1, -1, 1, -1,
                                  -1, -1, 1,  1, -1, 1,  -0.7f, 0, 1,  1, 1, 1,  -1, 1, 1};
static const uint32_t prism_f[48] = {0, 2, 1, 0, 4, 2, 2, 4, 3, 5, 6, 7, 5, 7, 9, 7, 8, 9, /* caps */
                                     0, 1, 6, 0, 6, 5, 1, 2, 7, 1, 7, 6, 2, 3, 8, 2, 8, 7,
                                     3, 4, 9, 3, 9, 8, 4, 0, 5, 4, 5, 9};
static const float tet_p[12] = {0, 0, 0, 2, 0, 0, 0, 2, 0, 0, 0, 2};
static const uint32_t tet_f[12] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};

typedef struct fx {
  df_mesh cage;
  int dim;
  df_cage_coords coords;
  int outside_ok; /* points outside are allowed (mean value, barycentric) */
  int positive;   /* weights >= 0 inside */
} fx;

static fx fixture(int which) {
  switch (which) {
    case 0: return (fx){mesh_of(hex_p, 6, hex_f, 6, 6), 2, DF_CAGE_MEAN_VALUE, 1, 1};
    case 1: return (fx){mesh_of(hex_p, 6, hex_f, 6, 6), 2, DF_CAGE_WACHSPRESS, 0, 1};
    case 2: return (fx){mesh_of(hex_p, 6, hex_f, 6, 6), 2, DF_CAGE_DISCRETE_HARMONIC, 0, 1};
    case 3: return (fx){mesh_of(tri_p, 3, tri_f, 3, 3), 2, DF_CAGE_BARYCENTRIC, 1, 1};
    case 4: return (fx){mesh_of(arrow_p, 5, arrow_f, 5, 5), 2, DF_CAGE_MEAN_VALUE, 1, 0};
    case 5: return (fx){mesh_of(cube_p, 8, cube_f, 36, 3), 3, DF_CAGE_MEAN_VALUE, 1, 1};
    case 6: return (fx){mesh_of(tet_p, 4, tet_f, 12, 3), 3, DF_CAGE_BARYCENTRIC, 1, 1};
    default: return (fx){mesh_of(prism_p, 10, prism_f, 48, 3), 3, DF_CAGE_MEAN_VALUE, 1, 0};
  }
}
#define FIXTURES 8

/* Is x inside fixture f's cage (its rest shape)? Crude but exact enough
 * for the points drawn: 2D by winding, 3D for the cube / tet by planes. */
static int inside(const fx *f, const float *x) {
  const df_mesh *m = &f->cage;
  if (f->dim == 2) {
    int wind = 0;
    for (size_t i = 0; i < m->vertex_count; ++i) {
      const float *a = m->positions + 3 * m->face_indices[i],
                  *b = m->positions + 3 * m->face_indices[(i + 1) % m->vertex_count];
      if ((a[1] <= x[1]) != (b[1] <= x[1])) {
        const float t = (x[1] - a[1]) / (b[1] - a[1]);
        if (a[0] + t * (b[0] - a[0]) > x[0]) wind ^= 1;
      }
    }
    return wind;
  }
  for (size_t t = 0; t < m->face_count; ++t) { /* convex cages: on the inner side of every face */
    const float *a = m->positions + 3 * m->face_indices[3 * t], *b = m->positions + 3 * m->face_indices[3 * t + 1],
                *c = m->positions + 3 * m->face_indices[3 * t + 2];
    const double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double nrm[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    if (nrm[0] * (x[0] - a[0]) + nrm[1] * (x[1] - a[1]) + nrm[2] * (x[2] - a[2]) > 0) return 0;
  }
  return 1;
}

/* n points: inside the cage (or anywhere near it when outside_ok), z = 0 in 2D */
static float *points_for(const fx *f, size_t n, int allow_outside) {
  float *p = malloc(12 * n);
  for (size_t i = 0; i < n; ++i) {
    do {
      for (int c = 0; c < 3; ++c)
        p[3 * i + c] = (float)tu_uniform(allow_outside ? -2.5 : -1.2, allow_outside ? 2.5 : 1.6);
      if (f->dim == 2) p[3 * i + 2] = (float)tu_uniform(-1, 1); /* kept */
    } while (!allow_outside && !inside(f, p + 3 * i));
  }
  return p;
}

static df_status make(df_context *ctx, const fx *f, const float *p, size_t n, df_cage **c) {
  const df_cage_desc d = {&f->cage, f->dim, f->coords, n, DF_VIEW(p, 3 * n), 0, 0};
  return df_cage_create(ctx, &d, c);
}

/* Runs cg on its cage mapped by x -> A x + b (moved: the cage's vertex
 * count x 3 floats of scratch) into res (n points). */
static void run_mapped(df_cage *cg, const df_mesh *cage, const double A[9], const double b[3], float *moved, float *res,
                       size_t n) {
  const size_t nc = cage->vertex_count;
  for (size_t j = 0; j < nc; ++j)
    for (int r = 0; r < 3; ++r) {
      const float *x = cage->positions + 3 * j;
      moved[3 * j + r] = (float)(A[3 * r] * x[0] + A[3 * r + 1] * x[1] + A[3 * r + 2] * x[2] + b[r]);
    }
  assert_int_equal(
      df_cage_run(cg, &(df_cage_input){DF_VIEW(moved, 3 * nc)}, &(df_cage_output){DF_VIEW_MUT(res, 3 * n)}), DF_OK);
}

/* Partition of unity, reproduction of the points, an affine map reproduced,
 * and the sign rules, for every fixture on both backends. */
static void test_properties(void **state) {
  (void)state;
  for (int c = 0; c < 2; ++c)
    for (int k = 0; k < FIXTURES; ++k)
      for (int out = 0; out < 2; ++out) {
        fx f = fixture(k);
        if (out && !f.outside_ok) {
          df_mesh_free(&f.cage);
          continue;
        }
        const size_t n = 300, nc = f.cage.vertex_count;
        float *p = points_for(&f, n, out), *w = malloc(sizeof(float) * n * nc), *moved = malloc(12 * nc),
              *res = tu_poisoned(3 * n);
        df_cage *cg = NULL;
        df_status st = make(ctx_of(c), &f, p, n, &cg);
        if (st) fail_msg("backend %d fixture %d out %d: %s", c, k, out, df_last_error(ctx_of(c)));
        assert_int_equal(df_cage_weights(cg, w, n * nc), DF_OK);
        double A[9], b[3] = {0.3, -0.7, 0.2};
        tu_random_rotation(A);
        if (f.dim == 2) A[2] = A[5] = A[6] = A[7] = 0, A[8] = 1, b[2] = 0; /* maps of the plane */
        for (int r = 0; r < 9; ++r) A[r] *= r % 4 ? 1 : 1.3;               /* and a stretch */
        run_mapped(cg, &f.cage, A, b, moved, res, n);
        double e_sum = 0, e_rep = 0, e_aff = 0, wmin = 1;
        for (size_t i = 0; i < n; ++i) {
          double s = 0, x[3] = {0, 0, 0};
          for (size_t j = 0; j < nc; ++j) {
            s += w[i * nc + j], wmin = fmin(wmin, w[i * nc + j]);
            for (int r = 0; r < 3; ++r) x[r] += w[i * nc + j] * f.cage.positions[3 * j + r];
          }
          e_sum = tu_max(e_sum, fabs(s - 1));
          for (int r = 0; r < f.dim; ++r) e_rep = tu_max(e_rep, fabs(x[r] - p[3 * i + r]));
          const float *q = p + 3 * i;
          for (int r = 0; r < 3; ++r) {
            const double want =
                f.dim == 2 && r == 2 ? q[2] : A[3 * r] * q[0] + A[3 * r + 1] * q[1] + A[3 * r + 2] * q[2] + b[r];
            e_aff = tu_max(e_aff, fabs(res[3 * i + r] - want));
          }
        }
        /* float weights of O(1) over a cage of extent ~2: 1e-5 */
        if (!(e_sum <= 1e-5 && e_rep <= 2e-5 && e_aff <= 5e-5))
          fail_msg("backend %d fixture %d out %d: sum %.3g, reproduction %.3g, affine %.3g", c, k, out, e_sum, e_rep,
                   e_aff);
        if (f.positive && !out && !(wmin >= -1e-6))
          fail_msg("backend %d fixture %d: a weight %.3g < 0 inside", c, k, wmin);
        df_cage_info info;
        assert_int_equal(df_cage_get_info(cg, &info), DF_OK);
        assert_true(info.point_count == n && info.cage_vertices == nc && fabs(info.min_weight - wmin) < 1e-6);
        df_cage_destroy(cg);
        free(p), free(w), free(moved), free(res), df_mesh_free(&f.cage);
      }
}

/* Mean value coordinates go negative inside concave cages (the theory:
 * Floater 2003, Ju et al. 2005), at points that see a reflex part. */
static void test_mvc_negative_in_concave(void **state) {
  (void)state;
  for (int c = 0; c < 2; ++c)
    for (int k = 4; k < FIXTURES; k += 3) {
      fx f = fixture(k);
      /* the arrow (a deep notch) and its prism: the lower arm's far end (2D: min -0.074 by a scan) */
      const float p[3] = {0.8f, -0.8f, 0};
      float w[10];
      df_cage *cg;
      assert_int_equal(make(ctx_of(c), &f, p, 1, &cg), DF_OK);
      assert_int_equal(df_cage_weights(cg, w, 10), DF_OK);
      double wmin = 1;
      for (size_t j = 0; j < f.cage.vertex_count; ++j) wmin = fmin(wmin, w[j]);
      if (!(wmin < -1e-3)) fail_msg("backend %d fixture %d: min weight %.3g, expected a negative one", c, k, wmin);
      df_cage_destroy(cg), df_mesh_free(&f.cage);
    }
}

/* Points exactly at cage vertices: the Lagrange property; on edges (2D) and
 * faces (3D): the linear interpolation of the edge / face; in a face's plane
 * outside it and very near the cage: finite, partition of unity, exact
 * reproduction. */
static void test_on_and_near_the_cage(void **state) {
  (void)state;
  for (int c = 0; c < 2; ++c) {
    const int which[3] = {0, 4, 5};
    for (int q = 0; q < 3; ++q) {
      fx f = fixture(which[q]);
      const size_t nc = f.cage.vertex_count;
      float p[3 * 16];
      size_t n = 0;
      for (size_t j = 0; j < nc; ++j) memcpy(p + 3 * n++, f.cage.positions + 3 * j, 12); /* vertices */
      const float *a = f.cage.positions + 3 * f.cage.face_indices[0],
                  *b = f.cage.positions + 3 * f.cage.face_indices[1],
                  *e = f.cage.positions + 3 * f.cage.face_indices[2];
      float mid[3], plane_out[3], near[3];
      for (int r = 0; r < 3; ++r) {
        mid[r] = f.dim == 2 ? 0.25f * a[r] + 0.75f * b[r] : (a[r] + b[r] + e[r]) / 3; /* on an edge / a face */
        plane_out[r] = f.dim == 2 ? 1.5f * b[r] - 0.5f * a[r] : 1.6f * a[r] - 0.3f * b[r] - 0.3f * e[r];
        near[r] = mid[r];
      }
      if (f.dim == 2)
        near[0] *= 0.9999f, near[1] *= 0.9999f;
      else
        near[2] += 1e-4f; /* face 0 is the bottom (z = -1), outward -z: 1e-4 inside */
      const size_t at_mid = n;
      memcpy(p + 3 * n++, mid, 12), memcpy(p + 3 * n++, plane_out, 12), memcpy(p + 3 * n++, near, 12);
      if (f.dim == 2)
        for (size_t i = 0; i < n; ++i) p[3 * i + 2] = 0;
      df_cage *cg;
      float w[16 * 10];
      assert_int_equal(make(ctx_of(c), &f, p, n, &cg), DF_OK);
      assert_int_equal(df_cage_weights(cg, w, n * nc), DF_OK);
      for (size_t i = 0; i < n; ++i) {
        double s = 0, x[3] = {0, 0, 0};
        for (size_t j = 0; j < nc; ++j) {
          assert_true(isfinite(w[i * nc + j]));
          s += w[i * nc + j];
          for (int r = 0; r < 3; ++r) x[r] += w[i * nc + j] * f.cage.positions[3 * j + r];
          if (i < nc && !(fabs(w[i * nc + j] - (i == j)) <= 1e-6))
            fail_msg("backend %d cage %d: vertex %zu has weight %g for %zu", c, which[q], i, w[i * nc + j], j);
        }
        if (!(fabs(s - 1) <= 1e-5)) fail_msg("backend %d cage %d point %zu: sum %.8g", c, which[q], i, s);
        for (int r = 0; r < f.dim; ++r)
          if (!(fabs(x[r] - p[3 * i + r]) <= 2e-5))
            fail_msg("backend %d cage %d point %zu: %g vs %g", c, which[q], i, x[r], p[3 * i + r]);
      }
      /* on the edge / face: only its vertices weigh */
      for (size_t j = 0; j < nc; ++j) {
        const int on =
            j == f.cage.face_indices[0] || j == f.cage.face_indices[1] || (f.dim == 3 && j == f.cage.face_indices[2]);
        if (!on && !(fabs(w[at_mid * nc + j]) <= 1e-5))
          fail_msg("backend %d cage %d: off-face vertex %zu weighs %g", c, which[q], j, w[at_mid * nc + j]);
      }
      df_cage_destroy(cg), df_mesh_free(&f.cage);
    }
  }
}

/* The weights kernels (2D, 3D mean value) and the product kernel against
 * the reference, outputs poisoned. */
static void test_kernels_vs_reference(void **state) {
  (void)state;
  const size_t full[] = {1, 33, 3000}, small[] = {1, 33, 200}, *sizes = tu_small() ? small : full;
  static const int which[] = {0, 2, 4, 5, 7}; /* 2D mean value, discrete harmonic, concave; 3D cube, prism */
  for (size_t q = 0; q < sizeof which / sizeof which[0]; ++q)
    for (int z = 0; z < 3; ++z) {
      const int k = which[q];
      fx f = fixture(k);
      const size_t n = sizes[z], nc = f.cage.vertex_count;
      float *p = points_for(&f, n, f.outside_ok), *wa = malloc(sizeof(float) * n * nc), *wb = malloc(sizeof(float) * n * nc);
      float *moved = malloc(12 * nc), *ra = tu_poisoned(3 * n), *rb = tu_poisoned(3 * n);
      for (size_t i = 0; i < 3 * nc; ++i) moved[i] = f.cage.positions[i] + (float)tu_uniform(-0.3, 0.3);
      df_cage *ca, *cb;
      assert_int_equal(make(tu_cl_ctx, &f, p, n, &ca), DF_OK);
      assert_int_equal(make(tu_ref_ctx, &f, p, n, &cb), DF_OK);
      df_cage_weights(ca, wa, n * nc), df_cage_weights(cb, wb, n * nc);
      assert_int_equal(
          df_cage_run(ca, &(df_cage_input){DF_VIEW(moved, 3 * nc)}, &(df_cage_output){DF_VIEW_MUT(ra, 3 * n)}), DF_OK);
      assert_int_equal(
          df_cage_run(cb, &(df_cage_input){DF_VIEW(moved, 3 * nc)}, &(df_cage_output){DF_VIEW_MUT(rb, 3 * n)}), DF_OK);
      double ew = 0, ep = 0;
      for (size_t i = 0; i < n * nc; ++i) ew = tu_max(ew, fabs((double)wa[i] - wb[i]));
      for (size_t i = 0; i < 3 * n; ++i) ep = tu_max(ep, fabs((double)ra[i] - rb[i]));
      /* float trigonometry over points up to 2.5 cage radii away */
      if (!(ew <= 2e-4 && ep <= 5e-4)) fail_msg("fixture %d n=%zu: weights %.3g, positions %.3g", k, n, ew, ep);
      df_cage_destroy(ca), df_cage_destroy(cb);
      free(p), free(wa), free(wb), free(moved), free(ra), free(rb), df_mesh_free(&f.cage);
    }
}

static void expect_bad(const df_mesh *cage, int dim, df_cage_coords coords, const float *p, size_t n, df_status want,
                       const char *needle) {
  for (int c = 0; c < 2; ++c) {
    df_cage *cg = NULL;
    const df_cage_desc d = {cage, dim, coords, n, DF_VIEW(p, 3 * n), 0, 0};
    const df_status st = df_cage_create(ctx_of(c), &d, &cg);
    if (st != want || !strstr(df_last_error(ctx_of(c)), needle))
      fail_msg("backend %d: %s: %s (want %s: %s)", c, df_status_string(st), df_last_error(ctx_of(c)),
               df_status_string(want), needle);
    assert_null(cg);
  }
}

static void test_bad_cages(void **state) {
  (void)state;
  const float in3[3] = {0.1f, 0.2f, 0.3f}, in2[3] = {0.1f, 0.2f, 0};
  df_mesh open = mesh_of(cube_p, 8, cube_f, 33, 3);
  expect_bad(&open, 3, DF_CAGE_MEAN_VALUE, in3, 1, DF_ERR_INVALID_ARGUMENT,
             "has no other face: the cage is not closed");
  df_mesh flip = mesh_of(cube_p, 8, cube_f, 36, 3);
  uint32_t t = flip.face_indices[4];
  flip.face_indices[4] = flip.face_indices[5], flip.face_indices[5] = t;
  expect_bad(&flip, 3, DF_CAGE_MEAN_VALUE, in3, 1, DF_ERR_INVALID_ARGUMENT, "inconsistently oriented");
  expect_bad(&flip, 3, DF_CAGE_WACHSPRESS, in3, 1, DF_ERR_UNSUPPORTED, "in 3D, mean value, Green or");
  df_mesh cube = mesh_of(cube_p, 8, cube_f, 36, 3);
  expect_bad(&cube, 3, DF_CAGE_BARYCENTRIC, in3, 1, DF_ERR_INVALID_ARGUMENT, "need a tetrahedron cage");
  float nan3[3] = {0, NAN, 0};
  expect_bad(&cube, 3, DF_CAGE_MEAN_VALUE, nan3, 1, DF_ERR_NON_FINITE, "desc.positions[0]");
  expect_bad(&cube, 4, DF_CAGE_MEAN_VALUE, in3, 1, DF_ERR_INVALID_ARGUMENT, "dim 4");
  expect_bad(&cube, 3, (df_cage_coords)9, in3, 1, DF_ERR_INVALID_ARGUMENT, "desc.coords");
  df_mesh arrow = mesh_of(arrow_p, 5, arrow_f, 5, 5);
  expect_bad(&arrow, 2, DF_CAGE_WACHSPRESS, in2, 1, DF_ERR_INVALID_ARGUMENT,
             "Wachspress coordinates need a convex cage");
  expect_bad(&arrow, 2, DF_CAGE_BARYCENTRIC, in2, 1, DF_ERR_INVALID_ARGUMENT, "need a triangle");
  df_mesh hex = mesh_of(hex_p, 6, hex_f, 6, 6);
  const float far2[6] = {0, 0, 0, 3, 0, 0};
  expect_bad(&hex, 2, DF_CAGE_DISCRETE_HARMONIC, far2, 2, DF_ERR_INVALID_ARGUMENT,
             "point 1 (3, 0) is outside the cage");
  hex.positions[5] = 0.5f;
  expect_bad(&hex, 2, DF_CAGE_MEAN_VALUE, in2, 1, DF_ERR_INVALID_ARGUMENT, "2D cage vertex 1 has z = 0.5");
  hex.positions[5] = 0;
  uint32_t bow[6] = {0, 2, 1, 3, 4, 5}; /* edges 0-2 and 1-3 cross */
  memcpy(hex.face_indices, bow, sizeof bow);
  expect_bad(&hex, 2, DF_CAGE_MEAN_VALUE, in2, 1, DF_ERR_INVALID_ARGUMENT, "cross: not a simple polygon");
  df_mesh_free(&open), df_mesh_free(&flip), df_mesh_free(&cube), df_mesh_free(&arrow), df_mesh_free(&hex);
  /* a NaN deformed cage at run: refused, output untouched */
  df_mesh tri = mesh_of(tri_p, 3, tri_f, 3, 3);
  df_cage *cg;
  assert_int_equal(
      df_cage_create(tu_ref_ctx, &(df_cage_desc){&tri, 2, DF_CAGE_BARYCENTRIC, 1, DF_VIEW(in2, 3), 0, 0}, &cg), DF_OK);
  float moved[9] = {0, 0, 0, 1, 0, 0, 0, INFINITY, 0}, o[3] = {7, 7, 7};
  assert_int_equal(df_cage_run(cg, &(df_cage_input){DF_VIEW(moved, 9)}, &(df_cage_output){DF_VIEW_MUT(o, 3)}),
                   DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "cage vertex 2 is not finite"));
  assert_true(o[0] == 7 && o[2] == 7);
  df_cage_destroy(cg), df_mesh_free(&tri);
}

/* Green coordinates: sum phi = 1, the rest cage reproduces interior points,
 * a rotation + uniform scale + translation of the cage moves them by the
 * same similarity (Lipman et al.'s shape preservation), a stretch does not
 * (it is not affine-invariant: checked to differ); outside points and 2D
 * cages are refused. Both backends (the product on the device). */
static void test_green(void **state) {
  (void)state;
  float *gw[2][2] = {{NULL, NULL}, {NULL, NULL}}, *gp[2] = {NULL, NULL};
  for (int k = 5; k < FIXTURES; k += 2) {
    fx f0 = fixture(k);
    gp[k == 7] = points_for(&f0, 200, 0); /* the same points on both backends */
    df_mesh_free(&f0.cage);
  }
  for (int c = 0; c < 2; ++c)
    for (int k = 5; k < FIXTURES; k += 2) {
      fx f = fixture(k);
      f.coords = DF_CAGE_GREEN;
      const size_t n = 200, nc = f.cage.vertex_count, ncol = nc + f.cage.face_count;
      float *p = gp[k == 7], *w = malloc(sizeof(float) * n * ncol), *moved = malloc(12 * nc);
      gw[k == 7][c] = w;
      float *res = tu_poisoned(3 * n);
      df_cage *cg;
      if (make(ctx_of(c), &f, p, n, &cg)) fail_msg("backend %d cage %d: %s", c, k, df_last_error(ctx_of(c)));
      assert_int_equal(df_cage_weights(cg, w, n * ncol), DF_OK);
      double e_sum = 0;
      for (size_t i = 0; i < n; ++i) {
        double s = 0;
        for (size_t j = 0; j < nc; ++j) s += w[i * ncol + j];
        e_sum = tu_max(e_sum, fabs(s - 1));
      }
      if (!(e_sum <= 1e-5)) fail_msg("backend %d cage %d: sum phi off by %.3g", c, k, e_sum);
      for (int map = 0; map < 3; ++map) {
        double A[9], b[3] = {0.4, -0.2, 0.7}, scale = map == 0 ? 1 : 1.7;
        tu_random_rotation(A);
        if (map == 0) memset(A, 0, sizeof A), A[0] = A[4] = A[8] = 1, b[0] = b[1] = b[2] = 0;
        for (int r = 0; r < 9; ++r) A[r] *= scale;
        if (map == 2) A[0] *= 1.5, A[1] *= 1.5, A[2] *= 1.5; /* a stretch along x after the rotation */
        run_mapped(cg, &f.cage, A, b, moved, res, n);
        double e = 0;
        for (size_t i = 0; i < n; ++i)
          for (int r = 0; r < 3; ++r) {
            const float *q = p + 3 * i;
            e = tu_max(e, fabs(res[3 * i + r] - (A[3 * r] * q[0] + A[3 * r + 1] * q[1] + A[3 * r + 2] * q[2] + b[r])));
          }
        if (map < 2 && !(e <= 5e-5 * scale))
          fail_msg("backend %d cage %d map %d: %.3g off the similarity", c, k, map, e);
        if (map == 2 && !(e > 1e-2))
          fail_msg("backend %d cage %d: a stretch reproduced (%.3g): not Green coordinates", c, k, e);
      }
      df_cage_destroy(cg);
      const float out[3] = {2.5f, 0, 0};
      df_cage *bad = NULL;
      assert_int_equal(make(ctx_of(c), &f, out, 1, &bad), DF_ERR_INVALID_ARGUMENT);
      assert_non_null(
          strstr(df_last_error(ctx_of(c)), "point 0 (2.5, 0, 0) is not inside the cage: Green coordinates"));
      free(moved), free(res), df_mesh_free(&f.cage);
    }
  /* the device's green3_weights against the reference's */
  for (int q = 0; q < 2; ++q) {
    const size_t ncol = q ? 10 + 16 : 8 + 12;
    double e = 0;
    for (size_t i = 0; i < 200 * ncol; ++i) e = tu_max(e, fabs((double)gw[q][0][i] - gw[q][1][i]));
    if (!(e <= 1e-5)) fail_msg("cage %d: device and reference Green weights differ by %.3g", q ? 7 : 5, e);
    free(gw[q][0]), free(gw[q][1]), free(gp[q]);
  }
  df_mesh hex = mesh_of(hex_p, 6, hex_f, 6, 6);
  const float in2[3] = {0.1f, 0.2f, 0};
  expect_bad(&hex, 2, DF_CAGE_GREEN, in2, 1, DF_ERR_UNSUPPORTED, "Green coordinates are built for 3D cages");
  df_mesh_free(&hex);
}

/* max_influences: at most K non-zero weights per point, the K largest by
 * magnitude, summing to 1; the reported truncation error is the largest
 * rest-point reproduction error measured here; the sparse product kernel
 * matches the reference. */
static void test_truncation(void **state) {
  (void)state;
  for (int c = 0; c < 2; ++c)
    for (int k = 5; k < FIXTURES; k += 2) {
      fx f = fixture(k);
      const size_t n = 150, nc = f.cage.vertex_count;
      const uint32_t K = 4;
      float *p = points_for(&f, n, 1), *full = malloc(sizeof(float) * n * nc), *w = malloc(sizeof(float) * n * nc);
      df_cage *dense, *cg;
      assert_int_equal(make(ctx_of(c), &f, p, n, &dense), DF_OK);
      df_cage_weights(dense, full, n * nc);
      const df_cage_desc d = {&f.cage, f.dim, f.coords, n, DF_VIEW(p, 3 * n), K, 0};
      assert_int_equal(df_cage_create(ctx_of(c), &d, &cg), DF_OK);
      df_cage_weights(cg, w, n * nc);
      double worst = 0;
      for (size_t i = 0; i < n; ++i) {
        size_t nz = 0;
        double s = 0, x[3] = {0, 0, 0}, smallest_kept = INFINITY, largest_dropped = 0;
        for (size_t j = 0; j < nc; ++j) {
          const float v = w[i * nc + j];
          if (v != 0)
            ++nz, smallest_kept = fmin(smallest_kept, fabs(full[i * nc + j]));
          else
            largest_dropped = fmax(largest_dropped, fabs(full[i * nc + j]));
          s += v;
          for (int r = 0; r < 3; ++r) x[r] += v * f.cage.positions[3 * j + r];
        }
        assert_true(nz <= K);
        if (!(fabs(s - 1) <= 1e-5)) fail_msg("backend %d cage %d point %zu: kept weights sum to %.8g", c, k, i, s);
        if (nz == K && !(smallest_kept >= largest_dropped))
          fail_msg("point %zu: kept %g, dropped %g", i, smallest_kept, largest_dropped);
        worst = fmax(worst, sqrt((x[0] - p[3 * i]) * (x[0] - p[3 * i]) + (x[1] - p[3 * i + 1]) * (x[1] - p[3 * i + 1]) +
                                 (x[2] - p[3 * i + 2]) * (x[2] - p[3 * i + 2])));
      }
      df_cage_info info;
      df_cage_get_info(cg, &info);
      assert_int_equal(info.max_influences, K);
      if (!(fabs(info.truncation_error - worst) <= 1e-5 + 1e-4 * worst))
        fail_msg("backend %d cage %d: reported %.6g, measured %.6g", c, k, info.truncation_error, worst);
      assert_true(worst > 1e-3); /* 4 of 8 or 10 weights do not reproduce every point */
      /* the sparse product against the dense reference of the same weights */
      float *moved = malloc(12 * nc), *ra = tu_poisoned(3 * n), *rb = malloc(12 * n);
      for (size_t j = 0; j < 3 * nc; ++j) moved[j] = f.cage.positions[j] * 1.2f + 0.1f;
      assert_int_equal(
          df_cage_run(cg, &(df_cage_input){DF_VIEW(moved, 3 * nc)}, &(df_cage_output){DF_VIEW_MUT(ra, 3 * n)}), DF_OK);
      for (size_t i = 0; i < n; ++i)
        for (int r = 0; r < 3; ++r) {
          double x = 0;
          for (size_t j = 0; j < nc; ++j) x += (double)w[i * nc + j] * moved[3 * j + r];
          rb[3 * i + r] = (float)x;
        }
      double e = 0;
      for (size_t i = 0; i < 3 * n; ++i) e = tu_max(e, fabs((double)ra[i] - rb[i]));
      if (!(e <= 1e-5)) fail_msg("backend %d cage %d: the truncated product is %.3g off", c, k, e);
      df_cage_destroy(dense), df_cage_destroy(cg);
      free(p), free(full), free(w), free(moved), free(ra), free(rb), df_mesh_free(&f.cage);
    }
}

/* Harmonic coordinates on a 24-cell grid: partition of unity, weights in
 * [0, 1] (the discrete maximum principle), the rest points reproduced to
 * within the grid spacing (the boundary nodes sit up to one spacing off the
 * cage), the device solve against the reference's, outside refused. */
static void test_harmonic(void **state) {
  (void)state;
  float *wr[2] = {NULL, NULL};
  for (int k = 5; k < FIXTURES; k += 2) {
    fx f0 = fixture(k);
    float *p = points_for(&f0, 200, 0); /* the same points on both backends */
    df_mesh_free(&f0.cage);
    for (int c = 0; c < 2; ++c) {
      fx f = fixture(k);
      const size_t n = 200, nc = f.cage.vertex_count;
      wr[c] = malloc(sizeof(float) * n * nc);
      const df_cage_desc d = {&f.cage, 3, DF_CAGE_HARMONIC, n, DF_VIEW(p, 3 * n), 0, 24};
      df_cage *cg;
      if (df_cage_create(ctx_of(c), &d, &cg)) fail_msg("backend %d cage %d: %s", c, k, df_last_error(ctx_of(c)));
      df_cage_weights(cg, wr[c], n * nc);
      df_cage_info info;
      df_cage_get_info(cg, &info);
      const double h = 2.0 / 24; /* both cages span 2 along their longest side */
      assert_true(info.grid_unknowns > 1000 && info.grid_dims[0] >= 24 && info.solver_residual <= 1e-6);
      double e_sum = 0, e_rep = 0, wmin = 1, wmax = 0;
      for (size_t i = 0; i < n; ++i) {
        double s = 0, x[3] = {0, 0, 0};
        for (size_t j = 0; j < nc; ++j) {
          const float v = wr[c][i * nc + j];
          s += v, wmin = fmin(wmin, v), wmax = fmax(wmax, v);
          for (int r = 0; r < 3; ++r) x[r] += v * f.cage.positions[3 * j + r];
        }
        e_sum = tu_max(e_sum, fabs(s - 1));
        for (int r = 0; r < 3; ++r) e_rep = tu_max(e_rep, fabs(x[r] - p[3 * i + r]));
      }
      if (!(e_sum <= 1e-5 && wmin >= -1e-6 && wmax <= 1 + 1e-6 && e_rep <= h))
        fail_msg("backend %d cage %d: sum %.3g, weights in [%.3g, %.3g], reproduction %.3g (h %.3g)", c, k, e_sum, wmin,
                 wmax, e_rep, h);
      const float out[3] = {0, 0, 2.5f};
      df_cage *bad = NULL;
      const df_cage_desc db = {&f.cage, 3, DF_CAGE_HARMONIC, 1, DF_VIEW(out, 3), 0, 24};
      assert_int_equal(df_cage_create(ctx_of(c), &db, &bad), DF_ERR_INVALID_ARGUMENT);
      assert_non_null(strstr(df_last_error(ctx_of(c)), "is not inside the cage: harmonic coordinates"));
      df_cage_destroy(cg), df_mesh_free(&f.cage);
    }
    free(p);
    /* the device's float multigrid CG against the reference's double one */
    const size_t nc = k == 5 ? 8 : 10;
    double e = 0;
    for (size_t i = 0; i < 200 * nc; ++i) e = tu_max(e, fabs((double)wr[0][i] - wr[1][i]));
    if (!(e <= 1e-4)) fail_msg("cage %d: device and reference harmonic weights differ by %.3g", k, e);
    free(wr[0]), free(wr[1]);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_properties),
      cmocka_unit_test(test_mvc_negative_in_concave),
      cmocka_unit_test(test_on_and_near_the_cage),
      cmocka_unit_test(test_kernels_vs_reference),
      cmocka_unit_test(test_bad_cages),
      cmocka_unit_test(test_green),
      cmocka_unit_test(test_truncation),
      cmocka_unit_test(test_harmonic),
  };
  return TU_RUN_GROUP("cage", tests, tu_setup_both, tu_teardown_both);
}
