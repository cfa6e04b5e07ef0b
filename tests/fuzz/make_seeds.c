/* Writes the seed inputs of the file-format fuzzers whose seeds are easier
 * made than typed: a small .dfbody (3 joints, 4 vertices) and a .tet box.
 * `make fuzz` runs it: make_seeds DIR. */
#include "deform.h"

#include <stdio.h>

int main(int argc, char **argv) {
  if (argc != 2) return 2;
  df_context_options o = {DF_BACKEND_REFERENCE, NULL, DF_CONTEXT_QUIET};
  df_context *ctx;
  if (df_context_create(&o, &ctx)) return 1;
  const int32_t parents[3] = {-1, 0, 1};
  const float templ[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  const uint32_t faces[6] = {0, 1, 2, 0, 2, 3};
  float shape[2 * 12], pose[18 * 12], reg[3 * 4], weights[8];
  uint16_t joints[8];
  for (int i = 0; i < 24; ++i) shape[i] = 0.01f * (float)(i % 5);
  for (int i = 0; i < 18 * 12; ++i) pose[i] = 0.001f * (float)(i % 7);
  for (int j = 0; j < 3; ++j)
    for (int v = 0; v < 4; ++v) reg[4 * j + v] = v == j ? 1.0f : 0.0f;
  for (int v = 0; v < 4; ++v) joints[2 * v] = (uint16_t)(v % 3), joints[2 * v + 1] = (uint16_t)((v + 1) % 3),
                              weights[2 * v] = 0.75f, weights[2 * v + 1] = 0.25f;
  df_body_desc d = {4, 3, 2, 2, 2, parents, templ, faces, shape, pose, reg, joints, weights};
  df_body *b;
  char path[1024];
  snprintf(path, sizeof path, "%s/corpus_body/tiny.dfbody", argv[1]);
  if (df_body_create(ctx, &d, &b) || df_body_write(b, path)) {
    fprintf(stderr, "make_seeds: %s\n", df_last_error(ctx));
    return 1;
  }
  df_body_destroy(b);
  df_tetmesh t;
  snprintf(path, sizeof path, "%s/corpus_tet/box.tet", argv[1]);
  if (df_tetmesh_box(2, 1, 1, 0.5f, &t) || df_tetmesh_write(ctx, path, &t)) {
    fprintf(stderr, "make_seeds: %s\n", df_last_error(ctx));
    return 1;
  }
  df_tetmesh_free(&t);
  df_context_destroy(ctx);
  return 0;
}
