/* deform face-fit: fit a facial rig's identity and expression weights to
 * tracked points; or write the synthetic rig. */
#include "cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Points from a mesh file or a text table of 3 columns. */
/* The target's points; *is_mesh says whether they are a mesh's vertices
 * (always indexed by vertex) or a bare point file. */
static int read_points(df_context *ctx, const char *path, size_t *count, float **out, int *is_mesh) {
  const char *dot = strrchr(path, '.');
  *is_mesh = dot && (!strcasecmp(dot, ".obj") || !strcasecmp(dot, ".ply") || !strcasecmp(dot, ".off") ||
                     !strcasecmp(dot, ".stl"));
  if (*is_mesh) {
    df_mesh m;
    df_status st = df_mesh_read(ctx, path, 0, &m, NULL);
    if (st) {
      fprintf(stderr, "deform face-fit: %s: %s\n", df_status_string(st), df_last_error(ctx));
      return -1;
    }
    *count = m.vertex_count, *out = m.positions;
    m.positions = NULL;
    df_mesh_free(&m);
    return 0;
  }
  size_t rows, cols;
  if (cli_read_table("deform face-fit", path, &rows, &cols, out)) return -1;
  if (cols != 3) {
    fprintf(stderr, "deform face-fit: %s: %zu numbers per line; expected 'x y z'\n", path, cols);
    free(*out);
    return -1;
  }
  *count = rows;
  return 0;
}

static int write_synthetic(df_context *ctx, const char *path, long res, long ids) {
  df_face *f;
  df_morph_mesh mm;
  df_status st = df_face_synthetic(ctx, &(df_face_synthetic_options){(uint32_t)res, (uint32_t)ids}, &f, &mm);
  if (!st) {
    st = df_morph_mesh_write_gltf(ctx, path, &mm);
    df_morph_mesh_free(&mm);
    df_face_destroy(f);
  }
  if (st) {
    fprintf(stderr, "deform face-fit: %s: %s\n", df_status_string(st), df_last_error(ctx));
    return cli_exit_code(st);
  }
  return 0;
}

