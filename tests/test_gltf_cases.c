/* glTF skinning edge cases in the manner of the glTF-Asset-Generator,
 * posed on both backends against answers computed by hand from the
 * spec's rule x' = sum_j w_j (global(joint_j) inverseBind_j) x, in which
 * the skinned mesh node's own transform (and its parents') is ignored.
 *
 * One document holds them all (a triangle p0 = (0,0,0), p1 = (1,0,0),
 * p2 = (0,1,0); p0 and p1 on joint 0, p2 half on joint 0 and 1):
 *   node 0  parent, translation (10,0,0), child 1
 *   node 1  mesh 0, skin 0, translation (0,5,0), scale 2: its transform is ignored
 *   node 2  joint A, translation (1,0,0), a scene root, child 5
 *   node 3  joint B, rotation 90 degrees about z, a scene root
 *   node 4  mesh 1 (the same data, another mesh), skin 0: two meshes share a skin
 *   node 5  not a joint, translation (0,0,1), inside the joint hierarchy, child 6
 *   node 6  joint C, translation (0,1,0): global (1,1,1) through node 5
 *   node 7  mesh 2 (every vertex on joint 0), skin 1 = [B]: B shared by two skins
 *   node 8  mesh 0, skin 2 = [A, C] without inverseBindMatrices (identities)
 * skin 0 = [A, B] with explicit identity inverse bind matrices. */
#include "test_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void put_floats(uint8_t *b, const float *v, size_t n) { memcpy(b, v, 4 * n); }

static char *document(void) {
  uint8_t bin[284] = {0};
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  put_floats(bin, pos, 9);
  const uint8_t joints[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0};
  memcpy(bin + 36, joints, 12);
  const float weights[12] = {1, 0, 0, 0, 1, 0, 0, 0, 0.5f, 0.5f, 0, 0};
  put_floats(bin + 48, weights, 12);
  const float ibm[32] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  put_floats(bin + 96, ibm, 32);
  /* joints2 (all zeros) at 224, weights2 at 236 */
  const float weights2[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
  put_floats(bin + 236, weights2, 12);
  char *b64 = tu_base64(bin, sizeof bin);
  static const char *fmt =
      "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0,2,3,4,7,8]}],"
      "\"nodes\":["
      "{\"translation\":[10,0,0],\"children\":[1]},"
      "{\"mesh\":0,\"skin\":0,\"translation\":[0,5,0],\"scale\":[2,2,2]},"
      "{\"name\":\"A\",\"translation\":[1,0,0],\"children\":[5]},"
      "{\"name\":\"B\",\"rotation\":[0,0,0.70710678,0.70710678]},"
      "{\"mesh\":1,\"skin\":0},"
      "{\"name\":\"plain\",\"translation\":[0,0,1],\"children\":[6]},"
      "{\"name\":\"C\",\"translation\":[0,1,0]},"
      "{\"mesh\":2,\"skin\":1},"
      "{\"mesh\":0,\"skin\":2}],"
      "\"skins\":[{\"joints\":[2,3],\"inverseBindMatrices\":3},{\"joints\":[3]},{\"joints\":[2,6]}],"
      "\"meshes\":["
      "{\"primitives\":[{\"attributes\":{\"POSITION\":0,\"JOINTS_0\":1,\"WEIGHTS_0\":2}}]},"
      "{\"primitives\":[{\"attributes\":{\"POSITION\":0,\"JOINTS_0\":1,\"WEIGHTS_0\":2}}]},"
      "{\"primitives\":[{\"attributes\":{\"POSITION\":0,\"JOINTS_0\":4,\"WEIGHTS_0\":5}}]}],"
      "\"accessors\":["
      "{\"bufferView\":0,\"componentType\":5126,\"count\":3,\"type\":\"VEC3\",\"min\":[0,0,0],\"max\":[1,1,0]},"
      "{\"bufferView\":1,\"componentType\":5121,\"count\":3,\"type\":\"VEC4\"},"
      "{\"bufferView\":2,\"componentType\":5126,\"count\":3,\"type\":\"VEC4\"},"
      "{\"bufferView\":3,\"componentType\":5126,\"count\":2,\"type\":\"MAT4\"},"
      "{\"bufferView\":4,\"componentType\":5121,\"count\":3,\"type\":\"VEC4\"},"
      "{\"bufferView\":5,\"componentType\":5126,\"count\":3,\"type\":\"VEC4\"}],"
      "\"bufferViews\":["
      "{\"buffer\":0,\"byteOffset\":0,\"byteLength\":36},{\"buffer\":0,\"byteOffset\":36,\"byteLength\":12},"
      "{\"buffer\":0,\"byteOffset\":48,\"byteLength\":48},{\"buffer\":0,\"byteOffset\":96,\"byteLength\":128},"
      "{\"buffer\":0,\"byteOffset\":224,\"byteLength\":12},{\"buffer\":0,\"byteOffset\":236,\"byteLength\":48}],"
      "\"buffers\":[{\"byteLength\":284,\"uri\":\"data:application/octet-stream;base64,%s\"}]}";
  size_t n = strlen(fmt) + strlen(b64) + 1;
  char *j = malloc(n);
  snprintf(j, n, fmt, b64);
  free(b64);
  return j;
}

/* The answers, by node: three vertices each. */
static const struct {
  uint32_t node;
  float want[9];
  const char *what;
} cases[] = {
    {1, {1, 0, 0, 2, 0, 0, 0, 0.5f, 0}, "skinned node's own and parent's transforms ignored; joints as scene roots"},
    {4, {1, 0, 0, 2, 0, 0, 0, 0.5f, 0}, "a second mesh sharing the skin"},
    {7, {0, 0, 0, 0, 1, 0, -1, 0, 0}, "a joint shared by two skins, no inverse bind matrices"},
    {8, {1, 0, 0, 2, 0, 0, 1, 1.5f, 0.5f}, "a non-joint node inside the joint hierarchy"},
};

static void test_skin_cases(void **state) {
  (void)state;
  char *j = document();
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b)
    for (int method = 0; method < 2; ++method) {
      df_gltf *g;
      if (df_gltf_read_memory(ctxs[b], j, strlen(j), NULL, &g)) fail_msg("%s", df_last_error(ctxs[b]));
      assert_int_equal(df_gltf_pose(g, method ? DF_SKIN_DQS : DF_SKIN_LBS), DF_OK);
      df_gltf_info info;
      assert_int_equal(df_gltf_get_info(g, &info), DF_OK);
      assert_int_equal(info.draw_count, 4);
      int seen = 0;
      for (size_t d = 0; d < info.draw_count; ++d) {
        df_gltf_draw dr;
        assert_int_equal(df_gltf_get_draw(g, d, &dr), DF_OK);
        for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
          if (cases[k].node != dr.node) continue;
          ++seen;
          /* DQS blends the half-and-half vertex p2 differently from LBS:
             only the single-joint vertices are the same for both */
          for (int v = 0; v < 3; ++v) {
            if (method == 1 && v == 2 && cases[k].node != 7) continue;
            for (int c = 0; c < 3; ++c)
              if (fabsf(dr.positions[3 * v + c] - cases[k].want[3 * v + c]) > 1e-6f)
                fail_msg("%s, %s, %s: node %u vertex %d = (%g, %g, %g), want (%g, %g, %g)", b ? "opencl" : "reference",
                         method ? "DQS" : "LBS", cases[k].what, dr.node, v, dr.positions[3 * v], dr.positions[3 * v + 1],
                         dr.positions[3 * v + 2], cases[k].want[3 * v], cases[k].want[3 * v + 1], cases[k].want[3 * v + 2]);
          }
        }
      }
      assert_int_equal(seen, 4);
      df_gltf_destroy(g);
    }
  free(j);
}

