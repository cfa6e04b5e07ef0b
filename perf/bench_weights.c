/* Skinning weights benchmark. Inverse distance weights for 1M points x 64
 * point handles against the bandwidth floor (the weights written once,
 * 256 MB, and the points read, over the triad measured in the same run;
 * wall time of df_weights, transfers included, median of 5 after a
 * warm-up). Biharmonic and bounded biharmonic weights on a wobbly tube of
 * about 50k vertices with 20 point handles at random vertices: time,
 * iterations, energy and the partition-of-unity error. With --peer-dir
 * DIR the tube (DIR/tube.obj) and the handles' vertex indices
 * (DIR/handles.txt) are written for perf/peer_bbw.py, libigl's bbw on the
 * same problem (perf/bench_weights.sh runs both and prints the ratios).
 *
 * --solver picks the k-harmonic and BBW solver (default: the library's,
 * the direct one).
 *
 *   bench_weights [--points N] [--rings R] [--solver direct|cg] [--csv FILE] [--peer-dir DIR] [--skip-idw]
 *                 [--idw-only] */
#include "deform.h"
#include "common.h"
#include "support/fixtures.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* The procedural cylinder's surface with a wobble: the radius varies with
 * the angle and the height, so no two rings are alike. */
static df_mesh wobbly_tube(uint32_t rings, uint32_t segments) {
  df_cylinder c;
  bench_check(df_cylinder_create(rings, segments, 0.5f, 2.0f, 1, 0.0f, &c), "cylinder");
  df_mesh m = {c.vertex_count, c.triangle_count, c.positions, NULL, malloc(4 * (c.triangle_count + 1)), c.triangles};
  c.positions = NULL, c.triangles = NULL;
  df_cylinder_free(&c);
  for (size_t f = 0; f <= m.face_count; ++f) m.face_offsets[f] = (uint32_t)(3 * f);
  for (size_t v = 0; v < m.vertex_count; ++v) {
    float *p = m.positions + 3 * v;
    const double th = atan2(p[2], p[0]), s = 1 + 0.15 * sin(5 * th) * sin(7 * p[1]) + 0.1 * sin(3 * p[1]);
    p[0] = (float)(p[0] * s), p[2] = (float)(p[2] * s);
  }
  return m;
}

static int write_peer(const char *dir, const df_mesh *m, const uint32_t *verts, uint32_t count) {
  char path[1024];
  snprintf(path, sizeof path, "%s/tube.obj", dir);
  FILE *f = fopen(path, "w");
  if (!f) return -1;
  for (size_t v = 0; v < m->vertex_count; ++v)
    fprintf(f, "v %.9g %.9g %.9g\n", m->positions[3 * v], m->positions[3 * v + 1], m->positions[3 * v + 2]);
  for (size_t t = 0; t < m->face_count; ++t)
    fprintf(f, "f %u %u %u\n", m->face_indices[3 * t] + 1, m->face_indices[3 * t + 1] + 1, m->face_indices[3 * t + 2] + 1);
  fclose(f);
  snprintf(path, sizeof path, "%s/handles.txt", dir);
  if (!(f = fopen(path, "w"))) return -1;
  for (uint32_t k = 0; k < count; ++k) fprintf(f, "%u\n", verts[k]);
  fclose(f);
  return 0;
}

