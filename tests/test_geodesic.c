/* Heat-method geodesics (df_geodesic) and geodesic weights, on both
 * backends: the sparse Cholesky against the matrix it factors, distances
 * against the exact ones on a plane and on a sphere with the error
 * falling as the mesh is refined, several sources and several fields,
 * components without a source, and bad input. */
#include "test_util.h"
#include "solve/supernodal.h"
#include "ref/cholesky.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static df_context *ctx_of(int c) { return c ? tu_ref_ctx : tu_cl_ctx; }

/* A triangle mesh's face offsets (0, 3, 6, ...). */
static void triangles(df_mesh *m) {
  free(m->face_offsets);
  m->face_offsets = malloc(sizeof(uint32_t) * (m->face_count + 1));
  for (size_t f = 0; f <= m->face_count; ++f) m->face_offsets[f] = (uint32_t)(3 * f);
}

/* The square [-1, 1]^2 in the plane z = 0 with n x n vertices, each cell
 * split along alternating diagonals (no direction preferred). */
static df_mesh plane(uint32_t n) {
  df_mesh m = {(size_t)n * n, 2 * (size_t)(n - 1) * (n - 1), malloc(12 * (size_t)n * n), NULL, NULL, NULL};
  m.face_indices = malloc(sizeof(uint32_t) * 3 * m.face_count);
  triangles(&m);
  for (uint32_t i = 0; i < n; ++i)
    for (uint32_t j = 0; j < n; ++j) {
      float *p = m.positions + 3 * ((size_t)i * n + j);
      p[0] = -1.0f + 2.0f * (float)j / (float)(n - 1), p[1] = -1.0f + 2.0f * (float)i / (float)(n - 1), p[2] = 0;
    }
  size_t f = 0;
  for (uint32_t i = 0; i + 1 < n; ++i)
    for (uint32_t j = 0; j + 1 < n; ++j) {
      const uint32_t a = i * n + j, b = a + 1, c = a + n, d = c + 1;
      uint32_t *t = m.face_indices + 6 * f++;
      if ((i + j) % 2)
        t[0] = a, t[1] = b, t[2] = d, t[3] = a, t[4] = d, t[5] = c;
      else
        t[0] = a, t[1] = b, t[2] = c, t[3] = b, t[4] = d, t[5] = c;
    }
  return m;
}

