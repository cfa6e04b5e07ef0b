/* Delta mush and direct delta mush: the device paths (LBS, sparse
 * smoothing, frames; the Omega blend and per-vertex rigid fit) against the
 * reference; the rest pose reproduced and rigid motion kept exactly; every
 * shared sample asset and synthetic rig at rest and animated without a
 * vertex blowing up; new rest data re-derives the set-up; hostile input. */
#include "test_util.h"
#include "support/fixtures.h"
#include "core/internal.h" /* df_host_threads_set */
#include "ref/dmush.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* A chain-weighted cylinder (df_cylinder_chain_weights) with tangents
 * around the axis. */
typedef struct tube {
  df_cylinder c;
  uint32_t K, J;
  uint16_t *joints;
  float *weights, *tangents;
} tube;

static void tube_make(tube *t, uint32_t rings, uint32_t segments, uint32_t bones, uint32_t K) {
  assert_int_equal(df_cylinder_create(rings, segments, 0.5f, 4.0f, 2, 0.25f, &t->c), DF_OK);
  size_t n = t->c.vertex_count;
  t->K = K, t->J = bones;
  t->joints = malloc(sizeof(uint16_t) * n * K);
  t->weights = malloc(sizeof(float) * n * K);
  t->tangents = malloc(sizeof(float) * 4 * n);
  assert_true(t->joints && t->weights && t->tangents);
  df_cylinder_chain_weights(&t->c, bones, K, 4.0 / bones, 0.2, t->joints, t->weights);
  for (size_t v = 0; v < n; ++v) {
    double th = atan2(t->c.positions[3 * v + 2], t->c.positions[3 * v]);
    float tg[4] = {(float)-sin(th), 0, (float)cos(th), v % 2 ? 1.0f : -1.0f};
    memcpy(t->tangents + 4 * v, tg, sizeof tg);
  }
}

static void tube_free(tube *t) {
  df_cylinder_free(&t->c);
  free(t->joints), free(t->weights), free(t->tangents);
}

/* The tube's LBS skin with normals and tangents. */
static df_skin *tube_lbs(df_context *ctx, const tube *t) {
  size_t n = t->c.vertex_count;
  df_skin_desc d = {.vertex_count = n,
                    .influences = t->K,
                    .joint_count = t->J,
                    .positions = {t->c.positions, n * 12, 0},
                    .normals = {t->c.normals, n * 12, 0},
                    .tangents = {t->tangents, n * 16, 0},
                    .joints = {t->joints, n * t->K * 2, 0},
                    .weights = {t->weights, n * t->K * 4, 0},
                    .method = DF_SKIN_LBS};
  df_skin *s = NULL;
  assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
  return s;
}

static df_skin *tube_skin(df_context *ctx, const tube *t, uint32_t iterations, double step, df_smoothing_weights w) {
  df_skin *s = tube_lbs(ctx, t);
  df_dm_desc dd = {t->c.triangle_count, {t->c.triangles, t->c.triangle_count * 12, 0}, iterations, step, w};
  df_dm_report rep;
  df_status st = df_skin_delta_mush(s, &dd, &rep);
  if (st) print_error("%s\n", df_last_error(ctx));
  assert_int_equal(st, DF_OK);
  assert_int_equal(rep.degenerate_frames, 0);
  assert_int_equal(df_skin_set_method(s, DF_SKIN_DM), DF_OK);
  return s;
}

/* The tube's skin set up for direct delta mush. */
static df_skin *tube_skin_ddm(df_context *ctx, const tube *t, double alpha, uint32_t keep, df_ddm_report *rep) {
  df_skin *s = tube_lbs(ctx, t);
  df_ddm_desc dd = {t->c.triangle_count, {t->c.triangles, t->c.triangle_count * 12, 0}, 0, 0, 0, alpha, keep,
                    DF_SMOOTH_UNIFORM};
  df_status st = df_skin_direct_delta_mush(s, &dd, rep);
  if (st) print_error("%s\n", df_last_error(ctx));
  assert_int_equal(st, DF_OK);
  assert_int_equal(df_skin_set_method(s, DF_SKIN_DDM), DF_OK);
  return s;
}

/* Joint j bends about z at its own height by a pose-dependent angle. */
static void bend_pose(const tube *t, double amount, float *mats) {
  for (uint32_t j = 0; j < t->J; ++j) {
    const float axis[3] = {0, 0, 1}, at[3] = {0, (float)(j * 4.0 / t->J), 0};
    df_affine_rotation(mats + 12 * (size_t)j, axis, (float)(amount * sin(1.3 * j + 0.4)), at);
  }
}

