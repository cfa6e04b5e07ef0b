/* The OpenCL runtime layer (cl/), DF_KERNEL_DIR, and check mode catching a
 * wrong kernel. */
#include "test_util.h"

#include "dfcl.h"
#include "core/internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static void test_error_strings(void **state) {
  (void)state;
  for (cl_int c = 0; c >= -72; --c) {
    const char *s = dfcl_error_string(c);
    assert_non_null(s);
    /* -20..-29 and -69.. are unassigned in OpenCL 1.2 */
    if ((c > -20 || c < -29) && c >= -68) assert_true(strncmp(s, "CL_", 3) == 0);
  }
  assert_string_equal(dfcl_error_string(CL_OUT_OF_RESOURCES), "CL_OUT_OF_RESOURCES");
  assert_string_equal(dfcl_error_string(DFCL_NO_DEVICE), "DFCL_NO_DEVICE");
  assert_string_equal(dfcl_error_string(12345), "unknown OpenCL error");
}

static void test_device_selection(void **state) {
  (void)state;
  unsigned n = dfcl_list_devices(NULL, 0);
  assert_true(n >= 1);
  dfcl_device_desc d;
  char err[512];
  assert_int_equal(dfcl_select_device(NULL, &d, err, sizeof err), CL_SUCCESS);
  assert_int_equal(dfcl_select_device("0:0", &d, err, sizeof err), CL_SUCCESS);
  assert_int_equal(d.platform_index, 0);
  assert_int_equal(d.device_index, 0);
  /* a case-insensitive substring of the platform or device name */
  char sub[8] = {0};
  memcpy(sub, d.device_name, 4);
  for (char *p = sub; *p; ++p) *p = (char)((*p >= 'a' && *p <= 'z') ? *p - 32 : (*p >= 'A' && *p <= 'Z') ? *p + 32 : *p);
  dfcl_device_desc e;
  assert_int_equal(dfcl_select_device(sub, &e, err, sizeof err), CL_SUCCESS);
  assert_int_equal(dfcl_select_device("9:9", &e, err, sizeof err), DFCL_NO_DEVICE);
  assert_non_null(strstr(err, "no device 9 on platform 9"));
  assert_int_equal(dfcl_select_device("no-such-device-xyz", &e, err, sizeof err), DFCL_NO_DEVICE);
  assert_non_null(strstr(err, "no-such-device-xyz"));
  assert_int_equal(dfcl_select_device("1:x", &e, err, sizeof err), DFCL_BAD_DEVICE_SPEC);
}

/* The public list (df_device_list) against dfcl's, and its chosen mark
 * against the device a context picks. */
static void test_public_device_list(void **state) {
  (void)state;
  uint32_t n = 0;
  assert_int_equal(df_device_list(NULL, NULL, 0, &n), DF_OK);
  assert_int_equal(n, dfcl_list_devices(NULL, 0));
  df_device_info *all = calloc(n + 1, sizeof *all);
  uint32_t got = 0;
  assert_int_equal(df_device_list(NULL, all, n + 1, &got), DF_OK);
  assert_int_equal(got, n);
  int chosen = 0;
  df_context *ctx = tu_context(DF_BACKEND_OPENCL, DF_CONTEXT_QUIET);
  for (uint32_t i = 0; i < n; ++i) {
    chosen += all[i].chosen;
    assert_true(all[i].name[0] && all[i].compute_units > 0 && all[i].global_mem_bytes > 0);
    if (all[i].chosen) assert_non_null(strstr(df_context_device_name(ctx), all[i].name));
  }
  assert_int_equal(chosen, 1);
  df_context_destroy(ctx);
  assert_int_equal(df_device_list("9:9", all, n, &got), DF_ERR_NO_DEVICE);
  assert_non_null(strstr(df_last_error(NULL), "no device 9 on platform 9"));
  assert_int_equal(got, n); /* the list is still written */
  for (uint32_t i = 0; i < n; ++i) assert_int_equal(all[i].chosen, 0);
  assert_int_equal(df_device_list(NULL, NULL, 1, &got), DF_ERR_INVALID_ARGUMENT);
  free(all);
}

