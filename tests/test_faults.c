/* Device faults (issue 16; docs/reliability.md, "Device faults"): cl/'s
 * injection switch fails the N-th program build, buffer creation, enqueue
 * or read, and every method family must then return DF_ERR_OPENCL or
 * DF_ERR_KERNEL_BUILD with a message naming the OpenCL error, without
 * crashing or leaking (the sanitize build runs this under LeakSanitizer).
 * Each family runs once clean to count its calls of each kind, then with
 * the fault at the first, second, middle and last of them, each in a
 * fresh context (so programs are built again). */
#include "test_util.h"
#include "dfcl.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* One family: create what it needs on ctx, run it, free everything; the
 * first failing status. */
typedef df_status (*family_fn)(df_context *ctx);

static df_status skin_family(df_context *ctx, df_skin_method method) {
  tu_rig rig;
  tu_rig_random(&rig, 300, 4, 6);
  df_skin_desc d = tu_rig_desc(&rig, method, 1, 0);
  df_skin *s = NULL;
  float mats[6 * 12], *p = malloc(12 * rig.n), *n = malloc(12 * rig.n);
  tu_random_pose(mats, 6, method == DF_SKIN_DQS);
  df_status st = df_skin_create(ctx, &d, &s);
  for (int frame = 0; frame < 2 && !st; ++frame) {
    const df_skin_output out = {DF_VIEW_MUT(p, 3 * rig.n), DF_VIEW_MUT(n, 3 * rig.n), {0}};
    st = df_skin_run(s, &(df_skin_input){DF_VIEW(mats, 12 * 6)}, &out);
  }
  df_skin_destroy(s);
  free(p), free(n);
  tu_rig_free(&rig);
  return st;
}
static df_status lbs_family(df_context *ctx) { return skin_family(ctx, DF_SKIN_LBS); }
static df_status dqs_family(df_context *ctx) { return skin_family(ctx, DF_SKIN_DQS); }

static df_status blendshape_family(df_context *ctx) {
  enum { N = 40 };
  float base[3 * N], nrm[3 * N], d0[3 * N], sp[6], out[3 * N], on[3 * N];
  const uint32_t idx[2] = {3, 17};
  for (int i = 0; i < 3 * N; ++i) base[i] = (float)i, nrm[i] = i % 3 == 2, d0[i] = 0.1f * (float)(i % 7);
  for (int i = 0; i < 6; ++i) sp[i] = 0.5f;
  const df_blendshape_target tg[2] = {{.positions = d0}, {.sparse_count = 2, .indices = idx, .sparse_positions = sp}};
  const df_blendshapes_desc desc = {N, 2, base, nrm, tg};
  df_blendshapes *b = NULL;
  const float w[2] = {0.5f, 1};
  df_status st = df_blendshapes_create(ctx, &desc, &b);
  if (!st)
    st = df_blendshapes_run(b, &(df_blendshapes_input){DF_VIEW(w, 2)},
                            &(df_blendshapes_output){DF_VIEW_MUT(out, 3 * N), DF_VIEW_MUT(on, 3 * N)});
  df_blendshapes_destroy(b);
  return st;
}

static df_status mls_family(df_context *ctx) {
  tu_rig rig;
  tu_rig_random(&rig, 200, 2, 4);
  float *params = malloc(sizeof(float) * 4 * 2 * rig.n), mats[4 * 12], *out = malloc(12 * rig.n);
  df_status st = df_mls_from_lbs(DF_MLS_ANIMATION_SPACE, rig.n, 2, rig.positions, rig.weights, params);
  df_mls *m = NULL;
  const df_mls_desc d = {DF_MLS_ANIMATION_SPACE, rig.n, 2, 4, rig.joints, params, rig.positions};
  tu_random_pose(mats, 4, 0);
  if (!st) st = df_mls_create(ctx, &d, &m);
  if (!st)
    st = df_mls_run(m, &(df_mls_input){DF_VIEW(mats, 48)}, &(df_mls_output){DF_VIEW_MUT(out, 3 * rig.n)});
  df_mls_destroy(m);
  free(params), free(out);
  tu_rig_free(&rig);
  return st;
}

static df_status rig_family(df_context *ctx) {
  enum { T = 3, B = 9, J = 5 };
  tu_rig rig;
  tu_rig_random(&rig, 150, 3, J);
  float *targets = malloc(sizeof(float) * T * 3 * rig.n), w[B * T], mats[B * J * 12];
  float *p = malloc(sizeof(float) * B * 3 * rig.n), *n = malloc(sizeof(float) * B * 3 * rig.n);
  for (size_t i = 0; i < T * 3 * rig.n; ++i) targets[i] = (float)tu_uniform(-0.1, 0.1);
  for (int i = 0; i < B * T; ++i) w[i] = (float)tu_uniform(0, 1);
  for (int b = 0; b < B; ++b) tu_random_pose(mats + b * J * 12, J, 0);
  const df_rig_desc d = {tu_rig_desc(&rig, DF_SKIN_LBS, 1, 0), T, targets, NULL};
  df_rig *r = NULL;
  df_status st = df_rig_create(ctx, &d, &r);
  const df_rig_input in = {B, DF_VIEW(w, B * T), DF_VIEW(mats, B * J * 12)};
  const df_rig_output out = {DF_VIEW_MUT(p, B * 3 * rig.n), DF_VIEW_MUT(n, B * 3 * rig.n)};
  if (!st) st = df_rig_run(r, &in, &out);
  if (!st) st = df_rig_run_unfused(r, &in, &out, DF_SKIN_DQS);
  df_rig_destroy(r);
  free(targets), free(p), free(n);
  tu_rig_free(&rig);
  return st;
}

