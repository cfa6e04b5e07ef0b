/* Retargeting a skeleton onto an animated asset by joint name: the
 * joints' local TRS at rest and at an animation's key times, for
 * df_skinned_mesh_write_gltf. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static df_status check_skeleton(df_context *ctx, const df_skeleton *s, const char *who) {
  if (!s || !s->names || !s->parents || !s->heads || s->joint_count == 0 || s->joint_count > DF_SKELETON_MAX_JOINTS)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL or empty skeleton (1..%u joints)", who,
                   DF_SKELETON_MAX_JOINTS);
  for (uint32_t j = 0; j < s->joint_count; ++j) {
    if (s->parents[j] < -1 || s->parents[j] >= (int32_t)s->joint_count || s->parents[j] == (int32_t)j || !s->names[j])
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: joint %u: bad parent %d or no name", who, j, s->parents[j]);
    for (int32_t a = s->parents[j], steps = 0; a >= 0; a = s->parents[a])
      if (++steps > (int32_t)s->joint_count)
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: joint %u's parents form a cycle", who, j);
  }
  return DF_OK;
}

/* Parents before children (the skeleton is acyclic: checked). */
static void joint_order(const df_skeleton *s, uint32_t *order) {
  const uint32_t J = s->joint_count;
  uint32_t k = 0;
  for (uint32_t j = 0; j < J; ++j) order[j] = UINT32_MAX;
  while (k < J)
    for (uint32_t j = 0; j < J; ++j) {
      int placed = 0;
      for (uint32_t q = 0; q < k && !placed; ++q) placed = order[q] == j;
      if (placed) continue;
      const int32_t p = s->parents[j];
      int ready = p < 0;
      for (uint32_t q = 0; q < k && !ready; ++q) ready = order[q] == (uint32_t)p;
      if (ready) order[k++] = j;
    }
}

/* The joints' world transforms now: a matched joint its node's global, an
 * unmatched one its parent's world times its rest local (rest_local NULL:
 * the rest pose itself, where an unmatched joint sits at its head). */
static void joint_worlds(const df_gltf *g, const df_skeleton *s, const int32_t *node, const uint32_t *order,
                         const double *rest_local, double *world) {
  for (uint32_t k = 0; k < s->joint_count; ++k) {
    const uint32_t j = order[k];
    double *w = world + 12 * (size_t)j;
    const int32_t p = s->parents[j];
    if (node[j] >= 0) {
      memcpy(w, g->global + 12 * (size_t)node[j], sizeof(double) * 12);
    } else if (rest_local && p >= 0) {
      df_gltf_affine_mul(world + 12 * (size_t)p, rest_local + 12 * (size_t)j, w);
    } else if (rest_local) {
      memcpy(w, rest_local + 12 * (size_t)j, sizeof(double) * 12);
    } else {
      memset(w, 0, sizeof(double) * 12);
      w[0] = w[5] = w[10] = 1;
      for (int c = 0; c < 3; ++c) w[4 * c + 3] = s->heads[3 * j + (uint32_t)c];
    }
  }
}

/* world -> local matrices (12 doubles each), and optionally TRS (10 floats). */
static int locals_of(const df_skeleton *s, const double *world, double *local, float *trs) {
  for (uint32_t j = 0; j < s->joint_count; ++j) {
    double *l = local + 12 * (size_t)j, inv[12];
    const int32_t p = s->parents[j];
    if (p < 0) memcpy(l, world + 12 * (size_t)j, sizeof(double) * 12);
    else if (df_gltf_affine_inverse(world + 12 * (size_t)p, inv)) return -1 - (int)p;
    else df_gltf_affine_mul(inv, world + 12 * (size_t)j, l);
    if (trs) df_gltf_matrix_trs(l, trs + 10 * (size_t)j, trs + 10 * (size_t)j + 3, trs + 10 * (size_t)j + 7);
  }
  return 0;
}

typedef struct retarget {
  int32_t *node;
  uint32_t *order;
  double *world, *local, *rest_local;
} retarget;

static void retarget_free(retarget *r) {
  free(r->node), free(r->order), free(r->world), free(r->local), free(r->rest_local);
}

static df_status retarget_begin(df_gltf *g, const df_skeleton *s, const char *who, retarget *r, uint32_t *matched) {
  memset(r, 0, sizeof *r);
  df_status st = check_skeleton(g->ctx, s, who);
  if (st) return st;
  const uint32_t J = s->joint_count;
  r->node = malloc(sizeof(int32_t) * J), r->order = malloc(sizeof(uint32_t) * J);
  r->world = malloc(sizeof(double) * 12 * J), r->local = malloc(sizeof(double) * 12 * J);
  r->rest_local = malloc(sizeof(double) * 12 * J);
  if (!r->node || !r->order || !r->world || !r->local || !r->rest_local) {
    retarget_free(r);
    return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  }
  uint32_t m = 0;
  for (uint32_t j = 0; j < J; ++j) {
    const char *nm = s->names[j];
    /* a name only (df_gltf_find_node would also take a number as an index);
       "node_K" is also unnamed node K, the name df_gltf_skeleton gives it */
    r->node[j] = -1;
    for (uint32_t i = 0; i < g->doc.node_count && r->node[j] < 0; ++i)
      if (g->doc.nodes[i].name && !strcmp(g->doc.nodes[i].name, nm)) r->node[j] = (int32_t)i;
    unsigned long k;
    char *end;
    if (r->node[j] < 0 && !strncmp(nm, "node_", 5) && nm[5] >= '0' && nm[5] <= '9' &&
        (k = strtoul(nm + 5, &end, 10)) < g->doc.node_count && !*end &&
        (!g->doc.nodes[k].name || !*g->doc.nodes[k].name))
      r->node[j] = (int32_t)k;
    m += r->node[j] >= 0;
  }
  if (matched) *matched = m;
  joint_order(s, r->order);
  df_gltf_reset_pose(g);
  joint_worlds(g, s, r->node, r->order, NULL, r->world);
  const int bad = locals_of(s, r->world, r->rest_local, NULL);
  if (bad) {
    retarget_free(r);
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: joint %d's rest transform is singular", who, -1 - bad);
  }
  return DF_OK;
}

