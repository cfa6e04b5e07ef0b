/* Loading a glTF 2.0 asset: tinygltf (host/io/gltf_io.cpp) parses JSON and
 * buffers but does not check that indices exist or that accessors fit
 * their bufferViews; this validates nodes, meshes, skins, animations and
 * extensions, decodes every primitive and collects the draws
 * (docs/gltf.md). */
#include "core/internal.h"
#include "gltf/gltf_internal.h"
#include "ref/xform.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    if (a && (!df_gltf_integer_type(a->component_type) || a->normalized))
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s indices: accessor %d has componentType %s%s (need unsigned integers)",
                     who, pr->indices, df_gltf_component_name(a->component_type), a->normalized ? " normalized" : "");
    double *v;
    df_status st = df_gltf_decode(g, pr->indices, who, 1, 0, &v, &cnt);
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
  if (mode == DFIO_GLTF_TRIANGLES) tris = cnt / 3;
  else if ((mode == DFIO_GLTF_TRIANGLE_STRIP || mode == DFIO_GLTF_TRIANGLE_FAN) && cnt >= 3) tris = cnt - 2;
  if (mode < DFIO_GLTF_TRIANGLES || mode > DFIO_GLTF_TRIANGLE_FAN) {
    static const char *names[] = {"POINTS", "LINES", "LINE_LOOP", "LINE_STRIP"};
    if (mode < DFIO_GLTF_POINTS || mode > DFIO_GLTF_TRIANGLE_FAN) {
      free(idx);
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: mode %d is not a glTF primitive mode", who, mode);
    }
    df_gltf_warn(g, "%s: mode %s: vertices are posed, no faces are written", who, names[mode]);
  } else if (mode == DFIO_GLTF_TRIANGLES && cnt % 3) {
    df_gltf_warn(g, "%s: %zu indices is not a multiple of 3; the last %zu are ignored", who, cnt, cnt % 3);
  }
  p->tris = malloc(sizeof(uint32_t) * 3 * (tris ? tris : 1));
  if (!p->tris) {
    free(idx);
    return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for triangles", who);
  }
  for (size_t t = 0; t < tris; ++t) {
    size_t c[3];
    if (mode == DFIO_GLTF_TRIANGLES) c[0] = 3 * t, c[1] = 3 * t + 1, c[2] = 3 * t + 2;
    else if (mode == DFIO_GLTF_TRIANGLE_STRIP) c[0] = t, c[1] = t % 2 ? t + 2 : t + 1, c[2] = t % 2 ? t + 1 : t + 2; /* keep winding */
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
    if (ja && ((ja->component_type != DFIO_GLTF_UNSIGNED_BYTE && ja->component_type != DFIO_GLTF_UNSIGNED_SHORT) || ja->normalized))
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d has componentType %s (need UNSIGNED_BYTE or UNSIGNED_SHORT)",
                     jw, pr->joints[s], df_gltf_component_name(ja->component_type));
    const dfio_gltf_accessor *wa =
        (uint32_t)pr->weights[s] < g->doc.accessor_count ? &g->doc.accessors[pr->weights[s]] : NULL;
    if (wa && !(wa->component_type == DFIO_GLTF_FLOAT || ((wa->component_type == DFIO_GLTF_UNSIGNED_BYTE || wa->component_type == DFIO_GLTF_UNSIGNED_SHORT) && wa->normalized)))
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT,
                     "%s: accessor %d has componentType %s%s (need FLOAT or normalized UNSIGNED_BYTE / UNSIGNED_SHORT)", ww,
                     pr->weights[s], df_gltf_component_name(wa->component_type), wa->normalized ? " normalized" : "");
    double *jv, *wv;
    size_t jc, wc;
    df_status st = df_gltf_decode(g, pr->joints[s], jw, 4, 0, &jv, &jc);
    if (st) return st;
    if ((st = df_gltf_decode(g, pr->weights[s], ww, 4, 0, &wv, &wc))) {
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
  if (merged) df_gltf_warn(g, "%s: %zu repeated joint(s) within a vertex; their weights were summed", who, merged);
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
  if ((st = df_gltf_decode(g, pr->position, w2, 3, 0, &v, &p->n))) return st;
  p->pos = df_gltf_to_floats(v, 3 * p->n);
  free(v);
  if (!p->pos) return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  for (size_t i = 0; i < 3 * p->n; ++i)
    if (!isfinite(p->pos[i]))
      return df_fail(g->ctx, DF_ERR_NON_FINITE, "%s: vertex %zu is not finite in float", w2, i / 3);
  if (pr->normal >= 0) {
    snprintf(w2, sizeof w2, "%s NORMAL", who);
    if ((st = df_gltf_decode_floats(g, pr->normal, w2, 3, p->n, &p->nrm))) return st;
  }
  if (pr->tangent >= 0) {
    snprintf(w2, sizeof w2, "%s TANGENT", who);
    if ((st = df_gltf_decode_floats(g, pr->tangent, w2, 4, p->n, &p->tan))) return st;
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
      if ((st = df_gltf_decode_floats(g, tg->position, w2, 3, p->n, &p->dpos[t]))) return st;
    }
    if (tg->normal >= 0 && p->nrm) {
      snprintf(w2, sizeof w2, "%s target %u NORMAL", who, t);
      if ((st = df_gltf_decode_floats(g, tg->normal, w2, 3, p->n, &p->dnrm[t]))) return st;
    }
    if (tg->tangent >= 0 && p->tan) {
      snprintf(w2, sizeof w2, "%s target %u TANGENT", who, t);
      if ((st = df_gltf_decode_floats(g, tg->tangent, w2, 3, p->n, &p->dtan[t]))) return st;
    }
  }
  return DF_OK;
}

