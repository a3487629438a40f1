#version 430
// The diffusion model's sources (diffusion.h, diffusion_sources) straight from one RSM view: the
// texel of rsm_inject.comp (the same winner, position, normal, flux and cosine, rounded to float as
// RsmTexel stores them, and the same landing voxel), whose power Ft(eta, cos) flux is deposited
// 1/sigma inside along -normal (sigma: the landing voxel's sigma_t' over its entry depth, per
// channel, from the host: DiffusionMedium::entry_depth; halved up to three times where that point leaves the medium, else the landing voxel's
// centre), trilinearly over the medium voxels around that point, weights renormalized over them.
// Accumulated as rsm_inject.comp does, in 64-bit fixed point (order-free, deterministic), in units
// of power / voxel_size^2; the host divides by S and by voxel_size to get W/m^3.
#define LUCENT_STAGE_RSM
#include "lucent_shared.h"

layout(local_size_x = 16, local_size_y = 16) in;

layout(std430, binding = LUCENT_BIND_VERTS) readonly buffer Verts { float verts[]; };
layout(std430, binding = LUCENT_BIND_TRIS) readonly buffer Tris { int tris[]; };
layout(std430, binding = LUCENT_BIND_DOUBLES) readonly buffer Doubles { double dparam[]; };
layout(std430, binding = LUCENT_BIND_DEPTH) readonly buffer Depth { uint depth[]; };
layout(std430, binding = LUCENT_BIND_WINNER) readonly buffer Winner { uint winner[]; };
layout(std430, binding = LUCENT_BIND_SOLID) readonly buffer Solid { uint solid_bits[]; };
layout(std430, binding = LUCENT_BIND_SURFACE) readonly buffer Surface { uint surface_bits[]; };
layout(std430, binding = LUCENT_BIND_ACCUM) buffer Accum { uint accum_lo[]; };
layout(std430, binding = LUCENT_BIND_ACCUM_HI) buffer AccumHi { uint accum_hi[]; };
layout(std430, binding = LUCENT_BIND_TRI_ETA) readonly buffer TriEta { float tri_eta[]; };
// sigma_t' = sigma_a + sigma_s' per voxel and channel, floored at 1e-3 / h (diffusion.h) and divided by
// the entry depth, or eta
// per voxel after it when P.per_triangle_eta == 2 (no triangle IORs: the voxel's medium's IOR).
layout(std430, binding = LUCENT_BIND_DF_SIGMA_T) readonly buffer SigmaT { float sigma_t[]; };

dvec3 vertex(int v) { return dvec3(verts[3 * v], verts[3 * v + 1], verts[3 * v + 2]); }
dvec3 O() { return dvec3(dparam[0], dparam[1], dparam[2]); }
dvec3 E1() { return dvec3(dparam[3], dparam[4], dparam[5]); }
dvec3 E2() { return dvec3(dparam[6], dparam[7], dparam[8]); }
dvec3 D() { return dvec3(dparam[9], dparam[10], dparam[11]); }
double dot3(dvec3 a, dvec3 b) {
  precise double s = a.x * b.x + a.y * b.y + a.z * b.z;
  return s;
}

// atan for a double argument (GLSL has no double transcendentals): the series below 0.01, where it
// is exact to double rounding, float atan above (only cube faces coarsened to a few texels).
double atan_d(double x) {
  if (abs(x) < 0.01) {
    double x2 = x * x;
    return x * (1.0 - x2 * (1.0 / 3.0 - x2 * (1.0 / 5.0 - x2 * (1.0 / 7.0 - x2 / 9.0))));
  }
  return double(atan(float(x)));
}

// Exact solid angle of a perspective texel (rsm.cpp, View::solid_angle): F(xb,yb) - F(xa,yb) -
// F(xb,ya) + F(xa,ya) with F(x,y) = atan(x y / sqrt(1 + x^2 + y^2)). Inside a cube face |x|,|y| <= 1,
// so every F argument is in (-1, 1) and atan(A) - atan(B) = atan((A - B) / (1 + A B)): the
// differences are formed before the atan, which keeps the small result accurate in double.
double solid_angle(int a, int b) {
  double xa = dparam[12] + double(a) * dparam[14], xb = xa + dparam[14];
  double ya = dparam[13] + double(b) * dparam[15], yb = ya + dparam[15];
  double A1 = xb * yb / sqrt(1.0 + xb * xb + yb * yb), B1 = xa * yb / sqrt(1.0 + xa * xa + yb * yb);
  double A2 = xb * ya / sqrt(1.0 + xb * xb + ya * ya), B2 = xa * ya / sqrt(1.0 + xa * xa + ya * ya);
  double D1 = (A1 - B1) / (1.0 + A1 * B1), D2 = (A2 - B2) / (1.0 + A2 * B2);
  return atan_d((D1 - D2) / (1.0 + D1 * D2));
}

