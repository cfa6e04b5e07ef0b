/* k-harmonic weights (harmonic, biharmonic, triharmonic): fix each
 * handle's vertices, then minimise w^T Q w with Q = L (M^-1 L)^(k-1) over
 * the others, one right-hand side per handle, all solved together
 * (host/weights/solver.c: a sparse Cholesky of Q_FF by default, or CG). */
#include "weights/weights.h"

#include <math.h>

/* C = A diag(d) B (d NULL: the identity), columns ascending (Gustavson,
 * with a dense accumulator row). */
static df_status scaled_product(df_context *ctx, const df_csr *a, const double *d, const df_csr *b, df_csr *c) {
  const size_t n = a->rows, m = b->cols;
  memset(c, 0, sizeof *c);
  double *acc = calloc(m ? m : 1, sizeof *acc);
  uint32_t *mark = malloc(sizeof(uint32_t) * (m ? m : 1)), *cols = malloc(sizeof(uint32_t) * (m ? m : 1));
  c->row_offsets = calloc(n + 1, sizeof(uint32_t));
  size_t cap = 0, nnz = 0;
  df_status st = DF_OK;
  if (!acc || !mark || !cols || !c->row_offsets) st = DF_ERR_OUT_OF_MEMORY;
  for (size_t j = 0; !st && j < m; ++j) mark[j] = UINT32_MAX;
  for (size_t i = 0; !st && i < n; ++i) {
    size_t nc = 0;
    for (uint32_t p = a->row_offsets[i]; p < a->row_offsets[i + 1]; ++p) {
      const uint32_t j = a->col_indices[p];
      const double av = a->values[p] * (d ? d[j] : 1.0);
      for (uint32_t q = b->row_offsets[j]; q < b->row_offsets[j + 1]; ++q) {
        const uint32_t k = b->col_indices[q];
        if (mark[k] != (uint32_t)i) mark[k] = (uint32_t)i, acc[k] = 0, cols[nc++] = k;
        acc[k] += av * b->values[q];
      }
    }
    /* insertion sort: rows hold a two- or three-ring, tens of entries */
    for (size_t x = 1; x < nc; ++x)
      for (size_t y = x; y > 0 && cols[y - 1] > cols[y]; --y) {
        const uint32_t t = cols[y];
        cols[y] = cols[y - 1], cols[y - 1] = t;
      }
    if (nnz + nc > UINT32_MAX) {
      st = DF_ERR_SIZE_OVERFLOW;
      break;
    }
    if (df_grow((void **)&c->col_indices, nnz + nc, &cap, sizeof(uint32_t)) ||
        (cap > 0 && !(c->values = realloc(c->values, sizeof(double) * cap)))) {
      st = DF_ERR_OUT_OF_MEMORY;
      break;
    }
    for (size_t x = 0; x < nc; ++x) c->col_indices[nnz + x] = cols[x], c->values[nnz + x] = acc[cols[x]];
    nnz += nc;
    c->row_offsets[i + 1] = (uint32_t)nnz;
  }
  free(acc), free(mark), free(cols);
  if (st) {
    df_csr_free(c);
    return df_fail(ctx, st, "df_weights: %s forming the k-harmonic operator",
                   st == DF_ERR_SIZE_OVERFLOW ? "more than 2^32 nonzeros" : "out of memory");
  }
  c->rows = n, c->cols = m;
  return DF_OK;
}

static int is_point_handle(const df_weight_handles *h, const uint32_t *off, uint32_t k) {
  for (uint32_t s = off[k]; s < off[k + 1]; ++s)
    if (memcmp(h->segments + 6 * (size_t)s, h->segments + 6 * (size_t)s + 3, 12)) return 0;
  return 1;
}

typedef struct region_job {
  const df_mesh *mesh;
  const df_ref_handles *h;
  const uint8_t *point;  /* per handle */
  const uint8_t *shared; /* per segment end (2 s: its first end, 2 s + 1: its second) */
  double margin;
  int32_t *fixed;
} region_job;

