/* Harmonic coordinates (Joshi et al. 2007) on a regular grid: the cage's
 * interior nodes are the unknowns of the 7-point Laplacian, the nodes next
 * to the cage (outside, within one node of an interior one) hold the
 * cage's piecewise-linear hat functions at their closest cage point, and
 * each cage vertex's coordinate is the harmonic function with its hat as
 * boundary values. Solved three right-hand sides at a time with the
 * project's multigrid-preconditioned CG (on the device on OpenCL), then
 * interpolated trilinearly at the points. Partition of unity holds to the
 * solver's tolerance (the constant 1 solves the sum of the systems) and
 * the discrete maximum principle keeps every weight in [0, 1]; linear
 * precision holds to about the grid spacing (the boundary nodes sit up to
 * one spacing off the cage). */
#include "space/space.h"
#include "solve/spmat.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct grid_t {
  double origin[3], h;
  size_t nx, ny, nz; /* nodes per axis */
} grid_t;

static size_t node_of(const grid_t *g, size_t i, size_t j, size_t k) { return (k * g->ny + j) * g->nx + i; }

/* Inside by ray parity along +x per (j, k) row (the ray nudged off the grid
 * lines so that it misses edges and vertices). */
static void classify(const grid_t *g, const df_mesh *m, uint8_t *inside, double *xs) {
  const double dy = 1.3e-7 * g->h, dz = 2.9e-7 * g->h;
  for (size_t k = 0; k < g->nz; ++k)
    for (size_t j = 0; j < g->ny; ++j) {
      const double y = g->origin[1] + (double)j * g->h + dy, z = g->origin[2] + (double)k * g->h + dz;
      size_t nx = 0;
      for (size_t f = 0; f < m->face_count; ++f) {
        const float *a = m->positions + 3 * m->face_indices[3 * f], *b = m->positions + 3 * m->face_indices[3 * f + 1],
                    *c = m->positions + 3 * m->face_indices[3 * f + 2];
        const double d = (b[1] - a[1]) * (c[2] - a[2]) - (b[2] - a[2]) * (c[1] - a[1]);
        if (d == 0) continue;
        const double u = ((b[1] - y) * (c[2] - z) - (b[2] - z) * (c[1] - y)) / d;
        const double v = ((c[1] - y) * (a[2] - z) - (c[2] - z) * (a[1] - y)) / d;
        const double t = 1 - u - v;
        if (u < 0 || v < 0 || t < 0) continue;
        xs[nx++] = u * a[0] + v * b[0] + t * c[0];
      }
      for (size_t i = 0; i < g->nx; ++i) {
        const double x = g->origin[0] + (double)i * g->h;
        size_t before = 0;
        for (size_t q = 0; q < nx; ++q) before += xs[q] < x;
        inside[node_of(g, i, j, k)] = before % 2;
      }
    }
}

/* The closest point of triangle (a, b, c) to p as barycentric weights
 * (Ericson, Real-Time Collision Detection 5.1.5); its squared distance. */
static double closest_on_triangle(const double *p, const double *a, const double *b, const double *c, double w[3]) {
  double ab[3], ac[3], ap[3];
  for (int k = 0; k < 3; ++k) ab[k] = b[k] - a[k], ac[k] = c[k] - a[k], ap[k] = p[k] - a[k];
#define DOT(x, y) ((x)[0] * (y)[0] + (x)[1] * (y)[1] + (x)[2] * (y)[2])
  const double d1 = DOT(ab, ap), d2 = DOT(ac, ap);
  double u, v, t;
  if (d1 <= 0 && d2 <= 0) {
    u = 1, v = 0, t = 0;
  } else {
    double bp[3], cp[3];
    for (int k = 0; k < 3; ++k) bp[k] = p[k] - b[k], cp[k] = p[k] - c[k];
    const double d3 = DOT(ab, bp), d4 = DOT(ac, bp), d5 = DOT(ab, cp), d6 = DOT(ac, cp);
    const double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
    if (d3 >= 0 && d4 <= d3)
      u = 0, v = 1, t = 0;
    else if (d6 >= 0 && d5 <= d6)
      u = 0, v = 0, t = 1;
    else if (vc <= 0 && d1 >= 0 && d3 <= 0)
      v = d1 / (d1 - d3), u = 1 - v, t = 0;
    else if (vb <= 0 && d2 >= 0 && d6 <= 0)
      t = d2 / (d2 - d6), u = 1 - t, v = 0;
    else if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0)
      t = (d4 - d3) / ((d4 - d3) + (d5 - d6)), v = 1 - t, u = 0;
    else {
      const double den = 1 / (va + vb + vc);
      v = vb * den, t = vc * den, u = 1 - v - t;
    }
  }
  w[0] = u, w[1] = v, w[2] = t;
  double q[3];
  for (int k = 0; k < 3; ++k) q[k] = u * a[k] + v * b[k] + t * c[k] - p[k];
  return DOT(q, q);
#undef DOT
}

