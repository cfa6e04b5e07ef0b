/* Skeletons (the text format of docs/cli.md) and the handles weights
 * attach to: a joint's bone segments, or points. */
#include "core/internal.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void df_skeleton_free(df_skeleton *s) {
  if (!s) return;
  for (uint32_t j = 0; s->names && j < s->joint_count; ++j) free(s->names[j]);
  free(s->names), free(s->parents), free(s->heads);
  memset(s, 0, sizeof *s);
}

static int name_ok(const char *s) {
  const size_t n = strlen(s);
  if (n == 0 || n > DF_SKELETON_MAX_NAME) return 0;
  for (size_t i = 0; i < n; ++i)
    if (!isalnum((unsigned char)s[i]) && !strchr("_.:-", s[i])) return 0;
  return strcmp(s, "-") != 0;
}

static int find_name(const df_skeleton *s, uint32_t count, const char *name) {
  for (uint32_t j = 0; j < count; ++j)
    if (!strcmp(s->names[j], name)) return (int)j;
  return -1;
}

df_status df_skeleton_read(df_context *ctx, const char *path, df_skeleton *out) {
  if (!path || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skeleton_read: NULL argument");
  memset(out, 0, sizeof *out);
  char *data;
  size_t size;
  df_status st = df_read_file(ctx, path, &data, &size);
  if (st) return st;
  char *p = data, *end = data + size, *s, shown[96];
  size_t line = 0;
  uint32_t cap = 0;
  while ((s = df_next_line(&p, end, &line))) {
    /* words far wider than DF_SKELETON_MAX_NAME, so that a long name is named as such, not cut */
    char key[16], name[512], parent[512], tail;
    double x[3];
    if (sscanf(s, "%15s %511s %511s %lf %lf %lf %c", key, name, parent, &x[0], &x[1], &x[2], &tail) != 6 ||
        strcmp(key, "joint")) {
      st = df_fail(ctx, DF_ERR_IO, "%s:%zu: expected 'joint NAME PARENT x y z' (PARENT '-' for a root)", path, line);
      break;
    }
    if (!name_ok(name)) {
      st = df_fail(ctx, DF_ERR_IO, "%s:%zu: joint name '%s': 1..%u of [A-Za-z0-9_.:-]", path, line,
                   df_printable(name, strlen(name), shown, sizeof shown), DF_SKELETON_MAX_NAME);
      break;
    }
    if (find_name(out, out->joint_count, name) >= 0) {
      st = df_fail(ctx, DF_ERR_IO, "%s:%zu: joint '%s' is named twice", path, line, name);
      break;
    }
    const int par = strcmp(parent, "-") ? find_name(out, out->joint_count, parent) : -1;
    if (strcmp(parent, "-") && par < 0) {
      st = df_fail(ctx, DF_ERR_IO, "%s:%zu: parent '%s' of joint '%s' is not a joint of an earlier line", path, line,
                   df_printable(parent, strlen(parent), shown, sizeof shown), name);
      break;
    }
    for (int c = 0; c < 3 && !st; ++c)
      if (!isfinite(x[c]) || fabs(x[c]) > 3.0e38)
        st = df_fail(ctx, DF_ERR_NON_FINITE, "%s:%zu: joint '%s': its head is not a finite float", path, line, name);
    if (st) break;
    if (out->joint_count == DF_SKELETON_MAX_JOINTS) {
      st = df_fail(ctx, DF_ERR_LIMIT, "%s:%zu: more than %u joints", path, line, DF_SKELETON_MAX_JOINTS);
      break;
    }
    if (out->joint_count == cap) {
      const uint32_t nc = cap ? 2 * cap : 16;
      char **nn = realloc(out->names, sizeof *nn * nc);
      if (nn) out->names = nn;
      int32_t *np = realloc(out->parents, sizeof *np * nc);
      if (np) out->parents = np;
      float *nh = realloc(out->heads, sizeof *nh * 3 * nc);
      if (nh) out->heads = nh;
      if (!nn || !np || !nh) {
        st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", path);
        break;
      }
      cap = nc;
    }
    const uint32_t j = out->joint_count;
    if (!(out->names[j] = malloc(strlen(name) + 1))) {
      st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", path);
      break;
    }
    strcpy(out->names[j], name);
    out->parents[j] = par;
    for (int c = 0; c < 3; ++c) out->heads[3 * j + (uint32_t)c] = (float)x[c];
    out->joint_count = j + 1;
  }
  if (!st && out->joint_count == 0) st = df_fail(ctx, DF_ERR_IO, "%s: no joints", path);
  free(data);
  if (st) df_skeleton_free(out);
  return st;
}

df_status df_skeleton_write(df_context *ctx, const char *path, const df_skeleton *s) {
  if (!path || !s || !s->joint_count || !s->names || !s->parents || !s->heads)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skeleton_write: NULL argument or no joints");
  for (uint32_t j = 0; j < s->joint_count; ++j) {
    if (!s->names[j] || !name_ok(s->names[j]))
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skeleton_write: joint %u's name does not fit the format", j);
    if (s->parents[j] >= (int32_t)j || s->parents[j] < -1)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_skeleton_write: joint %u's parent %d is not an earlier joint", j,
                     s->parents[j]);
  }
  df_output o;
  df_status st = df_output_open(ctx, path, &o);
  if (st) return st;
  fprintf(o.f, "# libdeform skeleton: joint NAME PARENT x y z (PARENT - for a root)\n");
  for (uint32_t j = 0; j < s->joint_count; ++j)
    fprintf(o.f, "joint %s %s %.9g %.9g %.9g\n", s->names[j], s->parents[j] < 0 ? "-" : s->names[s->parents[j]],
            s->heads[3 * j], s->heads[3 * j + 1], s->heads[3 * j + 2]);
  return df_output_commit(ctx, &o);
}