/* DQS of p2, half on A (translation (1,0,0)) and half on B (a quarter turn
 * about z), by hand: the blended real part 0.5 (1 + c, 0, 0, s) (c = s =
 * cos 45) normalises to the turn by 45 degrees about z; the dual part
 * (0, 0.25, 0, 0) / 0.92388 gives t = 2 d r* = (0.5, 0.2071068, 0); so
 * p2' = R45 (0,1,0) + t = (-0.2071068, 0.9142136, 0), on every backend,
 * for the nodes whose skin has A and B (1 and 4). */
static void test_dqs_half_vertex(void **state) {
  (void)state;
  char *j = document();
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b) {
    df_gltf *g;
    assert_int_equal(df_gltf_read_memory(ctxs[b], j, strlen(j), NULL, &g), DF_OK);
    assert_int_equal(df_gltf_pose(g, DF_SKIN_DQS), DF_OK);
    int seen = 0;
    for (size_t d = 0; d < 4; ++d) {
      df_gltf_draw dr;
      assert_int_equal(df_gltf_get_draw(g, d, &dr), DF_OK);
      if (dr.node != 1 && dr.node != 4) continue;
      ++seen;
      const float want[3] = {-0.20710678f, 0.91421356f, 0};
      for (int c = 0; c < 3; ++c)
        if (fabsf(dr.positions[6 + c] - want[c]) > 1e-6f)
          fail_msg("%s DQS node %u: p2 = (%g, %g, %g), want (%g, %g, %g)", b ? "opencl" : "reference", dr.node,
                   dr.positions[6], dr.positions[7], dr.positions[8], want[0], want[1], want[2]);
    }
    assert_int_equal(seen, 2);
    df_gltf_destroy(g);
  }
  free(j);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_skin_cases),
      cmocka_unit_test(test_dqs_half_vertex),
  };
  return TU_RUN_GROUP("gltf_cases", tests, tu_setup_both, tu_teardown_both);
}
