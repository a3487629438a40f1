#version 430
// Reflective shadow map, the rasterization of rsm.cpp as a compute rasterizer: one invocation per
// triangle scatters over the texel centres its projection covers (2D edge functions, inclusive with
// a tolerance of 1e-7 texel) and takes its depth from the exact ray-plane hit. rsm.cpp keeps the
// minimum of the 64-bit key (float bits of t) << 32 | triangle; 32-bit atomics do the same in two
// passes over the same arithmetic: pass 0 keeps the smallest depth bits per texel, pass 1 the
// smallest triangle index among the triangles whose depth bits equal it. That is the same total
// order, so the winners match rsm.cpp's wherever the double arithmetic agrees (docs/gpu.md: ties
// at silhouettes are where it may not) and never depend on scheduling.
#define LUCENT_STAGE_RSM
#include "lucent_shared.h"

layout(local_size_x = LUCENT_TRIANGLE_GROUP) in;

layout(std430, binding = LUCENT_BIND_VERTS) readonly buffer Verts { float verts[]; };
layout(std430, binding = LUCENT_BIND_TRIS) readonly buffer Tris { int tris[]; };
layout(std430, binding = LUCENT_BIND_DOUBLES) readonly buffer Doubles { double dparam[]; };
layout(std430, binding = LUCENT_BIND_DEPTH) buffer Depth { uint depth[]; };
layout(std430, binding = LUCENT_BIND_WINNER) buffer Winner { uint winner[]; };

dvec3 vertex(int v) { return dvec3(verts[3 * v], verts[3 * v + 1], verts[3 * v + 2]); }
dvec3 O() { return dvec3(dparam[0], dparam[1], dparam[2]); }
dvec3 E1() { return dvec3(dparam[3], dparam[4], dparam[5]); }
dvec3 E2() { return dvec3(dparam[6], dparam[7], dparam[8]); }
dvec3 D() { return dvec3(dparam[9], dparam[10], dparam[11]); }

double dot3(dvec3 a, dvec3 b) {
  precise double s = a.x * b.x + a.y * b.y + a.z * b.z;
  return s;
}
dvec3 cross3(dvec3 a, dvec3 b) {
  precise dvec3 c = dvec3(a.y * b.z - b.y * a.z, a.z * b.x - b.z * a.x, a.x * b.y - b.x * a.y);
  return c;
}

dvec3 ray_origin(int a, int b) {
  if (P.ortho == 0) return O();
  precise dvec3 r = O() + (dparam[12] + (double(a) + 0.5) * dparam[14]) * E1() +
                    (dparam[13] + (double(b) + 0.5) * dparam[15]) * E2();
  return r;
}
dvec3 ray_dir(int a, int b) {
  if (P.ortho != 0) return D();
  precise dvec3 r = (dparam[12] + (double(a) + 0.5) * dparam[14]) * E1() +
                    (dparam[13] + (double(b) + 0.5) * dparam[15]) * E2() + D();
  return normalize(r);
}

// Texel coordinates (centres at integers) and depth of a vertex.
dvec3 project(dvec3 p) {
  precise dvec3 r = p - O();
  precise double x = dot3(r, E1()), y = dot3(r, E2()), z = dot3(r, D());
  if (P.ortho == 0) {
    x /= z;
    y /= z;
  }
  precise dvec3 q = dvec3((x - dparam[12]) / dparam[14] - 0.5, (y - dparam[13]) / dparam[15] - 0.5, z);
  return q;
}

void texel(int a, int b, uint f, double t) {
  uint bits = floatBitsToUint(float(t));
  uint i = uint(b) * uint(P.w) + uint(a);
  if (P.pass == 0) atomicMin(depth[i], bits);
  else if (depth[i] == bits) atomicMin(winner[i], f);
}

void hit(int a, int b, uint f, dvec3 n, dvec3 v0) {
  dvec3 ro = ray_origin(a, b), rd = ray_dir(a, b);
  double dn = dot3(n, rd);
  if (dn == 0.0) return;
  precise double t = dot3(n, v0 - ro) / dn;
  if (t > 0.0 && !isinf(t) && !isnan(t)) texel(a, b, f, t);
}

