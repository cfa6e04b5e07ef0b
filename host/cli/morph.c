/* deform morph: blendshapes X = X0 + sum_i w_i (T_i - X0) from a glTF
 * draw's morph targets or from target meshes in correspondence. */
#include "cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#define MAX_TARGETS 1024

static int write_out(df_context *ctx, const char *out, size_t n, const float *pos, const float *nrm,
                     const uint32_t *offsets, const uint32_t *idx, size_t faces, const uint32_t *tris) {
  const char *dot = strrchr(out, '.');
  df_status st;
  if (dot && (!strcasecmp(dot, ".glb") || !strcasecmp(dot, ".gltf"))) {
    if (!tris) {
      fprintf(stderr, "deform morph: glTF output needs a triangle mesh\n");
      return 1;
    }
    df_morph_mesh mm = {"morphed", n, faces, pos, tris, 0, NULL, NULL, NULL};
    st = df_morph_mesh_write_gltf(ctx, out, &mm);
  } else {
    df_mesh m = {n, faces, (float *)pos, (float *)nrm, (uint32_t *)offsets, (uint32_t *)idx};
    st = df_mesh_write(ctx, out, &m, 0);
  }
  if (st) {
    fprintf(stderr, "deform morph: %s: %s\n", df_status_string(st), df_last_error(ctx));
    return cli_exit_code(st);
  }
  return 0;
}

