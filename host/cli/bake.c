/* deform bake MANIFEST: bakes a manifest's jobs (or one shard or chunk of
 * them) to files, resumable through each job's ledger (docs/bake.md). */
#include "cli.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int fail(df_context *ctx, df_status st) {
  fprintf(stderr, "deform bake: %s: %s\n", df_status_string(st), df_last_error(ctx));
  return cli_exit_code(st);
}

int cli_bake(int argc, char **argv) {
  cli_common common = {0};
  const char *shard = NULL, *args[1];
  long chunk = -1;
  int list = 0, check = 0, outside = 0;
  const cli_opt opts[] = {
      {.name = "--shard",
       .arg = "I/N",
       .kind = CLI_TEXT,
       .target = &shard,
       .help = "run the chunks c with c % N == I (0 <= I < N)",
       .def = "0/1: every chunk"},
      {.name = "--chunk", .arg = "K", .kind = CLI_INT, .target = &chunk, .lo = 0, .hi = 1e15, .help = "run chunk K only (see --list)"},
      {.name = "--list", .kind = CLI_FLAG, .target = &list, .help = "print the chunks (index, job, first frame, frames) and stop"},
      {.name = "--check",
       .kind = CLI_FLAG,
       .target = &check,
       .help = "load every job's asset and sequence, check it, and stop"},
      {.name = "--allow-outside",
       .kind = CLI_FLAG,
       .target = &outside,
       .help = "let the manifest name absolute paths and '..' (trusted manifests)"},
      {0}};
  const cli_spec spec = {
      .name = "bake",
      .synopsis = "MANIFEST.json [options]",
      .about = "Bakes the manifest's jobs (glTF animations, SMPL-style bodies with pose files, face rigs with\n"
               "weight files) to one file per frame. Frames are cut into chunks; a shard runs every N-th chunk,\n"
               "so a render farm runs `deform bake M --shard I/N` for I = 0..N-1 (or --chunk K per chunk).\n"
               "Before baking, the jobs this run touches are checked with their assets: a bad job fails\n"
               "before anything is written. Frames already baked (the output matches the job's NAME.done\n"
               "ledger) are skipped, so a killed bake resumes and a repeated one changes nothing.\n",
      .opts = opts,
      .common = CLI_COMMON_CONTEXT | CLI_COMMON_QUIET,
      .min_args = 1,
      .max_args = 1,
      .args = args,
      .arg_what = "manifest",
      .footer = "The manifest's format, the ledger and the Dask driver: docs/bake.md.\n"};
  int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  long index = 0, count = 1;
  if (shard) {
    char *slash = strchr(shard, '/');
    char head[32];
    if (!slash || (size_t)(slash - shard) >= sizeof head) {
      fprintf(stderr, "deform bake: --shard '%s': write I/N, e.g. 0/4\n", shard);
      return 2;
    }
    snprintf(head, sizeof head, "%.*s", (int)(slash - shard), shard);
    if (cli_parse_long("bake", "--shard N", slash + 1, 1, 1000000, &count) ||
        cli_parse_long("bake", "--shard I", head, 0, count - 1, &index))
      return 2;
  }
  df_context *ctx = NULL;
  int rc = cli_context("bake", &common, &ctx);
  if (rc) return rc;
  df_bake *bake = NULL;
  df_status st = df_bake_open(ctx, args[0], outside ? DF_BAKE_ALLOW_OUTSIDE_PATHS : 0, &bake);
  if (st) {
    rc = fail(ctx, st);
    df_context_destroy(ctx);
    return rc;
  }
  df_bake_info info;
  df_bake_get_info(bake, &info);
  if (chunk >= 0 && (size_t)chunk >= info.chunk_count) {
    fprintf(stderr, "deform bake: --chunk %ld: the manifest has %zu chunks (0..%zu)\n", chunk, info.chunk_count,
            info.chunk_count - 1);
    df_bake_destroy(bake);
    df_context_destroy(ctx);
    return 2;
  }
  /* The chunks of this run, and the jobs they touch (each checked once). */
  size_t first = chunk >= 0 ? (size_t)chunk : (size_t)index, step = chunk >= 0 ? info.chunk_count : (size_t)count;
  if (list) {
    printf("chunk job first frames\n");
    for (size_t c = first; c < info.chunk_count; c += step) {
      df_bake_chunk_info ci;
      df_bake_get_chunk(bake, c, &ci);
      printf("%zu %s %llu %llu\n", c, ci.job_name, (unsigned long long)ci.first_frame, (unsigned long long)ci.frame_count);
    }
    goto done;
  }
  size_t last_job = (size_t)-1;
  for (size_t c = check ? 0 : first; c < info.chunk_count && !st; c += check ? 1 : step) {
    df_bake_chunk_info ci;
    df_bake_get_chunk(bake, c, &ci);
    if (ci.job != last_job) st = df_bake_check_job(bake, ci.job), last_job = ci.job;
  }
  if (st) {
    rc = fail(ctx, st);
    goto done;
  }
  if (check) {
    if (!common.quiet) printf("%zu jobs, %zu chunks, %llu frames: all checked\n", info.job_count, info.chunk_count, (unsigned long long)info.frame_count);
    goto done;
  }
  df_bake_report total = {0};
  size_t chunks = 0;
  for (size_t c = first; c < info.chunk_count; c += step) {
    df_bake_report r;
    if ((st = df_bake_run_chunk(bake, c, &r))) {
      rc = fail(ctx, st);
      break;
    }
    total.written += r.written, total.skipped += r.skipped, total.redone += r.redone, total.ms += r.ms;
    ++chunks;
  }
  if (!common.quiet)
    printf("%zu chunks: %llu frames written (%llu redone), %llu skipped, %.0f ms (%.1f frames/s)\n", chunks,
           (unsigned long long)total.written, (unsigned long long)total.redone, (unsigned long long)total.skipped,
           total.ms, total.ms > 0 ? 1000.0 * (double)total.written / total.ms : 0.0);
done:
  df_bake_destroy(bake);
  df_context_destroy(ctx);
  return rc;
}
