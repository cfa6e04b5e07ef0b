/* Cage coordinates benchmark: 3D mean value weights of 100k points inside a
 * UV-sphere cage of about 1 000 triangles, the device kernel against a
 * straightforward OpenMP SIMD C loop of the same formula (the peer a user
 * would write; gcc -O3 -march=native -fopenmp, double like the kernel on
 * PoCL), and the per-frame product x = W c against its floor (the weights
 * read once, positions out); then harmonic coordinates on a 64-cell grid
 * for a ~200-vertex cage against CHOLMOD (when built with it) factoring
 * the same grid Laplacian and solving all right-hand sides.
 *
 *   bench_cage [--points N] [--rings R] [--csv FILE] [--threads T] */
#include "deform.h"
#include "common.h"
#include "space/space.h"
#ifdef HAVE_CHOLMOD
#include <cholmod.h>
#endif

#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* A UV sphere of radius 1: R rings (poles included), 2R segments. */
static df_mesh sphere(uint32_t R) {
  const uint32_t S = 2 * R, nv = 2 + (R - 1) * S, nf = 2 * S * (R - 1);
  df_mesh m = {nv, nf, malloc(12 * (size_t)nv), NULL, malloc(4 * ((size_t)nf + 1)), malloc(12 * (size_t)nf)};
  float *p = m.positions;
  p[0] = 0, p[1] = 0, p[2] = -1;
  for (uint32_t r = 1; r < R; ++r)
    for (uint32_t s = 0; s < S; ++s) {
      const double th = M_PI * r / R, ph = 2 * M_PI * s / S;
      float *q = p + 3 * (1 + (size_t)(r - 1) * S + s);
      q[0] = (float)(sin(th) * cos(ph)), q[1] = (float)(sin(th) * sin(ph)), q[2] = (float)-cos(th);
    }
  p[3 * (nv - 1)] = 0, p[3 * (nv - 1) + 1] = 0, p[3 * (nv - 1) + 2] = 1;
  uint32_t *f = m.face_indices, k = 0;
#define V(r, s) (1 + ((r)-1) * S + ((s) % S))
  for (uint32_t s = 0; s < S; ++s) f[k++] = 0, f[k++] = V(1, s + 1), f[k++] = V(1, s); /* outward: -z cap */
  for (uint32_t r = 1; r + 1 < R; ++r)
    for (uint32_t s = 0; s < S; ++s) {
      f[k++] = V(r, s), f[k++] = V(r, s + 1), f[k++] = V(r + 1, s + 1);
      f[k++] = V(r, s), f[k++] = V(r + 1, s + 1), f[k++] = V(r + 1, s);
    }
  for (uint32_t s = 0; s < S; ++s) f[k++] = nv - 1, f[k++] = V(R - 1, s), f[k++] = V(R - 1, s + 1);
#undef V
  for (uint32_t i = 0; i <= nf; ++i) m.face_offsets[i] = 3 * i;
  return m;
}

/* The peer: Ju, Schaefer & Warren's robust evaluation, a point per
 * iteration, the faces in an inner loop the compiler may vectorise. */
static void peer_mvc(const float *pts, size_t n, const df_mesh *cage, float *w) {
  const size_t nc = cage->vertex_count, nf = cage->face_count;
  const float *v = cage->positions;
  const uint32_t *t = cage->face_indices;
#pragma omp parallel for schedule(static)
  for (size_t p = 0; p < n; ++p) {
    double x[3] = {pts[3 * p], pts[3 * p + 1], pts[3 * p + 2]}, sum = 0;
    float *row = w + p * nc;
    memset(row, 0, sizeof(float) * nc);
#pragma omp simd reduction(+ : sum)
    for (size_t f = 0; f < nf; ++f) {
      double d[3], u[3][3], th[3], h = 0, c[3], s[3];
      for (int i = 0; i < 3; ++i) {
        const float *q = v + 3 * t[3 * f + i];
        double e[3] = {q[0] - x[0], q[1] - x[1], q[2] - x[2]};
        d[i] = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        for (int k = 0; k < 3; ++k) u[i][k] = e[k] / d[i];
      }
      for (int i = 0; i < 3; ++i) {
        const double *a = u[(i + 1) % 3], *b = u[(i + 2) % 3];
        const double l =
            sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
        th[i] = 2 * asin(fmin(1, l / 2)), h += th[i] / 2;
      }
      const double det = u[0][0] * (u[1][1] * u[2][2] - u[1][2] * u[2][1]) -
                         u[0][1] * (u[1][0] * u[2][2] - u[1][2] * u[2][0]) +
                         u[0][2] * (u[1][0] * u[2][1] - u[1][1] * u[2][0]);
      for (int i = 0; i < 3; ++i) {
        const double sa = sin(th[(i + 1) % 3]), sb = sin(th[(i + 2) % 3]);
        c[i] = 2 * sin(h) * sin(h - th[i]) / (sa * sb) - 1, s[i] = det / (sa * sb);
      }
      for (int i = 0; i < 3; ++i) {
        const int a = (i + 1) % 3, b = (i + 2) % 3;
        const double wi = (th[i] - c[a] * th[b] - c[b] * th[a]) / (d[i] * sin(th[a]) * s[b]);
        sum += wi;
#pragma omp atomic
        row[t[3 * f + i]] += (float)wi;
      }
    }
    for (size_t j = 0; j < nc; ++j) row[j] = (float)(row[j] / sum);
  }
}

