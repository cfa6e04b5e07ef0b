/* deform smpl: evaluate an SMPL-style body model (.dfbody) at a shape and a
 * pose, or write the synthetic model. */
#include "cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void smpl_usage(FILE *f) {
  fprintf(f,
          "usage: deform smpl (--model M.dfbody | --synthetic) [--betas B0,B1,..] [--pose X0,Y0,Z0,...]\n"
          "                   [--joint J=X,Y,Z]... [--trans X,Y,Z] [--dqs] [--joints-out FILE] --out MESH\n"
          "       deform smpl --synthetic --write-model M.dfbody\n"
          "Poses a body model: shape coefficients beta, then per-joint axis-angle rotations (radians,\n"
          "relative to the parent joint; joint 0 is the root), then a global translation.\n"
          "  --model M        a .dfbody file (format: docs/cli.md)\n"
          "  --synthetic      the built-in 24-joint synthetic body (SMPL's structure, 7168 vertices)\n"
          "  --betas LIST     up to shape_count numbers (the rest 0)\n"
          "  --pose LIST      3 x joint_count numbers (all joints)\n"
          "  --joint J=X,Y,Z  one joint's axis-angle (repeatable, applied after --pose)\n"
          "  --dqs            dual quaternion skinning instead of LBS\n"
          "  --out MESH       OBJ / PLY / OFF / STL (written through a temporary file)\n"
          "  --joints-out F   the posed joint positions, one 'x y z' line per joint\n"
          "  --write-model M  write the model to a .dfbody file\n");
}

int cli_smpl(int argc, char **argv) {
  cli_common common = {0};
  const char *model = NULL, *out = NULL, *betas = NULL, *pose = NULL, *trans = NULL, *write_model = NULL,
             *joints_out = NULL;
  const char *joint_args[256];
  int njoint = 0, synthetic = 0, dqs = 0;
  for (int i = 1; i < argc; ++i) {
    int r = cli_parse_common(argc, argv, &i, &common);
    if (r < 0) return 2;
    if (r > 0) continue;
    const char *a = argv[i];
    int more = i + 1 < argc;
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      smpl_usage(stdout);
      return 0;
    } else if (!strcmp(a, "--model") && more) model = argv[++i];
    else if (!strcmp(a, "--synthetic")) synthetic = 1;
    else if (!strcmp(a, "--betas") && more) betas = argv[++i];
    else if (!strcmp(a, "--pose") && more) pose = argv[++i];
    else if (!strcmp(a, "--joint") && more && njoint < 256) joint_args[njoint++] = argv[++i];
    else if (!strcmp(a, "--trans") && more) trans = argv[++i];
    else if (!strcmp(a, "--dqs")) dqs = 1;
    else if (!strcmp(a, "--out") && more) out = argv[++i];
    else if (!strcmp(a, "--joints-out") && more) joints_out = argv[++i];
    else if (!strcmp(a, "--write-model") && more) write_model = argv[++i];
    else {
      fprintf(stderr, "deform smpl: unknown option or missing value '%s'\n", a);
      smpl_usage(stderr);
      return 2;
    }
  }
  if (!!model + synthetic != 1 || (!out && !write_model)) {
    fprintf(stderr, "deform smpl: give one of --model and --synthetic, and --out or --write-model\n");
    smpl_usage(stderr);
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
  df_body_params prm = {1, beta, theta, tr, pos, jts, dqs ? DF_SKIN_DQS : DF_SKIN_LBS};
  if ((st = df_body_run(body, &prm))) {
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
