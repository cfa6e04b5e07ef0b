/* libdeform — mesh deformation on OpenCL with a reference CPU path.
 *
 * The one public header. Conventions (docs/architecture.md):
 *  - column vectors, x' = M x;
 *  - an affine transform is 12 floats, a 3x4 matrix in row-major order:
 *      m[0] m[1] m[2]  m[3]      x' = m[0]x + m[1]y + m[2]z + m[3]
 *      m[4] m[5] m[6]  m[7]      y' = ...
 *      m[8] m[9] m[10] m[11]     (the implicit last row is 0 0 0 1);
 *  - quaternions are (x, y, z, w), w last, as in glTF; a dual quaternion is
 *    (real xyzw, dual xyzw), 8 floats;
 *  - strides are in bytes; a stride of 0 means tightly packed;
 *  - every buffer is described by a view with its size in bytes, so the
 *    library can check `size >= stride*(count-1) + element_size`;
 *  - the caller owns its buffers; create copies what it keeps.
 *
 * One grammar for every object (docs/api.md):
 *  - df_X_create(ctx, &desc, &obj) validates the df_X_desc, precomputes and
 *    (on OpenCL) uploads; zero fields of a descriptor's options mean the
 *    library's defaults, named DF_X_DEFAULT_* below;
 *  - df_X_run(obj, &in, &out) is the per-frame verb: a df_X_input and a
 *    df_X_output of views (size and stride checked; strided views work);
 *  - df_X_get_info(obj, &info) reports sizes and the last run's timings;
 *  - df_X_destroy(obj) frees it and is NULL-safe;
 *  - fits and one-shot computations keep a verb that says so
 *    (df_rbf_fit, df_pca_fit, df_face_fit, df_mls_fit, df_pca_project,
 *    df_detail_transfer), with the same descriptor style.
 * Every function returns a df_status; when it is not DF_OK, df_last_error()
 * says which check failed and names the field and index. The exceptions:
 * the destroy and free functions (void, NULL-safe) and the string getters
 * df_status_string, df_last_error, df_context_device_name,
 * df_gltf_warning, df_gltf_target_name and df_arkit_name (tests/layering.sh
 * holds this list).
 */
#ifndef LIBDEFORM_DEFORM_H
#define LIBDEFORM_DEFORM_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define DF_VERSION_MAJOR 1
#define DF_VERSION_MINOR 0
#define DF_VERSION_PATCH 0

/* ------------------------------------------------------------------ status */

typedef enum df_status {
  DF_OK = 0,
  DF_ERR_INVALID_ARGUMENT,   /* NULL where not allowed, unknown enum value, bad count */
  DF_ERR_OUT_OF_MEMORY,      /* host allocation failed */
  DF_ERR_SIZE_OVERFLOW,      /* a count x stride product does not fit in size_t / the device */
  DF_ERR_STRIDE_TOO_SMALL,   /* a stride is smaller than its element */
  DF_ERR_BUFFER_TOO_SMALL,   /* a view's size is below stride*(count-1) + element */
  DF_ERR_NON_FINITE,         /* NaN or Inf in an input */
  DF_ERR_JOINT_INDEX,        /* a joint index >= joint count */
  DF_ERR_NEGATIVE_WEIGHT,    /* a skinning weight < 0 */
  DF_ERR_ZERO_WEIGHTS,       /* every weight of a vertex is 0 */
  DF_ERR_DUPLICATE_JOINT,    /* one joint named twice with non-zero weight in one vertex */
  DF_ERR_UNSUPPORTED,        /* valid input this version does not handle */
  DF_ERR_NO_DEVICE,          /* OpenCL requested but no device / DF_DEVICE matched none */
  DF_ERR_OPENCL,             /* an OpenCL call failed (message has the call and the CL error) */
  DF_ERR_KERNEL_BUILD,       /* a kernel failed to compile (message has options + build log) */
  DF_ERR_CHECK_MISMATCH,     /* check mode: OpenCL and reference differ beyond tolerance */
  DF_ERR_IO,                 /* a file could not be read or written */
  DF_ERR_NOT_CONVERGED,      /* an iterative solve hit its iteration cap above tolerance */
  DF_ERR_LIMIT,              /* an input exceeds a documented limit (size, depth); an option raises it */
  DF_STATUS_COUNT_
} df_status;

/* Name of a status ("DF_ERR_JOINT_INDEX"). Never NULL. */
const char *df_status_string(df_status status);

typedef struct df_context df_context;

/* The message of the last failed call on `ctx` (or, with ctx NULL, of the
 * last failed df_context_create on this thread). "" when there is none. */
const char *df_last_error(const df_context *ctx);

/* ----------------------------------------------------------------- context */

typedef enum df_backend {
  DF_BACKEND_AUTO = 0,   /* OpenCL when a device exists, else the reference path (one-line notice) */
  DF_BACKEND_OPENCL,     /* OpenCL; no device is an error (DF_ERR_NO_DEVICE) */
  DF_BACKEND_REFERENCE   /* the plain-C double-precision reference path */
} df_backend;

enum {
  DF_CONTEXT_CHECK = 1u << 0, /* skinning, blendshapes, MLS, RBF and rig runs also run the reference and
                                  compare (also DF_CHECK=1); solvers are not re-run (docs/reliability.md) */
  DF_CONTEXT_QUIET = 1u << 1  /* no notices on stderr */
};

/* Zero means default for every field. */
typedef struct df_context_options {
  df_backend backend;  /* overridden by DF_BACKEND=auto|opencl|reference when set */
  const char *device;  /* "P:D" or a name substring; NULL: DF_DEVICE, else first GPU, else first CPU */
  uint32_t flags;      /* DF_CONTEXT_* */
} df_context_options;

/* Creates a context. `options` may be NULL (all defaults). On failure *out is
 * NULL and df_last_error(NULL) has the message. */
df_status df_context_create(const df_context_options *options, df_context **out);
void df_context_destroy(df_context *ctx);

typedef struct df_context_info {
  df_backend backend;      /* the backend in use, never AUTO */
  const char *device_name; /* "platform / device", or "reference (CPU, double)"; valid while ctx is */
  uint32_t flags;          /* the DF_CONTEXT_* in effect (CHECK is dropped on the reference backend) */
} df_context_info;
df_status df_context_get_info(const df_context *ctx, df_context_info *info);
/* The device's name alone (a string getter: never NULL for a context). */
const char *df_context_device_name(const df_context *ctx);

/* OpenCL devices, as `deform devices` lists them: every device of every
 * platform, in platform then device order. df_device_list writes at most
 * `max` entries (out may be NULL with max 0) and sets *count to the total
 * (0 without any OpenCL platform: the reference backend is what remains).
 * `chosen` marks the device a context would pick for the spec `device`
 * (the df_context_options.device syntax; NULL: DF_DEVICE, else the first
 * GPU, else the first CPU); a spec that matches none is
 * DF_ERR_NO_DEVICE (message: df_last_error(NULL)), with the list still
 * written. */
typedef struct df_device_info {
  uint32_t platform, device;    /* the "P:D" indices */
  char platform_name[128], name[128], version[128];
  int gpu, cpu;                 /* the device type (neither: an accelerator) */
  uint32_t compute_units;
  uint64_t global_mem_bytes;
  int fp64;                     /* cl_khr_fp64 */
  int chosen;
} df_device_info;
df_status df_device_list(const char *device, df_device_info *out, uint32_t max, uint32_t *count);

/* ------------------------------------------------------------------- views */

/* A read-only strided array: `size` bytes at `data`, elements `stride`
 * bytes apart (0: tightly packed). */
typedef struct df_view {
  const void *data;
  size_t size;
  size_t stride;
} df_view;

/* A writable strided array. */
typedef struct df_view_mut {
  void *data;
  size_t size;
  size_t stride;
} df_view_mut;

/* Packed views of `count` elements of *ptr's type (e.g. 3 n floats):
 * DF_VIEW(positions, 3 * n). An optional attribute is absent when the
 * view's data is NULL, whatever its size. */
#define DF_VIEW(ptr, count) ((df_view){(ptr), (size_t)(count) * sizeof *(ptr), 0})
#define DF_VIEW_MUT(ptr, count) ((df_view_mut){(ptr), (size_t)(count) * sizeof *(ptr), 0})

/* --------------------------------------------------------------- skinning */

typedef enum df_skin_method {
  DF_SKIN_LBS = 0, /* linear blend skinning: x' = (sum_j w_j T_j) x */
  DF_SKIN_DQS,     /* dual quaternion skinning (Kavan et al. 2008), two-phase for scale/shear */
  DF_SKIN_COR,     /* optimised centers of rotation (Le & Hodgins 2016): needs per-vertex centers
                      (desc.centers or df_skin_cor_centers) */
  DF_SKIN_DM,      /* delta mush (Mancewicz et al. 2014): needs df_skin_delta_mush first */
  DF_SKIN_DDM      /* direct delta mush (Le & Lewis 2019): needs df_skin_direct_delta_mush first */
} df_skin_method;

/* Describes a skinned mesh. Copied and validated by df_skin_create.
 *
 * positions: vertex_count x 3 floats (rest pose).            required
 * normals:   vertex_count x 3 floats.                        optional (data NULL)
 * tangents:  vertex_count x 4 floats, xyz + handedness w.   optional (data NULL)
 * joints:    vertex_count x influences uint16 joint indices. required
 * weights:   vertex_count x influences floats.               required
 *
 * Weight rules: each weight >= 0 (else DF_ERR_NEGATIVE_WEIGHT), finite
 * (DF_ERR_NON_FINITE), at least one > 0 per vertex (DF_ERR_ZERO_WEIGHTS),
 * a joint may appear twice in a vertex only with weight 0 there
 * (DF_ERR_DUPLICATE_JOINT), every joint index < joint_count, whatever its
 * weight (DF_ERR_JOINT_INDEX). Weights are normalised to sum 1; vertices
 * whose sum was off by more than 1e-4 are counted in df_skin_info.
 * influences 1..8 use a fixed layout specialised at compile time; more use
 * a variable-length (CSR) layout with zero weights dropped. */
typedef struct df_skin_desc {
  size_t vertex_count;
  uint32_t influences;  /* per vertex, >= 1 */
  uint32_t joint_count; /* 1..65536 */
  df_view positions;
  df_view normals;
  df_view tangents;
  df_view joints;
  df_view weights;
  df_skin_method method;
  df_view centers;      /* optional: vertex_count x 3 floats, the centers of rotation DF_SKIN_COR
                           uses (cached from df_skin_cor_centers); finite */
} df_skin_desc;

typedef struct df_skin df_skin;

df_status df_skin_create(df_context *ctx, const df_skin_desc *desc, df_skin **out);
void df_skin_destroy(df_skin *skin);

/* Outputs of one run. positions is required; normals / tangents are written
 * when their view's data is non-NULL (asking for an attribute the rest mesh
 * lacks is DF_ERR_INVALID_ARGUMENT). Elements as in df_skin_desc. */
typedef struct df_skin_output {
  df_view_mut positions;
  df_view_mut normals;
  df_view_mut tangents;
} df_skin_output;

/* Skins one frame. in->joint_matrices holds joint_count 3x4 row-major affine
 * transforms (joint_count*12 floats), each mapping rest space to posed
 * space. Normals go through the blended matrix's inverse transpose (LBS) or
 * the blended rotation (DQS) and are renormalised; a degenerate blended
 * matrix gives a zero normal, never NaN. With DQS, when any joint has scale
 * or shear (|A^T A - I| > 1e-5) the run uses the two-phase method: blend
 * the scale/shear parts linearly, then DQS of the rigid parts.
 * Non-finite matrices fail with DF_ERR_NON_FINITE and write nothing.
 * In check mode the reference runs too; the run fails with
 * DF_ERR_CHECK_MISMATCH when a position differs by more than
 * 1e-4 * max(1, largest |coordinate| of the reference output), or a unit
 * normal / tangent by more than 1e-3; the message names the worst vertex.
 * LBS normals of vertices whose blended 3x3 is numerically singular
 * (|det A| < 1e-5 |A|_F^3) are not compared: float cannot resolve the sign
 * of det A there, and with it which way the normal points. */
typedef struct df_skin_input {
  df_view joint_matrices; /* joint_count x 12 floats */
} df_skin_input;
df_status df_skin_run(df_skin *skin, const df_skin_input *in, const df_skin_output *out);

/* Changes the method for later runs (no re-upload). DF_SKIN_COR needs the
 * skin to have centers, DF_SKIN_DM df_skin_delta_mush's set-up
 * (DF_ERR_INVALID_ARGUMENT otherwise). */
df_status df_skin_set_method(df_skin *skin, df_skin_method method);

/* Optimised centers of rotation (Le & Hodgins 2016, docs/algorithms.md).
 * Vertex i's center is the similarity-weighted mean of the surface,
 *   p_i = sum_t s(w_i, w_t) a_t c_t / sum_t s(w_i, w_t) a_t,
 *   s(w_p, w_v) = sum_{j<k} w_pj w_pk w_vj w_vk exp(-(w_pj w_vk - w_pk w_vj)^2 / sigma^2),
 * over the triangles t (area a_t, centroid c_t, w_t the mean of its corners'
 * weights) after splitting each triangle at its edge midpoints until no
 * edge's corner weights differ by more than epsilon (L2). A term needs
 * both joints j, k in both weight vectors, so each vertex only visits the
 * triangles that share one of its joint pairs (the exact pruning), and
 * vertices with identical influences are computed once. A vertex whose
 * weights no triangle shares a pair with (one influence, or an isolated
 * vertex) gets its own rest position: CoR is LBS there.
 *
 * DF_SKIN_COR then skins x' = R S (x - p) + sum_j w_j M_j p: R the
 * rotation of the normalised blend of the joints' quaternions (in the
 * dominant joint's hemisphere, as DQS), S the blended scale/shear when a
 * joint has some (two-phase, as DQS; identity otherwise), normals by R
 * (with S's inverse transpose first). One influence gives LBS exactly.
 *
 * df_skin_cor_centers computes them for `skin`'s rest positions and
 * influences on the context's backend (one device kernel over the distinct
 * weight vectors; check mode compares the reference), keeps them in the
 * skin, and copies them to `centers` (vertex_count x 3) when non-NULL.
 * The skin's method is not changed. Triangles: triangle_count x 3 uint32
 * vertex indices < vertex_count (DF_ERR_INVALID_ARGUMENT naming one);
 * degenerate ones weigh nothing. More than DF_COR_MAX_SUBTRIANGLES after
 * splitting, or more than 2^26 (sub-triangle, joint pair) entries, is
 * DF_ERR_LIMIT (raise epsilon); nothing is allocated for them first. */
/* Delta mush (Mancewicz, Derksen, Rijpkema & Wilson 2014, docs/algorithms.md).
 * Each frame: LBS, then `iterations` smoothing steps
 *   x_i <- (1 - step) x_i + step sum_j w_ij x_j
 * over the mesh's edges (w_ij uniform 1 / valence, or cotangent weights
 * (cot a + cot b) / 2 of the rest mesh clamped at 0, normalised per
 * vertex), then each vertex's rest delta added back in a frame of the
 * smoothed surface: x_i = s_i + F_i^T d_i, d_i = F0_i (p_i - s0_i) from the
 * smoothed rest mesh s0. F's rows: the tangent towards a neighbour (the
 * one whose edge projects longest off the normal on s0, fixed at set-up),
 * the bitangent, the area-weighted normal. The
 * smoothing runs as sparse products on the device (kernels/sparse.cl),
 * the frames in kernels/delta_mush.cl. Normals and tangents: their rest
 * frame coordinates carried the same way. At the rest pose the output is
 * the rest mesh up to rounding; away from it a vertex may move from its
 * LBS position by up to about the longest delta (tests/test_dmush.c holds
 * every sample asset to 1.5x that).
 *
 * Vertices at bit-identical positions (glTF splits them at UV seams and
 * hard edges) are one vertex for the smoothing and the frames. A frame
 * that float could not resolve (DF_REF_DM_CONDITION in ref/dmush.h: a
 * ring that smoothing shrinks to a point, as a lone triangle, or whose
 * faces cancel) is replaced by the rotation of the vertex's blended joint
 * quaternions, so such islands still turn with their bones; the report
 * counts them.
 *
 * df_skin_delta_mush sets it up for `skin` (its rest data, which
 * df_skin_set_rest later re-derives the deltas and frames from; the
 * smoothing weights stay those of the set-up); the method is not changed.
 * Triangles as df_cor_desc's. */
