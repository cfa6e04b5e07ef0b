/* Shared by the `deform` subcommands (helpers in cli/common.c, option
 * parsing in cli/args.c, the command table in cli/main.c). */
#ifndef DEFORM_CLI_H
#define DEFORM_CLI_H

#include "deform.h"
#include "args.h"

typedef struct cli_common {
  df_context_options options;
  int quiet;
} cli_common;

/* Exit status for a library status: 1 bad input, 3 device failure (2,
 * usage, is the commands' own: docs/cli.md, "Exit status"). */
int cli_exit_code(df_status st);

/* Creates the command's context from the common options; 0, or the exit
 * status with the message printed (2 for a malformed DF_BACKEND,
 * DF_DEVICE or DF_LOCAL_SIZE, 3 when no device can be had). */
int cli_context(const char *cmd, const cli_common *c, df_context **ctx);

/* --allow-outside-paths: every glTF the command reads from now on may
 * name files outside its folder (cli_read_gltf). */
void cli_allow_outside_paths(void);

/* A text output (host/output.h): cli_output_open creates it unnamed next
 * to `path`; cli_output_commit puts it in place, or drops it when anything
 * failed (a killed run leaves nothing). Both print the reason (named by
 * cmd) and return NULL / -1 on failure. An output never committed is
 * dropped with df_output_abort. */
#include "core/output.h"
FILE *cli_output_open(const char *cmd, const char *path, df_output *o);
int cli_output_commit(const char *cmd, df_output *o);

/* Writes a triangle mesh as OBJ (positions, optional normals) through a
 * temporary file renamed into place. Returns 0 or -1 with errno-style
 * message printed. */
int cli_write_obj(const char *path, const float *positions, const float *normals, size_t vertex_count,
                  const uint32_t *triangles, size_t triangle_count);

/* Parses a whole number in lo..hi for option `opt` of command `cmd`;
 * -1 with the message printed when it is not one. */
int cli_parse_long(const char *cmd, const char *opt, const char *text, long lo, long hi, long *out);

/* Parses "a,b,c" (finite numbers, at most max) into out; -1 when malformed. */
int cli_parse_floats(const char *text, float *out, size_t max, size_t *count);

/* Reads a text table: whitespace-separated finite numbers, the same count
 * on every non-empty line, '#' comments. Errors name cmd, the file and
 * the line. 0, or -1 with the message printed. */
int cli_read_table(const char *cmd, const char *path, size_t *rows, size_t *cols, float **out);

int cli_demo(int argc, char **argv);
int cli_devices(int argc, char **argv);
int cli_info(int argc, char **argv);
int cli_skin(int argc, char **argv);
int cli_arap(int argc, char **argv);
int cli_laplacian(int argc, char **argv);
int cli_interpolate(int argc, char **argv);
int cli_rbf(int argc, char **argv);
int cli_smpl(int argc, char **argv);
int cli_face_fit(int argc, char **argv);
int cli_morph(int argc, char **argv);
int cli_psd(int argc, char **argv);
int cli_ffd(int argc, char **argv);
int cli_cage(int argc, char **argv);
int cli_weights(int argc, char **argv);
int cli_bake(int argc, char **argv);
int cli_fit_skin(int argc, char **argv);
/* A usage check of --out before any work: a mesh extension (.obj .off .ply
 * .stl, or .gltf / .glb when `gltf`) and not a folder. 0, or 2 with the
 * message printed. NULL out is fine. */
int cli_check_out(const char *cmd, const char *out, int gltf);

/* df_gltf_read with the common options' read flags (--allow-outside-paths). */
df_status cli_read_gltf(df_context *ctx, const char *path, df_gltf **out);

/* 1 when path ends in .gltf or .glb (any case). */
int cli_is_gltf(const char *path);

/* MESH as a df_mesh: a mesh file as it is (df_mesh_read, flags), a glTF
 * as its scene's rest pose (every draw, world space, one triangle mesh). */
df_status cli_read_mesh(df_context *ctx, const char *path, uint32_t flags, df_mesh *m);
/* The same, keeping a glTF's df_gltf (posed) in *gltf (NULL for other
 * files), for cli_write_deformed. */
df_status cli_read_mesh_keep(df_context *ctx, const char *path, uint32_t flags, df_mesh *m, df_gltf **gltf);
/* A deformed mesh to `out`: back into the glTF it came from (`from`, whose
 * other data are kept: df_gltf_write_deformed) when `out` is a glTF too; a
 * glTF of positions and triangles named `name` from another file (m
 * triangulated); else a mesh file. */
df_status cli_write_deformed(df_context *ctx, const char *out, const df_gltf *from, const df_mesh *m, const char *name);

/* deform info for .gltf / .glb (info.c dispatches by extension). */
int cli_info_gltf(const char *path);

#endif
