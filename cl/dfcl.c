/* dfcl — OpenCL runtime layer. See dfcl.h for the contracts. */
#include "dfcl.h"

#include <ctype.h>
#include <stdatomic.h>
#include <threads.h>
#include <stdarg.h>
#include <stdio.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static void set_err(char *err, size_t err_size, const char *fmt, ...) {
  if (!err || err_size == 0) return;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(err, err_size, fmt, ap);
  va_end(ap);
}

const char *dfcl_error_string(cl_int code) {
  switch (code) {
#define E(x) case x: return #x;
    E(CL_SUCCESS) E(CL_DEVICE_NOT_FOUND) E(CL_DEVICE_NOT_AVAILABLE) E(CL_COMPILER_NOT_AVAILABLE)
    E(CL_MEM_OBJECT_ALLOCATION_FAILURE) E(CL_OUT_OF_RESOURCES) E(CL_OUT_OF_HOST_MEMORY)
    E(CL_PROFILING_INFO_NOT_AVAILABLE) E(CL_MEM_COPY_OVERLAP) E(CL_IMAGE_FORMAT_MISMATCH)
    E(CL_IMAGE_FORMAT_NOT_SUPPORTED) E(CL_BUILD_PROGRAM_FAILURE) E(CL_MAP_FAILURE)
    E(CL_MISALIGNED_SUB_BUFFER_OFFSET) E(CL_EXEC_STATUS_ERROR_FOR_EVENTS_IN_WAIT_LIST)
    E(CL_COMPILE_PROGRAM_FAILURE) E(CL_LINKER_NOT_AVAILABLE) E(CL_LINK_PROGRAM_FAILURE)
    E(CL_DEVICE_PARTITION_FAILED) E(CL_KERNEL_ARG_INFO_NOT_AVAILABLE)
    E(CL_INVALID_VALUE) E(CL_INVALID_DEVICE_TYPE) E(CL_INVALID_PLATFORM) E(CL_INVALID_DEVICE)
    E(CL_INVALID_CONTEXT) E(CL_INVALID_QUEUE_PROPERTIES) E(CL_INVALID_COMMAND_QUEUE)
    E(CL_INVALID_HOST_PTR) E(CL_INVALID_MEM_OBJECT) E(CL_INVALID_IMAGE_FORMAT_DESCRIPTOR)
    E(CL_INVALID_IMAGE_SIZE) E(CL_INVALID_SAMPLER) E(CL_INVALID_BINARY) E(CL_INVALID_BUILD_OPTIONS)
    E(CL_INVALID_PROGRAM) E(CL_INVALID_PROGRAM_EXECUTABLE) E(CL_INVALID_KERNEL_NAME)
    E(CL_INVALID_KERNEL_DEFINITION) E(CL_INVALID_KERNEL) E(CL_INVALID_ARG_INDEX)
    E(CL_INVALID_ARG_VALUE) E(CL_INVALID_ARG_SIZE) E(CL_INVALID_KERNEL_ARGS)
    E(CL_INVALID_WORK_DIMENSION) E(CL_INVALID_WORK_GROUP_SIZE) E(CL_INVALID_WORK_ITEM_SIZE)
    E(CL_INVALID_GLOBAL_OFFSET) E(CL_INVALID_EVENT_WAIT_LIST) E(CL_INVALID_EVENT)
    E(CL_INVALID_OPERATION) E(CL_INVALID_GL_OBJECT) E(CL_INVALID_BUFFER_SIZE)
    E(CL_INVALID_MIP_LEVEL) E(CL_INVALID_GLOBAL_WORK_SIZE) E(CL_INVALID_PROPERTY)
    E(CL_INVALID_IMAGE_DESCRIPTOR) E(CL_INVALID_COMPILER_OPTIONS) E(CL_INVALID_LINKER_OPTIONS)
    E(CL_INVALID_DEVICE_PARTITION_COUNT)
    E(DFCL_NO_DEVICE) E(DFCL_BAD_DEVICE_SPEC) E(DFCL_SOURCE_NOT_FOUND) E(DFCL_TOO_LARGE)
#undef E
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR (no OpenCL platform / ICD installed)";
    default: return "unknown OpenCL error";
  }
}

/* --------------------------------------------------------- fault injection */

