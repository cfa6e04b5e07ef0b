/* The df_gltf instance (host/gltf.c), shared with the writer
 * (host/gltf_write.c). Internal. */
#ifndef LIBDEFORM_GLTF_INTERNAL_H
#define LIBDEFORM_GLTF_INTERNAL_H

#include "deform.h"
#include "io/gltf_io.h"

/* One decoded primitive (shared by every node drawing its mesh). */
typedef struct gltf_prim {
  size_t n, tri_count;
  float *pos, *nrm, *tan;  /* n x 3, n x 3 or NULL, n x 4 or NULL */
  uint32_t *tris;          /* tri_count x 3 */
  uint32_t influences;     /* 4 per set; 0 when unskinned */
  uint16_t *joints;        /* n x influences */
  float *weights;          /* n x influences */
  uint32_t targets;
  float **dpos, **dnrm, **dtan; /* per target: n x 3 deltas or NULL */
} gltf_prim;

typedef struct gltf_draw {
  uint32_t node, mesh, primitive;
  int32_t skin;
  gltf_prim *prim;
  df_skin *skin_obj;        /* created on the first pose */
  int skin_rest_morphed;    /* the skin's rest data is a morphed shape */
  int skin_has_centers;     /* DF_SKIN_COR's centers are in skin_obj */
  float *cor_centers;       /* prim->n x 3: computed at the first CoR pose, or given (a cache) */
  int skin_has_mush;        /* DF_SKIN_DM is set up */
  int skin_has_direct_mush; /* DF_SKIN_DDM is set up */
  int posed;
  float *mats;              /* joint_count x 12 */
  float *morph_pos, *morph_nrm, *morph_tan;
  float *out_pos, *out_nrm; /* world space */
} gltf_draw;

typedef struct gltf_node_state {
  float t[3], r[4], s[3];
  int use_matrix;
  double matrix[12];        /* row-major 3x4 */
  size_t weight_offset;     /* into df_gltf.weights */
} gltf_node_state;

typedef struct gltf_sampler {
  float *times, *values;
  size_t keys;
  uint32_t comps;
  int32_t path, interpolation;
} gltf_sampler;

typedef struct gltf_anim {
  gltf_sampler *samplers; /* decoded when a channel uses them */
  double start, end;
} gltf_anim;

/* df_gltf_read_options with the defaults filled in. */
typedef struct df_gltf_limits {
  uint32_t flags, max_json_depth;
  uint64_t max_json_bytes, max_decoded_bytes;
} df_gltf_limits;

/* The GLB container and the JSON's size and nesting, checked before
 * tinygltf parses (host/gltf_prescan.c). */
df_status df_gltf_prescan(df_context *ctx, const void *data, size_t size, const df_gltf_limits *limits);

struct df_gltf {
  df_context *ctx;
  df_gltf_limits limits;
  uint64_t decoded_bytes;  /* decoded so far, against limits.max_decoded_bytes */
  size_t backed_count;     /* the most elements any accessor's buffer data can back */
  dfio_gltf doc;
  int32_t scene;
  int32_t *parent;       /* node_count */
  uint32_t *order;       /* parents before children */
  double *global;        /* node_count x 12 */
  gltf_node_state *state;
  float *weights;        /* morph weights of every node */
  gltf_prim *prims;
  size_t prim_count, *prim_offset; /* per mesh */
  double **ibm;          /* per skin: joint_count x 12 */
  gltf_anim *anims;
  gltf_draw *draws;
  size_t draw_count;
  char **warnings;
  size_t warning_count, warning_cap;
  /* the file as read, for df_gltf_write_deformed (host/gltf/gltf_rewrite.c) */
  uint8_t *source;
  size_t source_size;
  char *base_dir; /* NULL: none */
  unsigned io_flags;
};


