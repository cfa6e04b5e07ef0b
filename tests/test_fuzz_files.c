/* The handles, .tet, .dfbody, lattice, cage, point-table, skeleton, MEDIT and bake-manifest fuzzers' harnesses, compiled into the
 * normal build so they cannot rot: each replays its seeds and every input
 * it once crashed or hung on (tests/fuzz/regressions/NAME/, when present),
 * and the seeds must parse (the harness is not vacuous). The .tet and
 * .dfbody seeds are the files make_seeds writes; they are made here the
 * same way. Run from the repository root. */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define LLVMFuzzerTestOneInput fuzz_handles_one
#include "fuzz/fuzz_handles.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_tet_one
#include "fuzz/fuzz_tet.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_body_one
#include "fuzz/fuzz_body.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_lattice_one
#include "fuzz/fuzz_lattice.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_cage_one
#include "fuzz/fuzz_cage.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_points_one
#include "fuzz/fuzz_points.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_skeleton_one
#include "fuzz/fuzz_skeleton.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_medit_one
#include "fuzz/fuzz_medit.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_manifest_one
#include "fuzz/fuzz_manifest.c"
#undef LLVMFuzzerTestOneInput
#define main make_seeds_main
#include "fuzz/make_seeds.c"
#undef main

static char seeds[256];

static void test_handles(void **state) {
  (void)state;
  assert_true(tu_replay_dir("tests/fuzz/corpus_handles", fuzz_handles_one) >= 2);
  tu_replay_dir("tests/fuzz/regressions/handles", fuzz_handles_one);
  /* the seeds parse against the harness's 100-vertex mesh */
  float pos[300] = {0};
  df_mesh m = {100, 0, pos, NULL, NULL, NULL};
  const char *names[] = {"rotate.txt", "mixed.txt"};
  for (int k = 0; k < 2; ++k) {
    char p[300];
    snprintf(p, sizeof p, "tests/fuzz/corpus_handles/%s", names[k]);
    df_handles h;
    if (df_handles_read(NULL, p, &m, &h)) fail_msg("%s: %s", p, df_last_error(NULL));
    assert_true(h.count > 0);
    df_handles_free(&h);
  }
}

static void test_tet_and_body(void **state) {
  (void)state;
  char p[300];
  snprintf(p, sizeof p, "%s/corpus_tet/box.tet", seeds);
  df_tetmesh t;
  if (df_tetmesh_read(NULL, p, &t)) fail_msg("%s: %s", p, df_last_error(NULL));
  assert_int_equal(t.tet_count, 12);
  df_tetmesh_free(&t);
  snprintf(p, sizeof p, "%s/corpus_body/tiny.dfbody", seeds);
  df_context *ctx = tu_context(DF_BACKEND_REFERENCE, DF_CONTEXT_QUIET);
  df_body *b;
  if (df_body_read(ctx, p, &b)) fail_msg("%s: %s", p, df_last_error(ctx));
  df_body_destroy(b);
  df_context_destroy(ctx);
  char d[300];
  snprintf(d, sizeof d, "%s/corpus_tet", seeds);
  assert_int_equal(tu_replay_dir(d, fuzz_tet_one), 1);
  snprintf(d, sizeof d, "%s/corpus_body", seeds);
  assert_int_equal(tu_replay_dir(d, fuzz_body_one), 1);
  tu_replay_dir("tests/fuzz/regressions/tet", fuzz_tet_one);
  tu_replay_dir("tests/fuzz/regressions/body", fuzz_body_one);
}

static void test_lattice(void **state) {
  (void)state;
  assert_int_equal(tu_replay_dir("tests/fuzz/corpus_lattice", fuzz_lattice_one), 2);
  tu_replay_dir("tests/fuzz/regressions/lattice", fuzz_lattice_one);
  const char *names[] = {"bernstein.lat", "bspline.lat"};
  for (int k = 0; k < 2; ++k) {
    char p[300];
    snprintf(p, sizeof p, "tests/fuzz/corpus_lattice/%s", names[k]);
    df_lattice l;
    if (df_lattice_read(NULL, p, &l)) fail_msg("%s: %s", p, df_last_error(NULL));
    assert_int_equal(l.basis, k ? DF_FFD_BSPLINE : DF_FFD_BERNSTEIN);
    df_lattice_free(&l);
  }
}

/* the cage seeds are accepted as cages (the harness is not vacuous) */
static void test_cage(void **state) {
  (void)state;
  assert_int_equal(tu_replay_dir("tests/fuzz/corpus_cage", fuzz_cage_one), 3);
  tu_replay_dir("tests/fuzz/regressions/cage", fuzz_cage_one);
  df_mesh m;
  if (df_mesh_read(NULL, "tests/fuzz/corpus_cage/cube.obj", DF_MESH_TRIANGULATE, &m, NULL))
    fail_msg("%s", df_last_error(NULL));
  const float p[3] = {0.1f, 0.2f, 0.3f};
  df_cage *cg;
  df_context *ctx = tu_context(DF_BACKEND_REFERENCE, DF_CONTEXT_QUIET);
  assert_int_equal(df_cage_create(ctx, &(df_cage_desc){&m, 3, DF_CAGE_MEAN_VALUE, 1, DF_VIEW(p, 3), 0, 0}, &cg), DF_OK);
  df_cage_destroy(cg), df_mesh_free(&m), df_context_destroy(ctx);
}

