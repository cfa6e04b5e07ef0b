/* Recursive descent over RFC 8259's grammar; see json.h for what is
 * refused. Depth and item counts are bounded before anything grows. */
#include "json.h"

#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct parser {
  const char *s;
  size_t n, i, items;
  unsigned line, col;
  char *err;
  size_t cap;
  int failed;
} parser;

static int fail(parser *p, const char *fmt, ...) {
  if (p->failed) return 1;
  p->failed = 1;
  int k = snprintf(p->err, p->cap, "line %u, column %u: ", p->line, p->col);
  if (k < 0 || (size_t)k >= p->cap) return 1;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(p->err + k, p->cap - (size_t)k, fmt, ap);
  va_end(ap);
  return 1;
}

static void advance(parser *p) {
  if (p->s[p->i] == '\n') p->line++, p->col = 1;
  else p->col++;
  p->i++;
}

static void skip_space(parser *p) {
  while (p->i < p->n && (p->s[p->i] == ' ' || p->s[p->i] == '\t' || p->s[p->i] == '\n' || p->s[p->i] == '\r'))
    advance(p);
}

static int literal(parser *p, const char *word) {
  size_t k = strlen(word);
  if (p->n - p->i < k || memcmp(p->s + p->i, word, k) != 0) return fail(p, "expected a value");
  for (size_t j = 0; j < k; ++j) advance(p);
  return 0;
}

static int hex4(parser *p, unsigned *out) {
  if (p->n - p->i < 4) return fail(p, "a \\u escape needs 4 hex digits");
  unsigned v = 0;
  for (int k = 0; k < 4; ++k) {
    char c = p->s[p->i];
    unsigned d = c >= '0' && c <= '9' ? (unsigned)(c - '0')
                 : c >= 'a' && c <= 'f' ? (unsigned)(c - 'a' + 10)
                 : c >= 'A' && c <= 'F' ? (unsigned)(c - 'A' + 10)
                                        : 16u;
    if (d == 16) return fail(p, "a \\u escape needs 4 hex digits");
    v = v * 16 + d;
    advance(p);
  }
  *out = v;
  return 0;
}

static size_t put_utf8(char *o, unsigned cp) {
  if (cp < 0x80) { o[0] = (char)cp; return 1; }
  if (cp < 0x800) { o[0] = (char)(0xC0 | cp >> 6); o[1] = (char)(0x80 | (cp & 63)); return 2; }
  if (cp < 0x10000) {
    o[0] = (char)(0xE0 | cp >> 12), o[1] = (char)(0x80 | (cp >> 6 & 63)), o[2] = (char)(0x80 | (cp & 63));
    return 3;
  }
  o[0] = (char)(0xF0 | cp >> 18), o[1] = (char)(0x80 | (cp >> 12 & 63)), o[2] = (char)(0x80 | (cp >> 6 & 63));
  o[3] = (char)(0x80 | (cp & 63));
  return 4;
}

/* At the opening quote. The decoded text is never longer than the source. */
static int string(parser *p, char **out) {
  advance(p);
  size_t start = p->i, end = start;
  while (end < p->n && p->s[end] != '"') end += p->s[end] == '\\' ? 2 : 1;
  char *o = malloc(end - start + 1);
  if (!o) return fail(p, "out of memory");
  size_t k = 0;
  for (;;) {
    if (p->i >= p->n) { free(o); return fail(p, "unterminated string"); }
    unsigned char c = (unsigned char)p->s[p->i];
    if (c == '"') { advance(p); break; }
    if (c < 0x20) { free(o); return fail(p, "control byte 0x%02x in a string", c); }
    if (c != '\\') { o[k++] = (char)c; advance(p); continue; }
    advance(p);
    if (p->i >= p->n) { free(o); return fail(p, "unterminated string"); }
    char e = p->s[p->i];
    const char *from = "\"\\/bfnrt", *to = "\"\\/\b\f\n\r\t";
    const char *m = e ? strchr(from, e) : NULL;
    if (m) { o[k++] = to[m - from]; advance(p); continue; }
    if (e != 'u') { free(o); return fail(p, "unknown escape \\%c", e); }
    advance(p);
    unsigned cp;
    if (hex4(p, &cp)) { free(o); return 1; }
    if (cp >= 0xDC00 && cp < 0xE000) { free(o); return fail(p, "a lone low surrogate"); }
    if (cp >= 0xD800 && cp < 0xDC00) {
      unsigned lo;
      if (p->n - p->i < 2 || p->s[p->i] != '\\' || p->s[p->i + 1] != 'u') { free(o); return fail(p, "a lone high surrogate"); }
      advance(p), advance(p);
      if (hex4(p, &lo)) { free(o); return 1; }
      if (lo < 0xDC00 || lo >= 0xE000) { free(o); return fail(p, "a high surrogate without its low half"); }
      cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
    }
    if (cp == 0) { free(o); return fail(p, "a NUL (\\u0000) in a string"); }
    k += put_utf8(o + k, cp); /* 6 source bytes give at most 3, 12 at most 4 */
  }
  o[k] = 0;
  *out = o;
  return 0;
}

