// Internal to the GPU backend: one long-lived thread that owns a headless EGL + OpenGL 4.3 core
// context, and the marshalling of jobs onto it. Never Blender's context: a GL context is current
// per thread, so a context made current on our own thread cannot disturb the one Blender keeps
// current on its main thread, before or after EEVEE starts (research: ecosystem_anchors.md 0.4).
#pragma once

#include "lucent/rsm_views.h"

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <utility>

#include <vector>

#include "lucent/errors.h"
#include "lucent/interrupt.h"
#include "lucent/lights.h"
#include "lucent/medium.h"
#include "lucent/mesh.h"
#include "lucent/voxelize.h"
#include "lucent_shared.h"

namespace lucent::gpu::detail {

// What a job sees on the GL thread: a cancel flag the caller raises, and a progress fraction it
// reports back. Jobs check cancelled() between dispatches and throw Cancelled themselves.
struct JobState {
  std::atomic<bool> cancel{false};
  std::atomic<double> progress{0.0};
  bool cancelled() const { return cancel.load(std::memory_order_relaxed); }
  void check() const {
    if (cancelled()) throw Cancelled();
  }
};

struct ContextLimits {
  GLint max_ssbo_block_bytes = 0;  // GL_MAX_SHADER_STORAGE_BLOCK_SIZE
  GLint max_work_group_count[3] = {0, 0, 0};
  GLint max_invocations = 0;
};

// Read-backs made by the backend since the process started (gpu.h's readback_counts): every
// Buffer::download, the voxel-flag read-backs (download_bits) and the relaxation's counter checks.
// Each read-back drains the GPU's queue (issue 16). The GL thread adds; anyone may read.
struct ReadbackCounters {
  std::atomic<std::uint64_t> downloads{0}, flag_downloads{0}, counter_downloads{0};
};
ReadbackCounters& readback_counters();

// A shader storage / uniform buffer owned by one job (GL thread only).
struct Buffer {
  GLuint id = 0;
  std::size_t bytes = 0;
  Buffer() = default;
  Buffer(std::size_t n, const void* data = nullptr, GLenum usage = GL_DYNAMIC_COPY) : bytes(n) {
    glGenBuffers(1, &id);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, id);
    glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(n > 0 ? n : 4), data, usage);
  }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  Buffer(Buffer&& o) noexcept : id(o.id), bytes(o.bytes) { o.id = 0; }
  Buffer& operator=(Buffer&& o) noexcept {
    std::swap(id, o.id);
    std::swap(bytes, o.bytes);
    return *this;
  }
  ~Buffer() {
    if (id) glDeleteBuffers(1, &id);
  }
  void upload(const void* data, std::size_t n, std::size_t offset = 0) const {
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, id);
    glBufferSubData(GL_SHADER_STORAGE_BUFFER, static_cast<GLintptr>(offset), static_cast<GLsizeiptr>(n), data);
  }
  void download(void* data, std::size_t n, std::size_t offset = 0) const {
    readback_counters().downloads.fetch_add(1, std::memory_order_relaxed);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, id);
    glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, static_cast<GLintptr>(offset), static_cast<GLsizeiptr>(n), data);
  }
  void clear_uint(std::uint32_t value) const {
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, id);
    glClearBufferData(GL_SHADER_STORAGE_BUFFER, GL_R32UI, GL_RED_INTEGER, GL_UNSIGNED_INT, &value);
  }
  void bind_storage(GLuint binding) const { glBindBufferBase(GL_SHADER_STORAGE_BUFFER, binding, id); }
};

// Uploads a parameter block (set before every dispatch, STYLE.md) and binds it.
template <class Block>
void set_params(Buffer& ubo, const Block& block) {
  static_assert(sizeof(Block) % 16 == 0, "std140 blocks of scalars must be a multiple of 16 bytes");
  if (!ubo.id || ubo.bytes < sizeof(Block)) {  // one buffer serves blocks of several sizes
    if (!ubo.id) glGenBuffers(1, &ubo.id);
    ubo.bytes = sizeof(Block);
    glBindBuffer(GL_UNIFORM_BUFFER, ubo.id);
    glBufferData(GL_UNIFORM_BUFFER, sizeof(Block), nullptr, GL_DYNAMIC_DRAW);
  }
  glBindBuffer(GL_UNIFORM_BUFFER, ubo.id);
  glBufferSubData(GL_UNIFORM_BUFFER, 0, sizeof(Block), &block);
  glBindBufferBase(GL_UNIFORM_BUFFER, LUCENT_BIND_PARAMS, ubo.id);
}