void main() {
  uint f = P.first + gl_GlobalInvocationID.x;
  if (f >= P.num_triangles) return;
  int i0 = tris[3 * f], i1 = tris[3 * f + 1], i2 = tris[3 * f + 2];
  dvec3 v[3] = dvec3[3](vertex(i0), vertex(i1), vertex(i2));
  dvec3 p0 = project(v[0]), p1 = project(v[1]), p2 = project(v[2]);
  const double near_z = 1e-9;
  bool clipped = P.ortho == 0 && (p0.z < near_z || p1.z < near_z || p2.z < near_z);
  if (!clipped) {
    double lo_x = min(p0.x, min(p1.x, p2.x)), hi_x = max(p0.x, max(p1.x, p2.x));
    double lo_y = min(p0.y, min(p1.y, p2.y)), hi_y = max(p0.y, max(p1.y, p2.y));
    double fa0 = max(0.0, ceil(lo_x - 1e-7)), fb0 = max(0.0, ceil(lo_y - 1e-7));
    double fa1 = min(double(P.w - 1), floor(hi_x + 1e-7)), fb1 = min(double(P.h - 1), floor(hi_y + 1e-7));
    if (!(fa0 <= fa1) || !(fb0 <= fb1)) return;
    precise double area = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
    if (!(area != 0.0)) return;
    dvec2 q[3] = dvec2[3](p0.xy, area > 0.0 ? p1.xy : p2.xy, area > 0.0 ? p2.xy : p1.xy);
    double tol[3];
    for (int e = 0; e < 3; ++e) tol[e] = -1e-7 * length(q[(e + 1) % 3] - q[e]);
    dvec3 n = cross3(v[1] - v[0], v[2] - v[0]);
    for (int b = int(fb0); b <= int(fb1); ++b)
      for (int a = int(fa0); a <= int(fa1); ++a) {
        bool inside = true;
        for (int e = 0; e < 3 && inside; ++e) {
          dvec2 u = q[e], w = q[(e + 1) % 3];
          precise double s = (w.x - u.x) * (double(b) - u.y) - (w.y - u.y) * (double(a) - u.x);
          inside = s >= tol[e];
        }
        if (inside) hit(a, b, f, n, v[0]);
      }
    return;
  }
  // A perspective triangle reaching behind the eye: clipped to depth >= near_z (Sutherland-Hodgman
  // against one plane), a convex polygon of 3 or 4 vertices tested like a triangle.
  dvec3 n = cross3(v[1] - v[0], v[2] - v[0]);
  if (!(length(n) > 0.0)) return;
  double z[3] = double[3](p0.z, p1.z, p2.z);
  if (z[0] < near_z && z[1] < near_z && z[2] < near_z) return;
  dvec2 poly[4];
  int m = 0;
  for (int i = 0; i < 3; ++i) {
    int j = (i + 1) % 3;
    dvec3 add[2];
    int k = 0;
    if (z[i] >= near_z) add[k++] = v[i];
    if ((z[i] >= near_z) != (z[j] >= near_z)) {
      precise dvec3 c = v[i] + (v[j] - v[i]) * ((near_z - z[i]) / (z[j] - z[i]));
      add[k++] = c;
    }
    for (int s = 0; s < k; ++s) {
      precise dvec3 r = add[s] - O();
      precise double zz = dot3(r, D());
      precise dvec2 pp = dvec2((dot3(r, E1()) / zz - dparam[12]) / dparam[14] - 0.5,
                               (dot3(r, E2()) / zz - dparam[13]) / dparam[15] - 0.5);
      poly[m++] = pp;
    }
  }
  double lo_x = 1e300, lo_y = 1e300, hi_x = -1e300, hi_y = -1e300;
  precise double area = 0.0;
  for (int i = 0; i < m; ++i) {
    dvec2 u = poly[i], w = poly[(i + 1) % m];
    lo_x = min(lo_x, u.x); hi_x = max(hi_x, u.x);
    lo_y = min(lo_y, u.y); hi_y = max(hi_y, u.y);
    area += u.x * w.y - u.y * w.x;
  }
  if (isinf(area) || isnan(area) || area == 0.0) return;
  double fa0 = max(ceil(lo_x - 1e-7), 0.0), fa1 = min(floor(hi_x + 1e-7), double(P.w - 1));
  double fb0 = max(ceil(lo_y - 1e-7), 0.0), fb1 = min(floor(hi_y + 1e-7), double(P.h - 1));
  if (!(fa0 <= fa1) || !(fb0 <= fb1)) return;
  double sgn = area > 0.0 ? 1.0 : -1.0;
  double tol[4];
  for (int e = 0; e < m; ++e) tol[e] = -1e-7 * length(poly[(e + 1) % m] - poly[e]);
  for (int b = int(fb0); b <= int(fb1); ++b)
    for (int a = int(fa0); a <= int(fa1); ++a) {
      bool inside = true;
      for (int e = 0; e < m && inside; ++e) {
        dvec2 u = poly[e], w = poly[(e + 1) % m];
        precise double s = sgn * ((w.x - u.x) * (double(b) - u.y) - (w.y - u.y) * (double(a) - u.x));
        inside = s >= tol[e];
      }
      if (inside) hit(a, b, f, n, v[0]);
    }
}
