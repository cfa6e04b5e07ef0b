/* df_weights: nearest and inverse distance weights (one kernel,
 * kernels/weights.cl, against ref/weights.c), the k-harmonic ones from
 * harmonic.c, and the figures every method reports. */
#include "weights/weights.h"

#include <math.h>

df_status df_weights_handle_offsets(df_context *ctx, const char *who, const df_weight_handles *h, uint32_t **offsets) {
  *offsets = NULL;
  if (!h || !h->segments || !h->segment_handles || !h->segment_count)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: no handles", who);
  if (h->handle_count == 0 || h->handle_count > DF_WEIGHTS_MAX_HANDLES)
    return df_fail(ctx, DF_ERR_LIMIT, "%s: %u handles (1..%u)", who, h->handle_count, DF_WEIGHTS_MAX_HANDLES);
  if (h->segment_count > (size_t)64 * DF_WEIGHTS_MAX_HANDLES)
    return df_fail(ctx, DF_ERR_LIMIT, "%s: %zu segments (at most %u)", who, h->segment_count,
                   64 * DF_WEIGHTS_MAX_HANDLES);
  uint32_t *o = calloc((size_t)h->handle_count + 1, sizeof *o);
  if (!o) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  for (size_t s = 0; s < h->segment_count; ++s) {
    const uint32_t k = h->segment_handles[s];
    if (k >= h->handle_count || (s && k < h->segment_handles[s - 1])) {
      free(o);
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: segment %zu's handle %u is out of order or not below %u", who,
                     s, k, h->handle_count);
    }
    for (int c = 0; c < 6; ++c)
      if (!isfinite(h->segments[6 * s + (size_t)c])) {
        free(o);
        return df_fail(ctx, DF_ERR_NON_FINITE, "%s: segment %zu of handle %u is not finite", who, s, k);
      }
    o[k + 1] = (uint32_t)s + 1;
  }
  for (uint32_t k = 0; k < h->handle_count; ++k) {
    if (o[k + 1] == 0 || o[k + 1] <= o[k]) {
      free(o);
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: handle %u has no segment", who, k);
    }
  }
  *offsets = o;
  return DF_OK;
}

double df_weights_box_diagonal(const float *p, size_t n) {
  /* comparisons, not libm's fmin / fmax calls (the points are finite) */
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  double d = 0;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) {
      const float x = p[3 * i + (size_t)c];
      lo[c] = x < lo[c] ? x : lo[c], hi[c] = x > hi[c] ? x : hi[c];
    }
  for (int c = 0; c < 3; ++c) d += ((double)hi[c] - lo[c]) * ((double)hi[c] - lo[c]);
  return d > 0 ? sqrt(d) : 1.0;
}

typedef struct rows_job {
  const df_ref_handles *h;
  const float *pts;
  size_t n;
  int nearest;
  double power, eps, inv_scale;
  float *w;
} rows_job;

static void rows_block(void *arg, size_t block) {
  const rows_job *j = arg;
  for (size_t p = block * DF_HOST_BLOCK; p < df_block_end(block, j->n); ++p)
    df_ref_distance_weights(j->h, j->pts + 3 * p, j->nearest, j->power, j->eps, j->inv_scale,
                            j->w + p * j->h->count);
}

/* One segment per handle: the float8 lane kernel, its ends in SoA blocks
 * of eight (docs/perf.md: 1M points x 64 handles, see "Skinning
 * weights"); otherwise the per-handle segment loop. */
