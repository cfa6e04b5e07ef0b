/* Geodesic distance by the heat method (Crane, Weischedel & Wardetzky
 * 2013): deform.h's df_geodesic. The three systems are factored once by
 * solve/supernodal.c over ref/cholesky.c's order (why not CG: deform.h);
 * a run is per-face gradients and per-vertex divergences around the
 * triangular solves. */
#include "weights/weights.h"
#include "ref/cholesky.h"
#include "solve/spmat.h"
#include "solve/supernodal.h"

#include <math.h>

struct df_geodesic {
  df_context *ctx;
  size_t n, faces;
  double t, h;
  double *grad;     /* faces x 9: grad u = sum_c u_c grad[9 f + 3 c ..] (0 on a degenerate face) */
  double *cot;      /* faces x 3: the cotangent at each corner, clamped as the Laplacian's */
  float *positions; /* n x 3 */
  uint32_t *tri;    /* faces x 3 */
  uint32_t *comp;   /* n: component */
  uint32_t *pin;    /* n: the Poisson system's row, UINT32_MAX for a component's pinned first vertex */
  uint32_t *inner;  /* n: the Dirichlet system's row, UINT32_MAX on the boundary; NULL: none */
  size_t components, pinned_rows, inner_rows;
  df_ref_cholesky heat, heat_inner, poisson;
};

df_status df_weights_surface_topology(df_context *ctx, const char *who, const char *need, const df_mesh *m,
                                      df_topology *t) {
  df_status st = df_mesh_topology(ctx, m, t);
  if (st) return st;
  if (t->nonmanifold_edges)
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                 "%s: edge %u-%u has more than two faces (%zu such edges): %s needs a manifold surface", who,
                 t->edges[2 * t->first_nonmanifold_edge], t->edges[2 * t->first_nonmanifold_edge + 1],
                 t->nonmanifold_edges, need);
  else if (t->isolated_vertices)
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                 "%s: vertex %zu is in no face (%zu such vertices): %s needs every vertex on the surface", who,
                 t->first_isolated_vertex, t->isolated_vertices, need);
  if (st) df_topology_free(t);
  return st;
}

void df_geodesic_destroy(df_geodesic *g) {
  if (!g) return;
  free(g->grad), free(g->cot), free(g->positions), free(g->tri), free(g->comp), free(g->pin), free(g->inner);
  df_ref_cholesky_free(&g->heat), df_ref_cholesky_free(&g->heat_inner), df_ref_cholesky_free(&g->poisson);
  free(g);
}

/* The rows and columns of a that map[] keeps (map: old -> new or UINT32_MAX). */
static int submatrix(const df_csr *a, const uint32_t *map, size_t m, df_ref_csr *out) {
  memset(out, 0, sizeof *out);
  out->rows = out->cols = m;
  out->row_offsets = malloc(sizeof(uint32_t) * (m + 1));
  out->col_indices = malloc(sizeof(uint32_t) * (a->row_offsets[a->rows] + 1));
  out->values = malloc(sizeof(double) * (a->row_offsets[a->rows] + 1));
  if (!out->row_offsets || !out->col_indices || !out->values) return df_ref_csr_free(out), -1;
  uint32_t nnz = 0;
  out->row_offsets[0] = 0;
  for (size_t i = 0; i < a->rows; ++i) {
    if (map[i] == UINT32_MAX) continue;
    for (uint32_t p = a->row_offsets[i]; p < a->row_offsets[i + 1]; ++p)
      if (map[a->col_indices[p]] != UINT32_MAX)
        out->col_indices[nnz] = map[a->col_indices[p]], out->values[nnz++] = a->values[p];
    out->row_offsets[map[i] + 1] = nnz;
  }
  return 0;
}

/* One system to factor: the rows map[] keeps of a, in the full order
 * restricted to them; the three are factored on the worker threads. */
typedef struct factor_job {
  const df_csr *a;
  const uint32_t *map, *order;
  size_t m;
  const char *what;
  df_ref_cholesky *out;
  df_ref_code rc;
  df_ref_where where;
} factor_job;

