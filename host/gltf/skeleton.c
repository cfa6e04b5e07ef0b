/* Skeletons in and out of glTF: a skin's joints as a df_skeleton, and a
 * mesh with weights on a skeleton written as a skinned asset. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"
#include "ref/xform.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

df_status df_gltf_skeleton(const df_gltf *g, uint32_t skin, uint32_t flags, df_skeleton *out) {
  if (!g || !out) return df_fail(g ? g->ctx : NULL, DF_ERR_INVALID_ARGUMENT, "df_gltf_skeleton: NULL argument");
  memset(out, 0, sizeof *out);
  if (skin >= g->doc.skin_count)
    return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_skeleton: skin %u (the file has %u)", skin,
                   g->doc.skin_count);
  const dfio_gltf_skin *sk = &g->doc.skins[skin];
  const uint32_t n = sk->joint_count;
  if (n > DF_SKELETON_MAX_JOINTS)
    return df_fail(g->ctx, DF_ERR_LIMIT, "df_gltf_skeleton: skin %u has %u joints (at most %u)", skin, n,
                   DF_SKELETON_MAX_JOINTS);
  out->names = calloc(n, sizeof(char *));
  out->parents = malloc(sizeof(int32_t) * n);
  out->heads = malloc(sizeof(float) * 3 * n);
  if (!out->names || !out->parents || !out->heads) {
    df_skeleton_free(out);
    return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "df_gltf_skeleton: out of memory");
  }
  out->joint_count = n;
  for (uint32_t j = 0; j < n; ++j) {
    const int32_t node = sk->joints[j];
    const char *nm = g->doc.nodes[node].name;
    char fallback[32];
    snprintf(fallback, sizeof fallback, "node_%d", node); /* retargeting finds an unnamed node by it */
    if (!nm || !*nm) nm = fallback;
    if (!(out->names[j] = malloc(strlen(nm) + 1))) {
      df_skeleton_free(out);
      return df_fail(g->ctx, DF_ERR_OUT_OF_MEMORY, "df_gltf_skeleton: out of memory");
    }
    strcpy(out->names[j], nm);
    /* the nearest ancestor that is a joint of this skin */
    out->parents[j] = -1;
    for (int32_t a = g->parent[node]; a >= 0 && out->parents[j] < 0; a = g->parent[a])
      for (uint32_t q = 0; q < n; ++q)
        if (sk->joints[q] == a) {
          out->parents[j] = (int32_t)q;
          break;
        }
    double h[3];
    if ((flags & DF_SKELETON_BIND_SPACE) && sk->inverse_bind >= 0) {
      const double *m = g->ibm[skin] + 12 * (size_t)j;
      const double a[9] = {m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]}, t[3] = {m[3], m[7], m[11]};
      const double det = df_det3(a);
      if (!(fabs(det) > 1e-300)) {
        df_skeleton_free(out);
        return df_fail(g->ctx, DF_ERR_INVALID_ARGUMENT, "df_gltf_skeleton: skin %u joint %u: singular inverse bind matrix",
                       skin, j);
      }
      double c[9];
      df_cofactor3(a, c); /* a^-1 = c^T / det */
      for (int r = 0; r < 3; ++r) h[r] = -(c[r] * t[0] + c[3 + r] * t[1] + c[6 + r] * t[2]) / det;
    } else if (flags & DF_SKELETON_BIND_SPACE) {
      h[0] = h[1] = h[2] = 0;
    } else {
      const double *m = g->global + 12 * (size_t)node;
      h[0] = m[3], h[1] = m[7], h[2] = m[11];
    }
    for (int r = 0; r < 3; ++r) {
      out->heads[3 * j + (uint32_t)r] = (float)h[r];
      if (!isfinite(out->heads[3 * j + (uint32_t)r])) {
        df_skeleton_free(out);
        return df_fail(g->ctx, DF_ERR_NON_FINITE, "df_gltf_skeleton: skin %u joint %u: its head is not finite", skin, j);
      }
    }
  }
  return DF_OK;
}

