/* Free-form deformation on both backends: the rest lattice is the
 * identity, affine maps of the control points are reproduced (inside, and
 * outside with EXTEND), corners interpolate, normals and tangents agree with
 * a finite-difference Jacobian, KEEP leaves outside points alone, the
 * kernel matches the reference at several sizes with poisoned outputs, and
 * the lattice file's round trip and errors. */
#include "test_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static df_context *ctx_of(int c) { return c ? tu_ref_ctx : tu_cl_ctx; }

/* n random points in the box lo..hi (normals and tangents random units). */
typedef struct cloud {
  size_t n;
  float *p, *nrm, *tan;
} cloud;
static cloud cloud_random(size_t n, double lo, double hi) {
  cloud c = {n, malloc(12 * (n ? n : 1)), malloc(12 * (n ? n : 1)), malloc(16 * (n ? n : 1))};
  for (size_t i = 0; i < n; ++i) {
    double v[3], l = 0;
    for (int a = 0; a < 3; ++a) c.p[3 * i + a] = (float)tu_uniform(lo, hi), v[a] = tu_uniform(-1, 1), l += v[a] * v[a];
    for (int a = 0; a < 3; ++a) c.nrm[3 * i + a] = (float)(v[a] / sqrt(l));
    for (int a = 0; a < 3; ++a) c.tan[4 * i + a] = (float)tu_uniform(-1, 1);
    c.tan[4 * i + 3] = i % 2 ? 1.0f : -1.0f;
  }
  return c;
}
static void cloud_free(cloud *c) { free(c->p), free(c->nrm), free(c->tan); }

/* A lattice with frame origin o and edges S, T, U, control points at rest. */
static df_lattice lattice_rest(df_ffd_basis basis, uint32_t L, uint32_t M, uint32_t N, const double o[3],
                               const double f[3][3]) {
  df_lattice l = {{L, M, N}, basis, {o[0], o[1], o[2]}, {{0}}, NULL};
  memcpy(l.frame, f, sizeof l.frame);
  const size_t n = (size_t)(L + 1) * (M + 1) * (N + 1);
  l.points = malloc(12 * n);
  size_t q = 0;
  for (uint32_t i = 0; i <= L; ++i)
    for (uint32_t j = 0; j <= M; ++j)
      for (uint32_t k = 0; k <= N; ++k, ++q)
        for (int c = 0; c < 3; ++c)
          l.points[3 * q + c] =
              (float)(o[c] + (double)i / L * f[0][c] + (double)j / M * f[1][c] + (double)k / N * f[2][c]);
  return l;
}
static size_t lattice_count(const df_lattice *l) {
  return (size_t)(l->dims[0] + 1) * (l->dims[1] + 1) * (l->dims[2] + 1);
}

static const double unit_o[3] = {-1, -1, -1}, unit_f[3][3] = {{2, 0, 0}, {0, 2, 0}, {0, 0, 2}};
/* a sheared, mirrored frame (det < 0) */
static const double skew_o[3] = {0.5, -2, 1}, skew_f[3][3] = {{3, 0.5, 0}, {0.2, 2, 0.3}, {0.1, -0.4, -2.5}};

typedef struct run_out {
  float *p, *n, *t;
  df_ffd_info info;
} run_out;

/* Runs FFD of cloud c by lattice shape `rest` with control points cp. */
static df_status ffd_run(df_context *ctx, const df_lattice *rest, df_ffd_outside outside, const cloud *c,
                         const float *cp, int with_dirs, run_out *o) {
  df_ffd_desc d = {rest, c->n, DF_VIEW(c->p, 3 * c->n), {0}, {0}, outside};
  if (with_dirs) d.normals = DF_VIEW(c->nrm, 3 * c->n), d.tangents = DF_VIEW(c->tan, 4 * c->n);
  df_ffd *f = NULL;
  df_status st = df_ffd_create(ctx, &d, &f);
  if (st) return st;
  o->p = tu_poisoned(3 * c->n), o->n = with_dirs ? tu_poisoned(3 * c->n) : NULL,
  o->t = with_dirs ? tu_poisoned(4 * c->n) : NULL;
  df_ffd_output out = {DF_VIEW_MUT(o->p, 3 * c->n), {0}, {0}};
  if (with_dirs) out.normals = DF_VIEW_MUT(o->n, 3 * c->n), out.tangents = DF_VIEW_MUT(o->t, 4 * c->n);
  st = df_ffd_run(f, &(df_ffd_input){DF_VIEW(cp, 3 * lattice_count(rest))}, &out);
  df_ffd_get_info(f, &o->info);
  df_ffd_destroy(f);
  return st;
}
static void run_free(run_out *o) { free(o->p), free(o->n), free(o->t); }

