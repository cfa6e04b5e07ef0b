/* Skinning weights on both backends: the distance kernel against the
 * reference (poisoned outputs, several sizes), partition of unity and the
 * Kronecker property, k-harmonic weights against LAPACK's dense solve,
 * invariance under a rigid motion of mesh and handles, pruning and
 * quantisation with their reported error, skeleton files, the skinned
 * glTF read back and posed, and bad input. */
#include "test_util.h"
#include "ref/weights.h"
#include "support/fixtures.h"

#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static df_context *ctx_of(int c) { return c ? tu_ref_ctx : tu_cl_ctx; }

/* Random handles: `points` points then `segs` segments, in the unit box. */
static df_weight_handles random_handles(uint32_t points, uint32_t segs) {
  df_weight_handles h = {0};
  const uint32_t H = points + segs;
  h.handle_count = H, h.segment_count = H;
  h.segments = malloc(sizeof(float) * 6 * H);
  h.segment_handles = malloc(sizeof(uint32_t) * H);
  for (uint32_t k = 0; k < H; ++k) {
    for (int c = 0; c < 3; ++c) h.segments[6 * k + (uint32_t)c] = (float)tu_uniform(-1, 1);
    for (int c = 0; c < 3; ++c)
      h.segments[6 * k + 3 + (uint32_t)c] = k < points ? h.segments[6 * k + (uint32_t)c] : (float)tu_uniform(-1, 1);
    h.segment_handles[k] = k;
  }
  return h;
}

static df_mesh cloud(size_t n) {
  df_mesh m = {n, 0, malloc(12 * (n ? n : 1)), NULL, NULL, NULL};
  for (size_t i = 0; i < 3 * n; ++i) m.positions[i] = (float)tu_uniform(-1.5, 1.5);
  return m;
}

static void offsets_of(const df_weight_handles *h, uint32_t *off) {
  memset(off, 0, sizeof(uint32_t) * (h->handle_count + 1));
  for (size_t s = 0; s < h->segment_count; ++s) off[h->segment_handles[s] + 1] = (uint32_t)s + 1;
}

static void test_distance_kernel_vs_reference(void **state) {
  (void)state;
  /* one segment per handle (the float8 lane kernel), and last a random
     skeleton whose joints have up to several bones (the segment loop) */
  static const size_t sizes[][3] = {{1, 1, 0}, {37, 3, 2}, {1000, 10, 10}, {333, 40, 30}, {500, 0, 0}};
  for (size_t t = 0; t < sizeof sizes / sizeof sizes[0]; ++t) {
    if (tu_small() && t > 1 && t < 4) continue; /* under Oclgrind */
    const size_t n = sizes[t][0];
    df_weight_handles h;
    if (t == 4) {
      float heads[36];
      int32_t parents[12];
      char nm[12][16], *names[12];
      for (int j = 0; j < 12; ++j) {
        for (int c = 0; c < 3; ++c) heads[3 * j + c] = (float)tu_uniform(-1, 1);
        parents[j] = j ? (int32_t)tu_below((uint32_t)j) : -1;
        snprintf(nm[j], sizeof nm[j], "j%d", j), names[j] = nm[j];
      }
      const df_skeleton sk = {12, names, parents, heads};
      assert_int_equal(df_weight_handles_from_skeleton(NULL, &sk, &h), DF_OK);
      assert_true(h.segment_count > h.handle_count); /* else the lane kernel would run */
    } else {
      h = random_handles((uint32_t)sizes[t][1], (uint32_t)sizes[t][2]);
    }
    const uint32_t H = h.handle_count;
    df_mesh m = cloud(n);
    uint32_t *off = malloc(sizeof(uint32_t) * (H + 1));
    offsets_of(&h, off);
    const df_ref_handles rh = {H, h.segments, off};
    double diag = 0;
    {
      double lo[3] = {1e30, 1e30, 1e30}, hi[3] = {-1e30, -1e30, -1e30};
      for (size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c)
          lo[c] = fmin(lo[c], m.positions[3 * i + (size_t)c]), hi[c] = fmax(hi[c], m.positions[3 * i + (size_t)c]);
      for (int c = 0; c < 3; ++c) diag += (hi[c] - lo[c]) * (hi[c] - lo[c]);
      diag = diag > 0 ? sqrt(diag) : 1;
    }
    for (int method = DF_WEIGHTS_NEAREST; method <= DF_WEIGHTS_IDW; ++method)
      for (int c = 0; c < 2; ++c) {
        float *w = tu_poisoned(n * H), *r = malloc(sizeof(float) * n * H);
        const df_weights_desc d = {&m,   &h, (df_weights_method)method, t == 3 ? 3.0 : 0, t == 3 ? 1e-3 : 0, 0, 0, 0,
                                   NULL, DF_WEIGHTS_SOLVER_AUTO};
        df_weights_report rep;
        assert_int_equal(df_weights(ctx_of(c), &d, w, &rep), DF_OK);
        double e = 0;
        for (size_t p = 0; p < n; ++p) {
          df_ref_distance_weights(&rh, m.positions + 3 * p, method == DF_WEIGHTS_NEAREST, t == 3 ? 3.0 : 2.0,
                                  t == 3 ? 1e-3 : 1e-6, 1.0 / diag, r + p * H);
          if (method == DF_WEIGHTS_NEAREST) {
            /* a float tie may pick another handle: then it must be as near */
            double dist[128];
            df_ref_handle_distances(&rh, m.positions + 3 * p, dist);
            uint32_t got = H;
            for (uint32_t k = 0; k < H; ++k) {
              assert_true(w[p * H + k] == 0.0f || w[p * H + k] == 1.0f);
              if (w[p * H + k] == 1.0f) got = k;
            }
            assert_true(got < H);
            double best = dist[0];
            for (uint32_t k = 1; k < H; ++k) best = fmin(best, dist[k]);
            if (!(dist[got] <= best + 1e-6 * (1 + best)))
              fail_msg("size %zu point %zu: nearest handle %u at %.9g, the nearest is at %.9g", t, p, got, dist[got], best);
          } else {
            for (uint32_t k = 0; k < H; ++k) e = tu_max(e, fabs((double)w[p * H + k] - r[p * H + k]));
          }
        }
        if (!(e <= 2e-5)) fail_msg("size %zu backend %d: IDW differs from the reference by %.3g", t, c, e);
        assert_true(rep.partition_error <= 1e-5);
        assert_true(rep.min_weight >= 0);
        free(w), free(r);
      }
    free(off);
    df_weight_handles_free(&h);
    df_mesh_free(&m);
  }
}

