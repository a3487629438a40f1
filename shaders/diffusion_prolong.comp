#version 430
// Prolongation P of multigrid.h (mg::prolong_add): every active fine voxel adds its parent's
// coarse correction.
#define LUCENT_STAGE_DIFFUSION
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_DF_X) buffer X { float x[]; };                     // fine
layout(std430, binding = LUCENT_BIND_DF_INV) readonly buffer Inv { float inv[]; };      // fine
layout(std430, binding = LUCENT_BIND_DF_COARSE) readonly buffer Xc { float xc[]; };     // coarse

void main() {
  uint v = lucent_linear_id();
  if (v >= P.count) return;
  ivec3 n = ivec3(P.nx, P.ny, P.nz), cn = ivec3(P.cnx, P.cny, P.cnz);
  ivec3 g = lucent_df_coords(v, n);
  if (!lucent_df_interior(g, n) || inv[v] == 0.0) return;
  x[v] += xc[lucent_df_index((g - 1) / 2 + 1, cn)];
}
