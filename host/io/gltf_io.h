/* C interface of the tinygltf shim (gltf_io.cpp). Internal: the public API
 * is df_gltf_* in deform.h (host/gltf.c, host/gltf_write.c).
 *
 * A dfio_gltf mirrors the glTF JSON document as plain C arrays: indices are
 * kept as the file has them (-1 when absent) and are NOT validated here;
 * host/gltf.c checks every index, range and size before reading through
 * it. The same structure describes a document to write. Every array and
 * string is malloc'ed and owned by the document (dfio_gltf_free).
 * Functions return 0, or -1 with a message in err. */
#ifndef LIBDEFORM_IO_GLTF_H
#define LIBDEFORM_IO_GLTF_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define DFIO_GLTF_MAX_SETS 8 /* JOINTS_n / WEIGHTS_n sets kept (32 influences) */

enum { DFIO_INTERP_LINEAR = 0, DFIO_INTERP_STEP, DFIO_INTERP_CUBICSPLINE, DFIO_INTERP_UNKNOWN };
enum { DFIO_PATH_TRANSLATION = 0, DFIO_PATH_ROTATION, DFIO_PATH_SCALE, DFIO_PATH_WEIGHTS, DFIO_PATH_UNKNOWN };

typedef struct dfio_gltf_buffer {
  uint8_t *data;
  size_t size;        /* bytes present */
  size_t byte_length; /* as declared in the JSON */
} dfio_gltf_buffer;

/* Accessor component types (the GL enums glTF uses) and primitive modes. */
enum {
  DFIO_GLTF_BYTE = 5120,
  DFIO_GLTF_UNSIGNED_BYTE = 5121,
  DFIO_GLTF_SHORT = 5122,
  DFIO_GLTF_UNSIGNED_SHORT = 5123,
  DFIO_GLTF_INT = 5124, /* not allowed in glTF 2.0 accessors */
  DFIO_GLTF_UNSIGNED_INT = 5125,
  DFIO_GLTF_FLOAT = 5126
};
enum {
  DFIO_GLTF_POINTS = 0,
  DFIO_GLTF_LINES,
  DFIO_GLTF_LINE_LOOP,
  DFIO_GLTF_LINE_STRIP,
  DFIO_GLTF_TRIANGLES,
  DFIO_GLTF_TRIANGLE_STRIP,
  DFIO_GLTF_TRIANGLE_FAN
};

typedef struct dfio_gltf_view {
  int32_t buffer;
  size_t offset, length, stride; /* stride 0: tightly packed */
} dfio_gltf_view;

typedef struct dfio_gltf_accessor {
  int32_t view;           /* -1: all zeros (sparse may override) */
  size_t offset;
  int32_t component_type; /* DFIO_GLTF_BYTE .. DFIO_GLTF_FLOAT */
  int32_t components;     /* 1 SCALAR, 2..4 VECn, 4 / 9 / 16 MATn; 0 unknown type */
  int is_matrix;
  int normalized;
  size_t count;
  int sparse;
  size_t sparse_count;
  int32_t sparse_index_view, sparse_index_type, sparse_value_view;
  size_t sparse_index_offset, sparse_value_offset;
  int has_bounds; /* writing: min / max per component (required for POSITION) */
  double min[16], max[16];
} dfio_gltf_accessor;

typedef struct dfio_gltf_target {
  int32_t position, normal, tangent; /* accessors, -1 absent */
} dfio_gltf_target;

typedef struct dfio_gltf_primitive {
  int32_t position, normal, tangent, indices, material;
  int32_t mode; /* DFIO_GLTF_POINTS .. _TRIANGLE_FAN, default _TRIANGLES */
  uint32_t set_count; /* JOINTS_n/WEIGHTS_n pairs, n = 0..set_count-1 */
  int32_t joints[DFIO_GLTF_MAX_SETS], weights[DFIO_GLTF_MAX_SETS];
  uint32_t extra_sets; /* sets beyond DFIO_GLTF_MAX_SETS (refused) */
  uint32_t target_count;
  dfio_gltf_target *targets;
} dfio_gltf_primitive;

typedef struct dfio_gltf_mesh {
  char *name;
  uint32_t primitive_count;
  dfio_gltf_primitive *primitives;
  uint32_t weight_count;
  double *weights;
  uint32_t target_name_count; /* extras.targetNames */
  char **target_names;
} dfio_gltf_mesh;

