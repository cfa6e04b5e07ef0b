/* dfcl — the OpenCL runtime layer of libdeform.
 *
 * Knows OpenCL and nothing about meshes: device enumeration and selection,
 * one context + in-order profiling queue, programs built from embedded
 * kernel sources (or DF_KERNEL_DIR) with -D options and cached per
 * (device, source text, options), and error strings.
 *
 * Errors: functions return a cl_int (CL_SUCCESS or an OpenCL error code, or
 * one of the DFCL_ codes below) and write a human-readable message into the
 * caller's `err` buffer (may be NULL). Nothing here prints, except where
 * documented.
 */
#ifndef DFCL_H
#define DFCL_H

#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#include <CL/cl.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Codes of this layer's own failures, outside OpenCL's range (-1..-72, -1000s). */
#define DFCL_NO_DEVICE        (-9001) /* no platform/device, or DF_DEVICE matched none */
#define DFCL_BAD_DEVICE_SPEC  (-9002) /* DF_DEVICE text is malformed */
#define DFCL_SOURCE_NOT_FOUND (-9003) /* kernel source name unknown / file unreadable */
#define DFCL_TOO_LARGE        (-9004) /* a buffer beyond the device's CL_DEVICE_MAX_MEM_ALLOC_SIZE */

/* Text for an OpenCL or DFCL error code ("CL_OUT_OF_RESOURCES", ...). Never NULL. */
const char *dfcl_error_string(cl_int code);

/* One OpenCL device as listed by dfcl_list_devices. */
typedef struct dfcl_device_desc {
  unsigned platform_index, device_index;
  cl_platform_id platform;
  cl_device_id device;
  cl_device_type type;
  char platform_name[128];
  char device_name[128];
  char version[128];
  unsigned compute_units;
  uint64_t global_mem_bytes;
  int has_fp64;
  uint64_t max_alloc_bytes; /* CL_DEVICE_MAX_MEM_ALLOC_SIZE */
} dfcl_device_desc;

/* Enumerates every device of every platform, in platform then device order.
 * Writes at most `max` entries to `out` (may be NULL with max 0) and returns
 * the total number found (0 when there is no OpenCL platform at all). */
unsigned dfcl_list_devices(dfcl_device_desc *out, unsigned max);

/* Picks a device. `spec` NULL or "" picks the first GPU, else the first CPU,
 * else the first device of any type. Otherwise `spec` is "P:D" (platform and
 * device indices) or a case-insensitive substring of "platform device"
 * names. Returns CL_SUCCESS, DFCL_NO_DEVICE or DFCL_BAD_DEVICE_SPEC. */
cl_int dfcl_select_device(const char *spec, dfcl_device_desc *out, char *err, size_t err_size);

/* An embedded kernel source file (generated at build time from kernels/). */
typedef struct dfcl_source {
  const char *name;   /* file name, e.g. "skin_lbs.cl" */
  const char *text;
} dfcl_source;
extern const dfcl_source dfcl_embedded_sources[];
extern const unsigned dfcl_embedded_source_count;

typedef struct dfcl_runtime dfcl_runtime;

/* Creates a context and an in-order queue with profiling on the device. */
cl_int dfcl_runtime_create(const dfcl_device_desc *device, dfcl_runtime **out, char *err, size_t err_size);
void dfcl_runtime_destroy(dfcl_runtime *rt);
cl_context dfcl_context(const dfcl_runtime *rt);
cl_command_queue dfcl_queue(const dfcl_runtime *rt);
cl_device_id dfcl_device(const dfcl_runtime *rt);
const dfcl_device_desc *dfcl_device_info(const dfcl_runtime *rt);

/* Returns a built program for the concatenation of the named sources (in
 * order; e.g. {"common.clh", "skin_lbs.cl"}) and the build options. Sources
 * come from DF_KERNEL_DIR when that variable is set, else from the embedded
 * copies. The program is cached in `rt` by device + source text + options;
 * the caller must not release it. On a build failure the message in `err`
 * holds the options and the build log, which is also printed to stderr. */
cl_int dfcl_program(dfcl_runtime *rt, const char *const *source_names, unsigned source_count,
                    const char *options, cl_program *out, char *err, size_t err_size);

/* Number of programs built so far and number of cache hits (for tests). */
void dfcl_program_cache_stats(const dfcl_runtime *rt, unsigned *builds, unsigned *hits);

/* Creates a buffer of `bytes` (copying `host` when non-NULL) and chains
 * errors: does nothing and returns NULL when *rc is already an error, so a
 * run of creations can be checked once. A zero-byte request (an empty
 * array) gets a 16-byte buffer with nothing copied, since OpenCL refuses
 * size 0. */
cl_mem dfcl_buffer(dfcl_runtime *rt, cl_mem_flags flags, size_t bytes, const void *host, cl_int *rc);