static void normalize3(double v[3]) {
  const double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (int a = 0; a < 3; ++a) v[a] /= l;
}
/* cof(A) n for a 3x3 row-major A: the normal map of a linear map. */
static void cofactor_apply(const double A[9], const float *n, double out[3]) {
  const double c0[3] = {A[0], A[3], A[6]}, c1[3] = {A[1], A[4], A[7]}, c2[3] = {A[2], A[5], A[8]};
  const double *cols[3][2] = {{c1, c2}, {c2, c0}, {c0, c1}};
  for (int r = 0; r < 3; ++r) out[r] = 0;
  for (int a = 0; a < 3; ++a) {
    const double *x = cols[a][0], *y = cols[a][1];
    const double cr[3] = {x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]};
    for (int r = 0; r < 3; ++r) out[r] += cr[r] * n[a];
  }
}

static const struct {
  df_ffd_basis basis;
  uint32_t L, M, N;
} shapes[] = {
    {DF_FFD_BERNSTEIN, 3, 3, 3}, {DF_FFD_BERNSTEIN, 1, 2, 5}, {DF_FFD_BSPLINE, 4, 3, 2}, {DF_FFD_BSPLINE, 1, 1, 6}};

static void test_rest_lattice_is_identity(void **state) {
  (void)state;
  for (int c = 0; c < 2; ++c)
    for (size_t s = 0; s < sizeof shapes / sizeof shapes[0]; ++s)
      for (int fr = 0; fr < 2; ++fr) {
        df_lattice l = lattice_rest(shapes[s].basis, shapes[s].L, shapes[s].M, shapes[s].N, fr ? skew_o : unit_o,
                                    fr ? skew_f : unit_f);
        /* points inside: local coordinates in [0, 1]^3 mapped through the frame */
        cloud cl = cloud_random(500, 0, 1);
        for (size_t i = 0; i < cl.n; ++i) {
          double x[3];
          for (int a = 0; a < 3; ++a)
            x[a] = l.origin[a] + cl.p[3 * i] * l.frame[0][a] + cl.p[3 * i + 1] * l.frame[1][a] +
                   cl.p[3 * i + 2] * l.frame[2][a];
          for (int a = 0; a < 3; ++a) cl.p[3 * i + a] = (float)x[a];
        }
        run_out o;
        assert_int_equal(ffd_run(ctx_of(c), &l, DF_FFD_OUTSIDE_KEEP, &cl, l.points, 1, &o), DF_OK);
        assert_int_equal(o.info.outside_count, 0);
        double e = 0, en = 0, et = 0;
        for (size_t i = 0; i < 3 * cl.n; ++i)
          e = tu_max(e, fabs((double)o.p[i] - cl.p[i])), en = tu_max(en, fabs((double)o.n[i] - cl.nrm[i]));
        for (size_t i = 0; i < cl.n; ++i) {
          double t[3] = {cl.tan[4 * i], cl.tan[4 * i + 1], cl.tan[4 * i + 2]};
          normalize3(t);
          for (int a = 0; a < 3; ++a) et = tu_max(et, fabs(o.t[4 * i + a] - t[a]));
          et = tu_max(et, fabs(o.t[4 * i + 3] - cl.tan[4 * i + 3]));
        }
        /* 1e-6 of the bounding box (about 4 here) */
        if (!(e <= 4e-6 && en <= 1e-5 && et <= 1e-5))
          fail_msg("backend %d shape %zu frame %d: position %.3g, normal %.3g, tangent %.3g", c, s, fr, e, en, et);
        run_free(&o), cloud_free(&cl), df_lattice_free(&l);
      }
}

/* x' = A x + b applied to the control points moves every point (inside, and
 * outside with EXTEND) by the same map; normals by cof(A), tangents by A. */
