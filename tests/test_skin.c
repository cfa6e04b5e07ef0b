/* Skinning: OpenCL kernels against the reference on random rigs, and the
 * methods' own properties on both backends. */
#include "test_util.h"
#include "support/fixtures.h"
#include "ref/skin.h"
#include "dfcl.h"
#include "core/internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Documented kernel tolerances (docs/algorithms.md): relative L2 error of
 * the OpenCL output against the double-precision reference. */
#define TOL_POSITIONS 1e-5
#define TOL_UNIT 1e-5

static df_context *cl_ctx, *ref_ctx;

static int setup(void **state) {
  (void)state;
  tu_seed_init();
  cl_ctx = tu_context(DF_BACKEND_OPENCL, 0);
  ref_ctx = tu_context(DF_BACKEND_REFERENCE, 0);
  return cl_ctx && ref_ctx ? 0 : -1;
}

/* DQS has two kernel shapes (DF_SKIN_KERNEL: block, a CPU device's, and
 * vertex); the context reads the switch when made. NULL: the default. */
static void switch_shape(const char *shape) {
  if (shape) setenv("DF_SKIN_KERNEL", shape, 1);
  else unsetenv("DF_SKIN_KERNEL");
  df_context_destroy(cl_ctx);
  cl_ctx = tu_context(DF_BACKEND_OPENCL, 0);
  assert_non_null(cl_ctx);
}

static const char *const dqs_shapes[] = {"block", "vertex"};

static int teardown(void **state) {
  (void)state;
  df_context_destroy(cl_ctx);
  df_context_destroy(ref_ctx);
  return 0;
}

typedef struct outputs {
  float *p, *n, *t;
} outputs;

static outputs outputs_poisoned(size_t n) {
  outputs o = {tu_poisoned(3 * n), tu_poisoned(3 * n), tu_poisoned(4 * n)};
  return o;
}
static void outputs_free(outputs *o) {
  free(o->p);
  free(o->n);
  free(o->t);
}
static df_skin_output as_output(const outputs *o, size_t n, int normals, int tangents) {
  df_skin_output out = {{o->p, n * 12, 0}, {normals ? o->n : NULL, n * 12, 0}, {tangents ? o->t : NULL, n * 16, 0}};
  return out;
}

static void run_one(df_context *ctx, const df_skin_desc *d, const float *mats, const outputs *o, int normals,
                    int tangents) {
  df_skin *s = NULL;
  df_status st = df_skin_create(ctx, d, &s);
  if (st) print_error("create: %s\n", df_last_error(ctx));
  assert_int_equal(st, DF_OK);
  df_skin_output out = as_output(o, d->vertex_count, normals, tangents);
  st = df_skin_run(s, &(df_skin_input){DF_VIEW(mats, 12 * (size_t)d->joint_count)}, &out);
  if (st) print_error("run: %s\n", df_last_error(ctx));
  assert_int_equal(st, DF_OK);
  df_skin_destroy(s);
}

/* DQS: a vertex whose hemisphere choice is within float rounding (ref/skin.h,
 * DF_REF_DQS_SIGN_UNDEFINED) may rightly differ between the kernel and the
 * reference; it is zeroed in both outputs and counted. */
static void skip_dqs_ambiguous(const tu_rig *rig, uint32_t K, const float *mats, uint32_t J, outputs *a, outputs *b) {
  const df_ref_skin_data rd = {rig->n, K, NULL, rig->joints, rig->weights, rig->positions, NULL, NULL};
  double *q = malloc(sizeof(double) * 4 * J);
  assert_non_null(q);
  df_ref_dqs_rotations(mats, J, q);
  size_t skipped = 0;
  for (size_t v = 0; v < rig->n; ++v)
    if (df_ref_dqs_margin(&rd, q, v) < DF_REF_DQS_SIGN_UNDEFINED) {
      memset(a->p + 3 * v, 0, 12), memset(b->p + 3 * v, 0, 12), memset(a->n + 3 * v, 0, 12), memset(b->n + 3 * v, 0, 12);
      memset(a->t + 4 * v, 0, 16), memset(b->t + 4 * v, 0, 16);
      ++skipped;
    }
  if (skipped) printf("n=%zu K=%u: %zu vertex(es) with an ambiguous DQS hemisphere not compared\n", rig->n, K, skipped);
  free(q);
}

