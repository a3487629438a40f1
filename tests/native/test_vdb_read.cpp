#include <gtest/gtest.h>

#include <openvdb/openvdb.h>

#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <vector>

#include "lucent/errors.h"
#include "lucent/io.h"

namespace lucent {
namespace {

std::string temp_path(const char* name) {
  return (std::filesystem::temp_directory_path() /
          (std::string("lucent_test_vdbread_") + std::to_string(::getpid()) + "_" + name))
      .string();
}

// write_vdb then read_vdb_grid: the dense values come back, and index_to_local puts dense index
// (0,0,0) at the centre of voxel (0,0,0) of the written grid (origin + h/2), step h per index.
TEST(VdbRead, RoundTripWithTransform) {
  GridSpec spec;
  spec.origin = {-1.0, 2.0, 0.5};
  spec.voxel_size = 0.25;
  spec.dims = {4, 3, 5};
  std::vector<float> d(spec.count()), v3(spec.count() * 3);
  for (std::size_t v = 0; v < spec.count(); ++v) {
    d[v] = 1.f + 0.5f * float(v);
    for (int c = 0; c < 3; ++c) v3[3 * v + c] = float(c + 1) + float(v);
  }
  const std::string path = temp_path("rt.vdb");
  io::write_vdb(path, spec, {{"density", 1, d.data()}, {"color", 3, v3.data()}});
  auto list = io::list_vdb_grids(path);
  ASSERT_EQ(list.size(), 2u);
  for (auto& g : list) EXPECT_EQ(g.channels, g.name == "density" ? 1 : 3) << g.name;  // file order is OpenVDB's
  io::VdbDense g = io::read_vdb_grid(path, "density");
  ASSERT_EQ(g.dims, spec.dims);
  ASSERT_EQ(g.channels, 1);
  for (std::size_t v = 0; v < spec.count(); ++v) EXPECT_EQ(g.data[v], d[v]) << v;
  glm::dvec3 o = glm::dvec3(g.index_to_local * glm::dvec4(0, 0, 0, 1));
  glm::dvec3 want = spec.centre(0, 0, 0);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(o[c], want[c], 1e-9);
  glm::dvec3 o2 = glm::dvec3(g.index_to_local * glm::dvec4(3, 2, 4, 1));
  glm::dvec3 want2 = spec.centre(3, 2, 4);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(o2[c], want2[c], 1e-9);
  io::VdbDense c = io::read_vdb_grid(path, "color");
  ASSERT_EQ(c.channels, 3);
  EXPECT_EQ(c.data[3 * 7 + 2], v3[3 * 7 + 2]);
  io::VdbDense first = io::read_vdb_grid(path);
  EXPECT_EQ(first.name, list[0].name);  // no name: the first grid in the file
  std::filesystem::remove(path);
}

TEST(VdbRead, BadInputsGiveClearErrors) {
  EXPECT_THROW(io::read_vdb_grid(temp_path("does_not_exist.vdb")), IoError);
  const std::string junk = temp_path("junk.vdb");
  {
    FILE* f = std::fopen(junk.c_str(), "wb");
    std::fputs("not a vdb file at all", f);
    std::fclose(f);
  }
  EXPECT_THROW(io::read_vdb_grid(junk), IoError);
  std::filesystem::remove(junk);

  GridSpec spec;
  spec.dims = {2, 2, 2};
  std::vector<float> d(8, 1.f);
  const std::string path = temp_path("names.vdb");
  io::write_vdb(path, spec, {{"density", 1, d.data()}});
  try {
    io::read_vdb_grid(path, "temperature");
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("density"), std::string::npos) << e.what();  // lists what is there
  }
  EXPECT_THROW(io::read_vdb_grid(path, "density", 16), BudgetExceeded);  // 32 bytes dense > 16
  std::filesystem::remove(path);

