/* deform bake's engine: the public df_bake_* calls, the chunk loop and
 * the per-job ledger (deform.h, "bake"; docs/bake.md). */
#include "bake/bake_internal.h"
#include "core/output.h"

#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#define LEDGER_HEAD "# libdeform bake ledger 1: frame size fnv1a64 file\n"
#define LEDGER_FLUSH_FRAMES 16
#define PATH_CAP 4096

df_status df_bake_open(df_context *ctx, const char *manifest, uint32_t flags, df_bake **out) {
  if (!ctx || !manifest || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_bake_open: NULL argument");
  *out = NULL;
  if (flags & ~DF_BAKE_ALLOW_OUTSIDE_PATHS) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_bake_open: unknown flags 0x%x", flags);
  df_bake *b = calloc(1, sizeof *b);
  if (!b) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_bake_open: out of memory");
  b->ctx = ctx, b->flags = flags;
  bake_asset_free(&b->asset);
  df_status st = bake_parse_manifest(b, manifest);
  if (st) {
    df_bake_destroy(b);
    return st;
  }
  *out = b;
  return DF_OK;
}

void df_bake_destroy(df_bake *b) {
  if (!b) return;
  bake_asset_free(&b->asset);
  for (size_t k = 0; k < b->job_count; ++k) bake_job_free(&b->jobs[k]);
  free(b->jobs), free(b->chunk_start), free(b);
}

df_status df_bake_get_info(const df_bake *b, df_bake_info *info) {
  if (!b || !info) return df_fail(b ? b->ctx : NULL, DF_ERR_INVALID_ARGUMENT, "df_bake_get_info: NULL argument");
  info->job_count = b->job_count;
  info->chunk_count = b->chunk_start[b->job_count];
  info->frame_count = b->frame_count;
  return DF_OK;
}

/* The job holding chunk c (binary search over chunk_start). */
static size_t job_of(const df_bake *b, size_t c) {
  size_t lo = 0, hi = b->job_count;
  while (hi - lo > 1) {
    size_t mid = lo + (hi - lo) / 2;
    if (b->chunk_start[mid] <= c) lo = mid;
    else hi = mid;
  }
  return lo;
}

df_status df_bake_get_chunk(const df_bake *b, size_t chunk, df_bake_chunk_info *info) {
  if (!b || !info) return df_fail(b ? b->ctx : NULL, DF_ERR_INVALID_ARGUMENT, "df_bake_get_chunk: NULL argument");
  if (chunk >= b->chunk_start[b->job_count])
    return df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT, "df_bake_get_chunk: chunk %zu of %zu", chunk, b->chunk_start[b->job_count]);
  size_t job = job_of(b, chunk);
  const bake_job *j = &b->jobs[job];
  info->job = job;
  info->job_name = j->name;
  info->first_frame = j->first + (uint64_t)(chunk - b->chunk_start[job]) * j->chunk_frames;
  uint64_t left = j->last + 1 - info->first_frame;
  info->frame_count = left < j->chunk_frames ? left : j->chunk_frames;
  return DF_OK;
}

df_status df_bake_check_job(df_bake *b, size_t job) {
  if (!b) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "df_bake_check_job: NULL bake");
  if (job >= b->job_count) return df_fail(b->ctx, DF_ERR_INVALID_ARGUMENT, "df_bake_check_job: job %zu of %zu", job, b->job_count);
  return bake_load(b, job);
}

/* ---- the ledger: one record per frame of the job's range. */

typedef struct record {
  int valid;
  uint64_t size, hash;
} record;

/* Reads NAME.done into rec (frames first..last); lines that do not parse,
 * or name another frame or file, are ignored (their frames are redone). */
static void ledger_read(const bake_job *j, record *rec) {
  FILE *f = fopen(j->ledger, "rb");
  if (!f) return;
  char line[PATH_CAP + 128], expect[PATH_CAP];
  while (fgets(line, sizeof line, f)) {
    unsigned long long frame, size, hash;
    int at = -1;
    /* the file name is the rest of the line: it may hold spaces */
    if (line[0] == '#' || sscanf(line, "%llu %llu %16llx %n", &frame, &size, &hash, &at) != 3 || at < 0) continue;
    char *name = line + at;
    name[strcspn(name, "\n")] = 0;
    if (frame < j->first || frame > j->last) continue;
    snprintf(expect, sizeof expect, "%s%0*llu%s", j->out_prefix, j->digits, frame, j->out_suffix);
    if (strcmp(name, expect)) continue;
    rec[frame - j->first] = (record){1, size, hash};
  }
  fclose(f);
}

/* Merges this chunk's records into the ledger on disk under an exclusive
 * flock (other shards of the job may be merging too) and rewrites it
 * through a temporary file. */
