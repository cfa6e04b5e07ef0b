/* File helpers shared by the readers and writers: whole-file reads, and
 * outputs that appear whole or not at all (host/output.h). */
/* O_TMPFILE and linkat(AT_SYMLINK_FOLLOW) are Linux (GNU) extensions. */
#define _GNU_SOURCE
#include "core/internal.h"

#include <ctype.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

/* Whole file in memory, NUL-terminated. */
df_status df_read_file(df_context *ctx, const char *path, char **data, size_t *size) {
  FILE *f = fopen(path, "rb");
  if (!f) return df_fail(ctx, DF_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
  long len = -1;
  if (fseek(f, 0, SEEK_END) == 0) len = ftell(f);
  if (len < 0 || fseek(f, 0, SEEK_SET) != 0) {
    fclose(f);
    return df_fail(ctx, DF_ERR_IO, "%s: cannot determine the file size", path);
  }
  char *buf = malloc((size_t)len + 1);
  if (!buf) {
    fclose(f);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "%s: out of memory for %ld bytes", path, len);
  }
  size_t got = fread(buf, 1, (size_t)len, f);
  fclose(f);
  if (got != (size_t)len) {
    free(buf);
    return df_fail(ctx, DF_ERR_IO, "%s: read %zu of %ld bytes", path, got, len);
  }
  buf[len] = '\0';
  *data = buf;
  *size = (size_t)len;
  return DF_OK;
}

const char *df_printable(const char *s, size_t n, char *out, size_t cap) {
  size_t o = 0;
  for (size_t i = 0; i < n && s[i] && o + 5 < cap; ++i) {
    unsigned char c = (unsigned char)s[i];
    if (c < 32 || c == 127) o += (size_t)snprintf(out + o, cap - o, "\\x%02x", c);
    else out[o++] = (char)c;
  }
  if (cap) out[o < cap ? o : cap - 1] = '\0';
  return out;
}

/* ---------------------------------------------------- atomic outputs */

static void folder_of(const char *path, char *dir, size_t cap) {
  const char *slash = strrchr(path, '/');
  if (!slash) snprintf(dir, cap, ".");
  else if (slash == path) snprintf(dir, cap, "/");
  else snprintf(dir, cap, "%.*s", (int)(slash - path), path);
}

df_status df_output_open(df_context *ctx, const char *path, df_output *o) {
  memset(o, 0, sizeof *o);
  o->fd = -1;
  size_t len = path ? strlen(path) : 0;
  if (len == 0) return df_fail(ctx, DF_ERR_IO, "the output path is empty");
  if (len >= sizeof o->path) return df_fail(ctx, DF_ERR_IO, "%.64s...: output path too long", path);
  struct stat st;
  if (path[len - 1] == '/' || (stat(path, &st) == 0 && S_ISDIR(st.st_mode)))
    return df_fail(ctx, DF_ERR_IO, "%s: is a folder; give the output a file name", path);
  memcpy(o->path, path, len + 1);
  char dir[sizeof o->path];
  folder_of(path, dir, sizeof dir);
#ifdef O_TMPFILE
  /* Unnamed until committed: a run killed at any point leaves nothing. */
  o->fd = open(dir, O_TMPFILE | O_WRONLY | O_CLOEXEC, 0666);
  if (o->fd >= 0) o->unnamed = 1;
#endif
  if (o->fd < 0) {
    /* File systems without O_TMPFILE: a unique name next to the target. */
    const char *base = strrchr(path, '/') ? strrchr(path, '/') + 1 : path;
    int n = snprintf(o->tmp, sizeof o->tmp, "%s/.%s.tmp%ld.XXXXXX", dir, base, (long)getpid());
    if (n < 0 || (size_t)n >= sizeof o->tmp) return df_fail(ctx, DF_ERR_IO, "%s: output path too long", path);
    o->fd = mkstemp(o->tmp);
    if (o->fd < 0) return df_fail(ctx, DF_ERR_IO, "%s: cannot create: %s", path, strerror(errno));
    fchmod(o->fd, 0644);
  }
  o->f = fdopen(o->fd, "wb");
  if (!o->f) {
    int e = errno;
    df_output_abort(o);
    return df_fail(ctx, DF_ERR_IO, "%s: cannot create: %s", path, strerror(e));
  }
  return DF_OK;
}

