/* In-memory mesh operations: triangulation and welding. */
#include "core/internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void df_mesh_free(df_mesh *m) {
  if (!m) return;
  free(m->positions);
  free(m->normals);
  free(m->face_offsets);
  free(m->face_indices);
  memset(m, 0, sizeof *m);
}

df_status df_mesh_compute_normals(df_context *ctx, df_mesh *m) {
  df_status st = df_check_mesh(ctx, "df_mesh_compute_normals", m, 0, 1);
  if (st) return st;
  double *acc = calloc(3 * (m->vertex_count ? m->vertex_count : 1), sizeof(double));
  float *nrm = m->normals ? m->normals : malloc(sizeof(float) * 3 * (m->vertex_count ? m->vertex_count : 1));
  if (!acc || !nrm) {
    free(acc);
    if (nrm != m->normals) free(nrm);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_mesh_compute_normals: out of memory");
  }
  for (size_t f = 0; f < m->face_count; ++f) {
    const uint32_t b = m->face_offsets[f], e = m->face_offsets[f + 1];
    const float *p0 = m->positions + 3 * (size_t)m->face_indices[b];
    double fn[3] = {0, 0, 0}; /* twice the polygon's area vector (its fan's cross products) */
    for (uint32_t k = b + 1; k + 1 < e; ++k) {
      const float *p1 = m->positions + 3 * (size_t)m->face_indices[k], *p2 = m->positions + 3 * (size_t)m->face_indices[k + 1];
      double u[3], v[3];
      for (int c = 0; c < 3; ++c) u[c] = (double)p1[c] - p0[c], v[c] = (double)p2[c] - p0[c];
      fn[0] += u[1] * v[2] - u[2] * v[1], fn[1] += u[2] * v[0] - u[0] * v[2], fn[2] += u[0] * v[1] - u[1] * v[0];
    }
    for (uint32_t k = b; k < e; ++k)
      for (int c = 0; c < 3; ++c) acc[3 * (size_t)m->face_indices[k] + (size_t)c] += fn[c];
  }
  for (size_t v = 0; v < m->vertex_count; ++v) {
    double *a = acc + 3 * v, len = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    for (int c = 0; c < 3; ++c) nrm[3 * v + (size_t)c] = len > 0 ? (float)(a[c] / len) : 0.0f;
  }
  free(acc);
  m->normals = nrm;
  return DF_OK;
}

df_status df_check_mesh(df_context *ctx, const char *what, const df_mesh *m, int triangles, int finite) {
  if (!m) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: mesh is NULL", what);
  /* vertex tables go to the device as float4 rows and 3x3 blocks */
  df_status st = df_check_index32(ctx, what, "vertices", m->vertex_count, DF_MESH_INDEX_STRIDE);
  if (st) return st;
  if (m->vertex_count && !m->positions) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: positions is NULL", what);
  if (m->face_count && (!m->face_offsets || !m->face_indices))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: face arrays are NULL", what);
  if (m->face_count && m->face_offsets[0] != 0)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: face_offsets[0] = %u, expected 0", what, m->face_offsets[0]);
  for (size_t f = 0; f < m->face_count; ++f) {
    if (m->face_offsets[f + 1] < m->face_offsets[f])
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: face_offsets[%zu] = %u is below face_offsets[%zu] = %u", what,
                     f + 1, m->face_offsets[f + 1], f, m->face_offsets[f]);
    if (triangles && m->face_offsets[f + 1] - m->face_offsets[f] != 3)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: face %zu is not a triangle (df_mesh_triangulate first)", what, f);
    for (uint32_t k = m->face_offsets[f]; k < m->face_offsets[f + 1]; ++k)
      if (m->face_indices[k] >= m->vertex_count)
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: face %zu: vertex index %u is not below vertex_count %zu",
                       what, f, m->face_indices[k], m->vertex_count);
  }
  if (finite)
    for (size_t i = 0; i < 3 * m->vertex_count; ++i)
      if (!isfinite(m->positions[i]))
        return df_fail(ctx, DF_ERR_NON_FINITE, "%s: vertex %zu position[%zu] is not finite", what, i / 3, i % 3);
  return DF_OK;
}

