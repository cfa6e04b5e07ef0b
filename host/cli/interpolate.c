/* deform interpolate A B --t T --out OUT: as-rigid-as-possible shape
 * interpolation of two poses, triangles in the plane or tetrahedra. */
#include "cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int has_ext(const char *p, const char *ext) {
  size_t n = strlen(p), k = strlen(ext);
  return n >= k && !strcmp(p + n - k, ext);
}

int cli_interpolate(int argc, char **argv) {
  cli_common common = {0};
  const char *out = NULL, *args[2];
  double t = NAN;
  const cli_opt opts[] = {{.name = "--t",
                           .arg = "T",
                           .kind = CLI_REAL,
                           .target = &t,
                           .help = "0 gives A, 1 gives B; outside [0, 1] extrapolates"},
                          {.name = "--out",
                           .arg = "OUT",
                           .kind = CLI_TEXT,
                           .target = &out,
                           .help = "the pose at T, in A's format (a mesh file for triangles, .tet for\n"
                                   "tetrahedra)"},
                          {0}};
  const cli_spec spec = {.name = "interpolate",
                         .synopsis = "A B --t T --out OUT [options]",
                         .about =
                             "As-rigid-as-possible shape interpolation (Alexa et al. 2000) between two poses with the\n"
                             "same elements: triangle meshes in the z = 0 plane (.obj .off .ply .stl) or tetrahedral\n"
                             "meshes (.tet, docs/cli.md).\n",
                         .opts = opts,
                         .common = CLI_COMMON_ALL,
                         .max_args = 2,
                         .args = args,
                         .arg_what = "shape"};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  const char *pa = args[0], *pb = args[1];
  if (!pa || !pb || !out || isnan(t)) {
    if (pb) fprintf(stderr, "deform interpolate: %s is required\n", isnan(t) ? "--t T" : "--out OUT");
    cli_help(stderr, &spec);
    return 2;
  }
  const int tets = has_ext(pa, ".tet");
  if (tets != has_ext(pb, ".tet") || tets != has_ext(out, ".tet")) {
    fprintf(stderr, "deform interpolate: A, B and OUT must all be .tet files or all be mesh files\n");
    return 2;
  }
  df_context *ctx;
  int crc = cli_context("deform interpolate", &common, &ctx);
  if (crc) return crc;
  df_status st = DF_OK;
  int rc = 0;
  df_mesh ma = {0}, mb = {0};
  df_tetmesh ta = {0}, tb = {0};
  df_interp *ip = NULL;
  float *x = NULL;
  df_interp_report rep;
  size_t n;
  if (tets) {
    if ((st = df_tetmesh_read(ctx, pa, &ta)) || (st = df_tetmesh_read(ctx, pb, &tb))) goto fail;
    if (ta.vertex_count != tb.vertex_count || ta.tet_count != tb.tet_count ||
        memcmp(ta.tets, tb.tets, sizeof(uint32_t) * 4 * ta.tet_count)) {
      fprintf(stderr,
              "deform interpolate: %s and %s do not have the same tetrahedra (%zu / %zu vertices, %zu / %zu tets)\n",
              pa, pb, ta.vertex_count, tb.vertex_count, ta.tet_count, tb.tet_count);
      rc = 1;
      goto done;
    }
    n = ta.vertex_count;
    if ((st = df_interp_create(ctx, &(df_interp_desc){.tets = &ta, .target = tb.positions}, &ip))) goto fail;
  } else {
    if ((st = df_mesh_read(ctx, pa, DF_MESH_TRIANGULATE, &ma, NULL)) ||
        (st = df_mesh_read(ctx, pb, DF_MESH_TRIANGULATE, &mb, NULL)))
      goto fail;
    if (ma.vertex_count != mb.vertex_count || ma.face_count != mb.face_count ||
        memcmp(ma.face_indices, mb.face_indices, sizeof(uint32_t) * 3 * ma.face_count)) {
      fprintf(stderr,
              "deform interpolate: %s and %s do not have the same triangles (%zu / %zu vertices, %zu / %zu faces)\n",
              pa, pb, ma.vertex_count, mb.vertex_count, ma.face_count, mb.face_count);
      rc = 1;
      goto done;
    }
    n = ma.vertex_count;
    if ((st = df_interp_create(ctx, &(df_interp_desc){.triangles = &ma, .target = mb.positions}, &ip))) goto fail;
  }
  x = malloc(sizeof(float) * 3 * (n ? n : 1));
  if (!x) {
    fprintf(stderr, "deform interpolate: out of memory\n");
    rc = 1;
    goto done;
  }
  if ((st = df_interp_run(ip, &(df_interp_input){t}, &(df_interp_output){DF_VIEW_MUT(x, 3 * n), &rep}))) goto fail;
  if (tets) {
    memcpy(ta.positions, x, sizeof(float) * 3 * n);
    st = df_tetmesh_write(ctx, out, &ta);
  } else {
    memcpy(ma.positions, x, sizeof(float) * 3 * n);
    free(ma.normals);
    ma.normals = NULL;
    st = df_mesh_write(ctx, out, &ma, 0);
  }
  if (st) goto fail;
  if (!common.quiet)
    printf("%s -> %s at t = %g: %zu vertices, %s, %d CG iterations (residual %.2g), %.1f ms; wrote %s\n", pa, pb, t, n,
           tets ? "tetrahedra" : "triangles (2D)", rep.cg_iterations, rep.residual, rep.solve_ms, out);
  goto done;
fail:
  fprintf(stderr, "deform interpolate: %s: %s\n", df_status_string(st), df_last_error(ctx));
  rc = cli_exit_code(st);
done:
  free(x);
  df_interp_destroy(ip);
  df_mesh_free(&ma), df_mesh_free(&mb);
  df_tetmesh_free(&ta), df_tetmesh_free(&tb);
  df_context_destroy(ctx);
  return rc;
}