static void factor_one(void *arg, size_t q) {
  factor_job *f = (factor_job *)arg + q;
  df_ref_csr s;
  uint32_t *perm = malloc(sizeof(uint32_t) * (f->m ? f->m : 1));
  if (!perm || submatrix(f->a, f->map, f->m, &s)) {
    free(perm);
    f->rc = DF_REF_OUT_OF_MEMORY;
    return;
  }
  size_t k = 0;
  for (size_t i = 0; i < f->a->rows; ++i)
    if (f->map[f->order[i]] != UINT32_MAX) perm[k++] = f->map[f->order[i]];
  f->rc = df_supernodal_factor(&s, perm, f->out, &f->where);
  free(perm);
  df_ref_csr_free(&s);
}

static df_status factor_all(df_context *ctx, factor_job *jobs, size_t count) {
  df_parallel_blocks(count, factor_one, jobs);
  for (size_t q = 0; q < count; ++q) {
    const factor_job *f = &jobs[q];
    if (f->rc == DF_REF_OUT_OF_MEMORY)
      return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_geodesic_create: out of memory factoring the %s system", f->what);
    if (f->rc)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_geodesic_create: the %s system is not positive definite at its row %zu (pivot %g): "
                     "degenerate faces around a vertex?",
                     f->what, f->where.row, f->where.value);
  }
  return DF_OK;
}

/* Gradient basis and cotangents of each face. */
static void face_terms(df_geodesic *g) {
  for (size_t f = 0; f < g->faces; ++f) {
    double x[3][3];
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) x[c][k] = g->positions[3 * (size_t)g->tri[3 * f + (size_t)c] + (size_t)k];
    double e1[3], e2[3], nrm[3];
    for (int k = 0; k < 3; ++k) e1[k] = x[1][k] - x[0][k], e2[k] = x[2][k] - x[0][k];
    nrm[0] = e1[1] * e2[2] - e1[2] * e2[1], nrm[1] = e1[2] * e2[0] - e1[0] * e2[2],
    nrm[2] = e1[0] * e2[1] - e1[1] * e2[0];
    const double twice_area = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    double *gr = g->grad + 9 * f, *ct = g->cot + 3 * f;
    for (int c = 0; c < 3; ++c) {
      /* the edge opposite corner c, counter-clockwise, and the corner's two edges */
      const double *p = x[c], *q = x[(c + 1) % 3], *r = x[(c + 2) % 3];
      double e[3], u[3], v[3];
      for (int k = 0; k < 3; ++k) e[k] = r[k] - q[k], u[k] = q[k] - p[k], v[k] = r[k] - p[k];
      const double dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
      const double c_ = twice_area > 0 ? dot / twice_area : DF_COT_MAX;
      ct[c] = fmin(fmax(c_, -DF_COT_MAX), DF_COT_MAX);
      if (twice_area > 0) { /* (N x e) / 2A, N = nrm / 2A */
        const double s = 1.0 / (twice_area * twice_area);
        gr[3 * c + 0] = (nrm[1] * e[2] - nrm[2] * e[1]) * s;
        gr[3 * c + 1] = (nrm[2] * e[0] - nrm[0] * e[2]) * s;
        gr[3 * c + 2] = (nrm[0] * e[1] - nrm[1] * e[0]) * s;
      } else {
        gr[3 * c] = gr[3 * c + 1] = gr[3 * c + 2] = 0;
      }
    }
  }
}

