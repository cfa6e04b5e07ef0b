/* Our own scan of a mesh file before OpenMesh reads it. OpenMesh's readers
 * trust their input: a truncated PLY header sends its reader into a loop
 * that prints "Unsupported entry type" hundreds of millions of times
 * before std::bad_alloc, and its OBJ reader skips a "v nan 0 0" line,
 * silently shifting every later vertex index. The scan rejects such files
 * with a line number or byte offset before OpenMesh sees them. */
#include "core/internal.h"
#include "mesh/mesh_internal.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static const char *next_line(const char **p, const char *end, size_t *len) {
  if (*p >= end) return NULL;
  const char *s = *p, *e = memchr(s, '\n', (size_t)(end - s));
  if (!e) e = end;
  *len = (size_t)(e - s);
  *p = e < end ? e + 1 : end;
  return s;
}

/* Parses `count` numbers from the line; 0 on success, else the index of the
 * first bad one (1-based), negative when it is NaN/Inf. */
static int parse_numbers(const char *s, const char *end, int count) {
  for (int i = 0; i < count; ++i) {
    while (s < end && (*s == ' ' || *s == '\t')) ++s;
    char *stop;
    double v = strtod(s, &stop);
    if (stop == s || stop > end) return i + 1;
    if (!isfinite(v)) return -(i + 1);
    s = stop;
  }
  return 0;
}

/* The word at s (up to whitespace/end); returns its length, *next after it. */
static size_t word(const char *s, const char *e, const char **start, const char **next) {
  while (s < e && isspace((unsigned char)*s)) ++s;
  const char *b = s;
  while (s < e && !isspace((unsigned char)*s)) ++s;
  *start = b;
  *next = s;
  return (size_t)(s - b);
}

/* OBJ, tokenised the way OpenMesh's reader does (any isspace() separates):
 * vertices need 3 finite coordinates, normals likewise, face corners must
 * start with a vertex index that exists by then (negative: relative). */
static df_status scan_obj(df_context *ctx, const char *path, const char *data, size_t size) {
  const char *p = data, *end = data + size, *line;
  size_t len, lineno = 0, vertices = 0;
  while ((line = next_line(&p, end, &len))) {
    ++lineno;
    const char *e = line + len, *kw, *nx;
    size_t kl = word(line, e, &kw, &nx);
    if (kl == 1 && kw[0] == 'v') {
      int bad = parse_numbers(nx, e, 3);
      if (bad < 0)
        return df_fail(ctx, DF_ERR_NON_FINITE, "%s:%zu: vertex %zu coordinate %d is not finite", path, lineno,
                       vertices, -bad - 1);
      if (bad > 0) return df_fail(ctx, DF_ERR_IO, "%s:%zu: vertex %zu needs 3 coordinates", path, lineno, vertices);
      ++vertices;
    } else if (kl == 2 && kw[0] == 'v' && kw[1] == 'n') {
      int bad = parse_numbers(nx, e, 3);
      if (bad < 0) return df_fail(ctx, DF_ERR_NON_FINITE, "%s:%zu: normal coordinate %d is not finite", path, lineno, -bad - 1);
      if (bad > 0) return df_fail(ctx, DF_ERR_IO, "%s:%zu: a normal needs 3 coordinates", path, lineno);
    } else if (kl == 1 && kw[0] == 'f') {
      int corners = 0;
      const char *tok;
      size_t tl;
      while ((tl = word(nx, e, &tok, &nx)) != 0) {
        char *stop;
        long idx = strtol(tok, &stop, 10);
        if (stop == tok || (stop < tok + tl && *stop != '/'))
          return df_fail(ctx, DF_ERR_IO, "%s:%zu: face corner %d is not a vertex index", path, lineno, corners);
        long resolved = idx < 0 ? (long)vertices + idx + 1 : idx;
        if (idx == 0 || resolved < 1 || resolved > (long)vertices)
          return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                         "%s:%zu: face corner %d refers to vertex %ld; %zu vertices are defined by then", path, lineno,
                         corners, idx, vertices);
        ++corners;
      }
      if (corners < 3) return df_fail(ctx, DF_ERR_IO, "%s:%zu: a face needs 3 corners, has %d", path, lineno, corners);
    }
  }
  return DF_OK;
}