df_status df_mesh_triangulate(df_context *ctx, df_mesh *m, size_t *split_out) {
  df_status st = df_check_mesh(ctx, "df_mesh_triangulate", m, 0, 0);
  if (st) return st;
  size_t tris = 0, dummy, *split = split_out ? split_out : &dummy;
  *split = 0;
  for (size_t f = 0; f < m->face_count; ++f) {
    size_t k = m->face_offsets[f + 1] - m->face_offsets[f];
    tris += k >= 3 ? k - 2 : 0;
    *split += k > 3;
  }
  if (*split == 0) return DF_OK;
  if (tris > UINT32_MAX / 3) return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "triangulating: %zu triangles is too many", tris);
  uint32_t *off = malloc(sizeof(uint32_t) * (tris + 1)), *idx = malloc(sizeof(uint32_t) * 3 * (tris ? tris : 1));
  if (!off || !idx) {
    free(off);
    free(idx);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "triangulating: out of memory for %zu triangles", tris);
  }
  size_t t = 0;
  for (size_t f = 0; f < m->face_count; ++f) {
    const uint32_t *p = m->face_indices + m->face_offsets[f];
    size_t k = m->face_offsets[f + 1] - m->face_offsets[f];
    for (size_t i = 1; i + 1 < k; ++i, ++t) {
      off[t] = (uint32_t)(3 * t);
      idx[3 * t] = p[0], idx[3 * t + 1] = p[i], idx[3 * t + 2] = p[i + 1];
    }
  }
  off[tris] = (uint32_t)(3 * tris);
  free(m->face_offsets);
  free(m->face_indices);
  m->face_offsets = off;
  m->face_indices = idx;
  m->face_count = tris;
  return DF_OK;
}

typedef struct keyed {
  float p[3];
  uint32_t index;
} keyed;

static int cmp_keyed(const void *a, const void *b) {
  const keyed *x = a, *y = b;
  int c = memcmp(x->p, y->p, sizeof x->p);
  if (c) return c;
  return (x->index > y->index) - (x->index < y->index);
}

df_status df_mesh_weld(df_context *ctx, df_mesh *m, size_t *removed) {
  df_status st = df_check_mesh(ctx, "df_mesh_weld", m, 0, 0);
  if (st) return st;
  size_t n = m->vertex_count;
  keyed *k = malloc(sizeof *k * (n ? n : 1));
  uint32_t *remap = malloc(sizeof(uint32_t) * (n ? n : 1));
  if (!k || !remap) {
    free(k);
    free(remap);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "welding: out of memory for %zu vertices", n);
  }
  for (size_t v = 0; v < n; ++v) {
    memcpy(k[v].p, m->positions + 3 * v, sizeof k[v].p);
    k[v].index = (uint32_t)v;
  }
  qsort(k, n, sizeof *k, cmp_keyed);
  /* representative = smallest original index of each group */
  for (size_t i = 0; i < n;) {
    size_t j = i;
    while (j < n && memcmp(k[j].p, k[i].p, sizeof k[i].p) == 0) remap[k[j++].index] = k[i].index;
    i = j;
  }
  /* compact: new index of each surviving vertex, in original order */
  size_t out = 0;
  uint32_t *newidx = (uint32_t *)k; /* reuse as scratch: n uint32 fit in n keyed */
  for (size_t v = 0; v < n; ++v) {
    if (remap[v] == v) {
      newidx[v] = (uint32_t)out;
      memmove(m->positions + 3 * out, m->positions + 3 * v, 12);
      if (m->normals) memmove(m->normals + 3 * out, m->normals + 3 * v, 12);
      out++;
    }
  }
  for (size_t i = 0; i < m->face_offsets[m->face_count]; ++i) m->face_indices[i] = newidx[remap[m->face_indices[i]]];
  if (removed) *removed = n - out;
  m->vertex_count = out;
  free(k);
  free(remap);
  return DF_OK;
}

