/* The posed-frame writer (df_gltf_writer): frames of a posed glTF as one
 * .glb or .gltf whose nodes each show one frame, switched by a STEP scale
 * animation.
 *
 * Frames are streamed: each df_gltf_writer_add_frame appends its vertex
 * data to an unnamed temporary file at once and keeps only a few numbers
 * per draw, and an index list shared by every frame is stored once. The
 * JSON is written here (tinygltf serialises a whole in-memory model: 3 000
 * CesiumMan frames took 1.9 GB resident that way), then the binary data is
 * copied from the temporary file into the output, as the GLB's BIN chunk
 * or base64 in a data URI. Memory: O(frames x draws) numbers. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#define GLB_MAGIC 0x46546C67u
#define GLB_VERSION 2u
#define GLB_CHUNK_JSON 0x4E4F534Au
#define GLB_CHUNK_BIN 0x004E4942u
#define COPY_CHUNK ((size_t)3 << 20) /* a multiple of 3: whole base64 groups */

typedef struct frame_draw {
  size_t n, tris;
  uint64_t pos_off, nrm_off; /* nrm_off UINT64_MAX: no normals */
  size_t index_set;          /* into df_gltf_writer.sets; SIZE_MAX: points */
  float lo[3], hi[3];
  char name[80];
} frame_draw;

/* One index list, written once and shared by every frame drawing it. */
typedef struct index_set {
  const void *key; /* the primitive it came from */
  size_t count, vertices;
  uint64_t hash, off;
  int u16;
} index_set;

struct df_gltf_writer {
  df_context *ctx;
  FILE *bin; /* the frames' binary data, unnamed (tmpfile) */
  uint64_t bin_size;
  double *times;
  size_t *first_draw; /* per frame, into draws; frame f has first_draw[f+1] - first_draw[f] */
  size_t count, frame_cap, first_cap;
  frame_draw *draws;
  size_t draw_count, draw_cap;
  index_set *sets;
  size_t set_count, set_cap;
  int broken; /* a failed write left the temporary file unusable */
};

df_status df_gltf_writer_create(df_context *ctx, df_gltf_writer **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_writer_create: out is NULL");
  *out = calloc(1, sizeof **out);
  if (!*out) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_gltf_writer_create: out of memory");
  (*out)->ctx = ctx;
  return DF_OK;
}

void df_gltf_writer_destroy(df_gltf_writer *w) {
  if (!w) return;
  if (w->bin) fclose(w->bin);
  free(w->times), free(w->first_draw), free(w->draws), free(w->sets);
  free(w);
}

/* Appends bytes to the temporary file at a 4-byte boundary; its offset. */
static df_status put(df_gltf_writer *w, const void *data, size_t bytes, uint64_t *off) {
  static const uint8_t zeros[4] = {0};
  size_t pad = (size_t)((4 - (w->bin_size & 3)) & 3);
  if ((pad && fwrite(zeros, 1, pad, w->bin) != pad) || (bytes && fwrite(data, 1, bytes, w->bin) != bytes)) {
    w->broken = 1;
    return df_fail(w->ctx, DF_ERR_IO, "df_gltf_writer_add_frame: the temporary frame file: %s", strerror(errno));
  }
  *off = w->bin_size + pad;
  w->bin_size += pad + bytes;
  return DF_OK;
}

static uint64_t fnv1a(const void *p, size_t n, uint64_t h) {
  const uint8_t *b = p;
  for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}

/* The index set of a primitive's triangles: the existing one when the
 * same list was written before, else a new one. */