static void test_context_device_errors(void **state) {
  (void)state;
  df_context *ctx = NULL;
  df_context_options o = {.backend = DF_BACKEND_OPENCL, .device = "no-such-device-xyz", .flags = DF_CONTEXT_QUIET};
  assert_int_equal(df_context_create(&o, &ctx), DF_ERR_NO_DEVICE);
  assert_null(ctx);
  assert_non_null(strstr(df_last_error(NULL), "no-such-device-xyz"));
  o.backend = DF_BACKEND_AUTO; /* an explicit device that cannot be had is an error under AUTO too */
  assert_int_equal(df_context_create(&o, &ctx), DF_ERR_NO_DEVICE);
  o.backend = (df_backend)42;
  assert_int_equal(df_context_create(&o, &ctx), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(df_context_create(NULL, NULL), DF_ERR_INVALID_ARGUMENT);
  o = (df_context_options){.backend = DF_BACKEND_REFERENCE};
  assert_int_equal(df_context_create(&o, &ctx), DF_OK);
  df_context_info ci;
  assert_int_equal(df_context_get_info(ctx, &ci), DF_OK);
  assert_int_equal(ci.backend, DF_BACKEND_REFERENCE);
  df_context_destroy(ctx);
}

/* A runtime on the default device (d: its description). */
static dfcl_runtime *default_runtime(dfcl_device_desc *d) {
  char err[8192];
  assert_int_equal(dfcl_select_device(NULL, d, err, sizeof err), CL_SUCCESS);
  dfcl_runtime *rt;
  assert_int_equal(dfcl_runtime_create(d, &rt, err, sizeof err), CL_SUCCESS);
  return rt;
}

static void test_program_cache_and_build_log(void **state) {
  (void)state;
  dfcl_device_desc d;
  char err[8192];
  dfcl_runtime *rt = default_runtime(&d);
  const char *names[2] = {"skin_common.clh", "skin_lbs.cl"};
  cl_program a, b, c;
  assert_int_equal(dfcl_program(rt, names, 2, "-DINFLUENCES=3", &a, err, sizeof err), CL_SUCCESS);
  assert_int_equal(dfcl_program(rt, names, 2, "-DINFLUENCES=3", &b, err, sizeof err), CL_SUCCESS);
  assert_ptr_equal(a, b);
  assert_int_equal(dfcl_program(rt, names, 2, "-DINFLUENCES=5", &c, err, sizeof err), CL_SUCCESS);
  assert_ptr_not_equal(a, c);
  unsigned builds, hits;
  dfcl_program_cache_stats(rt, &builds, &hits);
  assert_int_equal(builds, 2);
  assert_int_equal(hits, 1);
  /* A build failure names the options and carries the log. */
  assert_int_equal(dfcl_program(rt, names, 2, "-DINFLUENCES=4+", &c, err, sizeof err), CL_BUILD_PROGRAM_FAILURE);
  assert_non_null(strstr(err, "options \"-DINFLUENCES=4+\""));
  assert_non_null(strstr(err, "error")); /* the compiler's own words, from the build log */
  const char *missing[1] = {"no_such_kernel.cl"};
  assert_int_equal(dfcl_program(rt, missing, 1, "", &c, err, sizeof err), DFCL_SOURCE_NOT_FOUND);
  assert_non_null(strstr(err, "no_such_kernel.cl"));
  dfcl_runtime_destroy(rt);
}

static void test_event_timing(void **state) {
  (void)state;
  dfcl_device_desc d;
  dfcl_runtime *rt = default_runtime(&d);
  cl_int rc;
  cl_mem m = clCreateBuffer(dfcl_context(rt), CL_MEM_READ_WRITE, 1 << 20, NULL, &rc);
  assert_int_equal(rc, CL_SUCCESS);
  float pattern = 1.0f;
  cl_event ev;
  assert_int_equal(clEnqueueFillBuffer(dfcl_queue(rt), m, &pattern, 4, 0, 1 << 20, 0, NULL, &ev), CL_SUCCESS);
  clFinish(dfcl_queue(rt));
  assert_true(dfcl_event_ms(ev) >= 0.0);
  assert_true(dfcl_event_ms(NULL) < 0.0);
  clReleaseEvent(ev);
  clReleaseMemObject(m);
  dfcl_runtime_destroy(rt);
}

/* dfcl_outs_bind: in place exactly for packed, 16-byte aligned,
 * non-overlapping outputs on a host-unified device with zero-copy on; what
 * the device writes reaches the caller's array on either path. */
static void test_outputs_in_place(void **state) {
  (void)state;
  dfcl_device_desc d;
  dfcl_runtime *rt = default_runtime(&d);
  cl_bool unified = CL_FALSE;
  assert_int_equal(clGetDeviceInfo(d.device, CL_DEVICE_HOST_UNIFIED_MEMORY, sizeof unified, &unified, NULL), CL_SUCCESS);
  const char *zc = getenv("DF_ZERO_COPY");
  assert_int_equal(dfcl_zero_copy(rt), unified == CL_TRUE && !(zc && strcmp(zc, "0") == 0));
  const size_t rows = 1000, bytes = 16 * rows + 64;
  cl_int rc = CL_SUCCESS;
  cl_mem dev = dfcl_buffer(rt, CL_MEM_READ_WRITE, bytes, NULL, &rc);
  assert_int_equal(rc, CL_SUCCESS);
  float *host = malloc(bytes), *host2 = malloc(bytes);
  assert_non_null(host), assert_non_null(host2);
  assert_true((uintptr_t)host % 16 == 0 && (uintptr_t)host2 % 16 == 0); /* malloc's alignment on this ABI */
  const struct {
    int zero_copy;
    size_t offset, stride, offset2; /* offset2: a second output in host (overlap) or host2 */
    int overlap, expect_view;
  } cases[] = {
      {1, 0, 12, 0, 0, 1},  /* packed, aligned */
      {1, 4, 12, 0, 0, 0},  /* misaligned */
      {1, 0, 16, 0, 0, 0},  /* strided (12-byte rows 16 apart) */
      {1, 0, 12, 48, 1, 0}, /* overlapping the second output */
      {0, 0, 12, 0, 0, 0},  /* zero-copy off */
  };
  for (size_t c = 0; c < sizeof cases / sizeof *cases; ++c) {
    dfcl_set_zero_copy(rt, cases[c].zero_copy);
    for (size_t i = 0; i < bytes / 4; ++i) host[i] = host2[i] = -1.0f;
    char *dst = (char *)host + cases[c].offset;
    void *dst2 = cases[c].overlap ? (void *)((char *)host + cases[c].offset2) : (void *)host2;
    dfcl_out o[2] = {{.dev = dev, .dst = dst, .elem = 12, .rows = rows, .stride = cases[c].stride},
                     {.dev = NULL, .dst = dst2, .elem = 4, .rows = 4, .stride = 4}};
    cl_mem dev2 = dfcl_buffer(rt, CL_MEM_READ_WRITE, 16, NULL, &rc);
    o[1].dev = dev2;
    dfcl_outs_bind(rt, o, 2, &rc);
    assert_int_equal(rc, CL_SUCCESS);
    const int view = unified == CL_TRUE && cases[c].expect_view;
    assert_int_equal(o[0].view != NULL, view);
    assert_ptr_equal(o[0].mem, view ? o[0].view : dev);
    /* the device writes the kernel's buffer: 7.0 over the 12-byte rows */
    const float seven = 7.0f;
    assert_int_equal(clEnqueueFillBuffer(dfcl_queue(rt), o[0].mem, &seven, 4, 0, 12 * rows, 0, NULL, NULL), CL_SUCCESS);
    const float two = 2.0f;
    assert_int_equal(clEnqueueFillBuffer(dfcl_queue(rt), o[1].mem, &two, 4, 0, 16, 0, NULL, NULL), CL_SUCCESS);
    dfcl_outs_collect(rt, o, 1, &rc); /* only the first; the second is not read */
    dfcl_finish(rt, &rc);
    dfcl_outs_release(o, 2);
    assert_int_equal(rc, CL_SUCCESS);
    assert_null(o[0].view);
    for (size_t r = 0; r < rows; ++r) {
      const float *row = (const float *)(dst + r * cases[c].stride);
      for (int i = 0; i < 3; ++i) assert_true(row[i] == 7.0f);
      if (cases[c].stride == 16) assert_true(row[3] == -1.0f); /* the gap is not touched */
    }
    dfcl_mem_release(&dev2);
  }
  /* Above the buffer cap the output is not wrapped: the owner's own
   * buffer, created through dfcl_buffer, is what reports the limit. */
  dfcl_set_zero_copy(rt, 1);
  if (dfcl_zero_copy(rt)) {
    const uint64_t cap = dfcl_max_alloc(rt);
    dfcl_set_max_alloc(rt, 12 * rows - 4);
    dfcl_out o = {.dev = dev, .dst = host, .elem = 12, .rows = rows, .stride = 12};
    dfcl_outs_bind(rt, &o, 1, &rc);
    assert_int_equal(rc, CL_SUCCESS);
    assert_null(o.view);
    assert_ptr_equal(o.mem, dev);
    dfcl_set_max_alloc(rt, cap);
  }
  /* A buffer creation failure is reported, with nothing left to release. */
  dfcl_set_zero_copy(rt, 1);
  if (dfcl_zero_copy(rt)) {
    dfcl_out o = {.dev = dev, .dst = host, .elem = 12, .rows = rows, .stride = 12};
    dfcl_fault_set(DFCL_FAULT_ALLOC, 1);
    dfcl_outs_bind(rt, &o, 1, &rc);
    assert_int_equal(rc, CL_MEM_OBJECT_ALLOCATION_FAILURE);
    assert_null(o.view);
    dfcl_fault_set(DFCL_FAULT_ALLOC, 0);
    dfcl_outs_release(&o, 1);
  }
  free(host), free(host2);
  dfcl_mem_release(&dev);
  dfcl_runtime_destroy(rt);
}

/* Copies kernels/ into a temp dir with `from` replaced by `to` in `file`. */
static void sabotaged_kernel_dir(char *dir, size_t size, const char *file, const char *from, const char *to) {
  snprintf(dir, size, "/tmp/libdeform-test-kernels-XXXXXX");
  assert_non_null(mkdtemp(dir));
  const char *names[] = {"lanes.clh", "skin_common.clh", "skin_lbs.cl", "skin_dqs.cl"};
  for (size_t i = 0; i < 4; ++i) {
    char src[512], dst[512];
    snprintf(src, sizeof src, "kernels/%s", names[i]);
    snprintf(dst, sizeof dst, "%s/%s", dir, names[i]);
    FILE *f = fopen(src, "rb");
    assert_non_null(f);
    static char buf[1 << 16];
    size_t len = fread(buf, 1, sizeof buf - 1, f);
    buf[len] = 0;
    fclose(f);
    FILE *g = fopen(dst, "wb");
    assert_non_null(g);
    char *hit = strcmp(names[i], file) == 0 ? strstr(buf, from) : NULL;
    if (strcmp(names[i], file) == 0) assert_non_null(hit);
    if (hit) {
      fwrite(buf, 1, (size_t)(hit - buf), g);
      fputs(to, g);
      fputs(hit + strlen(from), g);
    } else {
      fputs(buf, g);
    }
    fclose(g);
  }
}

static void remove_dir(const char *dir) {
  const char *names[] = {"lanes.clh", "skin_common.clh", "skin_lbs.cl", "skin_dqs.cl"};
  char p[512];
  for (size_t i = 0; i < 4; ++i) {
    snprintf(p, sizeof p, "%s/%s", dir, names[i]);
    unlink(p);
  }
  rmdir(dir);
}

/* A kernel that is wrong for one vertex is caught by check mode, which
 * names that vertex. Also exercises DF_KERNEL_DIR. */
static void test_check_mode_catches_wrong_kernel(void **state) {
  (void)state;
  if (access("kernels/skin_lbs.cl", R_OK) != 0) skip(); /* needs the source tree as cwd */
  char dir[256];
  sabotaged_kernel_dir(dir, sizeof dir, "skin_lbs.cl", "vstore3(affine_apply(a, load_vec3(v, rest_positions)).xyz,",
                       "vstore3(affine_apply(a, load_vec3(v, rest_positions)).xyz + (v == 5u ? 0.01f : 0.0f),");
  setenv("DF_KERNEL_DIR", dir, 1);
  df_context *ctx = tu_context(DF_BACKEND_OPENCL, DF_CONTEXT_CHECK);
  tu_rig rig;
  tu_rig_random(&rig, 64, 2, 4);
  float mats[48];
  tu_random_pose(mats, 4, 0);
  df_skin_desc d = tu_rig_desc(&rig, DF_SKIN_LBS, 0, 0);
  df_skin *s;
  assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
  float *out = tu_poisoned(3 * 64);
  df_skin_output o = {{out, 64 * 12, 0}, {0}, {0}};
  assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o),
                   DF_ERR_CHECK_MISMATCH);
  assert_non_null(strstr(df_last_error(ctx), "vertex 5 "));
  df_skin_info info;
  df_skin_get_info(s, &info);
  assert_int_equal(info.last_check_worst_vertex, 5);
  assert_true(fabs(info.last_check_error - 0.01 * sqrt(3.0)) < 1e-4);
  /* DQS from the same (untouched) directory passes. */
  if (!tu_no_dqs()) {
    assert_int_equal(df_skin_set_method(s, DF_SKIN_DQS), DF_OK);
    assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o), DF_OK);
  }
  df_skin_destroy(s);
  free(out);
  tu_rig_free(&rig);
  df_context_destroy(ctx);
  /* A broken kernel source gives DF_ERR_KERNEL_BUILD with the log. */
  remove_dir(dir);
  sabotaged_kernel_dir(dir, sizeof dir, "skin_lbs.cl", "a = cols_madd(a, weights[k],",
                       "a = cols_madd(a, weights[k] +,");
  setenv("DF_KERNEL_DIR", dir, 1);
  ctx = tu_context(DF_BACKEND_OPENCL, 0);
  tu_rig_random(&rig, 8, 2, 4);
  d = tu_rig_desc(&rig, DF_SKIN_LBS, 0, 0);
  assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
  out = tu_poisoned(3 * 8);
  o.positions = (df_view_mut){out, 8 * 12, 0};
  assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &o),
                   DF_ERR_KERNEL_BUILD);
  assert_non_null(strstr(df_last_error(ctx), "-DINFLUENCES=2"));
  df_skin_destroy(s);
  free(out);
  tu_rig_free(&rig);
  df_context_destroy(ctx);
  unsetenv("DF_KERNEL_DIR");
  remove_dir(dir);
}

