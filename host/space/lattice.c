/* Lattices for free-form deformation: the rest lattice around a point set,
 * the checks, and the text file (docs/cli.md, "Lattice files"). */
#include "space/space.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void df_lattice_free(df_lattice *l) {
  if (!l) return;
  free(l->points);
  memset(l, 0, sizeof *l);
}

size_t df_lattice_point_count(const uint32_t dims[3], df_ffd_basis basis) {
  const uint32_t max = basis == DF_FFD_BSPLINE ? DF_FFD_MAX_SEGMENTS : DF_FFD_MAX_DEGREE;
  size_t n = 1;
  for (int a = 0; a < 3; ++a) {
    if (dims[a] < 1 || dims[a] > max) return 0;
    n *= (size_t)dims[a] + 1;
  }
  return n <= DF_FFD_MAX_POINTS ? n : 0;
}

static double det3(const double f[3][3]) {
  return f[0][0] * (f[1][1] * f[2][2] - f[1][2] * f[2][1]) - f[0][1] * (f[1][0] * f[2][2] - f[1][2] * f[2][0]) +
         f[0][2] * (f[1][0] * f[2][1] - f[1][1] * f[2][0]);
}

/* Coplanar (or zero) edges: |det F| below 1e-9 |S||T||U|. */
static int degenerate(const double f[3][3]) {
  double len = 1;
  for (int a = 0; a < 3; ++a) len *= sqrt(f[a][0] * f[a][0] + f[a][1] * f[a][1] + f[a][2] * f[a][2]);
  return !(fabs(det3(f)) > 1e-9 * len) || !isfinite(det3(f));
}

df_status df_lattice_check_shape(df_context *ctx, const char *where, const df_lattice *l) {
  if (l->basis != DF_FFD_BERNSTEIN && l->basis != DF_FFD_BSPLINE)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: unknown basis %d", where, (int)l->basis);
  if (!df_lattice_point_count(l->dims, l->basis))
    return df_fail(ctx, DF_ERR_LIMIT, "%s: %u x %u x %u %s: each of L, M, N in 1..%d and at most %u control points",
                   where, l->dims[0], l->dims[1], l->dims[2], l->basis == DF_FFD_BSPLINE ? "segments" : "degrees",
                   l->basis == DF_FFD_BSPLINE ? DF_FFD_MAX_SEGMENTS : DF_FFD_MAX_DEGREE, DF_FFD_MAX_POINTS);
  for (int a = 0; a < 3; ++a)
    if (!isfinite(l->origin[a]) || !isfinite(l->frame[0][a]) || !isfinite(l->frame[1][a]) || !isfinite(l->frame[2][a]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "%s: the origin or an edge vector is not finite", where);
  if (degenerate(l->frame))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "%s: the edge vectors S, T, U are coplanar (a degenerate frame)",
                   where);
  return DF_OK;
}