/* Size in bytes of a PLY type (0: unknown); *kind: 0 unsigned, 1 signed, 2 float. */
static int ply_type_size(const char *t, size_t n, int *kind) {
  static const struct {
    const char *name;
    int size, kind;
  } types[] = {{"char", 1, 1},   {"uchar", 1, 0},   {"int8", 1, 1},   {"uint8", 1, 0},   {"short", 2, 1},
               {"ushort", 2, 0}, {"int16", 2, 1},   {"uint16", 2, 0}, {"int", 4, 1},     {"uint", 4, 0},
               {"int32", 4, 1},  {"uint32", 4, 0},  {"float", 4, 2},  {"float32", 4, 2}, {"double", 8, 2},
               {"float64", 8, 2}};
  for (size_t i = 0; i < sizeof types / sizeof types[0]; ++i)
    if (strlen(types[i].name) == n && strncmp(types[i].name, t, n) == 0) {
      *kind = types[i].kind;
      return types[i].size;
    }
  return 0;
}


#define PLY_MAX_PROPS 64
#define PLY_MAX_ELEMENTS 16

typedef struct ply_prop {
  int list;              /* 1: list (count type `size`, item type `item`) */
  int size, kind;        /* scalar: the value's type; list: the count's (kind as ply_type_size) */
  int item, item_kind;   /* list items */
  int is_index_list;     /* vertex_indices / vertex_index of the face element */
} ply_prop;

typedef struct ply_element {
  char name[32];
  unsigned long long count;
  int nprops;
  ply_prop props[PLY_MAX_PROPS];
} ply_element;

/* Reads one binary value of `size` bytes and kind (see ply_type_size);
 * returns 0 past the end. */
static int ply_read_bin(const unsigned char **p, const unsigned char *end, int size, int kind, int big, double *out) {
  if ((size_t)(end - *p) < (size_t)size) return 0;
  unsigned char b[8];
  for (int i = 0; i < size; ++i) b[i] = (*p)[big ? size - 1 - i : i];
  *p += size;
  if (kind == 2) {
    if (size == 4) {
      float f;
      memcpy(&f, b, 4);
      *out = f;
    } else {
      memcpy(out, b, 8);
    }
    return 1;
  }
  uint64_t u = 0;
  memcpy(&u, b, (size_t)size); /* little-endian host (x86-64, aarch64) */
  if (kind == 1 && ((u >> (8 * size - 1)) & 1)) *out = (double)(int64_t)(u | (~(uint64_t)0 << (8 * size)));
  else *out = (double)u;
  return 1;
}

/* Next value of the body: a number from the ASCII text at *tp, or a binary
 * value at *bp (format 1 little, 2 big endian). 0 when truncated/malformed. */
static int ply_value(int format, const char **tp, const unsigned char **bp, const unsigned char *bend, int size, int kind,
                     double *v) {
  if (format) return ply_read_bin(bp, bend, size, kind, format == 2, v);
  char *stop;
  *v = strtod(*tp, &stop);
  if (stop == *tp) return 0;
  *tp = stop;
  return 1;
}

/* Strict PLY header grammar, then a walk over the body checking counts,
 * finite coordinates and face indices: OpenMesh's reader crashes on
 * malformed headers and reads past the end of short bodies. */
