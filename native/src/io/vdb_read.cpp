// OpenVDB input behind io::read_vdb_grid / io::list_vdb_grids (issue 5, source 1): Blender 3.4 has
// no Python voxel access and no pyopenvdb, so a Volume object's grid is read here from its file.
//
// A .vdb is untrusted input (an artist downloads it). OpenVDB 10's reader is not safe against a
// hostile file: one changed compressed-size field makes unzipFromStream write 3,206 bytes into a
// 2,048-byte buffer, and a truncated or bit-flipped file can make it allocate gigabytes or loop for
// a minute (issue 17). So OpenVDB runs only in a short-lived child process (fork), with an address
// space limit and a deadline, and streams its result back through a pipe. The parent never parses
// what OpenVDB parsed: it reads a small framed answer, checks its sizes against max_bytes before it
// allocates, and can kill the child at any time (cancel, deadline). A crash in the child is an
// IoError in the parent. Checking the stream's structure before OpenVDB decompresses it was the
// other option; it means re-implementing the format's parser and trusting that the copy covers every
// path OpenVDB has, which isolation does not need.
#include <fcntl.h>
#include <openvdb/openvdb.h>
#include <poll.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <mutex>

#include "lucent/errors.h"
#include "lucent/io.h"

#if defined(__SANITIZE_ADDRESS__)
#define LUCENT_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LUCENT_ASAN 1
#endif
#endif