#define DF_DM_DEFAULT_ITERATIONS 10u
#define DF_DM_DEFAULT_STEP 0.5
#define DF_DM_MAX_ITERATIONS 1000u
typedef enum df_smoothing_weights { DF_SMOOTH_UNIFORM = 0, DF_SMOOTH_COTAN } df_smoothing_weights;
typedef struct df_dm_desc {
  size_t triangle_count;
  df_view triangles;            /* triangle_count x 3 uint32 */
  uint32_t iterations;          /* 1..DF_DM_MAX_ITERATIONS; 0 means DF_DM_DEFAULT_ITERATIONS */
  double step;                  /* in (0, 1]; 0 means DF_DM_DEFAULT_STEP */
  df_smoothing_weights weights;
} df_dm_desc;
typedef struct df_dm_report {
  size_t degenerate_frames;     /* vertices turned by their joints' rotation instead of a surface frame */
  size_t clamped_rows;          /* cotan: vertices with no positive weight, smoothed uniformly */
  double max_delta;             /* the longest rest delta */
  double ms;
} df_dm_report;
df_status df_skin_delta_mush(df_skin *skin, const df_dm_desc *desc, df_dm_report *report);

/* Direct delta mush (Le & Lewis 2019, variant 0 and its alpha / kappa
 * blend; docs/algorithms.md). Delta mush's smoothing moved into a
 * precompute: per vertex i and joint j a symmetric 4x4
 *   Psi_ij = sum_k B_ki w_kj (p_k, 1)(p_k, 1)^T,
 *   B^T = ((1 + lambda) I - lambda P)^-iterations
 * (P: delta mush's row-normalised smoothing weights on the welded mesh;
 * implicit smoothing, each step solved to 1e-12 by its contracting fixed
 * point), blended as Omega_ij = (1 - alpha) Psi_ij + alpha w'_ij P_i with
 * w' the weights smoothed likewise with kappa and P_i = (p_i, 1)(p_i, 1)^T,
 * p_i the sum over j of Psi_ij's translation column. Each vertex keeps its
 * `influences` joints of largest smoothed weight (Omega_33; the report has
 * the largest mass dropped). Per frame, one kernel: Q_i = sum_j M_j
 * Omega_ij, R_i the closest rotation of its cross-covariance block
 * (rotation.clh's SVD, shared with ARAP), t_i = q_i - R_i p_i, x_i = R_i
 * x_i + t_i; normals and tangents by R_i. The precompute runs on the host
 * in double, joints on the host's worker threads (its cost: joints x
 * iterations x sweeps x edges x 11; the result does not depend on the
 * thread count). At the
 * rest pose every Q_i fits the identity: the rest mesh. */
#define DF_DDM_DEFAULT_ITERATIONS 10u
#define DF_DDM_DEFAULT_LAMBDA 0.5
#define DF_DDM_DEFAULT_INFLUENCES 8u
typedef struct df_ddm_desc {
  size_t triangle_count;
  df_view triangles;            /* triangle_count x 3 uint32 */
  uint32_t iterations;          /* 1..DF_DM_MAX_ITERATIONS; 0 means DF_DDM_DEFAULT_ITERATIONS */
  double lambda;                /* > 0; 0 means DF_DDM_DEFAULT_LAMBDA */
  double kappa;                 /* the weights' smoothing, > 0; 0 means lambda / 2 (only alpha > 0 reads it) */
  double alpha;                 /* in [0, 1): 0 is variant 0 (at 1 each Omega is rank one: nothing to fit) */
  uint32_t influences;          /* joints kept per vertex, 1..16; 0 means DF_DDM_DEFAULT_INFLUENCES */
  df_smoothing_weights weights;
} df_ddm_desc;
typedef struct df_ddm_report {
  double max_dropped;           /* the largest smoothed-weight mass one vertex lost to `influences` */
  int sweeps;                   /* the most fixed-point sweeps one smoothing step took */
  double ms;
} df_ddm_report;
df_status df_skin_direct_delta_mush(df_skin *skin, const df_ddm_desc *desc, df_ddm_report *report);

#define DF_COR_DEFAULT_SIGMA 0.1
#define DF_COR_DEFAULT_EPSILON 0.1
#define DF_COR_MAX_SUBTRIANGLES (1u << 23)
#define DF_COR_MAX_DEPTH 10
typedef struct df_cor_desc {
  size_t triangle_count;
  df_view triangles; /* triangle_count x 3 uint32 */
  double sigma;      /* > 0; 0 means DF_COR_DEFAULT_SIGMA */
  double epsilon;    /* > 0; 0 means DF_COR_DEFAULT_EPSILON; >= 2 never splits (weights differ by at most sqrt 2) */
} df_cor_desc;
typedef struct df_cor_report {
  size_t subdivided_triangles;  /* after splitting */
  size_t distinct_weights;      /* weight vectors computed (vertices with identical influences share one) */
  size_t pair_entries;          /* (triangle, joint pair) entries the kernel reads from */
  double evaluations;           /* similarity terms evaluated */
  size_t fallback_vertices;     /* centers that are the vertex itself (no shared pair) */
  double max_check_error;       /* check mode: the largest center distance to the reference */
  double kernel_ms, ms;         /* the kernel (OpenCL), the whole call */
} df_cor_report;
df_status df_skin_cor_centers(df_skin *skin, const df_cor_desc *desc, float *centers, df_cor_report *report);
/* Cached centers for a skin made without them (vertex_count x 3 floats,
 * finite), replacing any it has. */
df_status df_skin_set_centers(df_skin *skin, df_view centers);

/* New rest attributes for later runs (e.g. after morph targets moved the
 * rest shape): the same vertex count and the same attributes as at create
 * (normals / tangents exactly when the skin has them), checked like
 * create (views, finite values). Copies and re-uploads them; the
 * influences stay. */
typedef struct df_skin_rest {
  df_view positions, normals, tangents;
} df_skin_rest;

df_status df_skin_set_rest(df_skin *skin, const df_skin_rest *rest);

typedef struct df_skin_info {
  size_t vertex_count;
  uint32_t influences;
  uint32_t joint_count;
  int variable_length;              /* 1 when the CSR layout is used (influences > 8) */
  size_t renormalized_vertices;     /* weight sums off 1 by > 1e-4 */
  size_t first_renormalized_vertex; /* valid when renormalized_vertices > 0 */
  int last_run_two_phase;           /* DQS: the last run used the scale/shear path */
  uint32_t dqs_pairs;               /* OpenCL DQS: distinct (dominant joint, joint) pairs whose
                                       hemisphere the host fixes per frame; 0 before the first
                                       DQS run or when over 65536 (the kernel then checks each
                                       influence itself) */
  double last_kernel_ms;            /* OpenCL: kernel time from profiling events */
  double last_run_ms;               /* wall time of the last run, transfers included */
  double last_check_error;          /* check mode: max position error of the last run */
  size_t last_check_worst_vertex;
} df_skin_info;

df_status df_skin_get_info(const df_skin *skin, df_skin_info *info);

/* ------------------------------------------------ multi-linear skinning */

/* Skinning models linear in per-vertex parameters, v' = X t with X the
 * joints' 3x4 matrices M_j side by side (docs/algorithms.md):
 *   animation space (Merry et al. 2006): 4 numbers p_k per influence,
 *     v' = sum_k M_j(k) p_k, with sum_k p_k[3] = 1 (affine invariance);
 *     LBS is p_k = w_k (x, y, z, 1);
 *   multi-weight enveloping (Wang & Phillips 2002): 12 weights per
 *     influence, one per entry of M (row-major 3x4),
 *     v'_r = sum_k sum_c w_k,rc M_j(k)[r][c] xhat_c, xhat = (rest, 1);
 *     LBS is every w_k,rc = w_k.
 * Fixed layout: `influences` slots per vertex (1..8). */
typedef enum df_mls_model { DF_MLS_ANIMATION_SPACE = 0, DF_MLS_MWE } df_mls_model;

typedef struct df_mls_desc {
  df_mls_model model;
  size_t vertex_count;
  uint32_t influences, joint_count;
  const uint16_t *joints;        /* vertex_count x influences */
  const float *params;           /* vertex_count x influences x (4 | 12) */
  const float *rest_positions;   /* vertex_count x 3 (MWE; ignored by animation space) */
} df_mls_desc;

typedef struct df_mls df_mls;

df_status df_mls_create(df_context *ctx, const df_mls_desc *desc, df_mls **out);
typedef struct df_mls_input {
  df_view joint_matrices; /* joint_count x 12 floats, 3x4 row-major */
} df_mls_input;
typedef struct df_mls_output {
  df_view_mut positions;  /* vertex_count x 3 floats */
} df_mls_output;
/* Check mode compares with the reference (1e-4 relative). */
df_status df_mls_run(df_mls *mls, const df_mls_input *in, const df_mls_output *out);
typedef struct df_mls_info {
  df_mls_model model;
  size_t vertex_count;
  uint32_t influences, joint_count;
  double last_kernel_ms; /* OpenCL: the last run's kernel time */
} df_mls_info;
df_status df_mls_get_info(const df_mls *mls, df_mls_info *info);
void df_mls_destroy(df_mls *mls);

/* The parameters that reproduce LBS with these (normalised) weights. */
df_status df_mls_from_lbs(df_mls_model model, size_t vertex_count, uint32_t influences, const float *rest_positions,
                          const float *weights, float *params);

/* Fits the parameters to example poses: per vertex (and per row for MWE),
 *   min_t sum_e |X_e t - y_e|^2 + regularization |t - t_0|^2,
 * t_0 the LBS parameters of prior_weights (equal weights when NULL), with
 * animation space's constraint sum_k p_k[3] = 1 kept exactly (a KKT
 * system), solved in double by LAPACK (dsysv). Fewer equations than
 * unknowns with regularization 0, or a singular system:
 * DF_ERR_INVALID_ARGUMENT naming the vertex. */
typedef struct df_mls_fit_desc {
  df_mls_model model;
  size_t vertex_count;
  uint32_t influences, joint_count;
  const uint16_t *joints;          /* vertex_count x influences */
  const float *rest_positions;     /* vertex_count x 3 */
  const float *prior_weights;      /* vertex_count x influences, or NULL */
  size_t example_count;
  const float *example_matrices;   /* example_count x joint_count x 12 */
  const float *example_positions;  /* example_count x vertex_count x 3 */
  double regularization;           /* >= 0 */
} df_mls_fit_desc;

typedef struct df_mls_fit_report {
  double rms;                      /* root mean square distance to the examples */
  double ms;
} df_mls_fit_report;

df_status df_mls_fit(df_context *ctx, const df_mls_fit_desc *desc, float *params, df_mls_fit_report *report);

/* ------------------------------------------------------------------ meshes */

/* A polygon mesh. Face f has the vertices
 * face_indices[face_offsets[f] .. face_offsets[f+1]). The arrays are
 * malloc'ed; df_mesh_free frees them. `ctx` may be NULL in every mesh
 * function; messages then go to df_last_error(NULL). Every function taking
 * a mesh refuses more than 2^30 - 1 vertices (DF_ERR_SIZE_OVERFLOW: the
 * kernels index with 32 bits). */
typedef struct df_mesh {
  size_t vertex_count;
  size_t face_count;
  float *positions;       /* vertex_count x 3 */
  float *normals;         /* vertex_count x 3, or NULL when the file has none */
  uint32_t *face_offsets; /* face_count + 1 */
  uint32_t *face_indices; /* face_offsets[face_count] entries */
} df_mesh;

enum {
  DF_MESH_TRIANGULATE = 1u << 0, /* read: split polygons into triangle fans */
  DF_MESH_WELD = 1u << 1,        /* read: merge vertices with bit-identical positions */
  DF_MESH_BINARY = 1u << 2       /* write: binary PLY / STL (ASCII otherwise) */
};

typedef struct df_mesh_read_stats {
  size_t welded_vertices;    /* merged away by DF_MESH_WELD */
  size_t triangulated_faces; /* polygons split by DF_MESH_TRIANGULATE */
} df_mesh_read_stats;

/* Reads an OBJ, OFF, PLY or STL file (ASCII or binary; the format from the
 * extension) with OpenMesh's readers: positions, vertex normals when the
 * file has them, and every face as stored (non-manifold ones included; see
 * df_mesh_topology). The file is checked before and after OpenMesh parses
 * it: DF_ERR_IO for a missing or unreadable file, an unknown extension, or
 * a malformed file (the message gives the line or byte offset where it
 * could tell), DF_ERR_NON_FINITE for a NaN/Inf coordinate,
 * DF_ERR_INVALID_ARGUMENT for a face index out of range or a file without
 * vertices. `stats` may be NULL. */
df_status df_mesh_read(df_context *ctx, const char *path, uint32_t flags, df_mesh *out, df_mesh_read_stats *stats);

/* Writes OBJ, OFF, PLY or STL (by extension; DF_MESH_BINARY for binary PLY /
 * STL; floats as %.9g in text, which round-trips them), to a temporary file
 * in the same folder that is put in place whole: a failure never leaves a
 * partial file. Any face list is written, manifold or not; STL holds
 * triangles only, PLY faces of at most 255 corners (DF_ERR_LIMIT). */
df_status df_mesh_write(df_context *ctx, const char *path, const df_mesh *mesh, uint32_t flags);

/* Splits every polygon of `mesh` into a fan of triangles, in place;
 * *split (may be NULL) receives the number of polygons that were split. */
df_status df_mesh_triangulate(df_context *ctx, df_mesh *mesh, size_t *split);

/* Merges vertices with bit-identical positions, in place (the lowest index
 * of each group survives with its normal; order is kept); *removed (may be
 * NULL) receives the number of vertices merged away. */
df_status df_mesh_weld(df_context *ctx, df_mesh *mesh, size_t *removed);

/* Vertex normals from the faces, in place: each vertex gets the normalised
 * sum of its faces' area-weighted normals (polygons as fans from their
 * first corner); a vertex on no face, or whose faces cancel, gets (0, 0, 0).
 * mesh->normals is allocated when NULL. */
df_status df_mesh_compute_normals(df_context *ctx, df_mesh *mesh);

/* Frees the arrays (allocated with malloc, by the library or the caller). */
void df_mesh_free(df_mesh *mesh);

/* Topology for the solvers: one-rings (CSR, neighbours ascending), unique
 * edges (a < b), boundary vertices, and a report of what would trouble a
 * solver. Works on any face list, manifold or not. */
typedef struct df_topology {
  size_t vertex_count, edge_count;
  uint32_t *ring_offsets; /* vertex_count + 1 */
  uint32_t *ring;         /* ring_offsets[vertex_count] neighbour indices */
  uint32_t *edges;        /* edge_count x 2 */
  uint8_t *boundary;      /* vertex_count: 1 when on a boundary edge */
  size_t boundary_edges;
  size_t nonmanifold_edges, first_nonmanifold_edge;       /* edges in > 2 faces; index into edges */
  size_t nonmanifold_vertices, first_nonmanifold_vertex;  /* faces around it are not one fan */
  size_t isolated_vertices, first_isolated_vertex;        /* in no face */
  size_t degenerate_faces, first_degenerate_face;         /* < 3 distinct vertices or zero area */
} df_topology;

df_status df_mesh_topology(df_context *ctx, const df_mesh *mesh, df_topology *out);
void df_topology_free(df_topology *topology);

/* --------------------------------------------------- differential operators */

/* A sparse matrix in compressed sparse rows, double precision; columns
 * ascending within each row. Free with df_csr_free. */
typedef struct df_csr {
  size_t rows, cols;
  uint32_t *row_offsets; /* rows + 1 */
  uint32_t *col_indices; /* row_offsets[rows] */
  double *values;        /* row_offsets[rows] */
} df_csr;

void df_csr_free(df_csr *m);

