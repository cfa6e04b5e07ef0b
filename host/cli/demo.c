/* deform demo: a procedural two-bone cylinder twists 180 degrees and bends
 * over a short animation; skinned with LBS, DQS, CoR, delta mush and direct
 * delta mush, each frame checked
 * against the reference; OBJ frames under --out; a short report. */
#include "cli.h"
#include "support/fixtures.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* Pose of frame t in [0,1]: bone 0 fixed; bone 1 twisted by pi*t about the
 * axis and bent by 0.6*sin(pi t) rad about z through the joint. */
static void pose(const df_cylinder *c, double t, float *mats) {
  static const float identity[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  memcpy(mats, identity, sizeof identity);
  float twist[12], bend[12];
  const float yaxis[3] = {0, 1, 0}, zaxis[3] = {0, 0, 1};
  const float *joint = c->bone_origins + 3;
  df_affine_rotation(twist, yaxis, (float)(M_PI * t), joint);
  df_affine_rotation(bend, zaxis, (float)(0.6 * sin(M_PI * t)), joint);
  /* mats[1] = bend * twist (twist first) */
  float *m = mats + 12;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) {
      double s = (j == 3) ? bend[4 * i + 3] : 0.0;
      for (int k = 0; k < 3; ++k) s += (double)bend[4 * i + k] * twist[4 * k + j];
      m[4 * i + j] = (float)s;
    }
  }
}

/* Mean and minimum distance from the y axis over ring `ring`. */
static void ring_radius(const float *p, const df_cylinder *c, uint32_t segments, uint32_t ring, double *mean,
                        double *min) {
  double s = 0, mn = INFINITY;
  for (uint32_t k = 0; k < segments; ++k) {
    const float *q = p + 3 * ((size_t)ring * segments + k);
    double r = sqrt((double)q[0] * q[0] + (double)q[2] * q[2]);
    s += r;
    if (r < mn) mn = r;
  }
  (void)c;
  *mean = s / segments;
  *min = mn;
}