namespace lucent::io {
namespace {

void init_once() {
  static std::once_flag init;
  std::call_once(init, [] { openvdb::initialize(); });
}

int channels_of(const openvdb::GridBase& g) {
  if (g.isType<openvdb::FloatGrid>() || g.isType<openvdb::DoubleGrid>()) return 1;
  if (g.isType<openvdb::Vec3SGrid>() || g.isType<openvdb::Vec3DGrid>()) return 3;
  return 0;
}

// ---------------------------------------------------------------------------------------------
// The child's answer: a status, a message, then the payload. Everything is length-prefixed.
enum Status : std::int32_t { kOk = 0, kInvalid = 1, kBudget = 2, kIo = 3, kNoMemory = 4 };
constexpr std::uint32_t kMagic = 0x4c564442;  // "LVDB"

bool write_all(int fd, const void* p, std::size_t n) {
  auto* c = static_cast<const char*>(p);
  while (n > 0) {
    ssize_t w = ::write(fd, c, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    c += w;
    n -= std::size_t(w);
  }
  return true;
}

// Small fields are gathered and written in one go (a write per field cost a context switch each).
struct Out {
  int fd;
  bool ok = true;
  bool committed = false;  // an ok header went out: an error now can only end the child
  std::string buf;
  template <class T>
  void put(const T& v) {
    buf.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void put_string(const std::string& s) {
    put<std::uint64_t>(s.size());
    buf += s;
  }
  void flush() {
    ok = ok && write_all(fd, buf.data(), buf.size());
    buf.clear();
  }
};

// Streams the dense values of box in grid.h order, 64k voxels at a time (the child never holds the
// dense copy: its memory is the tree's alone).
template <class GridT>
void stream_dense(const GridT& grid, const openvdb::CoordBBox& box, const glm::ivec3& dims, int channels, Out& out) {
  out.flush();
  out.committed = true;
  auto acc = grid.getConstAccessor();
  const openvdb::Coord lo = box.min();
  std::vector<float> buf;
  buf.reserve(65536 * 3);
  for (int i = 0; i < dims.x && out.ok; ++i)
    for (int j = 0; j < dims.y && out.ok; ++j)
      for (int k = 0; k < dims.z; ++k) {
        auto x = acc.getValue(lo + openvdb::Coord(i, j, k));
        if constexpr (std::is_arithmetic_v<decltype(x)>) {
          buf.push_back(static_cast<float>(x));
        } else {
          for (int c = 0; c < 3; ++c) buf.push_back(static_cast<float>(x[c]));
        }
        if (buf.size() >= 65536 * std::size_t(channels)) {
          out.ok = out.ok && write_all(out.fd, buf.data(), buf.size() * sizeof(float));
          buf.clear();
        }
      }
  if (!buf.empty()) out.ok = out.ok && write_all(out.fd, buf.data(), buf.size() * sizeof(float));
}

void child_list(const std::string& path, Out& out) {
  openvdb::io::File file(path);
  file.open(false);
  auto grids = file.readAllGridMetadata();
  file.close();
  out.put<std::int32_t>(kOk);
  out.put_string("");
  out.put<std::uint64_t>(grids->size());
  for (auto& g : *grids) {
    out.put_string(g->getName());
    out.put_string(g->valueType());
    out.put<std::int32_t>(channels_of(*g));
  }
}

void child_read(const std::string& path, const std::string& name, std::size_t max_bytes, Out& out) {
  openvdb::GridBase::Ptr grid;
  openvdb::io::File file(path);
  file.open(false);
  if (name.empty()) {
    auto metas = file.readAllGridMetadata();
    for (auto& g : *metas)
      if (channels_of(*g) > 0) {
        grid = file.readGrid(g->getName());
        break;
      }
    if (!grid) throw InvalidArgument(path + " holds no float or vector grid");
  } else {
    if (!file.hasGrid(name)) {
      std::string names;
      auto metas = file.readAllGridMetadata();
      for (auto& g : *metas) names += (names.empty() ? "" : ", ") + g->getName();
      throw InvalidArgument(path + " has no grid named '" + name + "' (it has: " + names + ")");
    }
    grid = file.readGrid(name);
  }
  file.close();
  const std::string gname = grid->getName();
  const int channels = channels_of(*grid);
  if (channels == 0)
    throw InvalidArgument("grid '" + gname + "' has value type " + grid->valueType() +
                          "; a density grid must be float, double or vec3");
  if (!grid->transform().isLinear())
    throw InvalidArgument("grid '" + gname + "' has a non-linear (frustum) transform, which is not supported");
  openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
  if (box.empty()) throw InvalidArgument("grid '" + gname + "' has no active voxels");
  // Coord::dim() is max - min + 1 in int32: a box spanning +-2^30 wraps it negative, and the
  // negative byte count passed the limit (issue 17). Measured in double instead.
  double dim[3];
  for (int a = 0; a < 3; ++a) dim[a] = double(box.max()[a]) - double(box.min()[a]) + 1.0;
  const double bytes = dim[0] * dim[1] * dim[2] * channels * sizeof(float);
  if (bytes > double(max_bytes))
    throw BudgetExceeded("grid '" + gname + "' needs " + std::to_string(bytes / 1048576.0) + " MiB dense (" +
                         std::to_string(dim[0]) + " x " + std::to_string(dim[1]) + " x " + std::to_string(dim[2]) +
                         " voxels), over the limit of " + std::to_string(max_bytes / 1048576.0) + " MiB");
  // Through int64, which holds any Coord span: the compiler may convert before the check above has
  // refused a huge box, and a double -> int32 conversion out of range raises FE_INVALID.
  const glm::ivec3 dims{static_cast<int>(static_cast<std::int64_t>(dim[0])),
                        static_cast<int>(static_cast<std::int64_t>(dim[1])),
                        static_cast<int>(static_cast<std::int64_t>(dim[2]))};
  // OpenVDB maps row vectors, world = [i j k 1] * M, so glm's column-major m[c][r] = M(c, r); then
  // shift so that dense index (0,0,0) is VDB index box.min().
  openvdb::math::Mat4d M = grid->transform().baseMap()->getAffineMap()->getMat4();
  glm::dmat4 m(1.0);
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) m[c][r] = M(c, r);
  glm::dmat4 shift(1.0);
  shift[3] = glm::dvec4(box.min().x(), box.min().y(), box.min().z(), 1.0);
  const glm::dmat4 index_to_local = m * shift;
  float background = 0.f;
  if (grid->isType<openvdb::FloatGrid>())
    background = static_cast<const openvdb::FloatGrid&>(*grid).background();
  else if (grid->isType<openvdb::DoubleGrid>())
    background = static_cast<float>(static_cast<const openvdb::DoubleGrid&>(*grid).background());
  else if (grid->isType<openvdb::Vec3SGrid>())
    background = static_cast<const openvdb::Vec3SGrid&>(*grid).background()[0];
  else
    background = static_cast<float>(static_cast<const openvdb::Vec3DGrid&>(*grid).background()[0]);
  out.put<std::int32_t>(kOk);
  out.put_string("");
  out.put_string(gname);
  out.put<std::int32_t>(channels);
  for (int a = 0; a < 3; ++a) out.put<std::int32_t>(dims[a]);
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) out.put<double>(index_to_local[c][r]);
  out.put<float>(background);
  if (grid->isType<openvdb::FloatGrid>())
    stream_dense(static_cast<const openvdb::FloatGrid&>(*grid), box, dims, channels, out);
  else if (grid->isType<openvdb::DoubleGrid>())
    stream_dense(static_cast<const openvdb::DoubleGrid&>(*grid), box, dims, channels, out);
  else if (grid->isType<openvdb::Vec3SGrid>())
    stream_dense(static_cast<const openvdb::Vec3SGrid&>(*grid), box, dims, channels, out);
  else
    stream_dense(static_cast<const openvdb::Vec3DGrid&>(*grid), box, dims, channels, out);
}

// Virtual memory this process has mapped now (the child inherits the parent's, Blender's included).
std::size_t mapped_bytes() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0;
  unsigned long long pages = 0;
  int n = std::fscanf(f, "%llu", &pages);
  std::fclose(f);
  return n == 1 ? std::size_t(pages) * std::size_t(sysconf(_SC_PAGESIZE)) : 0;
}

// The child: limits first, then OpenVDB; never returns.
[[noreturn]] void child_main(int fd, int err_fd, bool list, const std::string& path, const std::string& name,
                             std::size_t max_bytes, double seconds) {
  prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlive the parent
  signal(SIGINT, SIG_IGN);           // Ctrl-C is the parent's to handle (it kills us)
  // The host's crash handlers (Blender writes a crash report, Python's faulthandler a traceback)
  // must not run for a crash in here: the parent reports it as a damaged file.
  for (int sig : {SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL}) signal(sig, SIG_DFL);
  if (err_fd >= 0) dup2(err_fd, 2);  // OpenVDB's and a crash's words go to the parent's message
  rlimit cpu{rlim_t(std::ceil(seconds)) + 1, rlim_t(std::ceil(seconds)) + 2};
  setrlimit(RLIMIT_CPU, &cpu);
#ifndef LUCENT_ASAN
  // ASan reserves terabytes of shadow address space, so under it only the deadline bounds the child.
  const double allowance = 512.0 * 1048576.0 + 2.0 * double(max_bytes);
  rlim_t as = rlim_t(std::min(double(mapped_bytes()) + allowance, 1.8e19));
  rlimit mem{as, as};
  setrlimit(RLIMIT_AS, &mem);
#endif
  Out out{fd};
  auto fail = [&](Status s, const std::string& msg) {
    if (out.committed) _exit(4);  // the parent sees the answer end early: IoError
    out.put<std::int32_t>(s);
    out.put_string(msg);
  };
  out.put<std::uint32_t>(kMagic);
  out.flush();  // at once: the parent then knows the child is alive
  try {
    init_once();
    if (list)
      child_list(path, out);
    else
      child_read(path, name, max_bytes, out);
  } catch (const InvalidArgument& e) {
    fail(kInvalid, e.what());
  } catch (const BudgetExceeded& e) {
    fail(kBudget, e.what());
  } catch (const std::bad_alloc&) {
    fail(kNoMemory, "");
  } catch (const std::exception& e) {
    fail(kIo, e.what());
  } catch (...) {
    fail(kIo, "unknown error");
  }
  out.flush();
  _exit(out.ok ? 0 : 3);
}

// ---------------------------------------------------------------------------------------------
// The parent's side: reads the framed answer with a deadline, polling the interrupter.
class ChildReader {
 public:
  ChildReader(pid_t pid, int fd, int err_fd, const std::string& path, double seconds, Interrupter* interrupter)
      : pid_(pid), fd_(fd), err_fd_(err_fd), path_(path), interrupter_(interrupter) {
    deadline_ = std::chrono::steady_clock::now() +
                std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(seconds));
    seconds_ = seconds;
  }
  ~ChildReader() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      int st;
      while (waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
      }
    }
    ::close(fd_);
    if (err_fd_ >= 0) ::close(err_fd_);
  }

  void read_exact(void* p, std::size_t n) {
    auto* c = static_cast<char*>(p);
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
      if (got <= 0) fail_child();
      c += got;
      n -= std::size_t(got);
    }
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