/* A buffer above the device's CL_DEVICE_MAX_MEM_ALLOC_SIZE is refused
 * with DF_ERR_LIMIT naming both sizes (the cap lowered here to 64 KiB, so
 * a 10 000-vertex skin's 120 kB positions are too large), and a job that
 * fits runs. */
static void test_max_alloc(void **state) {
  (void)state;
  df_context *ctx = tu_context(DF_BACKEND_OPENCL, DF_CONTEXT_QUIET);
  assert_true(dfcl_max_alloc(ctx->cl) > 0);
  dfcl_set_max_alloc(ctx->cl, 65536);
  tu_rig big, small;
  tu_rig_random(&big, 10000, 2, 3);
  tu_rig_random(&small, 1000, 2, 3);
  df_skin_desc d = tu_rig_desc(&big, DF_SKIN_LBS, 0, 0);
  df_skin *s = NULL;
  assert_int_equal(df_skin_create(ctx, &d, &s), DF_ERR_LIMIT);
  assert_null(s);
  const char *msg = df_last_error(ctx);
  assert_non_null(strstr(msg, "a buffer of 120000 bytes is above the device's CL_DEVICE_MAX_MEM_ALLOC_SIZE (65536)"));
  d = tu_rig_desc(&small, DF_SKIN_LBS, 0, 0);
  assert_int_equal(df_skin_create(ctx, &d, &s), DF_OK);
  df_skin_destroy(s);
  tu_rig_free(&big), tu_rig_free(&small);
  df_context_destroy(ctx);
}

int main(void) {
  tu_seed_init();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_error_strings),
      cmocka_unit_test(test_device_selection),
      cmocka_unit_test(test_public_device_list),
      cmocka_unit_test(test_context_device_errors),
      cmocka_unit_test(test_program_cache_and_build_log),
      cmocka_unit_test(test_event_timing),
      cmocka_unit_test(test_outputs_in_place),
      cmocka_unit_test(test_check_mode_catches_wrong_kernel),
      cmocka_unit_test(test_max_alloc),
  };
  return TU_RUN_GROUP("cl", tests, NULL, NULL);
}
