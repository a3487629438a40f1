#include <gtest/gtest.h>

#include <openvdb/openvdb.h>

#include <cstdio>
#include <filesystem>
#include <vector>

#include "lucent/errors.h"
#include "lucent/io.h"

namespace lucent {
namespace {

std::string temp_path(const char* name) {
  return (std::filesystem::temp_directory_path() / (std::string("lucent_test_vdbread_") + name)).string();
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

}  // namespace
}  // namespace lucent
