/* Skinning with optimised centers of rotation (Le & Hodgins 2016): the
 * precompute kernel and the runtime kernel against the reference, and the
 * method's properties: one bone per vertex is LBS, the twist keeps the
 * cross-section, the bend does not bulge, a symmetric rig has symmetric
 * centers; hostile input. */
#include "test_util.h"
#include "support/fixtures.h"
#include "ref/cor.h"
#include "ref/skin.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* A cylinder along +y skinned to a chain of `bones` joints with K
 * influences (df_cylinder_chain_weights); quantum > 0 rounds the weights
 * to its multiples (many vertices then share a weight vector); jitter
 * varies them around the axis (then no two vertices share one). */
typedef struct chain {
  df_cylinder cyl;
  uint32_t K, J;
  uint16_t *joints;
  float *weights;
} chain;

static void chain_make(chain *c, uint32_t rings, uint32_t segments, uint32_t bones, uint32_t K, double spread,
                       double quantum, double jitter) {
  assert_int_equal(df_cylinder_create(rings, segments, 0.5f, 4.0f, 2, 0.25f, &c->cyl), DF_OK);
  size_t n = c->cyl.vertex_count;
  c->K = K, c->J = bones;
  c->joints = malloc(sizeof(uint16_t) * n * K);
  c->weights = malloc(sizeof(float) * n * K);
  assert_true(c->joints && c->weights);
  df_cylinder_chain_weights(&c->cyl, bones, K, spread, jitter, c->joints, c->weights);
  if (quantum > 0)
    for (size_t v = 0; v < n; ++v) {
      for (uint32_t k = 0; k < K; ++k) c->weights[v * K + k] = (float)(floor(c->weights[v * K + k] / quantum + 0.5) * quantum);
      if (c->weights[v * K] == 0) c->weights[v * K] = (float)quantum;
    }
}

static void chain_free(chain *c) {
  df_cylinder_free(&c->cyl);
  free(c->joints);
  free(c->weights);
}

static df_skin_desc chain_desc(const chain *c, df_skin_method m) {
  size_t n = c->cyl.vertex_count;
  df_skin_desc d = {.vertex_count = n,
                    .influences = c->K,
                    .joint_count = c->J,
                    .positions = {c->cyl.positions, n * 12, 0},
                    .normals = {c->cyl.normals, n * 12, 0},
                    .joints = {c->joints, n * c->K * 2, 0},
                    .weights = {c->weights, n * c->K * 4, 0},
                    .method = m};
  return d;
}

static df_cor_desc chain_cor(const chain *c, double sigma, double epsilon) {
  df_cor_desc d = {c->cyl.triangle_count, {c->cyl.triangles, c->cyl.triangle_count * 12, 0}, sigma, epsilon};
  return d;
}

/* Centers of a chain's skin on ctx, into out (n x 3). */
static void centers_on(df_context *ctx, const chain *c, double sigma, double epsilon, float *out, df_cor_report *rep) {
  df_skin_desc d = chain_desc(c, DF_SKIN_LBS);
  df_skin *s = NULL;
  assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
  df_cor_desc cd = chain_cor(c, sigma, epsilon);
  df_status st = df_skin_cor_centers(s, &cd, out, rep);
  if (st) print_error("centers: %s\n", df_last_error(ctx));
  assert_int_equal(st, DF_OK);
  df_skin_destroy(s);
}

/* The kernel's centers against the reference's, on chains with 2, 4 and
 * 12 (CSR) influences, with and without shared weight vectors, in both
 * kernel shapes (16 lanes, the CPU's; 4, a GPU's); the last case (not
 * under DF_TEST_SMALL) has pair lists of thousands of groups. */
