/* glTF 2.0 assets: validation of the parsed document, accessor decoding,
 * scene graph, morph targets, skins and animation (docs/gltf.md).
 *
 * tinygltf (host/io/gltf_io.cpp) parses JSON and buffers; it does not check
 * that indices exist or that accessors fit their bufferViews. Everything
 * here is checked before it is read, with overflow-safe arithmetic, and a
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

static void warn(df_gltf *g, const char *fmt, ...) {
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
    case 5120: case 5121: return 1;
    case 5122: case 5123: return 2;
    case 5125: case 5126: return 4;
    default: return 0; /* 5124 (INT) is not allowed in glTF 2.0 accessors */
  }
}

static const char *component_name(int32_t t) {
  switch (t) {
    case 5120: return "BYTE";
    case 5121: return "UNSIGNED_BYTE";
    case 5122: return "SHORT";
    case 5123: return "UNSIGNED_SHORT";
    case 5125: return "UNSIGNED_INT";
    case 5126: return "FLOAT";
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
    case 5120: { int8_t v; memcpy(&v, p, 1); return normalized ? fmax(v / 127.0, -1.0) : v; }
    case 5121: { uint8_t v = p[0]; return normalized ? v / 255.0 : v; }
    case 5122: { int16_t v; memcpy(&v, p, 2); return normalized ? fmax(v / 32767.0, -1.0) : v; }
    case 5123: { uint16_t v; memcpy(&v, p, 2); return normalized ? v / 65535.0 : v; }
    case 5125: { uint32_t v; memcpy(&v, p, 4); return normalized ? v / 4294967295.0 : v; }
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
static df_status decode(df_gltf *g, int32_t ai, const char *who, int want_comps, int want_matrix, double **out,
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
      warn(g, "accessor %d: byteOffset %zu is not a multiple of its component size (read anyway)", ai, a->offset);
    base += a->offset;
  } else {
    /* Zeros (or a sparse base) cost the file nothing: the count must be one
       its buffers can justify, else a 500-byte file asks for gigabytes. */
    if (n > g->backed_count)
      return df_fail(g->ctx, DF_ERR_LIMIT,
                     "accessor %d (%s): %zu elements without a bufferView, more than the %zu that any accessor's "
                     "buffer data backs",
                     ai, who, n, g->backed_count);
    if (!a->sparse) warn(g, "accessor %d (%s): no bufferView and not sparse: all zeros", ai, who);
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
    if (isz == 0 || a->sparse_index_type == 5120 || a->sparse_index_type == 5122 || a->sparse_index_type == 5126) {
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
  if (a->component_type == 5126)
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

static float *to_floats(const double *v, size_t n) {
  float *f = malloc(sizeof(float) * (n ? n : 1));
  if (f)
    for (size_t i = 0; i < n; ++i) f[i] = (float)v[i];
  return f;
}

/* Float attribute of `comps` components with exactly `n` elements. */
static df_status decode_floats(df_gltf *g, int32_t ai, const char *who, int comps, size_t n, float **out) {
  double *v;
  size_t cnt;
  df_status st = decode(g, ai, who, comps, 0, &v, &cnt);
  if (st) return st;
  if (n != SIZE_MAX && cnt != n) {
    free(v);
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d has %zu elements, POSITION has %zu", who, ai, cnt,
                   n);
  }
  *out = to_floats(v, cnt * (size_t)comps);
  free(v);
  return *out ? DF_OK : df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
}

static int integer_type(int32_t t) { return t == 5121 || t == 5123 || t == 5125; }

/* ---------------------------------------------------------- primitives */

static void free_prim(gltf_prim *p) {
  free(p->pos), free(p->nrm), free(p->tan), free(p->tris), free(p->joints), free(p->weights);
  for (uint32_t t = 0; t < p->targets; ++t) free(p->dpos[t]), free(p->dnrm[t]), free(p->dtan[t]);
  free(p->dpos), free(p->dnrm), free(p->dtan);
}

static df_status load_indices(df_gltf *g, const dfio_gltf_primitive *pr, const char *who, gltf_prim *p) {
  size_t n = p->n, cnt = n;
  uint32_t *idx = NULL;
  if (pr->indices >= 0) {
    const dfio_gltf_accessor *a =
        (uint32_t)pr->indices < g->doc.accessor_count ? &g->doc.accessors[pr->indices] : NULL;
    if (a && (!integer_type(a->component_type) || a->normalized))
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s indices: accessor %d has componentType %s%s (need unsigned integers)",
                     who, pr->indices, component_name(a->component_type), a->normalized ? " normalized" : "");
    double *v;
    df_status st = decode(g, pr->indices, who, 1, 0, &v, &cnt);
    if (st) return st;
    idx = malloc(sizeof(uint32_t) * cnt);
    if (!idx) {
      free(v);
      return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for indices", who);
    }
    for (size_t i = 0; i < cnt; ++i) {
      if (v[i] >= (double)n) {
        df_status e = df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: index %zu = %.0f is not below the vertex count %zu",
                              who, i, v[i], n);
        free(v), free(idx);
        return e;
      }
      idx[i] = (uint32_t)v[i];
    }
    free(v);
  }
  /* Triangles from TRIANGLES (4), TRIANGLE_STRIP (5), TRIANGLE_FAN (6). */
  size_t tris = 0;
  int mode = pr->mode;
  if (mode == 4) tris = cnt / 3;
  else if ((mode == 5 || mode == 6) && cnt >= 3) tris = cnt - 2;
  if (mode < 4 || mode > 6) {
    static const char *names[] = {"POINTS", "LINES", "LINE_LOOP", "LINE_STRIP"};
    if (mode < 0 || mode > 6) {
      free(idx);
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: mode %d is not a glTF primitive mode", who, mode);
    }
    warn(g, "%s: mode %s: vertices are posed, no faces are written", who, names[mode]);
  } else if (mode == 4 && cnt % 3) {
    warn(g, "%s: %zu indices is not a multiple of 3; the last %zu are ignored", who, cnt, cnt % 3);
  }
  p->tris = malloc(sizeof(uint32_t) * 3 * (tris ? tris : 1));
  if (!p->tris) {
    free(idx);
    return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for triangles", who);
  }
  for (size_t t = 0; t < tris; ++t) {
    size_t c[3];
    if (mode == 4) c[0] = 3 * t, c[1] = 3 * t + 1, c[2] = 3 * t + 2;
    else if (mode == 5) c[0] = t, c[1] = t % 2 ? t + 2 : t + 1, c[2] = t % 2 ? t + 1 : t + 2; /* keep winding */
    else c[0] = 0, c[1] = t + 1, c[2] = t + 2;
    for (int k = 0; k < 3; ++k) p->tris[3 * t + k] = idx ? idx[c[k]] : (uint32_t)c[k];
  }
  p->tri_count = tris;
  free(idx);
  return DF_OK;
}

static df_status load_influences(df_gltf *g, const dfio_gltf_primitive *pr, const char *who, gltf_prim *p) {
  if (pr->extra_sets)
    return df_fail(g->ctx, DF_ERR_UNSUPPORTED, "%s: %u JOINTS_n/WEIGHTS_n sets beyond the %d supported", who,
                   pr->extra_sets, DFIO_GLTF_MAX_SETS);
  if (pr->set_count == 0) return DF_OK;
  const size_t n = p->n, k = 4u * pr->set_count;
  p->influences = (uint32_t)k;
  p->joints = malloc(sizeof(uint16_t) * n * k);
  p->weights = malloc(sizeof(float) * n * k);
  if (!p->joints || !p->weights) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for weights", who);
  for (uint32_t s = 0; s < pr->set_count; ++s) {
    char jw[160], ww[160];
    snprintf(jw, sizeof jw, "%s JOINTS_%u", who, s);
    snprintf(ww, sizeof ww, "%s WEIGHTS_%u", who, s);
    if (pr->joints[s] < 0 || pr->weights[s] < 0)
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: %s is missing", who, pr->joints[s] < 0 ? jw : ww);
    const dfio_gltf_accessor *ja =
        (uint32_t)pr->joints[s] < g->doc.accessor_count ? &g->doc.accessors[pr->joints[s]] : NULL;
    if (ja && ((ja->component_type != 5121 && ja->component_type != 5123) || ja->normalized))
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d has componentType %s (need UNSIGNED_BYTE or UNSIGNED_SHORT)",
                     jw, pr->joints[s], component_name(ja->component_type));
    const dfio_gltf_accessor *wa =
        (uint32_t)pr->weights[s] < g->doc.accessor_count ? &g->doc.accessors[pr->weights[s]] : NULL;
    if (wa && !(wa->component_type == 5126 || ((wa->component_type == 5121 || wa->component_type == 5123) && wa->normalized)))
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT,
                     "%s: accessor %d has componentType %s%s (need FLOAT or normalized UNSIGNED_BYTE / UNSIGNED_SHORT)", ww,
                     pr->weights[s], component_name(wa->component_type), wa->normalized ? " normalized" : "");
    double *jv, *wv;
    size_t jc, wc;
    df_status st = decode(g, pr->joints[s], jw, 4, 0, &jv, &jc);
    if (st) return st;
    if ((st = decode(g, pr->weights[s], ww, 4, 0, &wv, &wc))) {
      free(jv);
      return st;
    }
    if (jc != n || wc != n) {
      free(jv), free(wv);
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: has %zu elements, POSITION has %zu", jc != n ? jw : ww,
                     jc != n ? jc : wc, n);
    }
    for (size_t v = 0; v < n; ++v)
      for (int c = 0; c < 4; ++c) {
        p->joints[v * k + 4 * s + (size_t)c] = (uint16_t)(jv[4 * v + (size_t)c] > 65535 ? 65535 : jv[4 * v + (size_t)c]);
        p->weights[v * k + 4 * s + (size_t)c] = (float)wv[4 * v + (size_t)c];
      }
    free(jv), free(wv);
  }
  /* A joint listed twice in one vertex: viewers sum the weights; so do we. */
  size_t merged = 0;
  for (size_t v = 0; v < n; ++v) {
    uint16_t *j = p->joints + v * k;
    float *w = p->weights + v * k;
    for (size_t a = 0; a < k; ++a)
      for (size_t b = a + 1; b < k; ++b)
        if (j[a] == j[b] && w[b] != 0 && w[a] != 0) w[a] += w[b], w[b] = 0, ++merged;
  }
  if (merged) warn(g, "%s: %zu repeated joint(s) within a vertex; their weights were summed", who, merged);
  return DF_OK;
}