df_status df_lattice_check(df_context *ctx, const df_lattice *l) {
  if (!l || !l->points) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lattice_check: NULL argument");
  df_status st = df_lattice_check_shape(ctx, "lattice", l);
  if (st) return st;
  const size_t n = df_lattice_point_count(l->dims, l->basis);
  for (size_t i = 0; i < 3 * n; ++i)
    if (!isfinite(l->points[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "lattice: control point %zu is not finite", i / 3);
  return DF_OK;
}

df_status df_lattice_make(df_context *ctx, const float *positions, size_t count, const uint32_t dims[3],
                          df_ffd_basis basis, double margin, df_lattice *out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lattice_make: out is NULL");
  memset(out, 0, sizeof *out);
  if (!positions || !dims || count == 0)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lattice_make: no points (NULL or a count of 0)");
  if (!(margin >= 0) || !(margin <= 1e3))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lattice_make: margin %g is not in [0, 1000]", margin);
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < count; ++i)
    for (int a = 0; a < 3; ++a) {
      const double x = positions[3 * i + (size_t)a];
      if (!isfinite(x)) return df_fail(ctx, DF_ERR_NON_FINITE, "df_lattice_make: point %zu is not finite", i);
      lo[a] = fmin(lo[a], x), hi[a] = fmax(hi[a], x);
    }
  double ext = 0;
  for (int a = 0; a < 3; ++a) ext = fmax(ext, hi[a] - lo[a]);
  if (ext == 0) ext = 1; /* one point: a unit box around it */
  out->basis = basis;
  memcpy(out->dims, dims, sizeof out->dims);
  for (int a = 0; a < 3; ++a) {
    const double pad = margin * ext + (hi[a] - lo[a] == 0 ? 0.5 * ext : 0);
    out->origin[a] = lo[a] - pad;
    for (int b = 0; b < 3; ++b) out->frame[a][b] = a == b ? hi[a] - lo[a] + 2 * pad : 0;
  }
  df_status st = df_lattice_check_shape(ctx, "df_lattice_make", out);
  if (st) return st;
  const size_t n = df_lattice_point_count(out->dims, basis);
  if (!(out->points = malloc(sizeof(float) * 3 * n)))
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_lattice_make: out of memory for %zu control points", n);
  size_t q = 0;
  for (uint32_t i = 0; i <= dims[0]; ++i)
    for (uint32_t j = 0; j <= dims[1]; ++j)
      for (uint32_t k = 0; k <= dims[2]; ++k, ++q) {
        const double f[3] = {(double)i / dims[0], (double)j / dims[1], (double)k / dims[2]};
        for (int c = 0; c < 3; ++c)
          out->points[3 * q + (size_t)c] =
              (float)(out->origin[c] + f[0] * out->frame[0][c] + f[1] * out->frame[1][c] + f[2] * out->frame[2][c]);
      }
  return DF_OK;
}

/* "KEY x y z" with finite numbers and nothing after. */
static int keyed_vector(const char *s, const char *key, double v[3]) {
  char k[16], tail;
  return sscanf(s, "%15s %lf %lf %lf %c", k, &v[0], &v[1], &v[2], &tail) == 4 && !strcmp(k, key);
}

df_status df_lattice_read_memory(df_context *ctx, const char *text, size_t size, const char *name, df_lattice *out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lattice_read: out is NULL");
  memset(out, 0, sizeof *out);
  if (!text && size) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lattice_read: text is NULL");
  if (!name) name = "lattice";
  char *data = malloc(size + 1);
  if (!data) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %zu bytes", name, size);
  if (size) memcpy(data, text, size);
  data[size] = '\0';
  char *p = data, *end = data + size, *s, word[16] = "", tail;
  size_t line = 0;
  df_status st = DF_OK;
  long d[3];
  int got = 0;
  if (!(s = df_next_line(&p, end, &line)) ||
      ((got = sscanf(s, "ffd %ld %ld %ld %15s %c", &d[0], &d[1], &d[2], word, &tail)) != 3 && got != 4)) {
    st = df_fail(ctx, DF_ERR_IO, "%s:%zu: expected the header 'ffd L M N [bernstein|bspline]'", name, line);
    goto done;
  }
  if (got == 4 && strcmp(word, "bernstein") && strcmp(word, "bspline")) {
    char shown[64];
    st = df_fail(ctx, DF_ERR_IO, "%s:%zu: unknown basis '%s' (bernstein or bspline)", name, line,
                 df_printable(word, strlen(word), shown, sizeof shown));
    goto done;
  }
  if (d[0] < 0 || d[1] < 0 || d[2] < 0) {
    st = df_fail(ctx, DF_ERR_IO, "%s:%zu: L, M, N are counts; got %ld %ld %ld", name, line, d[0], d[1], d[2]);
    goto done;
  }
  out->basis = got == 4 && !strcmp(word, "bspline") ? DF_FFD_BSPLINE : DF_FFD_BERNSTEIN;
  for (int a = 0; a < 3; ++a) out->dims[a] = d[a] > (long)UINT32_MAX ? UINT32_MAX : (uint32_t)d[a];
  const size_t header = line;
  static const char *keys[4] = {"origin", "s", "t", "u"};
  for (int r = 0; r < 4; ++r) {
    double v[3];
    if (!(s = df_next_line(&p, end, &line)) || !keyed_vector(s, keys[r], v)) {
      st = df_fail(ctx, DF_ERR_IO, "%s:%zu: expected '%s x y z'", name, line, keys[r]);
      goto done;
    }
    memcpy(r ? out->frame[r - 1] : out->origin, v, sizeof v);
  }
  char where[4200]; /* the name is a path: at most PATH_MAX */
  snprintf(where, sizeof where, "%s:%zu", name, header);
  if ((st = df_lattice_check_shape(ctx, where, out))) goto done;
  const size_t n = df_lattice_point_count(out->dims, out->basis);
  if (n > size / 6) { /* each point line needs at least "0 0 0\n" */
    st = df_fail(ctx, DF_ERR_IO, "%s:%zu: %zu control points cannot fit in a %zu-byte file", name, header, n, size);
    goto done;
  }
  if (!(out->points = malloc(sizeof(float) * 3 * n))) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %zu control points", name, n);
    goto done;
  }
  for (size_t q = 0; q < n; ++q) {
    double x[3];
    if (!(s = df_next_line(&p, end, &line))) {
      st = df_fail(ctx, DF_ERR_IO, "%s:%zu: %zu control points, expected (L+1)(M+1)(N+1) = %zu", name, line, q, n);
      goto done;
    }
    if (sscanf(s, "%lf %lf %lf %c", &x[0], &x[1], &x[2], &tail) != 3) {
      st = df_fail(ctx, DF_ERR_IO, "%s:%zu: control point %zu: expected 'x y z'", name, line, q);
      goto done;
    }
    for (int c = 0; c < 3; ++c) {
      if (!isfinite(x[c]) || fabs(x[c]) > 3.0e38) {
        st = df_fail(ctx, DF_ERR_NON_FINITE, "%s:%zu: control point %zu is not a finite float", name, line, q);
        goto done;
      }
      out->points[3 * q + (size_t)c] = (float)x[c];
    }
  }
  if ((s = df_next_line(&p, end, &line)))
    st = df_fail(ctx, DF_ERR_IO, "%s:%zu: text after the last of %zu control points", name, line, n);
done:
  free(data);
  if (st) df_lattice_free(out);
  return st;
}

