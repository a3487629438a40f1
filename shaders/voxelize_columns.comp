#version 430
// Solid voxelization, stage 1 of voxelize.cpp on the GPU: one invocation per triangle. It toggles a
// parity bit at the first voxel above each z-column crossing (and, for Vote, each y- and x-column
// crossing, with every column's crossing-count parity) (Eisemann & Decoret 2008: XOR is
// order-free, so atomicXor from any number of triangles gives the same word) and marks the voxels the
// triangle passes through (surface flags, Schwarz & Seidel 2010 Sec. 3.1, the set-up-once test of
// triangle_box.h). voxelize_prefix.comp then turns the toggles into inside flags, and for Vote
// voxelize_vote.comp takes the majority.
//
// Bit-exact with the CPU on purpose: the same double grid coordinates, the same 1/4096-voxel
// snapping, the same top-left rule. The CPU's edge functions are int64; here they are doubles, which
// hold them exactly while every |snapped coordinate| < 2^25 steps (8192 voxels), so that products
// stay under 2^50 (the host checks the bound and otherwise uses the CPU voxelizer). Every double
// expression is `precise` so no fused multiply-add changes a rounding the CPU (x86-64-v2, no FMA)
// does not make.
#define LUCENT_STAGE_VOXELIZE
#include "lucent_shared.h"

layout(local_size_x = LUCENT_TRIANGLE_GROUP) in;

layout(std430, binding = LUCENT_BIND_VERTS) readonly buffer Verts { float verts[]; };
layout(std430, binding = LUCENT_BIND_TRIS) readonly buffer Tris { int tris[]; };
layout(std430, binding = LUCENT_BIND_SOLID) buffer Solid { uint solid_bits[]; };
layout(std430, binding = LUCENT_BIND_SURFACE) buffer Surface { uint surface_bits[]; };
layout(std430, binding = LUCENT_BIND_DOUBLES) readonly buffer Doubles { double dparam[]; };

const double kSub = 4096.0;

// voxelize.cpp: p = (vertex - origin) * inv_h - 0.5, grid coordinates with column centres at integers.
dvec3 grid_coord(int v) {
  precise dvec3 p = (dvec3(verts[3 * v], verts[3 * v + 1], verts[3 * v + 2]) -
                     dvec3(dparam[0], dparam[1], dparam[2])) * dparam[3] - 0.5;
  return p;
}
double snap(double x) { return floor(clamp(x, -262144.0, 262144.0) * kSub + 0.5); }

bool owned(double du, double dv) { return dv > 0.0 || (dv == 0.0 && du < 0.0); }

void toggle(int i, int j, int k) {
  uint w = uint((i * P.ny + j) * P.wz + (k >> 5));
  atomicXor(solid_bits[w], 1u << uint(k & 31));
}
void mark(int i, int j, int k) {
  uint w = uint((i * P.ny + j) * P.wz + (k >> 5));
  atomicOr(surface_bits[w], 1u << uint(k & 31));
}

// Vote only (voxelize.cpp, open meshes): the y- and x-column toggles and every column's
// crossing-count parity.
layout(std430, binding = LUCENT_BIND_VOTE) buffer Vote { uint vote_bits[]; };
layout(std430, binding = LUCENT_BIND_ODD) buffer Odd { uint odd[]; };

// One crossing of column (u, v) along `axis` at `depth` (voxel units): z columns are (x, y),
// y columns (x, z), x columns (y, z), as voxelize.cpp's three rasterize_columns calls.
void crossing(int axis, int u, int v, double depth) {
  int n = axis == 2 ? P.nz : (axis == 1 ? P.ny : P.nx);
  // first_above: the first centre strictly above the crossing; past the top toggles nothing.
  double f = floor(depth) + 1.0;
  int c = f <= 0.0 ? 0 : (f >= double(n) ? n : int(f));
  if (axis == 2) {
    if (P.vote != 0) atomicXor(odd[u * P.ny + v], 1u);
    if (c < P.nz) toggle(u, v, c);
    return;
  }
  uint words = uint(P.nx * P.ny * P.wz);
  if (axis == 1) {
    atomicXor(odd[uint(P.nx * P.ny) + uint(u * P.nz + v)], 1u);
    if (c < P.ny) atomicXor(vote_bits[uint((u * P.ny + c) * P.wz + (v >> 5))], 1u << uint(v & 31));
  } else {
    atomicXor(odd[uint(P.nx * P.ny + P.nx * P.nz) + uint(u * P.nz + v)], 1u);
    if (c < P.nx) atomicXor(vote_bits[words + uint((c * P.ny + u) * P.wz + (v >> 5))], 1u << uint(v & 31));
  }
}