static df_status load_prim(df_gltf *g, uint32_t mi, uint32_t pi, gltf_prim *p) {
  const dfio_gltf_primitive *pr = &g->doc.meshes[mi].primitives[pi];
  char who[96];
  snprintf(who, sizeof who, "mesh %u primitive %u", mi, pi);
  if (pr->position < 0) return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: no POSITION attribute", who);
  char w2[128];
  snprintf(w2, sizeof w2, "%s POSITION", who);
  df_status st;
  double *v;
  if ((st = decode(g, pr->position, w2, 3, 0, &v, &p->n))) return st;
  p->pos = to_floats(v, 3 * p->n);
  free(v);
  if (!p->pos) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  for (size_t i = 0; i < 3 * p->n; ++i)
    if (!isfinite(p->pos[i]))
      return df_fail(g->ctx, DF_ERR_NON_FINITE, "%s: vertex %zu is not finite in float", w2, i / 3);
  if (pr->normal >= 0) {
    snprintf(w2, sizeof w2, "%s NORMAL", who);
    if ((st = decode_floats(g, pr->normal, w2, 3, p->n, &p->nrm))) return st;
  }
  if (pr->tangent >= 0) {
    snprintf(w2, sizeof w2, "%s TANGENT", who);
    if ((st = decode_floats(g, pr->tangent, w2, 4, p->n, &p->tan))) return st;
  }
  if ((st = load_indices(g, pr, who, p)) || (st = load_influences(g, pr, who, p))) return st;
  p->targets = pr->target_count;
  if (p->targets) {
    p->dpos = calloc(p->targets, sizeof(float *));
    p->dnrm = calloc(p->targets, sizeof(float *));
    p->dtan = calloc(p->targets, sizeof(float *));
    if (!p->dpos || !p->dnrm || !p->dtan) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  }
  for (uint32_t t = 0; t < p->targets; ++t) {
    const dfio_gltf_target *tg = &pr->targets[t];
    if (tg->position >= 0) {
      snprintf(w2, sizeof w2, "%s target %u POSITION", who, t);
      if ((st = decode_floats(g, tg->position, w2, 3, p->n, &p->dpos[t]))) return st;
    }
    if (tg->normal >= 0 && p->nrm) {
      snprintf(w2, sizeof w2, "%s target %u NORMAL", who, t);
      if ((st = decode_floats(g, tg->normal, w2, 3, p->n, &p->dnrm[t]))) return st;
    }
    if (tg->tangent >= 0 && p->tan) {
      snprintf(w2, sizeof w2, "%s target %u TANGENT", who, t);
      if ((st = decode_floats(g, tg->tangent, w2, 3, p->n, &p->dtan[t]))) return st;
    }
  }
  return DF_OK;
}

/* ------------------------------------------------------------- nodes */

/* Row-major 3x4 of a column-major 4x4 glTF matrix. */
static void from_column_major(const double cm[16], double m[12]) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m[4 * r + c] = cm[4 * c + r];
}

/* M = T R S, row-major 3x4, from t, unit-normalised r (x y z w), s. */
static void trs_matrix(const float t[3], const float q[4], const float s[3], double m[12]) {
  double x = q[0], y = q[1], z = q[2], w = q[3];
  double n = sqrt(x * x + y * y + z * z + w * w);
  if (n > 0) x /= n, y /= n, z /= n, w /= n;
  else w = 1;
  double r[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),
                 2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                 2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y)};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m[4 * i + j] = r[3 * i + j] * s[j];
    m[4 * i + 3] = t[i];
  }
}

/* c = a * b for 3x4 affine matrices (implicit last row 0 0 0 1). */
static void affine_mul(const double a[12], const double b[12], double c[12]) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) {
      double v = a[4 * i] * b[j] + a[4 * i + 1] * b[4 + j] + a[4 * i + 2] * b[8 + j];
      c[4 * i + j] = v + (j == 3 ? a[4 * i + 3] : 0.0);
    }
  }
}

static void local_matrix(const df_gltf *g, uint32_t i, double m[12]) {
  const gltf_node_state *s = &g->state[i];
  if (s->use_matrix) memcpy(m, s->matrix, sizeof s->matrix);
  else trs_matrix(s->t, s->r, s->s, m);
}

/* Globals of every node, parents before children (g->order). */
static void update_globals(df_gltf *g) {
  for (uint32_t k = 0; k < g->doc.node_count; ++k) {
    uint32_t i = g->order[k];
    double l[12];
    local_matrix(g, i, l);
    if (g->parent[i] < 0) memcpy(g->global + 12 * i, l, sizeof l);
    else affine_mul(g->global + 12 * (size_t)g->parent[i], l, g->global + 12 * i);
  }
}