df_status df_geodesic_create(df_context *ctx, const df_geodesic_desc *d, df_geodesic **out,
                             df_geodesic_report *report) {
  static const char *who = "df_geodesic_create";
  const double t0 = df_now_ms();
  if (!d || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  *out = NULL;
  const double factor_t = d->time_factor > 0 ? d->time_factor : 1.0;
  if (!(d->time_factor >= 0 && d->time_factor <= 1e4) || (unsigned)d->boundary > DF_GEODESIC_BOUNDARY_NEUMANN)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: time_factor %g (0..1e4) or boundary %d out of range", who,
                   d->time_factor, (int)d->boundary);
  df_status st = df_check_mesh(ctx, who, d->mesh, 1, 1);
  if (st) return st;
  const df_mesh *m = d->mesh;
  const size_t n = m->vertex_count;
  if ((st = df_check_index32(ctx, who, "vertices", n, 1))) return st;
  df_topology topo;
  if ((st = df_weights_surface_topology(ctx, who, "the heat method", m, &topo))) return st;
  df_geodesic *g = calloc(1, sizeof *g);
  df_csr L = {0};
  double *mass = malloc(sizeof(double) * (n ? n : 1));
  uint32_t *order = malloc(sizeof(uint32_t) * (n ? n : 1)), *queue = malloc(sizeof(uint32_t) * (n ? n : 1));
  if (!g || !mass || !order || !queue) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
    goto done;
  }
  g->ctx = ctx, g->n = n, g->faces = m->face_count;
  g->positions = malloc(12 * (n ? n : 1));
  g->tri = malloc(12 * (g->faces ? g->faces : 1));
  g->grad = malloc(sizeof(double) * 9 * (g->faces ? g->faces : 1));
  g->cot = malloc(sizeof(double) * 3 * (g->faces ? g->faces : 1));
  g->comp = malloc(sizeof(uint32_t) * (n ? n : 1));
  g->pin = malloc(sizeof(uint32_t) * (n ? n : 1));
  if (!g->positions || !g->tri || !g->grad || !g->cot || !g->comp || !g->pin) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %zu vertices", who, n);
    goto done;
  }
  memcpy(g->positions, m->positions, 12 * n);
  memcpy(g->tri, m->face_indices, 12 * g->faces);
  face_terms(g);
  /* h: the mean edge length */
  double hsum = 0;
  for (size_t e = 0; e < topo.edge_count; ++e) {
    const float *a = m->positions + 3 * (size_t)topo.edges[2 * e],
                *b = m->positions + 3 * (size_t)topo.edges[2 * e + 1];
    hsum += sqrt(((double)a[0] - b[0]) * ((double)a[0] - b[0]) + ((double)a[1] - b[1]) * ((double)a[1] - b[1]) +
                 ((double)a[2] - b[2]) * ((double)a[2] - b[2]));
  }
  g->h = topo.edge_count ? hsum / (double)topo.edge_count : 0;
  g->t = factor_t * g->h * g->h;
  /* components by breadth-first search over the one-rings; each is pinned
     at its first vertex for the Poisson solve */
  for (size_t v = 0; v < n; ++v) g->comp[v] = UINT32_MAX;
  for (size_t v = 0; v < n; ++v) {
    if (g->comp[v] != UINT32_MAX) continue;
    size_t head = 0, tail = 0;
    const uint32_t c = (uint32_t)g->components++;
    g->comp[v] = c, queue[tail++] = (uint32_t)v;
    while (head < tail) {
      const uint32_t x = queue[head++];
      for (uint32_t p = topo.ring_offsets[x]; p < topo.ring_offsets[x + 1]; ++p)
        if (g->comp[topo.ring[p]] == UINT32_MAX) g->comp[topo.ring[p]] = c, queue[tail++] = topo.ring[p];
    }
  }
  {
    uint8_t *seen = calloc(g->components ? g->components : 1, 1);
    if (!seen) {
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
      goto done;
    }
    for (size_t v = 0; v < n; ++v)
      if (!seen[g->comp[v]])
        seen[g->comp[v]] = 1, g->pin[v] = UINT32_MAX;
      else
        g->pin[v] = (uint32_t)g->pinned_rows++;
    free(seen);
  }
  if ((st = df_laplacian(ctx, m, DF_LAPLACIAN_COTAN, &L, NULL))) goto done;
  if ((st = df_mass_matrix(ctx, m, DF_MASS_VORONOI_MIXED, mass))) goto done;
  /* A = M + t L in L's pattern (the diagonal is always stored: L 1 = 0 rows) */
  df_csr A = L;
  A.values = malloc(sizeof(double) * (L.row_offsets[n] ? L.row_offsets[n] : 1));
  if (!A.values) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
    goto done;
  }
  for (size_t i = 0; i < n; ++i)
    for (uint32_t p = L.row_offsets[i]; p < L.row_offsets[i + 1]; ++p)
      A.values[p] = g->t * L.values[p] + (L.col_indices[p] == i ? mass[i] : 0);
  {
    df_ref_csr ra = {A.rows, A.cols, A.row_offsets, A.col_indices, A.values};
    if (df_ref_nd_order(&ra, g->positions, order)) {
      free(A.values);
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory ordering %zu vertices", who, n);
      goto done;
    }
  }
  /* every row kept: the identity map */
  for (size_t v = 0; v < n; ++v) queue[v] = (uint32_t)v;
  factor_job jobs[3] = {{&A, queue, order, n, "heat", &g->heat, 0, {0}},
                        {&L, g->pin, order, g->pinned_rows, "Poisson", &g->poisson, 0, {0}}};
  size_t njobs = 2;
  if (topo.boundary_edges && d->boundary == DF_GEODESIC_BOUNDARY_AVERAGE) {
    if (!(g->inner = malloc(sizeof(uint32_t) * n))) st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
    for (size_t v = 0; !st && v < n; ++v) g->inner[v] = topo.boundary[v] ? UINT32_MAX : (uint32_t)g->inner_rows++;
    jobs[njobs++] = (factor_job){&A, g->inner, order, g->inner_rows, "Dirichlet heat", &g->heat_inner, 0, {0}};
  }
  if (!st) st = factor_all(ctx, jobs, njobs);
  free(A.values);
