/* Two threads, two contexts: each skins the same rig, poses the same glTF
 * and reads and writes meshes at the same time, and must get exactly what
 * one thread alone gets (the library keeps no global state outside
 * OpenMesh's, which host/io/ serialises). Run under ThreadSanitizer by
 * `make test` (build/tsan), where a data race fails it; here it checks the
 * results. */
#include "test_util.h"
#include "support/fixtures.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

enum { ROUNDS = 6, VERTICES = 777, JOINTS = 9 };

static char dir[256];
static tu_rig rig;
static float mats[12 * JOINTS];

typedef struct job {
  df_backend backend;
  int id;
  float skinned[3 * VERTICES];
  size_t gltf_vertices, mesh_vertices;
  float posed_first[3];
  char error[512];
} job;

static void fail_job(job *j, const char *what, df_context *ctx) {
  if (!j->error[0]) snprintf(j->error, sizeof j->error, "thread %d: %s: %s", j->id, what, df_last_error(ctx));
}

static void *work(void *arg) {
  job *j = arg;
  df_context_options o = {.backend = j->backend, .flags = DF_CONTEXT_QUIET};
  df_context *ctx;
  if (df_context_create(&o, &ctx)) {
    snprintf(j->error, sizeof j->error, "thread %d: context: %s", j->id, df_last_error(NULL));
    return NULL;
  }
  char gltf[300], mesh_out[300];
  snprintf(gltf, sizeof gltf, "%s/rig.glb", dir);
  snprintf(mesh_out, sizeof mesh_out, "%s/out%d.ply", dir, j->id);
  for (int r = 0; r < ROUNDS && !j->error[0]; ++r) {
    df_skin_desc d = tu_rig_desc(&rig, DF_SKIN_DQS, 0, 0);
    df_skin *s;
    if (df_skin_create(ctx, &d, &s)) {
      fail_job(j, "skin create", ctx);
      break;
    }
    df_skin_output out = {.positions = {j->skinned, sizeof j->skinned, 0}};
    if (df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &out)) fail_job(j, "skin run", ctx);
    df_skin_destroy(s);
    df_gltf *g;
    if (df_gltf_read(ctx, gltf, &g)) {
      fail_job(j, "gltf read", ctx);
      break;
    }
    df_gltf_draw dr;
    if (df_gltf_animate(g, 0, 0.7) || df_gltf_pose(g, DF_SKIN_LBS) || df_gltf_get_draw(g, 0, &dr)) {
      fail_job(j, "gltf pose", ctx);
    } else {
      j->gltf_vertices = dr.vertex_count;
      memcpy(j->posed_first, dr.positions, sizeof j->posed_first);
      df_mesh m = {0};
      if (df_gltf_posed_mesh(g, &m) || df_mesh_write(ctx, mesh_out, &m, DF_MESH_BINARY)) fail_job(j, "mesh write", ctx);
      df_mesh_free(&m);
      df_mesh back;
      if (df_mesh_read(ctx, mesh_out, 0, &back, NULL)) fail_job(j, "mesh read", ctx);
      else j->mesh_vertices = back.vertex_count, df_mesh_free(&back);
    }
    df_gltf_destroy(g);
  }
  df_context_destroy(ctx);
  return NULL;
}

static void run_pair(df_backend backend) {
  static job alone, pair[2];
  memset(&alone, 0, sizeof alone);
  alone.backend = backend, alone.id = 9;
  work(&alone);
  if (alone.error[0]) fail_msg("%s", alone.error);
  pthread_t t[2];
  for (int k = 0; k < 2; ++k) {
    memset(&pair[k], 0, sizeof pair[k]);
    pair[k].backend = backend, pair[k].id = k;
    assert_int_equal(pthread_create(&t[k], NULL, work, &pair[k]), 0);
  }
  for (int k = 0; k < 2; ++k) pthread_join(t[k], NULL);
  for (int k = 0; k < 2; ++k) {
    if (pair[k].error[0]) fail_msg("%s", pair[k].error);
    assert_memory_equal(pair[k].skinned, alone.skinned, sizeof alone.skinned);
    assert_int_equal(pair[k].gltf_vertices, alone.gltf_vertices);
    assert_int_equal(pair[k].mesh_vertices, alone.mesh_vertices);
    assert_memory_equal(pair[k].posed_first, alone.posed_first, sizeof alone.posed_first);
  }
}

static void test_reference_contexts(void **state) {
  (void)state;
  run_pair(DF_BACKEND_REFERENCE);
}

static void test_opencl_contexts(void **state) {
  (void)state;
  run_pair(DF_BACKEND_OPENCL);
}

static int setup(void **state) {
  (void)state;
  tu_seed_init();
  snprintf(dir, sizeof dir, "/tmp/libdeform-threads-XXXXXX");
  if (!mkdtemp(dir)) return -1;
  tu_rig_random(&rig, VERTICES, 4, JOINTS);
  tu_random_pose(mats, JOINTS, 0);
  df_context *ctx = tu_context(DF_BACKEND_REFERENCE, DF_CONTEXT_QUIET);
  df_cylinder c;
  char p[300];
  snprintf(p, sizeof p, "%s/rig.glb", dir);
  int bad = !ctx || df_cylinder_create(8, 12, 0.5f, 4.0f, 2, 0.25f, &c) != DF_OK;
  df_cylinder_gltf_options go = {9, 2.0f, 0.8f, 1};
  if (!bad) bad = df_cylinder_write_gltf(ctx, &c, &go, p) != DF_OK, df_cylinder_free(&c);
  df_context_destroy(ctx);
  return bad ? -1 : 0;
}

static int teardown(void **state) {
  (void)state;
  char p[300];
  const char *names[] = {"rig.glb", "out0.ply", "out1.ply", "out9.ply"};
  for (int k = 0; k < 4; ++k) snprintf(p, sizeof p, "%s/%s", dir, names[k]), unlink(p);
  rmdir(dir);
  tu_rig_free(&rig);
  return 0;
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_reference_contexts),
      cmocka_unit_test(test_opencl_contexts),
  };
  return TU_RUN_GROUP("threads", tests, setup, teardown);
}
