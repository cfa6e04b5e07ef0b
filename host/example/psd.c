/* Pose-space deformation (Lewis et al. 2000): correctives delta_k sculpted
 * in rest space at example poses theta_k, interpolated over pose space by
 * RBFs, applied before skinning: x' = SKIN(x + delta(x, theta)).
 * Per-shape mode: one RBF (df_rbf, kernels/rbf.cl) maps the pose feature
 * to K example weights shared by all vertices, and the fused rig kernel
 * (kernels/morph_skin.cl) morphs and skins. Per-vertex mode (weighted PSD,
 * Kurihara & Miyata 2004): each vertex measures pose distance with its own
 * skinning weights on the driver joints, so it has its own K x K system;
 * solved and evaluated on the host, then skinned by df_skin. */
#include "skin/skin_internal.h"
#include "ref/rbf.h"
#include "ref/skin.h"

#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PSD_MAX_DRIVERS 16

struct df_psd {
  df_context *ctx;
  df_psd_desc d;            /* pointers not kept */
  size_t n;
  uint32_t K, D, J;         /* examples, drivers, joints */
  uint32_t drivers[PSD_MAX_DRIVERS];
  double *feat;             /* K x 3D example features */
  double shape;
  df_rig *rig;              /* per-shape */
  df_rbf *rbf;              /* per-shape */
  df_skin *skin;            /* per-vertex */
  float *rest, *corr;       /* n x 3, K x n x 3 (per-vertex) */
  double *metric;           /* per-vertex: n x D driver weights */
  double *W;                /* per-vertex: n x K x K inverse of each vertex's Phi */
  float *morphed, *w;
  df_psd_info info;
};

void df_psd_destroy(df_psd *p) {
  if (!p) return;
  df_rig_destroy(p->rig), df_rbf_destroy(p->rbf), df_skin_destroy(p->skin);
  free(p->feat), free(p->rest), free(p->corr), free(p->metric), free(p->W), free(p->morphed), free(p->w);
  free(p);
}

/* The feature of a rotation: the vector part of its unit quaternion on the
 * w >= 0 hemisphere, sin(angle / 2) axis (smooth and unique below 180
 * degrees). Returns -1 for a non-finite or zero quaternion. */
static int feature(const float q[4], double out[3]) {
  double x = q[0], y = q[1], z = q[2], w = q[3], l = sqrt(x * x + y * y + z * z + w * w);
  if (!(l > 1e-12) || !isfinite(l)) return -1;
  double s = (w < 0 ? -1.0 : 1.0) / l;
  out[0] = x * s, out[1] = y * s, out[2] = z * s;
  return 0;
}

static double kernel(const df_psd *p, double r) {
  return df_ref_rbf_phi((int)p->d.kernel, (int)p->d.power, p->shape, r);
}

/* Per-vertex systems: Phi_v[k][l] = phi(d_v(theta_k, theta_l)) with
 * d_v^2 = sum_i m_vi |f_i(k) - f_i(l)|^2, inverted by LAPACK (dposv: the
 * Gaussian and inverse multiquadric matrices are positive definite for
 * distinct points). Vertices under which two examples coincide get a ridge
 * of 1e-9 on the diagonal and are counted. */
static df_status build_per_vertex(df_psd *p) {
  const size_t n = p->n, K = p->K, D = p->D;
  p->W = malloc(sizeof(double) * n * K * K);
  double *A = malloc(sizeof(double) * K * K);
  if (!p->W || !A) {
    free(A);
    return df_fail(p->ctx, DF_ERR_OUT_OF_MEMORY, "df_psd_create: out of memory for %zu per-vertex systems", n);
  }
  for (size_t v = 0; v < n; ++v) {
    double *W = p->W + v * K * K;
    for (int attempt = 0; attempt < 2; ++attempt) {
      for (size_t k = 0; k < K; ++k)
        for (size_t l = 0; l < K; ++l) {
          double d2 = 0;
          for (size_t i = 0; i < D; ++i)
            for (int c = 0; c < 3; ++c) {
              double t = p->feat[3 * D * k + 3 * i + (size_t)c] - p->feat[3 * D * l + 3 * i + (size_t)c];
              d2 += p->metric[v * D + i] * t * t;
            }
          A[k * K + l] = kernel(p, sqrt(d2)) + (attempt && k == l ? 1e-9 : 0);
          W[k * K + l] = k == l;
        }
      if (LAPACKE_dposv(LAPACK_ROW_MAJOR, 'U', (lapack_int)K, (lapack_int)K, A, (lapack_int)K, W, (lapack_int)K) == 0) {
        if (attempt) p->info.ridged_vertices++;
        break;
      }
      if (attempt) {
        free(A);
        return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_create: vertex %zu's pose-space system is singular", v);
      }
    }
  }
  free(A);
  return DF_OK;
}

