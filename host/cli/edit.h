/* What the editing commands (deform arap, deform laplacian) share: MESH,
 * --handles, --out, and one driver (cli/edit.c) around a solver. */
#ifndef DEFORM_CLI_EDIT_H
#define DEFORM_CLI_EDIT_H

#include "cli.h"

typedef struct edit_args {
  const char *cmd;
  cli_common common;
  const char *mesh, *handles, *out;
} edit_args;

/* The options both take, into e (a table fragment, without the end). */
#define EDIT_OPTIONS(e)                                                  \
  {.name = "--handles",                                                  \
   .arg = "FILE",                                                        \
   .kind = CLI_TEXT,                                                     \
   .target = &(e).handles,                                               \
   .help = "the handles file (docs/cli.md): which vertices move where"}, \
  {                                                                      \
    .name = "--out", .arg = "OUT", .kind = CLI_TEXT, .target = &(e).out, \
    .help = "result mesh (.obj .off .ply .stl), the faces of MESH"       \
  }

/* The usage check after parsing: MESH, --handles and a writable --out.
 * 0, or 2 with the message (and the spec's usage) printed. */
int edit_check_paths(const edit_args *e, const cli_spec *spec);

/* One edit: fills res (vertex_count x 3) and, on success, a summary line. */
typedef df_status (*edit_solver)(const edit_args *e, df_context *ctx, const df_mesh *m, const df_handles *h,
                                 const void *opts, float *res, char *summary, size_t cap);

/* Context, mesh and handles, the solver, the result file, the summary:
 * the command's exit status. */
int edit_main(const edit_args *e, edit_solver solve, const void *opts);

#endif
