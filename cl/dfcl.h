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

/* Milliseconds between an event's CL_PROFILING_COMMAND_START and _END, or a
 * negative number when profiling information is unavailable. */
double dfcl_event_ms(cl_event ev);

/* For tests: with DF_POISON=1 in the environment, fills `bytes` of `buf`
 * with NaN (enqueued on rt's queue) so that an output a kernel fails to
 * write cannot pass for a result left over from an earlier run; otherwise
 * does nothing. Returns the enqueue status. */
cl_int dfcl_poison(dfcl_runtime *rt, cl_mem buf, size_t bytes);

#ifdef __cplusplus
}
#endif
#endif
