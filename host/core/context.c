/* Context: backend selection, device, error messages, shared helpers. */
#include "core/internal.h"

#include <ctype.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

static _Thread_local char creation_error[DF_ERROR_CAPACITY];

const char *df_status_string(df_status s) {
  static const char *const names[DF_STATUS_COUNT_] = {
      "DF_OK", "DF_ERR_INVALID_ARGUMENT", "DF_ERR_OUT_OF_MEMORY", "DF_ERR_SIZE_OVERFLOW",
      "DF_ERR_STRIDE_TOO_SMALL", "DF_ERR_BUFFER_TOO_SMALL", "DF_ERR_NON_FINITE", "DF_ERR_JOINT_INDEX",
      "DF_ERR_NEGATIVE_WEIGHT", "DF_ERR_ZERO_WEIGHTS", "DF_ERR_DUPLICATE_JOINT", "DF_ERR_UNSUPPORTED",
      "DF_ERR_NO_DEVICE", "DF_ERR_OPENCL", "DF_ERR_KERNEL_BUILD", "DF_ERR_CHECK_MISMATCH", "DF_ERR_IO",
      "DF_ERR_NOT_CONVERGED", "DF_ERR_LIMIT"};
  if ((int)s < 0 || s >= DF_STATUS_COUNT_) return "DF_ERR_UNKNOWN_STATUS";
  return names[s];
}

df_status df_fail(df_context *ctx, df_status status, const char *fmt, ...) {
  char *buf = ctx ? ctx->error : creation_error;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(buf, DF_ERROR_CAPACITY, fmt, ap);
  va_end(ap);
  return status;
}

const char *df_last_error(const df_context *ctx) { return ctx ? ctx->error : creation_error; }

int df_mul_ok(size_t a, size_t b, size_t *out) {
  if (a != 0 && b > SIZE_MAX / a) return 0;
  *out = a * b;
  return 1;
}

df_status df_check_index32(df_context *ctx, const char *who, const char *what, size_t count, size_t per) {
  const size_t max = UINT32_MAX / (per ? per : 1);
  if (count <= max) return DF_OK;
  return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "%s: %zu %s (at most %zu: 32-bit device indices)", who, count, what, max);
}

df_status df_check_view(df_context *ctx, const char *name, const void *data, size_t size, size_t stride,
                        size_t count, size_t elem, size_t *stride_out) {
  if (stride == 0) stride = elem;
  if (stride < elem)
    return df_fail(ctx, DF_ERR_STRIDE_TOO_SMALL, "%s: stride %zu bytes is smaller than its element (%zu bytes)",
                   name, stride, elem);
  *stride_out = stride;
  if (count == 0) return DF_OK;
  size_t span;
  if (!df_mul_ok(stride, count - 1, &span) || span > SIZE_MAX - elem)
    return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "%s: stride %zu x (count %zu - 1) + %zu overflows size_t", name,
                   stride, count, elem);
  span += elem;
  if (!data) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: data is NULL for %zu elements", name, count);
  if (size < span)
    return df_fail(ctx, DF_ERR_BUFFER_TOO_SMALL,
                   "%s: size %zu bytes is below stride %zu x (count %zu - 1) + %zu = %zu bytes", name, size, stride,
                   count, elem, span);
  return DF_OK;
}