/* The OpenCL (out[0]) and reference (out[1]) outputs agree: positions to
 * 1e-5 of the tube's length, normals and tangents to 1e-4, tangents keep
 * their w; `what` names the case in the printed differences. Frees them. */
static void compare_backends(float *out[2][3], const tube *t, size_t n, const char *what) {
  double ep = 0, eu = 0;
  for (size_t v = 0; v < n; ++v) {
    for (int c = 0; c < 3; ++c) {
      ep = tu_max(ep, fabs((double)out[0][0][3 * v + c] - out[1][0][3 * v + c]));
      eu = tu_max(eu, fabs((double)out[0][1][3 * v + c] - out[1][1][3 * v + c]));
      eu = tu_max(eu, fabs((double)out[0][2][4 * v + c] - out[1][2][4 * v + c]));
    }
    assert_true(out[0][2][4 * v + 3] == t->tangents[4 * v + 3]);
  }
  printf("%s: max |kernel - reference| positions %.2e, unit vectors %.2e\n", what, ep, eu);
  assert_true(ep <= 1e-5 * 4.0);
  assert_true(eu <= 1e-4);
  for (int b = 0; b < 2; ++b)
    for (int a = 0; a < 3; ++a) free(out[b][a]);
}

static void run(df_skin *s, const float *mats, uint32_t J, float *p, float *n, float *tg, size_t count) {
  df_skin_output o = {{p, count * 12, 0}, {n, n ? count * 12 : 0, 0}, {tg, tg ? count * 16 : 0, 0}};
  df_status st = df_skin_run(s, &(df_skin_input){DF_VIEW(mats, 12 * (size_t)J)}, &o);
  assert_int_equal(st, DF_OK);
}

/* The device pipeline against the reference, uniform and cotan weights,
 * 1..20 iterations, positions, normals and tangents. */
static void test_kernel_vs_reference(void **state) {
  (void)state;
  const struct {
    uint32_t iterations;
    double step;
    df_smoothing_weights w;
    uint32_t K;
  } cases[] = {{0, 0, DF_SMOOTH_UNIFORM, 4}, {1, 1.0, DF_SMOOTH_COTAN, 2}, {20, 0.3, DF_SMOOTH_COTAN, 4},
               {5, 0.7, DF_SMOOTH_UNIFORM, 12}};
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
    tube t;
    tube_make(&t, 40, 24, 14, cases[i].K);
    size_t n = t.c.vertex_count;
    float *mats = malloc(48 * t.J), *out[2][3];
    bend_pose(&t, 0.6, mats);
    df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
    for (int b = 0; b < 2; ++b) {
      df_skin *s = tube_skin(ctxs[b], &t, cases[i].iterations, cases[i].step, cases[i].w);
      out[b][0] = tu_poisoned(3 * n), out[b][1] = tu_poisoned(3 * n), out[b][2] = tu_poisoned(4 * n);
      run(s, mats, t.J, out[b][0], out[b][1], out[b][2], n);
      df_skin_destroy(s);
    }
    char what[32];
    snprintf(what, sizeof what, "case %zu", i);
    compare_backends(out, &t, n, what);
    free(mats);
    tube_free(&t);
  }
}

/* One rigid motion (a random rotation, translation (1, 2, 3)) of every
 * joint moves the tube rigidly, to 1e-5 of its length; p: scratch n x 3. */
static void check_rigid(df_skin *s, const tube *t, float *mats, float *p) {
  size_t n = t->c.vertex_count;
  double r[9], e = 0;
  tu_random_rotation(r);
  for (uint32_t j = 0; j < t->J; ++j)
    for (int i = 0; i < 3; ++i) {
      for (int k = 0; k < 3; ++k) mats[12 * j + 4 * i + k] = (float)r[3 * i + k];
      mats[12 * j + 4 * i + 3] = (float)(i + 1);
    }
  run(s, mats, t->J, p, NULL, NULL, n);
  for (size_t v = 0; v < n; ++v)
    for (int i = 0; i < 3; ++i) {
      const float *x = t->c.positions + 3 * v;
      e = tu_max(e, fabs(p[3 * v + i] - (r[3 * i] * x[0] + r[3 * i + 1] * x[1] + r[3 * i + 2] * x[2] + (i + 1))));
    }
  assert_true(e <= 1e-5 * 4.0);
}

