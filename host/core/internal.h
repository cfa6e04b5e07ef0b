/* libdeform internals shared by the host modules. Not installed. */
#ifndef LIBDEFORM_INTERNAL_H
#define LIBDEFORM_INTERNAL_H

#include "deform.h"
#include "dfcl.h"

#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#define DF_ERROR_CAPACITY 4096

/* The kernel-shape overrides a context reads from the environment once,
 * at creation (docs/architecture.md, "Environment"). */
typedef enum df_shape_switch {
  DF_SHAPE_ARAP = 0, /* DF_ARAP_KERNEL: lanes | vertex */
  DF_SHAPE_RBF,      /* DF_RBF_KERNEL: vec8 | tiled */
  DF_SHAPE_RIG,      /* DF_RIG_KERNEL: block | vertex */
  DF_SHAPE_SPARSE,   /* DF_SPARSE_KERNEL: chunks | groups */
  DF_SHAPE_FFD,      /* DF_FFD_KERNEL: lanes | point */
  DF_SHAPE_COR,      /* DF_COR_KERNEL: lanes16 | lanes4 */
  DF_SHAPE_SKIN,     /* DF_SKIN_KERNEL: block | vertex (DQS, direct delta mush) */
  DF_SHAPE_COUNT_
} df_shape_switch;
#define DF_SWITCH_CAPACITY 32
#define DF_MAX_LOCAL_SIZE 65536 /* the largest DF_LOCAL_SIZE taken */

struct df_context {
  df_backend backend;       /* OPENCL or REFERENCE, never AUTO */
  uint32_t flags;
  dfcl_runtime *cl;         /* NULL on the reference backend */
  /* DF_LOCAL_SIZE as read at creation: the work-group size of the skinning
     kernels (0: the runtime's), or the text it had when it was not a size
     (reported by the first skinning run, local_size_bad set) */
  size_t local_size;
  int local_size_bad;
  char local_size_text[DF_SWITCH_CAPACITY];
  char shape[DF_SHAPE_COUNT_][DF_SWITCH_CAPACITY]; /* "" when unset */
  char device_name[300];
  char error[DF_ERROR_CAPACITY];
};

/* Records a message on ctx (or the thread's creation error when ctx is NULL)
 * and returns `status`, so call sites read `return df_fail(ctx, DF_ERR_X, ...)`. */
