/* File helpers shared by the readers and writers: whole-file reads and
 * writes through a temporary name renamed into place. */
#include "internal.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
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

int df_temp_path(const char *path, char *tmp, size_t cap) {
  /* Same folder (rename stays on one file system) and the same extension
   * (OpenMesh picks the format from it). */
  const char *slash = strrchr(path, '/'), *base = slash ? slash + 1 : path;
  const char *dot = strrchr(base, '.');
  int dir_len = (int)(base - path);
  int n = snprintf(tmp, cap, "%.*s.%s.tmp%ld%s", dir_len, path, base, (long)getpid(), dot ? dot : "");
  return n < 0 || (size_t)n >= cap ? -1 : 0;
}

df_status df_commit_temp(df_context *ctx, const char *tmp, const char *path) {
  if (rename(tmp, path) != 0) {
    int e = errno;
    remove(tmp);
    return df_fail(ctx, DF_ERR_IO, "%s: cannot rename the temporary file into place: %s", path, strerror(e));
  }
  return DF_OK;
}