/* The largest buffer dfcl_buffer creates: the device's
 * CL_DEVICE_MAX_MEM_ALLOC_SIZE (lowered by tests with
 * dfcl_set_max_alloc); a larger request fails with DFCL_TOO_LARGE, and
 * dfcl_last_too_large says what was asked. */
uint64_t dfcl_max_alloc(const dfcl_runtime *rt);
void dfcl_set_max_alloc(dfcl_runtime *rt, uint64_t bytes);
uint64_t dfcl_last_too_large(const dfcl_runtime *rt);

/* Milliseconds between an event's CL_PROFILING_COMMAND_START and _END, or a
 * negative number when profiling information is unavailable. */
double dfcl_event_ms(cl_event ev);

/* For tests: with DF_POISON=1 in the environment, fills `bytes` of `buf`
 * with NaN (enqueued on rt's queue) so that an output a kernel fails to
 * write cannot pass for a result left over from an earlier run; otherwise
 * does nothing. Returns the enqueue status. */
cl_int dfcl_poison(dfcl_runtime *rt, cl_mem buf, size_t bytes);


/* ---------------------------------------------------------------- kernels
 * Routines outside cl/ never create programs or kernels, set arguments or
 * enqueue by hand: they ask for a kernel by (sources, options, name), set
 * its arguments from one table, and enqueue through the chained calls
 * below. A chained call does nothing when *rc already holds an error, so
 * a sequence is checked once, at its end. */

/* A new kernel `name` of the program built from the named sources with
 * `options` (through dfcl_program's cache). The caller owns it and frees
 * it with dfcl_kernel_release; each owner has its own, since a kernel's
 * arguments are state. Errors as dfcl_program's, or the clCreateKernel
 * code with the kernel's name in `err`. */
cl_int dfcl_kernel(dfcl_runtime *rt, const char *const *source_names, unsigned source_count, const char *options,
                   const char *name, cl_kernel *out, char *err, size_t err_size);
/* Several kernels of one program: out[i] = names[i], all or none. */
cl_int dfcl_kernels(dfcl_runtime *rt, const char *const *source_names, unsigned source_count, const char *options,
                    const char *const *names, unsigned count, cl_kernel *const *out, char *err, size_t err_size);
/* Releases *k (NULL-safe) and sets it to NULL. */
void dfcl_kernel_release(cl_kernel *k);

/* One kernel argument: `size` bytes at `value` (value NULL: local memory). */
typedef struct dfcl_arg {
  size_t size;
  const void *value;
} dfcl_arg;
#define DFCL_MEM(m) ((dfcl_arg){sizeof(cl_mem), &(m)})
#define DFCL_UINT(v) ((dfcl_arg){sizeof(cl_uint), &(cl_uint){(cl_uint)(v)}})
#define DFCL_INT(v) ((dfcl_arg){sizeof(cl_int), &(cl_int){(cl_int)(v)}})
#define DFCL_FLOAT(v) ((dfcl_arg){sizeof(cl_float), &(cl_float){(cl_float)(v)}})
#define DFCL_LOCAL(bytes) ((dfcl_arg){(bytes), NULL})
#define DFCL_VALUE(x) ((dfcl_arg){sizeof(x), &(x)})

/* Sets arguments 0 .. count-1 of k from `args` (chained). */
void dfcl_set_args(cl_kernel k, const dfcl_arg *args, unsigned count, cl_int *rc);
/* Sets argument `index` alone (chained): a kernel whose arguments change
 * at different times (ARAP's handle set). */
void dfcl_set_arg(cl_kernel k, unsigned index, dfcl_arg arg, cl_int *rc);
/* dfcl_set_args from a list: DFCL_ARGS(k, &rc, DFCL_UINT(n), DFCL_MEM(buf)). */
#define DFCL_ARGS(k, rc, ...)                                                                          \
  dfcl_set_args((k), (const dfcl_arg[]){__VA_ARGS__},                                                  \
                (unsigned)(sizeof((const dfcl_arg[]){__VA_ARGS__}) / sizeof(dfcl_arg)), (rc))

/* Enqueues k over `global` work-items in one dimension, rounded up to a
 * multiple of `local` (0: the runtime picks the work-group); global 0
 * enqueues nothing. *ev (ev may be NULL) receives the event, to release
 * with dfcl_event_release. Chained. */
void dfcl_launch(dfcl_runtime *rt, cl_kernel k, size_t global, size_t local, cl_event *ev, cl_int *rc);
/* The same in two dimensions (local NULL: the runtime picks). */
void dfcl_launch2(dfcl_runtime *rt, cl_kernel k, const size_t global[2], const size_t *local, cl_event *ev, cl_int *rc);