/* Per kind: the call that fails (0: none) and the calls seen since the
 * last dfcl_fault_set; atomics, since contexts may live in several threads. */
static atomic_long fault_at[DFCL_FAULT_KINDS], fault_seen[DFCL_FAULT_KINDS];
static atomic_int fault_fired;
static once_flag fault_once = ONCE_FLAG_INIT;
static const char *const fault_names[DFCL_FAULT_KINDS] = {"build", "alloc", "enqueue", "read"};

static void fault_from_env(void) {
  const char *e = getenv("DF_FAULT");
  if (!e || !*e) return;
  for (int k = 0; k < DFCL_FAULT_KINDS; ++k) {
    size_t n = strlen(fault_names[k]);
    char *end;
    if (!strncmp(e, fault_names[k], n) && e[n] == ':') {
      long at = strtol(e + n + 1, &end, 10);
      if (*end == '\0' && at > 0) atomic_store(&fault_at[k], at);
    }
  }
}

void dfcl_fault_set(dfcl_fault kind, long n) {
  call_once(&fault_once, fault_from_env);
  for (int k = 0; k < DFCL_FAULT_KINDS; ++k) atomic_store(&fault_seen[k], 0);
  atomic_store(&fault_fired, 0);
  if ((int)kind >= 0 && kind < DFCL_FAULT_KINDS) {
    for (int k = 0; k < DFCL_FAULT_KINDS; ++k) atomic_store(&fault_at[k], 0);
    atomic_store(&fault_at[kind], n > 0 ? n : 0);
  }
}

long dfcl_fault_seen(dfcl_fault kind) { return (int)kind >= 0 && kind < DFCL_FAULT_KINDS ? atomic_load(&fault_seen[kind]) : 0; }
int dfcl_fault_fired(void) { return atomic_load(&fault_fired); }

/* Counts one call of `kind`; 1 when it is the one to fail. */
static int fault(dfcl_fault kind) {
  call_once(&fault_once, fault_from_env);
  long seen = atomic_fetch_add(&fault_seen[kind], 1) + 1, at = atomic_load(&fault_at[kind]);
  if (at == 0 || seen != at) return 0;
  atomic_store(&fault_fired, 1);
  return 1;
}

/* ---------------------------------------------------------------- devices */

unsigned dfcl_list_devices(dfcl_device_desc *out, unsigned max) {
  cl_uint np = 0;
  if (clGetPlatformIDs(0, NULL, &np) != CL_SUCCESS || np == 0) return 0;
  cl_platform_id *plats = calloc(np, sizeof *plats);
  if (!plats) return 0;
  unsigned total = 0;
  if (clGetPlatformIDs(np, plats, NULL) == CL_SUCCESS) {
    for (cl_uint p = 0; p < np; ++p) {
      cl_uint nd = 0;
      if (clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, 0, NULL, &nd) != CL_SUCCESS || nd == 0) continue;
      cl_device_id *devs = calloc(nd, sizeof *devs);
      if (!devs) continue;
      if (clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, nd, devs, NULL) == CL_SUCCESS) {
        for (cl_uint d = 0; d < nd; ++d, ++total) {
          if (!out || total >= max) continue;
          dfcl_device_desc *o = &out[total];
          memset(o, 0, sizeof *o);
          o->platform_index = p;
          o->device_index = d;
          o->platform = plats[p];
          o->device = devs[d];
          clGetPlatformInfo(plats[p], CL_PLATFORM_NAME, sizeof o->platform_name - 1, o->platform_name, NULL);
          clGetDeviceInfo(devs[d], CL_DEVICE_NAME, sizeof o->device_name - 1, o->device_name, NULL);
          clGetDeviceInfo(devs[d], CL_DEVICE_VERSION, sizeof o->version - 1, o->version, NULL);
          clGetDeviceInfo(devs[d], CL_DEVICE_TYPE, sizeof o->type, &o->type, NULL);
          cl_uint cu = 0;
          clGetDeviceInfo(devs[d], CL_DEVICE_MAX_COMPUTE_UNITS, sizeof cu, &cu, NULL);
          o->compute_units = cu;
          cl_ulong gm = 0;
          clGetDeviceInfo(devs[d], CL_DEVICE_GLOBAL_MEM_SIZE, sizeof gm, &gm, NULL);
          o->global_mem_bytes = gm;
          cl_device_fp_config fp = 0;
          clGetDeviceInfo(devs[d], CL_DEVICE_DOUBLE_FP_CONFIG, sizeof fp, &fp, NULL);
          o->has_fp64 = fp != 0;
          cl_ulong ma = 0;
          clGetDeviceInfo(devs[d], CL_DEVICE_MAX_MEM_ALLOC_SIZE, sizeof ma, &ma, NULL);
          o->max_alloc_bytes = ma;
        }
      }
      free(devs);
    }
  }
  free(plats);
  return total;
}

