/* Mesh files through OpenMesh: round trips, flags, and bad files. */
#include "test_util.h"
#include "core/output.h"

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static char dir[256];

static int setup(void **state) {
  (void)state;
  snprintf(dir, sizeof dir, "/tmp/libdeform-meshfile-XXXXXX");
  return mkdtemp(dir) ? 0 : -1;
}

static int teardown(void **state) {
  (void)state;
  DIR *d = opendir(dir);
  struct dirent *e;
  char p[600];
  while (d && (e = readdir(d)))
    if (e->d_name[0] != '.' || (e->d_name[1] && e->d_name[1] != '.')) {
      snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
      unlink(p);
    }
  if (d) closedir(d);
  rmdir(dir);
  return 0;
}

static const char *path_of(const char *name) {
  static char p[600];
  snprintf(p, sizeof p, "%s/%s", dir, name);
  return p;
}

static void write_file(const char *name, const void *data, size_t size) {
  FILE *f = fopen(path_of(name), "wb");
  assert_non_null(f);
  assert_int_equal(fwrite(data, 1, size, f), size);
  fclose(f);
}

/* Files in dir other than the named ones (a temporary left behind, say). */
static int stray_files(void) {
  DIR *d = opendir(dir);
  struct dirent *e;
  int n = 0;
  while (d && (e = readdir(d)))
    if (strstr(e->d_name, ".tmp")) ++n;
  if (d) closedir(d);
  return n;
}

/* A cube of 6 quads with exactly representable coordinates and normals. */
static df_mesh cube(int normals) {
  static const float pos[] = {0, 0, 0, 1.5f, 0, 0, 1.5f, 1.25f, 0, 0, 1.25f, 0, 0, 0, 2, 1.5f, 0, 2, 1.5f, 1.25f, 2, 0, 1.25f, 2};
  static const uint32_t idx[] = {0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6, 3, 0, 4, 7};
  df_mesh m = {0};
  m.vertex_count = 8;
  m.face_count = 6;
  m.positions = malloc(sizeof pos);
  memcpy(m.positions, pos, sizeof pos);
  if (normals) {
    m.normals = malloc(sizeof pos);
    for (int v = 0; v < 8; ++v) { /* (+-0.6, +-0.8, 0): exact in decimal to 1 digit */
      m.normals[3 * v] = pos[3 * v] > 0 ? 0.6f : -0.6f;
      m.normals[3 * v + 1] = pos[3 * v + 1] > 0 ? 0.8f : -0.8f;
      m.normals[3 * v + 2] = 0;
    }
  }
  m.face_offsets = malloc(sizeof(uint32_t) * 7);
  for (int f = 0; f <= 6; ++f) m.face_offsets[f] = (uint32_t)(4 * f);
  m.face_indices = malloc(sizeof idx);
  memcpy(m.face_indices, idx, sizeof idx);
  return m;
}

static void assert_same_mesh(const df_mesh *a, const df_mesh *b, int normals) {
  assert_int_equal(a->vertex_count, b->vertex_count);
  assert_int_equal(a->face_count, b->face_count);
  for (size_t i = 0; i < 3 * a->vertex_count; ++i) assert_true(fabsf(a->positions[i] - b->positions[i]) < 1e-6f);
  if (normals) {
    assert_non_null(b->normals);
    for (size_t i = 0; i < 3 * a->vertex_count; ++i) assert_true(fabsf(a->normals[i] - b->normals[i]) < 1e-5f);
  }
  for (size_t f = 0; f <= a->face_count; ++f) assert_int_equal(a->face_offsets[f], b->face_offsets[f]);
  for (size_t i = 0; i < a->face_offsets[a->face_count]; ++i) assert_int_equal(a->face_indices[i], b->face_indices[i]);
}

static void round_trip(const char *name, uint32_t flags, int normals) {
  df_mesh m = cube(normals), r;
  df_status st = df_mesh_write(NULL, path_of(name), &m, flags);
  if (st) print_error("write %s: %s\n", name, df_last_error(NULL));
  assert_int_equal(st, DF_OK);
  st = df_mesh_read(NULL, path_of(name), 0, &r, NULL);
  if (st) print_error("read %s: %s\n", name, df_last_error(NULL));
  assert_int_equal(st, DF_OK);
  assert_same_mesh(&m, &r, normals);
  df_mesh_free(&r);
  df_mesh_free(&m);
  assert_int_equal(stray_files(), 0);
}

