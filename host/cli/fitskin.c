/* deform fit-skin EXAMPLES...: bones and weights fitted to example meshes
 * in correspondence (df_fit_skin), written as a skinned glTF whose one
 * animation plays the examples back. */
#include "cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Rotation (row-major 3x3 inside a 3x4) to a unit quaternion (x, y, z, w). */
static void quat_of(const float *m, float q[4]) {
  double r00 = m[0], r11 = m[5], r22 = m[10], t = r00 + r11 + r22, x, y, z, w;
  if (t > 0) {
    double s = sqrt(t + 1) * 2;
    w = s / 4, x = (m[9] - m[6]) / s, y = (m[2] - m[8]) / s, z = (m[4] - m[1]) / s;
  } else if (r00 > r11 && r00 > r22) {
    double s = sqrt(1 + r00 - r11 - r22) * 2;
    w = (m[9] - m[6]) / s, x = s / 4, y = (m[1] + m[4]) / s, z = (m[2] + m[8]) / s;
  } else if (r11 > r22) {
    double s = sqrt(1 + r11 - r00 - r22) * 2;
    w = (m[2] - m[8]) / s, x = (m[1] + m[4]) / s, y = s / 4, z = (m[6] + m[9]) / s;
  } else {
    double s = sqrt(1 + r22 - r00 - r11) * 2;
    w = (m[4] - m[1]) / s, x = (m[2] + m[8]) / s, y = (m[6] + m[9]) / s, z = s / 4;
  }
  double n = sqrt(x * x + y * y + z * z + w * w);
  q[0] = (float)(x / n), q[1] = (float)(y / n), q[2] = (float)(z / n), q[3] = (float)(w / n);
}