df_status df_gltf_retarget_rest(df_gltf *g, const df_skeleton *s, float *rest, uint32_t *matched) {
  static const char *who = "df_gltf_retarget_rest";
  if (!g || !rest) return df_fail(g ? g->ctx : NULL, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  retarget r;
  df_status st = retarget_begin(g, s, who, &r, matched);
  if (st) return st;
  for (uint32_t j = 0; j < s->joint_count; ++j)
    df_gltf_matrix_trs(r.rest_local + 12 * (size_t)j, rest + 10 * (size_t)j, rest + 10 * (size_t)j + 3,
                       rest + 10 * (size_t)j + 7);
  retarget_free(&r);
  return DF_OK;
}

void df_skinned_animation_free(df_skinned_animation *a) {
  if (!a) return;
  free(a->name), free(a->times), free(a->poses);
  memset(a, 0, sizeof *a);
}

static int cmp_float(const void *a, const void *b) {
  const float x = *(const float *)a, y = *(const float *)b;
  return x < y ? -1 : x > y;
}

df_status df_gltf_retarget_animation(df_gltf *g, const df_skeleton *s, uint32_t animation, df_skinned_animation *out) {
  static const char *who = "df_gltf_retarget_animation";
  if (!g || !out) return df_fail(g ? g->ctx : NULL, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  memset(out, 0, sizeof *out);
  if (animation >= g->doc.animation_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: animation %u does not exist (the file has %u)", who, animation,
                   g->doc.animation_count);
  retarget r;
  df_status st = retarget_begin(g, s, who, &r, NULL);
  if (st) return st;
  const dfio_gltf_animation *an = &g->doc.animations[animation];
  size_t total = 0;
  for (uint32_t c = 0; c < an->channel_count; ++c)
    if (an->channels[c].node >= 0 && an->channels[c].path != DFIO_PATH_UNKNOWN)
      total += 2 * g->anims[animation].samplers[an->channels[c].sampler].keys;
  float *all = malloc(sizeof(float) * (total ? total : 1));
  if (!all) {
    retarget_free(&r);
    return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  }
  size_t k = 0;
  for (uint32_t c = 0; c < an->channel_count; ++c)
    if (an->channels[c].node >= 0 && an->channels[c].path != DFIO_PATH_UNKNOWN) {
      const gltf_sampler *sm = &g->anims[animation].samplers[an->channels[c].sampler];
      memcpy(all + k, sm->times, sizeof(float) * sm->keys), k += sm->keys;
      /* a STEP sampler jumps at its keys: a sample just before each keeps
         the jump in the LINEAR keys written */
      if (sm->interpolation == DF_INTERP_STEP)
        for (size_t q = 1; q < sm->keys; ++q) {
          const float before = sm->times[q] - 1e-3f * (sm->times[q] - sm->times[q - 1]);
          if (before > sm->times[q - 1]) all[k++] = before;
        }
    }
  qsort(all, k, sizeof(float), cmp_float);
  size_t u = 0;
  for (size_t i = 0; i < k; ++i)
    if (u == 0 || all[i] != all[u - 1]) all[u++] = all[i];
  if (u == 0) all[u++] = 0; /* no keyed channel: the rest pose, once */
  if (u > DF_RETARGET_MAX_KEYS) { /* evenly spaced over the same range */
    const float a = all[0], b = all[u - 1];
    u = DF_RETARGET_MAX_KEYS;
    for (size_t i = 0; i < u; ++i) all[i] = (float)(a + (b - a) * (double)i / (double)(u - 1));
  }
  const uint32_t J = s->joint_count;
  out->times = all;
  out->key_count = (uint32_t)u;
  out->poses = malloc(sizeof(float) * 10 * J * u);
  const char *nm = an->name && *an->name ? an->name : "animation";
  out->name = malloc(strlen(nm) + 1);
  if (!out->poses || !out->name) {
    st = df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %zu keys", who, u);
  } else {
    strcpy(out->name, nm);
    for (size_t i = 0; i < u && !st; ++i) {
      if ((st = df_gltf_animate(g, animation, all[i]))) break;
      joint_worlds(g, s, r.node, r.order, r.rest_local, r.world);
      if (locals_of(s, r.world, r.local, out->poses + 10 * (size_t)J * i))
        st = df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "%s: a joint's transform is singular at time %g", who, all[i]);
    }
  }
  df_gltf_reset_pose(g);
  retarget_free(&r);
  if (st) df_skinned_animation_free(out);
  return st;
}
