/* Mesh files: OBJ / OFF / PLY / STL through OpenMesh (host/io/), guarded by
 * a scan of our own first. OpenMesh's readers trust their input: a
 * truncated PLY header sends its reader into a loop that prints
 * "Unsupported entry type" hundreds of millions of times before
 * std::bad_alloc, and its OBJ reader skips a "v nan 0 0" line, silently
 * shifting every later vertex index. The scan rejects such files with a
 * line number or byte offset before OpenMesh sees them. */
#include "internal.h"
#include "io/openmesh_io.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

static const char *extension(const char *path) {
  const char *slash = strrchr(path, '/'), *dot = strrchr(path, '.');
  return dot && (!slash || dot > slash) ? dot + 1 : "";
}

static int known_extension(const char *ext) {
  return !strcasecmp(ext, "obj") || !strcasecmp(ext, "off") || !strcasecmp(ext, "ply") || !strcasecmp(ext, "stl");
}

/* Whole file in memory, NUL-terminated. */
static df_status slurp(df_context *ctx, const char *path, char **data, size_t *size) {
  FILE *f = fopen(path, "rb");
  if (!f) return df_fail(ctx, DF_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
  long len = -1;
  if (fseek(f, 0, SEEK_END) == 0) len = ftell(f);
  if (len < 0 || fseek(f, 0, SEEK_SET) != 0) {
    fclose(f);
    return df_fail(ctx, DF_ERR_IO, "%s: cannot determine the file size", path);
  }
  char *buf = malloc((size_t)len + 1);
  if (!buf) {
    fclose(f);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %ld bytes", path, len);
  }
  size_t got = fread(buf, 1, (size_t)len, f);
  fclose(f);
  if (got != (size_t)len) {
    free(buf);
    return df_fail(ctx, DF_ERR_IO, "%s: read %zu of %ld bytes", path, got, len);
  }
  buf[len] = '\0';
  *data = buf;
  *size = (size_t)len;
  return DF_OK;
}

/* Next line [*p, end of line); advances *p past it. */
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

static df_status scan_obj(df_context *ctx, const char *path, const char *data, size_t size) {
  const char *p = data, *end = data + size, *line;
  size_t len, lineno = 0, vertices = 0;
  while ((line = next_line(&p, end, &len))) {
    ++lineno;
    const char *e = line + len;
    while (line < e && (*line == ' ' || *line == '\t')) ++line;
    if (e - line >= 2 && (line[0] == 'v' && (line[1] == ' ' || line[1] == '\t'))) {
      int bad = parse_numbers(line + 2, e, 3);
      if (bad < 0)
        return df_fail(ctx, DF_ERR_NON_FINITE, "%s:%zu: vertex %zu coordinate %d is not finite", path, lineno,
                       vertices, -bad - 1);
      if (bad > 0) return df_fail(ctx, DF_ERR_IO, "%s:%zu: vertex %zu needs 3 coordinates", path, lineno, vertices);
      ++vertices;
    } else if (e - line >= 3 && line[0] == 'v' && line[1] == 'n' && (line[2] == ' ' || line[2] == '\t')) {
      int bad = parse_numbers(line + 3, e, 3);
      if (bad < 0) return df_fail(ctx, DF_ERR_NON_FINITE, "%s:%zu: normal coordinate %d is not finite", path, lineno, -bad - 1);
      if (bad > 0) return df_fail(ctx, DF_ERR_IO, "%s:%zu: a normal needs 3 coordinates", path, lineno);
    } else if (e - line >= 2 && line[0] == 'f' && (line[1] == ' ' || line[1] == '\t')) {
      const char *s = line + 2;
      int corners = 0;
      while (s < e) {
        while (s < e && (*s == ' ' || *s == '\t' || *s == '\r')) ++s;
        if (s >= e) break;
        char *stop;
        long idx = strtol(s, &stop, 10);
        if (stop == s)
          return df_fail(ctx, DF_ERR_IO, "%s:%zu: face corner %d is not a vertex index", path, lineno, corners);
        long resolved = idx < 0 ? (long)vertices + idx + 1 : idx;
        if (idx == 0 || resolved < 1 || resolved > (long)vertices)
          return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                         "%s:%zu: face corner %d refers to vertex %ld; %zu vertices are defined by then", path, lineno,
                         corners, idx, vertices);
        ++corners;
        s = stop;
        while (s < e && *s != ' ' && *s != '\t') ++s; /* skip /vt/vn */
      }
      if (corners < 3) return df_fail(ctx, DF_ERR_IO, "%s:%zu: a face needs 3 corners, has %d", path, lineno, corners);
    }
  }
  return DF_OK;
}