int cli_demo(int argc, char **argv) {
  cli_common common = {0};
  const char *outdir = "out";
  long frames_arg = 24;
  int no_write = 0;
  const cli_opt opts[] = {
      {.name = "--out",
       .arg = "DIR",
       .kind = CLI_TEXT,
       .target = &outdir,
       .help = "where the OBJ frames go",
       .def = "out"},
      {.name = "--frames",
       .arg = "N",
       .kind = CLI_INT,
       .target = &frames_arg,
       .help = "frames over the animation",
       .def = "24",
       .lo = 2,
       .hi = 10000},
      {.name = "--no-write", .kind = CLI_FLAG, .target = &no_write, .help = "write nothing, report only"},
      {0}};
  const cli_spec spec = {.name = "demo",
                         .synopsis = "[options]",
                         .about =
                             "Skins a procedural two-bone cylinder (65 rings x 48 segments) that twists to 180\n"
                             "degrees while bending, with LBS, DQS, optimised centers of rotation (CoR), delta\n"
                             "mush (DM) and direct delta mush (DDM), checking every frame against the reference\n"
                             "path. Writes DIR/demo_{lbs,dqs,cor,dm,ddm}_NNNN.obj and DIR/demo_rig.glb.\n",
                         .opts = opts,
                         .common = CLI_COMMON_ALL};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  const int write = !no_write, frames = (int)frames_arg;
  /* The demo always compares against the reference. */
  common.options.flags |= DF_CONTEXT_CHECK;
  df_context *ctx = NULL;
  int crc = cli_context("deform demo", &common, &ctx);
  if (crc) return crc;
  df_status st = DF_OK;
  const uint32_t rings = 65, segments = 48;
  df_cylinder cyl;
  if ((st = df_cylinder_create(rings, segments, 0.25f, 2.0f, 2, 0.25f, &cyl))) {
    fprintf(stderr, "deform demo: cannot build the cylinder: %s\n", df_status_string(st));
    df_context_destroy(ctx);
    return 1;
  }
  size_t n = cyl.vertex_count;
  df_skin_desc desc = {
      .vertex_count = n,
      .influences = 2,
      .joint_count = 2,
      .positions = {cyl.positions, n * 12, 0},
      .normals = {cyl.normals, n * 12, 0},
      .joints = {cyl.joints, n * 4, 0},
      .weights = {cyl.weights, n * 8, 0},
      .method = DF_SKIN_LBS,
  };
  df_skin *skin = NULL;
  float *pos = malloc(n * 12), *nrm = malloc(n * 12);
  double *ms = malloc(sizeof(double) * 5 * (size_t)frames);
  int rc = 0;
  if (!pos || !nrm || !ms) {
    fprintf(stderr, "deform demo: out of memory\n");
    rc = 1;
    goto done;
  }
  if ((st = df_skin_create(ctx, &desc, &skin))) {
    fprintf(stderr, "deform demo: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  df_cor_report cor;
  const df_cor_desc cd = {cyl.triangle_count, {cyl.triangles, cyl.triangle_count * 12, 0}, 0, 0};
  if ((st = df_skin_cor_centers(skin, &cd, NULL, &cor))) {
    fprintf(stderr, "deform demo: centers of rotation: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  const df_dm_desc dd = {cyl.triangle_count, {cyl.triangles, cyl.triangle_count * 12, 0}, 0, 0, DF_SMOOTH_UNIFORM};
  if ((st = df_skin_delta_mush(skin, &dd, NULL))) {
    fprintf(stderr, "deform demo: delta mush: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  const df_ddm_desc ddd = {cyl.triangle_count, {cyl.triangles, cyl.triangle_count * 12, 0}, 0, 0, 0, 0, 0,
                           DF_SMOOTH_UNIFORM};
  if ((st = df_skin_direct_delta_mush(skin, &ddd, NULL))) {
    fprintf(stderr, "deform demo: direct delta mush: %s: %s\n", df_status_string(st), df_last_error(ctx));
    rc = cli_exit_code(st);
    goto done;
  }
  if (write && mkdir(outdir, 0777) != 0 && errno != EEXIST) {
    fprintf(stderr, "deform demo: cannot create %s: %s\n", outdir, strerror(errno));
    rc = 1;
    goto done;
  }
  double max_err[5] = {0}, radius_mean[5] = {0}, radius_min[5] = {0}, volume[5] = {0};
  const double rest_volume = df_cylinder_volume(&cyl, cyl.positions);
  df_context_info cinfo;
  df_context_get_info(ctx, &cinfo);
  int check = (cinfo.flags & DF_CONTEXT_CHECK) != 0;
  const char *names[5] = {"lbs", "dqs", "cor", "dm", "ddm"}, *labels[5] = {"LBS", "DQS", "CoR", "DM ", "DDM"};
  const df_skin_method methods[5] = {DF_SKIN_LBS, DF_SKIN_DQS, DF_SKIN_COR, DF_SKIN_DM, DF_SKIN_DDM};
  float mats[24];
  for (int m = 0; m < 5; ++m) {
    df_skin_set_method(skin, methods[m]);
    for (int f = 0; f < frames; ++f) {
      pose(&cyl, (double)f / (frames - 1), mats);
      df_skin_output out = {{pos, n * 12, 0}, {nrm, n * 12, 0}, {NULL, 0, 0}};
      if ((st = df_skin_run(skin, &(df_skin_input){DF_VIEW(mats, sizeof mats / sizeof *mats)}, &out))) {
        fprintf(stderr, "deform demo: %s frame %d: %s: %s\n", names[m], f, df_status_string(st), df_last_error(ctx));
        rc = cli_exit_code(st);
        goto done;
      }
      df_skin_info info;
      df_skin_get_info(skin, &info);
      if (info.last_check_error > max_err[m]) max_err[m] = info.last_check_error;
      ms[m * frames + f] = info.last_run_ms;
      if (f == (frames - 1) / 2) volume[m] = df_cylinder_volume(&cyl, pos) / rest_volume - 1.0; /* the bend's peak */
      if (write) {
        char path[4096];
        snprintf(path, sizeof path, "%s/demo_%s_%04d.obj", outdir, names[m], f);
        if (cli_write_obj(path, pos, nrm, n, cyl.triangles, cyl.triangle_count)) {
          rc = 1;
          goto done;
        }
      }
    }
    /* The last frame is the pure 180-degree twist (the bend is back to 0). */
    ring_radius(pos, &cyl, segments, rings / 2, &radius_mean[m], &radius_min[m]);
  }
  printf("libdeform demo: two-bone cylinder, 180-degree twist + bend, %d frames\n", frames);
  printf("  device      %s\n", df_context_device_name(ctx));
  printf("  vertices    %zu (%zu triangles), 2 influences\n", n, cyl.triangle_count);
  printf("  CoR centers %.1f ms (%zu sub-triangles, %zu distinct weights)\n", cor.ms, cor.subdivided_triangles,
         cor.distinct_weights);
  for (int m = 0; m < 5; ++m) {
    /* Median over frames after the first (which builds the kernel). */
    qsort(ms + m * frames + 1, (size_t)frames - 1, sizeof(double), cmp_double);
    double med = ms[m * frames + 1 + (frames - 1) / 2];
    printf("  %s         %.3f ms/frame (median, transfers included); first frame %.1f ms", labels[m], med,
           ms[m * frames]);
    if (check) printf("; max error vs reference %.2e", max_err[m]);
    printf("\n");
  }
  if (!check) printf("  (reference backend: nothing to check against)\n");
  printf("  middle cross-section radius at 180 degrees (rest %.3f):\n", cyl.radius);
  printf("    LBS mean %.4f (%.1f%% of rest), min %.4f  <- candy-wrapper collapse\n", radius_mean[0],
         100.0 * radius_mean[0] / cyl.radius, radius_min[0]);
  printf("    DQS mean %.4f (%.1f%% of rest), min %.4f\n", radius_mean[1], 100.0 * radius_mean[1] / cyl.radius,
         radius_min[1]);
  printf("    CoR mean %.4f (%.1f%% of rest), min %.4f\n", radius_mean[2], 100.0 * radius_mean[2] / cyl.radius,
         radius_min[2]);
  printf("    DM  mean %.4f (%.1f%% of rest), min %.4f\n", radius_mean[3], 100.0 * radius_mean[3] / cyl.radius,
         radius_min[3]);
  printf("    DDM mean %.4f (%.1f%% of rest), min %.4f\n", radius_mean[4], 100.0 * radius_mean[4] / cyl.radius,
         radius_min[4]);
  printf("  volume change at the bend's peak (frame %d): LBS %+.2f%%, DQS %+.2f%%, CoR %+.2f%%, DM %+.2f%%, "
         "DDM %+.2f%%\n",
         (frames - 1) / 2, 100 * volume[0], 100 * volume[1], 100 * volume[2], 100 * volume[3], 100 * volume[4]);
  if (write) {
    /* The same rig as an animated, skinned, morphing glTF for viewers and `deform skin`. */
    char path[4096];
    snprintf(path, sizeof path, "%s/demo_rig.glb", outdir);
    df_cylinder_gltf_options go = {25, 2.0f, 1.0f, 1};
    if ((st = df_cylinder_write_gltf(ctx, &cyl, &go, path))) {
      fprintf(stderr, "deform demo: %s: %s\n", df_status_string(st), df_last_error(ctx));
      rc = cli_exit_code(st);
      goto done;
    }
    printf("  wrote %s/demo_{lbs,dqs,cor,dm,ddm}_0000..%04d.obj and %s (try: deform skin %s --time 0.5)\n", outdir, frames - 1,
           path, path);
  }
done:
  free(pos);
  free(nrm);
  free(ms);
  df_skin_destroy(skin);
  df_cylinder_free(&cyl);
  df_context_destroy(ctx);
  return rc;
}
