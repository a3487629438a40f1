#version 430
// The edge-cost input of one channel: scale * sigma in the medium mask (solid | surface bits),
// outside elsewhere. The bake writes voxel_size / 2 * sigma and -1 (as paths_relax.comp reads it);
// gpu::build_sigma writes 1 * sigma (exact) and 0. sigma is build_sigma's (medium.cpp) term for
// term, so the bits are the CPU's: the float sigma_t of the voxel's medium widened to double, times
// the float density (a product of two floats, exact in double), clamped to FLT_MAX, then either the
// channel rounded to float or, for one channel, the channels themselves when they are equal and
// else the Rec. 709 luminance summed left to right in double (precise: no fused multiply-add, which
// the CPU, built without FMA, does not make). A uniform medium (no table, no density) is the one
// value the host took from build_sigma on a one-voxel grid.
#define LUCENT_STAGE_MEDIUM
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_SOLID) readonly buffer Solid { uint solid_bits[]; };
layout(std430, binding = LUCENT_BIND_SURFACE) readonly buffer Surface { uint surface_bits[]; };
layout(std430, binding = LUCENT_BIND_HALFCOST) writeonly buffer HalfCost { float half_cost[]; };
layout(std430, binding = LUCENT_BIND_MEDIA) readonly buffer Media { int voxel_media[]; };
layout(std430, binding = LUCENT_BIND_TABLE) readonly buffer Table { float sigma_t[]; };  // 3 per medium
layout(std430, binding = LUCENT_BIND_DENSITY0) readonly buffer Density0 { float density0[]; };
layout(std430, binding = LUCENT_BIND_DENSITY1) readonly buffer Density1 { float density1[]; };
layout(std430, binding = LUCENT_BIND_DENSITY2) readonly buffer Density2 { float density2[]; };

float density_at(uint v, int c) {
  uint i = v * uint(P.density_stride) + (P.density_stride == 1 ? 0u : uint(c));
  if (P.density_channels == 1 || c == 0) return density0[i];
  return c == 1 ? density1[i] : density2[i];
}

void main() {
  uint v = lucent_linear_id();
  if (v >= P.count) return;
  uint col = v / uint(P.nz), k = v % uint(P.nz);
  uint w = col * uint(P.wz) + (k >> 5u);
  bool in_mask = ((solid_bits[w] | surface_bits[w]) & (1u << (k & 31u))) != 0u;
  if (!in_mask) {
    half_cost[v] = P.outside;
    return;
  }
  precise float sigma;
  if (P.is_uniform != 0) {
    sigma = P.uniform_sigma;
  } else {
    int m = P.per_voxel_media != 0 && voxel_media[v] >= 0 ? voxel_media[v] : 0;
    precise dvec3 rgb = dvec3(sigma_t[3 * m], sigma_t[3 * m + 1], sigma_t[3 * m + 2]);
    if (P.density_channels != 0)
      rgb *= dvec3(density_at(v, 0), density_at(v, P.density_channels == 1 ? 0 : 1),
                   density_at(v, P.density_channels == 1 ? 0 : 2));
    rgb = min(rgb, dvec3(double(uintBitsToFloat(0x7f7fffffu))));  // FLT_MAX: finite for the solver
    if (P.channels == 1) {
      precise double lum = 0.2126LF * rgb.x + 0.7152LF * rgb.y;
      lum = lum + 0.0722LF * rgb.z;
      sigma = float(rgb.x == rgb.y && rgb.x == rgb.z ? rgb.x : lum);
    } else {
      sigma = float(rgb[P.channel]);
    }
  }
  half_cost[v] = P.scale * sigma;
}