/* Case-insensitive substring test. */
static int contains_ci(const char *hay, const char *needle) {
  size_t n = strlen(needle);
  if (n == 0) return 1;
  for (; *hay; ++hay) {
    size_t i = 0;
    while (i < n && hay[i] && tolower((unsigned char)hay[i]) == tolower((unsigned char)needle[i])) ++i;
    if (i == n) return 1;
  }
  return 0;
}

/* Parses "P:D"; returns 1 and the indices when `s` has exactly that shape. */
static int parse_index_spec(const char *s, unsigned *p, unsigned *d) {
  char *end = NULL;
  if (!isdigit((unsigned char)s[0])) return 0;
  unsigned long a = strtoul(s, &end, 10);
  if (*end != ':' || !isdigit((unsigned char)end[1])) return 0;
  unsigned long b = strtoul(end + 1, &end, 10);
  if (*end != '\0') return 0;
  *p = (unsigned)a;
  *d = (unsigned)b;
  return 1;
}

cl_int dfcl_select_device(const char *spec, dfcl_device_desc *out, char *err, size_t err_size) {
  unsigned n = dfcl_list_devices(NULL, 0);
  if (n == 0) {
    set_err(err, err_size, "no OpenCL device: no platform is installed or none has a device "
                           "(install pocl-opencl-icd for the CPU)");
    return DFCL_NO_DEVICE;
  }
  dfcl_device_desc *all = calloc(n, sizeof *all);
  if (!all) {
    set_err(err, err_size, "out of host memory listing devices");
    return CL_OUT_OF_HOST_MEMORY;
  }
  n = dfcl_list_devices(all, n);
  int pick = -1;
  cl_int rc = CL_SUCCESS;
  if (!spec || !spec[0]) {
    for (unsigned i = 0; i < n && pick < 0; ++i)
      if (all[i].type & CL_DEVICE_TYPE_GPU) pick = (int)i;
    for (unsigned i = 0; i < n && pick < 0; ++i)
      if (all[i].type & CL_DEVICE_TYPE_CPU) pick = (int)i;
    if (pick < 0) pick = 0;
  } else if (strchr(spec, ':') && isdigit((unsigned char)spec[0])) {
    unsigned p, d;
    if (!parse_index_spec(spec, &p, &d)) {
      set_err(err, err_size, "DF_DEVICE '%s': expected P:D (two indices) or a name substring", spec);
      rc = DFCL_BAD_DEVICE_SPEC;
    } else {
      for (unsigned i = 0; i < n; ++i)
        if (all[i].platform_index == p && all[i].device_index == d) pick = (int)i;
      if (pick < 0) {
        set_err(err, err_size, "DF_DEVICE '%s': no device %u on platform %u (%u device(s) listed)", spec, d, p, n);
        rc = DFCL_NO_DEVICE;
      }
    }
  } else {
    for (unsigned i = 0; i < n && pick < 0; ++i) {
      char both[260];
      snprintf(both, sizeof both, "%s %s", all[i].platform_name, all[i].device_name);
      if (contains_ci(both, spec)) pick = (int)i;
    }
    if (pick < 0) {
      set_err(err, err_size, "DF_DEVICE '%s' matches no platform or device name (%u device(s) listed)", spec, n);
      rc = DFCL_NO_DEVICE;
    }
  }
  if (pick >= 0 && out) *out = all[pick];
  free(all);
  return rc;
}

/* ---------------------------------------------------------------- runtime */

typedef struct program_entry {
  char *key;           /* options + '\n' + concatenated source text */
  cl_program program;
  struct program_entry *next;
} program_entry;