static df_status distance_device(df_context *ctx, const rows_job *j, size_t nseg) {
  dfcl_runtime *rt = ctx->cl;
  const uint32_t H = j->h->count;
  const int lanes = nseg == H;
  const size_t blocks = ((size_t)H + 7) / 8, seg_floats = lanes ? 48 * blocks : 8 * nseg;
  float *seg = malloc(sizeof(float) * seg_floats);
  if (!seg) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_weights: out of memory");
  if (lanes)
    for (size_t k = 0; k < blocks; ++k)
      for (int q = 0; q < 6; ++q) /* a.x a.y a.z b.x b.y b.z, eight lanes each; padding copies segment 0 */
        for (size_t i = 0; i < 8; ++i) {
          const size_t s = 8 * k + i < H ? 8 * k + i : 0;
          seg[48 * k + 8 * (size_t)q + i] = j->h->segments[6 * s + (size_t)q];
        }
  else
    for (size_t s = 0; s < nseg; ++s)
      for (int e = 0; e < 2; ++e)
        for (int c = 0; c < 4; ++c) seg[8 * s + 4 * (size_t)e + (size_t)c] = c < 3 ? j->h->segments[6 * s + 3 * (size_t)e + (size_t)c] : 0;
  cl_int rc = CL_SUCCESS;
  cl_mem b_pts = dfcl_buffer(rt, CL_MEM_READ_ONLY, 12 * j->n, (void *)j->pts, &rc),
         b_seg = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * seg_floats, seg, &rc),
         b_off = dfcl_buffer(rt, CL_MEM_READ_ONLY, 4 * ((size_t)H + 1), (void *)j->h->offsets, &rc), b_w = NULL;
  /* The rows are scaled in place by the kernel: written straight into j->w
   * where the device shares host memory, else into b_w and read back. */
  dfcl_out o = {.dst = j->w, .elem = sizeof(float) * H, .rows = j->n, .stride = sizeof(float) * H};
  dfcl_outs_bind(rt, &o, 1, &rc);
  if (rc == CL_SUCCESS && !o.view)
    o.dev = o.mem = b_w = dfcl_buffer(rt, CL_MEM_READ_WRITE, sizeof(float) * j->n * H, NULL, &rc);
  df_status st = DF_OK;
  cl_kernel k = NULL;
  char err[DF_CL_ERR_CAPACITY];
  const char *names[1] = {"weights.cl"};
  if (rc != CL_SUCCESS) {
    st = df_cl_fail(ctx, rc, "df_weights", "clCreateBuffer");
  } else if ((rc = dfcl_kernel(rt, names, 1, "-cl-std=CL1.2", lanes ? "distance_weights_lanes" : "distance_weights", &k,
                               err, sizeof err))) {
    st = df_cl_fail_err(ctx, rc, "df_weights", err);
  } else {
    const cl_int square = j->power == 2.0;
    const cl_float half_power = (cl_float)(j->power / 2), eps = (cl_float)j->eps,
                   scale2 = (cl_float)(j->inv_scale * j->inv_scale);
    if (lanes)
      DFCL_ARGS(k, &rc, DFCL_UINT(j->n), DFCL_UINT(H), DFCL_INT(j->nearest), DFCL_INT(square), DFCL_VALUE(half_power),
                DFCL_VALUE(eps), DFCL_VALUE(scale2), DFCL_MEM(b_pts), DFCL_MEM(b_seg), DFCL_MEM(o.mem));
    else
      DFCL_ARGS(k, &rc, DFCL_UINT(j->n), DFCL_UINT(H), DFCL_INT(j->nearest), DFCL_INT(square), DFCL_VALUE(half_power),
                DFCL_VALUE(eps), DFCL_VALUE(scale2), DFCL_MEM(b_pts), DFCL_MEM(b_seg), DFCL_MEM(b_off),
                DFCL_MEM(o.mem));
    if (rc == CL_SUCCESS)
      rc = dfcl_poison(rt, o.mem, sizeof(float) * j->n * H); /* DF_POISON: NaN where nothing writes */
    dfcl_launch(rt, k, j->n, 0, NULL, &rc);
    dfcl_outs_finish(rt, &o, 1, &rc);
    if (rc != CL_SUCCESS) st = df_cl_fail(ctx, rc, "df_weights", "distance_weights");
  }
  dfcl_outs_release(&o, 1); /* the paths that never launched */
  dfcl_kernel_release(&k);
  dfcl_mem_release(&b_pts), dfcl_mem_release(&b_seg), dfcl_mem_release(&b_off), dfcl_mem_release(&b_w);
  free(seg);
  return st;
}

typedef struct block_stats {
  double lo, hi, partition;
  size_t first_bad; /* the first non-finite weight's index, SIZE_MAX: none */
} block_stats;
typedef struct stats_job {
  const float *w;
  size_t n;
  uint32_t H;
  block_stats *blocks;
} stats_job;