double df_now_ms(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static int env_flag(const char *name) {
  const char *v = getenv(name);
  return v && v[0] && strcmp(v, "0") != 0 && strcasecmp(v, "false") != 0 && strcasecmp(v, "no") != 0;
}

/* The environment switches, once: later changes to the environment do not
 * reach a context made before them. */
static void read_switches(df_context *ctx) {
  static const char *const names[DF_SHAPE_COUNT_] = {"DF_ARAP_KERNEL", "DF_RBF_KERNEL", "DF_RIG_KERNEL",
                                                     "DF_SPARSE_KERNEL", "DF_FFD_KERNEL",  "DF_COR_KERNEL",
                                                     "DF_SKIN_KERNEL"};
  for (int i = 0; i < DF_SHAPE_COUNT_; ++i) {
    const char *v = getenv(names[i]);
    snprintf(ctx->shape[i], sizeof ctx->shape[i], "%s", v ? v : "");
  }
  const char *ls = getenv("DF_LOCAL_SIZE");
  if (ls && *ls) {
    char *end;
    unsigned long l = strtoul(ls, &end, 10);
    snprintf(ctx->local_size_text, sizeof ctx->local_size_text, "%s", ls);
    if (*end || l > DF_MAX_LOCAL_SIZE || strlen(ls) >= sizeof ctx->local_size_text) ctx->local_size_bad = 1;
    else ctx->local_size = (size_t)l;
  }
}

df_status df_context_create(const df_context_options *options, df_context **out) {
  df_context_options opt = {0};
  if (options) opt = *options;
  if (!out) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "df_context_create: out is NULL");
  *out = NULL;
  creation_error[0] = '\0';
  if ((int)opt.backend < DF_BACKEND_AUTO || opt.backend > DF_BACKEND_REFERENCE)
    return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "options.backend: unknown value %d", (int)opt.backend);

  const char *env_backend = getenv("DF_BACKEND");
  if (env_backend && env_backend[0]) {
    if (strcasecmp(env_backend, "auto") == 0) opt.backend = DF_BACKEND_AUTO;
    else if (strcasecmp(env_backend, "opencl") == 0 || strcasecmp(env_backend, "cl") == 0) opt.backend = DF_BACKEND_OPENCL;
    else if (strcasecmp(env_backend, "reference") == 0 || strcasecmp(env_backend, "ref") == 0)
      opt.backend = DF_BACKEND_REFERENCE;
    else
      return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "DF_BACKEND='%s': expected auto, opencl or reference",
                     env_backend);
  }
  if (env_flag("DF_CHECK")) opt.flags |= DF_CONTEXT_CHECK;
  const char *device = opt.device;
  if (!device || !device[0]) device = getenv("DF_DEVICE");

  df_context *ctx = calloc(1, sizeof *ctx);
  if (!ctx) return df_fail(NULL, DF_ERR_OUT_OF_MEMORY, "df_context_create: out of memory");
  ctx->flags = opt.flags;
  read_switches(ctx);

  if (opt.backend != DF_BACKEND_REFERENCE) {
    dfcl_device_desc dev;
    char err[1024] = "";
    cl_int rc = dfcl_select_device(device, &dev, err, sizeof err);
    if (rc == CL_SUCCESS) rc = dfcl_runtime_create(&dev, &ctx->cl, err, sizeof err);
    if (rc == CL_SUCCESS) {
      ctx->backend = DF_BACKEND_OPENCL;
      snprintf(ctx->device_name, sizeof ctx->device_name, "%s / %s", dev.platform_name, dev.device_name);
    } else if (opt.backend == DF_BACKEND_OPENCL || rc == DFCL_BAD_DEVICE_SPEC || (device && device[0])) {
      /* Explicit OpenCL, or an explicit device that cannot be had: an error, not a silent fallback. */
      df_status st = (rc == DFCL_NO_DEVICE || rc == DFCL_BAD_DEVICE_SPEC) ? DF_ERR_NO_DEVICE : DF_ERR_OPENCL;
      free(ctx);
      return df_fail(NULL, st, "OpenCL backend: %s", err);
    } else {
      if (!(opt.flags & DF_CONTEXT_QUIET))
        fprintf(stderr, "libdeform: %s; using the reference backend\n", err);
    }
  }
  if (!ctx->cl) {
    ctx->backend = DF_BACKEND_REFERENCE;
    snprintf(ctx->device_name, sizeof ctx->device_name, "reference (CPU, double)");
    if (ctx->flags & DF_CONTEXT_CHECK) {
      /* Check mode compares OpenCL against the reference; on the reference itself it is a no-op. */
      ctx->flags &= ~(uint32_t)DF_CONTEXT_CHECK;
    }
  }
  *out = ctx;
  return DF_OK;
}

void df_context_destroy(df_context *ctx) {
  if (!ctx) return;
  dfcl_runtime_destroy(ctx->cl);
  free(ctx);
}