/* Where x's closest point on segment a..b lies: t in [0, 1], and its distance. */
static double segment_param(const float x[3], const float *a, const float *b, double *t) {
  double ab[3], ax[3], ll = 0, d = 0;
  for (int c = 0; c < 3; ++c) ab[c] = (double)b[c] - a[c], ax[c] = (double)x[c] - a[c], ll += ab[c] * ab[c];
  *t = 0;
  if (ll > 0) {
    for (int c = 0; c < 3; ++c) *t += ax[c] * ab[c];
    *t = fmin(fmax(*t / ll, 0), 1);
  }
  for (int c = 0; c < 3; ++c) d += (ax[c] - *t * ab[c]) * (ax[c] - *t * ab[c]);
  return d;
}

/* A vertex is fixed to the segment handle nearest to it unless its closest
 * point on that handle is within the margin of a shared end: near a joint
 * the weights are left to the solve, and there too the nearest handle can
 * change with a rounding (a tube's rings are equidistant to two bones). */
static void region_block(void *arg, size_t block) {
  const region_job *j = arg;
  const df_ref_handles *h = j->h;
  for (size_t v = block * DF_HOST_BLOCK; v < df_block_end(block, j->mesh->vertex_count); ++v) {
    const float *x = j->mesh->positions + 3 * v;
    double best = INFINITY, t = 0;
    uint32_t bh = 0, bs = 0;
    for (uint32_t k = 0; k < h->count; ++k)
      for (uint32_t s = h->offsets[k]; s < h->offsets[k + 1]; ++s) {
        double ts;
        const double d = segment_param(x, h->segments + 6 * (size_t)s, h->segments + 6 * (size_t)s + 3, &ts);
        if (d < best) best = d, bh = k, bs = s, t = ts;
      }
    const int near_end = (t < j->margin && j->shared[2 * bs]) || (t > 1 - j->margin && j->shared[2 * bs + 1]);
    j->fixed[v] = j->point[bh] || near_end ? -1 : (int32_t)bh;
  }
}

/* Which segment ends another handle's segment also has (within a
 * millionth of the handles' extent): the joints between handles. */
static void shared_ends(const df_ref_handles *h, size_t nseg, const uint32_t *seg_handle, uint8_t *shared) {
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY}, ext = 0;
  for (size_t i = 0; i < 2 * nseg; ++i)
    for (int c = 0; c < 3; ++c)
      lo[c] = fmin(lo[c], h->segments[3 * i + (size_t)c]), hi[c] = fmax(hi[c], h->segments[3 * i + (size_t)c]);
  for (int c = 0; c < 3; ++c) ext = fmax(ext, hi[c] - lo[c]);
  const double tol2 = (1e-6 * ext) * (1e-6 * ext);
  for (size_t i = 0; i < 2 * nseg; ++i) {
    shared[i] = 0;
    for (size_t q = 0; q < 2 * nseg && !shared[i]; ++q) {
      if (seg_handle[q / 2] == seg_handle[i / 2]) continue;
      double d2 = 0;
      for (int c = 0; c < 3; ++c) {
        const double e = (double)h->segments[3 * i + (size_t)c] - h->segments[3 * q + (size_t)c];
        d2 += e * e;
      }
      shared[i] = d2 <= tol2;
    }
  }
}

static uint32_t find_root(uint32_t *parent, uint32_t v) {
  while (parent[v] != v) v = parent[v] = parent[parent[v]];
  return v;
}

/* Every connected component needs a fixed vertex (else Q_ff is singular). */
static df_status check_components(df_context *ctx, const df_weights_desc *d, const int32_t *fixed) {
  const df_mesh *m = d->mesh;
  const size_t n = m->vertex_count;
  /* the elements: triangles, or tets (their vertices 0-1, 0-2, 0-3 join them all) */
  const uint32_t *el = d->tets ? d->tets->tets : m->face_indices, per = d->tets ? 4 : 3;
  const size_t count = d->tets ? d->tets->tet_count : m->face_count;
  uint32_t *parent = malloc(sizeof(uint32_t) * n);
  uint8_t *has = calloc(n, 1);
  if (!parent || !has) {
    free(parent), free(has);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory");
  }
  for (size_t v = 0; v < n; ++v) parent[v] = (uint32_t)v;
  for (size_t f = 0; f < count; ++f)
    for (uint32_t e = 1; e < per; ++e) {
      const uint32_t a = find_root(parent, el[per * f]), b = find_root(parent, el[per * f + e]);
      if (a != b) parent[a < b ? b : a] = a < b ? a : b;
    }
  for (size_t v = 0; v < n; ++v)
    if (fixed[v] >= 0) has[find_root(parent, (uint32_t)v)] = 1;
  df_status st = DF_OK;
  for (size_t v = 0; v < n && !st; ++v)
    if (!has[find_root(parent, (uint32_t)v)])
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_weights: the connected component of vertex %zu has no handle (k-harmonic weights need one in "
                   "every component)", v);
  free(parent), free(has);
  return st;
}

