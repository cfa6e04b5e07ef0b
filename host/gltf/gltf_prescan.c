/* What a glTF file must pass before tinygltf parses it: the GLB container's
 * header and first chunk, the JSON's size and its nesting depth.
 *
 * tinygltf's JSON parser (nlohmann::json) recurses once per nested array
 * or object, so a 42 KB file of 20 000 '[' overflows the stack; this scan
 * counts the depth iteratively (strings skipped, escapes honoured) and
 * refuses the file first. It does not validate the JSON otherwise: that is
 * tinygltf's job, and what it reports stays its message. */
#include "core/internal.h"
#include "gltf/gltf_internal.h"

#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define GLB_HEADER_BYTES 12
#define GLB_CHUNK_HEADER_BYTES 8
#define GLB_MAGIC 0x46546C67u      /* "glTF" little-endian */
#define GLB_CHUNK_JSON 0x4E4F534Au /* "JSON" */

static uint32_t le32(const uint8_t *p) {
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* Depth of nesting of the JSON text: fails at the first byte that goes
 * deeper than max_depth. Brackets inside strings do not count. */
static df_status scan_json(df_context *ctx, const uint8_t *json, size_t size, size_t file_offset,
                           const df_gltf_limits *lim) {
  if (size > lim->max_json_bytes)
    return df_fail(ctx, DF_ERR_LIMIT, "the JSON is %zu bytes, over the limit of %llu (max_json_bytes)", size,
                   (unsigned long long)lim->max_json_bytes);
  uint32_t depth = 0;
  int in_string = 0;
  for (size_t i = 0; i < size; ++i) {
    uint8_t c = json[i];
    if (in_string) {
      if (c == '\\') ++i; /* the escaped byte cannot end the string */
      else if (c == '"') in_string = 0;
    } else if (c == '"') {
      in_string = 1;
    } else if (c == '[' || c == '{') {
      if (++depth > lim->max_json_depth)
        return df_fail(ctx, DF_ERR_LIMIT, "the JSON nests deeper than %u arrays / objects at byte %zu (max_json_depth)",
                       lim->max_json_depth, file_offset + i);
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return DF_OK;
}

df_status df_gltf_prescan(df_context *ctx, const void *data, size_t size, const df_gltf_limits *lim) {
  const uint8_t *b = data;
  if (size >= 4 && le32(b) == GLB_MAGIC) {
    if (size < GLB_HEADER_BYTES + GLB_CHUNK_HEADER_BYTES)
      return df_fail(ctx, DF_ERR_IO, "GLB: %zu bytes, too short for the header and a chunk (20 bytes)", size);
    uint32_t version = le32(b + 4), length = le32(b + 8);
    if (version != 2) return df_fail(ctx, DF_ERR_IO, "GLB: container version %u (glTF 2.0 needs version 2)", version);
    if (length > size || length < GLB_HEADER_BYTES + GLB_CHUNK_HEADER_BYTES)
      return df_fail(ctx, DF_ERR_IO, "GLB: the header's length is %u bytes, the data has %zu", length, size);
    uint32_t chunk_length = le32(b + 12), chunk_type = le32(b + 16);
    if (chunk_type != GLB_CHUNK_JSON)
      return df_fail(ctx, DF_ERR_IO, "GLB: the first chunk has type 0x%08x, not JSON (0x%08x)", chunk_type,
                     GLB_CHUNK_JSON);
    if (chunk_length > length - GLB_HEADER_BYTES - GLB_CHUNK_HEADER_BYTES)
      return df_fail(ctx, DF_ERR_IO, "GLB: the JSON chunk's length %u runs past the container's %u bytes", chunk_length,
                     length);
    return scan_json(ctx, b + 20, chunk_length, 20, lim);
  }
  /* Not GLB: it must be JSON text (an object, after white space or a BOM). */
  size_t i = 0;
  if (size >= 3 && b[0] == 0xEF && b[1] == 0xBB && b[2] == 0xBF) i = 3;
  while (i < size && (b[i] == ' ' || b[i] == '\t' || b[i] == '\n' || b[i] == '\r')) ++i;
  if (i == size) return df_fail(ctx, DF_ERR_IO, "the file is empty (neither a GLB nor a JSON glTF)");
  if (b[i] != '{') {
    char shown[4 * 4 + 1] = {0};
    for (size_t k = 0; k < 4 && k < size; ++k) snprintf(shown + 3 * k, 4, "%02x ", b[k]);
    return df_fail(ctx, DF_ERR_IO,
                   "not a glTF file: it starts with bytes %s(neither the GLB magic 'glTF' nor a JSON object)", shown);
  }
  return scan_json(ctx, b, size, 0, lim);
}
