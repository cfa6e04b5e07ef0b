/* Check mode for skinning: the reference next to every OpenCL run, the
 * worst vertex reported when they differ beyond the tolerances. */
#include "skin/skin_internal.h"
#include "ref/skin.h"
#include "ref/xform.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static double dist(const float *a, const float *b, int c) {
  double d2 = 0;
  for (int i = 0; i < c; ++i) d2 += ((double)a[i] - b[i]) * ((double)a[i] - b[i]);
  return sqrt(d2);
}

/* Check mode: run the reference into scratch and compare with what the kernel wrote. */
df_status df_skin_check_against_reference(df_skin *s, int variant, const float *mats, int normals, int tangents,
                                         const df_skin_output *o, size_t ps, size_t nst, size_t tst) {
  if (!s->check_buf) {
    s->check_buf = malloc(sizeof(float) * 10 * s->n);
    if (!s->check_buf) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "check mode: out of memory");
  }
  float *rp = s->check_buf, *rn = rp + 3 * s->n, *rt = rn + 3 * s->n;
  df_ref_skin_data d = df_skin_ref_data(s);
  df_ref_skin_out ro = {rp, 12, normals ? rn : NULL, 12, tangents ? rt : NULL, 16};
  if (df_skin_reference(s, variant, mats, &ro)) return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "check mode: out of memory");
  const char *name = variant == VARIANT_LBS ? "LBS" : VARIANT_IS_COR(variant) ? "CoR" : variant == VARIANT_DM ? "delta mush" : variant == VARIANT_DDM ? "direct delta mush" : "DQS";
  double scale = 1.0;
  for (size_t i = 0; i < 3 * s->n; ++i) scale = fmax(scale, fabs(rp[i]));
  /* DQS, CoR: vertices whose hemisphere choice is within float rounding
   * are not compared (ref/skin.h, DF_REF_DQS_SIGN_UNDEFINED) */
  double *q = NULL;
  if (variant != VARIANT_LBS && variant != VARIANT_DM && variant != VARIANT_DDM && !(q = malloc(sizeof(double) * 4 * s->joint_count)))
    return df_fail(s->ctx, DF_ERR_OUT_OF_MEMORY, "check mode: out of memory");
  if (q) df_ref_dqs_rotations(mats, s->joint_count, q);
  double worst = 0, worst_unit = 0;
  size_t wv = 0, wu = 0;
  const char *wattr = "normal";
  for (size_t v = 0; v < s->n; ++v) {
    if (q && df_ref_dqs_margin(&d, q, v) < DF_REF_DQS_SIGN_UNDEFINED) continue;
    double e = dist((const float *)((const char *)o->positions.data + ps * v), rp + 3 * v, 3);
    if (!(e <= worst)) worst = e, wv = v; /* NaN counts as worst */
    if (normals && !(variant == VARIANT_LBS && df_ref_lbs_det_ratio(&d, mats, v) < DF_REF_NORMAL_UNDEFINED)) {
      double en = dist((const float *)((const char *)o->normals.data + nst * v), rn + 3 * v, 3);
      if (!(en <= worst_unit)) worst_unit = en, wu = v, wattr = "normal";
    }
    if (tangents) {
      double et = dist((const float *)((const char *)o->tangents.data + tst * v), rt + 4 * v, 4);
      if (!(et <= worst_unit)) worst_unit = et, wu = v, wattr = "tangent";
    }
  }
  free(q);
  s->info.last_check_error = worst;
  s->info.last_check_worst_vertex = wv;
  if (!(worst <= CHECK_POSITION_TOL * scale))
    return df_fail(s->ctx, DF_ERR_CHECK_MISMATCH,
                   "check: %s position of vertex %zu differs from the reference by %g (tolerance %g = 1e-4 x %g)",
                   name, wv, worst, CHECK_POSITION_TOL * scale, scale);
  if (!(worst_unit <= CHECK_UNIT_TOL))
    return df_fail(s->ctx, DF_ERR_CHECK_MISMATCH, "check: %s %s of vertex %zu differs from the reference by %g (tolerance %g)",
                   name, wattr, wu, worst_unit, CHECK_UNIT_TOL);
  return DF_OK;
}
