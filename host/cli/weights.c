/* deform weights: skinning weights for a bare mesh from a skeleton or
 * point handles, written as a skinned glTF and / or a dense table. */
#include "cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static const char *const methods[] = {"nearest",     "idw", "harmonic", "biharmonic",
                                      "triharmonic", "bbw", "geodesic", NULL};

/* The dense weights as text: one line per vertex, one column per handle. */
static int write_table(const char *path, const float *w, size_t n, uint32_t H, const df_skeleton *sk, int method) {
  df_output o;
  FILE *f = cli_output_open("deform weights", path, &o);
  if (!f) return -1;
  fprintf(f, "# %s weights: %zu vertices x %u handles\n# columns:", methods[method], n, H);
  for (uint32_t h = 0; h < H; ++h) fprintf(f, " %s", sk->names[h]);
  fprintf(f, "\n");
  for (size_t v = 0; v < n; ++v)
    for (uint32_t h = 0; h < H; ++h) fprintf(f, "%.9g%c", w[v * H + h], h + 1 < H ? ' ' : '\n');
  return cli_output_commit("deform weights", &o);
}

/* The pose the pruning error is measured in: every joint turned 0.4 rad
 * about its head (about an axis across its bone), composed down the
 * skeleton; roots of a handle set each turn on their own. */
static void test_pose(const df_skeleton *sk, float *pose) {
  const uint32_t J = sk->joint_count;
  uint8_t *done = calloc(J, 1);
  float *local = malloc(sizeof(float) * 12 * J);
  if (!done || !local) {
    for (uint32_t j = 0; j < J; ++j)
      for (int k = 0; k < 12; ++k) pose[12 * j + (uint32_t)k] = k % 5 == 0 ? 1.0f : 0.0f;
    free(done), free(local);
    return;
  }
  for (uint32_t j = 0; j < J; ++j) {
    const float axis[3] = {(float)sin(1.0 + j), (float)cos(2.0 + 3.0 * j), 0.5f};
    df_affine_rotation(local + 12 * j, axis, 0.4f, sk->heads + 3 * j);
  }
  for (uint32_t pass = 0, left = J; left && pass <= J; ++pass)
    for (uint32_t j = 0; j < J; ++j) {
      const int32_t p = sk->parents[j];
      if (done[j] || (p >= 0 && !done[p])) continue;
      float *g = pose + 12 * j;
      if (p < 0) {
        memcpy(g, local + 12 * j, 48);
      } else {
        const float *a = pose + 12 * (uint32_t)p, *b = local + 12 * j;
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 4; ++c)
            g[4 * r + c] = a[4 * r] * b[c] + a[4 * r + 1] * b[4 + c] + a[4 * r + 2] * b[8 + c] + (c == 3 ? a[4 * r + 3] : 0);
      }
      done[j] = 1, --left;
    }
  free(done), free(local);
}

/* Point handles as a skeleton of roots named handle_N. */
static int points_skeleton(const float *pts, uint32_t count, df_skeleton *sk) {
  memset(sk, 0, sizeof *sk);
  sk->names = calloc(count, sizeof(char *));
  sk->parents = malloc(sizeof(int32_t) * count);
  sk->heads = malloc(12 * (size_t)count);
  if (!sk->names || !sk->parents || !sk->heads) return -1;
  sk->joint_count = count;
  for (uint32_t j = 0; j < count; ++j) {
    if (!(sk->names[j] = malloc(24))) return -1;
    snprintf(sk->names[j], 24, "handle_%u", j);
    sk->parents[j] = -1;
    memcpy(sk->heads + 3 * j, pts + 3 * j, 12);
  }
  return 0;
}

