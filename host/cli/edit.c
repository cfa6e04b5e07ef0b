/* The editing commands' shared driver (cli/edit.h): read the mesh and
 * the handles, run the solver, write the result, print the summary. */
#include "edit.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Reads the mesh and the handles (exit status on failure, message printed). */
static int edit_load(const edit_args *e, df_context *ctx, df_mesh *m, df_handles *h) {
  df_status st;
  if ((st = df_mesh_read(ctx, e->mesh, DF_MESH_TRIANGULATE, m, NULL)) ||
      (st = df_handles_read(ctx, e->handles, m, h))) {
    fprintf(stderr, "deform %s: %s: %s\n", e->cmd, df_status_string(st), df_last_error(ctx));
    return cli_exit_code(st);
  }
  return 0;
}

int edit_check_paths(const edit_args *e, const cli_spec *spec) {
  if (e->mesh && e->handles && e->out) {
    char who[64];
    snprintf(who, sizeof who, "deform %s", e->cmd);
    return cli_check_out(who, e->out, 0);
  }
  if (e->mesh) fprintf(stderr, "deform %s: %s is required\n", e->cmd, !e->handles ? "--handles FILE" : "--out OUT");
  cli_help(stderr, spec);
  return 2;
}

/* Writes MESH's faces with the new positions to --out. */
static int edit_write(const edit_args *e, df_context *ctx, df_mesh *m, const float *positions) {
  memcpy(m->positions, positions, sizeof(float) * 3 * m->vertex_count);
  free(m->normals); /* the rest normals no longer fit */
  m->normals = NULL;
  df_status st = df_mesh_write(ctx, e->out, m, 0);
  if (st) fprintf(stderr, "deform %s: %s: %s\n", e->cmd, df_status_string(st), df_last_error(ctx));
  return st ? cli_exit_code(st) : 0;
}

static int edit_fail(const edit_args *e, df_context *ctx, df_status st) {
  fprintf(stderr, "deform %s: %s: %s\n", e->cmd, df_status_string(st), df_last_error(ctx));
  return cli_exit_code(st);
}

/* Context, mesh and handles, the solver, the result file, the summary. */
int edit_main(const edit_args *e, edit_solver solve, const void *opts) {
  df_context *ctx;
  char who[64];
  snprintf(who, sizeof who, "deform %s", e->cmd);
  int crc = cli_context(who, &e->common, &ctx);
  if (crc) return crc;
  df_status st = DF_OK;
  df_mesh m = {0};
  df_handles h = {0};
  float *res = NULL;
  char summary[1024] = "";
  int rc = edit_load(e, ctx, &m, &h);
  if (rc) goto done;
  res = malloc(sizeof(float) * 3 * (m.vertex_count ? m.vertex_count : 1));
  if (!res) {
    fprintf(stderr, "deform %s: out of memory\n", e->cmd);
    rc = 1;
    goto done;
  }
  if ((st = solve(e, ctx, &m, &h, opts, res, summary, sizeof summary))) {
    rc = edit_fail(e, ctx, st);
    goto done;
  }
  if ((rc = edit_write(e, ctx, &m, res))) goto done;
  if (!e->common.quiet) printf("%s: %s; wrote %s\n", e->mesh, summary, e->out);
done:
  free(res);
  df_handles_free(&h);
  df_mesh_free(&m);
  df_context_destroy(ctx);
  return rc;
}
