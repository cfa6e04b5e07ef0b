/* The bake wing: its JSON reader on valid and hostile documents, the
 * manifest's checks (each failure names the line and the job), the chunk
 * plan, and the ledger on a synthetic body job (bake, skip, redo a
 * damaged output). The Dask driver's tests are in host/python/tests. */
#include "test_util.h"

#include "bake/json.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static int parse(const char *text, df_json *v, char *err) { return df_json_parse(text, strlen(text), v, err, 256); }

static void test_json_valid(void **state) {
  (void)state;
  df_json v;
  char err[256];
  assert_int_equal(parse(" {\"a\": [1, -2.5e3, true, false, null], \"b\\u00e9\": \"x\\n\\ud83d\\ude00\"} ", &v, err), 0);
  assert_int_equal(v.kind, DF_JSON_OBJECT);
  const df_json *a = df_json_get(&v, "a");
  assert_non_null(a);
  assert_int_equal(a->count, 5);
  assert_true(a->items[1].number == -2500.0);
  assert_int_equal(a->items[2].boolean, 1);
  assert_int_equal(a->items[4].kind, DF_JSON_NULL);
  const df_json *b = df_json_get(&v, "b\xc3\xa9");
  assert_non_null(b);
  assert_string_equal(b->string, "x\n\xf0\x9f\x98\x80");
  assert_int_equal(b->line, 1);
  df_json_free(&v);
}

static void test_json_hostile(void **state) {
  (void)state;
  static const struct {
    const char *text, *message;
  } cases[] = {
      {"{\"a\": 1, \"a\": 2}", "line 1, column 10: the key \"a\" appears twice"},
      {"[1, 2,]", "column 7: expected a value"},
      {"{\"a\": 1,}", "expected a quoted key"},
      {"\"tab\there\"", "control byte 0x09"},
      {"\"\\ud800\"", "a lone high surrogate"},
      {"\"\\udc00\"", "a lone low surrogate"},
      {"\"\\u0000\"", "a NUL (\\u0000)"},
      {"01", "text after the document"},
      {"[1] [2]", "text after the document"},
      {"1.", "a digit must follow the decimal point"},
      {"\"abc", "unterminated string"},
      {"\"\\q\"", "unknown escape \\q"},
      {"// no comments\n1", "expected a value"},
      {"\n\n  [tru]", "line 3, column 4: expected a value"},
      {"", "expected a value, found the end"},
  };
  for (size_t k = 0; k < sizeof cases / sizeof *cases; ++k) {
    df_json v;
    char err[256];
    assert_int_equal(parse(cases[k].text, &v, err), 1);
    if (!strstr(err, cases[k].message)) fail_msg("case %zu: '%s' does not contain '%s'", k, err, cases[k].message);
    assert_int_equal(v.kind, DF_JSON_NULL); /* nothing left to free */
  }
  /* NUL inside the text, and nesting past the bound. */
  df_json v;
  char err[256];
  assert_int_equal(df_json_parse("[1,\0 2]", 7, &v, err, sizeof err), 1);
  assert_non_null(strstr(err, "a NUL byte"));
  char deep[2 * DF_JSON_MAX_DEPTH + 8];
  memset(deep, '[', DF_JSON_MAX_DEPTH + 1);
  memset(deep + DF_JSON_MAX_DEPTH + 1, ']', DF_JSON_MAX_DEPTH + 1);
  deep[2 * DF_JSON_MAX_DEPTH + 2] = 0;
  assert_int_equal(parse(deep, &v, err), 1);
  assert_non_null(strstr(err, "nested deeper than 32"));
  deep[DF_JSON_MAX_DEPTH] = '1', deep[DF_JSON_MAX_DEPTH + 1] = ']';
  memmove(deep + DF_JSON_MAX_DEPTH + 1, deep + DF_JSON_MAX_DEPTH + 2, DF_JSON_MAX_DEPTH + 1);
  assert_int_equal(parse(deep, &v, err), 0); /* exactly at the bound */
  df_json_free(&v);
}