/* Written for speed: at 1M x 64 this pass took longer than the kernel
 * (libm's fmin / fmax calls per weight, one serial sum). Four lanes of
 * partial sums, minima, maxima and a finite flag (x - x is 0 for a
 * finite x, NaN otherwise), so no chain of dependent operations runs
 * through a whole block. */
static void stats_block(void *arg, size_t block) {
  const stats_job *j = arg;
  block_stats *b = &j->blocks[block];
  *b = (block_stats){INFINITY, -INFINITY, 0, SIZE_MAX};
  const uint32_t H = j->H;
  float lo[4] = {INFINITY, INFINITY, INFINITY, INFINITY}, hi[4] = {-INFINITY, -INFINITY, -INFINITY, -INFINITY};
  for (size_t v = block * DF_HOST_BLOCK; v < df_block_end(block, j->n); ++v) {
    const float *r = j->w + v * H;
    double s[4] = {0, 0, 0, 0};
    float fin[4] = {0, 0, 0, 0};
    uint32_t k = 0;
    for (; k + 4 <= H; k += 4)
      for (int q = 0; q < 4; ++q) {
        const float x = r[k + (uint32_t)q];
        s[q] += x, lo[q] = x < lo[q] ? x : lo[q], hi[q] = x > hi[q] ? x : hi[q], fin[q] += x - x;
      }
    for (; k < H; ++k) {
      const float x = r[k];
      s[0] += x, lo[0] = x < lo[0] ? x : lo[0], hi[0] = x > hi[0] ? x : hi[0], fin[0] += x - x;
    }
    if ((fin[0] + fin[1]) + (fin[2] + fin[3]) != 0 && b->first_bad == SIZE_MAX) /* NaN != 0 */
      for (k = 0; k < H && b->first_bad == SIZE_MAX; ++k)
        if (!isfinite(r[k])) b->first_bad = v * H + k;
    const double e = fabs((s[0] + s[1]) + (s[2] + s[3]) - 1);
    b->partition = e > b->partition ? e : b->partition;
  }
  for (int q = 0; q < 4; ++q) b->lo = lo[q] < b->lo ? lo[q] : b->lo, b->hi = hi[q] > b->hi ? hi[q] : b->hi;
}

static const char *method_name(df_weights_method m) {
  static const char *names[] = {"nearest", "inverse distance", "harmonic", "biharmonic", "triharmonic",
                                "bounded biharmonic", "geodesic"};
  return (unsigned)m < 7 ? names[m] : "?";
}

