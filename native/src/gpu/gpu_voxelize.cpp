// gpu::voxelize, gpu::voxelize_on: solid voxelization by column parity on the GPU
// (shaders/voxelize_columns.comp, shaders/voxelize_prefix.comp), and for open meshes the CPU's
// three-axis vote (shaders/voxelize_vote.comp, ties decided on the host by the winding number as
// voxelize.cpp does): voxel for voxel lucent::voxelize. WindingNumber everywhere (asked for) runs
// on the CPU voxelizer (docs/gpu.md).
#include <cmath>
#include <cstring>
#include <string>

#include "gl_worker.h"
#include "lucent/gpu.h"
#include "lucent/mesh_topology.h"
#include "lucent/winding_number.h"

namespace lucent::gpu {
namespace detail {
namespace {

// Triangles per dispatch: keeps the work-group count under the GL minimum of 65535.
constexpr std::uint32_t kBatch = std::uint32_t(1) << 20;
// Doubles hold the CPU's int64 edge functions exactly while |snapped coordinate| < 2^25 steps of
// 1/4096 voxel; 4096 voxels leaves a factor of two.
constexpr double kMaxGpuGridCoord = 4096.0;

}  // namespace

MeshBuffers upload_mesh(const MeshView& mesh) {
  MeshBuffers m;
  m.verts = Buffer(static_cast<std::size_t>(mesh.num_vertices) * 12, mesh.vertices);
  m.tris = Buffer(static_cast<std::size_t>(mesh.num_triangles) * 12, mesh.triangles);
  m.num_triangles = static_cast<std::uint32_t>(mesh.num_triangles);
  return m;
}

bool gpu_voxelizable(const MeshView& mesh, const GridSpec& spec, InsideTest inside, InsideTest& mode, bool& closed) {
  const EdgeCounts edges = count_edges(mesh);
  closed = edges.closed();
  mode = inside == InsideTest::Auto ? (edges.even() ? InsideTest::Parity : InsideTest::Vote) : inside;
  if (mode != InsideTest::Parity && mode != InsideTest::Vote) return false;
  if (mesh.num_triangles >= (std::int64_t(1) << 31) / 3) return false;
  glm::dvec3 lo, hi;
  mesh_bounds(mesh, lo, hi);
  const double inv_h = 1.0 / spec.voxel_size;
  for (const glm::dvec3& c : {lo, hi}) {
    glm::dvec3 g = (c - spec.origin) * inv_h - 0.5;
    for (int a = 0; a < 3; ++a)
      if (!(std::abs(g[a]) < kMaxGpuGridCoord)) return false;
  }
  return true;
}

void voxelize_gl(GlContext& gl, JobState& state, const MeshBuffers& mesh, const MeshView& view, const GridSpec& spec,
                 InsideTest mode, VoxelBits& bits, std::size_t& ambiguous) {
  const bool vote = mode == InsideTest::Vote;
  shared::VoxelizeParams p{};
  p.nx = spec.dims.x;
  p.ny = spec.dims.y;
  p.nz = spec.dims.z;
  p.wz = (spec.dims.z + 31) / 32;
  p.num_triangles = mesh.num_triangles;
  p.vote = vote ? 1 : 0;
  const std::size_t words = std::size_t(p.nx) * p.ny * p.wz;
  const std::size_t odd_n = std::size_t(p.nx) * p.ny + std::size_t(p.nx) * p.nz + std::size_t(p.ny) * p.nz;
  if ((vote ? 2 * words : words) * 4 > static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes))
    throw BudgetExceeded("gpu: the voxel bits exceed GL_MAX_SHADER_STORAGE_BLOCK_SIZE");
  bits.wz = p.wz;
  bits.solid = Buffer(words * 4);
  bits.surface = Buffer(words * 4);
  bits.solid.clear_uint(0);
  bits.surface.clear_uint(0);
  Buffer vote_bits(vote ? 2 * words * 4 : 4), odd(vote ? odd_n * 4 : 4);
  vote_bits.clear_uint(0);
  odd.clear_uint(0);
  // Exactly the doubles voxelize.cpp uses: origin and 1 / voxel_size.
  const double dp[4] = {spec.origin.x, spec.origin.y, spec.origin.z, 1.0 / spec.voxel_size};
  Buffer doubles(sizeof dp, dp), ubo;
  glUseProgram(gl.program("voxelize_columns.comp"));
  mesh.verts.bind_storage(LUCENT_BIND_VERTS);
  mesh.tris.bind_storage(LUCENT_BIND_TRIS);
  bits.solid.bind_storage(LUCENT_BIND_SOLID);
  bits.surface.bind_storage(LUCENT_BIND_SURFACE);
  doubles.bind_storage(LUCENT_BIND_DOUBLES);
  vote_bits.bind_storage(LUCENT_BIND_VOTE);
  odd.bind_storage(LUCENT_BIND_ODD);
  for (std::uint32_t first = 0; first < mesh.num_triangles; first += kBatch) {
    state.check();
    p.first = first;
    set_params(ubo, p);
    glMemoryBarrier(GL_ALL_BARRIER_BITS);
    const std::uint32_t n = std::min(kBatch, mesh.num_triangles - first);
    glDispatchCompute((n + LUCENT_TRIANGLE_GROUP - 1) / LUCENT_TRIANGLE_GROUP, 1, 1);
  }
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("voxelize_columns");
  glUseProgram(gl.program("voxelize_prefix.comp"));
  p.first = 0;
  set_params(ubo, p);
  bits.solid.bind_storage(LUCENT_BIND_SOLID);
  dispatch_linear(std::size_t(p.nx) * p.ny);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("voxelize_prefix");
  ambiguous = 0;
  if (!vote) return;