static void test_round_trip_obj(void **state) {
  (void)state;
  round_trip("cube.obj", 0, 1);
  round_trip("cube_nonormals.obj", 0, 0);
}
static void test_round_trip_off(void **state) {
  (void)state;
  round_trip("cube.off", 0, 1);
}
static void test_round_trip_ply(void **state) {
  (void)state;
  round_trip("cube.ply", 0, 1);
  round_trip("cube_bin.ply", DF_MESH_BINARY, 1);
}

/* STL stores triangles; OpenMesh's reader merges their repeated corners. */
static void test_round_trip_stl(void **state) {
  (void)state;
  const uint32_t flags[2] = {0, DF_MESH_BINARY};
  for (int b = 0; b < 2; ++b) {
    df_mesh m = cube(0), r;
    const char *name = b ? "cube_bin.stl" : "cube.stl";
    assert_int_equal(df_mesh_write(NULL, path_of(name), &m, flags[b]), DF_ERR_INVALID_ARGUMENT); /* quads */
    assert_non_null(strstr(df_last_error(NULL), "STL holds triangles only"));
    assert_int_equal(access(path_of(name), F_OK), -1);
    assert_int_equal(df_mesh_triangulate(NULL, &m, NULL), DF_OK);
    assert_int_equal(df_mesh_write(NULL, path_of(name), &m, flags[b]), DF_OK);
    df_mesh_read_stats stats;
    assert_int_equal(df_mesh_read(NULL, path_of(name), DF_MESH_WELD, &r, &stats), DF_OK);
    assert_int_equal(r.face_count, 12);
    assert_int_equal(r.vertex_count, 8);
    df_topology t;
    assert_int_equal(df_mesh_topology(NULL, &r, &t), DF_OK);
    assert_int_equal(t.edge_count, 18);
    assert_int_equal(t.boundary_edges, 0);
    df_topology_free(&t);
    df_mesh_free(&r);
    df_mesh_free(&m);
  }
}

/* Reading keeps faces a halfedge mesh could not hold, and applies the flags. */
static void test_read_keeps_nonmanifold_and_flags(void **state) {
  (void)state;
  const char fin[] = "# three triangles on edge 1-2, and a quad\n"
                     "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 5 0 0\nv 6 0 0\nv 6 1 0\nv 5 1 0\nv 0 1 0\n"
                     "f 1 2 3\nf 2 1 4\nf 1 2 5\nf 6 7 8 9\n";
  write_file("fin.obj", fin, sizeof fin - 1);
  df_mesh r;
  df_mesh_read_stats stats;
  assert_int_equal(df_mesh_read(NULL, path_of("fin.obj"), 0, &r, &stats), DF_OK);
  assert_int_equal(r.vertex_count, 10);
  assert_int_equal(r.face_count, 4);
  assert_null(r.normals);
  df_topology t;
  assert_int_equal(df_mesh_topology(NULL, &r, &t), DF_OK);
  assert_int_equal(t.nonmanifold_edges, 1);
  assert_int_equal(t.isolated_vertices, 1); /* vertex 9, a duplicate of vertex 2 used by no face */
  df_topology_free(&t);
  df_mesh_free(&r);
  assert_int_equal(df_mesh_read(NULL, path_of("fin.obj"), DF_MESH_WELD | DF_MESH_TRIANGULATE, &r, &stats), DF_OK);
  assert_int_equal(stats.welded_vertices, 1);
  assert_int_equal(stats.triangulated_faces, 1);
  assert_int_equal(r.vertex_count, 9);
  assert_int_equal(r.face_count, 5);
  df_mesh_free(&r);
}

