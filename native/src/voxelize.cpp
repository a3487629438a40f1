// Solid voxelization by column parity (the Eisemann & Decoret 2008 XOR idea, done on the CPU) with
// a three-axis vote and a generalized-winding-number fallback for open meshes. See voxelize.h and
// docs/voxelization.md.
//
// Stages, each parallel over slabs that no two threads share, so no flag is ever written by two
// threads and the result cannot depend on the thread count or on the order of triangles:
//   1. per x-chunk: rasterize each triangle onto the z columns (and y columns for Vote) whose centre
//      it covers, toggling a parity bit at the first voxel above the crossing; mark surface voxels.
//   2. Vote only, per y-chunk: the same for the x columns.
//   3. prefix-XOR each bit along its own axis: the bit is now "an odd number of crossings below".
//   4. decide each voxel (parity bit, or the vote of the even columns); tied voxels get w >= 0.5.
#include "lucent/voxelize.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "lucent/errors.h"
#include "lucent/mesh_topology.h"
#include "lucent/resources.h"
#include "lucent/triangle_box.h"
#include "lucent/winding_number.h"
#include "populated_allocator.h"

// Stage timings on stderr when built with -DLUCENT_VOX_PROFILE (bench only; never in the library).
#ifdef LUCENT_VOX_PROFILE
#include <chrono>
#define VOX_MARK(name)                                                                                                 \
  do {                                                                                                                 \
    auto now_ = std::chrono::steady_clock::now();                                                                      \
    std::fprintf(stderr, "  %-12s %7.3f ms\n", name, std::chrono::duration<double, std::milli>(now_ - mark_).count()); \
    mark_ = now_;                                                                                                      \
  } while (0)
#define VOX_START auto mark_ = std::chrono::steady_clock::now()
#else
#define VOX_MARK(name) (void)0
#define VOX_START (void)0
#endif

