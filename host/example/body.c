/* SMPL-style body models (Loper et al. 2015): template, shape and pose
 * blendshapes, joint regressor, kinematic tree, LBS; evaluated in batches
 * through a df_rig (kernels/morph_skin.cl) whose targets are the shape
 * directions followed by the pose directions. Our own file format
 * (.dfbody, docs/cli.md) and a synthetic body-like generator. */
#include "core/internal.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define BODY_MAGIC "DFBODY\0\0"
#define BODY_VERSION 1u
#define BODY_HEADER 64u

struct df_body {
  df_context *ctx;
  uint32_t V, J, S, P, F, K; /* P = 9 (J - 1) pose features */
  int32_t *parents;
  float *templ;              /* V x 3 */
  uint32_t *faces;           /* F x 3 */
  float *dirs;               /* (S + P) x V x 3: shape directions, then pose directions */
  float *regressor;          /* J x V */
  uint16_t *joints;          /* V x K */
  float *weights;            /* V x K */
  double *jt, *js;           /* regressed template joints J x 3, shape joint directions S x J x 3 */
  df_rig *rig;
  /* per-evaluation tables */
  float *w, *m;              /* bodies x (S + P), bodies x J x 12 */
  size_t cap;
  double last_run_ms;
};

void df_body_destroy(df_body *b) {
  if (!b) return;
  df_rig_destroy(b->rig);
  free(b->parents), free(b->templ), free(b->faces), free(b->dirs), free(b->regressor), free(b->joints),
      free(b->weights), free(b->jt), free(b->js), free(b->w), free(b->m);
  free(b);
}

static df_status check_finite(df_context *ctx, const float *v, size_t count, const char *what) {
  for (size_t i = 0; i < count; ++i)
    if (!isfinite(v[i])) return df_fail(ctx, DF_ERR_NON_FINITE, "body model: %s[%zu] is not finite", what, i);
  return DF_OK;
}

