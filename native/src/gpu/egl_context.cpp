// The headless EGL context on a thread of its own, and the marshalling of jobs onto it.
//
// Display order: a hardware EGL device (EGL_EXT_platform_device: NVIDIA, Mesa on a real GPU), then
// Mesa's surfaceless platform (EGL_MESA_platform_surfaceless: llvmpipe in CI), then a software
// device, then the default display. The first that gives a GL 4.3+ core context with no config and
// no surface wins. LUCENT_GPU=off disables the backend (to test the fallback message).
#include "gl_worker.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <fenv.h>
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <sstream>
#include <vector>

#include "lucent/gpu.h"
#include "lucent_shaders.inc"

namespace lucent::gpu::detail {
namespace {

bool has_extension(const char* list, const char* name) {
  if (!list) return false;
  const std::size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n)
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  return false;
}

const char* find_shader(const std::string& name) {
  for (const EmbeddedShader* s = kEmbeddedShaders; s->name; ++s)
    if (name == s->name) return s->source;
  return nullptr;
}

struct Candidate {
  std::string what;
  EGLenum platform;  // 0: eglGetDisplay(EGL_DEFAULT_DISPLAY)
  void* native;
};

// Tries one display; on success leaves the context current on this thread and returns "".
std::string try_display(const Candidate& c, PFNEGLGETPLATFORMDISPLAYEXTPROC get_platform_display) {
  EGLDisplay dpy = EGL_NO_DISPLAY;
  if (c.platform == 0)
    dpy = eglGetDisplay(EGL_DEFAULT_DISPLAY);
  else if (get_platform_display)
    dpy = get_platform_display(c.platform, c.native, nullptr);
  if (dpy == EGL_NO_DISPLAY) return c.what + ": no display";
  EGLint major = 0, minor = 0;
  if (!eglInitialize(dpy, &major, &minor)) return c.what + ": eglInitialize failed";
  auto fail = [&](const std::string& why) {
    eglTerminate(dpy);
    return c.what + ": " + why;
  };
  const char* ext = eglQueryString(dpy, EGL_EXTENSIONS);
  if (!has_extension(ext, "EGL_KHR_surfaceless_context")) return fail("no EGL_KHR_surfaceless_context");
  if (!eglBindAPI(EGL_OPENGL_API)) return fail("eglBindAPI(EGL_OPENGL_API) failed");
  EGLConfig config = EGL_NO_CONFIG_KHR;
  if (!has_extension(ext, "EGL_KHR_no_config_context")) {
    const EGLint want[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLint n = 0;
    if (!eglChooseConfig(dpy, want, &config, 1, &n) || n < 1) return fail("no OpenGL config");
  }
  const EGLint attribs[] = {
      EGL_CONTEXT_MAJOR_VERSION,           4,       EGL_CONTEXT_MINOR_VERSION, 3, EGL_CONTEXT_OPENGL_PROFILE_MASK,
      EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  EGLContext ctx = eglCreateContext(dpy, config, EGL_NO_CONTEXT, attribs);
  if (ctx == EGL_NO_CONTEXT) return fail("no OpenGL 4.3 core context (GL 4.3 compute shaders are required)");
  if (!eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) {
    eglDestroyContext(dpy, ctx);
    return fail("eglMakeCurrent failed");
  }
  GLint gl_major = 0, gl_minor = 0;
  glGetIntegerv(GL_MAJOR_VERSION, &gl_major);
  glGetIntegerv(GL_MINOR_VERSION, &gl_minor);
  if (gl_major * 10 + gl_minor < 43) {
    eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(dpy, ctx);
    return fail("OpenGL " + std::to_string(gl_major) + "." + std::to_string(gl_minor) +
                " < 4.3: compute shaders are missing");
  }
  return "";
}

}  // namespace

GLuint GlContext::program(const std::string& stage) {
  auto it = programs_.find(stage);
  if (it != programs_.end()) return it->second;
  const char* src = find_shader(stage);
  if (!src) throw BackendUnavailable("gpu: shader '" + stage + "' is not embedded in the module");
  const char* shared = find_shader("lucent_shared.h");
  std::string text(src);
  const std::string include = "#include \"lucent_shared.h\"";
  auto at = text.find(include);
  if (at != std::string::npos) {
    if (!shared) throw BackendUnavailable("gpu: lucent_shared.h is not embedded in the module");
    // #line keeps compiler messages pointing at the stage file's own lines.
    std::size_t line = 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + at, '\n'));
    text.replace(at, include.size(), std::string(shared) + "\n#line " + std::to_string(line + 1) + "\n");
  }
  GLuint sh = glCreateShader(GL_COMPUTE_SHADER);
  const char* p = text.c_str();
  glShaderSource(sh, 1, &p, nullptr);
  glCompileShader(sh);
  GLint ok = 0;
  glGetShaderiv(sh, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    GLint len = 0;
    glGetShaderiv(sh, GL_INFO_LOG_LENGTH, &len);
    std::string log(static_cast<std::size_t>(std::max(len, 1)), '\0');
    glGetShaderInfoLog(sh, len, nullptr, log.data());
    glDeleteShader(sh);
    throw BackendUnavailable("gpu: compiling " + stage + " failed:\n" + log);
  }
  GLuint prog = glCreateProgram();
  glAttachShader(prog, sh);
  glLinkProgram(prog);
  glDeleteShader(sh);
  glGetProgramiv(prog, GL_LINK_STATUS, &ok);
  if (!ok) {
    GLint len = 0;
    glGetProgramiv(prog, GL_INFO_LOG_LENGTH, &len);
    std::string log(static_cast<std::size_t>(std::max(len, 1)), '\0');
    glGetProgramInfoLog(prog, len, nullptr, log.data());
    glDeleteProgram(prog);
    throw BackendUnavailable("gpu: linking " + stage + " failed:\n" + log);
  }
  programs_[stage] = prog;
  return prog;
}