static df_status index_set_of(df_gltf_writer *w, const gltf_prim *p, size_t *out) {
  const size_t count = 3 * p->tri_count;
  uint64_t h = fnv1a(p->tris, sizeof(uint32_t) * count, 1469598103934665603ull);
  for (size_t s = 0; s < w->set_count; ++s)
    if (w->sets[s].key == (const void *)p && w->sets[s].count == count && w->sets[s].vertices == p->n &&
        w->sets[s].hash == h) {
      *out = s;
      return DF_OK;
    }
  if (df_grow((void **)&w->sets, w->set_count + 1, &w->set_cap, sizeof *w->sets))
    return df_fail(w->ctx, DF_ERR_OUT_OF_MEMORY, "df_gltf_writer_add_frame: out of memory");
  index_set *is = &w->sets[w->set_count];
  *is = (index_set){p, count, p->n, h, 0, p->n <= 65535};
  df_status st;
  if (is->u16) {
    uint16_t *s16 = malloc(sizeof(uint16_t) * (count ? count : 1));
    if (!s16) return df_fail(w->ctx, DF_ERR_OUT_OF_MEMORY, "df_gltf_writer_add_frame: out of memory");
    for (size_t i = 0; i < count; ++i) s16[i] = (uint16_t)p->tris[i];
    st = put(w, s16, sizeof(uint16_t) * count, &is->off);
    free(s16);
  } else {
    st = put(w, p->tris, sizeof(uint32_t) * count, &is->off);
  }
  if (st) return st;
  *out = w->set_count++;
  return DF_OK;
}