/* A scratch folder with a pose file for the synthetic body. */
static char dir[256];
static void write_file(const char *name, const char *text) {
  char p[512];
  snprintf(p, sizeof p, "%s/%s", dir, name);
  FILE *f = fopen(p, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
}
static void make_dir(void) {
  snprintf(dir, sizeof dir, "/tmp/libdeform-bake-XXXXXX");
  assert_non_null(mkdtemp(dir));
  FILE *f;
  char p[512];
  snprintf(p, sizeof p, "%s/poses.txt", dir);
  assert_non_null(f = fopen(p, "w"));
  for (int k = 0; k < 5; ++k) {
    for (int j = 0; j < 72; ++j) fprintf(f, "%g ", j == 3 * 18 + 2 ? 0.2 * k : 0.0);
    fputc('\n', f);
  }
  fclose(f);
}

static df_status open_manifest(const char *jobs, df_bake **out) {
  char text[4096];
  snprintf(text, sizeof text, "{\"version\": 1, \"chunk_frames\": 2,\n \"jobs\": [%s]}", jobs);
  write_file("m.json", text);
  char p[512];
  snprintf(p, sizeof p, "%s/m.json", dir);
  return df_bake_open(tu_ref_ctx, p, 0, out);
}

#define BODY "{\"name\": \"b\", \"kind\": \"body\", \"asset\": \"synthetic\", \"poses\": \"poses.txt\", "

static void test_manifest_errors(void **state) {
  (void)state;
  make_dir();
  static const struct {
    const char *jobs, *message;
  } cases[] = {
      {BODY "\"frames\": [0, 4], \"output\": \"o/{frame}.obj\"},\n" BODY "\"frames\": [0, 1], \"output\": \"p/{frame}.obj\"}",
       "line 3: job 'b' (#1): name: also the name of the job at line 2"},
      {BODY "\"frames\": [0, 4], \"output\": \"o/{frame}.obj\"},\n{\"name\": \"c\", \"kind\": \"body\", \"asset\": "
            "\"synthetic\", \"poses\": \"poses.txt\", \"frames\": [0, 1], \"output\": \"o/{frame:03}.obj\"}",
       "job 'c' (#1): output: the same files as job 'b'"},
      {BODY "\"frames\": [3, 1], \"output\": \"o/{frame}.obj\"}", "job 'b' (#0): frames: [3, 1]: the first frame is after the last"},
      {BODY "\"frames\": [0, 1.5], \"output\": \"o/{frame}.obj\"}", "frames[1]: must be an integer"},
      {BODY "\"frames\": [0, 1], \"output\": \"/tmp/{frame}.obj\"}", "output: '/tmp' is absolute"},
      {BODY "\"frames\": [0, 1], \"output\": \"o/{frame}/x.obj\"}", "{frame} must be in the file name"},
      {BODY "\"frames\": [0, 1], \"output\": \"o/{frame:0}.obj\"}", "{frame:0N} with N in 1..9"},
      {BODY "\"frames\": [0, 1], \"output\": \"o/{frame}.fbx\"}", "the extension must be"},
      {BODY "\"frames\": [0, 1], \"method\": \"cor\", \"output\": \"o/{frame}.obj\"}", "method: must be lbs or dqs"},
      {BODY "\"frames\": [0, 1], \"animation\": \"x\", \"output\": \"o/{frame}.obj\"}", "animation: not a field of a body job"},
      {"{\"name\": \"../x\", \"kind\": \"body\"}", "name: must be 1..64 of [A-Za-z0-9_.-]"},
      {"{\"name\": \"x\", \"kind\": \"fbx\"}", "kind: must be \"gltf\", \"body\" or \"face\""},
      {"{\"name\": \"x\", \"kind\": \"body\", \"asset\": \"synthetic\", \"poses\": \"none.txt\"}", "poses: "},
      {BODY "\"frames\": [0, 1], \"output\": \"o/a\\nb_{frame}.obj\"}", "output: control byte 0x0a at byte 3 of the pattern"},
      {"{\"name\": \"x\", \"kind\": \"body\", \"asset\": \"synthetic\", \"poses\": \"p\\u0007.txt\"}",
       "poses: control byte 0x07 at byte 1 of the path"},
  };
  for (size_t k = 0; k < sizeof cases / sizeof *cases; ++k) {
    df_bake *b = (df_bake *)1;
    assert_int_not_equal(open_manifest(cases[k].jobs, &b), DF_OK);
    assert_null(b);
    if (!strstr(df_last_error(tu_ref_ctx), cases[k].message))
      fail_msg("case %zu: '%s' does not contain '%s'", k, df_last_error(tu_ref_ctx), cases[k].message);
  }
  /* Deep checks: the pose file has frames 0..4. */
  df_bake *b;
  assert_int_equal(open_manifest(BODY "\"frames\": [0, 5], \"output\": \"o/{frame}.obj\"}", &b), DF_OK);
  assert_int_equal(df_bake_check_job(b, 0), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "job 'b' (manifest line 2): frames [0, 5]: "));
  df_bake_destroy(b);
  write_file("short.txt", "0 0 0\n");
  assert_int_equal(open_manifest("{\"name\": \"s\", \"kind\": \"body\", \"asset\": \"synthetic\", \"poses\": \"short.txt\", "
                                 "\"frames\": [0, 0], \"output\": \"o/{frame}.obj\"}",
                                 &b),
                   DF_OK);
  assert_int_equal(df_bake_check_job(b, 0), DF_ERR_IO);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "short.txt: line 1 has 3 numbers, not 72 (or 3 more: a translation)"));
  df_bake_destroy(b);
  struct stat s;
  char p[512];
  snprintf(p, sizeof p, "%s/o", dir);
  assert_int_not_equal(stat(p, &s), 0); /* nothing was made */
}