/* The grid, the Laplacian and the solves; with L_out set, stops after the
 * Laplacian and hands it over (the benchmark's peer factors it). */
static df_status harmonic(df_context *ctx, const df_mesh *m, uint32_t cells, const float *pts, size_t n, float *w,
                          df_harmonic_report *rep, df_csr *L_out) {
  const size_t nc = m->vertex_count, nf = m->face_count;
  grid_t g;
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < nc; ++i)
    for (int k = 0; k < 3; ++k)
      lo[k] = fmin(lo[k], m->positions[3 * i + k]), hi[k] = fmax(hi[k], m->positions[3 * i + k]);
  const double ext = fmax(hi[0] - lo[0], fmax(hi[1] - lo[1], hi[2] - lo[2]));
  g.h = ext / cells;
  size_t dims[3];
  for (int k = 0; k < 3; ++k) {
    g.origin[k] = lo[k] - 1.5 * g.h; /* a node layer outside the cage on every side */
    dims[k] = (size_t)ceil((hi[k] - lo[k]) / g.h) + 3;
  }
  g.nx = dims[0] + 1, g.ny = dims[1] + 1, g.nz = dims[2] + 1;
  const size_t G = g.nx * g.ny * g.nz;
  memset(rep, 0, sizeof *rep);
  for (int k = 0; k < 3; ++k) rep->dims[k] = (uint32_t)dims[k];
  df_status st = DF_OK;
  uint8_t *inside = calloc(G, 1), *bnd = calloc(G, 1);
  uint32_t *unk = malloc(sizeof(uint32_t) * G), *bidx = malloc(sizeof(uint32_t) * G * 3);
  double *bw = malloc(sizeof(double) * G * 3), *xs = malloc(sizeof(double) * (nf ? nf : 1));
  df_csr L = {0};
  double *b = NULL, *x = NULL;
  df_spmat *sp = NULL;
  if (!inside || !bnd || !unk || !bidx || !bw || !xs) goto nomem;
  classify(&g, m, inside, xs);
  /* unknowns; boundary nodes: outside with an interior node among the 26 around */
  size_t nu = 0, nb = 0;
  for (size_t k = 0; k < g.nz; ++k)
    for (size_t j = 0; j < g.ny; ++j)
      for (size_t i = 0; i < g.nx; ++i) {
        const size_t id = node_of(&g, i, j, k);
        unk[id] = inside[id] ? (uint32_t)nu++ : UINT32_MAX;
        if (inside[id]) continue;
        for (int dk = -1; dk <= 1 && !bnd[id]; ++dk)
          for (int dj = -1; dj <= 1 && !bnd[id]; ++dj)
            for (int di = -1; di <= 1 && !bnd[id]; ++di) {
              const long a = (long)i + di, bb = (long)j + dj, c = (long)k + dk;
              if (a < 0 || bb < 0 || c < 0 || a >= (long)g.nx || bb >= (long)g.ny || c >= (long)g.nz) continue;
              if (inside[node_of(&g, (size_t)a, (size_t)bb, (size_t)c)]) bnd[id] = 1;
            }
        if (!bnd[id]) continue;
        ++nb;
        /* the cage's hat functions at the node's closest cage point */
        const double p[3] = {g.origin[0] + (double)i * g.h, g.origin[1] + (double)j * g.h,
                             g.origin[2] + (double)k * g.h};
        double best = INFINITY;
        for (size_t f = 0; f < nf; ++f) {
          double va[3], vb[3], vc[3], bc[3];
          for (int q = 0; q < 3; ++q)
            va[q] = m->positions[3 * m->face_indices[3 * f] + (size_t)q],
            vb[q] = m->positions[3 * m->face_indices[3 * f + 1] + (size_t)q],
            vc[q] = m->positions[3 * m->face_indices[3 * f + 2] + (size_t)q];
          const double d2 = closest_on_triangle(p, va, vb, vc, bc);
          if (d2 < best) {
            best = d2;
            for (int q = 0; q < 3; ++q)
              bidx[3 * id + (size_t)q] = m->face_indices[3 * f + (size_t)q], bw[3 * id + (size_t)q] = bc[q];
          }
        }
      }
  rep->unknowns = nu, rep->boundary = nb;
  if (nu == 0) {
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                 "df_cage_create: harmonic coordinates: no grid node inside the cage (grid %u)", cells);
    goto done;
  }
  /* the 7-point Laplacian over the unknowns */
  L.rows = L.cols = nu;
  L.row_offsets = malloc(sizeof(uint32_t) * (nu + 1));
  L.col_indices = malloc(sizeof(uint32_t) * nu * 7);
  L.values = malloc(sizeof(double) * nu * 7);
  b = malloc(sizeof(double) * nu * 3), x = malloc(sizeof(double) * nu * 3);
  if (!L.row_offsets || !L.col_indices || !L.values || !b || !x) goto nomem;
  static const int nb6[6][3] = {{0, 0, -1}, {0, -1, 0}, {-1, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  size_t nnz = 0;
  for (size_t k = 0; k < g.nz; ++k)
    for (size_t j = 0; j < g.ny; ++j)
      for (size_t i = 0; i < g.nx; ++i) {
        const size_t id = node_of(&g, i, j, k);
        if (!inside[id]) continue;
        L.row_offsets[unk[id]] = (uint32_t)nnz;
        /* ascending columns: -z, -y, -x, the diagonal, +x, +y, +z */
        for (int q = 0; q < 6; ++q) {
          if (q == 3) L.col_indices[nnz] = unk[id], L.values[nnz++] = 6;
          const size_t nid = node_of(&g, i + (size_t)nb6[q][0], j + (size_t)nb6[q][1], k + (size_t)nb6[q][2]);
          if (inside[nid]) L.col_indices[nnz] = unk[nid], L.values[nnz++] = -1;
        }
      }
  L.row_offsets[nu] = (uint32_t)nnz;
  if (L_out) {
    *L_out = L, L = (df_csr){0};
    goto done;
  }
  if (ctx->backend == DF_BACKEND_OPENCL && (st = df_spmat_create(ctx, &L, 0, &sp))) goto done;
  const df_solve_options so = {DF_SOLVE_PCG_AMG, 2000, 1e-7, 0, 0, 0};
  for (size_t i0 = 0; i0 < nc && !st; i0 += 3) {
    memset(b, 0, sizeof(double) * nu * 3);
    for (size_t k = 0; k < g.nz; ++k)
      for (size_t j = 0; j < g.ny; ++j)
        for (size_t i = 0; i < g.nx; ++i) {
          const size_t id = node_of(&g, i, j, k);
          if (!inside[id]) continue;
          for (int q = 0; q < 6; ++q) {
            const size_t nid = node_of(&g, i + (size_t)nb6[q][0], j + (size_t)nb6[q][1], k + (size_t)nb6[q][2]);
            if (inside[nid]) continue; /* a boundary node (26-neighbourhood covers the 6) */
            for (int e = 0; e < 3; ++e) {
              const size_t cv = bidx[3 * nid + (size_t)e];
              if (cv >= i0 && cv < i0 + 3) b[3 * unk[id] + (cv - i0)] += bw[3 * nid + (size_t)e];
            }
          }
        }
    memset(x, 0, sizeof(double) * nu * 3);
    df_solve_report sr;
    st = sp ? df_spmat_solve(sp, &L, b, x, &so, &sr) : df_solve_reference(ctx, &L, b, x, &so, &sr);
    if (st) break;
    if (sr.iterations > rep->max_iterations) rep->max_iterations = sr.iterations;
    rep->max_residual = fmax(rep->max_residual, sr.true_residual);
    /* trilinear lookup at the points for these (up to) three vertices */
    for (size_t p = 0; p < n; ++p) {
      double f[3];
      size_t c0[3];
      for (int a = 0; a < 3; ++a) {
        const double t = (pts[3 * p + (size_t)a] - g.origin[a]) / g.h;
        size_t ci = t < 0 ? 0 : (size_t)t;
        const size_t nmax = a == 0 ? g.nx : a == 1 ? g.ny : g.nz;
        if (ci > nmax - 2) ci = nmax - 2;
        c0[a] = ci, f[a] = t - (double)ci;
      }
      for (size_t e = 0; e < 3 && i0 + e < nc; ++e) {
        double acc = 0;
        for (int q = 0; q < 8; ++q) {
          const size_t i = c0[0] + (q & 1), j = c0[1] + ((q >> 1) & 1), k = c0[2] + ((q >> 2) & 1);
          const double tw =
              ((q & 1) ? f[0] : 1 - f[0]) * (((q >> 1) & 1) ? f[1] : 1 - f[1]) * (((q >> 2) & 1) ? f[2] : 1 - f[2]);
          const size_t id = node_of(&g, i, j, k);
          double val = 0;
          if (inside[id])
            val = x[3 * unk[id] + e];
          else if (bnd[id])
            for (int s = 0; s < 3; ++s)
              if (bidx[3 * id + (size_t)s] == i0 + e) val += bw[3 * id + (size_t)s];
          acc += tw * val;
        }
        w[p * nc + i0 + e] = (float)acc;
      }
    }
  }
  goto done;
nomem:
  st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_cage_create: harmonic coordinates: out of memory for a %zu-node grid", G);
done:
  df_spmat_destroy(sp);
  df_csr_free(&L);
  free(inside), free(bnd), free(unk), free(bidx), free(bw), free(xs), free(b), free(x);
  return st;
}

df_status df_harmonic_coords(df_context *ctx, const df_mesh *cage, uint32_t grid, const float *pts, size_t n, float *w,
                             df_harmonic_report *report) {
  return harmonic(ctx, cage, grid, pts, n, w, report, NULL);
}

df_status df_harmonic_laplacian(df_context *ctx, const df_mesh *cage, uint32_t grid, df_csr *L, df_harmonic_report *report) {
  return harmonic(ctx, cage, grid, NULL, 0, NULL, report, L);
}
