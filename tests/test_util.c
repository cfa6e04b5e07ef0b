#include "test_util.h"
#include "support/fixtures.h"

#include <dirent.h>
#include <signal.h>
#include <unistd.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static uint64_t rng_state;
static int seeded;

void tu_seed_init(void) {
  if (seeded) return;
  const char *s = getenv("DF_TEST_SEED");
  uint64_t seed = s && *s ? strtoull(s, NULL, 0) : ((uint64_t)time(NULL) ^ ((uint64_t)clock() << 32));
  if (seed == 0) seed = 1;
  rng_state = seed;
  seeded = 1;
  fprintf(stderr, "test seed: DF_TEST_SEED=%llu\n", (unsigned long long)seed);
}

uint64_t tu_next(void) {
  if (!seeded) tu_seed_init();
  /* xorshift64* */
  rng_state ^= rng_state >> 12;
  rng_state ^= rng_state << 25;
  rng_state ^= rng_state >> 27;
  return rng_state * 0x2545F4914F6CDD1DULL;
}

double tu_uniform(double lo, double hi) { return lo + (hi - lo) * ((double)(tu_next() >> 11) / 9007199254740992.0); }
uint32_t tu_below(uint32_t n) { return (uint32_t)(tu_next() % n); }

static int env_set(const char *name) {
  const char *s = getenv(name);
  return s && *s && strcmp(s, "0") != 0;
}

int tu_small(void) { return env_set("DF_TEST_SMALL"); }
int tu_no_dqs(void) { return env_set("DF_TEST_NO_DQS"); }

static void random_unit(float *v) {
  double x, y, z, n;
  do {
    x = tu_uniform(-1, 1), y = tu_uniform(-1, 1), z = tu_uniform(-1, 1);
    n = x * x + y * y + z * z;
  } while (n > 1 || n < 1e-4);
  n = sqrt(n);
  v[0] = (float)(x / n), v[1] = (float)(y / n), v[2] = (float)(z / n);
}

void tu_rig_random(tu_rig *r, size_t n, uint32_t K, uint32_t J) {
  memset(r, 0, sizeof *r);
  r->n = n;
  r->influences = K;
  r->joints_count = J;
  r->positions = malloc(sizeof(float) * 3 * (n ? n : 1));
  r->normals = malloc(sizeof(float) * 3 * (n ? n : 1));
  r->tangents = malloc(sizeof(float) * 4 * (n ? n : 1));
  r->weights = malloc(sizeof(float) * K * (n ? n : 1));
  r->joints = malloc(sizeof(uint16_t) * K * (n ? n : 1));
  assert_non_null(r->positions);
  assert_non_null(r->normals);
  assert_non_null(r->tangents);
  assert_non_null(r->weights);
  assert_non_null(r->joints);
  assert_true(K <= J);
  for (size_t v = 0; v < n; ++v) {
    for (int i = 0; i < 3; ++i) r->positions[3 * v + i] = (float)tu_uniform(-1, 1);
    random_unit(r->normals + 3 * v);
    random_unit(r->tangents + 4 * v);
    r->tangents[4 * v + 3] = tu_below(2) ? 1.0f : -1.0f;
    double sum = 0;
    for (uint32_t k = 0; k < K; ++k) {
      uint16_t j;
      int again;
      do { /* distinct joints within the vertex */
        j = (uint16_t)tu_below(J);
        again = 0;
        for (uint32_t p = 0; p < k; ++p) again |= r->joints[v * K + p] == j;
      } while (again);
      r->joints[v * K + k] = j;
      double w = tu_uniform(0.05, 1.0);
      if (K > 1 && k == K - 1 && tu_below(8) == 0) w = 0.0;
      r->weights[v * K + k] = (float)w;
      sum += w;
    }
    for (uint32_t k = 0; k < K; ++k) r->weights[v * K + k] = (float)(r->weights[v * K + k] / sum);
  }
}

void tu_rig_free(tu_rig *r) {
  free(r->positions);
  free(r->normals);
  free(r->tangents);
  free(r->weights);
  free(r->joints);
  memset(r, 0, sizeof *r);
}

df_skin_desc tu_rig_desc(const tu_rig *r, df_skin_method method, int normals, int tangents) {
  df_skin_desc d = {
      .vertex_count = r->n,
      .influences = r->influences,
      .joint_count = r->joints_count,
      .positions = {r->positions, r->n * 12, 0},
      .joints = {r->joints, r->n * r->influences * 2, 0},
      .weights = {r->weights, r->n * r->influences * 4, 0},
      .method = method,
  };
  if (normals) d.normals = (df_view){r->normals, r->n * 12, 0};
  if (tangents) d.tangents = (df_view){r->tangents, r->n * 16, 0};
  return d;
}

void tu_random_rotation(double m[9]) {
  /* Uniform unit quaternion (Shoemake). */
  double u1 = tu_uniform(0, 1), u2 = tu_uniform(0, 2 * M_PI), u3 = tu_uniform(0, 2 * M_PI);
  double a = sqrt(1 - u1), b = sqrt(u1);
  double x = a * sin(u2), y = a * cos(u2), z = b * sin(u3), w = b * cos(u3);
  m[0] = 1 - 2 * (y * y + z * z), m[1] = 2 * (x * y - z * w), m[2] = 2 * (x * z + y * w);
  m[3] = 2 * (x * y + z * w), m[4] = 1 - 2 * (x * x + z * z), m[5] = 2 * (y * z - x * w);
  m[6] = 2 * (x * z - y * w), m[7] = 2 * (y * z + x * w), m[8] = 1 - 2 * (x * x + y * y);
}