static df_status rbf_family(df_context *ctx) {
  enum { K = 12, Q = 30 };
  float c[K * 3], v[K], q[Q * 3], out[Q];
  for (int i = 0; i < K * 3; ++i) c[i] = (float)tu_uniform(-1, 1);
  for (int i = 0; i < K; ++i) v[i] = (float)tu_uniform(-1, 1);
  for (int i = 0; i < Q * 3; ++i) q[i] = (float)tu_uniform(-1, 1);
  df_rbf_desc d = {.dim = 3, .outputs = 1, .center_count = K, .centers = c, .values = v,
                   .kernel = DF_RBF_POLYHARMONIC, .power = 3, .tail = DF_RBF_TAIL_LINEAR};
  df_rbf *r = NULL;
  df_status st = df_rbf_fit(ctx, &d, &r);
  if (!st) st = df_rbf_run(r, &(df_rbf_input){Q, DF_VIEW(q, Q * 3)}, &(df_rbf_output){DF_VIEW_MUT(out, Q)});
  df_rbf_destroy(r);
  return st;
}

/* The tube's bottom and top rings as handles, the top moved. */
static size_t tube_handles(uint32_t rings, uint32_t segs, const df_mesh *m, uint32_t *h, float *t) {
  size_t hc = 0;
  for (uint32_t k = 0; k < segs; ++k) h[hc++] = k, h[hc++] = (rings - 1) * segs + k;
  for (size_t i = 0; i < hc; ++i)
    for (int c = 0; c < 3; ++c)
      t[3 * i + c] = m->positions[3 * (size_t)h[i] + c] + (h[i] >= segs && c == 0 ? 0.2f : 0.0f);
  return hc;
}

/* ARAP (3 iterations) or rotation-invariant Laplacian editing on a tube. */
static df_status edit_family(df_context *ctx, int arap) {
  enum { R = 6, S = 8 };
  df_mesh m = tu_tube(R, S);
  uint32_t h[2 * S];
  float t[6 * S], *out = malloc(12 * m.vertex_count);
  size_t hc = tube_handles(R, S, &m, h, t);
  const df_view targets = DF_VIEW(t, 3 * hc);
  const df_view_mut positions = DF_VIEW_MUT(out, 3 * m.vertex_count);
  df_status st;
  if (arap) {
    df_arap_desc d = {.mesh = &m, .handles = h, .handle_count = hc};
    d.options.iterations = 3;
    df_arap *a = NULL;
    st = df_arap_create(ctx, &d, &a);
    if (!st) st = df_arap_run(a, &(df_arap_input){targets}, &(df_arap_output){positions, NULL});
    df_arap_destroy(a);
  } else {
    df_lapedit_desc d = {.mesh = &m, .handles = h, .handle_count = hc};
    d.options.mode = DF_LAPEDIT_ROTATION_INVARIANT;
    df_lapedit *e = NULL;
    st = df_lapedit_create(ctx, &d, &e);
    if (!st) st = df_lapedit_run(e, &(df_lapedit_input){targets}, &(df_lapedit_output){positions, NULL});
    df_lapedit_destroy(e);
  }
  free(out);
  df_mesh_free(&m);
  return st;
}
static df_status arap_family(df_context *ctx) { return edit_family(ctx, 1); }
static df_status lapedit_family(df_context *ctx) { return edit_family(ctx, 0); }

static df_status interp_family(df_context *ctx) {
  df_tetmesh a = {0};
  df_status st = df_tetmesh_box(2, 2, 1, 1.0f, &a);
  float *b = malloc(12 * (a.vertex_count ? a.vertex_count : 1)), *x = malloc(12 * (a.vertex_count ? a.vertex_count : 1));
  for (size_t i = 0; i < a.vertex_count; ++i) /* a quarter turn about z */
    b[3 * i] = -a.positions[3 * i + 1], b[3 * i + 1] = a.positions[3 * i], b[3 * i + 2] = a.positions[3 * i + 2];
  df_interp *ip = NULL;
  if (!st) st = df_interp_create(ctx, &(df_interp_desc){.tets = &a, .target = b}, &ip);
  if (!st)
    st = df_interp_run(ip, &(df_interp_input){0.5}, &(df_interp_output){DF_VIEW_MUT(x, 3 * a.vertex_count), NULL});
  df_interp_destroy(ip);
  free(b), free(x);
  df_tetmesh_free(&a);
  return st;
}

