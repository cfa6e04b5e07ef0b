/* glTF files made to hurt the loader (docs/reliability.md): external uris
 * that leave the asset's folder, JSON nested deep enough to overflow a
 * recursive parser, accessors that ask for gigabytes from a few hundred
 * bytes, and GLB headers that lie. Each must give its own status and a
 * message naming what was refused; none may crash or allocate the claim. */
#include "test_util.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static char dir[256], asset_dir[300];
static df_context *ctx;

static const char *path_in(const char *folder, const char *name) {
  static char p[4][700];
  static int k;
  k = (k + 1) & 3;
  snprintf(p[k], sizeof p[k], "%s/%s", folder, name);
  return p[k];
}

static void remove_tree(const char *path) {
  DIR *d = opendir(path);
  struct dirent *e;
  while (d && (e = readdir(d))) {
    if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
    char p[800];
    snprintf(p, sizeof p, "%s/%s", path, e->d_name);
    struct stat st;
    if (lstat(p, &st) == 0 && S_ISDIR(st.st_mode)) remove_tree(p);
    else unlink(p);
  }
  if (d) closedir(d);
  rmdir(path);
}

static int setup(void **state) {
  (void)state;
  snprintf(dir, sizeof dir, "/tmp/libdeform-hostile-XXXXXX");
  if (!mkdtemp(dir)) return -1;
  snprintf(asset_dir, sizeof asset_dir, "%s/asset", dir);
  if (mkdir(asset_dir, 0700)) return -1;
  tu_seed_init();
  ctx = tu_context(DF_BACKEND_REFERENCE, 0);
  return ctx ? 0 : -1;
}

static int teardown(void **state) {
  (void)state;
  remove_tree(dir);
  df_context_destroy(ctx);
  return 0;
}

static void write_file(const char *path, const void *data, size_t n) {
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  assert_int_equal(fwrite(data, 1, n, f), n);
  assert_int_equal(fclose(f), 0);
}

/* One triangle whose POSITION comes from an external buffer `uri` (36
 * bytes: three float3). */
static char *triangle_with_uri(const char *uri) {
  static const char *fmt =
      "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
      "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0}}]}],"
      "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":3,\"type\":\"VEC3\"}],"
      "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":0,\"byteLength\":36}],"
      "\"buffers\":[{\"byteLength\":36,\"uri\":\"%s\"}]}";
  size_t n = strlen(fmt) + strlen(uri) + 1;
  char *s = malloc(n);
  snprintf(s, n, fmt, uri);
  return s;
}

static const float secret[9] = {1, 2, 3, 4, 5, 6, 7, 8, 9};

/* Loads asset/x.gltf with `uri` as its buffer; returns the status and
 * checks the message holds `expect` (NULL: success expected). */
static df_status load_uri(const char *uri, uint32_t flags, const char *expect) {
  char *json = triangle_with_uri(uri);
  write_file(path_in(asset_dir, "x.gltf"), json, strlen(json));
  free(json);
  df_gltf_read_options o = {.flags = flags};
  df_gltf *g = NULL;
  df_status st = df_gltf_read_with(ctx, path_in(asset_dir, "x.gltf"), &o, &g);
  if (st == DF_OK) {
    df_gltf_draw dr;
    assert_int_equal(df_gltf_pose(g, DF_SKIN_LBS), DF_OK);
    assert_int_equal(df_gltf_get_draw(g, 0, &dr), DF_OK);
    assert_memory_equal(dr.positions, secret, sizeof secret);
    df_gltf_destroy(g);
  } else {
    assert_null(g);
  }
  if (expect && (st == DF_OK || !strstr(df_last_error(ctx), expect)))
    fail_msg("uri '%s': expected an error with '%s', got %s: %s", uri, expect, df_status_string(st),
             df_last_error(ctx));
  if (!expect && st) fail_msg("uri '%s': %s", uri, df_last_error(ctx));
  return st;
}