struct dfcl_runtime {
  dfcl_device_desc desc;
  cl_context context;
  cl_command_queue queue;
  program_entry *programs;
  unsigned builds, hits;
  uint64_t max_alloc, too_large; /* the cap on one buffer; the last request above it */
  int unified, zero_copy;        /* host-unified memory; dfcl_outs_bind writes in place */
};

cl_int dfcl_runtime_create(const dfcl_device_desc *device, dfcl_runtime **out, char *err, size_t err_size) {
  *out = NULL;
  dfcl_runtime *rt = calloc(1, sizeof *rt);
  if (!rt) return CL_OUT_OF_HOST_MEMORY;
  rt->desc = *device;
  rt->max_alloc = device->max_alloc_bytes ? device->max_alloc_bytes : UINT64_MAX;
  cl_int rc = CL_SUCCESS;
  cl_bool unified = CL_FALSE;
  if (clGetDeviceInfo(device->device, CL_DEVICE_HOST_UNIFIED_MEMORY, sizeof unified, &unified, NULL) != CL_SUCCESS)
    unified = CL_FALSE;
  const char *zc = getenv("DF_ZERO_COPY");
  rt->unified = unified == CL_TRUE;
  rt->zero_copy = rt->unified && !(zc && strcmp(zc, "0") == 0);
  cl_context_properties props[] = {CL_CONTEXT_PLATFORM, (cl_context_properties)device->platform, 0};
  rt->context = clCreateContext(props, 1, &device->device, NULL, NULL, &rc);
  if (rc != CL_SUCCESS) {
    set_err(err, err_size, "clCreateContext on '%s': %s", device->device_name, dfcl_error_string(rc));
    goto fail;
  }
  rt->queue = clCreateCommandQueue(rt->context, device->device, CL_QUEUE_PROFILING_ENABLE, &rc);
  if (rc != CL_SUCCESS) {
    set_err(err, err_size, "clCreateCommandQueue on '%s': %s", device->device_name, dfcl_error_string(rc));
    goto fail;
  }
  *out = rt;
  return CL_SUCCESS;
fail:
  dfcl_runtime_destroy(rt);
  return rc;
}

void dfcl_runtime_destroy(dfcl_runtime *rt) {
  if (!rt) return;
  for (program_entry *e = rt->programs, *next; e; e = next) {
    next = e->next;
    clReleaseProgram(e->program);
    free(e->key);
    free(e);
  }
  if (rt->queue) clReleaseCommandQueue(rt->queue);
  if (rt->context) clReleaseContext(rt->context);
  free(rt);
}

cl_context dfcl_context(const dfcl_runtime *rt) { return rt->context; }
cl_command_queue dfcl_queue(const dfcl_runtime *rt) { return rt->queue; }
cl_device_id dfcl_device(const dfcl_runtime *rt) { return rt->desc.device; }
const dfcl_device_desc *dfcl_device_info(const dfcl_runtime *rt) { return &rt->desc; }

void dfcl_program_cache_stats(const dfcl_runtime *rt, unsigned *builds, unsigned *hits) {
  if (builds) *builds = rt->builds;
  if (hits) *hits = rt->hits;
}

/* Reads one kernel source: DF_KERNEL_DIR/name when set, else the embedded copy.
 * Returns a malloc'ed string or NULL with `err` set. */
static char *load_source(const char *name, char *err, size_t err_size) {
  const char *dir = getenv("DF_KERNEL_DIR");
  if (dir && dir[0]) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "rb");
    if (!f) {
      set_err(err, err_size, "DF_KERNEL_DIR: cannot open kernel source '%s'", path);
      return NULL;
    }
    char *buf = NULL;
    long len = -1;
    if (fseek(f, 0, SEEK_END) == 0) len = ftell(f);
    if (len >= 0 && fseek(f, 0, SEEK_SET) == 0 && (buf = malloc((size_t)len + 1)) != NULL) {
      if (fread(buf, 1, (size_t)len, f) != (size_t)len) {
        free(buf);
        buf = NULL;
      } else {
        buf[len] = '\0';
      }
    }
    fclose(f);
    if (!buf) set_err(err, err_size, "DF_KERNEL_DIR: cannot read kernel source '%s'", path);
    return buf;
  }
  for (unsigned i = 0; i < dfcl_embedded_source_count; ++i) {
    if (strcmp(dfcl_embedded_sources[i].name, name) == 0) {
      size_t n = strlen(dfcl_embedded_sources[i].text);
      char *buf = malloc(n + 1);
      if (buf) memcpy(buf, dfcl_embedded_sources[i].text, n + 1);
      else set_err(err, err_size, "out of host memory copying kernel source '%s'", name);
      return buf;
    }
  }
  set_err(err, err_size, "no embedded kernel source named '%s'", name);
  return NULL;
}

