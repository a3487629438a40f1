#version 430
// Sampling of a channels-last voxel field at world points (radiance.h, sample_points): trilinear
// between voxel centres over the corners with valid != 0, renormalized by their weights; with no
// valid corner, the nearest valid voxel centre within two voxels (ties: lowest index); else 0.
// One invocation per point. valid is one byte per voxel, packed four to a uint, or (valid_bits, in
// gpu::bake) the voxel bits the bake keeps on the GPU, so the mask never goes through the host. Coordinates,
// weights and sums are double (core since GL 4.0), as on the CPU: float weights would carry an
// error of ~1e-7 times the grid coordinate, which a small weight next to a bright corner magnifies.
#define LUCENT_STAGE_SAMPLE
#include "lucent_shared.h"

layout(local_size_x = LUCENT_LINEAR_GROUP) in;

layout(std430, binding = LUCENT_BIND_FIELD) readonly buffer Field { float field[]; };
layout(std430, binding = LUCENT_BIND_VALID) readonly buffer Valid { uint valid_bytes[]; };
layout(std430, binding = LUCENT_BIND_SOLID) readonly buffer Solid { uint solid_bits[]; };
layout(std430, binding = LUCENT_BIND_SURFACE) readonly buffer Surface { uint surface_bits[]; };
layout(std430, binding = LUCENT_BIND_POINTS) readonly buffer Points { float points[]; };
layout(std430, binding = LUCENT_BIND_OUT) writeonly buffer Out { float result[]; };

bool valid_at(ivec3 c) {
  if (any(lessThan(c, ivec3(0))) || c.x >= P.nx || c.y >= P.ny || c.z >= P.nz) return false;
  if (P.valid_bits != 0) {
    uint w = uint(c.x * P.ny + c.y) * uint(P.wz) + (uint(c.z) >> 5u);
    return ((solid_bits[w] | surface_bits[w]) & (1u << (uint(c.z) & 31u))) != 0u;
  }
  uint v = uint((c.x * P.ny + c.y) * P.nz + c.z);
  return ((valid_bytes[v >> 2] >> ((v & 3u) * 8u)) & 0xFFu) != 0u;
}

int index_of(ivec3 c) { return (c.x * P.ny + c.y) * P.nz + c.z; }

void main() {
  uint q = lucent_linear_id();
  if (q >= P.num_points) return;
  int C = P.channels;
  for (int c = 0; c < C; ++c) result[q * uint(C) + uint(c)] = 0.0;
  dvec3 p = dvec3(points[3 * q], points[3 * q + 1], points[3 * q + 2]);
  if (any(isnan(vec3(p))) || any(isinf(vec3(p)))) return;
  dvec3 origin = dvec3(P.origin_x, P.origin_y, P.origin_z) + dvec3(P.origin_lo_x, P.origin_lo_y, P.origin_lo_z);
  double h = double(P.voxel_size) + double(P.voxel_size_lo);
  // Continuous voxel coordinate: voxel centres sit at integers (grid.h).
  dvec3 g = (p - origin) / h - 0.5;
  if (any(greaterThan(abs(g), dvec3(1e9)))) return;
  dvec3 f = floor(g);
  ivec3 b = ivec3(f);
  dvec3 t = g - f;
  double wsum = 0.0;
  for (int corner = 0; corner < 8; ++corner) {
    ivec3 o = ivec3(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
    if (!valid_at(b + o)) continue;
    dvec3 wv = mix(1.0 - t, t, dvec3(o));
    double w = wv.x * wv.y * wv.z;
    if (w <= 0.0) continue;
    wsum += w;
  }
  if (wsum > 1e-9) {
    for (int ch = 0; ch < C; ++ch) {
      double acc = 0.0;
      for (int corner = 0; corner < 8; ++corner) {
        ivec3 o = ivec3(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
        ivec3 c = b + o;
        if (!valid_at(c)) continue;
        dvec3 wv = mix(1.0 - t, t, dvec3(o));
        double w = wv.x * wv.y * wv.z;
        if (w <= 0.0) continue;
        acc += w * double(field[index_of(c) * C + ch]);
      }
      result[q * uint(C) + uint(ch)] = float(acc / wsum);
    }
    return;
  }
  // No valid corner: the nearest valid voxel centre within two voxels (ties: lowest index).
  ivec3 n = ivec3(floor(g + 0.5));
  double best = 4.0 * h * h * (1.0 + 1e-9);
  int pick = -1;
  for (int i = n.x - 2; i <= n.x + 2; ++i)
    for (int j = n.y - 2; j <= n.y + 2; ++j)
      for (int k = n.z - 2; k <= n.z + 2; ++k) {
        ivec3 c = ivec3(i, j, k);
        if (!valid_at(c)) continue;
        dvec3 d = origin + (dvec3(c) + 0.5) * h - p;
        double d2 = dot(d, d);
        int v = index_of(c);
        if (d2 < best || (d2 == best && v < pick)) {
          best = d2;
          pick = v;
        }
      }
  if (pick >= 0)
    for (int ch = 0; ch < C; ++ch) result[q * uint(C) + uint(ch)] = field[pick * C + ch];
}