df_status df_weights(df_context *ctx, const df_weights_desc *d, float *weights, df_weights_report *report) {
  static const char *who = "df_weights";
  const double t0 = df_now_ms();
  if (!ctx || !d || !weights) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  if ((unsigned)d->method > DF_WEIGHTS_GEODESIC)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: unknown method %d", who, (int)d->method);
  const int harmonic = d->method >= DF_WEIGHTS_HARMONIC;
  df_weights_desc dt;
  df_mesh pm;
  if (d->tets) { /* the tets' vertices as the point set; their Laplacian in harmonic.c */
    if (d->mesh) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: give mesh or tets, not both", who);
    pm = (df_mesh){d->tets->vertex_count, 0, d->tets->positions, NULL, NULL, NULL};
    dt = *d, dt.mesh = &pm, d = &dt;
  }
  df_status st = df_check_mesh(ctx, who, d->mesh, harmonic && !d->tets, 1);
  if (st) return st;
  const size_t n = d->mesh->vertex_count;
  if (n == 0) { /* nothing to weigh */
    if (report) memset(report, 0, sizeof *report);
    return DF_OK;
  }
  uint32_t *off = NULL;
  if ((st = df_weights_handle_offsets(ctx, who, d->handles, &off))) return st;
  const uint32_t H = d->handles->handle_count;
  df_weights_report rep;
  memset(&rep, 0, sizeof rep);
  const double power = d->power > 0 ? d->power : 2.0, eps = d->epsilon > 0 ? d->epsilon : 1e-6;
  if (!(d->power >= 0 && d->power <= 16) || !(d->epsilon >= 0 && d->epsilon <= 1) ||
      !(d->joint_margin >= 0 && d->joint_margin < 0.5) || !(d->tolerance >= 0 && d->tolerance < 1) ||
      d->max_iterations < 0) {
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                 "%s: power %g (0..16), epsilon %g (0..1), joint_margin %g ([0, 0.5)) or tolerance %g ([0, 1)) out of range",
                 who, d->power, d->epsilon, d->joint_margin, d->tolerance);
  } else if ((unsigned)d->solver > DF_WEIGHTS_SOLVER_CG) {
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: unknown solver %d", who, (int)d->solver);
  } else if (!(st = df_check_index32(ctx, who, "vertices", n, H))) {
    if (d->method == DF_WEIGHTS_BBW) {
      st = df_weights_bbw(ctx, d, off, weights, &rep);
    } else if (d->method == DF_WEIGHTS_GEODESIC) {
      st = df_weights_geodesic(ctx, d, off, weights, &rep);
    } else if (harmonic) {
      st = df_weights_harmonic(ctx, d, off, weights, &rep);
    } else {
      const df_ref_handles rh = {H, d->handles->segments, off};
      const rows_job j = {&rh, d->mesh->positions, n, d->method == DF_WEIGHTS_NEAREST, power, eps,
                          1.0 / df_weights_box_diagonal(d->mesh->positions, n), weights};
      if (ctx->backend == DF_BACKEND_OPENCL) st = distance_device(ctx, &j, d->handles->segment_count);
      else df_parallel_blocks(df_block_count(n), rows_block, (void *)&j);
    }
  }
  free(off);
  /* BBW that ran out of iterations still wrote feasible weights: report them */
  const df_status late = st == DF_ERR_NOT_CONVERGED && d->method == DF_WEIGHTS_BBW ? st : DF_OK;
  if (st && !late) return st;
  /* the figures, block by block on the host's threads (a serial pass was
     as long as the kernel at 1M x 64) */
  const size_t nb = df_block_count(n);
  stats_job sj = {weights, n, H, calloc(nb, sizeof(block_stats))};
  if (!sj.blocks) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  df_parallel_blocks(nb, stats_block, &sj);
  rep.min_weight = INFINITY, rep.max_weight = -INFINITY;
  size_t bad = SIZE_MAX;
  for (size_t b = 0; b < nb; ++b) {
    const block_stats *bs = &sj.blocks[b];
    if (bs->first_bad != SIZE_MAX && bad == SIZE_MAX) bad = bs->first_bad;
    rep.min_weight = fmin(rep.min_weight, bs->lo), rep.max_weight = fmax(rep.max_weight, bs->hi);
    rep.partition_error = fmax(rep.partition_error, bs->partition);
  }
  free(sj.blocks);
  if (bad != SIZE_MAX)
    return df_fail(ctx, DF_ERR_NON_FINITE, "%s: %s weight of vertex %zu, handle %zu is not finite", who,
                   method_name(d->method), bad / H, bad % H);
  rep.ms = df_now_ms() - t0;
  if (report) *report = rep;
  return late;
}

df_status df_weight_handles_snap(df_context *ctx, const df_mesh *mesh, const df_weight_handles *h, uint32_t *vertices,
                                 float *distances) {
  static const char *who = "df_weight_handles_snap";
  if (!vertices) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: vertices is NULL", who);
  df_status st = df_check_mesh(ctx, who, mesh, 0, 1);
  if (st) return st;
  uint32_t *off;
  if ((st = df_weights_handle_offsets(ctx, who, h, &off))) return st;
  const df_ref_handles rh = {h->handle_count, h->segments, off};
  for (uint32_t k = 0; k < h->handle_count; ++k) {
    double best = INFINITY;
    uint32_t arg = 0;
    for (size_t v = 0; v < mesh->vertex_count; ++v) {
      const double x[3] = {mesh->positions[3 * v], mesh->positions[3 * v + 1], mesh->positions[3 * v + 2]};
      double e = INFINITY;
      for (uint32_t s = off[k]; s < off[k + 1]; ++s)
        e = fmin(e, df_ref_segment_distance(x, rh.segments + 6 * (size_t)s, rh.segments + 6 * (size_t)s + 3));
      if (e < best) best = e, arg = (uint32_t)v;
    }
    vertices[k] = arg;
    if (distances) distances[k] = (float)best;
  }
  free(off);
  return DF_OK;
}