int main(int argc, char **argv) {
  size_t n = 100000;
  uint32_t R = 16;
  const char *csv = NULL;
  int threads = (int)sysconf(_SC_NPROCESSORS_ONLN);
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--points") && i + 1 < argc)
      n = strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--rings") && i + 1 < argc)
      R = (uint32_t)strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--csv") && i + 1 < argc)
      csv = argv[++i];
    else if (!strcmp(argv[i], "--threads") && i + 1 < argc)
      threads = atoi(argv[++i]);
    else {
      fprintf(stderr, "usage: bench_cage [--points N] [--rings R] [--csv FILE] [--threads T]\n");
      return 2;
    }
  }
  if (n < 1 || R < 3 || R > 64 || threads < 1 || threads > 64) return 2;
  omp_set_num_threads(threads);
  df_context *cl;
  df_context_options oc = {DF_BACKEND_OPENCL, NULL, DF_CONTEXT_QUIET};
  bench_check(df_context_create(&oc, &cl), "OpenCL context");
  df_mesh cage = sphere(R);
  const size_t nc = cage.vertex_count;
  float *p = malloc(12 * n), *wd = malloc(sizeof(float) * n * nc), *wp = malloc(sizeof(float) * n * nc),
        *out = malloc(12 * n);
  for (size_t i = 0; i < n; ++i) { /* inside the ball of radius 0.95, scattered */
    double x[3], r2;
    size_t k = i;
    do {
      for (int c = 0; c < 3; ++c)
        k = k * 6364136223846793005u + 1442695040888963407u, x[c] = 1.9 * ((k >> 11) * 0x1.0p-53) - 0.95;
      r2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
    } while (r2 > 0.9);
    for (int c = 0; c < 3; ++c) p[3 * i + c] = (float)x[c];
  }
  const double triad = triad_gbps(threads, (size_t)1 << 24);
  printf("device: %s\ntriad %.1f GB/s (%d threads); cage %zu vertices, %zu triangles; %zu points\n",
         df_context_device_name(cl), triad, threads, nc, cage.face_count, n);
  const df_cage_desc d = {&cage, 3, DF_CAGE_MEAN_VALUE, n, DF_VIEW(p, 3 * n), 0, 0};
  df_cage *cg;
  bench_check(df_cage_create(cl, &d, &cg), "cage create (warm-up: kernel builds)");
  df_cage_destroy(cg);
  double wk[3];
  for (int r = 0; r < 3; ++r) {
    bench_check(df_cage_create(cl, &d, &cg), "cage create");
    df_cage_info info;
    df_cage_get_info(cg, &info);
    wk[r] = info.weights_ms;
    if (r < 2) df_cage_destroy(cg);
  }
  df_cage_weights(cg, wd, n * nc);
  double pt[3];
  for (int r = 0; r < 3; ++r) {
    const double t0 = now_ms();
    peer_mvc(p, n, &cage, wp);
    pt[r] = now_ms() - t0;
  }
  double diff = 0;
  for (size_t i = 0; i < n * nc; ++i) diff = fmax(diff, fabs((double)wd[i] - wp[i]));
  const double kms = median(wk, 3), pms = median(pt, 3), pairs = (double)n * (double)cage.face_count;
  printf(
      "mean value weights: libdeform %.1f ms (%.2f G point-face pairs/s, the upload and read-back included), "
      "OpenMP SIMD peer %.1f ms (%.2f G/s): %.2fx the peer; max weight difference %.1e\n",
      kms, pairs / (kms * 1e6), pms, pairs / (pms * 1e6), pms / kms, diff);
  /* the per-frame product */
  float *moved = malloc(12 * nc);
  for (size_t j = 0; j < 3 * nc; ++j) moved[j] = cage.positions[j] * (j % 3 == 2 ? 1.3f : 0.9f);
  double k[15];
  for (int r = -1; r < 15; ++r) {
    bench_check(df_cage_run(cg, &(df_cage_input){DF_VIEW(moved, 3 * nc)}, &(df_cage_output){DF_VIEW_MUT(out, 3 * n)}),
                "cage run");
    df_cage_info info;
    df_cage_get_info(cg, &info);
    if (r >= 0) k[r] = info.last_kernel_ms;
  }
  const double run_ms = median(k, 15), bytes = 4.0 * (double)n * (double)nc + 12.0 * (double)n,
               floor_ms = bytes / (triad * 1e9) * 1e3;
  printf("per frame x = W c: kernel %.3f ms, %.1f MB of weights read, floor %.3f ms: %.2fx the floor\n", run_ms,
         bytes / 1e6, floor_ms, run_ms / floor_ms);
  if (csv) {
    FILE *f = fopen(csv, "w");
    if (f) {
      fprintf(f, "points,cage_vertices,cage_faces,weights_ms,peer_ms,x_peer,run_ms,floor_ms,x_floor,triad_gbps\n");
      fprintf(f, "%zu,%zu,%zu,%.2f,%.2f,%.3f,%.4f,%.4f,%.3f,%.2f\n", n, nc, cage.face_count, kms, pms, pms / kms,
              run_ms, floor_ms, run_ms / floor_ms, triad);
      fclose(f);
    }
  }
  df_cage_destroy(cg);
  free(p), free(wd), free(wp), free(out), free(moved);
  df_mesh_free(&cage);
  /* harmonic coordinates: ours in full (grid, boundary, solves, lookup) */
  df_mesh hc = sphere(11);
  const size_t hn = 20000;
  float *hp = malloc(12 * hn);
  for (size_t i = 0; i < hn; ++i)
    for (int c = 0; c < 3; ++c) hp[3 * i + c] = (float)(0.5 * sin(1.3 * (double)i + 2.1 * c) * cos(0.7 * (double)i));
  const df_cage_desc hd = {&hc, 3, DF_CAGE_HARMONIC, hn, DF_VIEW(hp, 3 * hn), 0, 64};
  double t0 = now_ms();
  bench_check(df_cage_create(cl, &hd, &cg), "harmonic coordinates");
  const double hms = now_ms() - t0;
  df_cage_info hi;
  df_cage_get_info(cg, &hi);
  df_cage_destroy(cg);
  printf("harmonic coordinates, %zu cage vertices, %u x %u x %u cells (%zu unknowns), %zu points: %.0f ms in all "
         "(%d CG iterations at most, residual %.1e)\n",
         hc.vertex_count, hi.grid_dims[0], hi.grid_dims[1], hi.grid_dims[2], hi.grid_unknowns, hn, hms,
         hi.solver_iterations, hi.solver_residual);
