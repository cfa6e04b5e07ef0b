/* Facial rigs: X = X0 + sum_i beta_i B_i^ID + sum_j theta_j B_j^Exp, the
 * expression channels named by ARKit's 52 blendshape names, evaluated by
 * df_blendshapes (kernels/blendshape.cl), and fitted to tracked points by
 * box-constrained least squares on the host (projected Newton on the
 * normal equations; docs/algorithms.md). */
#include "core/internal.h"

#include <ctype.h>
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static const char *const arkit[DF_ARKIT_COUNT] = {
    "eyeBlinkLeft",     "eyeLookDownLeft",   "eyeLookInLeft",     "eyeLookOutLeft",     "eyeLookUpLeft",
    "eyeSquintLeft",    "eyeWideLeft",       "eyeBlinkRight",     "eyeLookDownRight",   "eyeLookInRight",
    "eyeLookOutRight",  "eyeLookUpRight",    "eyeSquintRight",    "eyeWideRight",       "jawForward",
    "jawLeft",          "jawRight",          "jawOpen",           "mouthClose",         "mouthFunnel",
    "mouthPucker",      "mouthLeft",         "mouthRight",        "mouthSmileLeft",     "mouthSmileRight",
    "mouthFrownLeft",   "mouthFrownRight",   "mouthDimpleLeft",   "mouthDimpleRight",   "mouthStretchLeft",
    "mouthStretchRight", "mouthRollLower",   "mouthRollUpper",    "mouthShrugLower",    "mouthShrugUpper",
    "mouthPressLeft",   "mouthPressRight",   "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
    "mouthUpperUpRight", "browDownLeft",     "browDownRight",     "browInnerUp",        "browOuterUpLeft",
    "browOuterUpRight", "cheekPuff",         "cheekSquintLeft",   "cheekSquintRight",   "noseSneerLeft",
    "noseSneerRight",   "tongueOut"};

const char *df_arkit_name(uint32_t i) { return i < DF_ARKIT_COUNT ? arkit[i] : NULL; }

df_status df_arkit_find(const char *name, uint32_t *index) {
  if (!index) return DF_ERR_INVALID_ARGUMENT;
  *index = DF_ARKIT_COUNT;
  for (uint32_t i = 0; name && i < DF_ARKIT_COUNT; ++i)
    if (!strcasecmp(name, arkit[i])) return *index = i, DF_OK;
  return DF_ERR_INVALID_ARGUMENT;
}

struct df_face {
  df_context *ctx;
  size_t n;
  uint32_t nb, ne;              /* identity, expression channels */
  float *base, *deltas;         /* n x 3; (nb + ne) x n x 3: identity first */
  char **names;                 /* ne */
  int *arkit_index;             /* ne: -1 unknown */
  df_blendshapes *shapes;
  /* the Gram matrix of the last landmark set */
  uint32_t *lm;
  size_t lm_count;
  int lm_all;
  double *gram;                 /* (nb + ne)^2, A^T A */
  df_face_info info;
};

void df_face_destroy(df_face *f) {
  if (!f) return;
  for (uint32_t j = 0; f->names && j < f->ne; ++j) free(f->names[j]);
  free(f->names), free(f->arkit_index), free(f->base), free(f->deltas), free(f->lm), free(f->gram);
  df_blendshapes_destroy(f->shapes);
  free(f);
}