static void test_plan_and_ledger(void **state) {
  (void)state;
  df_bake *b;
  assert_int_equal(open_manifest(BODY "\"frames\": [0, 4], \"output\": \"o/b_{frame:02}.ply\"},\n"
                                      "{\"name\": \"c\", \"kind\": \"body\", \"asset\": \"synthetic\", \"poses\": "
                                      "\"poses.txt\", \"frames\": [3, 3], \"method\": \"dqs\", \"output\": \"o/c {frame}.obj\"}",
                                 &b),
                   DF_OK);
  df_bake_info info;
  assert_int_equal(df_bake_get_info(b, &info), DF_OK);
  assert_int_equal(info.job_count, 2);
  assert_int_equal(info.chunk_count, 4); /* [0,1] [2,3] [4] and c's [3] */
  assert_int_equal(info.frame_count, 6);
  df_bake_chunk_info ci;
  assert_int_equal(df_bake_get_chunk(b, 2, &ci), DF_OK);
  assert_int_equal(ci.job, 0);
  assert_int_equal(ci.first_frame, 4);
  assert_int_equal(ci.frame_count, 1);
  assert_int_equal(df_bake_get_chunk(b, 3, &ci), DF_OK);
  assert_string_equal(ci.job_name, "c");
  assert_int_equal(ci.first_frame, 3);
  assert_int_equal(df_bake_get_chunk(b, 4, &ci), DF_ERR_INVALID_ARGUMENT);
  df_bake_report r;
  for (size_t c = 0; c < info.chunk_count; ++c) {
    assert_int_equal(df_bake_run_chunk(b, c, &r), DF_OK);
    assert_int_equal(r.skipped, 0);
    assert_int_equal(r.written, c == 0 || c == 1 ? 2 : 1);
  }
  char p[512], line[256];
  snprintf(p, sizeof p, "%s/o/b.done", dir);
  FILE *f = fopen(p, "r");
  assert_non_null(f);
  int records = 0;
  while (fgets(line, sizeof line, f)) records += line[0] != '#';
  fclose(f);
  assert_int_equal(records, 5);
  /* a name with a space is vouched for by its ledger line too */
  assert_int_equal(df_bake_run_chunk(b, 3, &r), DF_OK);
  assert_int_equal(r.skipped, 1);
  /* Again: everything skipped. Then damage one output by a byte. */
  assert_int_equal(df_bake_run_chunk(b, 1, &r), DF_OK);
  assert_int_equal(r.skipped, 2);
  assert_int_equal(r.written, 0);
  snprintf(p, sizeof p, "%s/o/b_03.ply", dir);
  f = fopen(p, "r+b");
  assert_non_null(f);
  fseek(f, -5, SEEK_END);
  int c = fgetc(f);
  fseek(f, -5, SEEK_END);
  fputc(c ^ 1, f);
  fclose(f);
  assert_int_equal(df_bake_run_chunk(b, 1, &r), DF_OK);
  assert_int_equal(r.written, 1);
  assert_int_equal(r.redone, 1);
  assert_int_equal(r.skipped, 1);
  df_bake_destroy(b);
  char cmd[600];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
  assert_int_equal(system(cmd), 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_json_valid),
      cmocka_unit_test(test_json_hostile),
      cmocka_unit_test(test_manifest_errors),
      cmocka_unit_test(test_plan_and_ledger),
  };
  return TU_RUN_GROUP("bake", tests, tu_setup_both, tu_teardown_both);
}