int cli_weights(int argc, char **argv) {
  cli_common common = {0};
  const char *out = NULL, *skel_path = NULL, *handles_path = NULL, *weights_out = NULL, *anim_from = NULL, *args[1];
  int method = DF_WEIGHTS_BIHARMONIC, quantise = DF_QUANTISE_NONE, solver = DF_WEIGHTS_SOLVER_AUTO;
  long max_inf = 4;
  double power = 2, epsilon = 1e-6, margin = 0.25;
  static const char *const quantisations[] = {"none", "unorm8", "unorm16", NULL};
  static const char *const solvers[] = {"auto", "direct", "cg", NULL}; /* df_weights_solver's order */
  const cli_opt opts[] = {
      {.name = "--skeleton",
       .arg = "SKEL",
       .kind = CLI_TEXT,
       .target = &skel_path,
       .help = "the skeleton: a text file (docs/cli.md, \"Skeleton files\") or a glTF's first skin;\none handle per joint, its "
               "bones to its children"},
      {.name = "--handles",
       .arg = "POINTS",
       .kind = CLI_TEXT,
       .target = &handles_path,
       .help = "point handles instead: a table of x y z, one per line"},
      {.name = "--method",
       .arg = "nearest|idw|harmonic|biharmonic|triharmonic|bbw|geodesic",
       .kind = CLI_CHOICE,
       .target = &method,
       .choices = methods,
       .help = "how the weights are found (docs/algorithms.md, \"Skinning weights\")",
       .def = "biharmonic"},
      {.name = "--power",
       .arg = "P",
       .kind = CLI_POSITIVE,
       .target = &power,
       .hi = 16,
       .help = "idw, geodesic: the distance's power",
       .def = "2"},
      {.name = "--epsilon",
       .arg = "E",
       .kind = CLI_POSITIVE,
       .target = &epsilon,
       .hi = 1,
       .help = "idw, geodesic: added to (d / box diagonal)^P",
       .def = "1e-6"},
      {.name = "--joint-margin",
       .arg = "F",
       .kind = CLI_REAL,
       .target = &margin,
       .lo = 0,
       .hi = 0.49,
       .help = "k-harmonic, geodesic: the fraction of each bone next to a joint where weights blend (the\nrest of a bone's "
               "nearest vertices are fixed to it)",
       .def = "0.25"},
      {.name = "--solver",
       .arg = "auto|direct|cg",
       .kind = CLI_CHOICE,
       .target = &solver,
       .choices = solvers,
       .help = "k-harmonic, bbw: a sparse Cholesky factor on the host (direct; auto: unless it does not fit\nin memory) "
               "or the backend's multigrid-preconditioned CG",
       .def = "auto"},
      {.name = "--max-influences",
       .arg = "K",
       .kind = CLI_INT,
       .target = &max_inf,
       .lo = 1,
       .hi = 8,
       .help = "--out: the joints kept per vertex (renormalised); JOINTS_1/WEIGHTS_1 past 4",
       .def = "4"},
      {.name = "--quantise",
       .arg = "none|unorm8|unorm16",
       .kind = CLI_CHOICE,
       .target = &quantise,
       .choices = quantisations,
       .help = "--out: WEIGHTS_n as floats or normalised bytes / shorts",
       .def = "none"},
      {.name = "--anim-from",
       .arg = "GLTF",
       .kind = CLI_TEXT,
       .target = &anim_from,
       .help = "--out: the joints take the rest transforms of GLTF's nodes of the same names, and\nGLTF's animations "
               "are retargeted onto them (sampled at their key times)"},
      {.name = "--weights-out",
       .arg = "FILE",
       .kind = CLI_TEXT,
       .target = &weights_out,
       .help = "the dense weights as text: one line per vertex, one column per handle"},
      {.name = "--out",
       .arg = "OUT",
       .kind = CLI_TEXT,
       .target = &out,
       .help = "the skinned mesh (.gltf .glb)"},
      {0}};
  const cli_spec spec = {
      .name = "weights",
      .synopsis = "MESH (--skeleton SKEL | --handles POINTS) (--out OUT.glb | --weights-out FILE) [options]",
      .about = "Skinning weights for a bare mesh (OBJ / PLY / OFF / STL, a glTF's rest pose, or a tet mesh: .tet,\n"
               "MEDIT .mesh, weights in the volume, --out drawing its boundary): one column per\n"
               "joint or handle; --out writes MESH skinned to the skeleton, which `deform skin` and glTF viewers\n"
               "pose. The k-harmonic methods weld bit-identical vertices first (--weights-out rows follow the\n"
               "welded mesh).\n",
      .opts = opts,
      .common = CLI_COMMON_ALL,
      .min_args = 1,
      .max_args = 1,
      .args = args,
      .arg_what = "mesh"};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  if (!skel_path == !handles_path || (!out && !weights_out)) {
    fprintf(stderr, "deform weights: give exactly one of --skeleton and --handles, and --out or --weights-out\n");
    cli_help(stderr, &spec);
    return 2;
  }
  if (out && !cli_is_gltf(out)) {
    fprintf(stderr, "deform weights: --out %s: the skinned mesh is a .gltf or .glb\n", out);
    return 2;
  }
  if (cli_check_out("deform weights", out, 1)) return 2;
  if (anim_from && !out) {
    fprintf(stderr, "deform weights: --anim-from needs --out\n");
    return 2;
  }
  df_context *ctx = NULL;
  int crc = cli_context("deform weights", &common, &ctx);
  if (crc) return crc;
  df_mesh m = {0};
  df_tetmesh tm = {0};
  df_skeleton sk = {0};
  df_weight_handles hs = {0};
  float *pts = NULL, *w = NULL, *kw = NULL, *pose = NULL, *rest = NULL;
  df_skinned_animation *anims = NULL;
  uint32_t anim_count = 0;
  uint16_t *kj = NULL;
  uint32_t *snap = NULL;
  int rc = 1;
  const int harmonic = method >= DF_WEIGHTS_HARMONIC;
  /* a tet mesh is the volume the weights live in; its boundary is what --out draws */
  const char *dot = strrchr(args[0], '.');
  const int volume = dot && (!strcasecmp(dot, ".tet") || !strcasecmp(dot, ".mesh"));
  df_status st = DF_OK;
  if (volume) {
    st = df_tetmesh_read(ctx, args[0], &tm);
    if (!st) st = df_tetmesh_boundary(ctx, &tm, &m);
  } else {
    st = cli_read_mesh(ctx, args[0], 0, &m);
    if (!st) st = df_mesh_triangulate(ctx, &m, NULL);
    if (!st && harmonic) st = df_mesh_weld(ctx, &m, NULL);
  }
  if (!st && skel_path) {
    if (cli_is_gltf(skel_path)) {
      df_gltf *g = NULL;
      st = cli_read_gltf(ctx, skel_path, &g);
      df_gltf_info gi;
      if (!st && !(st = df_gltf_get_info(g, &gi)) && gi.skin_count == 0) {
        fprintf(stderr, "deform weights: %s has no skin to take a skeleton from\n", skel_path);
        df_gltf_destroy(g);
        goto done;
      }
      if (!st) st = df_gltf_skeleton(g, 0, 0, &sk);
      df_gltf_destroy(g);
    } else {
      st = df_skeleton_read(ctx, skel_path, &sk);
    }
    if (!st) st = df_weight_handles_from_skeleton(ctx, &sk, &hs);
  } else if (!st) {
    size_t rows = 0, cols = 0;
    if (cli_read_table("deform weights", handles_path, &rows, &cols, &pts)) goto done;
    if (cols != 3 || rows == 0 || rows > DF_WEIGHTS_MAX_HANDLES) {
      fprintf(stderr, "deform weights: %s: %zu rows of %zu numbers; expected 1..%u rows of x y z\n", handles_path, rows,
              cols, DF_WEIGHTS_MAX_HANDLES);
      goto done;
    }
    st = df_weight_handles_from_points(ctx, pts, (uint32_t)rows, &hs);
    if (!st && points_skeleton(pts, (uint32_t)rows, &sk)) {
      fprintf(stderr, "deform weights: out of memory\n");
      goto done;
    }
  }
  if (st) goto done;
  const size_t n = m.vertex_count;
  const uint32_t H = hs.handle_count, K = (uint32_t)max_inf;
  if (handles_path && !common.quiet) {
    snap = malloc(sizeof(uint32_t) * H);
    float *dist = malloc(sizeof(float) * H);
    if (!snap || !dist || (st = df_weight_handles_snap(ctx, &m, &hs, snap, dist))) {
      free(dist);
      if (!st) fprintf(stderr, "deform weights: out of memory\n");
      goto done;
    }
    for (uint32_t h = 0; h < H; ++h)
      printf("deform weights: handle %u (%g %g %g) is nearest to vertex %u, %.3g away\n", h, pts[3 * h], pts[3 * h + 1],
             pts[3 * h + 2], snap[h], dist[h]);
    free(dist);
  }
  w = malloc(sizeof(float) * (n ? n : 1) * H);
  if (!w) {
    fprintf(stderr, "deform weights: out of memory for %zu x %u weights\n", n, H);
    goto done;
  }
  df_weights_report rep;
  const df_weights_desc d = {volume ? NULL : &m, &hs, (df_weights_method)method, power, epsilon, margin, 0, 0,
                             volume ? &tm : NULL, (df_weights_solver)solver};
  if ((st = df_weights(ctx, &d, w, &rep))) goto done;
  if (!common.quiet) {
    printf("deform weights: %zu vertices, %u handles, %s: weights in [%.3g, %.3g], rows sum to 1 within %.2g, %.0f ms\n",
           n, H, methods[method], rep.min_weight, rep.max_weight, rep.partition_error, rep.ms);
    if (method == DF_WEIGHTS_GEODESIC)
      printf("deform weights: %zu vertices fixed (at least %u per handle); heat-method distances to them\n",
             rep.fixed_vertices, rep.fewest_fixed);
    else if (harmonic) {
      char how[64] = "direct solves";
      if (rep.solver_iterations) snprintf(how, sizeof how, "CG: %d iterations at most", rep.solver_iterations);
      printf("deform weights: %zu vertices fixed (at least %u per handle); %s, residual %.2g; energy %.6g\n",
             rep.fixed_vertices, rep.fewest_fixed, how, rep.solver_residual, rep.energy);
    }
    if (method == DF_WEIGHTS_BBW)
      printf("deform weights: ADMM: %d iterations, primal residual %.2g, dual %.2g, rho %.3g; the unprojected\n"
             "  iterate is %.2g from the bounds and the partition of unity\n",
             rep.outer_iterations, rep.primal_residual, rep.dual_residual, rep.rho, rep.violation);
  }
  if (weights_out && write_table(weights_out, w, n, H, &sk, method)) goto done;
  if (out) {
    kj = malloc(sizeof(uint16_t) * K * (n ? n : 1));
    kw = malloc(sizeof(float) * K * (n ? n : 1));
    pose = malloc(sizeof(float) * 12 * H);
    if (!kj || !kw || !pose) {
      fprintf(stderr, "deform weights: out of memory\n");
      goto done;
    }
    test_pose(&sk, pose);
    df_weights_prune_report pr2;
    const df_weights_prune_desc pd = {n, H, w, K, (df_weights_quantise)quantise, m.positions, pose};
    if ((st = df_weights_prune(ctx, &pd, kj, kw, &pr2))) goto done;
    if (anim_from) {
      df_gltf *ga = NULL;
      df_gltf_info gi;
      uint32_t matched = 0;
      if (!(rest = malloc(sizeof(float) * 10 * H))) {
        fprintf(stderr, "deform weights: out of memory\n");
        goto done;
      }
      st = cli_read_gltf(ctx, anim_from, &ga);
      if (!st) st = df_gltf_retarget_rest(ga, &sk, rest, &matched);
      if (!st) st = df_gltf_get_info(ga, &gi);
      if (!st && matched == 0) {
        fprintf(stderr, "deform weights: --anim-from %s: no joint of the skeleton names one of its nodes\n", anim_from);
        df_gltf_destroy(ga);
        goto done;
      }
      if (!st && gi.animation_count && !(anims = calloc(gi.animation_count, sizeof *anims))) st = DF_ERR_OUT_OF_MEMORY;
      for (uint32_t a = 0; !st && a < gi.animation_count; ++a, ++anim_count)
        st = df_gltf_retarget_animation(ga, &sk, a, &anims[a]);
      df_gltf_destroy(ga);
      if (st) goto done;
      if (!common.quiet)
        printf("deform weights: retargeted %u animation%s from %s onto %u of %u joints by name\n", anim_count,
               anim_count == 1 ? "" : "s", anim_from, matched, H);
    }
    const df_skinned_mesh sm = {"mesh", n, m.face_count, m.positions, m.normals, m.face_indices, K, kj, kw,
                                (df_weights_quantise)quantise, &sk, rest, anim_count, anims};
    if ((st = df_skinned_mesh_write_gltf(ctx, out, &sm))) goto done;
    if (!common.quiet)
      printf("deform weights: %s: %u joints, %u per vertex (%s), dropped mass %.3g at most; in a test pose the kept\n"
             "  weights move vertices %.3g at most, %.3g RMS, from the dense ones\n",
             out, H, K, quantisations[quantise], pr2.max_dropped, pr2.max_error, pr2.rms_error);
  }
  rc = 0;
done:
  if (st) {
    fprintf(stderr, "deform weights: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
  }
  free(pts), free(w), free(kw), free(kj), free(pose), free(snap), free(rest);
  for (uint32_t a = 0; a < anim_count; ++a) df_skinned_animation_free(&anims[a]);
  free(anims);
  df_weight_handles_free(&hs);
  df_skeleton_free(&sk);
  df_mesh_free(&m);
  df_tetmesh_free(&tm);
  df_context_destroy(ctx);
  return rc;
}
