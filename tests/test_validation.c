/* One test per validation rule of df_skin_create / df_skin_run, each
 * expecting its specific status, a message naming the field and index, and
 * (for run) an output left untouched. Runs on both backends. */
#include "test_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static df_context *ctxs[2];

static int setup(void **state) {
  (void)state;
  tu_seed_init();
  ctxs[0] = tu_context(DF_BACKEND_OPENCL, 0);
  ctxs[1] = tu_context(DF_BACKEND_REFERENCE, 0);
  return 0;
}
static int teardown(void **state) {
  (void)state;
  df_context_destroy(ctxs[0]);
  df_context_destroy(ctxs[1]);
  return 0;
}

/* A valid 10-vertex, 3-influence rig to break one field of at a time. */
typedef struct fixture {
  tu_rig rig;
  df_skin_desc desc;
} fixture;

static void fixture_make(fixture *f) {
  tu_rig_random(&f->rig, 10, 3, 5);
  f->desc = tu_rig_desc(&f->rig, DF_SKIN_LBS, 1, 1);
}

/* Expects create to fail with `want` on every backend and the message to contain `needle`. */
static void expect_create(const df_skin_desc *d, df_status want, const char *needle) {
  for (int c = 0; c < 2; ++c) {
    df_skin *s = (df_skin *)0x1;
    df_status st = df_skin_create(ctxs[c], d, &s);
    if (st != want || !strstr(df_last_error(ctxs[c]), needle))
      print_error("got %s: '%s'; want %s containing '%s'\n", df_status_string(st), df_last_error(ctxs[c]),
                  df_status_string(want), needle);
    assert_int_equal(st, want);
    assert_null(s);
    assert_non_null(strstr(df_last_error(ctxs[c]), needle));
  }
}

static void test_joint_index_out_of_range(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.rig.joints[3 * 4 + 2] = 5; /* joint_count is 5 */
  expect_create(&f.desc, DF_ERR_JOINT_INDEX, "joints[vertex 4][influence 2] = 5");
  tu_rig_free(&f.rig);
}

static void test_nan_position(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.rig.positions[3 * 7 + 1] = NAN;
  expect_create(&f.desc, DF_ERR_NON_FINITE, "desc.positions[vertex 7][1] is NaN");
  tu_rig_free(&f.rig);
}

static void test_inf_normal(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.rig.normals[3 * 2] = INFINITY;
  expect_create(&f.desc, DF_ERR_NON_FINITE, "desc.normals[vertex 2][0] is Inf");
  tu_rig_free(&f.rig);
}

static void test_nan_tangent(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.rig.tangents[4 * 9 + 3] = NAN;
  expect_create(&f.desc, DF_ERR_NON_FINITE, "desc.tangents[vertex 9][3] is NaN");
  tu_rig_free(&f.rig);
}

static void test_nan_weight(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.rig.weights[3 * 1 + 1] = NAN;
  expect_create(&f.desc, DF_ERR_NON_FINITE, "weights[vertex 1][influence 1] is NaN");
  tu_rig_free(&f.rig);
}

static void test_negative_weight(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.rig.weights[3 * 6] = -0.25f;
  expect_create(&f.desc, DF_ERR_NEGATIVE_WEIGHT, "weights[vertex 6][influence 0] = -0.25 is negative");
  tu_rig_free(&f.rig);
}

static void test_all_zero_weights(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  for (int k = 0; k < 3; ++k) f.rig.weights[3 * 8 + k] = 0.0f;
  expect_create(&f.desc, DF_ERR_ZERO_WEIGHTS, "weights[vertex 8]: all 3 weights are zero");
  tu_rig_free(&f.rig);
}

static void test_duplicate_joint(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.rig.joints[3 * 3 + 2] = f.rig.joints[3 * 3 + 0];
  f.rig.weights[3 * 3 + 2] = 0.2f;
  f.rig.weights[3 * 3 + 0] = 0.3f;
  expect_create(&f.desc, DF_ERR_DUPLICATE_JOINT, "influences 0 and 2");
  tu_rig_free(&f.rig);
}

