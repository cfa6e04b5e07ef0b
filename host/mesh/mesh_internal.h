/* Shared by host/mesh/'s file reader and its scan. Internal. */
#ifndef LIBDEFORM_MESH_INTERNAL_H
#define LIBDEFORM_MESH_INTERNAL_H

#include "core/internal.h"

/* Reads `path` and checks it as the mesh format of extension `ext` (obj,
 * ply, off or stl) before OpenMesh sees it: DF_ERR_IO naming the line or
 * byte offset of the first defect. */
df_status df_mesh_scan(df_context *ctx, const char *path, const char *ext);

/* A MEDIT .mesh file's vertices and tetrahedra (host/mesh/medit.c), the
 * file's bytes in data; errors name the line. out is left to the caller
 * to free on failure. */
df_status df_medit_read(df_context *ctx, const char *path, const char *data, size_t size, df_tetmesh *out);

/* One contribution to a sparse matrix. */
typedef struct triplet {
  uint32_t r, c;
  double v;
} triplet;

/* A Laplacian from off-diagonal contributions t[0..k) (room for n more
 * after them): merged per entry (uniform: -1 per edge), a zero diagonal
 * added per row and set to minus the row's sum, so L 1 = 0 exactly. Frees
 * t, also on failure. */
df_status df_laplacian_assemble(df_context *ctx, const char *who, size_t n, triplet *t, size_t k, int uniform,
                                df_csr *out);

#endif
