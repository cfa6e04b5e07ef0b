/* The procedural cylinder rig as a skinned, morphing, animated glTF asset
 * (df_cylinder_write_gltf) and the generator's own pose, which the glTF
 * tests compare the loader's sampling with. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"
#include "support/fixtures.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
/* ------------------------------------------------------- cylinder rig */

static df_status check_rig(const df_cylinder *c, const df_cylinder_gltf_options *o) {
  if (!c || !o || !c->positions) return DF_ERR_INVALID_ARGUMENT;
  if (o->keys < 2 || !(o->duration > 0) || !isfinite(o->bend)) return DF_ERR_INVALID_ARGUMENT;
  return DF_OK;
}

static float rig_key_time(const df_cylinder_gltf_options *o, uint32_t k) {
  return (float)((double)o->duration * k / (o->keys - 1));
}

/* Key values of the generator: bend angle of bone b >= 1, morph weight,
 * root x translation (STEP). */
static double rig_angle(const df_cylinder_gltf_options *o, uint32_t b, uint32_t k) {
  return b == 0 ? 0.0 : o->bend * sin(2.0 * M_PI * k / (o->keys - 1)) / b;
}
static double rig_weight(const df_cylinder_gltf_options *o, uint32_t k) {
  double s = sin(M_PI * k / (o->keys - 1));
  return o->morph ? s * s : 0.0;
}
static double rig_shift(const df_cylinder_gltf_options *o, uint32_t k) { return 0.05 * (double)k / (o->keys - 1); }

void df_cylinder_bulge(const df_cylinder *c, float *deltas) {
  for (size_t v = 0; v < c->vertex_count; ++v) {
    double y = c->positions[3 * v + 1], u = (y - 0.5 * c->height) / (0.15 * c->height);
    double a = u * u < 30 ? 0.3 * c->radius * exp(-u * u) : 0.0;
    deltas[3 * v] = (float)(a * c->normals[3 * v]);
    deltas[3 * v + 1] = 0;
    deltas[3 * v + 2] = (float)(a * c->normals[3 * v + 2]);
  }
}

df_status df_cylinder_gltf_pose(const df_cylinder *c, const df_cylinder_gltf_options *o, double t, float *mats,
                                float *morph_weight) {
  if (check_rig(c, o) || !mats) return DF_ERR_INVALID_ARGUMENT;
  /* The key interval and fraction, exactly as the file's samplers see them. */
  uint32_t k = 0;
  double s = 0;
  if (t >= rig_key_time(o, o->keys - 1)) k = o->keys - 1;
  else if (t > rig_key_time(o, 0)) {
    while (k + 1 < o->keys && rig_key_time(o, k + 1) <= t) ++k;
    s = (t - rig_key_time(o, k)) / ((double)rig_key_time(o, k + 1) - rig_key_time(o, k));
  }
  uint32_t k1 = k + 1 < o->keys ? k + 1 : k;
  if (morph_weight) *morph_weight = (float)((1 - s) * rig_weight(o, k) + s * rig_weight(o, k1));
  /* G_0 = T(shift) ; G_b = G_{b-1} T(0, len, 0) R_z(theta_b); joint matrix G_b T(-origin_b). */
  const double len = (double)c->height / c->bones;
  double g[12] = {1, 0, 0, rig_shift(o, k), 0, 1, 0, 0, 0, 0, 1, 0};
  for (uint32_t b = 0; b < c->bones; ++b) {
    if (b > 0) {
      double th = (1 - s) * rig_angle(o, b, k) + s * rig_angle(o, b, k1);
      double cs = cos(th), sn = sin(th);
      double l[12] = {cs, -sn, 0, 0, sn, cs, 0, len, 0, 0, 1, 0}, n[12];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 4; ++j)
          n[4 * i + j] = g[4 * i] * l[j] + g[4 * i + 1] * l[4 + j] + g[4 * i + 2] * l[8 + j] + (j == 3 ? g[4 * i + 3] : 0);
      memcpy(g, n, sizeof g);
    }
    const double oy = c->bone_origins[3 * b + 1];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) mats[12 * b + 4 * (uint32_t)i + (uint32_t)j] = (float)g[4 * i + j];
      mats[12 * b + 4 * (uint32_t)i + 3] = (float)(g[4 * i + 3] - g[4 * i + 1] * oy);
    }
  }
  return DF_OK;
}

