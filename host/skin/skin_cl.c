/* Skinning on OpenCL (kernels/skin_lbs.cl, kernels/skin_dqs.cl): the DQS
 * dominant-joint pairs, the per-frame joint tables, kernels per variant,
 * launch and strided read-back. */
#include "skin/skin_internal.h"
#include "ref/skin.h"
#include "ref/xform.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Distinct (dominant joint, joint) pairs over all influence slots, so the
 * host can flip each dual quaternion into its dominant joint's hemisphere
 * once per pair and frame instead of the kernel doing it per slot. More
 * than 65536 pairs (uint16 slot indices) leaves the kernel to do it. */
static df_status build_pairs(df_skin *s) {
  size_t cap = 16;
  size_t want = s->slot_count < 65537 ? s->slot_count : 65537;
  while (cap < 2 * want) cap *= 2;
  uint64_t *keys = malloc(sizeof(uint64_t) * cap);
  uint16_t *vals = malloc(sizeof(uint16_t) * cap);
  s->pair_slots = malloc(sizeof(uint16_t) * (s->slot_count ? s->slot_count : 1));
  s->pair_dominant = malloc(sizeof(uint16_t) * 65536);
  s->pair_joint = malloc(sizeof(uint16_t) * 65536);
  if (!keys || !vals || !s->pair_slots || !s->pair_dominant || !s->pair_joint) {
    free(keys);
    free(vals);
    return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "skin: out of memory building DQS joint pairs");
  }
  memset(keys, 0xff, sizeof(uint64_t) * cap); /* UINT64_MAX: empty (keys are below 2^32) */
  uint32_t count = 0;
  int overflow = 0;
  for (size_t v = 0; v < s->n && !overflow; ++v) {
    size_t b = s->csr ? s->offsets[v] : v * s->influences;
    size_t e = s->csr ? s->offsets[v + 1] : b + s->influences;
    uint16_t dom = s->joints[b];
    for (size_t k = b; k < e; ++k) {
      uint64_t key = ((uint64_t)dom << 16) | s->joints[k];
      size_t h = (size_t)((key * 0x9E3779B97F4A7C15ull) >> 40) & (cap - 1);
      while (keys[h] != UINT64_MAX && keys[h] != key) h = (h + 1) & (cap - 1);
      if (keys[h] != key) {
        if (count == 65536) {
          overflow = 1;
          break;
        }
        keys[h] = key;
        vals[h] = (uint16_t)count;
        s->pair_dominant[count] = dom;
        s->pair_joint[count] = s->joints[k];
        count++;
      }
      s->pair_slots[k] = vals[h];
    }
  }
  free(keys);
  free(vals);
  if (overflow) {
    free(s->pair_slots);
    s->pair_slots = NULL;
    s->pairs_state = -1;
    return DF_OK;
  }
  s->pair_count = count;
  s->pairs_state = 1;
  s->info.dqs_pairs = count;
  size_t need = 32 * (size_t)(count > s->joint_count ? count : s->joint_count);
  float *t = realloc(s->table, sizeof(float) * need);
  if (!t) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "skin: out of memory for %u DQS pairs", count);
  s->table = t;
  s->table_floats = need;
  cl_int rc = CL_SUCCESS;
  s->b_pair_slots = dfcl_buffer(s->ctx->cl, CL_MEM_READ_ONLY, s->slot_count * 2, s->pair_slots, &rc);
  if (rc != CL_SUCCESS) return df_skin_cl_fail(s, rc, "clCreateBuffer (DQS pair slots)");
  return DF_OK;
}

/* A 3x3 (row-major, double) and a translation as a float16 of columns. */
static void store_columns(float *dst, const double a[9], const double t[3]) {
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 3; ++r) dst[4 * c + r] = (float)a[3 * r + c];
    dst[4 * c + 3] = 0.0f;
  }
  for (int r = 0; r < 3; ++r) dst[12 + r] = t ? (float)t[r] : 0.0f;
  dst[15] = 0.0f;
}

/* Table entry p's joint: its pair's joint, or p itself when unpaired. */
static uint32_t entry_joint(const df_skin *s, uint32_t p) { return s->pairs_state == 1 ? s->pair_joint[p] : p; }

