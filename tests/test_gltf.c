/* glTF: animation sampling against hand-computed values, the procedural rig
 * written through tinygltf and posed back against the generator's own
 * matrices, the posed-frame writer, bad files, and the shared sample
 * assets when ../shared/assets exists. */
#include "test_util.h"
#include "support/fixtures.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/stat.h>
#include <unistd.h>

static char dir[256];
static df_context *ref_ctx;

static int setup(void **state) {
  snprintf(dir, sizeof dir, "/tmp/libdeform-gltf-XXXXXX");
  if (!mkdtemp(dir)) return -1;
  ref_ctx = tu_context(DF_BACKEND_REFERENCE, 0);
  return ref_ctx ? tu_setup_cl(state) : -1;
}

static int teardown(void **state) {
  DIR *d = opendir(dir);
  struct dirent *e;
  char p[600];
  while (d && (e = readdir(d)))
    if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) {
      snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
      unlink(p);
    }
  if (d) closedir(d);
  rmdir(dir);
  df_context_destroy(ref_ctx);
  return tu_teardown_cl(state);
}

static const char *path_of(const char *name) {
  static char p[2][600];
  static int k;
  k ^= 1;
  snprintf(p[k], sizeof p[k], "%s/%s", dir, name);
  return p[k];
}

static int file_exists(const char *path) {
  struct stat st;
  return stat(path, &st) == 0;
}

/* ------------------------------------------------------------ sampling */

static void test_sample_step_linear_clamp(void **state) {
  (void)state;
  const float t[3] = {1, 2, 4};
  const float v[6] = {0, 10, 2, 20, 6, 40};
  float o[2];
  /* clamping before / after the keys, and exact keys */
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 3, v, 2, 0, -5, o), DF_OK);
  assert_true(o[0] == 0 && o[1] == 10);
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 3, v, 2, 0, 9, o), DF_OK);
  assert_true(o[0] == 6 && o[1] == 40);
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 3, v, 2, 0, 2, o), DF_OK);
  assert_true(o[0] == 2 && o[1] == 20);
  /* LINEAR at 3 = halfway between keys 2 and 4 */
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 3, v, 2, 0, 3, o), DF_OK);
  assert_float_equal(o[0], 4, 1e-6);
  assert_float_equal(o[1], 30, 1e-5);
  /* 1.25: a quarter of the way from key 1 to key 2 */
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 3, v, 2, 0, 1.25, o), DF_OK);
  assert_float_equal(o[0], 0.5, 1e-6);
  assert_float_equal(o[1], 12.5, 1e-5);
  /* STEP holds the earlier key until the next key time */
  assert_int_equal(df_anim_sample(DF_INTERP_STEP, t, 3, v, 2, 0, 3.999, o), DF_OK);
  assert_true(o[0] == 2 && o[1] == 20);
  assert_int_equal(df_anim_sample(DF_INTERP_STEP, t, 3, v, 2, 0, 4, o), DF_OK);
  assert_true(o[0] == 6 && o[1] == 40);
  assert_int_equal(df_anim_sample(DF_INTERP_STEP, t, 3, v, 2, 0, 1.5, o), DF_OK);
  assert_true(o[0] == 0 && o[1] == 10);
  /* a single key is constant */
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 1, v, 2, 0, 3, o), DF_OK);
  assert_true(o[0] == 0 && o[1] == 10);
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 0, v, 2, 0, 3, o), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 3, v, 2, 1, 3, o), DF_ERR_INVALID_ARGUMENT);
}

static void test_sample_slerp_short_path(void **state) {
  (void)state;
  const float t[2] = {0, 1};
  /* z rotations by 0 and 90 degrees: halfway is 45 degrees. */
  const double h = sqrt(0.5);
  float v[8] = {0, 0, 0, 1, 0, 0, (float)h, (float)h};
  float o[4];
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 2, v, 4, 1, 0.5, o), DF_OK);
  assert_float_equal(o[2], sin(M_PI / 8), 1e-6);
  assert_float_equal(o[3], cos(M_PI / 8), 1e-6);
  /* The same second key written as -q (same rotation): the short path
   * still gives +45 degrees (up to the sign of the quaternion). */
  for (int c = 4; c < 8; ++c) v[c] = -v[c];
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 2, v, 4, 1, 0.5, o), DF_OK);
  double s = o[3] < 0 ? -1 : 1;
  assert_float_equal(s * o[2], sin(M_PI / 8), 1e-6);
  assert_float_equal(s * o[3], cos(M_PI / 8), 1e-6);
  /* A quarter of the way along 0 -> 170 degrees about x. */
  const double a = 170.0 * M_PI / 180;
  float w[8] = {0, 0, 0, 1, (float)sin(a / 2), 0, 0, (float)cos(a / 2)};
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 2, w, 4, 1, 0.25, o), DF_OK);
  assert_float_equal(o[0], sin(a / 8), 1e-6);
  assert_float_equal(o[3], cos(a / 8), 1e-6);
  /* Exact at the keys. */
  assert_int_equal(df_anim_sample(DF_INTERP_LINEAR, t, 2, w, 4, 1, 1.0, o), DF_OK);
  assert_true(o[0] == w[4] && o[3] == w[7]);
}

static void test_sample_cubicspline(void **state) {
  (void)state;
  /* Keys at 0 and 2: values 1 and 3, out-tangent of key 0 = 4, in-tangent
   * of key 1 = -2 (per second). At s = 0.5 (t = 1), dt = 2:
   * h00 = .5, h10 = .125, h01 = .5, h11 = -.125
   * p = .5*1 + .125*2*4 + .5*3 + (-.125)*2*(-2) = .5 + 1 + 1.5 + .5 = 3.5 */
  const float t[2] = {0, 2};
  const float v[6] = {/* key0: in, value, out */ 99, 1, 4, /* key1 */ -2, 3, 77};
  float o;
  assert_int_equal(df_anim_sample(DF_INTERP_CUBICSPLINE, t, 2, v, 1, 0, 1.0, &o), DF_OK);
  assert_float_equal(o, 3.5, 1e-6);
  /* s = 0.25 (t = 0.5): h00 = 0.84375, h10 = 0.140625, h01 = 0.15625, h11 = -0.046875
   * p = 0.84375 + 0.140625*8 + 0.15625*3 + (-0.046875)*(-4) = 0.84375 + 1.125 + 0.46875 + 0.1875 = 2.625 */
  assert_int_equal(df_anim_sample(DF_INTERP_CUBICSPLINE, t, 2, v, 1, 0, 0.5, &o), DF_OK);
  assert_float_equal(o, 2.625, 1e-6);
  assert_int_equal(df_anim_sample(DF_INTERP_CUBICSPLINE, t, 2, v, 1, 0, -1, &o), DF_OK);
  assert_true(o == 1);
  assert_int_equal(df_anim_sample(DF_INTERP_CUBICSPLINE, t, 2, v, 1, 0, 5, &o), DF_OK);
  assert_true(o == 3);
  /* Rotations are normalised after the cubic: zero tangents between two
   * unit quaternions give a unit result. */
  const double h = sqrt(0.5);
  const float q[24] = {0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, (float)h, (float)h, 0, 0, 0, 0};
  float r[4];
  assert_int_equal(df_anim_sample(DF_INTERP_CUBICSPLINE, t, 2, q, 4, 1, 1.0, r), DF_OK);
  assert_float_equal(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3], 1, 1e-6);
  assert_float_equal(r[2] / r[3], tan(M_PI / 8), 1e-6); /* symmetric: 45 degrees */
}

