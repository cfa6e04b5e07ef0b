/* How a reference computation spreads independent pieces over threads
 * without knowing of any: the caller passes its pool. */
#ifndef LIBDEFORM_REF_PARALLEL_H
#define LIBDEFORM_REF_PARALLEL_H

#include <stddef.h>

/* Runs fn(ctx, k) for every k below count, in any order or at once (the
 * caller's thread pool: host/core's df_parallel_blocks); NULL: in turn. */
typedef void (*df_ref_parallel)(size_t count, void (*fn)(void *ctx, size_t k), void *ctx);

#endif
