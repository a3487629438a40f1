#version 430
// Solid voxelization by three-axis vote (voxelize.cpp, InsideTest::Vote, for open meshes), after
// voxelize_columns.comp (toggles along z, y, x) and voxelize_prefix.comp (the z prefix). One stage,
// three passes, one invocation per 32-voxel word:
//   pass 0: prefix XOR of the y toggles along j (invocation per (i, word)),
//   pass 1: prefix XOR of the x toggles along i (invocation per (j, word)),
//   pass 2: decide each voxel: the majority of the columns whose crossing count is even (a column
//           with an odd count passed through a hole, so its parity is wrong past the hole); a tie,
//           or no valid column, is left 0 and flagged in the y word (no longer needed) for the
//           host's winding-number tie-break, as the CPU does.
#define LUCENT_STAGE_VOXELIZE
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_SOLID) buffer Solid { uint solid_bits[]; };
layout(std430, binding = LUCENT_BIND_VOTE) buffer Vote { uint vote_bits[]; };
layout(std430, binding = LUCENT_BIND_ODD) readonly buffer Odd { uint odd[]; };

void main() {
  uint id = lucent_linear_id();
  uint wz = uint(P.wz), nx = uint(P.nx), ny = uint(P.ny), nz = uint(P.nz);
  uint words = nx * ny * wz;
  if (P.pass == 0) {
    if (id >= nx * wz) return;
    uint i = id / wz, w = id % wz;
    uint run = 0u;
    for (uint j = 0u; j < ny; ++j) {
      uint at = (i * ny + j) * wz + w;
      run ^= vote_bits[at];
      vote_bits[at] = run;
    }
  } else if (P.pass == 1) {
    if (id >= ny * wz) return;
    uint j = id / wz, w = id % wz;
    uint run = 0u;
    for (uint i = 0u; i < nx; ++i) {
      uint at = words + (i * ny + j) * wz + w;
      run ^= vote_bits[at];
      vote_bits[at] = run;
    }
  } else {
    if (id >= words) return;
    uint col = id / wz, w = id % wz;
    uint i = col / ny, j = col % ny;
    uint bz = solid_bits[id], by = vote_bits[id], bx = vote_bits[words + id];
    bool vz = odd[i * ny + j] == 0u;
    uint inside = 0u, tied = 0u;
    for (uint b = 0u; b < 32u; ++b) {
      uint k = w * 32u + b;
      if (k >= nz) break;
      bool vy = odd[nx * ny + i * nz + k] == 0u, vx = odd[nx * ny + nx * nz + j * nz + k] == 0u;
      int valid = int(vz) + int(vy) + int(vx);
      int in_count = int(vz && ((bz >> b) & 1u) != 0u) + int(vy && ((by >> b) & 1u) != 0u) +
                     int(vx && ((bx >> b) & 1u) != 0u);
      if (valid == 0 || 2 * in_count == valid) tied |= 1u << b;
      else if (2 * in_count > valid) inside |= 1u << b;
    }
    solid_bits[id] = inside;
    vote_bits[id] = tied;
  }
}
