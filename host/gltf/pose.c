/* Posing a glTF asset: resetting and animating nodes, setting TRS and
 * morph weights, then morphing and skinning every draw (df_gltf_pose). */
#include "core/internal.h"
#include "gltf/gltf_internal.h"
#include "ref/xform.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    if (nd->has_matrix) df_gltf_from_column_major(nd->matrix, s->matrix);
    if (nd->mesh >= 0) {
      const dfio_gltf_mesh *me = &d->meshes[nd->mesh];
      uint32_t t = me->primitives[0].target_count;
      for (uint32_t k = 0; k < t; ++k)
        g->weights[s->weight_offset + k] =
            (float)(nd->weight_count ? nd->weights[k] : me->weight_count ? me->weights[k] : 0.0);
    }
  }
  df_gltf_update_globals(g);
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
  df_gltf_update_globals(g);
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
  df_gltf_update_globals(g);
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
  df_gltf_local_matrix(g, node, l);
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

/* CoR centers of the draw's unmorphed rest mesh (so they do not depend on
 * the frame that first asked, and a cache keyed by the file holds), by a
 * skin of that rest shape made for the purpose. */
static df_status compute_centers(df_gltf *g, gltf_draw *dr) {
  const gltf_prim *p = dr->prim;
  const dfio_gltf_skin *sk = &g->doc.skins[dr->skin];
  df_skin_desc desc = {.vertex_count = p->n,
                       .influences = p->influences,
                       .joint_count = sk->joint_count,
                       .positions = {p->pos, p->n * 12, 0},
                       .joints = {p->joints, p->n * p->influences * 2, 0},
                       .weights = {p->weights, p->n * p->influences * 4, 0},
                       .method = DF_SKIN_LBS};
  df_skin *tmp = NULL;
  float *c = malloc(sizeof(float) * 3 * (p->n ? p->n : 1));
  df_status st = c ? df_skin_create(g->ctx, &desc, &tmp) : DF_ERR_OUT_OF_MEMORY;
  if (!st) {
    df_cor_desc cd = {p->tri_count, {p->tris, p->tri_count * 12, 0}, 0, 0};
    st = df_skin_cor_centers(tmp, &cd, c, NULL);
  }
  df_skin_destroy(tmp);
  if (st) {
    free(c);
    char msg[DF_ERROR_CAPACITY];
    snprintf(msg, sizeof msg, "%s", st == DF_ERR_OUT_OF_MEMORY && !c ? "out of memory" : df_last_error(g->ctx));
    return df_fail(g->ctx, st, "mesh %u primitive %u (node %u): centers of rotation: %s", dr->mesh, dr->primitive,
                   dr->node, msg);
  }
  dr->cor_centers = c;
  return DF_OK;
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
    df_gltf_affine_mul(g->global + 12 * (size_t)sk->joints[j], g->ibm[dr->skin] + 12 * j, m);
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
    /* CoR and delta mush once their set-up is done (below) */
    desc.method = method == DF_SKIN_COR || method == DF_SKIN_DM || method == DF_SKIN_DDM ? DF_SKIN_LBS : method;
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
  if (method == DF_SKIN_COR && !dr->skin_has_centers) {
    if (!dr->cor_centers && (st = compute_centers(g, dr))) return st;
    if ((st = df_skin_set_centers(dr->skin_obj, (df_view){dr->cor_centers, p->n * 12, 0}))) return st;
    dr->skin_has_centers = 1;
  }
  if (method == DF_SKIN_DM && !dr->skin_has_mush) {
    df_dm_desc dd = {p->tri_count, {p->tris, p->tri_count * 12, 0}, 0, 0, DF_SMOOTH_UNIFORM};
    if ((st = df_skin_delta_mush(dr->skin_obj, &dd, NULL))) {
      char msg[DF_ERROR_CAPACITY];
      snprintf(msg, sizeof msg, "%s", df_last_error(g->ctx));
      return df_fail(g->ctx, st, "mesh %u primitive %u (node %u): delta mush: %s", dr->mesh, dr->primitive, dr->node,
                     msg);
    }
    dr->skin_has_mush = 1;
  }
  if (method == DF_SKIN_DDM && !dr->skin_has_direct_mush) {
    df_ddm_desc dd = {p->tri_count, {p->tris, p->tri_count * 12, 0}, 0, 0, 0, 0, 0, DF_SMOOTH_UNIFORM};
    if ((st = df_skin_direct_delta_mush(dr->skin_obj, &dd, NULL))) {
      char msg[DF_ERROR_CAPACITY];
      snprintf(msg, sizeof msg, "%s", df_last_error(g->ctx));
      return df_fail(g->ctx, st, "mesh %u primitive %u (node %u): direct delta mush: %s", dr->mesh, dr->primitive,
                     dr->node, msg);
    }
    dr->skin_has_direct_mush = 1;
  }
  if ((st = df_skin_set_method(dr->skin_obj, method))) return st;
  df_skin_output o = {{dr->out_pos, p->n * 12, 0}, {dr->out_nrm, dr->out_nrm ? p->n * 12 : 0, 0}, {NULL, 0, 0}};
  const df_skin_input in = {DF_VIEW(dr->mats, 12 * (size_t)g->doc.skins[dr->skin].joint_count)};
  return df_skin_run(dr->skin_obj, &in, &o);
}

df_status df_gltf_pose(df_gltf *g, df_skin_method method) {
  if (!g) return DF_ERR_INVALID_ARGUMENT;
  if (method != DF_SKIN_LBS && method != DF_SKIN_DQS && method != DF_SKIN_COR && method != DF_SKIN_DM &&
      method != DF_SKIN_DDM)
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
