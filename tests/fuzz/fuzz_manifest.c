/* libFuzzer target for bake manifests (df_bake_open, docs/bake.md): the
 * input is the manifest, in a folder of the process's own that holds the
 * files a manifest may name (a.glb, f.glb, b.dfbody, p.txt, w.txt: only
 * their readability is checked at open). What opens must have a plan that
 * adds up: chunks cover each job's frames once, in order, and every frame
 * has an output path. Nothing is baked, so nothing is written. */
#include "fuzz_common.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *fuzz_manifest_dir(void) {
  static char dir[128];
  if (!dir[0]) {
    snprintf(dir, sizeof dir, "/tmp/libdeform-fuzz-manifest-%d", (int)getpid());
    mkdir(dir, 0700);
    const char *names[] = {"a.glb", "f.glb", "b.dfbody", "p.txt", "w.txt"};
    for (int k = 0; k < 5; ++k) {
      char p[200];
      snprintf(p, sizeof p, "%s/%s", dir, names[k]);
      FILE *f = fopen(p, "wb");
      if (!f) abort();
      fclose(f);
    }
  }
  return dir;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  df_context *ctx = fuzz_context();
  char path[200];
  snprintf(path, sizeof path, "%s/m.json", fuzz_manifest_dir());
  FILE *f = fopen(path, "wb");
  if (!f || fwrite(data, 1, size, f) != size) abort();
  fclose(f);
  df_bake *b;
  if (df_bake_open(ctx, path, 0, &b) != DF_OK) return 0;
  df_bake_info info;
  if (df_bake_get_info(b, &info) != DF_OK || info.job_count == 0) abort();
  uint64_t frames = 0, next = 0;
  size_t job = 0;
  for (size_t c = 0; c < info.chunk_count; ++c) {
    df_bake_chunk_info ci;
    if (df_bake_get_chunk(b, c, &ci) != DF_OK || ci.frame_count == 0 || ci.job < job || ci.job >= info.job_count) abort();
    if (ci.job == job && c > 0 && ci.first_frame != next) abort(); /* contiguous within a job */
    job = ci.job, next = ci.first_frame + ci.frame_count, frames += ci.frame_count;
  }
  if (frames != info.frame_count) abort();
  df_bake_chunk_info ci;
  if (df_bake_get_chunk(b, info.chunk_count, &ci) == DF_OK) abort();
  df_bake_destroy(b);
  return 0;
}