static void test_centers_kernel_vs_reference(void **state) {
  (void)state;
  const struct {
    uint32_t rings, segments, bones, K;
    double quantum, epsilon, jitter;
  } cases[] = {{24, 12, 4, 2, 0, 0, 0},     {30, 16, 6, 4, 0, 0, 0.3}, {30, 16, 6, 4, 1.0 / 16, 0.05, 0.3},
               {20, 10, 14, 12, 0, 2, 0.2}, {30, 16, 6, 4, 0, 0, 0},   {80, 40, 8, 4, 0, 0, 0.3}};
  const size_t ncases = sizeof cases / sizeof cases[0] - (tu_small() ? 1 : 0);
  for (size_t run = 0; run < 2 * ncases; ++run) {
    const size_t i = run % ncases;
    if (i == 0) tu_cl_ctx_switch("DF_COR_KERNEL", run < ncases ? "lanes16" : "lanes4");
    chain c;
    chain_make(&c, cases[i].rings, cases[i].segments, cases[i].bones, cases[i].K, 0.7, cases[i].quantum,
               cases[i].jitter);
    size_t n = c.cyl.vertex_count;
    float *a = tu_poisoned(3 * n), *b = tu_poisoned(3 * n);
    df_cor_report ra, rb;
    centers_on(tu_cl_ctx, &c, 0, cases[i].epsilon, a, &ra);
    centers_on(tu_ref_ctx, &c, 0, cases[i].epsilon, b, &rb);
    double worst = 0;
    for (size_t k = 0; k < 3 * n; ++k) worst = tu_max(worst, fabs((double)a[k] - b[k]));
    printf("%s case %zu: %zu vertices, %zu distinct weights, %zu sub-triangles, %zu entries, %.3g evaluations, "
           "max |kernel - reference| %.2e\n",
           run < ncases ? "lanes16" : "lanes4", i, n, ra.distinct_weights, ra.subdivided_triangles, ra.pair_entries,
           ra.evaluations, worst);
    assert_true(worst <= 1e-5 * 4.0); /* 1e-5 of the mesh's extent */
    assert_int_equal(ra.distinct_weights, rb.distinct_weights);
    assert_int_equal(ra.fallback_vertices, rb.fallback_vertices);
    assert_int_equal(ra.subdivided_triangles, rb.subdivided_triangles);
    if (cases[i].quantum > 0 || cases[i].jitter == 0) assert_true(ra.distinct_weights < n / 2);
    else assert_int_equal(ra.distinct_weights, n);
    free(a);
    free(b);
    chain_free(&c);
  }
  tu_cl_ctx_switch("DF_COR_KERNEL", NULL);
}

/* Splitting: a triangle whose weights differ by D splits to depth
 * ceil(log2(D / epsilon)): 4^depth sub-triangles of the same total area. */
static void test_subdivision(void **state) {
  (void)state;
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const uint16_t joints[6] = {0, 1, 1, 0, 0, 1};
  const float weights[6] = {1, 0, 1, 0, 0.5f, 0.5f}; /* corner 1 is all joint 1 */
  const uint32_t tri[3] = {0, 1, 2};
  df_ref_skin_data d = {3, 2, NULL, joints, weights, pos, NULL, NULL};
  /* the largest edge difference is |(1,0) - (0,1)| = sqrt 2 */
  const double eps[] = {2.0, 1.0, 0.5, 0.2};
  const size_t expect[] = {1, 4, 16, 64};
  for (int i = 0; i < 4; ++i) {
    df_ref_cor_tris t;
    assert_int_equal(df_ref_cor_subdivide(&d, tri, 1, eps[i], DF_COR_MAX_DEPTH, 1000, &t), 0);
    assert_int_equal(t.count, expect[i]);
    double area = 0, mean0 = 0;
    for (size_t s = 0; s < t.count; ++s) {
      area += t.area[s];
      for (size_t k = t.offsets[s]; k < t.offsets[s + 1]; ++k)
        if (t.joints[k] == 0) mean0 += t.area[s] * t.weights[k];
    }
    assert_true(fabs(area - 0.5) < 1e-12);
    /* the area integral of joint 0's linear weight: 0.5 * (1 + 0 + 0.5) / 3 */
    assert_true(fabs(mean0 - 0.25) < 1e-12);
    df_ref_cor_tris_free(&t);
  }
  df_ref_cor_tris t;
  assert_int_equal(df_ref_cor_subdivide(&d, tri, 1, 0.2, DF_COR_MAX_DEPTH, 63, &t), -2);
}