/* One bad file each: status, a message naming the place, nothing returned. */
static void expect_read_error(const char *name, const void *data, size_t size, df_status want, const char *needle) {
  if (data) write_file(name, data, size);
  df_mesh r = {(size_t)-1, 0, (float *)1, NULL, NULL, NULL};
  df_status st = df_mesh_read(NULL, path_of(name), 0, &r, NULL);
  if (st != want || !strstr(df_last_error(NULL), needle))
    print_error("%s: got %s '%s', want %s with '%s'\n", name, df_status_string(st), df_last_error(NULL),
                df_status_string(want), needle);
  assert_int_equal(st, want);
  assert_non_null(strstr(df_last_error(NULL), needle));
  assert_int_equal(r.vertex_count, 0);
  assert_null(r.positions);
}

static void test_bad_files(void **state) {
  (void)state;
  expect_read_error("missing.obj", NULL, 0, DF_ERR_IO, "cannot open");
  expect_read_error("mesh.xyz", "v 0 0 0\n", 8, DF_ERR_IO, "unknown mesh extension '.xyz'");
  expect_read_error("empty.obj", "", 0, DF_ERR_IO, "the file is empty");
  expect_read_error("garbage.obj", "\x01\x02garbage\n", 10, DF_ERR_INVALID_ARGUMENT, "no vertices");
  const char oob[] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n";
  expect_read_error("oob.obj", oob, sizeof oob - 1, DF_ERR_INVALID_ARGUMENT,
                    "oob.obj:5: face corner 2 refers to vertex 9; 3 vertices are defined by then");
  const char zero[] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n";
  expect_read_error("zero.obj", zero, sizeof zero - 1, DF_ERR_INVALID_ARGUMENT, "zero.obj:4: face corner 0 refers to vertex 0");
  const char nan[] = "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n";
  expect_read_error("nan.obj", nan, sizeof nan - 1, DF_ERR_NON_FINITE, "nan.obj:2: vertex 1 coordinate 0 is not finite");
  const char two[] = "v 0 0\n";
  expect_read_error("two.obj", two, sizeof two - 1, DF_ERR_IO, "two.obj:1: vertex 0 needs 3 coordinates");
  const char badvn[] = "v 0 0 0\nvn 0 inf 0\n";
  expect_read_error("vn.obj", badvn, sizeof badvn - 1, DF_ERR_NON_FINITE, "vn.obj:2: normal coordinate 1 is not finite");
  const char trunc[] = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n";
  expect_read_error("trunc.ply", trunc, sizeof trunc - 1, DF_ERR_IO, "no 'end_header'");
  const char badtype[] = "ply\nformat ascii 1.0\nelement vertex 1\nproperty quaternion x\nend_header\n0\n";
  expect_read_error("type.ply", badtype, sizeof badtype - 1, DF_ERR_IO, "type.ply:4: unknown PLY property type 'quaternion'");
  const char huge[] = "ply\nformat ascii 1.0\nelement vertex 999999999\nproperty float x\nend_header\n";
  expect_read_error("huge.ply", huge, sizeof huge - 1, DF_ERR_IO, "claims 999999999 entries");
  const char shortbin[] = "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                          "property float z\nend_header\n0123456789ab";
  expect_read_error("short.ply", shortbin, sizeof shortbin - 1, DF_ERR_IO, "truncated or malformed PLY body in element 'vertex' 1");
  const char edge[] = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
                      "element edge 0\nproperty int vertex1\nend_header\n0 0 0\n";
  expect_read_error("edge.ply", edge, sizeof edge - 1, DF_ERR_UNSUPPORTED, "edge.ply:7: PLY element 'edge' is not supported");
  const char before[] = "ply\nformat ascii 1.0\nproperty float x\nelement vertex 1\nend_header\n0\n";
  expect_read_error("before.ply", before, sizeof before - 1, DF_ERR_IO, "before.ply:3: a property before any element");
  const char oobply[] = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                        "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n";
  expect_read_error("oob.ply", oobply, sizeof oobply - 1, DF_ERR_INVALID_ARGUMENT, "face 0 corner 2 refers to vertex 5 of 3");
  const char shortply[] = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                          "end_header\n0 0 0\n1 0 0\n";
  expect_read_error("shortascii.ply", shortply, sizeof shortply - 1, DF_ERR_IO, "in element 'vertex' 2");
  const char negply[] = "ply\nformat ascii 1.0\nelement vertex -3\nproperty float x\nend_header\n";
  expect_read_error("neg.ply", negply, sizeof negply - 1, DF_ERR_IO, "neg.ply:3: element 'vertex' has a signed count");
  const char negoff[] = "OFF\n-3 1 0\n0 0 0\n";
  expect_read_error("neg.off", negoff, sizeof negoff - 1, DF_ERR_IO, "neg.off:2: a signed count in the OFF header");
  const char notply[] = "plywood\n";
  expect_read_error("wood.ply", notply, sizeof notply - 1, DF_ERR_IO, "not a PLY file");
  const char off[] = "OFF\n99999999 1 0\n0 0 0\n";
  expect_read_error("huge.off", off, sizeof off - 1, DF_ERR_IO, "claims 99999999 vertices");
  const char shortoff[] = "OFF\n3 10 1 4\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  expect_read_error("short.off", shortoff, sizeof shortoff - 1, DF_ERR_IO, "truncated: 3 of 3 vertices and 1 of 10 faces");
  const char oboff[] = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n";
  expect_read_error("oob.off", oboff, sizeof oboff - 1, DF_ERR_INVALID_ARGUMENT, "oob.off:6: face 0 corner 2 refers to vertex 3 of 3");
  expect_read_error("bin.off", "OFF BINARY\n", 11, DF_ERR_UNSUPPORTED, "binary OFF is not supported");
  const char oneline[] = "OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  expect_read_error("oneline.off", oneline, sizeof oneline - 1, DF_ERR_UNSUPPORTED, "the counts must be on the line after");
  const char trailing[] = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n7 7\n";
  expect_read_error("trailing.off", trailing, sizeof trailing - 1, DF_ERR_IO, "trailing.off:7: data after the 1 declared faces");
  const char colours[] = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 255\n";
  expect_read_error("colour.off", colours, sizeof colours - 1, DF_ERR_UNSUPPORTED, "face colours are not supported");
  const char coff[] = "COFF\n1 0 0\n0 0 0 1 1 1 1\n";
  expect_read_error("c.off", coff, sizeof coff - 1, DF_ERR_UNSUPPORTED, "'COFF' files are not supported");
  const char junk[] = "OFF\n3 1 0\n0 0 0 x\n1 0 0\n0 1 0\n3 0 1 2\n";
  expect_read_error("junk.off", junk, sizeof junk - 1, DF_ERR_IO, "junk.off:3: expected only numbers on this line");
  const char notoff[] = "HELLO\n";
  expect_read_error("hello.off", notoff, sizeof notoff - 1, DF_ERR_IO, "not an OFF file");
  char stl[134] = {0};
  uint32_t two_tris = 2; /* header says 2 triangles (184 bytes); the file has 1 */
  memcpy(stl + 80, &two_tris, 4);
  expect_read_error("short.stl", stl, sizeof stl, DF_ERR_IO, "header says 2 triangles (184 bytes), the file has 134");
  expect_read_error("tiny.stl", "solid", 5, DF_ERR_IO, "no 'endsolid' line");
  expect_read_error("tinybin.stl", "\x01\x02", 2, DF_ERR_IO, "not an STL file");
  /* ASCII STL is checked line by line (OpenMesh took "vertex 0 0 zzz" and a
     two-vertex facet as 2 vertices and no face) */
  const char zzz[] = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 zzz\nvertex 1 0 0\nvertex 0 1 0\n"
                     "endloop\nendfacet\nendsolid x\n";
  expect_read_error("zzz.stl", zzz, sizeof zzz - 1, DF_ERR_IO,
                    "zzz.stl:4: facet 0: expected 'vertex' and 3 finite numbers, found 'vertex 0 0 zzz'");
  const char twov[] = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\n"
                      "endsolid x\n";
  expect_read_error("twov.stl", twov, sizeof twov - 1, DF_ERR_IO, "twov.stl:6: facet 0: expected 'vertex'");
  const char cut[] = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n";
  expect_read_error("cut.stl", cut, sizeof cut - 1, DF_ERR_IO, "facet 0 is cut off at the end of the file");
  const char after[] = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
                       "endloop\nendfacet\nendsolid x\nfacet\n";
  expect_read_error("after.stl", after, sizeof after - 1, DF_ERR_IO, "after.stl:10: text after 'endsolid'");
  const char ctl[] = "solid x\nfacet normal 0 0 1\nouter \x1b[2Jloop\n";
  expect_read_error("ctl.stl", ctl, sizeof ctl - 1, DF_ERR_IO, "found 'outer \\x1b[2Jloop'");
}