df_status df_psd_create(df_context *ctx, const df_psd_desc *d, df_psd **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_create: out is NULL");
  *out = NULL;
  if (!ctx || !d || !d->drivers || !d->example_rotations || !d->correctives)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_create: NULL argument");
  if (d->driver_count == 0 || d->driver_count > PSD_MAX_DRIVERS || d->example_count == 0 || d->example_count > 32)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_create: %u drivers (1..%d), %u examples (1..32)", d->driver_count,
                   PSD_MAX_DRIVERS, d->example_count);
  if (d->mode != DF_PSD_PER_SHAPE && d->mode != DF_PSD_PER_VERTEX)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_create: unknown mode %d", (int)d->mode);
  if (d->mode == DF_PSD_PER_SHAPE && 3 * d->driver_count > 16)
    return df_fail(ctx, DF_ERR_UNSUPPORTED, "df_psd_create: per-shape PSD takes at most 5 drivers (a %u-dimensional pose feature)",
                   3 * d->driver_count);
  if (d->mode == DF_PSD_PER_VERTEX && d->kernel != DF_RBF_GAUSSIAN && d->kernel != DF_RBF_INVERSE_MULTIQUADRIC)
    return df_fail(ctx, DF_ERR_UNSUPPORTED, "df_psd_create: per-vertex PSD needs a Gaussian or inverse multiquadric kernel");
  for (uint32_t i = 0; i < d->driver_count; ++i) {
    if (d->drivers[i] >= d->skin.joint_count)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_create: driver %u is joint %u, not below joint_count %u", i,
                     d->drivers[i], d->skin.joint_count);
    for (uint32_t k = 0; k < i; ++k)
      if (d->drivers[k] == d->drivers[i])
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_create: drivers %u and %u are both joint %u", k, i, d->drivers[i]);
  }
  df_psd *p = calloc(1, sizeof *p);
  if (!p) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_psd_create: out of memory");
  p->ctx = ctx, p->d = *d, p->n = d->skin.vertex_count, p->K = d->example_count, p->D = d->driver_count;
  p->J = d->skin.joint_count;
  memcpy(p->drivers, d->drivers, sizeof(uint32_t) * p->D);
  const size_t n = p->n, K = p->K, D = p->D;
  df_status st = DF_OK;
  p->feat = malloc(sizeof(double) * K * 3 * D);
  p->w = malloc(sizeof(float) * K);
  if (!p->feat || !p->w) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_psd_create: out of memory");
    goto fail;
  }
  for (size_t k = 0; k < K; ++k)
    for (size_t i = 0; i < D; ++i)
      if (feature(d->example_rotations + 4 * (D * k + i), p->feat + 3 * (D * k + i))) {
        st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_create: example %zu driver %zu: not a rotation quaternion", k, i);
        goto fail;
      }
  /* shape: given, or 1 / (mean distance from each example to its nearest other) */
  p->shape = d->shape;
  if (!(p->shape > 0) && d->kernel <= DF_RBF_INVERSE_MULTIQUADRIC) {
    double sum = 0;
    for (size_t k = 0; k < K; ++k) {
      double best = INFINITY;
      for (size_t l = 0; l < K; ++l) {
        if (l == k) continue;
        double d2 = 0;
        for (size_t i = 0; i < 3 * D; ++i) d2 += (p->feat[3 * D * k + i] - p->feat[3 * D * l + i]) * (p->feat[3 * D * k + i] - p->feat[3 * D * l + i]);
        best = fmin(best, sqrt(d2));
      }
      sum += isfinite(best) ? best : 1.0;
    }
    p->shape = sum > 0 ? K / sum : 1.0;
  }
  p->info.shape = p->shape;
  for (size_t i = 0; i < K * n * 3; ++i)
    if (!isfinite(d->correctives[i])) {
      st = df_fail(ctx, DF_ERR_NON_FINITE, "df_psd_create: example %zu corrective of vertex %zu is not finite", i / (3 * n),
                   i / 3 % n);
      goto fail;
    }
  if (d->mode == DF_PSD_PER_SHAPE) {
    float *centers = malloc(sizeof(float) * K * 3 * D), *values = calloc(K * K, sizeof(float));
    if (!centers || !values) {
      free(centers), free(values);
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_psd_create: out of memory");
      goto fail;
    }
    for (size_t i = 0; i < K * 3 * D; ++i) centers[i] = (float)p->feat[i];
    for (size_t k = 0; k < K; ++k) values[k * K + k] = 1;
    df_rbf_desc rd = {(uint32_t)(3 * D), (uint32_t)K, K, centers, values, d->kernel, p->shape, d->power, d->tail, 0};
    st = df_rbf_fit(ctx, &rd, &p->rbf); /* coinciding example poses are named there */
    free(centers), free(values);
    if (st) goto fail;
    df_rig_desc rg = {d->skin, (uint32_t)K, d->correctives, NULL};
    if ((st = df_rig_create(ctx, &rg, &p->rig))) goto fail;
  } else {
    df_skin_desc sd = d->skin;
    sd.method = DF_SKIN_LBS;
    sd.normals = (df_view){NULL, 0, 0}, sd.tangents = (df_view){NULL, 0, 0}; /* positions only in this mode */
    if ((st = df_skin_create(ctx, &sd, &p->skin))) goto fail;
    df_ref_skin_data ref;
    int csr;
    cl_mem dev[3];
    df_skin_packed(p->skin, &ref, &csr, dev);
    p->rest = malloc(sizeof(float) * 3 * n), p->corr = malloc(sizeof(float) * 3 * n * K);
    p->metric = calloc(n * D, sizeof(double)), p->morphed = malloc(sizeof(float) * 3 * n);
    if (!p->rest || !p->corr || !p->metric || !p->morphed) {
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_psd_create: out of memory");
      goto fail;
    }
    memcpy(p->rest, ref.positions, sizeof(float) * 3 * n);
    memcpy(p->corr, d->correctives, sizeof(float) * 3 * n * K);
    for (size_t v = 0; v < n; ++v) {
      size_t b = ref.offsets ? ref.offsets[v] : v * ref.influences, e = ref.offsets ? ref.offsets[v + 1] : b + ref.influences;
      double sum = 0;
      for (size_t s = b; s < e; ++s)
        for (size_t i = 0; i < D; ++i)
          if (ref.joints[s] == p->drivers[i]) p->metric[v * D + i] += ref.weights[s], sum += ref.weights[s];
      if (sum == 0) { /* no driver moves this vertex: measure all drivers alike */
        for (size_t i = 0; i < D; ++i) p->metric[v * D + i] = 1.0 / D;
        p->info.undriven_vertices++;
      }
    }
    if ((st = build_per_vertex(p))) goto fail;
  }
  p->info.examples = p->K, p->info.drivers = p->D, p->info.mode = d->mode;
  p->d.drivers = NULL, p->d.example_rotations = NULL, p->d.correctives = NULL;
  memset(&p->d.skin, 0, sizeof p->d.skin);
  *out = p;
  return DF_OK;