// Dispatches a one-dimensional stage over n items (lucent_linear_id() in lucent_shared.h): at most
// 65535 groups along x, the rest along y.
inline void dispatch_linear(std::size_t n) {
  const std::size_t g = (n + LUCENT_LINEAR_GROUP - 1) / LUCENT_LINEAR_GROUP;
  if (g == 0) return;
  const std::size_t gx = std::min<std::size_t>(g, 65535), gy = (g + gx - 1) / gx;
  glDispatchCompute(static_cast<GLuint>(gx), static_cast<GLuint>(gy), 1);
}

// Everything below runs on the GL thread only.
class GlContext {
 public:
  // The linked compute program for an embedded shader file (compiled once, cached). The shared
  // header is pasted where the stage writes #include "lucent_shared.h". Throws BackendUnavailable
  // with the compiler log on failure.
  GLuint program(const std::string& stage);
  const ContextLimits& limits() const { return limits_; }
  const std::string& info() const { return info_; }

  // Throws BackendUnavailable if the GL error flag is set (names where).
  void check_gl(const char* where) const;

 private:
  friend class GlWorker;
  std::string info_;
  ContextLimits limits_;
  std::map<std::string, GLuint> programs_;
};

// The process-wide worker. It is created on first use and deliberately never destroyed: joining a
// thread or tearing down EGL from a static destructor at interpreter exit races the driver's own
// atexit handlers; the OS reclaims both.
class GlWorker {
 public:
  static GlWorker& instance();

  // Runs job on the GL thread and waits. The calling thread (the only one that may call the
  // interrupter, interrupt.h) polls every 20 ms with the job's progress; on cancel it raises the
  // job's flag and, once the job has stopped, throws Cancelled. The job's own exceptions are
  // rethrown here. Throws BackendUnavailable if the context could not be created.
  void run(const std::function<void(GlContext&, JobState&)>& job, Interrupter* interrupter);

  // The context description, or the reason it is unavailable (throws BackendUnavailable).
  std::string info();

 private:
  GlWorker();
  void thread_main();

  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool ready_ = false;             // the context attempt has finished (ok or failed)
  std::string failure_;            // non-empty: why there is no context
  std::function<void()> pending_;  // at most one job at a time (run() serializes callers)
  std::mutex run_mutex_;           // serializes callers of run()
  GlContext context_;
};

// Relaxes one channel to convergence on the GL thread (gpu_paths.cpp). dist holds the initial
// values (seeds within the mask and the cutoff, +inf elsewhere) and receives n(v); half_cost holds
// voxel_size * sigma / 2, negative outside the mask. Returns the number of passes.
int relax_paths(GlContext& gl, JobState& state, const int dims[3], int connectivity, float cutoff, const Buffer& dist,
                const Buffer& half_cost, double progress_lo, double progress_hi);

// ---- Stages 1-3 on the GL thread (gpu_voxelize.cpp, gpu_rsm.cpp) ----

// The mesh as two storage buffers (float vertices, int triangles), uploaded once per job.
struct MeshBuffers {
  Buffer verts, tris;
  std::uint32_t num_triangles = 0;
};
MeshBuffers upload_mesh(const MeshView& mesh);

// Solid and surface flags bit-packed along z: bit k%32 of word (i*ny + j)*wz + k/32.
struct VoxelBits {
  Buffer solid, surface;
  int wz = 0;  // words per z column
};

// Whether gpu voxelization can reproduce the CPU's on this mesh and grid: Parity or Vote (Auto
// resolved as the CPU does: parity for closed or even-edge meshes, else the vote; WindingNumber is
// CPU only) and every vertex within 4096 voxels of the grid (doubles then hold the CPU's int64
// edge functions exactly). mode receives the resolved test.
bool gpu_voxelizable(const MeshView& mesh, const GridSpec& spec, InsideTest inside, InsideTest& mode, bool& closed);

// Voxelization into bits (allocated here) with mode Parity or Vote; the mesh must pass
// gpu_voxelizable. Vote ties are decided on the host with the winding number (as the CPU does) and
// written back; ambiguous receives their count.
void voxelize_gl(GlContext& gl, JobState& state, const MeshBuffers& mesh, const MeshView& view, const GridSpec& spec,
                 InsideTest mode, VoxelBits& bits, std::size_t& ambiguous);