/* Random centers, rigs and poses (rigid and scaled): the runtime kernel
 * against the reference, positions, normals and tangents. */
/* One comparison of the runtime kernel with the reference: n random
 * vertices of K influences over J joints, rigid or scaled (two-phase). */
static void runtime_case(size_t n, uint32_t K, uint32_t J, int scale, int unpaired) {
  tu_rig rig;
  tu_rig_random(&rig, n, K, J);
  float *centers = malloc(sizeof(float) * 3 * n), *mats = malloc(sizeof(float) * 12 * J);
  for (size_t i = 0; i < 3 * n; ++i) centers[i] = (float)tu_uniform(-1, 1);
  tu_random_pose(mats, J, scale);
  df_skin_desc d = tu_rig_desc(&rig, DF_SKIN_COR, 1, 1);
  d.centers = (df_view){centers, 12 * n, 0};
  float *out[2][3];
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  for (int b = 0; b < 2; ++b) {
    df_skin *s = NULL;
    assert_int_equal(df_skin_create(ctxs[b], &d, &s), DF_OK);
    for (int a = 0; a < 3; ++a) out[b][a] = tu_poisoned((a == 2 ? 4 : 3) * n);
    df_skin_output o = {{out[b][0], 12 * n, 0}, {out[b][1], 12 * n, 0}, {out[b][2], 16 * n, 0}};
    df_status st = df_skin_run(s, &(df_skin_input){DF_VIEW(mats, 12 * J)}, &o);
    if (st) print_error("run: %s\n", df_last_error(ctxs[b]));
    assert_int_equal(st, DF_OK);
    df_skin_info info;
    df_skin_get_info(s, &info);
    assert_int_equal(info.last_run_two_phase, scale);
    if (b == 0 && unpaired) assert_int_equal(info.dqs_pairs, 0); /* over 65536 pairs */
    if (b == 0 && !unpaired) assert_true(info.dqs_pairs > 0);
    df_skin_destroy(s);
  }
  /* vertices whose hemisphere is undecidable in float are not compared */
  const df_ref_skin_data rd = {n, K, NULL, rig.joints, rig.weights, rig.positions, NULL, NULL};
  double *q = malloc(sizeof(double) * 4 * J);
  df_ref_dqs_rotations(mats, J, q);
  double worst = 0, worst_unit = 0;
  size_t skipped = 0;
  for (size_t v = 0; v < n; ++v) {
    if (df_ref_dqs_margin(&rd, q, v) < DF_REF_DQS_SIGN_UNDEFINED) {
      ++skipped;
      continue;
    }
    for (int i = 0; i < 3; ++i) {
      worst = tu_max(worst, fabs((double)out[0][0][3 * v + i] - out[1][0][3 * v + i]));
      worst_unit = tu_max(worst_unit, fabs((double)out[0][1][3 * v + i] - out[1][1][3 * v + i]));
      worst_unit = tu_max(worst_unit, fabs((double)out[0][2][4 * v + i] - out[1][2][4 * v + i]));
    }
    assert_true(out[0][2][4 * v + 3] == out[1][2][4 * v + 3]);
  }
  if (skipped) printf("K=%u: %zu vertices with an undecidable hemisphere not compared\n", K, skipped);
  /* positions are O(10) here (random translations); 1e-5 relative */
  assert_true(worst <= 1e-4);
  assert_true(worst_unit <= 1e-4);
  free(q);
  for (int b = 0; b < 2; ++b)
    for (int a = 0; a < 3; ++a) free(out[b][a]);
  free(centers);
  free(mats);
  tu_rig_free(&rig);
}