df_status df_skinned_mesh_write_gltf(df_context *ctx, const char *path, const df_skinned_mesh *sm) {
  static const char *who = "df_skinned_mesh_write_gltf";
  if (!path || !sm || !sm->positions || !sm->triangles || !sm->joints || !sm->weights || !sm->skeleton ||
      !sm->vertex_count || !sm->triangle_count)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument or empty mesh", who);
  const df_skeleton *sk = sm->skeleton;
  const size_t n = sm->vertex_count;
  const uint32_t K = sm->influences, J = sk->joint_count;
  if (K == 0 || K > 8 || (unsigned)sm->quantise > DF_QUANTISE_UNORM16)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: %u influences (1..8) or quantise %d", who, K, (int)sm->quantise);
  if (J == 0 || J > DF_SKELETON_MAX_JOINTS || !sk->parents || !sk->heads)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: a skeleton of %u joints (1..%u)", who, J, DF_SKELETON_MAX_JOINTS);
  if (n > UINT32_MAX) return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "%s: %zu vertices", who, n);
  for (size_t i = 0; i < 3 * sm->triangle_count; ++i)
    if (sm->triangles[i] >= n)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: triangle %zu corner %zu = %u is not below %zu", who, i / 3,
                     i % 3, sm->triangles[i], n);
  for (size_t i = 0; i < 3 * n; ++i)
    if (!isfinite(sm->positions[i]) || (sm->normals && !isfinite(sm->normals[i])))
      return df_fail(ctx, DF_ERR_NON_FINITE, "%s: vertex %zu's position or normal is not finite", who, i / 3);
  for (uint32_t j = 0; j < J; ++j) {
    if (sk->parents[j] < -1 || sk->parents[j] >= (int32_t)J || sk->parents[j] == (int32_t)j)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: joint %u's parent %d is not a joint", who, j, sk->parents[j]);
    for (int32_t a = sk->parents[j], steps = 0; a >= 0; a = sk->parents[a])
      if (++steps > (int32_t)J) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: joint %u's parents form a cycle", who, j);
    for (int c = 0; c < 3; ++c)
      if (!isfinite(sk->heads[3 * j + (uint32_t)c]))
        return df_fail(ctx, DF_ERR_NON_FINITE, "%s: joint %u's head is not finite", who, j);
  }
  for (size_t v = 0; v < n; ++v) {
    double sum = 0;
    for (uint32_t i = 0; i < K; ++i) {
      const float w = sm->weights[v * K + i];
      if (sm->joints[v * K + i] >= J)
        return df_fail(ctx, DF_ERR_JOINT_INDEX, "%s: vertex %zu influence %u: joint %u (the skeleton has %u)", who, v, i,
                       sm->joints[v * K + i], J);
      if (!(w >= 0 && w <= 1))
        return df_fail(ctx, DF_ERR_NEGATIVE_WEIGHT, "%s: vertex %zu influence %u: weight %g is not in [0, 1]", who, v,
                       i, (double)w);
      sum += w;
    }
    if (fabs(sum - 1) > 1e-3)
      return df_fail(ctx, DF_ERR_ZERO_WEIGHTS, "%s: vertex %zu's weights sum to %.6g, not 1", who, v, sum);
  }
  for (size_t i = 0; sm->joint_rest && i < 10 * (size_t)J; ++i)
    if (!isfinite(sm->joint_rest[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "%s: joint %zu's rest transform is not finite", who, i / 10);
  if (sm->animation_count && (!sm->animations || !sm->joint_rest))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: animations need the animations and joint_rest", who);
  for (uint32_t a = 0; a < sm->animation_count; ++a) {
    const df_skinned_animation *an = &sm->animations[a];
    if (!an->times || !an->poses || an->key_count == 0)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: animation %u has no keys", who, a);
    for (uint32_t k = 0; k < an->key_count; ++k)
      if (!isfinite(an->times[k]) || (k && !(an->times[k] > an->times[k - 1])))
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: animation %u: key time %u is not finite and increasing", who,
                       a, k);
    for (size_t i = 0; i < 10 * (size_t)J * an->key_count; ++i)
      if (!isfinite(an->poses[i]))
        return df_fail(ctx, DF_ERR_NON_FINITE, "%s: animation %u: key %zu is not finite", who, a, i / (10 * (size_t)J));
  }
  const uint32_t sets = (K + 3) / 4;
  df_gltfb b;
  memset(&b, 0, sizeof b);
  b.d.default_scene = -1;
  uint16_t *jt = calloc(4 * sets * n, sizeof *jt);
  float *wf = calloc(4 * sets * n, sizeof *wf), *ibm = calloc(16 * (size_t)J, sizeof *ibm);
  if (!jt || !wf || !ibm) b.oom = 1;
  dfio_gltf_mesh *m = df_gltfb_mesh(&b);
  if (m && !b.oom) {
    m->name = df_gltfb_strdup(&b, sm->name ? sm->name : "mesh");
    dfio_gltf_primitive *p = &m->primitives[0];
    p->position = df_gltfb_floats(&b, sm->positions, n, 3, 0, 1);
    if (sm->normals) p->normal = df_gltfb_floats(&b, sm->normals, n, 3, 0, 0);
    p->indices = df_gltfb_indices(&b, sm->triangles, 3 * sm->triangle_count, n);
    for (size_t v = 0; v < n; ++v)
      for (uint32_t i = 0; i < K; ++i) {
        const size_t s = i / 4, o = s * 4 * n + 4 * v + i % 4;
        jt[o] = sm->joints[v * K + i], wf[o] = sm->weights[v * K + i];
      }
    p->set_count = sets;
    for (uint32_t s = 0; s < sets && !b.oom; ++s) {
      const int byte_joints = J <= 256;
      const size_t base = (size_t)s * 4 * n;
      if (byte_joints) {
        uint8_t *j8 = malloc(4 * n);
        if (!j8) { b.oom = 1; break; }
        for (size_t i = 0; i < 4 * n; ++i) j8[i] = (uint8_t)jt[base + i];
        p->joints[s] = df_gltfb_accessor(&b, df_gltfb_view(&b, j8, 4 * n, 0), 0, DFIO_GLTF_UNSIGNED_BYTE, 4, 0, n);
        free(j8);
      } else {
        p->joints[s] = df_gltfb_accessor(&b, df_gltfb_view(&b, jt + base, 8 * n, 0), 0, DFIO_GLTF_UNSIGNED_SHORT, 4, 0, n);
      }
      if (sm->quantise == DF_QUANTISE_NONE) {
        p->weights[s] = df_gltfb_floats(&b, wf + base, n, 4, 0, 0);
      } else {
        const int wide = sm->quantise == DF_QUANTISE_UNORM16;
        const double one = wide ? 65535.0 : 255.0;
        void *q = malloc((wide ? 2 : 1) * 4 * n);
        if (!q) { b.oom = 1; break; }
        for (size_t i = 0; i < 4 * n; ++i) {
          const double u = floor(wf[base + i] * one + 0.5);
          if (wide) ((uint16_t *)q)[i] = (uint16_t)u;
          else ((uint8_t *)q)[i] = (uint8_t)u;
        }
        p->weights[s] = df_gltfb_accessor(&b, df_gltfb_view(&b, q, (wide ? 2 : 1) * 4 * n, 0), 0,
                                          wide ? DFIO_GLTF_UNSIGNED_SHORT : DFIO_GLTF_UNSIGNED_BYTE, 4, 0, n);
        if (p->weights[s] >= 0) b.d.accessors[p->weights[s]].normalized = 1;
        free(q);
      }
    }
  }
  /* node 0 draws the mesh; nodes 1..J are the joints */
  dfio_gltf_node *mn = df_gltfb_node(&b, sm->name ? sm->name : "mesh");
  if (mn) mn->mesh = 0, mn->skin = 0;
  double *rest_global = sm->joint_rest ? malloc(sizeof(double) * 12 * J) : NULL;
  if (sm->joint_rest && !rest_global) b.oom = 1;
  for (uint32_t j = 0; j < J && !b.oom; ++j) {
    dfio_gltf_node *nd = df_gltfb_node(&b, sk->names && sk->names[j] ? sk->names[j] : "joint");
    if (!nd) break;
    const int32_t par = sk->parents[j];
    float *im = ibm + 16 * (size_t)j; /* column-major */
    if (!sm->joint_rest) { /* translate(-head) */
      for (int c = 0; c < 3; ++c)
        nd->t[c] = (double)sk->heads[3 * j + (uint32_t)c] - (par >= 0 ? (double)sk->heads[3 * (uint32_t)par + (uint32_t)c] : 0);
      im[0] = im[5] = im[10] = im[15] = 1;
      for (int c = 0; c < 3; ++c) im[12 + c] = -sk->heads[3 * j + (uint32_t)c];
      continue;
    }
    const float *trs = sm->joint_rest + 10 * (size_t)j;
    for (int c = 0; c < 3; ++c) nd->t[c] = trs[c], nd->s[c] = trs[7 + c];
    for (int c = 0; c < 4; ++c) nd->r[c] = trs[3 + c];
  }
  if (sm->joint_rest && !b.oom) {
    /* the rest globals, parents first (acyclic: checked), and their inverses */
    uint8_t *done = calloc(J, 1);
    if (!done) b.oom = 1;
    for (uint32_t left = J, pass = 0; done && left && pass <= J; ++pass)
      for (uint32_t j = 0; j < J; ++j) {
        const int32_t p = sk->parents[j];
        if (done[j] || (p >= 0 && !done[p])) continue;
        const float *trs = sm->joint_rest + 10 * (size_t)j;
        double l[12];
        df_gltf_trs_matrix(trs, trs + 3, trs + 7, l);
        if (p < 0) memcpy(rest_global + 12 * (size_t)j, l, sizeof l);
        else df_gltf_affine_mul(rest_global + 12 * (size_t)p, l, rest_global + 12 * (size_t)j);
        done[j] = 1, --left;
      }
    free(done);
    for (uint32_t j = 0; j < J && !b.oom; ++j) {
      double inv[12];
      if (df_gltf_affine_inverse(rest_global + 12 * (size_t)j, inv)) {
        free(rest_global), free(jt), free(wf), free(ibm);
        free(b.bin);
        dfio_gltf_free(&b.d);
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: joint %u's rest transform is singular", who, j);
      }
      float *im = ibm + 16 * (size_t)j;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) im[4 * c + r] = (float)inv[4 * r + c];
      im[3] = im[7] = im[11] = 0, im[15] = 1;
    }
  }
  free(rest_global);
  /* animations: per joint a translation, a rotation and a scale channel */
  for (uint32_t a = 0; a < sm->animation_count && !b.oom; ++a) {
    const df_skinned_animation *an = &sm->animations[a];
    const uint32_t keys = an->key_count;
    dfio_gltf_animation *ga = df_gltfb_animation(&b, an->name ? an->name : "animation", 3 * (size_t)J);
    float *vals = malloc(sizeof(float) * 4 * (keys ? keys : 1));
    if (!ga || !vals) {
      b.oom = 1, free(vals);
      break;
    }
    const int32_t input = df_gltfb_floats(&b, an->times, keys, 1, 0, 1);
    uint32_t ch = 0;
    for (uint32_t j = 0; j < J && !b.oom; ++j)
      for (int what = 0; what < 3; ++what, ++ch) {
        const int comps = what == 1 ? 4 : 3, off = what == 0 ? 0 : what == 1 ? 3 : 7;
        for (uint32_t k = 0; k < keys; ++k)
          memcpy(vals + (size_t)comps * k, an->poses + 10 * ((size_t)k * J + j) + off, sizeof(float) * (size_t)comps);
        ga->samplers[ch] = (dfio_gltf_sampler){input, df_gltfb_floats(&b, vals, keys, comps, 0, 0), DFIO_INTERP_LINEAR};
        ga->channels[ch] = (dfio_gltf_channel){(int32_t)ch, (int32_t)j + 1,
                                               what == 0 ? DFIO_PATH_TRANSLATION : what == 1 ? DFIO_PATH_ROTATION : DFIO_PATH_SCALE};
      }
    ga->sampler_count = ga->channel_count = ch;
    free(vals);
  }
  /* children lists (node index = joint + 1) */
  for (uint32_t j = 0; j < J && !b.oom; ++j) {
    uint32_t nc = 0;
    for (uint32_t c = 0; c < J; ++c) nc += sk->parents[c] == (int32_t)j;
    if (!nc) continue;
    dfio_gltf_node *nd = &b.d.nodes[j + 1];
    if (!(nd->children = malloc(sizeof(int32_t) * nc))) { b.oom = 1; break; }
    for (uint32_t c = 0; c < J; ++c)
      if (sk->parents[c] == (int32_t)j) nd->children[nd->child_count++] = (int32_t)c + 1;
  }
  if (!b.oom && (b.d.skins = calloc(1, sizeof *b.d.skins))) {
    b.d.skin_count = 1;
    dfio_gltf_skin *s = &b.d.skins[0];
    s->name = df_gltfb_strdup(&b, "skeleton");
    s->inverse_bind = df_gltfb_floats(&b, ibm, J, 16, 1, 0);
    s->skeleton = -1;
    if ((s->joints = malloc(sizeof(int32_t) * J))) {
      s->joint_count = J;
      for (uint32_t j = 0; j < J; ++j) s->joints[j] = (int32_t)j + 1;
    } else {
      b.oom = 1;
    }
  } else {
    b.oom = 1;
  }
  free(jt), free(wf), free(ibm);
  return df_gltfb_write(ctx, &b, path);
}
