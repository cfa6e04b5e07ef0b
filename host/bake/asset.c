/* One job's asset: loaded once for its chunks, checked against the job,
 * and turned into one output file per frame. */
#include "bake/bake_internal.h"

#include <errno.h>
#include <stdarg.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void bake_asset_free(bake_asset *a) {
  df_gltf_destroy(a->gltf);
  df_body_destroy(a->body);
  df_face_destroy(a->face);
  free(a->triangles), free(a->rows), free(a->params), free(a->posed);
  memset(a, 0, sizeof *a);
  a->job = SIZE_MAX;
  a->animation = UINT32_MAX;
}

/* "JOB: what" for failures found with the asset in hand. */
static df_status job_fail(df_bake *b, const bake_job *j, df_status st, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static df_status job_fail(df_bake *b, const bake_job *j, df_status st, const char *fmt, ...) {
  char what[2048];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(what, sizeof what, fmt, ap);
  va_end(ap);
  return df_fail(b->ctx, st, "job '%s' (manifest line %u): %s", j->name, j->line, what);
}

/* Wraps a library failure's message with the job's name. */
static df_status job_wrap(df_bake *b, const bake_job *j, df_status st) {
  char msg[DF_ERROR_CAPACITY];
  snprintf(msg, sizeof msg, "%s", df_last_error(b->ctx));
  return job_fail(b, j, st, "%s", msg);
}

/* The sequence: one frame per non-empty line, `width` (or `alt`, every
 * line the same) finite numbers. */
static df_status read_rows(df_bake *b, const bake_job *j, size_t width, size_t alt, bake_asset *a) {
  char *text = NULL;
  size_t size = 0;
  df_status st = bake_read_bounded(b->ctx, j->sequence, BAKE_MAX_SEQUENCE_BYTES, &text, &size);
  if (st) return job_wrap(b, j, st);
  size_t cap = 0, line = 0;
  char *p = text, *end = text + size;
  for (char *l; (l = df_next_line(&p, end, &line));) {
    if (a->row_count >= DF_BAKE_MAX_FRAMES) { st = job_fail(b, j, DF_ERR_LIMIT, "%s: more than %u frames", j->sequence, DF_BAKE_MAX_FRAMES); break; }
    size_t w = a->row_width ? a->row_width : alt;
    if (cap < (a->row_count + 1) * w) {
      size_t c = cap ? 2 * cap : 64 * w;
      float *r = realloc(a->rows, c * sizeof *r);
      if (!r) { st = df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory"); break; }
      a->rows = r, cap = c;
    }
    float *row = a->rows + a->row_count * w;
    size_t k = 0;
    for (char *c = l;;) {
      while (*c == ' ' || *c == '\t' || *c == '\r' || *c == ',') ++c;
      if (!*c) break;
      char *e;
      errno = 0;
      double x = strtod(c, &e);
      if (e == c || !isfinite((float)x)) {
        st = job_fail(b, j, e == c ? DF_ERR_IO : DF_ERR_NON_FINITE, "%s: line %zu: number %zu is %s", j->sequence, line, k + 1,
                      e == c ? "not a number" : "not a finite float");
        break;
      }
      if (k < w) row[k] = (float)x;
      ++k, c = e;
    }
    if (st) break;
    if (!a->row_width && (k == width || k == alt)) a->row_width = k;
    if (k != a->row_width) {
      st = job_fail(b, j, DF_ERR_IO, "%s: line %zu has %zu numbers, not %zu%s", j->sequence, line, k,
                    a->row_width ? a->row_width : width, a->row_width || alt == width ? "" : " (or 3 more: a translation)");
      break;
    }
    a->row_count++;
  }
  free(text);
  if (!st && a->row_count == 0) st = job_fail(b, j, DF_ERR_IO, "%s: no frames", j->sequence);
  return st;
}

static df_status padded_params(df_bake *b, const bake_job *j, uint32_t count, const char *what, bake_asset *a) {
  if (j->param_count > count)
    return job_fail(b, j, DF_ERR_INVALID_ARGUMENT, "%zu %s, but the model has %u", j->param_count, what, count);
  a->params = calloc(count ? count : 1, sizeof *a->params);
  if (!a->params) return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  if (j->param_count) memcpy(a->params, j->params, j->param_count * sizeof *a->params);
  return DF_OK;
}

static df_status frames_in_rows(df_bake *b, const bake_job *j, const bake_asset *a) {
  if (j->last >= a->row_count)
    return job_fail(b, j, DF_ERR_INVALID_ARGUMENT, "frames [%llu, %llu]: %s has %zu frames (0..%zu)",
                    (unsigned long long)j->first, (unsigned long long)j->last, j->sequence, a->row_count, a->row_count - 1);
  return DF_OK;
}

static df_status load_gltf(df_bake *b, const bake_job *j, bake_asset *a) {
  df_status st = df_gltf_read(b->ctx, j->asset, &a->gltf);
  if (st) return job_wrap(b, j, st);
  if (!j->animation) {
    if (j->last != j->first)
      return job_fail(b, j, DF_ERR_INVALID_ARGUMENT, "frames [%llu, %llu]: without an animation there is one frame",
                      (unsigned long long)j->first, (unsigned long long)j->last);
    return DF_OK;
  }
  if ((st = df_gltf_find_animation(a->gltf, j->animation, &a->animation))) return job_wrap(b, j, st);
  df_gltf_animation_info info;
  if ((st = df_gltf_get_animation(a->gltf, a->animation, &info))) return job_wrap(b, j, st);
  /* One frame past the last key is allowed: a range written [0, fps x duration]. */
  double last = (double)j->last / j->fps, limit = info.end + 1.0 / j->fps;
  if (last > limit * (1 + 1e-9))
    return job_fail(b, j, DF_ERR_INVALID_ARGUMENT, "frames [%llu, %llu]: frame %llu is at %.4g s, past animation '%s' (%.4g..%.4g s) at %g fps",
                    (unsigned long long)j->first, (unsigned long long)j->last, (unsigned long long)j->last, last,
                    info.name, info.start, info.end, j->fps);
  return DF_OK;
}

/* The job's own part of a body or face job: its betas / identity and its
 * sequence, against the model in a. */
static df_status reuse_model(df_bake *b, const bake_job *j, bake_asset *a) {
  df_status st;
  if (a->body) {
    df_body_info info;
    if ((st = df_body_get_info(a->body, &info))) return job_wrap(b, j, st);
    if ((st = padded_params(b, j, info.shape_count, "betas", a))) return st;
    size_t w = 3 * (size_t)info.joint_count;
    if ((st = read_rows(b, j, w, w + 3, a))) return st;
  } else {
    df_face_info info;
    if ((st = df_face_get_info(a->face, &info))) return job_wrap(b, j, st);
    if ((st = padded_params(b, j, info.identity_count, "identity weights", a))) return st;
    if ((st = read_rows(b, j, info.expression_count, info.expression_count, a))) return st;
  }
  return frames_in_rows(b, j, a);
}

static df_status load_body(df_bake *b, const bake_job *j, bake_asset *a) {
  df_status st = j->asset ? df_body_read(b->ctx, j->asset, &a->body) : df_body_synthetic(b->ctx, NULL, &a->body);
  if (st) return job_wrap(b, j, st);
  df_body_info info;
  if ((st = df_body_get_info(a->body, &info))) return job_wrap(b, j, st);
  a->vertex_count = info.vertex_count;
  if (!(a->posed = malloc(sizeof(float) * 3 * a->vertex_count))) return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  return reuse_model(b, j, a);
}

static df_status load_face(df_bake *b, const bake_job *j, bake_asset *a) {
  df_status st = df_gltf_read(b->ctx, j->asset, &a->gltf);
  if (st) return job_wrap(b, j, st);
  if ((st = df_face_from_gltf(b->ctx, a->gltf, 0, &a->face))) return job_wrap(b, j, st);
  df_face_info info;
  df_gltf_draw draw;
  if ((st = df_face_get_info(a->face, &info)) || (st = df_gltf_get_draw(a->gltf, 0, &draw))) return job_wrap(b, j, st);
  a->vertex_count = info.vertex_count;
  a->triangle_count = draw.triangle_count;
  a->triangles = malloc((draw.triangle_count ? draw.triangle_count : 1) * 3 * sizeof *a->triangles);
  if (!a->triangles) return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  memcpy(a->triangles, draw.triangles, draw.triangle_count * 3 * sizeof *a->triangles);
  if (!(a->posed = malloc(sizeof(float) * 3 * (a->vertex_count ? a->vertex_count : 1))))
    return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  /* The glTF was only the rig's container. */
  df_gltf_destroy(a->gltf);
  a->gltf = NULL;
  return reuse_model(b, j, a);
}

/* Body and face models are stateless between runs, so consecutive jobs of
 * one model (many characters' betas or identities) share it: building the
 * synthetic body was 20% of a 64-job bake. glTF assets keep a pose and
 * set-ups per method, so each job loads its own. */
static int same_model(const bake_job *a, const bake_job *j) {
  if (a->kind != j->kind || j->kind == BAKE_GLTF) return 0;
  return a->asset && j->asset ? !strcmp(a->asset, j->asset) : !a->asset && !j->asset;
}

df_status bake_load(df_bake *b, size_t job) {
  if (b->asset.job == job) return DF_OK;
  const bake_job *j = &b->jobs[job];
  bake_asset keep = {.job = SIZE_MAX};
  if (b->asset.job != SIZE_MAX && same_model(&b->jobs[b->asset.job], j)) {
    keep.body = b->asset.body, keep.face = b->asset.face, keep.triangles = b->asset.triangles;
    keep.posed = b->asset.posed;
    keep.vertex_count = b->asset.vertex_count, keep.triangle_count = b->asset.triangle_count;
    b->asset.body = NULL, b->asset.face = NULL, b->asset.triangles = NULL, b->asset.posed = NULL;
  }
  bake_asset_free(&b->asset);
  df_status st;
  if (keep.body || keep.face) {
    b->asset.body = keep.body, b->asset.face = keep.face, b->asset.triangles = keep.triangles;
    b->asset.posed = keep.posed;
    b->asset.vertex_count = keep.vertex_count, b->asset.triangle_count = keep.triangle_count;
    st = reuse_model(b, j, &b->asset);
  } else {
    st = j->kind == BAKE_GLTF ? load_gltf(b, j, &b->asset)
         : j->kind == BAKE_BODY ? load_body(b, j, &b->asset)
                                : load_face(b, j, &b->asset);
  }
  if (st) {
    bake_asset_free(&b->asset);
    return st;
  }
  b->asset.job = job;
  return DF_OK;
}

/* Binary where the format has both (smaller, and no float printing). */
static uint32_t mesh_flags(const bake_job *j) { return j->format == BAKE_PLY || j->format == BAKE_STL ? DF_MESH_BINARY : 0; }

/* A triangle mesh as df_mesh (offsets made here) or as a static glTF. */
static df_status write_triangles(df_bake *b, const bake_job *j, const char *path, const float *positions, size_t n,
                                 const uint32_t *tris, size_t t) {
  df_status st;
  if (j->format == BAKE_GLB || j->format == BAKE_GLTF_TEXT) {
    df_morph_mesh m = {.name = j->name, .vertex_count = n, .triangle_count = t, .positions = positions, .triangles = tris};
    st = df_morph_mesh_write_gltf(b->ctx, path, &m);
  } else {
    uint32_t *offsets = malloc((t + 1) * sizeof *offsets);
    if (!offsets) return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
    for (size_t f = 0; f <= t; ++f) offsets[f] = (uint32_t)(3 * f);
    df_mesh mesh = {n, t, (float *)positions, NULL, offsets, (uint32_t *)tris};
    st = df_mesh_write(b->ctx, path, &mesh, mesh_flags(j));
    free(offsets);
  }
  return st;
}

static df_status frame_gltf(df_bake *b, const bake_job *j, uint64_t frame, const char *path) {
  bake_asset *a = &b->asset;
  df_status st = a->animation == UINT32_MAX ? df_gltf_reset_pose(a->gltf)
                                            : df_gltf_animate(a->gltf, a->animation, (double)frame / j->fps);
  if (!st) st = df_gltf_pose(a->gltf, j->method);
  if (st) return st;
  if (j->format == BAKE_GLB || j->format == BAKE_GLTF_TEXT) {
    df_gltf_writer *w;
    if ((st = df_gltf_writer_create(b->ctx, &w))) return st;
    st = df_gltf_writer_add_frame(w, a->gltf, 0.0);
    if (!st) st = df_gltf_writer_write(w, path);
    df_gltf_writer_destroy(w);
    return st;
  }
  df_mesh mesh;
  if ((st = df_gltf_posed_mesh(a->gltf, &mesh))) return st;
  st = df_mesh_write(b->ctx, path, &mesh, mesh_flags(j));
  df_mesh_free(&mesh);
  return st;
}

static df_status frame_body(df_bake *b, const bake_job *j, uint64_t frame, const char *path) {
  bake_asset *a = &b->asset;
  df_body_info info;
  df_status st = df_body_get_info(a->body, &info);
  if (st) return st;
  const float *row = a->rows + frame * a->row_width;
  size_t n = info.vertex_count, pose = 3 * (size_t)info.joint_count;
  df_body_input in = {.count = 1,
                      .betas = {a->params, info.shape_count * sizeof(float), 0},
                      .poses = {row, pose * sizeof(float), 0},
                      .translations = {a->row_width > pose ? row + pose : NULL, 3 * sizeof(float), 0},
                      .method = j->method};
  df_body_output out = {.positions = {a->posed, n * 3 * sizeof(float), 0}};
  st = df_body_run(a->body, &in, &out);
  return st ? st : write_triangles(b, j, path, a->posed, n, info.faces, info.face_count);
}

static df_status frame_face(df_bake *b, const bake_job *j, uint64_t frame, const char *path) {
  bake_asset *a = &b->asset;
  df_face_info info;
  df_status st = df_face_get_info(a->face, &info);
  if (st) return st;
  df_face_input in = {{a->params, info.identity_count * sizeof(float), 0},
                      {a->rows + frame * a->row_width, a->row_width * sizeof(float), 0}};
  df_face_output out = {{a->posed, a->vertex_count * 3 * sizeof(float), 0}};
  st = df_face_run(a->face, &in, &out);
  return st ? st : write_triangles(b, j, path, a->posed, a->vertex_count, a->triangles, a->triangle_count);
}

df_status bake_frame(df_bake *b, size_t job, uint64_t frame, const char *path) {
  const bake_job *j = &b->jobs[job];
  df_status st = j->kind == BAKE_GLTF ? frame_gltf(b, j, frame, path)
                 : j->kind == BAKE_BODY ? frame_body(b, j, frame, path)
                                        : frame_face(b, j, frame, path);
  return st ? job_wrap(b, j, st) : DF_OK;
}
