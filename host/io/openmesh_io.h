/* C interface of the OpenMesh shim (openmesh_io.cpp). Internal: the public
 * API is df_mesh_read / df_mesh_write in deform.h (host/meshfile.c). Every
 * exception is caught inside the shim. Functions return 0, or -1 with a
 * message in err. OpenMesh's state is global, so the shim serialises every
 * call behind one lock: callers on several threads are safe. */
#ifndef LIBDEFORM_IO_OPENMESH_H
#define LIBDEFORM_IO_OPENMESH_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct dfio_mesh {
  size_t vertex_count, face_count;
  float *positions, *normals; /* normals NULL when the file has none */
  uint32_t *face_offsets, *face_indices;
} dfio_mesh;

/* Reads `path` (format by extension) with OpenMesh's readers into plain
 * arrays, keeping every face the file has (manifold or not: no halfedge
 * mesh is built). On success the arrays are malloc'ed. */
int dfio_openmesh_read(const char *path, dfio_mesh *out, char *err, size_t err_size);

/* (Every format is written by host/mesh/meshfile.c itself: OpenMesh's
 * writers need a halfedge mesh, slow to build and manifold only.) */

#ifdef __cplusplus
}
#endif
#endif
