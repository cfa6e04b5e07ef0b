/* glTF accessors, checked before they are read: bufferView and buffer
 * ranges with overflow-safe arithmetic, sparse substitution, component
 * decoding into floats, and the loader's warnings (docs/gltf.md). A
 * failure names the element ("accessor 12: ...") and the numbers. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"
#include "ref/xform.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------ warnings */

void df_gltf_warn(df_gltf *g, const char *fmt, ...) {
  if (g->warning_count == g->warning_cap) {
    size_t cap = g->warning_cap ? 2 * g->warning_cap : 8;
    char **w = realloc(g->warnings, cap * sizeof *w);
    if (!w) return; /* a lost warning is not worth failing the load */
    g->warnings = w;
    g->warning_cap = cap;
  }
  char buf[512];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  char *s = malloc(strlen(buf) + 1);
  if (!s) return;
  strcpy(s, buf);
  g->warnings[g->warning_count++] = s;
}

/* ----------------------------------------------------------- accessors */

static size_t component_size(int32_t t) {
  switch (t) {
    case DFIO_GLTF_BYTE: case DFIO_GLTF_UNSIGNED_BYTE: return 1;
    case DFIO_GLTF_SHORT: case DFIO_GLTF_UNSIGNED_SHORT: return 2;
    case DFIO_GLTF_UNSIGNED_INT: case DFIO_GLTF_FLOAT: return 4;
    default: return 0; /* DFIO_GLTF_INT is not allowed in glTF 2.0 accessors */
  }
}

const char *df_gltf_component_name(int32_t t) {
  switch (t) {
    case DFIO_GLTF_BYTE: return "BYTE";
    case DFIO_GLTF_UNSIGNED_BYTE: return "UNSIGNED_BYTE";
    case DFIO_GLTF_SHORT: return "SHORT";
    case DFIO_GLTF_UNSIGNED_SHORT: return "UNSIGNED_SHORT";
    case DFIO_GLTF_UNSIGNED_INT: return "UNSIGNED_INT";
    case DFIO_GLTF_FLOAT: return "FLOAT";
    default: return "unknown";
  }
}

/* Bytes of one element; matrix columns of 1- and 2-byte components are
 * padded to 4-byte boundaries (glTF 2.0, 3.6.2.4). */
static size_t element_size(const dfio_gltf_accessor *a) {
  size_t cs = component_size(a->component_type);
  if (!a->is_matrix) return cs * (size_t)a->components;
  size_t rows = a->components == 4 ? 2 : a->components == 9 ? 3 : 4;
  size_t col = (rows * cs + 3) / 4 * 4;
  return col * rows;
}

static size_t component_offset(const dfio_gltf_accessor *a, int c) {
  size_t cs = component_size(a->component_type);
  if (!a->is_matrix) return cs * (size_t)c;
  size_t rows = a->components == 4 ? 2 : a->components == 9 ? 3 : 4;
  size_t col = (rows * cs + 3) / 4 * 4;
  return col * ((size_t)c / rows) + cs * ((size_t)c % rows);
}

static double component_value(int32_t type, int normalized, const uint8_t *p) {
  switch (type) {
    case DFIO_GLTF_BYTE: { int8_t v; memcpy(&v, p, 1); return normalized ? fmax(v / 127.0, -1.0) : v; }
    case DFIO_GLTF_UNSIGNED_BYTE: { uint8_t v = p[0]; return normalized ? v / 255.0 : v; }
    case DFIO_GLTF_SHORT: { int16_t v; memcpy(&v, p, 2); return normalized ? fmax(v / 32767.0, -1.0) : v; }
    case DFIO_GLTF_UNSIGNED_SHORT: { uint16_t v; memcpy(&v, p, 2); return normalized ? v / 65535.0 : v; }
    case DFIO_GLTF_UNSIGNED_INT: { uint32_t v; memcpy(&v, p, 4); return normalized ? v / 4294967295.0 : v; }
    default: { float v; memcpy(&v, p, 4); return v; }
  }
}

/* Checks bufferView `vi` against its buffer; *bytes receives its data. */
static df_status check_view(df_gltf *g, int32_t vi, const char *who, const uint8_t **bytes, size_t *length) {
  const dfio_gltf *d = &g->doc;
  if (vi < 0 || (uint32_t)vi >= d->view_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: bufferView %d does not exist (the file has %u)", who, vi,
                   d->view_count);
  const dfio_gltf_view *v = &d->views[vi];
  if (v->buffer < 0 || (uint32_t)v->buffer >= d->buffer_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "bufferView %d: buffer %d does not exist (the file has %u)", vi,
                   v->buffer, d->buffer_count);
  const dfio_gltf_buffer *b = &d->buffers[v->buffer];
  if (v->offset > SIZE_MAX - v->length)
    return df_fail(g->ctx, DF_ERR_SIZE_OVERFLOW, "bufferView %d: byteOffset %zu + byteLength %zu overflows", vi,
                   v->offset, v->length);
  if (v->offset + v->length > b->size)
    return df_fail(g->ctx, DF_ERR_BUFFER_TOO_SMALL,
                   "bufferView %d: byteOffset + byteLength = %zu exceeds buffer %d length %zu", vi,
                   v->offset + v->length, v->buffer, b->size);
  *bytes = b->data + v->offset;
  *length = v->length;
  return DF_OK;
}