static df_status check_nodes(df_gltf *g) {
  const dfio_gltf *d = &g->doc;
  const uint32_t n = d->node_count;
  g->parent = malloc(sizeof(int32_t) * (n ? n : 1));
  g->order = malloc(sizeof(uint32_t) * (n ? n : 1));
  g->global = malloc(sizeof(double) * 12 * (n ? n : 1));
  g->state = calloc(n ? n : 1, sizeof *g->state);
  if (!g->parent || !g->order || !g->global || !g->state)
    return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for %u nodes", n);
  for (uint32_t i = 0; i < n; ++i) g->parent[i] = -1;
  for (uint32_t i = 0; i < n; ++i) {
    const dfio_gltf_node *nd = &d->nodes[i];
    if (nd->mesh >= 0 && (uint32_t)nd->mesh >= d->mesh_count)
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u: mesh %d does not exist (the file has %u)", i, nd->mesh,
                     d->mesh_count);
    if (nd->skin >= 0 && (uint32_t)nd->skin >= d->skin_count)
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u: skin %d does not exist (the file has %u)", i, nd->skin,
                     d->skin_count);
    if (nd->skin >= 0 && nd->mesh < 0) warn(g, "node %u: has a skin but no mesh (ignored)", i);
    for (uint32_t c = 0; c < nd->child_count; ++c) {
      int32_t ch = nd->children[c];
      if (ch < 0 || (uint32_t)ch >= n)
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u: child %d does not exist (the file has %u nodes)", i,
                       ch, n);
      if ((uint32_t)ch == i) return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u: is its own child", i);
      if (g->parent[ch] >= 0)
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %d: has two parents (nodes %d and %u)", ch, g->parent[ch], i);
      g->parent[ch] = (int32_t)i;
    }
    const double *vals[] = {nd->t, nd->r, nd->s, nd->matrix};
    const int counts[] = {3, 4, 3, 16};
    const char *names[] = {"translation", "rotation", "scale", "matrix"};
    for (int k = 0; k < 4; ++k)
      for (int c = 0; c < counts[k]; ++c)
        if (!isfinite(vals[k][c]) || fabs(vals[k][c]) > FLT_MAX)
          return df_fail(g->ctx, DF_ERR_NON_FINITE, "node %u: %s[%d] = %g is not finite in float", i, names[k], c,
                         vals[k][c]);
    if (nd->has_matrix && (nd->matrix[3] != 0 || nd->matrix[7] != 0 || nd->matrix[11] != 0 || nd->matrix[15] != 1))
      warn(g, "node %u: matrix is not affine (last row ignored)", i);
    if (nd->mesh >= 0 && nd->weight_count && nd->weight_count != d->meshes[nd->mesh].primitives[0].target_count)
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u: %u weights, its mesh %d has %u morph targets", i,
                     nd->weight_count, nd->mesh, d->meshes[nd->mesh].primitives[0].target_count);
  }
  /* Parents-first order by walking down from the roots; a node never
   * reached sits on a cycle. */
  uint32_t *stack = malloc(sizeof(uint32_t) * (n ? n : 1));
  if (!stack) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for %u nodes", n);
  uint32_t done = 0;
  for (uint32_t r = 0; r < n; ++r) {
    if (g->parent[r] >= 0) continue;
    uint32_t top = 0;
    stack[top++] = r;
    while (top) {
      uint32_t i = stack[--top];
      g->order[done++] = i;
      for (uint32_t c = 0; c < d->nodes[i].child_count; ++c) stack[top++] = (uint32_t)d->nodes[i].children[c];
    }
  }
  free(stack);
  if (done != n) {
    uint32_t bad = 0;
    while (bad < n && g->parent[bad] < 0) ++bad;
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node hierarchy has a cycle (through node %u)", bad);
  }
  return DF_OK;
}

/* Morph weight slots per node (its mesh's target count). */
static df_status init_weights(df_gltf *g) {
  const dfio_gltf *d = &g->doc;
  size_t total = 0;
  for (uint32_t i = 0; i < d->node_count; ++i) {
    g->state[i].weight_offset = total;
    if (d->nodes[i].mesh >= 0) total += d->meshes[d->nodes[i].mesh].primitives[0].target_count;
  }
  g->weights = calloc(total ? total : 1, sizeof(float));
  if (!g->weights) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for morph weights");
  return DF_OK;
}

static df_status check_meshes(df_gltf *g) {
  const dfio_gltf *d = &g->doc;
  for (uint32_t m = 0; m < d->mesh_count; ++m) {
    const dfio_gltf_mesh *me = &d->meshes[m];
    if (me->primitive_count == 0) return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "mesh %u: has no primitives", m);
    uint32_t t = me->primitives[0].target_count;
    for (uint32_t p = 1; p < me->primitive_count; ++p)
      if (me->primitives[p].target_count != t)
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "mesh %u: primitive %u has %u morph targets, primitive 0 has %u",
                       m, p, me->primitives[p].target_count, t);
    if (me->weight_count && me->weight_count != t)
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "mesh %u: %u weights for %u morph targets", m, me->weight_count, t);
    if (me->target_name_count && me->target_name_count != t)
      warn(g, "mesh %u: extras.targetNames has %u names for %u targets", m, me->target_name_count, t);
    for (uint32_t k = 0; k < me->weight_count; ++k)
      if (!isfinite(me->weights[k]))
        return df_fail(g->ctx, DF_ERR_NON_FINITE, "mesh %u: weights[%u] is not finite", m, k);
  }
  return DF_OK;
}

static df_status load_skins(df_gltf *g) {
  const dfio_gltf *d = &g->doc;
  g->ibm = calloc(d->skin_count ? d->skin_count : 1, sizeof(double *));
  if (!g->ibm) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for skins");
  for (uint32_t s = 0; s < d->skin_count; ++s) {
    const dfio_gltf_skin *sk = &d->skins[s];
    if (sk->joint_count == 0 || sk->joint_count > 65536)
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "skin %u: %u joints (need 1..65536)", s, sk->joint_count);
    for (uint32_t j = 0; j < sk->joint_count; ++j)
      if (sk->joints[j] < 0 || (uint32_t)sk->joints[j] >= d->node_count)
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "skin %u: joint %u is node %d, which does not exist (the file has %u)",
                       s, j, sk->joints[j], d->node_count);
    g->ibm[s] = malloc(sizeof(double) * 12 * sk->joint_count);
    if (!g->ibm[s]) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "skin %u: out of memory", s);
    if (sk->inverse_bind < 0) { /* identity when absent */
      for (uint32_t j = 0; j < sk->joint_count; ++j) {
        double *m = g->ibm[s] + 12 * j;
        memset(m, 0, sizeof(double) * 12);
        m[0] = m[5] = m[10] = 1;
      }
      continue;
    }
    char who[64];
    snprintf(who, sizeof who, "skin %u inverseBindMatrices", s);
    double *v;
    size_t cnt;
    df_status st = decode(g, sk->inverse_bind, who, 16, 1, &v, &cnt);
    if (st) return st;
    if (cnt < sk->joint_count) {
      free(v);
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d has %zu matrices for %u joints", who,
                     sk->inverse_bind, cnt, sk->joint_count);
    }
    for (uint32_t j = 0; j < sk->joint_count; ++j) from_column_major(v + 16 * j, g->ibm[s] + 12 * j);
    free(v);
  }
  return DF_OK;
}