/* One kernel-vs-reference comparison; returns nothing, asserts. */
static void compare(size_t n, uint32_t K, df_skin_method method, int scale) {
  uint32_t J = K + 3 + tu_below(20);
  tu_rig rig;
  tu_rig_random(&rig, n, K, J);
  float *mats = malloc(sizeof(float) * 12 * J);
  assert_non_null(mats);
  tu_random_pose(mats, J, scale);
  int normals = 1, tangents = 1;
  df_skin_desc d = tu_rig_desc(&rig, method, normals, tangents);
  outputs a = outputs_poisoned(n), b = outputs_poisoned(n);
  run_one(cl_ctx, &d, mats, &a, normals, tangents);
  run_one(ref_ctx, &d, mats, &b, normals, tangents);
  if (method == DF_SKIN_LBS) {
    /* A numerically singular blend leaves the normal's orientation undefined
     * in float (ref/skin.h): those normals are not compared. */
    df_ref_skin_data rd = {n, K, NULL, rig.joints, rig.weights, rig.positions, NULL, NULL};
    size_t skipped = 0;
    for (size_t v = 0; v < n; ++v)
      if (df_ref_lbs_det_ratio(&rd, mats, v) < DF_REF_NORMAL_UNDEFINED) {
        memset(a.n + 3 * v, 0, 12), memset(b.n + 3 * v, 0, 12);
        ++skipped;
      }
    if (skipped) printf("n=%zu K=%u: %zu vertex normal(s) with a singular blend not compared\n", n, K, skipped);
  } else {
    skip_dqs_ambiguous(&rig, K, mats, J, &a, &b);
  }
  double ep = tu_rel_l2(a.p, b.p, 3 * n), en = tu_rel_l2(a.n, b.n, 3 * n), et = tu_rel_l2(a.t, b.t, 4 * n);
  if (!(ep <= TOL_POSITIONS) || !(en <= TOL_UNIT) || !(et <= TOL_UNIT))
    print_error("n=%zu K=%u %s%s: rel L2 positions %.3g normals %.3g tangents %.3g\n", n, K,
                method == DF_SKIN_LBS ? "LBS" : "DQS", scale ? " (scale)" : "", ep, en, et);
  assert_true(ep <= TOL_POSITIONS);
  assert_true(en <= TOL_UNIT);
  assert_true(et <= TOL_UNIT);
  outputs_free(&a);
  outputs_free(&b);
  free(mats);
  tu_rig_free(&rig);
}

static const size_t sizes_full[] = {1, 7, 1000, 100003};
static const size_t sizes_small[] = {1, 7, 300};
static const uint32_t influences_all[] = {1, 2, 3, 4, 5, 6, 7, 8, 12};
static const uint32_t influences_small[] = {1, 4, 8, 12};

static void sweep(df_skin_method method, int scale) {
  if (method == DF_SKIN_DQS && tu_no_dqs()) skip();
  const size_t *sizes = tu_small() ? sizes_small : sizes_full;
  size_t ns = tu_small() ? 3 : 4;
  const uint32_t *ks = tu_small() ? influences_small : influences_all;
  size_t nk = tu_small() ? 4 : 9;
  for (size_t i = 0; i < ns; ++i)
    for (size_t k = 0; k < nk; ++k) compare(sizes[i], ks[k], method, scale);
}

static void test_lbs_kernel_vs_reference(void **state) {
  (void)state;
  sweep(DF_SKIN_LBS, 0);
}
static void test_lbs_kernel_vs_reference_scaled(void **state) {
  (void)state;
  sweep(DF_SKIN_LBS, 1);
}
/* Both shapes, with sizes that leave the block kernel a partial block
 * (1, 7, 100003) and none (1000). */
static void test_dqs_kernel_vs_reference(void **state) {
  (void)state;
  for (int i = 0; i < 2; ++i) {
    switch_shape(dqs_shapes[i]);
    sweep(DF_SKIN_DQS, 0);
  }
  switch_shape(NULL);
}
static void test_dqs_two_phase_kernel_vs_reference(void **state) {
  (void)state;
  for (int i = 0; i < 2; ++i) {
    switch_shape(dqs_shapes[i]);
    sweep(DF_SKIN_DQS, 1);
  }
  switch_shape(NULL);
}

/* DQS with more than 65536 distinct (dominant, joint) pairs: the kernel
 * checks each influence's hemisphere itself instead of the host. */