df_status df_face_create(df_context *ctx, const df_face_desc *d, df_face **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_create: out is NULL");
  *out = NULL;
  if (!ctx || !d || !d->base || (d->identity_count && !d->identity) || (d->expression_count && !d->expressions))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_create: NULL argument");
  if (d->vertex_count == 0 || d->identity_count + (size_t)d->expression_count == 0 ||
      d->identity_count + (size_t)d->expression_count > 4096)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_create: %zu vertices, %u + %u channels (1..4096 channels)",
                   d->vertex_count, d->identity_count, d->expression_count);
  df_status st0 = df_check_index32(ctx, "df_face_create", "vertices", d->vertex_count, DF_MESH_INDEX_STRIDE);
  if (st0) return st0;
  df_face *f = calloc(1, sizeof *f);
  if (!f) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_face_create: out of memory");
  f->ctx = ctx, f->n = d->vertex_count, f->nb = d->identity_count, f->ne = d->expression_count;
  const size_t n = f->n, T = (size_t)f->nb + f->ne;
  df_status st = DF_OK;
  f->base = malloc(sizeof(float) * 3 * n);
  f->deltas = malloc(sizeof(float) * 3 * n * T);
  f->names = calloc(f->ne ? f->ne : 1, sizeof(char *));
  f->arkit_index = malloc(sizeof(int) * (f->ne ? f->ne : 1));
  df_blendshape_target *tg = calloc(T, sizeof *tg);
  if (!f->base || !f->deltas || !f->names || !f->arkit_index || !tg) {
    free(tg);
    df_face_destroy(f);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_face_create: out of memory");
  }
  memcpy(f->base, d->base, sizeof(float) * 3 * n);
  if (f->nb) memcpy(f->deltas, d->identity, sizeof(float) * 3 * n * f->nb);
  if (f->ne) memcpy(f->deltas + 3 * n * f->nb, d->expressions, sizeof(float) * 3 * n * f->ne);
  for (uint32_t j = 0; j < f->ne; ++j) {
    const char *nm = d->expression_names && d->expression_names[j] ? d->expression_names[j] : "";
    f->names[j] = malloc(strlen(nm) + 1);
    if (!f->names[j]) {
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_face_create: out of memory");
      break;
    }
    strcpy(f->names[j], nm);
    uint32_t ai;
    f->arkit_index[j] = df_arkit_find(nm, &ai) == DF_OK ? (int)ai : -1;
    if (f->arkit_index[j] < 0) {
      if (f->info.unknown_names == 0) f->info.first_unknown = j;
      f->info.unknown_names++;
    } else {
      for (uint32_t k = 0; k < j; ++k)
        if (f->arkit_index[k] == f->arkit_index[j] && !st)
          st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_create: expressions %u and %u are both '%s'", k, j, arkit[f->arkit_index[j]]);
    }
  }
  for (size_t t = 0; t < T; ++t) tg[t].positions = f->deltas + 3 * n * t;
  df_blendshapes_desc bd = {n, (uint32_t)T, f->base, NULL, tg};
  if (!st) st = df_blendshapes_create(ctx, &bd, &f->shapes); /* checks finite values, names the target */
  free(tg);
  if (st) {
    df_face_destroy(f);
    return st;
  }
  f->info.vertex_count = n, f->info.identity_count = f->nb, f->info.expression_count = f->ne;
  f->info.expression_names = (const char *const *)f->names, f->info.arkit_index = f->arkit_index;
  *out = f;
  return DF_OK;
}

