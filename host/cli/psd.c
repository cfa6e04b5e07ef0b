/* deform psd: pose-space deformation of a skinned glTF draw, correctives
 * taken from its morph targets, example poses from a text file. */
#include "cli.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_DRIVERS 16
#define MAX_EXAMPLES 32

typedef struct examples {
  uint32_t D, K;
  uint32_t drivers[MAX_DRIVERS]; /* nodes */
  int32_t target[MAX_EXAMPLES];  /* -1: none */
  float rot[MAX_EXAMPLES][MAX_DRIVERS][4];
} examples;

static int parse_quat(const char *s, float q[4]) {
  size_t n;
  if (cli_parse_floats(s, q, 4, &n) || n != 4) return -1;
  double l = sqrt((double)q[0] * q[0] + (double)q[1] * q[1] + (double)q[2] * q[2] + (double)q[3] * q[3]);
  return l > 1e-6 ? 0 : -1;
}

static int read_examples(const char *path, df_gltf *gl, const df_gltf_draw *dr, examples *ex) {
  FILE *f = fopen(path, "r");
  if (!f) {
    fprintf(stderr, "deform psd: %s: cannot open\n", path);
    return -1;
  }
  memset(ex, 0, sizeof *ex);
  char buf[4096];
  size_t line = 0;
  int rc = 0;
  while (!rc && fgets(buf, sizeof buf, f)) {
    ++line;
    char *h = strchr(buf, '#');
    if (h) *h = '\0';
    char *save, *tok = strtok_r(buf, " \t\r\n", &save);
    if (!tok) continue;
    if (!strcmp(tok, "drivers")) {
      if (ex->D) {
        fprintf(stderr, "deform psd: %s:%zu: a second 'drivers' line\n", path, line);
        rc = -1;
      }
      while (!rc && (tok = strtok_r(NULL, " \t\r\n", &save))) {
        uint32_t node;
        if (ex->D == MAX_DRIVERS) {
          fprintf(stderr, "deform psd: %s:%zu: more than %d drivers\n", path, line, MAX_DRIVERS);
          rc = -1;
        } else if (df_gltf_find_node(gl, tok, &node)) {
          fprintf(stderr, "deform psd: %s:%zu: driver '%s': no such node\n", path, line, tok);
          rc = -1;
        } else
          ex->drivers[ex->D++] = node;
      }
      if (!rc && ex->D == 0) fprintf(stderr, "deform psd: %s:%zu: 'drivers' names no node\n", path, line), rc = -1;
    } else if (!strcmp(tok, "example")) {
      if (!ex->D) {
        fprintf(stderr, "deform psd: %s:%zu: 'example' before the 'drivers' line\n", path, line);
        rc = -1;
        break;
      }
      if (ex->K == MAX_EXAMPLES) {
        fprintf(stderr, "deform psd: %s:%zu: more than %d examples\n", path, line, MAX_EXAMPLES);
        rc = -1;
        break;
      }
      const uint32_t k = ex->K++;
      for (uint32_t i = 0; i < ex->D; ++i)
        ex->rot[k][i][0] = ex->rot[k][i][1] = ex->rot[k][i][2] = 0, ex->rot[k][i][3] = 1;
      tok = strtok_r(NULL, " \t\r\n", &save);
      if (!tok) {
        fprintf(stderr, "deform psd: %s:%zu: 'example' needs a target\n", path, line);
        rc = -1;
        break;
      }
      ex->target[k] = -1;
      if (strcmp(tok, "-")) {
        for (uint32_t t = 0; t < dr->morph_targets && ex->target[k] < 0; ++t)
          if (!strcmp(df_gltf_target_name(gl, dr->mesh, t), tok)) ex->target[k] = (int32_t)t;
        char *end;
        long v = strtol(tok, &end, 10);
        if (ex->target[k] < 0 && !*end && v >= 0 && v < (long)dr->morph_targets) ex->target[k] = (int32_t)v;
        if (ex->target[k] < 0) {
          fprintf(stderr, "deform psd: %s:%zu: target '%s': no morph target of that name or index (%u targets)\n", path,
                  line, tok, dr->morph_targets);
          rc = -1;
          break;
        }
      }
      while (!rc && (tok = strtok_r(NULL, " \t\r\n", &save))) {
        char *eq = strrchr(tok, '=');
        uint32_t node, i = 0;
        if (eq) *eq = '\0';
        if (!eq || df_gltf_find_node(gl, tok, &node)) {
          fprintf(stderr, "deform psd: %s:%zu: '%s': expected NODE=QX,QY,QZ,QW with a node\n", path, line, tok);
          rc = -1;
          break;
        }
        while (i < ex->D && ex->drivers[i] != node) ++i;
        if (i == ex->D) {
          fprintf(stderr, "deform psd: %s:%zu: node '%s' is not a driver\n", path, line, tok);
          rc = -1;
        } else if (parse_quat(eq + 1, ex->rot[k][i])) {
          fprintf(stderr, "deform psd: %s:%zu: '%s': expected a non-zero quaternion x,y,z,w\n", path, line, eq + 1);
          rc = -1;
        }
      }
    } else {
      fprintf(stderr, "deform psd: %s:%zu: unknown keyword '%s' (expected drivers or example)\n", path, line, tok);
      rc = -1;
    }
  }
  fclose(f);
  if (!rc && ex->K == 0) fprintf(stderr, "deform psd: %s: no examples\n", path), rc = -1;
  return rc;
}

