/* Helpers shared by the tests: seeded randomness, random rigs and poses,
 * poisoned outputs, error norms, contexts per backend. */
#ifndef DF_TEST_UTIL_H
#define DF_TEST_UTIL_H

#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <cmocka.h>

#include "deform.h"

/* The seed is DF_TEST_SEED when set, else fresh per process (printed once). */
void tu_seed_init(void);
uint64_t tu_next(void);
double tu_uniform(double lo, double hi);
uint32_t tu_below(uint32_t n);

/* 1 when DF_TEST_SMALL is set (e.g. under Oclgrind): tests shrink their sizes. */
int tu_small(void);
/* 1 when DF_TEST_NO_DQS is set: DQS cases are skipped (the Oclgrind run
 * with --uninitialized, whose checker segfaults on the DQS kernel). */
int tu_no_dqs(void);

typedef struct tu_rig {
  size_t n;
  uint32_t influences, joints_count;
  float *positions, *normals, *tangents, *weights;
  uint16_t *joints;
} tu_rig;

/* Random rig: positions in [-1,1]^3, unit normals and tangents (w = +-1),
 * distinct joints per vertex, positive weights normalised to 1 (about one
 * vertex in eight with a zero weight in its last slot when K > 1). */
void tu_rig_random(tu_rig *rig, size_t n, uint32_t influences, uint32_t joint_count);
void tu_rig_free(tu_rig *rig);
df_skin_desc tu_rig_desc(const tu_rig *rig, df_skin_method method, int normals, int tangents);

/* Random uniform rotation (row-major 3x3). */
void tu_random_rotation(double r[9]);
/* joint_count random 3x4 transforms: rotation, translation in [-2,2]^3,
 * and with `scale` a symmetric positive scale/shear with eigenvalues in
 * [0.5, 2] applied first (A = R S). */
void tu_random_pose(float *mats, uint32_t joint_count, int scale);

float *tu_poisoned(size_t floats); /* malloc'ed, every float NaN */
/* max(a, b) that keeps a NaN (fmax drops it: an error accumulated with
 * fmax would pass over NaN outputs). */
static inline double tu_max(double a, double b) { return a != a || b != b ? a + b : (a > b ? a : b); }
/* ||a - b||_2 / max(||b||_2, tiny); NaN in a gives NaN. */
double tu_rel_l2(const float *a, const float *b, size_t count);

/* Runs the group, only the tests named by DF_TEST_FILTER when it is set
 * (cmocka's pattern). */
#define TU_RUN_GROUP(name, tests, setup, teardown)                                            \
  (getenv("DF_TEST_FILTER") && *getenv("DF_TEST_FILTER") ? cmocka_set_test_filter(getenv("DF_TEST_FILTER")) \
                                                          : (void)0,                                          \
   cmocka_run_group_tests_name(name, tests, setup, teardown))

/* cmocka group setup / teardown that create and destroy tu_cl_ctx, an
 * OpenCL context (seeding the randomness first). */
extern df_context *tu_cl_ctx;
int tu_setup_cl(void **state);
int tu_teardown_cl(void **state);
/* Sets (value non-NULL) or clears the environment switch `name` and makes
 * tu_cl_ctx anew, since a context reads its switches once, at creation.
 * Objects of the old tu_cl_ctx must be gone. */
void tu_cl_ctx_switch(const char *name, const char *value);
/* ... and tu_ref_ctx, a reference-backend context, next to it. */
extern df_context *tu_ref_ctx;
int tu_setup_both(void **state);
int tu_teardown_both(void **state);

/* A context for the backend, quiet; NULL (test fails) when it cannot be had. */
df_context *tu_context(df_backend backend, uint32_t flags);

/* An open tube (the procedural cylinder's surface: radius 0.5, height 2,
 * rings x segments vertices, ring r is vertices r*segments ..) as a
 * triangle df_mesh; free with df_mesh_free. */
df_mesh tu_tube(uint32_t rings, uint32_t segments);

/* n bytes as base64 (malloc'ed, NUL-terminated), for glTF data URIs. */
char *tu_base64(const uint8_t *p, size_t n);

/* Every file of `dir` (dot files skipped) through fn, each under a 60 s
 * alarm that fails the process on a hang; how many, or -1 when the folder
 * does not exist. For replaying fuzzer seeds and found inputs. */
int tu_replay_dir(const char *dir, int (*fn)(const uint8_t *, size_t));

#endif