df_status df_face_get_info(const df_face *f, df_face_info *info) {
  if (!f || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = f->info;
  return DF_OK;
}

/* Identity targets are the ones named "identity..." or "id_..." / "id:...";
 * every other target is an expression channel. */
static int is_identity_name(const char *s) {
  return !strncasecmp(s, "identity", 8) || !strncasecmp(s, "id_", 3) || !strncasecmp(s, "id:", 3);
}

df_status df_face_from_gltf(df_context *ctx, const df_gltf *g, size_t draw, df_face **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_from_gltf: out is NULL");
  *out = NULL;
  df_gltf_draw dr;
  df_status st = df_gltf_get_draw(g, draw, &dr);
  if (st) return st;
  if (dr.morph_targets == 0)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_from_gltf: draw %zu (mesh '%s') has no morph targets", draw,
                   dr.mesh_name);
  const size_t n = dr.vertex_count;
  const float *base;
  if ((st = df_gltf_draw_rest(g, draw, &base, NULL))) return st;
  float *id = malloc(sizeof(float) * 3 * n * dr.morph_targets), *ex = malloc(sizeof(float) * 3 * n * dr.morph_targets);
  const char **names = malloc(sizeof(char *) * dr.morph_targets);
  uint32_t nb = 0, ne = 0;
  if (!id || !ex || !names) {
    free(id), free(ex), free(names);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_face_from_gltf: out of memory");
  }
  for (uint32_t t = 0; t < dr.morph_targets; ++t) {
    const float *dp;
    df_gltf_draw_target(g, draw, t, &dp, NULL);
    const char *nm = df_gltf_target_name(g, dr.mesh, t);
    float *dst = is_identity_name(nm) ? id + 3 * n * nb++ : (names[ne] = nm, ex + 3 * n * ne++);
    if (dp) memcpy(dst, dp, sizeof(float) * 3 * n);
    else memset(dst, 0, sizeof(float) * 3 * n);
  }
  df_face_desc d = {n, base, nb, id, ne, ex, names};
  st = df_face_create(ctx, &d, out);
  free(id), free(ex), free(names);
  return st;
}

static df_status run_packed(df_face *f, const float *identity, const float *expression, float *positions) {
  if (!f) return DF_ERR_INVALID_ARGUMENT;
  if (!positions || (f->nb && !identity) || (f->ne && !expression))
    return df_fail(f->ctx, DF_ERR_INVALID_ARGUMENT, "df_face_run: NULL argument");
  float *w = malloc(sizeof(float) * (f->nb + (size_t)f->ne));
  if (!w) return df_fail(f->ctx, DF_ERR_OUT_OF_MEMORY, "df_face_run: out of memory");
  if (f->nb) memcpy(w, identity, sizeof(float) * f->nb);
  if (f->ne) memcpy(w + f->nb, expression, sizeof(float) * f->ne);
  const df_blendshapes_input in = {DF_VIEW(w, f->nb + (size_t)f->ne)};
  const df_blendshapes_output out = {DF_VIEW_MUT(positions, 3 * f->n), {0}};
  df_status st = df_blendshapes_run(f->shapes, &in, &out);
  free(w);
  return st;
}

df_status df_face_run(df_face *f, const df_face_input *in, const df_face_output *out) {
  if (!f) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(f->ctx, DF_ERR_INVALID_ARGUMENT, "df_face_run: %s is NULL", in ? "out" : "in");
  const void *id = NULL, *ex = NULL;
  void *ic = NULL, *ec = NULL, *p, *ps = NULL, *zeros = NULL;
  df_status st = DF_OK;
  if (in->identity.data) st = df_view_in(f->ctx, "in.identity", &in->identity, f->nb, 4, &id, &ic);
  if (!st && in->expression.data) st = df_view_in(f->ctx, "in.expression", &in->expression, f->ne, 4, &ex, &ec);
  if (!st && ((!id && f->nb) || (!ex && f->ne))) { /* an absent set of channels is all 0 */
    if (!(zeros = calloc((size_t)f->nb + f->ne + 1, sizeof(float))))
      st = df_fail(f->ctx, DF_ERR_OUT_OF_MEMORY, "df_face_run: out of memory");
    if (!id) id = zeros;
    if (!ex) ex = zeros;
  }
  if (!st) st = df_view_out(f->ctx, "out.positions", &out->positions, f->n, 12, &p, &ps);
  if (!st) st = run_packed(f, id, ex, p);
  df_view_out_done(&out->positions, f->n, 12, ps, !st);
  free(ic), free(ec), free(zeros);
  return st;
}

/* ----------------------------------------------------------------- fitting */

/* Objective 1/2 x^T H x - g^T x. */
static double quad(const double *H, const double *g, const double *x, size_t m) {
  double s = 0;
  for (size_t i = 0; i < m; ++i) {
    double hx = 0;
    for (size_t j = 0; j < m; ++j) hx += H[i * m + j] * x[j];
    s += x[i] * (0.5 * hx - g[i]);
  }
  return s;
}