static void test_runtime_kernel_vs_reference(void **state) {
  (void)state;
  const uint32_t Ks[] = {1, 2, 4, 8, 12};
  const size_t n = tu_small() ? 300 : 5000;
  for (size_t ki = 0; ki < sizeof Ks / sizeof Ks[0]; ++ki)
    for (int scale = 0; scale < 2; ++scale) runtime_case(n, Ks[ki], 20, scale, 0);
}

/* Over 65536 distinct (dominant, joint) pairs the kernel picks each
 * quaternion's hemisphere itself (kernels/skin_cor.cl, !PAIRED). */
static void test_runtime_unpaired_vs_reference(void **state) {
  (void)state;
  for (int scale = 0; scale < 2; ++scale) runtime_case(tu_small() ? 24000 : 60000, 4, 1000, scale, 1);
}

/* One influence per vertex: CoR is exactly LBS (the center's translation
 * cancels), whatever the centers, rigid or scaled. And check mode passes. */
static void test_one_bone_is_lbs(void **state) {
  (void)state;
  const size_t n = 2000;
  const uint32_t J = 8;
  df_context *check = tu_context(DF_BACKEND_OPENCL, DF_CONTEXT_CHECK);
  assert_non_null(check);
  df_context *ctxs[3] = {tu_cl_ctx, tu_ref_ctx, check};
  for (int scale = 0; scale < 2; ++scale)
    for (int b = 0; b < 3; ++b) {
      tu_rig rig;
      tu_rig_random(&rig, n, 1, J);
      float *centers = malloc(sizeof(float) * 3 * n), *mats = malloc(sizeof(float) * 12 * J);
      for (size_t i = 0; i < 3 * n; ++i) centers[i] = (float)tu_uniform(-3, 3);
      tu_random_pose(mats, J, scale);
      df_skin_desc d = tu_rig_desc(&rig, DF_SKIN_LBS, 1, 0);
      float *lbs = tu_poisoned(3 * n), *cor = tu_poisoned(3 * n), *nl = tu_poisoned(3 * n), *nc = tu_poisoned(3 * n);
      df_skin *s = NULL;
      assert_int_equal(df_skin_create(ctxs[b], &d, &s), DF_OK);
      df_skin_input in = {DF_VIEW(mats, 12 * J)};
      df_skin_output ol = {{lbs, 12 * n, 0}, {nl, 12 * n, 0}, {NULL, 0, 0}};
      assert_int_equal(df_skin_run(s, &in, &ol), DF_OK);
      df_skin_destroy(s);
      d.method = DF_SKIN_COR;
      d.centers = (df_view){centers, 12 * n, 0};
      assert_int_equal(df_skin_create(ctxs[b], &d, &s), DF_OK);
      df_skin_output oc = {{cor, 12 * n, 0}, {nc, 12 * n, 0}, {NULL, 0, 0}};
      df_status st = df_skin_run(s, &in, &oc);
      if (st) print_error("%s\n", df_last_error(ctxs[b]));
      assert_int_equal(st, DF_OK);
      double worst = 0, worst_n = 0;
      for (size_t i = 0; i < 3 * n; ++i) worst = tu_max(worst, fabs((double)lbs[i] - cor[i]));
      /* a rotation's normal is R n under both; with scale LBS's is A^-T n, CoR's R S^-T n: the same */
      for (size_t i = 0; i < 3 * n; ++i) worst_n = tu_max(worst_n, fabs((double)nl[i] - nc[i]));
      assert_true(worst <= 1e-4); /* float: centers of size 3 moved through matrices of size ~10 */
      assert_true(worst_n <= 1e-4);
      /* the centers' own precompute gives the vertices themselves (no joint pair) */
      df_cor_report rep;
      df_cor_desc cd = {0, {NULL, 0, 0}, 0, 0};
      float *own = tu_poisoned(3 * n);
      assert_int_equal(df_skin_cor_centers(s, &cd, own, &rep), DF_OK);
      assert_int_equal(rep.fallback_vertices, n);
      assert_memory_equal(own, rig.positions, 12 * n);
      free(own);
      df_skin_destroy(s);
      free(lbs), free(cor), free(nl), free(nc), free(centers), free(mats);
      tu_rig_free(&rig);
    }
  df_context_destroy(check);
}