static void test_dqs_unpaired_kernel_vs_reference(void **state) {
  (void)state;
  if (tu_no_dqs()) skip();
  const size_t n = tu_small() ? 24000 : 60000;
  const uint32_t J = 1000;
  df_skin_method m = DF_SKIN_DQS;
  for (int run = 0; run < 4; ++run) {
    const int scale = run % 2;
    if (scale == 0) switch_shape(dqs_shapes[run / 2]);
    tu_rig rig;
    tu_rig_random(&rig, n, 4, J);
    float *mats = malloc(sizeof(float) * 12 * J);
    tu_random_pose(mats, J, scale);
    df_skin_desc d = tu_rig_desc(&rig, m, 1, 1);
    outputs a = outputs_poisoned(n), b = outputs_poisoned(n);
    df_skin *s;
    assert_int_equal(df_skin_create(cl_ctx, &d, &s), DF_OK);
    df_skin_output out = as_output(&a, n, 1, 1);
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, 12 * J)}, &out), DF_OK);
    df_skin_info info;
    df_skin_get_info(s, &info);
    assert_int_equal(info.dqs_pairs, 0); /* over 65536 pairs: unpaired kernel */
    df_skin_destroy(s);
    run_one(ref_ctx, &d, mats, &b, 1, 1);
    skip_dqs_ambiguous(&rig, 4, mats, J, &a, &b);
    assert_true(tu_rel_l2(a.p, b.p, 3 * n) <= TOL_POSITIONS);
    assert_true(tu_rel_l2(a.n, b.n, 3 * n) <= TOL_UNIT);
    assert_true(tu_rel_l2(a.t, b.t, 4 * n) <= TOL_UNIT);
    outputs_free(&a);
    outputs_free(&b);
    free(mats);
    tu_rig_free(&rig);
  }
  switch_shape(NULL);
  /* and the small random rigs of the sweeps do use the pair table */
  tu_rig rig;
  tu_rig_random(&rig, 100, 3, 7);
  float mats[84];
  tu_random_pose(mats, 7, 0);
  df_skin_desc d = tu_rig_desc(&rig, m, 0, 0);
  df_skin *s;
  assert_int_equal(df_skin_create(cl_ctx, &d, &s), DF_OK);
  float *p = tu_poisoned(300);
  df_skin_output out = {{p, 1200, 0}, {0}, {0}};
  assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &out), DF_OK);
  df_skin_info info;
  df_skin_get_info(s, &info);
  assert_true(info.dqs_pairs > 0 && info.dqs_pairs <= 7 * 7);
  free(p);
  df_skin_destroy(s);
  tu_rig_free(&rig);
}

/* Strided outputs are written element by element, the gaps untouched. */
static void test_strided_output(void **state) {
  (void)state;
  const size_t n = 37;
  tu_rig rig;
  tu_rig_random(&rig, n, 3, 6);
  float mats[72];
  tu_random_pose(mats, 6, 0);
  df_skin_desc d = tu_rig_desc(&rig, DF_SKIN_LBS, 1, 0);
  outputs ref = outputs_poisoned(n);
  run_one(ref_ctx, &d, mats, &ref, 1, 0);
  df_context *ctxs[2] = {cl_ctx, ref_ctx};
  for (int c = 0; c < 2; ++c) {
    /* interleaved: position (3), sentinel, normal (3), sentinel = 8 floats */
    float *buf = malloc(sizeof(float) * 8 * n);
    for (size_t i = 0; i < 8 * n; ++i) buf[i] = 12345.0f;
    df_skin *s;
    assert_int_equal(df_skin_create(ctxs[c], &d, &s), DF_OK);
    df_skin_output out = {{buf, 32 * n, 32}, {buf + 4, 32 * n - 16, 32}, {NULL, 0, 0}};
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &out), DF_OK);
    for (size_t v = 0; v < n; ++v) {
      for (int i = 0; i < 3; ++i) {
        assert_true(fabsf(buf[8 * v + i] - ref.p[3 * v + i]) <= 1e-5f);
        assert_true(fabsf(buf[8 * v + 4 + i] - ref.n[3 * v + i]) <= 1e-5f);
      }
      assert_true(buf[8 * v + 3] == 12345.0f);
      assert_true(buf[8 * v + 7] == 12345.0f);
    }
    df_skin_destroy(s);
    free(buf);
  }
  outputs_free(&ref);
  tu_rig_free(&rig);
}

/* Where the device shares host memory the kernel writes the caller's
 * packed, 16-byte aligned arrays in place (dfcl_outs_bind, tested in
 * test_cl); with zero-copy off, or a misaligned array, the outputs are read
 * back. Every path gives the same bits. */