df_status df_context_get_info(const df_context *ctx, df_context_info *info) {
  if (!ctx || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = (df_context_info){ctx->backend, ctx->device_name, ctx->flags};
  return DF_OK;
}
const char *df_context_device_name(const df_context *ctx) { return ctx->device_name; }

int df_use_cpu_kernel(df_context *ctx, df_shape_switch which, const char *other) {
  const char *force = ctx->shape[which];
  if (*force) return strcmp(force, other) != 0;
  return (dfcl_device_type(ctx->cl) & CL_DEVICE_TYPE_CPU) != 0;
}

static df_status cl_status(cl_int rc) {
  return rc == CL_BUILD_PROGRAM_FAILURE || rc == DFCL_SOURCE_NOT_FOUND ? DF_ERR_KERNEL_BUILD : DF_ERR_OPENCL;
}

/* After a failure nothing the caller owns may still be in flight: a
 * non-blocking write from a host table or a read into an output would
 * otherwise land after the caller freed it (found by DF_FAULT under ASan:
 * a skin destroyed after a failed launch, its joint table still being
 * copied by PoCL). */
static void drain(df_context *ctx) {
  if (!ctx || !ctx->cl) return;
  cl_int ignored = CL_SUCCESS;
  dfcl_finish(ctx->cl, &ignored);
}

df_status df_cl_fail(df_context *ctx, cl_int rc, const char *who, const char *what) {
  drain(ctx);
  if (rc == DFCL_TOO_LARGE && ctx && ctx->cl)
    return df_fail(ctx, DF_ERR_LIMIT, "%s: %s: a buffer of %llu bytes is above the device's CL_DEVICE_MAX_MEM_ALLOC_SIZE (%llu)",
                   who, what, (unsigned long long)dfcl_last_too_large(ctx->cl),
                   (unsigned long long)dfcl_max_alloc(ctx->cl));
  return df_fail(ctx, cl_status(rc), "%s: %s failed: %s (%d)", who, what, dfcl_error_string(rc), (int)rc);
}

df_status df_cl_fail_err(df_context *ctx, cl_int rc, const char *who, const char *err) {
  drain(ctx);
  return df_fail(ctx, cl_status(rc), "%s: %s", who, err);
}

df_status df_device_list(const char *device, df_device_info *out, uint32_t max, uint32_t *count) {
  if (!count || (max && !out)) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "df_device_list: NULL count or out");
  unsigned n = dfcl_list_devices(NULL, 0);
  *count = n;
  if (n == 0 || max == 0) return DF_OK;
  dfcl_device_desc *all = calloc(n, sizeof *all);
  if (!all) return df_fail(NULL, DF_ERR_OUT_OF_MEMORY, "df_device_list: out of memory");
  n = dfcl_list_devices(all, n);
  const char *spec = device ? device : getenv("DF_DEVICE");
  dfcl_device_desc pick;
  char err[512];
  cl_int rc = dfcl_select_device(spec, &pick, err, sizeof err);
  for (unsigned i = 0; i < n && i < max; ++i) {
    const dfcl_device_desc *d = &all[i];
    df_device_info *o = &out[i];
    memset(o, 0, sizeof *o);
    o->platform = d->platform_index, o->device = d->device_index;
    snprintf(o->platform_name, sizeof o->platform_name, "%s", d->platform_name);
    snprintf(o->name, sizeof o->name, "%s", d->device_name);
    snprintf(o->version, sizeof o->version, "%s", d->version);
    o->gpu = (d->type & CL_DEVICE_TYPE_GPU) != 0, o->cpu = (d->type & CL_DEVICE_TYPE_CPU) != 0;
    o->compute_units = d->compute_units;
    o->global_mem_bytes = d->global_mem_bytes;
    o->fp64 = d->has_fp64;
    o->chosen = rc == CL_SUCCESS && d->device == pick.device;
  }
  *count = n;
  free(all);
  return rc == CL_SUCCESS ? DF_OK : df_fail(NULL, DF_ERR_NO_DEVICE, "%s", err);
}
