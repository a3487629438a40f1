#version 430
// Eq. 1 of Ozawa et al. 2016: L = Ft exp(-n), for one channel of the path field (dist), written
// into channel `channel` of the channels-last radiance field. Float32 throughout, with the CPU's
// guards (radiance.h): no NaN, Inf or denormal; n past the normal range gives exactly 0 (llvmpipe
// flushes denormals anyway, so the guard makes both backends agree); very negative n saturates at
// the float maximum.
#define LUCENT_STAGE_RADIANCE
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_DIST) readonly buffer Dist { float dist[]; };
layout(std430, binding = LUCENT_BIND_FT) readonly buffer Ft { float ft_voxel[]; };
layout(std430, binding = LUCENT_BIND_FIELD) writeonly buffer Field { float field[]; };

const float FLT_MIN = 1.17549435e-38;
const float FLT_MAX = 3.40282347e+38;

void main() {
  uint v = lucent_linear_id();
  if (v >= P.count) return;
  float n = dist[v];
  float ft = P.ft_per_voxel != 0 ? ft_voxel[v] : P.ft;
  float L;
  if (isnan(n) || n > 745.0 || ft <= 0.0) {
    L = 0.0;
  } else if (n >= -80.0) {
    L = ft * exp(-n);  // exp(-n) is exact to a few ulps; -n itself is exact
  } else {
    // exp(-n) alone would overflow: go through the logarithm and saturate.
    float x = log(ft) - n;  // ln FLT_MAX = 88.7228
    L = x < 88.72 ? min(exp(x), FLT_MAX) : FLT_MAX;
  }
  if (!(L >= FLT_MIN)) L = 0.0;
  field[v * uint(P.channels) + uint(P.channel)] = L;
}