int cli_face_fit(int argc, char **argv) {
  cli_common common = {0};
  const char *rig = NULL, *target = NULL, *lmfile = NULL, *out = NULL, *mesh_out = NULL, *synth = NULL;
  long draw = 0, res = 48, ids = 10;
  double bound = -1; /* unset */
  df_face_fit_options o = {0};
  const cli_opt opts[] = {
      {.name = "--rig",
       .arg = "RIG.glb",
       .kind = CLI_TEXT,
       .target = &rig,
       .help = "a glTF whose draw has morph targets: targets named identity*, id_* or\n"
               "id:* are identity channels, the others expressions (ARKit names matched)"},
      {.name = "--draw",
       .arg = "N",
       .kind = CLI_INT,
       .target = &draw,
       .help = "the rig's draw",
       .def = "0",
       .lo = 0,
       .hi = 1L << 30},
      {.name = "--target",
       .arg = "Y",
       .kind = CLI_TEXT,
       .target = &target,
       .help = "a mesh (OBJ/PLY/OFF/STL) in correspondence with the rig, or a text file of\n"
               "'x y z' lines: one per vertex, or one per landmark with --landmarks"},
      {.name = "--landmarks",
       .arg = "FILE",
       .kind = CLI_TEXT,
       .target = &lmfile,
       .help = "vertex indices, one per line ('#' comments): fit those points only",
       .def = "every vertex"},
      {.name = "--identity-reg",
       .arg = "A",
       .kind = CLI_REAL,
       .target = &o.identity_regularization,
       .help = "A of A|beta|^2",
       .def = "0",
       .lo = 0,
       .hi = INFINITY},
      {.name = "--expression-reg",
       .arg = "G",
       .kind = CLI_REAL,
       .target = &o.expression_regularization,
       .help = "G of G|theta|^2",
       .def = "0",
       .lo = 0,
       .hi = INFINITY},
      {.name = "--identity-bound",
       .arg = "B",
       .kind = CLI_REAL,
       .target = &bound,
       .help = "|beta_i| <= B; 0 holds the identity at 0",
       .def = CLI_STR(DF_FACE_DEFAULT_IDENTITY_BOUND),
       .lo = 0,
       .hi = INFINITY},
      {.name = "--out",
       .arg = "FILE",
       .kind = CLI_TEXT,
       .target = &out,
       .help = "'name weight' lines, identity first (written through a temporary file)"},
      {.name = "--mesh-out", .arg = "MESH", .kind = CLI_TEXT, .target = &mesh_out, .help = "the fitted face as a mesh"},
      {.name = "--write-synthetic",
       .arg = "RIG.glb",
       .kind = CLI_TEXT,
       .target = &synth,
       .help = "write a synthetic rig instead (R x R grid, K identity fields, 52 ARKit\nexpressions)"},
      {.name = "--resolution",
       .arg = "R",
       .kind = CLI_INT,
       .target = &res,
       .help = "--write-synthetic's grid side",
       .def = "48",
       .lo = 4,
       .hi = 1024},
      {.name = "--identities",
       .arg = "K",
       .kind = CLI_INT,
       .target = &ids,
       .help = "--write-synthetic's identity fields",
       .def = "10",
       .lo = 0,
       .hi = 64},
      {0}};
  const cli_spec spec = {
      .name = "face-fit",
      .synopsis =
          "--rig RIG.glb --target Y --out WEIGHTS.txt [options]\n"
          "       deform face-fit --write-synthetic RIG.glb [--resolution R] [--identities K]",
      .about = "Fits min |X(beta, theta) - Y|^2 + A|beta|^2 + G|theta|^2 with 0 <= theta <= 1, |beta| <= B.\n",
      .opts = opts,
      .common = CLI_COMMON_ALL};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  if (bound == 0)
    o.flags |= DF_FACE_FIT_HOLD_IDENTITY; /* 0 in the struct means the default */
  else if (bound > 0)
    o.identity_bound = bound;
  if (!synth && (!rig || !target || !out)) {
    cli_help(stderr, &spec);
    return 2;
  }
  df_context *ctx = NULL;
  int crc = cli_context("deform face-fit", &common, &ctx);
  if (crc) return crc;
  df_status st = DF_OK;
  if (synth) {
    int rc = write_synthetic(ctx, synth, res, ids);
    df_context_destroy(ctx);
    return rc;
  }
  int rc = 1;
  df_gltf *gl = NULL;
  df_face *face = NULL;
  float *y = NULL, *lmf = NULL, *sel = NULL, *beta = NULL, *theta = NULL, *fit = NULL;
  uint32_t *lm = NULL;
  size_t ny = 0;
  if ((st = cli_read_gltf(ctx, rig, &gl)) || (st = df_face_from_gltf(ctx, gl, (size_t)draw, &face))) {
    fprintf(stderr, "deform face-fit: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  df_face_info in;
  df_face_get_info(face, &in);
  int target_is_mesh;
  if (read_points(ctx, target, &ny, &y, &target_is_mesh)) goto done;
  const float *tp = y;
  if (lmfile) {
    size_t rows, cols;
    if (cli_read_table("deform face-fit", lmfile, &rows, &cols, &lmf)) goto done;
    size_t L = rows * cols;
    lm = malloc(sizeof(uint32_t) * L);
    if (!lm) goto done;
    for (size_t l = 0; l < L; ++l) {
      if (lmf[l] < 0 || lmf[l] != floorf(lmf[l]) || lmf[l] >= (float)in.vertex_count) {
        fprintf(stderr, "deform face-fit: %s: entry %zu (%g) is not a vertex index below %zu\n", lmfile, l, lmf[l],
                in.vertex_count);
        goto done;
      }
      lm[l] = (uint32_t)lmf[l];
    }
    o.landmarks = lm, o.landmark_count = L;
    /* A mesh target is indexed by vertex, never ambiguous: take the
       landmarks' vertices from it. A bare point file is read as one point
       per landmark, in the landmarks' order, when it has exactly as many
       rows as landmarks; else, with one row per rig vertex, as indexed by
       vertex (docs/cli.md). */
    if (target_is_mesh && ny != in.vertex_count) {
      fprintf(stderr, "deform face-fit: %s has %zu vertices, the rig %zu: a mesh target must match the rig\n", target,
              ny, in.vertex_count);
      goto done;
    }
    if (target_is_mesh || (ny == in.vertex_count && ny != L)) {
      if (!(sel = malloc(sizeof(float) * 3 * L))) goto done;
      for (size_t l = 0; l < L; ++l) memcpy(sel + 3 * l, y + 3 * (size_t)lm[l], 12);
      tp = sel;
    } else if (ny != L) {
      fprintf(stderr, "deform face-fit: %s has %zu points; expected %zu (one per landmark) or %zu (one per vertex)\n",
              target, ny, L, in.vertex_count);
      goto done;
    }
  } else if (ny != in.vertex_count) {
    fprintf(stderr, "deform face-fit: %s has %zu points, the rig %zu vertices (give --landmarks for a subset)\n",
            target, ny, in.vertex_count);
    goto done;
  }
  beta = calloc(in.identity_count + 1, sizeof(float)), theta = calloc(in.expression_count + 1, sizeof(float));
  if (!beta || !theta) goto done;
  df_face_fit_report rep;
  if ((st = df_face_fit(face, tp, &o, beta, theta, &rep))) {
    fprintf(stderr, "deform face-fit: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  df_output tmp;
  FILE *f = cli_output_open("deform face-fit", out, &tmp);
  if (!f) goto done;
  fprintf(f, "# deform face-fit: %u identity, %u expression weights; rms %.6g at %zu points\n", in.identity_count,
          in.expression_count, rep.rms, o.landmarks ? o.landmark_count : in.vertex_count);
  for (uint32_t i = 0; i < in.identity_count; ++i) fprintf(f, "identity_%02u %.7g\n", i, beta[i]);
  for (uint32_t j = 0; j < in.expression_count; ++j) {
    if (in.expression_names[j][0])
      fprintf(f, "%s %.7g\n", in.expression_names[j], theta[j]);
    else
      fprintf(f, "expression_%02u %.7g\n", j, theta[j]);
  }
  if (cli_output_commit("deform face-fit", &tmp)) goto done;
  if (mesh_out) {
    df_gltf_draw dr;
    df_gltf_get_draw(gl, (size_t)draw, &dr);
    if (!(fit = malloc(sizeof(float) * 3 * in.vertex_count))) goto done;
    uint32_t *offsets = malloc(sizeof(uint32_t) * (dr.triangle_count + 1));
    if (!offsets) goto done;
    for (size_t t = 0; t <= dr.triangle_count; ++t) offsets[t] = (uint32_t)(3 * t);
    st = df_face_run(face, &(df_face_input){DF_VIEW(beta, in.identity_count), DF_VIEW(theta, in.expression_count)},
                     &(df_face_output){DF_VIEW_MUT(fit, 3 * in.vertex_count)});
    df_mesh m = {in.vertex_count, dr.triangle_count, fit, NULL, offsets, (uint32_t *)dr.triangles};
    if (!st) st = df_mesh_write(ctx, mesh_out, &m, 0);
    free(offsets);
    if (st) {
      fprintf(stderr, "deform face-fit: %s: %s\n", df_status_string(st), df_last_error(ctx));
      goto done;
    }
  }
  if (!common.quiet) {
    fprintf(stderr,
            "deform face-fit: %u identity + %u expression weights, rms %.3g at %zu points, %u iterations%s, %.1f ms\n",
            in.identity_count, in.expression_count, rep.rms, o.landmarks ? o.landmark_count : in.vertex_count,
            rep.iterations, rep.converged ? "" : " (not converged)", rep.ms);
    if (in.unknown_names)
      fprintf(stderr,
              "deform face-fit: note: %u expression names are not ARKit names (first: '%s'); kept as they are\n",
              in.unknown_names, in.expression_names[in.first_unknown]);
  }
  rc = 0;
done:
  free(y), free(lmf), free(sel), free(beta), free(theta), free(fit), free(lm);
  df_face_destroy(face);
  df_gltf_destroy(gl);
  df_context_destroy(ctx);
  return rc;
}