done:
  df_topology_free(&topo);
  df_csr_free(&L);
  free(mass), free(order), free(queue);
  if (st) {
    df_geodesic_destroy(g);
    return st;
  }
  *out = g;
  if (report) {
    memset(report, 0, sizeof *report);
    report->time_step = g->t, report->mean_edge = g->h, report->components = g->components;
    report->factor_nonzeros = g->heat.col_offsets[g->heat.n] + g->poisson.col_offsets[g->poisson.n] +
                              (g->inner ? g->heat_inner.col_offsets[g->heat_inner.n] : 0);
    report->ms = df_now_ms() - t0;
  }
  return DF_OK;
}

/* Fields go through the solves GROUP at a time, interleaved: a triangular
 * solve streams its factor once for all of them. */
#define GROUP 8u

typedef struct field_job {
  const df_geodesic *g;
  uint32_t fields;
  const uint32_t *offsets, *sources;
  float *distances;
  size_t *unreached; /* per field */
  int *failed;       /* per group: out of memory */
} field_job;

/* A heat solve: b is 0 outside rows (the sources), so its forward solve
 * visits only their elimination-tree paths. */
typedef struct heat_job {
  const df_ref_cholesky *c;
  size_t k;
  const double *b;
  double *x, *work;
  const uint32_t *rows;
  size_t nrows;
  uint8_t *mark;
  uint32_t *cols;
} heat_job;

static void heat_solve(void *arg, size_t q) {
  const heat_job *h = (const heat_job *)arg + q;
  df_ref_cholesky_solve_sparse(h->c, h->k, h->rows, h->nrows, h->b, h->x, h->work, h->mark, h->cols);
}

