/* The bake manifest (docs/bake.md): parsed with json.c, every field
 * checked, paths resolved against the manifest's folder and confined to
 * it, the chunk plan laid out. Nothing is written here. */
#include "bake/bake_internal.h"
#include "bake/json.h"

#include <ctype.h>
#include <errno.h>
#include <stdarg.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#define PATH_CAP 4096

typedef struct where {
  df_bake *b;
  const char *manifest;
  const bake_job *job; /* NULL: the top level */
  size_t index;
} where;

/* "MANIFEST: line L: job 'NAME' (#K): FIELD: what". */
static df_status bad(const where *w, df_status st, const df_json *at, const char *field, const char *fmt, ...)
    __attribute__((format(printf, 5, 6)));
static df_status bad(const where *w, df_status st, const df_json *at, const char *field, const char *fmt, ...) {
  char what[1024], job[160] = "";
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(what, sizeof what, fmt, ap);
  va_end(ap);
  if (w->job) snprintf(job, sizeof job, "job '%s' (#%zu): ", w->job->name[0] ? w->job->name : "?", w->index);
  return df_fail(w->b->ctx, st, "%s: line %u: %s%s%s%s", w->manifest, at ? at->line : 1u, job, field ? field : "",
                 field ? ": " : "", what);
}

df_status bake_read_bounded(df_context *ctx, const char *path, size_t limit, char **data, size_t *size) {
  struct stat s;
  if (stat(path, &s) != 0) return df_fail(ctx, DF_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
  if (!S_ISREG(s.st_mode)) return df_fail(ctx, DF_ERR_IO, "%s: not a regular file", path);
  if ((uint64_t)s.st_size > limit)
    return df_fail(ctx, DF_ERR_LIMIT, "%s: %lld bytes, over the limit of %zu", path, (long long)s.st_size, limit);
  return df_read_file(ctx, path, data, size);
}

/* The first control byte of s (a newline in a file name would break the
 * ledger's lines and the messages), or SIZE_MAX. */
static size_t control_byte(const char *s) {
  for (size_t k = 0; s[k]; ++k)
    if ((unsigned char)s[k] < 0x20 || s[k] == 0x7f) return k;
  return SIZE_MAX;
}

/* A relative path inside the manifest's folder: no absolute path and no
 * '..' component unless DF_BAKE_ALLOW_OUTSIDE_PATHS. */
static df_status resolve(const where *w, const df_json *v, const char *field, const char *dir, char **out) {
  if (!v) return bad(w, DF_ERR_INVALID_ARGUMENT, NULL, field, "missing");
  if (v->kind != DF_JSON_STRING) return bad(w, DF_ERR_INVALID_ARGUMENT, v, field, "must be a string, not %s", df_json_kind_name(v->kind));
  const char *s = v->string;
  size_t n = strlen(s);
  if (n == 0 || n >= PATH_CAP / 2) return bad(w, DF_ERR_INVALID_ARGUMENT, v, field, "a path of %zu bytes (1..%d)", n, PATH_CAP / 2 - 1);
  size_t cb = control_byte(s);
  if (cb != SIZE_MAX)
    return bad(w, DF_ERR_INVALID_ARGUMENT, v, field, "control byte 0x%02x at byte %zu of the path", (unsigned char)s[cb], cb);
  if (!(w->b->flags & DF_BAKE_ALLOW_OUTSIDE_PATHS)) {
    if (s[0] == '/') return bad(w, DF_ERR_IO, v, field, "'%s' is absolute: paths are relative to the manifest's folder", s);
    for (const char *c = s; *c;) {
      size_t k = strcspn(c, "/");
      if (k == 2 && c[0] == '.' && c[1] == '.')
        return bad(w, DF_ERR_IO, v, field, "'%s' has a '..' component: paths stay inside the manifest's folder", s);
      c += k + (c[k] == '/');
    }
  }
  char *r = malloc(strlen(dir) + n + 2);
  if (!r) return df_fail(w->b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  if (s[0] == '/') strcpy(r, s);
  else sprintf(r, "%s/%s", dir, s);
  *out = r;
  return DF_OK;
}

static df_status readable(const where *w, const df_json *v, const char *field, const char *path) {
  struct stat s;
  if (stat(path, &s) != 0) return bad(w, DF_ERR_IO, v, field, "%s: %s", path, strerror(errno));
  if (!S_ISREG(s.st_mode)) return bad(w, DF_ERR_IO, v, field, "%s: not a regular file", path);
  if (access(path, R_OK) != 0) return bad(w, DF_ERR_IO, v, field, "%s: not readable: %s", path, strerror(errno));
  return DF_OK;
}

/* The output folder exists and is writable, or its nearest existing
 * ancestor is a writable folder (the bake makes the rest). */
static df_status writable(const where *w, const df_json *v, const char *dir) {
  char p[PATH_CAP];
  snprintf(p, sizeof p, "%s", dir);
  for (;;) {
    struct stat s;
    if (stat(p, &s) == 0) {
      if (!S_ISDIR(s.st_mode)) return bad(w, DF_ERR_IO, v, "output", "%s is not a folder", p);
      if (access(p, W_OK | X_OK) != 0) return bad(w, DF_ERR_IO, v, "output", "%s: not writable: %s", p, strerror(errno));
      return DF_OK;
    }
    if (errno != ENOENT) return bad(w, DF_ERR_IO, v, "output", "%s: %s", p, strerror(errno));
    char *slash = strrchr(p, '/');
    if (!slash) snprintf(p, sizeof p, ".");
    else if (slash == p) p[1] = 0;
    else *slash = 0;
  }
}

static const struct { const char *ext; bake_format format; } formats[] = {
    {".obj", BAKE_OBJ}, {".ply", BAKE_PLY}, {".off", BAKE_OFF}, {".stl", BAKE_STL}, {".glb", BAKE_GLB}, {".gltf", BAKE_GLTF_TEXT}};

/* "folder/name_{frame:04}.obj": one {frame} or {frame:0N} (N 1..9), in the
 * file name. */
static df_status output_pattern(const where *w, const df_json *v, const char *dir, bake_job *j) {
  if (!v || v->kind != DF_JSON_STRING)
    return bad(w, DF_ERR_INVALID_ARGUMENT, v, "output", v ? "must be a string" : "missing");
  const char *s = v->string, *open = strstr(s, "{frame");
  size_t cb = control_byte(s);
  if (cb != SIZE_MAX)
    return bad(w, DF_ERR_INVALID_ARGUMENT, v, "output", "control byte 0x%02x at byte %zu of the pattern",
               (unsigned char)s[cb], cb);
  if (!open) return bad(w, DF_ERR_INVALID_ARGUMENT, v, "output", "'%s' has no {frame}", s);
  const char *close = strchr(open, '}');
  int digits = 0;
  if (close == open + 6) digits = 0;
  else if (close == open + 9 && open[6] == ':' && open[7] == '0' && open[8] >= '1' && open[8] <= '9') digits = open[8] - '0';
  else return bad(w, DF_ERR_INVALID_ARGUMENT, v, "output", "'%s': write {frame} or {frame:0N} with N in 1..9", s);
  if (strchr(close + 1, '{') || strchr(close + 1, '}') || memchr(s, '{', (size_t)(open - s)) || memchr(s, '}', (size_t)(open - s)))
    return bad(w, DF_ERR_INVALID_ARGUMENT, v, "output", "'%s' has more than one {...}", s);
  if (strchr(close + 1, '/')) return bad(w, DF_ERR_INVALID_ARGUMENT, v, "output", "'%s': {frame} must be in the file name", s);
  size_t sl = strlen(close + 1);
  j->format = (bake_format)-1;
  for (size_t k = 0; k < sizeof formats / sizeof *formats; ++k) {
    size_t el = strlen(formats[k].ext);
    if (sl >= el && strcasecmp(close + 1 + sl - el, formats[k].ext) == 0) j->format = formats[k].format;
  }
  if ((int)j->format < 0)
    return bad(w, DF_ERR_INVALID_ARGUMENT, v, "output", "'%s': the extension must be .obj, .ply, .off, .stl, .glb or .gltf", s);
  const char *slash = NULL;
  for (const char *c = s; c < open; ++c) if (*c == '/') slash = c;
  df_json folder = *v;
  /* the folder part: "." without one, "/" for a file in the root */
  char *text = !slash ? strdup(".") : slash == s ? strdup("/") : strndup(s, (size_t)(slash - s));
  if (!text) return df_fail(w->b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  folder.string = text;
  df_status st = resolve(w, &folder, "output", dir, &j->out_dir);
  free(text);
  if (st) return st;
  const char *name = slash ? slash + 1 : s;
  j->out_prefix = strndup(name, (size_t)(open - name));
  j->out_suffix = strdup(close + 1);
  j->digits = digits;
  j->ledger = malloc(strlen(j->out_dir) + strlen(j->name) + 8);
  if (!j->out_prefix || !j->out_suffix || !j->ledger) return df_fail(w->b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  sprintf(j->ledger, "%s/%s.done", j->out_dir, j->name);
  return writable(w, v, j->out_dir);
}

int bake_frame_path(const bake_job *j, uint64_t frame, char *out, size_t cap) {
  int n = snprintf(out, cap, "%s/%s%0*llu%s", j->out_dir, j->out_prefix, j->digits, (unsigned long long)frame, j->out_suffix);
  return n < 0 || (size_t)n >= cap;
}

static df_status integer(const where *w, const df_json *v, const char *field, double lo, double hi, uint64_t *out) {
  if (!v || v->kind != DF_JSON_NUMBER || v->number != floor(v->number) || !(v->number >= lo && v->number <= hi))
    return bad(w, DF_ERR_INVALID_ARGUMENT, v, field, "must be an integer in %.0f..%.0f", lo, hi);
  *out = (uint64_t)v->number;
  return DF_OK;
}

static df_status numbers(const where *w, const df_json *v, const char *field, float **out, size_t *count) {
  if (v->kind != DF_JSON_ARRAY || v->count > BAKE_MAX_PARAMS)
    return bad(w, DF_ERR_INVALID_ARGUMENT, v, field, "must be an array of at most %d numbers", BAKE_MAX_PARAMS);
  float *p = malloc((v->count ? v->count : 1) * sizeof *p);
  if (!p) return df_fail(w->b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  for (size_t k = 0; k < v->count; ++k) {
    const df_json *e = &v->items[k];
    if (e->kind != DF_JSON_NUMBER || !isfinite((float)e->number)) {
      free(p);
      return bad(w, DF_ERR_INVALID_ARGUMENT, e, field, "[%zu] must be a finite number", k);
    }
    p[k] = (float)e->number;
  }
  *out = p, *count = v->count;
  return DF_OK;
}

static const char *const kind_names[] = {"gltf", "body", "face"};
static const char *const method_names[] = {"lbs", "dqs", "cor", "dm", "ddm"};

/* The keys each kind reads; anything else is a typo worth refusing. */
static int known_key(bake_kind kind, const char *key) {
  static const char *common[] = {"name", "kind", "asset", "frames", "method", "output", "chunk_frames"};
  static const char *own[3][3] = {{"animation", "fps", NULL}, {"betas", "poses", NULL}, {"identity", "weights", NULL}};
  for (size_t k = 0; k < sizeof common / sizeof *common; ++k) if (!strcmp(key, common[k])) return 1;
  for (int k = 0; k < 3 && own[kind][k]; ++k) if (!strcmp(key, own[kind][k])) return 1;
  return 0;
}

static df_status parse_job(where *w, const df_json *v, const char *dir, uint32_t chunk_frames, bake_job *j) {
  df_status st;
  j->line = v->line;
  if (v->kind != DF_JSON_OBJECT) return bad(w, DF_ERR_INVALID_ARGUMENT, v, NULL, "a job must be an object");
  const df_json *name = df_json_get(v, "name");
  if (!name || name->kind != DF_JSON_STRING)
    return bad(w, DF_ERR_INVALID_ARGUMENT, name ? name : v, "name", name ? "must be a string" : "missing");
  size_t n = strlen(name->string);
  int ok = n >= 1 && n <= BAKE_MAX_NAME;
  for (size_t k = 0; ok && k < n; ++k) {
    char c = name->string[k];
    ok = isalnum((unsigned char)c) || c == '_' || c == '-' || (c == '.' && k > 0);
  }
  if (!ok) return bad(w, DF_ERR_INVALID_ARGUMENT, name, "name", "must be 1..%d of [A-Za-z0-9_.-], not starting with '.'", BAKE_MAX_NAME);
  memcpy(j->name, name->string, n + 1);
  const df_json *kind = df_json_get(v, "kind");
  int kk = -1;
  for (int k = 0; kind && kind->kind == DF_JSON_STRING && k < 3; ++k) if (!strcmp(kind->string, kind_names[k])) kk = k;
  if (kk < 0) return bad(w, DF_ERR_INVALID_ARGUMENT, kind ? kind : v, "kind", "must be \"gltf\", \"body\" or \"face\"");
  j->kind = (bake_kind)kk;
  for (size_t k = 0; k < v->count; ++k)
    if (!known_key(j->kind, v->keys[k]))
      return bad(w, DF_ERR_INVALID_ARGUMENT, &v->items[k], v->keys[k], "not a field of a %s job (docs/bake.md)", kind_names[kk]);

  const df_json *asset = df_json_get(v, "asset");
  if (j->kind == BAKE_BODY && asset && asset->kind == DF_JSON_STRING && !strcmp(asset->string, "synthetic")) {
    j->asset = NULL;
  } else {
    if ((st = resolve(w, asset, "asset", dir, &j->asset)) || (st = readable(w, asset, "asset", j->asset))) return st;
  }
  const df_json *seq = df_json_get(v, j->kind == BAKE_BODY ? "poses" : "weights");
  if (j->kind != BAKE_GLTF) {
    const char *field = j->kind == BAKE_BODY ? "poses" : "weights";
    if ((st = resolve(w, seq, field, dir, &j->sequence)) || (st = readable(w, seq, field, j->sequence))) return st;
  }
  const df_json *params = df_json_get(v, j->kind == BAKE_BODY ? "betas" : "identity");
  if (j->kind != BAKE_GLTF && params && (st = numbers(w, params, j->kind == BAKE_BODY ? "betas" : "identity", &j->params, &j->param_count)))
    return st;
  if (j->kind == BAKE_GLTF) {
    const df_json *anim = df_json_get(v, "animation");
    if (anim && anim->kind == DF_JSON_NUMBER) {
      uint64_t idx;
      if ((st = integer(w, anim, "animation", 0, 65535, &idx))) return st;
      char text[16];
      snprintf(text, sizeof text, "%llu", (unsigned long long)idx);
      j->animation = strdup(text);
    } else if (anim && anim->kind == DF_JSON_STRING && anim->string[0]) {
      j->animation = strdup(anim->string);
    } else if (anim) {
      return bad(w, DF_ERR_INVALID_ARGUMENT, anim, "animation", "must be a name or an index");
    }
    if (anim && !j->animation) return df_fail(w->b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
    const df_json *fps = df_json_get(v, "fps");
    j->fps = 30;
    if (fps) {
      if (fps->kind != DF_JSON_NUMBER || !(fps->number > 0 && fps->number <= 10000))
        return bad(w, DF_ERR_INVALID_ARGUMENT, fps, "fps", "must be a number in (0, 10000]");
      j->fps = fps->number;
    }
  }
  const df_json *frames = df_json_get(v, "frames");
  if (!frames || frames->kind != DF_JSON_ARRAY || frames->count != 2)
    return bad(w, DF_ERR_INVALID_ARGUMENT, frames ? frames : v, "frames", "must be [first, last] (inclusive)");
  if ((st = integer(w, &frames->items[0], "frames[0]", 0, DF_BAKE_MAX_FRAMES - 1, &j->first)) ||
      (st = integer(w, &frames->items[1], "frames[1]", 0, DF_BAKE_MAX_FRAMES - 1, &j->last)))
    return st;
  if (j->first > j->last)
    return bad(w, DF_ERR_INVALID_ARGUMENT, frames, "frames", "[%llu, %llu]: the first frame is after the last",
               (unsigned long long)j->first, (unsigned long long)j->last);
  const df_json *method = df_json_get(v, "method");
  j->method = DF_SKIN_LBS;
  if (method) {
    int m = -1, count = j->kind == BAKE_GLTF ? 5 : j->kind == BAKE_BODY ? 2 : 0;
    for (int k = 0; method->kind == DF_JSON_STRING && k < count; ++k) if (!strcmp(method->string, method_names[k])) m = k;
    if (j->kind == BAKE_FACE && method->kind == DF_JSON_STRING && !strcmp(method->string, "blend")) m = 0;
    if (m < 0)
      return bad(w, DF_ERR_INVALID_ARGUMENT, method, "method", "%s",
                 j->kind == BAKE_GLTF ? "must be lbs, dqs, cor, dm or ddm"
                 : j->kind == BAKE_BODY ? "must be lbs or dqs" : "a face job blends (\"blend\")");
    j->method = (df_skin_method)m;
  }
  uint64_t cf = chunk_frames;
  const df_json *chunk = df_json_get(v, "chunk_frames");
  if (chunk && (st = integer(w, chunk, "chunk_frames", 1, DF_BAKE_MAX_CHUNK_FRAMES, &cf))) return st;
  j->chunk_frames = (uint32_t)cf;
  return output_pattern(w, df_json_get(v, "output"), dir, j);
}

void bake_job_free(bake_job *j) {
  free(j->asset), free(j->animation), free(j->sequence), free(j->params);
  free(j->out_dir), free(j->out_prefix), free(j->out_suffix), free(j->ledger);
  memset(j, 0, sizeof *j);
}

static int by_output(const void *a, const void *b) {
  const bake_job *x = *(bake_job *const *)a, *y = *(bake_job *const *)b;
  int c = strcmp(x->out_dir, y->out_dir);
  if (!c) c = strcmp(x->out_prefix, y->out_prefix);
  if (!c) c = strcmp(x->out_suffix, y->out_suffix);
  return c;
}
static int by_name(const void *a, const void *b) {
  return strcmp((*(bake_job *const *)a)->name, (*(bake_job *const *)b)->name);
}

/* Two jobs with one name would share a ledger; two with one pattern
 * would overwrite each other's frames. */
static df_status distinct(df_bake *b, const char *manifest) {
  if (b->job_count < 2) return DF_OK;
  bake_job **p = malloc(b->job_count * sizeof *p);
  if (!p) return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  df_status st = DF_OK;
  for (int pass = 0; pass < 2 && !st; ++pass) {
    for (size_t k = 0; k < b->job_count; ++k) p[k] = &b->jobs[k];
    qsort(p, b->job_count, sizeof *p, pass ? by_output : by_name);
    for (size_t k = 1; k < b->job_count && !st; ++k) {
      const bake_job *x = p[k - 1] < p[k] ? p[k - 1] : p[k], *y = p[k - 1] < p[k] ? p[k] : p[k - 1];
      if (!pass && !strcmp(x->name, y->name))
        st = df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT, "%s: line %u: job '%s' (#%zu): name: also the name of the job at line %u",
                     manifest, y->line, y->name, (size_t)(y - b->jobs), x->line);
      if (pass && !by_output(&x, &y))
        st = df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT,
                     "%s: line %u: job '%s' (#%zu): output: the same files as job '%s' (line %u)", manifest, y->line,
                     y->name, (size_t)(y - b->jobs), x->name, x->line);
    }
  }
  free(p);
  return st;
}

df_status bake_parse_manifest(df_bake *b, const char *path) {
  char *text = NULL;
  size_t size = 0;
  df_status st = bake_read_bounded(b->ctx, path, DF_BAKE_MAX_MANIFEST_BYTES, &text, &size);
  if (st) return st;
  df_json root;
  char err[512];
  if (df_json_parse(text, size, &root, err, sizeof err)) {
    free(text);
    return df_fail(b->ctx, DF_ERR_IO, "%s: not valid JSON: %s", path, err);
  }
  free(text);
  char dir[PATH_CAP];
  const char *slash = strrchr(path, '/');
  if (!slash) snprintf(dir, sizeof dir, ".");
  else snprintf(dir, sizeof dir, "%.*s", slash == path ? 1 : (int)(slash - path), path);
  where w = {b, path, NULL, 0};
  const df_json *version = df_json_get(&root, "version"), *jobs = df_json_get(&root, "jobs");
  uint64_t chunk_frames = DF_BAKE_DEFAULT_CHUNK_FRAMES, one;
  if (root.kind != DF_JSON_OBJECT) {
    st = bad(&w, DF_ERR_INVALID_ARGUMENT, &root, NULL, "the manifest must be an object");
    goto done;
  }
  for (size_t k = 0; k < root.count; ++k)
    if (strcmp(root.keys[k], "version") && strcmp(root.keys[k], "jobs") && strcmp(root.keys[k], "chunk_frames")) {
      st = bad(&w, DF_ERR_INVALID_ARGUMENT, &root.items[k], root.keys[k], "not a manifest field (docs/bake.md)");
      goto done;
    }
  if ((st = integer(&w, version, "version", 1, 1, &one))) goto done;
  const df_json *cf = df_json_get(&root, "chunk_frames");
  if (cf && (st = integer(&w, cf, "chunk_frames", 1, DF_BAKE_MAX_CHUNK_FRAMES, &chunk_frames))) goto done;
  if (!jobs || jobs->kind != DF_JSON_ARRAY || jobs->count == 0 || jobs->count > DF_BAKE_MAX_JOBS) {
    st = bad(&w, DF_ERR_INVALID_ARGUMENT, jobs ? jobs : &root, "jobs", "must be an array of 1..%u jobs", DF_BAKE_MAX_JOBS);
    goto done;
  }
  b->jobs = calloc(jobs->count, sizeof *b->jobs);
  b->chunk_start = calloc(jobs->count + 1, sizeof *b->chunk_start);
  if (!b->jobs || !b->chunk_start) {
    st = df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
    goto done;
  }
  for (size_t k = 0; k < jobs->count; ++k) {
    bake_job *j = &b->jobs[k];
    b->job_count = k + 1;
    w.job = j, w.index = k;
    if ((st = parse_job(&w, &jobs->items[k], dir, (uint32_t)chunk_frames, j))) goto done;
    uint64_t frames = j->last - j->first + 1;
    b->frame_count += frames;
    b->chunk_start[k + 1] = b->chunk_start[k] + (size_t)((frames + j->chunk_frames - 1) / j->chunk_frames);
  }
  st = distinct(b, path);
done:
  df_json_free(&root);
  return st;
}