/* The rest pose gives the rest mesh; one rigid motion of every joint gives
 * that motion of the rest mesh (the smoothing and the frames commute with
 * it), on both backends. */
static void test_rest_and_rigid(void **state) {
  (void)state;
  tube t;
  tube_make(&t, 40, 24, 14, 4);
  size_t n = t.c.vertex_count;
  float *mats = malloc(48 * t.J), *p = tu_poisoned(3 * n), *nn = tu_poisoned(3 * n);
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  for (int b = 0; b < 2; ++b) {
    df_skin *s = tube_skin(ctxs[b], &t, 0, 0, DF_SMOOTH_COTAN);
    bend_pose(&t, 0, mats);
    run(s, mats, t.J, p, nn, NULL, n);
    double e = 0, en = 0;
    for (size_t i = 0; i < 3 * n; ++i) e = tu_max(e, fabs((double)p[i] - t.c.positions[i]));
    for (size_t i = 0; i < 3 * n; ++i) en = tu_max(en, fabs((double)nn[i] - t.c.normals[i]));
    printf("%s: rest pose %.2e from the rest mesh, normals %.2e\n", b ? "reference" : "OpenCL", e, en);
    assert_true(e <= 1e-5);
    assert_true(en <= 1e-5);
    check_rigid(s, &t, mats, p);
    df_skin_destroy(s);
  }
  free(mats), free(p), free(nn);
  tube_free(&t);
}

/* Direct delta mush: the kernel against the reference (variant 0 and the
 * alpha blend, 4 and 8 kept joints), and the rest pose and a rigid motion
 * reproduced on both backends. */
static void test_ddm_kernel_vs_reference(void **state) {
  (void)state;
  const struct {
    double alpha;
    uint32_t keep, rings, segments;
  } cases[] = {{0, 0, 30, 16}, {0.5, 4, 29, 15}, {0.9, 8, 31, 13}};
  /* both kernel shapes (DF_SKIN_KERNEL: block, 8 vertices a work-item, and
     vertex); 435 and 403 vertices leave the block kernel a partial block */
  for (size_t pass = 0; pass < 2 * sizeof cases / sizeof cases[0]; ++pass) {
    const size_t i = pass % (sizeof cases / sizeof cases[0]);
    if (i == 0) tu_cl_ctx_switch("DF_SKIN_KERNEL", pass == 0 ? "block" : "vertex");
    tube t;
    tube_make(&t, cases[i].rings, cases[i].segments, 10, 4);
    size_t n = t.c.vertex_count;
    float *mats = malloc(48 * t.J), *out[2][3];
    bend_pose(&t, 0.6, mats);
    df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
    df_ddm_report rep;
    for (int b = 0; b < 2; ++b) {
      df_skin *s = tube_skin_ddm(ctxs[b], &t, cases[i].alpha, cases[i].keep, &rep);
      out[b][0] = tu_poisoned(3 * n), out[b][1] = tu_poisoned(3 * n), out[b][2] = tu_poisoned(4 * n);
      run(s, mats, t.J, out[b][0], out[b][1], out[b][2], n);
      df_skin_destroy(s);
    }
    char what[80];
    snprintf(what, sizeof what, "alpha %.1f, %u kept (mass dropped %.2e, %d sweeps)", cases[i].alpha,
             cases[i].keep ? cases[i].keep : DF_DDM_DEFAULT_INFLUENCES, rep.max_dropped, rep.sweeps);
    compare_backends(out, &t, n, what);
    free(mats);
    tube_free(&t);
  }
  tu_cl_ctx_switch("DF_SKIN_KERNEL", NULL);
}

/* The precompute smooths joints on several host threads: 1, 2 and 3 give
 * bit-identical output. */
static void test_ddm_threads(void **state) {
  (void)state;
  tube t;
  tube_make(&t, 20, 12, 11, 4); /* 11 joints: two batches */
  size_t n = t.c.vertex_count;
  float *mats = malloc(48 * t.J), *p[3];
  bend_pose(&t, 0.5, mats);
  const int counts[3] = {1, 2, 3};
  for (int k = 0; k < 3; ++k) {
    df_host_threads_set(counts[k]);
    df_skin *s = tube_skin_ddm(tu_ref_ctx, &t, 0.3, 0, NULL);
    p[k] = tu_poisoned(3 * n);
    run(s, mats, t.J, p[k], NULL, NULL, n);
    df_skin_destroy(s);
  }
  df_host_threads_set(0);
  assert_memory_equal(p[0], p[1], 12 * n);
  assert_memory_equal(p[0], p[2], 12 * n);
  for (int k = 0; k < 3; ++k) free(p[k]);
  free(mats);
  tube_free(&t);
}