typedef enum df_laplacian_kind {
  DF_LAPLACIAN_UNIFORM = 0, /* w_ij = 1 per edge (graph Laplacian; the "umbrella" operator is D^-1 L) */
  DF_LAPLACIAN_COTAN        /* w_ij = (cot a_ij + cot b_ij) / 2 (Pinkall & Polthier 1993) */
} df_laplacian_kind;

typedef struct df_laplacian_stats {
  size_t clamped_cotangents;   /* cotangents clamped to [-DF_COT_MAX, DF_COT_MAX] */
  size_t degenerate_triangles; /* zero-area triangles (their cotangents are clamped) */
} df_laplacian_stats;

/* Cotangents are clamped to this magnitude (about cot 0.001 rad): a sliver
 * or zero-area triangle gives a large but finite weight, never Inf/NaN. */
#define DF_COT_MAX 1000.0

/* The Laplacian of a triangle mesh as a symmetric positive semi-definite
 * matrix L = D - W: L_ij = -w_ij for each edge ij, L_ii = sum_j w_ij, so
 * L 1 = 0 and x^T L x = sum_edges w_ij |x_i - x_j|^2. For cotan weights that
 * is the Dirichlet energy of the piecewise-linear interpolant, >= 0 on any
 * mesh although single weights are negative across obtuse angles (unless
 * clamping was needed). Needs triangles
 * (df_mesh_triangulate) with finite positions; isolated vertices give
 * empty rows. `stats` may be NULL. */
df_status df_laplacian(df_context *ctx, const df_mesh *mesh, df_laplacian_kind kind, df_csr *out,
                       df_laplacian_stats *stats);

typedef enum df_mass_kind {
  DF_MASS_BARYCENTRIC = 0, /* a third of each incident triangle's area */
  DF_MASS_VORONOI_MIXED    /* Meyer et al. 2003: Voronoi areas, obtuse triangles split 1/2, 1/4, 1/4 */
} df_mass_kind;

/* The lumped (diagonal) mass matrix: `mass` receives vertex_count areas
 * that sum to the surface area. */
df_status df_mass_matrix(df_context *ctx, const df_mesh *mesh, df_mass_kind kind, double *mass);

/* ------------------------------------------------- as-rigid-as-possible */

/* ARAP surface modelling (Sorkine & Alexa 2007): the surface follows the
 * handles while each one-ring stays as rigid as possible. Each iteration is
 * a local step (per-vertex covariance S_i = sum_j w_ij e_ij e'_ij^T and its
 * closest rotation by a 3x3 SVD, a reflection fixed by flipping the
 * smallest singular vector) and a global step (L_ff x_f = b_f with
 * b_i = sum_j (w_ij / 2)(R_i + R_j)(p_i - p_j), fixed vertices eliminated,
 * solved by CG warm-started from the previous positions), with cotan
 * weights w_ij. On OpenCL the local step and b are kernels and CG runs on
 * the device; the reference backend does all of it in double. */
typedef enum df_arap_energy {
  DF_ARAP_SPOKES = 0,     /* the edges of each one-ring (Sorkine & Alexa 2007) */
  DF_ARAP_SPOKES_AND_RIMS /* + the rim edges of its triangles (Chao et al. 2010) */
} df_arap_energy;

/* Zero means default for every field. Stopping: with iterations > 0 exactly
 * that many iterations run (libigl's rule); otherwise iterations continue
 * until the energy changes by at most energy_tolerance relative to the
 * previous iteration (CGAL's rule), at most max_iterations times
 * (DF_ERR_NOT_CONVERGED beyond, positions then hold the last iterate). */
/* The preconditioner of a CG solve: one smoothed-aggregation multigrid
 * V(1,1)-cycle (the default; its hierarchy is built once per handle set),
 * none, or the diagonal (docs/algorithms.md). */
typedef enum df_preconditioner {
  DF_PRECONDITIONER_MULTIGRID = 0,
  DF_PRECONDITIONER_NONE,
  DF_PRECONDITIONER_JACOBI
} df_preconditioner;

/* The tolerance rule's absolute floor: an energy at or below
 * DF_ARAP_ENERGY_FLOOR_ULPS x (u P)^2 x sum |w| (P the largest coordinate,
 * the sum over the energy's terms, u = 2^-24 on OpenCL whose local step
 * reads float positions, 2^-53 on the reference) is what rounding the
 * positions alone gives; there the relative change is noise and would
 * never settle (a rigid motion on OpenCL ended NOT_CONVERGED), so it
 * counts as converged. */
#define DF_ARAP_ENERGY_FLOOR_ULPS 1.0 /* one ulp of P per term: where the OpenCL energy settles */
/* The defaults of df_arap_options' zero fields (the CLI's too). */
#define DF_ARAP_DEFAULT_ENERGY_TOLERANCE 1e-4
#define DF_ARAP_DEFAULT_MAX_ITERATIONS 100
#define DF_ARAP_DEFAULT_CG_TOLERANCE 1e-6
#define DF_ARAP_DEFAULT_CG_MAX_ITERATIONS 2000
#define DF_ARAP_DEFAULT_CG_REDUCTION 0.3
typedef struct df_arap_options {
  df_arap_energy energy;
  int iterations;           /* > 0: fixed count */
  double energy_tolerance;  /* default DF_ARAP_DEFAULT_ENERGY_TOLERANCE */
  int max_iterations;       /* default DF_ARAP_DEFAULT_MAX_ITERATIONS */
  double cg_tolerance;      /* global step: done once |r| <= max(cg_tolerance |b|, cg_reduction |r0|)
                               (r0: the warm start's residual); default DF_ARAP_DEFAULT_CG_TOLERANCE.
                               The solve refines x in double, so this is not limited by float */
  int cg_max_iterations;    /* per global step, default DF_ARAP_DEFAULT_CG_MAX_ITERATIONS; a step
                               stopped by the cap is inexact (df_arap_report.inexact_steps), not an
                               error */
  void (*progress)(void *user, int iteration, double energy); /* after each local step; may be NULL */
  void *user;
  df_preconditioner preconditioner; /* of the global step's CG; default multigrid */
  double cg_reduction;      /* in [0, 1), default DF_ARAP_DEFAULT_CG_REDUCTION: each global step only needs to take the
                               residual down by this factor (an inexact step that still lowers the
                               energy); ARAP stalls where the warm start already meets
                               cg_tolerance |b| (docs/perf.md: at 1e-5 it stalled at a 5e-3 gap) */
} df_arap_options;

typedef struct df_arap_report {
  int iterations;           /* local + global steps that ran */
  int converged;            /* the stopping rule was met */
  int cg_iterations;        /* summed over the global steps */
  int inexact_steps;        /* global steps whose CG stopped at cg_max_iterations above cg_tolerance
                               (the energy still does not increase; a small cap trades exactness of
                               each step for speed) */
  double initial_energy;    /* E at the starting positions (with their best rotations) */
  double energy;            /* E at the result */
  const double *energies;   /* iterations + 1 values, E before each step and at the end; valid until the next solve */
  double local_ms, global_ms; /* wall time in the two steps (transfers included) */
} df_arap_report;

typedef struct df_arap_info {
  size_t vertex_count, free_vertices, handles;
  size_t isolated_vertices;     /* in no edge: kept at their rest position */
  size_t clamped_cotangents, degenerate_triangles; /* see df_laplacian */
} df_arap_info;

typedef struct df_arap df_arap;

/* Precomputes the cotan weights, the tables and (on OpenCL) uploads them,
 * then sets the handle set (df_arap_set_handles). Needs a triangle mesh
 * with finite positions. Errors: DF_ERR_INVALID_ARGUMENT for a handle index
 * out of range or repeated, no handles (a singular system), or a connected
 * component without a handle (the message names a vertex of it);
 * DF_ERR_NON_FINITE for NaN / Inf positions. Degenerate triangles get
 * clamped cotangents (counted in df_arap_info); non-manifold meshes work
 * (the weights are summed per edge); isolated vertices stay at rest. */
typedef struct df_arap_desc {
  const df_mesh *mesh;     /* triangles, finite positions; not kept */
  const uint32_t *handles; /* handle_count vertex indices */
  size_t handle_count;
  df_arap_options options; /* zero: defaults */
} df_arap_desc;
df_status df_arap_create(df_context *ctx, const df_arap_desc *desc, df_arap **out);
void df_arap_destroy(df_arap *arap);

/* Replaces the handle set: re-extracts and uploads the reduced matrix, no
 * weights are recomputed. The warm start is kept. */
df_status df_arap_set_handles(df_arap *arap, const uint32_t *handles, size_t handle_count);

typedef struct df_arap_input {
  df_view targets;         /* handle_count x 3 floats, in the order of the handle list */
} df_arap_input;
typedef struct df_arap_output {
  df_view_mut positions;   /* vertex_count x 3 floats */
  df_arap_report *report;  /* may be NULL */
} df_arap_output;
/* Solves with the handles at their targets, starting from the previous
 * result (the rest shape at first). */
df_status df_arap_run(df_arap *arap, const df_arap_input *in, const df_arap_output *out);

/* The next solve starts from the rest shape again. */
df_status df_arap_reset(df_arap *arap);
df_status df_arap_get_info(const df_arap *arap, df_arap_info *info);

/* ------------------------------------------------ Laplacian editing */

/* Laplacian surface editing (Sorkine et al. 2004): the handles move and the
 * surface keeps its differential coordinates delta = L p (L uniform or
 * cotan), as the least-squares solution of |A x - r|^2 through the normal
 * equations A_u^T A_u x_u = A_u^T (r - A_k x_k) by CG (u: unknowns, k:
 * known values).
 *  - NAIVE: A = L, r = delta, per coordinate; not rotation invariant (a
 *    rotated handle set leaves the details unrotated).
 *  - ROTATION_INVARIANT: each delta_i is transformed by T_i, the similarity
 *    (scale + linearised rotation + translation) that best maps vertex i's
 *    rest neighbourhood to its unknown new one; T_i is linear in x, so
 *    A x = L x - T(x) delta is one 3n x 3n linear least-squares problem.
 *    Exact for translations, close for moderate rotations (the rotation is
 *    linearised).
 * Handles are hard (soft_weight 0: eliminated) or soft (penalty rows
 * w (x_j - c_j) with w = soft_weight). */
typedef enum df_lapedit_mode { DF_LAPEDIT_NAIVE = 0, DF_LAPEDIT_ROTATION_INVARIANT } df_lapedit_mode;

#define DF_LAPEDIT_DEFAULT_CG_TOLERANCE 1e-5
#define DF_LAPEDIT_DEFAULT_CG_MAX_ITERATIONS 5000
typedef struct df_lapedit_options {
  df_laplacian_kind laplacian; /* default UNIFORM, as in the paper */
  df_lapedit_mode mode;
  double soft_weight;          /* 0: hard handles. The weight's square adds to the condition number of
                                  the normal equations: in float (OpenCL) keep it moderate (measured on a
                                  tube: rotation-invariant mode fails near 30, naive holds at 100) */
  double cg_tolerance;         /* relative residual of the normal equations, default
                                  DF_LAPEDIT_DEFAULT_CG_TOLERANCE */
  int cg_max_iterations;       /* default DF_LAPEDIT_DEFAULT_CG_MAX_ITERATIONS */
} df_lapedit_options;

typedef struct df_lapedit_report {
  int cg_iterations;
  double residual;     /* true relative residual of the normal equations */
  double solve_ms;
  size_t unknowns;     /* rows of the normal matrix */
} df_lapedit_report;

typedef struct df_lapedit df_lapedit;

/* Same preconditions and handle errors as df_arap_create. */
typedef struct df_lapedit_desc {
  const df_mesh *mesh;
  const uint32_t *handles;
  size_t handle_count;
  df_lapedit_options options; /* zero: defaults */
} df_lapedit_desc;
df_status df_lapedit_create(df_context *ctx, const df_lapedit_desc *desc, df_lapedit **out);
void df_lapedit_destroy(df_lapedit *edit);
df_status df_lapedit_set_handles(df_lapedit *edit, const uint32_t *handles, size_t handle_count);
typedef struct df_lapedit_info {
  size_t vertex_count, handles;
  size_t unknowns;          /* rows of the normal matrix */
} df_lapedit_info;
df_status df_lapedit_get_info(const df_lapedit *edit, df_lapedit_info *info);
typedef struct df_lapedit_input {
  df_view targets;           /* handle_count x 3 floats */
} df_lapedit_input;
typedef struct df_lapedit_output {
  df_view_mut positions;     /* vertex_count x 3 floats */
  df_lapedit_report *report; /* may be NULL */
} df_lapedit_output;
/* Solves for the handle targets; hard handles land exactly on them.
 * Warm-starts from the last result. */
df_status df_lapedit_run(df_lapedit *edit, const df_lapedit_input *in, const df_lapedit_output *out);
df_status df_lapedit_reset(df_lapedit *edit);
/* Replaces the target differential coordinates (NAIVE only; NULL restores
 * L p). */
df_status df_lapedit_set_deltas(df_lapedit *edit, const float *deltas);

/* Detail (coating) transfer, same connectivity: the source (mesh's
 * positions) is split into a smooth base s^ (smoothing_steps umbrella steps
 * x -= lambda D^-1 L x) and details delta - delta^; the result keeps the
 * target base's coordinates plus the details, delta* = L b' + (L s - L s^),
 * solved with every vertex softly anchored (weight anchor_weight) at
 * b' + (s - s^). source_base (may be NULL) receives s^. */
#define DF_DETAIL_DEFAULT_SMOOTHING_STEPS 20
#define DF_DETAIL_DEFAULT_SMOOTHING_LAMBDA 0.5
#define DF_DETAIL_DEFAULT_ANCHOR_WEIGHT 0.1
typedef struct df_detail_desc {
  const df_mesh *mesh;         /* the source: its positions and triangles */
  const float *target_base;    /* vertex_count x 3: the base b' to coat */
  df_laplacian_kind laplacian; /* of delta; default UNIFORM */
  int smoothing_steps;         /* default DF_DETAIL_DEFAULT_SMOOTHING_STEPS */
  double smoothing_lambda;     /* (0, 1], default DF_DETAIL_DEFAULT_SMOOTHING_LAMBDA */
  double anchor_weight;        /* default DF_DETAIL_DEFAULT_ANCHOR_WEIGHT */
  double cg_tolerance;         /* default DF_LAPEDIT_DEFAULT_CG_TOLERANCE */
  int cg_max_iterations;       /* default DF_LAPEDIT_DEFAULT_CG_MAX_ITERATIONS */
} df_detail_desc;

df_status df_detail_transfer(df_context *ctx, const df_detail_desc *desc, float *out, float *source_base);

/* ------------------------------------------- ARAP shape interpolation */

/* Tetrahedral meshes (text format "tet 1" of docs/cli.md). */
typedef struct df_tetmesh {
  size_t vertex_count, tet_count;
  float *positions; /* vertex_count x 3 */
  uint32_t *tets;   /* tet_count x 4 */
} df_tetmesh;

/* Reads the "tet 1" format, or by the extension .mesh a MEDIT ASCII mesh
 * (TetGen, fTetWild, Gmsh, CGAL: its Vertices and Tetrahedra; the other
 * sections are read past). Errors name the line: DF_ERR_IO for syntax,
 * DF_ERR_INVALID_ARGUMENT for an index out of range, DF_ERR_NON_FINITE.
 * Writing ("tet 1") goes through a temporary file. */
df_status df_tetmesh_read(df_context *ctx, const char *path, df_tetmesh *out);
df_status df_tetmesh_write(df_context *ctx, const char *path, const df_tetmesh *mesh);
void df_tetmesh_free(df_tetmesh *mesh);
/* An nx x ny x nz grid of cubes of edge `size`, 6 positively oriented tets
 * per cube (for tests and demos). */
df_status df_tetmesh_box(uint32_t nx, uint32_t ny, uint32_t nz, float size, df_tetmesh *out);

/* The cotan Laplacian of a tet mesh, L = D - W with w_ij the sum over the
 * tets on edge ij of |e_kl| cot(theta_kl) / 6 (kl the opposite edge,
 * theta_kl its dihedral angle): x^T L x is the Dirichlet energy of the
 * piecewise-linear interpolant, and L x = 0 at interior vertices for any
 * linear x. Either orientation; a sliver's cotangents are clamped to
 * DF_COT_MAX (counted in *degenerate, which may be NULL). */