df_status df_body_create(df_context *ctx, const df_body_desc *d, df_body **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_body_create: out is NULL");
  *out = NULL;
  if (!ctx || !d || !d->parents || !d->template_positions || !d->regressor || !d->joints || !d->weights ||
      (d->shape_count && !d->shape_dirs) || (d->joint_count > 1 && !d->pose_dirs) || (d->face_count && !d->faces))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_body_create: NULL argument");
  if (d->vertex_count == 0 || d->vertex_count > (1u << 24) || d->joint_count == 0 || d->joint_count > 256 ||
      d->shape_count > 4096 || d->influences == 0 || d->influences > 64)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_body_create: vertex_count %u (1..2^24), joint_count %u (1..256), shape_count %u (<= 4096), "
                   "influences %u (1..64)",
                   d->vertex_count, d->joint_count, d->shape_count, d->influences);
  if (d->parents[0] != -1)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_body_create: parents[0] = %d; joint 0 must be the root (-1)",
                   (int)d->parents[0]);
  for (uint32_t j = 1; j < d->joint_count; ++j)
    if (d->parents[j] < 0 || (uint32_t)d->parents[j] >= j)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_body_create: parents[%u] = %d; every non-root joint's parent must come before it", j,
                     (int)d->parents[j]);
  for (size_t i = 0; i < 3 * (size_t)d->face_count; ++i)
    if (d->faces[i] >= d->vertex_count)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_body_create: face %zu corner %zu = %u is not below %u vertices",
                     i / 3, i % 3, d->faces[i], d->vertex_count);
  df_body *b = calloc(1, sizeof *b);
  if (!b) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_body_create: out of memory");
  b->ctx = ctx, b->V = d->vertex_count, b->J = d->joint_count, b->S = d->shape_count, b->P = 9 * (d->joint_count - 1);
  b->F = d->face_count, b->K = d->influences;
  const size_t V = b->V, T = (size_t)b->S + b->P;
  df_status st = DF_OK;
  b->parents = malloc(sizeof(int32_t) * b->J);
  b->templ = malloc(sizeof(float) * 3 * V);
  b->faces = malloc(sizeof(uint32_t) * 3 * (b->F ? b->F : 1));
  b->dirs = malloc(sizeof(float) * 3 * V * (T ? T : 1));
  b->regressor = malloc(sizeof(float) * V * b->J);
  b->joints = malloc(sizeof(uint16_t) * V * b->K);
  b->weights = malloc(sizeof(float) * V * b->K);
  b->jt = calloc(3 * (size_t)b->J, sizeof(double));
  b->js = calloc(3 * (size_t)b->J * (b->S ? b->S : 1), sizeof(double));
  if (!b->parents || !b->templ || !b->faces || !b->dirs || !b->regressor || !b->joints || !b->weights || !b->jt || !b->js) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_body_create: out of memory");
    goto fail;
  }
  memcpy(b->parents, d->parents, sizeof(int32_t) * b->J);
  memcpy(b->templ, d->template_positions, sizeof(float) * 3 * V);
  if (b->F) memcpy(b->faces, d->faces, sizeof(uint32_t) * 3 * b->F);
  if (b->S) memcpy(b->dirs, d->shape_dirs, sizeof(float) * 3 * V * b->S);
  if (b->P) memcpy(b->dirs + 3 * V * b->S, d->pose_dirs, sizeof(float) * 3 * V * b->P);
  memcpy(b->regressor, d->regressor, sizeof(float) * V * b->J);
  memcpy(b->joints, d->joints, sizeof(uint16_t) * V * b->K);
  memcpy(b->weights, d->weights, sizeof(float) * V * b->K);
  if ((st = check_finite(ctx, b->templ, 3 * V, "template")) || (st = check_finite(ctx, b->dirs, 3 * V * T, "blendshape")) ||
      (st = check_finite(ctx, b->regressor, V * b->J, "regressor")))
    goto fail;
  /* J(beta) = R (T + S beta) = R T + (R S) beta */
  for (uint32_t j = 0; j < b->J; ++j)
    for (size_t v = 0; v < V; ++v) {
      double r = b->regressor[(size_t)j * V + v];
      if (r == 0) continue;
      for (int c = 0; c < 3; ++c) b->jt[3 * j + c] += r * b->templ[3 * v + c];
      for (uint32_t s = 0; s < b->S; ++s)
        for (int c = 0; c < 3; ++c) b->js[(3 * (size_t)b->J) * s + 3 * j + c] += r * b->dirs[3 * V * s + 3 * v + c];
    }
  df_rig_desc rd = {{V, b->K, b->J, {b->templ, sizeof(float) * 3 * V, 0}, {NULL, 0, 0}, {NULL, 0, 0},
                     {b->joints, sizeof(uint16_t) * V * b->K, 0}, {b->weights, sizeof(float) * V * b->K, 0}, DF_SKIN_LBS, {NULL, 0, 0}},
                    (uint32_t)T, b->dirs, NULL};
  if ((st = df_rig_create(ctx, &rd, &b->rig))) goto fail;
  *out = b;
  return DF_OK;
fail:
  df_body_destroy(b);
  return st;
}

df_status df_body_get_info(const df_body *b, df_body_info *info) {
  if (!b || !info) return DF_ERR_INVALID_ARGUMENT;
  memset(info, 0, sizeof *info);
  info->vertex_count = b->V, info->joint_count = b->J, info->shape_count = b->S, info->pose_count = b->P;
  info->face_count = b->F, info->influences = b->K;
  info->parents = b->parents, info->template_positions = b->templ, info->faces = b->faces;
  info->last_run_ms = b->last_run_ms;
  df_rig_info ri;
  df_rig_get_info(b->rig, &ri);
  info->last_kernel_ms = ri.last_kernel_ms;
  return DF_OK;
}

/* ------------------------------------------------------------- evaluation */

/* Rodrigues: the rotation by |w| about w / |w| (row-major). */
static void rodrigues(const float w[3], double r[9]) {
  double x = w[0], y = w[1], z = w[2], t = sqrt(x * x + y * y + z * z);
  double c = cos(t), s, k;
  if (t < 1e-8) s = 1 - t * t / 6, k = 0.5 - t * t / 24; /* sin t / t, (1 - cos t) / t^2 */
  else s = sin(t) / t, k = (1 - c) / (t * t);
  r[0] = c + k * x * x, r[1] = k * x * y - s * z, r[2] = k * x * z + s * y;
  r[3] = k * x * y + s * z, r[4] = c + k * y * y, r[5] = k * y * z - s * x;
  r[6] = k * x * z - s * y, r[7] = k * y * z + s * x, r[8] = c + k * z * z;
}

