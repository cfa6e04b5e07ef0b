/* Batches of rigs and bodies as packed arrays, run through the view API
 * with the sizes the object's info gives: the tests and benchmarks of the
 * rig and body math (the views themselves are tested in test_validation). */
#include "support/fixtures.h"

df_status df_fixture_rig_run(df_rig *r, const df_fixture_rig_batch *b, int fused, df_skin_method method) {
  df_rig_info i;
  df_rig_get_info(r, &i);
  const df_rig_input in = {b->count, DF_VIEW(b->target_weights, b->count * i.targets),
                           DF_VIEW(b->joint_matrices, b->count * 12 * i.joint_count)};
  const df_rig_output out = {DF_VIEW_MUT(b->positions, b->count * 3 * i.vertex_count),
                             DF_VIEW_MUT(b->normals, b->count * 3 * i.vertex_count)};
  return fused ? df_rig_run(r, &in, &out) : df_rig_run_unfused(r, &in, &out, method);
}

df_status df_fixture_body_run(df_body *b, const df_fixture_body_batch *p) {
  df_body_info i;
  df_body_get_info(b, &i);
  const df_body_input in = {p->count, DF_VIEW(p->betas, p->count * i.shape_count),
                            DF_VIEW(p->poses, p->count * 3 * i.joint_count), DF_VIEW(p->translations, p->count * 3),
                            p->method};
  const df_body_output out = {DF_VIEW_MUT(p->positions, p->count * 3 * i.vertex_count),
                              DF_VIEW_MUT(p->joints, p->count * 3 * i.joint_count)};
  return df_body_run(b, &in, &out);
}