df_status df_tetmesh_laplacian(df_context *ctx, const df_tetmesh *mesh, df_csr *out, size_t *degenerate);
/* The lumped mass: a quarter of each incident tet's volume (sums to the
 * volume). */
df_status df_tetmesh_mass(df_context *ctx, const df_tetmesh *mesh, double *mass);
/* The boundary surface: every vertex (interior ones in no face) and the
 * tets' faces that belong to one tet only, oriented outward. Free with
 * df_mesh_free. */
df_status df_tetmesh_boundary(df_context *ctx, const df_tetmesh *mesh, df_mesh *out);

/* As-rigid-as-possible shape interpolation (Alexa et al. 2000) between two
 * poses with the same elements: per element A = Q P^-1 = R S (polar),
 * A(t) = R(t) ((1 - t) I + t S), R(t) by angle (2D) or shortest-path
 * quaternion (3D) interpolation from the identity; the vertices minimise
 * sum_e area_e |B_e(x) - A_e(t)|_F^2 with vertex 0 on the straight line
 * between its positions. t = 0 and t = 1 give the inputs; t outside [0, 1]
 * extrapolates. The normal matrix is assembled once; each t is one
 * PCG solve (OpenCL or reference). */
#define DF_INTERP_DEFAULT_CG_TOLERANCE 1e-5           /* OpenCL (float) */
#define DF_INTERP_DEFAULT_CG_TOLERANCE_REFERENCE 1e-10 /* the reference backend (double) */
#define DF_INTERP_DEFAULT_CG_MAX_ITERATIONS 5000
typedef struct df_interp_options {
  double cg_tolerance;   /* default DF_INTERP_DEFAULT_CG_TOLERANCE(_REFERENCE) */
  int cg_max_iterations; /* default DF_INTERP_DEFAULT_CG_MAX_ITERATIONS */
} df_interp_options;

typedef struct df_interp_report {
  int cg_iterations;
  double residual;
  double solve_ms;
} df_interp_report;

typedef struct df_interp df_interp;

/* Exactly one of `triangles` and `tets` is the source pose a:
 *  - triangles in the z = 0 plane (their faces, triangles); refused:
 *    off-plane vertices, zero-area source triangles, vertices not
 *    connected to vertex 0;
 *  - tetrahedra.
 * target: the pose b, a's vertex_count x 3 positions (z = 0 for triangles). */
typedef struct df_interp_desc {
  const df_mesh *triangles;
  const df_tetmesh *tets;
  const float *target;
  df_interp_options options; /* zero: defaults */
} df_interp_desc;
df_status df_interp_create(df_context *ctx, const df_interp_desc *desc, df_interp **out);
typedef struct df_interp_input {
  double t;                 /* 0: the source pose, 1: the target */
} df_interp_input;
typedef struct df_interp_output {
  df_view_mut positions;    /* vertex_count x 3 floats */
  df_interp_report *report; /* may be NULL */
} df_interp_output;
/* The pose at t. */
df_status df_interp_run(df_interp *interp, const df_interp_input *in, const df_interp_output *out);
typedef struct df_interp_info {
  size_t vertex_count, elements; /* triangles or tetrahedra */
  int dimension;                 /* 2 or 3 */
} df_interp_info;
df_status df_interp_get_info(const df_interp *interp, df_interp_info *info);
void df_interp_destroy(df_interp *interp);

/* Handles for the editing solvers, read from a text file (docs/cli.md):
 * vertices in file order with their targets. */
typedef struct df_handles {
  size_t count;
  uint32_t *vertices; /* count */
  float *targets;     /* count x 3 */
} df_handles;

/* Reads `path` against `mesh` (for indices and rest positions). Errors name
 * the line: DF_ERR_IO for syntax, DF_ERR_INVALID_ARGUMENT for an index out
 * of range, a vertex given twice, or a file without handles. */
df_status df_handles_read(df_context *ctx, const char *path, const df_mesh *mesh, df_handles *out);
void df_handles_free(df_handles *handles);

/* ------------------------------------------------------- blendshapes */

/* Blendshapes (morph targets): X = X0 + sum_i beta_i B_i for positions and,
 * when the base has them, normals (renormalised). A target's deltas are
 * dense (vertex_count x 3) or sparse (indices, each vertex at most once,
 * and their deltas, as glTF sparse accessors). Targets with weight 0 are
 * skipped. On OpenCL the dense targets are summed by one streaming kernel
 * over the flat arrays (float8 per work-item), sparse ones added after. */
typedef struct df_blendshape_target {
  const float *positions;        /* dense deltas, or NULL for a sparse target */
  const float *normals;          /* dense normal deltas or NULL */
  size_t sparse_count;
  const uint32_t *indices;       /* sparse: sparse_count vertex indices */
  const float *sparse_positions; /* sparse: sparse_count x 3 */
  const float *sparse_normals;   /* sparse: sparse_count x 3 or NULL */
} df_blendshape_target;

typedef struct df_blendshapes_desc {
  size_t vertex_count;
  uint32_t target_count;
  const float *base_positions;  /* vertex_count x 3 */
  const float *base_normals;    /* vertex_count x 3 or NULL */
  const df_blendshape_target *targets;
} df_blendshapes_desc;

typedef struct df_blendshapes_info {
  size_t vertex_count;
  uint32_t targets, dense_targets, last_active; /* last_active: dense targets with non-zero weight in the last run */
  double last_kernel_ms, last_run_ms;
} df_blendshapes_info;

typedef struct df_blendshapes df_blendshapes;

/* Copies, checks (finite values, sparse indices in range and not
 * repeated, normal deltas only with base normals) and uploads. */
df_status df_blendshapes_create(df_context *ctx, const df_blendshapes_desc *desc, df_blendshapes **out);
typedef struct df_blendshapes_input {
  df_view weights;       /* target_count floats */
} df_blendshapes_input;
typedef struct df_blendshapes_output {
  df_view_mut positions; /* vertex_count x 3 floats */
  df_view_mut normals;   /* vertex_count x 3 floats, or data NULL (none) */
} df_blendshapes_output;
/* Check mode compares with the reference. */
df_status df_blendshapes_run(df_blendshapes *shapes, const df_blendshapes_input *in, const df_blendshapes_output *out);
df_status df_blendshapes_get_info(const df_blendshapes *shapes, df_blendshapes_info *info);
void df_blendshapes_destroy(df_blendshapes *shapes);

/* ------------------------------------------------ rigs (morph + skin) */

/* A character rig: rest shape X0, dense morph targets D_t (blendshapes and
 * pose correctives alike, each vertex_count x 3 deltas), LBS influences:
 *   y_v = (sum_k w_vk M_j(v,k)) (X0_v + sum_t beta_t D_t,v),
 * normals the same way (morphed, through the blended matrix's inverse
 * transpose, renormalised). df_rig_run evaluates it with one fused kernel
 * (kernels/morph_skin.cl) that reads each vertex's rest data once, for a
 * batch of bodies per launch (each with its own weights and matrices);
 * df_rig_run_unfused runs the separate stages (df_blendshapes, then
 * df_skin, one body at a time) for checking and for DQS. Targets whose
 * weight is 0 in every body of a batch are skipped. */
typedef struct df_rig_desc {
  df_skin_desc skin;              /* rest positions, optional normals, influences, as df_skin_create
                                     checks them (method ignored; tangents unsupported) */
  uint32_t target_count;
  const float *target_positions;  /* target_count x vertex_count x 3, target-major */
  const float *target_normals;    /* NULL (no normal deltas) or like target_positions */
} df_rig_desc;

/* A batch of `count` bodies. */
typedef struct df_rig_input {
  size_t count;
  df_view target_weights;         /* count x target_count floats (data may be NULL without targets) */
  df_view joint_matrices;         /* count x joint_count x 12 floats, 3x4 row-major */
} df_rig_input;
typedef struct df_rig_output {
  df_view_mut positions;          /* count x vertex_count x 3 floats */
  df_view_mut normals;            /* the same, or data NULL (none) */
} df_rig_output;

typedef struct df_rig_info {
  size_t vertex_count;
  uint32_t targets, joint_count;
  uint32_t last_active;           /* targets active in the last launch */
  size_t last_batch;
  double last_kernel_ms, last_run_ms;
  double last_check_error;        /* check mode: max position error of the last run */
} df_rig_info;

typedef struct df_rig df_rig;

df_status df_rig_create(df_context *ctx, const df_rig_desc *desc, df_rig **out);
/* Check mode compares every body with the reference (df_skin_run's
 * tolerances). Non-finite weights or matrices: DF_ERR_NON_FINITE, nothing
 * written. */
df_status df_rig_run(df_rig *rig, const df_rig_input *in, const df_rig_output *out);
df_status df_rig_run_unfused(df_rig *rig, const df_rig_input *in, const df_rig_output *out, df_skin_method method);
df_status df_rig_get_info(const df_rig *rig, df_rig_info *info);
void df_rig_destroy(df_rig *rig);

/* ------------------------------------------------ SMPL-style bodies */

/* A body model in the structure of SMPL (Loper et al. 2015;
 * docs/algorithms.md): for shape beta (S) and pose theta (J axis-angle
 * rotations, joint 0 the root, each relative to its parent),
 *   T(beta, theta) = T0 + sum_s beta_s S_s + sum_f p_f(theta) P_f,
 *   p(theta) = the row-major entries of R_j - I for j = 1 .. J-1 (9(J-1)),
 *   J(beta) = W_reg (T0 + sum_s beta_s S_s),
 *   G_0 = [R_0 | J_0],  G_j = G_parent(j) [R_j | J_j - J_parent(j)],
 *   y_v = sum_k w_vk (G_j [I | -J_j]) T_v(beta, theta) + translation.
 * Evaluated through a df_rig (shape directions then pose directions as its
 * targets), so a batch of bodies is one fused launch. */
typedef struct df_body_desc {
  uint32_t vertex_count, joint_count, shape_count, face_count, influences;
  const int32_t *parents;          /* joint_count: parents[0] = -1, 0 <= parents[j] < j */
  const float *template_positions; /* vertex_count x 3 */
  const uint32_t *faces;           /* face_count x 3 (for writing meshes) */
  const float *shape_dirs;         /* shape_count x vertex_count x 3 */
  const float *pose_dirs;          /* 9 (joint_count - 1) x vertex_count x 3 */
  const float *regressor;          /* joint_count x vertex_count */
  const uint16_t *joints;          /* vertex_count x influences */
  const float *weights;            /* vertex_count x influences (df_skin_create's rules) */
} df_body_desc;

typedef struct df_body df_body;

df_status df_body_create(df_context *ctx, const df_body_desc *desc, df_body **out);
/* The .dfbody file (docs/cli.md: a 64-byte header with magic, version,
 * counts and payload size, then the arrays). A wrong magic or version, a
 * truncated or padded file, or counts out of range: DF_ERR_IO naming it. */
df_status df_body_read(df_context *ctx, const char *path, df_body **out);
/* Written through a temporary file. */
df_status df_body_write(const df_body *body, const char *path);

/* A synthetic body-like model with SMPL's structure: 24 joints in SMPL's
 * tree, a tube per bone (rings x segments vertices each; 16 x 16 gives
 * 7168 vertices), shape directions (stature, girth, smooth fields), 207
 * pose directions localised around their joints. Zero fields: defaults. */
#define DF_BODY_SYNTHETIC_DEFAULT_RINGS 16
#define DF_BODY_SYNTHETIC_DEFAULT_SEGMENTS 16
#define DF_BODY_SYNTHETIC_DEFAULT_SHAPES 10
typedef struct df_body_synthetic_options {
  uint32_t rings, segments, shape_count; /* DF_BODY_SYNTHETIC_DEFAULT_* */
  int no_pose_correctives;               /* pose directions all zero */
} df_body_synthetic_options;
df_status df_body_synthetic(df_context *ctx, const df_body_synthetic_options *options, df_body **out);

typedef struct df_body_input {
  size_t count;                 /* bodies */
  df_view betas;                /* count x shape_count floats, or data NULL (all 0) */
  df_view poses;                /* count x joint_count x 3 axis-angle (radians), or data NULL */
  df_view translations;         /* count x 3 floats, or data NULL */
  df_skin_method method;        /* LBS: the fused batched kernel; DQS: blend, then DQS per body */
} df_body_input;
typedef struct df_body_output {
  df_view_mut positions;        /* count x vertex_count x 3 floats */
  df_view_mut joints;           /* count x joint_count x 3 posed joint positions, or data NULL */
} df_body_output;

df_status df_body_run(df_body *body, const df_body_input *in, const df_body_output *out);

typedef struct df_body_info {
  uint32_t vertex_count, joint_count, shape_count, pose_count, face_count, influences;
  const int32_t *parents;
  const float *template_positions;
  const uint32_t *faces;
  double last_run_ms, last_kernel_ms;
} df_body_info;
df_status df_body_get_info(const df_body *body, df_body_info *info);
void df_body_destroy(df_body *body);

/* -------------------------------------------------- RBF interpolation */

/* Scattered-data interpolation with radial basis functions (docs/algorithms.md):
 *   s(x) = sum_k w_k phi(|x - c_k|) + p(x),
 * fitted so that s(c_k) = f_k (with smoothing lambda: (Phi + lambda I) w +
 * P c = f) and P^T w = 0 (the tail's side conditions). The (K + tail) x
 * (K + tail) system is solved on the host by LAPACK's symmetric indefinite
 * factorisation (dsytrf / dsytrs), its reciprocal condition number
 * (dsycon) reported. Evaluation (many queries x many centers x outputs)
 * runs as a tiled kernel on OpenCL, in double on the reference backend.
 * Kernels and the tail they need (conditional positive definiteness):
 * Gaussian exp(-(e r)^2) and inverse multiquadric 1 / sqrt(1 + (e r)^2):
 * any tail; r^k (k odd): k = 1 needs at least a constant tail, k = 3 a
 * linear one; r^k log r (k even): k = 2 (thin plate) needs a linear tail.
 * Larger k need tails beyond degree 1 and are refused. */
typedef enum df_rbf_kernel {
  DF_RBF_GAUSSIAN = 0,
  DF_RBF_INVERSE_MULTIQUADRIC,
  DF_RBF_POLYHARMONIC,    /* r^power, power odd */
  DF_RBF_POLYHARMONIC_LOG /* r^power log r, power even (2: thin plate) */
} df_rbf_kernel;

typedef enum df_rbf_tail { DF_RBF_TAIL_NONE = 0, DF_RBF_TAIL_CONSTANT, DF_RBF_TAIL_LINEAR } df_rbf_tail;

typedef struct df_rbf_desc {
  uint32_t dim;        /* 1..16 */
  uint32_t outputs;    /* m, 1..32 */
  size_t center_count; /* 1..8192 (dense fit) */
  const float *centers; /* center_count x dim */
  const float *values;  /* center_count x outputs */
  df_rbf_kernel kernel;
  double shape;         /* e for Gaussian / inverse multiquadric, > 0 */
  uint32_t power;       /* k for the polyharmonic kernels */
  df_rbf_tail tail;
  double smoothing;     /* lambda >= 0 */
} df_rbf_desc;

typedef struct df_rbf_info {
  size_t center_count;
  uint32_t dim, outputs;
  double rcond;          /* LAPACK's reciprocal condition estimate of the fit system */
  double eval_condition; /* max over outputs of (sum_k |w_k| phi_max + |tail|) / max |f|: how much
                            cancellation the evaluation suffers; float (OpenCL) results carry errors
                            of about 1e-7 x this relative to max |f| */
  double fit_ms, last_run_ms, last_kernel_ms;
} df_rbf_info;

typedef struct df_rbf df_rbf;

/* Errors: DF_ERR_INVALID_ARGUMENT for bad sizes, coinciding centers
 * (named; allowed with smoothing > 0), a kernel / tail pair that is not
 * conditionally positive definite, or a system singular to working
 * precision (rcond <= 1e-15); DF_ERR_UNSUPPORTED for kernels needing a
 * quadratic tail or more than 8192 centers; DF_ERR_NON_FINITE. */