static df_status load_animations(df_gltf *g) {
  const dfio_gltf *d = &g->doc;
  g->anims = calloc(d->animation_count ? d->animation_count : 1, sizeof *g->anims);
  if (!g->anims) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for animations");
  for (uint32_t a = 0; a < d->animation_count; ++a) {
    const dfio_gltf_animation *an = &d->animations[a];
    gltf_anim *ga = &g->anims[a];
    ga->samplers = calloc(an->sampler_count ? an->sampler_count : 1, sizeof *ga->samplers);
    if (!ga->samplers) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "animation %u: out of memory", a);
    ga->start = INFINITY, ga->end = -INFINITY;
    for (uint32_t c = 0; c < an->channel_count; ++c) {
      const dfio_gltf_channel *ch = &an->channels[c];
      if (ch->sampler < 0 || (uint32_t)ch->sampler >= an->sampler_count)
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "animation %u channel %u: sampler %d does not exist (it has %u)",
                       a, c, ch->sampler, an->sampler_count);
      if (ch->node < 0) {
        warn(g, "animation %u channel %u: no target node (ignored)", a, c);
        continue;
      }
      if ((uint32_t)ch->node >= d->node_count)
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "animation %u channel %u: node %d does not exist (the file has %u)",
                       a, c, ch->node, d->node_count);
      if (ch->path == DFIO_PATH_UNKNOWN) {
        warn(g, "animation %u channel %u: unknown target path (ignored)", a, c);
        continue;
      }
      uint32_t comps = ch->path == DFIO_PATH_ROTATION ? 4 : 3;
      if (ch->path == DFIO_PATH_WEIGHTS) {
        int32_t m = d->nodes[ch->node].mesh;
        comps = m >= 0 ? d->meshes[m].primitives[0].target_count : 0;
        if (comps == 0)
          return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT,
                         "animation %u channel %u: animates weights of node %d, which has no morph targets", a, c, ch->node);
      }
      if (d->nodes[ch->node].has_matrix && ch->path != DFIO_PATH_WEIGHTS)
        warn(g, "animation %u channel %u: node %d has a matrix; the animated TRS replaces it", a, c, ch->node);
      gltf_sampler *s = &ga->samplers[ch->sampler];
      const dfio_gltf_sampler *ds = &an->samplers[ch->sampler];
      char who[96];
      if (!s->times) { /* decode the sampler once */
        if (ds->interpolation == DFIO_INTERP_UNKNOWN)
          return df_fail(g->ctx, DF_ERR_UNSUPPORTED, "animation %u sampler %d: unknown interpolation", a, ch->sampler);
        snprintf(who, sizeof who, "animation %u sampler %d input", a, ch->sampler);
        if (ds->input >= 0 && (uint32_t)ds->input < d->accessor_count && d->accessors[ds->input].component_type != 5126)
          return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d is not FLOAT", who, ds->input);
        df_status st = decode_floats(g, ds->input, who, 1, SIZE_MAX, &s->times);
        if (st) return st;
        s->keys = d->accessors[ds->input].count;
        for (size_t k = 1; k < s->keys; ++k)
          if (!(s->times[k] >= s->times[k - 1]))
            return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: key %zu time %g is before key %zu time %g", who, k,
                           (double)s->times[k], k - 1, (double)s->times[k - 1]);
        snprintf(who, sizeof who, "animation %u sampler %d output", a, ch->sampler);
        double *v;
        size_t cnt;
        if ((st = decode(g, ds->output, who, comps == 4 && ch->path == DFIO_PATH_ROTATION ? 4 : ch->path == DFIO_PATH_WEIGHTS ? 1 : 3,
                         0, &v, &cnt)))
          return st;
        size_t per_key = (ds->interpolation == DFIO_INTERP_CUBICSPLINE ? 3u : 1u) *
                         (ch->path == DFIO_PATH_WEIGHTS ? comps : 1u);
        size_t need;
        if (!df_mul_ok(s->keys, per_key, &need) || cnt != need) {
          free(v);
          return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d has %zu elements, %zu keys need %zu", who,
                         ds->output, cnt, s->keys, s->keys * per_key);
        }
        s->values = to_floats(v, cnt * (ch->path == DFIO_PATH_WEIGHTS ? 1u : comps));
        free(v);
        if (!s->values) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
        s->comps = comps;
        s->path = ch->path;
        s->interpolation = ds->interpolation;
        if (s->times[0] < ga->start) ga->start = s->times[0];
        if (s->times[s->keys - 1] > ga->end) ga->end = s->times[s->keys - 1];
      } else if (s->path != ch->path || s->comps != comps) {
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "animation %u channel %u: sampler %d is shared by channels of different types",
                       a, c, ch->sampler);
      }
    }
    if (!(ga->start <= ga->end)) ga->start = ga->end = 0;
  }
  return DF_OK;
}

static df_status check_extensions(df_gltf *g) {
  static const char *supported[] = {"KHR_mesh_quantization", "KHR_texture_transform", "KHR_texture_basisu",
                                    "EXT_texture_webp", "KHR_materials_", "KHR_lights_punctual"};
  for (uint32_t i = 0; i < g->doc.required_count; ++i) {
    const char *e = g->doc.required[i];
    int ok = 0;
    for (size_t k = 0; k < sizeof supported / sizeof supported[0]; ++k)
      if (strncmp(e, supported[k], strlen(supported[k])) == 0) ok = 1;
    if (!ok)
      return df_fail(g->ctx, DF_ERR_UNSUPPORTED,
                     "extension '%s' is required by the file and not supported (supported: KHR_mesh_quantization; "
                     "material, texture and light extensions are ignored)",
                     e);
  }
  return DF_OK;
}

/* The draws of the scene: nodes with meshes reachable from its roots. */
static df_status collect_draws(df_gltf *g) {
  const dfio_gltf *d = &g->doc;
  int32_t scene = d->default_scene;
  if (scene >= 0 && (uint32_t)scene >= d->scene_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "scene %d does not exist (the file has %u)", scene, d->scene_count);
  if (scene < 0 && d->scene_count > 0) scene = 0;
  g->scene = scene;
  uint8_t *in_scene = calloc(d->node_count ? d->node_count : 1, 1);
  if (!in_scene) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  if (scene < 0) {
    for (uint32_t i = 0; i < d->node_count; ++i) in_scene[i] = 1;
  } else {
    const dfio_gltf_scene *sc = &d->scenes[scene];
    for (uint32_t k = 0; k < sc->node_count; ++k) {
      int32_t r = sc->nodes[k];
      if (r < 0 || (uint32_t)r >= d->node_count) {
        free(in_scene);
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "scene %d: node %d does not exist (the file has %u)", scene, r,
                       d->node_count);
      }
      if (g->parent[r] >= 0) warn(g, "scene %d: node %d is not a root (parent %d)", scene, r, g->parent[r]);
      in_scene[r] = 1;
    }
    for (uint32_t k = 0; k < d->node_count; ++k) { /* children inherit (order is parents first) */
      uint32_t i = g->order[k];
      if (g->parent[i] >= 0 && in_scene[g->parent[i]]) in_scene[i] = 1;
    }
  }
  size_t count = 0;
  for (uint32_t i = 0; i < d->node_count; ++i)
    if (in_scene[i] && d->nodes[i].mesh >= 0) count += d->meshes[d->nodes[i].mesh].primitive_count;
  g->draws = calloc(count ? count : 1, sizeof *g->draws);
  if (!g->draws) {
    free(in_scene);
    return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for %zu draws", count);
  }
  for (uint32_t k = 0; k < d->node_count; ++k) {
    uint32_t i = g->order[k];
    if (!in_scene[i] || d->nodes[i].mesh < 0) continue;
    uint32_t m = (uint32_t)d->nodes[i].mesh;
    for (uint32_t p = 0; p < d->meshes[m].primitive_count; ++p) {
      gltf_draw *dr = &g->draws[g->draw_count++];
      dr->node = i, dr->mesh = m, dr->primitive = p;
      dr->prim = &g->prims[g->prim_offset[m] + p];
      dr->skin = d->nodes[i].skin;
      if (dr->skin >= 0 && dr->prim->influences == 0) {
        warn(g, "node %u: skin %d but mesh %u primitive %u has no JOINTS_0/WEIGHTS_0 (not skinned)", i, dr->skin, m, p);
        dr->skin = -1;
      }
      if (dr->skin < 0 && dr->prim->influences)
        warn(g, "node %u: mesh %u primitive %u has JOINTS/WEIGHTS but the node has no skin (drawn unskinned)", i, m, p);
      if (dr->skin >= 0) { /* every joint index must name a joint of this skin */
        uint32_t jc = d->skins[dr->skin].joint_count;
        const gltf_prim *pp = dr->prim;
        for (size_t v = 0; v < pp->n; ++v)
          for (uint32_t c = 0; c < pp->influences; ++c)
            if (pp->joints[v * pp->influences + c] >= jc) {
              free(in_scene);
              return df_fail(g->ctx, DF_ERR_JOINT_INDEX,
                             "mesh %u primitive %u JOINTS_%u: vertex %zu joint %u is not below skin %d's %u joints", m,
                             p, c / 4, v, pp->joints[v * pp->influences + c], dr->skin, jc);
            }
      }
    }
  }
  free(in_scene);
  return DF_OK;
}

/* ------------------------------------------------------------ loading */

