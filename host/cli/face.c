/* deform face-fit: fit a facial rig's identity and expression weights to
 * tracked points; or write the synthetic rig. */
#include "cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static void face_usage(FILE *f) {
  fprintf(f,
          "usage: deform face-fit --rig RIG.glb [--draw N] --target Y [--landmarks FILE] [--identity-reg A]\n"
          "                       [--expression-reg G] [--identity-bound B] --out WEIGHTS.txt [--mesh-out MESH]\n"
          "       deform face-fit --write-synthetic RIG.glb [--resolution R] [--identities K]\n"
          "Fits min |X(beta, theta) - Y|^2 + A|beta|^2 + G|theta|^2 with 0 <= theta <= 1, |beta| <= B.\n"
          "  --rig          a glTF whose draw N (default 0) has morph targets: targets named identity*, id_*\n"
          "                 or id:* are identity channels, the others expressions (ARKit names matched)\n"
          "  --target Y     a mesh (OBJ/PLY/OFF/STL) in correspondence with the rig, or a text file of\n"
          "                 'x y z' lines: one per vertex, or one per landmark with --landmarks\n"
          "  --landmarks F  vertex indices, one per line ('#' comments): fit those points only\n"
          "  --out FILE     'name weight' lines, identity first (written through a temporary file)\n"
          "  --mesh-out M   the fitted face as a mesh\n"
          "  --write-synthetic  write a synthetic rig (R x R grid, K identity fields, 52 ARKit expressions)\n");
}

static int parse_nonneg(const char *opt, const char *s, double *v) {
  char *end;
  *v = strtod(s, &end);
  if (end == s || *end || !isfinite(*v) || *v < 0) {
    fprintf(stderr, "deform face-fit: %s '%s': expected a finite number >= 0\n", opt, s);
    return -1;
  }
  return 0;
}

/* Points from a mesh file or a text table of 3 columns. */
/* The target's points; *is_mesh says whether they are a mesh's vertices
 * (always indexed by vertex) or a bare point file. */
static int read_points(df_context *ctx, const char *path, size_t *count, float **out, int *is_mesh) {
  const char *dot = strrchr(path, '.');
  *is_mesh = dot && (!strcasecmp(dot, ".obj") || !strcasecmp(dot, ".ply") || !strcasecmp(dot, ".off") || !strcasecmp(dot, ".stl"));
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
  df_face_fit_options o = {0};
  for (int i = 1; i < argc; ++i) {
    int r = cli_parse_common(argc, argv, &i, &common);
    if (r < 0) return 2;
    if (r > 0) continue;
    const char *a = argv[i];
    int more = i + 1 < argc;
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      face_usage(stdout);
      return 0;
    } else if (!strcmp(a, "--rig") && more) rig = argv[++i];
    else if (!strcmp(a, "--target") && more) target = argv[++i];
    else if (!strcmp(a, "--landmarks") && more) lmfile = argv[++i];
    else if (!strcmp(a, "--out") && more) out = argv[++i];
    else if (!strcmp(a, "--mesh-out") && more) mesh_out = argv[++i];
    else if (!strcmp(a, "--write-synthetic") && more) synth = argv[++i];
    else if (!strcmp(a, "--draw") && more) {
      if (cli_parse_long("deform face-fit", a, argv[++i], 0, 1L << 30, &draw)) return 2;
    } else if (!strcmp(a, "--resolution") && more) {
      if (cli_parse_long("deform face-fit", a, argv[++i], 4, 1024, &res)) return 2;
    } else if (!strcmp(a, "--identities") && more) {
      if (cli_parse_long("deform face-fit", a, argv[++i], 0, 64, &ids)) return 2;
    } else if (!strcmp(a, "--identity-reg") && more) {
      if (parse_nonneg(a, argv[++i], &o.identity_regularization)) return 2;
    } else if (!strcmp(a, "--expression-reg") && more) {
      if (parse_nonneg(a, argv[++i], &o.expression_regularization)) return 2;
    } else if (!strcmp(a, "--identity-bound") && more) {
      if (parse_nonneg(a, argv[++i], &o.identity_bound)) return 2;
      if (o.identity_bound == 0) o.flags |= DF_FACE_FIT_HOLD_IDENTITY; /* 0 in the struct means the default */
    } else {
      fprintf(stderr, "deform face-fit: unknown option or missing value '%s'\n", a);
      face_usage(stderr);
      return 2;
    }
  }
  if (!synth && (!rig || !target || !out)) {
    face_usage(stderr);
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
    fprintf(stderr, "deform face-fit: %s has %zu points, the rig %zu vertices (give --landmarks for a subset)\n", target,
            ny, in.vertex_count);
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
    if (in.expression_names[j][0]) fprintf(f, "%s %.7g\n", in.expression_names[j], theta[j]);
    else fprintf(f, "expression_%02u %.7g\n", j, theta[j]);
  }
  if (cli_output_commit("deform face-fit", &tmp)) goto done;
  if (mesh_out) {
    df_gltf_draw dr;
    df_gltf_get_draw(gl, (size_t)draw, &dr);
    if (!(fit = malloc(sizeof(float) * 3 * in.vertex_count))) goto done;
    uint32_t *offsets = malloc(sizeof(uint32_t) * (dr.triangle_count + 1));
    if (!offsets) goto done;
    for (size_t t = 0; t <= dr.triangle_count; ++t) offsets[t] = (uint32_t)(3 * t);
    st = df_face_run(face, beta, theta, fit);
    df_mesh m = {in.vertex_count, dr.triangle_count, fit, NULL, offsets, (uint32_t *)dr.triangles};
    if (!st) st = df_mesh_write(ctx, mesh_out, &m, 0);
    free(offsets);
    if (st) {
      fprintf(stderr, "deform face-fit: %s: %s\n", df_status_string(st), df_last_error(ctx));
      goto done;
    }
  }
  if (!common.quiet) {
    fprintf(stderr, "deform face-fit: %u identity + %u expression weights, rms %.3g at %zu points, %u iterations%s, %.1f ms\n",
            in.identity_count, in.expression_count, rep.rms, o.landmarks ? o.landmark_count : in.vertex_count,
            rep.iterations, rep.converged ? "" : " (not converged)", rep.ms);
    if (in.unknown_names)
      fprintf(stderr, "deform face-fit: note: %u expression names are not ARKit names (first: '%s'); kept as they are\n",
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