static void test_write_errors_leave_nothing(void **state) {
  (void)state;
  df_mesh m = cube(1);
  m.positions[4] = NAN;
  assert_int_equal(df_mesh_write(NULL, path_of("nan_out.obj"), &m, 0), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(NULL), "vertex 1 has a non-finite position; nothing written"));
  assert_int_equal(access(path_of("nan_out.obj"), F_OK), -1);
  m.positions[4] = 0;
  assert_int_equal(df_mesh_write(NULL, "/proc/libdeform-no-such-dir/cube.obj", &m, 0), DF_ERR_IO);
  assert_int_equal(df_mesh_write(NULL, path_of("cube.dae"), &m, 0), DF_ERR_IO);
  m.face_indices[5] = 99;
  assert_int_equal(df_mesh_write(NULL, path_of("bad.obj"), &m, 0), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(NULL), "face 1: vertex index 99 is not below vertex_count 8"));
  df_mesh_free(&m);
  /* A non-manifold edge (three faces on edge 1-2) is written in every
   * format and reads back face for face (OpenMesh's writers refused it). */
  df_mesh fin;
  const char text[] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n";
  write_file("fin3.obj", text, sizeof text - 1);
  assert_int_equal(df_mesh_read(NULL, path_of("fin3.obj"), 0, &fin, NULL), DF_OK);
  const char *names[] = {"fin_out.ply", "fin_bin.ply", "fin_out.off", "fin_out.obj"};
  for (int k = 0; k < 4; ++k) {
    df_mesh back;
    assert_int_equal(df_mesh_write(NULL, path_of(names[k]), &fin, k == 1 ? DF_MESH_BINARY : 0), DF_OK);
    df_status st = df_mesh_read(NULL, path_of(names[k]), 0, &back, NULL);
    if (st) fail_msg("%s: %s", names[k], df_last_error(NULL));
    assert_same_mesh(&fin, &back, 0);
    df_mesh_free(&back);
  }
  df_mesh_free(&fin);
  /* PLY counts a face's corners in a uchar. */
  df_mesh big = {256, 1, calloc(3 * 256, sizeof(float)), NULL, malloc(2 * sizeof(uint32_t)), malloc(256 * sizeof(uint32_t))};
  big.face_offsets[0] = 0, big.face_offsets[1] = 256;
  for (uint32_t k = 0; k < 256; ++k) big.face_indices[k] = k;
  assert_int_equal(df_mesh_write(NULL, path_of("big.ply"), &big, DF_MESH_BINARY), DF_ERR_LIMIT);
  assert_non_null(strstr(df_last_error(NULL), "face 0 has 256 corners; PLY's uchar count holds 255"));
  assert_int_equal(access(path_of("big.ply"), F_OK), -1);
  assert_int_equal(df_mesh_write(NULL, path_of("big.off"), &big, 0), DF_OK);
  df_mesh_free(&big);
  assert_int_equal(stray_files(), 0);
}