df_status df_rbf_fit(df_context *ctx, const df_rbf_desc *desc, df_rbf **out);
typedef struct df_rbf_input {
  size_t count;       /* queries */
  df_view queries;    /* count x dim floats */
} df_rbf_input;
typedef struct df_rbf_output {
  df_view_mut values; /* count x outputs floats: s(queries) */
} df_rbf_output;
/* In check mode the reference runs too (DF_ERR_CHECK_MISMATCH beyond 1e-4
 * of the largest output). */
df_status df_rbf_run(df_rbf *rbf, const df_rbf_input *in, const df_rbf_output *out);
df_status df_rbf_get_info(const df_rbf *rbf, df_rbf_info *info);
/* The fitted coefficients in double: weights (center_count x outputs, w_k
 * of center k and output o at k * outputs + o) and, unless NULL, the tail
 * ((1 + dim) x outputs: the constant row, then one row per coordinate;
 * zeros where the tail is shorter or absent). */
df_status df_rbf_get_weights(const df_rbf *rbf, double *weights, double *tail);
void df_rbf_destroy(df_rbf *rbf);

/* ------------------------------------------- pose-space deformation */

/* Pose-space deformation (Lewis et al. 2000; docs/algorithms.md):
 * correctives delta_k (rest space, vertex_count x 3) sculpted at example
 * poses, interpolated over pose space and applied before LBS:
 *   x' = SKIN(x + sum_k w_k(theta) delta_k).
 * The pose feature: for each driver joint, the vector part of its local
 * rotation quaternion taken with w >= 0 (sin(angle/2) axis; 3 numbers per
 * driver). Per-shape (default): w(theta) = an RBF (df_rbf) through the
 * example features with the unit vectors e_k as values, so w(theta_k) =
 * e_k and each example pose reproduces its corrective exactly; morph and
 * skin run in the fused rig kernel. Per-vertex (weighted PSD, Kurihara and
 * Miyata 2004): vertex v measures pose distance with its skinning weights
 * on the drivers, d_v^2 = sum_i m_vi |f_i - f_i(k)|^2 (all drivers alike
 * when it has none), and has its own K x K system; Gaussian or inverse
 * multiquadric kernels, positions only, evaluated on the host. A vertex
 * under whose metric two examples coincide (they differ only in drivers
 * that do not move it) cannot reproduce both: its system gets a 1e-9
 * ridge, which averages them, and is counted in ridged_vertices. */
typedef enum df_psd_mode { DF_PSD_PER_SHAPE = 0, DF_PSD_PER_VERTEX } df_psd_mode;

typedef struct df_psd_desc {
  df_skin_desc skin;               /* rest mesh and influences (df_skin_create's rules; no tangents) */
  uint32_t driver_count;           /* 1..5 per-shape, 1..16 per-vertex */
  const uint32_t *drivers;         /* joint indices */
  uint32_t example_count;          /* 1..32 */
  const float *example_rotations;  /* example_count x driver_count quaternions (x, y, z, w) */
  const float *correctives;        /* example_count x vertex_count x 3 */
  df_rbf_kernel kernel;            /* default Gaussian */
  double shape;                    /* 0: 1 / mean nearest-example distance */
  uint32_t power;                  /* polyharmonic kernels (per-shape) */
  df_rbf_tail tail;
  df_psd_mode mode;
} df_psd_desc;

typedef struct df_psd_info {
  uint32_t examples, drivers;
  df_psd_mode mode;
  double shape;                    /* the shape parameter in use */
  size_t undriven_vertices;        /* per-vertex: vertices with no weight on any driver */
  size_t ridged_vertices;          /* per-vertex: systems that needed a 1e-9 ridge */
  double last_run_ms;
} df_psd_info;

typedef struct df_psd df_psd;

/* Coinciding example poses: DF_ERR_INVALID_ARGUMENT (per-shape, from the
 * RBF fit, naming them). */
df_status df_psd_create(df_context *ctx, const df_psd_desc *desc, df_psd **out);
typedef struct df_psd_input {
  df_view driver_rotations; /* driver_count local quaternions (x, y, z, w), 4 floats each */
  df_view joint_matrices;   /* the skinning matrices, joint_count x 12 floats */
} df_psd_input;
typedef struct df_psd_output {
  df_view_mut positions;    /* vertex_count x 3 floats */
  df_view_mut normals;      /* per-shape only: vertex_count x 3 floats, or data NULL */
  df_view_mut weights;      /* per-shape: example_count floats, or data NULL */
} df_psd_output;
df_status df_psd_run(df_psd *psd, const df_psd_input *in, const df_psd_output *out);
df_status df_psd_get_info(const df_psd *psd, df_psd_info *info);
void df_psd_destroy(df_psd *psd);

/* --------------------------------------------------- PCA shape spaces */

/* Principal components of N example shapes in correspondence, each a
 * vector of `dim` numbers (3 x vertices): the mean, orthonormal components
 * by decreasing variance, found through the N x N Gram matrix of the
 * centred examples (LAPACK dsyevd; cheap when N << dim). At most N - 1
 * components (those with a non-negligible eigenvalue). Double precision on
 * the host. */
typedef struct df_pca df_pca;

typedef struct df_pca_info {
  size_t examples, dim, components;
  double total_variance;    /* sum of all variances (the trace of the covariance) */
  const double *variances;  /* components, descending */
  const float *mean;        /* dim */
  const float *basis;       /* components x dim, orthonormal rows */
} df_pca_info;

typedef struct df_pca_desc {
  const float *examples; /* count x dim floats */
  size_t count;          /* >= 2 */
  size_t dim;            /* >= 1 */
} df_pca_desc;
df_status df_pca_fit(df_context *ctx, const df_pca_desc *desc, df_pca **out);
df_status df_pca_get_info(const df_pca *pca, df_pca_info *info);
/* *count = the fewest components whose variances add up to `fraction`
 * (in [0, 1], e.g. 0.95) of the total (0 for a model without variance). */
df_status df_pca_components_for(const df_pca *pca, double fraction, size_t *count);
/* The shape from coefficients on the first `count` components (the
 * per-frame evaluation), and its inverse, one shape's coefficients. */
typedef struct df_pca_input {
  size_t count;          /* components used, <= the model's */
  df_view coefficients;  /* count floats */
} df_pca_input;
typedef struct df_pca_output {
  df_view_mut shape;     /* dim floats */
} df_pca_output;
df_status df_pca_run(const df_pca *pca, const df_pca_input *in, const df_pca_output *out);
/* out->coefficients (count floats) of the shape (dim floats). */
df_status df_pca_project(const df_pca *pca, const df_view *shape, size_t count, const df_view_mut *coefficients);
void df_pca_destroy(df_pca *pca);

/* ------------------------------------------------ free-form deformation */

/* Sederberg & Parry 1986: a lattice of (L+1)(M+1)(N+1) control points
 * P_ijk over the parallelepiped X0 + s S + t T + u U, (s, t, u) in [0, 1]^3.
 * A point X has the local coordinates (s, t, u) = [S T U]^-1 (X - X0) and
 * moves to
 *   Bernstein: X' = sum_ijk B_i^L(s) B_j^M(t) B_k^N(u) P_ijk, degrees L, M, N;
 *   B-spline:  the uniform cubic B-spline of L, M, N segments (L+1 control
 *              points along S), with phantom end points P_-1 = 2 P_0 - P_1
 *              and P_L+1 = 2 P_L - P_L-1 so the boundary points are
 *              interpolated and the rest lattice is the identity.
 * The rest lattice (P_ijk = X0 + i/L S + j/M T + k/N U) maps every point to
 * itself; an affine map of the control points maps the points by the same
 * affine map. Normals follow the Jacobian J = dX'/dX: n' = normalize(cof(J)
 * n), cof(J) = det(J) J^-T, which keeps them consistent with the faces'
 * winding even where the map folds; tangents t' = normalize(J t), their w
 * kept. docs/algorithms.md has the equations. */
typedef enum df_ffd_basis { DF_FFD_BERNSTEIN = 0, DF_FFD_BSPLINE } df_ffd_basis;

/* Points outside [0, 1]^3 (a 1e-9 tolerance in (s, t, u), decided once in
 * double at create): left in place (DF_FFD_OUTSIDE_KEEP, Sederberg and
 * Parry's choice; their normals unchanged) or moved by the polynomials
 * extended past the lattice (DF_FFD_OUTSIDE_EXTEND; for B-splines the end
 * segments' polynomials). df_ffd_info counts them. */
typedef enum df_ffd_outside { DF_FFD_OUTSIDE_KEEP = 0, DF_FFD_OUTSIDE_EXTEND } df_ffd_outside;

#define DF_FFD_MAX_DEGREE 16         /* Bernstein: L, M, N in 1..16 */
#define DF_FFD_MAX_SEGMENTS 1024     /* B-spline: L, M, N in 1..1024 */
#define DF_FFD_MAX_POINTS (1u << 22) /* (L+1)(M+1)(N+1) */

typedef struct df_lattice {
  uint32_t dims[3];    /* L, M, N */
  df_ffd_basis basis;
  double origin[3];    /* X0 */
  double frame[3][3];  /* S, T, U (edge vectors, not coplanar) */
  float *points;       /* (L+1)(M+1)(N+1) x 3: point (i, j, k) at ((i (M+1) + j)(N+1) + k) x 3; malloc'ed */
} df_lattice;

/* The rest lattice around points (count x 3): their bounding box grown by
 * margin x its largest extent on every side (a flat box gets that extent
 * too), axis-aligned. Free with df_lattice_free. */
df_status df_lattice_make(df_context *ctx, const float *positions, size_t count, const uint32_t dims[3],
                          df_ffd_basis basis, double margin, df_lattice *out);
/* The lattice file (docs/cli.md, "Lattice files"): text, '#' comments;
 * `ffd L M N [bernstein|bspline]`, `origin x y z`, `s x y z`, `t x y z`,
 * `u x y z`, then the control points, one `x y z` per line, i slowest and
 * k fastest. Errors name the file and line: DF_ERR_IO for syntax and
 * counts, DF_ERR_NON_FINITE, DF_ERR_LIMIT past the bounds above,
 * DF_ERR_INVALID_ARGUMENT for a degenerate frame. Writing goes through a
 * temporary file and keeps every float exactly (%.9g). */
df_status df_lattice_read(df_context *ctx, const char *path, df_lattice *out);
df_status df_lattice_read_memory(df_context *ctx, const char *text, size_t size, const char *name, df_lattice *out);
df_status df_lattice_write(df_context *ctx, const char *path, const df_lattice *lattice);
/* Checks dims, basis, frame and finite points as the reader does. */
df_status df_lattice_check(df_context *ctx, const df_lattice *lattice);
void df_lattice_free(df_lattice *lattice);

typedef struct df_ffd_desc {
  const df_lattice *lattice; /* the rest lattice: dims, basis and frame (its points are not used); not kept */
  size_t point_count;
  df_view positions;         /* point_count x 3 floats */
  df_view normals;           /* point_count x 3 floats, optional */
  df_view tangents;          /* point_count x 4 floats (xyz, w sign), optional */
  df_ffd_outside outside;
} df_ffd_desc;

typedef struct df_ffd df_ffd;

/* Computes every point's local coordinates in double, once; on OpenCL
 * uploads them with the rest data. */
df_status df_ffd_create(df_context *ctx, const df_ffd_desc *desc, df_ffd **out);
typedef struct df_ffd_input {
  df_view control_points;    /* (L+1)(M+1)(N+1) x 3 floats, the deformed lattice */
} df_ffd_input;
typedef struct df_ffd_output {
  df_view_mut positions;     /* point_count x 3 floats */
  df_view_mut normals;       /* written when data is non-NULL (the desc must have had normals) */
  df_view_mut tangents;      /* likewise, 4 floats */
} df_ffd_output;
/* Per frame only the control points go to the device. Check mode
 * compares with the reference (1e-5 of the control points' extent). A
 * position that overflows float (huge control points, or EXTEND far past
 * the lattice) is DF_ERR_NON_FINITE naming the point; the outputs are then
 * unspecified. */
df_status df_ffd_run(df_ffd *ffd, const df_ffd_input *in, const df_ffd_output *out);
typedef struct df_ffd_info {
  size_t point_count;
  size_t outside_count;      /* points outside the lattice (kept or extended) */
  size_t control_points;
  uint32_t dims[3];
  df_ffd_basis basis;
  df_ffd_outside outside;
  double last_kernel_ms;     /* OpenCL: the last run's kernel time */
  double last_run_ms;
  double last_check_error;   /* check mode: the last run's largest position error */
} df_ffd_info;
df_status df_ffd_get_info(const df_ffd *ffd, df_ffd_info *info);
void df_ffd_destroy(df_ffd *ffd);

/* ------------------------------------------------------ cage coordinates */

/* Cage-based deformation: each point is a fixed combination of the cage's
 * vertices, x = sum_j w_j(x0) c_j, with the weights computed once from the
 * rest cage and the rest point; per frame only the deformed cage moves
 * (docs/algorithms.md has the equations and robustness rules).
 *  - 2D (dim 2): the cage is one polygon face of a mesh in the plane z = 0
 *    (its vertices in the face's order, each once); points keep their z.
 *    DF_CAGE_BARYCENTRIC needs a triangle; WACHSPRESS and
 *    DISCRETE_HARMONIC a convex polygon and points inside it or on it;
 *    MEAN_VALUE any simple polygon, points anywhere (Hormann & Floater).
 *  - 3D (dim 3): a closed, manifold, consistently oriented triangle cage.
 *    DF_CAGE_MEAN_VALUE (Ju, Schaefer & Warren 2005) anywhere, exact at
 *    cage vertices and on faces; DF_CAGE_BARYCENTRIC needs a tetrahedron
 *    (4 vertices, 4 faces); DF_CAGE_GREEN (Lipman, Levin & Cohen-Or 2008)
 *    for points inside an outward cage (the exterior extension is not
 *    built: a point outside is refused), x = sum_i phi_i v_i + sum_t psi_t
 *    s_t n_t with the deformed faces' unit normals n_t and stretch s_t,
 *    which preserves shape rather than reproduce affine maps: rotations,
 *    uniform scales and translations are exact. DF_CAGE_HARMONIC (Joshi
 *    et al. 2007) for points inside: the Laplace equation on a grid of
 *    desc.grid cells along the cage's longest side, one right-hand side
 *    per cage vertex, solved by multigrid-preconditioned CG, then
 *    trilinear lookup; weights in [0, 1], partition of unity to the solver
 *    tolerance, linear precision to about the grid spacing.
 * On OpenCL the weights are kernels in double (points x cage faces or
 * edges; harmonic: the device's CG) where the device has doubles, else
 * the host's; barycentric coordinates and the inside checks are the
 * host's. The per-frame product is a kernel with the weights kept on the
 * device. */
typedef enum df_cage_coords {
  DF_CAGE_MEAN_VALUE = 0,
  DF_CAGE_BARYCENTRIC,
  DF_CAGE_WACHSPRESS,
  DF_CAGE_DISCRETE_HARMONIC,
  DF_CAGE_GREEN,
  DF_CAGE_HARMONIC
} df_cage_coords;

#define DF_CAGE_DEFAULT_GRID 64 /* harmonic coordinates: cells along the cage's longest side */
#define DF_CAGE_MAX_GRID 256

#define DF_CAGE_MAX_VERTICES 4096

typedef struct df_cage_desc {
  const df_mesh *cage;      /* the rest cage (3..4096 vertices); not kept */
  int dim;                  /* 2 or 3 */
  df_cage_coords coords;
  size_t point_count;
  df_view positions;        /* point_count x 3 floats */
  uint32_t max_influences;  /* 0: every weight; k: only each point's k largest |w|, renormalised to sum 1
                               (the per-frame product then reads k per point; not for Green) */
  uint32_t grid;            /* harmonic: cells along the cage's longest side, 0: DF_CAGE_DEFAULT_GRID, at most
                               DF_CAGE_MAX_GRID */
} df_cage_desc;

typedef struct df_cage df_cage;