/* ----------------------------------------------------- procedural rig */

static const df_cylinder_gltf_options rig_opts = {9, 2.0f, 0.8f, 1};

/* A rings x rings cylinder rig written to `name` in the test folder and
 * read back on the reference context. */
static df_gltf *written_rig(uint32_t rings, const char *name, df_cylinder *c) {
  assert_int_equal(df_cylinder_create(rings, rings, 0.5f, 4.0f, 4, 0.25f, c), DF_OK);
  assert_int_equal(df_cylinder_write_gltf(ref_ctx, c, &rig_opts, path_of(name)), DF_OK);
  df_gltf *g;
  assert_int_equal(df_gltf_read(ref_ctx, path_of(name), &g), DF_OK);
  return g;
}

/* Poses the cylinder directly from the generator's matrices and morph
 * weight (LBS on the reference backend). */
static void direct_pose(const df_cylinder *c, double t, float *out_pos, float *out_nrm) {
  float mats[8 * 12], w;
  assert_int_equal(df_cylinder_gltf_pose(c, &rig_opts, t, mats, &w), DF_OK);
  float *rest = malloc(sizeof(float) * 3 * c->vertex_count), *bulge = malloc(sizeof(float) * 3 * c->vertex_count);
  df_cylinder_bulge(c, bulge);
  for (size_t i = 0; i < 3 * c->vertex_count; ++i) rest[i] = c->positions[i] + w * bulge[i];
  df_skin_desc d = {0};
  d.vertex_count = c->vertex_count;
  d.influences = 2;
  d.joint_count = c->bones;
  d.positions = (df_view){rest, 12 * c->vertex_count, 0};
  d.normals = (df_view){c->normals, 12 * c->vertex_count, 0};
  d.joints = (df_view){c->joints, 4 * c->vertex_count, 0};
  d.weights = (df_view){c->weights, 8 * c->vertex_count, 0};
  df_skin *s;
  assert_int_equal(df_skin_create(ref_ctx, &d, &s), DF_OK);
  df_skin_output o = {{out_pos, 12 * c->vertex_count, 0}, {out_nrm, 12 * c->vertex_count, 0}, {0}};
  assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o), DF_OK);
  df_skin_destroy(s);
  free(rest);
  free(bulge);
}

static void rig_roundtrip(const char *name) {
  df_cylinder c;
  assert_int_equal(df_cylinder_create(24, 16, 0.5f, 4.0f, 4, 0.25f, &c), DF_OK);
  assert_int_equal(df_cylinder_write_gltf(ref_ctx, &c, &rig_opts, path_of(name)), DF_OK);
  df_context *ctxs[2] = {ref_ctx, tu_cl_ctx};
  float *want_p = malloc(12 * c.vertex_count), *want_n = malloc(12 * c.vertex_count);
  for (int b = 0; b < 2; ++b) {
    df_gltf *g;
    assert_int_equal(df_gltf_read(ctxs[b], path_of(name), &g), DF_OK);
    df_gltf_info info;
    assert_int_equal(df_gltf_get_info(g, &info), DF_OK);
    assert_int_equal(info.draw_count, 1);
    assert_int_equal(info.vertex_count, c.vertex_count);
    assert_int_equal(info.triangle_count, c.triangle_count);
    assert_int_equal(info.skin_count, 1);
    assert_int_equal(info.animation_count, 1);
    assert_int_equal(info.warning_count, 0);
    uint32_t anim;
    assert_int_equal(df_gltf_find_animation(g, "bend", &anim), DF_OK);
    df_gltf_animation_info ai;
    assert_int_equal(df_gltf_get_animation(g, anim, &ai), DF_OK);
    assert_float_equal(ai.start, 0, 0);
    assert_float_equal(ai.end, rig_opts.duration, 1e-6);
    /* key times, between keys, before and after the range */
    const double times[] = {0, 0.25, 0.3, 0.77, 1.0, 1.5, 1.999, 2.0, -1, 3};
    for (size_t k = 0; k < sizeof times / sizeof times[0]; ++k) {
      assert_int_equal(df_gltf_animate(g, anim, times[k]), DF_OK);
      assert_int_equal(df_gltf_pose(g, DF_SKIN_LBS), DF_OK);
      df_gltf_draw dr;
      assert_int_equal(df_gltf_get_draw(g, 0, &dr), DF_OK);
      assert_int_equal(dr.influences, 4);
      assert_int_equal(dr.morph_targets, 1);
      assert_non_null(dr.normals);
      direct_pose(&c, times[k], want_p, want_n);
      double err = 0, nerr = 0;
      for (size_t i = 0; i < 3 * c.vertex_count; ++i) {
        err = tu_max(err, fabs(dr.positions[i] - want_p[i]));
        nerr = tu_max(nerr, fabs(dr.normals[i] - want_n[i]));
      }
      if (err > 1e-5 || nerr > 1e-4) fail_msg("%s backend %d t=%g: position error %g, normal error %g", name, b, times[k], err, nerr);
    }
    df_gltf_destroy(g);
  }
  free(want_p);
  free(want_n);
  df_cylinder_free(&c);
}

static void test_rig_roundtrip_glb(void **state) {
  (void)state;
  rig_roundtrip("rig.glb");
}

static void test_rig_roundtrip_gltf(void **state) {
  (void)state;
  rig_roundtrip("rig.gltf");
}

/* The skinned mesh node's own transform is ignored; the morph weight and
 * target name come through; node transforms follow the hierarchy. */
