#version 430
// A per-voxel lookup of a per-medium table: out[v*K + k] = table[m*K + k], m the voxel's medium
// (assign_media's index; fallback where it is -1, outside the mask). The bake's per-voxel exit
// transmittance Ft (K = 1, radiance.comp) and calibrated normalization N (K = channels,
// seeds.comp) with several media: the host's table holds the floats it used to write per voxel.
#define LUCENT_STAGE_MEDIUM
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_MEDIA) readonly buffer Media { int voxel_media[]; };
layout(std430, binding = LUCENT_BIND_TABLE) readonly buffer Table { float table[]; };
layout(std430, binding = LUCENT_BIND_OUT) writeonly buffer Out { float result[]; };

void main() {
  uint v = lucent_linear_id();
  if (v >= P.count) return;
  int m = voxel_media[v] >= 0 ? voxel_media[v] : P.fallback;
  uint K = uint(P.table_width);
  for (uint k = 0u; k < K; ++k) result[v * K + k] = table[uint(m) * K + k];
}