// rasterize_columns of voxelize.cpp: column centres (u, v) with u in [0, nu), v in [0, nv).
void columns(int axis, int nu, int nv, double au, double av, double bu, double bv, double cu, double cv,
             double da, double db, double dc) {
  double u0 = max(ceil(min(au, min(bu, cu)) / kSub), 0.0);
  double u1 = min(floor(max(au, max(bu, cu)) / kSub), double(nu - 1));
  if (u0 > u1) return;
  double v0 = max(ceil(min(av, min(bv, cv)) / kSub), 0.0);
  double v1 = min(floor(max(av, max(bv, cv)) / kSub), double(nv - 1));
  if (v0 > v1) return;
  precise double area = (bu - au) * (cv - av) - (bv - av) * (cu - au);
  if (area == 0.0) return;
  if (area < 0.0) {
    double t = bu; bu = cu; cu = t;
    t = bv; bv = cv; cv = t;
    t = db; db = dc; dc = t;
    area = -area;
  }
  bool o0 = owned(cu - bu, cv - bv), o1 = owned(au - cu, av - cv), o2 = owned(bu - au, bv - av);
  // 1/area correctly rounded: GLSL does not promise it for double division, so one Newton step
  // with an exact residual (fma) repairs a last-bit error.
  double inv = 1.0 / area;
  inv = fma(inv, fma(-area, inv, 1.0), inv);
  for (double u = u0; u <= u1; u += 1.0) {
    double pu = u * kSub;
    for (double v = v0; v <= v1; v += 1.0) {
      double pv = v * kSub;
      // Exact: every product < 2^50 (see the top of the file).
      precise double e0 = (cu - bu) * (pv - bv) - (cv - bv) * (pu - bu);
      if (e0 < 0.0 || (e0 == 0.0 && !o0)) continue;
      precise double e1 = (au - cu) * (pv - cv) - (av - cv) * (pu - cu);
      if (e1 < 0.0 || (e1 == 0.0 && !o1)) continue;
      precise double e2 = (bu - au) * (pv - av) - (bv - av) * (pu - au);
      if (e2 < 0.0 || (e2 == 0.0 && !o2)) continue;
      precise double depth = (e0 * da + e1 * db + e2 * dc) * inv;
      crossing(axis, int(u), int(v), depth);
    }
  }
}

// TriangleUnitBoxTest of triangle_box.h, term for term.
struct Edge { double nu, nv, d; };
Edge set_edge(double nu, double nv, double u, double v) {
  Edge e;
  e.nu = nu;
  e.nv = nv;
  precise double d = -(nu * u + nv * v) + max(0.0, nu) + max(0.0, nv);
  e.d = d;
  return e;
}
bool edge_in(Edge e, double u, double v) {
  precise double s = e.nu * u + e.nv * v + e.d;
  return s >= 0.0;
}