cl_int dfcl_program(dfcl_runtime *rt, const char *const *source_names, unsigned source_count,
                    const char *options, cl_program *out, char *err, size_t err_size) {
  *out = NULL;
  if (!options) options = "";
  /* Key = options + sources' text. The device is fixed per runtime. */
  size_t key_len = strlen(options) + 1;
  char **texts = calloc(source_count ? source_count : 1, sizeof *texts);
  if (!texts) return CL_OUT_OF_HOST_MEMORY;
  cl_int rc = CL_SUCCESS;
  for (unsigned i = 0; i < source_count; ++i) {
    texts[i] = load_source(source_names[i], err, err_size);
    if (!texts[i]) {
      rc = DFCL_SOURCE_NOT_FOUND;
      goto done;
    }
    key_len += strlen(texts[i]) + 1;
  }
  char *key = malloc(key_len + 1);
  if (!key) {
    rc = CL_OUT_OF_HOST_MEMORY;
    goto done;
  }
  {
    char *p = key;
    size_t n = strlen(options);
    memcpy(p, options, n);
    p += n;
    *p++ = '\n';
    for (unsigned i = 0; i < source_count; ++i) {
      n = strlen(texts[i]);
      memcpy(p, texts[i], n);
      p += n;
      *p++ = '\n';
    }
    *p = '\0';
  }
  for (program_entry *e = rt->programs; e; e = e->next) {
    if (strcmp(e->key, key) == 0) {
      rt->hits++;
      *out = e->program;
      free(key);
      goto done;
    }
  }
  if (fault(DFCL_FAULT_BUILD)) {
    set_err(err, err_size, "building %s: CL_BUILD_PROGRAM_FAILURE injected by DF_FAULT (build %ld)", source_names[0],
            dfcl_fault_seen(DFCL_FAULT_BUILD));
    free(key);
    rc = CL_BUILD_PROGRAM_FAILURE;
    goto done;
  }
  cl_program prog = clCreateProgramWithSource(rt->context, source_count, (const char **)texts, NULL, &rc);
  if (rc != CL_SUCCESS) {
    set_err(err, err_size, "clCreateProgramWithSource: %s", dfcl_error_string(rc));
    free(key);
    goto done;
  }
  rc = clBuildProgram(prog, 1, &rt->desc.device, options, NULL, NULL);
  if (rc != CL_SUCCESS) {
    size_t log_len = 0;
    clGetProgramBuildInfo(prog, rt->desc.device, CL_PROGRAM_BUILD_LOG, 0, NULL, &log_len);
    char *log = malloc(log_len + 1);
    if (log) {
      log[0] = '\0';
      clGetProgramBuildInfo(prog, rt->desc.device, CL_PROGRAM_BUILD_LOG, log_len, log, NULL);
      log[log_len] = '\0';
    }
    char names[512] = "";
    for (unsigned i = 0; i < source_count; ++i) {
      strncat(names, source_names[i], sizeof names - strlen(names) - 2);
      if (i + 1 < source_count) strncat(names, "+", sizeof names - strlen(names) - 1);
    }
    fprintf(stderr, "libdeform: building %s with options \"%s\" failed (%s); build log:\n%s\n", names, options,
            dfcl_error_string(rc), log ? log : "(no log)");
    set_err(err, err_size, "building %s with options \"%s\" failed (%s): %s", names, options,
            dfcl_error_string(rc), log ? log : "(no log)");
    free(log);
    clReleaseProgram(prog);
    free(key);
    goto done;
  }
  program_entry *e = malloc(sizeof *e);
  if (!e) {
    clReleaseProgram(prog);
    free(key);
    rc = CL_OUT_OF_HOST_MEMORY;
    goto done;
  }
  e->key = key;
  e->program = prog;
  e->next = rt->programs;
  rt->programs = e;
  rt->builds++;
  *out = prog;
done:
  for (unsigned i = 0; i < source_count; ++i) free(texts[i]);
  free(texts);
  return rc;
}

