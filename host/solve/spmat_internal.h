/* The device matrix and solver state shared by host/solve/'s files: the
 * matrix and its products (spmat.c), the solver kernels and reductions
 * (solver.c), the host passes in double (host_pass.c), the device
 * multigrid (amg_device.c) and the solves (cg3.c, cg1.c). Internal. */
#ifndef LIBDEFORM_SOLVE_SPMAT_INTERNAL_H
#define LIBDEFORM_SOLVE_SPMAT_INTERNAL_H

#include "solve/spmat.h"

struct df_spmat {
  df_context *ctx;
  size_t rows, cols, nnz, ell_width;
  cl_mem b_offsets, b_cols, b_vals, b_ell_cols, b_ell_vals;
  cl_mem b_x, b_y; /* rows/cols x float4 scratch */
  float *staging;  /* max(rows, cols) x float4, host side of the 3-rhs products */
  cl_kernel k_csr1, k_csr3, k_ell3;
  /* solver state (square matrices; created on the first solve) */
  cl_mem s_b, s_r, s_z, s_p, s_q, s_x2, s_dinv, s_partial, s_scal;
  cl_mem s_zero; /* padded float4 zeros, written once: a solve's d = 0 is a device copy */
  cl_kernel k_dot, k_init, k_alpha, k_beta, k_xr, k_p, k_pre, k_jacobi, k_padd;
  cl_kernel k_init1, k_alpha1, k_beta1; /* one right-hand side (df_spmat_solve1) */
  cl_kernel k_sell; /* its SpMV: sliced ELL, a slice (8 rows chunked, else 4) per work-item */
  cl_mem sell_off, sell_w, sell_cols, sell_vals;
  size_t slices;
  /* the kernel shape of the reductions: chunked (CPUs: a work-item sums
     DOT_CHUNK rows, no barriers) or work-groups of DOT_WG (a tree in local
     memory); DF_SPARSE_KERNEL=chunks|groups overrides the device's choice */
  int chunked;
  cl_kernel k_dotc, k_xrdot; /* dot3_chunk, cg_update_xr_dot */
  cl_kernel k_spmvdot, k_jacdot; /* csr_spmv3_dot, jacobi_sweep_dot: the chunked shape's fused passes */
  cl_kernel k_j0r;               /* jacobi0_residual3: a V-cycle's first smoothing and residual */
  /* multigrid (built on the first DF_SOLVE_PCG_AMG solve) */
  df_amg *amg;
  struct amg_dev {
    size_t n;
    cl_mem A[3], P[3], R[3]; /* offsets, columns, values; level 0's A is the matrix's own */
    cl_mem wdinv, b, x, t, r;
  } dl[DF_AMG_MAX_LEVELS];
  cl_mem c_inv[3];
  cl_mem s_scal2;
  /* the last x a 3-rhs solve returned and A x, in double (its final
     residual check computes it): a warm-started solve from that same x
     (ARAP's next global step) takes its initial residual from here
     instead of another host SpMV; have_last says whether they match (and
     that x was finite) */
  double *last_x, *last_ax;
  int have_last;
  /* a 3-rhs solve's host staging, kept between solves: the float4
     vectors (rows padded to DOT_WG, the padding zero: only the first rows
     x float4 are ever written) */
  float *h_buf;
  double *h_sums; /* residual3's per-block sums */
};

/* Residual replacement: the most restarts of a float CG from the true
 * residual computed in double (spmat.h, df_spmat_solve). */
#define DF_CG_MAX_RESTARTS 4

/* The reductions' work-group size and the chunked shape's rows per
 * work-item (kernels/sparse.cl's DOT_WG and CHUNK). */
#define DOT_WG 64
#define DOT_CHUNK 8


/* Read-only copies of host data; read-write device scratch otherwise. */
cl_mem df_sp_upload(df_spmat *m, size_t bytes, const void *host, cl_int *rc);
/* The solver's vectors, scalars and kernels (on the first solve). */
df_status df_sp_solver_setup(df_spmat *m, const df_csr *a);
/* At least one work-item (or group): the solver's kernels guard their rows,
 * and a reduction over no partials still writes its scalars. */