df_status df_fail(df_context *ctx, df_status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* The one place an OpenCL failure becomes a df_status and a message:
 * "<who>: <what> failed: <CL_ERROR_NAME> (<code>)". DF_ERR_KERNEL_BUILD
 * for a failed build, else DF_ERR_OPENCL. */
df_status df_cl_fail(df_context *ctx, cl_int rc, const char *who, const char *what);
/* The same for a dfcl call that wrote its own message into `err`
 * (a build log, a kernel's name): "<who>: <err>". */
df_status df_cl_fail_err(df_context *ctx, cl_int rc, const char *who, const char *err);
/* The size of the `err` buffer dfcl calls write into. */
#define DF_CL_ERR_CAPACITY (DF_ERROR_CAPACITY - 64)

/* Check mode: OpenCL runs are compared with the reference. */
static inline int df_check_mode(const df_context *ctx) { return (ctx->flags & DF_CONTEXT_CHECK) != 0; }

/* Checks a strided view for `count` elements of `elem` bytes:
 * stride 0 means `elem`; stride < elem -> DF_ERR_STRIDE_TOO_SMALL;
 * stride*(count-1)+elem overflowing -> DF_ERR_SIZE_OVERFLOW;
 * size too small -> DF_ERR_BUFFER_TOO_SMALL. On success *stride_out is the
 * effective stride. `name` names the field in the message. */
df_status df_check_view(df_context *ctx, const char *name, const void *data, size_t size, size_t stride,
                        size_t count, size_t elem, size_t *stride_out);

/* A run's input view of `count` elements of `elem` bytes as a packed
 * array (host/core/views.c): *data is the view's own memory when packed,
 * else a packed copy, also in *copy for the caller to free. Checked by
 * df_check_view first (its errors, naming `name`). */
df_status df_view_in(df_context *ctx, const char *name, const df_view *v, size_t count, size_t elem,
                     const void **data, void **copy);
/* Where a run writes `count` packed elements for output view v: its own
 * memory when packed, else *scratch; df_view_out_done then (when ok)
 * copies the scratch into the strided view, and frees it. */
df_status df_view_out(df_context *ctx, const char *name, const df_view_mut *v, size_t count, size_t elem, void **data,
                      void **scratch);
void df_view_out_done(const df_view_mut *v, size_t count, size_t elem, void *scratch, int ok);

/* Checks a df_mesh before an operation reads it: arrays present, offsets
 * from 0 and non-decreasing, indices below vertex_count; with `triangles`
 * every face has 3 corners, with `finite` every position is finite. */
df_status df_check_mesh(df_context *ctx, const char *what, const df_mesh *m, int triangles, int finite);
/* Indices per vertex the widest mesh kernel forms (ARAP: 3 float4 rows of
 * R, 4 floats of a packed position): df_check_mesh refuses more than
 * UINT32_MAX / 4 vertices. */
#define DF_MESH_INDEX_STRIDE 4

/* Grows *arr (elements of elem bytes, capacity *cap) to hold need, doubling
 * from 8; new elements are zeroed. 0, or -1 (unchanged) out of memory. */
static inline int df_grow(void **arr, size_t need, size_t *cap, size_t elem) {
  if (need <= *cap) return 0;
  size_t c = *cap ? *cap : 8;
  while (c < need) c *= 2;
  void *p = realloc(*arr, c * elem);
  if (!p) return -1;
  memset((char *)p + *cap * elem, 0, (c - *cap) * elem);
  *arr = p, *cap = c;
  return 0;
}

/* a*b into *out; 0 when it overflows. */
int df_mul_ok(size_t a, size_t b, size_t *out);

/* Kernels index with 32-bit unsigned ints (OpenCL C 1.2 on every vendor):
 * an entry point whose kernels form indices up to count * per - 1 refuses
 * a count above UINT32_MAX / per with DF_ERR_SIZE_OVERFLOW, "WHO: COUNT
 * WHAT (at most MAX: 32-bit device indices)", before it reads the data. */
df_status df_check_index32(df_context *ctx, const char *who, const char *what, size_t count, size_t per);

double df_now_ms(void);

/* 64-bit FNV-1a of n bytes, continuing from h (start: DF_FNV1A64_SEED):
 * cache keys and the bake ledger's content hashes (not a cryptographic
 * hash: it detects corruption, not tampering). */
#define DF_FNV1A64_SEED 0xcbf29ce484222325ull
static inline uint64_t df_fnv1a64(uint64_t h, const void *p, size_t n) {
  const unsigned char *b = (const unsigned char *)p;
  for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 0x100000001b3ull;
  return h;
}

/* The whole file, malloc'ed and NUL-terminated (host/fileutil.c). */
df_status df_read_file(df_context *ctx, const char *path, char **data, size_t *size);

/* The next non-empty line of a text format between *p and end, with '#'
 * comments and leading blanks cut, NUL-terminated in place (end[0] must
 * be writable); *line counts the lines passed (1-based numbers for
 * messages). NULL at the end. */
char *df_next_line(char **p, char *end, size_t *line);

#include "output.h"



/* Host work in parallel (host/parallel.c): fn(ctx, k) for every block k
 * below nblocks, the blocks shared in order among up to df_host_threads()
 * threads, the caller's among them. fn must write only what belongs to
 * its block; results that depend on the blocks alone (per-block sums added
 * in block order) are then the same for any thread count. */
void df_parallel_blocks(size_t nblocks, void (*fn)(void *ctx, size_t block), void *ctx);
/* The block size of the solvers' host passes (rows or vertices), how many
 * blocks n items make, and where block k ends. */
#define DF_HOST_BLOCK 4096
static inline size_t df_block_count(size_t n) { return (n + DF_HOST_BLOCK - 1) / DF_HOST_BLOCK; }
static inline size_t df_block_end(size_t block, size_t n) {
  return (block + 1) * DF_HOST_BLOCK < n ? (block + 1) * DF_HOST_BLOCK : n;
}
/* DF_HOST_THREADS when set (1: none besides the caller's), else the online
 * cores; at most 8. Read once. */
int df_host_threads(void);
/* For tests, not thread-safe: use `count` threads from now on (0: the
 * count above again). */
void df_host_threads_set(int count);

/* Which of a kernel's two shapes to run on OpenCL: 1 for the one written
 * for CPU devices (SIMD in vector lanes, PoCL not vectorising across
 * work-items), 0 for the other. The context's copy of the switch's
 * environment variable decides when it was set (its value `other` picks
 * the other shape, anything else the CPU one; the tests run both), else
 * the device type. */
int df_use_cpu_kernel(df_context *ctx, df_shape_switch which, const char *other);

#endif