static df_status load(df_gltf *g) {
  df_status st;
  const dfio_gltf *d = &g->doc;
  if ((st = check_extensions(g)) || (st = check_meshes(g)) || (st = check_nodes(g))) return st;
  size_t prims = 0;
  g->prim_offset = malloc(sizeof(size_t) * (d->mesh_count ? d->mesh_count : 1));
  if (!g->prim_offset) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  for (uint32_t m = 0; m < d->mesh_count; ++m) g->prim_offset[m] = prims, prims += d->meshes[m].primitive_count;
  g->prim_count = prims;
  g->prims = calloc(prims ? prims : 1, sizeof *g->prims);
  if (!g->prims) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  for (uint32_t m = 0; m < d->mesh_count; ++m)
    for (uint32_t p = 0; p < d->meshes[m].primitive_count; ++p)
      if ((st = load_prim(g, m, p, &g->prims[g->prim_offset[m] + p]))) return st;
  if ((st = init_weights(g)) || (st = load_skins(g)) || (st = load_animations(g)) || (st = collect_draws(g))) return st;
  return df_gltf_reset_pose(g);
}

/* The most elements an accessor's buffer data can back: a count is only
 * possible when its bufferView has at least that many bytes (elements are
 * >= 1 byte) and the view lies in its buffer; sparse values likewise. */
static size_t backed_count(const dfio_gltf *d) {
  size_t best = 0;
  for (uint32_t i = 0; i < d->accessor_count; ++i) {
    const dfio_gltf_accessor *a = &d->accessors[i];
    int32_t views[2] = {a->view, a->sparse ? a->sparse_value_view : -1};
    size_t counts[2] = {a->count, a->sparse ? a->sparse_count : 0};
    for (int k = 0; k < 2; ++k) {
      if (views[k] < 0 || (uint32_t)views[k] >= d->view_count) continue;
      const dfio_gltf_view *v = &d->views[views[k]];
      if (v->buffer < 0 || (uint32_t)v->buffer >= d->buffer_count || v->offset > d->buffers[v->buffer].size ||
          v->length > d->buffers[v->buffer].size - v->offset)
        continue;
      if (counts[k] <= v->length && counts[k] > best) best = counts[k];
    }
  }
  return best;
}

static df_gltf_limits limits_of(const df_gltf_read_options *o) {
  df_gltf_limits l = {0, DF_GLTF_DEFAULT_MAX_JSON_DEPTH, DF_GLTF_DEFAULT_MAX_JSON_BYTES,
                      DF_GLTF_DEFAULT_MAX_DECODED_BYTES};
  if (o) {
    l.flags = o->flags;
    if (o->max_json_depth) l.max_json_depth = o->max_json_depth;
    if (o->max_json_bytes) l.max_json_bytes = o->max_json_bytes;
    if (o->max_decoded_bytes) l.max_decoded_bytes = o->max_decoded_bytes;
  }
  return l;
}

df_status df_gltf_read_memory(df_context *ctx, const void *data, size_t size, const char *base_dir, df_gltf **out) {
  return df_gltf_read_memory_with(ctx, data, size, base_dir, NULL, out);
}

df_status df_gltf_read_memory_with(df_context *ctx, const void *data, size_t size, const char *base_dir,
                                   const df_gltf_read_options *options, df_gltf **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_read_memory: out is NULL");
  *out = NULL;
  if (!ctx) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "df_gltf_read_memory: ctx is NULL");
  if (!data && size) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_read_memory: data is NULL");
  if (options && (options->flags & ~DF_GLTF_ALLOW_OUTSIDE_PATHS))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_read_options: unknown flags 0x%x",
                   options->flags & ~DF_GLTF_ALLOW_OUTSIDE_PATHS);
  const df_gltf_limits limits = limits_of(options);
  df_status st = df_gltf_prescan(ctx, data ? data : "", size, &limits);
  if (st) return st;
  df_gltf *g = calloc(1, sizeof *g);
  if (!g) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_gltf_read: out of memory");
  g->ctx = ctx;
  g->limits = limits;
  char err[DF_ERROR_CAPACITY - 64];
  unsigned io_flags = (limits.flags & DF_GLTF_ALLOW_OUTSIDE_PATHS) ? DFIO_GLTF_ALLOW_OUTSIDE : 0;
  if (dfio_gltf_parse(data ? data : "", size, base_dir, io_flags, &g->doc, err, sizeof err)) {
    free(g);
    return df_fail(ctx, DF_ERR_IO, "%s", err);
  }
  g->backed_count = backed_count(&g->doc);
  st = load(g);
  if (st) {
    df_gltf_destroy(g);
    return st;
  }
  *out = g;
  return DF_OK;
}

df_status df_gltf_read(df_context *ctx, const char *path, df_gltf **out) {
  return df_gltf_read_with(ctx, path, NULL, out);
}

df_status df_gltf_read_with(df_context *ctx, const char *path, const df_gltf_read_options *options, df_gltf **out) {
  if (!out || !path) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_read: %s is NULL", path ? "out" : "path");
  *out = NULL;
  char *data;
  size_t size;
  df_status st = df_read_file(ctx, path, &data, &size);
  if (st) return st;
  char dir[4096];
  const char *slash = strrchr(path, '/');
  if (slash) snprintf(dir, sizeof dir, "%.*s", (int)(slash - path), path);
  else snprintf(dir, sizeof dir, ".");
  st = df_gltf_read_memory_with(ctx, data, size, dir, options, out);
  free(data);
  if (st) {
    /* Prefix the file name to the message. */
    char msg[DF_ERROR_CAPACITY];
    snprintf(msg, sizeof msg, "%s", df_last_error(ctx));
    df_fail(ctx, st, "%s: %s", path, msg);
  }
  return st;
}

void df_gltf_destroy(df_gltf *g) {
  if (!g) return;
  for (size_t i = 0; i < g->draw_count; ++i) {
    gltf_draw *dr = &g->draws[i];
    df_skin_destroy(dr->skin_obj);
    free(dr->out_pos), free(dr->out_nrm), free(dr->morph_pos), free(dr->morph_nrm), free(dr->morph_tan),
        free(dr->mats);
  }
  for (size_t p = 0; g->prims && p < g->prim_count; ++p) free_prim(&g->prims[p]);
  for (uint32_t s = 0; g->ibm && s < g->doc.skin_count; ++s) free(g->ibm[s]);
  for (uint32_t a = 0; g->anims && a < g->doc.animation_count; ++a) {
    for (uint32_t s = 0; g->anims[a].samplers && s < g->doc.animations[a].sampler_count; ++s)
      free(g->anims[a].samplers[s].times), free(g->anims[a].samplers[s].values);
    free(g->anims[a].samplers);
  }
  for (size_t i = 0; i < g->warning_count; ++i) free(g->warnings[i]);
  free(g->warnings), free(g->draws), free(g->prims), free(g->prim_offset), free(g->ibm), free(g->anims);
  free(g->parent), free(g->order), free(g->global), free(g->state), free(g->weights);
  dfio_gltf_free(&g->doc);
  free(g);
}

/* --------------------------------------------------------------- info */

df_status df_gltf_get_info(const df_gltf *g, df_gltf_info *info) {
  if (!g || !info) return DF_ERR_INVALID_ARGUMENT;
  memset(info, 0, sizeof *info);
  const dfio_gltf *d = &g->doc;
  info->scene = g->scene;
  info->node_count = d->node_count, info->mesh_count = d->mesh_count, info->skin_count = d->skin_count;
  info->animation_count = d->animation_count, info->material_count = d->material_count;
  info->scene_count = d->scene_count;
  info->draw_count = g->draw_count;
  for (size_t i = 0; i < g->draw_count; ++i)
    info->vertex_count += g->draws[i].prim->n, info->triangle_count += g->draws[i].prim->tri_count;
  info->warning_count = g->warning_count;
  return DF_OK;
}

const char *df_gltf_warning(const df_gltf *g, size_t i) {
  return g && i < g->warning_count ? g->warnings[i] : "";
}