void surface(dvec3 a, dvec3 b, dvec3 c) {
  dvec3 lo = floor(min(min(a, b), c)), hi = floor(max(max(a, b), c));
  int bx0 = int(max(lo.x, 0.0)), bx1 = int(min(hi.x, double(P.nx - 1)));
  int by0 = int(max(lo.y, 0.0)), by1 = int(min(hi.y, double(P.ny - 1)));
  int bz0 = int(max(lo.z, 0.0)), bz1 = int(min(hi.z, double(P.nz - 1)));
  if (bx0 > bx1 || by0 > by1 || bz0 > bz1) return;
  int spans = int(hi.x > lo.x) + int(hi.y > lo.y) + int(hi.z > lo.z);
  if (spans <= 1) {  // one row of voxels: the triangle passes through all of them
    for (int i = bx0; i <= bx1; ++i)
      for (int j = by0; j <= by1; ++j)
        for (int k = bz0; k <= bz1; ++k) mark(i, j, k);
    return;
  }
  precise dvec3 ab = b - a, ac = c - a;
  precise dvec3 n = dvec3(ab.y * ac.z - ac.y * ab.z, ab.z * ac.x - ac.z * ab.x, ab.x * ac.y - ac.x * ab.y);
  dvec3 crit = dvec3(n.x > 0.0 ? 1.0 : 0.0, n.y > 0.0 ? 1.0 : 0.0, n.z > 0.0 ? 1.0 : 0.0);
  precise dvec3 ca = crit - a, cb = dvec3(1.0) - crit - a;
  precise double d1 = n.x * ca.x + n.y * ca.y + n.z * ca.z;
  precise double d2 = n.x * cb.x + n.y * cb.y + n.z * cb.z;
  double sz = n.z < 0.0 ? -1.0 : 1.0, sx = n.x < 0.0 ? -1.0 : 1.0, sy = n.y < 0.0 ? -1.0 : 1.0;
  dvec3 v[3] = dvec3[3](a, b, c);
  Edge xy[3], yz[3], zx[3];
  for (int i = 0; i < 3; ++i) {
    precise dvec3 e = v[(i + 1) % 3] - v[i];
    xy[i] = set_edge(-e.y * sz, e.x * sz, v[i].x, v[i].y);
    yz[i] = set_edge(-e.z * sx, e.y * sx, v[i].y, v[i].z);
    zx[i] = set_edge(-e.x * sy, e.z * sy, v[i].z, v[i].x);
  }
  int slab = spans == 3 ? -1 : (hi.x == lo.x ? 0 : (hi.y == lo.y ? 1 : 2));
  for (int i = bx0; i <= bx1; ++i)
    for (int j = by0; j <= by1; ++j)
      for (int k = bz0; k <= bz1; ++k) {
        dvec3 p = dvec3(i, j, k);
        bool in_xy = edge_in(xy[0], p.x, p.y) && edge_in(xy[1], p.x, p.y) && edge_in(xy[2], p.x, p.y);
        bool in_yz = edge_in(yz[0], p.y, p.z) && edge_in(yz[1], p.y, p.z) && edge_in(yz[2], p.y, p.z);
        bool in_zx = edge_in(zx[0], p.z, p.x) && edge_in(zx[1], p.z, p.x) && edge_in(zx[2], p.z, p.x);
        bool hit;
        if (slab == 2) hit = in_xy;
        else if (slab == 0) hit = in_yz;
        else if (slab == 1) hit = in_zx;
        else {
          precise double np = n.x * p.x + n.y * p.y + n.z * p.z;
          precise double pl = (np + d1) * (np + d2);
          hit = pl <= 0.0 && in_xy && in_yz && in_zx;
        }
        if (hit) mark(i, j, k);
      }
}

void main() {
  uint t = P.first + gl_GlobalInvocationID.x;  // dispatched in batches of at most 2^20 triangles
  if (t >= P.num_triangles) return;
  int f0 = tris[3 * t], f1 = tris[3 * t + 1], f2 = tris[3 * t + 2];
  dvec3 ga = grid_coord(f0), gb = grid_coord(f1), gc = grid_coord(f2);
  precise dvec3 ab = gb - ga, ac = gc - ga;
  precise dvec3 n = dvec3(ab.y * ac.z - ac.y * ab.z, ab.z * ac.x - ac.z * ab.x, ab.x * ac.y - ac.x * ab.y);
  if (n.x == 0.0 && n.y == 0.0 && n.z == 0.0) return;  // degenerate: skipped, as on the CPU
  dvec3 qa = dvec3(snap(ga.x), snap(ga.y), snap(ga.z)), qb = dvec3(snap(gb.x), snap(gb.y), snap(gb.z)),
        qc = dvec3(snap(gc.x), snap(gc.y), snap(gc.z));
  columns(2, P.nx, P.ny, qa.x, qa.y, qb.x, qb.y, qc.x, qc.y, ga.z, gb.z, gc.z);
  if (P.vote != 0) {
    columns(1, P.nx, P.nz, qa.x, qa.z, qb.x, qb.z, qc.x, qc.z, ga.y, gb.y, gc.y);
    columns(0, P.ny, P.nz, qa.y, qa.z, qb.y, qb.z, qc.y, qc.z, ga.x, gb.x, gc.x);
  }
  precise dvec3 a = ga + 0.5, b = gb + 0.5, c = gc + 0.5;
  surface(a, b, c);
}