fail:
  df_psd_destroy(p);
  return st;
}

static df_status run_packed(df_psd *p, const float *driver_rotations, const float *joint_matrices, float *positions,
                     float *normals, float *weights) {
  if (!p) return DF_ERR_INVALID_ARGUMENT;
  if (!driver_rotations || !joint_matrices || !positions)
    return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_run: NULL argument");
  const size_t n = p->n, K = p->K, D = p->D;
  double f[3 * PSD_MAX_DRIVERS];
  for (size_t i = 0; i < D; ++i)
    if (feature(driver_rotations + 4 * i, f + 3 * i))
      return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_run: driver %zu: not a rotation quaternion", i);
  double t0 = df_now_ms();
  df_status st;
  if (p->d.mode == DF_PSD_PER_SHAPE) {
    float q[3 * PSD_MAX_DRIVERS];
    for (size_t i = 0; i < 3 * D; ++i) q[i] = (float)f[i];
    const df_rbf_input rin = {1, DF_VIEW(q, 3 * D)};
    const df_rbf_output rout = {DF_VIEW_MUT(p->w, K)};
    if ((st = df_rbf_run(p->rbf, &rin, &rout))) return st;
    const df_rig_input rgin = {1, DF_VIEW(p->w, K), DF_VIEW(joint_matrices, 12 * (size_t)p->J)};
    const df_rig_output rgout = {DF_VIEW_MUT(positions, 3 * n), DF_VIEW_MUT(normals, 3 * n)};
    st = df_rig_run(p->rig, &rgin, &rgout);
    if (!st && weights) memcpy(weights, p->w, sizeof(float) * K);
  } else {
    double phi[32], wv[32];
    for (size_t v = 0; v < n; ++v) {
      for (size_t k = 0; k < K; ++k) {
        double d2 = 0;
        for (size_t i = 0; i < D; ++i)
          for (int c = 0; c < 3; ++c) {
            double t = f[3 * i + (size_t)c] - p->feat[3 * D * k + 3 * i + (size_t)c];
            d2 += p->metric[v * D + i] * t * t;
          }
        phi[k] = kernel(p, sqrt(d2));
      }
      const double *W = p->W + v * K * K; /* Phi_v^-1, symmetric */
      for (size_t k = 0; k < K; ++k) {
        wv[k] = 0;
        for (size_t l = 0; l < K; ++l) wv[k] += W[k * K + l] * phi[l];
      }
      for (int c = 0; c < 3; ++c) {
        double x = p->rest[3 * v + (size_t)c];
        for (size_t k = 0; k < K; ++k) x += wv[k] * p->corr[3 * n * k + 3 * v + (size_t)c];
        p->morphed[3 * v + (size_t)c] = (float)x;
      }
    }
    if (normals)
      return df_fail(p->ctx, DF_ERR_UNSUPPORTED, "df_psd_run: per-vertex PSD writes positions only");
    df_skin_rest rest = {{p->morphed, 12 * n, 12}, {NULL, 0, 0}, {NULL, 0, 0}};
    df_skin_output o = {{positions, 12 * n, 12}, {NULL, 0, 0}, {NULL, 0, 0}};
    st = df_skin_set_rest(p->skin, &rest);
    const df_skin_input in = {DF_VIEW(joint_matrices, 12 * (size_t)p->J)};
    if (!st) st = df_skin_run(p->skin, &in, &o);
    if (!st && weights) memset(weights, 0, sizeof(float) * K); /* no shared weights in this mode */
  }
  p->info.last_run_ms = df_now_ms() - t0;
  return st;
}

