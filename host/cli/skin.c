/* deform skin FILE: poses a glTF asset (morphs, skins, scene graph) at one
 * time or a range of frames and writes world-space meshes. */
#include "cli.h"
#include "core/internal.h" /* df_fnv1a64 */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>
#include <unistd.h>

static int has_pattern(const char *p) { return strstr(p, "%04d") != NULL; }

/* PATH with its first %04d replaced by the frame number (nothing else in
 * PATH is a format: it is copied as it is). */
static void expand_pattern(const char *p, long frame, char *buf, size_t cap) {
  const char *at = strstr(p, "%04d");
  if (!at)
    snprintf(buf, cap, "%s", p);
  else
    snprintf(buf, cap, "%.*s%04ld%s", (int)(at - p), p, frame, at + 4);
}

static double now_ms(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

static int gltf_ext(const char *p) {
  const char *dot = strrchr(p, '.');
  return dot && (!strcasecmp(dot, ".gltf") || !strcasecmp(dot, ".glb"));
}

/* A progress bar on stderr, only when it is a terminal. */
static void progress(int on, int done, int total) {
  if (!on) return;
  int width = 40, fill = total ? width * done / total : width;
  fprintf(stderr, "\r  [%.*s%*s] %d/%d frames", fill, "########################################", width - fill, "",
          done, total);
  if (done == total) fputc('\n', stderr);
  fflush(stderr);
}

static int parse_frames(const char *s, long *a, long *b) {
  char *end;
  *a = strtol(s, &end, 10);
  if (end == s || *end != ':') return -1;
  const char *s2 = end + 1;
  *b = strtol(s2, &end, 10);
  return end == s2 || *end || *a < 0 || *b < *a || *b - *a > 100000 ? -1 : 0;
}

static int fail(const char *what, df_status st, df_context *ctx) {
  fprintf(stderr, "deform skin: %s%s%s: %s\n", what, *what ? ": " : "", df_status_string(st), df_last_error(ctx));
  return cli_exit_code(st);
}

/* ---- the CoR centers cache (--cor-cache): a file keyed by the skinned
 * draws' rest meshes, influences and triangles, so a changed asset never
 * reads stale centers. Layout (native byte order): "DFCOR1\n\0", the
 * 64-bit key, the skinned draw count and 0 (32 bits each), then per
 * skinned draw its index and 0 (32 bits), its vertex count n (64 bits)
 * and n x 3 floats. Its size is fixed by the loaded file, so a cache is
 * read only when it is exactly that long. */

static const char cache_magic[8] = {'D', 'F', 'C', 'O', 'R', '1', '\n', 0};

/* The key and the file size the cache must have; *skinned counts the draws. */
static uint64_t cache_key(const df_gltf *g, size_t draws, size_t *size, uint32_t *skinned) {
  uint64_t h = df_fnv1a64(DF_FNV1A64_SEED, cache_magic, sizeof cache_magic);
  const double opts[2] = {DF_COR_DEFAULT_SIGMA, DF_COR_DEFAULT_EPSILON};
  h = df_fnv1a64(h, opts, sizeof opts);
  *size = 24, *skinned = 0;
  for (size_t k = 0; k < draws; ++k) {
    df_gltf_draw dr;
    df_gltf_skin_data sd;
    const float *rest, *rn;
    if (df_gltf_get_draw(g, k, &dr) || dr.skin < 0 || df_gltf_draw_skin(g, k, &sd, NULL) ||
        df_gltf_draw_rest(g, k, &rest, &rn))
      continue;
    uint64_t head[3] = {k, dr.vertex_count, dr.triangle_count};
    h = df_fnv1a64(h, head, sizeof head);
    h = df_fnv1a64(h, rest, dr.vertex_count * 12);
    h = df_fnv1a64(h, &sd.influences, sizeof sd.influences);
    h = df_fnv1a64(h, sd.joints, dr.vertex_count * sd.influences * 2);
    h = df_fnv1a64(h, sd.weights, dr.vertex_count * sd.influences * 4);
    h = df_fnv1a64(h, dr.triangles, dr.triangle_count * 12);
    *size += 16 + 12 * dr.vertex_count;
    ++*skinned;
  }
  return h;
}

/* Gives the cache's centers to the draws: 0, or -1 with *why set. */
static int cache_read(df_context *ctx, df_gltf *g, size_t draws, const char *path, const char **why) {
  size_t want, size = 0;
  uint32_t skinned;
  uint64_t key = cache_key(g, draws, &want, &skinned);
  (void)ctx;
  /* at most the size it must have, plus one byte to tell a longer file */
  char *data = malloc(want + 1);
  FILE *f = data ? fopen(path, "rb") : NULL;
  if (!f) {
    free(data);
    return *why = "cannot be read", -1;
  }
  size = fread(data, 1, want + 1, f);
  fclose(f);
  int rc = -1;
  uint64_t fkey;
  uint32_t fcount;
  if (size != want) {
    *why = "has the wrong size for this file (another asset, or damaged)";
    goto done;
  }
  memcpy(&fkey, data + 8, 8);
  memcpy(&fcount, data + 16, 4);
  if (memcmp(data, cache_magic, 8) || fkey != key || fcount != skinned) {
    *why = "was made for another asset or version";
    goto done;
  }
  size_t at = 24;
  for (size_t k = 0; k < draws; ++k) {
    df_gltf_draw dr;
    if (df_gltf_get_draw(g, k, &dr) || dr.skin < 0) continue;
    uint32_t idx;
    uint64_t n;
    memcpy(&idx, data + at, 4);
    memcpy(&n, data + at + 8, 8);
    if (idx != k || n != dr.vertex_count) {
      *why = "does not list this file's draws";
      goto done;
    }
    float *c = malloc(12 * (n ? n : 1));
    if (!c) {
      *why = "cannot be read (out of memory)";
      goto done;
    }
    memcpy(c, data + at + 16, 12 * n);
    df_status st = df_gltf_set_cor_centers(g, k, c);
    free(c);
    if (st) {
      *why = "holds a value that is not finite";
      goto done;
    }
    at += 16 + 12 * n;
  }
  rc = 0;
done:
  free(data);
  return rc;
}

/* Writes the draws' centers (after a CoR pose) to the cache, atomically. */
static df_status cache_write(df_context *ctx, const df_gltf *g, size_t draws, const char *path) {
  size_t size;
  uint32_t skinned;
  uint64_t key = cache_key(g, draws, &size, &skinned);
  unsigned char *buf = calloc(1, size);
  if (!buf) return DF_ERR_OUT_OF_MEMORY;
  memcpy(buf, cache_magic, 8);
  memcpy(buf + 8, &key, 8);
  memcpy(buf + 16, &skinned, 4);
  size_t at = 24;
  for (size_t k = 0; k < draws; ++k) {
    df_gltf_draw dr;
    const float *c;
    if (df_gltf_get_draw(g, k, &dr) || dr.skin < 0) continue;
    if (df_gltf_cor_centers(g, k, &c) || !c) {
      free(buf);
      return DF_ERR_INVALID_ARGUMENT;
    }
    uint32_t idx = (uint32_t)k;
    uint64_t n = dr.vertex_count;
    memcpy(buf + at, &idx, 4);
    memcpy(buf + at + 8, &n, 8);
    memcpy(buf + at + 16, c, 12 * n);
    at += 16 + 12 * n;
  }
  df_status st = df_output_write_all(ctx, path, buf, size);
  free(buf);
  return st;
}

static const char *const method_names[] = {"lbs", "dqs", "cor", "dm", "ddm", NULL};
static const int method_values[] = {DF_SKIN_LBS, DF_SKIN_DQS, DF_SKIN_COR, DF_SKIN_DM, DF_SKIN_DDM};

int cli_skin(int argc, char **argv) {
  cli_common common = {0};
  const char *out = NULL, *anim_key = NULL, *frames_text = NULL, *cor_cache = NULL, *args[1];
  int method_arg = DF_SKIN_LBS;
  double time = NAN, fps = 30;
  long fa = 0, fb = 0;
  const cli_opt opts[] = {{.name = "--method",
                           .kind = CLI_CHOICE,
                           .target = &method_arg,
                           .help = "linear blend, dual quaternion, optimised centers of rotation (the\n"
                                   "centers are computed at the first frame: seconds for 10^4 vertices), or\n"
                                   "delta mush (uniform smoothing, the library's default iterations and step),\n"
                                   "or direct delta mush (variant 0, its precompute at the first frame)",
                           .def = "lbs",
                           .choices = method_names,
                           .values = method_values},
                          {.name = "--anim",
                           .arg = "N|NAME",
                           .kind = CLI_TEXT,
                           .target = &anim_key,
                           .help = "animation by index or name",
                           .def = "the first"},
                          {.name = "--time",
                           .arg = "T",
                           .kind = CLI_REAL,
                           .target = &time,
                           .help = "one pose at T seconds (clamped to the animation's keys)",
                           .def = "its start"},
                          {.name = "--frames",
                           .arg = "A:B",
                           .kind = CLI_TEXT,
                           .target = &frames_text,
                           .help = "frames A..B (inclusive) at --fps: frame k is at k/F s"},
                          {.name = "--fps",
                           .arg = "F",
                           .kind = CLI_POSITIVE,
                           .target = &fps,
                           .help = "frames per second of --frames",
                           .def = "30"},
                          {.name = "--cor-cache",
                           .arg = "FILE",
                           .kind = CLI_TEXT,
                           .target = &cor_cache,
                           .help = "--method cor: read the centers from FILE when it was made for this\n"
                                   "asset, else compute them and write FILE"},
                          {.name = "--out",
                           .arg = "PATH",
                           .kind = CLI_TEXT,
                           .target = &out,
                           .help = ".obj/.ply/.off/.stl or .gltf/.glb; a %04d in PATH writes one file per\n"
                                   "frame; several frames into one .gltf/.glb play back as an animation\n"
                                   "(materials, textures and UVs are not written)",
                           .def = "nothing written"},
                          {0}};
  const cli_spec spec = {.name = "skin",
                         .synopsis = "FILE.{gltf,glb} [options]",
                         .about =
                             "Poses every mesh of the file's scene in world space: morph targets, then skinning,\n"
                             "at a time of an animation (the rest pose when the file has none). A summary is\n"
                             "printed either way.\n",
                         .opts = opts,
                         .common = CLI_COMMON_ALL,
                         .min_args = 1,
                         .max_args = 1,
                         .args = args,
                         .arg_what = "file"};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  const char *path = args[0];
  const df_skin_method method = (df_skin_method)method_arg;
  const int have_frames = frames_text != NULL;
  if (have_frames && parse_frames(frames_text, &fa, &fb)) {
    fprintf(stderr, "deform skin: --frames '%s': expected A:B with 0 <= A <= B (at most 100000 frames)\n", frames_text);
    return 2;
  }
  if (have_frames && !isnan(time)) {
    fprintf(stderr, "deform skin: --time and --frames exclude each other\n");
    return 2;
  }
  if (cli_check_out("deform skin", out, 1)) return 2;
  const int frames = have_frames ? (int)(fb - fa + 1) : 1;
  if (out && frames > 1 && !has_pattern(out) && !gltf_ext(out)) {
    fprintf(stderr, "deform skin: %d frames into '%s': use a %%04d pattern or a .gltf/.glb file\n", frames, out);
    return 2;
  }
  df_context *ctx;
  int crc = cli_context("deform skin", &common, &ctx);
  if (crc) return crc;
  df_status st = DF_OK;
  df_gltf *g = NULL;
  df_gltf_writer *w = NULL;
  int rc = 0;
  if ((st = cli_read_gltf(ctx, path, &g))) {
    rc = fail("", st, ctx);
    goto done;
  }
  df_gltf_info info;
  df_gltf_get_info(g, &info);
  if (!common.quiet)
    for (size_t k = 0; k < info.warning_count; ++k)
      fprintf(stderr, "deform skin: warning: %s\n", df_gltf_warning(g, k));
  if (info.draw_count == 0) {
    fprintf(stderr, "deform skin: %s: the scene draws no mesh; nothing to pose\n", path);
    rc = 1;
    goto done;
  }
  int have_anim = info.animation_count > 0;
  uint32_t anim = 0;
  if (anim_key) {
    if ((st = df_gltf_find_animation(g, anim_key, &anim))) { /* --anim names what the file lacks: usage */
      fprintf(stderr, "deform skin: --anim '%s': %s\n", anim_key, df_last_error(ctx));
      rc = 2;
      goto done;
    }
  }
  df_gltf_animation_info ai = {"", 0, 0, 0, 0};
  if (have_anim) df_gltf_get_animation(g, anim, &ai);
  if (out && frames > 1 && !has_pattern(out) && (st = df_gltf_writer_create(ctx, &w))) {
    rc = fail("", st, ctx);
    goto done;
  }
  int cache_state = 0; /* 1 read, 2 to write */
  if (cor_cache && method == DF_SKIN_COR) {
    const char *why = NULL;
    if (access(cor_cache, F_OK) == 0 && cache_read(ctx, g, info.draw_count, cor_cache, &why) == 0) {
      cache_state = 1;
    } else {
      if (why && !common.quiet)
        fprintf(stderr, "deform skin: warning: --cor-cache '%s' %s; computing the centers anew\n", cor_cache, why);
      cache_state = 2;
    }
  } else if (cor_cache && !common.quiet) {
    fprintf(stderr, "deform skin: warning: --cor-cache is only read with --method cor\n");
  }
  const int bar = !common.quiet && frames > 1 && isatty(2);
  double total_ms = 0, lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (int f = 0; f < frames; ++f) {
    double t = have_frames ? (double)(fa + f) / fps : isnan(time) ? ai.start : time;
    double t0 = now_ms();
    if (have_anim)
      st = df_gltf_animate(g, anim, t);
    else
      st = df_gltf_reset_pose(g);
    if (!st) st = df_gltf_pose(g, method);
    total_ms += now_ms() - t0;
    if (st) {
      char what[64];
      snprintf(what, sizeof what, "frame at %.4g s", t);
      rc = fail(what, st, ctx);
      goto done;
    }
    if (f == frames - 1)
      for (size_t k = 0; k < info.draw_count; ++k) {
        df_gltf_draw dr;
        df_gltf_get_draw(g, k, &dr);
        for (size_t i = 0; i < dr.vertex_count; ++i)
          for (int c = 0; c < 3; ++c)
            lo[c] = fmin(lo[c], dr.positions[3 * i + (size_t)c]), hi[c] = fmax(hi[c], dr.positions[3 * i + (size_t)c]);
      }
    if (w) {
      if ((st = df_gltf_writer_add_frame(w, g, t))) {
        rc = fail("", st, ctx);
        goto done;
      }
    } else if (out) {
      char file[4096];
      expand_pattern(out, fa + f, file, sizeof file);
      if (gltf_ext(file)) {
        df_gltf_writer *one;
        if (!(st = df_gltf_writer_create(ctx, &one))) {
          if (!(st = df_gltf_writer_add_frame(one, g, t))) st = df_gltf_writer_write(one, file);
          df_gltf_writer_destroy(one);
        }
      } else {
        df_mesh m;
        if (!(st = df_gltf_posed_mesh(g, &m))) {
          st = df_mesh_write(ctx, file, &m, 0);
          df_mesh_free(&m);
        }
      }
      if (st) {
        rc = fail("", st, ctx);
        goto done;
      }
    }
    progress(bar, f + 1, frames);
  }
  if (w && (st = df_gltf_writer_write(w, out))) {
    rc = fail("", st, ctx);
    goto done;
  }
  if (cache_state == 2 && (st = cache_write(ctx, g, info.draw_count, cor_cache))) {
    rc = fail("--cor-cache", st, ctx);
    goto done;
  }
  if (!common.quiet) {
    printf("%s\n", path);
    printf("  device      %s\n", df_context_device_name(ctx));
    printf("  draws       %zu (%zu vertices, %zu triangles)\n", info.draw_count, info.vertex_count,
           info.triangle_count);
    printf("  method      %s\n", method == DF_SKIN_LBS   ? "LBS"
                                    : method == DF_SKIN_DQS ? "DQS"
                                    : method == DF_SKIN_COR ? "CoR"
                                    : method == DF_SKIN_DM  ? "delta mush"
                                                            : "direct delta mush");
    if (have_anim)
      printf("  animation   %u '%s' (%.3f .. %.3f s)\n", anim, ai.name, ai.start, ai.end);
    else
      printf("  animation   none (rest pose)\n");
    if (have_frames)
      printf("  frames      %ld..%ld at %g fps\n", fa, fb, fps);
    else
      printf("  time        %.4g s\n", isnan(time) ? ai.start : time);
    printf("  pose        %.3f ms/frame (mean, morph + skin + transfers)\n", total_ms / frames);
    printf("  bounds      [%.4g %.4g %.4g] .. [%.4g %.4g %.4g] (last frame)\n", lo[0], lo[1], lo[2], hi[0], hi[1],
           hi[2]);
    if (cache_state)
      printf("  centers     %s %s\n", cache_state == 1 ? "read from" : "computed, written to", cor_cache);
    if (out)
      printf("  wrote       %s%s\n", out, w ? " (one file, frames as an animation)" : "");
    else
      printf("  (no --out: nothing written)\n");
  }
done:
  df_gltf_writer_destroy(w);
  df_gltf_destroy(g);
  df_context_destroy(ctx);
  return rc;
}