df_status df_cage_create(df_context *ctx, const df_cage_desc *desc, df_cage **out);
typedef struct df_cage_input {
  df_view cage_positions;   /* the deformed cage: its vertex count x 3 floats */
} df_cage_input;
typedef struct df_cage_output {
  df_view_mut positions;    /* point_count x 3 floats */
} df_cage_output;
/* Check mode compares the product with the reference (1e-5 of the extent). */
df_status df_cage_run(df_cage *cage, const df_cage_input *in, const df_cage_output *out);
typedef struct df_cage_info {
  size_t point_count, cage_vertices;
  int dim;
  df_cage_coords coords;
  double min_weight, max_weight; /* over all points: < 0 where the coordinates are not positive */
  double weights_ms;             /* create: computing the weights */
  uint32_t max_influences;       /* as asked (0: all) */
  double truncation_error;       /* max_influences: the largest distance of a rest point from its reproduction
                                    by the kept weights and the rest cage (0 without truncation) */
  uint32_t grid_dims[3];         /* harmonic: the grid's cells per axis (0 otherwise) */
  size_t grid_unknowns;          /* harmonic: interior nodes */
  int solver_iterations;         /* harmonic: the most CG iterations of a solve */
  double solver_residual;        /* harmonic: the largest true relative residual */
  double last_kernel_ms, last_run_ms;
} df_cage_info;
df_status df_cage_get_info(const df_cage *cage, df_cage_info *info);
/* The weights, point_count rows of cage vertices floats (Green: cage
 * vertices + cage faces: phi, then psi), row-major (count: the capacity of
 * out in floats). */
df_status df_cage_weights(const df_cage *cage, float *out, size_t count);
void df_cage_destroy(df_cage *cage);

/* ------------------------------------------------------ skinning weights */

/* A skeleton for rigging a bare mesh: joints with names, parents and rest
 * head positions (world space). */
typedef struct df_skeleton {
  uint32_t joint_count;
  char **names;     /* joint_count names, each malloc'ed */
  int32_t *parents; /* joint_count: the parent's index (always a lower index), -1 for a root */
  float *heads;     /* joint_count x 3: the joint's rest position */
} df_skeleton;
#define DF_SKELETON_MAX_JOINTS 1024u
#define DF_SKELETON_MAX_NAME 63u

/* Reads a skeleton text file (docs/cli.md): `#` starts a comment; each
 * other line is `joint NAME PARENT X Y Z`, PARENT the name of an earlier
 * joint or `-` for a root. Names are 1..DF_SKELETON_MAX_NAME bytes of
 * [A-Za-z0-9_.:-], unique. Errors name the line: DF_ERR_IO (unreadable,
 * malformed, unknown parent, duplicate name), DF_ERR_NON_FINITE,
 * DF_ERR_LIMIT (more than DF_SKELETON_MAX_JOINTS joints). */
df_status df_skeleton_read(df_context *ctx, const char *path, df_skeleton *out);
/* Writes that format (names must follow its rule). */
df_status df_skeleton_write(df_context *ctx, const char *path, const df_skeleton *skeleton);
void df_skeleton_free(df_skeleton *skeleton);

/* What weights attach to: handle h is the union of its segments (a
 * segment with equal ends is a point). Segments are sorted by handle. */
typedef struct df_weight_handles {
  uint32_t handle_count;
  size_t segment_count;
  float *segments;           /* segment_count x 6: the two ends */
  uint32_t *segment_handles; /* segment_count, ascending, every handle at least once */
} df_weight_handles;
#define DF_WEIGHTS_MAX_HANDLES 1024u

/* One handle per joint, in the skeleton's order: the bone segments from
 * the joint's head to each child's head (a joint moves what lies along
 * them). A leaf joint has no child to aim at: its segment continues its
 * parent's bone past its head by that bone's length (Blender's importers
 * give leaf bones such a tail; as a bare point, a leaf at the end of its
 * parent's bone would own nothing, everything beyond it being as near to
 * the parent). A joint without parent or children is a point. */
df_status df_weight_handles_from_skeleton(df_context *ctx, const df_skeleton *skeleton, df_weight_handles *out);
/* One point handle per point (count x 3 floats). */
df_status df_weight_handles_from_points(df_context *ctx, const float *points, uint32_t count, df_weight_handles *out);
void df_weight_handles_free(df_weight_handles *handles);

/* Geodesic distance by the heat method (Crane, Weischedel & Wardetzky
 * 2013), on a triangle mesh whose every edge has at most two faces and
 * every vertex a face: one backward-Euler heat step (M + t L) u = delta
 * from the sources, X = -grad u / |grad u| per face, then the Poisson
 * equation L phi = -div X; phi less its least value at a source is the
 * distance (0 at the sources; values below 0 within the method's error of
 * a source are set to 0). On faces whose three corners are sources X is
 * 0: u is flat inside a source region and its normalised gradient would
 * be noise. L is the cotan Laplacian, M the lumped Voronoi mass,
 * t = time_factor h^2 with h the mean edge length. Where the mesh has a
 * boundary, u is by default the mean of the Neumann and the Dirichlet
 * (u = 0 on the boundary) solutions, as the paper recommends;
 * BOUNDARY_NEUMANN uses the first only.
 *
 * The heat step's u decays by about e per edge (t = h^2), so its far
 * field is hundreds of orders of magnitude below its peak and still sets
 * the direction there: a solver stopped on a relative residual (the
 * device's float CG) leaves it to noise. The systems are therefore
 * factored once at create by sparse Cholesky in double with a nested
 * dissection order (host/ref/cholesky.c), whose triangular solves keep
 * each entry's relative accuracy on these M-matrices; each run is then
 * six (Neumann: four) triangular solves per field, fields eight at a time
 * per pass and the groups on the host's worker threads, the same on both
 * backends. Where u underflows (beyond ~700 edges from every source at
 * t = h^2) its gradient is taken as 0 and the distance there is the
 * Poisson solve's smooth continuation; raise time_factor on such meshes. */
typedef struct df_geodesic df_geodesic;
typedef enum df_geodesic_boundary {
  DF_GEODESIC_BOUNDARY_AVERAGE = 0, /* mean of the Neumann and Dirichlet heat solutions */
  DF_GEODESIC_BOUNDARY_NEUMANN
} df_geodesic_boundary;
typedef struct df_geodesic_desc {
  const df_mesh *mesh;            /* triangles; copied where needed */
  double time_factor;             /* t / h^2, in (0, 1e4]; 0 means 1 */
  df_geodesic_boundary boundary;
} df_geodesic_desc;
typedef struct df_geodesic_report {
  double time_step;               /* t */
  double mean_edge;               /* h */
  size_t factor_nonzeros;         /* of the Cholesky factors together */
  size_t components;              /* connected components (each pinned at its first vertex for the Poisson solve) */
  size_t unreached;               /* run: vertices of components without a source (distance INFINITY) */
  double ms;                      /* wall time of the call */
} df_geodesic_report;
df_status df_geodesic_create(df_context *ctx, const df_geodesic_desc *desc, df_geodesic **out,
                             df_geodesic_report *report);
/* field_count distance fields: field f is the distance to the vertices
 * sources[source_offsets[f] .. source_offsets[f + 1]) (at least one,
 * each < vertex_count; repeats allowed), written to distances + f n
 * (n = vertex_count floats per field). A vertex in a connected component
 * holding none of a field's sources gets INFINITY there. */
df_status df_geodesic_run(df_geodesic *geodesic, uint32_t field_count, const uint32_t *source_offsets,
                          const uint32_t *sources, float *distances, df_geodesic_report *report);
void df_geodesic_destroy(df_geodesic *geodesic);

typedef enum df_weights_method {
  DF_WEIGHTS_NEAREST = 0,   /* 1 for the nearest handle (ties: the lower index), 0 elsewhere */
  DF_WEIGHTS_IDW,           /* Shepard: w_h = 1 / ((d_h / D)^p + eps), normalised; D the mesh's box diagonal */
  DF_WEIGHTS_HARMONIC,      /* L w = 0: cotan Laplacian */
  DF_WEIGHTS_BIHARMONIC,    /* L M^-1 L w = 0: M the lumped (Voronoi mixed) mass matrix */
  DF_WEIGHTS_TRIHARMONIC,   /* L M^-1 L M^-1 L w = 0 */
  DF_WEIGHTS_BBW,           /* bounded biharmonic: the biharmonic energy with 0 <= w <= 1 and sum_h w_h = 1 */
  DF_WEIGHTS_GEODESIC       /* Shepard's form of the heat-method geodesic distance to each handle's vertices */
} df_weights_method;

/* How the k-harmonic and BBW weights solve their systems. */
typedef enum df_weights_solver {
  DF_WEIGHTS_SOLVER_AUTO = 0, /* DIRECT, or CG when the factor does not fit in memory */
  DF_WEIGHTS_SOLVER_DIRECT,   /* a sparse Cholesky factor of the free block, on the host in double: exact, and
                                 every handle (every ADMM iteration's solve) one pass over it */
  DF_WEIGHTS_SOLVER_CG        /* the context's backend's multigrid-preconditioned CG (the device's on OpenCL),
                                 three handles at a time, to `tolerance` */
} df_weights_solver;

/* Weights for every vertex of `mesh` and every handle, row-major
 * (vertex_count x handle_count floats). d_h is the distance from the
 * vertex to handle h's nearest segment.
 *
 * NEAREST and IDW are one device kernel over vertices x segments (any
 * vertex set: faces are not read). They are rigid-motion and scale
 * invariant, sum to 1 and are positive (IDW).
 *
 * The k-harmonic methods need a triangle mesh whose every edge has at most
 * two faces and every vertex a face. They fix w = 1 on each handle's
 * vertices and 0 there for the other handles, and minimise the k-th
 * order energy elsewhere: one solve of Q_ff W_f = -Q_fc W_c per handle, by
 * `solver` (a sparse Cholesky factor by default; CG on the context's
 * backend on request). A point handle fixes its nearest vertex; a
 * handle with segments fixes the vertices nearer to it than to any other
 * handle whose closest point on its nearest segment is not within
 * joint_margin x the segment's length of an end that another handle's
 * segment shares (a joint: the weights blend there), and, when that claims
 * none, the free vertex nearest to it. Two point handles nearest to one
 * vertex, or a connected component without a fixed vertex, are
 * DF_ERR_INVALID_ARGUMENT naming them. Such weights sum to 1 up to the solver's tolerance (the
 * report has the largest deviation); bi- and triharmonic ones may be
 * negative and exceed 1 (they are not clamped: df_weights_prune does that
 * for skinning).
 *
 * BBW (Jacobson, Baran, Popovic & Sorkine 2011) minimises the biharmonic
 * energy with the same fixed vertices under 0 <= w <= 1 and the partition
 * of unity, by ADMM (docs/algorithms.md): each iteration solves
 * (Q_FF + rho M_F) W = rho M_F (Z - U) - Q_FC W_C for every handle by
 * `solver` (the matrix factored, or its multigrid built, once per rho),
 * then projects each vertex's row onto the probability simplex. The
 * weights returned are the projected rows: bounds and partition of unity
 * hold to rounding; the report gives the iterations, the relative primal
 * and dual residuals, and how far the unprojected iterate still violates
 * them. DF_ERR_NOT_CONVERGED when max_iterations ends above tolerance
 * (the weights are still written, feasible).
 *
 * GEODESIC fixes the same vertices as the k-harmonic methods (needing the
 * same surface; not on tets) and gives each other vertex Shepard's weights
 * w_h = 1 / ((g_h / D)^p + eps), normalised, where g_h is the heat-method
 * distance (df_geodesic, boundary AVERAGE, time_factor 1) to handle h's
 * fixed vertices along the surface rather than through space: an arm
 * next to the torso is not weighed by the torso's bones. */
typedef struct df_weights_desc {
  const df_mesh *mesh;
  const df_weight_handles *handles;
  df_weights_method method;
  double power;         /* IDW: p > 0; 0 means 2 */
  double epsilon;       /* IDW: > 0; 0 means 1e-6 */
  double joint_margin;  /* k-harmonic segment handles, in [0, 0.5); 0 means 0.25 */
  double tolerance;     /* k-harmonic with CG: relative residual of each solve; 0 means 1e-7. BBW: of the
                           ADMM residuals; 0 means 1e-4 */
  int max_iterations;   /* BBW: ADMM iterations; 0 means 1000 */
  const df_tetmesh *tets; /* instead of mesh (then NULL): a volume, with the tets' cotan Laplacian and
                             lumped mass (df_tetmesh_laplacian); every vertex must be in a tet */
  df_weights_solver solver; /* k-harmonic and BBW; 0: AUTO */
} df_weights_desc;

typedef struct df_weights_report {
  size_t fixed_vertices;     /* k-harmonic: vertices with fixed weights */
  uint32_t fewest_fixed;     /* k-harmonic: the fewest vertices one handle fixes */
  int solver_iterations;     /* k-harmonic, BBW: the most CG iterations of a solve (0: the direct solver) */
  double solver_residual;    /* k-harmonic: the largest true relative residual; BBW: of its CG solves, or with
                                the direct solver of the last W step */
  double energy;             /* k-harmonic, BBW: sum_h w_h^T Q w_h / 2 over all vertices */
  int outer_iterations;      /* BBW: ADMM iterations */
  double primal_residual;    /* BBW: |W - Z|_M / max(|W|_M, |Z|_M) at the end */
  double dual_residual;      /* BBW: rho |Z - Z_prev|_M / |rho U|_M at the end */
  double violation;          /* BBW: the unprojected iterate's largest bound or partition violation */
  double rho;                /* BBW: the penalty at the end */
  double min_weight, max_weight;
  double partition_error;    /* max over vertices of |sum_h w - 1| */
  double ms;                 /* wall time */
} df_weights_report;

df_status df_weights(df_context *ctx, const df_weights_desc *desc, float *weights, df_weights_report *report);

/* The vertex nearest to each handle (handle_count entries; ties: the lower
 * vertex) and its distance (may be NULL): where a k-harmonic point handle
 * is fixed. */
df_status df_weight_handles_snap(df_context *ctx, const df_mesh *mesh, const df_weight_handles *handles,
                                 uint32_t *vertices, float *distances);

/* Weights for real-time skinning: each vertex keeps its `influences`
 * largest weights (negative ones clamped to 0 first; ties: the lower
 * handle), renormalised to sum 1, then optionally quantised as glTF's
 * normalised unsigned bytes / shorts with the integers summing exactly to
 * 255 / 65535 (largest remainders round up). joints / weights receive
 * vertex_count x influences entries (weights dequantised: what a viewer
 * reads); slots past the handle count get joint 0, weight 0. A vertex
 * whose weights are all <= 0 gets weight 1 on its largest one. With
 * rest_positions and pose (handle_count 3x4 row-major matrices) set, the
 * report has the max and RMS distance between LBS with the dense weights
 * and with the kept ones in that pose. */
typedef enum df_weights_quantise { DF_QUANTISE_NONE = 0, DF_QUANTISE_UNORM8, DF_QUANTISE_UNORM16 } df_weights_quantise;
typedef struct df_weights_prune_desc {
  size_t vertex_count;
  uint32_t handle_count;
  const float *weights;          /* vertex_count x handle_count */
  uint32_t influences;           /* 1..8 */
  df_weights_quantise quantise;
  const float *rest_positions;   /* vertex_count x 3, or NULL */
  const float *pose;             /* handle_count x 12, or NULL */
} df_weights_prune_desc;
typedef struct df_weights_prune_report {
  double max_dropped;            /* the largest weight mass dropped at a vertex (before renormalising) */
  double max_error, rms_error;   /* the pose's position error (0 without a pose) */
} df_weights_prune_report;
df_status df_weights_prune(df_context *ctx, const df_weights_prune_desc *desc, uint16_t *joints, float *weights,
                           df_weights_prune_report *report);