int cli_morph(int argc, char **argv) {
  cli_common common = {0};
  const char *out = NULL, *wlist = NULL, *args[1];
  const char *set_items[MAX_TARGETS], *tgt_items[MAX_TARGETS];
  cli_list set_list = {set_items, 0, MAX_TARGETS}, tgt_list = {tgt_items, 0, MAX_TARGETS};
  long draw = 0;
  const cli_opt opts[] = {
      {.name = "--draw",
       .arg = "N",
       .kind = CLI_INT,
       .target = &draw,
       .help = "glTF: the draw whose morph targets apply",
       .def = "0",
       .lo = 0,
       .hi = 1L << 30},
      {.name = "--set",
       .arg = "NAME|INDEX=W",
       .kind = CLI_LIST,
       .target = &set_list,
       .help = "glTF: one target's weight, by its extras.targetNames name or index\n(repeatable; the others 0)"},
      {.name = "--weights",
       .arg = "W0,W1,...",
       .kind = CLI_TEXT,
       .target = &wlist,
       .help = "glTF: the weights in target order"},
      {.name = "--target",
       .arg = "MESH=W",
       .kind = CLI_LIST,
       .target = &tgt_list,
       .help = "a target mesh with the base's vertex count and its weight; its deltas\nare MESH - BASE (repeatable)"},
      {.name = "--out",
       .arg = "OUT",
       .kind = CLI_TEXT,
       .target = &out,
       .help = "OBJ / PLY / OFF / STL, or .gltf / .glb (the morphed mesh, no targets)"},
      {0}};
  const cli_spec spec = {.name = "morph",
                         .synopsis = "FILE.{gltf,glb} | BASE.{obj,off,ply,stl} --out OUT [options]",
                         .about =
                             "Applies blendshape weights: X = X0 + sum_i w_i D_i, from a glTF draw's morph targets\n"
                             "(sparse ones included) or from target meshes. Normals, when the base has them: a glTF's\n"
                             "normal deltas blended and renormalised; with mesh targets recomputed from the faces.\n",
                         .opts = opts,
                         .common = CLI_COMMON_ALL,
                         .max_args = 1,
                         .args = args,
                         .arg_what = "file"};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  const char *in = args[0];
  const char **sets = set_items, **tgts = tgt_items;
  const int nset = (int)set_list.count, ntgt = (int)tgt_list.count;
  if (!in || !out) {
    cli_help(stderr, &spec);
    return 2;
  }
  if (cli_check_out("deform morph", out, 0)) return 2;
  const char *dot = strrchr(in, '.');
  const int gltf = dot && (!strcasecmp(dot, ".glb") || !strcasecmp(dot, ".gltf"));
  if (gltf && ntgt) {
    fprintf(stderr, "deform morph: --target is for mesh bases; a glTF brings its own morph targets\n");
    return 2;
  }
  if (!gltf && (nset || wlist)) {
    fprintf(stderr, "deform morph: --set / --weights are for glTF input; give meshes as --target MESH=W\n");
    return 2;
  }
  df_context *ctx = NULL;
  int crc = cli_context("deform morph", &common, &ctx);
  if (crc) return crc;
  df_status st = DF_OK;
  int rc = 1;
  df_gltf *gl = NULL;
  df_mesh base = {0}, tm = {0};
  df_blendshapes *bs = NULL;
  df_blendshape_target *tg = calloc(MAX_TARGETS, sizeof *tg);
  float *w = calloc(MAX_TARGETS, sizeof(float)), *pos = NULL, *nrm = NULL, *deltas = NULL;
  uint32_t *offsets = NULL;
  if (!tg || !w) goto done;
  size_t n = 0, faces = 0;
  uint32_t T = 0;
  const float *bp = NULL, *bn = NULL;
  const uint32_t *tris = NULL;
  if (gltf) {
    df_gltf_draw dr;
    if ((st = cli_read_gltf(ctx, in, &gl)) || (st = df_gltf_get_draw(gl, (size_t)draw, &dr)) ||
        (st = df_gltf_draw_rest(gl, (size_t)draw, &bp, &bn))) {
      fprintf(stderr, "deform morph: %s: %s\n", df_status_string(st), df_last_error(ctx));
      rc = cli_exit_code(st);
      goto done;
    }
    n = dr.vertex_count, faces = dr.triangle_count, tris = dr.triangles, T = dr.morph_targets;
    if (T == 0 || T > MAX_TARGETS) {
      fprintf(stderr, "deform morph: %s: draw %ld (mesh '%s') has %u morph targets (1..%d)\n", in, draw, dr.mesh_name,
              T, MAX_TARGETS);
      goto done;
    }
    for (uint32_t t = 0; t < T; ++t) {
      const float *dp, *dn;
      df_gltf_draw_target(gl, (size_t)draw, t, &dp, &dn);
      tg[t].positions = dp, tg[t].normals = bn ? dn : NULL;
      if (!dp) { /* a target without POSITION deltas moves nothing */
        if (!deltas && !(deltas = calloc(3 * n, sizeof(float)))) goto done;
        tg[t].positions = deltas;
      }
    }
    size_t k;
    if (wlist && (cli_parse_floats(wlist, w, T, &k))) {
      fprintf(stderr, "deform morph: --weights '%s': expected at most %u comma-separated finite numbers\n", wlist, T);
      rc = 2;
      goto done;
    }
    for (int s = 0; s < nset; ++s) {
      const char *eq = strrchr(sets[s], '=');
      char *end;
      double v = eq ? strtod(eq + 1, &end) : 0;
      if (!eq || end == eq + 1 || *end || !isfinite(v)) {
        fprintf(stderr, "deform morph: --set '%s': expected NAME=W or INDEX=W\n", sets[s]);
        rc = 2;
        goto done;
      }
      long idx = -1;
      for (uint32_t t = 0; t < T && idx < 0; ++t) {
        const char *nm = df_gltf_target_name(gl, dr.mesh, t);
        if (*nm && strlen(nm) == (size_t)(eq - sets[s]) && !strncmp(nm, sets[s], (size_t)(eq - sets[s]))) idx = t;
      }
      if (idx < 0) {
        char *e2;
        long v2 = strtol(sets[s], &e2, 10);
        if (e2 == eq && e2 != sets[s] && v2 >= 0 && v2 < (long)T) idx = v2;
      }
      if (idx < 0) {
        fprintf(stderr, "deform morph: --set '%s': no morph target of that name or index (%u targets)\n", sets[s], T);
        rc = 2;
        goto done;
      }
      w[idx] = (float)v;
    }
  } else {
    if ((st = df_mesh_read(ctx, in, 0, &base, NULL))) {
      fprintf(stderr, "deform morph: %s: %s\n", df_status_string(st), df_last_error(ctx));
      rc = cli_exit_code(st);
      goto done;
    }
    n = base.vertex_count, faces = base.face_count, bp = base.positions, bn = base.normals;
    T = (uint32_t)ntgt;
    if (T == 0) {
      fprintf(stderr, "deform morph: give at least one --target MESH=W\n");
      rc = 2;
      goto done;
    }
    if (!(deltas = malloc(sizeof(float) * 3 * n * T))) goto done;
    for (uint32_t t = 0; t < T; ++t) {
      const char *eq = strrchr(tgts[t], '=');
      char *end, path[4096];
      double v = eq ? strtod(eq + 1, &end) : 0;
      if (!eq || end == eq + 1 || *end || !isfinite(v) || (size_t)(eq - tgts[t]) >= sizeof path) {
        fprintf(stderr, "deform morph: --target '%s': expected MESH=W\n", tgts[t]);
        rc = 2;
        goto done;
      }
      memcpy(path, tgts[t], (size_t)(eq - tgts[t]));
      path[eq - tgts[t]] = '\0';
      if ((st = df_mesh_read(ctx, path, 0, &tm, NULL))) {
        fprintf(stderr, "deform morph: %s: %s\n", df_status_string(st), df_last_error(ctx));
        rc = cli_exit_code(st);
        goto done;
      }
      if (tm.vertex_count != n) {
        fprintf(stderr,
                "deform morph: %s has %zu vertices, the base %s has %zu; targets must correspond vertex by vertex\n",
                path, tm.vertex_count, in, n);
        goto done;
      }
      for (size_t i = 0; i < 3 * n; ++i) deltas[3 * n * t + i] = tm.positions[i] - bp[i];
      df_mesh_free(&tm);
      tg[t].positions = deltas + 3 * n * t;
      w[t] = (float)v;
    }
  }
  pos = malloc(sizeof(float) * 3 * n);
  nrm = bn ? malloc(sizeof(float) * 3 * n) : NULL;
  if (!pos || (bn && !nrm)) goto done;
  df_blendshapes_desc d = {n, T, bp, bn, tg};
  if ((st = df_blendshapes_create(ctx, &d, &bs)) ||
      (st = df_blendshapes_run(bs, &(df_blendshapes_input){DF_VIEW(w, T)},
                               &(df_blendshapes_output){DF_VIEW_MUT(pos, 3 * n), DF_VIEW_MUT(nrm, 3 * n)}))) {
    fprintf(stderr, "deform morph: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  if (!gltf && nrm) {
    /* Mesh targets carry positions only (their normals are not deltas the
       blend can use), and the base's normals would be off the morphed
       surface: recompute them from it. */
    df_mesh mm = {n, faces, pos, nrm, base.face_offsets, base.face_indices};
    if ((st = df_mesh_compute_normals(ctx, &mm))) {
      fprintf(stderr, "deform morph: %s: %s\n", df_status_string(st), df_last_error(ctx));
      rc = cli_exit_code(st);
      goto done;
    }
  }
  if (gltf) {
    if (!(offsets = malloc(sizeof(uint32_t) * (faces + 1)))) goto done;
    for (size_t f = 0; f <= faces; ++f) offsets[f] = (uint32_t)(3 * f);
    rc = write_out(ctx, out, n, pos, nrm, offsets, tris, faces, tris);
  } else {
    int all_tris = 1;
    for (size_t f = 0; f < faces; ++f) all_tris &= base.face_offsets[f + 1] - base.face_offsets[f] == 3;
    rc = write_out(ctx, out, n, pos, nrm, base.face_offsets, base.face_indices, faces,
                   all_tris ? base.face_indices : NULL);
  }
  if (!rc && !common.quiet) {
    uint32_t active = 0;
    for (uint32_t t = 0; t < T; ++t) active += w[t] != 0;
    fprintf(stderr, "deform morph: %zu vertices, %u of %u targets active -> %s\n", n, active, T, out);
  }
done:
  df_blendshapes_destroy(bs);
  df_gltf_destroy(gl);
  df_mesh_free(&base), df_mesh_free(&tm);
  free(tg), free(w), free(pos), free(nrm), free(deltas), free(offsets);
  df_context_destroy(ctx);
  return rc;
}