df_status df_cylinder_write_gltf(df_context *ctx, const df_cylinder *c, const df_cylinder_gltf_options *o,
                                 const char *path) {
  if (check_rig(c, o) || !path)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_cylinder_write_gltf: need a cylinder, keys >= 2, duration > 0");
  const size_t n = c->vertex_count;
  df_gltfb b;
  memset(&b, 0, sizeof b);
  b.d.default_scene = -1;
  /* Positions and normals interleaved in one bufferView (byteStride 24). */
  float *pn = malloc(sizeof(float) * 6 * n);
  uint8_t *joints = malloc(4 * n);
  float *weights = malloc(sizeof(float) * 4 * n), *bulge = malloc(sizeof(float) * 3 * n);
  uint32_t *sidx = malloc(sizeof(uint32_t) * n);
  float *sval = malloc(sizeof(float) * 3 * n), *ibm = malloc(sizeof(float) * 16 * c->bones);
  if (!pn || !joints || !weights || !bulge || !sidx || !sval || !ibm) b.oom = 1;
  if (!b.oom) {
    for (size_t v = 0; v < n; ++v) {
      memcpy(pn + 6 * v, c->positions + 3 * v, 12);
      memcpy(pn + 6 * v + 3, c->normals + 3 * v, 12);
      joints[4 * v] = (uint8_t)c->joints[2 * v], joints[4 * v + 1] = (uint8_t)c->joints[2 * v + 1];
      joints[4 * v + 2] = joints[4 * v + 3] = 0;
      weights[4 * v] = c->weights[2 * v], weights[4 * v + 1] = c->weights[2 * v + 1];
      weights[4 * v + 2] = weights[4 * v + 3] = 0;
    }
    dfio_gltf_mesh *m = df_gltfb_mesh(&b);
    int32_t view = df_gltfb_view(&b, pn, sizeof(float) * 6 * n, 24);
    if (m) {
      dfio_gltf_primitive *p = &m->primitives[0];
      p->position = df_gltfb_accessor(&b, view, 0, DFIO_GLTF_FLOAT, 3, 0, n);
      p->normal = df_gltfb_accessor(&b, view, 12, DFIO_GLTF_FLOAT, 3, 0, n);
      if (p->position >= 0) {
        dfio_gltf_accessor *a = &b.d.accessors[p->position];
        a->has_bounds = 1;
        for (int k = 0; k < 3; ++k) a->min[k] = INFINITY, a->max[k] = -INFINITY;
        for (size_t v = 0; v < n; ++v)
          for (int k = 0; k < 3; ++k)
            a->min[k] = fmin(a->min[k], c->positions[3 * v + (size_t)k]),
            a->max[k] = fmax(a->max[k], c->positions[3 * v + (size_t)k]);
      }
      p->indices = df_gltfb_indices(&b, c->triangles, 3 * c->triangle_count, n);
      p->set_count = 1;
      p->joints[0] = df_gltfb_accessor(&b, df_gltfb_view(&b, joints, 4 * n, 0), 0, DFIO_GLTF_UNSIGNED_BYTE, 4, 0, n);
      p->weights[0] = df_gltfb_floats(&b, weights, n, 4, 0, 0);
      if (o->morph) {
        /* The bulge as a sparse accessor: only the vertices it moves. */
        df_cylinder_bulge(c, bulge);
        size_t k = 0;
        for (size_t v = 0; v < n; ++v)
          if (bulge[3 * v] != 0 || bulge[3 * v + 2] != 0) sidx[k] = (uint32_t)v, memcpy(sval + 3 * k, bulge + 3 * v, 12), ++k;
        p->targets = calloc(1, sizeof *p->targets);
        if (!p->targets || k == 0) b.oom = 1;
        else {
          p->target_count = 1;
          int32_t ai = df_gltfb_accessor(&b, -1, 0, DFIO_GLTF_FLOAT, 3, 0, n);
          int32_t iv = df_gltfb_view(&b, sidx, sizeof(uint32_t) * k, 0), vv = df_gltfb_view(&b, sval, sizeof(float) * 3 * k, 0);
          p->targets[0] = (dfio_gltf_target){ai, -1, -1};
          if (ai >= 0) {
            dfio_gltf_accessor *a = &b.d.accessors[ai];
            a->sparse = 1, a->sparse_count = k, a->sparse_index_view = iv, a->sparse_index_type = DFIO_GLTF_UNSIGNED_INT;
            a->sparse_value_view = vv;
            a->has_bounds = 1;
            for (int q = 0; q < 3; ++q) a->min[q] = 0, a->max[q] = 0;
            for (size_t v = 0; v < n; ++v)
              for (int q = 0; q < 3; ++q)
                a->min[q] = fmin(a->min[q], bulge[3 * v + (size_t)q]), a->max[q] = fmax(a->max[q], bulge[3 * v + (size_t)q]);
          }
          m->target_names = calloc(1, sizeof(char *));
          if (m->target_names) m->target_name_count = 1, m->target_names[0] = df_gltfb_strdup(&b, "bulge");
        }
      }
      m->name = df_gltfb_strdup(&b, "cylinder");
    }
    /* Node 0 draws the mesh; its own translation must be ignored (skinned).
     * Nodes 1..bones are the joint chain. */
    dfio_gltf_node *mn = df_gltfb_node(&b, "cylinder");
    if (mn) mn->mesh = 0, mn->skin = 0, mn->t[0] = 5.0;
    if (o->morph && mn) {
      mn->weights = calloc(1, sizeof(double));
      if (mn->weights) mn->weight_count = 1;
    }
    const double len = (double)c->height / c->bones;
    for (uint32_t j = 0; j < c->bones && !b.oom; ++j) {
      char name[32];
      snprintf(name, sizeof name, "bone%u", j);
      dfio_gltf_node *jn = df_gltfb_node(&b, name);
      if (!jn) break;
      if (j > 0) jn->t[1] = len;
      if (j + 1 < c->bones) {
        jn->children = malloc(sizeof(int32_t));
        if (!jn->children) b.oom = 1;
        else jn->child_count = 1, jn->children[0] = (int32_t)j + 2;
      }
      memset(ibm + 16 * j, 0, sizeof(float) * 16);
      ibm[16 * j] = ibm[16 * j + 5] = ibm[16 * j + 10] = ibm[16 * j + 15] = 1;
      ibm[16 * j + 13] = -c->bone_origins[3 * j + 1]; /* column-major translation y */
    }
    b.d.skins = calloc(1, sizeof *b.d.skins);
    if (b.d.skins && !b.oom) {
      b.d.skin_count = 1;
      b.d.skins[0].name = df_gltfb_strdup(&b, "chain");
      b.d.skins[0].inverse_bind = df_gltfb_floats(&b, ibm, c->bones, 16, 1, 0);
      b.d.skins[0].skeleton = 1;
      b.d.skins[0].joints = malloc(sizeof(int32_t) * c->bones);
      if (b.d.skins[0].joints) {
        b.d.skins[0].joint_count = c->bones;
        for (uint32_t j = 0; j < c->bones; ++j) b.d.skins[0].joints[j] = (int32_t)j + 1;
      } else b.oom = 1;
    } else b.oom = 1;
    /* Animation "bend": LINEAR rotations about z of bones 1.., STEP root
     * translation, LINEAR morph weight. */
    uint32_t K = o->keys, chans = (c->bones - 1) + 1 + (o->morph ? 1 : 0);
    float *times = malloc(sizeof(float) * K), *vals = malloc(sizeof(float) * 4 * K);
    dfio_gltf_animation *an = times && vals && !b.oom ? df_gltfb_animation(&b, "bend", chans) : NULL;
    if (!an) b.oom = 1;
    else {
      for (uint32_t k = 0; k < K; ++k) times[k] = rig_key_time(o, k);
      int32_t input = df_gltfb_floats(&b, times, K, 1, 0, 1);
      uint32_t ch = 0;
      for (uint32_t j = 1; j < c->bones && !b.oom; ++j, ++ch) {
        for (uint32_t k = 0; k < K; ++k) {
          double th = rig_angle(o, j, k);
          vals[4 * k] = 0, vals[4 * k + 1] = 0, vals[4 * k + 2] = (float)sin(th / 2), vals[4 * k + 3] = (float)cos(th / 2);
        }
        an->samplers[ch] = (dfio_gltf_sampler){input, df_gltfb_floats(&b, vals, K, 4, 0, 0), DFIO_INTERP_LINEAR};
        an->channels[ch] = (dfio_gltf_channel){(int32_t)ch, (int32_t)j + 1, DFIO_PATH_ROTATION};
      }
      for (uint32_t k = 0; k < K && !b.oom; ++k) vals[3 * k] = (float)rig_shift(o, k), vals[3 * k + 1] = vals[3 * k + 2] = 0;
      if (!b.oom) {
        an->samplers[ch] = (dfio_gltf_sampler){input, df_gltfb_floats(&b, vals, K, 3, 0, 0), DFIO_INTERP_STEP};
        an->channels[ch] = (dfio_gltf_channel){(int32_t)ch, 1, DFIO_PATH_TRANSLATION};
        ++ch;
      }
      if (o->morph && !b.oom) {
        for (uint32_t k = 0; k < K; ++k) vals[k] = (float)rig_weight(o, k);
        an->samplers[ch] = (dfio_gltf_sampler){input, df_gltfb_floats(&b, vals, K, 1, 0, 0), DFIO_INTERP_LINEAR};
        an->channels[ch] = (dfio_gltf_channel){(int32_t)ch, 0, DFIO_PATH_WEIGHTS};
        ++ch;
      }
      an->sampler_count = an->channel_count = ch;
    }
    free(times);
    free(vals);
  }
  free(pn), free(joints), free(weights), free(bulge), free(sidx), free(sval), free(ibm);
  return df_gltfb_write(ctx, &b, path);
}