namespace lucent {

namespace {

// Vertices are snapped to 1/kSub voxel in grid coordinates whose integers are column centres. Edge
// functions are then exact in int64: |coordinate| < 2^18 voxels = 2^30 steps, so a difference is
// < 2^31 and each product < 2^62.
constexpr std::int64_t kSub = 4096;
constexpr double kMaxGridCoord = 262144.0;  // 2^18 voxels
constexpr int kHardMaxDim = 65536;

constexpr std::uint8_t kBitZ = 1, kBitY = 2, kBitX = 4;

// Parallel regions only where the work pays for them: an empty two-thread region costs about 8 ms
// when another process holds the second core (libgomp's spin-wait, issue 16), while a serial pass
// over 2^17 vertices or triangles, or a memory-bound pass over 2^21 voxels, takes about a millisecond.
constexpr std::int64_t kParallelElements = std::int64_t(1) << 17;
constexpr std::size_t kParallelVoxels = std::size_t(1) << 21;

inline std::int64_t floor_div(std::int64_t a, std::int64_t b) {  // b > 0
  std::int64_t q = a / b;
  return (a % b != 0 && a < 0) ? q - 1 : q;
}
inline std::int64_t ceil_div(std::int64_t a, std::int64_t b) { return -floor_div(-a, b); }

// Top-left rule: of the two directions of an edge exactly one is "owned", so a column centre on an
// edge shared by two triangles on opposite sides counts for exactly one of them. This is the same as
// moving every centre by one fixed infinitesimal offset, which is what makes parity exact at shared
// edges and vertices (the UV sphere's poles sit exactly under a column centre).
inline bool owned(std::int64_t du, std::int64_t dv) { return dv > 0 || (dv == 0 && du < 0); }

// Calls emit(u, v, depth) for every column centre (u, v), integer, u in [u_lo, u_hi), v in [0, nv),
// covered by the projected triangle under the top-left rule. (au, av) etc.: snapped projected
// corners in 1/kSub voxel; da, db, dc: the corners' depths along the column axis, in voxels.
template <class Emit>
inline void rasterize_columns(std::int64_t au, std::int64_t av, std::int64_t bu, std::int64_t bv, std::int64_t cu,
                              std::int64_t cv, double da, double db, double dc, int u_lo, int u_hi, int nv,
                              Emit&& emit) {
  // Most triangles of a fine mesh cover no column centre at all: reject on the bounding box first.
  std::int64_t u0 = std::max<std::int64_t>(ceil_div(std::min({au, bu, cu}), kSub), u_lo);
  std::int64_t u1 = std::min<std::int64_t>(floor_div(std::max({au, bu, cu}), kSub), u_hi - 1);
  if (u0 > u1) return;
  std::int64_t v0 = std::max<std::int64_t>(ceil_div(std::min({av, bv, cv}), kSub), 0);
  std::int64_t v1 = std::min<std::int64_t>(floor_div(std::max({av, bv, cv}), kSub), nv - 1);
  if (v0 > v1) return;
  std::int64_t area = (bu - au) * (cv - av) - (bv - av) * (cu - au);
  if (area == 0) return;  // edge-on in this projection: no column passes through it
  if (area < 0) {         // make it counter-clockwise so the interior is where all edge functions are >= 0
    std::swap(bu, cu);
    std::swap(bv, cv);
    std::swap(db, dc);
    area = -area;
  }
  const bool o0 = owned(cu - bu, cv - bv), o1 = owned(au - cu, av - cv), o2 = owned(bu - au, bv - av);
  const double inv = 1.0 / static_cast<double>(area);
  for (std::int64_t u = u0; u <= u1; ++u) {
    const std::int64_t pu = u * kSub;
    for (std::int64_t v = v0; v <= v1; ++v) {
      const std::int64_t pv = v * kSub;
      std::int64_t e0 = (cu - bu) * (pv - bv) - (cv - bv) * (pu - bu);  // weight of a
      if (e0 < 0 || (e0 == 0 && !o0)) continue;
      std::int64_t e1 = (au - cu) * (pv - cv) - (av - cv) * (pu - cu);  // weight of b
      if (e1 < 0 || (e1 == 0 && !o1)) continue;
      std::int64_t e2 = (bu - au) * (pv - av) - (bv - av) * (pu - au);  // weight of c
      if (e2 < 0 || (e2 == 0 && !o2)) continue;
      double depth = (static_cast<double>(e0) * da + static_cast<double>(e1) * db + static_cast<double>(e2) * dc) * inv;
      emit(static_cast<int>(u), static_cast<int>(v), depth);
    }
  }
}

// The first voxel whose centre lies strictly above a crossing at `depth` (centres at integers),
// clamped to [0, n]; n means the crossing is above every centre and toggles nothing.
inline int first_above(double depth, int n) {
  double f = std::floor(depth) + 1.0;
  if (f <= 0.0) return 0;
  if (f >= n) return n;
  return static_cast<int>(f);
}

// Triangles binned by chunks of x slabs (a counting sort, serial, O(T)); c0/c1: each triangle's
// first and last chunk.
struct Bins {
  int chunk = 1;                    // slabs per chunk
  std::vector<std::int32_t> start;  // chunks + 1 offsets into items
  std::vector<std::int32_t> items;  // indices into the triangle list
};

Bins bin_triangles(const std::vector<std::int32_t>& c0, const std::vector<std::int32_t>& c1, int chunks, int chunk) {
  Bins b;
  b.chunk = chunk;
  b.start.assign(static_cast<std::size_t>(chunks) + 1, 0);
  const std::size_t nt = c0.size();
  for (std::size_t t = 0; t < nt; ++t)
    for (int c = c0[t]; c <= c1[t]; ++c) ++b.start[c + 1];
  for (int c = 0; c < chunks; ++c) b.start[c + 1] += b.start[c];
  b.items.resize(static_cast<std::size_t>(b.start[chunks]));
  std::vector<std::int32_t> fill(b.start.begin(), b.start.end() - 1);
  for (std::size_t t = 0; t < nt; ++t)
    for (int c = c0[t]; c <= c1[t]; ++c) b.items[fill[c]++] = static_cast<std::int32_t>(t);
  return b;
}

// Prefix XOR of bit kBitZ along one contiguous z row, eight voxels per 64-bit word (the bytes of a
// little-endian word are consecutive k, so shifting left by 8 moves toward larger k).
inline void prefix_xor_row(std::uint8_t* row, int nz) {
  constexpr std::uint64_t kLow = 0x0101010101010101ull;
  std::uint64_t carry = 0;
  int k = 0;
  for (; k + 8 <= nz; k += 8) {
    std::uint64_t w;
    std::memcpy(&w, row + k, 8);
    std::uint64_t b = w & kLow;
    b ^= b << 8;
    b ^= b << 16;
    b ^= b << 32;
    b ^= carry * kLow;
    carry = (b >> 56) & 1;
    w = (w & ~kLow) | b;
    std::memcpy(row + k, &w, 8);
  }
  std::uint8_t run = static_cast<std::uint8_t>(carry);
  for (; k < nz; ++k) {
    run ^= row[k] & kBitZ;
    row[k] = static_cast<std::uint8_t>((row[k] & ~kBitZ) | run);
  }
}

void check_spec(const GridSpec& spec) {
  for (int a = 0; a < 3; ++a) {
    if (spec.dims[a] < 1 || spec.dims[a] > kHardMaxDim)
      throw InvalidArgument("grid dimension " + std::to_string(a) + " is " + std::to_string(spec.dims[a]) +
                            ", outside [1, " + std::to_string(kHardMaxDim) + "]");
    if (!std::isfinite(spec.origin[a])) throw InvalidArgument("grid origin must be finite");
  }
  if (!std::isfinite(spec.voxel_size) || !(spec.voxel_size > 0))
    throw InvalidArgument("grid voxel_size must be finite and > 0");
}

GridSpec fit_grid_validated(const MeshView& mesh, const VoxelizeParams& p) {
  if (p.max_resolution < 4 || p.max_resolution > kHardMaxDim)
    throw InvalidArgument("max_resolution must be in [4, " + std::to_string(kHardMaxDim) + "], got " +
                          std::to_string(p.max_resolution));
  if (std::isnan(p.voxel_size) || std::isinf(p.voxel_size) || p.voxel_size < 0)
    throw InvalidArgument("voxel_size must be finite and > 0 (or 0 to use resolution)");
  if (p.voxel_size == 0 && (p.resolution < 4 || p.resolution > p.max_resolution))
    throw InvalidArgument("resolution must be in [4, " + std::to_string(p.max_resolution) + "], got " +
                          std::to_string(p.resolution));
  if (!std::isfinite(p.margin) || p.margin < 0 || p.margin > p.max_resolution)
    throw InvalidArgument("margin must be finite and in [0, max_resolution] voxels");
  if (p.memory_budget == 0) throw InvalidArgument("memory_budget must be > 0 bytes");

  glm::dvec3 lo, hi;
  mesh_bounds(mesh, lo, hi);
  glm::dvec3 extent = hi - lo;
  double longest = std::max({extent.x, extent.y, extent.z});
  if (!(longest > 0))
    throw InvalidArgument("the mesh has zero extent (all its vertices coincide); nothing to voxelize");
  double h = p.voxel_size > 0 ? p.voxel_size : longest / p.resolution;
  if (!(h > 0) || !std::isfinite(h)) throw InvalidArgument("the voxel size underflows for this mesh");

  // Per axis: enough voxels to cover the extent plus margin voxels on each side, the mesh centred.
  // The 1e-4 voxel of slack keeps float32 rounding (a 0.4 extent is 0.40000004) from adding a
  // layer; what sticks out is at most 1e-4 voxel, and voxelize_on copes with meshes outside.
  double dims_d[3];
  double count_d = 1;
  for (int a = 0; a < 3; ++a) {
    dims_d[a] = std::max(1.0, std::ceil(extent[a] / h + 2 * p.margin - 1e-4));
    count_d *= dims_d[a];
  }
  double bytes_d = count_d * static_cast<double>(kVoxelizeBytesPerVoxel);
  // The budget is never more than the machine has free (resources.h), whatever the caller asked.
  const std::size_t budget = effective_budget(p.memory_budget);
  if (bytes_d > static_cast<double>(budget)) {
    char msg[400];
    std::snprintf(msg, sizeof msg,
                  "a %.0f x %.0f x %.0f grid (%.3g voxels, %.3g bytes at %zu bytes per voxel) is over the "
                  "memory budget of %zu bytes (the smaller of the one asked for and the machine's available memory); "
                  "use a lower resolution or a larger voxel_size",
                  dims_d[0], dims_d[1], dims_d[2], count_d, bytes_d, kVoxelizeBytesPerVoxel, budget);
    throw BudgetExceeded(msg);
  }
  // After the budget, so that an absurd voxel_size (1e-9 on a unit mesh) reads as a memory error.
  if (p.voxel_size > 0 && longest / h > p.max_resolution * (1 + 1e-9))
    throw InvalidArgument("voxel_size " + std::to_string(h) + " gives " + std::to_string(longest / h) +
                          " voxels along the longest axis, over max_resolution " + std::to_string(p.max_resolution));
  GridSpec spec;
  spec.voxel_size = h;
  for (int a = 0; a < 3; ++a) {
    if (dims_d[a] > kHardMaxDim)
      throw InvalidArgument("the grid would have " + std::to_string(dims_d[a]) + " voxels along axis " +
                            std::to_string(a) + ", over " + std::to_string(kHardMaxDim));
    spec.dims[a] = static_cast<int>(dims_d[a]);
    spec.origin[a] = 0.5 * (lo[a] + hi[a]) - 0.5 * spec.dims[a] * h;
  }
  return spec;
}

SolidGrid voxelize_validated(const MeshView& mesh, const GridSpec& spec, InsideTest inside, Interrupter* interrupter,
                             EdgeCountCache* edge_cache = nullptr) {
  VOX_START;
  check_spec(spec);
  SolidGrid out;
  out.spec = spec;
  const int nx = spec.dims.x, ny = spec.dims.y, nz = spec.dims.z;
  const std::size_t count = spec.count();
  const std::size_t plane = static_cast<std::size_t>(ny) * nz;

  const EdgeCounts edges = edge_cache ? (*edge_cache)(mesh) : count_edges(mesh);
  out.closed = edges.closed();
  InsideTest mode = inside;
  // Parity is exact whenever every edge is used an even number of times (mod-2 cycle), which
  // covers closed manifolds and meshes whose non-manifold edges pair up, like the dragons.
  if (mode == InsideTest::Auto) mode = edges.even() ? InsideTest::Parity : InsideTest::Vote;
  out.used = mode;
  VOX_MARK("edges");
  const bool vote = mode == InsideTest::Vote;
  check_interrupt(interrupter, 0.05);

  // Grid coordinates (centres at integers) and their snapped fixed-point values, per vertex.
  const std::int64_t nv = mesh.num_vertices;
  std::vector<glm::dvec3> g(static_cast<std::size_t>(nv));
  std::vector<std::int64_t> q(static_cast<std::size_t>(3 * nv));
  const double inv_h = 1.0 / spec.voxel_size;
  bool far = false;
#pragma omp parallel for schedule(static) reduction(|| : far) if (nv > kParallelElements)
  for (std::int64_t v = 0; v < nv; ++v) {
    glm::dvec3 p = (mesh.vertex(v) - spec.origin) * inv_h - 0.5;
    g[v] = p;
    for (int a = 0; a < 3; ++a) {
      if (!(std::abs(p[a]) < kMaxGridCoord)) far = true;
      q[3 * v + a] = static_cast<std::int64_t>(
          std::floor(std::clamp(p[a], -kMaxGridCoord, kMaxGridCoord) * static_cast<double>(kSub) + 0.5));
    }
  }
  // Only vertices that triangles use matter; check those if any vertex is far.
  if (far)
    for (std::int64_t i = 0; i < 3 * mesh.num_triangles; ++i)
      for (int a = 0; a < 3; ++a)
        if (!(std::abs(g[mesh.triangles[i]][a]) < kMaxGridCoord))
          throw InvalidArgument("vertex " + std::to_string(mesh.triangles[i]) +
                                " lies more than 2^18 voxels from the grid; crop the mesh or use a coarser grid");

  VOX_MARK("vertices");
  // Non-degenerate triangles, and the chunks of x slabs each must visit: those its bounding box
  // touches (padded by one slab), clamped to the grid so a triangle below or above the grid in x
  // still reaches the chunk that owns its x-column crossings.
  std::vector<std::int32_t> tris;
  tris.reserve(static_cast<std::size_t>(mesh.num_triangles));
  for (std::int64_t t = 0; t < mesh.num_triangles; ++t) {
    const std::int32_t* f = mesh.triangles + 3 * t;
    glm::dvec3 n = glm::cross(g[f[1]] - g[f[0]], g[f[2]] - g[f[0]]);
    if (n.x == 0 && n.y == 0 && n.z == 0) continue;  // degenerate: skipped
    tris.push_back(static_cast<std::int32_t>(t));
  }
  const std::int64_t nt = static_cast<std::int64_t>(tris.size());
  // The voxels any crossing bit or surface flag can land on: the used vertices' box (first_above
  // gives at most floor(max) + 1, the surface floor(max + 1/2)), padded by a voxel, in the grid.
  // Outside it every column has no crossing there, so every voxel is outside: the prefix and
  // decision passes visit only this box (a 3-triangle mesh on a 29 x 4096 x 4096 grid spent 2.9 s,
  // over 10 s under ASan, on empty voxels; issue 17).
  glm::ivec3 box_lo(0), box_hi(-1);
  if (nt > 0) {
    glm::dvec3 lo(INFINITY), hi(-INFINITY);
    for (std::int32_t t : tris)
      for (int c = 0; c < 3; ++c) {
        lo = glm::min(lo, g[mesh.triangles[3 * std::int64_t(t) + c]]);
        hi = glm::max(hi, g[mesh.triangles[3 * std::int64_t(t) + c]]);
      }
    for (int a = 0; a < 3; ++a) {
      box_lo[a] = static_cast<int>(std::clamp(std::floor(lo[a]) - 1.0, 0.0, double(spec.dims[a] - 1)));
      box_hi[a] = static_cast<int>(std::clamp(std::floor(hi[a]) + 2.0, 0.0, double(spec.dims[a] - 1)));
    }
  }
  const int threads = std::max(1, omp_get_max_threads());
  // Chunks only balance the load: the result does not depend on them.
  const int chunk = std::max(1, (nx + 4 * threads - 1) / (4 * threads));
  const int chunks = (nx + chunk - 1) / chunk;
  std::vector<std::int32_t> c0(static_cast<std::size_t>(nt)), c1(static_cast<std::size_t>(nt));
#pragma omp parallel for schedule(static) if (nt > kParallelElements)
  for (std::int64_t s = 0; s < nt; ++s) {
    const std::int32_t* f = mesh.triangles + 3 * tris[s];
    double x0 = std::min({g[f[0]].x, g[f[1]].x, g[f[2]].x}), x1 = std::max({g[f[0]].x, g[f[1]].x, g[f[2]].x});
    double lo = std::clamp(std::floor(x0 + 0.5) - 1.0, 0.0, double(nx - 1));
    double hi = std::clamp(std::floor(x1 + 0.5) + 1.0, 0.0, double(nx - 1));
    c0[s] = static_cast<std::int32_t>(lo) / chunk;
    c1[s] = static_cast<std::int32_t>(hi) / chunk;
  }
  Bins bins = bin_triangles(c0, c1, chunks, chunk);
  VOX_MARK("bins");
  check_interrupt(interrupter, 0.15);

  std::vector<std::uint8_t>& bits = out.solid;  // parity bits first, 0/1 flags at the end
  reserve_huge(bits, count);  // two bytes a voxel, faulted in 2 MiB pages (about a third of a big grid's time)
  reserve_huge(out.surface, count);
  bits.assign(count, 0);
  out.surface.assign(count, 0);
  const bool columns_z = mode != InsideTest::WindingNumber;
  std::vector<std::uint8_t> odd_z(columns_z ? static_cast<std::size_t>(nx) * ny : 0, 0);
  std::vector<std::uint8_t> odd_y(vote ? static_cast<std::size_t>(nx) * nz : 0, 0);
  // x columns cross chunks: a crossing is written by the chunk that holds its voxel; one past the
  // grid, by the last chunk, into beyond_x. The column's count parity is read after the prefix.
  std::vector<std::uint8_t> beyond_x(vote ? plane : 0, 0);
  VOX_MARK("alloc");

  // Stage 1: per chunk of x slabs, the z, y and x columns, and the surface.
  const bool big = count > kParallelVoxels || nt > kParallelElements;
#pragma omp parallel for schedule(dynamic, 1) if (big)
  for (int c = 0; c < chunks; ++c) {
    const int i0 = c * chunk, i1 = std::min(nx, i0 + chunk);
    for (std::int32_t it = bins.start[c]; it < bins.start[c + 1]; ++it) {
      const std::int32_t* f = mesh.triangles + 3 * tris[bins.items[it]];
      const std::int64_t* qa = &q[3 * f[0]];
      const std::int64_t* qb = &q[3 * f[1]];
      const std::int64_t* qc = &q[3 * f[2]];
      const glm::dvec3 &ga = g[f[0]], &gb = g[f[1]], &gc = g[f[2]];
      if (columns_z)
        rasterize_columns(qa[0], qa[1], qb[0], qb[1], qc[0], qc[1], ga.z, gb.z, gc.z, i0, i1, ny,
                          [&](int i, int j, double d) {
                            odd_z[static_cast<std::size_t>(i) * ny + j] ^= 1;
                            int k = first_above(d, nz);
                            if (k < nz) bits[spec.index(i, j, k)] ^= kBitZ;
                          });
      if (vote) {
        rasterize_columns(qa[0], qa[2], qb[0], qb[2], qc[0], qc[2], ga.y, gb.y, gc.y, i0, i1, nz,
                          [&](int i, int k, double d) {
                            odd_y[static_cast<std::size_t>(i) * nz + k] ^= 1;
                            int j = first_above(d, ny);
                            if (j < ny) bits[spec.index(i, j, k)] ^= kBitY;
                          });
        rasterize_columns(qa[1], qa[2], qb[1], qb[2], qc[1], qc[2], ga.x, gb.x, gc.x, 0, ny, nz,
                          [&](int j, int k, double d) {
                            int i = first_above(d, nx);
                            if (i < nx) {
                              if (i >= i0 && i < i1) bits[spec.index(i, j, k)] ^= kBitX;
                            } else if (i1 == nx) {
                              beyond_x[static_cast<std::size_t>(j) * nz + k] ^= 1;
                            }
                          });
      }
      // Surface: voxel (i,j,k) is [i, i+1) in grid coordinates + 0.5.
      const glm::dvec3 a = ga + 0.5, b = gb + 0.5, d = gc + 0.5;
      const glm::dvec3 lo = glm::floor(glm::min(glm::min(a, b), d)), hi = glm::floor(glm::max(glm::max(a, b), d));
      const int bx0 = static_cast<int>(std::max(lo.x, double(i0))),
                bx1 = static_cast<int>(std::min(hi.x, double(i1 - 1)));
      const int by0 = static_cast<int>(std::max(lo.y, 0.0)), by1 = static_cast<int>(std::min(hi.y, double(ny - 1)));
      const int bz0 = static_cast<int>(std::max(lo.z, 0.0)), bz1 = static_cast<int>(std::min(hi.z, double(nz - 1)));
      if (bx0 > bx1 || by0 > by1 || bz0 > bz1) continue;
      const int spans = (hi.x > lo.x) + (hi.y > lo.y) + (hi.z > lo.z);
      if (spans <= 1) {
        // Within one row of voxels: the triangle is connected and reaches from its lowest voxel to its
        // highest, so it passes through every voxel of the row between them. No test needed.
        for (int i = bx0; i <= bx1; ++i)
          for (int j = by0; j <= by1; ++j)
            for (int k = bz0; k <= bz1; ++k) out.surface[spec.index(i, j, k)] = 1;
        continue;
      }
      TriangleUnitBoxTest test(a, b, d);
      // Within one slab along an axis: the projection onto the other two decides alone.
      const int slab = spans == 3 ? -1 : (hi.x == lo.x ? 0 : hi.y == lo.y ? 1 : 2);
      for (int i = bx0; i <= bx1; ++i)
        for (int j = by0; j <= by1; ++j)
          for (int k = bz0; k <= bz1; ++k) {
            glm::dvec3 p(i, j, k);
            if (slab >= 0 ? test.overlaps_in_slab(p, slab) : test.overlaps(p)) out.surface[spec.index(i, j, k)] = 1;
          }
    }
  }
  VOX_MARK("stage1");
  check_interrupt(interrupter, 0.5);

  // Stage 3: prefix XOR along z and y (per x slab), then along x (per range of the yz plane).
  // Parity keeps whole z rows: a column through a hole (inside='parity' on an open mesh) stays odd
  // above the box up to the grid's top, as it always did. Vote needs the box alone: such a column
  // does not vote, and outside the box the other two columns are even and empty.
  const int z0 = vote ? box_lo.z : 0, z1 = vote ? box_hi.z : nz - 1;
  if (columns_z && box_lo.x <= box_hi.x) {
    const std::size_t boxed = std::size_t(box_hi.x - box_lo.x + 1) * (box_hi.y - box_lo.y + 1) * (z1 - z0 + 1);
#pragma omp parallel for schedule(static) if (boxed > kParallelVoxels)
    for (int i = box_lo.x; i <= box_hi.x; ++i) {
      for (int j = box_lo.y; j <= box_hi.y; ++j) {
        std::uint8_t* row = bits.data() + spec.index(i, j, 0);
        prefix_xor_row(row + z0, z1 - z0 + 1);
        if (vote && j > box_lo.y) {
          const std::uint8_t* prev = row - nz;
          for (int k = z0; k <= z1; ++k) row[k] ^= prev[k] & kBitY;
        }
      }
    }
  }
  if (vote && box_lo.x <= box_hi.x) {
#pragma omp parallel for schedule(static) if (count > kParallelVoxels)
    for (int j = box_lo.y; j <= box_hi.y; ++j)
      for (int i = box_lo.x + 1; i <= box_hi.x; ++i) {
        std::uint8_t* cur = bits.data() + spec.index(i, j, 0);
        const std::uint8_t* prev = cur - plane;
        for (int k = z0; k <= z1; ++k) cur[k] ^= prev[k] & kBitX;
      }
  }
  // Parity of each x column's crossing count: the prefix at its last voxel with a crossing (the
  // box's last slab: none lies beyond it), plus those beyond the grid.
  std::vector<std::uint8_t> odd_x(vote ? plane : 0, 0);
  if (vote) {
    const std::uint8_t* last = bits.data() + static_cast<std::size_t>(std::max(box_hi.x, 0)) * plane;
    for (std::size_t s = 0; s < plane; ++s)
      odd_x[s] = static_cast<std::uint8_t>(((last[s] & kBitX) != 0) ^ beyond_x[s]);
  }
  VOX_MARK("prefix");
  check_interrupt(interrupter, 0.65);

  // Stage 4: decide.
  if (mode == InsideTest::Parity) {
    // Only kBitZ was ever set, so the prefix left 0/1 flags already.
  } else if (vote) {
    // Majority of the columns whose crossing count is even; a column with an odd count passed
    // through a hole and its parity is wrong past the hole, so it does not vote.
    // Outside the box every column is even and empty there, so every voxel is outside (0 already).
    std::vector<std::vector<std::size_t>> tied(static_cast<std::size_t>(nx));
#pragma omp parallel for schedule(static) if (count > kParallelVoxels)
    for (int i = box_lo.x; i <= box_hi.x; ++i) {
      for (int j = box_lo.y; j <= box_hi.y; ++j) {
        std::size_t base = spec.index(i, j, 0);
        bool vz = !odd_z[static_cast<std::size_t>(i) * ny + j];
        for (int k = box_lo.z; k <= box_hi.z; ++k) {
          std::uint8_t p = bits[base + k];
          bool vy = !odd_y[static_cast<std::size_t>(i) * nz + k], vx = !odd_x[static_cast<std::size_t>(j) * nz + k];
          int valid = vz + vy + vx;
          int in = (vz && (p & kBitZ)) + (vy && (p & kBitY)) + (vx && (p & kBitX));
          if (valid == 0 || 2 * in == valid) {
            tied[i].push_back(base + k);
            bits[base + k] = 0;
          } else {
            bits[base + k] = 2 * in > valid;
          }
        }
      }
    }
    std::vector<std::size_t> all;
    for (auto& t : tied) all.insert(all.end(), t.begin(), t.end());
    out.ambiguous = all.size();
    if (!all.empty()) {
      check_interrupt(interrupter, 0.7);
      // A few ties (the dragon after Blender's validate() drops its duplicate triangles: one to a
      // handful a frame) are summed exactly, with no tree to build (winding_inside).
      std::vector<glm::dvec3> centres(all.size());
      for (std::size_t t = 0; t < all.size(); ++t) {
        const std::size_t v = all[t];
        centres[t] =
            spec.centre(static_cast<int>(v / plane), static_cast<int>((v / nz) % ny), static_cast<int>(v % nz));
      }
      std::vector<std::uint8_t> in(all.size());
      RegionGuard guard(interrupter);
      winding_inside(mesh, centres, in.data(), guard, 0.7, 1.0);
      guard.rethrow();
      for (std::size_t t = 0; t < all.size(); ++t) bits[all[t]] = in[t];
    }
  } else {  // WindingNumber at every centre
    check_interrupt(interrupter, 0.4);
    WindingNumberTree tree(mesh);
    RegionGuard guard(interrupter);
#pragma omp parallel for schedule(dynamic, 1)
    for (int i = 0; i < nx; ++i) {
      guard.run([&] {
        for (int j = 0; j < ny; ++j)
          for (int k = 0; k < nz; ++k) bits[spec.index(i, j, k)] = tree(spec.centre(i, j, k)) >= 0.5;
      });
      if (omp_get_thread_num() == 0) guard.poll(0.4 + 0.6 * double(i) / double(nx));
    }
    guard.rethrow();
  }
  VOX_MARK("decide");
  check_interrupt(interrupter, 1.0);
  return out;
}

}  // namespace

GridSpec fit_grid(const MeshView& mesh, const VoxelizeParams& params) {
  validate_mesh(mesh);
  return fit_grid_validated(mesh, params);
}

SolidGrid voxelize(const MeshView& mesh, const VoxelizeParams& params, Interrupter* interrupter) {
  validate_mesh(mesh);
  GridSpec spec = fit_grid_validated(mesh, params);
  return voxelize_validated(mesh, spec, params.inside, interrupter);
}

SolidGrid voxelize_on(const MeshView& mesh, const GridSpec& spec, InsideTest inside, Interrupter* interrupter,
                      std::size_t memory_budget, EdgeCountCache* edges) {
  validate_mesh(mesh);
  check_spec(spec);
  check_budget(double(spec.dims.x) * spec.dims.y * spec.dims.z * kVoxelizeBytesPerVoxel, memory_budget, "voxelize_on");
  return voxelize_validated(mesh, spec, inside, interrupter, edges);
}

}  // namespace lucent