void tu_random_pose(float *mats, uint32_t J, int scale) {
  for (uint32_t j = 0; j < J; ++j) {
    double r[9], a[9];
    tu_random_rotation(r);
    memcpy(a, r, sizeof a);
    if (scale) {
      double q[9], s[9];
      tu_random_rotation(q);
      double l[3] = {tu_uniform(0.5, 2), tu_uniform(0.5, 2), tu_uniform(0.5, 2)};
      for (int i = 0; i < 3; ++i) /* s = q diag(l) q^T */
        for (int k = 0; k < 3; ++k) s[3 * i + k] = q[3 * i] * l[0] * q[3 * k] + q[3 * i + 1] * l[1] * q[3 * k + 1] + q[3 * i + 2] * l[2] * q[3 * k + 2];
      for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) a[3 * i + k] = r[3 * i] * s[k] + r[3 * i + 1] * s[3 + k] + r[3 * i + 2] * s[6 + k];
    }
    float *m = mats + 12 * (size_t)j;
    for (int i = 0; i < 3; ++i) {
      for (int k = 0; k < 3; ++k) m[4 * i + k] = (float)a[3 * i + k];
      m[4 * i + 3] = (float)tu_uniform(-2, 2);
    }
  }
}

float *tu_poisoned(size_t floats) {
  float *p = malloc(sizeof(float) * (floats ? floats : 1));
  assert_non_null(p);
  for (size_t i = 0; i < floats; ++i) p[i] = NAN;
  return p;
}

double tu_rel_l2(const float *a, const float *b, size_t count) {
  double num = 0, den = 0;
  for (size_t i = 0; i < count; ++i) {
    double d = (double)a[i] - b[i];
    num += d * d;
    den += (double)b[i] * b[i];
  }
  return sqrt(num) / (den > 1e-300 ? sqrt(den) : 1e-150);
}

df_context *tu_context(df_backend backend, uint32_t flags) {
  df_context_options o = {.backend = backend, .flags = flags | DF_CONTEXT_QUIET};
  df_context *ctx = NULL;
  df_status st = df_context_create(&o, &ctx);
  if (st) print_error("df_context_create(%d): %s: %s\n", (int)backend, df_status_string(st), df_last_error(NULL));
  assert_int_equal(st, DF_OK);
  return ctx;
}

df_context *tu_cl_ctx;

int tu_setup_cl(void **state) {
  (void)state;
  tu_seed_init();
  tu_cl_ctx = tu_context(DF_BACKEND_OPENCL, 0);
  return tu_cl_ctx ? 0 : -1;
}

int tu_teardown_cl(void **state) {
  (void)state;
  df_context_destroy(tu_cl_ctx);
  tu_cl_ctx = NULL;
  return 0;
}

void tu_cl_ctx_switch(const char *name, const char *value) {
  if (value) setenv(name, value, 1);
  else unsetenv(name);
  df_context_destroy(tu_cl_ctx);
  tu_cl_ctx = tu_context(DF_BACKEND_OPENCL, 0);
  assert_non_null(tu_cl_ctx);
}

df_context *tu_ref_ctx;

int tu_setup_both(void **state) {
  tu_ref_ctx = tu_context(DF_BACKEND_REFERENCE, 0);
  return tu_ref_ctx ? tu_setup_cl(state) : -1;
}

int tu_teardown_both(void **state) {
  df_context_destroy(tu_ref_ctx);
  tu_ref_ctx = NULL;
  return tu_teardown_cl(state);
}

df_mesh tu_tube(uint32_t rings, uint32_t segments) {
  df_cylinder c;
  assert_int_equal(df_cylinder_create(rings, segments, 0.5f, 2.0f, 1, 0.0f, &c), DF_OK);
  df_mesh m = {0};
  m.vertex_count = c.vertex_count;
  m.face_count = c.triangle_count;
  m.positions = c.positions;
  c.positions = NULL;
  m.face_offsets = malloc(sizeof(uint32_t) * (m.face_count + 1));
  for (size_t f = 0; f <= m.face_count; ++f) m.face_offsets[f] = (uint32_t)(3 * f);
  m.face_indices = c.triangles;
  c.triangles = NULL;
  df_cylinder_free(&c);
  return m;
}

static void replay_alarm(int sig) {
  (void)sig;
  static const char msg[] = "fuzz replay: an input hung for 60 s\n";
  if (write(2, msg, sizeof msg - 1) < 0) _exit(3);
  _exit(3);
}

int tu_replay_dir(const char *dir, int (*fn)(const uint8_t *, size_t)) {
  DIR *d = opendir(dir);
  if (!d) return -1;
  signal(SIGALRM, replay_alarm);
  static uint8_t buf[1 << 20];
  struct dirent *e;
  int n = 0;
  while ((e = readdir(d))) {
    if (e->d_name[0] == '.') continue;
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
    FILE *f = fopen(path, "rb");
    if (!f) continue;
    size_t len = fread(buf, 1, sizeof buf, f);
    fclose(f);
    alarm(60);
    fn(buf, len);
    alarm(0);
    ++n;
  }
  closedir(d);
  return n;
}

char *tu_base64(const uint8_t *p, size_t n) {
  static const char *t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  char *o = malloc(4 * ((n + 2) / 3) + 1), *q = o;
  if (!o) return NULL;
  for (size_t i = 0; i < n; i += 3) {
    uint32_t v = (uint32_t)p[i] << 16 | (i + 1 < n ? (uint32_t)p[i + 1] << 8 : 0) | (i + 2 < n ? p[i + 2] : 0);
    *q++ = t[v >> 18 & 63], *q++ = t[v >> 12 & 63];
    *q++ = i + 1 < n ? t[v >> 6 & 63] : '=';
    *q++ = i + 2 < n ? t[v & 63] : '=';
  }
  *q = 0;
  return o;
}
