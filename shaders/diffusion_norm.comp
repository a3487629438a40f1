#version 430
// Sum of squares of a level vector (the residual), one partial sum per work group; the host adds
// the partials in double, in group order (deterministic for a given driver).
#define LUCENT_STAGE_DIFFUSION
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_DF_R) readonly buffer R { float r[]; };
layout(std430, binding = LUCENT_BIND_DF_PARTIAL) writeonly buffer Partial { float partial[]; };

shared float s_sum[LUCENT_LINEAR_GROUP];

void main() {
  uint v = lucent_linear_id();
  uint l = gl_LocalInvocationIndex;
  float a = v < P.count ? r[v] : 0.0;
  s_sum[l] = a * a;
  barrier();
  for (uint step = LUCENT_LINEAR_GROUP / 2; step > 0u; step >>= 1) {
    if (l < step) s_sum[l] += s_sum[l + step];
    barrier();
  }
  if (l == 0u) partial[gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x] = s_sum[0];
}