cl_mem dfcl_buffer(dfcl_runtime *rt, cl_mem_flags flags, size_t bytes, const void *host, cl_int *rc) {
  if (*rc != CL_SUCCESS) return NULL;
  if (bytes == 0) {
    bytes = 16;
    host = NULL;
  }
  if (host) flags |= CL_MEM_COPY_HOST_PTR;
  if ((uint64_t)bytes > rt->max_alloc) return rt->too_large = bytes, *rc = DFCL_TOO_LARGE, NULL;
  if (fault(DFCL_FAULT_ALLOC)) return *rc = CL_MEM_OBJECT_ALLOCATION_FAILURE, NULL;
  return clCreateBuffer(rt->context, flags, bytes, (void *)host, rc);
}

uint64_t dfcl_max_alloc(const dfcl_runtime *rt) { return rt->max_alloc; }
void dfcl_set_max_alloc(dfcl_runtime *rt, uint64_t bytes) { rt->max_alloc = bytes; }
uint64_t dfcl_last_too_large(const dfcl_runtime *rt) { return rt->too_large; }

double dfcl_event_ms(cl_event ev) {
  cl_ulong t0 = 0, t1 = 0;
  if (!ev) return -1.0;
  if (clGetEventProfilingInfo(ev, CL_PROFILING_COMMAND_START, sizeof t0, &t0, NULL) != CL_SUCCESS) return -1.0;
  if (clGetEventProfilingInfo(ev, CL_PROFILING_COMMAND_END, sizeof t1, &t1, NULL) != CL_SUCCESS) return -1.0;
  return (double)(t1 - t0) * 1e-6;
}

cl_int dfcl_poison(dfcl_runtime *rt, cl_mem buf, size_t bytes) {
  static int enabled = -1;
  if (enabled < 0) {
    const char *e = getenv("DF_POISON");
    enabled = e && *e && strcmp(e, "0") != 0;
  }
  if (!enabled || !buf || bytes < 4) return CL_SUCCESS;
  if (fault(DFCL_FAULT_ENQUEUE)) return CL_OUT_OF_RESOURCES;
  const cl_float nan = NAN;
  return clEnqueueFillBuffer(dfcl_queue(rt), buf, &nan, sizeof nan, 0, bytes / 4 * 4, 0, NULL, NULL);
}

/* ---------------------------------------------------------------- kernels */

cl_int dfcl_kernels(dfcl_runtime *rt, const char *const *source_names, unsigned source_count, const char *options,
                    const char *const *names, unsigned count, cl_kernel *const *out, char *err, size_t err_size) {
  for (unsigned i = 0; i < count; ++i) *out[i] = NULL;
  cl_program prog;
  cl_int rc = dfcl_program(rt, source_names, source_count, options, &prog, err, err_size);
  for (unsigned i = 0; i < count && rc == CL_SUCCESS; ++i) {
    *out[i] = clCreateKernel(prog, names[i], &rc);
    if (rc != CL_SUCCESS) {
      *out[i] = NULL;
      set_err(err, err_size, "clCreateKernel '%s': %s", names[i], dfcl_error_string(rc));
    }
  }
  if (rc != CL_SUCCESS)
    for (unsigned i = 0; i < count; ++i) dfcl_kernel_release(out[i]);
  return rc;
}

cl_int dfcl_kernel(dfcl_runtime *rt, const char *const *source_names, unsigned source_count, const char *options,
                   const char *name, cl_kernel *out, char *err, size_t err_size) {
  return dfcl_kernels(rt, source_names, source_count, options, &name, 1, &out, err, err_size);
}

void dfcl_kernel_release(cl_kernel *k) {
  if (k && *k) clReleaseKernel(*k);
  if (k) *k = NULL;
}

void dfcl_set_args(cl_kernel k, const dfcl_arg *args, unsigned count, cl_int *rc) {
  for (unsigned i = 0; i < count && *rc == CL_SUCCESS; ++i) *rc = clSetKernelArg(k, i, args[i].size, args[i].value);
}