void GlContext::check_gl(const char* where) const {
  GLenum e = glGetError();
  if (e != GL_NO_ERROR) {
    std::ostringstream s;
    s << "gpu: OpenGL error 0x" << std::hex << e << " in " << where;
    // Drain the remaining flags so the next job starts clean.
    while (glGetError() != GL_NO_ERROR) {
    }
    throw BackendUnavailable(s.str());
  }
}

ReadbackCounters& readback_counters() {
  static ReadbackCounters counters;  // the process's one GL thread's, as the worker itself
  return counters;
}

GlWorker& GlWorker::instance() {
  static GlWorker* worker = new GlWorker();  // never destroyed: see gl_worker.h
  return *worker;
}

GlWorker::GlWorker() {
  thread_ = std::thread([this] { thread_main(); });
}

void GlWorker::thread_main() {
  // A thread inherits its creator's floating-point environment. Tests that trap FP errors on the
  // main thread (LUCENT_FPE_TESTS) must not pass the traps to the driver: llvmpipe compiles and
  // runs shaders on threads it creates from this one, and IEEE inf/NaN handling in a shader (or in
  // the driver itself) is not an error there.
  fedisableexcept(FE_ALL_EXCEPT);
  std::string failure;
  const char* env = std::getenv("LUCENT_GPU");
  if (env && (std::strcmp(env, "off") == 0 || std::strcmp(env, "0") == 0)) {
    failure = "gpu backend disabled by LUCENT_GPU=" + std::string(env);
  } else {
    std::vector<Candidate> candidates, software;
    const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    auto get_platform_display =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (get_platform_display && has_extension(client, "EGL_EXT_platform_device")) {
      auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
      auto query_string =
          reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(eglGetProcAddress("eglQueryDeviceStringEXT"));
      EGLDeviceEXT devices[16];
      EGLint n = 0;
      if (query_devices && query_devices(16, devices, &n)) {
        for (EGLint i = 0; i < n; ++i) {
          const char* dext = query_string ? query_string(devices[i], EGL_EXTENSIONS) : nullptr;
          Candidate c{"EGL device " + std::to_string(i), EGL_PLATFORM_DEVICE_EXT, devices[i]};
          (has_extension(dext, "EGL_MESA_device_software") ? software : candidates).push_back(c);
        }
      }
    }
    if (get_platform_display && has_extension(client, "EGL_MESA_platform_surfaceless"))
      candidates.push_back({"surfaceless", EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY});
    candidates.insert(candidates.end(), software.begin(), software.end());
    candidates.push_back({"default display", 0, nullptr});
    std::string tried;
    bool ok = false;
    for (const auto& c : candidates) {
      std::string why = try_display(c, get_platform_display);
      if (why.empty()) {
        ok = true;
        const char* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
        const char* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
        context_.info_ =
            std::string(renderer ? renderer : "?") + ", " + (version ? version : "?") + " (" + c.what + ")";
        glGetIntegerv(GL_MAX_SHADER_STORAGE_BLOCK_SIZE, &context_.limits_.max_ssbo_block_bytes);
        for (GLuint d = 0; d < 3; ++d)
          glGetIntegeri_v(GL_MAX_COMPUTE_WORK_GROUP_COUNT, d, &context_.limits_.max_work_group_count[d]);
        glGetIntegerv(GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS, &context_.limits_.max_invocations);
        break;
      }
      tried += (tried.empty() ? "" : "; ") + why;
    }
    if (!ok) failure = "gpu backend unavailable: no headless OpenGL 4.3 context (" + tried + "); use backend='cpu'";
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    failure_ = failure;
    ready_ = true;
  }
  cv_.notify_all();
  if (!failure.empty()) return;
  for (;;) {
    std::function<void()> job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] { return static_cast<bool>(pending_); });
      job = std::move(pending_);
      pending_ = nullptr;
    }
    job();  // never throws: run() wraps it
  }
}