/* ------------------------------------------------------------- nodes */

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
    if (nd->skin >= 0 && nd->mesh < 0) df_gltf_warn(g, "node %u: has a skin but no mesh (ignored)", i);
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
      df_gltf_warn(g, "node %u: matrix is not affine (last row ignored)", i);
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
      df_gltf_warn(g, "mesh %u: extras.targetNames has %u names for %u targets", m, me->target_name_count, t);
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
    df_status st = df_gltf_decode(g, sk->inverse_bind, who, 16, 1, &v, &cnt);
    if (st) return st;
    if (cnt < sk->joint_count) {
      free(v);
      return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d has %zu matrices for %u joints", who,
                     sk->inverse_bind, cnt, sk->joint_count);
    }
    for (uint32_t j = 0; j < sk->joint_count; ++j) df_gltf_from_column_major(v + 16 * j, g->ibm[s] + 12 * j);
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
        df_gltf_warn(g, "animation %u channel %u: no target node (ignored)", a, c);
        continue;
      }
      if ((uint32_t)ch->node >= d->node_count)
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "animation %u channel %u: node %d does not exist (the file has %u)",
                       a, c, ch->node, d->node_count);
      if (ch->path == DFIO_PATH_UNKNOWN) {
        df_gltf_warn(g, "animation %u channel %u: unknown target path (ignored)", a, c);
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
        df_gltf_warn(g, "animation %u channel %u: node %d has a matrix; the animated TRS replaces it", a, c, ch->node);
      gltf_sampler *s = &ga->samplers[ch->sampler];
      const dfio_gltf_sampler *ds = &an->samplers[ch->sampler];
      char who[96];
      if (!s->times) { /* decode the sampler once */
        if (ds->interpolation == DFIO_INTERP_UNKNOWN)
          return df_fail(g->ctx, DF_ERR_UNSUPPORTED, "animation %u sampler %d: unknown interpolation", a, ch->sampler);
        snprintf(who, sizeof who, "animation %u sampler %d input", a, ch->sampler);
        if (ds->input >= 0 && (uint32_t)ds->input < d->accessor_count && d->accessors[ds->input].component_type != DFIO_GLTF_FLOAT)
          return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: accessor %d is not FLOAT", who, ds->input);
        df_status st = df_gltf_decode_floats(g, ds->input, who, 1, SIZE_MAX, &s->times);
        if (st) return st;
        s->keys = d->accessors[ds->input].count;
        for (size_t k = 1; k < s->keys; ++k)
          if (!(s->times[k] >= s->times[k - 1]))
            return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: key %zu time %g is before key %zu time %g", who, k,
                           (double)s->times[k], k - 1, (double)s->times[k - 1]);
        snprintf(who, sizeof who, "animation %u sampler %d output", a, ch->sampler);
        double *v;
        size_t cnt;
        if ((st = df_gltf_decode(g, ds->output, who, comps == 4 && ch->path == DFIO_PATH_ROTATION ? 4 : ch->path == DFIO_PATH_WEIGHTS ? 1 : 3,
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
        s->values = df_gltf_to_floats(v, cnt * (ch->path == DFIO_PATH_WEIGHTS ? 1u : comps));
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
      if (g->parent[r] >= 0) df_gltf_warn(g, "scene %d: node %d is not a root (parent %d)", scene, r, g->parent[r]);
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
        df_gltf_warn(g, "node %u: skin %d but mesh %u primitive %u has no JOINTS_0/WEIGHTS_0 (not skinned)", i, dr->skin, m, p);
        dr->skin = -1;
      }
      if (dr->skin < 0 && dr->prim->influences)
        df_gltf_warn(g, "node %u: mesh %u primitive %u has JOINTS/WEIGHTS but the node has no skin (drawn unskinned)", i, m, p);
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
  g->io_flags = io_flags;
  g->source = malloc(size ? size : 1);
  g->base_dir = base_dir ? malloc(strlen(base_dir) + 1) : NULL;
  if (!g->source || (base_dir && !g->base_dir)) {
    df_gltf_destroy(g);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_gltf_read: out of memory keeping the file (%zu bytes)", size);
  }
  if (size) memcpy(g->source, data, size);
  g->source_size = size;
  if (base_dir) strcpy(g->base_dir, base_dir);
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
        free(dr->mats), free(dr->cor_centers);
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
  free(g->source), free(g->base_dir);
  free(g);
}