/* Distance from x to the segment a-b. */
static double segment_distance(const double x[3], const double a[3], const double b[3]) {
  double ab[3], ax[3], l2 = 0, t = 0, d2 = 0;
  for (int i = 0; i < 3; ++i) ab[i] = b[i] - a[i], ax[i] = x[i] - a[i], l2 += ab[i] * ab[i], t += ab[i] * ax[i];
  t = l2 > 0 ? fmin(1, fmax(0, t / l2)) : 0;
  for (int i = 0; i < 3; ++i) d2 += (ax[i] - t * ab[i]) * (ax[i] - t * ab[i]);
  return sqrt(d2);
}

/* Skins the demo-like two-bone cylinder with `m` (centers computed when CoR). */
static void pose_cylinder(df_context *ctx, const df_cylinder *c, df_skin_method m, const float *mats, float *out) {
  size_t n = c->vertex_count;
  df_skin_desc d = {.vertex_count = n,
                    .influences = 2,
                    .joint_count = 2,
                    .positions = {c->positions, n * 12, 0},
                    .joints = {c->joints, n * 4, 0},
                    .weights = {c->weights, n * 8, 0},
                    .method = DF_SKIN_LBS};
  df_skin *s = NULL;
  assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
  if (m == DF_SKIN_COR) {
    df_cor_desc cd = {c->triangle_count, {c->triangles, c->triangle_count * 12, 0}, 0, 0};
    assert_int_equal(df_skin_cor_centers(s, &cd, NULL, NULL), DF_OK);
  }
  assert_int_equal(df_skin_set_method(s, m), DF_OK);
  df_skin_output o = {{out, n * 12, 0}, {NULL, 0, 0}, {NULL, 0, 0}};
  assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, 24)}, &o), DF_OK);
  df_skin_destroy(s);
}

/* Candy wrapper: the 180-degree twist collapses LBS's middle ring; CoR
 * keeps its radius like DQS (the centers sit on the twist axis). */
static void test_candy_wrapper(void **state) {
  (void)state;
  const uint32_t rings = 41, segments = 32;
  df_cylinder c;
  assert_int_equal(df_cylinder_create(rings, segments, 0.5f, 4.0f, 2, 0.25f, &c), DF_OK);
  float mats[24] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  const float axis[3] = {0, 1, 0};
  df_affine_rotation(mats + 12, axis, (float)M_PI, c.bone_origins + 3);
  float *p = malloc(c.vertex_count * 12);
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  for (int b = 0; b < 2; ++b) {
    pose_cylinder(ctxs[b], &c, DF_SKIN_COR, mats, p);
    double rmin = INFINITY, rmax = 0;
    for (uint32_t k = 0; k < segments; ++k) {
      const float *q = p + 3 * (20 * segments + k);
      double r = sqrt((double)q[0] * q[0] + (double)q[2] * q[2]);
      rmin = fmin(rmin, r), rmax = fmax(rmax, r);
    }
    printf("%s: CoR middle ring radius %.5f..%.5f (rest 0.5)\n", b ? "reference" : "OpenCL", rmin, rmax);
    assert_true(fabs(rmin - 0.5) <= 0.01 * 0.5 && fabs(rmax - 0.5) <= 0.01 * 0.5);
  }
  free(p);
  df_cylinder_free(&c);
}