typedef struct dfio_gltf_node {
  char *name;
  int32_t mesh, skin;
  int has_matrix;
  double matrix[16]; /* column-major, as glTF */
  double t[3], r[4], s[3];
  uint32_t child_count;
  int32_t *children;
  uint32_t weight_count;
  double *weights;
} dfio_gltf_node;

typedef struct dfio_gltf_skin {
  char *name;
  int32_t inverse_bind, skeleton;
  uint32_t joint_count;
  int32_t *joints;
} dfio_gltf_skin;

typedef struct dfio_gltf_sampler {
  int32_t input, output;
  int32_t interpolation; /* DFIO_INTERP_* */
} dfio_gltf_sampler;

typedef struct dfio_gltf_channel {
  int32_t sampler, node;
  int32_t path; /* DFIO_PATH_* */
} dfio_gltf_channel;

typedef struct dfio_gltf_animation {
  char *name;
  uint32_t sampler_count, channel_count;
  dfio_gltf_sampler *samplers;
  dfio_gltf_channel *channels;
} dfio_gltf_animation;

typedef struct dfio_gltf_scene {
  char *name;
  uint32_t node_count;
  int32_t *nodes;
} dfio_gltf_scene;

typedef struct dfio_gltf {
  uint32_t buffer_count, view_count, accessor_count, mesh_count, node_count, skin_count, animation_count,
      scene_count, material_count, required_count, used_count;
  dfio_gltf_buffer *buffers;
  dfio_gltf_view *views;
  dfio_gltf_accessor *accessors;
  dfio_gltf_mesh *meshes;
  dfio_gltf_node *nodes;
  dfio_gltf_skin *skins;
  dfio_gltf_animation *animations;
  dfio_gltf_scene *scenes;
  int32_t default_scene; /* -1 absent */
  char **required, **used; /* extensionsRequired / extensionsUsed */
  char *generator;
} dfio_gltf;

/* Parses a .gltf (JSON, buffers embedded as data URIs or external files
 * next to it) or .glb (by the "glTF" magic, not the name). Images are not
 * decoded. External URIs (percent-decoded) resolve against `base_dir`
 * ("" is the current folder; NULL: no file is opened) and must stay inside
 * it: no absolute path, URI scheme or '..' component, and the resolved
 * file (symbolic links followed) below the resolved folder, unless
 * `flags` has DFIO_GLTF_ALLOW_OUTSIDE. */
#define DFIO_GLTF_ALLOW_OUTSIDE 1u
int dfio_gltf_parse(const void *data, size_t size, const char *base_dir, unsigned flags, dfio_gltf *out, char *err,
                    size_t err_size);

/* Serialises `doc`: binary (.glb, one BIN chunk) when `binary`, else JSON
 * with buffers embedded as base64 data URIs, into a malloc'ed *data of
 * *size bytes (the caller writes it). Materials are not written. */
int dfio_gltf_write_memory(const dfio_gltf *doc, int binary, unsigned char **data, size_t *size, char *err,
                           size_t err_size);

/* New POSITION (and NORMAL) data, in mesh space, for one primitive as
 * drawn by one node. */
typedef struct dfio_gltf_patch {
  int32_t node, mesh, primitive;
  size_t count;
  const float *positions; /* count x 3 */
  const float *normals;   /* count x 3, or NULL: NORMAL kept */
} dfio_gltf_patch;

/* Parses the document as dfio_gltf_parse does (the same confinement), then
 * for each patch points the primitive's POSITION (and NORMAL) at new
 * float accessors appended to buffer 0 (POSITION with its bounds) and
 * drops its TANGENT (stale after a deformation; viewers compute MikkTSpace
 * tangents when none are given). A mesh that an earlier patch changed for
 * another node is first copied for this node, so instances deform apart.
 * Everything else tinygltf keeps (materials, textures, samplers, UVs,
 * colours, skins, animations, cameras, extensions, extras) is written
 * back; images that are not in a bufferView are embedded as data URIs, so
 * the output does not depend on the input's folder. Binary as in
 * dfio_gltf_write_memory; asset.generator becomes `generator` (NULL: kept). */
int dfio_gltf_rewrite(const void *data, size_t size, const char *base_dir, unsigned flags, const dfio_gltf_patch *patches,
                      size_t patch_count, const char *generator, int binary, unsigned char **out, size_t *out_size,
                      char *err, size_t err_size);

void dfio_gltf_free(dfio_gltf *doc);

#ifdef __cplusplus
}
#endif
#endif
