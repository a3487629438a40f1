// gpu::shortest_paths: block relaxation on the GL thread (shaders/paths_mark.comp,
// shaders/paths_relax.comp). Channels are solved one after another on planar copies.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <vector>

#include "gl_worker.h"
#include "lucent/gpu.h"

namespace lucent::gpu {
namespace detail {

int relax_paths(GlContext& gl, JobState& state, const int dims[3], int connectivity, float cutoff, const Buffer& dist,
                const Buffer& half_cost, double progress_lo, double progress_hi) {
  using shared::PathsParams;
  const int T = LUCENT_TILE;
  PathsParams p{};
  p.nx = dims[0];
  p.ny = dims[1];
  p.nz = dims[2];
  p.connectivity = connectivity;
  p.tiles_x = (dims[0] + T - 1) / T;
  p.tiles_y = (dims[1] + T - 1) / T;
  p.tiles_z = (dims[2] + T - 1) / T;
  p.cutoff = cutoff;
  const std::size_t tiles = std::size_t(p.tiles_x) * p.tiles_y * p.tiles_z;
  const auto& lim = gl.limits();
  if (p.tiles_z > lim.max_work_group_count[0] || p.tiles_y > lim.max_work_group_count[1] ||
      p.tiles_x > lim.max_work_group_count[2])
    throw BudgetExceeded("gpu: grid needs more work groups than GL_MAX_COMPUTE_WORK_GROUP_COUNT allows");

  Buffer ubo;
  Buffer active(tiles * 4), next(tiles * 4), counter(4);
  const GLuint mark = gl.program("paths_mark.comp");
  const GLuint relax = gl.program("paths_relax.comp");

  // Pass 0's active set: the tiles that hold a seed and the neighbours whose halo does.
  active.clear_uint(0);
  glUseProgram(mark);
  set_params(ubo, p);
  dist.bind_storage(LUCENT_BIND_DIST);
  active.bind_storage(LUCENT_BIND_NEXT);
  glDispatchCompute(p.tiles_z, p.tiles_y, p.tiles_x);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("paths_mark");

  // Every pass lowers at least one float, so this bound is never reached by a correct shader; it
  // only turns a driver bug into an error instead of a hang.
  const long max_passes = 64L * (p.tiles_x + p.tiles_y + p.tiles_z) * LUCENT_TILE + 1000;
  // The counter is read back once per kPassesPerCheck passes, not after every pass (issue 16: each
  // read-back drains the GPU's queue). It sums the batch's changes: zero means the batch's first pass
  // changed nothing, so the distances had converged before it; the passes after convergence find
  // no active tile (next is cleared and nothing marks it) and change nothing either.
  constexpr int kPassesPerCheck = 8;
  int passes = 0;
  for (;;) {
    state.check();
    counter.clear_uint(0);
    for (int b = 0; b < kPassesPerCheck; ++b) {
      next.clear_uint(0);
      glUseProgram(relax);
      set_params(ubo, p);
      dist.bind_storage(LUCENT_BIND_DIST);
      half_cost.bind_storage(LUCENT_BIND_HALFCOST);
      active.bind_storage(LUCENT_BIND_ACTIVE);
      next.bind_storage(LUCENT_BIND_NEXT);
      counter.bind_storage(LUCENT_BIND_COUNTER);
      glMemoryBarrier(GL_ALL_BARRIER_BITS);
      glDispatchCompute(p.tiles_z, p.tiles_y, p.tiles_x);
      glMemoryBarrier(GL_ALL_BARRIER_BITS);
      ++passes;
      std::swap(active, next);
    }
    std::uint32_t changed = 0;
    readback_counters().counter_downloads.fetch_add(1, std::memory_order_relaxed);
    counter.download(&changed, 4);
    gl.check_gl("paths_relax");
    if (changed == 0) break;
    if (passes > max_passes) throw Error("gpu: shortest paths did not converge (driver fault?)");
    // Progress is not known in advance; approach the end of this channel's share geometrically.
    double f = 1.0 - std::exp(-passes / 32.0);
    state.progress.store(progress_lo + (progress_hi - progress_lo) * f, std::memory_order_relaxed);
  }
  if (std::getenv("LUCENT_GPU_TRACE"))
    std::fprintf(stderr, "lucent gpu: relax %dx%dx%d conn %d: %d passes, %d counter read-backs\n", dims[0], dims[1],
                 dims[2], connectivity, passes, passes / kPassesPerCheck);
  return passes;
}

}  // namespace detail

void shortest_paths(const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                    const std::uint8_t* mask, double voxel_size, const PathParams& params, float* out,
                    Interrupter* interrupter) {
  // GLSL indexes with 32-bit ints.
  if (double(dims.x) * dims.y * dims.z >= 2147483647.0)
    throw BudgetExceeded("grid too large for the gpu backend: over 2^31 voxels");
  validate_path_inputs(dims, channels, sigma, seeds, voxel_size, params);
  const std::size_t count = static_cast<std::size_t>(dims.x) * dims.y * dims.z;
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState& state) {
        if (count * 4 > static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes))
          throw BudgetExceeded("gpu: a " + std::to_string(count * 4 >> 20) +
                               " MiB channel exceeds GL_MAX_SHADER_STORAGE_BLOCK_SIZE (" +
                               std::to_string(gl.limits().max_ssbo_block_bytes >> 20) + " MiB)");
        const float inf = std::numeric_limits<float>::infinity();
        const float cutoff = params.cutoff;
        const float half_h = static_cast<float>(0.5 * voxel_size);
        std::vector<float> d(count), h(count);
        detail::Buffer dist(count * 4), half_cost(count * 4);
        const int dm[3] = {dims.x, dims.y, dims.z};
        for (int c = 0; c < channels; ++c) {
          for (std::size_t v = 0; v < count; ++v) {
            const bool in = !mask || mask[v];
            const float q = seeds[v * channels + c];
            // A seed past the cutoff is never settled (shortest_paths.h), as on the CPU.
            d[v] = in && q <= cutoff ? q : inf;
            h[v] = in ? half_h * sigma[v * channels + c] : -1.f;
          }
          dist.upload(d.data(), count * 4);
          half_cost.upload(h.data(), count * 4);
          detail::relax_paths(gl, state, dm, params.connectivity, cutoff, dist, half_cost, double(c) / channels,
                              double(c + 1) / channels);
          dist.download(d.data(), count * 4);
          gl.check_gl("shortest_paths readback");
          for (std::size_t v = 0; v < count; ++v) out[v * channels + c] = d[v];
        }
      },
      interrupter);
}

std::string device_info() { return detail::GlWorker::instance().info(); }

}  // namespace lucent::gpu
