// Internal to the GPU backend: one long-lived thread that owns a headless EGL + OpenGL 4.3 core
// context, and the marshalling of jobs onto it. Never Blender's context: a GL context is current
// per thread, so a context made current on our own thread cannot disturb the one Blender keeps
// current on its main thread, before or after EEVEE starts (research: ecosystem_anchors.md 0.4).
#pragma once

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <utility>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "lucent/errors.h"
#include "lucent/interrupt.h"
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
  bool ready_ = false;       // the context attempt has finished (ok or failed)
  std::string failure_;      // non-empty: why there is no context
  std::function<void()> pending_;  // at most one job at a time (run() serializes callers)
  std::mutex run_mutex_;     // serializes callers of run()
  GlContext context_;
};

// Relaxes one channel to convergence on the GL thread (gpu_paths.cpp). dist holds the initial
// values (seeds within the mask and the cutoff, +inf elsewhere) and receives n(v); half_cost holds
// voxel_size * sigma / 2, negative outside the mask. Returns the number of passes.
int relax_paths(GlContext& gl, JobState& state, const int dims[3], int connectivity, float cutoff,
                const Buffer& dist, const Buffer& half_cost, double progress_lo, double progress_hi);

}  // namespace lucent::gpu::detail
