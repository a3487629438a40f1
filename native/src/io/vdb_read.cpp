// OpenVDB input behind io::read_vdb_grid / io::list_vdb_grids (issue 5, source 1): Blender 3.4 has
// no Python voxel access and no pyopenvdb, so a Volume object's grid is read from its file.
//
// A .vdb is untrusted input, and OpenVDB's reader is not safe against a hostile one (issue 17), so
// OpenVDB never runs in this process: the executable lucent_vdb_reader (reader/vdb_reader.cpp) reads
// the file in a process of its own, under an address-space and a CPU limit, and streams a small
// framed answer (vdb_reader_protocol.h) back through a pipe. This side never parses what OpenVDB
// parsed: it checks the answer's sizes against max_bytes before it allocates, and kills the reader
// at the deadline or on cancel. A crash of the reader is an IoError here.
//
// The reader is started with posix_spawn (a vfork-style clone and exec, nothing run in between), not
// by fork: a forked copy of a threaded caller inherits every lock another thread held, and under ASan
// the copy deadlocked in the allocator's (vdb_reader.cpp says more).
#include <dlfcn.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "lucent/errors.h"
#include "lucent/io.h"
#include "vdb_reader_protocol.h"

extern char** environ;

namespace lucent::io {
namespace {

using namespace vdb_reader;

// Kills and reaps child pid, only while it is still this process's unreaped child: a host that
// reaps children itself (SIGCHLD ignored, or a waitpid(-1) elsewhere) may have freed the pid for
// another process, which must not get the SIGKILL.
void stop(pid_t pid) {
  if (pid <= 0) return;
  int st;
  pid_t w;
  while ((w = waitpid(pid, &st, WNOHANG)) < 0 && errno == EINTR) {
  }
  if (w != 0) return;  // reaped just now, or not ours any more
  kill(pid, SIGKILL);
  while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
}

// ---------------------------------------------------------------------------------------------
// The parent's side: reads the framed answer with a deadline, polling the interrupter.
class ReaderProcess {
 public:
  ReaderProcess(pid_t pid, int fd, int err_fd, const std::string& path, double seconds, Interrupter* interrupter)
      : pid_(pid), fd_(fd), err_fd_(err_fd), path_(path), interrupter_(interrupter) {
    deadline_ = std::chrono::steady_clock::now() +
                std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(seconds));
    seconds_ = seconds;
  }
  ~ReaderProcess() {
    stop(pid_);
    ::close(fd_);
    if (err_fd_ >= 0) ::close(err_fd_);
  }

  // Reads n bytes; at the pipe's end, false if nothing had come yet and may_end, else IoError.
  bool read_exact(void* p, std::size_t n, bool may_end = false) {
    auto* c = static_cast<char*>(p);
    const std::size_t wanted = n;
    while (n > 0) {
      pollfd pf{fd_, POLLIN, 0};
      int r = ::poll(&pf, 1, 50);
      if (r < 0 && errno != EINTR) fail("poll failed");
      if (interrupter_ && interrupter_->poll(0.5)) throw Cancelled();  // the destructor kills the child
      if (std::chrono::steady_clock::now() > deadline_)
        throw IoError("could not read " + path_ + ": reading took longer than " + std::to_string(int(seconds_)) +
                      " s (a damaged file can make OpenVDB loop); the reader was stopped");
      if (r <= 0) continue;
      ssize_t got = ::read(fd_, c, n);
      if (got < 0 && errno == EINTR) continue;
      if (got == 0 && may_end && n == wanted) return false;
      if (got <= 0) fail_child();
      c += got;
      n -= std::size_t(got);
    }
    return true;
  }
  // The reader's first word: false when it ended before it took the request (a spare that was
  // killed, or died, while it waited).
  bool started() {
    std::uint32_t magic = 0;
    if (!read_exact(&magic, sizeof magic, true)) return false;
    if (magic != kMagic) fail("the reader's answer is garbled");
    return true;
  }
  template <class T>
  T get() {
    T v;
    read_exact(&v, sizeof v);
    return v;
  }
  std::string get_string(std::size_t limit = 1 << 20) {
    auto n = get<std::uint64_t>();
    if (n > limit) fail("a string of " + std::to_string(n) + " bytes in the reader's answer");
    std::string s(n, '\0');
    read_exact(s.data(), n);
    return s;
  }
  // Reaps the child and checks that it ended well.
  void finish() {
    int st = 0;
    while (waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) fail_child(st);
  }