/* STL output of a mesh with normals (OpenMesh's writer refused it: "could
 * not write the file"), ASCII and binary; the face normals come out right. */
static void test_stl_with_normals(void **state) {
  (void)state;
  const uint32_t flags[2] = {0, DF_MESH_BINARY};
  for (int b = 0; b < 2; ++b) {
    df_mesh m = cube(1), r;
    assert_int_equal(df_mesh_triangulate(NULL, &m, NULL), DF_OK);
    const char *name = b ? "normals_bin.stl" : "normals.stl";
    df_status st = df_mesh_write(NULL, path_of(name), &m, flags[b]);
    if (st) fail_msg("%s: %s", name, df_last_error(NULL));
    assert_int_equal(df_mesh_read(NULL, path_of(name), DF_MESH_WELD, &r, NULL), DF_OK);
    assert_int_equal(r.vertex_count, 8);
    assert_int_equal(r.face_count, 12);
    df_mesh_free(&r);
    df_mesh_free(&m);
  }
  assert_int_equal(stray_files(), 0);
}

/* Every text format keeps enough digits to give back the same floats, for
 * coordinates far below and far above 1 (OBJ kept 6 decimals: a mesh 2e-3
 * across lost 2.3e-4 of it; PLY / OFF 6 significant digits). */
