/* df_gltf_write_deformed: the loaded file again, with each drawn
 * primitive's positions (and normals) replaced by deformed ones mapped
 * back into mesh space through the last pose; everything else kept
 * (io/gltf_io.cpp's dfio_gltf_rewrite). */
#include "gltf/gltf_internal.h"
#include "core/internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* x = A p + t back to p for a row-major 3x4 affine matrix; normals by
 * sign(det) A^T n (the inverse of the cofactor map pose.c applies). */
static int unplace(const double m[12], const float *x, const float *n, float *p, float *pn) {
  double inv[12];
  if (df_gltf_affine_inverse(m, inv)) return -1;
  for (int r = 0; r < 3; ++r)
    p[r] = (float)(inv[4 * r] * x[0] + inv[4 * r + 1] * x[1] + inv[4 * r + 2] * x[2] + inv[4 * r + 3]);
  if (n) {
    const double det =
        m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) + m[2] * (m[4] * m[9] - m[5] * m[8]);
    double v[3], len = 0;
    for (int r = 0; r < 3; ++r) v[r] = (det < 0 ? -1 : 1) * (m[r] * n[0] + m[4 + r] * n[1] + m[8 + r] * n[2]);
    for (int r = 0; r < 3; ++r) len += v[r] * v[r];
    len = sqrt(len);
    for (int r = 0; r < 3; ++r) pn[r] = len > 0 ? (float)(v[r] / len) : 0.0f;
  }
  return 0;
}

/* One draw's deformed world positions (normals) into its mesh space:
 * the node's global inverted, or for a skinned draw each vertex's LBS
 * blend of the pose's joint matrices; then the morph displacement of the
 * pose taken off, so the targets' deltas (kept) land where they did. */
static df_status to_mesh_space(const df_gltf *g, size_t di, const float *x, const float *n, float *p, float *pn) {
  const gltf_draw *dr = &g->draws[di];
  const gltf_prim *pr = dr->prim;
  for (size_t v = 0; v < pr->n; ++v) {
    double m[12];
    if (dr->skin < 0) {
      memcpy(m, g->global + 12 * (size_t)dr->node, sizeof m);
    } else {
      double wsum = 0;
      memset(m, 0, sizeof m);
      for (uint32_t k = 0; k < pr->influences; ++k) {
        const double w = pr->weights[v * pr->influences + k];
        if (!(w > 0)) continue;
        const float *j = dr->mats + 12 * (size_t)pr->joints[v * pr->influences + k];
        for (int e = 0; e < 12; ++e) m[e] += w * j[e];
        wsum += w;
      }
      for (int e = 0; e < 12 && wsum > 0; ++e) m[e] /= wsum;
    }
    if (unplace(m, x + 3 * v, n ? n + 3 * v : NULL, p + 3 * v, pn ? pn + 3 * v : NULL))
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_gltf_write_deformed: mesh %u primitive %u (node %u): vertex %zu's transform is singular; "
                     "its deformed position cannot be taken back into mesh space",
                     dr->mesh, dr->primitive, dr->node, v);
  }
  const float *w = g->weights + g->state[dr->node].weight_offset;
  for (uint32_t t = 0; t < pr->targets; ++t) {
    if (w[t] == 0) continue;
    if (pr->dpos[t])
      for (size_t i = 0; i < 3 * pr->n; ++i) p[i] -= w[t] * pr->dpos[t][i];
    if (pn && pr->dnrm[t])
      for (size_t i = 0; i < 3 * pr->n; ++i) pn[i] -= w[t] * pr->dnrm[t][i];
  }
  return DF_OK;
}

df_status df_gltf_write_deformed(const df_gltf *g, const char *path, const float *positions, const float *normals) {
  static const char *who = "df_gltf_write_deformed";
  if (!g) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "%s: gltf is NULL", who);
  if (!path || !positions) return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  const char *dot = strrchr(path, '.');
  const int binary = dot && !strcasecmp(dot, ".glb");
  if (!dot || (!binary && strcasecmp(dot, ".gltf")))
    return df_fail(g->ctx, DF_ERR_IO, "%s: a glTF output needs the extension .gltf or .glb", path);
  size_t total = 0;
  for (size_t i = 0; i < g->draw_count; ++i) {
    if (!g->draws[i].posed && g->draws[i].prim->n)
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT,
                     "%s: pose the asset first (df_gltf_pose): the positions are "
                     "taken back through the last pose",
                     who);
    total += g->draws[i].prim->n;
  }
  for (size_t i = 0; i < 3 * total; ++i)
    if (!isfinite(positions[i]) || (normals && !isfinite(normals[i])))
      return df_fail(g->ctx, DF_ERR_NON_FINITE, "%s: vertex %zu's %s is not finite", who, i / 3,
                     isfinite(positions[i]) ? "normal" : "position");
  dfio_gltf_patch *patches = calloc(g->draw_count ? g->draw_count : 1, sizeof *patches);
  float *mp = malloc(12 * (total ? total : 1)), *mn = normals ? malloc(12 * (total ? total : 1)) : NULL;
  df_status st = DF_OK;
  if (!patches || !mp || (normals && !mn)) {
    st = df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %zu vertices", who, total);
    goto done;
  }
  size_t v0 = 0, np = 0;
  for (size_t i = 0; i < g->draw_count && !st; ++i) {
    const gltf_draw *dr = &g->draws[i];
    const size_t n = dr->prim->n;
    const int with_normals = normals && dr->prim->nrm;
    if (n && !(st = to_mesh_space(g, i, positions + 3 * v0, with_normals ? normals + 3 * v0 : NULL, mp + 3 * v0,
                                  with_normals ? mn + 3 * v0 : NULL)))
      patches[np++] = (dfio_gltf_patch){(int32_t)dr->node,
                                        (int32_t)dr->mesh,
                                        (int32_t)dr->primitive,
                                        n,
                                        mp + 3 * v0,
                                        with_normals ? mn + 3 * v0 : NULL};
    v0 += n;
  }
  if (st) goto done;
  char generator[48], err[DF_ERROR_CAPACITY - 64];
  snprintf(generator, sizeof generator, "libdeform %d.%d.%d", DF_VERSION_MAJOR, DF_VERSION_MINOR, DF_VERSION_PATCH);
  unsigned char *bytes = NULL;
  size_t size = 0;
  if (dfio_gltf_rewrite(g->source, g->source_size, g->base_dir, g->io_flags, patches, np, generator, binary, &bytes,
                        &size, err, sizeof err)) {
    st = df_fail(g->ctx, DF_ERR_IO, "%s: %s; nothing written", path, err);
    goto done;
  }
  st = df_output_write_all(g->ctx, path, bytes, size);
  free(bytes);
done:
  free(patches), free(mp), free(mn);
  return st;
}