/* Weights and bones from examples: skinning decomposition (Le & Deng
 * 2012, SSDR; docs/algorithms.md). Given a rest mesh and example meshes
 * in correspondence, finds `bones` rigid transforms per example and
 * sparse weights (at most `influences` per vertex, >= 0, summing to 1)
 * minimising sum_e sum_i |sum_b w_ib T_eb p_i - v_ei|^2, alternating a
 * weight step (per vertex: NNLS over the `candidates` bones that fit it
 * best alone, with sum w = 1 as a heavily weighted row; the largest
 * `influences` kept and solved again) and a transform step (per example,
 * bone by bone: weighted Procrustes against what the other bones leave),
 * from bones initialised by clustering vertex trajectories. Stops after
 * `iterations` or when an iteration lowers the RMS by less than 1e-7 of
 * it. Solved in double: the weight step and the per-iteration error run on
 * the device where it has doubles (cl_khr_fp64; report.on_device), the
 * rest (and, on other devices and the reference backend, everything) on
 * the worker threads, the result not depending on their count; the two
 * executors agree to rounding (test_fitskin). The reported error is that of the fitted
 * rig posed by LBS on the context's backend (the device's float kernel on
 * OpenCL), so it is what a renderer would show. The rest pose is not one
 * of the examples unless passed as one. Bones no vertex ends up on get
 * identity transforms (report.empty_bones). */
#define DF_FIT_SKIN_MAX_BONES 1024u
#define DF_FIT_SKIN_MAX_EXAMPLES 4096u
#define DF_FIT_SKIN_DEFAULT_INFLUENCES 4u
#define DF_FIT_SKIN_DEFAULT_ITERATIONS 30u
#define DF_FIT_SKIN_MAX_CANDIDATES 32u
typedef struct df_fit_skin_desc {
  size_t vertex_count;
  uint32_t example_count;       /* 1..DF_FIT_SKIN_MAX_EXAMPLES */
  const float *rest;            /* vertex_count x 3 */
  const float *examples;        /* example_count x vertex_count x 3 */
  uint32_t bones;               /* 1..DF_FIT_SKIN_MAX_BONES, at most vertex_count */
  uint32_t influences;          /* 1..8, at most bones; 0: DF_FIT_SKIN_DEFAULT_INFLUENCES (or bones) */
  uint32_t iterations;          /* 0: DF_FIT_SKIN_DEFAULT_ITERATIONS */
  uint32_t candidates;          /* bones tried per vertex, influences..32; 0: min(bones, max(2 influences, 8)) */
} df_fit_skin_desc;
typedef struct df_fit_skin_output {
  float *transforms;            /* example_count x bones x 12 (3x4 row-major, rest -> example), required */
  uint16_t *joints;             /* vertex_count x influences, required (unused slots: 0 with weight 0) */
  float *weights;               /* vertex_count x influences, required, by weight descending */
  float *heads;                 /* bones x 3: each bone's weighted rest centroid, or NULL */
  float *example_rms;           /* example_count, or NULL */
  float *example_max;           /* example_count, or NULL */
} df_fit_skin_output;
typedef struct df_fit_skin_report {
  uint32_t iterations;          /* alternations run */
  uint32_t empty_bones;
  double rms, max;              /* over every example, as LBS on the context's backend poses the fit */
  double solver_rms;            /* the fit's own RMS, in double */
  double initial_rms;           /* the clustered start's (one bone per vertex) */
  double extent;                /* the rest mesh's bounding-box diagonal: rms / extent is scale-free */
  double ms;
  uint32_t on_device;           /* 1: the weight steps and errors ran on the device, 0: on the host */
} df_fit_skin_report;
df_status df_fit_skin(df_context *ctx, const df_fit_skin_desc *desc, const df_fit_skin_output *out,
                      df_fit_skin_report *report);

/* ------------------------------------------------------------------- glTF */

/* A glTF 2.0 asset loaded for posing (docs/gltf.md has the conventions).
 * Loading parses the file with tinygltf and then checks everything posing
 * reads: every index, every accessor against its bufferView and every
 * bufferView against its buffer (overflow-safe), component types, sparse
 * indices, finite values, the node hierarchy (no cycles, one parent),
 * skins, morph targets and animation samplers. A problem fails the load
 * with a message naming the element and the offending numbers, e.g.
 * "accessor 12: byteOffset + stride*(count-1) + 12 = 4100 exceeds
 * bufferView 3 length 4096". Things that are legal but lossy are kept as
 * warnings (df_gltf_warning).
 *
 * The instance keeps a current pose: node transforms and morph weights,
 * the file's rest values at load, replaced by df_gltf_animate. df_gltf_pose
 * then morphs, skins and places every draw in world space. Not thread-safe
 * per instance; separate instances are independent. */
typedef struct df_gltf df_gltf;

/* Loads a .gltf (embedded or external buffers) or .glb file. Failures:
 * DF_ERR_IO (missing file, invalid JSON, truncated or garbled .glb, missing
 * external buffer), DF_ERR_INVALID_ARGUMENT (a bad index or count),
 * DF_ERR_BUFFER_TOO_SMALL (a range past its bufferView / buffer),
 * DF_ERR_SIZE_OVERFLOW, DF_ERR_NON_FINITE, DF_ERR_JOINT_INDEX,
 * DF_ERR_UNSUPPORTED (an extension marked required that libdeform does not
 * implement, e.g. Draco or meshopt compression). */
df_status df_gltf_read(df_context *ctx, const char *path, df_gltf **out);

/* The same from memory: JSON or .glb (by the "glTF" magic). External URIs
 * resolve against base_dir; with base_dir NULL no file is ever opened. */
df_status df_gltf_read_memory(df_context *ctx, const void *data, size_t size, const char *base_dir,
                              df_gltf **out);

/* What a glTF load trusts, for files from elsewhere. df_gltf_read and
 * df_gltf_read_memory use the defaults (every field 0).
 * - External files: a buffer or image uri (percent-decoded) must name a
 *   file inside the asset's folder: an absolute path, a URI scheme other
 *   than data:, a '..' component or a symbolic link leading out is
 *   DF_ERR_IO naming the uri, unless flags has DF_GLTF_ALLOW_OUTSIDE_PATHS.
 * - JSON: at most max_json_bytes (the .gltf file, or a .glb's JSON chunk)
 *   and max_json_depth nested arrays / objects, checked by a scan of our
 *   own before tinygltf's recursive parser sees it (DF_ERR_IO naming the
 *   byte offset).
 * - Decoded data: an accessor without a bufferView (zeros, or sparse) may
 *   not have more elements than the largest one the file's buffers back,
 *   and all accessors decoded together (8 bytes per component while
 *   decoding) may not exceed max_decoded_bytes (DF_ERR_LIMIT naming the
 *   accessor and the sizes). */
#define DF_GLTF_ALLOW_OUTSIDE_PATHS 1u
#define DF_GLTF_DEFAULT_MAX_JSON_BYTES ((uint64_t)256 << 20)
#define DF_GLTF_DEFAULT_MAX_JSON_DEPTH 128u
#define DF_GLTF_DEFAULT_MAX_DECODED_BYTES ((uint64_t)4 << 30)
typedef struct df_gltf_read_options {
  uint32_t flags;             /* DF_GLTF_ALLOW_OUTSIDE_PATHS */
  uint32_t max_json_depth;    /* 0: DF_GLTF_DEFAULT_MAX_JSON_DEPTH */
  uint64_t max_json_bytes;    /* 0: DF_GLTF_DEFAULT_MAX_JSON_BYTES */
  uint64_t max_decoded_bytes; /* 0: DF_GLTF_DEFAULT_MAX_DECODED_BYTES */
} df_gltf_read_options;

/* df_gltf_read / df_gltf_read_memory with options (NULL: the defaults). */
df_status df_gltf_read_with(df_context *ctx, const char *path, const df_gltf_read_options *options, df_gltf **out);
df_status df_gltf_read_memory_with(df_context *ctx, const void *data, size_t size, const char *base_dir,
                                   const df_gltf_read_options *options, df_gltf **out);
void df_gltf_destroy(df_gltf *gltf);

typedef struct df_gltf_info {
  int32_t scene;             /* the scene used: `scene`, else 0; -1 when the file has none (all root nodes) */
  uint32_t node_count, mesh_count, skin_count, animation_count, material_count, scene_count;
  size_t draw_count;         /* (node, primitive) pairs drawn by the scene */
  size_t vertex_count;       /* summed over draws */
  size_t triangle_count;     /* summed over draws (strips and fans as triangles) */
  size_t warning_count;
} df_gltf_info;

df_status df_gltf_get_info(const df_gltf *gltf, df_gltf_info *info);

/* Warning i (< warning_count), e.g. "mesh 0 primitive 1: mode LINES: vertices posed, no faces". */
const char *df_gltf_warning(const df_gltf *gltf, size_t i);

/* One draw: a primitive instanced by a node of the scene. positions /
 * normals point at the result of the last df_gltf_pose (world space; NULL
 * before the first pose; normals NULL when the primitive has none) and stay
 * valid until the next pose or destroy. */
typedef struct df_gltf_draw {
  uint32_t node, mesh, primitive;
  int32_t skin;              /* -1: not skinned */
  const char *node_name, *mesh_name;
  size_t vertex_count, triangle_count;
  uint32_t influences;       /* 4 per JOINTS_n / WEIGHTS_n set; 0 unskinned */
  uint32_t joint_count;      /* of the skin */
  uint32_t morph_targets;
  const float *positions;    /* vertex_count x 3 */
  const float *normals;      /* vertex_count x 3 or NULL */
  const uint32_t *triangles; /* triangle_count x 3 */
} df_gltf_draw;

df_status df_gltf_get_draw(const df_gltf *gltf, size_t draw, df_gltf_draw *out);

/* Name of morph target `target` of `mesh` from the mesh's extras.targetNames
 * ("" when the file names none). */
const char *df_gltf_target_name(const df_gltf *gltf, uint32_t mesh, uint32_t target);

/* A draw's rest (unmorphed, unskinned, mesh-space) positions and normals
 * (NULL when absent), vertex_count x 3; and morph target `target`'s dense
 * deltas (sparse accessors expanded; NULL when the target has no such
 * attribute). Valid while the df_gltf lives. */
df_status df_gltf_draw_rest(const df_gltf *gltf, size_t draw, const float **positions, const float **normals);
df_status df_gltf_draw_target(const df_gltf *gltf, size_t draw, uint32_t target, const float **positions,
                              const float **normals);

/* A skinned draw's influences as loaded (vertex_count x influences joint
 * indices into the skin and weights), the skin's joint nodes, and with
 * mats non-NULL the current pose's joint matrices global(joint) x
 * inverseBind (joint_count x 12), as df_gltf_pose uses them. */
typedef struct df_gltf_skin_data {
  uint32_t influences, joint_count;
  const uint16_t *joints;
  const float *weights;
  const uint32_t *joint_nodes;
} df_gltf_skin_data;
df_status df_gltf_draw_skin(const df_gltf *gltf, size_t draw, df_gltf_skin_data *out, float *mats);

/* The rotation of a node's current local transform (x, y, z, w): its
 * normalised `rotation` for TRS nodes (whatever the signs of its scale),
 * the rotation factor of the matrix's polar decomposition for matrix
 * nodes (a mirror stays in the stretch; of equally good rotations the one
 * closest to the identity). */
df_status df_gltf_node_rotation(const df_gltf *gltf, uint32_t node, float q[4]);
/* Replaces only that rotation: translation and scale (signs, shear of a
 * matrix node) are kept. q is normalised. */
df_status df_gltf_set_node_rotation(df_gltf *gltf, uint32_t node, const float q[4]);

/* The node named `key`, else the node whose index `key` spells. */
df_status df_gltf_find_node(const df_gltf *gltf, const char *key, uint32_t *node);

/* A triangle mesh with dense morph targets, written as .gltf / .glb (one
 * node, its default weights; names in the mesh's extras.targetNames),
 * through a temporary file. */
typedef struct df_morph_mesh {
  const char *name;            /* NULL: "mesh" */
  size_t vertex_count, triangle_count;
  const float *positions;      /* vertex_count x 3 */
  const uint32_t *triangles;   /* triangle_count x 3 */
  uint32_t target_count;
  const float *targets;        /* target_count x vertex_count x 3 position deltas */
  const char *const *target_names; /* target_count or NULL */
  const float *weights;        /* default weights, target_count or NULL (0) */
} df_morph_mesh;
df_status df_morph_mesh_write_gltf(df_context *ctx, const char *path, const df_morph_mesh *mesh);
/* Frees the arrays of a morph mesh the library made (df_face_synthetic's)
 * and zeroes it; NULL-safe. */
void df_morph_mesh_free(df_morph_mesh *mesh);

/* The skeleton of skin `skin` for rigging (df_weights): its joints in the
 * skin's order, named by their nodes ("node_K", K the node's index, when
 * unnamed), each
 * parented to its nearest ancestor node that is a joint of the same skin
 * (-1 when none). Heads: by default each joint's world position in the
 * current pose (the file's rest pose right after loading), the space of
 * df_gltf_posed_mesh; with DF_SKELETON_BIND_SPACE the translation of the
 * inverse of its inverse bind matrix, the space of the mesh's own
 * positions (df_gltf_draw_rest; the origin for every joint of a skin
 * without inverse bind matrices). */
#define DF_SKELETON_BIND_SPACE 1u
df_status df_gltf_skeleton(const df_gltf *gltf, uint32_t skin, uint32_t flags, df_skeleton *out);

/* A triangle mesh bound to a skeleton, written as .gltf / .glb through a
 * temporary file: one mesh node with the skin, the joints as nodes (each
 * translated from its parent's head to its own, no rotation: the rest
 * pose is the identity pose), inverse bind matrices translate(-head),
 * JOINTS_0 / WEIGHTS_0 (and _1 past 4 influences; unused slots joint 0,
 * weight 0). With joint_rest the joints' rest transforms are those instead
 * (the mesh, in world space, then binds to the joints' rest globals), and
 * animations are written as channels of the joints. */
typedef struct df_skinned_mesh {
  const char *name;              /* NULL: "mesh" */
  size_t vertex_count, triangle_count;
  const float *positions;        /* vertex_count x 3, the rest pose */
  const float *normals;          /* vertex_count x 3, or NULL */
  const uint32_t *triangles;     /* triangle_count x 3 */
  uint32_t influences;           /* 1..8 */
  const uint16_t *joints;        /* vertex_count x influences, below the joint count */
  const float *weights;          /* vertex_count x influences, >= 0, each vertex summing to 1 (1e-3) */
  df_weights_quantise quantise;  /* WEIGHTS_n as floats, or normalised bytes / shorts (rounded) */
  const df_skeleton *skeleton;
  const float *joint_rest;       /* joint_count x 10 local TRS (df_gltf_retarget_rest), or NULL: translations
                                    between heads; the inverse bind matrices invert the joints' rest globals */
  uint32_t animation_count;      /* written as animations of the joints' TRS (LINEAR) */
  const struct df_skinned_animation *animations;
} df_skinned_mesh;
df_status df_skinned_mesh_write_gltf(df_context *ctx, const char *path, const df_skinned_mesh *mesh);

/* Retargeting a skeleton onto an animated asset by joint name, for
 * df_skinned_mesh_write_gltf: each joint of `skeleton` whose name is a
 * node's name in `gltf` (or is "node_K" for an unnamed node K) takes that
 * node's world transform;
 * the others keep their rest offset from their parent (a root: its head,
 * unrotated). rest receives joint_count x 10 floats, each joint's local
 * translation, rotation (x, y, z, w) and scale in the file's rest pose
 * (df_gltf_reset_pose is applied), through a polar decomposition of the
 * local matrix (a shear is lost; a mirror stays in the scale); *matched
 * (may be NULL) the joints found. */
df_status df_gltf_retarget_rest(df_gltf *gltf, const df_skeleton *skeleton, float *rest, uint32_t *matched);

/* An animation sampled at every key time of its samplers (merged; at most
 * DF_RETARGET_MAX_KEYS, else that many evenly spaced) as the same local
 * TRS per joint. Free with df_skinned_animation_free. */
#define DF_RETARGET_MAX_KEYS 4096u /* 1024 joints x 4096 keys x 10 floats: 160 MB at most */
typedef struct df_skinned_animation {
  char *name;
  uint32_t key_count;
  float *times; /* key_count, increasing */
  float *poses; /* key_count x joint_count x 10 */
} df_skinned_animation;
df_status df_gltf_retarget_animation(df_gltf *gltf, const df_skeleton *skeleton, uint32_t animation,
                                     df_skinned_animation *out);
void df_skinned_animation_free(df_skinned_animation *animation);