/* A batch as packed arrays (df_body_run's views, packed). */
typedef struct body_batch {
  size_t count;
  const float *betas, *poses, *translations; /* NULL: zeros */
  float *positions, *joints;                 /* joints may be NULL */
  df_skin_method method;
} body_batch;

/* Body i's target weights (beta, then the pose features vec(R_j - I),
 * j >= 1), skinning matrices and posed joints. */

static void prepare(df_body *b, const body_batch *p, size_t i, float *w, float *m) {
  const uint32_t J = b->J, S = b->S;
  const float *beta = p->betas ? p->betas + (size_t)S * i : NULL;
  const float *theta = p->poses ? p->poses + (size_t)3 * J * i : NULL;
  const float *tr = p->translations ? p->translations + 3 * i : NULL;
  double jp[256 * 3], rg[256 * 9], tg[256 * 3];
  for (uint32_t j = 0; j < J; ++j)
    for (int c = 0; c < 3; ++c) {
      double x = b->jt[3 * j + c];
      for (uint32_t s = 0; s < S && beta; ++s) x += (double)beta[s] * b->js[3 * (size_t)J * s + 3 * j + c];
      jp[3 * j + c] = x;
    }
  for (uint32_t s = 0; s < S; ++s) w[s] = beta ? beta[s] : 0.0f;
  for (uint32_t j = 0; j < J; ++j) {
    double r[9];
    const float zero[3] = {0, 0, 0};
    rodrigues(theta ? theta + 3 * j : zero, r);
    if (j > 0)
      for (int e = 0; e < 9; ++e) w[S + 9 * (j - 1) + (uint32_t)e] = (float)(r[e] - (e % 4 == 0 ? 1.0 : 0.0));
    double *R = rg + 9 * j, *t = tg + 3 * j;
    if (j == 0) {
      memcpy(R, r, sizeof r);
      for (int c = 0; c < 3; ++c) t[c] = jp[c];
    } else {
      const uint32_t q = (uint32_t)b->parents[j];
      const double *Rp = rg + 9 * q, *tp = tg + 3 * q;
      for (int a = 0; a < 3; ++a) {
        for (int c = 0; c < 3; ++c) R[3 * a + c] = Rp[3 * a] * r[c] + Rp[3 * a + 1] * r[3 + c] + Rp[3 * a + 2] * r[6 + c];
        t[a] = tp[a];
        for (int c = 0; c < 3; ++c) t[a] += Rp[3 * a + c] * (jp[3 * j + c] - jp[3 * q + c]);
      }
    }
  }
  /* M_j = G_j [I | -J_j], then the global translation */
  for (uint32_t j = 0; j < J; ++j) {
    const double *R = rg + 9 * j, *t = tg + 3 * j;
    float *mj = m + 12 * (size_t)j;
    for (int a = 0; a < 3; ++a) {
      double off = t[a] + (tr ? tr[a] : 0.0);
      for (int c = 0; c < 3; ++c) mj[4 * a + c] = (float)R[3 * a + c], off -= R[3 * a + c] * jp[3 * j + c];
      mj[4 * a + 3] = (float)off;
      if (p->joints) p->joints[(3 * (size_t)J) * i + 3 * j + (size_t)a] = (float)(t[a] + (tr ? tr[a] : 0.0));
    }
  }
}

