#version 430
// Solid voxelization, stage 3 of voxelize.cpp: prefix XOR along each z column of parity bits, one
// invocation per column. A bit becomes "an odd number of crossings below this centre", i.e. inside
// (exact for closed meshes, and for meshes whose every edge is used an even number of times).
#define LUCENT_STAGE_VOXELIZE
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_SOLID) buffer Solid { uint solid_bits[]; };

void main() {
  uint col = gl_GlobalInvocationID.x;
  if (col >= uint(P.nx) * uint(P.ny)) return;
  uint base = col * uint(P.wz);
  uint carry = 0u;
  for (int w = 0; w < P.wz; ++w) {
    uint x = solid_bits[base + uint(w)];
    // In-word prefix XOR toward higher k (bit b holds the XOR of bits 0..b).
    x ^= x << 1u;
    x ^= x << 2u;
    x ^= x << 4u;
    x ^= x << 8u;
    x ^= x << 16u;
    if (carry != 0u) x = ~x;
    carry = x >> 31u;
    int valid = P.nz - 32 * w;  // bits past the top of the column are never inside
    if (valid < 32) x &= (1u << uint(valid)) - 1u;
    solid_bits[base + uint(w)] = x;
  }
}
