/* Mesh files: OBJ / OFF / PLY / STL read through OpenMesh (host/io/) once
 * our own scan (mesh_scan.c) has passed them; OBJ and STL written by our
 * own writers, PLY and OFF through OpenMesh. */
#include "core/internal.h"
#include "mesh/mesh_internal.h"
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

/* Next line [*p, end of line); advances *p past it. */

df_status df_mesh_read(df_context *ctx, const char *path, uint32_t flags, df_mesh *out, df_mesh_read_stats *stats) {
  if (!path || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mesh_read: %s is NULL", path ? "out" : "path");
  memset(out, 0, sizeof *out);
  if (stats) memset(stats, 0, sizeof *stats);
  const char *ext = extension(path);
  if (!known_extension(ext))
    return df_fail(ctx, DF_ERR_IO, "%s: unknown mesh extension '.%s' (expected .obj, .off, .ply or .stl)", path, ext);
  df_status st = df_mesh_scan(ctx, path, ext);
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

/* OBJ is written here rather than by OpenMesh, whose writer prints fixed
 * point with 6 decimals (a mesh 2e-3 across lost 2.3e-4 of it): %.9g
 * round-trips every float. */
static df_status write_obj(df_context *ctx, const char *path, const df_mesh *m) {
  df_output out;
  df_status st = df_output_open(ctx, path, &out);
  if (st) return st;
  FILE *f = out.f;
  fprintf(f, "# %zu vertices, %zu faces, written by libdeform\n", m->vertex_count, m->face_count);
  for (size_t v = 0; v < m->vertex_count; ++v) {
    const float *p = m->positions + 3 * v;
    fprintf(f, "v %.9g %.9g %.9g\n", p[0], p[1], p[2]);
  }
  if (m->normals)
    for (size_t v = 0; v < m->vertex_count; ++v) {
      const float *n = m->normals + 3 * v;
      fprintf(f, "vn %.9g %.9g %.9g\n", n[0], n[1], n[2]);
    }
  for (size_t fc = 0; fc < m->face_count; ++fc) {
    fputc('f', f);
    for (uint32_t k = m->face_offsets[fc]; k < m->face_offsets[fc + 1]; ++k) {
      uint32_t i = m->face_indices[k] + 1;
      if (m->normals) fprintf(f, " %u//%u", i, i);
      else fprintf(f, " %u", i);
    }
    fputc('\n', f);
  }
  return df_output_commit(ctx, &out);
}

/* The unit normal of triangle abc in double (zero when degenerate):
 * OpenMesh's STL writer computes it in float, which for a mesh 1e-30
 * across underflows to NaN. */
static void face_normal(const float *a, const float *b, const float *c, float n[3]) {
  double u[3], v[3], w[3];
  for (int d = 0; d < 3; ++d) u[d] = (double)b[d] - a[d], v[d] = (double)c[d] - a[d];
  double su = fmax(fmax(fabs(u[0]), fabs(u[1])), fabs(u[2])), sv = fmax(fmax(fabs(v[0]), fabs(v[1])), fabs(v[2]));
  for (int d = 0; d < 3; ++d) u[d] = su > 0 ? u[d] / su : 0, v[d] = sv > 0 ? v[d] / sv : 0;
  w[0] = u[1] * v[2] - u[2] * v[1], w[1] = u[2] * v[0] - u[0] * v[2], w[2] = u[0] * v[1] - u[1] * v[0];
  double len = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  for (int d = 0; d < 3; ++d) n[d] = len > 0 ? (float)(w[d] / len) : 0.0f;
}

static void put_le32(unsigned char *p, uint32_t v) {
  p[0] = (unsigned char)v, p[1] = (unsigned char)(v >> 8), p[2] = (unsigned char)(v >> 16), p[3] = (unsigned char)(v >> 24);
}

/* STL, ASCII or binary (80-byte header, count, 50 bytes per triangle);
 * the caller has checked that every face is a triangle. */
static df_status write_stl(df_context *ctx, const char *path, const df_mesh *m, int binary) {
  if (binary && m->face_count > UINT32_MAX)
    return df_fail(ctx, DF_ERR_LIMIT, "%s: %zu triangles do not fit binary STL's 32-bit count", path, m->face_count);
  df_output out;
  df_status st = df_output_open(ctx, path, &out);
  if (st) return st;
  FILE *f = out.f;
  if (binary) {
    unsigned char head[84] = {0};
    snprintf((char *)head, 80, "binary STL written by libdeform");
    put_le32(head + 80, (uint32_t)m->face_count);
    fwrite(head, 1, sizeof head, f);
  } else {
    fprintf(f, "solid libdeform\n");
  }
  for (size_t t = 0; t < m->face_count; ++t) {
    const uint32_t *c = m->face_indices + m->face_offsets[t];
    const float *p[3] = {m->positions + 3 * c[0], m->positions + 3 * c[1], m->positions + 3 * c[2]};
    float n[3];
    face_normal(p[0], p[1], p[2], n);
    if (binary) {
      unsigned char rec[50] = {0};
      float v[12] = {n[0], n[1], n[2], p[0][0], p[0][1], p[0][2], p[1][0], p[1][1], p[1][2], p[2][0], p[2][1], p[2][2]};
      for (int k = 0; k < 12; ++k) {
        uint32_t bits;
        memcpy(&bits, &v[k], 4);
        put_le32(rec + 4 * k, bits);
      }
      fwrite(rec, 1, sizeof rec, f);
    } else {
      fprintf(f, "facet normal %.9g %.9g %.9g\nouter loop\n", n[0], n[1], n[2]);
      for (int k = 0; k < 3; ++k) fprintf(f, "vertex %.9g %.9g %.9g\n", p[k][0], p[k][1], p[k][2]);
      fprintf(f, "endloop\nendfacet\n");
    }
  }
  if (!binary) fprintf(f, "endsolid libdeform\n");
  return df_output_commit(ctx, &out);
}

/* PLY (ASCII or binary little-endian) and OFF, written here too: OpenMesh's
 * writers build a halfedge mesh first (add_face was 16% of a bake of
 * 7168-vertex bodies, and a non-manifold face could not be written at
 * all). Headers as OpenMesh's readers, and Blender's and MeshLab's, read
 * them: float x y z (nx ny nz), faces as "list uchar int"; %.9g for text. */
static df_status write_ply(df_context *ctx, const char *path, const df_mesh *m, int binary) {
  for (size_t fc = 0; fc < m->face_count; ++fc)
    if (m->face_offsets[fc + 1] - m->face_offsets[fc] > 255)
      return df_fail(ctx, DF_ERR_LIMIT, "%s: face %zu has %u corners; PLY's uchar count holds 255; nothing written", path, fc,
                     m->face_offsets[fc + 1] - m->face_offsets[fc]);
  df_output out;
  df_status st = df_output_open(ctx, path, &out);
  if (st) return st;
  FILE *f = out.f;
  fprintf(f, "ply\nformat %s 1.0\ncomment written by libdeform\nelement vertex %zu\n",
          binary ? "binary_little_endian" : "ascii", m->vertex_count);
  fputs("property float x\nproperty float y\nproperty float z\n", f);
  if (m->normals) fputs("property float nx\nproperty float ny\nproperty float nz\n", f);
  fprintf(f, "element face %zu\nproperty list uchar int vertex_indices\nend_header\n", m->face_count);
  const int nk = m->normals ? 6 : 3;
  for (size_t v = 0; v < m->vertex_count; ++v) {
    float x[6];
    memcpy(x, m->positions + 3 * v, 12);
    if (m->normals) memcpy(x + 3, m->normals + 3 * v, 12);
    if (binary) {
      unsigned char rec[24];
      for (int k = 0; k < nk; ++k) {
        uint32_t u;
        memcpy(&u, &x[k], 4);
        put_le32(rec + 4 * k, u);
      }
      fwrite(rec, 4, (size_t)nk, f);
    } else {
      for (int k = 0; k < nk; ++k) fprintf(f, k ? " %.9g" : "%.9g", x[k]);
      fputc('\n', f);
    }
  }
  for (size_t fc = 0; fc < m->face_count; ++fc) {
    uint32_t b = m->face_offsets[fc], e = m->face_offsets[fc + 1];
    if (binary) {
      unsigned char rec[1 + 4 * 255];
      rec[0] = (unsigned char)(e - b);
      for (uint32_t k = b; k < e; ++k) put_le32(rec + 1 + 4 * (k - b), m->face_indices[k]);
      fwrite(rec, 1, 1 + 4 * (size_t)(e - b), f);
    } else {
      fprintf(f, "%u", e - b);
      for (uint32_t k = b; k < e; ++k) fprintf(f, " %u", m->face_indices[k]);
      fputc('\n', f);
    }
  }
  return df_output_commit(ctx, &out);
}

/* OFF (ASCII; normals make it NOFF). */
static df_status write_off(df_context *ctx, const char *path, const df_mesh *m) {
  df_output out;
  df_status st = df_output_open(ctx, path, &out);
  if (st) return st;
  FILE *f = out.f;
  fprintf(f, "%s\n%zu %zu 0\n", m->normals ? "NOFF" : "OFF", m->vertex_count, m->face_count);
  for (size_t v = 0; v < m->vertex_count; ++v) {
    const float *p = m->positions + 3 * v;
    fprintf(f, "%.9g %.9g %.9g", p[0], p[1], p[2]);
    if (m->normals) fprintf(f, " %.9g %.9g %.9g", m->normals[3 * v], m->normals[3 * v + 1], m->normals[3 * v + 2]);
    fputc('\n', f);
  }
  for (size_t fc = 0; fc < m->face_count; ++fc) {
    fprintf(f, "%u", m->face_offsets[fc + 1] - m->face_offsets[fc]);
    for (uint32_t k = m->face_offsets[fc]; k < m->face_offsets[fc + 1]; ++k) fprintf(f, " %u", m->face_indices[k]);
    fputc('\n', f);
  }
  return df_output_commit(ctx, &out);
}

df_status df_mesh_write(df_context *ctx, const char *path, const df_mesh *mesh, uint32_t flags) {
  if (!path || !mesh) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mesh_write: %s is NULL", path ? "mesh" : "path");
  const size_t len = strlen(path);
  if (len && path[len - 1] == '/')
    return df_fail(ctx, DF_ERR_IO, "%s: is a folder; give the output a file name", path);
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
    for (uint32_t k = b; k < e; ++k) {
      if (mesh->face_indices[k] >= mesh->vertex_count)
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "face %zu: vertex index %u is not below vertex_count %zu", f,
                       mesh->face_indices[k], mesh->vertex_count);
      /* a face through one vertex twice does not read back (OpenMesh's add_face asserts) */
      for (uint32_t j = b; j < k; ++j)
        if (mesh->face_indices[j] == mesh->face_indices[k])
          return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "face %zu uses vertex %u twice; nothing written", f,
                         mesh->face_indices[k]);
    }
  }
  if (!strcasecmp(ext, "obj")) return write_obj(ctx, path, mesh);
  if (!strcasecmp(ext, "stl")) return write_stl(ctx, path, mesh, (flags & DF_MESH_BINARY) != 0);
  if (!strcasecmp(ext, "ply")) return write_ply(ctx, path, mesh, (flags & DF_MESH_BINARY) != 0);
  return write_off(ctx, path, mesh);
}