void dfcl_set_arg(cl_kernel k, unsigned index, dfcl_arg arg, cl_int *rc) {
  if (*rc == CL_SUCCESS) *rc = clSetKernelArg(k, index, arg.size, arg.value);
}

void dfcl_launch(dfcl_runtime *rt, cl_kernel k, size_t global, size_t local, cl_event *ev, cl_int *rc) {
  if (ev) *ev = NULL;
  if (*rc != CL_SUCCESS || global == 0) return;
  if (local) global = (global + local - 1) / local * local;
  if (fault(DFCL_FAULT_ENQUEUE)) {
    *rc = CL_OUT_OF_RESOURCES;
    return;
  }
  *rc = clEnqueueNDRangeKernel(rt->queue, k, 1, NULL, &global, local ? &local : NULL, 0, NULL, ev);
}

void dfcl_launch2(dfcl_runtime *rt, cl_kernel k, const size_t global[2], const size_t *local, cl_event *ev,
                  cl_int *rc) {
  if (ev) *ev = NULL;
  if (*rc != CL_SUCCESS || global[0] == 0 || global[1] == 0) return;
  if (fault(DFCL_FAULT_ENQUEUE)) {
    *rc = CL_OUT_OF_RESOURCES;
    return;
  }
  *rc = clEnqueueNDRangeKernel(rt->queue, k, 2, NULL, global, local, 0, NULL, ev);
}

void dfcl_write(dfcl_runtime *rt, cl_mem buf, int blocking, size_t offset, size_t bytes, const void *src, cl_int *rc) {
  if (*rc != CL_SUCCESS || bytes == 0) return;
  if (fault(DFCL_FAULT_ENQUEUE)) {
    *rc = CL_OUT_OF_RESOURCES;
    return;
  }
  *rc = clEnqueueWriteBuffer(rt->queue, buf, blocking ? CL_TRUE : CL_FALSE, offset, bytes, src, 0, NULL, NULL);
}

void dfcl_read(dfcl_runtime *rt, cl_mem buf, int blocking, size_t offset, size_t bytes, void *dst, cl_int *rc) {
  if (*rc != CL_SUCCESS || bytes == 0) return;
  if (fault(DFCL_FAULT_READ)) {
    *rc = CL_OUT_OF_RESOURCES;
    return;
  }
  *rc = clEnqueueReadBuffer(rt->queue, buf, blocking ? CL_TRUE : CL_FALSE, offset, bytes, dst, 0, NULL, NULL);
}

void dfcl_read_strided(dfcl_runtime *rt, cl_mem buf, size_t elem, size_t rows, void *dst, size_t stride, cl_int *rc) {
  if (*rc != CL_SUCCESS || rows == 0) return;
  if (fault(DFCL_FAULT_READ)) {
    *rc = CL_OUT_OF_RESOURCES;
    return;
  }
  if (stride == elem) {
    *rc = clEnqueueReadBuffer(rt->queue, buf, CL_FALSE, 0, elem * rows, dst, 0, NULL, NULL);
    return;
  }
  size_t origin[3] = {0, 0, 0}, region[3] = {elem, rows, 1};
  *rc = clEnqueueReadBufferRect(rt->queue, buf, CL_FALSE, origin, origin, region, elem, 0, stride, 0, dst, 0, NULL,
                                NULL);
}

int dfcl_zero_copy(const dfcl_runtime *rt) { return rt->zero_copy; }
void dfcl_set_zero_copy(dfcl_runtime *rt, int on) { rt->zero_copy = on && rt->unified; }

static int overlaps(const dfcl_out *a, const dfcl_out *b) {
  if (!a->dst || !b->dst) return 0;
  uintptr_t a0 = (uintptr_t)a->dst, a1 = a0 + a->stride * a->rows;
  uintptr_t b0 = (uintptr_t)b->dst, b1 = b0 + b->stride * b->rows;
  return a0 < b1 && b0 < a1;
}

