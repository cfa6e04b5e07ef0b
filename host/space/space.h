/* Shared inside the space-deformation wing (host/space/). Internal. */
#ifndef LIBDEFORM_SPACE_H
#define LIBDEFORM_SPACE_H

#include "core/internal.h"

/* (L+1)(M+1)(N+1), or 0 when the dims are out of bounds for the basis. */
size_t df_lattice_point_count(const uint32_t dims[3], df_ffd_basis basis);

/* The lattice's basis, dims and frame (not its points), as the reader
 * checks them; messages start with `where`. */
df_status df_lattice_check_shape(df_context *ctx, const char *where, const df_lattice *lattice);

#endif