/* min 1/2 x^T H x - g^T x over lo <= x <= hi, H symmetric positive
 * definite (m x m, row-major): projected Newton (Bertsekas 1982). Each
 * iteration fixes the variables at a bound whose gradient pushes outward,
 * takes the Newton step on the others (Cholesky of their block of H) and
 * backtracks along the projection of that step until the objective drops.
 * Returns the iteration count, or -1 when out of memory. */
static int box_qp(const double *H, const double *g, const double *lo, const double *hi, double *x, size_t m, int max_iter,
                  double tol, int *converged) {
  double *grad = malloc(sizeof(double) * m), *Hf = malloc(sizeof(double) * m * m), *d = malloc(sizeof(double) * m),
         *xn = malloc(sizeof(double) * m);
  size_t *fr = malloc(sizeof(size_t) * m);
  if (!grad || !Hf || !d || !xn || !fr) {
    free(grad), free(Hf), free(d), free(xn), free(fr);
    return -1;
  }
  double gscale = 0;
  for (size_t i = 0; i < m; ++i) gscale = fmax(gscale, fabs(g[i]));
  for (size_t i = 0; i < m; ++i) x[i] = fmin(hi[i], fmax(lo[i], x[i]));
  *converged = 0;
  int it = 0;
  for (; it < max_iter; ++it) {
    double pg = 0;
    size_t nf = 0;
    for (size_t i = 0; i < m; ++i) {
      double s = -g[i];
      for (size_t j = 0; j < m; ++j) s += H[i * m + j] * x[j];
      grad[i] = s;
      int at_lo = x[i] <= lo[i] && s > 0, at_hi = x[i] >= hi[i] && s < 0;
      if (!at_lo && !at_hi) fr[nf++] = i, pg = fmax(pg, fabs(s));
    }
    if (pg <= tol * (1 + gscale)) {
      *converged = 1;
      break;
    }
    for (size_t a = 0; a < nf; ++a) {
      for (size_t b = 0; b < nf; ++b) Hf[a * nf + b] = H[fr[a] * m + fr[b]];
      d[a] = -grad[fr[a]];
    }
    lapack_int info = LAPACKE_dposv(LAPACK_ROW_MAJOR, 'U', (lapack_int)nf, 1, Hf, (lapack_int)nf, d, 1);
    double step[4096];
    memset(step, 0, sizeof(double) * m);
    if (info == 0)
      for (size_t a = 0; a < nf; ++a) step[fr[a]] = d[a];
    else /* not expected for a positive definite H: fall back to the gradient */
      for (size_t a = 0; a < nf; ++a) step[fr[a]] = -grad[fr[a]];
    const double f0 = quad(H, g, x, m);
    double alpha = 1;
    int moved = 0;
    for (int k = 0; k < 40; ++k, alpha *= 0.5) {
      double dec = 0;
      for (size_t i = 0; i < m; ++i) xn[i] = fmin(hi[i], fmax(lo[i], x[i] + alpha * step[i])), dec += grad[i] * (xn[i] - x[i]);
      if (quad(H, g, xn, m) <= f0 + 1e-4 * dec) {
        moved = 1;
        break;
      }
    }
    if (!moved) break; /* no descent left at working precision */
    memcpy(x, xn, sizeof(double) * m);
  }
  free(grad), free(Hf), free(d), free(xn), free(fr);
  return it;
}