/* Decodes accessor `ai` into count x comps doubles (normalised integers
 * mapped to [0,1] / [-1,1], sparse substitutions applied). `want_comps`
 * (0: any) and `want_matrix` check the type; float values must be finite. */
df_status df_gltf_decode(df_gltf *g, int32_t ai, const char *who, int want_comps, int want_matrix, double **out,
                         size_t *count_out) {
  const dfio_gltf *d = &g->doc;
  *out = NULL;
  if (ai < 0 || (uint32_t)ai >= d->accessor_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d does not exist (the file has %u)", who, ai,
                   d->accessor_count);
  const dfio_gltf_accessor *a = &d->accessors[ai];
  if (a->components == 0)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "accessor %d (%s): unknown type", ai, who);
  if (component_size(a->component_type) == 0)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "accessor %d (%s): componentType %d is not a glTF 2.0 type", ai,
                   who, a->component_type);
  if ((want_comps && a->components != want_comps) || (want_comps && a->is_matrix != want_matrix))
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "accessor %d (%s): type has %d components%s, expected %d%s", ai,
                   who, a->components, a->is_matrix ? " (matrix)" : "", want_comps, want_matrix ? " (matrix)" : "");
  if (a->count == 0) return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "accessor %d (%s): count is 0", ai, who);
  const size_t elem = element_size(a), comps = (size_t)a->components, n = a->count;
  size_t total;
  if (!df_mul_ok(n, comps, &total) || !df_mul_ok(total, sizeof(double), &total))
    return df_fail(g->ctx, DF_ERR_SIZE_OVERFLOW, "accessor %d (%s): count %zu x %zu components overflows", ai, who, n,
                   comps);
  const uint8_t *base = NULL;
  size_t stride = elem;
  df_status st;
  if (a->view >= 0) {
    size_t vlen;
    if ((st = check_view(g, a->view, who, &base, &vlen))) return st;
    const dfio_gltf_view *v = &d->views[a->view];
    if (v->stride) {
      if (v->stride < elem)
        return df_fail(g->ctx, DF_ERR_STRIDE_TOO_SMALL,
                       "accessor %d: bufferView %d byteStride %zu is smaller than its element (%zu bytes)", ai,
                       a->view, v->stride, elem);
      stride = v->stride;
    }
    size_t span;
    if (!df_mul_ok(stride, n - 1, &span) || span > SIZE_MAX - elem || span + elem > SIZE_MAX - a->offset)
      return df_fail(g->ctx, DF_ERR_SIZE_OVERFLOW, "accessor %d: byteOffset %zu + stride %zu * (count %zu - 1) overflows",
                     ai, a->offset, stride, n);
    if (a->offset + span + elem > vlen)
      return df_fail(g->ctx, DF_ERR_BUFFER_TOO_SMALL,
                     "accessor %d: byteOffset + stride*(count-1) + %zu = %zu exceeds bufferView %d length %zu", ai,
                     elem, a->offset + span + elem, a->view, vlen);
    if (a->offset % component_size(a->component_type))
      df_gltf_warn(g, "accessor %d: byteOffset %zu is not a multiple of its component size (read anyway)", ai, a->offset);
    base += a->offset;
  } else {
    /* Zeros (or a sparse base) cost the file nothing: the count must be one
       its buffers can justify, else a 500-byte file asks for gigabytes. */
    if (n > g->backed_count)
      return df_fail(g->ctx, DF_ERR_LIMIT,
                     "accessor %d (%s): %zu elements without a bufferView, more than the %zu that any accessor's "
                     "buffer data backs",
                     ai, who, n, g->backed_count);
    if (!a->sparse) df_gltf_warn(g, "accessor %d (%s): no bufferView and not sparse: all zeros", ai, who);
  }
  if (total > g->limits.max_decoded_bytes - g->decoded_bytes)
    return df_fail(g->ctx, DF_ERR_LIMIT,
                   "accessor %d (%s): decoding %zu more bytes would pass the limit of %llu decoded bytes "
                   "(max_decoded_bytes; %llu decoded so far)",
                   ai, who, total, (unsigned long long)g->limits.max_decoded_bytes,
                   (unsigned long long)g->decoded_bytes);
  g->decoded_bytes += total;
  double *v = malloc(total ? total : 1);
  if (!v) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "accessor %d: out of memory for %zu elements", ai, n);
  for (size_t i = 0; i < n; ++i)
    for (size_t c = 0; c < comps; ++c)
      v[i * comps + c] =
          base ? component_value(a->component_type, a->normalized, base + i * stride + component_offset(a, (int)c))
               : 0.0;
  if (a->sparse) {
    const uint8_t *ib, *vb;
    size_t il, vl, isz = component_size(a->sparse_index_type);
    if (a->sparse_count == 0 || a->sparse_count > n) {
      st = df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "accessor %d: sparse count %zu must be 1..count %zu", ai,
                   a->sparse_count, n);
      goto fail;
    }
    if (isz == 0 || a->sparse_index_type == DFIO_GLTF_BYTE || a->sparse_index_type == DFIO_GLTF_SHORT || a->sparse_index_type == DFIO_GLTF_FLOAT) {
      st = df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "accessor %d: sparse indices componentType %d (need unsigned)", ai,
                   a->sparse_index_type);
      goto fail;
    }
    char sw[96];
    snprintf(sw, sizeof sw, "accessor %d sparse", ai);
    if ((st = check_view(g, a->sparse_index_view, sw, &ib, &il)) || (st = check_view(g, a->sparse_value_view, sw, &vb, &vl)))
      goto fail;
    const size_t m = a->sparse_count;
    if (a->sparse_index_offset > il || (il - a->sparse_index_offset) / isz < m) {
      st = df_fail(g->ctx, DF_ERR_BUFFER_TOO_SMALL,
                   "accessor %d: sparse indices (byteOffset %zu, %zu x %zu bytes) exceed bufferView %d length %zu", ai,
                   a->sparse_index_offset, m, isz, a->sparse_index_view, il);
      goto fail;
    }
    if (a->sparse_value_offset > vl || (vl - a->sparse_value_offset) / elem < m) {
      st = df_fail(g->ctx, DF_ERR_BUFFER_TOO_SMALL,
                   "accessor %d: sparse values (byteOffset %zu, %zu x %zu bytes) exceed bufferView %d length %zu", ai,
                   a->sparse_value_offset, m, elem, a->sparse_value_view, vl);
      goto fail;
    }
    ib += a->sparse_index_offset;
    vb += a->sparse_value_offset;
    double prev = -1;
    for (size_t k = 0; k < m; ++k) {
      double idx = component_value(a->sparse_index_type, 0, ib + k * isz);
      if (idx <= prev || idx >= (double)n) {
        st = df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT,
                     "accessor %d: sparse index %zu = %.0f (indices must increase and be below count %zu)", ai, k, idx,
                     n);
        goto fail;
      }
      prev = idx;
      for (size_t c = 0; c < comps; ++c)
        v[(size_t)idx * comps + c] =
            component_value(a->component_type, a->normalized, vb + k * elem + component_offset(a, (int)c));
    }
  }
  if (a->component_type == DFIO_GLTF_FLOAT)
    for (size_t i = 0; i < n * comps; ++i)
      if (!isfinite(v[i])) {
        st = df_fail(g->ctx, DF_ERR_NON_FINITE, "accessor %d (%s): element %zu component %zu is %s", ai, who,
                     i / comps, i % comps, isnan(v[i]) ? "NaN" : "Inf");
        goto fail;
      }
  *out = v;
  *count_out = n;
  return DF_OK;
fail:
  free(v);
  return st;
}

float *df_gltf_to_floats(const double *v, size_t n) {
  float *f = malloc(sizeof(float) * (n ? n : 1));
  if (f)
    for (size_t i = 0; i < n; ++i) f[i] = (float)v[i];
  return f;
}

/* Float attribute of `comps` components with exactly `n` elements. */
df_status df_gltf_decode_floats(df_gltf *g, int32_t ai, const char *who, int comps, size_t n, float **out) {
  double *v;
  size_t cnt;
  df_status st = df_gltf_decode(g, ai, who, comps, 0, &v, &cnt);
  if (st) return st;
  if (n != SIZE_MAX && cnt != n) {
    free(v);
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d has %zu elements, POSITION has %zu", who, ai, cnt,
                   n);
  }
  *out = df_gltf_to_floats(v, cnt * (size_t)comps);
  free(v);
  return *out ? DF_OK : df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
}

int df_gltf_integer_type(int32_t t) { return t == DFIO_GLTF_UNSIGNED_BYTE || t == DFIO_GLTF_UNSIGNED_SHORT || t == DFIO_GLTF_UNSIGNED_INT; }