std::string GlWorker::info() {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait(lock, [&] { return ready_; });
  if (!failure_.empty()) throw BackendUnavailable(failure_);
  return context_.info_;
}

void GlWorker::run(const std::function<void(GlContext&, JobState&)>& job, Interrupter* interrupter) {
  std::lock_guard<std::mutex> serial(run_mutex_);
  info();                             // waits for the context; throws BackendUnavailable
  check_interrupt(interrupter, 0.0);  // a request cancelled before it starts never reaches the GPU
  JobState state;
  std::exception_ptr error;
  bool done = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_ = [&] {
      try {
        job(context_, state);
      } catch (...) {
        error = std::current_exception();
      }
      std::lock_guard<std::mutex> l(mutex_);
      done = true;
      cv_.notify_all();
    };
  }
  cv_.notify_all();
  bool cancelled = false;
  std::unique_lock<std::mutex> lock(mutex_);
  while (!done) {
    cv_.wait_for(lock, std::chrono::milliseconds(20), [&] { return done; });
    if (done) break;
    if (interrupter && !cancelled) {
      lock.unlock();
      // The interrupter may call back into Python; never hold our lock while it runs.
      bool stop = false;
      try {
        stop = interrupter->poll(state.progress.load(std::memory_order_relaxed));
      } catch (...) {
        stop = true;
      }
      if (stop) {
        cancelled = true;
        state.cancel.store(true, std::memory_order_relaxed);
      }
      lock.lock();
    }
  }
  lock.unlock();
  if (error) std::rethrow_exception(error);
  if (cancelled) throw Cancelled();
}

}  // namespace lucent::gpu::detail

namespace lucent::gpu {

ReadbackCounts readback_counts() {
  const detail::ReadbackCounters& c = detail::readback_counters();
  ReadbackCounts r;
  r.downloads = c.downloads.load(std::memory_order_relaxed);
  r.flag_downloads = c.flag_downloads.load(std::memory_order_relaxed);
  r.counter_downloads = c.counter_downloads.load(std::memory_order_relaxed);
  return r;
}

}  // namespace lucent::gpu