  [[noreturn]] void fail(const std::string& why) { throw IoError("could not read " + path_ + ": " + why); }

  // The child died or hung up early: say how, with the last line it wrote to stderr.
  [[noreturn]] void fail_child(int status = -1) {
    if (pid_ > 0) {
      while (waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
      }
      pid_ = -1;
    }
    std::string how = status == -1          ? "ended early"
                      : WIFSIGNALED(status) ? "was killed by signal " + std::to_string(WTERMSIG(status))
                      : WIFEXITED(status)   ? "exited with status " + std::to_string(WEXITSTATUS(status))
                                            : "ended early";
    if (WIFSIGNALED(status) && WTERMSIG(status) == SIGXCPU) how = "ran out of its CPU time";
    std::string last = last_stderr_line();
    fail("the file is damaged: the isolated reader " + how + (last.empty() ? "" : " (" + last + ")"));
  }

 private:
  std::string last_stderr_line() {
    if (err_fd_ < 0) return "";
    struct stat sb;
    if (fstat(err_fd_, &sb) != 0 || sb.st_size <= 0) return "";
    // The SUMMARY line of a sanitizer report, else the last line.
    std::size_t n = std::min<std::size_t>(std::size_t(sb.st_size), 65536);
    std::string text(n, '\0');
    ssize_t got = pread(err_fd_, text.data(), n, sb.st_size - off_t(n));
    if (got <= 0) return "";
    text.resize(std::size_t(got));
    std::size_t s = text.find("SUMMARY: ");
    std::string line;
    if (s != std::string::npos) {
      line = text.substr(s, text.find('\n', s) - s);
    } else {
      while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
      line = text.substr(text.rfind('\n') == std::string::npos ? 0 : text.rfind('\n') + 1);
    }
    if (line.size() > 200) line = line.substr(0, 200) + "...";
    return line;
  }

  pid_t pid_;
  int fd_, err_fd_;
  std::string path_;
  Interrupter* interrupter_;
  std::chrono::steady_clock::time_point deadline_;
  double seconds_;
};

}  // namespace

double vdb_read_deadline(const std::string& path, std::size_t max_bytes) {
  struct stat sb;
  double size = ::stat(path.c_str(), &sb) == 0 ? double(sb.st_size) : 0.0;
  // 4 s, plus 1 s per 20 MB of file and per 250 MB of dense output up to 1 GB (a 1 GiB read:
  // about 8 s). The dense term is capped: max_bytes=1e30 (no limit of the caller's) once gave a
  // damaged file 320 s to loop in.
  double work = size / 20e6;
#ifdef LUCENT_ASAN
  work *= 3.0;  // instrumented parsing of a real file is slower; only this term is real work
#endif
  // The 4 s and the dense term are not scaled under ASan: a damaged file spends whatever deadline it
  // is given, and at 3x the sanitized campaign's reads of small damaged files took up to 24.7 s (the
  // issue asks for no call over 10 s). A small file now ends within 8 s in every build.
  return 4.0 + work + std::min(double(max_bytes), 1e9) / 250e6;
}