void df_weight_handles_free(df_weight_handles *h) {
  if (!h) return;
  free(h->segments), free(h->segment_handles);
  memset(h, 0, sizeof *h);
}

static df_status handles_alloc(df_context *ctx, const char *who, uint32_t handles, size_t segments,
                               df_weight_handles *out) {
  memset(out, 0, sizeof *out);
  if (handles == 0 || handles > DF_WEIGHTS_MAX_HANDLES)
    return df_fail(ctx, handles ? DF_ERR_LIMIT : DF_ERR_INVALID_ARGUMENT, "%s: %u handles (1..%u)", who, handles,
                   DF_WEIGHTS_MAX_HANDLES);
  out->segments = malloc(sizeof(float) * 6 * segments);
  out->segment_handles = malloc(sizeof(uint32_t) * segments);
  if (!out->segments || !out->segment_handles) {
    df_weight_handles_free(out);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  }
  out->handle_count = handles, out->segment_count = segments;
  return DF_OK;
}

static int finite3(const float *v) { return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]); }

df_status df_weight_handles_from_skeleton(df_context *ctx, const df_skeleton *s, df_weight_handles *out) {
  static const char *who = "df_weight_handles_from_skeleton";
  if (!s || !out || !s->parents || !s->heads) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  const uint32_t n = s->joint_count;
  size_t segs = 0;
  for (uint32_t j = 0; j < n; ++j) {
    if (s->parents[j] < -1 || s->parents[j] >= (int32_t)n || s->parents[j] == (int32_t)j)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: joint %u's parent %d is not a joint", who, j, s->parents[j]);
    if (!finite3(s->heads + 3 * (size_t)j))
      return df_fail(ctx, DF_ERR_NON_FINITE, "%s: joint %u's head is not finite", who, j);
  }
  uint32_t *children = calloc(n ? n : 1, sizeof *children);
  if (!children) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory", who);
  for (uint32_t j = 0; j < n; ++j)
    if (s->parents[j] >= 0) ++children[s->parents[j]];
  for (uint32_t j = 0; j < n; ++j) segs += children[j] ? children[j] : 1;
  df_status st = handles_alloc(ctx, who, n, segs, out);
  if (st) {
    free(children);
    return st;
  }
  size_t k = 0;
  for (uint32_t j = 0; j < n; ++j) {
    const float *a = s->heads + 3 * (size_t)j;
    if (!children[j]) {
      /* a leaf: its parent's bone continued past it by that bone's length
         (a leaf at the end of its parent's bone has no region of its own
         otherwise: all that lies beyond it is as near to the parent); a
         lone root stays a point */
      float *sg = out->segments + 6 * k;
      memcpy(sg, a, 12), memcpy(sg + 3, a, 12);
      if (s->parents[j] >= 0) {
        const float *p = s->heads + 3 * (size_t)s->parents[j];
        for (int c = 0; c < 3; ++c) sg[3 + c] = a[c] + (a[c] - p[c]);
      }
      out->segment_handles[k++] = j;
      continue;
    }
    for (uint32_t c = 0; c < n; ++c)
      if (s->parents[c] == (int32_t)j) {
        memcpy(out->segments + 6 * k, a, 12), memcpy(out->segments + 6 * k + 3, s->heads + 3 * (size_t)c, 12);
        out->segment_handles[k++] = j;
      }
  }
  free(children);
  return DF_OK;
}

df_status df_weight_handles_from_points(df_context *ctx, const float *points, uint32_t count, df_weight_handles *out) {
  static const char *who = "df_weight_handles_from_points";
  if (!points || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: NULL argument", who);
  for (uint32_t j = 0; j < count; ++j)
    if (!finite3(points + 3 * (size_t)j)) return df_fail(ctx, DF_ERR_NON_FINITE, "%s: point %u is not finite", who, j);
  df_status st = handles_alloc(ctx, who, count, count, out);
  if (st) return st;
  for (uint32_t j = 0; j < count; ++j) {
    memcpy(out->segments + 6 * (size_t)j, points + 3 * (size_t)j, 12);
    memcpy(out->segments + 6 * (size_t)j + 3, points + 3 * (size_t)j, 12);
    out->segment_handles[j] = j;
  }
  return DF_OK;
}