static df_status set_landmarks(df_face *f, const uint32_t *lm, size_t L) {
  const size_t n = f->n, m = (size_t)f->nb + f->ne;
  const int all = lm == NULL;
  if (f->gram && f->lm_all == all && f->lm_count == L && (all || !memcmp(f->lm, lm, sizeof(uint32_t) * L))) return DF_OK;
  free(f->gram), free(f->lm);
  f->gram = calloc(m * m, sizeof(double));
  f->lm = malloc(sizeof(uint32_t) * (L ? L : 1));
  double *col = malloc(sizeof(double) * 3 * L * m);
  if (!f->gram || !f->lm || !col) {
    free(col), free(f->gram), f->gram = NULL;
    return df_fail(f->ctx, DF_ERR_OUT_OF_MEMORY, "df_face_fit: out of memory for the %zu x %zu normal equations", m, m);
  }
  for (size_t l = 0; l < L; ++l) f->lm[l] = all ? (uint32_t)l : lm[l];
  /* A (3L x m), column-major by channel, then A^T A */
  for (size_t k = 0; k < m; ++k)
    for (size_t l = 0; l < L; ++l)
      for (int c = 0; c < 3; ++c) col[k * 3 * L + 3 * l + (size_t)c] = f->deltas[3 * n * k + 3 * (size_t)f->lm[l] + (size_t)c];
  for (size_t a = 0; a < m; ++a)
    for (size_t b = a; b < m; ++b) {
      double s = 0;
      for (size_t r = 0; r < 3 * L; ++r) s += col[a * 3 * L + r] * col[b * 3 * L + r];
      f->gram[a * m + b] = f->gram[b * m + a] = s;
    }
  free(col);
  f->lm_count = L, f->lm_all = all;
  return DF_OK;
}