static void test_affine_precision(void **state) {
  (void)state;
  for (int c = 0; c < 2; ++c)
    for (size_t s = 0; s < sizeof shapes / sizeof shapes[0]; ++s)
      for (int outside = 0; outside < 2; ++outside) {
        df_lattice l = lattice_rest(shapes[s].basis, shapes[s].L, shapes[s].M, shapes[s].N, unit_o, unit_f);
        double A[9], b[3] = {tu_uniform(-2, 2), tu_uniform(-2, 2), tu_uniform(-2, 2)};
        tu_random_rotation(A);
        for (int r = 0; r < 9; ++r) A[r] *= (r % 4 == 0 ? 1.5 : 1) + 0.2 * (r == 1); /* scale and shear */
        if (s % 2) A[2] = -A[2], A[5] = -A[5], A[8] = -A[8];                         /* a mirror: det < 0 */
        const size_t ncp = lattice_count(&l);
        float *cp = malloc(12 * ncp);
        for (size_t q = 0; q < ncp; ++q)
          for (int r = 0; r < 3; ++r)
            cp[3 * q + r] = (float)(A[3 * r] * l.points[3 * q] + A[3 * r + 1] * l.points[3 * q + 1] +
                                    A[3 * r + 2] * l.points[3 * q + 2] + b[r]);
        cloud cl = cloud_random(400, outside ? -1.6 : -1, outside ? 1.6 : 1);
        run_out o;
        assert_int_equal(ffd_run(ctx_of(c), &l, outside ? DF_FFD_OUTSIDE_EXTEND : DF_FFD_OUTSIDE_KEEP, &cl, cp, 1, &o),
                         DF_OK);
        if (outside) assert_true(o.info.outside_count > 0);
        double e = 0, en = 0, et = 0;
        for (size_t i = 0; i < cl.n; ++i) {
          const float *x = cl.p + 3 * i;
          double nn[3], tt[3];
          cofactor_apply(A, cl.nrm + 3 * i, nn);
          normalize3(nn);
          for (int r = 0; r < 3; ++r) {
            const double want = A[3 * r] * x[0] + A[3 * r + 1] * x[1] + A[3 * r + 2] * x[2] + b[r];
            e = tu_max(e, fabs(o.p[3 * i + r] - want));
            en = tu_max(en, fabs(o.n[3 * i + r] - nn[r]));
            tt[r] = A[3 * r] * cl.tan[4 * i] + A[3 * r + 1] * cl.tan[4 * i + 1] + A[3 * r + 2] * cl.tan[4 * i + 2];
          }
          normalize3(tt);
          for (int r = 0; r < 3; ++r) et = tu_max(et, fabs(o.t[4 * i + r] - tt[r]));
        }
        /* extended polynomials grow with |s|: a looser bound past the box */
        const double tol = outside ? 5e-5 : 1e-5;
        if (!(e <= tol * 6 && en <= 1e-4 && et <= 1e-4))
          fail_msg("backend %d shape %zu outside %d: position %.3g, normal %.3g, tangent %.3g", c, s, outside, e, en,
                   et);
        free(cp), run_free(&o), cloud_free(&cl), df_lattice_free(&l);
      }
}

/* Trilinear by hand: a degree-1 Bernstein lattice is trilinear
 * interpolation of its 8 corners; and every basis interpolates the corner
 * control points. */