static void test_output_paths(void **state) {
  (void)state;
  const size_t n = 1003;
  tu_rig rig;
  tu_rig_random(&rig, n, 4, 9);
  float mats[12 * 9];
  tu_random_pose(mats, 9, 0);
  const int unified = dfcl_zero_copy(cl_ctx->cl);
  printf("device host-unified (zero-copy outputs): %s\n", unified ? "yes" : "no");
  for (int m = 0; m < 2; ++m) {
    if (m == 1 && tu_no_dqs()) break;
    df_skin_desc d = tu_rig_desc(&rig, m ? DF_SKIN_DQS : DF_SKIN_LBS, 1, 1);
    df_skin *s;
    assert_int_equal(df_skin_create(cl_ctx, &d, &s), DF_OK);
    df_skin_input in = {DF_VIEW(mats, sizeof mats / sizeof *mats)};
    outputs ref = outputs_poisoned(n);
    run_one(ref_ctx, &d, mats, &ref, 1, 1);
    outputs a[3];
    float *spare[3];
    for (int path = 0; path < 3; ++path) { /* in place if unified; read back; misaligned (read back) */
      dfcl_set_zero_copy(cl_ctx->cl, path != 1);
      a[path] = outputs_poisoned(n + 1);
      spare[path] = a[path].p;
      if (path == 2) a[path].p += 1; /* 4 bytes off 16-byte alignment */
      df_skin_output out = as_output(&a[path], n, 1, 1);
      assert_int_equal(df_skin_run(s, &in, &out), DF_OK);
      assert_true(tu_rel_l2(a[path].p, ref.p, 3 * n) <= TOL_POSITIONS);
      assert_memory_equal(a[path].p, a[0].p, 12 * n);
      assert_memory_equal(a[path].n, a[0].n, 12 * n);
      assert_memory_equal(a[path].t, a[0].t, 16 * n);
    }
    dfcl_set_zero_copy(cl_ctx->cl, unified);
    for (int path = 0; path < 3; ++path) a[path].p = spare[path], outputs_free(&a[path]);
    outputs_free(&ref);
    df_skin_destroy(s);
  }
  tu_rig_free(&rig);
}

/* ------------------------------------------------------------ properties */

static void for_each_backend_method(void (*fn)(df_context *, df_skin_method)) {
  df_context *ctxs[2] = {cl_ctx, ref_ctx};
  for (int c = 0; c < 2; ++c) {
    fn(ctxs[c], DF_SKIN_LBS);
    if (!tu_no_dqs()) fn(ctxs[c], DF_SKIN_DQS);
  }
}

