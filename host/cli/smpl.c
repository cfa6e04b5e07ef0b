/* deform smpl: evaluate an SMPL-style body model (.dfbody) at a shape and a
 * pose, or write the synthetic model. */
#include "cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int cli_smpl(int argc, char **argv) {
  cli_common common = {0};
  const char *model = NULL, *out = NULL, *betas = NULL, *pose = NULL, *trans = NULL, *write_model = NULL,
             *joints_out = NULL;
  const char *joint_items[256];
  cli_list joint_list = {joint_items, 0, 256};
  int synthetic = 0, dqs = 0;
  const cli_opt opts[] = {
      {.name = "--model",
       .arg = "M",
       .kind = CLI_TEXT,
       .target = &model,
       .help = "a .dfbody file (format: docs/cli.md)"},
      {.name = "--synthetic",
       .kind = CLI_FLAG,
       .target = &synthetic,
       .help = "the built-in 24-joint synthetic body (SMPL's structure, 7168 vertices)"},
      {.name = "--betas",
       .arg = "LIST",
       .kind = CLI_TEXT,
       .target = &betas,
       .help = "up to shape_count comma-separated numbers",
       .def = "all 0"},
      {.name = "--pose",
       .arg = "LIST",
       .kind = CLI_TEXT,
       .target = &pose,
       .help = "3 x joint_count numbers: every joint's axis-angle",
       .def = "the rest pose"},
      {.name = "--joint",
       .arg = "J=X,Y,Z",
       .kind = CLI_LIST,
       .target = &joint_list,
       .help = "one joint's axis-angle (repeatable, applied after --pose)"},
      {.name = "--trans",
       .arg = "X,Y,Z",
       .kind = CLI_TEXT,
       .target = &trans,
       .help = "a global translation",
       .def = "0,0,0"},
      {.name = "--dqs", .kind = CLI_FLAG, .target = &dqs, .help = "dual quaternion skinning instead of LBS"},
      {.name = "--out",
       .arg = "MESH",
       .kind = CLI_TEXT,
       .target = &out,
       .help = "OBJ / PLY / OFF / STL (written through a temporary file)"},
      {.name = "--joints-out",
       .arg = "FILE",
       .kind = CLI_TEXT,
       .target = &joints_out,
       .help = "the posed joint positions, one 'x y z' line per joint"},
      {.name = "--write-model",
       .arg = "M",
       .kind = CLI_TEXT,
       .target = &write_model,
       .help = "write the model to a .dfbody file"},
      {0}};
  const cli_spec spec = {
      .name = "smpl",
      .synopsis =
          "(--model M.dfbody | --synthetic) --out MESH [options]\n"
          "       deform smpl --synthetic --write-model M.dfbody",
      .about =
          "Poses a body model: shape coefficients beta, then per-joint axis-angle rotations (radians,\n"
          "relative to the parent joint; joint 0 is the root), then a global translation.\n",
      .opts = opts,
      .common = CLI_COMMON_ALL};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  const char **joint_args = joint_items;
  const int njoint = (int)joint_list.count;
  if (!!model + synthetic != 1 || (!out && !write_model)) {
    fprintf(stderr, "deform smpl: give one of --model and --synthetic, and --out or --write-model\n");
    cli_help(stderr, &spec);
    return 2;
  }
  if (cli_check_out("deform smpl", out, 0)) return 2;
  df_context *ctx = NULL;
  df_body *body = NULL;
  float *beta = NULL, *theta = NULL, *pos = NULL, *jts = NULL;
  int rc = 1;
  if ((rc = cli_context("deform smpl", &common, &ctx))) goto done;
  rc = 1;
  df_status st = model ? df_body_read(ctx, model, &body) : df_body_synthetic(ctx, NULL, &body);
  if (st) {
    fprintf(stderr, "deform smpl: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  if (write_model && (st = df_body_write(body, write_model))) {
    fprintf(stderr, "deform smpl: %s: %s\n", df_status_string(st), df_last_error(ctx));
    goto done;
  }
  if (!out) {
    rc = 0;
    goto done;
  }
  df_body_info in;
  df_body_get_info(body, &in);
  const uint32_t J = in.joint_count, S = in.shape_count;
  beta = calloc(S ? S : 1, sizeof(float)), theta = calloc(3 * (size_t)J, sizeof(float));
  pos = malloc(sizeof(float) * 3 * in.vertex_count), jts = malloc(sizeof(float) * 3 * J);
  float tr[3] = {0, 0, 0};
  size_t n;
  if (!beta || !theta || !pos || !jts) {
    fprintf(stderr, "deform smpl: out of memory\n");
    goto done;
  }
  if (betas && cli_parse_floats(betas, beta, S, &n)) {
    fprintf(stderr, "deform smpl: --betas '%s': expected at most %u comma-separated finite numbers\n", betas, S);
    rc = 2;
    goto done;
  }
  if (pose && (cli_parse_floats(pose, theta, 3 * (size_t)J, &n) || n != 3 * (size_t)J)) {
    fprintf(stderr, "deform smpl: --pose: expected exactly %u comma-separated finite numbers (3 per joint)\n", 3 * J);
    rc = 2;
    goto done;
  }
  for (int k = 0; k < njoint; ++k) {
    char *end;
    long j = strtol(joint_args[k], &end, 10);
    float v[3];
    if (end == joint_args[k] || *end != '=' || j < 0 || j >= (long)J || cli_parse_floats(end + 1, v, 3, &n) || n != 3) {
      fprintf(stderr, "deform smpl: --joint '%s': expected J=X,Y,Z with J in 0..%u\n", joint_args[k], J - 1);
      rc = 2;
      goto done;
    }
    memcpy(theta + 3 * j, v, sizeof v);
  }
  if (trans && (cli_parse_floats(trans, tr, 3, &n) || n != 3)) {
    fprintf(stderr, "deform smpl: --trans '%s': expected X,Y,Z\n", trans);
    rc = 2;
    goto done;
  }
  const df_body_input bin = {1, DF_VIEW(beta, in.shape_count), DF_VIEW(theta, 3 * (size_t)in.joint_count),
                             DF_VIEW(tr, 3), dqs ? DF_SKIN_DQS : DF_SKIN_LBS};
  const df_body_output bout = {DF_VIEW_MUT(pos, 3 * (size_t)in.vertex_count),
                               DF_VIEW_MUT(jts, 3 * (size_t)in.joint_count)};
  if ((st = df_body_run(body, &bin, &bout))) {
    fprintf(stderr, "deform smpl: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  if (joints_out) { /* the joints first; removed again if the mesh cannot be written */
    df_output tmp;
    FILE *f = cli_output_open("deform smpl", joints_out, &tmp);
    if (!f) goto done;
    for (uint32_t j = 0; j < J; ++j) fprintf(f, "%.7g %.7g %.7g\n", jts[3 * j], jts[3 * j + 1], jts[3 * j + 2]);
    if (cli_output_commit("deform smpl", &tmp)) goto done;
  }
  uint32_t *offsets = malloc(sizeof(uint32_t) * (in.face_count + 1));
  if (!offsets) goto done;
  for (uint32_t f = 0; f <= in.face_count; ++f) offsets[f] = 3 * f;
  df_mesh mesh = {in.vertex_count, in.face_count, pos, NULL, offsets, (uint32_t *)in.faces};
  st = df_mesh_write(ctx, out, &mesh, 0);
  free(offsets);
  if (st) {
    fprintf(stderr, "deform smpl: %s: %s\n", df_status_string(st), df_last_error(ctx));
    if (joints_out) remove(joints_out);
    goto done;
  }
  if (!common.quiet) {
    df_body_get_info(body, &in);
    fprintf(stderr, "deform smpl: %u vertices, %u joints -> %s (evaluated in %.2f ms on %s)\n", in.vertex_count, J, out,
            in.last_run_ms, df_context_device_name(ctx));
  }
  rc = 0;
done:
  free(beta), free(theta), free(pos), free(jts);
  df_body_destroy(body);
  df_context_destroy(ctx);
  return rc;
}