static void test_trilinear_and_corners(void **state) {
  (void)state;
  for (int c = 0; c < 2; ++c) {
    df_lattice l = lattice_rest(DF_FFD_BERNSTEIN, 1, 1, 1, unit_o, unit_f);
    float cp[24];
    for (int i = 0; i < 24; ++i) cp[i] = (float)tu_uniform(-3, 3);
    cloud cl = cloud_random(50, -1, 1);
    run_out o;
    assert_int_equal(ffd_run(ctx_of(c), &l, DF_FFD_OUTSIDE_KEEP, &cl, cp, 0, &o), DF_OK);
    double e = 0;
    for (size_t i = 0; i < cl.n; ++i) {
      const double s = (cl.p[3 * i] + 1) / 2, t = (cl.p[3 * i + 1] + 1) / 2, u = (cl.p[3 * i + 2] + 1) / 2;
      for (int r = 0; r < 3; ++r) {
        double want = 0;
        for (int q = 0; q < 8; ++q) {
          const int a = q >> 2, b = (q >> 1) & 1, k = q & 1;
          want += (a ? s : 1 - s) * (b ? t : 1 - t) * (k ? u : 1 - u) * cp[3 * q + r];
        }
        e = tu_max(e, fabs(o.p[3 * i + r] - want));
      }
    }
    if (!(e <= 1e-5)) fail_msg("backend %d: trilinear off by %.3g", c, e);
    run_free(&o), cloud_free(&cl), df_lattice_free(&l);
    for (size_t s = 0; s < sizeof shapes / sizeof shapes[0]; ++s) {
      df_lattice m = lattice_rest(shapes[s].basis, shapes[s].L, shapes[s].M, shapes[s].N, unit_o, unit_f);
      const size_t ncp = lattice_count(&m);
      float *moved = malloc(12 * ncp);
      for (size_t i = 0; i < 3 * ncp; ++i) moved[i] = m.points[i] + (float)tu_uniform(-0.3, 0.3);
      cloud corners = cloud_random(8, 0, 0);
      for (int q = 0; q < 8; ++q)
        for (int a = 0; a < 3; ++a) corners.p[3 * q + a] = (q >> (2 - a)) & 1 ? 1.0f : -1.0f;
      assert_int_equal(ffd_run(ctx_of(c), &m, DF_FFD_OUTSIDE_KEEP, &corners, moved, 0, &o), DF_OK);
      for (int q = 0; q < 8; ++q) {
        const size_t i = (q >> 2) & 1 ? m.dims[0] : 0, j = (q >> 1) & 1 ? m.dims[1] : 0, k = q & 1 ? m.dims[2] : 0;
        const float *want = moved + 3 * ((i * (m.dims[1] + 1) + j) * (m.dims[2] + 1) + k);
        for (int a = 0; a < 3; ++a)
          if (!(fabs(o.p[3 * q + a] - want[a]) <= 1e-5))
            fail_msg("backend %d shape %zu corner %d: %g vs %g", c, s, q, o.p[3 * q + a], want[a]);
      }
      free(moved), run_free(&o), cloud_free(&corners), df_lattice_free(&m);
    }
  }
}

/* Normals and tangents against a central-difference Jacobian of the
 * positions the same backend computes (independent of the Jacobian code). */
static void test_jacobian_by_differences(void **state) {
  (void)state;
  const double h = 1e-3;
  for (int c = 0; c < 2; ++c)
    for (size_t s = 0; s < sizeof shapes / sizeof shapes[0]; ++s) {
      df_lattice l = lattice_rest(shapes[s].basis, shapes[s].L, shapes[s].M, shapes[s].N, unit_o, unit_f);
      const size_t ncp = lattice_count(&l);
      float *cp = malloc(12 * ncp);
      for (size_t i = 0; i < 3 * ncp; ++i) cp[i] = l.points[i] + (float)tu_uniform(-0.25, 0.25);
      cloud cl = cloud_random(40, -0.9, 0.9);
      cloud probe = cloud_random(6 * cl.n, 0, 0);
      for (size_t i = 0; i < cl.n; ++i)
        for (int a = 0; a < 6; ++a)
          for (int r = 0; r < 3; ++r)
            probe.p[3 * (6 * i + a) + r] = cl.p[3 * i + r] + (float)(r == a / 2 ? (a % 2 ? -h : h) : 0);
      run_out o, d;
      assert_int_equal(ffd_run(ctx_of(1), &l, DF_FFD_OUTSIDE_KEEP, &probe, cp, 0, &d),
                       DF_OK); /* differences in double */
      assert_int_equal(ffd_run(ctx_of(c), &l, DF_FFD_OUTSIDE_KEEP, &cl, cp, 1, &o), DF_OK);
      double en = 0, et = 0;
      for (size_t i = 0; i < cl.n; ++i) {
        double J[9]; /* J[r][a] = dX'_r / dx_a */
        for (int a = 0; a < 3; ++a)
          for (int r = 0; r < 3; ++r) {
            const float *xp = d.p + 3 * (6 * i + 2 * a), *xm = d.p + 3 * (6 * i + 2 * a + 1);
            J[3 * r + a] = ((double)xp[r] - xm[r]) / (2 * h);
          }
        double nn[3], tt[3];
        cofactor_apply(J, cl.nrm + 3 * i, nn);
        normalize3(nn);
        for (int r = 0; r < 3; ++r)
          tt[r] = J[3 * r] * cl.tan[4 * i] + J[3 * r + 1] * cl.tan[4 * i + 1] + J[3 * r + 2] * cl.tan[4 * i + 2];
        normalize3(tt);
        for (int r = 0; r < 3; ++r)
          en = tu_max(en, fabs(o.n[3 * i + r] - nn[r])), et = tu_max(et, fabs(o.t[4 * i + r] - tt[r]));
      }
      /* float positions differenced over 2e-3: about 1e-4 of noise */
      if (!(en <= 2e-3 && et <= 2e-3))
        fail_msg("backend %d shape %zu: normal %.3g, tangent %.3g off the differences", c, s, en, et);
      free(cp), run_free(&o), run_free(&d), cloud_free(&cl), cloud_free(&probe), df_lattice_free(&l);
    }
}