/* The demo's bend (90 degrees about z at the joint): volume change under
 * LBS (loses), DQS (bulges) and CoR; CoR's is the smallest in size and
 * does not exceed DQS's. Also the middle ring's outer side: DQS pushes it
 * out past the rest radius (the bulge), CoR less. */
static void test_bend_volume(void **state) {
  (void)state;
  const uint32_t rings = 65, segments = 48;
  df_cylinder c;
  assert_int_equal(df_cylinder_create(rings, segments, 0.25f, 2.0f, 2, 0.25f, &c), DF_OK);
  float mats[24] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  const float axis[3] = {0, 0, 1};
  df_affine_rotation(mats + 12, axis, (float)(M_PI / 2), c.bone_origins + 3);
  float *p = malloc(c.vertex_count * 12);
  double rest = df_cylinder_volume(&c, c.positions), change[3];
  const df_skin_method ms[3] = {DF_SKIN_LBS, DF_SKIN_DQS, DF_SKIN_COR};
  const char *names[3] = {"LBS", "DQS", "CoR"};
  /* the posed bones: (0,0,0)-(0,1,0) and the joint to the rotated tip */
  const double j[3] = {c.bone_origins[3], c.bone_origins[4], c.bone_origins[5]};
  double tip[3];
  for (int i = 0; i < 3; ++i) tip[i] = mats[12 + 4 * i] * 0 + mats[12 + 4 * i + 1] * 2.0 + mats[12 + 4 * i + 2] * 0 + mats[12 + 4 * i + 3];
  double bulge[3];
  for (int m = 0; m < 3; ++m) {
    pose_cylinder(tu_cl_ctx, &c, ms[m], mats, p);
    change[m] = df_cylinder_volume(&c, p) / rest - 1.0;
    /* how far the skin leaves the bent bones: the rest radius is 0.25 */
    double far = 0;
    for (size_t v = 0; v < c.vertex_count; ++v) {
      const double x[3] = {p[3 * v], p[3 * v + 1], p[3 * v + 2]}, o[3] = {0, 0, 0};
      far = fmax(far, fmin(segment_distance(x, o, j), segment_distance(x, j, tip)));
    }
    bulge[m] = far / 0.25 - 1.0;
    printf("90-degree bend: %s volume change %+.3f%%, farthest vertex from the bones %+.2f%% of the radius\n", names[m],
           100 * change[m], 100 * bulge[m]);
  }
  assert_true(change[0] < 0);                   /* LBS loses volume at the elbow */
  assert_true(fabs(change[2]) < fabs(change[0])); /* CoR keeps more of it */
  assert_true(change[2] <= change[1]);          /* and does not bulge more than DQS */
  assert_true(bulge[2] < bulge[1]);             /* DQS's joint bulge: CoR's skin stays nearer the bones */
  free(p);
  df_cylinder_free(&c);
}

/* A rig symmetric about the joint plane y = 2 (bone labels swapped) and
 * about the axis: the centers mirror and lie on the axis. */
static void test_symmetric_centers(void **state) {
  (void)state;
  const uint32_t rings = 41, segments = 24;
  df_cylinder c;
  assert_int_equal(df_cylinder_create(rings, segments, 0.5f, 4.0f, 2, 0.25f, &c), DF_OK);
  size_t n = c.vertex_count;
  chain ch = {c, 2, 2, c.joints, c.weights};
  float *ctr = tu_poisoned(3 * n);
  df_cor_report rep;
  centers_on(tu_cl_ctx, &ch, 0, 0, ctr, &rep);
  double worst_mirror = 0, worst_axis = 0;
  size_t blended = 0;
  for (uint32_t r = 0; r < rings; ++r)
    for (uint32_t k = 0; k < segments; ++k) {
      size_t v = (size_t)r * segments + k, w = (size_t)(rings - 1 - r) * segments + k;
      if (c.weights[2 * v + 1] == 0) continue; /* one bone: the vertex itself */
      ++blended;
      worst_mirror = tu_max(worst_mirror, fabs((ctr[3 * v + 1] - 2.0) + (ctr[3 * w + 1] - 2.0)));
      worst_axis = tu_max(worst_axis, hypot(ctr[3 * v], ctr[3 * v + 2]));
    }
  printf("%zu blended vertices: mirror error %.2e, distance from the axis %.2e\n", blended, worst_mirror, worst_axis);
  assert_true(blended > 0);
  assert_true(worst_mirror <= 1e-4);
  assert_true(worst_axis <= 1e-4);
  free(ctr);
  df_cylinder_free(&c);
}