static int number(parser *p, double *out) {
  size_t b = p->i;
  const char *s = p->s;
  size_t i = b;
  if (i < p->n && s[i] == '-') i++;
  if (i < p->n && s[i] == '0') i++;
  else if (i < p->n && s[i] >= '1' && s[i] <= '9') while (i < p->n && s[i] >= '0' && s[i] <= '9') i++;
  else return fail(p, "expected a value");
  if (i < p->n && s[i] == '.') {
    i++;
    if (!(i < p->n && s[i] >= '0' && s[i] <= '9')) return fail(p, "a digit must follow the decimal point");
    while (i < p->n && s[i] >= '0' && s[i] <= '9') i++;
  }
  if (i < p->n && (s[i] == 'e' || s[i] == 'E')) {
    i++;
    if (i < p->n && (s[i] == '+' || s[i] == '-')) i++;
    if (!(i < p->n && s[i] >= '0' && s[i] <= '9')) return fail(p, "a digit must follow the exponent");
    while (i < p->n && s[i] >= '0' && s[i] <= '9') i++;
  }
  char buf[64];
  if (i - b >= sizeof buf) return fail(p, "a number of %zu characters (at most 63)", i - b);
  memcpy(buf, s + b, i - b);
  buf[i - b] = 0;
  *out = strtod(buf, NULL);
  while (p->i < i) advance(p);
  return 0;
}

static int value(parser *p, df_json *v, int depth);

static int grow(parser *p, df_json *v, size_t *cap, int object) {
  if (v->count < *cap) return 0;
  size_t c = *cap ? 2 * *cap : 4;
  df_json *items = realloc(v->items, c * sizeof *items);
  if (!items) return fail(p, "out of memory");
  v->items = items;
  if (object) {
    char **keys = realloc(v->keys, c * sizeof *keys);
    if (!keys) return fail(p, "out of memory");
    v->keys = keys;
  }
  *cap = c;
  return 0;
}

static int container(parser *p, df_json *v, int depth, int object) {
  char close = object ? '}' : ']';
  if (depth >= DF_JSON_MAX_DEPTH) return fail(p, "nested deeper than %d arrays / objects", DF_JSON_MAX_DEPTH);
  v->kind = object ? DF_JSON_OBJECT : DF_JSON_ARRAY;
  advance(p);
  skip_space(p);
  if (p->i < p->n && p->s[p->i] == close) { advance(p); return 0; }
  size_t cap = 0;
  for (;;) {
    skip_space(p);
    char *key = NULL;
    if (object) {
      if (p->i >= p->n || p->s[p->i] != '"') return fail(p, "expected a quoted key");
      unsigned line = p->line, col = p->col;
      if (string(p, &key)) return 1;
      for (size_t k = 0; k < v->count; ++k)
        if (strcmp(v->keys[k], key) == 0) {
          p->line = line, p->col = col; /* the message points at the second key */
          fail(p, "the key \"%.64s\" appears twice", key);
          free(key);
          return 1;
        }
      skip_space(p);
      if (p->i >= p->n || p->s[p->i] != ':') { free(key); return fail(p, "expected ':' after a key"); }
      advance(p);
    }
    if (grow(p, v, &cap, object)) { free(key); return 1; }
    if (object) v->keys[v->count] = key;
    df_json *item = &v->items[v->count++];
    memset(item, 0, sizeof *item);
    if (value(p, item, depth + 1)) return 1;
    skip_space(p);
    if (p->i < p->n && p->s[p->i] == ',') { advance(p); continue; }
    if (p->i < p->n && p->s[p->i] == close) { advance(p); return 0; }
    return fail(p, "expected ',' or '%c'", close);
  }
}

static int value(parser *p, df_json *v, int depth) {
  skip_space(p);
  v->line = p->line, v->column = p->col;
  if (++p->items > DF_JSON_MAX_ITEMS) return fail(p, "more than %u values", DF_JSON_MAX_ITEMS);
  if (p->i >= p->n) return fail(p, "expected a value, found the end");
  switch (p->s[p->i]) {
    case '{': return container(p, v, depth, 1);
    case '[': return container(p, v, depth, 0);
    case '"': v->kind = DF_JSON_STRING; return string(p, &v->string);
    case 't': v->kind = DF_JSON_BOOL, v->boolean = 1; return literal(p, "true");
    case 'f': v->kind = DF_JSON_BOOL; return literal(p, "false");
    case 'n': v->kind = DF_JSON_NULL; return literal(p, "null");
    default: v->kind = DF_JSON_NUMBER; return number(p, &v->number);
  }
}

int df_json_parse(const char *text, size_t size, df_json *out, char *err, size_t cap) {
  parser p = {text, size, 0, 0, 1, 1, err, cap, 0};
  memset(out, 0, sizeof *out);
  if (cap) err[0] = 0;
  if (memchr(text, 0, size)) {
    p.i = (size_t)((const char *)memchr(text, 0, size) - text);
    for (size_t k = 0; k < p.i; ++k) p.col = text[k] == '\n' ? (p.line++, 1) : p.col + 1;
    fail(&p, "a NUL byte");
    return 1;
  }
  if (value(&p, out, 0) == 0) {
    skip_space(&p);
    if (p.i == p.n) return 0;
    fail(&p, "text after the document");
  }
  df_json_free(out);
  return 1;
}

void df_json_free(df_json *v) {
  if (!v) return;
  for (size_t k = 0; k < v->count; ++k) {
    df_json_free(&v->items[k]);
    if (v->keys) free(v->keys[k]);
  }
  free(v->items);
  free(v->keys);
  free(v->string);
  memset(v, 0, sizeof *v);
}

const df_json *df_json_get(const df_json *object, const char *key) {
  if (!object || object->kind != DF_JSON_OBJECT) return NULL;
  for (size_t k = 0; k < object->count; ++k)
    if (strcmp(object->keys[k], key) == 0) return &object->items[k];
  return NULL;
}

const char *df_json_kind_name(df_json_kind kind) {
  static const char *names[] = {"null", "a boolean", "a number", "a string", "an array", "an object"};
  return (unsigned)kind < 6 ? names[kind] : "?";
}