/* The unit icosphere after `levels` midpoint subdivisions. */
static df_mesh sphere(int levels) {
  const double g = (1 + sqrt(5.0)) / 2;
  static const int ico[20][3] = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                 {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  const double v0[12][3] = {{-1, g, 0},  {1, g, 0},  {-1, -g, 0}, {1, -g, 0}, {0, -1, g},  {0, 1, g},
                            {0, -1, -g}, {0, 1, -g}, {g, 0, -1},  {g, 0, 1},  {-g, 0, -1}, {-g, 0, 1}};
  size_t nv = 12, nf = 20;
  size_t cap_v = 12, cap_f = 20;
  for (int l = 0; l < levels; ++l) cap_v += cap_f * 3 / 2, cap_f *= 4;
  double *v = malloc(sizeof(double) * 3 * cap_v);
  uint32_t *f = malloc(sizeof(uint32_t) * 3 * cap_f), *nf_ = malloc(sizeof(uint32_t) * 3 * cap_f);
  memcpy(v, v0, sizeof v0);
  for (size_t i = 0; i < 60; ++i) f[i] = (uint32_t)ico[i / 3][i % 3];
  for (int l = 0; l < levels; ++l) {
    /* midpoints by a dense edge table: small meshes only */
    uint32_t *mid = malloc(sizeof(uint32_t) * nv * nv);
    for (size_t i = 0; i < nv * nv; ++i) mid[i] = UINT32_MAX;
    size_t nn = 0;
    for (size_t t = 0; t < nf; ++t) {
      uint32_t mv[3];
      for (int e = 0; e < 3; ++e) {
        const uint32_t a = f[3 * t + (size_t)e], b = f[3 * t + (size_t)(e + 1) % 3];
        if (mid[(size_t)a * nv + b] == UINT32_MAX) {
          const uint32_t k = (uint32_t)nv + (uint32_t)nn++;
          for (int c = 0; c < 3; ++c)
            v[3 * (size_t)k + (size_t)c] = (v[3 * (size_t)a + (size_t)c] + v[3 * (size_t)b + (size_t)c]) / 2;
          mid[(size_t)a * nv + b] = mid[(size_t)b * nv + a] = k;
        }
        mv[e] = mid[(size_t)a * nv + b];
      }
      const uint32_t *c = f + 3 * t;
      const uint32_t q[12] = {c[0], mv[0], mv[2], c[1], mv[1], mv[0], c[2], mv[2], mv[1], mv[0], mv[1], mv[2]};
      memcpy(nf_ + 12 * t, q, sizeof q);
    }
    free(mid);
    nv += nn, nf *= 4;
    uint32_t *tmp = f;
    f = nf_, nf_ = tmp;
  }
  df_mesh m = {nv, nf, malloc(12 * nv), NULL, NULL, malloc(sizeof(uint32_t) * 3 * nf)};
  triangles(&m);
  for (size_t i = 0; i < nv; ++i) {
    const double r = sqrt(v[3 * i] * v[3 * i] + v[3 * i + 1] * v[3 * i + 1] + v[3 * i + 2] * v[3 * i + 2]);
    for (int c = 0; c < 3; ++c) m.positions[3 * i + (size_t)c] = (float)(v[3 * i + (size_t)c] / r);
  }
  memcpy(m.face_indices, f, sizeof(uint32_t) * 3 * nf);
  free(v), free(f), free(nf_);
  return m;
}

static void test_cholesky(void **state) {
  (void)state;
  /* a Laplacian plus mass: the heat step's kind of matrix, and with a
     negative pivot planted, refused where it is */
  df_mesh m = plane(21);
  df_csr L;
  assert_int_equal(df_laplacian(NULL, &m, DF_LAPLACIAN_COTAN, &L, NULL), DF_OK);
  const size_t n = m.vertex_count;
  for (size_t i = 0; i < n; ++i)
    for (uint32_t p = L.row_offsets[i]; p < L.row_offsets[i + 1]; ++p)
      if (L.col_indices[p] == i) L.values[p] += 0.01 * (1 + (double)(i % 7));
  df_ref_csr a = {L.rows, L.cols, L.row_offsets, L.col_indices, L.values};
  uint32_t *perm = malloc(sizeof(uint32_t) * n);
  assert_int_equal(df_ref_nd_order(&a, m.positions, perm), 0);
  uint8_t *seen = calloc(n, 1);
  for (size_t k = 0; k < n; ++k) {
    assert_true(perm[k] < n && !seen[perm[k]]);
    seen[perm[k]] = 1;
  }
  df_ref_cholesky c;
  assert_int_equal(df_ref_cholesky_factor(&a, perm, &c, NULL), DF_REF_OK);
  double *b = malloc(sizeof(double) * n), *x = malloc(sizeof(double) * n), *w = malloc(sizeof(double) * n);
  for (size_t i = 0; i < n; ++i) b[i] = tu_uniform(-1, 1);
  df_ref_cholesky_solve(&c, 1, b, x, w);
  double rmax = 0, bmax = 0;
  for (size_t i = 0; i < n; ++i) {
    double r = b[i];
    for (uint32_t p = L.row_offsets[i]; p < L.row_offsets[i + 1]; ++p) r -= L.values[p] * x[L.col_indices[p]];
    rmax = fmax(rmax, fabs(r)), bmax = fmax(bmax, fabs(b[i]));
  }
  if (!(rmax <= 1e-12 * bmax)) fail_msg("|b - A x| = %g against |b| = %g", rmax, bmax);
  /* three right-hand sides interleaved: each as alone */
  double *b3 = malloc(sizeof(double) * 3 * n), *x3 = malloc(sizeof(double) * 3 * n),
         *w3 = malloc(sizeof(double) * 3 * n);
  for (size_t i = 0; i < n; ++i) b3[3 * i] = -b[i], b3[3 * i + 1] = b[i], b3[3 * i + 2] = 2 * b[i];
  df_ref_cholesky_solve(&c, 3, b3, x3, w3);
  for (size_t i = 0; i < n; ++i)
    assert_true(x3[3 * i] == -x[i] && x3[3 * i + 1] == x[i] && fabs(x3[3 * i + 2] - 2 * x[i]) <= 1e-15 * fabs(x[i]));
  /* a right-hand side zero outside a few rows: the solve over their
     elimination-tree paths gives the same x, bit for bit */
  {
    const uint32_t rows[3] = {5, 217, 5}; /* a row twice: its path once */
    double *bs = calloc(2 * n, sizeof(double)), *xs = malloc(sizeof(double) * 2 * n),
           *xf = malloc(sizeof(double) * 2 * n), *ws = malloc(sizeof(double) * 2 * n);
    uint8_t *mark = calloc(n, 1);
    uint32_t *cols = malloc(sizeof(uint32_t) * n);
    bs[2 * 5] = 1, bs[2 * 217 + 1] = -2, bs[2 * 217] = 0.5;
    df_ref_cholesky_solve(&c, 2, bs, xf, ws);
    df_ref_cholesky_solve_sparse(&c, 2, rows, 3, bs, xs, ws, mark, cols);
    assert_memory_equal(xs, xf, sizeof(double) * 2 * n);
    for (size_t i = 0; i < n; ++i) assert_int_equal(mark[i], 0);
    free(bs), free(xs), free(xf), free(ws), free(mark), free(cols);
  }
  free(b3), free(x3), free(w3);
  /* the fill of nested dissection against the natural order's band */
  df_ref_cholesky natural;
  for (size_t k = 0; k < n; ++k) perm[k] = (uint32_t)k;
  assert_int_equal(df_ref_cholesky_factor(&a, perm, &natural, NULL), DF_REF_OK);
  assert_true(c.col_offsets[n] < natural.col_offsets[n]);
  df_ref_cholesky_free(&natural);
  /* the supernodal factor: the same pattern, the same values to rounding
     (in nested-dissection order, whose separators are its supernodes, and
     in the natural order's band) */
  for (int order = 0; order < 2; ++order) {
    if (order) {
      df_ref_cholesky_free(&c);
      assert_int_equal(df_ref_cholesky_factor(&a, perm, &c, NULL), DF_REF_OK); /* perm: natural now */
    }
    /* supernodes whole, and cut at 1, 3 and 5 columns (panels of 4 whole,
       partial and alone) */
    const size_t cuts[4] = {0, 1, 3, 5};
    for (int q4 = 0; q4 < 4; ++q4) {
      df_ref_cholesky sn;
      const uint32_t *pm = order ? perm : c.perm;
      assert_int_equal(q4 ? df_supernodal_factor_cut(&a, pm, cuts[q4], &sn, NULL) : df_supernodal_factor(&a, pm, &sn, NULL),
                       DF_REF_OK);
      assert_memory_equal(sn.perm, c.perm, sizeof(uint32_t) * n);
      assert_memory_equal(sn.col_offsets, c.col_offsets, sizeof(size_t) * (n + 1));
      assert_memory_equal(sn.row_indices, c.row_indices, sizeof(uint32_t) * c.col_offsets[n]);
      double dmax = 0, vmax = 0;
      for (size_t q = 0; q < c.col_offsets[n]; ++q)
        dmax = fmax(dmax, fabs(sn.values[q] - c.values[q])), vmax = fmax(vmax, fabs(c.values[q]));
      print_message("supernodal factor (%s order, cut at %zu): %zu entries, largest difference %.3g of %.3g\n",
                    order ? "natural" : "nested dissection", cuts[q4], c.col_offsets[n], dmax, vmax);
      assert_true(dmax <= 1e-13 * vmax);
      df_ref_cholesky_free(&sn);
    }
  }
  df_ref_cholesky_free(&c);
  for (uint32_t p = L.row_offsets[100]; p < L.row_offsets[101]; ++p)
    if (L.col_indices[p] == 100) L.values[p] = -1;
  df_ref_where where;
  assert_int_equal(df_ref_cholesky_factor(&a, perm, &c, &where), DF_REF_NOT_SPD);
  assert_int_equal(where.row, 100);
  where.row = 0;
  assert_int_equal(df_supernodal_factor(&a, perm, &c, &where), DF_REF_NOT_SPD);
  assert_int_equal(where.row, 100);
  free(perm), free(seen), free(b), free(x), free(w);
  df_csr_free(&L);
  df_mesh_free(&m);
}

/* The field from vertex src on ctx's backend, and its mean and max
 * |d - exact| over all vertices. */
static void source_error(df_context *ctx, const df_mesh *m, df_geodesic_boundary boundary, uint32_t src,
                         const double *exact, double *mean, double *max, df_geodesic_report *rep) {
  const size_t n = m->vertex_count;
  const uint32_t off[2] = {0, 1};
  df_geodesic *g;
  const df_geodesic_desc d = {m, 0, boundary};
  assert_int_equal(df_geodesic_create(ctx, &d, &g, rep), DF_OK);
  float *dist = tu_poisoned(n);
  df_geodesic_report run;
  assert_int_equal(df_geodesic_run(g, 1, off, &src, dist, &run), DF_OK);
  assert_int_equal(run.unreached, 0);
  assert_true(dist[src] == 0);
  *mean = 0, *max = 0;
  for (size_t v = 0; v < n; ++v) {
    const double e = fabs(dist[v] - exact[v]);
    *mean += e / (double)n, *max = tu_max(*max, e);
  }
  free(dist);
  df_geodesic_destroy(g);
}

/* Errors against bounds that must also fall at each refinement. */
static void check_refined(const char *what, size_t level, double mean, double max, const double *mean_bound,
                          const double *max_bound, double *prev) {
  if (!(mean <= mean_bound[level] && max <= max_bound[level] && mean < *prev))
    fail_msg("%s level %zu: mean %g (bound %g, coarser %g), max %g (bound %g)", what, level, mean, mean_bound[level],
             *prev, max, max_bound[level]);
  *prev = mean;
}

static void test_plane(void **state) {
  (void)state;
  static const uint32_t sizes[] = {17, 33, 65};
  /* Measured 0.0274, 0.0173, 0.0125 (max 0.049, 0.033, 0.024); potpourri3d
     (geometry-central, t = h^2) on the same meshes: 0.0292, 0.0165, 0.0099
     (max 0.087, 0.051, 0.032). The heat method converges slower than
     first order here (the rounded cone at the source); the bounds leave a
     quarter above the measurement and ask for a fall at each refinement. */
  static const double mean_bound[] = {0.035, 0.022, 0.016}, max_bound[] = {0.062, 0.042, 0.03};
  for (int c = 0; c < 2; ++c) {
    double prev = INFINITY;
    for (size_t s = 0; s < 3; ++s) {
      df_mesh m = plane(sizes[s]);
      const size_t n = m.vertex_count;
      const uint32_t src = (sizes[s] / 2) * sizes[s] + sizes[s] / 2;
      double *exact = malloc(sizeof(double) * n), mean, max, mean_n, max_n;
      for (size_t v = 0; v < n; ++v) exact[v] = hypot(m.positions[3 * v], m.positions[3 * v + 1]);
      df_geodesic_report rep;
      source_error(ctx_of(c), &m, DF_GEODESIC_BOUNDARY_AVERAGE, src, exact, &mean, &max, &rep);
      assert_int_equal(rep.components, 1);
      const double h = 2.0 / (sizes[s] - 1), nn = sizes[s]; /* 2n(n-1) sides of h, (n-1)^2 diagonals */
      assert_true(fabs(rep.mean_edge - h * (2 * nn + (nn - 1) * sqrt(2.0)) / (3 * nn - 1)) < 1e-6);
      printf("plane %u^2, backend %d: mean error %.4g, max %.4g (distances up to %.3g)\n", sizes[s], c, mean, max,
             sqrt(2.0));
      check_refined("plane", s, mean, max, mean_bound, max_bound, &prev);
      /* Neumann alone bends the distance near the boundary: a larger max error */
      source_error(ctx_of(c), &m, DF_GEODESIC_BOUNDARY_NEUMANN, src, exact, &mean_n, &max_n, &rep);
      printf("  Neumann alone: mean %.4g, max %.4g\n", mean_n, max_n);
      assert_true(max_n > max);
      free(exact);
      df_mesh_free(&m);
    }
  }
}

static void test_sphere(void **state) {
  (void)state;
  /* measured 0.0438, 0.0217, 0.0125 (max 0.095, 0.048, 0.028): first order */
  static const double mean_bound[] = {0.055, 0.028, 0.016}, max_bound[] = {0.12, 0.06, 0.035};
  for (int c = 0; c < 2; ++c) {
    double prev = INFINITY;
    for (int l = 2; l <= 4; ++l) {
      df_mesh m = sphere(l);
      const size_t n = m.vertex_count;
      double *exact = malloc(sizeof(double) * n), mean, max;
      const float *p0 = m.positions;
      for (size_t v = 0; v < n; ++v) {
        const float *p = m.positions + 3 * v;
        exact[v] = acos(fmin(1.0, fmax(-1.0, (double)p[0] * p0[0] + (double)p[1] * p0[1] + (double)p[2] * p0[2])));
      }
      df_geodesic_report rep;
      source_error(ctx_of(c), &m, DF_GEODESIC_BOUNDARY_AVERAGE, 0, exact, &mean, &max, &rep);
      printf("sphere %zu vertices, backend %d: mean error %.4g, max %.4g (distances up to pi)\n", n, c, mean, max);
      check_refined("sphere", (size_t)l - 2, mean, max, mean_bound, max_bound, &prev);
      free(exact);
      df_mesh_free(&m);
    }
  }
}

/* Two sources in one field give about the smaller of their two fields;
 * three fields in one run equal three runs; both backends agree. */
static void test_fields(void **state) {
  (void)state;
  df_mesh m = plane(41);
  const size_t n = m.vertex_count;
  const uint32_t a = 10 * 41 + 10, b = 30 * 41 + 28, srcs[4] = {a, b, a, b}, off[4] = {0, 1, 2, 4};
  float *all[2];
  for (int c = 0; c < 2; ++c) {
    df_geodesic *g;
    const df_geodesic_desc d = {&m, 0, 0};
    assert_int_equal(df_geodesic_create(ctx_of(c), &d, &g, NULL), DF_OK);
    all[c] = tu_poisoned(3 * n);
    assert_int_equal(df_geodesic_run(g, 3, off, srcs, all[c], NULL), DF_OK);
    float *one = tu_poisoned(n);
    for (uint32_t f = 0; f < 3; ++f) {
      assert_int_equal(df_geodesic_run(g, 1, off + f, srcs, one, NULL), DF_OK);
      assert_memory_equal(one, all[c] + f * n, 4 * n);
    }
    /* eleven fields: two groups of the interleaved solves, over threads */
    uint32_t many[11], many_off[12];
    for (uint32_t f = 0; f < 11; ++f) many[f] = 37 * f + 5, many_off[f] = f;
    many_off[11] = 11;
    float *eleven = tu_poisoned(11 * n);
    assert_int_equal(df_geodesic_run(g, 11, many_off, many, eleven, NULL), DF_OK);
    for (uint32_t f = 0; f < 11; f += 5) {
      assert_int_equal(df_geodesic_run(g, 1, many_off + f, many, one, NULL), DF_OK);
      assert_memory_equal(one, eleven + f * n, 4 * n);
    }
    free(eleven);
    free(one);
    double worst = 0;
    for (size_t v = 0; v < n; ++v) {
      const double both = all[c][2 * n + v], lo = fmin(all[c][v], all[c][n + v]);
      worst = tu_max(worst, fabs(both - lo));
    }
    printf("two sources against the smaller of two fields: %.3g\n", worst);
    assert_true(worst <= 0.06); /* the plane is 2 wide; near the bisector the field rounds the kink */
    df_geodesic_destroy(g);
  }
  assert_memory_equal(all[0], all[1], 12 * n);
  /* a source region, the strip x <= -0.5: the distance is x + 0.5 beyond
     it and 0 inside (where u is flat, its gradient must not be used: that
     once made region fields depend on the rounding, so on a rotation) */
  uint32_t *strip = malloc(sizeof(uint32_t) * n), ns = 0;
  for (size_t v = 0; v < n; ++v)
    if (m.positions[3 * v] <= -0.5f) strip[ns++] = (uint32_t)v;
  const uint32_t so[2] = {0, ns};
  df_geodesic *g;
  const df_geodesic_desc d = {&m, 0, 0};
  assert_int_equal(df_geodesic_create(tu_ref_ctx, &d, &g, NULL), DF_OK);
  assert_int_equal(df_geodesic_run(g, 1, so, strip, all[0], NULL), DF_OK);
  double exact_err = 0, mean = 0, inside = 0;
  for (size_t v = 0; v < n; ++v) {
    const double e = fabs(all[0][v] - fmax(0.0, m.positions[3 * v] + 0.5));
    exact_err = tu_max(exact_err, e), mean += e / (double)n;
    if (m.positions[3 * v] <= -0.5f) inside = tu_max(inside, all[0][v]);
  }
  /* measured: mean 0.0050, max 0.031 (h = 0.05); the sources are 0 by definition */
  printf("distance to a strip: mean error %.3g, max %.3g, inside %.3g\n", mean, exact_err, inside);
  assert_true(mean <= 0.006 && exact_err <= 0.04 && inside == 0);
  df_geodesic_destroy(g);
  free(strip);
  free(all[0]), free(all[1]);
  df_mesh_free(&m);
}

/* Two planes, one with the source: the other is unreached (INFINITY). */
static void test_components_and_bad_input(void **state) {
  (void)state;
  df_mesh p = plane(9);
  const size_t n = p.vertex_count, nf = p.face_count;
  df_mesh m = {2 * n, 2 * nf + 1, malloc(24 * n), NULL, NULL, malloc(12 * (2 * nf + 1))};
  triangles(&m); /* room for a third face on an edge, below */
  m.face_count = 2 * nf;
  memcpy(m.positions, p.positions, 12 * n);
  for (size_t i = 0; i < n; ++i)
    m.positions[3 * (n + i)] = p.positions[3 * i] + 5, m.positions[3 * (n + i) + 1] = p.positions[3 * i + 1],
                         m.positions[3 * (n + i) + 2] = 0;
  for (size_t i = 0; i < 3 * nf; ++i)
    m.face_indices[i] = p.face_indices[i], m.face_indices[3 * nf + i] = p.face_indices[i] + (uint32_t)n;
  df_geodesic *g;
  df_geodesic_report rep;
  const df_geodesic_desc d = {&m, 0, 0};
  assert_int_equal(df_geodesic_create(tu_ref_ctx, &d, &g, &rep), DF_OK);
  assert_int_equal(rep.components, 2);
  const uint32_t off[2] = {0, 1}, src = 40;
  float *dist = tu_poisoned(2 * n);
  assert_int_equal(df_geodesic_run(g, 1, off, &src, dist, &rep), DF_OK);
  assert_int_equal(rep.unreached, n);
  for (size_t v = 0; v < n; ++v) assert_true(isfinite(dist[v]) && isinf(dist[n + v]));
  /* bad runs */
  const uint32_t empty[2] = {0, 0}, far = (uint32_t)(2 * n);
  assert_int_equal(df_geodesic_run(g, 1, empty, &src, dist, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "no source"));
  assert_int_equal(df_geodesic_run(g, 1, off, &far, dist, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "source 0 is vertex"));
  assert_int_equal(df_geodesic_run(g, 1, NULL, &src, dist, NULL), DF_ERR_INVALID_ARGUMENT);
  df_geodesic_destroy(g);
  /* bad meshes: NaN, a vertex in no face, an edge with three faces, options */
  df_geodesic *none = (df_geodesic *)&none;
  m.positions[7] = NAN;
  assert_int_equal(df_geodesic_create(tu_ref_ctx, &d, &none, NULL), DF_ERR_NON_FINITE);
  assert_null(none);
  m.positions[7] = 0;
  m.face_count = nf; /* the second plane's vertices are in no face */
  assert_int_equal(df_geodesic_create(tu_ref_ctx, &d, &g, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "in no face"));
  m.face_count = 2 * nf + 1;
  m.face_indices[6 * nf] = p.face_indices[1], m.face_indices[6 * nf + 1] = p.face_indices[2];
  m.face_indices[6 * nf + 2] = (uint32_t)n + 50; /* a third face on the interior edge 1-9 */
  assert_int_equal(df_geodesic_create(tu_ref_ctx, &d, &g, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "more than two faces"));
  const df_geodesic_desc bad_t = {&p, -1, 0}, bad_b = {&p, 0, (df_geodesic_boundary)7};
  assert_int_equal(df_geodesic_create(tu_ref_ctx, &bad_t, &g, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_geodesic_create(tu_ref_ctx, &bad_b, &g, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_geodesic_create(tu_ref_ctx, NULL, &g, NULL), DF_ERR_INVALID_ARGUMENT);
  free(dist);
  df_mesh_free(&m);
  df_mesh_free(&p);
}

/* Geodesic weights on a U-shaped strip: the two arms are close through
 * space but far along the surface, so a handle at one arm's tip gives
 * the other arm's tip almost nothing (IDW gives it a lot). */
static void test_geodesic_weights(void **state) {
  (void)state;
  const uint32_t W = 5, Lh = 41; /* a strip W wide and Lh long, folded into a U */
  df_mesh m = {(size_t)W * Lh, 2 * (size_t)(W - 1) * (Lh - 1), malloc(12 * (size_t)W * Lh), NULL, NULL, NULL};
  m.face_indices = malloc(sizeof(uint32_t) * 3 * m.face_count);
  triangles(&m);
  for (uint32_t i = 0; i < Lh; ++i) /* along the U: up the left arm, round, down the right */
    for (uint32_t j = 0; j < W; ++j) {
      const double s = (double)i / (Lh - 1) * 3, ang = (s - 1) * M_PI;
      float *q = m.positions + 3 * ((size_t)i * W + j);
      const double r = 0.25;
      if (s < 1)
        q[0] = (float)-r, q[1] = (float)(1 - s);
      else if (s < 2)
        q[0] = (float)(-r * cos(ang)), q[1] = (float)(-r * sin(ang));
      else
        q[0] = (float)r, q[1] = (float)(s - 2);
      q[2] = (float)(0.1 * j);
    }
  size_t f = 0;
  for (uint32_t i = 0; i + 1 < Lh; ++i)
    for (uint32_t j = 0; j + 1 < W; ++j) {
      const uint32_t a = i * W + j, b = a + 1, c = a + W, d = c + 1;
      uint32_t *t = m.face_indices + 6 * f++;
      t[0] = a, t[1] = b, t[2] = d, t[3] = a, t[4] = d, t[5] = c;
    }
  const uint32_t tips[3] = {2, (Lh / 2) * W + 2, (Lh - 1) * W + 2};
  float pts[9];
  for (int k = 0; k < 3; ++k) memcpy(pts + 3 * k, m.positions + 3 * (size_t)tips[k], 12);
  df_weight_handles h;
  assert_int_equal(df_weight_handles_from_points(NULL, pts, 3, &h), DF_OK);
  const size_t n = m.vertex_count;
  const uint32_t probe = (Lh - 1) * W; /* the right arm's tip, beside the left's through space */
  float *geo[2];
  for (int c = 0; c < 2; ++c) {
    geo[c] = tu_poisoned(3 * n);
    const df_weights_desc d = {&m, &h, DF_WEIGHTS_GEODESIC, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
    df_weights_report rep;
    assert_int_equal(df_weights(ctx_of(c), &d, geo[c], &rep), DF_OK);
    assert_true(rep.partition_error <= 1e-6 && rep.min_weight >= 0);
    for (int k = 0; k < 3; ++k)
      for (int q = 0; q < 3; ++q) assert_true(geo[c][3 * (size_t)tips[k] + (size_t)q] == (k == q ? 1.0f : 0.0f));
  }
  assert_memory_equal(geo[0], geo[1], 12 * n);
  float *idw = tu_poisoned(3 * n);
  const df_weights_desc di = {&m, &h, DF_WEIGHTS_IDW, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
  assert_int_equal(df_weights(tu_ref_ctx, &di, idw, NULL), DF_OK);
  printf("right tip's weight for the left tip's handle: geodesic %.3g, inverse distance %.3g\n", geo[0][3 * probe],
         idw[3 * probe]);
  assert_true(geo[0][3 * probe] < 0.02 && idw[3 * probe] > 0.1);
  /* tets are refused */
  df_tetmesh tm;
  assert_int_equal(df_tetmesh_box(2, 2, 2, 0.5f, &tm), DF_OK);
  const df_weights_desc dt = {NULL, &h, DF_WEIGHTS_GEODESIC, 0, 0, 0, 0, 0, &tm, DF_WEIGHTS_SOLVER_AUTO};
  float *wt = malloc(12 * tm.vertex_count);
  assert_int_equal(df_weights(tu_ref_ctx, &dt, wt, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "not tets"));
  free(wt);
  df_tetmesh_free(&tm);
  free(geo[0]), free(geo[1]), free(idw);
  df_weight_handles_free(&h);
  df_mesh_free(&m);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cholesky),
      cmocka_unit_test(test_plane),
      cmocka_unit_test(test_sphere),
      cmocka_unit_test(test_fields),
      cmocka_unit_test(test_components_and_bad_input),
      cmocka_unit_test(test_geodesic_weights),
  };
  return TU_RUN_GROUP("geodesic", tests, tu_setup_both, tu_teardown_both);
}