/* An exact tie goes to the lower handle, on both backends. */
static void test_nearest_tie(void **state) {
  (void)state;
  const float hp[9] = {-1, 0, 0, 1, 0, 0, 0, 3, 0}, x[6] = {0, 0, 0, 0, 0, 0.5f};
  df_weight_handles h;
  assert_int_equal(df_weight_handles_from_points(NULL, hp, 3, &h), DF_OK);
  df_mesh m = {2, 0, (float *)x, NULL, NULL, NULL};
  for (int c = 0; c < 2; ++c) {
    float w[6];
    const df_weights_desc d = {&m, &h, DF_WEIGHTS_NEAREST, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
    assert_int_equal(df_weights(ctx_of(c), &d, w, NULL), DF_OK);
    for (int v = 0; v < 2; ++v)
      if (!(w[3 * v] == 1 && w[3 * v + 1] == 0 && w[3 * v + 2] == 0))
        fail_msg("backend %d point %d: the tie gave %g %g %g", c, v, w[3 * v], w[3 * v + 1], w[3 * v + 2]);
  }
  df_weight_handles_free(&h);
}

/* Point handles at given vertices of a tube. */
static df_weight_handles handles_at(const df_mesh *m, const uint32_t *verts, uint32_t count) {
  float *p = malloc(12 * (size_t)count);
  for (uint32_t k = 0; k < count; ++k) memcpy(p + 3 * k, m->positions + 3 * (size_t)verts[k], 12);
  df_weight_handles h;
  assert_int_equal(df_weight_handles_from_points(NULL, p, count, &h), DF_OK);
  free(p);
  return h;
}

static void test_partition_and_kronecker(void **state) {
  (void)state;
  df_mesh m = tu_tube(12, 16);
  const uint32_t verts[4] = {3, 5 * 16 + 8, 11 * 16 + 1, 8 * 16 + 12};
  df_weight_handles h = handles_at(&m, verts, 4);
  const size_t n = m.vertex_count;
  /* c: the backend (c % 2) and the solver (c / 2: direct, CG) */
  for (int method = DF_WEIGHTS_NEAREST; method <= DF_WEIGHTS_TRIHARMONIC; ++method)
    for (int c = 0; c < 4; ++c) {
      float *w = tu_poisoned(n * 4);
      const df_weights_solver sv = c < 2 ? DF_WEIGHTS_SOLVER_DIRECT : DF_WEIGHTS_SOLVER_CG;
      const df_weights_desc d = {&m, &h, (df_weights_method)method, 0, 0, 0, 1e-9, 0, NULL, sv};
      df_weights_report rep;
      assert_int_equal(df_weights(ctx_of(c % 2), &d, w, &rep), DF_OK);
      for (size_t v = 0; v < n; ++v) {
        double s = 0;
        for (int k = 0; k < 4; ++k) s += w[4 * v + (size_t)k];
        if (!(fabs(s - 1) <= 2e-5)) fail_msg("method %d backend %d: vertex %zu's weights sum to %.9g", method, c, v, s);
      }
      for (int k = 0; k < 4; ++k)
        for (int q = 0; q < 4; ++q) {
          const double want = k == q, got = w[4 * (size_t)verts[k] + (size_t)q];
          if (!(fabs(got - want) <= (method == DF_WEIGHTS_IDW ? 1e-4 : 0)))
            fail_msg("method %d backend %d: handle %d's vertex has weight %.9g for handle %d", method, c, k, got, q);
        }
      if (method == DF_WEIGHTS_HARMONIC || method == DF_WEIGHTS_IDW) assert_true(rep.min_weight >= -1e-6);
      if (method >= DF_WEIGHTS_HARMONIC) {
        assert_int_equal(rep.fixed_vertices, 4);
        assert_int_equal(rep.fewest_fixed, 1);
        assert_true(rep.solver_residual <= (sv == DF_WEIGHTS_SOLVER_DIRECT ? 1e-12 : 1e-9));
        assert_true(sv == DF_WEIGHTS_SOLVER_CG ? rep.solver_iterations > 0 : rep.solver_iterations == 0);
      }
      free(w);
    }
  df_weight_handles_free(&h);
  df_mesh_free(&m);
}

/* Q = L (M^-1 L)^(k-1) dense, from the library's own L and M (checked in
 * test_laplacian), and W_f = -Q_ff^-1 Q_fc W_c by LAPACK's Cholesky,
 * on a surface (a tube) and in a volume (a jittered tet box). */
static void against_dense(int volume) {
  df_mesh m = {0};
  df_tetmesh tm = {0};
  if (volume) {
    assert_int_equal(df_tetmesh_box(3, 2, 2, 0.5f, &tm), DF_OK);
    for (size_t i = 0; i < 3 * tm.vertex_count; ++i) tm.positions[i] += (float)tu_uniform(-0.05, 0.05);
    m = (df_mesh){tm.vertex_count, 0, tm.positions, NULL, NULL, NULL};
  } else {
    m = tu_tube(7, 9);
  }
  const size_t n = m.vertex_count;
  const uint32_t tube_verts[3] = {0, 3 * 9 + 4, 6 * 9 + 7}, box_verts[3] = {0, 17, (uint32_t)n - 1};
  const uint32_t *verts = volume ? box_verts : tube_verts;
  df_weight_handles h = handles_at(&m, verts, 3);
  df_csr L;
  double *mass = malloc(sizeof(double) * n), *Ld = calloc(n * n, sizeof(double)), *Q = calloc(n * n, sizeof(double)),
         *T = malloc(sizeof(double) * n * n);
  if (volume) {
    assert_int_equal(df_tetmesh_laplacian(NULL, &tm, &L, NULL), DF_OK);
    assert_int_equal(df_tetmesh_mass(NULL, &tm, mass), DF_OK);
  } else {
    assert_int_equal(df_laplacian(NULL, &m, DF_LAPLACIAN_COTAN, &L, NULL), DF_OK);
    assert_int_equal(df_mass_matrix(NULL, &m, DF_MASS_VORONOI_MIXED, mass), DF_OK);
  }
  for (size_t i = 0; i < n; ++i)
    for (uint32_t p = L.row_offsets[i]; p < L.row_offsets[i + 1]; ++p) Ld[i * n + L.col_indices[p]] = L.values[p];
  for (int order = 1; order <= 3; ++order) {
    if (order == 1) memcpy(Q, Ld, sizeof(double) * n * n);
    else { /* Q = L M^-1 Q */
      for (size_t i = 0; i < n; ++i)
        for (size_t j = 0; j < n; ++j) {
          double s = 0;
          for (size_t k = 0; k < n; ++k) s += Ld[i * n + k] / mass[k] * Q[k * n + j];
          T[i * n + j] = s;
        }
      memcpy(Q, T, sizeof(double) * n * n);
    }
    /* the free vertices are every vertex but the three */
    size_t nf = 0, *fr = malloc(sizeof(size_t) * n);
    for (size_t v = 0; v < n; ++v)
      if (v != verts[0] && v != verts[1] && v != verts[2]) fr[nf++] = v;
    double *A = malloc(sizeof(double) * nf * nf), *B = malloc(sizeof(double) * nf * 3);
    for (size_t i = 0; i < nf; ++i) {
      for (size_t j = 0; j < nf; ++j) A[i * nf + j] = 0.5 * (Q[fr[i] * n + fr[j]] + Q[fr[j] * n + fr[i]]);
      for (int k = 0; k < 3; ++k) B[i * 3 + (size_t)k] = -Q[fr[i] * n + verts[k]];
    }
    assert_int_equal(LAPACKE_dposv(LAPACK_ROW_MAJOR, 'U', (lapack_int)nf, 3, A, (lapack_int)nf, B, 3), 0);
    for (int c = 0; c < 4; ++c) { /* the backend (c % 2) and the solver (c / 2: direct, CG) */
      float *w = tu_poisoned(n * 3);
      const df_weights_solver sv = c < 2 ? DF_WEIGHTS_SOLVER_DIRECT : DF_WEIGHTS_SOLVER_CG;
      const df_weights_desc d = {volume ? NULL : &m, &h, (df_weights_method)(DF_WEIGHTS_HARMONIC + order - 1), 0, 0, 0,
                                 1e-10, 0, volume ? &tm : NULL, sv};
      assert_int_equal(df_weights(ctx_of(c % 2), &d, w, NULL), DF_OK);
      double e = 0, scale = 0;
      for (size_t i = 0; i < nf; ++i)
        for (int k = 0; k < 3; ++k)
          e = tu_max(e, fabs(w[3 * fr[i] + (size_t)k] - B[3 * i + (size_t)k])), scale = fmax(scale, fabs(B[3 * i + (size_t)k]));
      /* float weights: a few ulps of the largest */
      if (!(e <= 1e-6 * fmax(scale, 1)))
        fail_msg("order %d backend %d solver %d: %.3g from the dense solve", order, c % 2, c / 2, e);
      free(w);
    }
    free(fr), free(A), free(B);
  }
  free(mass), free(Ld), free(Q), free(T);
  df_csr_free(&L);
  df_weight_handles_free(&h);
  if (volume) df_tetmesh_free(&tm);
  else df_mesh_free(&m);
}

static void test_against_dense_solve(void **state) {
  (void)state;
  against_dense(0);
  against_dense(1);
}

/* BBW on a tube whose biharmonic weights overshoot: bounds and partition
 * of unity, the handles' vertices, an energy above the unconstrained one,
 * and the KKT conditions of the QP checked from a dense Q: at each free
 * vertex the gradient g_h = (Q W)_h is one value on the handles with
 * w_h > 0 and no smaller on the others. */
static void test_bbw(void **state) {
  (void)state;
  df_mesh m = tu_tube(10, 12);
  const size_t n = m.vertex_count;
  const uint32_t verts[4] = {2, 4 * 12 + 7, 9 * 12 + 3, 6 * 12 + 11}, H = 4;
  df_weight_handles h = handles_at(&m, verts, H);
  df_csr L;
  assert_int_equal(df_laplacian(NULL, &m, DF_LAPLACIAN_COTAN, &L, NULL), DF_OK);
  double *mass = malloc(sizeof(double) * n), *Ld = calloc(n * n, sizeof(double)), *Q = calloc(n * n, sizeof(double));
  assert_int_equal(df_mass_matrix(NULL, &m, DF_MASS_VORONOI_MIXED, mass), DF_OK);
  for (size_t i = 0; i < n; ++i)
    for (uint32_t p = L.row_offsets[i]; p < L.row_offsets[i + 1]; ++p) Ld[i * n + L.col_indices[p]] = L.values[p];
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j) {
      double s = 0;
      for (size_t k = 0; k < n; ++k) s += Ld[i * n + k] / mass[k] * Ld[k * n + j];
      Q[i * n + j] = s;
    }
  /* c: CG on the reference, CG on the device, the direct solver */
  float *wb[3];
  for (int c = 0; c < 3; ++c) {
    float *w = tu_poisoned(n * H), *wh = tu_poisoned(n * H);
    df_weights_report rb, rh;
    const df_weights_solver sv = c < 2 ? DF_WEIGHTS_SOLVER_CG : DF_WEIGHTS_SOLVER_DIRECT;
    const df_weights_desc dh = {&m, &h, DF_WEIGHTS_BIHARMONIC, 0, 0, 0, 1e-9, 0, NULL, sv},
                          db = {&m, &h, DF_WEIGHTS_BBW, 0, 0, 0, 1e-6, 5000, NULL, sv};
    assert_int_equal(df_weights(ctx_of(c % 2), &dh, wh, &rh), DF_OK);
    assert_true(rh.min_weight < -1e-3); /* the bounds matter here */
    assert_int_equal(df_weights(ctx_of(c % 2), &db, w, &rb), DF_OK);
    assert_true(rb.min_weight >= 0 && rb.max_weight <= 1);
    assert_true(rb.partition_error <= 1e-6);
    assert_true(rb.outer_iterations > 1 && rb.primal_residual <= 1e-6 && rb.dual_residual <= 1e-6);
    assert_true(rb.violation <= 1e-4);
    if (sv == DF_WEIGHTS_SOLVER_DIRECT) /* the last W step's true residual, exact solves */
      assert_true(rb.solver_iterations == 0 && rb.solver_residual > 0 && rb.solver_residual <= 1e-12);
    if (!(rb.energy >= rh.energy * (1 - 1e-6))) fail_msg("BBW energy %.9g below the unconstrained %.9g", rb.energy, rh.energy);
    for (uint32_t k = 0; k < H; ++k)
      for (uint32_t q = 0; q < H; ++q) assert_true(w[verts[k] * H + q] == (k == q ? 1.0f : 0.0f));
    /* KKT */
    double gscale = 0, worst = 0;
    double *g = malloc(sizeof(double) * n * H);
    for (size_t i = 0; i < n; ++i)
      for (uint32_t q = 0; q < H; ++q) {
        double s = 0;
        for (size_t j = 0; j < n; ++j) s += Q[i * n + j] * w[j * H + q];
        g[i * H + q] = s, gscale = fmax(gscale, fabs(s));
      }
    for (size_t i = 0; i < n; ++i) {
      int fixedv = 0;
      for (uint32_t k = 0; k < H; ++k) fixedv |= verts[k] == i;
      if (fixedv) continue;
      double lam = 0, top = -1;
      for (uint32_t q = 0; q < H; ++q) /* lambda from the largest weight's gradient */
        if (w[i * H + q] > top) top = w[i * H + q], lam = g[i * H + q];
      for (uint32_t q = 0; q < H; ++q) {
        const double r = g[i * H + q] - lam;
        if (w[i * H + q] > 1e-3) worst = fmax(worst, fabs(r)); /* active: equal */
        else if (w[i * H + q] <= 0) worst = fmax(worst, -r); /* at the bound: no smaller */
      }
    }
    if (!(worst <= 1e-3 * gscale)) fail_msg("backend %d: KKT violated by %.3g (gradient scale %.3g)", c, worst, gscale);
    free(g), free(wh);
    wb[c] = w;
  }
  for (int c = 1; c < 3; ++c) {
    double e = 0;
    for (size_t i = 0; i < n * H; ++i) e = tu_max(e, fabs(wb[0][i] - wb[c][i]));
    if (!(e <= 1e-3))
      fail_msg("BBW by %s and by CG on the reference differ by %.3g", c == 1 ? "the device" : "the direct solver", e);
  }
  /* too few iterations: NOT_CONVERGED, the weights still feasible */
  const df_weights_desc d1 = {&m, &h, DF_WEIGHTS_BBW, 0, 0, 0, 1e-9, 2, NULL, DF_WEIGHTS_SOLVER_AUTO};
  df_weights_report r1;
  assert_int_equal(df_weights(tu_ref_ctx, &d1, wb[0], &r1), DF_ERR_NOT_CONVERGED);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "2 ADMM iterations left the primal residual"));
  assert_true(r1.min_weight >= 0 && r1.max_weight <= 1 && r1.partition_error <= 1e-6 && r1.outer_iterations == 2);
  free(wb[0]), free(wb[1]), free(wb[2]);
  free(mass), free(Ld), free(Q);
  df_csr_free(&L);
  df_weight_handles_free(&h);
  df_mesh_free(&m);
}