  // An integer grid is not a density.
  openvdb::initialize();
  auto ig = openvdb::Int32Grid::create(0);
  ig->setName("labels");
  ig->tree().setValue(openvdb::Coord(1, 2, 3), 4);
  const std::string ipath = temp_path("int.vdb");
  openvdb::io::File(ipath).write({ig});
  EXPECT_THROW(io::read_vdb_grid(ipath, "labels"), InvalidArgument);
  EXPECT_THROW(io::read_vdb_grid(ipath), InvalidArgument);  // no float grid at all
  std::filesystem::remove(ipath);
}

// Hostile files (issue 17). The reader runs OpenVDB in a child process, so whatever a damaged file
// does to OpenVDB, this process gets a typed error within the deadline, and its heap is untouched.
std::vector<char> read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(f), {});
}
void write_bytes(const std::string& path, const std::vector<char>& b) {
  std::ofstream f(path, std::ios::binary);
  f.write(b.data(), std::streamsize(b.size()));
}

// A ZIP-compressed float grid of 32^3 varying values: several leaves, each with a compressed size.
std::string zip_vdb(const char* name) {
  openvdb::initialize();
  auto g = openvdb::FloatGrid::create(0.f);
  g->setName("density");
  auto acc = g->getAccessor();
  for (int i = 0; i < 32; ++i)
    for (int j = 0; j < 32; ++j)
      for (int k = 0; k < 32; ++k) acc.setValue(openvdb::Coord(i, j, k), float((i * 7 + j * 3 + k) % 17) + 0.5f);
  const std::string path = temp_path(name);
  openvdb::io::File file(path);
  file.setCompression(openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK);
  file.write({g});
  file.close();
  return path;
}

void expect_typed(const std::function<void()>& f, const std::string& what) {
  try {
    f();
  } catch (const IoError&) {
  } catch (const InvalidArgument&) {
  } catch (const BudgetExceeded&) {
  } catch (const std::exception& e) {
    ADD_FAILURE() << what << ": untyped error " << e.what();
  }
}

// The reproducer of the heap overflow: a leaf's compressed-size field (an int64 just before its
// zipped bytes) changed so that OpenVDB copies more bytes than the leaf's buffer holds.
TEST(VdbRead, HostileCompressedSizeIsContained) {
  const std::string path = zip_vdb("zip.vdb");
  const std::vector<char> good = read_bytes(path);
  ASSERT_NO_THROW(io::read_vdb_grid(path));
  int tried = 0;
  for (std::size_t off = 0; off + 8 <= good.size() && tried < 40; ++off) {
    std::int64_t v;
    std::memcpy(&v, good.data() + off, 8);
    if (v < 64 || v > 4096) continue;  // a plausible compressed-size field
    ++tried;
    std::vector<char> bad = good;
    const std::int64_t hostile = -3206;  // "stored uncompressed, 3206 bytes" into a 2048-byte leaf
    std::memcpy(bad.data() + off, &hostile, 8);
    const std::string bpath = temp_path("zip_bad.vdb");
    write_bytes(bpath, bad);
    expect_typed([&] { io::read_vdb_grid(bpath, "", std::size_t(64) << 20, nullptr, 20.0); },
                 "offset " + std::to_string(off));
    expect_typed([&] { io::list_vdb_grids(bpath, nullptr, 20.0); }, "list, offset " + std::to_string(off));
  }
  EXPECT_GT(tried, 0);
  // This process's heap is intact: a good read still works after every hostile one.
  io::VdbDense d = io::read_vdb_grid(path);
  EXPECT_EQ(d.dims, glm::ivec3(32));
  std::filesystem::remove(path);
  std::filesystem::remove(temp_path("zip_bad.vdb"));
}