static void test_rig_structure(void **state) {
  (void)state;
  df_cylinder c;
  df_gltf *g = written_rig(8, "s.glb", &c);
  assert_int_equal(df_gltf_pose(g, DF_SKIN_LBS), DF_OK); /* rest pose: the bind pose */
  df_gltf_draw dr;
  assert_int_equal(df_gltf_get_draw(g, 0, &dr), DF_OK);
  assert_string_equal(dr.node_name, "cylinder");
  for (size_t i = 0; i < 3 * c.vertex_count; ++i) assert_float_equal(dr.positions[i], c.positions[i], 1e-6);
  float local[12], global[12];
  assert_int_equal(df_gltf_node_transform(g, 0, local, global), DF_OK);
  assert_float_equal(global[3], 5.0, 0); /* the node's own translation, not applied to the skinned mesh */
  assert_int_equal(df_gltf_node_transform(g, 4, local, global), DF_OK);
  assert_float_equal(global[7], 3.0, 1e-6); /* bone3: three bone lengths up */
  /* At the middle key the morph weight is sin(pi/2)^2 = 1. */
  uint32_t anim = 0;
  assert_int_equal(df_gltf_animate(g, anim, 1.0), DF_OK);
  const float *w;
  uint32_t nw;
  assert_int_equal(df_gltf_node_weights(g, 0, &w, &nw), DF_OK);
  assert_int_equal(nw, 1);
  assert_float_equal(w[0], 1.0, 1e-6);
  /* Setting weights by hand and re-posing. */
  float zero = 0;
  assert_int_equal(df_gltf_set_node_weights(g, 0, &zero, 1), DF_OK);
  assert_int_equal(df_gltf_set_node_weights(g, 0, &zero, 2), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_gltf_find_animation(g, "nope", &anim), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(ref_ctx), "'bend'"));
  assert_int_equal(df_gltf_find_animation(g, "0", &anim), DF_OK);
  df_gltf_destroy(g);
  df_cylinder_free(&c);
}

/* Posed frames written as one glTF come back as one node set per frame,
 * with the frame animation. */
static void test_writer_frames(void **state) {
  (void)state;
  df_cylinder c;
  df_gltf *g = written_rig(8, "w.gltf", &c);
  df_gltf_writer *w;
  assert_int_equal(df_gltf_writer_create(ref_ctx, &w), DF_OK);
  assert_int_equal(df_gltf_writer_add_frame(w, g, 0.0), DF_ERR_INVALID_ARGUMENT); /* not posed yet */
  float *first = malloc(12 * c.vertex_count);
  for (int f = 0; f < 3; ++f) {
    assert_int_equal(df_gltf_animate(g, 0, 0.5 * f), DF_OK);
    assert_int_equal(df_gltf_pose(g, DF_SKIN_DQS), DF_OK);
    df_gltf_draw dr;
    assert_int_equal(df_gltf_get_draw(g, 0, &dr), DF_OK);
    if (f == 1) memcpy(first, dr.positions, 12 * c.vertex_count);
    assert_int_equal(df_gltf_writer_add_frame(w, g, 0.5 * f), DF_OK);
  }
  assert_int_equal(df_gltf_writer_add_frame(w, g, 0.5), DF_ERR_INVALID_ARGUMENT); /* time goes back */
  assert_int_equal(df_gltf_writer_write(w, path_of("frames.glb")), DF_OK);
  assert_int_equal(df_gltf_writer_write(w, path_of("frames.txt")), DF_ERR_IO);
  assert_false(file_exists(path_of("frames.txt")));
  df_gltf_writer_destroy(w);
  df_gltf_destroy(g);
  assert_int_equal(df_gltf_read(ref_ctx, path_of("frames.glb"), &g), DF_OK);
  df_gltf_info info;
  assert_int_equal(df_gltf_get_info(g, &info), DF_OK);
  assert_int_equal(info.draw_count, 3);
  assert_int_equal(info.animation_count, 1);
  assert_int_equal(info.skin_count, 0);
  /* At t = 0.5 (frame 1) frame 1's node has scale 1 and the others 0. */
  assert_int_equal(df_gltf_animate(g, 0, 0.5), DF_OK);
  assert_int_equal(df_gltf_pose(g, DF_SKIN_LBS), DF_OK);
  for (size_t d = 0; d < 3; ++d) {
    df_gltf_draw dr;
    assert_int_equal(df_gltf_get_draw(g, d, &dr), DF_OK);
    for (size_t i = 0; i < 3 * c.vertex_count; ++i) {
      if (dr.node == 1) assert_float_equal(dr.positions[i], first[i], 1e-6);
      else assert_float_equal(dr.positions[i], 0, 0);
    }
  }
  df_gltf_destroy(g);
  free(first);
  df_cylinder_free(&c);
}

/* Many frames stream to disk: the index list is stored once, the
 * animation keys are O(frames), and .glb and .gltf of one writer read back
 * the same. */
static void test_writer_streams(void **state) {
  (void)state;
  df_cylinder c;
  df_gltf *g = written_rig(40, "s2.glb", &c);
  df_gltf_writer *w;
  assert_int_equal(df_gltf_writer_create(ref_ctx, &w), DF_OK);
  const size_t frames = 200;
  for (size_t f = 0; f < frames; ++f) {
    assert_int_equal(df_gltf_animate(g, 0, 0.01 * (double)f), DF_OK);
    assert_int_equal(df_gltf_pose(g, DF_SKIN_LBS), DF_OK);
    assert_int_equal(df_gltf_writer_add_frame(w, g, 0.01 * (double)f), DF_OK);
  }
  assert_int_equal(df_gltf_writer_write(w, path_of("many.glb")), DF_OK);
  assert_int_equal(df_gltf_writer_write(w, path_of("many.gltf")), DF_OK);
  df_gltf_writer_destroy(w);
  struct stat st;
  assert_int_equal(stat(path_of("many.glb"), &st), 0);
  /* per frame: positions and normals (24 bytes a vertex), about 1 KB of
     JSON and 48 bytes of keys; the indices (6 bytes a triangle) once */
  const size_t n = c.vertex_count, tris = c.triangle_count;
  const size_t bound = frames * (24 * n + 1200) + 6 * tris + 4096;
  printf("200 frames of %zu vertices: %lld bytes (bound %zu; indices once would be %zu more per frame)\n", n,
         (long long)st.st_size, bound, 6 * tris);
  assert_true((size_t)st.st_size < bound);
  df_gltf *a, *b;
  assert_int_equal(df_gltf_read(ref_ctx, path_of("many.glb"), &a), DF_OK);
  assert_int_equal(df_gltf_read(ref_ctx, path_of("many.gltf"), &b), DF_OK);
  for (size_t f = 0; f < frames; f += 37) {
    /* inside each frame's interval that frame alone is drawn (its key is
       the float nearest 0.01 f, so not exactly at it) */
    assert_int_equal(df_gltf_animate(a, 0, 0.01 * (double)f + 0.005), DF_OK);
    assert_int_equal(df_gltf_animate(b, 0, 0.01 * (double)f + 0.005), DF_OK);
    assert_int_equal(df_gltf_animate(g, 0, 0.01 * (double)f), DF_OK);
    assert_int_equal(df_gltf_pose(a, DF_SKIN_LBS), DF_OK);
    assert_int_equal(df_gltf_pose(b, DF_SKIN_LBS), DF_OK);
    assert_int_equal(df_gltf_pose(g, DF_SKIN_LBS), DF_OK);
    df_gltf_draw da, db, dg;
    assert_int_equal(df_gltf_get_draw(a, f, &da), DF_OK);
    assert_int_equal(df_gltf_get_draw(b, f, &db), DF_OK);
    assert_int_equal(df_gltf_get_draw(g, 0, &dg), DF_OK);
    assert_memory_equal(da.positions, dg.positions, 12 * n);
    assert_memory_equal(db.positions, dg.positions, 12 * n);
    assert_memory_equal(da.triangles, dg.triangles, 12 * tris);
    df_gltf_draw other;
    assert_int_equal(df_gltf_get_draw(a, (f + 1) % frames, &other), DF_OK);
    for (size_t i = 0; i < 3 * n; ++i) assert_true(other.positions[i] == 0);
  }
  df_gltf_destroy(a);
  df_gltf_destroy(b);
  df_gltf_destroy(g);
  df_cylinder_free(&c);
}