int main(int argc, char **argv) {
  size_t n = 1000000;
  uint32_t rings = 250;
  const char *csv = NULL, *peer = NULL;
  int skip_idw = 0, idw_only = 0;
  df_weights_solver solver = DF_WEIGHTS_SOLVER_AUTO;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--points") && i + 1 < argc)
      n = strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--rings") && i + 1 < argc)
      rings = (uint32_t)strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--csv") && i + 1 < argc)
      csv = argv[++i];
    else if (!strcmp(argv[i], "--peer-dir") && i + 1 < argc)
      peer = argv[++i];
    else if (!strcmp(argv[i], "--solver") && i + 1 < argc && (!strcmp(argv[i + 1], "direct") || !strcmp(argv[i + 1], "cg")))
      solver = !strcmp(argv[++i], "cg") ? DF_WEIGHTS_SOLVER_CG : DF_WEIGHTS_SOLVER_DIRECT;
    else if (!strcmp(argv[i], "--skip-idw"))
      skip_idw = 1;
    else if (!strcmp(argv[i], "--idw-only"))
      idw_only = 1;
    else {
      fprintf(stderr, "usage: bench_weights [--points N] [--rings R] [--solver direct|cg] [--csv FILE] [--peer-dir DIR] "
                      "[--skip-idw] [--idw-only]\n");
      return 2;
    }
  }
  if (n < 1 || rings < 4) return 2;
  df_context *cl;
  df_context_options oc = {DF_BACKEND_OPENCL, NULL, DF_CONTEXT_QUIET};
  bench_check(df_context_create(&oc, &cl), "OpenCL context");
  const int threads = (int)sysconf(_SC_NPROCESSORS_ONLN);
  const double triad = triad_gbps(threads, (size_t)1 << 24);
  printf("device: %s\ntriad %.1f GB/s (%d threads)\n", df_context_device_name(cl), triad, threads);
  FILE *f = csv ? fopen(csv, "w") : NULL;
  if (f) fprintf(f, "case,vertices,handles,ms,floor_ms,x_floor,iterations,energy,partition_error\n");
  if (!skip_idw) {
    const uint32_t H = 64;
    df_mesh pts = {n, 0, malloc(12 * n), NULL, NULL, NULL};
    float *hp = malloc(12 * H), *w = malloc(sizeof(float) * n * H);
    if (!pts.positions || !hp || !w) return 1;
    for (size_t i = 0; i < 3 * n; ++i) pts.positions[i] = (float)(((i * 2654435761u) % 100003) / 100003.0);
    for (uint32_t k = 0; k < 3 * H; ++k) hp[k] = (float)(((k * 40503u + 17) % 1009) / 1009.0);
    df_weight_handles h;
    bench_check(df_weight_handles_from_points(cl, hp, H, &h), "handles");
    const df_weights_desc d = {&pts, &h, DF_WEIGHTS_IDW, 0, 0, 0, 0, 0, NULL, DF_WEIGHTS_SOLVER_AUTO};
    df_weights_report rep;
    bench_check(df_weights(cl, &d, w, &rep), "IDW warm-up");
    double t[5];
    for (int r = 0; r < 5; ++r) {
      const double t0 = now_ms();
      bench_check(df_weights(cl, &d, w, &rep), "IDW");
      t[r] = now_ms() - t0;
    }
    const double ms = median(t, 5), bytes = 4.0 * H * n + 12.0 * n, floor_ms = bytes / (triad * 1e6);
    printf("IDW %zu points x %u handles: %.1f ms (transfers included), floor %.1f ms (%.0f MB at the triad): %.2fx\n", n,
           H, ms, floor_ms, bytes / 1e6, ms / floor_ms);
    if (f) fprintf(f, "idw,%zu,%u,%.3f,%.3f,%.3f,,,%.3g\n", n, H, ms, floor_ms, ms / floor_ms, rep.partition_error);
    df_weight_handles_free(&h);
    free(pts.positions), free(hp), free(w);
  }
  if (idw_only) {
    if (f) fclose(f);
    df_context_destroy(cl);
    return 0;
  }
  df_mesh m = wobbly_tube(rings, 200);
  const size_t nv = m.vertex_count;
  const uint32_t H = 20;
  uint32_t verts[20];
  uint64_t s = 12345;
  for (uint32_t k = 0; k < H; ++k) {
    int dup;
    do {
      s = s * 6364136223846793005u + 1442695040888963407u;
      verts[k] = (uint32_t)((s >> 33) % nv);
      dup = 0;
      for (uint32_t q = 0; q < k; ++q) dup |= verts[q] == verts[k];
    } while (dup);
  }
  float hp[60];
  for (uint32_t k = 0; k < H; ++k) memcpy(hp + 3 * k, m.positions + 3 * (size_t)verts[k], 12);
  if (peer && write_peer(peer, &m, verts, H)) {
    fprintf(stderr, "bench_weights: cannot write %s\n", peer);
    return 1;
  }
  df_weight_handles h;
  bench_check(df_weight_handles_from_points(cl, hp, H, &h), "handles");
  float *w = malloc(sizeof(float) * nv * H);
  if (!w) return 1;
  static const struct {
    const char *name;
    df_weights_method method;
  } cases[] = {{"biharmonic", DF_WEIGHTS_BIHARMONIC}, {"bbw", DF_WEIGHTS_BBW}};
  for (int c = 0; c < 2; ++c) {
    const df_weights_desc d = {&m, &h, cases[c].method, 0, 0, 0, 0, 0, NULL, solver};
    df_weights_report rep;
    const double t0 = now_ms();
    bench_check(df_weights(cl, &d, w, &rep), cases[c].name);
    const double ms = now_ms() - t0;
    printf("%s, %zu vertices x %u handles: %.0f ms, weights in [%.3g, %.3g], rows sum to 1 within %.2g, energy %.9g",
           cases[c].name, nv, H, ms, rep.min_weight, rep.max_weight, rep.partition_error, rep.energy);
    if (cases[c].method == DF_WEIGHTS_BBW)
      printf("; ADMM %d iterations, residuals %.2g / %.2g, rho %.3g, CG %d at most", rep.outer_iterations,
             rep.primal_residual, rep.dual_residual, rep.rho, rep.solver_iterations);
    else
      printf("; residual %.2g, CG %d iterations at most", rep.solver_residual, rep.solver_iterations);
    printf("\n");
    if (f)
      fprintf(f, "%s,%zu,%u,%.1f,,,%d,%.9g,%.3g\n", cases[c].name, nv, H, ms,
              cases[c].method == DF_WEIGHTS_BBW ? rep.outer_iterations : rep.solver_iterations, rep.energy,
              rep.partition_error);
  }
  if (f) fclose(f);
  free(w);
  df_weight_handles_free(&h);
  df_mesh_free(&m);
  df_context_destroy(cl);
  return 0;
}
