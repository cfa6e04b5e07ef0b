/* libFuzzer target for mesh files: df_mesh_read (scan + OpenMesh) on
 * arbitrary bytes, then topology, triangulate, weld and a write of what was
 * read. The first input byte picks the format (and flags), the rest is the
 * file. Build and run with `make fuzz`. */
#include "deform.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const char *const exts[] = {"obj", "ply", "off", "stl"};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (size < 1) return 0;
  const char *ext = exts[data[0] & 3];
  uint32_t flags = (data[0] >> 2) & (DF_MESH_WELD | DF_MESH_TRIANGULATE);
  char path[256], out[256];
  snprintf(path, sizeof path, "/tmp/libdeform-fuzz-%d.%s", (int)getpid(), ext);
  snprintf(out, sizeof out, "/tmp/libdeform-fuzz-%d-out.%s", (int)getpid(), data[0] & 16 ? "ply" : "obj");
  FILE *f = fopen(path, "wb");
  if (!f) return 0;
  fwrite(data + 1, 1, size - 1, f);
  fclose(f);
  df_mesh m;
  df_mesh_read_stats stats;
  if (df_mesh_read(NULL, path, flags, &m, &stats) == DF_OK) {
    df_topology t;
    if (df_mesh_topology(NULL, &m, &t) == DF_OK) df_topology_free(&t);
    df_mesh_weld(NULL, &m, NULL);
    df_mesh_triangulate(NULL, &m, NULL);
    if (df_mesh_write(NULL, out, &m, data[0] & 32 ? DF_MESH_BINARY : 0) == DF_OK) remove(out);
    df_mesh_free(&m);
  }
  remove(path);
  return 0;
}