static void test_ddm_rest_and_rigid(void **state) {
  (void)state;
  tube t;
  tube_make(&t, 30, 16, 10, 4);
  size_t n = t.c.vertex_count;
  float *mats = malloc(48 * t.J), *p = tu_poisoned(3 * n);
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  for (int b = 0; b < 2; ++b) {
    df_skin *s = tube_skin_ddm(ctxs[b], &t, 0, 0, NULL);
    bend_pose(&t, 0, mats);
    run(s, mats, t.J, p, NULL, NULL, n);
    double e = 0;
    for (size_t i = 0; i < 3 * n; ++i) e = tu_max(e, fabs((double)p[i] - t.c.positions[i]));
    printf("%s: direct delta mush at the rest pose %.2e from the rest mesh\n", b ? "reference" : "OpenCL", e);
    assert_true(e <= 1e-5);
    check_rigid(s, &t, mats, p);
    df_skin_destroy(s);
  }
  free(mats), free(p);
  tube_free(&t);
}

/* The largest |M - LBS| over the mesh for method M, relative to `size`. */
static double method_vs_lbs(df_skin *s, df_skin_method method, const float *mats, uint32_t J, size_t n, double size,
                            float *a, float *b) {
  assert_int_equal(df_skin_set_method(s, DF_SKIN_LBS), DF_OK);
  run(s, mats, J, a, NULL, NULL, n);
  assert_int_equal(df_skin_set_method(s, method), DF_OK);
  run(s, mats, J, b, NULL, NULL, n);
  double e = 0;
  for (size_t i = 0; i < 3 * n; ++i) {
    assert_true(isfinite(b[i]));
    e = tu_max(e, fabs((double)a[i] - b[i]));
  }
  return e / size;
}

/* Every shared sample asset with a skin (../shared/assets; skipped when
 * absent) and the synthetic chain, at the rest pose (the rest mesh to
 * 1e-5 of its size, at least 1e-5) and along their animation (9 frames):
 * every position finite and no vertex further from its LBS position than
 * 1.5x the largest rest delta (assets) or DM_BOUND of the size (the chain,
 * bent up to 1.2 rad per joint). */