namespace {

// A descriptor closed when the scope ends (the reader's start throws at many points).
struct Fd {
  int fd = -1;
  Fd() = default;
  explicit Fd(int f) : fd(f) {}
  Fd(Fd&& o) noexcept : fd(o.release()) {}
  Fd& operator=(Fd&& o) noexcept {
    if (this != &o) {
      if (fd >= 0) ::close(fd);
      fd = o.release();
    }
    return *this;
  }
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
  int release() {
    int f = fd;
    fd = -1;
    return f;
  }
};

std::string directory_of(const std::string& file) {
  auto slash = file.rfind('/');
  return slash == std::string::npos ? "." : file.substr(0, slash);
}

// The folder of the binary this code was linked into: the module lucent_native*.so in an add-on,
// the test executable in a build tree. The reader is built and shipped beside it (Makefile's addon,
// tools/package.py).
std::string find_own_directory() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&vdb_read_deadline), &info) != 0 && info.dli_fname && *info.dli_fname) {
    char resolved[PATH_MAX];
    if (::realpath(info.dli_fname, resolved)) return directory_of(resolved);
  }
  char exe[PATH_MAX];
  ssize_t n = ::readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (n <= 0) return ".";
  exe[n] = '\0';
  return directory_of(exe);
}

// Once per process: the binary does not move while it is loaded.
const std::string& own_directory() {
  static const std::string dir = find_own_directory();
  return dir;
}

// The reader's path: $LUCENT_VDB_READER, else lucent_vdb_reader beside this binary. Made executable
// when it is not: Blender installs an add-on's zip with Python's zipfile, which drops file modes.
std::string reader_executable(const std::string& path) {
  const char* env = std::getenv("LUCENT_VDB_READER");
  const std::string exe = env && *env ? std::string(env) : own_directory() + "/" + kExecutable;
  const std::string why = "could not read " + path + ": the VDB reader " + exe;
  struct stat sb;
  if (::stat(exe.c_str(), &sb) != 0 || !S_ISREG(sb.st_mode))
    throw IoError(why +
                  " is missing (it is built and installed beside the module; LUCENT_VDB_READER names "
                  "another)");
  if (::access(exe.c_str(), X_OK) != 0 && ::chmod(exe.c_str(), sb.st_mode | S_IXUSR | S_IXGRP | S_IXOTH) != 0)
    throw IoError(why + " is not executable, and making it so failed (" + std::strerror(errno) + ")");
  return exe;
}

// A copy of fd at 10 or above, close-on-exec: the spawn's dup2 onto 1, 2 and 3 then cannot overwrite
// one source with another (a host that closed its stdout hands out low numbers).
int lift(int fd) {
  int high = fcntl(fd, F_DUPFD_CLOEXEC, 10);
  ::close(fd);
  return high;
}

// A started reader, loaded or loading, that has not been sent its request yet.
struct Idle {
  pid_t pid = -1;
  pid_t owner = -1;  // the process that started it: a fork of the host must not use or kill it
  std::string exe;
  Fd request, answer, log;
};

Idle spawn_reader(const std::string& exe, const std::string& path) {
  int sv[2], fds[2];
  if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0)
    throw IoError("could not read " + path + ": no socket (" + std::strerror(errno) + ")");
  Fd request(lift(sv[0])), request_r(lift(sv[1]));
  if (pipe2(fds, O_CLOEXEC) != 0) throw IoError("could not read " + path + ": no pipe (" + std::strerror(errno) + ")");
  Fd answer(lift(fds[0])), answer_w(lift(fds[1]));
  Fd log(memfd_create("lucent-vdb-reader", MFD_CLOEXEC));
  if (log.fd >= 0) log.fd = lift(log.fd);
  if (request.fd < 0 || request_r.fd < 0 || answer.fd < 0 || answer_w.fd < 0)
    throw IoError("could not read " + path + ": no descriptors left");

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, request_r.fd, 0);
  posix_spawn_file_actions_adddup2(&actions, answer_w.fd, kAnswerFd);
  if (log.fd >= 0) {
    posix_spawn_file_actions_adddup2(&actions, log.fd, 1);  // OpenVDB's and a crash's words: the message
    posix_spawn_file_actions_adddup2(&actions, log.fd, 2);
  } else {
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
  }
  posix_spawn_file_actions_addclosefrom_np(&actions, kAnswerFd + 1);  // none of the host's files
  // Default dispositions and no blocked signals: the host's (Blender's crash handler, a Python
  // thread's mask) are not the reader's, and a blocked SIGXCPU or SIGPIPE would let it run on.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t all, none;
  sigfillset(&all);
  sigemptyset(&none);
  posix_spawnattr_setsigdefault(&attr, &all);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETSIGMASK);
  char* argv[] = {const_cast<char*>(exe.c_str()), nullptr};
  Idle r;
  const int err = posix_spawn(&r.pid, exe.c_str(), &actions, &attr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (err != 0)
    throw IoError("could not read " + path + ": starting the VDB reader " + exe + " failed (" + std::strerror(err) +
                  ")");
  r.owner = ::getpid();
  r.exe = exe;
  r.request.fd = request.release();
  r.answer.fd = answer.release();
  r.log.fd = log.release();
  return r;  // request_r and answer_w close here: the reader holds them now
}