static void one_group(void *arg, size_t group) {
  const field_job *j = arg;
  const df_geodesic *g = j->g;
  const size_t n = g->n, f0 = group * GROUP, k = j->fields - f0 < GROUP ? j->fields - f0 : GROUP;
  const size_t nk = (n ? n : 1) * k, ck = (g->components ? g->components : 1) * k;
  double *u = calloc(nk, sizeof(double)), *ud = calloc(nk, sizeof(double)), *b = calloc(nk, sizeof(double)),
         *work = malloc(sizeof(double) * nk), *work2 = malloc(sizeof(double) * nk), *shift = calloc(ck, sizeof(double));
  size_t *count = calloc(ck, sizeof(size_t));
  uint8_t *is_source = calloc(nk, 1), *mark = calloc(2 * (n ? n : 1), 1);
  const size_t ns = j->offsets[f0 + k] - j->offsets[f0];
  uint32_t *rows = malloc(sizeof(uint32_t) * 2 * (ns ? ns : 1)), *cols = malloc(sizeof(uint32_t) * 2 * (n ? n : 1));
  if (!u || !ud || !b || !work || !work2 || !shift || !count || !is_source || !mark || !rows || !cols) {
    j->failed[group] = 1;
    goto done;
  }
  /* the heat step from the sources */
  for (size_t r = 0; r < k; ++r)
    for (uint32_t s = j->offsets[f0 + r]; s < j->offsets[f0 + r + 1]; ++s)
      b[k * j->sources[s] + r] = 1, is_source[k * j->sources[s] + r] = 1;
  if (g->inner) /* the mean with u = 0 on the boundary */
    for (size_t v = 0; v < n; ++v)
      if (g->inner[v] != UINT32_MAX) memcpy(ud + k * g->inner[v], b + k * v, sizeof(double) * k);
  size_t nr = 0, ni = 0; /* the sources' rows in each system */
  for (uint32_t s = j->offsets[f0]; s < j->offsets[f0 + k]; ++s) {
    rows[nr++] = j->sources[s];
    if (g->inner && g->inner[j->sources[s]] != UINT32_MAX) rows[ns + ni++] = g->inner[j->sources[s]];
  }
  heat_job hj[2] = {{&g->heat, k, b, u, work, rows, nr, mark, cols},
                    {&g->heat_inner, k, ud, ud, work2, rows + ns, ni, mark + n, cols + n}};
  const size_t solves = g->inner ? 2 : 1;
  if (j->fields <= GROUP) /* one group alone: its two heat solves on two threads */
    df_parallel_blocks(solves, heat_solve, hj);
  else /* the groups fill the threads */
    for (size_t q = 0; q < solves; ++q) heat_solve(hj, q);
  if (g->inner) {
    for (size_t v = 0; v < n; ++v)
      for (size_t r = 0; r < k; ++r)
        u[k * v + r] = 0.5 * (u[k * v + r] + (g->inner[v] != UINT32_MAX ? ud[k * g->inner[v] + r] : 0));
  }
  /* b = -div X with X = -grad u / |grad u| per face */
  memset(b, 0, sizeof(double) * nk);
  for (size_t t = 0; t < g->faces; ++t) {
    const uint32_t *v = g->tri + 3 * t;
    const double *gr = g->grad + 9 * t, *ct = g->cot + 3 * t;
    double e[3][3]; /* corner c's edges to the next and the previous corner: (q - c), (r - c) per c below */
    for (int c = 0; c < 3; ++c)
      for (int a = 0; a < 3; ++a)
        e[c][a] =
            (double)g->positions[3 * (size_t)v[(c + 1) % 3] + (size_t)a] - g->positions[3 * (size_t)v[c] + (size_t)a];
    for (size_t r = 0; r < k; ++r) {
      const double u0 = u[k * v[0] + r], u1 = u[k * v[1] + r], u2 = u[k * v[2] + r];
      /* u scaled by its largest corner: the direction is what counts, and
         the far field is many orders below 1. Inside a source region the
         distance is 0: u is flat there and its gradient rounding noise */
      const double top = fmax(fmax(u0, u1), u2);
      if (!(top > 0) || (is_source[k * v[0] + r] && is_source[k * v[1] + r] && is_source[k * v[2] + r])) continue;
      double x[3];
      for (int a = 0; a < 3; ++a) x[a] = -(u0 * gr[a] + u1 * gr[3 + a] + u2 * gr[6 + a]) / top;
      const double len = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
      if (!(len > 0) || !isfinite(len)) continue;
      for (int a = 0; a < 3; ++a) x[a] /= len;
      /* the edge to the next corner is opposite the corner after it, the
         edge to the previous corner (minus the previous's edge to c)
         opposite the next one */
      const double d01 = e[0][0] * x[0] + e[0][1] * x[1] + e[0][2] * x[2]; /* (p1 - p0) . X */
      const double d12 = e[1][0] * x[0] + e[1][1] * x[1] + e[1][2] * x[2]; /* (p2 - p1) . X */
      const double d20 = e[2][0] * x[0] + e[2][1] * x[1] + e[2][2] * x[2]; /* (p0 - p2) . X */
      b[k * v[0] + r] -= 0.5 * (ct[2] * d01 - ct[1] * d20);
      b[k * v[1] + r] -= 0.5 * (ct[0] * d12 - ct[2] * d01);
      b[k * v[2] + r] -= 0.5 * (ct[1] * d20 - ct[0] * d12);
    }
  }
  /* L phi = -div X, each component's first vertex pinned at 0 */
  for (size_t v = 0; v < n; ++v)
    if (g->pin[v] != UINT32_MAX) memcpy(ud + k * g->pin[v], b + k * v, sizeof(double) * k);
  df_ref_cholesky_solve(&g->poisson, k, ud, ud, work);
  for (size_t v = 0; v < n; ++v)
    for (size_t r = 0; r < k; ++r) u[k * v + r] = g->pin[v] != UINT32_MAX ? ud[k * g->pin[v] + r] : 0;
  /* each component's zero: the least value at a source in it (a source
     region's far side otherwise starts below its near side's neighbours) */
  for (size_t r = 0; r < k; ++r)
    for (uint32_t s = j->offsets[f0 + r]; s < j->offsets[f0 + r + 1]; ++s) {
      const size_t c = k * g->comp[j->sources[s]] + r;
      const double val = u[k * j->sources[s] + r];
      shift[c] = count[c] ? fmin(shift[c], val) : val, count[c] += 1;
    }
  for (size_t r = 0; r < k; ++r) {
    float *out = j->distances + (f0 + r) * n;
    size_t unreached = 0;
    for (size_t v = 0; v < n; ++v) {
      const size_t c = k * g->comp[v] + r;
      if (!count[c]) {
        out[v] = INFINITY, ++unreached;
        continue;
      }
      const double dist = u[k * v + r] - shift[c];
      out[v] = dist > 0 && !is_source[k * v + r] ? (float)dist : 0.0f;
    }
    j->unreached[f0 + r] = unreached;
  }
done:
  free(u), free(ud), free(b), free(work), free(work2), free(shift), free(count), free(is_source);
  free(mark), free(rows), free(cols);
}