/* A repeated joint with weight 0 (glTF padding) is accepted. */
static void test_duplicate_joint_with_zero_weight_ok(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.rig.joints[3 * 3 + 2] = f.rig.joints[3 * 3 + 0];
  f.rig.weights[3 * 3 + 2] = 0.0f;
  for (int c = 0; c < 2; ++c) {
    df_skin *s;
    assert_int_equal(df_skin_create(ctxs[c], &f.desc, &s), DF_OK);
    df_skin_destroy(s);
  }
  tu_rig_free(&f.rig);
}

/* Weights off 1 are normalised and counted; the result equals the normalised rig's. */
static void test_weights_not_summing_to_one(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  float mats[60];
  tu_random_pose(mats, 5, 0);
  for (int c = 0; c < 2; ++c) {
    float *want = tu_poisoned(30), *got = tu_poisoned(30);
    df_skin *s;
    df_skin_output o = {{want, 120, 0}, {0}, {0}};
    assert_int_equal(df_skin_create(ctxs[c], &f.desc, &s), DF_OK);
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o), DF_OK);
    df_skin_destroy(s);
    float saved[6];
    memcpy(saved, f.rig.weights + 3 * 4, sizeof saved);
    for (int k = 0; k < 3; ++k) f.rig.weights[3 * 4 + k] *= 2.0f; /* vertex 4 sums to 2 */
    for (int k = 0; k < 3; ++k) f.rig.weights[3 * 5 + k] *= 0.5f; /* vertex 5 sums to 0.5 */
    assert_int_equal(df_skin_create(ctxs[c], &f.desc, &s), DF_OK);
    df_skin_info info;
    df_skin_get_info(s, &info);
    assert_int_equal(info.renormalized_vertices, 2);
    assert_int_equal(info.first_renormalized_vertex, 4);
    o.positions.data = got;
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o), DF_OK);
    for (int i = 0; i < 30; ++i) assert_true(fabsf(got[i] - want[i]) <= 1e-5f);
    df_skin_destroy(s);
    memcpy(f.rig.weights + 3 * 4, saved, sizeof saved);
    free(want);
    free(got);
  }
  tu_rig_free(&f.rig);
}

static void test_stride_too_small(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.desc.positions.stride = 8;
  expect_create(&f.desc, DF_ERR_STRIDE_TOO_SMALL, "desc.positions: stride 8 bytes");
  f.desc.positions.stride = 0;
  f.desc.weights.stride = 11; /* 3 floats are 12 bytes */
  expect_create(&f.desc, DF_ERR_STRIDE_TOO_SMALL, "desc.weights: stride 11");
  tu_rig_free(&f.rig);
}

static void test_buffer_too_small(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.desc.joints.size -= 1;
  expect_create(&f.desc, DF_ERR_BUFFER_TOO_SMALL, "desc.joints: size 59 bytes is below");
  tu_rig_free(&f.rig);
}

static void test_size_overflow(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.desc.vertex_count = (size_t)1 << 31;
  f.desc.positions.stride = (size_t)1 << 40;
  expect_create(&f.desc, DF_ERR_SIZE_OVERFLOW, "desc.positions: stride");
  f.desc.positions.stride = 0;
  f.desc.vertex_count = SIZE_MAX / 2;
  expect_create(&f.desc, DF_ERR_SIZE_OVERFLOW, "vertex_count");
  f.desc.vertex_count = 10;
  f.desc.influences = UINT32_MAX;
  f.desc.joints.size = SIZE_MAX;
  f.desc.weights.size = SIZE_MAX;
  expect_create(&f.desc, DF_ERR_SIZE_OVERFLOW, "exceeds 2^32 slots");
  tu_rig_free(&f.rig);
}

/* Every entry point whose kernels index vertices refuses a count whose
 * largest 32-bit device index would wrap, before it reads the arrays (the
 * arrays here hold one vertex: a missing check reads far past them, which
 * ASan reports, or allocates gigabytes). */
