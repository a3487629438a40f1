#version 430
// Restriction R = P^T of multigrid.h (mg::restrict_sum): the coarse right-hand side is the sum of
// the residuals of a coarse voxel's (up to) eight children; 0 on inactive coarse voxels. One
// invocation per padded coarse voxel.
#define LUCENT_STAGE_DIFFUSION
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_DF_R) readonly buffer R { float r[]; };            // fine
layout(std430, binding = LUCENT_BIND_DF_INV) readonly buffer Inv { float inv[]; };      // coarse
layout(std430, binding = LUCENT_BIND_DF_COARSE) writeonly buffer Bc { float bc[]; };    // coarse

void main() {
  uint u = lucent_linear_id();
  if (u >= P.coarse_count) return;
  ivec3 n = ivec3(P.nx, P.ny, P.nz), cn = ivec3(P.cnx, P.cny, P.cnz);
  ivec3 G = lucent_df_coords(u, cn);
  if (!lucent_df_interior(G, cn) || inv[u] == 0.0) {
    bc[u] = 0.0;
    return;
  }
  ivec3 I = G - 1;
  float s = 0.0;
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b)
      for (int d = 0; d < 2; ++d) {
        ivec3 f = 2 * I + ivec3(a, b, d);
        if (all(lessThan(f, n))) s += r[lucent_df_index(f + 1, n)];
      }
  bc[u] = s;
}
