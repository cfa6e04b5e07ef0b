/* Smoothed-aggregation algebraic multigrid (Vanek, Mandel & Brezina 1996),
 * the hierarchy and its V(1,1)-cycle in double (ref/amg.c). The device
 * cycle of host/solve/ uploads these levels and runs the same sequence of
 * operations; docs/algorithms.md, "Multigrid-preconditioned CG". */
#ifndef LIBDEFORM_REF_AMG_H
#define LIBDEFORM_REF_AMG_H

#include "sparse.h"

/* Per level the matrix, the prolongator P (to this level from the next),
 * R = P^T, and the Jacobi smoother's weights omega / a_ii; the coarsest
 * level's inverse, dense, as a full CSR matrix (so the device applies it
 * with the SpMV kernel). */
#define DF_AMG_MAX_LEVELS 12
typedef struct df_amg_level {
  df_ref_csr A, P, R; /* level 0's A is borrowed from the caller */
  double *wdinv;
} df_amg_level;
typedef struct df_amg {
  int levels;
  df_amg_level lv[DF_AMG_MAX_LEVELS];
  df_ref_csr coarse_inverse;
} df_amg;

/* Builds the hierarchy of a symmetric positive definite `a` (which must
 * outlive it). On failure *out is NULL and *where (may be NULL) says where. */
df_ref_code df_ref_amg_build(const df_ref_csr *a, df_amg **out, df_ref_where *where);
void df_amg_destroy(df_amg *amg);
/* z = M^-1 r, one V(1,1)-cycle, 3 interleaved right-hand sides, in double;
 * work: df_amg_work_size(amg) doubles. */
size_t df_amg_work_size(const df_amg *amg);
void df_ref_amg_apply(const df_amg *amg, const double *r, double *z, double *work);

#endif
