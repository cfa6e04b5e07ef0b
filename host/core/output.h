/* Output files that appear whole or not at all (host/fileutil.c), for the
 * library's writers and the CLI's text outputs alike.
 *
 * df_output_open creates an unnamed file (O_TMPFILE) in the target's
 * folder; df_output_commit links it into place (or, when the target exists,
 * links it under a fresh hidden name and renames that over the target). A
 * run killed before the commit leaves nothing behind. Where the file system
 * has no O_TMPFILE, the file is `.NAME.tmpPID.XXXXXX` next to the target
 * (mkstemp: two runs never collide), removed on every failure path. A path
 * that ends in '/' or names a folder is refused with a message. */
#ifndef LIBDEFORM_OUTPUT_H
#define LIBDEFORM_OUTPUT_H

#include "deform.h"

#include <stdio.h>

typedef struct df_output {
  FILE *f;        /* write here between open and commit / abort */
  int fd, unnamed;
  char path[4096], tmp[4200];
} df_output;

df_status df_output_open(df_context *ctx, const char *path, df_output *o);
/* Flushes, checks every write, and puts the file in place; on any failure
 * removes it and names the reason (errno). Closes o->f either way. */
df_status df_output_commit(df_context *ctx, df_output *o);
/* Drops the output (nothing appears). */
void df_output_abort(df_output *o);
/* Up to n bytes of s for a message: control bytes (a newline, an escape)
 * written as \xNN so file content cannot forge or garble messages. */
const char *df_printable(const char *s, size_t n, char *out, size_t cap);

/* open + one write + commit. */
df_status df_output_write_all(df_context *ctx, const char *path, const void *data, size_t size);

#endif