/* ---------------------------------------------------------- bad files */


/* A skinned triangle: positions (36 B at 0), indices (6 B at 36), joints
 * (12 B at 44), weights (48 B at 56), one inverse bind matrix (64 B at 104). */
enum { TRI_BYTES = 168 };
static void triangle_bin(uint8_t *b, float nan_at) {
  memset(b, 0, TRI_BYTES);
  float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  if (nan_at >= 0) pos[(int)nan_at] = NAN;
  memcpy(b, pos, 36);
  uint16_t idx[3] = {0, 1, 2};
  memcpy(b + 36, idx, 6);
  float w[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
  memcpy(b + 56, w, 48);
  float ibm[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  memcpy(b + 104, ibm, 64);
}

static char *triangle_json(const char *uri) {
  static const char *fmt =
      "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0,1]}],"
      "\"nodes\":[{\"mesh\":0,\"skin\":0},{\"name\":\"joint\"}],"
      "\"skins\":[{\"joints\":[1],\"inverseBindMatrices\":4}],"
      "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0,\"JOINTS_0\":2,\"WEIGHTS_0\":3},\"indices\":1}]}],"
      "\"accessors\":["
      "{\"bufferView\":0,\"componentType\":5126,\"count\":3,\"type\":\"VEC3\"},"
      "{\"bufferView\":1,\"componentType\":5123,\"count\":3,\"type\":\"SCALAR\"},"
      "{\"bufferView\":2,\"componentType\":5121,\"count\":3,\"type\":\"VEC4\"},"
      "{\"bufferView\":3,\"componentType\":5126,\"count\":3,\"type\":\"VEC4\"},"
      "{\"bufferView\":4,\"componentType\":5126,\"count\":1,\"type\":\"MAT4\"}],"
      "\"bufferViews\":["
      "{\"buffer\":0,\"byteOffset\":0,\"byteLength\":36},"
      "{\"buffer\":0,\"byteOffset\":36,\"byteLength\":6},"
      "{\"buffer\":0,\"byteOffset\":44,\"byteLength\":12},"
      "{\"buffer\":0,\"byteOffset\":56,\"byteLength\":48},"
      "{\"buffer\":0,\"byteOffset\":104,\"byteLength\":64}],"
      "\"buffers\":[{\"byteLength\":168,\"uri\":\"%s\"}]}";
  size_t n = strlen(fmt) + strlen(uri) + 1;
  char *s = malloc(n);
  snprintf(s, n, fmt, uri);
  return s;
}

static char *data_uri(const uint8_t *bin) {
  char *b = tu_base64(bin, TRI_BYTES);
  char *u = malloc(strlen(b) + 64);
  sprintf(u, "data:application/octet-stream;base64,%s", b);
  free(b);
  return u;
}

/* Replaces the first `from` in s by `to` (must exist). */
static char *replace(char *s, const char *from, const char *to) {
  char *at = strstr(s, from);
  if (!at) fail_msg("test bug: '%s' not in the JSON", from);
  size_t n = strlen(s) - strlen(from) + strlen(to) + 1;
  char *o = malloc(n);
  snprintf(o, n, "%.*s%s%s", (int)(at - s), s, to, at + strlen(from));
  free(s);
  return o;
}

static df_status load_json(const char *json, const char *expect) {
  df_gltf *g = NULL;
  df_status st = df_gltf_read_memory(ref_ctx, json, strlen(json), NULL, &g);
  if (st == DF_OK) df_gltf_destroy(g);
  else assert_null(g);
  if (expect && (st == DF_OK || !strstr(df_last_error(ref_ctx), expect)))
    fail_msg("expected an error with '%s', got %s: %s", expect, df_status_string(st), df_last_error(ref_ctx));
  return st;
}

static char *good_json(float nan_at) {
  uint8_t bin[TRI_BYTES];
  triangle_bin(bin, nan_at);
  char *u = data_uri(bin);
  char *j = triangle_json(u);
  free(u);
  return j;
}

static void test_bad_json_and_ranges(void **state) {
  (void)state;
  char *j = good_json(-1);
  assert_int_equal(load_json(j, NULL), DF_OK);
  /* invalid JSON */
  char *bad = strdup(j);
  bad[strlen(bad) - 3] = '\0';
  assert_int_equal(load_json(bad, "parse error"), DF_ERR_IO);
  free(bad);
  /* Edits of the good document, each with the message and status it must give. */
  static const struct {
    const char *from, *to, *expect;
    df_status status;
  } cases[] = {
      /* accessor range past its bufferView (count 3 -> 4: 12*3 + 12 = 48 > 36) */
      {"\"componentType\":5126,\"count\":3,\"type\":\"VEC3\"", "\"componentType\":5126,\"count\":4,\"type\":\"VEC3\"",
       "accessor 0: byteOffset + stride*(count-1) + 12 = 48 exceeds bufferView 0 length 36", DF_ERR_BUFFER_TOO_SMALL},
      /* bufferView past its buffer */
      {"\"byteOffset\":104,\"byteLength\":64", "\"byteOffset\":104,\"byteLength\":65",
       "bufferView 4: byteOffset + byteLength = 169 exceeds buffer 0 length 168", DF_ERR_BUFFER_TOO_SMALL},
      /* count x stride overflow */
      {"\"componentType\":5126,\"count\":3,\"type\":\"VEC3\"",
       "\"componentType\":5126,\"count\":2305843009213693952,\"type\":\"VEC3\"", "overflows", DF_ERR_SIZE_OVERFLOW},
      /* a byteStride smaller than the element */
      {"\"byteOffset\":0,\"byteLength\":36}", "\"byteOffset\":0,\"byteLength\":36,\"byteStride\":8}",
       "byteStride 8 is smaller than its element (12 bytes)", DF_ERR_STRIDE_TOO_SMALL},
      /* a skin joint that is not a node */
      {"\"joints\":[1]", "\"joints\":[7]", "skin 0: joint 0 is node 7, which does not exist", DF_ERR_INVALID_ARGUMENT},
      /* (tinygltf itself refuses a primitive's accessor index out of range) */
      {"\"indices\":1", "\"indices\":9", "out of bounds", DF_ERR_IO},
      /* non-finite node transform: JSON cannot hold NaN, but 1e300 is Inf in float */
      {"{\"name\":\"joint\"}", "{\"name\":\"joint\",\"translation\":[1e300,0,0]}",
       "node 1: translation[0] = 1e+300 is not finite in float", DF_ERR_NON_FINITE},
      /* unsupported extension marked required */
      {"\"asset\":{\"version\":\"2.0\"}",
       "\"asset\":{\"version\":\"2.0\"},\"extensionsUsed\":[\"KHR_draco_mesh_compression\"],"
       "\"extensionsRequired\":[\"KHR_draco_mesh_compression\"]",
       "extension 'KHR_draco_mesh_compression' is required", DF_ERR_UNSUPPORTED},
      /* empty mesh */
      {"\"primitives\":[{\"attributes\":{\"POSITION\":0,\"JOINTS_0\":2,\"WEIGHTS_0\":3},\"indices\":1}]",
       "\"primitives\":[]", "mesh 0: has no primitives", DF_ERR_INVALID_ARGUMENT},
      /* a node that is its own child */
      {"{\"name\":\"joint\"}", "{\"name\":\"joint\",\"children\":[1]}", "node 1: is its own child",
       DF_ERR_INVALID_ARGUMENT},
  };
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
    bad = replace(strdup(j), cases[k].from, cases[k].to);
    assert_int_equal(load_json(bad, cases[k].expect), cases[k].status);
    free(bad);
  }
  /* a morph target with fewer elements than POSITION (its base and
     target vertex counts disagree) */
  bad = replace(strdup(j), "\"indices\":1}]", "\"indices\":1,\"targets\":[{\"POSITION\":5}]}]");
  bad = replace(bad, "\"type\":\"MAT4\"}],",
                "\"type\":\"MAT4\"},{\"bufferView\":0,\"componentType\":5126,\"count\":2,\"type\":\"VEC3\"}],");
  assert_int_equal(load_json(bad, "target 0 POSITION: accessor 5 has 2 elements, POSITION has 3"), DF_ERR_INVALID_ARGUMENT);
  free(bad);
  /* index past the vertex count */
  uint8_t bin[TRI_BYTES];
  triangle_bin(bin, -1);
  uint16_t big = 3;
  memcpy(bin + 40, &big, 2);
  char *u = data_uri(bin);
  bad = triangle_json(u);
  free(u);
  assert_int_equal(load_json(bad, "index 2 = 3 is not below the vertex count 3"), DF_ERR_INVALID_ARGUMENT);
  free(bad);
  /* joint index past the skin */
  triangle_bin(bin, -1);
  bin[44 + 4] = 1;
  u = data_uri(bin);
  bad = triangle_json(u);
  free(u);
  assert_int_equal(load_json(bad, "vertex 1 joint 1 is not below skin 0's 1 joints"), DF_ERR_JOINT_INDEX);
  free(bad);
  /* non-finite position */
  bad = good_json(4);
  assert_int_equal(load_json(bad, "element 1 component 1 is NaN"), DF_ERR_NON_FINITE);
  free(bad);
  /* non-finite matrix (inverse bind matrix) */
  triangle_bin(bin, -1);
  float inf = INFINITY;
  memcpy(bin + 104 + 4 * 12, &inf, 4);
  u = data_uri(bin);
  bad = triangle_json(u);
  free(u);
  assert_int_equal(load_json(bad, "skin 0 inverseBindMatrices): element 0 component 12 is Inf"), DF_ERR_NON_FINITE);
  free(bad);
  /* a node cycle */
  bad = replace(strdup(j), "{\"name\":\"joint\"}", "{\"name\":\"joint\",\"children\":[0]}");
  bad = replace(bad, "{\"mesh\":0,\"skin\":0}", "{\"mesh\":0,\"skin\":0,\"children\":[1]}");
  assert_int_equal(load_json(bad, "cycle"), DF_ERR_INVALID_ARGUMENT);
  free(bad);
  /* missing external buffer (read from a file next to it) */
  char *ext = triangle_json("missing.bin");
  FILE *f = fopen(path_of("ext.gltf"), "wb");
  fputs(ext, f);
  fclose(f);
  df_gltf *g = NULL;
  assert_int_equal(df_gltf_read(ref_ctx, path_of("ext.gltf"), &g), DF_ERR_IO);
  assert_non_null(strstr(df_last_error(ref_ctx), "missing.bin"));
  /* ... and present */
  f = fopen(path_of("missing.bin"), "wb");
  fwrite(bin, 1, TRI_BYTES, f);
  fclose(f);
  assert_int_equal(df_gltf_read(ref_ctx, path_of("ext.gltf"), &g), DF_ERR_NON_FINITE); /* the Inf IBM above */
  triangle_bin(bin, -1);
  f = fopen(path_of("missing.bin"), "wb");
  fwrite(bin, 1, TRI_BYTES, f);
  fclose(f);
  assert_int_equal(df_gltf_read(ref_ctx, path_of("ext.gltf"), &g), DF_OK);
  df_gltf_destroy(g);
  /* in memory without a base folder no file is opened */
  assert_int_equal(load_json(ext, "missing.bin"), DF_ERR_IO);
  free(ext);
  free(j);
}

/* A mirrored joint (scale (-1, 1, 1), identity rotation; or a mirror
 * matrix) has the identity as its rotation, and replacing the rotation
 * keeps the mirror (PSD read such a driver as a 180-degree turn, and
 * --joint dropped the sign). */
static void test_mirrored_nodes(void **state) {
  (void)state;
  char *j = good_json(-1);
  j = replace(j, "{\"name\":\"joint\"}", "{\"name\":\"joint\",\"scale\":[-1,1,1],\"translation\":[0,2,0]}");
  j = replace(j, "{\"mesh\":0,\"skin\":0}", "{\"mesh\":0,\"skin\":0,\"matrix\":[1,0,0,0,0,-1,0,0,0,0,1,0,0,0,0,1]}");
  df_gltf *g = NULL;
  assert_int_equal(df_gltf_read_memory(ref_ctx, j, strlen(j), NULL, &g), DF_OK);
  for (uint32_t node = 0; node < 2; ++node) {
    float q[4], l[12];
    assert_int_equal(df_gltf_node_rotation(g, node, q), DF_OK);
    if (fabsf(q[3]) < 1 - 1e-6f) fail_msg("node %u: rotation (%g %g %g %g), not the identity", node, q[0], q[1], q[2], q[3]);
    /* a quarter turn about z: the mirror is kept, after the turn */
    const float qz[4] = {0, 0, 0.70710678f, 0.70710678f};
    assert_int_equal(df_gltf_set_node_rotation(g, node, qz), DF_OK);
    assert_int_equal(df_gltf_node_transform(g, node, l, NULL), DF_OK);
    /* R_z(90) diag(-1,1,1) = [0 -1 0; -1 0 0; 0 0 1]; R_z(90) diag(1,-1,1) = [0 1 0; 1 0 0; 0 0 1] */
    const float want[2][9] = {{0, 1, 0, 1, 0, 0, 0, 0, 1}, {0, -1, 0, -1, 0, 0, 0, 0, 1}};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        if (fabsf(l[4 * r + c] - want[node][3 * r + c]) > 1e-6f)
          fail_msg("node %u: local[%d][%d] = %g, want %g", node, r, c, l[4 * r + c], want[node][3 * r + c]);
    /* a TRS node gives the turn back; a matrix node only has its matrix, and
       a turned mirror matrix is a mirror about another plane: identity again */
    assert_int_equal(df_gltf_node_rotation(g, node, q), DF_OK);
    if (node == 1) assert_true(fabsf(q[2] - qz[2]) < 1e-6f && fabsf(q[3] - qz[3]) < 1e-6f);
    else assert_true(fabsf(q[3]) > 1 - 1e-6f);
  }
  const float zero[4] = {0, 0, 0, 0};
  assert_int_equal(df_gltf_set_node_rotation(g, 0, zero), DF_ERR_INVALID_ARGUMENT);
  df_gltf_destroy(g);
  free(j);
}

static void test_bad_glb(void **state) {
  (void)state;
  df_cylinder c;
  assert_int_equal(df_cylinder_create(4, 4, 0.5f, 4.0f, 2, 0.25f, &c), DF_OK);
  assert_int_equal(df_cylinder_write_gltf(ref_ctx, &c, &rig_opts, path_of("g.glb")), DF_OK);
  df_cylinder_free(&c);
  FILE *f = fopen(path_of("g.glb"), "rb");
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  uint8_t *b = malloc((size_t)n);
  assert_int_equal(fread(b, 1, (size_t)n, f), (size_t)n);
  fclose(f);
  df_gltf *g = NULL;
  assert_int_equal(df_gltf_read_memory(ref_ctx, b, (size_t)n, NULL, &g), DF_OK);
  df_gltf_destroy(g);
  /* truncated at several points */
  const size_t cuts[] = {3, 11, 20, (size_t)n / 2, (size_t)n - 1};
  for (size_t k = 0; k < sizeof cuts / sizeof cuts[0]; ++k) {
    df_status st = df_gltf_read_memory(ref_ctx, b, cuts[k], NULL, &g);
    if (st == DF_OK) fail_msg("a .glb cut to %zu of %ld bytes loaded", cuts[k], n);
    assert_null(g);
  }
  /* garbled: a wrong chunk length, a wrong total length, flipped bytes in the JSON */
  uint8_t *m = malloc((size_t)n);
  memcpy(m, b, (size_t)n);
  m[12] ^= 0x40;
  assert_int_not_equal(df_gltf_read_memory(ref_ctx, m, (size_t)n, NULL, &g), DF_OK);
  memcpy(m, b, (size_t)n);
  m[8] ^= 0x7f;
  assert_int_not_equal(df_gltf_read_memory(ref_ctx, m, (size_t)n, NULL, &g), DF_OK);
  memcpy(m, b, (size_t)n);
  memset(m + 20, '#', 8);
  assert_int_not_equal(df_gltf_read_memory(ref_ctx, m, (size_t)n, NULL, &g), DF_OK);
  assert_null(g);
  free(m);
  free(b);
  assert_int_equal(df_gltf_read(ref_ctx, path_of("does-not-exist.glb"), &g), DF_ERR_IO);
}

/* --------------------------------------------------- shared assets */

static const char *assets_dir(void) {
  static const char *cands[] = {"../shared/assets", "../../shared/assets"};
  const char *env = getenv("DF_ASSETS");
  if (env) return env;
  for (size_t i = 0; i < 2; ++i)
    if (file_exists(cands[i])) return cands[i];
  return NULL;
}

static void test_assets(void **state) {
  (void)state;
  const char *ad = assets_dir();
  if (!ad) {
    printf("(skipped: no ../shared/assets)\n");
    skip();
  }
  DIR *d = opendir(ad);
  assert_non_null(d);
  struct dirent *e;
  int models = 0, skinned = 0;
  while ((e = readdir(d))) {
    const char *dot = strrchr(e->d_name, '.');
    if (!dot || (strcmp(dot, ".gltf") && strcmp(dot, ".glb"))) continue;
    char p[1024];
    snprintf(p, sizeof p, "%s/%s", ad, e->d_name);
    df_gltf *gr, *gc;
    if (df_gltf_read(ref_ctx, p, &gr) != DF_OK) fail_msg("%s: %s", p, df_last_error(ref_ctx));
    assert_int_equal(df_gltf_read(tu_cl_ctx, p, &gc), DF_OK);
    ++models;
    df_gltf_info info;
    assert_int_equal(df_gltf_get_info(gr, &info), DF_OK);
    assert_true(info.draw_count > 0);
    skinned += info.skin_count > 0;
    /* Sane bounds: the rest pose's bounding box, grown by its diagonal. */
    assert_int_equal(df_gltf_pose(gr, DF_SKIN_LBS), DF_OK);
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t k = 0; k < info.draw_count; ++k) {
      df_gltf_draw dr;
      assert_int_equal(df_gltf_get_draw(gr, k, &dr), DF_OK);
      for (size_t i = 0; i < dr.vertex_count; ++i)
        for (int c = 0; c < 3; ++c)
          lo[c] = fmin(lo[c], dr.positions[3 * i + (size_t)c]), hi[c] = fmax(hi[c], dr.positions[3 * i + (size_t)c]);
    }
    double diag = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
    for (uint32_t a = 0; a < (info.animation_count ? info.animation_count : 1); ++a) {
      df_gltf_animation_info ai = {0};
      if (info.animation_count) assert_int_equal(df_gltf_get_animation(gr, a, &ai), DF_OK);
      for (int s = 0; s <= 4; ++s) {
        double t = ai.start + (ai.end - ai.start) * s / 4.0;
        if (info.animation_count) {
          assert_int_equal(df_gltf_animate(gr, a, t), DF_OK);
          assert_int_equal(df_gltf_animate(gc, a, t), DF_OK);
        }
        assert_int_equal(df_gltf_pose(gr, DF_SKIN_LBS), DF_OK);
        assert_int_equal(df_gltf_pose(gc, DF_SKIN_LBS), DF_OK);
        for (size_t k = 0; k < info.draw_count; ++k) {
          df_gltf_draw r, c;
          assert_int_equal(df_gltf_get_draw(gr, k, &r), DF_OK);
          assert_int_equal(df_gltf_get_draw(gc, k, &c), DF_OK);
          double err = 0;
          for (size_t i = 0; i < 3 * r.vertex_count; ++i) {
            if (!isfinite(c.positions[i])) fail_msg("%s anim %u t=%g: non-finite output", p, a, t);
            int ax = (int)(i % 3);
            if (c.positions[i] < lo[ax] - diag || c.positions[i] > hi[ax] + diag)
              fail_msg("%s anim %u t=%g: vertex %zu outside the sane box", p, a, t, i / 3);
            err = tu_max(err, fabs(c.positions[i] - r.positions[i]));
          }
          if (err > 1e-4 * fmax(1.0, diag)) fail_msg("%s anim %u t=%g draw %zu: backends differ by %g", p, a, t, k, err);
        }
      }
    }
    df_gltf_destroy(gr);
    df_gltf_destroy(gc);
  }
  closedir(d);
  printf("assets: %d models, %d skinned\n", models, skinned);
  assert_true(models > 0);
}