#ifdef HAVE_CHOLMOD
  {
    df_csr L;
    df_harmonic_report hr;
    bench_check(df_harmonic_laplacian(cl, &hc, 64, &L, &hr), "the grid Laplacian");
    cholmod_common cc;
    cholmod_start(&cc);
    const size_t un = L.rows;
    size_t lower = 0;
    for (size_t i = 0; i < un; ++i)
      for (uint32_t e = L.row_offsets[i]; e < L.row_offsets[i + 1]; ++e) lower += L.col_indices[e] >= i;
    cholmod_sparse *A = cholmod_allocate_sparse(un, un, lower, 1, 1, -1, CHOLMOD_REAL, &cc);
    int *cp = A->p, *ri = A->i;
    double *ax = A->x;
    size_t q = 0;
    for (size_t i = 0; i < un; ++i) { /* column i of the lower triangle: row i's entries with col >= i */
      cp[i] = (int)q;
      for (uint32_t e = L.row_offsets[i]; e < L.row_offsets[i + 1]; ++e)
        if (L.col_indices[e] >= i) ri[q] = (int)L.col_indices[e], ax[q] = L.values[e], ++q;
    }
    cp[un] = (int)q;
    t0 = now_ms();
    cholmod_factor *F = cholmod_analyze(A, &cc);
    cholmod_factorize(A, F, &cc);
    const double fms = now_ms() - t0;
    cholmod_dense *B = cholmod_ones(un, hc.vertex_count, CHOLMOD_REAL, &cc);
    t0 = now_ms();
    cholmod_dense *X = cholmod_solve(CHOLMOD_A, F, B, &cc);
    const double sms = now_ms() - t0;
    printf("CHOLMOD on the same Laplacian: factor %.0f ms, %zu right-hand sides %.0f ms, %.0f ms in all: ours is %.2fx "
           "its time (the grid and lookup included in ours only)\n",
           fms, hc.vertex_count, sms, fms + sms, hms / (fms + sms));
    cholmod_free_dense(&X, &cc), cholmod_free_dense(&B, &cc), cholmod_free_factor(&F, &cc), cholmod_free_sparse(&A, &cc);
    cholmod_finish(&cc);
    df_csr_free(&L);
  }
#else
  printf("CHOLMOD peer: not built (make perf installs libsuitesparse-dev)\n");
#endif
  free(hp), df_mesh_free(&hc);
  df_context_destroy(cl);
  return 0;
}