df_status df_face_fit(df_face *f, const float *target, const df_face_fit_options *o, float *identity, float *expression,
                      df_face_fit_report *report) {
  if (!f) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = f->ctx;
  if (!target || (f->nb && !identity) || (f->ne && !expression))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_fit: NULL argument");
  const size_t n = f->n, m = (size_t)f->nb + f->ne;
  const uint32_t *lm = o && o->landmarks ? o->landmarks : NULL;
  const size_t L = lm ? o->landmark_count : n;
  const double ar = o ? o->identity_regularization : 0, er = o ? o->expression_regularization : 0;
  if (o && (!(o->identity_bound >= 0) || !isfinite(o->identity_bound)))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_fit: identity_bound %g must be finite and >= 0", o->identity_bound);
  if (o && (o->flags & ~DF_FACE_FIT_HOLD_IDENTITY))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_fit: unknown flags 0x%x", o->flags & ~DF_FACE_FIT_HOLD_IDENTITY);
  const double bound = o && (o->flags & DF_FACE_FIT_HOLD_IDENTITY) ? 0.0
                       : o && o->identity_bound > 0 ? o->identity_bound
                                                    : DF_FACE_DEFAULT_IDENTITY_BOUND;
  if (lm && L == 0) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_fit: landmarks given but landmark_count is 0");
  if (!(ar >= 0) || !(er >= 0) || !isfinite(ar) || !isfinite(er))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_fit: regularization weights must be finite and >= 0");
  for (size_t l = 0; lm && l < L; ++l) {
    if (lm[l] >= n)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_fit: landmark %zu is vertex %u, not below %zu", l, lm[l], n);
    for (size_t k = 0; k < l; ++k)
      if (lm[k] == lm[l]) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_fit: landmarks %zu and %zu are both vertex %u", k, l, lm[l]);
  }
  for (size_t i = 0; i < 3 * L; ++i)
    if (!isfinite(target[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_face_fit: target point %zu is not finite", i / 3);
  if (3 * L < m && ((f->nb && ar == 0) || (f->ne && er == 0)))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_face_fit: %zu landmarks give %zu equations for %zu unknowns; without regularization of every channel "
                   "the fit is underdetermined (set identity_regularization and expression_regularization > 0)",
                   L, 3 * L, m);
  double t0 = df_now_ms();
  df_status st = set_landmarks(f, lm, L);
  if (st) return st;
  double *H = malloc(sizeof(double) * m * m), *g = calloc(m, sizeof(double)), *x = calloc(m, sizeof(double)),
         *lo = malloc(sizeof(double) * m), *hi = malloc(sizeof(double) * m), *chk = malloc(sizeof(double) * m * m);
  float *fit = malloc(sizeof(float) * 3 * n);
  if (!H || !g || !x || !lo || !hi || !chk || !fit) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_face_fit: out of memory");
    goto done;
  }
  memcpy(H, f->gram, sizeof(double) * m * m);
  for (size_t k = 0; k < m; ++k) {
    H[k * m + k] += k < f->nb ? ar : er;
    lo[k] = k < f->nb ? -bound : 0, hi[k] = k < f->nb ? bound : 1; /* x starts at 0 (calloc) */
    for (size_t l = 0; l < L; ++l)
      for (int c = 0; c < 3; ++c) {
        size_t v = f->lm[l];
        g[k] += (double)f->deltas[3 * n * k + 3 * v + (size_t)c] * ((double)target[3 * l + (size_t)c] - f->base[3 * v + (size_t)c]);
      }
  }
  memcpy(chk, H, sizeof(double) * m * m);
  if (LAPACKE_dpotrf(LAPACK_ROW_MAJOR, 'U', (lapack_int)m, chk, (lapack_int)m) != 0) {
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                 "df_face_fit: the normal equations are singular (channels not independent at these %zu landmarks); "
                 "add regularization",
                 L);
    goto done;
  }
  int conv = 0;
  int it = box_qp(H, g, lo, hi, x, m, o && o->max_iterations ? (int)o->max_iterations : DF_FACE_FIT_DEFAULT_MAX_ITERATIONS,
                  o && o->tolerance > 0 ? o->tolerance : DF_FACE_FIT_DEFAULT_TOLERANCE, &conv);
  if (it < 0) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_face_fit: out of memory");
    goto done;
  }
  for (size_t k = 0; k < f->nb; ++k) identity[k] = (float)x[k];
  for (size_t k = 0; k < f->ne; ++k) expression[k] = (float)x[f->nb + k];
  /* the residual of the fitted face, evaluated on the context's device */
  if ((st = run_packed(f, identity, expression, fit))) goto done;
  double ss = 0;
  for (size_t l = 0; l < L; ++l)
    for (int c = 0; c < 3; ++c) {
      double e = (double)fit[3 * (size_t)f->lm[l] + (size_t)c] - target[3 * l + (size_t)c];
      ss += e * e;
    }
  if (report) {
    memset(report, 0, sizeof *report);
    report->iterations = (uint32_t)it, report->converged = conv;
    report->rms = sqrt(ss / (double)L);
    for (size_t k = 0; k < m; ++k) {
      report->at_lower += x[k] <= lo[k];
      report->at_upper += x[k] >= hi[k];
    }
    report->ms = df_now_ms() - t0;
  }
done:
  free(H), free(g), free(x), free(lo), free(hi), free(chk), free(fit);
  return st;
}

/* ------------------------------------------------------- synthetic face */

static double hash01(uint32_t x) {
  x ^= x >> 16, x *= 0x7feb352dU, x ^= x >> 15, x *= 0x846ca68bU, x ^= x >> 16;
  return x / 4294967296.0;
}