// Reads the bits back into a SolidGrid's 0/1 flag arrays.
void download_bits(const VoxelBits& bits, const GridSpec& spec, SolidGrid& out);
// Packs host 0/1 flags (count) into bits (solid = flags, surface = 0).
void upload_bits(const std::uint8_t* flags, const GridSpec& spec, VoxelBits& bits);

// The per-voxel medium of a bake with several media or a density, uploaded once per bake
// (gpu_medium.cpp): what medium.comp reads to write any channel's edge costs on the GPU.
struct MediumBuffers {
  Buffer table;                  // float[3*M]: each medium's sigma_t (RGB, 1/m)
  Buffer media;                  // int[count]: assign_media's index per voxel (4 bytes if none)
  std::vector<Buffer> density;   // one interleaved buffer, or one plane per channel (none: empty)
  bool per_voxel_media = false;  // else every voxel takes medium 0
  int density_channels = 0;      // 0 (none), 1 or 3
  int density_stride = 1;        // floats per voxel in each density buffer (3: interleaved)
};
// Uploads media's sigma_t, voxel_media (count ids or nullptr: medium 0) and density (on the grid
// of count voxels, or nullptr). A 3-channel density goes up as one interleaved buffer where that
// fits GL_MAX_SHADER_STORAGE_BLOCK_SIZE, else as three planes (a luminance bake of a large grid).
MediumBuffers upload_medium(GlContext& gl, const std::vector<Medium>& media, const std::int32_t* voxel_media,
                            const DensityField* density, std::size_t count);
// medium.comp for one channel into out (count floats): scale * sigma in the mask held by bits,
// outside elsewhere, sigma as build_sigma(media, voxel_media, density, ..., channels) gives channel
// `channel` of it. medium == nullptr: the uniform medium whose sigma is uniform_sigma.
void medium_gl(GlContext& gl, Buffer& ubo, const VoxelBits& bits, const MediumBuffers* medium, float uniform_sigma,
               const GridSpec& spec, int channels, int channel, float scale, float outside, const Buffer& out);
// media_table.comp: out[v*width + k] = table[m*width + k], m = medium.media[v] (fallback if < 0).
void media_table_gl(GlContext& gl, Buffer& ubo, const MediumBuffers& medium, const std::vector<float>& table, int width,
                    int fallback, std::size_t count, const Buffer& out);

// One RSM view of rsm.cpp with the light's weights (gpu_rsm.cpp).
// The views come from lucent::rsm_views (rsm_views.h), the CPU rasterizer's own set-up.
using lucent::RsmView;
// An upper bound on the sum of Eq. 3 contributions (W/m^2) these views can put into one voxel.
double contribution_bound(const std::vector<RsmView>& views, const GridSpec& grid, int factor);

// Milliseconds spent rasterizing and injecting (glFinish after each view's dispatches).
struct InjectTimes {
  double raster_ms = 0, inject_ms = 0;
};
// The fixed-point irradiance: count*channels low and high uint words (scale S).
struct Accum {
  Buffer lo, hi;
  explicit Accum(std::size_t n) : lo(n * 4), hi(n * 4) {
    lo.clear_uint(0);
    hi.clear_uint(0);
  }
};
// Rasterizes the views and adds their texels' irradiance to accum (64-bit fixed point, scale S) for the medium mask in
// bits. tri_eta: per-triangle IORs or nullptr.
// With diffusion_sigma (count*channels sigma_t' floats, then count IORs when voxel_eta), the views
// go through shaders/diffusion_inject.comp instead: the diffusion model's sources (diffusion.h).
void inject_views_gl(GlContext& gl, JobState& state, const MeshBuffers& mesh, const VoxelBits& bits,
                     const GridSpec& spec, const std::vector<RsmView>& views, int factor, double eta,
                     const Buffer* tri_eta, int channels, double S, const Accum& accum, InjectTimes* times = nullptr,
                     const Buffer* diffusion_sigma = nullptr, bool voxel_eta = false);
// The fixed-point scale S for these lights' views: 2^62 over the bound on any voxel's sum.
double fixed_point_scale(const std::vector<std::vector<RsmView>>& views, const GridSpec& spec, int factor);
// Eq. 2 for channel c of accum into dist (count floats), +inf past the cutoff. P is scaled by the
// calibrated normalization: norm_voxel (count*channels floats) if given, else norm.
void seeds_gl(GlContext& gl, const Accum& accum, std::size_t count, int channels, int channel, double S, float cutoff,
              const Buffer& dist, double norm = 1.0, const Buffer* norm_voxel = nullptr);

}  // namespace lucent::gpu::detail
