#version 430
// Marks the tiles the first relaxation pass must visit: every tile holding a finite initial value
// (a seed), and the neighbour tiles whose halo holds it. One invocation per voxel, tile-shaped
// work groups; the voxel grid is C order [x][y][z] (grid.h), so z runs along local x.
#define LUCENT_STAGE_PATHS
#include "lucent_shared.h"

layout(local_size_x = LUCENT_TILE, local_size_y = LUCENT_TILE, local_size_z = LUCENT_TILE) in;

layout(std430, binding = LUCENT_BIND_DIST) readonly buffer Dist { float dist[]; };
layout(std430, binding = LUCENT_BIND_NEXT) buffer Next { uint next_active[]; };

void main() {
  ivec3 tile = ivec3(gl_WorkGroupID.zyx);
  ivec3 l = ivec3(gl_LocalInvocationID.zyx);
  ivec3 v = tile * LUCENT_TILE + l;
  if (v.x >= P.nx || v.y >= P.ny || v.z >= P.nz) return;
  float d = dist[(v.x * P.ny + v.y) * P.nz + v.z];
  if (isinf(d)) return;
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dz = -1; dz <= 1; ++dz) {
        ivec3 o = ivec3(dx, dy, dz);
        // A neighbour tile sees this voxel only when it lies on the shared face, edge or corner.
        if (!lucent_on_side(o, l)) continue;
        ivec3 t = tile + o;
        if (any(lessThan(t, ivec3(0))) || t.x >= P.tiles_x || t.y >= P.tiles_y || t.z >= P.tiles_z) continue;
        next_active[(t.x * P.tiles_y + t.y) * P.tiles_z + t.z] = 1u;
      }
}