int cli_psd(int argc, char **argv) {
  cli_common common = {0};
  const char *exfile = NULL, *out = NULL, *anim = NULL, *wout = NULL, *args[1];
  const char *joint_items[64];
  cli_list joint_list = {joint_items, 0, 64};
  int per_vertex = 0;
  long draw = 0;
  double time = 0;
  const cli_opt opts[] = {
      {.name = "--examples",
       .arg = "FILE",
       .kind = CLI_TEXT,
       .target = &exfile,
       .help = "the drivers and example poses (below, docs/cli.md)"},
      {.name = "--draw",
       .arg = "N",
       .kind = CLI_INT,
       .target = &draw,
       .help = "the skinned draw",
       .def = "0",
       .lo = 0,
       .hi = 1L << 30},
      {.name = "--per-vertex",
       .kind = CLI_FLAG,
       .target = &per_vertex,
       .help = "weighted per-vertex PSD instead of one weight per example"},
      {.name = "--anim",
       .arg = "N|NAME",
       .kind = CLI_TEXT,
       .target = &anim,
       .help = "evaluate at an animation's pose",
       .def = "the file's rest pose"},
      {.name = "--time", .arg = "T", .kind = CLI_REAL, .target = &time, .help = "seconds into --anim", .def = "0"},
      {.name = "--joint",
       .arg = "NODE=QX,QY,QZ,QW",
       .kind = CLI_LIST,
       .target = &joint_list,
       .help = "set a node's local rotation after that (repeatable)"},
      {.name = "--weights-out",
       .arg = "FILE",
       .kind = CLI_TEXT,
       .target = &wout,
       .help = "the example weights (per-shape), one per line"},
      {.name = "--out", .arg = "MESH", .kind = CLI_TEXT, .target = &out, .help = "OBJ / PLY / OFF / STL, world space"},
      {0}};
  const cli_spec spec = {
      .name = "psd",
      .synopsis = "RIG.{gltf,glb} --examples FILE --out MESH [options]",
      .about =
          "Pose-space deformation: x' = SKIN(x + sum_k w_k(theta) delta_k), the correctives delta_k\n"
          "being morph targets of the draw and the example poses theta_k given in the examples file.\n",
      .opts = opts,
      .common = CLI_COMMON_ALL,
      .max_args = 1,
      .args = args,
      .arg_what = "file",
      .footer =
          "Examples file:\n"
          "    drivers NODE [NODE...]               the joints whose local rotations span pose space\n"
          "    example TARGET NODE=QX,QY,QZ,QW...   TARGET: a morph target name or index, or - (none);\n"
          "                                         drivers not named keep the identity\n"};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  const char *in = args[0];
  const char **joints = joint_items;
  const int nj = (int)joint_list.count;
  if (!in || !exfile || !out) {
    cli_help(stderr, &spec);
    return 2;
  }
  if (cli_check_out("deform psd", out, 0)) return 2;
  df_context *ctx = NULL;
  df_gltf *gl = NULL;
  df_psd *psd = NULL;
  float *corr = NULL, *mats = NULL, *pos = NULL, w[MAX_EXAMPLES];
  uint32_t *offsets = NULL;
  int rc = 1;
  df_gltf_draw dr;
  df_gltf_skin_data sk;
  const float *rest;
  examples ex;
  if ((rc = cli_context("deform psd", &common, &ctx))) goto done;
  rc = 1;
  df_status st = cli_read_gltf(ctx, in, &gl);
  if (!st) st = df_gltf_get_draw(gl, (size_t)draw, &dr);
  if (!st) st = df_gltf_draw_skin(gl, (size_t)draw, &sk, NULL);
  if (!st) st = df_gltf_draw_rest(gl, (size_t)draw, &rest, NULL);
  if (st) {
    fprintf(stderr, "deform psd: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  if (read_examples(exfile, gl, &dr, &ex)) goto done;
  /* drivers as joints of the draw's skin */
  uint32_t djoint[MAX_DRIVERS];
  for (uint32_t i = 0; i < ex.D; ++i) {
    uint32_t j = 0;
    while (j < sk.joint_count && sk.joint_nodes[j] != ex.drivers[i]) ++j;
    if (j == sk.joint_count) {
      fprintf(stderr, "deform psd: driver node %u is not a joint of draw %ld's skin\n", ex.drivers[i], draw);
      goto done;
    }
    djoint[i] = j;
  }
  const size_t n = dr.vertex_count;
  corr = calloc(3 * n * ex.K, sizeof(float));
  mats = malloc(sizeof(float) * 12 * sk.joint_count), pos = malloc(sizeof(float) * 3 * n);
  if (!corr || !mats || !pos) goto done;
  for (uint32_t k = 0; k < ex.K; ++k) {
    const float *dp = NULL;
    if (ex.target[k] >= 0) df_gltf_draw_target(gl, (size_t)draw, (uint32_t)ex.target[k], &dp, NULL);
    if (dp) memcpy(corr + 3 * n * k, dp, sizeof(float) * 3 * n);
  }
  float rots[MAX_EXAMPLES * MAX_DRIVERS * 4];
  for (uint32_t k = 0; k < ex.K; ++k) memcpy(rots + 4 * ex.D * k, ex.rot[k], sizeof(float) * 4 * ex.D);
  df_psd_desc d = {0};
  d.skin.vertex_count = n, d.skin.influences = sk.influences, d.skin.joint_count = sk.joint_count;
  d.skin.positions = (df_view){rest, 12 * n, 0};
  d.skin.joints = (df_view){sk.joints, 2 * n * sk.influences, 0};
  d.skin.weights = (df_view){sk.weights, 4 * n * sk.influences, 0};
  d.driver_count = ex.D, d.drivers = djoint, d.example_count = ex.K, d.example_rotations = rots, d.correctives = corr;
  d.kernel = DF_RBF_GAUSSIAN, d.mode = per_vertex ? DF_PSD_PER_VERTEX : DF_PSD_PER_SHAPE;
  if ((st = df_psd_create(ctx, &d, &psd))) {
    fprintf(stderr, "deform psd: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  /* the evaluation pose */
  if (anim) {
    uint32_t a;
    if ((st = df_gltf_find_animation(gl, anim, &a))) { /* --anim names what the file lacks: usage */
      fprintf(stderr, "deform psd: --anim '%s': %s\n", anim, df_last_error(ctx));
      rc = 2;
      goto done;
    }
    if ((st = df_gltf_animate(gl, a, time))) {
      fprintf(stderr, "deform psd: %s: %s\n", df_status_string(st), df_last_error(ctx));
      goto done;
    }
  }
  for (int i = 0; i < nj; ++i) {
    char name[256];
    const char *eq = strrchr(joints[i], '=');
    uint32_t node;
    float q[4];
    if (!eq || (size_t)(eq - joints[i]) >= sizeof name) {
      fprintf(stderr, "deform psd: --joint '%s': expected NODE=QX,QY,QZ,QW\n", joints[i]);
      rc = 2;
      goto done;
    }
    memcpy(name, joints[i], (size_t)(eq - joints[i]));
    name[eq - joints[i]] = '\0';
    if (df_gltf_find_node(gl, name, &node) || parse_quat(eq + 1, q)) {
      fprintf(stderr, "deform psd: --joint '%s': %s\n", joints[i],
              df_last_error(ctx)[0] ? df_last_error(ctx) : "expected a non-zero quaternion");
      rc = 2;
      goto done;
    }
    /* the rotation only: rebuilding the scale from column norms dropped a mirror's sign */
    if ((st = df_gltf_set_node_rotation(gl, node, q))) {
      fprintf(stderr, "deform psd: --joint '%s': %s\n", joints[i], df_last_error(ctx));
      rc = cli_exit_code(st);
      goto done;
    }
  }
  float drot[MAX_DRIVERS * 4];
  for (uint32_t i = 0; i < ex.D; ++i) df_gltf_node_rotation(gl, ex.drivers[i], drot + 4 * i);
  df_gltf_draw_skin(gl, (size_t)draw, &sk, mats);
  if ((st = df_psd_run(
           psd, &(df_psd_input){DF_VIEW(drot, sizeof drot / sizeof *drot), DF_VIEW(mats, 12 * (size_t)sk.joint_count)},
           &(df_psd_output){DF_VIEW_MUT(pos, 3 * n), {0}, DF_VIEW_MUT(w, sizeof w / sizeof *w)}))) {
    fprintf(stderr, "deform psd: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  if (!(offsets = malloc(sizeof(uint32_t) * (dr.triangle_count + 1)))) goto done;
  for (size_t f = 0; f <= dr.triangle_count; ++f) offsets[f] = (uint32_t)(3 * f);
  if (wout) { /* the weights first; removed again if the mesh cannot be written */
    df_output tmp;
    FILE *f = cli_output_open("deform psd", wout, &tmp);
    if (!f) goto done;
    for (uint32_t k = 0; k < ex.K; ++k) fprintf(f, "%.7g\n", w[k]);
    if (cli_output_commit("deform psd", &tmp)) goto done;
  }
  df_mesh m = {n, dr.triangle_count, pos, NULL, offsets, (uint32_t *)dr.triangles};
  if ((st = df_mesh_write(ctx, out, &m, 0))) {
    fprintf(stderr, "deform psd: %s: %s\n", df_status_string(st), df_last_error(ctx));
    if (wout) remove(wout);
    goto done;
  }
  if (!common.quiet) {
    fprintf(stderr, "deform psd: %u examples over %u drivers (%s) -> %s;", ex.K, ex.D,
            per_vertex ? "per vertex" : "per shape", out);
    if (!per_vertex)
      for (uint32_t k = 0; k < ex.K; ++k) fprintf(stderr, " %.3g", w[k]);
    fprintf(stderr, "\n");
  }
  rc = 0;
done:
  df_psd_destroy(psd);
  df_gltf_destroy(gl);
  df_context_destroy(ctx);
  free(corr), free(mats), free(pos), free(offsets);
  return rc;
}