bool alive(pid_t pid) {
  int st;
  pid_t w;
  while ((w = waitpid(pid, &st, WNOHANG)) < 0 && errno == EINTR) {
  }
  return w == 0;
}

void discard(Idle& r) {
  if (r.owner == ::getpid()) stop(r.pid);
  r.pid = -1;
}

// The spare: one reader started ahead of the next read (vdb_reader_protocol.h), so that a read pays
// for OpenVDB's loading only the first time. Scenes that read no .vdb never start one.
struct Spare {
  std::mutex mutex;
  std::optional<Idle> idle;
  ~Spare() {
    if (idle) discard(*idle);
  }
};
Spare& spare() {
  static Spare s;
  return s;
}

// A reader for this read (the spare when it is alive), and a new spare started behind it.
Idle take_reader(const std::string& exe, const std::string& path) {
  Spare& s = spare();
  std::lock_guard<std::mutex> lock(s.mutex);
  std::optional<Idle> r;
  if (s.idle) {
    if (s.idle->owner == ::getpid() && s.idle->exe == exe && alive(s.idle->pid))
      r = std::move(s.idle);
    else
      discard(*s.idle);  // dead, another reader's, or a fork's copy (discard kills only its own)
    s.idle.reset();
  }
  if (!r) r = spawn_reader(exe, path);
  try {
    s.idle = spawn_reader(exe, path);
  } catch (const IoError&) {
    // The next read starts its own and reports what fails then.
  }
  return std::move(*r);
}

bool send_request(int fd, bool list, const std::string& path, const std::string& name, double max_bytes,
                  double seconds) {
  std::string q;
  auto put = [&](const void* p, std::size_t n) { q.append(static_cast<const char*>(p), n); };
  put(&kMagic, sizeof kMagic);
  const std::uint8_t mode = list ? 0 : 1;
  put(&mode, 1);
  for (const std::string* str : {&path, &name}) {
    const std::uint64_t n = str->size();
    put(&n, sizeof n);
    put(str->data(), n);
  }
  put(&max_bytes, sizeof max_bytes);
  put(&seconds, sizeof seconds);
  std::size_t off = 0;
  while (off < q.size()) {
    // MSG_NOSIGNAL: a reader that died must not raise SIGPIPE in the host (it would end Blender).
    ssize_t w = ::send(fd, q.data() + off, q.size() - off, MSG_NOSIGNAL);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    off += std::size_t(w);
  }
  return true;
}