/* glTF: the centers appear at the first CoR pose, from the unmorphed rest;
 * given back to a fresh instance they give the same pose without being
 * computed; bad draws and values are refused. */
static void test_gltf_centers(void **state) {
  (void)state;
  df_cylinder c;
  assert_int_equal(df_cylinder_create(21, 12, 0.25f, 2.0f, 2, 0.25f, &c), DF_OK);
  char path[] = "/tmp/libdeform-cor-XXXXXX.glb";
  int fd = mkstemps(path, 4);
  assert_true(fd >= 0);
  close(fd);
  const df_cylinder_gltf_options go = {5, 1.0f, 1.0f, 1};
  assert_int_equal(df_cylinder_write_gltf(tu_ref_ctx, &c, &go, path), DF_OK);
  df_gltf *a = NULL, *b = NULL;
  assert_int_equal(df_gltf_read(tu_cl_ctx, path, &a), DF_OK);
  assert_int_equal(df_gltf_read(tu_cl_ctx, path, &b), DF_OK);
  const float *ca = NULL;
  assert_int_equal(df_gltf_cor_centers(a, 0, &ca), DF_OK);
  assert_null(ca);
  assert_int_equal(df_gltf_animate(a, 0, 0.5), DF_OK);
  assert_int_equal(df_gltf_pose(a, DF_SKIN_COR), DF_OK);
  assert_int_equal(df_gltf_cor_centers(a, 0, &ca), DF_OK);
  assert_non_null(ca);
  /* the same as the skin API's on the unmorphed rest */
  size_t n = c.vertex_count;
  chain ch = {c, 2, 2, c.joints, c.weights};
  float *direct = tu_poisoned(3 * n);
  centers_on(tu_cl_ctx, &ch, 0, 0, direct, NULL);
  double e = 0;
  for (size_t i = 0; i < 3 * n; ++i) e = tu_max(e, fabs((double)ca[i] - direct[i]));
  assert_true(e <= 1e-6);
  assert_int_equal(df_gltf_set_cor_centers(b, 0, ca), DF_OK);
  assert_int_equal(df_gltf_animate(b, 0, 0.5), DF_OK);
  assert_int_equal(df_gltf_pose(b, DF_SKIN_COR), DF_OK);
  df_gltf_draw da, db;
  assert_int_equal(df_gltf_get_draw(a, 0, &da), DF_OK);
  assert_int_equal(df_gltf_get_draw(b, 0, &db), DF_OK);
  assert_memory_equal(da.positions, db.positions, 12 * n);
  /* hostile: no such draw, a NaN */
  assert_int_equal(df_gltf_set_cor_centers(b, 7, ca), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_gltf_cor_centers(b, 7, &ca), DF_ERR_INVALID_ARGUMENT);
  direct[4] = NAN;
  assert_int_equal(df_gltf_set_cor_centers(b, 0, direct), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(tu_cl_ctx), "vertex 1"));
  free(direct);
  df_gltf_destroy(a);
  df_gltf_destroy(b);
  unlink(path);
  df_cylinder_free(&c);
}