/* -1 when entry p's quaternion q (frame_dq's real part first) lies in the
 * other hemisphere from its pair's dominant joint's: the reference's test,
 * in double. */
static double entry_sign(const df_skin *s, uint32_t p, const double *q) {
  if (s->pairs_state != 1) return 1.0;
  const double *q0 = s->frame_dq + 8 * (size_t)s->pair_dominant[p];
  return q0[0] * q[0] + q0[1] * q[1] + q0[2] * q[2] + q0[3] * q[3] < 0.0 ? -1.0 : 1.0;
}

/* CoR's table (kernels/skin_cor.cl): per entry the joint's matrix as four
 * float4 columns whose w lanes hold the quaternion in its pair's
 * hemisphere (x y z w), then, two-phase, its scale/shear's columns. */
static uint32_t prepare_cor_table(df_skin *s, int variant, const float *mats) {
  const uint32_t J = s->joint_count;
  const int two_phase = variant == VARIANT_COR_TWO_PHASE;
  const size_t stride = two_phase ? 28 : 16;
  for (uint32_t j = 0; j < J; ++j) {
    double a[9], t[3], r[9];
    df_affine_split(mats + 12 * (size_t)j, a, t);
    if (two_phase) df_polar3(a, r, s->frame_scale + 9 * (size_t)j);
    else memcpy(r, a, sizeof r);
    df_quat_from_mat3(r, s->frame_dq + 8 * (size_t)j);
  }
  uint32_t entries = s->pairs_state == 1 ? s->pair_count : J;
  for (uint32_t p = 0; p < entries; ++p) {
    uint32_t j = entry_joint(s, p);
    const double *q = s->frame_dq + 8 * (size_t)j;
    const double sign = entry_sign(s, p, q);
    float *e = s->table + stride * p;
    double a[9], t[3];
    df_affine_split(mats + 12 * (size_t)j, a, t);
    store_columns(e, a, t);
    for (int i = 0; i < 4; ++i) e[4 * i + 3] = (float)(sign * q[i]);
    if (two_phase) {
      float cols[16];
      store_columns(cols, s->frame_scale + 9 * (size_t)j, NULL);
      memcpy(e + 16, cols, sizeof(float) * 12);
    }
  }
  return entries;
}

/* Fills the per-frame kernel tables; returns their entry count. */
static uint32_t prepare_tables(df_skin *s, int variant, const float *mats) {
  uint32_t J = s->joint_count;
  if (VARIANT_IS_COR(variant)) return prepare_cor_table(s, variant, mats);
  for (uint32_t j = 0; j < J; ++j) {
    double a[9], t[3], r[9];
    df_affine_split(mats + 12 * (size_t)j, a, t);
    if (variant == VARIANT_LBS) {
      store_columns(s->table + 16 * (size_t)j, a, t);
    } else if (variant == VARIANT_DQS_TWO_PHASE) {
      df_polar3(a, r, s->frame_scale + 9 * (size_t)j);
      df_dq_from_rigid(r, t, s->frame_dq + 8 * (size_t)j);
    } else {
      df_dq_from_rigid(a, t, s->frame_dq + 8 * (size_t)j);
    }
  }
  if (variant == VARIANT_LBS) return J;
  uint32_t entries = s->pairs_state == 1 ? s->pair_count : J;
  for (uint32_t p = 0; p < entries; ++p) {
    uint32_t j = entry_joint(s, p);
    const double *q = s->frame_dq + 8 * (size_t)j;
    const double sign = entry_sign(s, p, q);
    for (int i = 0; i < 8; ++i) s->table[8 * (size_t)p + i] = (float)(sign * q[i]);
    if (variant == VARIANT_DQS_TWO_PHASE) store_columns(s->scale_table + 16 * (size_t)p, s->frame_scale + 9 * (size_t)j, NULL);
  }
  return entries;
}

/* Grows a device buffer to at least `bytes`. */
static df_status ensure_buffer(df_skin *s, cl_mem *buf, size_t *cap, size_t bytes) {
  if (*buf && *cap >= bytes) return DF_OK;
  dfcl_mem_release(buf);
  cl_int rc = CL_SUCCESS;
  *buf = dfcl_buffer(s->ctx->cl, CL_MEM_READ_ONLY, bytes, NULL, &rc);
  *cap = bytes;
  if (rc != CL_SUCCESS) {
    *buf = NULL;
    *cap = 0;
    return df_skin_cl_fail(s, rc, "clCreateBuffer (per-frame joint table)");
  }
  return DF_OK;
}