static void test_rigid_invariance(void **state) {
  (void)state;
  df_mesh m = tu_tube(10, 12), moved = tu_tube(10, 12);
  const size_t n = m.vertex_count;
  /* a skeleton up the tube's axis: root at the bottom, two bones */
  const float heads[9] = {0, 0.1f, 0, 0, 1.0f, 0, 0, 1.6f, 0};
  const int32_t parents[3] = {-1, 0, 1};
  char n0[] = "a", n1[] = "b", n2[] = "c", *names[3] = {n0, n1, n2};
  df_skeleton sk = {3, names, (int32_t *)parents, (float *)heads}, sk2 = sk;
  double r[9];
  tu_random_rotation(r);
  const double t[3] = {3, -2, 0.5};
  float heads2[9];
  for (size_t i = 0; i < n + 3; ++i) {
    const float *x = i < n ? m.positions + 3 * i : heads + 3 * (i - n);
    float *y = i < n ? moved.positions + 3 * i : heads2 + 3 * (i - n);
    for (int a = 0; a < 3; ++a) y[a] = (float)(r[3 * a] * x[0] + r[3 * a + 1] * x[1] + r[3 * a + 2] * x[2] + t[a]);
  }
  sk2.heads = heads2;
  df_weight_handles h, h2;
  assert_int_equal(df_weight_handles_from_skeleton(NULL, &sk, &h), DF_OK);
  assert_int_equal(df_weight_handles_from_skeleton(NULL, &sk2, &h2), DF_OK);
  /* the leaf's segment continues its parent's bone */
  assert_int_equal(h.segment_count, 3);
  assert_true(fabsf(h.segments[6 * 2 + 4] - 2.2f) < 1e-6f);
  static const df_weights_method ms[4] = {DF_WEIGHTS_IDW, DF_WEIGHTS_HARMONIC, DF_WEIGHTS_BIHARMONIC,
                                          DF_WEIGHTS_GEODESIC};
  for (int k = 0; k < 4; ++k)
    for (int c = 0; c < 2; ++c) {
      float *w = tu_poisoned(3 * n), *w2 = tu_poisoned(3 * n);
      /* the reference with the default (direct) solver, the device with CG */
      const df_weights_solver sv = c ? DF_WEIGHTS_SOLVER_CG : DF_WEIGHTS_SOLVER_AUTO;
      const df_weights_desc d = {&m, &h, ms[k], 0, 0, 0, 1e-9, 0, NULL, sv},
                            d2 = {&moved, &h2, ms[k], 0, 0, 0, 1e-9, 0, NULL, sv};
      df_weights_report rep;
      assert_int_equal(df_weights(ctx_of(c), &d, w, &rep), DF_OK);
      assert_int_equal(df_weights(ctx_of(c), &d2, w2, NULL), DF_OK);
      double e = 0;
      for (size_t i = 0; i < 3 * n; ++i) e = tu_max(e, fabs(w[i] - w2[i]));
      if (!(e <= 1e-4)) fail_msg("method %d backend %d: a rigid motion changes the weights by %.3g", ms[k], c, e);
      /* the bottom ring belongs to the root, the top ring to the leaf */
      if (ms[k] != DF_WEIGHTS_IDW) {
        assert_true(rep.fewest_fixed > 0 && rep.fixed_vertices > 0);
        assert_true(w[3 * 0 + 0] == 1.0f && w[3 * (n - 1) + 2] == 1.0f);
      }
      free(w), free(w2);
    }
  df_weight_handles_free(&h), df_weight_handles_free(&h2);
  df_mesh_free(&m), df_mesh_free(&moved);
}