static df_status run_packed(df_body *b, const body_batch *p) {
  if (!b) return DF_ERR_INVALID_ARGUMENT;
  if (!p || !p->positions || p->count == 0)
    return df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT, "df_body_run: params, positions or a count of 0");
  if (p->method != DF_SKIN_LBS && p->method != DF_SKIN_DQS)
    return df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT, "df_body_run: unknown skinning method %d", (int)p->method);
  const size_t T = (size_t)b->S + b->P, J = b->J;
  for (size_t i = 0; i < p->count; ++i) {
    for (uint32_t s = 0; s < b->S && p->betas; ++s)
      if (!isfinite(p->betas[b->S * i + s]))
        return df_fail(b->ctx, DF_ERR_NON_FINITE, "df_body_run: body %zu beta %u is not finite", i, s);
    for (size_t k = 0; k < 3 * J && p->poses; ++k)
      if (!isfinite(p->poses[3 * J * i + k]))
        return df_fail(b->ctx, DF_ERR_NON_FINITE, "df_body_run: body %zu pose of joint %zu is not finite", i, k / 3);
    for (int c = 0; c < 3 && p->translations; ++c)
      if (!isfinite(p->translations[3 * i + (size_t)c]))
        return df_fail(b->ctx, DF_ERR_NON_FINITE, "df_body_run: body %zu translation is not finite", i);
  }
  double t0 = df_now_ms();
  if (p->count > b->cap) {
    size_t wb, mb;
    if (!df_mul_ok(p->count, T ? T : 1, &wb) || !df_mul_ok(p->count, 12 * J, &mb))
      return df_fail(b->ctx, DF_ERR_SIZE_OVERFLOW, "df_body_run: %zu bodies overflow", p->count);
    float *w = realloc(b->w, sizeof(float) * wb), *m = w ? realloc(b->m, sizeof(float) * mb) : NULL;
    if (w) b->w = w;
    if (m) b->m = m;
    if (!w || !m) return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "df_body_run: out of memory for %zu bodies", p->count);
    b->cap = p->count;
  }
  for (size_t i = 0; i < p->count; ++i) prepare(b, p, i, b->w + T * i, b->m + 12 * J * i);
  const df_rig_input in = {p->count, DF_VIEW(b->w, T * p->count), DF_VIEW(b->m, 12 * J * p->count)};
  const df_rig_output out = {DF_VIEW_MUT(p->positions, 3 * (size_t)b->V * p->count), {0}};
  df_status st = p->method == DF_SKIN_LBS ? df_rig_run(b->rig, &in, &out) : df_rig_run_unfused(b->rig, &in, &out, DF_SKIN_DQS);
  b->last_run_ms = df_now_ms() - t0;
  return st;
}

df_status df_body_run(df_body *b, const df_body_input *in, const df_body_output *out) {
  if (!b) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT, "df_body_run: %s is NULL", in ? "out" : "in");
  const size_t B = in->count;
  size_t nb, nv, nj;
  if (!df_mul_ok(B, b->S, &nb) || !df_mul_ok(B, b->V, &nv) || !df_mul_ok(B, b->J, &nj))
    return df_fail(b->ctx, DF_ERR_SIZE_OVERFLOW, "df_body_run: %zu bodies overflow", B);
  const void *be = NULL, *po = NULL, *tr = NULL;
  void *bc = NULL, *pc = NULL, *tc = NULL, *p = NULL, *ps = NULL, *jt = NULL, *js = NULL;
  df_status st = DF_OK;
  if (in->betas.data) st = df_view_in(b->ctx, "in.betas", &in->betas, nb, 4, &be, &bc);
  if (!st && in->poses.data) st = df_view_in(b->ctx, "in.poses", &in->poses, nj, 12, &po, &pc);
  if (!st && in->translations.data) st = df_view_in(b->ctx, "in.translations", &in->translations, B, 12, &tr, &tc);
  if (!st) st = df_view_out(b->ctx, "out.positions", &out->positions, nv, 12, &p, &ps);
  if (!st && out->joints.data) st = df_view_out(b->ctx, "out.joints", &out->joints, nj, 12, &jt, &js);
  if (!st) {
    const body_batch pb = {B, be, po, tr, p, jt, in->method};
    st = run_packed(b, &pb);
  }
  df_view_out_done(&out->positions, nv, 12, ps, !st);
  df_view_out_done(&out->joints, nj, 12, js, !st);
  free(bc), free(pc), free(tc);
  return st;
}

/* ------------------------------------------------------------- file format */

typedef struct body_header {
  uint32_t V, J, S, F, K, flags;
  uint64_t payload;
} body_header;