// fresnel.cpp, fresnel_transmittance: unpolarized 1 - R of a smooth boundary, entering from index 1.
double fresnel_t(double eta, double cos_i) {
  cos_i = clamp(cos_i, 0.0, 1.0);
  if (eta == 1.0) return 1.0;
  double sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
  if (sin2_t >= 1.0) return 0.0;
  double cos_t = sqrt(1.0 - sin2_t);
  double rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
  double rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
  return clamp(1.0 - 0.5 * (rs * rs + rp * rp), 0.0, 1.0);
}

bool in_mask(ivec3 c) {
  uint w = uint((c.x * P.ny + c.y) * P.wz + (c.z >> 5));
  uint bit = 1u << uint(c.z & 31);
  return ((solid_bits[w] | surface_bits[w]) & bit) != 0u;
}

void add_fixed(uint slot, double value) {
  double x = floor(value * dparam[29] + 0.5);  // value * S, an integer below 2^62
  if (!(x > 0.0)) return;
  double hi_d = floor(x * (1.0 / 4294967296.0));
  uint hi = uint(hi_d), lo = uint(x - hi_d * 4294967296.0);
  uint old = atomicAdd(accum_lo[slot], lo);
  uint carry = old + lo < old ? 1u : 0u;  // the low word wrapped
  if (hi + carry != 0u) atomicAdd(accum_hi[slot], hi + carry);
}