/* A buffer uri may name files in the asset's folder (and below) only. */
static void test_uri_confined(void **state) {
  (void)state;
  write_file(path_in(dir, "secret.bin"), secret, sizeof secret);     /* outside the asset's folder */
  write_file(path_in(asset_dir, "inside.bin"), secret, sizeof secret);
  char sub[400];
  snprintf(sub, sizeof sub, "%s/sub", asset_dir);
  mkdir(sub, 0700);
  write_file(path_in(sub, "deeper.bin"), secret, sizeof secret);

  assert_int_equal(load_uri("inside.bin", 0, NULL), DF_OK);
  assert_int_equal(load_uri("sub/deeper.bin", 0, NULL), DF_OK);
  assert_int_equal(load_uri("sub%2Fdeeper.bin", 0, NULL), DF_OK); /* percent-decoded */
  assert_int_equal(load_uri("../secret.bin", 0, "uri '../secret.bin' leaves the asset's folder"), DF_ERR_IO);
  assert_int_equal(load_uri("sub/../../secret.bin", 0, "leaves the asset's folder"), DF_ERR_IO);
  assert_int_equal(load_uri("%2e%2e/secret.bin", 0, "uri '../secret.bin' leaves"), DF_ERR_IO);
  assert_int_equal(load_uri("../../../../../../../../etc/passwd", 0, "leaves the asset's folder"), DF_ERR_IO);
  char abs[800];
  snprintf(abs, sizeof abs, "%s/secret.bin", dir);
  assert_int_equal(load_uri(abs, 0, "is an absolute path"), DF_ERR_IO);
  snprintf(abs, sizeof abs, "file://%s/secret.bin", dir);
  assert_int_equal(load_uri(abs, 0, "has a URI scheme"), DF_ERR_IO);
  /* a symbolic link inside the folder that points out of it */
  assert_int_equal(symlink(path_in(dir, "secret.bin"), path_in(asset_dir, "link.bin")), 0);
  assert_int_equal(load_uri("link.bin", 0, "through a symbolic link"), DF_ERR_IO);
  /* tinygltf would also look in the current folder: never */
  char cwd[600];
  assert_non_null(getcwd(cwd, sizeof cwd));
  assert_int_equal(chdir(dir), 0);
  df_status st = load_uri("secret.bin", 0, "secret.bin");
  assert_int_equal(chdir(cwd), 0);
  assert_int_equal(st, DF_ERR_IO);
  /* the user's explicit choice lets them through */
  assert_int_equal(load_uri("../secret.bin", DF_GLTF_ALLOW_OUTSIDE_PATHS, NULL), DF_OK);
  snprintf(abs, sizeof abs, "%s/secret.bin", dir);
  assert_int_equal(load_uri(abs, DF_GLTF_ALLOW_OUTSIDE_PATHS, NULL), DF_OK);
  assert_int_equal(load_uri("link.bin", DF_GLTF_ALLOW_OUTSIDE_PATHS, NULL), DF_OK);
  /* an unknown flag is refused */
  df_gltf_read_options bad = {.flags = 0x80};
  df_gltf *g = NULL;
  assert_int_equal(df_gltf_read_with(ctx, path_in(asset_dir, "x.gltf"), &bad, &g), DF_ERR_INVALID_ARGUMENT);
}

/* 20 000 nested arrays overflowed tinygltf's recursive parser. */
static void test_deep_json(void **state) {
  (void)state;
  const size_t depth = 20000;
  const char *head = "{\"asset\":{\"version\":\"2.0\"},\"extras\":";
  size_t n = strlen(head) + 2 * depth + 2;
  char *j = malloc(n + 1);
  size_t k = 0;
  memcpy(j, head, strlen(head)), k = strlen(head);
  for (size_t i = 0; i < depth; ++i) j[k++] = '[';
  for (size_t i = 0; i < depth; ++i) j[k++] = ']';
  j[k++] = '}';
  j[k] = '\0';
  df_gltf *g = NULL;
  assert_int_equal(df_gltf_read_memory(ctx, j, k, NULL, &g), DF_ERR_LIMIT);
  assert_non_null(strstr(df_last_error(ctx), "nests deeper than 128"));
  assert_non_null(strstr(df_last_error(ctx), "at byte 163")); /* extras' 128th '[' (the document's '{' is the 1st level) */
  /* brackets inside strings do not count, escaped quotes do not end them */
  char *s = malloc(n + 64);
  int m = snprintf(s, n + 64, "{\"asset\":{\"version\":\"2.0\",\"generator\":\"\\\"%.*s\"}}", 5000, j + strlen(head));
  assert_int_equal(df_gltf_read_memory(ctx, s, (size_t)m, NULL, &g), DF_OK);
  df_gltf_destroy(g);
  /* a raised limit is honoured (the depth 200 document is fine for the parser) */
  k = strlen(head);
  for (size_t i = 0; i < 200; ++i) j[k++] = '[';
  for (size_t i = 0; i < 200; ++i) j[k++] = ']';
  j[k++] = '}';
  assert_int_equal(df_gltf_read_memory(ctx, j, k, NULL, &g), DF_ERR_LIMIT);
  df_gltf_read_options o = {.max_json_depth = 300};
  assert_int_equal(df_gltf_read_memory_with(ctx, j, k, NULL, &o, &g), DF_OK);
  df_gltf_destroy(g);
  /* the size limit */
  o = (df_gltf_read_options){.max_json_bytes = 100};
  assert_int_equal(df_gltf_read_memory_with(ctx, j, k, NULL, &o, &g), DF_ERR_LIMIT);
  assert_non_null(strstr(df_last_error(ctx), "over the limit of 100"));
  free(s);
  free(j);
}

/* An accessor without a bufferView is zeros: its count must be one the
 * file's buffers can back, and the total decoded size is bounded. */