static df_status scan_ply(df_context *ctx, const char *path, const char *data, size_t size) {
  if (size < 4 || memcmp(data, "ply", 3) != 0 || (data[3] != '\n' && data[3] != '\r'))
    return df_fail(ctx, DF_ERR_IO, "%s: not a PLY file (it does not start with 'ply')", path);
  const char *hdr_end = NULL;
  for (const char *q = data; q + 10 <= data + size && q < data + (1 << 20); ++q)
    if (memcmp(q, "end_header", 10) == 0 && q[-1] == '\n' &&
        (q + 10 == data + size || q[10] == '\n' || (q[10] == '\r' && q + 11 < data + size && q[11] == '\n'))) {
      hdr_end = q;
      break;
    }
  if (!hdr_end) return df_fail(ctx, DF_ERR_IO, "%s: no 'end_header' line in the first 1 MiB (truncated header?)", path);
  for (const char *q = data; q < hdr_end; ++q)
    if ((unsigned char)*q >= 127 || ((unsigned char)*q < 32 && *q != '\n' && *q != '\r' && *q != '\t'))
      return df_fail(ctx, DF_ERR_IO, "%s: byte %zu of the PLY header is not printable ASCII", path, (size_t)(q - data));
  static _Thread_local ply_element el[PLY_MAX_ELEMENTS]; /* ~20 KiB: off the stack, one per thread */
  int nel = 0, format = -1; /* 0 ascii, 1 little, 2 big */
  const char *p = data, *line;
  size_t len, lineno = 0;
  while ((line = next_line(&p, hdr_end, &len))) {
    ++lineno;
    const char *e = line + len, *w, *nx;
    size_t wl = word(line, e, &w, &nx);
    if (lineno == 1 || wl == 0 || (wl == 7 && !strncmp(w, "comment", 7)) || (wl == 8 && !strncmp(w, "obj_info", 8)))
      continue;
    if (wl == 6 && !strncmp(w, "format", 6)) {
      const char *v;
      wl = word(nx, e, &w, &nx);
      size_t vl = word(nx, e, &v, &nx);
      if (wl == 5 && !strncmp(w, "ascii", 5)) format = 0;
      else if (wl == 20 && !strncmp(w, "binary_little_endian", 20)) format = 1;
      else if (wl == 17 && !strncmp(w, "binary_big_endian", 17)) format = 2;
      else return df_fail(ctx, DF_ERR_IO, "%s:%zu: unknown PLY format '%.*s'", path, lineno, (int)wl, w);
      if (vl != 3 || strncmp(v, "1.0", 3))
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: unsupported PLY version '%.*s' (expected 1.0)", path, lineno, (int)vl, v);
    } else if (wl == 7 && !strncmp(w, "element", 7)) {
      const char *name;
      size_t nl = word(nx, e, &name, &nx);
      char *stop;
      const char *digits = nx;
      while (digits < e && (*digits == ' ' || *digits == '\t')) ++digits;
      if (digits < e && (*digits == '-' || *digits == '+'))
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: element '%.*s' has a signed count (a count is a whole number >= 0)", path,
                       lineno, (int)nl, name);
      unsigned long long count = strtoull(nx, &stop, 10);
      const char *rest;
      if (nl == 0 || nl >= sizeof el[0].name || stop == nx || word(stop, e, &rest, &nx) != 0)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: expected 'element NAME COUNT'", path, lineno);
      if (count > size)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: element '%.*s' claims %llu entries, more than the file's %zu bytes",
                       path, lineno, (int)nl, name, count, size);
      if (nel == PLY_MAX_ELEMENTS) return df_fail(ctx, DF_ERR_IO, "%s:%zu: more than %d PLY elements", path, lineno, PLY_MAX_ELEMENTS);
      /* OpenMesh's PLY reader loops on elements it does not know */
      if (!((nl == 6 && !strncmp(name, "vertex", 6)) || (nl == 4 && !strncmp(name, "face", 4))))
        return df_fail(ctx, DF_ERR_UNSUPPORTED, "%s:%zu: PLY element '%.*s' is not supported (vertex and face only)", path,
                       lineno, (int)nl, name);
      memset(&el[nel], 0, sizeof el[nel]);
      memcpy(el[nel].name, name, nl);
      el[nel].count = count;
      nel++;
    } else if (wl == 8 && !strncmp(w, "property", 8)) {
      if (nel == 0) return df_fail(ctx, DF_ERR_IO, "%s:%zu: a property before any element", path, lineno);
      ply_element *cur = &el[nel - 1];
      if (cur->nprops == PLY_MAX_PROPS)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: more than %d properties", path, lineno, PLY_MAX_PROPS);
      ply_prop *pr = &cur->props[cur->nprops];
      memset(pr, 0, sizeof *pr);
      const char *t, *name;
      size_t tl = word(nx, e, &t, &nx);
      if (tl == 4 && !strncmp(t, "list", 4)) {
        const char *t1, *t2;
        size_t l1 = word(nx, e, &t1, &nx), l2 = word(nx, e, &t2, &nx);
        pr->list = 1;
        pr->size = ply_type_size(t1, l1, &pr->kind);
        pr->item = ply_type_size(t2, l2, &pr->item_kind);
        if (!pr->size || !pr->item || pr->kind == 2)
          return df_fail(ctx, DF_ERR_IO, "%s:%zu: bad PLY list types '%.*s %.*s'", path, lineno, (int)l1, t1, (int)l2, t2);
      } else {
        pr->size = ply_type_size(t, tl, &pr->kind);
        if (!pr->size) return df_fail(ctx, DF_ERR_IO, "%s:%zu: unknown PLY property type '%.*s'", path, lineno, (int)tl, t);
      }
      size_t nml = word(nx, e, &name, &nx);
      const char *extra;
      if (nml == 0) return df_fail(ctx, DF_ERR_IO, "%s:%zu: a property without a name", path, lineno);
      if (word(nx, e, &extra, &nx) != 0)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: unexpected words after the property name", path, lineno);
      if (!strcmp(cur->name, "vertex") && cur->nprops < 3 && (nml != 1 || *name != "xyz"[cur->nprops]))
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: vertex property %d must be '%c'", path, lineno, cur->nprops,
                       "xyz"[cur->nprops]);
      pr->is_index_list = pr->list && !strcmp(cur->name, "face") &&
                          ((nml == 14 && !strncmp(name, "vertex_indices", 14)) || (nml == 12 && !strncmp(name, "vertex_index", 12)));
      cur->nprops++;
    } else {
      return df_fail(ctx, DF_ERR_IO, "%s:%zu: unexpected PLY header line '%.*s'", path, lineno, (int)(len > 40 ? 40 : len),
                     line);
    }
  }
  if (format < 0) return df_fail(ctx, DF_ERR_IO, "%s: the PLY header has no 'format' line", path);
  if (nel == 0 || strcmp(el[0].name, "vertex") != 0 || el[0].nprops < 3)
    return df_fail(ctx, DF_ERR_IO, "%s: the first PLY element must be 'vertex' with x, y, z", path);
  for (int i = 0; i < 3; ++i)
    if (el[0].props[i].list || el[0].props[i].kind != 2)
      return df_fail(ctx, DF_ERR_IO, "%s: vertex property %d must be a float or double coordinate", path, i);
  unsigned long long nv = el[0].count;
  /* body */
  const char *body = memchr(hdr_end, '\n', (size_t)(data + size - hdr_end));
  body = body ? body + 1 : data + size;
  const char *end = data + size;
  const unsigned char *bp = (const unsigned char *)body, *bend = (const unsigned char *)end;
  const char *tp = body;
  for (int ei = 0; ei < nel; ++ei) {
    for (unsigned long long r = 0; r < el[ei].count; ++r) {
      for (int pi = 0; pi < el[ei].nprops; ++pi) {
        const ply_prop *pr = &el[ei].props[pi];
        double v;
        if (!ply_value(format, &tp, &bp, bend, pr->size, pr->kind, &v))
          return df_fail(ctx, DF_ERR_IO, "%s: truncated or malformed PLY body in element '%s' %llu near byte %zu", path,
                         el[ei].name, r, (size_t)(format ? (const char *)bp - data : tp - data));
        if (!pr->list) {
          if (!isfinite(v))
            return df_fail(ctx, DF_ERR_NON_FINITE, "%s: element '%s' %llu property %d is not finite", path, el[ei].name, r, pi);
          continue;
        }
        if (!(v >= 0 && v <= 1000000) || (pr->is_index_list && v < 3))
          return df_fail(ctx, DF_ERR_IO, "%s: element '%s' %llu has a list of %g entries", path, el[ei].name, r, v);
        long long n = (long long)v;
        for (long long c = 0; c < n; ++c) {
          if (!ply_value(format, &tp, &bp, bend, pr->item, pr->item_kind, &v))
            return df_fail(ctx, DF_ERR_IO, "%s: truncated or malformed PLY body in element '%s' %llu near byte %zu", path,
                           el[ei].name, r, (size_t)(format ? (const char *)bp - data : tp - data));
          if (pr->is_index_list && !(v >= 0 && v < (double)nv))
            return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: face %llu corner %lld refers to vertex %g of %llu", path, r,
                           c, v, nv);
        }
      }
    }
  }
  return DF_OK;
}