void main() {
  int a = int(gl_GlobalInvocationID.x), b = int(gl_GlobalInvocationID.y);
  if (a >= P.w || b >= P.h) return;
  uint ti = uint(b) * uint(P.w) + uint(a);
  if (depth[ti] == 0xffffffffu) return;
  uint f = winner[ti];
  if (f >= P.num_triangles) return;
  dvec3 v0 = vertex(tris[3 * f]), v1 = vertex(tris[3 * f + 1]), v2 = vertex(tris[3 * f + 2]);
  precise dvec3 e1 = v1 - v0, e2 = v2 - v0;
  precise dvec3 cr = dvec3(e1.y * e2.z - e2.y * e1.z, e1.z * e2.x - e2.z * e1.x, e1.x * e2.y - e2.x * e1.y);
  dvec3 n = normalize(cr);
  dvec3 ro, rd;
  if (P.ortho != 0) {
    precise dvec3 r = O() + (dparam[12] + (double(a) + 0.5) * dparam[14]) * E1() +
                      (dparam[13] + (double(b) + 0.5) * dparam[15]) * E2();
    ro = r;
    rd = D();
  } else {
    ro = O();
    precise dvec3 r = (dparam[12] + (double(a) + 0.5) * dparam[14]) * E1() +
                      (dparam[13] + (double(b) + 0.5) * dparam[15]) * E2() + D();
    rd = normalize(r);
  }
  double dn = dot3(n, rd);
  if (dn > 0.0) {  // the normal faces the light
    n = -n;
    dn = -dn;
  }
  if (!(dn < 0.0)) return;
  // Flux (rsm.cpp's weights): sun E pitch^2; perspective I dOmega per eye, times the spot's
  // smoothstep cone or the area sample's Lambert lobe.
  dvec3 flux = dvec3(dparam[16], dparam[17], dparam[18]);
  if (P.ortho == 0) {
    double w = solid_angle(a, b);
    dvec3 axis = dvec3(dparam[19], dparam[20], dparam[21]);
    if (P.light_type == 2) {  // spot: rsm.cpp's spot_factor, Cycles 3.x's cone (cos to the axis, smoothstep)
      double c = dot3(rd, axis), cos_half = dparam[22], smooth_w = dparam[23];
      double s = c;
      if (c <= cos_half) s = 0.0;
      else if (smooth_w > 0.0 && c - cos_half < smooth_w) {
        double u = (c - cos_half) / smooth_w;
        s = c * u * u * (3.0 - 2.0 * u);
      }
      w *= s;
    } else if (P.light_type == 3) {  // area
      w *= max(0.0, dot3(rd, axis));
    }
    flux *= w;
  }
  if (!(flux.x > 0.0 || flux.y > 0.0 || flux.z > 0.0)) return;
  precise double t = dot3(n, v0 - ro) / dn;
  // RsmTexel holds floats: round as it does, then widen as collect_irradiance does.
  vec3 pos_f = vec3(ro + t * rd), n_f = vec3(n), flux_f = vec3(flux);
  float cos_f = float(-dn);
  dvec3 p = dvec3(pos_f), nn = dvec3(n_f);
  double h = dparam[27];
  ivec3 cell;
  bool found = false;
  for (int s = 0; s <= 4 && !found; ++s) {
    precise dvec3 q = p - nn * (0.5 * double(s) * h);
    precise dvec3 g = (q - dvec3(dparam[24], dparam[25], dparam[26])) / h;
    dvec3 fl = floor(g);
    if (any(isnan(fl)) || any(isinf(fl))) continue;
    if (fl.x < 0.0 || fl.y < 0.0 || fl.z < 0.0 || fl.x >= double(P.nx) || fl.y >= double(P.ny) || fl.z >= double(P.nz))
      continue;
    cell = ivec3(fl);
    found = in_mask(cell);
  }
  if (!found) return;
  // The landing voxel's IOR: the texel's triangle's, else the medium's (eta per voxel stored after
  // sigma_t' when the medium has several, else dparam[30]).
  uint vl = uint((cell.x * P.ny + cell.y) * P.nz + cell.z);
  uint count = uint(P.nx * P.ny * P.nz);
  double eta = P.per_triangle_eta == 1 ? double(tri_eta[f])
               : P.per_triangle_eta == 2 ? double(sigma_t[count * uint(P.channels) + vl])
                                         : dparam[30];
  double ft = fresnel_t(eta, double(cos_f));
  if (!(ft > 0.0)) return;
  dvec3 origin = dvec3(dparam[24], dparam[25], dparam[26]);
  for (int c = 0; c < P.channels; ++c) {
    double fl;
    if (P.channels == 1) {
      precise double lum = 0.2126 * double(flux_f.x) + 0.7152 * double(flux_f.y) + 0.0722 * double(flux_f.z);
      fl = lum;
    } else {
      fl = double(flux_f[c]);
    }
    if (!(fl > 0.0)) continue;
    double depth = 1.0 / double(sigma_t[vl * uint(P.channels) + uint(c)]);
    dvec3 at = dvec3(0.0);
    bool placed = false;
    for (int halvings = 0; halvings < 4 && !placed; ++halvings, depth *= 0.5) {
      precise dvec3 q = p - nn * depth;
      at = q;
      dvec3 fl3 = floor((at - origin) / h);
      if (fl3.x < 0.0 || fl3.y < 0.0 || fl3.z < 0.0 || fl3.x >= double(P.nx) || fl3.y >= double(P.ny) ||
          fl3.z >= double(P.nz))
        continue;
      placed = in_mask(ivec3(fl3));
    }
    if (!placed) at = origin + (dvec3(cell) + 0.5) * h;
    precise dvec3 g = (at - origin) / h - 0.5;
    dvec3 base = floor(g);
    dvec3 fr = g - base;
    double w[8];
    uint idx[8];
    int used = 0;
    double sum = 0.0;
    for (int a = 0; a < 2; ++a)
      for (int b2 = 0; b2 < 2; ++b2)
        for (int d = 0; d < 2; ++d) {
          ivec3 k = ivec3(base) + ivec3(a, b2, d);
          if (any(lessThan(k, ivec3(0))) || k.x >= P.nx || k.y >= P.ny || k.z >= P.nz || !in_mask(k)) continue;
          precise double wt = (a == 1 ? fr.x : 1.0 - fr.x) * (b2 == 1 ? fr.y : 1.0 - fr.y) * (d == 1 ? fr.z : 1.0 - fr.z);
          if (!(wt > 0.0)) continue;
          idx[used] = uint((k.x * P.ny + k.y) * P.nz + k.z);
          w[used] = wt;
          used++;
          sum += wt;
        }
    double power = ft * fl * dparam[28];  // W / voxel_size^2, the unit of the accumulator
    for (int u = 0; u < used; ++u) add_fixed(idx[u] * uint(P.channels) + uint(c), power * w[u] / sum);
  }
}