static void test_outside_keep(void **state) {
  (void)state;
  for (int c = 0; c < 2; ++c) {
    df_lattice l = lattice_rest(DF_FFD_BSPLINE, 3, 3, 3, unit_o, unit_f);
    const size_t ncp = lattice_count(&l);
    float *cp = malloc(12 * ncp);
    for (size_t i = 0; i < 3 * ncp; ++i) cp[i] = l.points[i] * 1.5f + 0.25f;
    cloud cl = cloud_random(300, -2, 2);
    size_t want = 0;
    for (size_t i = 0; i < cl.n; ++i)
      want += fabsf(cl.p[3 * i]) > 1 || fabsf(cl.p[3 * i + 1]) > 1 || fabsf(cl.p[3 * i + 2]) > 1;
    run_out o;
    assert_int_equal(ffd_run(ctx_of(c), &l, DF_FFD_OUTSIDE_KEEP, &cl, cp, 1, &o), DF_OK);
    assert_int_equal(o.info.outside_count, want);
    for (size_t i = 0; i < cl.n; ++i) {
      const int out = fabsf(cl.p[3 * i]) > 1 || fabsf(cl.p[3 * i + 1]) > 1 || fabsf(cl.p[3 * i + 2]) > 1;
      for (int a = 0; a < 3; ++a) {
        const double want_p = out ? cl.p[3 * i + a] : cl.p[3 * i + a] * 1.5 + 0.25;
        if (out)
          assert_true(o.p[3 * i + a] == cl.p[3 * i + a] && o.n[3 * i + a] == cl.nrm[3 * i + a]);
        else if (!(fabs(o.p[3 * i + a] - want_p) < 1e-5))
          fail_msg("backend %d point %zu: %g, want %g", c, i, o.p[3 * i + a], want_p);
      }
    }
    free(cp), run_free(&o), cloud_free(&cl), df_lattice_free(&l);
  }
}

static void test_kernel_vs_reference(void **state) {
  (void)state;
  const size_t full[] = {1, 7, 1000, 20000}, small[] = {1, 7, 64, 300}, *sizes = tu_small() ? small : full;
  /* both kernel shapes on this device: float8 lanes and a point per work-item */
  for (int shape = 0; shape < 2; ++shape) {
    tu_cl_ctx_switch("DF_FFD_KERNEL", shape ? "point" : "lanes");
    for (size_t s = 0; s < sizeof shapes / sizeof shapes[0]; ++s)
      for (size_t z = 0; z < 4; ++z)
        for (int dirs = 0; dirs < 2; ++dirs) {
          df_lattice l = lattice_rest(shapes[s].basis, shapes[s].L, shapes[s].M, shapes[s].N, skew_o, skew_f);
          const size_t ncp = lattice_count(&l);
          float *cp = malloc(12 * ncp);
          for (size_t i = 0; i < 3 * ncp; ++i) cp[i] = l.points[i] + (float)tu_uniform(-0.5, 0.5);
          cloud cl = cloud_random(sizes[z], -2, 3); /* the skew frame spans about -2..3.5: some points outside */
          run_out a, b;
          assert_int_equal(
              ffd_run(tu_cl_ctx, &l, s % 2 ? DF_FFD_OUTSIDE_EXTEND : DF_FFD_OUTSIDE_KEEP, &cl, cp, dirs, &a), DF_OK);
          assert_int_equal(
              ffd_run(tu_ref_ctx, &l, s % 2 ? DF_FFD_OUTSIDE_EXTEND : DF_FFD_OUTSIDE_KEEP, &cl, cp, dirs, &b), DF_OK);
          double e = 0, ed = 0, ext = 1;
          for (size_t i = 0; i < 3 * cl.n; ++i) {
            e = tu_max(e, fabs((double)a.p[i] - b.p[i])), ext = fmax(ext, fabs(b.p[i]));
            if (dirs) ed = tu_max(ed, fabs((double)a.n[i] - b.n[i]));
          }
          for (size_t i = 0; dirs && i < 4 * cl.n; ++i) ed = tu_max(ed, fabs((double)a.t[i] - b.t[i]));
          /* EXTEND moves points past the lattice, where the cubic extension's
           * Jacobian grows and its cofactors cancel: 1e-4 inside, 2e-3 there */
          if (!(e <= 1e-5 * ext && ed <= (s % 2 ? 2e-3 : 1e-4)))
            fail_msg("%s: shape %zu n=%zu dirs %d: positions %.3g (extent %.3g), directions %.3g",
                     shape ? "point" : "lanes", s, cl.n, dirs, e, ext, ed);
          free(cp), run_free(&a), run_free(&b), cloud_free(&cl), df_lattice_free(&l);
        }
  }
  tu_cl_ctx_switch("DF_FFD_KERNEL", NULL);
}