/* OFF: the header word, the counts, then one vertex per line and one face
 * per line (the layout every OFF writer uses; OpenMesh's reader runs past
 * the end of a file whose counts overstate its content). */
/* 1 when [s, e) holds only numbers separated by blanks (and a trailing \r). */
static int only_numbers(const char *s, const char *e) {
  for (;;) {
    while (s < e && (*s == ' ' || *s == '\t' || *s == '\r')) ++s;
    if (s >= e) return 1;
    char *stop;
    strtod(s, &stop);
    if (stop == s || stop > e) return 0;
    s = stop;
    if (s < e && *s != ' ' && *s != '\t' && *s != '\r') return 0;
  }
}

/* How many numbers [s, e) holds (call only_numbers first). */
static long count_numbers(const char *s, const char *e) {
  long n = 0;
  for (;;) {
    while (s < e && isspace((unsigned char)*s)) ++s;
    if (s >= e) return n;
    char *stop;
    strtod(s, &stop);
    if (stop == s) return n;
    s = stop;
    ++n;
  }
}

static df_status scan_off(df_context *ctx, const char *path, const char *data, size_t size) {
  for (size_t i = 0; i < size; ++i)
    if ((unsigned char)data[i] >= 127 || ((unsigned char)data[i] < 32 && !isspace((unsigned char)data[i])))
      return df_fail(ctx, DF_ERR_IO, "%s: byte %zu is not printable ASCII (binary OFF is not supported)", path, i);
  const char *p = data, *end = data + size, *line, *w, *nx;
  size_t len, lineno = 0;
  unsigned long long counts[2] = {0, 0};
  int have_header = 0, have_counts = 0, per_vertex = 3;
  unsigned long long vertices = 0, faces = 0;
  while ((line = next_line(&p, end, &len))) {
    ++lineno;
    const char *e = line + len;
    size_t wl = word(line, e, &w, &nx);
    if (wl == 0 || *w == '#') continue;
    if (!have_header) {
      if (wl < 3 || wl > 8 || strncmp(w + wl - 3, "OFF", 3) != 0)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: not an OFF file (the first word is not *OFF)", path, lineno);
      if (wl == 3) per_vertex = 3;
      else if (wl == 4 && w[0] == 'N') per_vertex = 6;
      else /* colours, texture coordinates, 4D / nD: OpenMesh's reader is unreliable on them */
        return df_fail(ctx, DF_ERR_UNSUPPORTED, "%s:%zu: '%.*s' files are not supported (OFF and NOFF only)", path,
                       lineno, (int)wl, w);
      have_header = 1;
      const char *w2;
      size_t l2 = word(nx, e, &w2, &nx);
      if (l2 == 6 && !strncmp(w2, "BINARY", 6))
        return df_fail(ctx, DF_ERR_UNSUPPORTED, "%s: binary OFF is not supported (use ASCII OFF, PLY or OBJ)", path);
      if (l2 != 0) /* OpenMesh's reader misreads them (and can then loop) */
        return df_fail(ctx, DF_ERR_UNSUPPORTED, "%s:%zu: the counts must be on the line after '%.*s'", path, lineno,
                       (int)wl, w);
      continue;
    }
    if (!only_numbers(w, e))
      return df_fail(ctx, DF_ERR_IO, "%s:%zu: expected only numbers on this line", path, lineno);
    if (!have_counts) {
      char *stop;
      for (const char *c = w; c < e; ++c)
        if (*c == '-' || *c == '+')
          return df_fail(ctx, DF_ERR_IO, "%s:%zu: a signed count in the OFF header (counts are whole numbers >= 0)", path,
                         lineno);
      counts[0] = strtoull(w, &stop, 10);
      if (stop == w) return df_fail(ctx, DF_ERR_IO, "%s:%zu: expected the vertex and face counts", path, lineno);
      const char *q = stop;
      counts[1] = strtoull(q, &stop, 10);
      if (stop == q) return df_fail(ctx, DF_ERR_IO, "%s:%zu: expected the face count after the vertex count", path, lineno);
      if (counts[0] > size || counts[1] > size)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: OFF header claims %llu vertices and %llu faces, more than the file's %zu bytes",
                       path, lineno, counts[0], counts[1], size);
      have_counts = 1;
      continue;
    }
    if (vertices < counts[0]) {
      int bad = parse_numbers(w, e, per_vertex);
      if (bad < 0)
        return df_fail(ctx, DF_ERR_NON_FINITE, "%s:%zu: vertex %llu number %d is not finite", path, lineno, vertices, -bad - 1);
      if (bad > 0 || count_numbers(w, e) != per_vertex)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: vertex %llu needs exactly %d numbers", path, lineno, vertices, per_vertex);
      ++vertices;
    } else if (faces < counts[1]) {
      char *stop;
      long k = strtol(w, &stop, 10);
      if (stop == w || k < 3 || k > 1000000)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: face %llu: expected a corner count of at least 3", path, lineno, faces);
      const char *q = stop;
      for (long c = 0; c < k; ++c) {
        long idx = strtol(q, &stop, 10);
        if (stop == q || stop > e)
          return df_fail(ctx, DF_ERR_IO, "%s:%zu: face %llu has %ld of its %ld corners", path, lineno, faces, c, k);
        if (idx < 0 || (unsigned long long)idx >= counts[0])
          return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s:%zu: face %llu corner %ld refers to vertex %ld of %llu", path,
                         lineno, faces, c, idx, counts[0]);
        q = stop;
      }
      if (count_numbers(w, e) != k + 1)
        return df_fail(ctx, DF_ERR_UNSUPPORTED, "%s:%zu: face %llu has numbers after its %ld corners (face colours are not supported)",
                       path, lineno, faces, k);
      ++faces;
    } else {
      return df_fail(ctx, DF_ERR_IO, "%s:%zu: data after the %llu declared faces", path, lineno, counts[1]);
    }
  }
  if (!have_header) return df_fail(ctx, DF_ERR_IO, "%s: not an OFF file", path);
  if (!have_counts) return df_fail(ctx, DF_ERR_IO, "%s: missing the vertex and face counts", path);
  if (vertices < counts[0] || faces < counts[1])
    return df_fail(ctx, DF_ERR_IO, "%s: truncated: %llu of %llu vertices and %llu of %llu faces present", path, vertices,
                   counts[0], faces, counts[1]);
  return DF_OK;
}