static df_status ledger_merge(df_bake *b, const bake_job *j, const record *mine, uint64_t first, uint64_t count) {
  char lock_path[PATH_CAP];
  snprintf(lock_path, sizeof lock_path, "%s/.%s.done.lock", j->out_dir, j->name);
  int fd = open(lock_path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return df_fail(b->ctx, DF_ERR_IO, "job '%s': %s: cannot open: %s", j->name, lock_path, strerror(errno));
  if (flock(fd, LOCK_EX) != 0) {
    close(fd);
    return df_fail(b->ctx, DF_ERR_IO, "job '%s': %s: cannot lock: %s", j->name, lock_path, strerror(errno));
  }
  uint64_t frames = j->last - j->first + 1;
  record *all = calloc(frames, sizeof *all);
  df_status st = DF_OK;
  if (!all) st = df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory for a ledger of %llu frames", (unsigned long long)frames);
  char *text = NULL;
  size_t len = 0;
  FILE *mem = st ? NULL : open_memstream(&text, &len);
  if (!st && !mem) st = df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  if (!st) {
    ledger_read(j, all);
    for (uint64_t k = 0; k < count; ++k)
      if (mine[k].valid) all[first - j->first + k] = mine[k];
    fputs(LEDGER_HEAD, mem);
    for (uint64_t k = 0; k < frames; ++k)
      if (all[k].valid)
        fprintf(mem, "%llu %llu %016llx %s%0*llu%s\n", (unsigned long long)(j->first + k), (unsigned long long)all[k].size,
                (unsigned long long)all[k].hash, j->out_prefix, j->digits, (unsigned long long)(j->first + k), j->out_suffix);
    fclose(mem);
    st = text ? df_output_write_all(b->ctx, j->ledger, text, len) : df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  }
  free(text);
  free(all);
  flock(fd, LOCK_UN);
  close(fd);
  return st;
}

/* Size and FNV-1a of a file; non-zero when it cannot be read. */
static int hash_file(const char *path, uint64_t *size, uint64_t *hash) {
  FILE *f = fopen(path, "rb");
  if (!f) return 1;
  unsigned char buf[1 << 16];
  uint64_t h = DF_FNV1A64_SEED, n = 0;
  for (size_t got; (got = fread(buf, 1, sizeof buf, f)) > 0;) h = df_fnv1a64(h, buf, got), n += got;
  int err = ferror(f);
  fclose(f);
  *size = n, *hash = h;
  return err;
}

static df_status make_folders(df_bake *b, const bake_job *j) {
  char p[PATH_CAP];
  snprintf(p, sizeof p, "%s", j->out_dir);
  for (char *c = p + 1;; ++c) {
    if (*c != '/' && *c) continue;
    char keep = *c;
    *c = 0;
    if (mkdir(p, 0777) != 0 && errno != EEXIST)
      return df_fail(b->ctx, DF_ERR_IO, "job '%s': cannot make the folder %s: %s", j->name, p, strerror(errno));
    if (!keep) return DF_OK;
    *c = keep;
  }
}

df_status df_bake_run_chunk(df_bake *b, size_t chunk, df_bake_report *report) {
  df_bake_chunk_info ci;
  df_status st = df_bake_get_chunk(b, chunk, &ci);
  if (st) return st;
  double t0 = df_now_ms();
  const bake_job *j = &b->jobs[ci.job];
  df_bake_report r = {0};
  record *known = calloc(j->last - j->first + 1, sizeof *known), *mine = calloc(ci.frame_count, sizeof *mine);
  if (!known || !mine) {
    free(known), free(mine);
    return df_fail(b->ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  }
  ledger_read(j, known);
  uint64_t pending = 0;
  char path[PATH_CAP];
  for (uint64_t k = 0; k < ci.frame_count && !st; ++k) {
    uint64_t frame = ci.first_frame + k, size, hash;
    if (bake_frame_path(j, frame, path, sizeof path)) {
      st = df_fail(b->ctx, DF_ERR_LIMIT, "job '%s': the output path of frame %llu is too long", j->name, (unsigned long long)frame);
      break;
    }
    const record *kn = &known[frame - j->first];
    int exists = access(path, F_OK) == 0;
    if (exists && kn->valid && !hash_file(path, &size, &hash) && size == kn->size && hash == kn->hash) {
      r.skipped++;
      continue;
    }
    /* Only now: a fully baked chunk loads nothing. */
    if ((st = bake_load(b, ci.job)) || (st = make_folders(b, j)) || (st = bake_frame(b, ci.job, frame, path))) break;
    if (hash_file(path, &size, &hash)) {
      st = df_fail(b->ctx, DF_ERR_IO, "job '%s': %s: cannot read back what was written", j->name, path);
      break;
    }
    mine[k] = (record){1, size, hash};
    r.written++;
    r.redone += exists;
    if (++pending == LEDGER_FLUSH_FRAMES) {
      pending = 0;
      if ((st = ledger_merge(b, j, mine, ci.first_frame, ci.frame_count))) break;
    }
  }
  /* Frames baked before a failure are kept in the ledger too. */
  if (pending) {
    df_status lst = ledger_merge(b, j, mine, ci.first_frame, ci.frame_count);
    if (!st) st = lst;
  }
  free(known), free(mine);
  r.ms = df_now_ms() - t0;
  if (report) *report = r;
  return st;
}