/* ------------------------------------------ writing a deformed asset */

/* A non-linear map of the posed mesh (so no transform reproduces it). */
static void bend(const float *p, float *q, size_t n, double size) {
  for (size_t i = 0; i < n; ++i) {
    const double x = p[3 * i], y = p[3 * i + 1], z = p[3 * i + 2];
    q[3 * i] = (float)(x + 0.1 * size * sin(3 * y / size));
    q[3 * i + 1] = (float)(y + 0.05 * size * cos(2 * z / size));
    q[3 * i + 2] = (float)(z + 0.1 * x * y / size);
  }
}

/* Writes g's posed mesh bent, reads it back, poses it (LBS, the same
 * animation state: the rest) and returns the largest distance to the bent
 * mesh; info of the written file in *out. */
static double write_bent(df_gltf *g, const char *name, double *size, df_gltf_info *out) {
  assert_int_equal(df_gltf_pose(g, DF_SKIN_LBS), DF_OK);
  df_mesh m;
  assert_int_equal(df_gltf_posed_mesh(g, &m), DF_OK);
  const size_t n = m.vertex_count;
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY}, d2 = 0;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c)
      lo[c] = fmin(lo[c], m.positions[3 * i + (size_t)c]), hi[c] = fmax(hi[c], m.positions[3 * i + (size_t)c]);
  for (int c = 0; c < 3; ++c) d2 += (hi[c] - lo[c]) * (hi[c] - lo[c]);
  *size = sqrt(d2);
  float *q = malloc(12 * n);
  bend(m.positions, q, n, *size);
  assert_int_equal(df_gltf_write_deformed(g, path_of(name), q, m.normals), DF_OK);
  df_gltf *back;
  if (df_gltf_read(ref_ctx, path_of(name), &back)) fail_msg("%s: %s", name, df_last_error(ref_ctx));
  assert_int_equal(df_gltf_get_info(back, out), DF_OK);
  assert_int_equal(df_gltf_pose(back, DF_SKIN_LBS), DF_OK);
  df_mesh b;
  assert_int_equal(df_gltf_posed_mesh(back, &b), DF_OK);
  assert_int_equal(b.vertex_count, n);
  assert_int_equal(b.face_count, m.face_count);
  assert_memory_equal(b.face_indices, m.face_indices, 4 * b.face_offsets[b.face_count]);
  double err = 0;
  for (size_t i = 0; i < 3 * n; ++i) err = tu_max(err, fabs(b.positions[i] - q[i]));
  /* normals: unit, and the given ones where the file has them */
  if (b.normals && m.normals)
    for (size_t i = 0; i < n; ++i) {
      double dot = 0;
      for (int c = 0; c < 3; ++c) dot += (double)b.normals[3 * i + (size_t)c] * m.normals[3 * i + (size_t)c];
      if (!(dot > 0.999)) fail_msg("%s: vertex %zu's normal came back at cos %g", name, i, dot);
    }
  free(q);
  df_mesh_free(&m), df_mesh_free(&b);
  df_gltf_destroy(back);
  return err;
}