df_status df_face_synthetic(df_context *ctx, const df_face_synthetic_options *options, df_face **out,
                            df_morph_mesh *mesh) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_synthetic: out is NULL");
  *out = NULL;
  if (!options) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_synthetic: options is NULL");
  const uint32_t resolution = options->resolution, identity_count = options->identity_count;
  if (resolution < 4 || resolution > 1024 || identity_count > 64)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_face_synthetic: resolution %u (4..1024), identity_count %u (<= 64)",
                   resolution, identity_count);
  const uint32_t R = resolution, E = DF_ARKIT_COUNT, B = identity_count;
  const size_t n = (size_t)R * R, F = 2 * (size_t)(R - 1) * (R - 1);
  float *base = malloc(sizeof(float) * 3 * n), *d = calloc(3 * n * (B + (size_t)E), sizeof(float));
  uint32_t *tri = malloc(sizeof(uint32_t) * 3 * F);
  if (!base || !d || !tri) {
    free(base), free(d), free(tri);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_face_synthetic: out of memory");
  }
  /* a face-sized cap of an ellipsoid: u, v in [-1, 1], z towards the viewer */
  for (uint32_t i = 0; i < R; ++i)
    for (uint32_t j = 0; j < R; ++j) {
      size_t v = (size_t)i * R + j;
      double u = 2.0 * j / (R - 1) - 1, w = 2.0 * i / (R - 1) - 1;
      base[3 * v] = (float)(0.08 * u), base[3 * v + 1] = (float)(0.11 * w);
      base[3 * v + 2] = (float)(0.06 * sqrt(fmax(0, 1.2 - 0.6 * u * u - 0.5 * w * w)));
    }
  size_t k = 0;
  for (uint32_t i = 0; i + 1 < R; ++i)
    for (uint32_t j = 0; j + 1 < R; ++j) {
      uint32_t a = i * R + j, b = a + 1, c = a + R, e = c + 1;
      tri[k++] = a, tri[k++] = b, tri[k++] = e, tri[k++] = a, tri[k++] = e, tri[k++] = c;
    }
  /* identity: smooth global fields; expressions: a bump at a pseudo-random
   * place with a pseudo-random direction each */
  for (uint32_t t = 0; t < B + E; ++t) {
    double cx = 0.16 * hash01(3 * t + 1) - 0.08, cy = 0.22 * hash01(3 * t + 2) - 0.11, rad = 0.02 + 0.03 * hash01(3 * t + 3);
    double dir[3] = {hash01(7 * t + 11) - 0.5, hash01(7 * t + 12) - 0.5, hash01(7 * t + 13) - 0.5};
    double fx = 5 + 30 * hash01(t + 500), fy = 5 + 30 * hash01(t + 600), ph = 6.28 * hash01(t + 700);
    for (size_t v = 0; v < n; ++v) {
      const float *x = base + 3 * v;
      double s;
      if (t < B) s = 0.004 * sin(fx * x[0] + ph) * cos(fy * x[1]);
      else s = 0.01 * exp(-((x[0] - cx) * (x[0] - cx) + (x[1] - cy) * (x[1] - cy)) / (rad * rad));
      for (int c = 0; c < 3; ++c) d[3 * n * t + 3 * v + (size_t)c] = (float)(s * dir[c]);
    }
  }
  char **names = malloc(sizeof(char *) * (B + (size_t)E));
  if (!names) {
    free(base), free(d), free(tri);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_face_synthetic: out of memory");
  }
  df_face_desc desc = {n, base, B, d, E, d + 3 * n * B, arkit};
  df_status st = df_face_create(ctx, &desc, out);
  if (!st && mesh) { /* hand the arrays to the caller for writing (df_morph_mesh_free) */
    for (uint32_t t = 0; t < B + E; ++t) {
      char buf[32];
      snprintf(buf, sizeof buf, "identity_%02u", t);
      const char *s = t < B ? buf : arkit[t - B];
      names[t] = malloc(strlen(s) + 1);
      if (names[t]) strcpy(names[t], s);
    }
    *mesh = (df_morph_mesh){"face", n, F, base, tri, B + E, d, (const char *const *)names, NULL};
    return st;
  }
  free(base), free(d), free(tri), free(names);
  return st;
}

void df_morph_mesh_free(df_morph_mesh *mesh) {
  if (!mesh) return;
  for (uint32_t t = 0; mesh->target_names && t < mesh->target_count; ++t) free((void *)mesh->target_names[t]);
  free((void *)mesh->target_names), free((void *)mesh->positions), free((void *)mesh->triangles), free((void *)mesh->targets);
  memset(mesh, 0, sizeof *mesh);
}