typedef struct df_gltf_animation_info {
  const char *name;   /* "" when unnamed */
  double start, end;  /* seconds: smallest and largest key time of its samplers */
  uint32_t channels, samplers;
} df_gltf_animation_info;

df_status df_gltf_get_animation(const df_gltf *gltf, uint32_t animation, df_gltf_animation_info *out);

/* Finds an animation by name, or by index when `key` is a decimal number.
 * DF_ERR_INVALID_ARGUMENT (message lists the names) when none matches. */
df_status df_gltf_find_animation(const df_gltf *gltf, const char *key, uint32_t *animation);

/* Puts the pose back to the file's node TRS / matrices and morph weights
 * (node weights, else mesh weights, else 0). */
df_status df_gltf_reset_pose(df_gltf *gltf);

/* Resets the pose, then applies every channel of `animation` sampled at
 * `time` seconds (clamped to each sampler's key range; STEP, LINEAR with
 * shortest-path slerp for rotations, CUBICSPLINE with rotations
 * normalised). */
df_status df_gltf_animate(df_gltf *gltf, uint32_t animation, double time);

/* Sets a node's local transform (overrides TRS or matrix) / a node's morph
 * weights (count must equal its mesh's target count). */
df_status df_gltf_set_node_trs(df_gltf *gltf, uint32_t node, const float t[3], const float r[4], const float s[3]);
df_status df_gltf_set_node_weights(df_gltf *gltf, uint32_t node, const float *weights, uint32_t count);

/* The current pose's local and global (world) transforms of a node, 3x4
 * row-major; either pointer may be NULL. */
df_status df_gltf_node_transform(const df_gltf *gltf, uint32_t node, float local[12], float global[12]);

/* Morph weights of the current pose for `node` (count = its mesh's
 * targets; *count 0 when it has none). Points into the instance. */
df_status df_gltf_node_weights(const df_gltf *gltf, uint32_t node, const float **weights, uint32_t *count);

/* Poses every draw: morph targets (POSITION / NORMAL / TANGENT deltas,
 * morphed normals renormalised), then skinning with `method` on the
 * context's backend with joint matrices global(joint) * inverseBind (the
 * world-space form of the spec's inverse(global(mesh node)) * global(joint)
 * * inverseBind; the skinned node's own transform is ignored), or, unskinned,
 * the node's global transform. Results: df_gltf_get_draw. DF_SKIN_COR
 * computes each skinned draw's centers (df_skin_cor_centers, default
 * options, its triangles) at its first CoR pose, from the rest shape of
 * that pose (morphed, when morph weights are set then), and keeps them.
 * DF_SKIN_DM sets delta mush up likewise (defaults, uniform weights); its
 * deltas follow the morphed rest shape every frame. DF_SKIN_DDM sets
 * direct delta mush up likewise; a morphed rest shape re-runs its
 * precompute every frame (slow: prefer DM on morphing draws). */
df_status df_gltf_pose(df_gltf *gltf, df_skin_method method);

/* CoR centers of skinned draw `draw` (vertex_count x 3, in the draw's
 * mesh space), computed from its unmorphed rest mesh with the default
 * sigma and epsilon at its first DF_SKIN_COR pose: *centers is NULL
 * before that. Valid while the df_gltf lives. A cache (deform skin
 * --cor-cache) gives them back with df_gltf_set_cor_centers before the
 * first CoR pose, which then uses them instead of computing. */
df_status df_gltf_cor_centers(const df_gltf *gltf, size_t draw, const float **centers);
df_status df_gltf_set_cor_centers(df_gltf *gltf, size_t draw, const float *centers);

/* The last pose as one triangle mesh (all draws concatenated, world
 * space; normals when every draw has them). Free with df_mesh_free. */
df_status df_gltf_posed_mesh(const df_gltf *gltf, df_mesh *out);

/* Writes the asset as it was read (.gltf or .glb by the extension, through
 * a temporary file), with every drawn primitive's POSITION (and NORMAL,
 * where the primitive has normals and `normals` is given) replaced by
 * deformed world-space data laid out as df_gltf_posed_mesh gives it (all
 * draws concatenated). The data are taken back into each primitive's mesh
 * space through the last df_gltf_pose: the node's global transform, or for
 * a skinned draw each vertex's LBS blend of that pose's joint matrices, and
 * the pose's morph displacement taken off (the targets' deltas are kept).
 * A mesh drawn by several nodes is copied per node, so each instance
 * keeps its own deformation. TANGENT is dropped (viewers compute
 * MikkTSpace tangents when none are given). Materials, textures, UVs,
 * colours, skins, animations and extensions are kept; images outside the
 * binary buffer are embedded as data URIs, so the output stands on its own
 * wherever it is written (a df_gltf keeps the bytes it was read from for
 * this). DF_ERR_NON_FINITE for NaN / Inf input,
 * DF_ERR_INVALID_ARGUMENT before any pose or where a vertex's transform is
 * singular. */
df_status df_gltf_write_deformed(const df_gltf *gltf, const char *path, const float *positions, const float *normals);

/* Collects posed frames and writes them as one glTF. */
typedef struct df_gltf_writer df_gltf_writer;

df_status df_gltf_writer_create(df_context *ctx, df_gltf_writer **out);
void df_gltf_writer_destroy(df_gltf_writer *w);

/* Copies the last pose of `gltf` (every draw) as a frame shown at `time`. */
df_status df_gltf_writer_add_frame(df_gltf_writer *w, const df_gltf *gltf, double time);

/* Writes .gltf (JSON, buffers as base64 data URIs) or .glb (by extension)
 * through a temporary file renamed into place. Positions, normals and
 * indices are written, one node per draw; materials, textures and UVs are
 * not (dropped; df_gltf_write_deformed keeps them for one asset with new
 * geometry). With one frame the file is that static pose; with several
 * each frame is its own set of nodes, shown during its time by a STEP scale
 * animation (scale 1 in its frame, 0 otherwise), so a viewer plays the
 * sequence. */
df_status df_gltf_writer_write(df_gltf_writer *w, const char *path);

/* Pure animation sampling, as df_gltf_animate uses it. `times`: key_count
 * increasing key times; `values`: key_count x comps floats (x 3 for
 * CUBICSPLINE: in-tangent, value, out-tangent per key); `rotation` selects
 * quaternion slerp (comps must be 4). interpolation: 0 LINEAR, 1 STEP,
 * 2 CUBICSPLINE. Writes comps floats to out. */
typedef enum df_interpolation { DF_INTERP_LINEAR = 0, DF_INTERP_STEP, DF_INTERP_CUBICSPLINE } df_interpolation;
df_status df_anim_sample(df_interpolation interpolation, const float *times, size_t key_count, const float *values,
                         uint32_t comps, int rotation, double time, float *out);

/* ------------------------------------------------------- facial rigs */

/* X(beta, theta) = X0 + sum_i beta_i B_i^ID + sum_j theta_j B_j^Exp
 * (identity and expression blendshapes, dense deltas), evaluated by
 * df_blendshapes on the context's backend. Expression channels carry
 * names, matched (case-insensitively) against ARKit's 52 blendshape names;
 * names that match none are kept, counted and reported. */
#define DF_ARKIT_COUNT 52
const char *df_arkit_name(uint32_t index); /* "eyeBlinkLeft" .. "tongueOut"; NULL past 51 */
/* *index = the ARKit index of `name` (case-insensitive); DF_ERR_INVALID_ARGUMENT
 * when it is not an ARKit name (*index then DF_ARKIT_COUNT). */
df_status df_arkit_find(const char *name, uint32_t *index);

typedef struct df_face_desc {
  size_t vertex_count;
  const float *base;                    /* vertex_count x 3 */
  uint32_t identity_count;
  const float *identity;                /* identity_count x vertex_count x 3 */
  uint32_t expression_count;
  const float *expressions;             /* expression_count x vertex_count x 3 */
  const char *const *expression_names;  /* expression_count, or NULL (all unnamed) */
} df_face_desc;

typedef struct df_face_info {
  size_t vertex_count;
  uint32_t identity_count, expression_count;
  const char *const *expression_names;  /* "" for unnamed */
  const int *arkit_index;               /* per expression: its ARKit index or -1 */
  uint32_t unknown_names, first_unknown;
} df_face_info;

typedef struct df_face df_face;

/* Two expressions with the same ARKit name: DF_ERR_INVALID_ARGUMENT. */
df_status df_face_create(df_context *ctx, const df_face_desc *desc, df_face **out);
/* From a glTF draw's morph targets: targets named "identity...", "id_..."
 * or "id:..." are identity channels, every other target an expression. */
df_status df_face_from_gltf(df_context *ctx, const df_gltf *gltf, size_t draw, df_face **out);
df_status df_face_get_info(const df_face *face, df_face_info *info);
typedef struct df_face_input {
  df_view identity;      /* identity_count floats (data NULL: all 0) */
  df_view expression;    /* expression_count floats (data NULL: all 0) */
} df_face_input;
typedef struct df_face_output {
  df_view_mut positions; /* vertex_count x 3 floats */
} df_face_output;
df_status df_face_run(df_face *face, const df_face_input *in, const df_face_output *out);
void df_face_destroy(df_face *face);

/* Fitting to tracked points Y (face tracking):
 *   min over beta, theta of  sum_l |X_v(l)(beta, theta) - Y_l|^2
 *                            + identity_regularization |beta|^2
 *                            + expression_regularization |theta|^2
 *   subject to 0 <= theta_j <= 1 and |beta_i| <= identity_bound,
 * over all vertices (landmarks NULL: Y has vertex_count points) or a
 * landmark subset (Y has landmark_count points, in the landmarks' order).
 * Solved on the host in double by projected Newton on the normal equations
 * (their Gram matrix is cached per landmark set, so tracking many frames
 * with one set costs one pass over the landmarks per frame); the fitted
 * face is evaluated on the device for the reported residual.
 * Fewer equations (3 x landmarks) than unknowns without regularization of
 * every channel, or a singular system: DF_ERR_INVALID_ARGUMENT. */
#define DF_FACE_DEFAULT_IDENTITY_BOUND 3.0
#define DF_FACE_FIT_DEFAULT_MAX_ITERATIONS 100
#define DF_FACE_FIT_DEFAULT_TOLERANCE 1e-10
#define DF_FACE_FIT_HOLD_IDENTITY 1u
typedef struct df_face_fit_options {
  const uint32_t *landmarks;         /* vertex indices, distinct; NULL: every vertex */
  size_t landmark_count;
  double identity_regularization;    /* >= 0 */
  double expression_regularization;  /* >= 0 */
  double identity_bound;             /* > 0; 0: DF_FACE_DEFAULT_IDENTITY_BOUND */
  uint32_t flags;                    /* DF_FACE_FIT_HOLD_IDENTITY: identity weights held at 0 (a bound of 0) */
  uint32_t max_iterations;           /* 0: DF_FACE_FIT_DEFAULT_MAX_ITERATIONS */
  double tolerance;                  /* projected gradient, relative; 0: DF_FACE_FIT_DEFAULT_TOLERANCE */
} df_face_fit_options;

typedef struct df_face_fit_report {
  uint32_t iterations;
  int converged;
  double rms;                        /* root mean square distance at the landmarks */
  uint32_t at_lower, at_upper;       /* unknowns on a bound */
  double ms;
} df_face_fit_report;

df_status df_face_fit(df_face *face, const float *target, const df_face_fit_options *options, float *identity,
                      float *expression, df_face_fit_report *report);

/* A synthetic face rig: a resolution x resolution grid on an ellipsoidal
 * cap, identity_count smooth identity fields and the 52 ARKit expressions
 * as localised bumps. With `mesh` non-NULL, its arrays (names
 * "identity_00".., then the ARKit names) are handed over for writing with
 * df_morph_mesh_write_gltf; free them with df_morph_mesh_free. */
typedef struct df_face_synthetic_options {
  uint32_t resolution;     /* grid side, 4..256 */
  uint32_t identity_count; /* 0..64 */
} df_face_synthetic_options;
df_status df_face_synthetic(df_context *ctx, const df_face_synthetic_options *options, df_face **out,
                            df_morph_mesh *mesh);

/* 3x4 row-major rotation by `angle` radians about the axis through `origin`
 * with direction `axis` (normalised inside). DF_ERR_INVALID_ARGUMENT for
 * NULL arrays, a zero axis or non-finite input (out untouched). */
df_status df_affine_rotation(float out[12], const float axis[3], float angle, const float origin[3]);

/* ------------------------------------------------------------------ bake */

/* Baking many assets x many frames to files (docs/bake.md has the manifest
 * format). A manifest lists jobs: a glTF animation, an SMPL-style body and
 * a pose file, or a face rig and an expression-weight file, each with a
 * frame range, a method and an output pattern ("out/walk_{frame:04}.obj").
 * Frames are cut into chunks (one job's consecutive frames, chunk_frames
 * of them): the unit a shard (chunk % N == I) or a Dask task runs, so an
 * asset is loaded and uploaded once per chunk.
 *
 * Every output is written through a temporary file (complete or absent),
 * and each job keeps a ledger, OUTPUT_FOLDER/NAME.done: per frame its file
 * name, size and 64-bit FNV-1a content hash, sorted by frame, rewritten
 * atomically under an flock so shards of one job may run at once. A frame
 * whose file exists with the recorded size and hash is skipped; one that
 * is missing, unrecorded or differs is baked again. The outputs and the
 * ledgers depend only on the manifest, the assets and the backend, not on
 * the shards or the order chunks ran in.
 *
 * Paths in the manifest are relative to its folder; an absolute path or a
 * '..' component is DF_ERR_IO naming the job unless flags has
 * DF_BAKE_ALLOW_OUTSIDE_PATHS. */
#define DF_BAKE_ALLOW_OUTSIDE_PATHS 1u
#define DF_BAKE_MAX_MANIFEST_BYTES (16u << 20)
#define DF_BAKE_MAX_JOBS 65536u
#define DF_BAKE_MAX_FRAMES 10000000u /* frame indices are below this */
#define DF_BAKE_DEFAULT_CHUNK_FRAMES 32u
#define DF_BAKE_MAX_CHUNK_FRAMES 4096u

typedef struct df_bake df_bake;

/* Reads and checks the manifest: its syntax, every field's type and range,
 * names (unique, [A-Za-z0-9_.-], 1..64 bytes), that each asset and pose /
 * weight file is a readable file, that output patterns have one {frame}
 * in the file name and a known extension, and that each output folder
 * exists or can be made in a writable folder. Nothing is written. A
 * failure names the manifest's line and the job. */
df_status df_bake_open(df_context *ctx, const char *manifest, uint32_t flags, df_bake **out);
void df_bake_destroy(df_bake *bake);

typedef struct df_bake_info {
  size_t job_count, chunk_count;
  uint64_t frame_count;         /* over every job */
} df_bake_info;
df_status df_bake_get_info(const df_bake *bake, df_bake_info *info);

typedef struct df_bake_chunk_info {
  size_t job;
  const char *job_name;         /* valid while the bake is */
  uint64_t first_frame, frame_count;
} df_bake_chunk_info;
df_status df_bake_get_chunk(const df_bake *bake, size_t chunk, df_bake_chunk_info *info);

/* The checks that need the assets: loads job `job`'s asset and sequence
 * and checks the animation exists, the frame range lies inside it (glTF:
 * last / fps at most the animation's duration plus one frame; body / face:
 * below the file's line count), each sequence line has the right count of
 * finite numbers, the betas / identity fit the model and the method suits
 * the asset. Run it for every job before baking (deform bake and the Dask
 * driver do) so that a bad job fails before any work starts. */
df_status df_bake_check_job(df_bake *bake, size_t job);

typedef struct df_bake_report {
  uint64_t written;             /* frames baked and written */
  uint64_t skipped;             /* frames whose output matched the ledger */
  uint64_t redone;              /* of written: an output was there but missing from the ledger or different */
  double ms;
} df_bake_report;
/* Bakes chunk `chunk` (df_bake_get_chunk), skipping frames the ledger
 * vouches for; the ledger is updated every 16 frames and at the end. The
 * asset stays loaded for the next chunk of the same job. */
df_status df_bake_run_chunk(df_bake *bake, size_t chunk, df_bake_report *report);

#ifdef __cplusplus
}
#endif
#endif
