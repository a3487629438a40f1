#version 430
// The edge-cost input of one channel for a uniform medium (the CPU's build_sigma with one medium and
// no density): voxel_size * sigma / 2 in the medium mask (solid | surface bits), -1 outside, as
// paths_relax.comp reads it. The host computes the one value with build_sigma itself.
#define LUCENT_STAGE_SEEDS
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_SOLID) readonly buffer Solid { uint solid_bits[]; };
layout(std430, binding = LUCENT_BIND_SURFACE) readonly buffer Surface { uint surface_bits[]; };
layout(std430, binding = LUCENT_BIND_HALFCOST) writeonly buffer HalfCost { float half_cost[]; };

void main() {
  uint v = lucent_linear_id();
  if (v >= P.count) return;
  uint col = v / uint(P.nz), k = v % uint(P.nz);
  uint w = col * uint(P.wz) + (k >> 5u);
  bool in_mask = ((solid_bits[w] | surface_bits[w]) & (1u << (k & 31u))) != 0u;
  half_cost[v] = in_mask ? P.half_cost : -1.0;
}