static void identity_pose(df_context *ctx, df_skin_method m) {
  const size_t n = 513;
  tu_rig rig;
  tu_rig_random(&rig, n, 4, 9);
  float mats[9 * 12];
  for (int j = 0; j < 9; ++j) {
    static const float id[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    memcpy(mats + 12 * j, id, sizeof id);
  }
  df_skin_desc d = tu_rig_desc(&rig, m, 1, 1);
  outputs o = outputs_poisoned(n);
  run_one(ctx, &d, mats, &o, 1, 1);
  for (size_t i = 0; i < 3 * n; ++i) {
    assert_true(fabsf(o.p[i] - rig.positions[i]) <= 1e-6f);
    assert_true(fabsf(o.n[i] - rig.normals[i]) <= 1e-6f);
  }
  for (size_t i = 0; i < 4 * n; ++i) assert_true(fabsf(o.t[i] - rig.tangents[i]) <= 1e-6f);
  outputs_free(&o);
  tu_rig_free(&rig);
}
static void test_identity_pose_gives_rest(void **state) {
  (void)state;
  for_each_backend_method(identity_pose);
}

/* One rigid transform on every bone moves the mesh rigidly. */
static void rigid_all_bones(df_context *ctx, df_skin_method m) {
  const size_t n = 1001;
  tu_rig rig;
  tu_rig_random(&rig, n, 5, 11);
  float one[12], mats[11 * 12];
  tu_random_pose(one, 1, 0);
  for (int j = 0; j < 11; ++j) memcpy(mats + 12 * j, one, sizeof one);
  df_skin_desc d = tu_rig_desc(&rig, m, 1, 1);
  outputs o = outputs_poisoned(n);
  run_one(ctx, &d, mats, &o, 1, 1);
  for (size_t v = 0; v < n; ++v) {
    const float *x = rig.positions + 3 * v, *nn = rig.normals + 3 * v;
    for (int i = 0; i < 3; ++i) {
      double e = one[4 * i] * x[0] + one[4 * i + 1] * x[1] + one[4 * i + 2] * x[2] + one[4 * i + 3];
      double en = one[4 * i] * nn[0] + one[4 * i + 1] * nn[1] + one[4 * i + 2] * nn[2];
      assert_true(fabs(o.p[3 * v + i] - e) <= 2e-6 * 4);
      assert_true(fabs(o.n[3 * v + i] - en) <= 2e-6);
    }
  }
  outputs_free(&o);
  tu_rig_free(&rig);
}
static void test_rigid_motion_reproduced(void **state) {
  (void)state;
  for_each_backend_method(rigid_all_bones);
}

/* Candy wrapper: two-bone cylinder, bone 1 twisted 180 degrees about the
 * axis. LBS collapses the middle cross-section; DQS keeps its radius. */
static void candy_wrapper(df_context *ctx, df_skin_method m) {
  df_cylinder c;
  assert_int_equal(df_cylinder_create(41, 32, 0.5f, 4.0f, 2, 0.25f, &c), DF_OK);
  float mats[24] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  const float axis[3] = {0, 1, 0};
  df_affine_rotation(mats + 12, axis, (float)M_PI, c.bone_origins + 3);
  df_skin_desc d = {.vertex_count = c.vertex_count,
                    .influences = 2,
                    .joint_count = 2,
                    .positions = {c.positions, c.vertex_count * 12, 0},
                    .normals = {c.normals, c.vertex_count * 12, 0},
                    .joints = {c.joints, c.vertex_count * 4, 0},
                    .weights = {c.weights, c.vertex_count * 8, 0},
                    .method = m};
  outputs o = outputs_poisoned(c.vertex_count);
  run_one(ctx, &d, mats, &o, 1, 0);
  uint32_t mid = 20; /* ring 20 of 41 sits at the joint, y = 2 */
  assert_true(fabsf(c.positions[3 * (mid * 32) + 1] - 2.0f) < 1e-6f);
  for (uint32_t k = 0; k < 32; ++k) {
    const float *p = o.p + 3 * (mid * 32 + k);
    double r = sqrt((double)p[0] * p[0] + (double)p[2] * p[2]);
    if (m == DF_SKIN_LBS) assert_true(r < 0.1 * 0.5);
    else assert_true(fabs(r - 0.5) <= 0.01 * 0.5);
  }
  outputs_free(&o);
  df_cylinder_free(&c);
}
static void test_candy_wrapper(void **state) {
  (void)state;
  for_each_backend_method(candy_wrapper);
}

/* A single bone with non-uniform scale and shear reproduces M x exactly,
 * with DQS through the two-phase path, and normals follow A^-T. */
static void single_scaled_bone(df_context *ctx, df_skin_method m) {
  const size_t n = 200;
  tu_rig rig;
  tu_rig_random(&rig, n, 1, 1);
  float mat[12];
  tu_random_pose(mat, 1, 1);
  df_skin_desc d = tu_rig_desc(&rig, m, 1, 0);
  df_skin *s;
  assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
  outputs o = outputs_poisoned(n);
  df_skin_output out = as_output(&o, n, 1, 0);
  assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mat, sizeof mat / sizeof *mat)}, &out), DF_OK);
  df_skin_info info;
  df_skin_get_info(s, &info);
  if (m == DF_SKIN_DQS) assert_int_equal(info.last_run_two_phase, 1);
  /* A^-T via the cofactor: rows of A are a0 a1 a2; A^-T n ~ (a1xa2.n, a2xa0.n, a0xa1.n) */
  const float *a0 = mat, *a1 = mat + 4, *a2 = mat + 8;
  double c[3][3];
  const float *rows[3][2] = {{a1, a2}, {a2, a0}, {a0, a1}};
  for (int i = 0; i < 3; ++i) {
    const float *u = rows[i][0], *w = rows[i][1];
    c[i][0] = (double)u[1] * w[2] - (double)u[2] * w[1];
    c[i][1] = (double)u[2] * w[0] - (double)u[0] * w[2];
    c[i][2] = (double)u[0] * w[1] - (double)u[1] * w[0];
  }
  for (size_t v = 0; v < n; ++v) {
    const float *x = rig.positions + 3 * v, *nn = rig.normals + 3 * v;
    double e[3], en[3], len = 0;
    for (int i = 0; i < 3; ++i) {
      e[i] = mat[4 * i] * x[0] + mat[4 * i + 1] * x[1] + mat[4 * i + 2] * x[2] + mat[4 * i + 3];
      en[i] = c[i][0] * nn[0] + c[i][1] * nn[1] + c[i][2] * nn[2];
      len += en[i] * en[i];
    }
    len = sqrt(len);
    for (int i = 0; i < 3; ++i) {
      assert_true(fabs(o.p[3 * v + i] - e[i]) <= 1e-5);
      assert_true(fabs(o.n[3 * v + i] - en[i] / len) <= 1e-5);
    }
  }
  outputs_free(&o);
  df_skin_destroy(s);
  tu_rig_free(&rig);
}
static void test_scaled_bone_exact(void **state) {
  (void)state;
  for_each_backend_method(single_scaled_bone);
}