static void test_prune(void **state) {
  (void)state;
  /* 3 vertices x 6 handles, one with negative entries, one all <= 0 */
  const float dense[18] = {0.05f, 0.4f, 0.3f, 0.15f, 0.1f, 0.0f, -0.2f, 0.6f, 0.6f, 0.0f, 0.0f, 0.0f,
                           -1.0f, -0.5f, 0.0f, 0.0f, 0.0f, 0.0f};
  const float rest[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  float pose[72];
  for (int k = 0; k < 6; ++k) {
    const float axis[3] = {0, 0, 1}, origin[3] = {0, 0, 0};
    assert_int_equal(df_affine_rotation(pose + 12 * k, axis, 0.3f * (float)k, origin), DF_OK);
  }
  uint16_t j[9];
  float w[9];
  df_weights_prune_report rep;
  const df_weights_prune_desc d = {3, 6, dense, 3, DF_QUANTISE_NONE, rest, pose};
  assert_int_equal(df_weights_prune(NULL, &d, j, w, &rep), DF_OK);
  assert_int_equal(j[0], 1), assert_int_equal(j[1], 2), assert_int_equal(j[2], 3);
  assert_true(fabs(w[0] - 0.4 / 0.85) < 1e-6 && fabs(w[1] - 0.3 / 0.85) < 1e-6 && fabs(w[2] - 0.15 / 0.85) < 1e-6);
  assert_int_equal(j[3], 1), assert_int_equal(j[4], 2); /* the tie goes to the lower handle */
  assert_true(fabs(w[3] - 0.5) < 1e-7 && w[5] == 0.0f);
  assert_true(w[6] == 1.0f && w[7] == 0.0f && w[8] == 0.0f); /* all <= 0: weight 1 on the largest (0, handle 2) */
  assert_int_equal(j[6], 2);
  assert_true(fabs(rep.max_dropped - 0.15 / 1.0) < 1e-6);
  /* the reported error, recomputed: vertex 0 is where the dropped mass is */
  double emax = 0, se = 0;
  for (int v = 0; v < 3; ++v) {
    double a[3] = {0, 0, 0}, b[3] = {0, 0, 0};
    for (int h = 0; h < 6; ++h)
      for (int r = 0; r < 3; ++r) {
        const float *m = pose + 12 * h;
        const double y = m[4 * r] * rest[3 * v] + m[4 * r + 1] * rest[3 * v + 1] + m[4 * r + 2] * rest[3 * v + 2] + m[4 * r + 3];
        a[r] += dense[6 * v + h] * y;
        for (int q = 0; q < 3; ++q)
          if (j[3 * v + q] == h) b[r] += w[3 * v + q] * y;
      }
    const double e2 = (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]);
    emax = fmax(emax, sqrt(e2)), se += e2;
  }
  assert_true(emax > 0.01 && fabs(rep.max_error - emax) < 1e-6 && fabs(rep.rms_error - sqrt(se / 3)) < 1e-6);
  /* quantised: the units sum exactly to 255 / 65535 */
  for (int q = DF_QUANTISE_UNORM8; q <= DF_QUANTISE_UNORM16; ++q) {
    const double one = q == DF_QUANTISE_UNORM8 ? 255 : 65535;
    const df_weights_prune_desc dq = {3, 6, dense, 3, (df_weights_quantise)q, NULL, NULL};
    assert_int_equal(df_weights_prune(NULL, &dq, j, w, &rep), DF_OK);
    for (int v = 0; v < 3; ++v) {
      long units = 0;
      for (int k = 0; k < 3; ++k) {
        const double u = w[3 * v + k] * one;
        assert_true(fabs(u - floor(u + 0.5)) < 1e-3);
        units += (long)floor(u + 0.5);
      }
      assert_int_equal(units, (long)one);
    }
    assert_true(fabs(w[0] - 0.4 / 0.85) <= 1 / one);
  }
  /* eight influences: the padding past six handles is joint 0, weight 0 */
  uint16_t j8[24];
  float w8[24];
  const df_weights_prune_desc d8 = {3, 6, dense, 8, DF_QUANTISE_NONE, NULL, NULL};
  assert_int_equal(df_weights_prune(NULL, &d8, j8, w8, &rep), DF_OK);
  assert_true(j8[6] == 0 && w8[6] == 0 && j8[7] == 0 && w8[7] == 0);
  assert_true(rep.max_dropped == 0);
}

static char dir[256];

static const char *tmp_path(const char *name) {
  static char p[512];
  snprintf(p, sizeof p, "%s/%s", dir, name);
  return p;
}

