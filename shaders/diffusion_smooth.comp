#version 430
// One colour of red-black Gauss-Seidel on a multigrid level (multigrid.h, mg::gauss_seidel):
// x_v = (b_v + sum_n c_vn x_n) / diag_v for the voxels with (i+j+k) % 2 == colour. A voxel of one
// colour reads only voxels of the other, so the update is order-free: the same result for any
// scheduling of the invocations.
#define LUCENT_STAGE_DIFFUSION
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_DF_X) buffer X { float x[]; };
layout(std430, binding = LUCENT_BIND_DF_B) readonly buffer B { float b[]; };
layout(std430, binding = LUCENT_BIND_DF_INV) readonly buffer Inv { float inv[]; };
layout(std430, binding = LUCENT_BIND_DF_CX) readonly buffer Cx { float cx[]; };
layout(std430, binding = LUCENT_BIND_DF_CY) readonly buffer Cy { float cy[]; };
layout(std430, binding = LUCENT_BIND_DF_CZ) readonly buffer Cz { float cz[]; };

void main() {
  uint v = lucent_linear_id();
  if (v >= P.count) return;
  ivec3 n = ivec3(P.nx, P.ny, P.nz);
  ivec3 g = lucent_df_coords(v, n);
  if (!lucent_df_interior(g, n) || ((g.x + g.y + g.z - 3) & 1) != P.colour) return;
  float iv = inv[v];
  if (iv == 0.0) return;  // inactive voxels stay 0
  int sx = (P.ny + 2) * (P.nz + 2), sy = P.nz + 2;
  int u = int(v);
  float s = b[u] + cx[u] * x[u + sx] + cx[u - sx] * x[u - sx] + cy[u] * x[u + sy] + cy[u - sy] * x[u - sy] +
            cz[u] * x[u + 1] + cz[u - 1] * x[u - 1];
  x[u] = s * iv;
}