df_status df_gltf_get_draw(const df_gltf *g, size_t i, df_gltf_draw *out) {
  if (!g || !out) return DF_ERR_INVALID_ARGUMENT;
  if (i >= g->draw_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "draw %zu does not exist (%zu draws)", i, g->draw_count);
  const gltf_draw *dr = &g->draws[i];
  const dfio_gltf *d = &g->doc;
  memset(out, 0, sizeof *out);
  out->node = dr->node, out->mesh = dr->mesh, out->primitive = dr->primitive, out->skin = dr->skin;
  out->node_name = d->nodes[dr->node].name ? d->nodes[dr->node].name : "";
  out->mesh_name = d->meshes[dr->mesh].name ? d->meshes[dr->mesh].name : "";
  out->vertex_count = dr->prim->n, out->triangle_count = dr->prim->tri_count;
  out->influences = dr->skin >= 0 ? dr->prim->influences : 0;
  out->joint_count = dr->skin >= 0 ? d->skins[dr->skin].joint_count : 0;
  out->morph_targets = dr->prim->targets;
  out->positions = dr->posed ? dr->out_pos : NULL;
  out->normals = dr->posed ? dr->out_nrm : NULL;
  out->triangles = dr->prim->tris;
  return DF_OK;
}

df_status df_gltf_draw_rest(const df_gltf *g, size_t i, const float **positions, const float **normals) {
  if (!g || !positions) return DF_ERR_INVALID_ARGUMENT;
  if (i >= g->draw_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "draw %zu does not exist (%zu draws)", i, g->draw_count);
  *positions = g->draws[i].prim->pos;
  if (normals) *normals = g->draws[i].prim->nrm;
  return DF_OK;
}

df_status df_gltf_draw_target(const df_gltf *g, size_t i, uint32_t target, const float **positions, const float **normals) {
  if (!g || !positions) return DF_ERR_INVALID_ARGUMENT;
  if (i >= g->draw_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "draw %zu does not exist (%zu draws)", i, g->draw_count);
  const gltf_prim *p = g->draws[i].prim;
  if (target >= p->targets)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "draw %zu: morph target %u does not exist (%u targets)", i, target,
                   p->targets);
  *positions = p->dpos ? p->dpos[target] : NULL;
  if (normals) *normals = p->dnrm ? p->dnrm[target] : NULL;
  return DF_OK;
}

df_status df_gltf_draw_skin(const df_gltf *g, size_t i, df_gltf_skin_data *out, float *mats) {
  if (!g || !out) return DF_ERR_INVALID_ARGUMENT;
  if (i >= g->draw_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "draw %zu does not exist (%zu draws)", i, g->draw_count);
  const gltf_draw *dr = &g->draws[i];
  if (dr->skin < 0) return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "draw %zu (node %u) is not skinned", i, dr->node);
  const dfio_gltf_skin *sk = &g->doc.skins[dr->skin];
  out->influences = dr->prim->influences, out->joint_count = sk->joint_count;
  out->joints = dr->prim->joints, out->weights = dr->prim->weights;
  out->joint_nodes = (const uint32_t *)sk->joints; /* validated >= 0 at load */
  for (uint32_t j = 0; mats && j < sk->joint_count; ++j) {
    double m[12];
    affine_mul(g->global + 12 * (size_t)sk->joints[j], g->ibm[dr->skin] + 12 * j, m);
    for (int k = 0; k < 12; ++k) mats[12 * j + k] = (float)m[k];
  }
  return DF_OK;
}

df_status df_gltf_node_rotation(const df_gltf *g, uint32_t node, float q[4]) {
  if (!g || !q) return DF_ERR_INVALID_ARGUMENT;
  if (node >= g->doc.node_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u does not exist (the file has %u)", node, g->doc.node_count);
  const gltf_node_state *ns = &g->state[node];
  if (!ns->use_matrix) { /* T R S: the rotation is the file's own, whatever the scale's signs */
    double n = 0;
    for (int k = 0; k < 4; ++k) n += (double)ns->r[k] * ns->r[k];
    n = sqrt(n);
    for (int k = 0; k < 4; ++k) q[k] = n > 0 ? (float)(ns->r[k] / n) : (k == 3 ? 1.0f : 0.0f);
    return DF_OK;
  }
  const double *l = ns->matrix;
  double a[9] = {l[0], l[1], l[2], l[4], l[5], l[6], l[8], l[9], l[10]}, r[9], sym[9], d[4];
  df_polar3(a, r, sym); /* a mirror stays in sym; r the turn closest to the identity */
  df_quat_from_mat3(r, d);
  for (int k = 0; k < 4; ++k) q[k] = (float)d[k];
  return DF_OK;
}

df_status df_gltf_set_node_rotation(df_gltf *g, uint32_t node, const float q[4]) {
  if (!g || !q) return DF_ERR_INVALID_ARGUMENT;
  if (node >= g->doc.node_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u does not exist (the file has %u)", node, g->doc.node_count);
  double n = 0;
  for (int k = 0; k < 4; ++k) {
    if (!isfinite(q[k])) return df_fail(g->ctx, DF_ERR_NON_FINITE, "df_gltf_set_node_rotation: node %u: q[%d] is not finite", node, k);
    n += (double)q[k] * q[k];
  }
  if (!(n > 0)) return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_set_node_rotation: node %u: q is zero", node);
  gltf_node_state *ns = &g->state[node];
  if (!ns->use_matrix) {
    memcpy(ns->r, q, sizeof ns->r);
  } else { /* T (R S) -> T (R' S): the stretch, mirror and shear kept */
    double *l = ns->matrix;
    double a[9] = {l[0], l[1], l[2], l[4], l[5], l[6], l[8], l[9], l[10]}, r[9], sym[9], rn[12];
    df_polar3(a, r, sym);
    const float t0[3] = {0, 0, 0}, s1[3] = {1, 1, 1};
    trs_matrix(t0, q, s1, rn); /* the new rotation, normalised there */
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        l[4 * i + j] = rn[4 * i] * sym[j] + rn[4 * i + 1] * sym[3 + j] + rn[4 * i + 2] * sym[6 + j];
  }
  update_globals(g);
  return DF_OK;
}

df_status df_gltf_find_node(const df_gltf *g, const char *key, uint32_t *node) {
  if (!g || !key || !node) return DF_ERR_INVALID_ARGUMENT;
  for (uint32_t i = 0; i < g->doc.node_count; ++i)
    if (g->doc.nodes[i].name && !strcmp(g->doc.nodes[i].name, key)) {
      *node = i;
      return DF_OK;
    }
  char *end;
  unsigned long v = strtoul(key, &end, 10);
  if (*key && !*end && v < g->doc.node_count) {
    *node = (uint32_t)v;
    return DF_OK;
  }
  return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "no node named '%s' (and not an index below %u)", key, g->doc.node_count);
}

const char *df_gltf_target_name(const df_gltf *g, uint32_t mesh, uint32_t target) {
  if (!g || mesh >= g->doc.mesh_count) return "";
  const dfio_gltf_mesh *m = &g->doc.meshes[mesh];
  return target < m->target_name_count && m->target_names[target] ? m->target_names[target] : "";
}

df_status df_gltf_get_animation(const df_gltf *g, uint32_t a, df_gltf_animation_info *out) {
  if (!g || !out) return DF_ERR_INVALID_ARGUMENT;
  if (a >= g->doc.animation_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "animation %u does not exist (the file has %u)", a,
                   g->doc.animation_count);
  out->name = g->doc.animations[a].name ? g->doc.animations[a].name : "";
  out->start = g->anims[a].start, out->end = g->anims[a].end;
  out->channels = g->doc.animations[a].channel_count, out->samplers = g->doc.animations[a].sampler_count;
  return DF_OK;
}

df_status df_gltf_find_animation(const df_gltf *g, const char *key, uint32_t *out) {
  if (!g || !key || !out) return DF_ERR_INVALID_ARGUMENT;
  const dfio_gltf *d = &g->doc;
  for (uint32_t a = 0; a < d->animation_count; ++a)
    if (d->animations[a].name && strcmp(d->animations[a].name, key) == 0) return *out = a, DF_OK;
  char *end;
  unsigned long v = strtoul(key, &end, 10);
  if (*key && *end == '\0' && key[0] != '-' && v < d->animation_count) return *out = (uint32_t)v, DF_OK;
  char names[1024] = "";
  size_t len = 0;
  for (uint32_t a = 0; a < d->animation_count && len + 80 < sizeof names; ++a)
    len += (size_t)snprintf(names + len, sizeof names - len, "%s%u '%s'", a ? ", " : "", a,
                            d->animations[a].name ? d->animations[a].name : "");
  return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "no animation '%s' (the file has %u: %s)", key, d->animation_count,
                 d->animation_count ? names : "none");
}

