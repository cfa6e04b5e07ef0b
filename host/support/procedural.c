/* Procedural test geometry: a skinned cylinder (demo, tests, benchmarks). */
#include "support/fixtures.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void df_cylinder_free(df_cylinder *c) {
  if (!c) return;
  free(c->positions);
  free(c->normals);
  free(c->joints);
  free(c->weights);
  free(c->triangles);
  free(c->bone_origins);
  memset(c, 0, sizeof *c);
}

df_status df_cylinder_create(uint32_t rings, uint32_t segments, float radius, float height, uint32_t bones,
                             float blend, df_cylinder *out) {
  if (!out) return DF_ERR_INVALID_ARGUMENT;
  memset(out, 0, sizeof *out);
  if (rings < 2 || segments < 3 || bones < 1 || bones > 8 || !(radius > 0) || !(height > 0) || !(blend >= 0) ||
      !(blend <= 0.5f))
    return DF_ERR_INVALID_ARGUMENT;
  size_t n = (size_t)rings * segments;
  if (n / segments != rings || n > UINT32_MAX / 2) return DF_ERR_SIZE_OVERFLOW;
  size_t tris = (size_t)(rings - 1) * segments * 2;
  out->vertex_count = n;
  out->triangle_count = tris;
  out->rings = rings, out->segments = segments;
  out->bones = bones;
  out->radius = radius;
  out->height = height;
  out->positions = malloc(sizeof(float) * 3 * n);
  out->normals = malloc(sizeof(float) * 3 * n);
  out->joints = malloc(sizeof(uint16_t) * 2 * n);
  out->weights = malloc(sizeof(float) * 2 * n);
  out->triangles = malloc(sizeof(uint32_t) * 3 * tris);
  out->bone_origins = malloc(sizeof(float) * 3 * bones);
  if (!out->positions || !out->normals || !out->joints || !out->weights || !out->triangles || !out->bone_origins) {
    df_cylinder_free(out);
    return DF_ERR_OUT_OF_MEMORY;
  }
  const double len = (double)height / bones, band = blend * len;
  for (uint32_t b = 0; b < bones; ++b) {
    out->bone_origins[3 * b] = 0;
    out->bone_origins[3 * b + 1] = (float)(b * len);
    out->bone_origins[3 * b + 2] = 0;
  }
  for (uint32_t r = 0; r < rings; ++r) {
    double y = (double)height * r / (rings - 1);
    /* Nearest interior joint and the signed distance to it. */
    uint32_t jb = (uint32_t)floor(y / len + 0.5);
    if (jb < 1) jb = 1;
    if (jb > bones - 1) jb = bones - 1;
    double d = y - jb * len;
    uint16_t j0, j1;
    float w0, w1;
    if (bones > 1 && band > 0 && fabs(d) < band) {
      j0 = (uint16_t)(jb - 1);
      j1 = (uint16_t)jb;
      w1 = (float)((d + band) / (2 * band));
      w0 = 1.0f - w1;
    } else {
      uint32_t b = (uint32_t)floor(y / len);
      if (b > bones - 1) b = bones - 1;
      j0 = (uint16_t)b;
      j1 = (uint16_t)(b + 1 < bones ? b + 1 : (b > 0 ? b - 1 : b));
      w0 = 1.0f;
      w1 = 0.0f;
    }
    for (uint32_t sg = 0; sg < segments; ++sg) {
      size_t v = (size_t)r * segments + sg;
      double a = 2.0 * M_PI * sg / segments;
      out->positions[3 * v] = (float)(radius * cos(a));
      out->positions[3 * v + 1] = (float)y;
      out->positions[3 * v + 2] = (float)(radius * sin(a));
      out->normals[3 * v] = (float)cos(a);
      out->normals[3 * v + 1] = 0;
      out->normals[3 * v + 2] = (float)sin(a);
      out->joints[2 * v] = j0;
      out->joints[2 * v + 1] = j1;
      out->weights[2 * v] = w0;
      out->weights[2 * v + 1] = w1;
    }
  }
  size_t t = 0;
  for (uint32_t r = 0; r + 1 < rings; ++r)
    for (uint32_t sg = 0; sg < segments; ++sg) {
      uint32_t a = r * segments + sg, b = r * segments + (sg + 1) % segments;
      uint32_t c = a + segments, d = b + segments;
      /* Counter-clockwise seen from outside (normals point outwards). */
      out->triangles[t++] = a, out->triangles[t++] = c, out->triangles[t++] = b;
      out->triangles[t++] = b, out->triangles[t++] = c, out->triangles[t++] = d;
    }
  return DF_OK;
}

