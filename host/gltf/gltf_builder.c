/* A glTF document built in memory (dfio_gltf) from float arrays, with one
 * buffer, and serialised by the tinygltf shim through a temporary file:
 * the writer of morph meshes and of the test fixtures' rigs. Streaming
 * posed frames is host/gltf/gltf_frames.c's job. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>


/* Appends `bytes` at a 4-byte boundary and makes a bufferView of them. */
int32_t df_gltfb_view(df_gltfb *b, const void *data, size_t bytes, size_t stride) {
  size_t off = (b->size + 3) & ~(size_t)3;
  if (df_grow((void **)&b->bin, off + bytes, &b->cap, 1) ||
      df_grow((void **)&b->d.views, b->d.view_count + 1, &b->view_cap, sizeof *b->d.views)) {
    b->oom = 1;
    return -1;
  }
  memset(b->bin + b->size, 0, off - b->size);
  if (bytes) memcpy(b->bin + off, data, bytes);
  b->size = off + bytes;
  b->d.views[b->d.view_count] = (dfio_gltf_view){0, off, bytes, stride};
  return (int32_t)b->d.view_count++;
}

int32_t df_gltfb_accessor(df_gltfb *b, int32_t view, size_t offset, int32_t ctype, int comps, int matrix,
                          size_t count) {
  if (b->oom || df_grow((void **)&b->d.accessors, b->d.accessor_count + 1, &b->acc_cap, sizeof *b->d.accessors)) {
    b->oom = 1;
    return -1;
  }
  dfio_gltf_accessor *a = &b->d.accessors[b->d.accessor_count];
  memset(a, 0, sizeof *a);
  a->view = view, a->offset = offset, a->component_type = ctype, a->components = comps, a->is_matrix = matrix;
  a->count = count;
  return (int32_t)b->d.accessor_count++;
}

/* A tightly packed float accessor with min / max. */
int32_t df_gltfb_floats(df_gltfb *b, const float *v, size_t count, int comps, int matrix, int bounds) {
  int32_t view = df_gltfb_view(b, v, sizeof(float) * count * (size_t)comps, 0);
  int32_t ai = df_gltfb_accessor(b, view, 0, DFIO_GLTF_FLOAT, comps, matrix, count);
  if (ai < 0 || !bounds) return ai;
  dfio_gltf_accessor *a = &b->d.accessors[ai];
  a->has_bounds = 1;
  for (int c = 0; c < comps; ++c) a->min[c] = INFINITY, a->max[c] = -INFINITY;
  for (size_t i = 0; i < count; ++i)
    for (int c = 0; c < comps; ++c) {
      double x = v[i * (size_t)comps + (size_t)c];
      if (x < a->min[c]) a->min[c] = x;
      if (x > a->max[c]) a->max[c] = x;
    }
  return ai;
}

/* Indices as UNSIGNED_SHORT when they fit, else UNSIGNED_INT. */
int32_t df_gltfb_indices(df_gltfb *b, const uint32_t *idx, size_t count, size_t vertex_count) {
  if (vertex_count <= 65535) {
    uint16_t *s = malloc(sizeof(uint16_t) * (count ? count : 1));
    if (!s) return b->oom = 1, -1;
    for (size_t i = 0; i < count; ++i) s[i] = (uint16_t)idx[i];
    int32_t view = df_gltfb_view(b, s, sizeof(uint16_t) * count, 0);
    free(s);
    return df_gltfb_accessor(b, view, 0, DFIO_GLTF_UNSIGNED_SHORT, 1, 0, count);
  }
  return df_gltfb_accessor(b, df_gltfb_view(b, idx, sizeof(uint32_t) * count, 0), 0, DFIO_GLTF_UNSIGNED_INT, 1, 0, count);
}

dfio_gltf_mesh *df_gltfb_mesh(df_gltfb *b) {
  if (df_grow((void **)&b->d.meshes, b->d.mesh_count + 1, &b->mesh_cap, sizeof *b->d.meshes)) return b->oom = 1, NULL;
  dfio_gltf_mesh *m = &b->d.meshes[b->d.mesh_count++];
  m->primitives = calloc(1, sizeof *m->primitives);
  if (!m->primitives) return b->oom = 1, NULL;
  m->primitive_count = 1;
  dfio_gltf_primitive *p = &m->primitives[0];
  p->position = p->normal = p->tangent = p->indices = p->material = -1;
  p->mode = DFIO_GLTF_TRIANGLES;
  return m;
}