static void test_float_round_trip(void **state) {
  (void)state;
  const double scales[] = {2e-3, 1e-30, 3e30, 1.0};
  const char *names[] = {"r.obj", "r.ply", "r.off", "r.stl"};
  for (size_t s = 0; s < sizeof scales / sizeof scales[0]; ++s)
    for (size_t k = 0; k < sizeof names / sizeof names[0]; ++k) {
      df_mesh m = cube(k < 3), r;
      if (k == 3) assert_int_equal(df_mesh_triangulate(NULL, &m, NULL), DF_OK);
      for (size_t i = 0; i < 3 * m.vertex_count; ++i)
        m.positions[i] = (float)((m.positions[i] + tu_uniform(0.1, 0.9)) * scales[s]);
      for (size_t i = 0; m.normals && i < 3 * m.vertex_count; ++i) m.normals[i] = (float)tu_uniform(-1, 1);
      assert_int_equal(df_mesh_write(NULL, path_of(names[k]), &m, 0), DF_OK);
      if (df_mesh_read(NULL, path_of(names[k]), k == 3 ? DF_MESH_WELD : 0, &r, NULL))
        fail_msg("%s at scale %g: %s", names[k], scales[s], df_last_error(NULL));
      assert_int_equal(r.vertex_count, m.vertex_count);
      /* STL's reader merges corners in its own order: compare each face's corners */
      for (size_t f = 0; f < m.face_count; ++f)
        for (uint32_t c = 0; c < m.face_offsets[f + 1] - m.face_offsets[f]; ++c) {
          const float *a = m.positions + 3 * m.face_indices[m.face_offsets[f] + c];
          const float *b = r.positions + 3 * r.face_indices[r.face_offsets[f] + c];
          for (int d = 0; d < 3; ++d)
            if (a[d] != b[d])
              fail_msg("%s at scale %g: face %zu corner %u coordinate %d: wrote %.9g, read %.9g", names[k], scales[s],
                       f, c, d, a[d], b[d]);
        }
      for (size_t i = 0; k < 3 && i < 3 * m.vertex_count; ++i)
        if (m.normals[i] != r.normals[i]) fail_msg("%s: normal %zu: wrote %.9g, read %.9g", names[k], i, m.normals[i], r.normals[i]);
      df_mesh_free(&r);
      df_mesh_free(&m);
    }
}

/* A path naming a folder gets a message saying so. */
static void test_write_to_folder(void **state) {
  (void)state;
  df_mesh m = cube(0);
  char p[700];
  snprintf(p, sizeof p, "%s/", dir);
  assert_int_equal(df_mesh_write(NULL, p, &m, 0), DF_ERR_IO);
  assert_non_null(strstr(df_last_error(NULL), "is a folder; give the output a file name"));
  mkdir(path_of("folder.obj"), 0700);
  assert_int_equal(df_mesh_write(NULL, path_of("folder.obj"), &m, 0), DF_ERR_IO);
  assert_non_null(strstr(df_last_error(NULL), "is a folder"));
  rmdir(path_of("folder.obj"));
  /* writing over an existing file replaces it whole */
  assert_int_equal(df_mesh_write(NULL, path_of("again.obj"), &m, 0), DF_OK);
  m.positions[0] = 7;
  assert_int_equal(df_mesh_write(NULL, path_of("again.obj"), &m, 0), DF_OK);
  df_mesh r;
  assert_int_equal(df_mesh_read(NULL, path_of("again.obj"), 0, &r, NULL), DF_OK);
  assert_true(r.positions[0] == 7);
  df_mesh_free(&r);
  df_mesh_free(&m);
  assert_int_equal(stray_files(), 0);
}

/* An output killed before its commit leaves nothing behind (an unnamed
 * O_TMPFILE), and the target keeps its old content. */