// Forks the reader. The pipe's read end goes to the parent's ChildReader.
std::unique_ptr<ChildReader> start(bool list, const std::string& path, const std::string& name, std::size_t max_bytes,
                                   double seconds, Interrupter* interrupter) {
  init_once();  // in the parent, so every child inherits the registry instead of building it
  if (!(seconds > 0)) seconds = vdb_read_deadline(path, max_bytes);
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw IoError("could not read " + path + ": no pipe (" + std::strerror(errno) + ")");
  int err_fd = memfd_create("lucent-vdb-reader", MFD_CLOEXEC);
  pid_t pid = fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    if (err_fd >= 0) ::close(err_fd);
    throw IoError("could not read " + path + ": fork failed (" + std::strerror(errno) + ")");
  }
  if (pid == 0) {
    ::close(fds[0]);
    child_main(fds[1], err_fd, list, path, name, max_bytes, seconds);
  }
  ::close(fds[1]);
  auto r = std::make_unique<ChildReader>(pid, fds[0], err_fd, path, seconds, interrupter);
  if (r->get<std::uint32_t>() != kMagic) r->fail("the reader's answer is garbled");
  auto status = r->get<std::int32_t>();
  std::string msg = r->get_string();
  switch (status) {
    case kOk: return r;
    case kInvalid: throw InvalidArgument(msg);
    case kBudget: throw BudgetExceeded(msg);
    case kNoMemory:
      throw BudgetExceeded("could not read " + path + ": reading it needed more than " +
                           std::to_string((512.0 * 1048576.0 + 2.0 * double(max_bytes)) / 1048576.0) +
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