df_status df_geodesic_run(df_geodesic *g, uint32_t fields, const uint32_t *offsets, const uint32_t *sources,
                          float *distances, df_geodesic_report *report) {
  static const char *who = "df_geodesic_run";
  if (!g) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "%s: NULL geodesic", who);
  const double t0 = df_now_ms();
  df_context *ctx = g->ctx;
  if (fields == 0) return DF_OK;
  if (!offsets || !sources || !distances) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  for (uint32_t f = 0; f < fields; ++f) {
    if (offsets[f + 1] <= offsets[f])
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: field %u has no source (offsets %u, %u)", who, f, offsets[f],
                     offsets[f + 1]);
    for (uint32_t s = offsets[f]; s < offsets[f + 1]; ++s)
      if (sources[s] >= g->n)
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: field %u's source %u is vertex %u; the mesh has %zu", who, f,
                       s - offsets[f], sources[s], g->n);
  }
  const size_t groups = (fields + GROUP - 1) / GROUP;
  size_t *unreached = calloc(fields, sizeof(size_t));
  int *failed = calloc(groups, sizeof(int));
  if (!unreached || !failed) {
    free(unreached), free(failed);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  }
  const field_job j = {g, fields, offsets, sources, distances, unreached, failed};
  df_parallel_blocks(groups, one_group, (void *)&j);
  df_status st = DF_OK;
  size_t total = 0;
  for (size_t q = 0; q < groups && !st; ++q)
    if (failed[q]) st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for fields %zu..", who, q * GROUP);
  for (uint32_t f = 0; f < fields; ++f) total += unreached[f];
  free(unreached), free(failed);
  if (!st && report) {
    memset(report, 0, sizeof *report);
    report->time_step = g->t, report->mean_edge = g->h, report->components = g->components;
    report->factor_nonzeros = g->heat.col_offsets[g->heat.n] + g->poisson.col_offsets[g->poisson.n] +
                              (g->inner ? g->heat_inner.col_offsets[g->heat_inner.n] : 0);
    report->unreached = total;
    report->ms = df_now_ms() - t0;
  }
  return st;
}