cl_int df_sp_launch(dfcl_runtime *q, cl_kernel k, size_t global, size_t local);
/* The partial sums of a . b over `rows` float4s into s_partial, in the
 * shape m->chunked picks; *count = how many partials. */
cl_int df_sp_dot_partials(df_spmat *m, dfcl_runtime *q, size_t rows, cl_mem *a, cl_mem *b, cl_uint *count);
/* `reduce` (init / alpha / beta) of the `count` partials in s_partial
 * into `target` (the CG scalars, or s_scal2 for a residual norm). */
cl_int df_sp_reduce_into(df_spmat *m, dfcl_runtime *q, cl_uint count, cl_kernel reduce, cl_mem *target);
/* dot3 of a and b into the partials, then reduce_into. */
cl_int df_sp_dot_into(df_spmat *m, dfcl_runtime *q, cl_mem *a, cl_mem *b, cl_kernel reduce, cl_mem *target);
/* The chunked shape's partial count for the solver's rows (a fused
 * kernel's launch size). */
cl_uint df_sp_chunks_of(const df_spmat *m);
/* dot_into the CG scalars s_scal. */
cl_int df_sp_dot_then(df_spmat *m, dfcl_runtime *q, cl_mem *a, cl_mem *b, cl_kernel reduce);
/* The recurrence's relative residual: max over the three systems of
 * sqrt(scal[c]) / bnorm[c], scal read from scal_buf. A blocking read. */
cl_int df_sp_read_scal(dfcl_runtime *q, cl_mem scal_buf, const double bnorm[3], double *rel);
/* read_scal of s_scal (r . z, as the last beta reduction left it) or,
 * with own_dot, of a dot r . r of its own into s_scal2. */
cl_int df_sp_read_residual(df_spmat *m, dfcl_runtime *q, int own_dot, const double bnorm[3], double *rel);
/* The multigrid hierarchy of `a` (the matrix m holds), on the device. */
df_status df_sp_amg_setup(df_spmat *m, const df_csr *a);
/* z = M^-1 r: one V(1,1)-cycle, the sequence of df_ref_amg_apply. With
 * dot non-NULL, in the chunked shape and with a level below the finest,
 * the finest level's last sweep also leaves the partials of r . z in
 * s_partial and *dot says how many; else *dot = 0 (the caller dots). */
cl_int df_sp_amg_cycle(df_spmat *m, dfcl_runtime *q, cl_mem *r0, cl_mem *z0, cl_uint *dot);
/* One pass over the rows for three right-hand sides in double, on the
 * host (the 3-rhs solves' initial residuals and true-residual checks):
 * with spmv, ax = A x first (the arithmetic of df_ref_csr_mul, each sum in
 * the same order), else ax is given (A x of this x, kept from the last
 * solve); then r = b - ax (b from b, or from the float4 rows b4 when b is
 * NULL), rn[c] = sum_i w_i r_ic^2 (w NULL: 1), r as float4 rows into r4
 * and bn[c] = sum_i w_i b_ic^2 where those are not NULL. A non-finite b,
 * or with probe a non-finite x, shows as a non-finite rn (without spmv
 * and probe x is not read). The rows run in blocks over the host threads
 * (df_parallel_blocks), each block's sums in `sums` (6 per block, the
 * solver's scratch), added in block order: the same bits for any thread
 * count. */
void df_sp_residual3(const df_csr *a, const double *b, const float *b4, const double *x, const double *w, int spmv,
                     int probe, double *ax, double rn[3], float *r4, double *bn, double *sums);
/* The relative residual of rn (squared norms) over the stopping scale:
 * the worst of the three, NaN counting as worst. */
double df_sp_worst_of(const double rn[3], const double scale[3]);
/* n rows of 3 doubles as float4 rows, the fourth 0. */
void df_sp_to_float4(const double *src, float *dst, size_t n);
/* x += d (the float4 correction) in double, and last = x, by blocks. */
void df_sp_add_correction(size_t rows, double *x, double *last, const float *d);

#endif