static void test_index32_limits(void **state) {
  (void)state;
  static float one[12];
  static uint32_t tri[3] = {0, 1, 2}, offsets[2] = {0, 3}, handle[1] = {0};
  const size_t big = ((size_t)UINT32_MAX / 4) + 1; /* 2^30 */
  df_mesh m = {big, 1, one, NULL, offsets, tri};
  df_tetmesh t = {big, 1, one, tri};
  for (int c = 0; c < 2; ++c) {
    df_context *ctx = ctxs[c];
    df_arap *a = NULL;
    df_lapedit *e = NULL;
    df_interp *ip = NULL;
    df_blendshapes *b = NULL;
    df_face *f = NULL;
    const df_arap_desc ad = {.mesh = &m, .handles = handle, .handle_count = 1};
    const df_lapedit_desc ld = {.mesh = &m, .handles = handle, .handle_count = 1};
    const df_interp_desc id2 = {.triangles = &m, .target = one}, id3 = {.tets = &t, .target = one};
    const df_blendshapes_desc bd = {big, 0, one, NULL, NULL};
    const df_face_desc fd = {big, one, 1, one, 0, NULL, NULL};
    assert_int_equal(df_arap_create(ctx, &ad, &a), DF_ERR_SIZE_OVERFLOW);
    assert_non_null(strstr(df_last_error(ctx), "df_arap_create: 1073741824 vertices (at most 1073741823"));
    assert_int_equal(df_lapedit_create(ctx, &ld, &e), DF_ERR_SIZE_OVERFLOW);
    assert_non_null(strstr(df_last_error(ctx), "32-bit device indices"));
    assert_int_equal(df_interp_create(ctx, &id2, &ip), DF_ERR_SIZE_OVERFLOW);
    assert_int_equal(df_interp_create(ctx, &id3, &ip), DF_ERR_SIZE_OVERFLOW);
    assert_non_null(strstr(df_last_error(ctx), "df_interp_create: 1073741824 vertices"));
    assert_int_equal(df_blendshapes_create(ctx, &bd, &b), DF_ERR_SIZE_OVERFLOW);
    assert_int_equal(df_face_create(ctx, &fd, &f), DF_ERR_SIZE_OVERFLOW);
    assert_non_null(strstr(df_last_error(ctx), "df_face_create: 1073741824 vertices"));
    assert_null(a), assert_null(e), assert_null(ip), assert_null(b), assert_null(f);
    /* one below the bound passes the index rule (and fails later, on what
     * the one-vertex arrays cannot hold: here the face's missing vertices) */
    m.vertex_count = 3, m.face_count = 1;
    tri[2] = 5;
    assert_int_equal(df_arap_create(ctx, &ad, &a), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "vertex index 5 is not below vertex_count 3"));
    tri[2] = 2, m.vertex_count = big;
  }
}

static void test_bad_arguments(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  df_skin *s;
  for (int c = 0; c < 2; ++c) {
    assert_int_equal(df_skin_create(ctxs[c], NULL, &s), DF_ERR_INVALID_ARGUMENT);
    assert_int_equal(df_skin_create(ctxs[c], &f.desc, NULL), DF_ERR_INVALID_ARGUMENT);
  }
  assert_int_equal(df_skin_create(NULL, &f.desc, &s), DF_ERR_INVALID_ARGUMENT);
  df_skin_desc d = f.desc;
  d.influences = 0;
  expect_create(&d, DF_ERR_INVALID_ARGUMENT, "desc.influences is 0");
  d = f.desc;
  d.joint_count = 0;
  expect_create(&d, DF_ERR_INVALID_ARGUMENT, "desc.joint_count = 0");
  d = f.desc;
  d.method = (df_skin_method)7;
  expect_create(&d, DF_ERR_INVALID_ARGUMENT, "desc.method");
  d = f.desc;
  d.positions.data = NULL;
  expect_create(&d, DF_ERR_INVALID_ARGUMENT, "desc.positions: data is NULL");
  tu_rig_free(&f.rig);
}

