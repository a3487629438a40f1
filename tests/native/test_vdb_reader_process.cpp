// The isolated VDB reader as a process (native/src/io/vdb_read.cpp, reader/vdb_reader.cpp): started
// by posix_spawn, one kept ready as a spare, found beside the binary, and none of the host's state
// (descriptors, a dead spare, a missing or non-executable file) turning into a crash or a hang.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "lucent/errors.h"
#include "lucent/io.h"

namespace lucent {
namespace {

namespace fs = std::filesystem;

std::string temp_path(const std::string& name) {
  return (fs::temp_directory_path() / ("lucent_test_reader_" + std::to_string(::getpid()) + "_" + name)).string();
}

std::string small_vdb(const std::string& name) {
  GridSpec spec;
  spec.dims = {4, 3, 2};
  std::vector<float> d(24);
  for (int i = 0; i < 24; ++i) d[std::size_t(i)] = 0.5f + float(i);
  const std::string path = temp_path(name);
  io::write_vdb(path, spec, {{"density", 1, d.data()}});
  return path;
}

// This process's children that are readers (comm is cut to 15 characters by the kernel).
std::set<pid_t> reader_children() {
  std::set<pid_t> out;
  for (const auto& task : fs::directory_iterator("/proc/self/task")) {
    std::ifstream f(task.path() / "children");
    pid_t pid;
    while (f >> pid) {
      std::ifstream comm("/proc/" + std::to_string(pid) + "/comm");
      std::string name;
      if (comm >> name && name.rfind("lucent_vdb_rea", 0) == 0) out.insert(pid);
    }
  }
  return out;
}

std::string reader_beside_this_test() { return fs::read_symlink("/proc/self/exe").parent_path() / "lucent_vdb_reader"; }

// Sets an environment variable for one scope.
struct ScopedEnv {
  explicit ScopedEnv(const std::string& value) { setenv("LUCENT_VDB_READER", value.c_str(), 1); }
  ~ScopedEnv() { unsetenv("LUCENT_VDB_READER"); }
};

TEST(VdbReaderProcess, ASpareIsReadyAfterAReadAndServesTheNext) {
  const std::string path = small_vdb("spare.vdb");
  ASSERT_EQ(io::read_vdb_grid(path).dims, glm::ivec3(4, 3, 2));
  const std::set<pid_t> first = reader_children();
  ASSERT_EQ(first.size(), 1u) << "one spare, and the reader that answered reaped";
  ASSERT_EQ(io::read_vdb_grid(path).data[5], 5.5f);
  const std::set<pid_t> second = reader_children();
  ASSERT_EQ(second.size(), 1u);
  EXPECT_NE(*first.begin(), *second.begin()) << "the spare served the read and a new one took its place";
  fs::remove(path);
}

TEST(VdbReaderProcess, ASpareKilledFromOutsideIsReplaced) {
  const std::string path = small_vdb("killed.vdb");
  io::list_vdb_grids(path);
  for (pid_t pid : reader_children()) kill(pid, SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(io::read_vdb_grid(path).data[23], 23.5f);
  EXPECT_EQ(io::list_vdb_grids(path).size(), 1u);
  fs::remove(path);
}

// The host's descriptors (Blender's files, sockets) stay the host's: the reader has its request,
// its answer and its log, nothing else.
TEST(VdbReaderProcess, TheReaderHoldsNoneOfTheHostsDescriptors) {
  const std::string path = small_vdb("fds.vdb");
  const int host_fd = ::open(path.c_str(), O_RDONLY);  // no O_CLOEXEC: fork and exec would pass it on
  ASSERT_GE(host_fd, 0);
  for (pid_t pid : reader_children()) kill(pid, SIGKILL);
  io::list_vdb_grids(path);  // starts a spare after host_fd exists
  const std::set<pid_t> spares = reader_children();
  ASSERT_EQ(spares.size(), 1u);
  // While it loads, the spare opens its libraries for a moment: compare once it waits for a request.
  const std::string dir = "/proc/" + std::to_string(*spares.begin()) + "/fd";
  std::set<int> fds;
  for (int tries = 0; tries < 100; ++tries) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    fds.clear();
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      EXPECT_NE(fs::read_symlink(it->path(), ec), fs::path(path)) << "the host's file is open in the reader";
      fds.insert(std::stoi(it->path().filename().string()));
    }
    if (fds == std::set<int>{0, 1, 2, 3}) break;
  }
  EXPECT_EQ(fds, (std::set<int>{0, 1, 2, 3}));
  ::close(host_fd);
  fs::remove(path);
}

TEST(VdbReaderProcess, AMissingReaderIsAClearIoError) {
  const std::string path = small_vdb("missing.vdb");
  ScopedEnv env("/nonexistent/lucent_vdb_reader");
  try {
    io::read_vdb_grid(path);
    FAIL() << "expected IoError";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/lucent_vdb_reader is missing"), std::string::npos) << e.what();
  }
  fs::remove(path);
}

// Blender unpacks an add-on's zip with Python's zipfile, which drops the execute bit.
TEST(VdbReaderProcess, AReaderWithoutItsExecuteBitIsMadeExecutable) {
  const std::string path = small_vdb("mode.vdb");
  const std::string copy = temp_path("lucent_vdb_reader");
  fs::copy_file(reader_beside_this_test(), copy, fs::copy_options::overwrite_existing);
  ASSERT_EQ(::chmod(copy.c_str(), 0644), 0);
  {
    ScopedEnv env(copy);
    EXPECT_EQ(io::read_vdb_grid(path).data[1], 1.5f);
  }
  struct stat sb;
  ASSERT_EQ(::stat(copy.c_str(), &sb), 0);
  EXPECT_TRUE(sb.st_mode & S_IXUSR);
  for (pid_t pid : reader_children()) kill(pid, SIGKILL);  // the copy's spare
  fs::remove(copy);
  fs::remove(path);
}

TEST(VdbReaderProcess, ConcurrentReadsEachGetTheirAnswer) {
  const std::string path = small_vdb("threads.vdb");
  std::vector<std::thread> threads;
  std::vector<int> good(4, 0);
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int i = 0; i < 3; ++i) {
        io::VdbDense g = io::read_vdb_grid(path);
        good[std::size_t(t)] += g.dims == glm::ivec3(4, 3, 2) && g.data[std::size_t(7 + t)] == 7.5f + float(t);
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(good, (std::vector<int>{3, 3, 3, 3}));
  EXPECT_LE(reader_children().size(), 1u) << "every reader but the spare was reaped";
  fs::remove(path);
}

// A host that reaps its children itself (SIGCHLD ignored: the kernel reaps them) still gets its
// answers and its errors. (That a freed pid is not signalled is stop()'s check in vdb_read.cpp; a
// pid reused by another process is not something a test can arrange.)
TEST(VdbReaderProcess, AHostThatReapsItsChildrenStillReads) {
  const std::string path = small_vdb("reaped.vdb");
  struct sigaction ignore {
  }, old{};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  ASSERT_EQ(sigaction(SIGCHLD, &ignore, &old), 0);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(io::read_vdb_grid(path).data[3], 3.5f);
    EXPECT_EQ(io::list_vdb_grids(path).size(), 1u);
  }
  EXPECT_THROW(io::read_vdb_grid(path, "nothing"), InvalidArgument);
  sigaction(SIGCHLD, &old, nullptr);
  fs::remove(path);
}

// OpenVDB opens the path as a C string: "a.vdb\0x" would open a.vdb.
TEST(VdbReaderProcess, ANulInThePathOrNameIsInvalid) {
  const std::string path = small_vdb("nul.vdb");
  EXPECT_THROW(io::read_vdb_grid(path + std::string("\0x", 2)), InvalidArgument);
  EXPECT_THROW(io::read_vdb_grid(path, std::string("density\0", 8)), InvalidArgument);
  EXPECT_THROW(io::list_vdb_grids(path + std::string("\0", 1)), InvalidArgument);
  fs::remove(path);
}

}  // namespace
}  // namespace lucent