static df_status read_skeleton_text(const char *text, df_skeleton *sk) {
  FILE *f = fopen(tmp_path("s.txt"), "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
  return df_skeleton_read(tu_ref_ctx, tmp_path("s.txt"), sk);
}

static void test_skeleton_files(void **state) {
  (void)state;
  df_skeleton sk, back;
  assert_int_equal(read_skeleton_text("# a chain\njoint hips - 0 1 0\njoint spine hips 0 1.5 0  # comment\n"
                                      "joint leg.L hips 0.2 0.9 0\n",
                                      &sk),
                   DF_OK);
  assert_int_equal(sk.joint_count, 3);
  assert_string_equal(sk.names[2], "leg.L");
  assert_int_equal(sk.parents[0], -1), assert_int_equal(sk.parents[1], 0), assert_int_equal(sk.parents[2], 0);
  assert_true(sk.heads[4] == 1.5f);
  assert_int_equal(df_skeleton_write(tu_ref_ctx, tmp_path("w.txt"), &sk), DF_OK);
  assert_int_equal(df_skeleton_read(tu_ref_ctx, tmp_path("w.txt"), &back), DF_OK);
  assert_int_equal(back.joint_count, 3);
  assert_memory_equal(back.heads, sk.heads, 36);
  assert_memory_equal(back.parents, sk.parents, 12);
  df_skeleton_free(&back);
  df_weight_handles h;
  assert_int_equal(df_weight_handles_from_skeleton(NULL, &sk, &h), DF_OK);
  /* hips: its two bones; spine and leg.L: leaves continuing their bones */
  assert_int_equal(h.handle_count, 3), assert_int_equal(h.segment_count, 4);
  assert_int_equal(h.segment_handles[0], 0), assert_int_equal(h.segment_handles[1], 0);
  assert_true(h.segments[6 * 2 + 4] == 2.0f);
  df_weight_handles_free(&h);
  df_skeleton_free(&sk);
  static const struct {
    const char *text, *message;
    df_status st;
  } bad[] = {
      {"joint a - 0 0 0\njoint b x 0 0 0\n", "s.txt:2: parent 'x' of joint 'b' is not a joint of an earlier line", DF_ERR_IO},
      {"joint a - 0 0 0\njoint a a 0 0 0\n", "s.txt:2: joint 'a' is named twice", DF_ERR_IO},
      {"joint a - 0 0\n", "s.txt:1: expected 'joint NAME PARENT x y z'", DF_ERR_IO},
      {"joint a - 0 0 0 7\n", "s.txt:1: expected 'joint NAME PARENT x y z'", DF_ERR_IO},
      {"bone a - 0 0 0\n", "s.txt:1: expected", DF_ERR_IO},
      {"joint a b - 0 0 0\n", "s.txt:1: expected", DF_ERR_IO},
      {"joint a - 0 nan 0\n", "s.txt:1: joint 'a': its head is not a finite float", DF_ERR_NON_FINITE},
      {"joint a - 0 1e39 0\n", "s.txt:1: joint 'a': its head is not a finite float", DF_ERR_NON_FINITE},
      {"joint a/b - 0 0 0\n", "s.txt:1: joint name 'a/b'", DF_ERR_IO},
      {"# nothing\n", "s.txt: no joints", DF_ERR_IO},
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
    assert_int_equal(read_skeleton_text(bad[i].text, &sk), bad[i].st);
    if (!strstr(df_last_error(tu_ref_ctx), bad[i].message))
      fail_msg("case %zu: message '%s' lacks '%s'", i, df_last_error(tu_ref_ctx), bad[i].message);
    assert_int_equal(sk.joint_count, 0);
  }
  /* a name past the bound */
  char big[200];
  snprintf(big, sizeof big, "joint %064d - 0 0 0\n", 1);
  assert_int_equal(read_skeleton_text(big, &sk), DF_ERR_IO);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "joint name"));
}

/* The skinned glTF read back: same skeleton, the rest pose reproduces the
 * mesh, and a posed joint moves the vertices as LBS with the written
 * weights (dequantised) says. */
static void test_skinned_gltf(void **state) {
  (void)state;
  df_mesh m = tu_tube(10, 12);
  const size_t n = m.vertex_count;
  const float heads[9] = {0, 0.1f, 0, 0, 1.0f, 0, 0, 1.6f, 0};
  const int32_t parents[3] = {-1, 0, 1};
  char n0[] = "root", n1[] = "mid", n2[] = "tip", *names[3] = {n0, n1, n2};
  const df_skeleton sk = {3, names, (int32_t *)parents, (float *)heads};
  df_weight_handles h;
  assert_int_equal(df_weight_handles_from_skeleton(NULL, &sk, &h), DF_OK);
  float *w = malloc(sizeof(float) * 3 * n), *kw = malloc(sizeof(float) * 4 * n);
  uint16_t *kj = malloc(sizeof(uint16_t) * 4 * n);
  /* bounded weights: nothing to clamp, so the written ones differ from the
     dense ones by the quantisation alone */
  const df_weights_desc d = {&m, &h, DF_WEIGHTS_BBW, 0, 0, 0, 1e-6, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
  assert_int_equal(df_weights(tu_ref_ctx, &d, w, NULL), DF_OK);
  for (int q = DF_QUANTISE_NONE; q <= DF_QUANTISE_UNORM16; ++q) {
    const df_weights_prune_desc pd = {n, 3, w, 4, (df_weights_quantise)q, NULL, NULL};
    assert_int_equal(df_weights_prune(NULL, &pd, kj, kw, NULL), DF_OK);
    const df_skinned_mesh sm = {"tube", n, m.face_count, m.positions, NULL, m.face_indices, 4, kj, kw,
                                (df_weights_quantise)q, &sk, NULL, 0, NULL};
    assert_int_equal(df_skinned_mesh_write_gltf(tu_ref_ctx, tmp_path("t.glb"), &sm), DF_OK);
    df_gltf *g = NULL;
    assert_int_equal(df_gltf_read(tu_ref_ctx, tmp_path("t.glb"), &g), DF_OK);
    for (uint32_t space = 0; space < 2; ++space) { /* world and bind space agree at the identity rest pose */
      df_skeleton back;
      assert_int_equal(df_gltf_skeleton(g, 0, space ? DF_SKELETON_BIND_SPACE : 0, &back), DF_OK);
      assert_int_equal(back.joint_count, 3);
      for (int j = 0; j < 3; ++j) {
        assert_string_equal(back.names[j], names[j]);
        assert_int_equal(back.parents[j], parents[j]);
        for (int c = 0; c < 3; ++c) assert_true(fabsf(back.heads[3 * j + c] - heads[3 * j + c]) < 1e-6f);
      }
      df_skeleton_free(&back);
    }
    /* turn "mid" 0.5 rad about z: LBS with its parent's identity */
    uint32_t node;
    assert_int_equal(df_gltf_find_node(g, "mid", &node), DF_OK);
    const float t[3] = {0, 0.9f, 0}, rq[4] = {0, 0, (float)sin(0.25), (float)cos(0.25)}, s1[3] = {1, 1, 1};
    assert_int_equal(df_gltf_set_node_trs(g, node, t, rq, s1), DF_OK);
    assert_int_equal(df_gltf_pose(g, DF_SKIN_LBS), DF_OK);
    df_gltf_draw dr;
    assert_int_equal(df_gltf_get_draw(g, 0, &dr), DF_OK);
    assert_int_equal(dr.vertex_count, n);
    float rot[12];
    const float axis[3] = {0, 0, 1};
    assert_int_equal(df_affine_rotation(rot, axis, 0.5f, heads + 3), DF_OK);
    double e = 0;
    for (size_t v = 0; v < n; ++v) {
      const float *x = m.positions + 3 * v;
      double y[3] = {0, 0, 0};
      for (int k = 0; k < 4; ++k) {
        const int moves = kj[4 * v + (size_t)k] >= 1; /* mid and tip turn, root stays */
        for (int r = 0; r < 3; ++r)
          y[r] += kw[4 * v + (size_t)k] *
                  (moves ? rot[4 * r] * x[0] + rot[4 * r + 1] * x[1] + rot[4 * r + 2] * x[2] + rot[4 * r + 3] : x[r]);
      }
      for (int r = 0; r < 3; ++r) e = tu_max(e, fabs(dr.positions[3 * v + (size_t)r] - y[r]));
      /* against LBS with the dense weights: within sum |w_written - w_dense| x the farthest
         a joint takes the vertex (the quantisation error), to float */
      double yd[3] = {0, 0, 0}, dw = 0, reach = 0;
      for (uint32_t k = 0; k < 3; ++k) {
        double yk[3];
        for (int r = 0; r < 3; ++r)
          yk[r] = k >= 1 ? rot[4 * r] * x[0] + rot[4 * r + 1] * x[1] + rot[4 * r + 2] * x[2] + rot[4 * r + 3] : x[r];
        double wk = 0;
        for (int q2 = 0; q2 < 4; ++q2)
          if (kj[4 * v + (size_t)q2] == k) wk += kw[4 * v + (size_t)q2];
        dw += fabs(wk - w[3 * v + k]);
        reach = fmax(reach, sqrt(yk[0] * yk[0] + yk[1] * yk[1] + yk[2] * yk[2]));
        for (int r = 0; r < 3; ++r) yd[r] += w[3 * v + k] * yk[r];
      }
      const double ed = sqrt((dr.positions[3 * v] - yd[0]) * (dr.positions[3 * v] - yd[0]) +
                             (dr.positions[3 * v + 1] - yd[1]) * (dr.positions[3 * v + 1] - yd[1]) +
                             (dr.positions[3 * v + 2] - yd[2]) * (dr.positions[3 * v + 2] - yd[2]));
      if (!(ed <= dw * reach + 1e-5))
        fail_msg("quantise %d vertex %zu: %.3g from dense LBS, the weights' change allows %.3g", q, v, ed, dw * reach);
      if (q == DF_QUANTISE_NONE) assert_true(dw < 1e-6);
      else assert_true(dw <= 3 * 1.0 / (q == DF_QUANTISE_UNORM8 ? 255 : 65535));
    }
    if (!(e <= 1e-5)) fail_msg("quantise %d: the posed glTF is %.3g from LBS with the written weights", q, e);
    df_gltf_destroy(g);
  }
  /* bad skinned meshes: nothing written */
  unlink(tmp_path("bad.glb"));
  float keep[4];
  memcpy(keep, kw, 16);
  for (int k = 0; k < 4; ++k) kw[k] = 0.1f;
  df_skinned_mesh bad = {"tube", n, m.face_count, m.positions, NULL, m.face_indices, 4, kj, kw, DF_QUANTISE_NONE,
                         &sk, NULL, 0, NULL};
  assert_int_equal(df_skinned_mesh_write_gltf(tu_ref_ctx, tmp_path("bad.glb"), &bad), DF_ERR_ZERO_WEIGHTS);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "vertex 0's weights sum to"));
  memcpy(kw, keep, 16);
  kj[5] = 3;
  assert_int_equal(df_skinned_mesh_write_gltf(tu_ref_ctx, tmp_path("bad.glb"), &bad), DF_ERR_JOINT_INDEX);
  assert_int_equal(access(tmp_path("bad.glb"), F_OK), -1);
  free(w), free(kw), free(kj);
  df_weight_handles_free(&h);
  df_mesh_free(&m);
}