dfio_gltf_node *df_gltfb_node(df_gltfb *b, const char *name) {
  if (df_grow((void **)&b->d.nodes, b->d.node_count + 1, &b->node_cap, sizeof *b->d.nodes)) return b->oom = 1, NULL;
  dfio_gltf_node *n = &b->d.nodes[b->d.node_count++];
  n->mesh = n->skin = -1;
  n->r[3] = 1, n->s[0] = n->s[1] = n->s[2] = 1;
  n->name = malloc(strlen(name) + 1);
  if (!n->name) return b->oom = 1, NULL;
  strcpy(n->name, name);
  return n;
}

char *df_gltfb_strdup(df_gltfb *b, const char *s) {
  char *p = malloc(strlen(s) + 1);
  if (!p) return b->oom = 1, NULL;
  return strcpy(p, s);
}

/* The document's one animation, with room for `channels` channels (one
 * sampler each); NULL when out of memory. */
dfio_gltf_animation *df_gltfb_animation(df_gltfb *b, const char *name, size_t channels) {
  b->d.animations = calloc(1, sizeof *b->d.animations);
  if (!b->d.animations) return b->oom = 1, NULL;
  b->d.animation_count = 1;
  dfio_gltf_animation *an = &b->d.animations[0];
  an->name = df_gltfb_strdup(b, name);
  an->samplers = calloc(channels ? channels : 1, sizeof *an->samplers);
  an->channels = calloc(channels ? channels : 1, sizeof *an->channels);
  if (!an->samplers || !an->channels) return b->oom = 1, NULL;
  return an;
}

/* Finishes the buffer and the one scene, writes `path` via a temporary file. */
df_status df_gltfb_write(df_context *ctx, df_gltfb *b, const char *path) {
  df_status st = DF_OK;
  const char *dot = strrchr(path, '.');
  int binary = dot && !strcasecmp(dot, ".glb");
  if (!dot || (!binary && strcasecmp(dot, ".gltf"))) {
    st = df_fail(ctx, DF_ERR_IO, "%s: a glTF output needs the extension .gltf or .glb", path);
    goto done;
  }
  b->d.buffers = calloc(1, sizeof *b->d.buffers);
  b->d.scenes = calloc(1, sizeof *b->d.scenes);
  char generator[48];
  snprintf(generator, sizeof generator, "libdeform %d.%d.%d", DF_VERSION_MAJOR, DF_VERSION_MINOR, DF_VERSION_PATCH);
  b->d.generator = df_gltfb_strdup(b, generator);
  if (!b->d.buffers || !b->d.scenes || b->oom) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory building the glTF document", path);
    goto done;
  }
  b->d.buffer_count = 1;
  b->d.buffers[0] = (dfio_gltf_buffer){b->bin, b->size, b->size};
  b->bin = NULL;
  b->d.scene_count = 1;
  b->d.default_scene = 0;
  /* Every node without a parent is a root of the scene. */
  uint8_t *child = calloc(b->d.node_count ? b->d.node_count : 1, 1);
  b->d.scenes[0].nodes = malloc(sizeof(int32_t) * (b->d.node_count ? b->d.node_count : 1));
  if (!child || !b->d.scenes[0].nodes) {
    free(child);
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", path);
    goto done;
  }
  for (uint32_t i = 0; i < b->d.node_count; ++i)
    for (uint32_t c = 0; c < b->d.nodes[i].child_count; ++c) child[b->d.nodes[i].children[c]] = 1;
  for (uint32_t i = 0; i < b->d.node_count; ++i)
    if (!child[i]) b->d.scenes[0].nodes[b->d.scenes[0].node_count++] = (int32_t)i;
  free(child);
  char err[DF_ERROR_CAPACITY - 64];
  unsigned char *bytes;
  size_t size;
  if (dfio_gltf_write_memory(&b->d, binary, &bytes, &size, err, sizeof err)) {
    st = df_fail(ctx, DF_ERR_IO, "%s: %s; nothing written", path, err);
    goto done;
  }
  st = df_output_write_all(ctx, path, bytes, size);
  free(bytes);
done:
  free(b->bin);
  dfio_gltf_free(&b->d);
  return st;
}