/* --------------------------------------------------------------- pose */

df_status df_gltf_reset_pose(df_gltf *g) {
  if (!g) return DF_ERR_INVALID_ARGUMENT;
  const dfio_gltf *d = &g->doc;
  for (uint32_t i = 0; i < d->node_count; ++i) {
    const dfio_gltf_node *nd = &d->nodes[i];
    gltf_node_state *s = &g->state[i];
    for (int c = 0; c < 3; ++c) s->t[c] = (float)nd->t[c], s->s[c] = (float)nd->s[c];
    for (int c = 0; c < 4; ++c) s->r[c] = (float)nd->r[c];
    s->use_matrix = nd->has_matrix;
    if (nd->has_matrix) from_column_major(nd->matrix, s->matrix);
    if (nd->mesh >= 0) {
      const dfio_gltf_mesh *me = &d->meshes[nd->mesh];
      uint32_t t = me->primitives[0].target_count;
      for (uint32_t k = 0; k < t; ++k)
        g->weights[s->weight_offset + k] =
            (float)(nd->weight_count ? nd->weights[k] : me->weight_count ? me->weights[k] : 0.0);
    }
  }
  update_globals(g);
  return DF_OK;
}

df_status df_gltf_animate(df_gltf *g, uint32_t a, double time) {
  if (!g) return DF_ERR_INVALID_ARGUMENT;
  if (a >= g->doc.animation_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "animation %u does not exist (the file has %u)", a,
                   g->doc.animation_count);
  if (!isfinite(time)) return df_fail(g->ctx, DF_ERR_NON_FINITE, "df_gltf_animate: time is not finite");
  df_gltf_reset_pose(g);
  const dfio_gltf_animation *an = &g->doc.animations[a];
  for (uint32_t c = 0; c < an->channel_count; ++c) {
    const dfio_gltf_channel *ch = &an->channels[c];
    if (ch->node < 0 || ch->path == DFIO_PATH_UNKNOWN) continue;
    const gltf_sampler *s = &g->anims[a].samplers[ch->sampler];
    gltf_node_state *st = &g->state[ch->node];
    float *dst = ch->path == DFIO_PATH_TRANSLATION ? st->t
                 : ch->path == DFIO_PATH_ROTATION  ? st->r
                 : ch->path == DFIO_PATH_SCALE     ? st->s
                                                   : g->weights + st->weight_offset;
    df_anim_sample((df_interpolation)s->interpolation, s->times, s->keys, s->values, s->comps,
                   ch->path == DFIO_PATH_ROTATION, time, dst);
    if (ch->path != DFIO_PATH_WEIGHTS) st->use_matrix = 0;
  }
  update_globals(g);
  return DF_OK;
}

