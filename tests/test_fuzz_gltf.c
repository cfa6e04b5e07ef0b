/* Replays the glTF fuzzer's seed corpus and every input it once crashed or
 * hung on (tests/fuzz/regressions/gltf/, when present) through its entry
 * point, and checks that the seeds load (so the harness is not vacuous).
 * Run from the repository root. */
#include "test_util.h"

#include <dirent.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fuzz/fuzz_gltf.c"

static void on_alarm(int sig) {
  (void)sig;
  static const char msg[] = "fuzz regression: an input hung for 60 s\n";
  if (write(2, msg, sizeof msg - 1) < 0) _exit(3);
  _exit(3);
}

static uint8_t buf[1 << 20];

static size_t slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  size_t n = fread(buf, 1, sizeof buf, f);
  fclose(f);
  return n;
}

/* Replays every file of `dirname`; returns how many (-1: no folder). */
static int replay(const char *dirname, int must_load) {
  DIR *d = opendir(dirname);
  if (!d) return -1;
  signal(SIGALRM, on_alarm);
  struct dirent *e;
  int n = 0;
  while ((e = readdir(d))) {
    if (e->d_name[0] == '.') continue;
    char path[600];
    snprintf(path, sizeof path, "%s/%s", dirname, e->d_name);
    size_t size = slurp(path);
    alarm(60);
    LLVMFuzzerTestOneInput(buf, size);
    alarm(0);
    if (must_load) {
      df_gltf *g;
      df_status st = df_gltf_read_memory(ctx, buf, size, NULL, &g);
      if (st) fail_msg("seed %s does not load: %s", e->d_name, df_last_error(ctx));
      df_gltf_destroy(g);
    }
    ++n;
  }
  closedir(d);
  return n;
}

static void test_gltf_seeds(void **state) {
  (void)state;
  int n = replay("tests/fuzz/corpus_gltf", 1);
  if (n < 0) fail_msg("cannot open tests/fuzz/corpus_gltf (run from the repository root)");
  assert_true(n >= 4);
}

static void test_gltf_regressions(void **state) {
  (void)state;
  int n = replay("tests/fuzz/regressions/gltf", 0);
  printf("replayed %d glTF regression inputs\n", n < 0 ? 0 : n);
}

int main(void) {
  tu_seed_init();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_gltf_seeds),
      cmocka_unit_test(test_gltf_regressions),
  };
  int rc = TU_RUN_GROUP("fuzz_gltf", tests, NULL, NULL);
  df_context_destroy(ctx);
  return rc;
}