/* sm written to NAME and read back, posed at rest; *err is the largest
 * distance of a posed coordinate from sm's positions. */
static df_gltf *written_at_rest(const df_skinned_mesh *sm, const char *name, double *err) {
  df_gltf *g = NULL;
  assert_int_equal(df_skinned_mesh_write_gltf(tu_ref_ctx, tmp_path(name), sm), DF_OK);
  assert_int_equal(df_gltf_read(tu_ref_ctx, tmp_path(name), &g), DF_OK);
  assert_int_equal(df_gltf_pose(g, DF_SKIN_LBS), DF_OK);
  df_gltf_draw dr;
  assert_int_equal(df_gltf_get_draw(g, 0, &dr), DF_OK);
  *err = 0;
  for (size_t i = 0; i < 3 * sm->vertex_count; ++i) *err = tu_max(*err, fabs(dr.positions[i] - sm->positions[i]));
  return g;
}

/* A rig (the procedural cylinder: 3 bones, a transformed mesh node, one
 * animation of LINEAR rotations and a STEP root translation) rigged anew
 * from its own skeleton with --anim-from's functions: read back, the
 * joints' globals follow the source's at and between keys, the rest pose
 * reproduces the mesh, and nothing matching is an error. */
static void test_retarget(void **state) {
  (void)state;
  df_cylinder c;
  assert_int_equal(df_cylinder_create(20, 12, 0.25f, 2.0f, 3, 0.2f, &c), DF_OK);
  const df_cylinder_gltf_options o = {9, 2.0f, 1.2f, 0};
  assert_int_equal(df_cylinder_write_gltf(tu_ref_ctx, &c, &o, tmp_path("src.glb")), DF_OK);
  df_gltf *src = NULL, *g = NULL;
  assert_int_equal(df_gltf_read(tu_ref_ctx, tmp_path("src.glb"), &src), DF_OK);
  df_skeleton sk;
  assert_int_equal(df_gltf_skeleton(src, 0, 0, &sk), DF_OK);
  assert_int_equal(df_gltf_pose(src, DF_SKIN_LBS), DF_OK);
  df_mesh m;
  assert_int_equal(df_gltf_posed_mesh(src, &m), DF_OK);
  const size_t n = m.vertex_count;
  df_weight_handles h;
  assert_int_equal(df_weight_handles_from_skeleton(NULL, &sk, &h), DF_OK);
  float *w = malloc(sizeof(float) * 3 * n), *kw = malloc(sizeof(float) * 4 * n), rest[30];
  uint16_t *kj = malloc(sizeof(uint16_t) * 4 * n);
  const df_weights_desc d = {&m, &h, DF_WEIGHTS_IDW, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
  assert_int_equal(df_weights(tu_ref_ctx, &d, w, NULL), DF_OK);
  const df_weights_prune_desc pd = {n, 3, w, 4, DF_QUANTISE_NONE, NULL, NULL};
  assert_int_equal(df_weights_prune(NULL, &pd, kj, kw, NULL), DF_OK);
  uint32_t matched = 0;
  assert_int_equal(df_gltf_retarget_rest(src, &sk, rest, &matched), DF_OK);
  assert_int_equal(matched, 3);
  df_skinned_animation an;
  assert_int_equal(df_gltf_retarget_animation(src, &sk, 0, &an), DF_OK);
  assert_int_equal(an.key_count, 17); /* the 9 key times, and 8 just before the STEP channel's keys */
  const df_skinned_mesh sm = {"tube", n, m.face_count, m.positions, NULL, m.face_indices, 4, kj, kw,
                              DF_QUANTISE_NONE, &sk, rest, 1, &an};
  /* the rest pose is the mesh */
  double e;
  g = written_at_rest(&sm, "rt.glb", &e);
  if (!(e <= 1e-5)) fail_msg("the retargeted asset's rest pose is %.3g from the mesh", e);
  /* joint globals against the source's, at keys and between them */
  static const double times[4] = {0, 0.25, 0.9, 2.0};
  for (int k = 0; k < 4; ++k) {
    assert_int_equal(df_gltf_animate(src, 0, times[k]), DF_OK);
    assert_int_equal(df_gltf_animate(g, 0, times[k]), DF_OK);
    double ej = 0;
    for (uint32_t j = 0; j < 3; ++j) {
      uint32_t ns, nd;
      assert_int_equal(df_gltf_find_node(src, sk.names[j], &ns), DF_OK);
      assert_int_equal(df_gltf_find_node(g, sk.names[j], &nd), DF_OK);
      float a[12], b2[12];
      assert_int_equal(df_gltf_node_transform(src, ns, NULL, a), DF_OK);
      assert_int_equal(df_gltf_node_transform(g, nd, NULL, b2), DF_OK);
      for (int q = 0; q < 12; ++q) ej = tu_max(ej, fabs(a[q] - b2[q]));
    }
    /* exact to float at keys (every 0.25 s) and between them: the STEP root
       translation keeps its jumps (a key just before each; without, 0.00375
       at 0.9 s) */
    const double tol = 1e-5;
    if (!(ej <= tol)) fail_msg("time %g: joint globals differ by %.3g", times[k], ej);
  }
  /* no name in common */
  df_skeleton other = sk;
  char a0[] = "x0", a1[] = "x1", a2[] = "x2", *nn[3] = {a0, a1, a2};
  other.names = nn;
  assert_int_equal(df_gltf_retarget_rest(src, &other, rest, &matched), DF_OK);
  assert_int_equal(matched, 0);
  df_gltf_destroy(g), df_gltf_destroy(src);
  df_skinned_animation_free(&an);
  free(w), free(kw), free(kj);
  df_weight_handles_free(&h);
  df_skeleton_free(&sk);
  df_mesh_free(&m);
  df_cylinder_free(&c);
}

/* Every skinned sample asset (../shared/assets, skipped when absent)
 * rigged anew from its own skeleton with its first animation retargeted:
 * read back, each joint's global follows the source's node at the middle
 * of the animation to 1e-4 of the asset's size (unnamed joints, as in
 * SimpleSkin, matched as node_K), and the rest pose reproduces the mesh. */
static void test_assets_rerigged(void **state) {
  (void)state;
  static const char *cands[] = {"../shared/assets", "../../shared/assets"};
  const char *dir0 = getenv("DF_ASSETS");
  for (size_t i = 0; !dir0 && i < 2; ++i)
    if (access(cands[i], R_OK) == 0) dir0 = cands[i];
  if (!dir0) {
    printf("(skipped: no ../shared/assets)\n");
    skip();
  }
  static const char *names[] = {"SimpleSkin.gltf", "RiggedSimple.gltf", "RiggedFigure.gltf", "Fox_three.glb"};
  int done = 0;
  for (size_t a = 0; a < 4; ++a) {
    char p[1024];
    snprintf(p, sizeof p, "%s/%s", dir0, names[a]);
    if (access(p, R_OK)) continue;
    df_gltf *src = NULL, *g = NULL;
    assert_int_equal(df_gltf_read(tu_ref_ctx, p, &src), DF_OK);
    df_skeleton sk;
    assert_int_equal(df_gltf_skeleton(src, 0, 0, &sk), DF_OK);
    assert_int_equal(df_gltf_pose(src, DF_SKIN_LBS), DF_OK);
    df_mesh m;
    assert_int_equal(df_gltf_posed_mesh(src, &m), DF_OK);
    const size_t n = m.vertex_count;
    const uint32_t J = sk.joint_count;
    double lo[3] = {1e30, 1e30, 1e30}, hi[3] = {-1e30, -1e30, -1e30}, size = 0;
    for (size_t v = 0; v < n; ++v)
      for (int c = 0; c < 3; ++c) lo[c] = fmin(lo[c], m.positions[3 * v + c]), hi[c] = fmax(hi[c], m.positions[3 * v + c]);
    for (int c = 0; c < 3; ++c) size = fmax(size, hi[c] - lo[c]);
    df_weight_handles h;
    assert_int_equal(df_weight_handles_from_skeleton(NULL, &sk, &h), DF_OK);
    float *w = malloc(sizeof(float) * J * n), *kw = malloc(sizeof(float) * 4 * n), *rest = malloc(sizeof(float) * 10 * J);
    uint16_t *kj = malloc(sizeof(uint16_t) * 4 * n);
    const df_weights_desc d = {&m, &h, DF_WEIGHTS_IDW, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
    assert_int_equal(df_weights(tu_ref_ctx, &d, w, NULL), DF_OK);
    const df_weights_prune_desc pd = {n, J, w, 4, DF_QUANTISE_NONE, NULL, NULL};
    assert_int_equal(df_weights_prune(NULL, &pd, kj, kw, NULL), DF_OK);
    uint32_t matched = 0;
    assert_int_equal(df_gltf_retarget_rest(src, &sk, rest, &matched), DF_OK);
    if (matched != J) fail_msg("%s: %u of %u joints matched", names[a], matched, J);
    df_skinned_animation an;
    assert_int_equal(df_gltf_retarget_animation(src, &sk, 0, &an), DF_OK);
    const df_skinned_mesh sm = {"m", n, m.face_count, m.positions, NULL, m.face_indices, 4, kj, kw,
                                DF_QUANTISE_NONE, &sk, rest, 1, &an};
    double e;
    g = written_at_rest(&sm, "re.glb", &e);
    if (!(e <= 1e-4 * size)) fail_msg("%s: the rest pose is %.3g from the mesh (size %.3g)", names[a], e, size);
    df_gltf_animation_info ai;
    assert_int_equal(df_gltf_get_animation(src, 0, &ai), DF_OK);
    const double t = 0.5 * (ai.start + ai.end);
    assert_int_equal(df_gltf_animate(src, 0, t), DF_OK);
    assert_int_equal(df_gltf_animate(g, 0, t), DF_OK);
    double ej = 0;
    for (uint32_t j = 0; j < J; ++j) {
      uint32_t ns = 0, nd = 0;
      /* the source's node: by name, or node_K */
      if (df_gltf_find_node(src, sk.names[j], &ns) != DF_OK) assert_int_equal(sscanf(sk.names[j], "node_%u", &ns), 1);
      assert_int_equal(df_gltf_find_node(g, sk.names[j], &nd), DF_OK);
      float ga[12], gb[12];
      assert_int_equal(df_gltf_node_transform(src, ns, NULL, ga), DF_OK);
      assert_int_equal(df_gltf_node_transform(g, nd, NULL, gb), DF_OK);
      for (int q = 0; q < 12; ++q) ej = tu_max(ej, fabs(ga[q] - gb[q]) / ((q % 4 == 3) ? size : 1));
    }
    if (!(ej <= 1e-4)) fail_msg("%s at %.3g s: joint globals differ by %.3g (translations relative to the size)", names[a], t, ej);
    df_gltf_destroy(g), df_gltf_destroy(src);
    df_skinned_animation_free(&an);
    free(w), free(kw), free(rest), free(kj);
    df_weight_handles_free(&h);
    df_skeleton_free(&sk);
    df_mesh_free(&m);
    ++done;
  }
  assert_true(done > 0);
}

static void expect(df_context *ctx, const df_weights_desc *d, float *w, df_status st, const char *msg) {
  assert_int_equal(df_weights(ctx, d, w, NULL), st);
  if (!strstr(df_last_error(ctx), msg)) fail_msg("message '%s' lacks '%s'", df_last_error(ctx), msg);
}

static void test_bad_input(void **state) {
  (void)state;
  df_mesh m = tu_tube(6, 8);
  const size_t n = m.vertex_count;
  float *w = malloc(sizeof(float) * n * 4);
  for (int c = 0; c < 2; ++c) {
    df_context *ctx = ctx_of(c);
    /* two point handles nearest to one vertex */
    float pts[6];
    memcpy(pts, m.positions + 3 * 9, 12), memcpy(pts + 3, m.positions + 3 * 9, 12);
    pts[3] += 1e-4f;
    df_weight_handles h;
    assert_int_equal(df_weight_handles_from_points(NULL, pts, 2, &h), DF_OK);
    /* no context: refused, not a NULL dereference (every method) */
    for (int method = DF_WEIGHTS_NEAREST; c == 0 && method <= DF_WEIGHTS_GEODESIC; ++method) {
      const df_weights_desc dn = {&m, &h, (df_weights_method)method, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
      assert_int_equal(df_weights(NULL, &dn, w, NULL), DF_ERR_INVALID_ARGUMENT);
    }
    df_weights_desc d = {&m, &h, DF_WEIGHTS_HARMONIC, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
    expect(ctx, &d, w, DF_ERR_INVALID_ARGUMENT, "handles 0 and 1 are both nearest to vertex 9");
    /* IDW takes them: it needs no vertex per handle */
    d.method = DF_WEIGHTS_IDW;
    assert_int_equal(df_weights(ctx, &d, w, NULL), DF_OK);
    /* a solver the enum does not have */
    d.solver = (df_weights_solver)7;
    expect(ctx, &d, w, DF_ERR_INVALID_ARGUMENT, "unknown solver 7");
    d.solver = DF_WEIGHTS_SOLVER_AUTO;
    df_weight_handles_free(&h);
    /* a second component with no handle: the tube twice, handles on the first */
    df_mesh two = {2 * n, 2 * m.face_count, malloc(24 * n), NULL, malloc(4 * (2 * m.face_count + 1)),
                   malloc(24 * m.face_count)};
    memcpy(two.positions, m.positions, 12 * n);
    for (size_t i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a) two.positions[3 * (n + i) + (size_t)a] = m.positions[3 * i + (size_t)a] + (a == 0 ? 5.0f : 0.0f);
    for (size_t f = 0; f <= 2 * m.face_count; ++f) two.face_offsets[f] = (uint32_t)(3 * f);
    for (size_t i = 0; i < 3 * m.face_count; ++i)
      two.face_indices[i] = m.face_indices[i], two.face_indices[3 * m.face_count + i] = m.face_indices[i] + (uint32_t)n;
    const uint32_t verts[2] = {1, 20};
    df_weight_handles h2 = handles_at(&m, verts, 2);
    float *w2 = malloc(sizeof(float) * 2 * n * 2);
    d = (df_weights_desc){&two, &h2, DF_WEIGHTS_BIHARMONIC, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
    expect(ctx, &d, w2, DF_ERR_INVALID_ARGUMENT, "the connected component of vertex");
    /* a vertex in no face */
    two.face_count = m.face_count;
    expect(ctx, &d, w2, DF_ERR_INVALID_ARGUMENT, "is in no face");
    /* a non-manifold edge: a third triangle on edge 0-1 */
    two.face_count = m.face_count + 1;
    two.face_indices[3 * m.face_count] = m.face_indices[0], two.face_indices[3 * m.face_count + 1] = m.face_indices[1];
    two.face_indices[3 * m.face_count + 2] = (uint32_t)n;
    two.vertex_count = n + 1;
    expect(ctx, &d, w2, DF_ERR_INVALID_ARGUMENT, "has more than two faces");
    df_mesh_free(&two);
    free(w2);
    /* NaN in a handle, a bad method, parameters out of range */
    h2.segments[10] = NAN;
    d = (df_weights_desc){&m, &h2, DF_WEIGHTS_IDW, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
    expect(ctx, &d, w, DF_ERR_NON_FINITE, "segment 1 of handle 1 is not finite");
    h2.segments[10] = 0;
    d.method = (df_weights_method)9;
    expect(ctx, &d, w, DF_ERR_INVALID_ARGUMENT, "unknown method 9");
    d.method = DF_WEIGHTS_IDW, d.power = -1;
    expect(ctx, &d, w, DF_ERR_INVALID_ARGUMENT, "out of range");
    d.power = 0, d.joint_margin = 0.5;
    expect(ctx, &d, w, DF_ERR_INVALID_ARGUMENT, "out of range");
    d.joint_margin = 0;
    h2.segment_handles[1] = 0; /* handle 1 has no segment */
    expect(ctx, &d, w, DF_ERR_INVALID_ARGUMENT, "handle 1 has no segment");
    df_weight_handles_free(&h2);
    d.handles = NULL;
    expect(ctx, &d, w, DF_ERR_INVALID_ARGUMENT, "no handles");
    /* zero vertices: success */
    df_mesh empty = {0};
    df_weight_handles one = handles_at(&m, verts, 1);
    d = (df_weights_desc){&empty, &one, DF_WEIGHTS_IDW, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
    assert_int_equal(df_weights(ctx, &d, w, NULL), DF_OK);
    df_weight_handles_free(&one);
  }
  /* tets: a vertex in no tet, and mesh and tets both given */
  df_tetmesh tb;
  assert_int_equal(df_tetmesh_box(1, 1, 1, 1.0f, &tb), DF_OK);
  float *tp = malloc(12 * (tb.vertex_count + 1));
  memcpy(tp, tb.positions, 12 * tb.vertex_count);
  tp[3 * tb.vertex_count] = tp[3 * tb.vertex_count + 1] = tp[3 * tb.vertex_count + 2] = 2;
  df_tetmesh extra = {tb.vertex_count + 1, tb.tet_count, tp, tb.tets};
  const float two[6] = {0, 0, 0, 1, 1, 1};
  df_weight_handles ht;
  assert_int_equal(df_weight_handles_from_points(NULL, two, 2, &ht), DF_OK);
  float *wt = malloc(sizeof(float) * 2 * (tb.vertex_count + 1));
  df_weights_desc dt = {NULL, &ht, DF_WEIGHTS_HARMONIC, 0, 0, 0, 0, 0, &extra, DF_WEIGHTS_SOLVER_AUTO};
  expect(tu_ref_ctx, &dt, wt, DF_ERR_INVALID_ARGUMENT, "vertex 8 is in no tet");
  dt.mesh = &m;
  expect(tu_ref_ctx, &dt, wt, DF_ERR_INVALID_ARGUMENT, "give mesh or tets, not both");
  dt.mesh = NULL, dt.tets = &tb;
  assert_int_equal(df_weights(tu_ref_ctx, &dt, wt, NULL), DF_OK);
  free(tp), free(wt);
  df_weight_handles_free(&ht);
  df_tetmesh_free(&tb);
  const float bad_pt[3] = {0, INFINITY, 0};
  df_weight_handles h;
  assert_int_equal(df_weight_handles_from_points(tu_ref_ctx, bad_pt, 1, &h), DF_ERR_NON_FINITE);
  assert_int_equal(df_weight_handles_from_points(tu_ref_ctx, bad_pt, 0, &h), DF_ERR_INVALID_ARGUMENT);
  free(w);
  df_mesh_free(&m);
}

static int setup(void **state) {
  snprintf(dir, sizeof dir, "/tmp/libdeform-weights-XXXXXX");
  if (!mkdtemp(dir)) return -1;
  return tu_setup_both(state);
}

static int teardown(void **state) {
  static const char *files[] = {"s.txt", "w.txt", "t.glb", "bad.glb", "src.glb", "rt.glb", "re.glb"};
  for (size_t i = 0; i < sizeof files / sizeof files[0]; ++i) unlink(tmp_path(files[i]));
  rmdir(dir);
  return tu_teardown_both(state);
}

int main(void) {
  setenv("DF_POISON", "1", 1); /* device outputs filled with NaN before every kernel (cl/dfcl.h) */
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_distance_kernel_vs_reference),
      cmocka_unit_test(test_nearest_tie),
      cmocka_unit_test(test_partition_and_kronecker),
      cmocka_unit_test(test_against_dense_solve),
      cmocka_unit_test(test_bbw),
      cmocka_unit_test(test_rigid_invariance),
      cmocka_unit_test(test_prune),
      cmocka_unit_test(test_skeleton_files),
      cmocka_unit_test(test_skinned_gltf),
      cmocka_unit_test(test_retarget),
      cmocka_unit_test(test_assets_rerigged),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("weights", tests, setup, teardown);
}