static uint64_t payload_bytes(const body_header *h) {
  uint64_t V = h->V, J = h->J, K = h->K, P = 9ull * (h->J ? h->J - 1 : 0);
  uint64_t joints = 2 * V * K;
  joints = (joints + 3) / 4 * 4;
  return 4 * J + 12 * V + 12ull * h->F + 12 * V * (h->S + P) + 4 * J * V + joints + 4 * V * K;
}

static void put32(unsigned char *p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = (unsigned char)(v >> (8 * i));
}
static uint32_t get32(const unsigned char *p) {
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

df_status df_body_write(const df_body *b, const char *path) {
  if (!b || !path) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = b->ctx;
  df_output out;
  df_status st = df_output_open(ctx, path, &out);
  if (st) return st;
  FILE *f = out.f;
  body_header h = {b->V, b->J, b->S, b->F, b->K, 0, 0};
  h.payload = payload_bytes(&h);
  unsigned char hd[BODY_HEADER] = {0};
  memcpy(hd, BODY_MAGIC, 8);
  put32(hd + 8, BODY_VERSION), put32(hd + 12, BODY_HEADER);
  put32(hd + 16, h.V), put32(hd + 20, h.J), put32(hd + 24, h.S), put32(hd + 28, h.F), put32(hd + 32, h.K);
  put32(hd + 36, 0), put32(hd + 40, (uint32_t)h.payload), put32(hd + 44, (uint32_t)(h.payload >> 32));
  const size_t V = b->V, T = (size_t)b->S + b->P;
  fwrite(hd, 1, sizeof hd, f);
  fwrite(b->parents, sizeof(int32_t), b->J, f);
  fwrite(b->templ, sizeof(float), 3 * V, f);
  fwrite(b->faces, sizeof(uint32_t), 3 * (size_t)b->F, f);
  fwrite(b->dirs, sizeof(float), 3 * V * T, f);
  fwrite(b->regressor, sizeof(float), V * b->J, f);
  fwrite(b->joints, sizeof(uint16_t), V * b->K, f);
  if ((V * b->K) % 2) fwrite("\0\0", 1, 2, f);
  fwrite(b->weights, sizeof(float), V * b->K, f);
  return df_output_commit(ctx, &out);
}

df_status df_body_read(df_context *ctx, const char *path, df_body **out) {
  if (!out || !path) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_body_read: NULL argument");
  *out = NULL;
  char *data;
  size_t size;
  df_status st = df_read_file(ctx, path, &data, &size);
  if (st) return st;
  const unsigned char *u = (const unsigned char *)data;
  if (memcmp(u, BODY_MAGIC, size < 8 ? size : 8) != 0) {
    free(data);
    return df_fail(ctx, DF_ERR_IO, "%s: not a libdeform body model (no DFBODY magic)", path);
  }
  if (size < BODY_HEADER) {
    free(data);
    return df_fail(ctx, DF_ERR_IO, "%s: truncated or bad header (%zu bytes, the header alone is %u)", path, size, BODY_HEADER);
  }
  uint32_t version = get32(u + 8), hsize = get32(u + 12);
  if (version != BODY_VERSION) {
    free(data);
    return df_fail(ctx, DF_ERR_IO, "%s: body model version %u; this build reads version %u", path, version, BODY_VERSION);
  }
  if (hsize != BODY_HEADER) {
    free(data);
    return df_fail(ctx, DF_ERR_IO, "%s: truncated or bad header (%zu bytes, header size %u)", path, size, hsize);
  }
  body_header h = {get32(u + 16), get32(u + 20), get32(u + 24), get32(u + 28), get32(u + 32), get32(u + 36),
                   (uint64_t)get32(u + 40) | (uint64_t)get32(u + 44) << 32};
  if (h.V == 0 || h.V > (1u << 24) || h.J == 0 || h.J > 256 || h.S > 4096 || h.K == 0 || h.K > 64 || h.F > (1u << 26)) {
    free(data);
    return df_fail(ctx, DF_ERR_IO, "%s: header counts out of range (vertices %u, joints %u, shapes %u, faces %u, influences %u)",
                   path, h.V, h.J, h.S, h.F, h.K);
  }
  uint64_t need = payload_bytes(&h);
  if (h.payload != need || size - BODY_HEADER != need) {
    free(data);
    return df_fail(ctx, DF_ERR_IO, "%s: truncated or padded: %zu payload bytes, the header's counts need %llu (it says %llu)",
                   path, size - BODY_HEADER, (unsigned long long)need, (unsigned long long)h.payload);
  }
  /* Copy each array out of the byte stream (no aliasing or alignment assumptions). */
  const size_t V = h.V, J = h.J, P = 9 * (J - 1), K = h.K;
  size_t sizes[8] = {4 * J, 12 * V, 12 * (size_t)h.F, 12 * V * h.S, 12 * V * P, 4 * J * V, 2 * V * K, 4 * V * K};
  void *arr[8] = {NULL};
  const unsigned char *p = u + BODY_HEADER;
  for (int i = 0; i < 8; ++i) {
    arr[i] = malloc(sizes[i] ? sizes[i] : 1);
    if (!arr[i]) {
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", path);
      break;
    }
    memcpy(arr[i], p, sizes[i]);
    p += sizes[i];
    if (i == 6 && (V * K) % 2) p += 2;
  }
  free(data);
  if (!st) {
    df_body_desc d = {h.V, h.J, h.S, h.F, h.K, arr[0], arr[1], arr[2], arr[3], arr[4], arr[5], arr[6], arr[7]};
    st = df_body_create(ctx, &d, out);
    if (st) {
      char msg[DF_ERROR_CAPACITY];
      snprintf(msg, sizeof msg, "%s", df_last_error(ctx));
      df_fail(ctx, st, "%s: %s", path, msg);
    }
  }
  for (int i = 0; i < 8; ++i) free(arr[i]);
  return st;
}

/* -------------------------------------------------------- synthetic body */

/* SMPL's kinematic tree and a T-pose skeleton of about SMPL's proportions
 * (metres, y up, facing +z). */
static const int32_t smpl_parents[24] = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};
static const float smpl_joints[24][3] = {
    {0, 0.95f, 0},      {0.09f, 0.87f, 0},  {-0.09f, 0.87f, 0}, {0, 1.05f, 0},      {0.10f, 0.50f, 0},
    {-0.10f, 0.50f, 0}, {0, 1.18f, 0},      {0.11f, 0.09f, 0},  {-0.11f, 0.09f, 0}, {0, 1.30f, 0},
    {0.12f, 0.02f, 0.10f}, {-0.12f, 0.02f, 0.10f}, {0, 1.50f, 0}, {0.07f, 1.42f, 0}, {-0.07f, 1.42f, 0},
    {0, 1.62f, 0},      {0.18f, 1.42f, 0},  {-0.18f, 1.42f, 0}, {0.45f, 1.42f, 0},  {-0.45f, 1.42f, 0},
    {0.70f, 1.42f, 0},  {-0.70f, 1.42f, 0}, {0.78f, 1.42f, 0},  {-0.78f, 1.42f, 0}};