df_status df_weights_fixed_vertices(df_context *ctx, const df_weights_desc *d, const uint32_t *off, int32_t *fixed,
                                df_weights_report *rep) {
  const df_mesh *m = d->mesh;
  const df_weight_handles *h = d->handles;
  const uint32_t H = h->handle_count;
  const df_ref_handles rh = {H, h->segments, off};
  uint8_t *point = malloc(H), *shared = malloc(2 * h->segment_count);
  uint32_t *snap = malloc(sizeof(uint32_t) * H), *count = calloc(H, sizeof(uint32_t));
  df_status st = DF_OK;
  if (!point || !shared || !snap || !count) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory");
    goto done;
  }
  for (uint32_t k = 0; k < H; ++k) point[k] = (uint8_t)is_point_handle(h, off, k);
  shared_ends(&rh, h->segment_count, h->segment_handles, shared);
  const region_job j = {m, &rh, point, shared, d->joint_margin > 0 ? d->joint_margin : 0.25, fixed};
  df_parallel_blocks(df_block_count(m->vertex_count), region_block, (void *)&j);
  if ((st = df_weight_handles_snap(ctx, m, h, snap, NULL))) goto done;
  /* point handles fix their nearest vertex, over any region */
  for (uint32_t k = 0; k < H; ++k) {
    if (!point[k]) continue;
    for (uint32_t q = 0; q < k; ++q)
      if (point[q] && snap[q] == snap[k]) {
        st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_weights: handles %u and %u are both nearest to vertex %u", q, k,
                     snap[k]);
        goto done;
      }
    fixed[snap[k]] = (int32_t)k;
  }
  for (size_t v = 0; v < m->vertex_count; ++v)
    if (fixed[v] >= 0) ++count[fixed[v]];
  /* a segment handle that claims nothing (a short bone in a thick part)
     fixes the free vertex nearest to it */
  for (uint32_t k = 0; k < H; ++k) {
    if (count[k]) continue;
    double best = INFINITY;
    size_t arg = SIZE_MAX;
    for (size_t v = 0; v < m->vertex_count; ++v) {
      if (fixed[v] >= 0) continue;
      const double x[3] = {m->positions[3 * v], m->positions[3 * v + 1], m->positions[3 * v + 2]};
      for (uint32_t s = off[k]; s < off[k + 1]; ++s) {
        const double e = df_ref_segment_distance(x, h->segments + 6 * (size_t)s, h->segments + 6 * (size_t)s + 3);
        if (e < best) best = e, arg = v;
      }
    }
    if (arg == SIZE_MAX) {
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_weights: handle %u finds no vertex left to fix (%zu vertices, %u handles)",
                   k, m->vertex_count, H);
      goto done;
    }
    fixed[arg] = (int32_t)k, count[k] = 1;
  }
  rep->fewest_fixed = UINT32_MAX;
  for (uint32_t k = 0; k < H; ++k) rep->fewest_fixed = count[k] < rep->fewest_fixed ? count[k] : rep->fewest_fixed;
  for (size_t v = 0; v < m->vertex_count; ++v) rep->fixed_vertices += fixed[v] >= 0;
  st = check_components(ctx, d, fixed);
done:
  free(point), free(shared), free(snap), free(count);
  return st;
}