/* Does the line hold exactly `keywords` (space-separated words, matched
 * without case) followed by `numbers` numbers (finite ones when `finite`)
 * and nothing else? */
static int stl_line(const char *s, const char *e, const char *keywords, int numbers, int finite) {
  const char *w, *nx;
  while (*keywords) {
    const char *k = keywords, *ke = strchr(k, ' ');
    size_t kl = ke ? (size_t)(ke - k) : strlen(k);
    size_t wl = word(s, e, &w, &nx);
    if (wl != kl || strncasecmp(w, k, kl)) return 0;
    s = nx;
    keywords = ke ? ke + 1 : k + kl;
  }
  for (int i = 0; i < numbers; ++i) {
    size_t wl = word(s, e, &w, &nx);
    char *stop;
    if (wl == 0) return 0;
    double v = strtod(w, &stop);
    if (stop != nx || (finite && !isfinite(v))) return 0;
    s = nx;
  }
  return word(s, e, &w, &nx) == 0;
}

/* ASCII STL, line by line: solid NAME, then per facet "facet normal n n n",
 * "outer loop", three "vertex x y z", "endloop", "endfacet"; "endsolid".
 * OpenMesh's reader takes anything after "solid" (a "vertex 0 0 zzz" or a
 * two-vertex facet came out as 2 vertices and no face). */