/* A zero-sized job is success; run writes nothing. */
static void test_empty_job(void **state) {
  (void)state;
  df_skin_desc d = {.vertex_count = 0, .influences = 4, .joint_count = 1};
  float m[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  for (int c = 0; c < 2; ++c) {
    df_skin *s;
    assert_int_equal(df_skin_create(ctxs[c], &d, &s), DF_OK);
    df_skin_output o = {{NULL, 0, 0}, {0}, {0}};
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(m, sizeof m / sizeof *m)}, &o), DF_OK);
    df_skin_destroy(s);
  }
}

/* Run-time rules: non-finite matrices, output views, attributes without rest data. */
static void test_run_rules(void **state) {
  (void)state;
  fixture f;
  fixture_make(&f);
  f.desc.tangents = (df_view){0};
  float mats[60];
  tu_random_pose(mats, 5, 0);
  for (int c = 0; c < 2; ++c) {
    df_skin *s;
    assert_int_equal(df_skin_create(ctxs[c], &f.desc, &s), DF_OK);
    float *out = tu_poisoned(30), *nrm = tu_poisoned(30), tan[40];
    df_skin_output o = {{out, 120, 0}, {0}, {0}};
    float saved = mats[12 * 3 + 7];
    mats[12 * 3 + 7] = INFINITY;
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o), DF_ERR_NON_FINITE);
    assert_non_null(strstr(df_last_error(ctxs[c]), "joint_matrices[joint 3][7] is Inf"));
    for (int i = 0; i < 30; ++i) assert_true(isnan(out[i])); /* nothing written */
    mats[12 * 3 + 7] = saved;
    o.positions.size = 119;
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o), DF_ERR_BUFFER_TOO_SMALL);
    assert_non_null(strstr(df_last_error(ctxs[c]), "out.positions"));
    o.positions.size = 120;
    o.normals = (df_view_mut){nrm, 120, 4};
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o), DF_ERR_STRIDE_TOO_SMALL);
    assert_non_null(strstr(df_last_error(ctxs[c]), "out.normals"));
    o.normals = (df_view_mut){0};
    o.tangents = (df_view_mut){tan, sizeof tan, 0};
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctxs[c]), "without tangents"));
    for (int i = 0; i < 30; ++i) assert_true(isnan(out[i]));
    assert_int_equal(df_skin_run(s, &(df_skin_input){{0}}, &o), DF_ERR_INVALID_ARGUMENT);
    assert_int_equal(df_skin_set_method(s, (df_skin_method)9), DF_ERR_INVALID_ARGUMENT);
    df_skin_destroy(s);
    free(out);
    free(nrm);
  }
  tu_rig_free(&f.rig);
}

/* df_affine_rotation: a quarter turn about z through (1, 0, 0) maps (2, 0, 0)
 * to (1, 1, 0); a zero, non-finite or missing axis is refused, out untouched. */
static void test_affine_rotation(void **state) {
  (void)state;
  const float z[3] = {0, 0, 2}, o[3] = {1, 0, 0}, zero[3] = {0, 0, 0}, nan3[3] = {NAN, 0, 1};
  float m[12];
  assert_int_equal(df_affine_rotation(m, z, (float)(M_PI / 2), o), DF_OK);
  const float p[3] = {2, 0, 0};
  for (int r = 0; r < 3; ++r) {
    const double y = m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3];
    assert_true(fabs(y - (r == 0 ? 1.0 : r == 1 ? 1.0 : 0.0)) < 1e-6);
  }
  float keep[12];
  memcpy(keep, m, sizeof m);
  assert_int_equal(df_affine_rotation(m, zero, 1.0f, o), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_affine_rotation(m, nan3, 1.0f, o), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_affine_rotation(m, z, INFINITY, o), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_affine_rotation(m, NULL, 1.0f, o), DF_ERR_INVALID_ARGUMENT);
  assert_memory_equal(m, keep, sizeof m);
}