// Starts a read: sends the request to a reader and reads the answer's header. The ReaderProcess
// then holds the answer's payload.
std::unique_ptr<ReaderProcess> start(bool list, const std::string& path, const std::string& name, std::size_t max_bytes,
                                     double seconds, Interrupter* interrupter) {
  // OpenVDB opens the path as a C string: a NUL would silently open a shorter one.
  if (path.find('\0') != std::string::npos) throw InvalidArgument("a .vdb path holds a NUL character");
  if (name.find('\0') != std::string::npos) throw InvalidArgument("a grid name holds a NUL character");
  if (path.size() > kMaxRequestString || name.size() > kMaxRequestString)
    throw InvalidArgument("a .vdb path or grid name of more than 1 MiB");
  if (!(seconds > 0)) seconds = vdb_read_deadline(path, max_bytes);
  const std::string exe = reader_executable(path);
  std::unique_ptr<ReaderProcess> r;
  for (int attempt = 0; !r; ++attempt) {
    // A spare can die while it waits (killed from outside, say); nothing of this read has reached
    // OpenVDB then, so a fresh reader is started once.
    Idle reader = attempt == 0 ? take_reader(exe, path) : spawn_reader(exe, path);
    const bool sent = send_request(reader.request.fd, list, path, name, double(max_bytes), seconds);
    r = std::make_unique<ReaderProcess>(reader.pid, reader.answer.release(), reader.log.release(), path, seconds,
                                        interrupter);
    reader.pid = -1;
    if (!(sent && r->started())) {
      if (attempt == 1) r->fail_child();
      r.reset();  // kills and reaps it
    }
  }
  auto status = r->get<std::int32_t>();
  std::string msg = r->get_string();
  switch (status) {
    case kOk: return r;
    case kInvalid: throw InvalidArgument(msg);
    case kBudget: throw BudgetExceeded(msg);
    case kNoMemory:
      throw BudgetExceeded("could not read " + path + ": reading it needed more than " +
                           std::to_string(memory_allowance(double(max_bytes)) / 1048576.0) +
                           " MiB (a damaged file, or a grid too large for max_bytes)");
    default: throw IoError("could not read " + path + ": " + msg);
  }
}

}  // namespace

std::vector<VdbGridInfo> list_vdb_grids(const std::string& path, Interrupter* interrupter, double timeout_s) {
  auto r = start(true, path, "", 0, timeout_s, interrupter);
  auto n = r->get<std::uint64_t>();
  if (n > 100000) r->fail("the reader reports " + std::to_string(n) + " grids");
  std::vector<VdbGridInfo> out;
  for (std::uint64_t i = 0; i < n; ++i) {
    VdbGridInfo g;
    g.name = r->get_string();
    g.value_type = r->get_string();
    g.channels = r->get<std::int32_t>();
    out.push_back(std::move(g));
  }
  r->finish();
  return out;
}

VdbDense read_vdb_grid(const std::string& path, const std::string& name, std::size_t max_bytes,
                       Interrupter* interrupter, double timeout_s) {
  auto r = start(false, path, name, max_bytes, timeout_s, interrupter);
  VdbDense out;
  out.name = r->get_string();
  out.channels = r->get<std::int32_t>();
  for (int a = 0; a < 3; ++a) out.dims[a] = r->get<std::int32_t>();
  for (int c = 0; c < 4; ++c)
    for (int rr = 0; rr < 4; ++rr) out.index_to_local[c][rr] = r->get<double>();
  out.background = r->get<float>();
  // The child checked max_bytes; the parent checks again before it allocates, trusting nothing.
  if ((out.channels != 1 && out.channels != 3) || out.dims.x < 1 || out.dims.y < 1 || out.dims.z < 1 ||
      double(out.dims.x) * out.dims.y * out.dims.z * out.channels * sizeof(float) > double(max_bytes))
    r->fail("the reader's answer has an impossible shape");
  out.data.resize(std::size_t(out.dims.x) * out.dims.y * out.dims.z * out.channels);
  r->read_exact(out.data.data(), out.data.size() * sizeof(float));
  r->finish();
  for (float x : out.data)
    if (!std::isfinite(x)) throw InvalidArgument("grid '" + out.name + "' holds NaN or infinite values");
  if (!std::isfinite(out.background)) throw InvalidArgument("grid '" + out.name + "' has a NaN or infinite background");
  for (int c = 0; c < 4; ++c)
    for (int rr = 0; rr < 4; ++rr)
      if (!std::isfinite(out.index_to_local[c][rr]))
        throw InvalidArgument("grid '" + out.name + "' has a transform that is not finite");
  return out;
}

}  // namespace lucent::io