int cli_fit_skin(int argc, char **argv) {
  cli_common common = {0};
  static const char *examples[DF_FIT_SKIN_MAX_EXAMPLES];
  const char *out = NULL, *rest_path = NULL, *weights_out = NULL;
  long bones = 0, influences = DF_FIT_SKIN_DEFAULT_INFLUENCES, iterations = DF_FIT_SKIN_DEFAULT_ITERATIONS;
  double fps = 30;
  const cli_opt opts[] = {
      {.name = "--bones", .arg = "B", .kind = CLI_INT, .target = &bones, .lo = 1, .hi = DF_FIT_SKIN_MAX_BONES,
       .help = "bones to fit (required)"},
      {.name = "--max-influences", .arg = "K", .kind = CLI_INT, .target = &influences, .lo = 1, .hi = 8,
       .help = "weights per vertex", .def = CLI_STR(DF_FIT_SKIN_DEFAULT_INFLUENCES)},
      {.name = "--iterations", .arg = "N", .kind = CLI_INT, .target = &iterations, .lo = 1, .hi = 10000,
       .help = "weight / transform alternations at most", .def = CLI_STR(DF_FIT_SKIN_DEFAULT_ITERATIONS)},
      {.name = "--rest", .arg = "MESH", .kind = CLI_TEXT, .target = &rest_path,
       .help = "the rest pose the weights bind to", .def = "the first example"},
      {.name = "--fps", .arg = "F", .kind = CLI_POSITIVE, .target = &fps, .hi = 10000,
       .help = "the animation shows example k at k / F seconds", .def = "30"},
      {.name = "--weights-out", .arg = "FILE", .kind = CLI_TEXT, .target = &weights_out,
       .help = "the weights as text: per vertex, 'bone weight' pairs"},
      {.name = "--out", .arg = "OUT.glb", .kind = CLI_TEXT, .target = &out,
       .help = "the skinned glTF (.glb / .gltf; written through a temporary file)"},
      {0}};
  const cli_spec spec = {
      .name = "fit-skin",
      .synopsis = "EXAMPLE.{obj,ply,off,stl,glb}... --bones B --out OUT.glb [options]",
      .about = "Fits B rigid bones per example and sparse skinning weights (at most K per vertex, >= 0, summing\n"
               "to 1) to example meshes in correspondence: skinning decomposition (Le & Deng 2012, SSDR).\n"
               "Writes a skinned glTF (the rest mesh, B joints, one animation 'fit' whose key k is example k)\n"
               "and prints the error per example (RMS and max distance, and relative to the rest mesh's size).\n",
      .opts = opts,
      .common = CLI_COMMON_ALL,
      .min_args = 1,
      .max_args = DF_FIT_SKIN_MAX_EXAMPLES,
      .args = examples,
      .arg_what = "example"};
  int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  if (!bones || !out) {
    fprintf(stderr, "deform fit-skin: %s is required\n", !bones ? "--bones" : "--out");
    return 2;
  }
  if (!cli_is_gltf(out)) {
    fprintf(stderr, "deform fit-skin: --out %s: the skinned mesh is a .gltf or .glb\n", out);
    return 2;
  }
  if (cli_check_out("deform fit-skin", out, 1)) return 2;
  uint32_t E = 0;
  while (E < DF_FIT_SKIN_MAX_EXAMPLES && examples[E]) ++E;
  df_context *ctx = NULL;
  int rc = cli_context("deform fit-skin", &common, &ctx);
  if (rc) return rc;
  rc = 1;
  df_mesh rest = {0}, m = {0};
  float *ex = NULL, *transforms = NULL, *weights = NULL, *heads = NULL, *rms = NULL, *mx = NULL, *joint_rest = NULL;
  uint16_t *joints = NULL;
  df_skeleton sk = {0};
  df_skinned_animation anim = {0};
  df_status st = cli_read_mesh(ctx, rest_path ? rest_path : examples[0], DF_MESH_TRIANGULATE, &rest);
  if (st) goto done;
  const size_t n = rest.vertex_count;
  const uint32_t B = (uint32_t)bones, K = (uint32_t)influences;
  if (!(ex = malloc(sizeof(float) * 3 * n * E))) goto oom;
  for (uint32_t e = 0; e < E; ++e) {
    if ((st = cli_read_mesh(ctx, examples[e], DF_MESH_TRIANGULATE, &m))) goto done;
    if (m.vertex_count != n) {
      fprintf(stderr, "deform fit-skin: %s has %zu vertices, the rest mesh %zu: examples must correspond vertex by vertex\n",
              examples[e], m.vertex_count, n);
      goto done;
    }
    memcpy(ex + 3 * n * e, m.positions, sizeof(float) * 3 * n);
    df_mesh_free(&m);
  }
  transforms = malloc(sizeof(float) * 12 * B * E), weights = malloc(sizeof(float) * K * n);
  joints = malloc(sizeof(uint16_t) * K * n), heads = malloc(sizeof(float) * 3 * B);
  rms = malloc(sizeof(float) * E), mx = malloc(sizeof(float) * E);
  if (!transforms || !weights || !joints || !heads || !rms || !mx) goto oom;
  df_fit_skin_desc d = {.vertex_count = n, .example_count = E, .rest = rest.positions, .examples = ex,
                        .bones = B, .influences = K, .iterations = (uint32_t)iterations};
  df_fit_skin_output o = {transforms, joints, weights, heads, rms, mx};
  df_fit_skin_report r;
  if ((st = df_fit_skin(ctx, &d, &o, &r))) goto done;
  /* The skeleton: B root joints at the bones' rest centroids, unrotated;
   * example k's key puts bone b where T_kb takes it: R, R head + t. */
  sk.joint_count = B;
  sk.names = calloc(B, sizeof *sk.names), sk.parents = malloc(sizeof(int32_t) * B), sk.heads = malloc(sizeof(float) * 3 * B);
  joint_rest = malloc(sizeof(float) * 10 * B);
  anim.name = strdup("fit"), anim.key_count = E;
  anim.times = malloc(sizeof(float) * E), anim.poses = malloc(sizeof(float) * 10 * B * E);
  if (!sk.names || !sk.parents || !sk.heads || !joint_rest || !anim.name || !anim.times || !anim.poses) goto oom;
  for (uint32_t b = 0; b < B; ++b) {
    char name[32];
    snprintf(name, sizeof name, "bone_%03u", b);
    if (!(sk.names[b] = strdup(name))) goto oom;
    sk.parents[b] = -1;
    memcpy(sk.heads + 3 * b, heads + 3 * b, 12);
    float *j = joint_rest + 10 * b;
    memcpy(j, heads + 3 * b, 12);
    j[3] = j[4] = j[5] = 0, j[6] = 1, j[7] = j[8] = j[9] = 1;
  }
  for (uint32_t e = 0; e < E; ++e) {
    anim.times[e] = (float)(e / fps);
    for (uint32_t b = 0; b < B; ++b) {
      const float *t = transforms + 12 * ((size_t)e * B + b), *h = heads + 3 * b;
      float *p = anim.poses + 10 * ((size_t)e * B + b);
      for (int i = 0; i < 3; ++i) p[i] = t[4 * i] * h[0] + t[4 * i + 1] * h[1] + t[4 * i + 2] * h[2] + t[4 * i + 3];
      quat_of(t, p + 3);
      p[7] = p[8] = p[9] = 1;
    }
  }
  const df_skinned_mesh sm = {"fit", n, rest.face_count, rest.positions, rest.normals, rest.face_indices, K, joints,
                              weights, DF_QUANTISE_NONE, &sk, joint_rest, 1, &anim};
  /* The weights file is made first and put in place only with the glTF:
   * both outputs or neither. */
  df_output wo;
  FILE *f = weights_out ? cli_output_open("deform fit-skin", weights_out, &wo) : NULL;
  if (weights_out && !f) goto done;
  if (f) {
    fprintf(f, "# %zu vertices x %u (bone weight) pairs, by weight descending\n", n, K);
    for (size_t i = 0; i < n; ++i)
      for (uint32_t q = 0; q < K; ++q) fprintf(f, "%u %.9g%c", joints[i * K + q], weights[i * K + q], q + 1 < K ? ' ' : '\n');
  }
  if ((st = df_skinned_mesh_write_gltf(ctx, out, &sm))) {
    if (f) df_output_abort(&wo);
    goto done;
  }
  if (f && cli_output_commit("deform fit-skin", &wo)) goto done;
  if (!common.quiet) {
    printf("deform fit-skin: %zu vertices, %u examples, %u bones (%u unused), %u per vertex, %u iterations, %.0f ms "
           "(weight steps on the %s)\n",
           n, E, B, r.empty_bones, K, r.iterations, r.ms, r.on_device ? "device" : "host");
    for (uint32_t e = 0; e < E; ++e)
      printf("  example %u %s: rms %.3g, max %.3g\n", e, examples[e], rms[e], mx[e]);
    printf("deform fit-skin: %s: rms %.3g (%.2e of the rest mesh's diagonal %.3g), max %.3g; clustered start %.3g\n", out,
           r.rms, r.rms / r.extent, r.extent, r.max, r.initial_rms);
  }
  rc = 0;
  goto done;
oom:
  st = DF_ERR_OUT_OF_MEMORY;
  fprintf(stderr, "deform fit-skin: out of memory\n");
done:
  if (st && st != DF_ERR_OUT_OF_MEMORY) {
    fprintf(stderr, "deform fit-skin: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
  }
  free(ex), free(transforms), free(weights), free(joints), free(heads), free(rms), free(mx), free(joint_rest);
  free(anim.name), free(anim.times), free(anim.poses);
  df_skeleton_free(&sk);
  df_mesh_free(&rest);
  df_mesh_free(&m);
  df_context_destroy(ctx);
  return rc;
}