static void test_allocation_bombs(void **state) {
  (void)state;
  /* 530 bytes asking for 5.9 GB: POSITION of 250M vertices, no bufferView */
  const char *bomb =
      "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
      "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0}}]}],"
      "\"accessors\":[{\"componentType\":5126,\"count\":250000000,\"type\":\"VEC3\"}]}";
  df_gltf *g = NULL;
  assert_int_equal(df_gltf_read_memory(ctx, bomb, strlen(bomb), NULL, &g), DF_ERR_LIMIT);
  assert_non_null(strstr(df_last_error(ctx), "250000000 elements without a bufferView, more than the 0"));
  /* a triangle with a buffer-less (zero) morph target: 3 elements are
     fine, 40 are more than the 36-byte view could back */
  write_file(path_in(asset_dir, "inside.bin"), secret, sizeof secret);
  const char *fmt =
      "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
      "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0},\"targets\":[{\"POSITION\":1}]}]}],"
      "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":3,\"type\":\"VEC3\"},"
      "{\"componentType\":5126,\"count\":%d,\"type\":\"VEC3\"}],"
      "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":0,\"byteLength\":36}],"
      "\"buffers\":[{\"byteLength\":36,\"uri\":\"inside.bin\"}]}";
  char json[1024];
  for (int count = 3; count <= 40; count += 37) {
    snprintf(json, sizeof json, fmt, count);
    write_file(path_in(asset_dir, "t.gltf"), json, strlen(json));
    df_status st = df_gltf_read(ctx, path_in(asset_dir, "t.gltf"), &g);
    if (count == 3) {
      if (st) fail_msg("a 3-element zero target: %s", df_last_error(ctx));
      df_gltf_destroy(g);
    } else {
      assert_int_equal(st, DF_ERR_LIMIT);
      assert_non_null(strstr(df_last_error(ctx), "40 elements without a bufferView, more than the 3 "));
    }
  }
  /* the decoded-bytes budget: POSITION (72 bytes as doubles) + target (72) */
  snprintf(json, sizeof json, fmt, 3);
  write_file(path_in(asset_dir, "t.gltf"), json, strlen(json));
  df_gltf_read_options o = {.max_decoded_bytes = 100};
  assert_int_equal(df_gltf_read_with(ctx, path_in(asset_dir, "t.gltf"), &o, &g), DF_ERR_LIMIT);
  assert_non_null(strstr(df_last_error(ctx), "would pass the limit of 100 decoded bytes"));
  o.max_decoded_bytes = 144;
  assert_int_equal(df_gltf_read_with(ctx, path_in(asset_dir, "t.gltf"), &o, &g), DF_OK);
  df_gltf_destroy(g);
}

static void put32(uint8_t *p, uint32_t v) {
  p[0] = (uint8_t)v, p[1] = (uint8_t)(v >> 8), p[2] = (uint8_t)(v >> 16), p[3] = (uint8_t)(v >> 24);
}

/* GLB headers: version 1, a lying length, a first chunk that is not JSON,
 * a .glb that is not GLB at all. */
static void test_glb_header(void **state) {
  (void)state;
  const char *json = "{\"asset\":{\"version\":\"2.0\"}}     "; /* padded to 32 bytes */
  const uint32_t jl = (uint32_t)strlen(json);
  assert_int_equal(jl % 4, 0);
  uint8_t glb[64];
  const uint32_t total = 20 + jl;
  memcpy(glb, "glTF", 4), put32(glb + 4, 2), put32(glb + 8, total), put32(glb + 12, jl), put32(glb + 16, 0x4E4F534Au);
  memcpy(glb + 20, json, jl);
  df_gltf *g = NULL;
  assert_int_equal(df_gltf_read_memory(ctx, glb, total, NULL, &g), DF_OK);
  df_gltf_destroy(g);
  static const struct {
    int field;
    uint32_t value;
    const char *expect;
  } cases[] = {
      {4, 1, "container version 1"},
      {8, 4096, "the header's length is 4096 bytes, the data has 52"},
      {12, 40, "runs past the container"},
      {16, 0x004E4942u, "the first chunk has type 0x004e4942, not JSON"},
  };
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
    uint8_t bad[64];
    memcpy(bad, glb, total);
    put32(bad + cases[k].field, cases[k].value);
    assert_int_equal(df_gltf_read_memory(ctx, bad, total, NULL, &g), DF_ERR_IO);
    if (!strstr(df_last_error(ctx), cases[k].expect))
      fail_msg("case %zu: expected '%s' in: %s", k, cases[k].expect, df_last_error(ctx));
  }
  /* bad magic: said so, not a JSON parse error */
  uint8_t bad[64];
  memcpy(bad, glb, total);
  memcpy(bad, "glTX", 4);
  write_file(path_in(dir, "bad.glb"), bad, total);
  assert_int_equal(df_gltf_read(ctx, path_in(dir, "bad.glb"), &g), DF_ERR_IO);
  assert_non_null(strstr(df_last_error(ctx), "starts with bytes 67 6c 54 58 (neither the GLB magic"));
  assert_int_equal(df_gltf_read_memory(ctx, "", 0, NULL, &g), DF_ERR_IO);
  assert_non_null(strstr(df_last_error(ctx), "empty"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_uri_confined),
      cmocka_unit_test(test_deep_json),
      cmocka_unit_test(test_allocation_bombs),
      cmocka_unit_test(test_glb_header),
  };
  return TU_RUN_GROUP("gltf_hostile", tests, setup, teardown);
}