/* the point-table seeds parse as tables of 3 and 1 columns */
static void test_points(void **state) {
  (void)state;
  assert_int_equal(tu_replay_dir("tests/fuzz/corpus_points", fuzz_points_one), 2);
  tu_replay_dir("tests/fuzz/regressions/points", fuzz_points_one);
  size_t rows, cols;
  float *t;
  assert_int_equal(cli_read_table("test", "tests/fuzz/corpus_points/points.txt", &rows, &cols, &t), 0);
  assert_true(rows == 3 && cols == 3 && t[5] == -2.0f);
  free(t);
  assert_int_equal(cli_read_table("test", "tests/fuzz/corpus_points/values.txt", &rows, &cols, &t), 0);
  assert_true(rows == 3 && cols == 1);
  free(t);
}

/* the skeleton and MEDIT seeds parse (the harnesses are not vacuous) */
static void test_skeleton_and_medit(void **state) {
  (void)state;
  assert_int_equal(tu_replay_dir("tests/fuzz/corpus_skeleton", fuzz_skeleton_one), 1);
  tu_replay_dir("tests/fuzz/regressions/skeleton", fuzz_skeleton_one);
  assert_int_equal(tu_replay_dir("tests/fuzz/corpus_medit", fuzz_medit_one), 1);
  tu_replay_dir("tests/fuzz/regressions/medit", fuzz_medit_one);
  df_skeleton s;
  if (df_skeleton_read(NULL, "tests/fuzz/corpus_skeleton/rig.txt", &s)) fail_msg("%s", df_last_error(NULL));
  assert_int_equal(s.joint_count, 5);
  df_skeleton_free(&s);
  df_tetmesh t;
  if (df_tetmesh_read(NULL, "tests/fuzz/corpus_medit/two.mesh", &t)) fail_msg("%s", df_last_error(NULL));
  assert_int_equal(t.tet_count, 2);
  df_tetmesh_free(&t);
}

/* the manifest seed opens with its four jobs (the harness is not vacuous) */
static void test_manifest(void **state) {
  (void)state;
  assert_int_equal(tu_replay_dir("tests/fuzz/corpus_manifest", fuzz_manifest_one), 1);
  tu_replay_dir("tests/fuzz/regressions/manifest", fuzz_manifest_one);
  char p[300];
  snprintf(p, sizeof p, "cp tests/fuzz/corpus_manifest/jobs.json '%s/m.json'", fuzz_manifest_dir());
  assert_int_equal(system(p), 0);
  snprintf(p, sizeof p, "%s/m.json", fuzz_manifest_dir());
  df_bake *b;
  if (df_bake_open(fuzz_context(), p, 0, &b)) fail_msg("%s", df_last_error(fuzz_context()));
  df_bake_info info;
  assert_int_equal(df_bake_get_info(b, &info), DF_OK);
  assert_int_equal(info.job_count, 4);
  assert_int_equal(info.chunk_count, 3 + 1 + 1 + 1);
  assert_int_equal(info.frame_count, 10 + 1 + 4 + 2);
  df_bake_destroy(b);
  snprintf(p, sizeof p, "rm -rf '%s'", fuzz_manifest_dir());
  assert_int_equal(system(p), 0);
}

static int setup(void **state) {
  (void)state;
  tu_seed_init();
  snprintf(seeds, sizeof seeds, "/tmp/libdeform-seeds-XXXXXX");
  if (!mkdtemp(seeds)) return -1;
  char p[300];
  snprintf(p, sizeof p, "%s/corpus_tet", seeds);
  mkdir(p, 0700);
  snprintf(p, sizeof p, "%s/corpus_body", seeds);
  mkdir(p, 0700);
  char *argv[] = {"make_seeds", seeds, NULL};
  return make_seeds_main(2, argv);
}

static int teardown(void **state) {
  (void)state;
  char p[400];
  snprintf(p, sizeof p, "rm -rf '%s'", seeds);
  return system(p) == 0 ? 0 : -1;
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_handles), cmocka_unit_test(test_tet_and_body), cmocka_unit_test(test_lattice),
      cmocka_unit_test(test_cage),    cmocka_unit_test(test_points),  cmocka_unit_test(test_skeleton_and_medit), cmocka_unit_test(test_manifest),
  };
  return TU_RUN_GROUP("fuzz_files", tests, setup, teardown);
}
