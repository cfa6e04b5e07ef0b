/* The skinning job's state, shared by host/skin/'s files: validation,
 * packing and dispatch (skin.c), the OpenCL path (skin_cl.c) and check
 * mode (skin_check.c); and the packed influences other modules skin with
 * inside their own kernels (rig.c). Internal. */
#ifndef LIBDEFORM_SKIN_INTERNAL_H
#define LIBDEFORM_SKIN_INTERNAL_H

#include "core/internal.h"
#include "ref/skin.h"

#define MAX_FIXED_INFLUENCES 8
#define SUM_TOLERANCE 1e-4
#define CHECK_POSITION_TOL 1e-4
#define CHECK_UNIT_TOL 1e-3

enum { VARIANT_LBS, VARIANT_DQS, VARIANT_DQS_TWO_PHASE, VARIANT_COR, VARIANT_COR_TWO_PHASE, VARIANT_DM, VARIANT_DDM, VARIANT_COUNT };

/* Delta mush state (host/skin/dmush.c), direct delta mush's (ddm.c). */
typedef struct df_skin_dm df_skin_dm;
typedef struct df_skin_ddm df_skin_ddm;

/* Variants that blend quaternions in the dominant joint's hemisphere. */
#define VARIANT_IS_DQS(v) ((v) == VARIANT_DQS || (v) == VARIANT_DQS_TWO_PHASE)
#define VARIANT_IS_COR(v) ((v) == VARIANT_COR || (v) == VARIANT_COR_TWO_PHASE)

struct df_skin {
  df_context *ctx;
  df_skin_method method;
  size_t n;
  uint32_t influences, joint_count;
  int csr;             /* variable-length layout */
  size_t slot_count;   /* entries in joints/weights */
  float *pos, *nrm, *tan;
  uint16_t *joints;
  float *weights;
  uint32_t *offsets;   /* csr only: n + 1 */
  float *centers;      /* DF_SKIN_COR: n x 3, or NULL until given / computed */
  df_skin_dm *dm;      /* DF_SKIN_DM: NULL until df_skin_delta_mush */
  df_skin_ddm *ddm;    /* DF_SKIN_DDM: NULL until df_skin_direct_delta_mush */
  df_skin_info info;
  float *check_buf;      /* check mode: n * (3 + 3 + 4) floats */
  /* DQS dominant-joint pairs (built on the first DQS run on OpenCL): slot k
   * of a vertex indexes pair (its dominant joint, its joint k). */
  int pairs_state;        /* 0 not built, 1 paired, -1 too many pairs: kernel flips itself */
  uint32_t pair_count;
  uint16_t *pair_slots;   /* slot_count */
  uint16_t *pair_dominant, *pair_joint; /* pair_count each */
  /* Per-frame kernel tables (host side), sized for max(joint_count, pair_count). */
  float *table;           /* LBS: 16 floats per joint; DQS: 8 per entry; CoR: 20 or 32 per entry */
  size_t table_floats;    /* its capacity */
  float *scale_table;     /* two-phase: 16 floats per entry */
  double *frame_dq;       /* 8 per joint */
  double *frame_scale;    /* 9 per joint */
  /* OpenCL */
  cl_mem b_pos, b_nrm, b_tan, b_joints, b_weights, b_offsets, b_pair_slots, b_table, b_scale;
  size_t b_table_size, b_scale_size;
  cl_mem b_out_pos, b_out_nrm, b_out_tan, b_centers;
  cl_kernel kernels[VARIANT_COUNT][2][2]; /* [variant][normals][tangents] */
};

/* A skin's validated, normalised, packed influences, for modules that
 * skin inside their own kernels (host/skin/rig.c): the reference view of
 * the rest data, whether the CSR layout is used, and on OpenCL the device
 * buffers of the joints, weights and offsets (NULL otherwise). */
void df_skin_packed(const df_skin *s, df_ref_skin_data *ref, int *csr, cl_mem dev[3]);
/* Copies n x 3 centers (finite: else DF_ERR_NON_FINITE naming `what`) into
 * the skin, and uploads them on OpenCL. */
df_status df_skin_store_centers(df_skin *s, const float *centers, size_t stride, const char *what);
/* The reference path for `variant` into `out`: 0, or -1 out of memory. */
int df_skin_reference(const df_skin *s, int variant, const float *mats, const df_ref_skin_out *out);
/* The reference's view of the skin's rest data. */
df_ref_skin_data df_skin_ref_data(const df_skin *s);
/* "skin: <what> failed: <CL error>". */
df_status df_skin_cl_fail(df_skin *s, cl_int rc, const char *what);
/* Enqueues variant's kernel for one frame, its outputs written to out[0..2]
 * (positions, normals, tangents; out NULL: the skin's b_out_*; ev: its
 * event). */
df_status df_skin_launch(df_skin *s, int variant, const float *mats, int normals, int tangents, const cl_mem *out,
                         cl_event *ev);
/* A frame's outputs as cl/'s dfcl_out (positions, normals, tangents over
 * b_out_*), bound: written in place in o's arrays where the device shares
 * host memory, else read back by dfcl_outs_collect. */
void df_skin_outs_bind(df_skin *s, const df_skin_output *o, int normals, int tangents, size_t ps, size_t nst,
                       size_t tst, dfcl_out out[3], cl_int *rc);
/* One frame on the device: variant's kernel, outputs into o's views
 * (strides ps, nst, tst). */
df_status df_skin_run_opencl(df_skin *s, int variant, const float *mats, int normals, int tangents,
                             const df_skin_output *o, size_t ps, size_t nst, size_t tst);
/* Check mode: the reference into scratch, compared with what the kernel
 * wrote; DF_ERR_CHECK_MISMATCH names the worst vertex. */
df_status df_skin_check_against_reference(df_skin *s, int variant, const float *mats, int normals, int tangents,
                                          const df_skin_output *o, size_t ps, size_t nst, size_t tst);

/* Delta mush (dmush.c): free; one frame on the device (LBS, smoothing,
 * frames) read back like df_skin_run_opencl; the reference into out;
 * the rest deltas re-derived after new rest data. */
void df_skin_dm_free(df_skin_dm *dm);
df_status df_skin_run_dm(df_skin *s, const float *mats, int normals, int tangents, const df_skin_output *o, size_t ps,
                         size_t nst, size_t tst);
int df_skin_dm_reference(const df_skin *s, const float *mats, const df_ref_skin_out *out);
df_status df_skin_dm_rest_changed(df_skin *s);
/* Direct delta mush (ddm.c), the same four. */
void df_skin_ddm_free(df_skin_ddm *ddm);
df_status df_skin_run_ddm(df_skin *s, const float *mats, int normals, int tangents, const df_skin_output *o,
                          size_t ps, size_t nst, size_t tst);
int df_skin_ddm_reference(const df_skin *s, const float *mats, const df_ref_skin_out *out);
df_status df_skin_ddm_rest_changed(df_skin *s);

#endif