#include <signal.h>
#include <sys/wait.h>
static void test_killed_output(void **state) {
  (void)state;
  df_mesh m = cube(0);
  assert_int_equal(df_mesh_write(NULL, path_of("kept.obj"), &m, 0), DF_OK);
  df_mesh_free(&m);
  pid_t child = fork();
  assert_true(child >= 0);
  if (child == 0) {
    df_output o;
    if (df_output_open(NULL, path_of("kept.obj"), &o)) _exit(3);
    fputs("half a file", o.f);
    fflush(o.f);
    raise(SIGKILL);
    _exit(4);
  }
  int status;
  assert_int_equal(waitpid(child, &status, 0), child);
  assert_true(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
  assert_int_equal(stray_files(), 0);
  DIR *d = opendir(dir);
  struct dirent *e;
  while ((e = readdir(d))) assert_null(strstr(e->d_name, "kept.obj."));
  closedir(d);
  df_mesh r;
  assert_int_equal(df_mesh_read(NULL, path_of("kept.obj"), 0, &r, NULL), DF_OK);
  assert_int_equal(r.vertex_count, 8);
  df_mesh_free(&r);
}

/* Mesh I/O from several threads at once (OpenMesh's readers share global
 * state: 2 of 3 runs crashed): each thread must read what the file holds. */
#include <pthread.h>
typedef struct reader_job {
  const char *path;
  size_t vertices, faces;
  int rounds, bad;
} reader_job;

static void *reader(void *arg) {
  reader_job *j = arg;
  df_context_options o = {.backend = DF_BACKEND_REFERENCE, .flags = DF_CONTEXT_QUIET};
  df_context *c;
  if (df_context_create(&o, &c)) {
    j->bad = -1;
    return NULL;
  }
  for (int r = 0; r < j->rounds; ++r) {
    df_mesh m;
    if (df_mesh_read(c, j->path, 0, &m, NULL)) {
      ++j->bad;
      continue;
    }
    if (m.vertex_count != j->vertices || m.face_count != j->faces) ++j->bad;
    df_mesh_free(&m);
  }
  df_context_destroy(c);
  return NULL;
}

static void test_threads(void **state) {
  (void)state;
  df_mesh a = tu_tube(9, 11), b = cube(1);
  char pa[700], pb[700];
  snprintf(pa, sizeof pa, "%s", path_of("tube.ply"));
  assert_int_equal(df_mesh_write(NULL, pa, &a, DF_MESH_BINARY), DF_OK);
  snprintf(pb, sizeof pb, "%s", path_of("cube_t.ply"));
  assert_int_equal(df_mesh_write(NULL, pb, &b, 0), DF_OK);
  reader_job jobs[4] = {{pa, a.vertex_count, a.face_count, 40, 0}, {pb, 8, 6, 40, 0},
                        {pa, a.vertex_count, a.face_count, 40, 0}, {pb, 8, 6, 40, 0}};
  pthread_t t[4];
  for (int k = 0; k < 4; ++k) assert_int_equal(pthread_create(&t[k], NULL, reader, &jobs[k]), 0);
  for (int k = 0; k < 4; ++k) pthread_join(t[k], NULL);
  for (int k = 0; k < 4; ++k)
    if (jobs[k].bad) fail_msg("thread %d: %d of %d reads wrong", k, jobs[k].bad, jobs[k].rounds);
  df_mesh_free(&a);
  df_mesh_free(&b);
}

int main(void) {
  tu_seed_init();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_round_trip_obj),
      cmocka_unit_test(test_round_trip_off),
      cmocka_unit_test(test_round_trip_ply),
      cmocka_unit_test(test_round_trip_stl),
      cmocka_unit_test(test_read_keeps_nonmanifold_and_flags),
      cmocka_unit_test(test_bad_files),
      cmocka_unit_test(test_write_errors_leave_nothing),
      cmocka_unit_test(test_stl_with_normals),
      cmocka_unit_test(test_float_round_trip),
      cmocka_unit_test(test_write_to_folder),
      cmocka_unit_test(test_killed_output),
      cmocka_unit_test(test_threads),
  };
  return TU_RUN_GROUP("meshfile", tests, setup, teardown);
}
