/* A strict JSON reader for bake manifests (RFC 8259): a tree of values,
 * bounded in size and depth, with line:column positions for messages.
 * Duplicate object keys, control bytes in strings, embedded NULs, lone
 * surrogates, trailing commas, comments and text after the value are
 * refused. Not installed. */
#ifndef LIBDEFORM_BAKE_JSON_H
#define LIBDEFORM_BAKE_JSON_H

#include <stddef.h>

#define DF_JSON_MAX_DEPTH 32
#define DF_JSON_MAX_ITEMS (1u << 20) /* values in one document */

typedef enum df_json_kind { DF_JSON_NULL, DF_JSON_BOOL, DF_JSON_NUMBER, DF_JSON_STRING, DF_JSON_ARRAY, DF_JSON_OBJECT } df_json_kind;

typedef struct df_json df_json;
struct df_json {
  df_json_kind kind;
  int boolean;
  double number;
  char *string;   /* STRING: NUL-terminated UTF-8 (no NUL inside) */
  char **keys;    /* OBJECT: count keys, in file order */
  df_json *items; /* ARRAY / OBJECT: count values */
  size_t count;
  unsigned line, column; /* where the value starts, 1-based */
};

/* Parses `size` bytes. On failure returns non-zero and writes
 * "line L, column C: what" into err. */
int df_json_parse(const char *text, size_t size, df_json *out, char *err, size_t cap);
void df_json_free(df_json *v);
/* The member `key` of an object, or NULL. */
const df_json *df_json_get(const df_json *object, const char *key);
const char *df_json_kind_name(df_json_kind kind);

#endif