static df_status body_family(df_context *ctx) {
  df_body *b = NULL;
  df_body_synthetic_options o = {.rings = 3, .segments = 4, .shape_count = 2};
  df_status st = df_body_synthetic(ctx, &o, &b);
  df_body_info info = {0};
  if (!st) st = df_body_get_info(b, &info);
  float *p = malloc(12 * 2 * (info.vertex_count + 1)), pose[2 * 24 * 3];
  for (int i = 0; i < 2 * 24 * 3; ++i) pose[i] = (float)tu_uniform(-0.3, 0.3);
  for (int method = 0; method < 2 && !st; ++method) {
    const df_body_input in = {2, {0}, DF_VIEW(pose, 2 * 3 * info.joint_count), {0}, (df_skin_method)method};
    st = df_body_run(b, &in, &(df_body_output){DF_VIEW_MUT(p, 2 * 3 * info.vertex_count), {0}});
  }
  df_body_destroy(b);
  free(p);
  return st;
}

static df_status face_family(df_context *ctx) {
  df_face *f = NULL;
  df_status st = df_face_synthetic(ctx, &(df_face_synthetic_options){8, 2}, &f, NULL);
  df_face_info info = {0};
  if (!st) st = df_face_get_info(f, &info);
  float *y = malloc(12 * (info.vertex_count + 1)), beta[2] = {0.5f, -0.25f}, theta[DF_ARKIT_COUNT] = {0}, fb[2],
        ft[DF_ARKIT_COUNT];
  theta[17] = 1;
  if (!st)
    st = df_face_run(f, &(df_face_input){DF_VIEW(beta, 2), DF_VIEW(theta, DF_ARKIT_COUNT)},
                     &(df_face_output){DF_VIEW_MUT(y, 3 * info.vertex_count)});
  if (!st) st = df_face_fit(f, y, NULL, fb, ft, NULL);
  df_face_destroy(f);
  free(y);
  return st;
}

static const struct {
  const char *name;
  family_fn run;
} families[] = {{"skin LBS", lbs_family},      {"skin DQS", dqs_family},     {"blendshapes", blendshape_family},
                {"multilinear", mls_family},   {"rig", rig_family},          {"rbf", rbf_family},
                {"arap", arap_family},         {"laplacian", lapedit_family}, {"interpolation", interp_family},
                {"body", body_family},         {"face", face_family}};

static const char *const kind_names[DFCL_FAULT_KINDS] = {"build", "alloc", "enqueue", "read"};

static void test_faults(void **state) {
  (void)state;
  size_t cases = 0;
  for (size_t f = 0; f < sizeof families / sizeof families[0]; ++f)
    for (int k = 0; k < DFCL_FAULT_KINDS; ++k) {
      df_context *ctx = tu_context(DF_BACKEND_OPENCL, 0);
      dfcl_fault_set((dfcl_fault)k, 0);
      df_status st = families[f].run(ctx);
      if (st) fail_msg("%s without a fault: %s", families[f].name, df_last_error(ctx));
      const long calls = dfcl_fault_seen((dfcl_fault)k);
      df_context_destroy(ctx);
      if (calls == 0) continue; /* e.g. a family that reads nothing back by this kind */
      const long at[4] = {1, 2, (calls + 1) / 2, calls};
      for (int a = 0; a < 4; ++a) {
        if (at[a] > calls || (a > 0 && at[a] <= at[a - 1])) continue;
        ctx = tu_context(DF_BACKEND_OPENCL, 0);
        dfcl_fault_set((dfcl_fault)k, at[a]);
        st = families[f].run(ctx);
        const int fired = dfcl_fault_fired();
        const char *msg = df_last_error(ctx);
        dfcl_fault_set((dfcl_fault)k, 0);
        if (!fired) fail_msg("%s: %s fault %ld of %ld did not fire", families[f].name, kind_names[k], at[a], calls);
        if (st != DF_ERR_OPENCL && st != DF_ERR_KERNEL_BUILD)
          fail_msg("%s: %s fault %ld of %ld gave %s (%s)", families[f].name, kind_names[k], at[a], calls,
                   df_status_string(st), msg);
        if (!strstr(msg, "CL_")) fail_msg("%s: %s fault %ld: message '%s' names no OpenCL error", families[f].name,
                                          kind_names[k], at[a], msg);
        df_context_destroy(ctx);
        ++cases;
      }
    }
  printf("%zu injected faults, each refused with DF_ERR_OPENCL / DF_ERR_KERNEL_BUILD and a message\n", cases);
  assert_true(cases > 40);
}

int main(void) {
  tu_seed_init();
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_faults)};
  return TU_RUN_GROUP("faults", tests, NULL, NULL);
}