df_status df_gltf_set_node_trs(df_gltf *g, uint32_t node, const float t[3], const float r[4], const float s[3]) {
  if (!g || !t || !r || !s) return DF_ERR_INVALID_ARGUMENT;
  if (node >= g->doc.node_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u does not exist (the file has %u)", node, g->doc.node_count);
  for (int c = 0; c < 4; ++c)
    if (!isfinite(r[c]) || (c < 3 && (!isfinite(t[c]) || !isfinite(s[c]))))
      return df_fail(g->ctx, DF_ERR_NON_FINITE, "df_gltf_set_node_trs: node %u: non-finite value", node);
  gltf_node_state *st = &g->state[node];
  memcpy(st->t, t, sizeof st->t), memcpy(st->r, r, sizeof st->r), memcpy(st->s, s, sizeof st->s);
  st->use_matrix = 0;
  update_globals(g);
  return DF_OK;
}

static uint32_t node_targets(const df_gltf *g, uint32_t node) {
  int32_t m = g->doc.nodes[node].mesh;
  return m >= 0 ? g->doc.meshes[m].primitives[0].target_count : 0;
}

df_status df_gltf_set_node_weights(df_gltf *g, uint32_t node, const float *w, uint32_t count) {
  if (!g || (!w && count)) return DF_ERR_INVALID_ARGUMENT;
  if (node >= g->doc.node_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u does not exist (the file has %u)", node, g->doc.node_count);
  if (count != node_targets(g, node))
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u: %u weights given, it has %u morph targets", node, count,
                   node_targets(g, node));
  for (uint32_t k = 0; k < count; ++k)
    if (!isfinite(w[k])) return df_fail(g->ctx, DF_ERR_NON_FINITE, "node %u: weight %u is not finite", node, k);
  memcpy(g->weights + g->state[node].weight_offset, w, sizeof(float) * count);
  return DF_OK;
}

df_status df_gltf_node_transform(const df_gltf *g, uint32_t node, float local[12], float global[12]) {
  if (!g) return DF_ERR_INVALID_ARGUMENT;
  if (node >= g->doc.node_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u does not exist (the file has %u)", node, g->doc.node_count);
  double l[12];
  local_matrix(g, node, l);
  for (int k = 0; k < 12; ++k) {
    if (local) local[k] = (float)l[k];
    if (global) global[k] = (float)g->global[12 * (size_t)node + k];
  }
  return DF_OK;
}

df_status df_gltf_node_weights(const df_gltf *g, uint32_t node, const float **w, uint32_t *count) {
  if (!g || !w || !count) return DF_ERR_INVALID_ARGUMENT;
  if (node >= g->doc.node_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "node %u does not exist (the file has %u)", node, g->doc.node_count);
  *count = node_targets(g, node);
  *w = g->weights + g->state[node].weight_offset;
  return DF_OK;
}

static void normalize3(float *v) {
  double n = sqrt((double)v[0] * v[0] + (double)v[1] * v[1] + (double)v[2] * v[2]);
  if (n > 0)
    for (int c = 0; c < 3; ++c) v[c] = (float)(v[c] / n);
}

/* Morph targets into dr->morph_*; returns 1 when any weight is non-zero. */
static int morph(df_gltf *g, gltf_draw *dr) {
  const gltf_prim *p = dr->prim;
  const float *w = g->weights + g->state[dr->node].weight_offset;
  int any = 0;
  for (uint32_t t = 0; t < p->targets; ++t) any |= w[t] != 0;
  if (!any) return 0;
  const size_t n = p->n;
  memcpy(dr->morph_pos, p->pos, sizeof(float) * 3 * n);
  if (p->nrm) memcpy(dr->morph_nrm, p->nrm, sizeof(float) * 3 * n);
  if (p->tan) memcpy(dr->morph_tan, p->tan, sizeof(float) * 4 * n);
  for (uint32_t t = 0; t < p->targets; ++t) {
    if (w[t] == 0) continue;
    const float wt = w[t];
    if (p->dpos[t])
      for (size_t i = 0; i < 3 * n; ++i) dr->morph_pos[i] += wt * p->dpos[t][i];
    if (p->dnrm[t])
      for (size_t i = 0; i < 3 * n; ++i) dr->morph_nrm[i] += wt * p->dnrm[t][i];
    if (p->dtan[t])
      for (size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) dr->morph_tan[4 * i + (size_t)c] += wt * p->dtan[t][3 * i + (size_t)c];
  }
  for (size_t i = 0; i < n; ++i) {
    if (p->nrm) normalize3(dr->morph_nrm + 3 * i);
    if (p->tan) normalize3(dr->morph_tan + 4 * i);
  }
  return 1;
}

static df_status ensure_draw_buffers(df_gltf *g, gltf_draw *dr) {
  if (dr->out_pos) return DF_OK;
  const gltf_prim *p = dr->prim;
  size_t n = p->n ? p->n : 1;
  dr->out_pos = malloc(sizeof(float) * 3 * n);
  if (p->nrm) dr->out_nrm = malloc(sizeof(float) * 3 * n);
  if (p->targets) {
    dr->morph_pos = malloc(sizeof(float) * 3 * n);
    if (p->nrm) dr->morph_nrm = malloc(sizeof(float) * 3 * n);
    if (p->tan) dr->morph_tan = malloc(sizeof(float) * 4 * n);
  }
  if (dr->skin >= 0) dr->mats = malloc(sizeof(float) * 12 * g->doc.skins[dr->skin].joint_count);
  if (!dr->out_pos || (p->nrm && !dr->out_nrm) || (p->targets && (!dr->morph_pos || (p->nrm && !dr->morph_nrm) ||
                                                                 (p->tan && !dr->morph_tan))) ||
      (dr->skin >= 0 && !dr->mats))
    return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory posing node %u", dr->node);
  return DF_OK;
}

/* x' = M x, n' = normalize(cof(A) n) for an unskinned draw. */
static void place(const double m[12], const float *pos, const float *nrm, size_t n, float *op, float *on) {
  double a[9] = {m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]}, c[9];
  df_cofactor3(a, c);
  for (size_t i = 0; i < n; ++i) {
    const float *x = pos + 3 * i;
    for (int r = 0; r < 3; ++r) op[3 * i + (size_t)r] = (float)(m[4 * r] * x[0] + m[4 * r + 1] * x[1] + m[4 * r + 2] * x[2] + m[4 * r + 3]);
    if (nrm) {
      const float *v = nrm + 3 * i;
      for (int r = 0; r < 3; ++r) on[3 * i + (size_t)r] = (float)(c[3 * r] * v[0] + c[3 * r + 1] * v[1] + c[3 * r + 2] * v[2]);
      normalize3(on + 3 * i);
    }
  }
}

static df_status pose_draw(df_gltf *g, gltf_draw *dr, df_skin_method method) {
  df_status st;
  if ((st = ensure_draw_buffers(g, dr))) return st;
  const gltf_prim *p = dr->prim;
  const int morphed = p->targets && morph(g, dr);
  const float *pos = morphed ? dr->morph_pos : p->pos, *nrm = morphed ? dr->morph_nrm : p->nrm;
  const float *tan = morphed ? dr->morph_tan : p->tan;
  if (p->n == 0) return DF_OK;
  if (dr->skin < 0) {
    place(g->global + 12 * (size_t)dr->node, pos, nrm, p->n, dr->out_pos, dr->out_nrm);
    return DF_OK;
  }
  const dfio_gltf_skin *sk = &g->doc.skins[dr->skin];
  for (uint32_t j = 0; j < sk->joint_count; ++j) {
    double m[12];
    affine_mul(g->global + 12 * (size_t)sk->joints[j], g->ibm[dr->skin] + 12 * j, m);
    for (int k = 0; k < 12; ++k) dr->mats[12 * j + k] = (float)m[k];
  }
  for (size_t k = 0; k < 12u * sk->joint_count; ++k)
    if (!isfinite(dr->mats[k]))
      return df_fail(g->ctx, DF_ERR_NON_FINITE, "skin %d: joint %zu matrix is not finite in float", dr->skin, k / 12);
  if (!dr->skin_obj) {
    df_skin_desc desc = {0};
    desc.vertex_count = p->n;
    desc.influences = p->influences;
    desc.joint_count = sk->joint_count;
    desc.positions = (df_view){pos, p->n * 12, 0};
    if (nrm) desc.normals = (df_view){nrm, p->n * 12, 0};
    if (tan) desc.tangents = (df_view){tan, p->n * 16, 0};
    desc.joints = (df_view){p->joints, p->n * p->influences * 2, 0};
    desc.weights = (df_view){p->weights, p->n * p->influences * 4, 0};
    desc.method = method;
    if ((st = df_skin_create(g->ctx, &desc, &dr->skin_obj))) {
      char msg[DF_ERROR_CAPACITY];
      snprintf(msg, sizeof msg, "%s", df_last_error(g->ctx));
      return df_fail(g->ctx, st, "mesh %u primitive %u (node %u): %s", dr->mesh, dr->primitive, dr->node, msg);
    }
    dr->skin_rest_morphed = morphed;
  } else if (morphed || dr->skin_rest_morphed) {
    df_skin_rest rest = {{pos, p->n * 12, 0}, {nrm, nrm ? p->n * 12 : 0, 0}, {tan, tan ? p->n * 16 : 0, 0}};
    if ((st = df_skin_set_rest(dr->skin_obj, &rest))) return st;
    dr->skin_rest_morphed = morphed;
  }
  if ((st = df_skin_set_method(dr->skin_obj, method))) return st;
  df_skin_output o = {{dr->out_pos, p->n * 12, 0}, {dr->out_nrm, dr->out_nrm ? p->n * 12 : 0, 0}, {NULL, 0, 0}};
  return df_skin_run(dr->skin_obj, dr->mats, &o);
}

df_status df_gltf_pose(df_gltf *g, df_skin_method method) {
  if (!g) return DF_ERR_INVALID_ARGUMENT;
  if (method != DF_SKIN_LBS && method != DF_SKIN_DQS)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_pose: unknown method %d", (int)method);
  for (size_t i = 0; i < g->draw_count; ++i) {
    g->draws[i].posed = 0;
    df_status st = pose_draw(g, &g->draws[i], method);
    if (st) return st;
    g->draws[i].posed = 1;
  }
  return DF_OK;
}

df_status df_gltf_posed_mesh(const df_gltf *g, df_mesh *out) {
  if (!g || !out) return DF_ERR_INVALID_ARGUMENT;
  memset(out, 0, sizeof *out);
  size_t nv = 0, nt = 0;
  int normals = g->draw_count > 0;
  for (size_t i = 0; i < g->draw_count; ++i) {
    if (!g->draws[i].posed) return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_posed_mesh: call df_gltf_pose first");
    nv += g->draws[i].prim->n, nt += g->draws[i].prim->tri_count;
    normals &= g->draws[i].out_nrm != NULL;
  }
  if (nv > UINT32_MAX || nt > UINT32_MAX / 3)
    return df_fail(g->ctx, DF_ERR_SIZE_OVERFLOW, "posed mesh: %zu vertices / %zu triangles exceed 32-bit indices", nv, nt);
  out->positions = malloc(sizeof(float) * 3 * (nv ? nv : 1));
  out->normals = normals ? malloc(sizeof(float) * 3 * (nv ? nv : 1)) : NULL;
  out->face_offsets = malloc(sizeof(uint32_t) * (nt + 1));
  out->face_indices = malloc(sizeof(uint32_t) * 3 * (nt ? nt : 1));
  if (!out->positions || (normals && !out->normals) || !out->face_offsets || !out->face_indices) {
    df_mesh_free(out);
    return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "posed mesh: out of memory");
  }
  size_t v0 = 0, t0 = 0;
  for (size_t i = 0; i < g->draw_count; ++i) {
    const gltf_draw *dr = &g->draws[i];
    memcpy(out->positions + 3 * v0, dr->out_pos, sizeof(float) * 3 * dr->prim->n);
    if (normals) memcpy(out->normals + 3 * v0, dr->out_nrm, sizeof(float) * 3 * dr->prim->n);
    for (size_t t = 0; t < 3 * dr->prim->tri_count; ++t) out->face_indices[3 * t0 + t] = (uint32_t)(v0 + dr->prim->tris[t]);
    v0 += dr->prim->n, t0 += dr->prim->tri_count;
  }
  for (size_t f = 0; f <= nt; ++f) out->face_offsets[f] = (uint32_t)(3 * f);
  out->vertex_count = nv, out->face_count = nt;
  return DF_OK;
}
