#version 430
// r = b - A x on a multigrid level (mg::residual), 0 on inactive and padding voxels.
#define LUCENT_STAGE_DIFFUSION
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_DF_X) readonly buffer X { float x[]; };
layout(std430, binding = LUCENT_BIND_DF_B) readonly buffer B { float b[]; };
layout(std430, binding = LUCENT_BIND_DF_DIAG) readonly buffer Diag { float diag[]; };
layout(std430, binding = LUCENT_BIND_DF_CX) readonly buffer Cx { float cx[]; };
layout(std430, binding = LUCENT_BIND_DF_CY) readonly buffer Cy { float cy[]; };
layout(std430, binding = LUCENT_BIND_DF_CZ) readonly buffer Cz { float cz[]; };
layout(std430, binding = LUCENT_BIND_DF_R) writeonly buffer R { float r[]; };

void main() {
  uint v = lucent_linear_id();
  if (v >= P.count) return;
  ivec3 n = ivec3(P.nx, P.ny, P.nz);
  ivec3 g = lucent_df_coords(v, n);
  int u = int(v);
  if (!lucent_df_interior(g, n) || !(diag[u] > 0.0)) {
    r[u] = 0.0;
    return;
  }
  int sx = (P.ny + 2) * (P.nz + 2), sy = P.nz + 2;
  float ax = diag[u] * x[u] - (cx[u] * x[u + sx] + cx[u - sx] * x[u - sx] + cy[u] * x[u + sy] +
                               cy[u - sy] * x[u - sy] + cz[u] * x[u + 1] + cz[u - 1] * x[u - 1]);
  r[u] = b[u] - ax;
}