static df_status scan_stl_ascii(df_context *ctx, const char *path, const char *data, size_t size) {
  static const char *const expect[] = {"facet normal", "outer loop", "vertex", "vertex", "vertex", "endloop",
                                       "endfacet"};
  static const int numbers[] = {3, 0, 3, 3, 3, 0, 0};
  const char *p = data, *end = data + size, *line;
  size_t len, lineno = 0, facets = 0;
  int state = -1; /* -1 before "solid", 0..6 the next line of a facet, 7 after endsolid */
  while ((line = next_line(&p, end, &len))) {
    ++lineno;
    const char *e = line + len, *w, *nx;
    size_t wl = word(line, e, &w, &nx);
    if (wl == 0) continue;
    if (state == -1) {
      state = 0; /* "solid" was checked by the caller; a name may follow */
      continue;
    }
    if (state == 7) return df_fail(ctx, DF_ERR_IO, "%s:%zu: text after 'endsolid'", path, lineno);
    if (state == 0 && wl == 8 && !strncasecmp(w, "endsolid", 8)) {
      state = 7;
      continue;
    }
    /* facet normals are not read (OpenMesh ignores them), and writers put
       NaN there for degenerate triangles: only the vertices must be finite */
    if (!stl_line(line, e, expect[state], numbers[state], state != 0)) {
      const char *what = numbers[state] ? (state ? " and 3 finite numbers" : " and 3 numbers") : "";
      char shown[64];
      size_t n = (size_t)(e - w) < 40 ? (size_t)(e - w) : 40;
      while (n && (w[n - 1] == '\r' || w[n - 1] == ' ')) --n;
      return df_fail(ctx, DF_ERR_IO, "%s:%zu: facet %zu: expected '%s'%s, found '%s'", path, lineno, facets,
                     expect[state], what, df_printable(w, n, shown, sizeof shown));
    }
    if (++state == 7) state = 0, ++facets;
  }
  if (state != 7 && state != 0)
    return df_fail(ctx, DF_ERR_IO, "%s: facet %zu is cut off at the end of the file (expected '%s')", path, facets,
                   expect[state < 0 ? 0 : state]);
  if (state == 0 || state == -1)
    return df_fail(ctx, DF_ERR_IO, "%s: no 'endsolid' line at the end of the ASCII STL", path);
  if (facets == 0) return df_fail(ctx, DF_ERR_IO, "%s: the ASCII STL has no facets", path);
  return DF_OK;
}

