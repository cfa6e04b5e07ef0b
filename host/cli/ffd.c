/* deform ffd: free-form deformation of a mesh by a lattice file, and the
 * rest lattice around a mesh to start one from. */
#include "cli.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

int cli_ffd(int argc, char **argv) {
  cli_common common = {0};
  const char *out = NULL, *lattice_path = NULL, *make = NULL, *args[1];
  double margin = 0.05;
  int basis = DF_FFD_BERNSTEIN, outside = DF_FFD_OUTSIDE_KEEP;
  static const char *const bases[] = {"bernstein", "bspline", NULL}, *const outsides[] = {"keep", "extend", NULL};
  const cli_opt opts[] = {
      {.name = "--lattice",
       .arg = "FILE",
       .kind = CLI_TEXT,
       .target = &lattice_path,
       .help = "deform MESH by this lattice file (docs/cli.md, \"Lattice files\")"},
      {.name = "--outside",
       .arg = "keep|extend",
       .kind = CLI_CHOICE,
       .target = &outside,
       .choices = outsides,
       .help = "points outside the lattice: left in place, or moved by the extended polynomials",
       .def = "keep"},
      {.name = "--make-lattice",
       .arg = "L,M,N",
       .kind = CLI_TEXT,
       .target = &make,
       .help = "write the rest lattice around MESH instead: degrees (Bernstein) or segments\n(B-spline) along x, y, z"},
      {.name = "--basis",
       .arg = "bernstein|bspline",
       .kind = CLI_CHOICE,
       .target = &basis,
       .choices = bases,
       .help = "--make-lattice: the lattice's basis",
       .def = "bernstein"},
      {.name = "--margin",
       .arg = "F",
       .kind = CLI_REAL,
       .target = &margin,
       .lo = 0,
       .hi = 1000,
       .help = "--make-lattice: grow the bounding box by F x its largest extent per side",
       .def = "0.05"},
      {.name = "--out",
       .arg = "OUT",
       .kind = CLI_TEXT,
       .target = &out,
       .help = "the deformed mesh (.obj .off .ply .stl .gltf .glb), or with --make-lattice\nthe lattice file"},
      {0}};
  const cli_spec spec = {
      .name = "ffd",
      .synopsis = "MESH (--lattice FILE | --make-lattice L,M,N) --out OUT [options]",
      .about =
          "Free-form deformation (Sederberg & Parry 1986): MESH (OBJ / PLY / OFF / STL, or a glTF's rest\n"
          "pose) moves with the lattice's control points, normals through the map's Jacobian. A glTF\n"
          "written from a glTF keeps its materials, textures, skins and animations.\n"
          "--make-lattice writes the rest lattice around MESH to edit and pass back as --lattice.\n",
      .opts = opts,
      .common = CLI_COMMON_ALL,
      .min_args = 1,
      .max_args = 1,
      .args = args,
      .arg_what = "mesh"};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  if (!out || !lattice_path == !make) {
    fprintf(stderr, "deform ffd: give --out and exactly one of --lattice and --make-lattice\n");
    cli_help(stderr, &spec);
    return 2;
  }
  uint32_t dims[3] = {0};
  if (make) {
    float v[4];
    size_t k = 0;
    if (cli_parse_floats(make, v, 4, &k) || k != 3 || v[0] != (uint32_t)v[0] || v[1] != (uint32_t)v[1] ||
        v[2] != (uint32_t)v[2]) {
      fprintf(stderr, "deform ffd: --make-lattice '%s': expected three whole numbers L,M,N\n", make);
      return 2;
    }
    for (int a = 0; a < 3; ++a) dims[a] = (uint32_t)v[a];
  } else if (cli_check_out("deform ffd", out, 1)) {
    return 2;
  }
  df_context *ctx = NULL;
  int crc = cli_context("deform ffd", &common, &ctx);
  if (crc) return crc;
  df_mesh m = {0}, res = {0};
  df_lattice lat = {0};
  df_ffd *f = NULL;
  df_ffd_info info = {0};
  df_gltf *gltf = NULL;
  df_status st = cli_read_mesh_keep(ctx, args[0], 0, &m, make ? NULL : &gltf);
  if (!st && !make && cli_is_gltf(out)) st = df_mesh_triangulate(ctx, &m, NULL);
  if (!st && make) {
    st = df_lattice_make(ctx, m.positions, m.vertex_count, dims, (df_ffd_basis)basis, margin, &lat);
    if (!st) st = df_lattice_write(ctx, out, &lat);
    if (!st && !common.quiet)
      printf("deform ffd: %s: the rest %s lattice %u x %u x %u (%zu control points) around %zu vertices\n", out,
             bases[basis], dims[0], dims[1], dims[2], (size_t)(dims[0] + 1) * (dims[1] + 1) * (dims[2] + 1),
             m.vertex_count);
  } else if (!st) {
    st = df_lattice_read(ctx, lattice_path, &lat);
    const size_t n = m.vertex_count, ncp = (size_t)(lat.dims[0] + 1) * (lat.dims[1] + 1) * (lat.dims[2] + 1);
    res = m;
    res.positions = malloc(12 * (n ? n : 1)), res.normals = m.normals ? malloc(12 * (n ? n : 1)) : NULL;
    if (!st && (!res.positions || (m.normals && !res.normals))) st = DF_ERR_OUT_OF_MEMORY;
    if (!st) {
      const df_ffd_desc d = {&lat,
                             n,
                             DF_VIEW(m.positions, 3 * n),
                             m.normals ? DF_VIEW(m.normals, 3 * n) : (df_view){0},
                             {0},
                             (df_ffd_outside)outside};
      st = df_ffd_create(ctx, &d, &f);
    }
    if (!st) {
      const df_ffd_output o = {
          DF_VIEW_MUT(res.positions, 3 * n), res.normals ? DF_VIEW_MUT(res.normals, 3 * n) : (df_view_mut){0}, {0}};
      st = df_ffd_run(f, &(df_ffd_input){DF_VIEW(lat.points, 3 * ncp)}, &o);
    }
    if (!st) st = cli_write_deformed(ctx, out, gltf, &res, "ffd");
    if (!st) df_ffd_get_info(f, &info);
    if (!st && !common.quiet)
      printf("deform ffd: %s: %zu vertices by a %u x %u x %u %s lattice, %zu outside (%s)\n", out, n, lat.dims[0],
             lat.dims[1], lat.dims[2], bases[lat.basis], info.outside_count, outsides[outside]);
    free(res.positions), free(res.normals);
  }
  int rc = 0;
  if (st) {
    fprintf(stderr, "deform ffd: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
  }
  df_ffd_destroy(f);
  df_gltf_destroy(gltf);
  df_lattice_free(&lat);
  df_mesh_free(&m);
  df_context_destroy(ctx);
  return rc;
}
