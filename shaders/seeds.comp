#version 430
// Eq. 2 of Ozawa et al. 2016, n0 = -ln P, from the fixed-point irradiance of rsm_inject.comp, into
// one planar channel of the path field: +inf where no texel landed or n0 is past the cutoff (what
// the relaxation takes as its start, gpu_paths.cpp). Doubles: [0] 1/S, [1] N (lucent_shared.h).
#define LUCENT_STAGE_SEEDS
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_ACCUM) readonly buffer Accum { uint accum_lo[]; };
layout(std430, binding = LUCENT_BIND_ACCUM_HI) readonly buffer AccumHi { uint accum_hi[]; };
layout(std430, binding = LUCENT_BIND_DOUBLES) readonly buffer Doubles { double dparam[]; };
layout(std430, binding = LUCENT_BIND_DIST) writeonly buffer Dist { float dist[]; };
layout(std430, binding = LUCENT_BIND_NORM) readonly buffer Norm { float norm[]; };

void main() {
  uint v = lucent_linear_id();
  if (v >= P.count) return;
  uint slot = v * uint(P.channels) + uint(P.channel);
  double fixed_p = double(accum_hi[slot]) * 4294967296.0 + double(accum_lo[slot]);
  const float inf = uintBitsToFloat(0x7f800000u);
  float n0 = inf;
  if (fixed_p > 0.0 && (P.norm_per_voxel != 0 ? norm[slot] > 0.0 : dparam[1] > 0.0)) {
    // ln P = ln m + e ln 2 with P = m 2^e, m in [0.5, 1): GLSL has no double log, and float log of
    // P itself would flush P below 2^-126; this keeps about 1e-7 absolute error at any P.
    int e;
    // The calibrated model scales the seed irradiance by N (bake.cpp: n0 = -ln(N P)).
    double n = P.norm_per_voxel != 0 ? double(norm[slot]) : dparam[1];
    double m = frexp(fixed_p * dparam[0] * n, e);
    n0 = float(-(double(log(float(m))) + double(e) * 0.69314718055994530942));
  }
  dist[v] = n0 <= P.cutoff ? n0 : inf;
}