/* Check mode runs the reference beside the kernel and reports the error. */
static void test_check_mode(void **state) {
  (void)state;
  df_context *ctx = tu_context(DF_BACKEND_OPENCL, DF_CONTEXT_CHECK);
  df_lattice l = lattice_rest(DF_FFD_BERNSTEIN, 2, 3, 2, unit_o, unit_f);
  cloud cl = cloud_random(300, -1, 1);
  run_out o;
  assert_int_equal(ffd_run(ctx, &l, DF_FFD_OUTSIDE_KEEP, &cl, l.points, 1, &o), DF_OK);
  assert_true(o.info.last_check_error >= 0 && o.info.last_check_error < 1e-5);
  assert_true(o.info.last_kernel_ms >= 0);
  run_free(&o), cloud_free(&cl), df_lattice_free(&l);
  df_context_destroy(ctx);
}

static void test_bad_input(void **state) {
  (void)state;
  for (int c = 0; c < 2; ++c) {
    df_context *ctx = ctx_of(c);
    df_lattice l = lattice_rest(DF_FFD_BERNSTEIN, 2, 2, 2, unit_o, unit_f);
    cloud cl = cloud_random(10, -1, 1);
    df_ffd *f = NULL;
    df_ffd_desc d = {&l, cl.n, DF_VIEW(cl.p, 3 * cl.n), {0}, {0}, DF_FFD_OUTSIDE_KEEP};
    d.outside = (df_ffd_outside)7;
    assert_int_equal(df_ffd_create(ctx, &d, &f), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "desc.outside"));
    d.outside = DF_FFD_OUTSIDE_KEEP;
    l.frame[2][0] = 2, l.frame[2][1] = 2, l.frame[2][2] = 0; /* U in the plane of S and T */
    assert_int_equal(df_ffd_create(ctx, &d, &f), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "coplanar"));
    l.frame[2][0] = 0, l.frame[2][1] = 0, l.frame[2][2] = 2;
    l.dims[1] = 17;
    assert_int_equal(df_ffd_create(ctx, &d, &f), DF_ERR_LIMIT);
    l.dims[1] = 2;
    cl.p[4] = NAN;
    assert_int_equal(df_ffd_create(ctx, &d, &f), DF_ERR_NON_FINITE);
    assert_non_null(strstr(df_last_error(ctx), "desc.positions[1]"));
    cl.p[4] = 0;
    assert_int_equal(df_ffd_create(ctx, &d, &f), DF_OK);
    float *o = tu_poisoned(3 * cl.n), cp[81];
    memcpy(cp, l.points, sizeof cp);
    cp[40] = INFINITY;
    df_ffd_output out = {DF_VIEW_MUT(o, 3 * cl.n), {0}, {0}};
    assert_int_equal(df_ffd_run(f, &(df_ffd_input){DF_VIEW(cp, 81)}, &out), DF_ERR_NON_FINITE);
    assert_non_null(strstr(df_last_error(ctx), "control point 13"));
    assert_true(isnan(o[0]) && isnan(o[29])); /* untouched */
    cp[40] = 0;
    assert_int_equal(df_ffd_run(f, &(df_ffd_input){DF_VIEW(cp, 80)}, &out), DF_ERR_BUFFER_TOO_SMALL);
    float nrm[30];
    out.normals = DF_VIEW_MUT(nrm, 30);
    assert_int_equal(df_ffd_run(f, &(df_ffd_input){DF_VIEW(cp, 81)}, &out), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "out.normals"));
    df_ffd_destroy(f);
    /* zero points: success, nothing to do */
    d.point_count = 0;
    assert_int_equal(df_ffd_create(ctx, &d, &f), DF_OK);
    out = (df_ffd_output){DF_VIEW_MUT(o, 0), {0}, {0}};
    assert_int_equal(df_ffd_run(f, &(df_ffd_input){DF_VIEW(cp, 81)}, &out), DF_OK);
    df_ffd_destroy(f);
    free(o), cloud_free(&cl), df_lattice_free(&l);
  }
}