static df_status scan_stl(df_context *ctx, const char *path, const char *data, size_t size) {
  if (size >= 84) {
    uint32_t count;
    memcpy(&count, data + 80, 4);
    if (size == 84 + 50 * (size_t)count) return DF_OK; /* binary */
  }
  if (size >= 5 && !strncasecmp(data, "solid", 5)) return scan_stl_ascii(ctx, path, data, size);
  if (size < 84) return df_fail(ctx, DF_ERR_IO, "%s: not an STL file (%zu bytes, no 'solid ... facet')", path, size);
  uint32_t count;
  memcpy(&count, data + 80, 4);
  return df_fail(ctx, DF_ERR_IO, "%s: binary STL header says %u triangles (%zu bytes), the file has %zu bytes", path, count,
                 84 + 50 * (size_t)count, size);
}

df_status df_mesh_scan(df_context *ctx, const char *path, const char *ext) {
  char *data = NULL;
  size_t size = 0;
  df_status st = df_read_file(ctx, path, &data, &size);
  if (st) return st;
  if (size == 0) st = df_fail(ctx, DF_ERR_IO, "%s: the file is empty", path);
  else if (!strcasecmp(ext, "obj")) st = scan_obj(ctx, path, data, size);
  else if (!strcasecmp(ext, "ply")) st = scan_ply(ctx, path, data, size);
  else if (!strcasecmp(ext, "off")) st = scan_off(ctx, path, data, size);
  else st = scan_stl(ctx, path, data, size);
  free(data);
  return st;
}