// Truncated and bit-flipped files end within the deadline with a typed error (they ran 7 s and
// 57 s and grew to 1.6 and 9 GB before).
TEST(VdbRead, DamagedFilesEndQuicklyWithTypedErrors) {
  const std::string path = zip_vdb("dmg.vdb");
  const std::vector<char> good = read_bytes(path);
  std::vector<std::vector<char>> cases;
  cases.emplace_back(good.begin(), good.begin() + std::min<std::size_t>(200, good.size()));
  cases.emplace_back(good.begin(), good.begin() + good.size() / 2);
  std::uint32_t s = 12345;
  for (int n = 0; n < 12; ++n) {
    std::vector<char> b = good;
    for (int f = 0; f < 4; ++f) {
      s = s * 1664525u + 1013904223u;
      b[s % b.size()] ^= char(1 << ((s >> 24) % 8));
    }
    cases.push_back(b);
  }
  const std::string bpath = temp_path("dmg_bad.vdb");
  for (std::size_t c = 0; c < cases.size(); ++c) {
    write_bytes(bpath, cases[c]);
    // Each read ends by itself or at its 8 s deadline, when the child is killed: a read that loops
    // past it hangs this test, which ctest's --timeout ends.
    expect_typed([&] { io::read_vdb_grid(bpath, "", std::size_t(64) << 20, nullptr, 8.0); },
                 "case " + std::to_string(c));
    expect_typed([&] { io::list_vdb_grids(bpath, nullptr, 8.0); }, "list case " + std::to_string(c));
  }
  std::filesystem::remove(path);
  std::filesystem::remove(bpath);
}

// A damaged file spends the whole deadline: under ASan it was tripled (a small file's reads took up
// to 24.7 s in the sanitized campaign; the issue allows no call over 10 s). In every build a small
// file's default deadline is now at most 8 s (4 s, plus 4 s for max_bytes of 1 GB or more).
TEST(VdbRead, ASmallFilesDeadlineIsUnderTenSecondsInEveryBuild) {
  const std::string path = zip_vdb("deadline.vdb");
  EXPECT_LE(io::vdb_read_deadline(path, 0), 4.1);
  EXPECT_LE(io::vdb_read_deadline(path, std::numeric_limits<std::size_t>::max()), 8.1);
  EXPECT_GE(io::vdb_read_deadline(path, std::size_t(1) << 30), 8.0);
  std::filesystem::remove(path);
}

// Active voxels at -2^30 and +2^30 on x: Coord::dim() wraps negative in int32, and the negative byte
// count passed max_bytes. Now the box is measured in double and the read refused.
TEST(VdbRead, HugeActiveBoundsAreRefused) {
  openvdb::initialize();
  auto g = openvdb::FloatGrid::create(0.f);
  g->setName("density");
  g->tree().setValue(openvdb::Coord(-(1 << 30), 0, 0), 1.f);
  g->tree().setValue(openvdb::Coord((1 << 30), 0, 0), 1.f);
  const std::string path = temp_path("huge.vdb");
  openvdb::io::File(path).write({g});
  EXPECT_THROW(io::read_vdb_grid(path), BudgetExceeded);
  std::filesystem::remove(path);
}

// A read can be cancelled: the interrupter is polled while the child works, and the child killed.
struct StopNow : Interrupter {
  bool poll(double) override { return true; }
};
TEST(VdbRead, ReadsCanBeCancelled) {
  const std::string path = zip_vdb("cancel.vdb");
  StopNow stop;
  EXPECT_THROW(io::read_vdb_grid(path, "", std::size_t(1) << 30, &stop), Cancelled);
  EXPECT_THROW(io::list_vdb_grids(path, &stop), Cancelled);
  std::filesystem::remove(path);
}

// voxel_size 1e-30 reached OpenVDB, whose ArithmeticError came back as an untyped RuntimeError.
TEST(VdbRead, WriteRefusesVoxelSizesOpenVdbCannotHold) {
  GridSpec spec;
  spec.dims = {2, 2, 2};
  std::vector<float> d(8, 1.f);
  const std::string path = temp_path("tiny.vdb");
  std::filesystem::remove(path);
  for (double h : {1e-30, 1e-12, 1e30}) {
    spec.voxel_size = h;
    EXPECT_THROW(io::write_vdb(path, spec, {{"density", 1, d.data()}}), InvalidArgument) << h;
  }
  spec.voxel_size = 1e-6;
  spec.origin.x = std::nan("");
  EXPECT_THROW(io::write_vdb(path, spec, {{"density", 1, d.data()}}), InvalidArgument);
  EXPECT_FALSE(std::filesystem::exists(path));
}

}  // namespace
}  // namespace lucent
