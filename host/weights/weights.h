/* The weights wing's private header (host/weights/). */
#ifndef LIBDEFORM_WEIGHTS_WEIGHTS_H
#define LIBDEFORM_WEIGHTS_WEIGHTS_H

#include "core/internal.h"
#include "ref/weights.h"

/* Checks `h` (sorted, every handle present, finite) and gives its
 * per-handle segment offsets (handle_count + 1, malloc'ed). */
df_status df_weights_handle_offsets(df_context *ctx, const char *who, const df_weight_handles *h, uint32_t **offsets);

/* The k-harmonic weights (host/weights/harmonic.c): desc checked, the
 * offsets of its handles. */
df_status df_weights_harmonic(df_context *ctx, const df_weights_desc *desc, const uint32_t *offsets, float *weights,
                              df_weights_report *report);

#endif