df_status df_psd_run(df_psd *p, const df_psd_input *in, const df_psd_output *out) {
  if (!p) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "df_psd_run: %s is NULL", in ? "out" : "in");
  const void *q, *m;
  void *qc = NULL, *mc = NULL, *pos, *ps = NULL, *nrm = NULL, *ns = NULL, *w = NULL, *ws = NULL;
  df_status st = df_view_in(p->ctx, "in.driver_rotations", &in->driver_rotations, p->D, 16, &q, &qc);
  if (!st) st = df_view_in(p->ctx, "in.joint_matrices", &in->joint_matrices, p->J, 48, &m, &mc);
  if (!st) st = df_view_out(p->ctx, "out.positions", &out->positions, p->n, 12, &pos, &ps);
  if (!st && out->normals.data) st = df_view_out(p->ctx, "out.normals", &out->normals, p->n, 12, &nrm, &ns);
  if (!st && out->weights.data) st = df_view_out(p->ctx, "out.weights", &out->weights, p->K, 4, &w, &ws);
  if (!st) st = run_packed(p, q, m, pos, nrm, w);
  df_view_out_done(&out->positions, p->n, 12, ps, !st);
  df_view_out_done(&out->normals, p->n, 12, ns, !st);
  df_view_out_done(&out->weights, p->K, 4, ws, !st);
  free(qc), free(mc);
  return st;
}

df_status df_psd_get_info(const df_psd *p, df_psd_info *info) {
  if (!p || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = p->info;
  return DF_OK;
}