static const float smpl_radius[24] = {0.13f, 0.08f, 0.08f, 0.12f, 0.06f, 0.06f, 0.12f, 0.045f, 0.045f, 0.12f, 0.04f, 0.04f,
                                      0.055f, 0.05f, 0.05f, 0.09f, 0.045f, 0.045f, 0.04f, 0.04f, 0.035f, 0.035f, 0.03f, 0.03f};

static double hash01(uint32_t x) { /* deterministic pseudo-random in [0, 1) */
  x ^= x >> 16, x *= 0x7feb352dU, x ^= x >> 15, x *= 0x846ca68bU, x ^= x >> 16;
  return x / 4294967296.0;
}

df_status df_body_synthetic(df_context *ctx, const df_body_synthetic_options *o, df_body **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_body_synthetic: out is NULL");
  *out = NULL;
  uint32_t rings = o && o->rings ? o->rings : DF_BODY_SYNTHETIC_DEFAULT_RINGS;
  uint32_t segs = o && o->segments ? o->segments : DF_BODY_SYNTHETIC_DEFAULT_SEGMENTS;
  uint32_t S = o && o->shape_count ? o->shape_count : DF_BODY_SYNTHETIC_DEFAULT_SHAPES;
  if (rings < 2 || rings > 256 || segs < 3 || segs > 256 || S > 300)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_body_synthetic: rings %u (2..256), segments %u (3..256), shapes %u (<= 300)",
                   rings, segs, S);
  const uint32_t J = 24, K = 4, P = 9 * (J - 1);
  /* one tube per bone (parent -> child) and one past each leaf */
  uint32_t from[32], to[32], tubes = 0;
  int leaf[24];
  for (uint32_t j = 0; j < J; ++j) leaf[j] = 1;
  for (uint32_t j = 1; j < J; ++j) from[tubes] = (uint32_t)smpl_parents[j], to[tubes++] = j, leaf[smpl_parents[j]] = 0;
  for (uint32_t j = 0; j < J; ++j)
    if (leaf[j]) from[tubes] = j, to[tubes++] = UINT32_MAX;
  const size_t per = (size_t)rings * segs, V = per * tubes, F = (size_t)tubes * (rings - 1) * segs * 2;
  float *templ = malloc(sizeof(float) * 3 * V), *radial = malloc(sizeof(float) * 3 * V);
  float *dirs = calloc(3 * V * (S + P), sizeof(float)), *reg = calloc(V * J, sizeof(float));
  float *wts = calloc(V * K, sizeof(float));
  uint16_t *jts = calloc(V * K, sizeof(uint16_t));
  uint32_t *faces = malloc(sizeof(uint32_t) * 3 * F);
  uint32_t starts[24] = {0};
  df_status st = DF_OK;
  if (!templ || !radial || !dirs || !reg || !wts || !jts || !faces) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_body_synthetic: out of memory");
    goto done;
  }
  for (uint32_t t = 0; t < tubes; ++t) starts[from[t]] += segs;
  size_t fi = 0;
  for (uint32_t t = 0; t < tubes; ++t) {
    const uint32_t p = from[t], c = to[t];
    double a[3], e[3];
    for (int k = 0; k < 3; ++k) a[k] = smpl_joints[p][k];
    if (c != UINT32_MAX) {
      for (int k = 0; k < 3; ++k) e[k] = smpl_joints[c][k];
    } else { /* past a leaf: along its bone (the head straight up) */
      const uint32_t q = (uint32_t)smpl_parents[p];
      double d[3], l = 0;
      for (int k = 0; k < 3; ++k) d[k] = smpl_joints[p][k] - smpl_joints[q][k], l += d[k] * d[k];
      l = sqrt(l);
      double len = p == 15 ? 0.22 : (p == 10 || p == 11) ? 0.12 : 0.09;
      for (int k = 0; k < 3; ++k) e[k] = a[k] + (p == 15 ? (k == 1) : d[k] / l) * len;
    }
    double ax[3], l = 0, u[3], w[3];
    for (int k = 0; k < 3; ++k) ax[k] = e[k] - a[k], l += ax[k] * ax[k];
    l = sqrt(l);
    for (int k = 0; k < 3; ++k) ax[k] /= l;
    /* u: perpendicular to the axis, w = axis x u */
    double h[3] = {fabs(ax[0]) < 0.9 ? 1 : 0, fabs(ax[0]) < 0.9 ? 0 : 1, 0}, dot = h[0] * ax[0] + h[1] * ax[1];
    for (int k = 0; k < 3; ++k) u[k] = h[k] - dot * ax[k];
    double ul = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (int k = 0; k < 3; ++k) u[k] /= ul;
    w[0] = ax[1] * u[2] - ax[2] * u[1], w[1] = ax[2] * u[0] - ax[0] * u[2], w[2] = ax[0] * u[1] - ax[1] * u[0];
    const double r0 = smpl_radius[p], r1 = c != UINT32_MAX ? smpl_radius[c] : 0.6 * smpl_radius[p];
    for (uint32_t i = 0; i < rings; ++i) {
      const double s = (double)i / (rings - 1), rad = r0 + (r1 - r0) * s;
      for (uint32_t g = 0; g < segs; ++g) {
        const size_t v = t * per + (size_t)i * segs + g;
        const double phi = 2 * M_PI * g / segs, cs = cos(phi), sn = sin(phi);
        for (int k = 0; k < 3; ++k) {
          double rd = cs * u[k] + sn * w[k];
          templ[3 * v + k] = (float)(a[k] + s * l * ax[k] + rad * rd);
          radial[3 * v + k] = (float)(rad * rd);
        }
        /* the bone follows its start joint, blending into the parent at
         * the start and into the child at the end */
        double wp = smpl_parents[p] >= 0 ? fmax(0, 0.5 - 2 * s) : 0, wc = c != UINT32_MAX ? fmax(0, 2 * s - 1.5) : 0;
        jts[K * v] = (uint16_t)p, wts[K * v] = (float)(1 - wp - wc);
        jts[K * v + 1] = (uint16_t)(smpl_parents[p] >= 0 ? (uint32_t)smpl_parents[p] : p), wts[K * v + 1] = (float)wp;
        jts[K * v + 2] = (uint16_t)(c != UINT32_MAX ? c : p), wts[K * v + 2] = (float)wc;
        jts[K * v + 3] = (uint16_t)p, wts[K * v + 3] = 0;
        if (i == 0) reg[(size_t)p * V + v] = 1.0f / (float)starts[p]; /* the start ring's centre is the joint */
      }
    }
    for (uint32_t i = 0; i + 1 < rings; ++i)
      for (uint32_t g = 0; g < segs; ++g) {
        uint32_t a0 = (uint32_t)(t * per + (size_t)i * segs + g), a1 = (uint32_t)(t * per + (size_t)i * segs + (g + 1) % segs);
        uint32_t b0 = a0 + segs, b1 = a1 + segs;
        faces[fi++] = a0, faces[fi++] = a1, faces[fi++] = b1;
        faces[fi++] = a0, faces[fi++] = b1, faces[fi++] = b0;
      }
  }
  /* shape directions: stature, girth, then smooth low-frequency fields */
  for (uint32_t s = 0; s < S; ++s)
    for (size_t v = 0; v < V; ++v) {
      float *d = dirs + 3 * V * s + 3 * v;
      const float *x = templ + 3 * v;
      if (s == 0) d[1] = 0.05f * x[1];
      else if (s == 1)
        for (int k = 0; k < 3; ++k) d[k] = 0.15f * radial[3 * v + k];
      else
        for (int k = 0; k < 3; ++k) {
          double f0 = 1 + 3 * hash01(97 * s + 7 * (uint32_t)k), ph = 2 * M_PI * hash01(89 * s + (uint32_t)k + 1000);
          d[k] = (float)(0.01 * sin(f0 * x[0] + 1.3 * f0 * x[1] - 0.7 * f0 * x[2] + ph));
        }
    }
  /* pose directions: near joint j, along a fixed pseudo-random direction per feature */
  for (uint32_t j = 1; j < J; ++j)
    for (uint32_t e = 0; e < 9; ++e) {
      const uint32_t f = 9 * (j - 1) + e;
      double dir[3], dl = 0;
      for (int k = 0; k < 3; ++k) dir[k] = hash01(31 * f + (uint32_t)k + 5000) - 0.5, dl += dir[k] * dir[k];
      dl = sqrt(dl);
      for (size_t v = 0; v < V; ++v) {
        double r2 = 0;
        for (int k = 0; k < 3; ++k) r2 += (templ[3 * v + k] - smpl_joints[j][k]) * (templ[3 * v + k] - smpl_joints[j][k]);
        double g = exp(-r2 / (0.08 * 0.08));
        if (g < 1e-6) continue;
        for (int k = 0; k < 3; ++k) dirs[3 * V * (S + f) + 3 * v + k] = (float)(0.01 * g * dir[k] / dl);
      }
    }
  if (o && o->no_pose_correctives) memset(dirs + 3 * V * S, 0, sizeof(float) * 3 * V * P);
  df_body_desc d = {(uint32_t)V, J, S, (uint32_t)F, K, smpl_parents, templ, faces, dirs, dirs + 3 * V * S, reg, jts, wts};
  st = df_body_create(ctx, &d, out);
done:
  free(templ), free(radial), free(dirs), free(reg), free(wts), free(jts), free(faces);
  return st;
}