/* Buffer transfers on rt's queue (blocking or not), chained. */
void dfcl_write(dfcl_runtime *rt, cl_mem buf, int blocking, size_t offset, size_t bytes, const void *src, cl_int *rc);
void dfcl_read(dfcl_runtime *rt, cl_mem buf, int blocking, size_t offset, size_t bytes, void *dst, cl_int *rc);
/* `rows` packed elements of `elem` bytes from buf into host rows `stride`
 * bytes apart (non-blocking). */
void dfcl_read_strided(dfcl_runtime *rt, cl_mem buf, size_t elem, size_t rows, void *dst, size_t stride, cl_int *rc);
void dfcl_copy(dfcl_runtime *rt, cl_mem src, cl_mem dst, size_t src_offset, size_t dst_offset, size_t bytes,
               cl_int *rc);
/* Kernel outputs the caller receives in its own arrays. Where the device
 * shares the host's memory (CL_DEVICE_HOST_UNIFIED_MEMORY: PoCL and other
 * CPU devices) and an output's rows are packed, the kernel writes the
 * caller's array in place through a CL_MEM_USE_HOST_PTR buffer (no
 * read-back copy; docs/perf.md); otherwise it writes `dev` and the rows are
 * read back. The caller fills dev, dst (NULL: not asked for), elem, rows
 * and stride of each of n outputs, then:
 *   dfcl_outs_bind     picks each one's path and sets .mem, the buffer to
 *                      pass to the kernel (NULL where dst is NULL). Chained.
 *   dfcl_outs_collect  enqueues the read-backs, or the map / unmap that
 *                      makes in-place writes the host's (non-blocking:
 *                      dfcl_finish after, as for reads). Chained.
 *   dfcl_outs_release  releases the views (after dfcl_finish, and on
 *                      error paths too).
 *   dfcl_outs_finish   the end of a run: collect, dfcl_finish, release.
 * In place needs dst aligned to 16 bytes, stride == elem, no more bytes
 * than dfcl_max_alloc, and no overlap with the call's other outputs; the kernel may read what it wrote (the
 * view is CL_MEM_READ_WRITE), never what dst held before. */
typedef struct dfcl_out {
  cl_mem dev;
  void *dst;
  size_t elem, rows, stride;
  cl_mem mem;  /* set by dfcl_outs_bind: the view or dev */
  cl_mem view; /* the buffer over dst, or NULL */
} dfcl_out;
void dfcl_outs_bind(dfcl_runtime *rt, dfcl_out *o, unsigned n, cl_int *rc);
void dfcl_outs_collect(dfcl_runtime *rt, dfcl_out *o, unsigned n, cl_int *rc);
void dfcl_outs_release(dfcl_out *o, unsigned n);
void dfcl_outs_finish(dfcl_runtime *rt, dfcl_out *o, unsigned n, cl_int *rc);
/* Whether dfcl_outs_bind writes in place on this runtime: the device's
 * host-unified memory, unless DF_ZERO_COPY=0 was set when the runtime was
 * created or dfcl_set_zero_copy(rt, 0) was called (tests run both paths;
 * turning it on again needs the host-unified device). */
int dfcl_zero_copy(const dfcl_runtime *rt);
void dfcl_set_zero_copy(dfcl_runtime *rt, int on);

/* Waits for the queue, whatever *rc holds (reads in flight land before a
 * caller frees their memory); keeps the first error. */
void dfcl_finish(dfcl_runtime *rt, cl_int *rc);

/* Waits for *ev, releases it and returns its dfcl_event_ms (0 when *ev is
 * NULL). */
double dfcl_event_wait_ms(cl_event *ev);

/* Fault injection, for tests (docs/reliability.md, "Device faults"):
 * DF_FAULT=build:N, alloc:N, enqueue:N or read:N makes the N-th program
 * build (a cache miss), buffer creation, enqueue (launch, write, copy,
 * fill) or read of the process fail with CL_BUILD_PROGRAM_FAILURE,
 * CL_MEM_OBJECT_ALLOCATION_FAILURE or CL_OUT_OF_RESOURCES. dfcl_fault_set
 * arms kind at its n-th call from now (0: off) and restarts every count;
 * dfcl_fault_seen says how many calls of a kind came since, and
 * dfcl_fault_fired whether the armed one failed. */
typedef enum dfcl_fault {
  DFCL_FAULT_BUILD = 0,
  DFCL_FAULT_ALLOC,
  DFCL_FAULT_ENQUEUE,
  DFCL_FAULT_READ,
  DFCL_FAULT_KINDS
} dfcl_fault;
void dfcl_fault_set(dfcl_fault kind, long n);
long dfcl_fault_seen(dfcl_fault kind);
int dfcl_fault_fired(void);

/* Release and clear (NULL-safe). */
void dfcl_mem_release(cl_mem *m);
void dfcl_event_release(cl_event *e);

/* The device's type (CL_DEVICE_TYPE_CPU, _GPU, ...). */
cl_device_type dfcl_device_type(const dfcl_runtime *rt);

#ifdef __cplusplus
}
#endif
#endif