#define DM_BOUND 0.05
static void test_no_blow_up(void **state) {
  (void)state;
  static const char *cands[] = {"../shared/assets", "../../shared/assets"};
  const char *dir = getenv("DF_ASSETS");
  for (size_t i = 0; !dir && i < 2; ++i)
    if (access(cands[i], R_OK) == 0) dir = cands[i];
  static const char *names[] = {"RiggedSimple.gltf", "RiggedFigure.gltf", "Fox_three.glb", "SimpleSkin.gltf"};
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  int assets = 0;
  for (size_t a = 0; dir && a < 4; ++a) {
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, names[a]);
    if (access(path, R_OK)) continue;
    for (int bk = 0; bk < 2; ++bk) {
      df_gltf *g = NULL;
      assert_int_equal(df_gltf_read(ctxs[bk], path, &g), DF_OK);
      df_gltf_info info;
      df_gltf_get_info(g, &info);
      for (size_t k = 0; k < info.draw_count; ++k) {
        df_gltf_draw dr;
        assert_int_equal(df_gltf_get_draw(g, k, &dr), DF_OK);
        if (dr.skin < 0 || dr.triangle_count == 0) continue;
        const float *rest, *rn;
        df_gltf_skin_data sd;
        assert_int_equal(df_gltf_draw_rest(g, k, &rest, &rn), DF_OK);
        float *mats = malloc(48 * (size_t)dr.joint_count);
        assert_int_equal(df_gltf_draw_skin(g, k, &sd, NULL), DF_OK);
        size_t n = dr.vertex_count;
        double lo[3] = {1e30, 1e30, 1e30}, hi[3] = {-1e30, -1e30, -1e30}, size = 0;
        for (size_t v = 0; v < n; ++v)
          for (int c = 0; c < 3; ++c) lo[c] = fmin(lo[c], rest[3 * v + c]), hi[c] = fmax(hi[c], rest[3 * v + c]);
        for (int c = 0; c < 3; ++c) size = fmax(size, hi[c] - lo[c]);
        df_skin_desc d = {.vertex_count = n,
                          .influences = sd.influences,
                          .joint_count = sd.joint_count,
                          .positions = {rest, n * 12, 0},
                          .joints = {sd.joints, n * sd.influences * 2, 0},
                          .weights = {sd.weights, n * sd.influences * 4, 0},
                          .method = DF_SKIN_LBS};
        df_skin *s = NULL;
        assert_int_equal(df_skin_create(ctxs[bk], &d, &s), DF_OK);
        df_dm_desc dd = {dr.triangle_count, {dr.triangles, dr.triangle_count * 12, 0}, 0, 0, DF_SMOOTH_UNIFORM};
        df_dm_report rep;
        assert_int_equal(df_skin_delta_mush(s, &dd, &rep), DF_OK);
        assert_int_equal(df_skin_set_method(s, DF_SKIN_DM), DF_OK);
        float *p = tu_poisoned(3 * n), *q = tu_poisoned(3 * n);
        for (uint32_t j = 0; j < sd.joint_count; ++j) {
          static const float id[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
          memcpy(mats + 12 * j, id, sizeof id);
        }
        run(s, mats, sd.joint_count, p, NULL, NULL, n);
        double e = 0;
        for (size_t i = 0; i < 3 * n; ++i) e = tu_max(e, fabs((double)p[i] - rest[i]));
        if (!(e <= 1e-5 * fmax(1, size))) fail_msg("%s draw %zu: the rest pose is %.3g from the rest mesh", names[a], k, e);
        double worst = 0;
        df_gltf_animation_info ai = {"", 0, 0, 0, 0};
        int frames = info.animation_count ? 9 : 1;
        if (info.animation_count) assert_int_equal(df_gltf_get_animation(g, 0, &ai), DF_OK);
        for (int f = 0; f < frames; ++f) {
          if (info.animation_count) assert_int_equal(df_gltf_animate(g, 0, ai.start + (ai.end - ai.start) * f / 8.0), DF_OK);
          assert_int_equal(df_gltf_draw_skin(g, k, &sd, mats), DF_OK);
          worst = fmax(worst, method_vs_lbs(s, DF_SKIN_DM, mats, sd.joint_count, n, size, p, q));
        }
        printf("%s draw %zu (%zu vertices, %s): rest %.2e, largest delta %.3f, %d frames: max |DM - LBS| %.4f of the "
               "size, %zu identity frames\n",
               names[a], k, n, bk ? "reference" : "OpenCL", e, rep.max_delta / size, frames, worst, rep.degenerate_frames);
        /* a blow-up would be orders beyond the deltas; SimpleSkin, a 10-vertex strip that
           smoothing collapses, comes nearest (1.0x its largest delta) */
        if (!(worst <= 1.5 * rep.max_delta / size + 1e-5))
          fail_msg("%s draw %zu: a vertex is %.3g of the size from LBS (largest delta %.3g)", names[a], k, worst,
                   rep.max_delta / size);
        /* direct delta mush on the same skin: the same two checks */
        df_ddm_desc ddd = {dr.triangle_count, {dr.triangles, dr.triangle_count * 12, 0}, 0, 0, 0, 0, 0, DF_SMOOTH_UNIFORM};
        df_ddm_report drep;
        assert_int_equal(df_skin_direct_delta_mush(s, &ddd, &drep), DF_OK);
        assert_int_equal(df_skin_set_method(s, DF_SKIN_DDM), DF_OK);
        for (uint32_t j = 0; j < sd.joint_count; ++j) {
          static const float id[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
          memcpy(mats + 12 * j, id, sizeof id);
        }
        run(s, mats, sd.joint_count, p, NULL, NULL, n);
        double ed = 0, worst_ddm = 0;
        for (size_t i = 0; i < 3 * n; ++i) ed = tu_max(ed, fabs((double)p[i] - rest[i]));
        if (!(ed <= 1e-5 * fmax(1, size)))
          fail_msg("%s draw %zu: direct delta mush's rest pose is %.3g from the rest mesh", names[a], k, ed);
        for (int f = 0; f < frames; ++f) {
          if (info.animation_count) assert_int_equal(df_gltf_animate(g, 0, ai.start + (ai.end - ai.start) * f / 8.0), DF_OK);
          assert_int_equal(df_gltf_draw_skin(g, k, &sd, mats), DF_OK);
          worst_ddm = fmax(worst_ddm, method_vs_lbs(s, DF_SKIN_DDM, mats, sd.joint_count, n, size, p, q));
        }
        printf("  direct delta mush: rest %.2e, max |DDM - LBS| %.4f of the size, weight mass dropped %.2e\n", ed,
               worst_ddm, drep.max_dropped);
        if (!(worst_ddm <= 1.5 * rep.max_delta / size + 1e-5))
          fail_msg("%s draw %zu: direct delta mush puts a vertex %.3g of the size from LBS", names[a], k, worst_ddm);
        df_skin_destroy(s);
        free(p), free(q), free(mats);
        ++assets;
      }
      df_gltf_destroy(g);
    }
  }
  if (!dir) printf("(no ../shared/assets: synthetic rigs only)\n");
  /* the synthetic chain, bent harder and harder */
  tube t;
  tube_make(&t, 60, 24, 14, 4);
  size_t n = t.c.vertex_count;
  df_skin *s = tube_skin(tu_cl_ctx, &t, 0, 0, DF_SMOOTH_UNIFORM);
  float *mats = malloc(48 * t.J), *p = malloc(12 * n), *q = malloc(12 * n);
  for (int f = 0; f <= 8; ++f) {
    bend_pose(&t, 0.15 * f, mats);
    double e = method_vs_lbs(s, DF_SKIN_DM, mats, t.J, n, 4.0, p, q);
    if (f == 8) printf("chain bent to %.2f rad per joint: max |DM - LBS| %.4f of the size\n", 0.15 * f, e);
    assert_true(e <= DM_BOUND);
  }
  df_skin_destroy(s);
  free(mats), free(p), free(q);
  tube_free(&t);
  if (dir) assert_true(assets > 0);
}

/* df_skin_set_rest re-derives the deltas: the rest pose then gives the new rest. */
static void test_new_rest(void **state) {
  (void)state;
  tube t;
  tube_make(&t, 20, 12, 4, 2);
  size_t n = t.c.vertex_count;
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  float *moved = malloc(12 * n), *p = malloc(12 * n), *mats = malloc(48 * t.J);
  for (size_t v = 0; v < n; ++v)
    for (int c = 0; c < 3; ++c) moved[3 * v + c] = t.c.positions[3 * v + c] * (c == 0 ? 1.5f : 1.0f);
  bend_pose(&t, 0, mats);
  for (int b = 0; b < 2; ++b) {
    df_skin *s = tube_skin(ctxs[b], &t, 0, 0, DF_SMOOTH_UNIFORM);
    df_skin_rest r = {{moved, 12 * n, 0}, {t.c.normals, 12 * n, 0}, {t.tangents, 16 * n, 0}};
    assert_int_equal(df_skin_set_rest(s, &r), DF_OK);
    run(s, mats, t.J, p, NULL, NULL, n);
    double e = 0;
    for (size_t i = 0; i < 3 * n; ++i) e = tu_max(e, fabs((double)p[i] - moved[i]));
    assert_true(e <= 1e-5);
    df_skin_destroy(s);
  }
  free(moved), free(p), free(mats);
  tube_free(&t);
}

static void test_bad_input(void **state) {
  (void)state;
  tube t;
  tube_make(&t, 10, 8, 3, 2);
  size_t n = t.c.vertex_count;
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  for (int b = 0; b < 2; ++b) {
    df_context *ctx = ctxs[b];
    df_skin_desc d = {.vertex_count = n,
                      .influences = 2,
                      .joint_count = 3,
                      .positions = {t.c.positions, n * 12, 0},
                      .joints = {t.joints, n * 4, 0},
                      .weights = {t.weights, n * 8, 0},
                      .method = DF_SKIN_DM};
    df_skin *s = NULL;
    assert_int_equal(df_skin_create(ctx, &d, &s), DF_ERR_INVALID_ARGUMENT);
    d.method = DF_SKIN_LBS;
    assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
    assert_int_equal(df_skin_set_method(s, DF_SKIN_DM), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "df_skin_delta_mush"));
    df_dm_desc dd = {t.c.triangle_count, {t.c.triangles, t.c.triangle_count * 12, 0}, DF_DM_MAX_ITERATIONS + 1, 0, 0};
    assert_int_equal(df_skin_delta_mush(s, &dd, NULL), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "desc.iterations"));
    dd.iterations = 0, dd.step = 1.5;
    assert_int_equal(df_skin_delta_mush(s, &dd, NULL), DF_ERR_INVALID_ARGUMENT);
    dd.step = NAN;
    assert_int_equal(df_skin_delta_mush(s, &dd, NULL), DF_ERR_INVALID_ARGUMENT);
    dd.step = 0, dd.weights = (df_smoothing_weights)7;
    assert_int_equal(df_skin_delta_mush(s, &dd, NULL), DF_ERR_INVALID_ARGUMENT);
    dd.weights = DF_SMOOTH_UNIFORM;
    uint32_t *tris = malloc(t.c.triangle_count * 12);
    memcpy(tris, t.c.triangles, t.c.triangle_count * 12);
    tris[3 * 4 + 1] = (uint32_t)n + 5;
    dd.triangles.data = tris;
    assert_int_equal(df_skin_delta_mush(s, &dd, NULL), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "desc.triangles[4][1]"));
    free(tris);
    dd.triangles = (df_view){t.c.triangles, t.c.triangle_count * 12 - 1, 0};
    assert_int_equal(df_skin_delta_mush(s, &dd, NULL), DF_ERR_BUFFER_TOO_SMALL);
    assert_int_equal(df_skin_set_method(s, DF_SKIN_DM), DF_ERR_INVALID_ARGUMENT); /* still not set up */
    /* direct delta mush's options */
    df_ddm_desc bad = {t.c.triangle_count, {t.c.triangles, t.c.triangle_count * 12, 0}, 0, 0, 0, 1.0, 0, 0};
    assert_int_equal(df_skin_direct_delta_mush(s, &bad, NULL), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "desc.alpha"));
    bad.alpha = 0, bad.lambda = -1;
    assert_int_equal(df_skin_direct_delta_mush(s, &bad, NULL), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "desc.lambda"));
    bad.lambda = 0, bad.kappa = INFINITY;
    assert_int_equal(df_skin_direct_delta_mush(s, &bad, NULL), DF_ERR_INVALID_ARGUMENT);
    bad.kappa = 0, bad.influences = 17;
    assert_int_equal(df_skin_direct_delta_mush(s, &bad, NULL), DF_ERR_INVALID_ARGUMENT);
    bad.influences = 0, bad.iterations = DF_DM_MAX_ITERATIONS + 1;
    assert_int_equal(df_skin_direct_delta_mush(s, &bad, NULL), DF_ERR_INVALID_ARGUMENT);
    bad.iterations = 0;
    uint32_t *bt = malloc(t.c.triangle_count * 12);
    memcpy(bt, t.c.triangles, t.c.triangle_count * 12);
    bt[3 * 2] = (uint32_t)n;
    bad.triangles.data = bt;
    assert_int_equal(df_skin_direct_delta_mush(s, &bad, NULL), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "desc.triangles[2][0]"));
    free(bt);
    assert_int_equal(df_skin_set_method(s, DF_SKIN_DDM), DF_ERR_INVALID_ARGUMENT);
    d.method = DF_SKIN_DDM;
    df_skin *s2 = NULL;
    assert_int_equal(df_skin_create(ctx, &d, &s2), DF_ERR_INVALID_ARGUMENT);
    d.method = DF_SKIN_LBS;
    /* no triangles: every frame is the identity, the smoothing a no-op: DM is LBS */
    dd.triangles = (df_view){NULL, 0, 0}, dd.triangle_count = 0;
    df_dm_report rep;
    assert_int_equal(df_skin_delta_mush(s, &dd, &rep), DF_OK);
    assert_int_equal(rep.degenerate_frames, n);
    assert_true(rep.max_delta == 0);
    df_skin_destroy(s);
  }
  tube_free(&t);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_kernel_vs_reference),     cmocka_unit_test(test_rest_and_rigid),
      cmocka_unit_test(test_ddm_kernel_vs_reference), cmocka_unit_test(test_ddm_rest_and_rigid),
      cmocka_unit_test(test_ddm_threads),
      cmocka_unit_test(test_no_blow_up),              cmocka_unit_test(test_new_rest),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("dmush", tests, tu_setup_both, tu_teardown_both);
}