void df_output_abort(df_output *o) {
  if (o->f) fclose(o->f);
  else if (o->fd >= 0) close(o->fd);
  if (!o->unnamed && o->tmp[0]) unlink(o->tmp);
  o->f = NULL, o->fd = -1, o->tmp[0] = '\0';
}

/* Gives the unnamed file o->fd the name `name` (which must not exist). */
static int link_unnamed(const df_output *o, const char *name) {
  char proc[64];
  snprintf(proc, sizeof proc, "/proc/self/fd/%d", o->fd);
  return linkat(AT_FDCWD, proc, AT_FDCWD, name, AT_SYMLINK_FOLLOW);
}

df_status df_output_commit(df_context *ctx, df_output *o) {
  int e = 0;
  if (!o->f) return df_fail(ctx, DF_ERR_IO, "%s: output not open", o->path);
  if (fflush(o->f) != 0 || ferror(o->f)) e = errno ? errno : EIO;
  if (!e && o->unnamed && link_unnamed(o, o->path) != 0) {
    if (errno != EEXIST) e = errno;
    else {
      /* Replacing a file: link under a fresh name, then rename over it. */
      char dir[sizeof o->path];
      folder_of(o->path, dir, sizeof dir);
      const char *base = strrchr(o->path, '/') ? strrchr(o->path, '/') + 1 : o->path;
      for (unsigned k = 0; k < 1000; ++k) {
        int n = snprintf(o->tmp, sizeof o->tmp, "%s/.%s.tmp%ld.%u", dir, base, (long)getpid(), k);
        if (n < 0 || (size_t)n >= sizeof o->tmp) {
          o->tmp[0] = '\0';
          errno = ENAMETOOLONG;
          break;
        }
        if (link_unnamed(o, o->tmp) == 0) break;
        o->tmp[0] = '\0';
        if (errno != EEXIST) break;
      }
      if (!o->tmp[0]) e = errno ? errno : EEXIST;
    }
  }
  if (!e && o->tmp[0] && rename(o->tmp, o->path) != 0) e = errno;
  if (!e) o->tmp[0] = '\0';
  FILE *f = o->f;
  o->f = NULL, o->fd = -1;
  if (fclose(f) != 0 && !e) e = errno;
  if (e) {
    if (o->tmp[0]) unlink(o->tmp);
    o->tmp[0] = '\0';
    return df_fail(ctx, DF_ERR_IO, "%s: writing failed: %s; nothing written", o->path, strerror(e));
  }
  return DF_OK;
}

df_status df_output_write_all(df_context *ctx, const char *path, const void *data, size_t size) {
  df_output o;
  df_status st = df_output_open(ctx, path, &o);
  if (st) return st;
  if (size && fwrite(data, 1, size, o.f) != size) {
    int e = errno;
    df_output_abort(&o);
    return df_fail(ctx, DF_ERR_IO, "%s: writing failed: %s; nothing written", path, strerror(e));
  }
  return df_output_commit(ctx, &o);
}

/* Lines of a text format (core/internal.h). */
char *df_next_line(char **p, char *end, size_t *line) {
  while (*p < end) {
    char *s = *p, *e = memchr(s, '\n', (size_t)(end - s));
    if (!e) e = end;
    *e = '\0';
    *p = e + 1;
    ++*line;
    char *h = strchr(s, '#');
    if (h) *h = '\0';
    while (isspace((unsigned char)*s)) ++s;
    if (*s) return s;
  }
  return NULL;
}