/* DQS on CPU devices: VB (8) vertices per work-item, the quaternion tail
 * in float8 lanes (kernels/skin_common.clh, docs/perf.md); elsewhere, or
 * with DF_SKIN_KERNEL=vertex, a vertex per work-item. The context's shape
 * never changes, so the kernel slots need no key for it. */
static int block_of(const df_skin *s, int variant) {
  const int dqs = variant == VARIANT_DQS || variant == VARIANT_DQS_TWO_PHASE;
  return dqs && df_use_cpu_kernel(s->ctx, DF_SHAPE_SKIN, "vertex");
}

static df_status get_kernel(df_skin *s, int variant, int normals, int tangents, cl_kernel *out) {
  cl_kernel *slot = &s->kernels[variant][normals][tangents];
  if (*slot) {
    *out = *slot;
    return DF_OK;
  }
  char opts[256];
  snprintf(opts, sizeof opts,
           "-cl-std=CL1.2 -DINFLUENCES=%u -DHAS_NORMALS=%d -DHAS_TANGENTS=%d -DTWO_PHASE=%d -DPAIRED=%d -DBLOCK=%d",
           s->csr ? 0u : s->influences, normals, tangents,
           variant == VARIANT_DQS_TWO_PHASE || variant == VARIANT_COR_TWO_PHASE,
           variant != VARIANT_LBS && s->pairs_state == 1, block_of(s, variant));
  const char *file = variant == VARIANT_LBS ? "skin_lbs.cl" : VARIANT_IS_COR(variant) ? "skin_cor.cl" : "skin_dqs.cl";
  const char *names[3] = {"lanes.clh", "skin_common.clh", file}; /* lanes.clh: DQS's block form */
  char err[DF_CL_ERR_CAPACITY];
  cl_int rc = dfcl_kernel(s->ctx->cl, names, 3, opts,
                          variant == VARIANT_LBS ? "skin_lbs" : VARIANT_IS_COR(variant) ? "skin_cor" : "skin_dqs", slot,
                          err, sizeof err);
  if (rc != CL_SUCCESS) return df_cl_fail_err(s->ctx, rc, "skin", err);
  *out = *slot;
  return DF_OK;
}