/* Geodesic weights: Shepard's form over the distances to each handle's
 * fixed vertices, GEODESIC_BATCH handles' fields at a time. */
#define GEODESIC_BATCH 16u

df_status df_weights_geodesic(df_context *ctx, const df_weights_desc *d, const uint32_t *off, float *weights,
                              df_weights_report *rep) {
  if (d->tets)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_weights: geodesic weights are measured along a surface; give a "
                   "triangle mesh, not tets");
  const df_mesh *m = d->mesh;
  const size_t n = m->vertex_count;
  const uint32_t H = d->handles->handle_count;
  df_geodesic *g = NULL;
  const df_geodesic_desc gd = {m, 1.0, DF_GEODESIC_BOUNDARY_AVERAGE};
  df_status st = df_geodesic_create(ctx, &gd, &g, NULL);
  if (st) return st;
  int32_t *fixed = malloc(sizeof(int32_t) * n);
  uint32_t *offsets = calloc((size_t)H + 1, sizeof(uint32_t)), *sources = malloc(sizeof(uint32_t) * n);
  float *dist = malloc(sizeof(float) * n * (H < GEODESIC_BATCH ? H : GEODESIC_BATCH));
  if (!fixed || !offsets || !sources || !dist) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory for %zu vertices", n);
    goto done;
  }
  if ((st = df_weights_fixed_vertices(ctx, d, off, fixed, rep))) goto done;
  /* each handle's fixed vertices, in vertex order */
  for (size_t v = 0; v < n; ++v)
    if (fixed[v] >= 0) ++offsets[fixed[v] + 1];
  for (uint32_t h = 0; h < H; ++h) offsets[h + 1] += offsets[h];
  {
    uint32_t *at = malloc(sizeof(uint32_t) * H);
    if (!at) {
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory");
      goto done;
    }
    memcpy(at, offsets, sizeof(uint32_t) * H);
    for (size_t v = 0; v < n; ++v)
      if (fixed[v] >= 0) sources[at[fixed[v]]++] = (uint32_t)v;
    free(at);
  }
  const double power = d->power > 0 ? d->power : 2.0, eps = d->epsilon > 0 ? d->epsilon : 1e-6;
  const double inv = 1.0 / df_weights_box_diagonal(m->positions, n);
  for (uint32_t h0 = 0; h0 < H && !st; h0 += GEODESIC_BATCH) {
    const uint32_t count = H - h0 < GEODESIC_BATCH ? H - h0 : GEODESIC_BATCH;
    if ((st = df_geodesic_run(g, count, offsets + h0, sources, dist, NULL))) break;
    for (uint32_t k = 0; k < count; ++k)
      for (size_t v = 0; v < n; ++v) {
        const double gd_ = dist[(size_t)k * n + v];
        weights[v * H + h0 + k] = isinf(gd_) ? 0.0f : (float)(1.0 / (pow(gd_ * inv, power) + eps));
      }
  }
  if (st) goto done;
  for (size_t v = 0; v < n; ++v) {
    float *w = weights + v * H;
    if (fixed[v] >= 0) {
      for (uint32_t h = 0; h < H; ++h) w[h] = (int32_t)h == fixed[v] ? 1.0f : 0.0f;
      continue;
    }
    double sum = 0;
    for (uint32_t h = 0; h < H; ++h) sum += w[h];
    for (uint32_t h = 0; h < H; ++h) w[h] = (float)(w[h] / sum);
  }
done:
  df_geodesic_destroy(g);
  free(fixed), free(offsets), free(sources), free(dist);
  return st;
}