df_status df_lattice_read(df_context *ctx, const char *path, df_lattice *out) {
  if (!path || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lattice_read: NULL argument");
  memset(out, 0, sizeof *out);
  char *data;
  size_t size;
  df_status st = df_read_file(ctx, path, &data, &size);
  if (st) return st;
  st = df_lattice_read_memory(ctx, data, size, path, out);
  free(data);
  return st;
}

df_status df_lattice_write(df_context *ctx, const char *path, const df_lattice *l) {
  if (!path) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_lattice_write: path is NULL");
  df_status st = df_lattice_check(ctx, l);
  if (st) return st;
  df_output out;
  if ((st = df_output_open(ctx, path, &out))) return st;
  FILE *f = out.f;
  fprintf(f, "# libdeform lattice: (L+1)(M+1)(N+1) control points follow, i slowest, k fastest\n");
  fprintf(f, "ffd %u %u %u %s\n", l->dims[0], l->dims[1], l->dims[2],
          l->basis == DF_FFD_BSPLINE ? "bspline" : "bernstein");
  fprintf(f, "origin %.17g %.17g %.17g\n", l->origin[0], l->origin[1], l->origin[2]);
  static const char *keys[3] = {"s", "t", "u"};
  for (int a = 0; a < 3; ++a)
    fprintf(f, "%s %.17g %.17g %.17g\n", keys[a], l->frame[a][0], l->frame[a][1], l->frame[a][2]);
  const size_t n = df_lattice_point_count(l->dims, l->basis);
  for (size_t q = 0; q < n; ++q)
    fprintf(f, "%.9g %.9g %.9g\n", l->points[3 * q], l->points[3 * q + 1], l->points[3 * q + 2]);
  return df_output_commit(ctx, &out);
}