/* The file: a round trip keeps every float; each malformed file is refused
 * naming its line. */
static void test_lattice_file(void **state) {
  (void)state;
  char path[] = "/tmp/df_test_ffd_XXXXXX";
  int fd = mkstemp(path);
  assert_true(fd >= 0);
  close(fd);
  float pts[30];
  for (int i = 0; i < 30; ++i) pts[i] = (float)tu_uniform(-1e-3, 1e-3) * (i % 3 ? 1.0f : 1e6f);
  df_lattice made;
  assert_int_equal(df_lattice_make(NULL, pts, 10, (const uint32_t[3]){2, 3, 1}, DF_FFD_BSPLINE, 0.1, &made), DF_OK);
  for (size_t i = 0; i < 3 * lattice_count(&made); ++i) made.points[i] += (float)tu_uniform(-1e-4, 1e-4);
  assert_int_equal(df_lattice_write(NULL, path, &made), DF_OK);
  df_lattice back;
  assert_int_equal(df_lattice_read(NULL, path, &back), DF_OK);
  assert_true(back.basis == DF_FFD_BSPLINE && back.dims[0] == 2 && back.dims[1] == 3 && back.dims[2] == 1);
  assert_memory_equal(back.points, made.points, 12 * lattice_count(&made));
  assert_memory_equal(back.frame, made.frame, sizeof made.frame);
  assert_memory_equal(back.origin, made.origin, sizeof made.origin);
  /* the made lattice holds every point, with the margin inside it */
  for (int i = 0; i < 10; ++i)
    for (int a = 0; a < 3; ++a)
      assert_true(pts[3 * i + a] > made.origin[a] && pts[3 * i + a] < made.origin[a] + made.frame[a][a]);
  df_lattice_free(&back), df_lattice_free(&made);
  unlink(path);
  static const char head[] = "ffd 1 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n";
  static const char eight[] = "0 0 0\n0 0 1\n0 1 0\n0 1 1\n1 0 0\n1 0 1\n1 1 0\n1 1 1\n";
  static const struct {
    const char *text, *message;
    df_status st;
  } bad[] = {
      {"fdd 1 1 1\n", "t:1: expected the header 'ffd L M N [bernstein|bspline]'", DF_ERR_IO},
      {"# c\n\nffd 1 1 1 nurbs\n", "t:3: unknown basis 'nurbs'", DF_ERR_IO},
      {"ffd -3 1 1\n", "t:1: L, M, N are counts; got -3 1 1", DF_ERR_IO},
      {"ffd 0 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n", "t:1: 0 x 1 x 1 degrees", DF_ERR_LIMIT},
      {"ffd 17 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n", "in 1..16", DF_ERR_LIMIT},
      {"ffd 1025 1 1 bspline\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n", "in 1..1024", DF_ERR_LIMIT},
      {"ffd 1 1 1\norigin 0 0\n", "t:2: expected 'origin x y z'", DF_ERR_IO},
      {"ffd 1 1 1\norigin 0 0 0\nt 1 0 0\n", "t:3: expected 's x y z'", DF_ERR_IO},
      {"ffd 1 1 1\norigin 0 0 0\ns 1 0 0\nt 2 0 0\nu 0 0 1\n", "coplanar", DF_ERR_INVALID_ARGUMENT},
      {"ffd 1 1 1\norigin nan 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n", "not finite", DF_ERR_NON_FINITE},
      {"ffd 1 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n0 0 0\n", "t:6: 1 control points, expected", DF_ERR_IO},
      {"ffd 1 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n0 0 0\n0 0 x\n", "t:7: control point 1: expected 'x y z'",
       DF_ERR_IO},
      {"ffd 1 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n0 0 0\n1e39 0 0\n",
       "t:7: control point 1 is not a finite float", DF_ERR_NON_FINITE},
      {"ffd 16 16 16\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n", "4913 control points cannot fit", DF_ERR_IO},
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
    df_lattice l;
    const df_status st = df_lattice_read_memory(NULL, bad[i].text, strlen(bad[i].text), "t", &l);
    if (st != bad[i].st || !strstr(df_last_error(NULL), bad[i].message))
      fail_msg("case %zu: %s: %s (want %s: %s)", i, df_status_string(st), df_last_error(NULL),
               df_status_string(bad[i].st), bad[i].message);
    assert_null(l.points);
  }
  char text[512];
  snprintf(text, sizeof text, "%s%s1 1 1\n", head, eight);
  df_lattice l;
  assert_int_equal(df_lattice_read_memory(NULL, text, strlen(text), "t", &l), DF_ERR_IO);
  assert_non_null(strstr(df_last_error(NULL), "t:14: text after the last of 8 control points"));
  snprintf(text, sizeof text, "%s%s", head, eight);
  assert_int_equal(df_lattice_read_memory(NULL, text, strlen(text), "t", &l), DF_OK);
  assert_true(l.basis == DF_FFD_BERNSTEIN && l.points[23] == 1.0f);
  df_lattice_free(&l);
}

