/* libFuzzer target for the glTF loader: df_gltf_read_memory (tinygltf +
 * libdeform's validation) on arbitrary bytes, JSON or .glb, with no base
 * folder (no file is ever opened); what loads is posed at a time taken
 * from the input, with both skinning methods, on the reference backend.
 * Build and run with `make fuzz`. */
#include "deform.h"

#include <stdint.h>
#include <stdlib.h>

static df_context *ctx;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (!ctx) {
    df_context_options o = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
    if (df_context_create(&o, &ctx)) abort();
  }
  df_gltf *g;
  if (df_gltf_read_memory(ctx, data, size, NULL, &g) != DF_OK) return 0;
  df_gltf_info info;
  df_gltf_get_info(g, &info);
  double t = size ? data[size - 1] / 64.0 : 0;
  for (uint32_t a = 0; a < info.animation_count && a < 4; ++a) {
    df_gltf_animate(g, a, t);
    df_gltf_pose(g, a & 1 ? DF_SKIN_DQS : DF_SKIN_LBS);
  }
  if (df_gltf_pose(g, DF_SKIN_LBS) == DF_OK) {
    df_mesh m;
    if (df_gltf_posed_mesh(g, &m) == DF_OK) df_mesh_free(&m);
  }
  df_gltf_destroy(g);
  return 0;
}