/* A small written file's text (NUL-terminated, up to 64 KiB). */
static char *written_text(const char *name) {
  FILE *f = fopen(path_of(name), "rb");
  assert_non_null(f);
  char *text = calloc(1, 1 << 16);
  assert_true(fread(text, 1, (1 << 16) - 1, f) > 0);
  fclose(f);
  return text;
}

static void test_write_deformed(void **state) {
  (void)state;
  /* one mesh drawn by two nodes (moved, scaled, mirrored), with a material
     and UVs that must survive */
  uint8_t bin[TRI_BYTES];
  triangle_bin(bin, -1);
  float uv[6] = {0, 0, 1, 0, 0, 1};
  memcpy(bin + 44, uv, 24); /* over the joints and half the weights: unused here */
  char *u = data_uri(bin);
  char *j = triangle_json(u);
  free(u);
  j = replace(j, "{\"mesh\":0,\"skin\":0},{\"name\":\"joint\"}",
              "{\"mesh\":0,\"translation\":[0,0,1]},{\"mesh\":0,\"translation\":[5,0,0],\"scale\":[2,-2,2]}");
  j = replace(j, "\"skins\":[{\"joints\":[1],\"inverseBindMatrices\":4}],",
              "\"materials\":[{\"name\":\"kept\",\"pbrMetallicRoughness\":{\"baseColorFactor\":[1,0,0,1]}}],");
  j = replace(j, "\"JOINTS_0\":2,\"WEIGHTS_0\":3},\"indices\":1}", "\"TEXCOORD_0\":2},\"indices\":1,\"material\":0}");
  j = replace(j, "{\"bufferView\":2,\"componentType\":5121,\"count\":3,\"type\":\"VEC4\"}",
              "{\"bufferView\":2,\"componentType\":5126,\"count\":3,\"type\":\"VEC2\"}");
  j = replace(j, "{\"buffer\":0,\"byteOffset\":44,\"byteLength\":12}",
              "{\"buffer\":0,\"byteOffset\":44,\"byteLength\":24}");
  df_gltf *g = NULL;
  if (df_gltf_read_memory(ref_ctx, j, strlen(j), NULL, &g)) fail_msg("%s", df_last_error(ref_ctx));
  free(j);
  const float p0[9] = {0};
  assert_int_equal(df_gltf_write_deformed(g, path_of("early.gltf"), p0, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(ref_ctx), "pose the asset first"));
  double size;
  df_gltf_info info;
  for (int k = 0; k < 2; ++k) {
    const char *name = k ? "instances.glb" : "instances.gltf";
    const double err = write_bent(g, name, &size, &info);
    if (!(err <= 1e-5 * size)) fail_msg("%s: posed back %g from the deformed positions (size %g)", name, err, size);
    assert_int_equal(info.material_count, 1);
    assert_int_equal(info.mesh_count, 2); /* the second instance got its own copy */
    assert_int_equal(info.draw_count, 2);
  }
  /* the material and the UVs are in the written JSON */
  char *text = written_text("instances.gltf");
  assert_non_null(strstr(text, "\"kept\""));
  assert_non_null(strstr(text, "TEXCOORD_0"));
  free(text);
  /* external buffer and image files: embedded in the output, which then
     stands on its own wherever it is written */
  {
    char sub[600];
    snprintf(sub, sizeof sub, "%s/ext", dir);
    assert_true(mkdir(sub, 0700) == 0 || errno == EEXIST);
    uint8_t tri[44] = {0};
    const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const uint16_t idx[3] = {0, 1, 2};
    memcpy(tri, pos, 36), memcpy(tri + 36, idx, 6);
    static const uint8_t png[8] = {0x89, 'P', 'N', 'G', 0x0d, 0x0a, 0x1a, 0x0a}; /* the bytes are kept, not decoded */
    static const char *json =
        "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
        "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1,\"material\":0}]}],"
        "\"materials\":[{\"pbrMetallicRoughness\":{\"baseColorTexture\":{\"index\":0}}}],"
        "\"textures\":[{\"source\":0}],\"images\":[{\"uri\":\"tex.png\"}],"
        "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":3,\"type\":\"VEC3\",\"min\":[0,0,0],"
        "\"max\":[1,1,0]},{\"bufferView\":1,\"componentType\":5123,\"count\":3,\"type\":\"SCALAR\"}],"
        "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":0,\"byteLength\":36},"
        "{\"buffer\":0,\"byteOffset\":36,\"byteLength\":6}],\"buffers\":[{\"byteLength\":44,\"uri\":\"tri.bin\"}]}";
    const struct {
      const char *name;
      const void *data;
      size_t size;
    } files[3] = {{"tri.bin", tri, sizeof tri}, {"tex.png", png, sizeof png}, {"tri.gltf", json, strlen(json)}};
    for (int k = 0; k < 3; ++k) {
      char fp[700];
      snprintf(fp, sizeof fp, "%s/%s", sub, files[k].name);
      FILE *out = fopen(fp, "wb");
      assert_non_null(out);
      assert_true(fwrite(files[k].data, 1, files[k].size, out) == files[k].size);
      fclose(out);
    }
    char fp[700];
    snprintf(fp, sizeof fp, "%s/tri.gltf", sub);
    df_gltf *ge;
    if (df_gltf_read(ref_ctx, fp, &ge)) fail_msg("%s", df_last_error(ref_ctx));
    const double err = write_bent(ge, "ext_out.gltf", &size, &info);
    assert_true(err <= 1e-5 * size);
    df_gltf_destroy(ge);
    char *t = written_text("ext_out.gltf");
    assert_non_null(strstr(t, "data:image/png;base64,iVBORw0KGgo="));
    assert_null(strstr(t, "tri.bin"));
    assert_null(strstr(t, "tex.png"));
    free(t);
    for (int k = 0; k < 3; ++k) {
      snprintf(fp, sizeof fp, "%s/%s", sub, files[k].name);
      unlink(fp);
    }
    rmdir(sub);
  }
  /* bad input: NaN, a wrong extension */
  df_mesh m;
  assert_int_equal(df_gltf_posed_mesh(g, &m), DF_OK);
  m.positions[4] = NAN;
  assert_int_equal(df_gltf_write_deformed(g, path_of("nan.glb"), m.positions, NULL), DF_ERR_NON_FINITE);
  assert_false(file_exists(path_of("nan.glb")));
  m.positions[4] = 0;
  assert_int_equal(df_gltf_write_deformed(g, path_of("t.obj"), m.positions, NULL), DF_ERR_IO);
  df_mesh_free(&m);
  df_gltf_destroy(g);
  /* the shared assets: skinned, morphed, textured */
  const char *ad = assets_dir();
  if (!ad) {
    printf("(shared assets skipped: no ../shared/assets)\n");
    return;
  }
  static const char *names[] = {"Fox_three.glb", "RiggedFigure.gltf", "RiggedSimple.gltf", "SimpleMorph.gltf",
                                "SimpleSkin.gltf"};
  for (size_t a = 0; a < sizeof names / sizeof names[0]; ++a) {
    char p[1024];
    snprintf(p, sizeof p, "%s/%s", ad, names[a]);
    if (!file_exists(p)) continue;
    df_gltf_info before;
    assert_int_equal(df_gltf_read(ref_ctx, p, &g), DF_OK);
    assert_int_equal(df_gltf_get_info(g, &before), DF_OK);
    const double err = write_bent(g, "asset.glb", &size, &info);
    printf("%s: posed back within %.3g of the deformed positions (size %.3g)\n", names[a], err, size);
    if (!(err <= 1e-5 * size)) fail_msg("%s: posed back %g from the deformed positions (size %g)", names[a], err, size);
    assert_true(info.material_count == before.material_count && info.skin_count == before.skin_count &&
                info.animation_count == before.animation_count && info.node_count == before.node_count);
    df_gltf_destroy(g);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_sample_step_linear_clamp),
      cmocka_unit_test(test_sample_slerp_short_path),
      cmocka_unit_test(test_sample_cubicspline),
      cmocka_unit_test(test_rig_roundtrip_glb),
      cmocka_unit_test(test_rig_roundtrip_gltf),
      cmocka_unit_test(test_rig_structure),
      cmocka_unit_test(test_writer_frames),
      cmocka_unit_test(test_writer_streams),
      cmocka_unit_test(test_bad_json_and_ranges),
      cmocka_unit_test(test_mirrored_nodes),
      cmocka_unit_test(test_bad_glb),
      cmocka_unit_test(test_assets),
      cmocka_unit_test(test_write_deformed),
  };
  return TU_RUN_GROUP("gltf", tests, setup, teardown);
}