static df_status check_domain(df_context *ctx, const df_weights_desc *d) {
  const df_mesh *m = d->mesh;
  if (d->tets) { /* every vertex in a tet */
    uint8_t *used = calloc(m->vertex_count ? m->vertex_count : 1, 1);
    if (!used) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory");
    for (size_t i = 0; i < 4 * d->tets->tet_count; ++i) used[d->tets->tets[i]] = 1;
    size_t first = SIZE_MAX, count = 0;
    for (size_t v = 0; v < m->vertex_count; ++v)
      if (!used[v]) count++, first = first == SIZE_MAX ? v : first;
    free(used);
    if (count)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_weights: vertex %zu is in no tet (%zu such vertices): k-harmonic weights need every vertex in "
                     "the volume", first, count);
    return DF_OK;
  }
  df_topology t;
  df_status st = df_weights_surface_topology(ctx, "df_weights", "k-harmonic weighting", m, &t);
  if (!st) df_topology_free(&t);
  return st;
}

/* The cotan Laplacian of the domain: the surface's, or the tets'. */
static df_status laplacian_of(df_context *ctx, const df_weights_desc *d, df_csr *L) {
  return d->tets ? df_tetmesh_laplacian(ctx, d->tets, L, NULL) : df_laplacian(ctx, d->mesh, DF_LAPLACIAN_COTAN, L, NULL);
}

void df_weights_system_free(df_weights_system *s) {
  free(s->fixed), free(s->unk), free(s->mass);
  df_csr_free(&s->Q), df_csr_free(&s->Qff);
  memset(s, 0, sizeof *s);
}

df_status df_weights_system_build(df_context *ctx, const df_weights_desc *d, const uint32_t *off, int order,
                                  df_weights_system *sys, df_weights_report *rep) {
  const df_mesh *m = d->mesh;
  const size_t n = m->vertex_count;
  memset(sys, 0, sizeof *sys);
  sys->n = n, sys->H = d->handles->handle_count;
  df_status st = check_domain(ctx, d);
  if (st) return st;
  sys->fixed = malloc(sizeof(int32_t) * n);
  sys->unk = malloc(sizeof(uint32_t) * n);
  sys->mass = malloc(sizeof(double) * n);
  double *inv = malloc(sizeof(double) * n);
  df_csr L = {0};
  if (!sys->fixed || !sys->unk || !sys->mass || !inv) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory");
    goto done;
  }
  if ((st = df_weights_fixed_vertices(ctx, d, off, sys->fixed, rep))) goto done;
  if ((st = laplacian_of(ctx, d, &L))) goto done;
  if ((st = d->tets ? df_tetmesh_mass(ctx, d->tets, sys->mass) : df_mass_matrix(ctx, m, DF_MASS_VORONOI_MIXED, sys->mass)))
    goto done;
  for (size_t v = 0; v < n; ++v) {
    if (!(sys->mass[v] > 0)) {
      st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_weights: vertex %zu has zero area (degenerate faces around it)", v);
      goto done;
    }
    inv[v] = 1.0 / sys->mass[v];
  }
  /* Q = L (M^-1 L)^(order-1) */
  sys->Q = L, L = (df_csr){0};
  for (int k = 1; k < order && !st; ++k) {
    df_csr Lk, next;
    if ((st = laplacian_of(ctx, d, &Lk))) break;
    st = scaled_product(ctx, &Lk, inv, &sys->Q, &next);
    df_csr_free(&Lk);
    if (st) break;
    df_csr_free(&sys->Q);
    sys->Q = next;
  }
  if (st) goto done;
  const df_csr *Q = &sys->Q;
  const int32_t *fixed = sys->fixed;
  size_t nf = 0;
  for (size_t v = 0; v < n; ++v) sys->unk[v] = fixed[v] < 0 ? (uint32_t)nf++ : UINT32_MAX;
  sys->nf = nf;
  size_t nnz = 0;
  for (size_t v = 0; v < n; ++v)
    if (fixed[v] < 0)
      for (uint32_t p = Q->row_offsets[v]; p < Q->row_offsets[v + 1]; ++p) nnz += fixed[Q->col_indices[p]] < 0;
  df_csr *F = &sys->Qff;
  F->rows = F->cols = nf;
  F->row_offsets = malloc(sizeof(uint32_t) * (nf + 1));
  F->col_indices = malloc(sizeof(uint32_t) * (nnz ? nnz : 1));
  F->values = malloc(sizeof(double) * (nnz ? nnz : 1));
  if (!F->row_offsets || !F->col_indices || !F->values) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory for %zu unknowns", nf);
    goto done;
  }
  nnz = 0;
  F->row_offsets[0] = 0;
  for (size_t v = 0; v < n; ++v) {
    if (fixed[v] >= 0) continue;
    for (uint32_t p = Q->row_offsets[v]; p < Q->row_offsets[v + 1]; ++p)
      if (fixed[Q->col_indices[p]] < 0) F->col_indices[nnz] = sys->unk[Q->col_indices[p]], F->values[nnz++] = Q->values[p];
    F->row_offsets[sys->unk[v] + 1] = (uint32_t)nnz;
  }
