/* Queries on a loaded glTF asset: its counts, draws, rest and target
 * geometry, skins, nodes, target names and animations. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"
#include "ref/xform.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    df_gltf_affine_mul(g->global + 12 * (size_t)sk->joints[j], g->ibm[dr->skin] + 12 * j, m);
    for (int k = 0; k < 12; ++k) mats[12 * j + k] = (float)m[k];
  }
  return DF_OK;
}

static df_status skinned_draw(const df_gltf *g, size_t i, const char *who) {
  if (i >= g->draw_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: draw %zu does not exist (%zu draws)", who, i, g->draw_count);
  if (g->draws[i].skin < 0)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: draw %zu (node %u) is not skinned", who, i, g->draws[i].node);
  return DF_OK;
}

df_status df_gltf_cor_centers(const df_gltf *g, size_t i, const float **centers) {
  if (!g || !centers) return DF_ERR_INVALID_ARGUMENT;
  *centers = NULL;
  df_status st = skinned_draw(g, i, "df_gltf_cor_centers");
  if (!st) *centers = g->draws[i].cor_centers;
  return st;
}

df_status df_gltf_set_cor_centers(df_gltf *g, size_t i, const float *centers) {
  if (!g || !centers) return DF_ERR_INVALID_ARGUMENT;
  df_status st = skinned_draw(g, i, "df_gltf_set_cor_centers");
  if (st) return st;
  gltf_draw *dr = &g->draws[i];
  size_t n = dr->prim->n;
  for (size_t k = 0; k < 3 * n; ++k)
    if (!isfinite(centers[k]))
      return df_fail(g->ctx, DF_ERR_NON_FINITE, "df_gltf_set_cor_centers: draw %zu: centers[vertex %zu][%zu] is not finite",
                     i, k / 3, k % 3);
  float *c = malloc(sizeof(float) * 3 * (n ? n : 1));
  if (!c) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "df_gltf_set_cor_centers: out of memory");
  memcpy(c, centers, sizeof(float) * 3 * n);
  free(dr->cor_centers);
  dr->cor_centers = c;
  if (dr->skin_obj && (st = df_skin_set_centers(dr->skin_obj, (df_view){c, n * 12, 0}))) return st;
  dr->skin_has_centers = dr->skin_obj != NULL;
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
    df_gltf_trs_matrix(t0, q, s1, rn); /* the new rotation, normalised there */
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        l[4 * i + j] = rn[4 * i] * sym[j] + rn[4 * i + 1] * sym[3 + j] + rn[4 * i + 2] * sym[6 + j];
  }
  df_gltf_update_globals(g);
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
