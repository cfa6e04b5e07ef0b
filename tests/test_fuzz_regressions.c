/* Replays every input the fuzzers once crashed or hung on
 * (tests/fuzz/regressions/<target>/) through the same entry point. Under
 * config=sanitize a regression is an ASan/UBSan report; in any config a
 * hang trips the alarm. Run from the repository root. */
#include "test_util.h"

#include <dirent.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fuzz/fuzz_meshfile.c"

static void test_meshfile_regressions(void **state) {
  (void)state;
  int replayed = tu_replay_dir("tests/fuzz/regressions/meshfile", LLVMFuzzerTestOneInput);
  if (replayed < 0) fail_msg("cannot open tests/fuzz/regressions/meshfile (run from the repository root)");
  assert_true(replayed >= 9); /* the corpus of found inputs is not empty */
}

/* The seed corpus reads back as meshes (the harness above is not vacuous). */
static void test_seed_corpus_reads(void **state) {
  (void)state;
  const char *seeds[] = {"cube.obj.in", "quad.ply.in", "quad.off.in", "tri.stl.in", "tri_bin.ply.in", "tri_bin.stl.in"};
  const char *seed_exts[] = {"obj", "ply", "off", "stl", "ply", "stl"};
  for (int i = 0; i < 6; ++i) {
    char src[300], dst[300];
    snprintf(src, sizeof src, "tests/fuzz/corpus_meshfile/%s", seeds[i]);
    snprintf(dst, sizeof dst, "/tmp/libdeform-seed-%d.%s", (int)getpid(), seed_exts[i]);
    FILE *f = fopen(src, "rb");
    assert_non_null(f);
    static uint8_t buf[1 << 16];
    size_t n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    FILE *g = fopen(dst, "wb");
    assert_non_null(g);
    fwrite(buf + 1, 1, n - 1, g); /* the first byte selects the format */
    fclose(g);
    df_mesh m;
    df_status st = df_mesh_read(NULL, dst, 0, &m, NULL);
    if (st) print_error("%s: %s\n", seeds[i], df_last_error(NULL));
    assert_int_equal(st, DF_OK);
    assert_true(m.vertex_count >= 3 && m.face_count >= 1);
    df_mesh_free(&m);
    remove(dst);
  }
}

int main(void) {
  tu_seed_init();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_meshfile_regressions),
      cmocka_unit_test(test_seed_corpus_reads),
  };
  return TU_RUN_GROUP("fuzz_regressions", tests, NULL, NULL);
}
