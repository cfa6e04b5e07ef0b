/* Views at the API's edge: a run's strided input and output views turned
 * into the packed arrays the methods work on (packed views are used in
 * place; strided ones through a packed copy). */
#include "core/internal.h"

#include <string.h>

df_status df_view_in(df_context *ctx, const char *name, const df_view *v, size_t count, size_t elem,
                     const void **data, void **copy) {
  *data = NULL, *copy = NULL;
  size_t stride;
  df_status st = df_check_view(ctx, name, v->data, v->size, v->stride, count, elem, &stride);
  if (st) return st;
  if (count == 0 || stride == elem) return *data = v->data, DF_OK;
  char *p = malloc(count * elem); /* df_check_view: count * stride fits, so count * elem does */
  if (!p) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory packing %zu elements", name, count);
  for (size_t i = 0; i < count; ++i) memcpy(p + i * elem, (const char *)v->data + i * stride, elem);
  *data = p, *copy = p;
  return DF_OK;
}

df_status df_view_out(df_context *ctx, const char *name, const df_view_mut *v, size_t count, size_t elem, void **data,
                      void **scratch) {
  *data = NULL, *scratch = NULL;
  size_t stride;
  df_status st = df_check_view(ctx, name, v->data, v->size, v->stride, count, elem, &stride);
  if (st) return st;
  if (count == 0 || stride == elem) return *data = v->data, DF_OK;
  if (!(*scratch = malloc(count * elem)))
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %zu elements", name, count);
  *data = *scratch;
  return DF_OK;
}

void df_view_out_done(const df_view_mut *v, size_t count, size_t elem, void *scratch, int ok) {
  if (scratch && ok) {
    const size_t stride = v->stride ? v->stride : elem;
    for (size_t i = 0; i < count; ++i) memcpy((char *)v->data + i * stride, (const char *)scratch + i * elem, elem);
  }
  free(scratch);
}