void df_cylinder_chain_weights(const df_cylinder *c, uint32_t bones, uint32_t K, double spread, double jitter,
                               uint16_t *joints, float *weights) {
  double w[64];
  if (bones > 64) bones = 64;
  for (size_t v = 0; v < c->vertex_count; ++v) {
    const float *x = c->positions + 3 * v;
    double theta = atan2(x[2], x[0]), sum = 0;
    for (uint32_t j = 0; j < bones; ++j) {
      double d = (x[1] - (j + 0.5) * c->height / bones) / spread;
      w[j] = exp(-d * d) * (1 + jitter * sin(3 * theta + j));
    }
    for (uint32_t k = 0; k < K; ++k) {
      uint32_t best = 0;
      for (uint32_t j = 1; j < bones; ++j)
        if (w[j] > w[best]) best = j;
      joints[v * K + k] = (uint16_t)best;
      weights[v * K + k] = (float)(w[best] > 0 ? w[best] : 0);
      sum += weights[v * K + k];
      w[best] = -INFINITY;
    }
    for (uint32_t k = 0; k < K; ++k) weights[v * K + k] = sum > 0 ? (float)(weights[v * K + k] / sum) : (k == 0);
  }
}

static double tet_volume(const double *a, const double *b, const double *d) {
  return (a[0] * (b[1] * d[2] - b[2] * d[1]) - a[1] * (b[0] * d[2] - b[2] * d[0]) + a[2] * (b[0] * d[1] - b[1] * d[0])) / 6.0;
}

double df_cylinder_volume(const df_cylinder *c, const float *p) {
  const uint32_t rings = c->rings, segments = c->segments;
  double v = 0;
  for (size_t t = 0; t < c->triangle_count; ++t) {
    double q[9];
    for (int i = 0; i < 9; ++i) q[i] = p[3 * (size_t)c->triangles[3 * t + (size_t)i / 3] + (size_t)i % 3];
    v += tet_volume(q, q + 3, q + 6);
  }
  for (int end = 0; end < 2; ++end) {
    uint32_t r = end ? rings - 1 : 0, a0 = r * segments, a1 = a0 + 1;
    int forward = 0; /* does a tube triangle run a0 -> a1? then the fan runs a1 -> a0 */
    for (size_t t = 0; t < c->triangle_count; ++t)
      for (int e = 0; e < 3; ++e)
        if (c->triangles[3 * t + (size_t)e] == a0 && c->triangles[3 * t + (size_t)(e + 1) % 3] == a1) forward = 1;
    double cen[3] = {0, 0, 0};
    for (uint32_t k = 0; k < segments; ++k)
      for (int i = 0; i < 3; ++i) cen[i] += p[3 * ((size_t)a0 + k) + (size_t)i] / segments;
    for (uint32_t k = 0; k < segments; ++k) {
      double a[3], b[3];
      for (int i = 0; i < 3; ++i)
        a[i] = p[3 * ((size_t)a0 + k) + (size_t)i], b[i] = p[3 * ((size_t)a0 + (k + 1) % segments) + (size_t)i];
      v += forward ? tet_volume(cen, b, a) : tet_volume(cen, a, b);
    }
  }
  return fabs(v);
}