/* A run's views may be strided (an engine's interleaved vertex buffer):
 * the same numbers land in the strided output as in a packed one, from a
 * strided input, on both backends; a view too small or with a stride
 * below its element is refused and writes nothing. */
static void test_strided_run_views(void **state) {
  (void)state;
  enum { N = 5, T = 2 };
  float base[3 * N], d0[3 * N], d1[3 * N];
  for (int i = 0; i < 3 * N; ++i) base[i] = (float)i, d0[i] = 0.5f * (float)(i % 3), d1[i] = -0.25f * (float)(i % 5);
  const df_blendshape_target tg[T] = {{.positions = d0}, {.positions = d1}};
  const df_blendshapes_desc desc = {N, T, base, NULL, tg};
  for (int c = 0; c < 2; ++c) {
    df_blendshapes *b;
    assert_int_equal(df_blendshapes_create(ctxs[c], &desc, &b), DF_OK);
    const float w[T] = {0.75f, -1.5f};
    float packed[3 * N];
    assert_int_equal(df_blendshapes_run(b, &(df_blendshapes_input){DF_VIEW(w, T)},
                                        &(df_blendshapes_output){DF_VIEW_MUT(packed, 3 * N), {0}}),
                     DF_OK);
    /* weights every other float; positions in an interleaved buffer of 5 floats per vertex */
    const float ws[2 * T] = {0.75f, 99, -1.5f, 99};
    float inter[5 * N];
    for (int i = 0; i < 5 * N; ++i) inter[i] = 7;
    const df_blendshapes_input in = {{ws, sizeof ws, 8}};
    const df_blendshapes_output out = {{inter, sizeof inter, 20}, {0}};
    assert_int_equal(df_blendshapes_run(b, &in, &out), DF_OK);
    for (int v = 0; v < N; ++v) {
      assert_memory_equal(inter + 5 * v, packed + 3 * v, 12);
      assert_true(inter[5 * v + 3] == 7 && inter[5 * v + 4] == 7); /* the rest of each record untouched */
    }
    const df_blendshapes_output small = {{inter, 20 * (N - 1) + 11, 20}, {0}};
    assert_int_equal(df_blendshapes_run(b, &in, &small), DF_ERR_BUFFER_TOO_SMALL);
    const df_blendshapes_output narrow = {{inter, sizeof inter, 8}, {0}};
    assert_int_equal(df_blendshapes_run(b, &in, &narrow), DF_ERR_STRIDE_TOO_SMALL);
    df_blendshapes_destroy(b);
  }
}

static void test_status_strings(void **state) {
  (void)state;
  for (int s = 0; s < DF_STATUS_COUNT_; ++s) assert_true(strncmp(df_status_string((df_status)s), "DF_", 3) == 0);
  assert_string_equal(df_status_string(DF_ERR_JOINT_INDEX), "DF_ERR_JOINT_INDEX");
  assert_string_equal(df_status_string((df_status)999), "DF_ERR_UNKNOWN_STATUS");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_joint_index_out_of_range),
      cmocka_unit_test(test_nan_position),
      cmocka_unit_test(test_inf_normal),
      cmocka_unit_test(test_nan_tangent),
      cmocka_unit_test(test_nan_weight),
      cmocka_unit_test(test_negative_weight),
      cmocka_unit_test(test_all_zero_weights),
      cmocka_unit_test(test_duplicate_joint),
      cmocka_unit_test(test_duplicate_joint_with_zero_weight_ok),
      cmocka_unit_test(test_weights_not_summing_to_one),
      cmocka_unit_test(test_stride_too_small),
      cmocka_unit_test(test_buffer_too_small),
      cmocka_unit_test(test_size_overflow),
      cmocka_unit_test(test_index32_limits),
      cmocka_unit_test(test_bad_arguments),
      cmocka_unit_test(test_empty_job),
      cmocka_unit_test(test_run_rules),
      cmocka_unit_test(test_status_strings),
      cmocka_unit_test(test_affine_rotation),
      cmocka_unit_test(test_strided_run_views),
  };
  return TU_RUN_GROUP("validation", tests, setup, teardown);
}
