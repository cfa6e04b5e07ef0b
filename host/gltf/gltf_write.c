/* Writing glTF: morph meshes (a face rig and its targets) as one node with
 * a morphing mesh, through the builder of host/gltf/gltf_builder.c. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
/* ------------------------------------------------------ morph meshes */

df_status df_morph_mesh_write_gltf(df_context *ctx, const char *path, const df_morph_mesh *mm) {
  if (!path || !mm || !mm->positions || !mm->triangles || mm->vertex_count == 0 || mm->triangle_count == 0 ||
      (mm->target_count && !mm->targets))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_morph_mesh_write_gltf: NULL argument or empty mesh");
  const size_t n = mm->vertex_count;
  for (size_t i = 0; i < 3 * mm->triangle_count; ++i)
    if (mm->triangles[i] >= n)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_morph_mesh_write_gltf: triangle %zu corner %zu = %u is not below %zu",
                     i / 3, i % 3, mm->triangles[i], n);
  for (size_t i = 0; i < 3 * n; ++i)
    if (!isfinite(mm->positions[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_morph_mesh_write_gltf: position %zu is not finite", i / 3);
  for (uint32_t t = 0; t < mm->target_count; ++t)
    for (size_t i = 0; i < 3 * n; ++i)
      if (!isfinite(mm->targets[3 * n * t + i]))
        return df_fail(ctx, DF_ERR_NON_FINITE, "df_morph_mesh_write_gltf: target %u delta of vertex %zu is not finite", t, i / 3);
  df_gltfb b;
  memset(&b, 0, sizeof b);
  b.d.default_scene = -1;
  dfio_gltf_mesh *m = df_gltfb_mesh(&b);
  if (m) {
    dfio_gltf_primitive *p = &m->primitives[0];
    p->position = df_gltfb_floats(&b, mm->positions, n, 3, 0, 1);
    p->indices = df_gltfb_indices(&b, mm->triangles, 3 * mm->triangle_count, n);
    if (mm->target_count) {
      p->targets = calloc(mm->target_count, sizeof *p->targets);
      m->target_names = calloc(mm->target_count, sizeof(char *));
      if (!p->targets || !m->target_names) b.oom = 1;
      else {
        p->target_count = m->target_name_count = mm->target_count;
        for (uint32_t t = 0; t < mm->target_count && !b.oom; ++t) {
          p->targets[t] = (dfio_gltf_target){df_gltfb_floats(&b, mm->targets + 3 * n * t, n, 3, 0, 1), -1, -1};
          m->target_names[t] = df_gltfb_strdup(&b, mm->target_names && mm->target_names[t] ? mm->target_names[t] : "");
        }
      }
    }
    m->name = df_gltfb_strdup(&b, mm->name ? mm->name : "mesh");
  }
  dfio_gltf_node *nd = df_gltfb_node(&b, mm->name ? mm->name : "mesh");
  if (nd) {
    nd->mesh = 0;
    if (mm->target_count) {
      nd->weights = calloc(mm->target_count, sizeof(double));
      if (!nd->weights) b.oom = 1;
      else {
        nd->weight_count = mm->target_count;
        for (uint32_t t = 0; t < mm->target_count && mm->weights; ++t) nd->weights[t] = mm->weights[t];
      }
    }
  }
  return df_gltfb_write(ctx, &b, path);
}