df_status df_skin_launch(df_skin *s, int variant, const float *mats, int normals, int tangents, const cl_mem *out,
                         cl_event *ev) {
  df_status st;
  if (variant != VARIANT_LBS && s->pairs_state == 0 && (st = build_pairs(s))) return st;
  if (variant == VARIANT_DQS_TWO_PHASE && !s->scale_table) {
    uint32_t m = s->pair_count > s->joint_count ? s->pair_count : s->joint_count;
    if (!(s->scale_table = malloc(sizeof(float) * 16 * m)))
      return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "skin: out of memory for the scale table");
  }
  cl_kernel k;
  if ((st = get_kernel(s, variant, normals, tangents, &k))) return st;
  dfcl_runtime *rt = s->ctx->cl;
  const size_t need = 32 * (size_t)(s->pair_count > s->joint_count ? s->pair_count : s->joint_count);
  if (VARIANT_IS_COR(variant) && s->table_floats < need) { /* CoR: up to 32 floats per entry */
    float *t = realloc(s->table, sizeof(float) * need);
    if (!t) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "skin: out of memory for the CoR joint table");
    s->table = t;
    s->table_floats = need;
  }
  uint32_t entries = prepare_tables(s, variant, mats);
  size_t per = variant == VARIANT_LBS ? 64 : variant == VARIANT_COR ? 64 : variant == VARIANT_COR_TWO_PHASE ? 112 : 32;
  size_t tbytes = (size_t)entries * per, sbytes = (size_t)entries * 64;
  if ((st = ensure_buffer(s, &s->b_table, &s->b_table_size, tbytes))) return st;
  if (variant == VARIANT_DQS_TWO_PHASE && (st = ensure_buffer(s, &s->b_scale, &s->b_scale_size, sbytes))) return st;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, s->b_table, 0, 0, tbytes, s->table, &rc);
  if (variant == VARIANT_DQS_TWO_PHASE) dfcl_write(rt, s->b_scale, 0, 0, sbytes, s->scale_table, &rc);
  if (rc != CL_SUCCESS) return df_skin_cl_fail(s, rc, "clEnqueueWriteBuffer (joint data)");
  cl_mem slots = (variant != VARIANT_LBS && s->pairs_state == 1) ? s->b_pair_slots : s->b_joints;
  cl_mem o_pos = out ? out[0] : s->b_out_pos, o_nrm = out ? out[1] : s->b_out_nrm, o_tan = out ? out[2] : s->b_out_tan;
  dfcl_arg args[12];
  unsigned na = 0;
  args[na++] = DFCL_UINT(s->n);
  args[na++] = DFCL_MEM(s->b_pos);
  args[na++] = DFCL_MEM(slots);
  args[na++] = DFCL_MEM(s->b_weights);
  args[na++] = DFCL_MEM(s->b_table);
  args[na++] = DFCL_MEM(o_pos);
  if (VARIANT_IS_COR(variant)) args[na++] = DFCL_MEM(s->b_centers);
  if (s->csr) args[na++] = DFCL_MEM(s->b_offsets);
  if (normals) args[na++] = DFCL_MEM(s->b_nrm), args[na++] = DFCL_MEM(o_nrm);
  if (tangents) args[na++] = DFCL_MEM(s->b_tan), args[na++] = DFCL_MEM(o_tan);
  if (variant == VARIANT_DQS_TWO_PHASE) args[na++] = DFCL_MEM(s->b_scale);
  dfcl_set_args(k, args, na, &rc);
  if (rc != CL_SUCCESS) return df_skin_cl_fail(s, rc, "clSetKernelArg");
  if (s->ctx->local_size_bad)
    return df_fail(s->ctx, DF_ERR_INVALID_ARGUMENT, "DF_LOCAL_SIZE='%s': expected a work-group size 0..%d",
                   s->ctx->local_size_text, DF_MAX_LOCAL_SIZE);
  dfcl_launch(rt, k, block_of(s, variant) ? (s->n + 7) / 8 : s->n, s->ctx->local_size, ev, &rc);
  if (rc != CL_SUCCESS) return df_skin_cl_fail(s, rc, "launching the skin kernel");
  return DF_OK;
}

void df_skin_outs_bind(df_skin *s, const df_skin_output *o, int normals, int tangents, size_t ps, size_t nst,
                       size_t tst, dfcl_out out[3], cl_int *rc) {
  out[0] = (dfcl_out){.dev = s->b_out_pos, .dst = o->positions.data, .elem = 12, .rows = s->n, .stride = ps};
  out[1] =
      (dfcl_out){.dev = s->b_out_nrm, .dst = normals ? o->normals.data : NULL, .elem = 12, .rows = s->n, .stride = nst};
  out[2] = (dfcl_out){
      .dev = s->b_out_tan, .dst = tangents ? o->tangents.data : NULL, .elem = 16, .rows = s->n, .stride = tst};
  dfcl_outs_bind(s->ctx->cl, out, 3, rc);
}

df_status df_skin_run_opencl(df_skin *s, int variant, const float *mats, int normals, int tangents,
                            const df_skin_output *o, size_t ps, size_t nst, size_t tst) {
  dfcl_runtime *rt = s->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_out out[3];
  df_skin_outs_bind(s, o, normals, tangents, ps, nst, tst, out, &rc);
  if (rc != CL_SUCCESS) {
    dfcl_outs_release(out, 3);
    return df_skin_cl_fail(s, rc, "skinning run (output buffers)");
  }
  cl_event ev = NULL;
  const cl_mem mems[3] = {out[0].mem, out[1].mem, out[2].mem};
  df_status st = df_skin_launch(s, variant, mats, normals, tangents, mems, &ev);
  if (st) {
    dfcl_finish(rt, &rc);
    dfcl_outs_release(out, 3);
    return st;
  }
  dfcl_outs_finish(rt, out, 3, &rc);
  if (rc == CL_SUCCESS) s->info.last_kernel_ms = dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  if (rc != CL_SUCCESS) return df_skin_cl_fail(s, rc, "skinning run (kernel or read-back)");
  return DF_OK;
}