done:
  free(inv);
  df_csr_free(&L);
  if (st) df_weights_system_free(sys);
  return st;
}

void df_weights_system_rhs(const df_weights_system *sys, double *b) {
  const df_csr *Q = &sys->Q;
  const uint32_t H = sys->H;
  memset(b, 0, sizeof(double) * H * sys->nf);
  for (size_t v = 0; v < sys->n; ++v) {
    const int32_t f = sys->fixed[v];
    if (f < 0) continue;
    for (uint32_t p = Q->row_offsets[v]; p < Q->row_offsets[v + 1]; ++p) {
      const uint32_t r = Q->col_indices[p]; /* Q is symmetric: column v of row r is Q->values[p] */
      if (sys->fixed[r] < 0) b[(size_t)H * sys->unk[r] + (uint32_t)f] -= Q->values[p];
    }
  }
}

void df_weights_system_fill_fixed(const df_weights_system *sys, float *weights) {
  for (size_t v = 0; v < sys->n; ++v)
    if (sys->fixed[v] >= 0)
      for (uint32_t k = 0; k < sys->H; ++k) weights[v * sys->H + k] = (int32_t)k == sys->fixed[v] ? 1.0f : 0.0f;
}

double df_weights_system_energy(const df_weights_system *sys, const float *weights) {
  const df_csr *Q = &sys->Q;
  const uint32_t H = sys->H;
  double e = 0;
  for (size_t i = 0; i < sys->n; ++i)
    for (uint32_t p = Q->row_offsets[i]; p < Q->row_offsets[i + 1]; ++p) {
      const size_t j = Q->col_indices[p];
      double dot = 0;
      for (uint32_t h = 0; h < H; ++h) dot += (double)weights[i * H + h] * weights[j * H + h];
      e += Q->values[p] * dot;
    }
  return 0.5 * e;
}

df_status df_weights_harmonic(df_context *ctx, const df_weights_desc *d, const uint32_t *off, float *weights,
                              df_weights_report *rep) {
  const int order = d->method == DF_WEIGHTS_HARMONIC ? 1 : d->method == DF_WEIGHTS_BIHARMONIC ? 2 : 3;
  df_weights_system sys;
  df_status st = df_weights_system_build(ctx, d, off, order, &sys, rep);
  if (st) return st;
  const size_t n = sys.n, nf = sys.nf;
  const uint32_t H = sys.H;
  double *b = malloc(sizeof(double) * H * (nf ? nf : 1)), *x = calloc((size_t)H * (nf ? nf : 1), sizeof(double));
  df_weights_lsolve sv;
  if ((st = df_weights_lsolve_init(ctx, d, &sys, &sv))) goto done;
  if (!b || !x) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory for %zu x %u unknowns", nf, H);
    goto done;
  }
  df_weights_system_fill_fixed(&sys, weights);
  if ((st = df_weights_lsolve_set(&sv, &sys.Qff))) goto done;
  const double tol = d->tolerance > 0 ? d->tolerance : 1e-7;
  const df_solve_options so = {DF_SOLVE_PCG_AMG, 5000, tol, 0, 0, 0};
  df_weights_system_rhs(&sys, b);
  if ((st = df_weights_lsolve_solve(&sv, H, b, x, &so, rep))) goto done;
  df_weights_lsolve_check(&sv, H, b, x, rep);
  for (size_t v = 0; v < n; ++v)
    if (sys.fixed[v] < 0) for (uint32_t h = 0; h < H; ++h) weights[v * H + h] = (float)x[(size_t)sys.unk[v] * H + h];
  rep->energy = df_weights_system_energy(&sys, weights);
done:
  df_weights_lsolve_free(&sv);
  df_weights_system_free(&sys);
  free(b), free(x);
  return st;
}