/* DQS antipodality: a joint given as -q (the same rotation) changes nothing.
 * Matrices cannot express -q, so check the blend through a rotation by
 * more than 180 degrees' worth: bone 1 at +170 degrees and bone 2 at -170
 * degrees (20 degrees apart through 180) blend to 180, not to 0. */
static void antipodal(df_context *ctx, df_skin_method m) {
  if (m != DF_SKIN_DQS) return;
  float pos[3] = {1, 0, 0}, w[2] = {0.5f, 0.5f};
  uint16_t j[2] = {0, 1};
  float mats[24];
  const float axis[3] = {0, 1, 0}, origin[3] = {0, 0, 0};
  df_affine_rotation(mats, axis, (float)(170.0 * M_PI / 180), origin);
  df_affine_rotation(mats + 12, axis, (float)(-170.0 * M_PI / 180), origin);
  df_skin_desc d = {.vertex_count = 1, .influences = 2, .joint_count = 2, .positions = {pos, 12, 0},
                    .joints = {j, 4, 0}, .weights = {w, 8, 0}, .method = m};
  df_skin *s;
  assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
  float out[3] = {NAN, NAN, NAN};
  df_skin_output o = {{out, 12, 0}, {0}, {0}};
  assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o), DF_OK);
  assert_true(fabsf(out[0] + 1.0f) < 1e-5f); /* rotated by 180: (-1, 0, 0) */
  assert_true(fabsf(out[2]) < 1e-5f);
  df_skin_destroy(s);
}
static void test_dqs_antipodality(void **state) {
  (void)state;
  if (tu_no_dqs()) skip();
  for_each_backend_method(antipodal);
}

/* Check mode passes on a correct kernel and reports the worst vertex. */
static void test_check_mode_passes(void **state) {
  (void)state;
  df_context *ctx = tu_context(DF_BACKEND_OPENCL, DF_CONTEXT_CHECK);
  df_context_info ci;
  assert_int_equal(df_context_get_info(ctx, &ci), DF_OK);
  assert_true(ci.flags & DF_CONTEXT_CHECK);
  tu_rig rig;
  tu_rig_random(&rig, 999, 4, 10);
  float mats[120];
  tu_random_pose(mats, 10, 1);
  for (int m = 0; m < (tu_no_dqs() ? 1 : 2); ++m) {
    df_skin_desc d = tu_rig_desc(&rig, m ? DF_SKIN_DQS : DF_SKIN_LBS, 1, 1);
    outputs o = outputs_poisoned(999);
    run_one(ctx, &d, mats, &o, 1, 1);
    outputs_free(&o);
  }
  tu_rig_free(&rig);
  df_context_destroy(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_lbs_kernel_vs_reference),
      cmocka_unit_test(test_lbs_kernel_vs_reference_scaled),
      cmocka_unit_test(test_dqs_kernel_vs_reference),
      cmocka_unit_test(test_dqs_two_phase_kernel_vs_reference),
      cmocka_unit_test(test_dqs_unpaired_kernel_vs_reference),
      cmocka_unit_test(test_strided_output),
      cmocka_unit_test(test_output_paths),
      cmocka_unit_test(test_identity_pose_gives_rest),
      cmocka_unit_test(test_rigid_motion_reproduced),
      cmocka_unit_test(test_candy_wrapper),
      cmocka_unit_test(test_scaled_bone_exact),
      cmocka_unit_test(test_dqs_antipodality),
      cmocka_unit_test(test_check_mode_passes),
  };
  return TU_RUN_GROUP("skin", tests, setup, teardown);
}