df_status df_gltf_writer_add_frame(df_gltf_writer *w, const df_gltf *g, double time) {
  if (!w || !g) return DF_ERR_INVALID_ARGUMENT;
  if (w->broken) return df_fail(w->ctx, DF_ERR_IO, "df_gltf_writer_add_frame: an earlier write to the frame file failed");
  if (!isfinite(time)) return df_fail(w->ctx, DF_ERR_NON_FINITE, "df_gltf_writer_add_frame: time is not finite");
  if (w->count && !(time > w->times[w->count - 1]))
    return df_fail(w->ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_writer_add_frame: time %g is not after the last frame's %g",
                   time, w->times[w->count - 1]);
  for (size_t i = 0; i < g->draw_count; ++i)
    if (!g->draws[i].posed) return df_fail(w->ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_writer_add_frame: call df_gltf_pose first");
  if (!w->bin && !(w->bin = tmpfile()))
    return df_fail(w->ctx, DF_ERR_IO, "df_gltf_writer_add_frame: cannot create a temporary file: %s", strerror(errno));
  if (df_grow((void **)&w->times, w->count + 1, &w->frame_cap, sizeof *w->times) ||
      df_grow((void **)&w->first_draw, w->count + 2, &w->first_cap, sizeof *w->first_draw) ||
      df_grow((void **)&w->draws, w->draw_count + g->draw_count, &w->draw_cap, sizeof *w->draws))
    return df_fail(w->ctx, DF_ERR_OUT_OF_MEMORY, "df_gltf_writer_add_frame: out of memory");
  df_status st = DF_OK;
  const size_t first = w->draw_count;
  for (size_t i = 0; i < g->draw_count && !st; ++i) {
    const gltf_draw *dr = &g->draws[i];
    frame_draw *fd = &w->draws[first + i];
    memset(fd, 0, sizeof *fd);
    fd->n = dr->prim->n, fd->tris = dr->prim->tri_count, fd->nrm_off = UINT64_MAX, fd->index_set = SIZE_MAX;
    for (int c = 0; c < 3; ++c) fd->lo[c] = INFINITY, fd->hi[c] = -INFINITY;
    for (size_t v = 0; v < fd->n; ++v)
      for (int c = 0; c < 3; ++c) {
        float x = dr->out_pos[3 * v + (size_t)c];
        if (x < fd->lo[c]) fd->lo[c] = x;
        if (x > fd->hi[c]) fd->hi[c] = x;
      }
    if (fd->n == 0)
      for (int c = 0; c < 3; ++c) fd->lo[c] = fd->hi[c] = 0;
    st = put(w, dr->out_pos, sizeof(float) * 3 * fd->n, &fd->pos_off);
    if (!st && dr->out_nrm) st = put(w, dr->out_nrm, sizeof(float) * 3 * fd->n, &fd->nrm_off);
    if (!st && fd->tris) st = index_set_of(w, dr->prim, &fd->index_set);
    const char *nn = g->doc.nodes[dr->node].name;
    snprintf(fd->name, sizeof fd->name, "%s", nn && *nn ? nn : "node");
  }
  if (st) return st;
  w->first_draw[w->count] = first;
  w->draw_count = first + g->draw_count;
  w->times[w->count++] = time;
  w->first_draw[w->count] = w->draw_count;
  return DF_OK;
}

/* ------------------------------------------------------------ the JSON */

typedef struct text {
  char *s;
  size_t len, cap;
  int oom;
} text;

static void add(text *t, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void add(text *t, const char *fmt, ...) {
  if (t->oom) return;
  for (;;) {
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(t->s ? t->s + t->len : NULL, t->s ? t->cap - t->len : 0, fmt, ap);
    va_end(ap);
    if (n < 0) {
      t->oom = 1;
      return;
    }
    if (t->s && t->len + (size_t)n < t->cap) {
      t->len += (size_t)n;
      return;
    }
    size_t cap = t->cap ? 2 * t->cap : 4096;
    while (cap <= t->len + (size_t)n) cap *= 2;
    char *p = realloc(t->s, cap);
    if (!p) {
      t->oom = 1;
      return;
    }
    t->s = p, t->cap = cap;
  }
}

/* A JSON string: quotes, backslashes and control bytes escaped. */
static void add_string(text *t, const char *s) {
  add(t, "\"");
  for (; *s; ++s) {
    unsigned char c = (unsigned char)*s;
    if (c == '"' || c == '\\') add(t, "\\%c", c);
    else if (c < 0x20) add(t, "\\u%04x", c);
    else add(t, "%c", c);
  }
  add(t, "\"");
}

/* The document, every member but "buffers" (the caller closes it with the
 * one buffer). Views and accessors are numbered as they are emitted; the
 * animation's times and scales sit after the frames' data at anim_off. */
static void document(const df_gltf_writer *w, text *t, uint64_t anim_off) {
  const size_t N = w->draw_count, F = w->count;
  add(t, "{\"asset\":{\"version\":\"2.0\",\"generator\":\"libdeform %d.%d.%d\"},\"scene\":0,\"scenes\":[{\"nodes\":[",
      DF_VERSION_MAJOR, DF_VERSION_MINOR, DF_VERSION_PATCH);
  for (size_t i = 0; i < N; ++i) add(t, "%s%zu", i ? "," : "", i);
  add(t, "]}],\"nodes\":[");
  for (size_t f = 0, node = 0; f < F; ++f)
    for (size_t d = w->first_draw[f]; d < w->first_draw[f + 1]; ++d, ++node) {
      char name[128];
      if (F > 1) snprintf(name, sizeof name, "frame%04zu/%s", f, w->draws[d].name);
      else snprintf(name, sizeof name, "%s", w->draws[d].name);
      add(t, "%s{\"name\":", node ? "," : "");
      add_string(t, name);
      add(t, ",\"mesh\":%zu%s}", node, f > 0 ? ",\"scale\":[0,0,0]" : ""); /* static viewers show frame 0 */
    }
  /* bufferViews: per draw its positions (and normals), per index set its
     list, per frame its animation times and scales */
  add(t, "],\"bufferViews\":[");
  size_t views = 0;
  for (size_t d = 0; d < N; ++d) {
    const frame_draw *fd = &w->draws[d];
    add(t, "%s{\"buffer\":0,\"byteOffset\":%llu,\"byteLength\":%zu}", views++ ? "," : "",
        (unsigned long long)fd->pos_off, 12 * fd->n);
    if (fd->nrm_off != UINT64_MAX)
      add(t, ",{\"buffer\":0,\"byteOffset\":%llu,\"byteLength\":%zu}", (unsigned long long)fd->nrm_off, 12 * fd->n), ++views;
  }
  const size_t set_view0 = views;
  for (size_t s = 0; s < w->set_count; ++s, ++views)
    add(t, "%s{\"buffer\":0,\"byteOffset\":%llu,\"byteLength\":%zu}", views ? "," : "",
        (unsigned long long)w->sets[s].off, w->sets[s].count * (w->sets[s].u16 ? 2u : 4u));
  const size_t anim_view0 = views;
  if (F > 1)
    add(t, ",{\"buffer\":0,\"byteOffset\":%llu,\"byteLength\":%zu}", (unsigned long long)anim_off, 48 * F);
  /* accessors in the same order */
  add(t, "],\"accessors\":[");
  size_t acc = 0, view = 0;
  size_t *pos_acc = malloc(sizeof(size_t) * 2 * (N ? N : 1));
  if (!pos_acc) {
    t->oom = 1;
    return;
  }
  for (size_t d = 0; d < N; ++d) {
    const frame_draw *fd = &w->draws[d];
    pos_acc[2 * d] = acc;
    add(t, "%s{\"bufferView\":%zu,\"componentType\":%d,\"count\":%zu,\"type\":\"VEC3\",\"min\":[%.9g,%.9g,%.9g],"
           "\"max\":[%.9g,%.9g,%.9g]}",
        acc++ ? "," : "", view++, DFIO_GLTF_FLOAT, fd->n, fd->lo[0], fd->lo[1], fd->lo[2], fd->hi[0], fd->hi[1], fd->hi[2]);
    pos_acc[2 * d + 1] = SIZE_MAX;
    if (fd->nrm_off != UINT64_MAX) {
      pos_acc[2 * d + 1] = acc++;
      add(t, ",{\"bufferView\":%zu,\"componentType\":%d,\"count\":%zu,\"type\":\"VEC3\"}", view++, DFIO_GLTF_FLOAT, fd->n);
    }
  }
  const size_t set_acc0 = acc;
  for (size_t s = 0; s < w->set_count; ++s, ++acc)
    add(t, "%s{\"bufferView\":%zu,\"componentType\":%d,\"count\":%zu,\"type\":\"SCALAR\"}", acc ? "," : "",
        set_view0 + s, w->sets[s].u16 ? DFIO_GLTF_UNSIGNED_SHORT : DFIO_GLTF_UNSIGNED_INT, w->sets[s].count);
  /* Frame f's node has scale 1 from its time to the next frame's, 0 before
     and after (STEP): at most three keys, [0, t_f, t_f+1] from frame 0. */
  const size_t anim_acc0 = acc;
  for (size_t f = 0; F > 1 && f < F; ++f) {
    size_t keys = f == 0 || f == F - 1 ? 2 : 3;
    double t0 = 0, t1 = f == 0 ? w->times[1] - w->times[0] : w->times[f] - w->times[0];
    double t2 = f + 1 < F ? w->times[f + 1] - w->times[0] : t1;
    add(t, ",{\"bufferView\":%zu,\"byteOffset\":%zu,\"componentType\":%d,\"count\":%zu,\"type\":\"SCALAR\","
           "\"min\":[%.9g],\"max\":[%.9g]}",
        anim_view0, 48 * f, DFIO_GLTF_FLOAT, keys, t0, (float)(keys == 3 ? t2 : t1));
    add(t, ",{\"bufferView\":%zu,\"byteOffset\":%zu,\"componentType\":%d,\"count\":%zu,\"type\":\"VEC3\"}", anim_view0,
        48 * f + 12, DFIO_GLTF_FLOAT, keys);
    acc += 2;
  }
  add(t, "],\"meshes\":[");
  for (size_t d = 0; d < N; ++d) {
    const frame_draw *fd = &w->draws[d];
    add(t, "%s{\"primitives\":[{\"attributes\":{\"POSITION\":%zu", d ? "," : "", pos_acc[2 * d]);
    if (pos_acc[2 * d + 1] != SIZE_MAX) add(t, ",\"NORMAL\":%zu", pos_acc[2 * d + 1]);
    add(t, "}");
    if (fd->index_set != SIZE_MAX) add(t, ",\"indices\":%zu,\"mode\":4}]}", set_acc0 + fd->index_set);
    else add(t, ",\"mode\":0}]}"); /* points */
  }
  add(t, "]");
  free(pos_acc);
  if (F > 1) {
    add(t, ",\"animations\":[{\"name\":\"frames\",\"samplers\":[");
    for (size_t f = 0; f < F; ++f)
      add(t, "%s{\"input\":%zu,\"output\":%zu,\"interpolation\":\"STEP\"}", f ? "," : "", anim_acc0 + 2 * f,
          anim_acc0 + 2 * f + 1);
    add(t, "],\"channels\":[");
    for (size_t f = 0, node = 0; f < F; ++f)
      for (size_t d = w->first_draw[f]; d < w->first_draw[f + 1]; ++d, ++node)
        add(t, "%s{\"sampler\":%zu,\"target\":{\"node\":%zu,\"path\":\"scale\"}}", node ? "," : "", f, node);
    add(t, "]}]");
  }
}

/* Per frame 12 floats at 48-byte strides: three times, then three scales. */
static float *animation_block(const df_gltf_writer *w) {
  float *a = calloc(12 * (w->count ? w->count : 1), sizeof(float));
  if (!a) return NULL;
  const size_t F = w->count;
  for (size_t f = 0; F > 1 && f < F; ++f) {
    float *k = a + 12 * f;
    const double base = w->times[0];
    if (f == 0) {
      k[0] = 0, k[1] = (float)(w->times[1] - base);
      k[3] = k[4] = k[5] = 1; /* scales: 1, then 0 */
    } else if (f == F - 1) {
      k[0] = 0, k[1] = (float)(w->times[f] - base);
      k[6] = k[7] = k[8] = 1; /* 0, then 1 */
    } else {
      k[0] = 0, k[1] = (float)(w->times[f] - base), k[2] = (float)(w->times[f + 1] - base);
      k[6] = k[7] = k[8] = 1; /* 0, 1, 0 */
    }
  }
  return a;
}

static void put32(uint8_t *p, uint32_t v) {
  p[0] = (uint8_t)v, p[1] = (uint8_t)(v >> 8), p[2] = (uint8_t)(v >> 16), p[3] = (uint8_t)(v >> 24);
}

static size_t base64(const uint8_t *in, size_t n, char *out) {
  static const char tab[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  size_t o = 0;
  for (size_t i = 0; i < n; i += 3) {
    uint32_t v = (uint32_t)in[i] << 16 | (i + 1 < n ? (uint32_t)in[i + 1] << 8 : 0) | (i + 2 < n ? in[i + 2] : 0);
    out[o++] = tab[v >> 18 & 63], out[o++] = tab[v >> 12 & 63];
    out[o++] = i + 1 < n ? tab[v >> 6 & 63] : '=';
    out[o++] = i + 2 < n ? tab[v & 63] : '=';
  }
  return o;
}

/* The binary data (frames from the temporary file, then the animation
 * block) into f, raw or as base64. Base64 groups must not straddle
 * chunks: the block goes through the same buffer as the file's tail. */
static int copy_binary(df_gltf_writer *w, FILE *f, const float *anim, size_t anim_bytes, int b64) {
  uint8_t *buf = malloc(COPY_CHUNK + 64);
  char *enc = b64 ? malloc(4 * (COPY_CHUNK / 3) + 96) : NULL;
  int ok = buf && (!b64 || enc);
  if (ok && w->bin) ok = fflush(w->bin) == 0 && fseek(w->bin, 0, SEEK_SET) == 0;
  uint64_t left = w->bin ? w->bin_size : 0;
  size_t have = 0, anim_done = 0;
  while (ok && (left || anim_done < anim_bytes || have)) {
    size_t want = COPY_CHUNK - have;
    if (left) {
      size_t r = left < want ? (size_t)left : want;
      if (fread(buf + have, 1, r, w->bin) != r) ok = 0;
      have += r, left -= r;
    } else if (anim_done < anim_bytes) {
      size_t r = anim_bytes - anim_done < want ? anim_bytes - anim_done : want;
      memcpy(buf + have, (const uint8_t *)anim + anim_done, r);
      have += r, anim_done += r;
    }
    const int last = !left && anim_done == anim_bytes;
    if (have == COPY_CHUNK || last) {
      if (b64) {
        size_t whole = last ? have : have / 3 * 3, e = base64(buf, whole, enc);
        ok = ok && fwrite(enc, 1, e, f) == e;
        memmove(buf, buf + whole, have - whole);
        have -= whole;
      } else {
        ok = ok && fwrite(buf, 1, have, f) == have;
        have = 0;
      }
    }
  }
  free(buf), free(enc);
  return ok ? 0 : -1;
}

df_status df_gltf_writer_write(df_gltf_writer *w, const char *path) {
  if (!w || !path) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = w->ctx;
  if (w->count == 0) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: no frames to write", path);
  if (w->broken) return df_fail(ctx, DF_ERR_IO, "%s: an earlier write to the frame file failed; nothing written", path);
  const char *dot = strrchr(path, '.'), *slash = strrchr(path, '/');
  if (dot && slash && dot < slash) dot = NULL;
  const int binary = dot && !strcasecmp(dot, ".glb");
  if (!dot || (!binary && strcasecmp(dot, ".gltf")))
    return df_fail(ctx, DF_ERR_IO, "%s: a glTF output needs the extension .gltf or .glb", path);
  const uint64_t anim_off = (w->bin_size + 3) & ~(uint64_t)3;
  const size_t anim_bytes = w->count > 1 ? 48 * w->count : 0;
  const uint64_t total_bin = anim_off + anim_bytes;
  float *anim = animation_block(w);
  text t = {0};
  if (anim) document(w, &t, anim_off);
  if (!anim || t.oom) {
    free(anim), free(t.s);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory building the glTF document", path);
  }
  /* the frames' data is padded to anim_off: the animation block starts there */
  static const uint8_t zeros[4] = {0};
  if (w->bin && anim_off > w->bin_size &&
      fwrite(zeros, 1, (size_t)(anim_off - w->bin_size), w->bin) != (size_t)(anim_off - w->bin_size)) {
    free(anim), free(t.s);
    w->broken = 1;
    return df_fail(ctx, DF_ERR_IO, "%s: the temporary frame file: %s; nothing written", path, strerror(errno));
  }
  if (w->bin) w->bin_size = anim_off;
  df_status st;
  df_output out;
  if (binary) {
    add(&t, ",\"buffers\":[{\"byteLength\":%llu}]}", (unsigned long long)total_bin);
    while (!t.oom && t.len % 4) add(&t, " ");
    const uint64_t bin_chunk = (total_bin + 3) & ~(uint64_t)3, length = 12 + 8 + t.len + 8 + bin_chunk;
    if (t.oom) st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory building the glTF document", path);
    else if (length > UINT32_MAX)
      st = df_fail(ctx, DF_ERR_LIMIT, "%s: %llu bytes do not fit GLB's 32-bit length (write fewer frames per file)", path,
                   (unsigned long long)length);
    else if (!(st = df_output_open(ctx, path, &out))) {
      uint8_t head[20];
      put32(head, GLB_MAGIC), put32(head + 4, GLB_VERSION), put32(head + 8, (uint32_t)length);
      put32(head + 12, (uint32_t)t.len), put32(head + 16, GLB_CHUNK_JSON);
      uint8_t bin_head[8];
      put32(bin_head, (uint32_t)bin_chunk), put32(bin_head + 4, GLB_CHUNK_BIN);
      int ok = fwrite(head, 1, 20, out.f) == 20 && fwrite(t.s, 1, t.len, out.f) == t.len &&
               fwrite(bin_head, 1, 8, out.f) == 8 && !copy_binary(w, out.f, anim, anim_bytes, 0) &&
               fwrite(zeros, 1, (size_t)(bin_chunk - total_bin), out.f) == (size_t)(bin_chunk - total_bin);
      if (ok) st = df_output_commit(ctx, &out);
      else {
        df_output_abort(&out);
        st = df_fail(ctx, DF_ERR_IO, "%s: writing failed: %s; nothing written", path, strerror(errno ? errno : EIO));
      }
    }
  } else {
    add(&t, ",\"buffers\":[{\"byteLength\":%llu,\"uri\":\"data:application/octet-stream;base64,",
        (unsigned long long)total_bin);
    if (t.oom) st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory building the glTF document", path);
    else if (!(st = df_output_open(ctx, path, &out))) {
      int ok = fwrite(t.s, 1, t.len, out.f) == t.len && !copy_binary(w, out.f, anim, anim_bytes, 1) &&
               fputs("\"}]}\n", out.f) >= 0;
      if (ok) st = df_output_commit(ctx, &out);
      else {
        df_output_abort(&out);
        st = df_fail(ctx, DF_ERR_IO, "%s: writing failed: %s; nothing written", path, strerror(errno ? errno : EIO));
      }
    }
  }
  /* further frames append after the data written so far */
  if (w->bin && fseek(w->bin, 0, SEEK_END) != 0) w->broken = 1;
  free(anim), free(t.s);
  return st;
}
