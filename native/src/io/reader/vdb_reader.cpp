// lucent_vdb_reader: OpenVDB in a process of its own (issue 17; the parent is io/vdb_read.cpp).
//
// A .vdb is untrusted input (an artist downloads it). OpenVDB 10's reader is not safe against a
// hostile file: one changed compressed-size field makes unzipFromStream write 3,206 bytes into a
// 2,048-byte buffer, and a truncated or bit-flipped file can make it allocate gigabytes or loop for a
// minute. So it runs here, under an address-space limit and a CPU limit, and streams a small framed
// answer (vdb_reader_protocol.h) back to the parent, which keeps the deadline and can kill it.
//
// This is an executable, started with posix_spawn, rather than a fork of the caller: a forked child
// of a threaded process may only call async-signal-safe functions, and OpenVDB allocates. A lock
// that one of the caller's threads held at fork time stays locked in the child forever: under ASan
// the sanitizer allocator's mutex deadlocked the child in Grid::factory's operator new (seen in
// gdb; 5 of 9 sanitized runs under load), and Blender's own threads and allocator are the same risk.
//
// It takes no arguments: the request comes on fd 0, the answer goes to fd 3 (vdb_reader_protocol.h).
#include <openvdb/openvdb.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <type_traits>
#include <vector>

#include "../vdb_reader_protocol.h"
#include "lucent/errors.h"