/* A glTF document under construction (host/gltf/gltf_builder.c): one
 * binary buffer that bufferViews append to at 4-byte boundaries. Every
 * call returns the new index (or pointer), or -1 / NULL with `oom` set;
 * df_gltfb_write checks `oom` once, serialises through the tinygltf shim
 * (.gltf or .glb by the extension) and frees the document. Zero-initialise
 * with default_scene -1. */
typedef struct df_gltfb {
  dfio_gltf d;
  uint8_t *bin;
  size_t size, cap;
  size_t view_cap, acc_cap, mesh_cap, node_cap;
  int oom;
} df_gltfb;
int32_t df_gltfb_view(df_gltfb *b, const void *data, size_t bytes, size_t stride);
int32_t df_gltfb_accessor(df_gltfb *b, int32_t view, size_t offset, int32_t ctype, int comps, int matrix,
                          size_t count);
/* count elements of comps floats (matrix: a mat4 accessor), with min/max when bounds is set. */
int32_t df_gltfb_floats(df_gltfb *b, const float *v, size_t count, int comps, int matrix, int bounds);
/* Triangle indices as UNSIGNED_SHORT when vertex_count allows, else UNSIGNED_INT. */
int32_t df_gltfb_indices(df_gltfb *b, const uint32_t *idx, size_t count, size_t vertex_count);
dfio_gltf_mesh *df_gltfb_mesh(df_gltfb *b);
dfio_gltf_node *df_gltfb_node(df_gltfb *b, const char *name);
char *df_gltfb_strdup(df_gltfb *b, const char *s);
dfio_gltf_animation *df_gltfb_animation(df_gltfb *b, const char *name, size_t channels);
df_status df_gltfb_write(df_context *ctx, df_gltfb *b, const char *path);


/* Shared by the loader's files (host/gltf/accessor.c, transform.c). */
/* A warning on the asset (kept, and listed by df_gltf_warning). */
void df_gltf_warn(df_gltf *g, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* "FLOAT", "UNSIGNED_SHORT", ... for a component type code. */
const char *df_gltf_component_name(int32_t type);
/* 1 for UNSIGNED_BYTE, _SHORT and _INT. */
int df_gltf_integer_type(int32_t type);
/* Decodes accessor `ai` into count x comps doubles (normalised integers
 * mapped to [0,1] / [-1,1], sparse substitutions applied). `want_comps`
 * (0: any) and `want_matrix` check the type; float values must be finite. */
df_status df_gltf_decode(df_gltf *g, int32_t ai, const char *who, int want_comps, int want_matrix, double **out,
                         size_t *count);
/* Float attribute of `comps` components with exactly `n` elements. */
df_status df_gltf_decode_floats(df_gltf *g, int32_t ai, const char *who, int comps, size_t n, float **out);
/* The doubles as a malloc'ed float array (NULL out of memory). */
float *df_gltf_to_floats(const double *v, size_t n);
/* Row-major 3x4 of a column-major 4x4 glTF matrix. */
void df_gltf_from_column_major(const double cm[16], double m[12]);
/* M = T R S, row-major 3x4, from t, unit-normalised r (x y z w), s. */
void df_gltf_trs_matrix(const float t[3], const float q[4], const float s[3], double m[12]);
/* c = a * b for 3x4 affine matrices (implicit last row 0 0 0 1). */
void df_gltf_affine_mul(const double a[12], const double b[12], double c[12]);
/* Node i's local matrix (its matrix, or its TRS). */
void df_gltf_local_matrix(const df_gltf *g, uint32_t i, double m[12]);
/* The inverse of a 3x4 affine matrix; -1 when singular. */
int df_gltf_affine_inverse(const double m[12], double out[12]);
/* Translation, rotation (x, y, z, w) and scale of a 3x4 affine matrix by
 * its polar decomposition (a shear is lost, a mirror stays in the scale). */
void df_gltf_matrix_trs(const double m[12], float t[3], float q[4], float s[3]);
/* Globals of every node, parents before children (g->order). */
void df_gltf_update_globals(df_gltf *g);

#endif