void dfcl_outs_bind(dfcl_runtime *rt, dfcl_out *o, unsigned n, cl_int *rc) {
  for (unsigned i = 0; i < n; ++i) o[i].mem = o[i].dst ? o[i].dev : NULL, o[i].view = NULL;
  for (unsigned i = 0; i < n && *rc == CL_SUCCESS; ++i) {
    /* over the buffer cap, the owner's path reports the limit (DFCL_TOO_LARGE) */
    int in_place = rt->zero_copy && o[i].dst && o[i].rows && o[i].stride == o[i].elem &&
                   (uintptr_t)o[i].dst % 16 == 0 && (uint64_t)(o[i].elem * o[i].rows) <= rt->max_alloc;
    for (unsigned j = 0; j < n && in_place; ++j) in_place = j == i || !overlaps(&o[i], &o[j]);
    if (!in_place) continue;
    if (fault(DFCL_FAULT_ALLOC)) {
      *rc = CL_MEM_OBJECT_ALLOCATION_FAILURE;
      break;
    }
    o[i].view =
        clCreateBuffer(rt->context, CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, o[i].elem * o[i].rows, o[i].dst, rc);
    if (*rc != CL_SUCCESS) o[i].view = NULL;
    o[i].mem = o[i].view;
  }
}

void dfcl_outs_collect(dfcl_runtime *rt, dfcl_out *o, unsigned n, cl_int *rc) {
  for (unsigned i = 0; i < n && *rc == CL_SUCCESS; ++i) {
    if (!o[i].dst || o[i].rows == 0) continue;
    if (!o[i].view) {
      dfcl_read_strided(rt, o[i].mem, o[i].elem, o[i].rows, o[i].dst, o[i].stride, rc);
      continue;
    }
    if (fault(DFCL_FAULT_READ)) {
      *rc = CL_OUT_OF_RESOURCES;
      break;
    }
    /* OpenCL hands a USE_HOST_PTR buffer's contents to the host only
     * through a map; on a host-unified device it returns dst itself. */
    size_t bytes = o[i].elem * o[i].rows;
    void *p = clEnqueueMapBuffer(rt->queue, o[i].view, CL_FALSE, CL_MAP_READ, 0, bytes, 0, NULL, NULL, rc);
    if (*rc == CL_SUCCESS) *rc = clEnqueueUnmapMemObject(rt->queue, o[i].view, p, 0, NULL, NULL);
  }
}

void dfcl_outs_release(dfcl_out *o, unsigned n) {
  for (unsigned i = 0; i < n; ++i) dfcl_mem_release(&o[i].view);
}

void dfcl_outs_finish(dfcl_runtime *rt, dfcl_out *o, unsigned n, cl_int *rc) {
  dfcl_outs_collect(rt, o, n, rc);
  dfcl_finish(rt, rc);
  dfcl_outs_release(o, n);
}

void dfcl_copy(dfcl_runtime *rt, cl_mem src, cl_mem dst, size_t src_offset, size_t dst_offset, size_t bytes,
               cl_int *rc) {
  if (*rc != CL_SUCCESS || bytes == 0) return;
  if (fault(DFCL_FAULT_ENQUEUE)) {
    *rc = CL_OUT_OF_RESOURCES;
    return;
  }
  *rc = clEnqueueCopyBuffer(rt->queue, src, dst, src_offset, dst_offset, bytes, 0, NULL, NULL);
}

void dfcl_finish(dfcl_runtime *rt, cl_int *rc) {
  cl_int f = clFinish(rt->queue);
  if (*rc == CL_SUCCESS) *rc = f;
}

void dfcl_mem_release(cl_mem *m) {
  if (m && *m) clReleaseMemObject(*m);
  if (m) *m = NULL;
}

double dfcl_event_wait_ms(cl_event *ev) {
  if (!ev || !*ev) return 0;
  clWaitForEvents(1, ev);
  double ms = dfcl_event_ms(*ev);
  dfcl_event_release(ev);
  return ms;
}

void dfcl_event_release(cl_event *e) {
  if (e && *e) clReleaseEvent(*e);
  if (e) *e = NULL;
}

cl_device_type dfcl_device_type(const dfcl_runtime *rt) {
  cl_device_type type = CL_DEVICE_TYPE_CPU;
  clGetDeviceInfo(rt->desc.device, CL_DEVICE_TYPE, sizeof type, &type, NULL);
  return type;
}
