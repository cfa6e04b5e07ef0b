/* The bake wing's shared state (host/bake/): the parsed manifest, its
 * chunk plan, and the asset the last chunk loaded. Not installed. */
#ifndef LIBDEFORM_BAKE_INTERNAL_H
#define LIBDEFORM_BAKE_INTERNAL_H

#include "core/internal.h"

#include <stdint.h>

#define BAKE_MAX_NAME 64
#define BAKE_MAX_SEQUENCE_BYTES ((size_t)1 << 30) /* a pose / weight file */
#define BAKE_MAX_PARAMS 4096                      /* betas, identity weights */

typedef enum bake_kind { BAKE_GLTF = 0, BAKE_BODY, BAKE_FACE } bake_kind;
typedef enum bake_format { BAKE_OBJ = 0, BAKE_PLY, BAKE_OFF, BAKE_STL, BAKE_GLB, BAKE_GLTF_TEXT } bake_format;

typedef struct bake_job {
  char name[BAKE_MAX_NAME + 1];
  unsigned line;              /* of the job in the manifest */
  bake_kind kind;
  char *asset;                /* resolved; NULL: the synthetic body */
  char *animation;            /* glTF: a name or index, NULL: the file's pose */
  double fps;
  char *sequence;             /* body poses / face weights file, resolved */
  float *params;              /* betas / identity weights */
  size_t param_count;
  uint64_t first, last;       /* frames, inclusive */
  uint32_t chunk_frames;
  df_skin_method method;
  bake_format format;
  char *out_dir;              /* resolved folder of the outputs */
  char *out_prefix, *out_suffix; /* file name around {frame} */
  int digits;                 /* {frame:0N}: N, else 0 */
  char *ledger;               /* out_dir/NAME.done */
} bake_job;

/* The loaded asset of one job (kept for its next chunk). */
typedef struct bake_asset {
  size_t job;                 /* SIZE_MAX: none */
  df_gltf *gltf;
  uint32_t animation;         /* UINT32_MAX: none */
  df_body *body;
  df_face *face;
  uint32_t *triangles;        /* face: the rig's triangles */
  size_t vertex_count, triangle_count;
  float *rows;                /* the sequence: row_count x row_width */
  size_t row_count, row_width;
  float *params;              /* betas / identity padded to the model's count */
  float *posed;               /* body / face: one frame's positions, reused frame to frame */
} bake_asset;

struct df_bake {
  df_context *ctx;
  uint32_t flags;
  bake_job *jobs;
  size_t job_count;
  size_t *chunk_start;        /* job_count + 1: the first chunk of each job */
  uint64_t frame_count;
  bake_asset asset;
};

/* manifest.c */
df_status bake_parse_manifest(df_bake *b, const char *path);
void bake_job_free(bake_job *job);
/* The output path of `frame`, in out (cap bytes). */
int bake_frame_path(const bake_job *job, uint64_t frame, char *out, size_t cap);
/* A regular file of at most `limit` bytes, whole (NUL-terminated). */
df_status bake_read_bounded(df_context *ctx, const char *path, size_t limit, char **data, size_t *size);

/* asset.c: loads job's asset and sequence into b->asset (once per job) and
 * checks what needs them; bake_frame writes one frame's output. */
df_status bake_load(df_bake *b, size_t job);
void bake_asset_free(bake_asset *a);
df_status bake_frame(df_bake *b, size_t job, uint64_t frame, const char *path);

#endif