  glUseProgram(gl.program("voxelize_vote.comp"));
  bits.solid.bind_storage(LUCENT_BIND_SOLID);
  vote_bits.bind_storage(LUCENT_BIND_VOTE);
  odd.bind_storage(LUCENT_BIND_ODD);
  const std::size_t items[3] = {std::size_t(p.nx) * p.wz, std::size_t(p.ny) * p.wz, words};
  for (int pass = 0; pass < 3; ++pass) {
    p.pass = pass;
    set_params(ubo, p);
    glMemoryBarrier(GL_ALL_BARRIER_BITS);
    dispatch_linear(items[pass]);
  }
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("voxelize_vote");
  // Ties: the generalized winding number at the centre decides (voxelize.cpp stage 4), on the host
  // (winding_inside, the same call as the CPU's), then the solid words go back up.
  std::vector<std::uint32_t> tied(words);
  vote_bits.download(tied.data(), words * 4);
  std::vector<std::size_t> list;  // word index * 32 + bit
  for (std::size_t w = 0; w < words; ++w)
    for (std::uint32_t t = tied[w]; t; t &= t - 1) list.push_back(w * 32 + __builtin_ctz(t));
  ambiguous = list.size();
  if (list.empty()) return;
  state.check();
  std::vector<std::uint32_t> solid(words);
  bits.solid.download(solid.data(), words * 4);
  std::vector<glm::dvec3> centres(list.size());
  for (std::size_t s = 0; s < list.size(); ++s) {
    const std::size_t w = list[s] / 32, b = list[s] % 32;
    const std::size_t col = w / p.wz;
    const int k = static_cast<int>((w % p.wz) * 32 + b);
    centres[s] = spec.centre(static_cast<int>(col / p.ny), static_cast<int>(col % p.ny), k);
  }
  std::vector<std::uint8_t> in(list.size());
  RegionGuard guard(nullptr);
  winding_inside(view, centres, in.data(), guard);
  guard.rethrow();
  for (std::size_t s = 0; s < list.size(); ++s)
    if (in[s]) solid[list[s] / 32] |= 1u << (list[s] % 32);
  bits.solid.upload(solid.data(), words * 4);
}

void download_bits(const VoxelBits& bits, const GridSpec& spec, SolidGrid& out) {
  const int nx = spec.dims.x, ny = spec.dims.y, nz = spec.dims.z, wz = bits.wz;
  const std::size_t words = std::size_t(nx) * ny * wz;
  std::vector<std::uint32_t> s(words), f(words);
  readback_counters().flag_downloads.fetch_add(1, std::memory_order_relaxed);
  bits.solid.download(s.data(), words * 4);
  bits.surface.download(f.data(), words * 4);
  out.solid.assign(spec.count(), 0);
  out.surface.assign(spec.count(), 0);
  for (std::size_t col = 0; col < std::size_t(nx) * ny; ++col)
    for (int k = 0; k < nz; ++k) {
      const std::size_t w = col * wz + (k >> 5);
      const std::uint32_t bit = 1u << (k & 31);
      out.solid[col * nz + k] = (s[w] & bit) ? 1 : 0;
      out.surface[col * nz + k] = (f[w] & bit) ? 1 : 0;
    }
}

void upload_bits(const std::uint8_t* flags, const GridSpec& spec, VoxelBits& bits) {
  const int nx = spec.dims.x, ny = spec.dims.y, nz = spec.dims.z;
  bits.wz = (nz + 31) / 32;
  const std::size_t words = std::size_t(nx) * ny * bits.wz;
  std::vector<std::uint32_t> s(words, 0);
  for (std::size_t col = 0; col < std::size_t(nx) * ny; ++col)
    for (int k = 0; k < nz; ++k)
      if (flags[col * nz + k]) s[col * bits.wz + (k >> 5)] |= 1u << (k & 31);
  bits.solid = Buffer(words * 4, s.data());
  bits.surface = Buffer(words * 4);
  bits.surface.clear_uint(0);
}

}  // namespace detail

SolidGrid voxelize_on(const MeshView& mesh, const GridSpec& spec, InsideTest inside, Interrupter* interrupter) {
  validate_mesh(mesh);
  InsideTest mode;
  bool closed;
  if (!detail::gpu_voxelizable(mesh, spec, inside, mode, closed))
    return lucent::voxelize_on(mesh, spec, inside, interrupter);
  // The CPU's own grid checks (dims, origin, voxel size) and its messages.
  if (spec.dims.x < 1 || spec.dims.y < 1 || spec.dims.z < 1 || spec.dims.x > 65536 || spec.dims.y > 65536 ||
      spec.dims.z > 65536 || !(spec.voxel_size > 0) || !std::isfinite(spec.voxel_size))
    return lucent::voxelize_on(mesh, spec, inside, interrupter);  // throws InvalidArgument as the CPU does
  if (double(spec.dims.x) * spec.dims.y * spec.dims.z >= 2147483647.0)
    throw BudgetExceeded("gpu voxelize: grid too large for the gpu backend: over 2^31 voxels");
  SolidGrid out;
  out.spec = spec;
  out.closed = closed;
  out.used = mode;
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState& state) {
        detail::MeshBuffers m = detail::upload_mesh(mesh);
        detail::VoxelBits bits;
        detail::voxelize_gl(gl, state, m, mesh, spec, mode, bits, out.ambiguous);
        detail::download_bits(bits, spec, out);
        gl.check_gl("voxelize readback");
      },
      interrupter);
  return out;
}

SolidGrid voxelize(const MeshView& mesh, const VoxelizeParams& params, Interrupter* interrupter) {
  GridSpec spec = fit_grid(mesh, params);  // validates the mesh and the settings, as the CPU
  return gpu::voxelize_on(mesh, spec, params.inside, interrupter);
}

}  // namespace lucent::gpu