static int ply_type_size(const char *t, size_t n) {
  static const struct {
    const char *name;
    int size;
  } types[] = {{"char", 1},   {"uchar", 1},  {"int8", 1},    {"uint8", 1},  {"short", 2},   {"ushort", 2},
               {"int16", 2},  {"uint16", 2}, {"int", 4},     {"uint", 4},   {"int32", 4},   {"uint32", 4},
               {"float", 4},  {"float32", 4}, {"double", 8}, {"float64", 8}};
  for (size_t i = 0; i < sizeof types / sizeof types[0]; ++i)
    if (strlen(types[i].name) == n && strncmp(types[i].name, t, n) == 0) return types[i].size;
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

static df_status scan_ply(df_context *ctx, const char *path, const char *data, size_t size) {
  const char *hdr_end = NULL;
  for (const char *q = data; q + 10 <= data + size && q < data + (1 << 20); ++q)
    if (memcmp(q, "end_header", 10) == 0 && (q == data || q[-1] == '\n')) {
      hdr_end = q;
      break;
    }
  if (size < 4 || memcmp(data, "ply", 3) != 0 || (data[3] != '\n' && data[3] != '\r'))
    return df_fail(ctx, DF_ERR_IO, "%s: not a PLY file (it does not start with 'ply')", path);
  if (!hdr_end) return df_fail(ctx, DF_ERR_IO, "%s: no 'end_header' line in the first 1 MiB (truncated header?)", path);
  const char *p = data, *line;
  size_t len, lineno = 0;
  int binary = -1, in_vertex = 0, vertex_scalar = 1;
  size_t vertex_count = 0, vertex_stride = 0, first_element = 1;
  while ((line = next_line(&p, hdr_end, &len))) {
    ++lineno;
    const char *e = line + len, *w, *nx;
    size_t wl = word(line, e, &w, &nx);
    if (lineno == 1 || wl == 0 || (wl == 7 && !strncmp(w, "comment", 7)) || (wl == 8 && !strncmp(w, "obj_info", 8)))
      continue;
    if (wl == 6 && !strncmp(w, "format", 6)) {
      wl = word(nx, e, &w, &nx);
      if (wl == 5 && !strncmp(w, "ascii", 5)) binary = 0;
      else if ((wl == 20 && !strncmp(w, "binary_little_endian", 20)) || (wl == 17 && !strncmp(w, "binary_big_endian", 17)))
        binary = 1;
      else return df_fail(ctx, DF_ERR_IO, "%s:%zu: unknown PLY format '%.*s'", path, lineno, (int)wl, w);
    } else if (wl == 7 && !strncmp(w, "element", 7)) {
      const char *name;
      size_t nl = word(nx, e, &name, &nx);
      char *stop;
      unsigned long long count = strtoull(nx, &stop, 10);
      if (nl == 0 || stop == nx)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: expected 'element NAME COUNT'", path, lineno);
      if (count > size)
        return df_fail(ctx, DF_ERR_IO, "%s:%zu: element '%.*s' claims %llu entries, more than the file's %zu bytes",
                       path, lineno, (int)nl, name, count, size);
      in_vertex = nl == 6 && !strncmp(name, "vertex", 6);
      if (in_vertex) {
        vertex_count = (size_t)count;
        if (!first_element) vertex_scalar = 0; /* size check below assumes vertices come first */
      }
      first_element = 0;
    } else if (wl == 8 && !strncmp(w, "property", 8)) {
      const char *t;
      size_t tl = word(nx, e, &t, &nx);
      if (tl == 4 && !strncmp(t, "list", 4)) {
        const char *t1, *t2;
        size_t l1 = word(nx, e, &t1, &nx), l2 = word(nx, e, &t2, &nx);
        if (!ply_type_size(t1, l1) || !ply_type_size(t2, l2))
          return df_fail(ctx, DF_ERR_IO, "%s:%zu: unknown PLY list types '%.*s %.*s'", path, lineno, (int)l1, t1,
                         (int)l2, t2);
        if (in_vertex) vertex_scalar = 0;
      } else {
        int ts = ply_type_size(t, tl);
        if (!ts) return df_fail(ctx, DF_ERR_IO, "%s:%zu: unknown PLY property type '%.*s'", path, lineno, (int)tl, t);
        if (in_vertex) vertex_stride += (size_t)ts;
      }
    } else {
      return df_fail(ctx, DF_ERR_IO, "%s:%zu: unexpected PLY header line '%.*s'", path, lineno, (int)(len > 40 ? 40 : len),
                     line);
    }
  }
  if (binary < 0) return df_fail(ctx, DF_ERR_IO, "%s: the PLY header has no 'format' line", path);
  const char *body = memchr(hdr_end, '\n', (size_t)(data + size - hdr_end));
  size_t body_offset = body ? (size_t)(body + 1 - data) : size;
  if (binary && vertex_scalar && vertex_count && vertex_stride && (size - body_offset) / vertex_stride < vertex_count)
    return df_fail(ctx, DF_ERR_IO, "%s: truncated: %zu vertices of %zu bytes need %zu bytes after the header at offset %zu, the file has %zu",
                   path, vertex_count, vertex_stride, vertex_count * vertex_stride, body_offset, size - body_offset);
  return DF_OK;
}

static df_status scan_off(df_context *ctx, const char *path, const char *data, size_t size) {
  const char *p = data, *w, *nx, *e = data + size;
  size_t wl = word(p, e, &w, &nx);
  if (wl < 3 || wl > 8 || strncmp(w + wl - 3, "OFF", 3) != 0)
    return df_fail(ctx, DF_ERR_IO, "%s: not an OFF file (the first word is not *OFF)", path);
  /* skip comments to the counts */
  p = nx;
  for (;;) {
    while (p < e && isspace((unsigned char)*p)) ++p;
    if (p < e && *p == '#') {
      while (p < e && *p != '\n') ++p;
      continue;
    }
    break;
  }
  if ((size_t)(e - p) >= 6 && !strncmp(p, "BINARY", 6)) return DF_OK; /* binary OFF: counts follow in binary */
  char *stop;
  unsigned long long nv = strtoull(p, &stop, 10), nf;
  if (stop == p) return df_fail(ctx, DF_ERR_IO, "%s: missing vertex count after the OFF header", path);
  p = stop;
  nf = strtoull(p, &stop, 10);
  if (stop == p) return df_fail(ctx, DF_ERR_IO, "%s: missing face count after the OFF header", path);
  if (nv > size || nf > size)
    return df_fail(ctx, DF_ERR_IO, "%s: OFF header claims %llu vertices and %llu faces, more than the file's %zu bytes",
                   path, nv, nf, size);
  return DF_OK;
}

static df_status scan_stl(df_context *ctx, const char *path, const char *data, size_t size) {
  if (size >= 84) {
    uint32_t count;
    memcpy(&count, data + 80, 4);
    if (size == 84 + 50 * (size_t)count) return DF_OK; /* binary */
  }
  if (size >= 5 && !strncasecmp(data, "solid", 5) && strstr(data, "facet")) return DF_OK; /* ASCII */
  if (size < 84) return df_fail(ctx, DF_ERR_IO, "%s: not an STL file (%zu bytes, no 'solid ... facet')", path, size);
  uint32_t count;
  memcpy(&count, data + 80, 4);
  return df_fail(ctx, DF_ERR_IO, "%s: binary STL header says %u triangles (%zu bytes), the file has %zu bytes", path, count,
                 84 + 50 * (size_t)count, size);
}

static df_status scan(df_context *ctx, const char *path, const char *ext) {
  char *data = NULL;
  size_t size = 0;
  df_status st = slurp(ctx, path, &data, &size);
  if (st) return st;
  if (size == 0) st = df_fail(ctx, DF_ERR_IO, "%s: the file is empty", path);
  else if (!strcasecmp(ext, "obj")) st = scan_obj(ctx, path, data, size);
  else if (!strcasecmp(ext, "ply")) st = scan_ply(ctx, path, data, size);
  else if (!strcasecmp(ext, "off")) st = scan_off(ctx, path, data, size);
  else st = scan_stl(ctx, path, data, size);
  free(data);
  return st;
}

df_status df_mesh_read(df_context *ctx, const char *path, uint32_t flags, df_mesh *out, df_mesh_read_stats *stats) {
  if (!path || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mesh_read: %s is NULL", path ? "out" : "path");
  memset(out, 0, sizeof *out);
  if (stats) memset(stats, 0, sizeof *stats);
  const char *ext = extension(path);
  if (!known_extension(ext))
    return df_fail(ctx, DF_ERR_IO, "%s: unknown mesh extension '.%s' (expected .obj, .off, .ply or .stl)", path, ext);
  df_status st = scan(ctx, path, ext);
  if (st) return st;
  dfio_mesh m;
  char err[DF_ERROR_CAPACITY - 16];
  if (dfio_openmesh_read(path, &m, err, sizeof err)) return df_fail(ctx, DF_ERR_IO, "%s", err);
  df_mesh r = {m.vertex_count, m.face_count, m.positions, m.normals, m.face_offsets, m.face_indices};
  if (r.vertex_count == 0) {
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: the file has no vertices", path);
    goto fail;
  }
  for (size_t i = 0; i < 3 * r.vertex_count; ++i) {
    const float *arr[2] = {r.positions, r.normals};
    for (int a = 0; a < 2; ++a)
      if (arr[a] && !isfinite(arr[a][i])) {
        st = df_fail(ctx, DF_ERR_NON_FINITE, "%s: vertex %zu %s[%zu] is %s", path, i / 3, a ? "normal" : "position",
                     i % 3, isnan(arr[a][i]) ? "NaN" : "Inf");
        goto fail;
      }
  }
  size_t welded = 0, split = 0;
  if ((flags & DF_MESH_WELD) && (st = df_mesh_weld(ctx, &r, &welded))) goto fail;
  if ((flags & DF_MESH_TRIANGULATE) && (st = df_mesh_triangulate(ctx, &r, &split))) goto fail;
  if (stats) {
    stats->welded_vertices = welded;
    stats->triangulated_faces = split;
  }
  *out = r;
  return DF_OK;
fail:
  df_mesh_free(&r);
  return st;
}

df_status df_mesh_write(df_context *ctx, const char *path, const df_mesh *mesh, uint32_t flags) {
  if (!path || !mesh) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mesh_write: %s is NULL", path ? "mesh" : "path");
  const char *ext = extension(path);
  if (!known_extension(ext))
    return df_fail(ctx, DF_ERR_IO, "%s: unknown mesh extension '.%s' (expected .obj, .off, .ply or .stl)", path, ext);
  if ((mesh->vertex_count && !mesh->positions) || (mesh->face_count && (!mesh->face_offsets || !mesh->face_indices)))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mesh_write: positions or face arrays are NULL");
  for (size_t i = 0; i < 3 * mesh->vertex_count; ++i)
    if (!isfinite(mesh->positions[i]) || (mesh->normals && !isfinite(mesh->normals[i])))
      return df_fail(ctx, DF_ERR_NON_FINITE, "%s: vertex %zu has a non-finite %s; nothing written", path, i / 3,
                     isfinite(mesh->positions[i]) ? "normal" : "position");
  for (size_t f = 0; f < mesh->face_count; ++f) {
    uint32_t b = mesh->face_offsets[f], e = mesh->face_offsets[f + 1];
    if (e < b + 3)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "face %zu has %d vertices (need >= 3); nothing written", f,
                     (int)e - (int)b);
    if (!strcasecmp(ext, "stl") && e != b + 3)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: STL holds triangles only; face %zu has %u vertices", path, f,
                     e - b);
    for (uint32_t k = b; k < e; ++k)
      if (mesh->face_indices[k] >= mesh->vertex_count)
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "face %zu: vertex index %u is not below vertex_count %zu", f,
                       mesh->face_indices[k], mesh->vertex_count);
  }
  /* Temporary file in the same folder with the same extension (OpenMesh
   * picks the format from it), renamed into place. */
  char tmp[4096];
  const char *slash = strrchr(path, '/');
  int dir_len = slash ? (int)(slash - path + 1) : 0;
  if (snprintf(tmp, sizeof tmp, "%.*s.%s.tmp%ld.%s", dir_len, path, slash ? slash + 1 : path, (long)getpid(), ext) >=
      (int)sizeof tmp)
    return df_fail(ctx, DF_ERR_IO, "%s: path too long", path);
  dfio_mesh m = {mesh->vertex_count, mesh->face_count, mesh->positions, mesh->normals, mesh->face_offsets,
                 mesh->face_indices};
  char err[DF_ERROR_CAPACITY - 16];
  if (dfio_openmesh_write(tmp, &m, (flags & DF_MESH_BINARY) != 0, err, sizeof err)) {
    remove(tmp);
    return df_fail(ctx, DF_ERR_IO, "%s: %s; nothing written", path, err);
  }
  if (rename(tmp, path) != 0) {
    int e = errno;
    remove(tmp);
    return df_fail(ctx, DF_ERR_IO, "%s: cannot rename the temporary file into place: %s", path, strerror(e));
  }
  return DF_OK;
}