namespace lucent::io::vdb_reader {
namespace {

int channels_of(const openvdb::GridBase& g) {
  if (g.isType<openvdb::FloatGrid>() || g.isType<openvdb::DoubleGrid>()) return 1;
  if (g.isType<openvdb::Vec3SGrid>() || g.isType<openvdb::Vec3DGrid>()) return 3;
  return 0;
}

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
  bool committed = false;  // an ok header went out: an error now can only end the reader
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

// Streams the dense values of box in grid.h order, 64k voxels at a time (the reader never holds the
// dense copy: its memory is the tree's alone).
template <class GridT>
void stream_dense(const GridT& grid, const openvdb::CoordBBox& box, const int dims[3], int channels, Out& out) {
  out.flush();
  out.committed = true;
  auto acc = grid.getConstAccessor();
  const openvdb::Coord lo = box.min();
  std::vector<float> buf;
  buf.reserve(65536 * 3);
  for (int i = 0; i < dims[0] && out.ok; ++i)
    for (int j = 0; j < dims[1] && out.ok; ++j)
      for (int k = 0; k < dims[2]; ++k) {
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

void list(const std::string& path, Out& out) {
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

template <class GridT>
float background_of(const openvdb::GridBase& g) {
  const auto& b = static_cast<const GridT&>(g).background();
  if constexpr (std::is_arithmetic_v<std::decay_t<decltype(b)>>)
    return static_cast<float>(b);
  else
    return static_cast<float>(b[0]);
}

void read(const std::string& path, const std::string& name, double max_bytes, Out& out) {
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
  if (bytes > max_bytes)
    throw BudgetExceeded("grid '" + gname + "' needs " + std::to_string(bytes / 1048576.0) + " MiB dense (" +
                         std::to_string(dim[0]) + " x " + std::to_string(dim[1]) + " x " + std::to_string(dim[2]) +
                         " voxels), over the limit of " + std::to_string(max_bytes / 1048576.0) + " MiB");
  // Through int64, which holds any Coord span: the compiler may convert before the check above has
  // refused a huge box, and a double -> int32 conversion out of range raises FE_INVALID.
  const int dims[3] = {static_cast<int>(static_cast<std::int64_t>(dim[0])),
                       static_cast<int>(static_cast<std::int64_t>(dim[1])),
                       static_cast<int>(static_cast<std::int64_t>(dim[2]))};
  // OpenVDB maps row vectors, world = [i j k 1] * M, so column-major m[c][r] = M(c, r); then shift so
  // that dense index (0,0,0) is VDB index box.min(): index_to_local = M^T * T(box.min()).
  const openvdb::math::Mat4d M = grid->transform().baseMap()->getAffineMap()->getMat4();
  const double lo[3] = {double(box.min().x()), double(box.min().y()), double(box.min().z())};
  double index_to_local[4][4];
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) index_to_local[c][r] = M(c, r);
  for (int r = 0; r < 4; ++r) index_to_local[3][r] += lo[0] * M(0, r) + lo[1] * M(1, r) + lo[2] * M(2, r);
  float background;
  if (grid->isType<openvdb::FloatGrid>())
    background = background_of<openvdb::FloatGrid>(*grid);
  else if (grid->isType<openvdb::DoubleGrid>())
    background = background_of<openvdb::DoubleGrid>(*grid);
  else if (grid->isType<openvdb::Vec3SGrid>())
    background = background_of<openvdb::Vec3SGrid>(*grid);
  else
    background = background_of<openvdb::Vec3DGrid>(*grid);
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

// Virtual memory this process has mapped now: its libraries, once loaded.
[[maybe_unused]] double mapped_bytes() {  // unused under ASan (no RLIMIT_AS there)
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0;
  unsigned long long pages = 0;
  int n = std::fscanf(f, "%llu", &pages);
  std::fclose(f);
  return n == 1 ? double(pages) * double(sysconf(_SC_PAGESIZE)) : 0.0;
}

bool read_all(int fd, void* p, std::size_t n) {
  auto* c = static_cast<char*>(p);
  while (n > 0) {
    ssize_t r = ::read(fd, c, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    c += r;
    n -= std::size_t(r);
  }
  return true;
}

struct Request {
  bool listing = false;
  std::string path, name;
  double max_bytes = 0, seconds = 0;
};

// The one request (vdb_reader_protocol.h) from fd 0; false at end of file or on a malformed one.
bool read_request(Request& q) {
  std::uint32_t magic = 0;
  std::uint8_t mode = 0;
  if (!read_all(0, &magic, sizeof magic) || magic != kMagic || !read_all(0, &mode, 1) || mode > 1) return false;
  q.listing = mode == 0;
  for (std::string* s : {&q.path, &q.name}) {
    std::uint64_t n = 0;
    if (!read_all(0, &n, sizeof n) || n > kMaxRequestString) return false;
    s->resize(n);
    if (!read_all(0, s->data(), n)) return false;
  }
  return read_all(0, &q.max_bytes, sizeof q.max_bytes) && read_all(0, &q.seconds, sizeof q.seconds) &&
         std::isfinite(q.max_bytes) && q.max_bytes >= 0 && std::isfinite(q.seconds) && q.seconds > 0;
}

int run() {
  signal(SIGINT, SIG_IGN);  // Ctrl-C is the parent's to handle (it kills us)
  // A spare waits here for minutes, so it takes no parent-death signal (Linux sends that when the
  // thread that started it ends, and that may be a worker thread long gone). It ends instead at end
  // of file on fd 0, when the parent exits; at work, on SIGPIPE if the parent stops listening, on
  // RLIMIT_CPU if it loops, and the parent's SIGKILL at the deadline.
  try {
    openvdb::initialize();  // before the request: the registry is part of what a spare has ready
  } catch (...) {
  }
  Request q;
  if (!read_request(q)) return 0;
  const rlim_t cpu_s = rlim_t(std::min(std::ceil(q.seconds), 1e6));
  rlimit cpu{cpu_s + 1, cpu_s + 2};
  setrlimit(RLIMIT_CPU, &cpu);
#ifndef LUCENT_ASAN
  // ASan reserves terabytes of shadow address space, so under it only the deadline bounds the reader.
  rlim_t as = rlim_t(std::min(mapped_bytes() + memory_allowance(q.max_bytes), 1.8e19));
  rlimit mem{as, as};
  setrlimit(RLIMIT_AS, &mem);
#endif
  Out out{kAnswerFd, true, false, {}};
  auto fail = [&](Status s, const std::string& msg) {
    if (out.committed) _exit(4);  // the parent sees the answer end early: IoError
    out.put<std::int32_t>(s);
    out.put_string(msg);
  };
  out.put<std::uint32_t>(kMagic);
  out.flush();  // at once: the parent then knows the reader is alive
  try {
    openvdb::initialize();  // again: a no-op, unless the first call threw (the error is then reported)
    if (q.listing)
      list(q.path, out);
    else
      read(q.path, q.name, q.max_bytes, out);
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
  // _exit: OpenVDB's and TBB's static destructors have nothing to give back, and a damaged grid's
  // teardown is one more place to crash.
  _exit(out.ok ? 0 : 3);
}

}  // namespace
}  // namespace lucent::io::vdb_reader

int main() { return lucent::io::vdb_reader::run(); }