static void test_bad_input(void **state) {
  (void)state;
  chain c;
  chain_make(&c, 10, 8, 3, 2, 0.7, 0, 0);
  size_t n = c.cyl.vertex_count;
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  for (int b = 0; b < 2; ++b) {
    df_context *ctx = ctxs[b];
    df_skin_desc d = chain_desc(&c, DF_SKIN_COR);
    df_skin *s = NULL;
    assert_int_equal(df_skin_create(ctx, &d, &s), DF_ERR_INVALID_ARGUMENT); /* no centers */
    assert_non_null(strstr(df_last_error(ctx), "desc.centers"));
    float *bad = malloc(12 * n);
    memcpy(bad, c.cyl.positions, 12 * n);
    bad[3 * 5 + 1] = NAN;
    d.centers = (df_view){bad, 12 * n, 0};
    assert_int_equal(df_skin_create(ctx, &d, &s), DF_ERR_NON_FINITE);
    assert_non_null(strstr(df_last_error(ctx), "vertex 5"));
    d.centers = (df_view){bad, 12 * n - 4, 0};
    assert_int_equal(df_skin_create(ctx, &d, &s), DF_ERR_BUFFER_TOO_SMALL);
    free(bad);
    d = chain_desc(&c, DF_SKIN_LBS);
    assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
    assert_int_equal(df_skin_set_method(s, DF_SKIN_COR), DF_ERR_INVALID_ARGUMENT);
    assert_int_equal(df_skin_cor_centers(s, NULL, NULL, NULL), DF_ERR_INVALID_ARGUMENT);
    df_cor_desc cd = chain_cor(&c, -1, 0);
    assert_int_equal(df_skin_cor_centers(s, &cd, NULL, NULL), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "desc.sigma"));
    cd = chain_cor(&c, 0, NAN);
    assert_int_equal(df_skin_cor_centers(s, &cd, NULL, NULL), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "desc.epsilon"));
    uint32_t *tris = malloc(c.cyl.triangle_count * 12);
    memcpy(tris, c.cyl.triangles, c.cyl.triangle_count * 12);
    tris[3 * 7 + 2] = (uint32_t)n;
    cd = chain_cor(&c, 0, 0);
    cd.triangles.data = tris;
    assert_int_equal(df_skin_cor_centers(s, &cd, NULL, NULL), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "desc.triangles[7][2]"));
    free(tris);
    cd = chain_cor(&c, 0, 0);
    cd.triangles.size -= 1;
    assert_int_equal(df_skin_cor_centers(s, &cd, NULL, NULL), DF_ERR_BUFFER_TOO_SMALL);
    /* an epsilon that would split past the limit is refused before allocating */
    cd = chain_cor(&c, 0, 1e-9);
    assert_int_equal(df_skin_cor_centers(s, &cd, NULL, NULL), DF_ERR_LIMIT);
    assert_non_null(strstr(df_last_error(ctx), "epsilon"));
    /* failures left the skin without centers */
    assert_int_equal(df_skin_set_method(s, DF_SKIN_COR), DF_ERR_INVALID_ARGUMENT);
    cd = chain_cor(&c, 0, 0);
    assert_int_equal(df_skin_cor_centers(s, &cd, NULL, NULL), DF_OK);
    assert_int_equal(df_skin_set_method(s, DF_SKIN_COR), DF_OK);
    df_skin_destroy(s);
  }
  chain_free(&c);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_centers_kernel_vs_reference),
      cmocka_unit_test(test_subdivision),
      cmocka_unit_test(test_runtime_kernel_vs_reference), cmocka_unit_test(test_runtime_unpaired_vs_reference),
      cmocka_unit_test(test_one_bone_is_lbs),
      cmocka_unit_test(test_candy_wrapper),
      cmocka_unit_test(test_bend_volume),
      cmocka_unit_test(test_symmetric_centers),
      cmocka_unit_test(test_gltf_centers),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("cor", tests, tu_setup_both, tu_teardown_both);
}