/* Far outside with EXTEND: a B-spline point 1e10 lattice widths away (its
 * segment index once overflowed int: fuzz_lattice) runs, finite, the same
 * on both backends; a degree-16 extension that overflows float is refused,
 * naming the point. */
static void test_far_outside(void **state) {
  (void)state;
  float got[2][3];
  for (int c = 0; c < 2; ++c) {
    df_lattice l = lattice_rest(DF_FFD_BSPLINE, 2, 1, 1, unit_o, unit_f);
    const size_t ncp = lattice_count(&l);
    for (size_t i = 0; i < 3 * ncp; ++i) l.points[i] += 0.01f * (float)(i % 5);
    cloud cl = cloud_random(1, 0, 0);
    cl.p[0] = -2e10f, cl.p[1] = 0.25f, cl.p[2] = -0.5f;
    run_out o;
    assert_int_equal(ffd_run(ctx_of(c), &l, DF_FFD_OUTSIDE_EXTEND, &cl, l.points, 0, &o), DF_OK);
    assert_int_equal(o.info.outside_count, 1);
    memcpy(got[c], o.p, sizeof got[c]);
    run_free(&o), cloud_free(&cl), df_lattice_free(&l);
    df_lattice b = lattice_rest(DF_FFD_BERNSTEIN, 16, 1, 1, unit_o, unit_f);
    const size_t nb = lattice_count(&b);
    for (size_t i = 0; i < 3 * nb; i += 7) b.points[i] += 1e3f; /* a non-linear lattice: the degree-16 terms live */
    cloud far = cloud_random(2, 0, 0);
    far.p[3] = 1e4f; /* point 1: s = 5000 */
    df_ffd_desc d = {&b, 2, DF_VIEW(far.p, 6), {0}, {0}, DF_FFD_OUTSIDE_EXTEND};
    df_ffd *f;
    assert_int_equal(df_ffd_create(ctx_of(c), &d, &f), DF_OK);
    float out[6];
    assert_int_equal(
        df_ffd_run(f, &(df_ffd_input){DF_VIEW(b.points, 3 * nb)}, &(df_ffd_output){DF_VIEW_MUT(out, 6), {0}, {0}}),
        DF_ERR_NON_FINITE);
    assert_non_null(strstr(df_last_error(ctx_of(c)), "point 1 deformed to a non-finite position"));
    df_ffd_destroy(f), cloud_free(&far), df_lattice_free(&b);
  }
  for (int a = 0; a < 3; ++a) {
    assert_true(isfinite(got[0][a]) && isfinite(got[1][a]));
    if (!(fabs(got[0][a] - got[1][a]) <= 1e-3 * fmax(1, fabs(got[1][a]))))
      fail_msg("coordinate %d: %g (OpenCL) vs %g (reference)", a, got[0][a], got[1][a]);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_rest_lattice_is_identity),
      cmocka_unit_test(test_affine_precision),
      cmocka_unit_test(test_trilinear_and_corners),
      cmocka_unit_test(test_jacobian_by_differences),
      cmocka_unit_test(test_outside_keep),
      cmocka_unit_test(test_kernel_vs_reference),
      cmocka_unit_test(test_check_mode),
      cmocka_unit_test(test_bad_input),
      cmocka_unit_test(test_lattice_file),
      cmocka_unit_test(test_far_outside),
  };
  return TU_RUN_GROUP("ffd", tests, tu_setup_both, tu_teardown_both);
}
