/* Shared by host/mesh/'s file reader and its scan. Internal. */
#ifndef LIBDEFORM_MESH_INTERNAL_H
#define LIBDEFORM_MESH_INTERNAL_H

#include "core/internal.h"

/* Reads `path` and checks it as the mesh format of extension `ext` (obj,
 * ply, off or stl) before OpenMesh sees it: DF_ERR_IO naming the line or
 * byte offset of the first defect. */
df_status df_mesh_scan(df_context *ctx, const char *path, const char *ext);

#endif
