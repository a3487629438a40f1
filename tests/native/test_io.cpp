#include "lucent/io.h"

#include <gtest/gtest.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <openvdb/openvdb.h>

#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "lucent/errors.h"

namespace lucent {
namespace {

std::string temp_path(const char* name) {
  return (std::filesystem::temp_directory_path() /
          (std::string("lucent_test_") + std::to_string(::getpid()) + "_" + name))
      .string();
}

TEST(Io, VdbRoundTripKeepsValuesAndPlacesVoxelCentres) {
  GridSpec spec;
  spec.origin = {-1.0, 2.0, 0.5};
  spec.voxel_size = 0.25;
  spec.dims = {4, 3, 2};
  std::vector<float> scalar(spec.count()), vec(spec.count() * 3);
  for (std::size_t v = 0; v < spec.count(); ++v) {
    scalar[v] = 0.1f * static_cast<float>(v);
    for (int c = 0; c < 3; ++c) vec[3 * v + c] = static_cast<float>(v) + c;
  }
  std::string path = temp_path("roundtrip.vdb");
  io::write_vdb(path, spec, {{"radiance", 1, scalar.data()}, {"color", 3, vec.data()}});

  openvdb::initialize();
  openvdb::io::File file(path);
  file.open();
  auto base = file.readGrid("radiance");
  auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  ASSERT_TRUE(grid);
  auto acc = grid->getConstAccessor();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 2; ++k) EXPECT_FLOAT_EQ(acc.getValue({i, j, k}), scalar[spec.index(i, j, k)]);
  // Index (i,j,k) is the centre of voxel (i,j,k): origin + (i + 0.5) * voxel_size.
  openvdb::Vec3d w = grid->transform().indexToWorld(openvdb::Coord(1, 2, 1));
  glm::dvec3 c = spec.centre(1, 2, 1);
  EXPECT_NEAR(w.x(), c.x, 1e-12);
  EXPECT_NEAR(w.y(), c.y, 1e-12);
  EXPECT_NEAR(w.z(), c.z, 1e-12);
  auto color = openvdb::gridPtrCast<openvdb::Vec3SGrid>(file.readGrid("color"));
  ASSERT_TRUE(color);
  EXPECT_FLOAT_EQ(color->getConstAccessor().getValue({3, 2, 1}).z(), static_cast<float>(spec.index(3, 2, 1)) + 2.f);
  file.close();
  std::remove(path.c_str());
}

TEST(Io, VdbUnwritablePathIsAnIoError) {
  GridSpec spec;
  spec.dims = {1, 1, 1};
  float x = 1.f;
  EXPECT_THROW(io::write_vdb("/nonexistent-dir/x.vdb", spec, {{"d", 1, &x}}), IoError);
}

TEST(Io, ExrRoundTripFlipsRowsToBlenderOrder) {
  const int w = 3, h = 2;
  std::vector<float> rgba(w * h * 4);
  for (int i = 0; i < w * h * 4; ++i) rgba[i] = 0.5f * i;
  std::string path = temp_path("roundtrip.exr");
  io::write_exr(path, w, h, rgba.data());
  Imf::InputFile in(path.c_str());
  std::vector<float> r(w * h);
  Imf::FrameBuffer fb;
  fb.insert("R", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(r.data()), sizeof(float), sizeof(float) * w));
  in.setFrameBuffer(fb);
  in.readPixels(0, h - 1);
  // EXR row 0 is the top, which is Blender's last row.
  for (int x = 0; x < w; ++x) {
    EXPECT_FLOAT_EQ(r[x], rgba[((h - 1) * w + x) * 4]);
    EXPECT_FLOAT_EQ(r[w + x], rgba[x * 4]);
  }
  std::remove(path.c_str());
  EXPECT_THROW(io::write_exr("/nonexistent-dir/x.exr", w, h, rgba.data()), IoError);
}

TEST(Io, HalfExrRoundTripIsCompressedAndWithinHalfPrecision) {
  const int w = 40, h = 24;
  std::vector<float> rgba(static_cast<std::size_t>(w) * h * 4);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 4; ++c) rgba[(std::size_t(y) * w + x) * 4 + c] = c == 3 ? 1.f : 0.01f * x + 0.5f * y + c;
  rgba[0] = 1e6f;  // beyond half's range: clamped, never Inf
  for (auto comp : {io::ExrCompression::Zip, io::ExrCompression::Piz}) {
    std::string path = temp_path("half.exr");
    io::write_exr_half(path, w, h, rgba.data(), comp);
    Imf::InputFile in(path.c_str());
    EXPECT_EQ(in.header().compression(), comp == io::ExrCompression::Zip ? Imf::ZIP_COMPRESSION : Imf::PIZ_COMPRESSION);
    EXPECT_EQ(in.header().channels().findChannel("G")->type, Imf::HALF);
    std::vector<float> back(rgba.size());
    Imf::FrameBuffer fb;
    const char* names[4] = {"R", "G", "B", "A"};
    for (int c = 0; c < 4; ++c)
      fb.insert(names[c], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(back.data() + c), 4 * sizeof(float),
                                     4 * sizeof(float) * w));
    in.setFrameBuffer(fb);
    in.readPixels(0, h - 1);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 4; ++c) {
          if (x == 0 && y == h - 1 && c == 0) continue;  // the clamped texel, checked below
          // EXR row 0 is the top, which is Blender's last row; half keeps 11 significant bits.
          const float want = rgba[(std::size_t(h - 1 - y) * w + x) * 4 + c];
          ASSERT_NEAR(back[(std::size_t(y) * w + x) * 4 + c], want, std::fabs(want) * 1e-3f + 1e-6f);
        }
    EXPECT_FLOAT_EQ(back[(std::size_t(h - 1) * w) * 4], 65504.f);
    // Compressed: well under the raw 8 bytes per texel.
    EXPECT_LT(std::filesystem::file_size(path), std::uintmax_t(w) * h * 8);
    std::remove(path.c_str());
  }
  std::vector<float> nan(16, 0.f);
  nan[5] = std::nanf("");
  EXPECT_THROW(io::write_exr_half(temp_path("nan.exr"), 2, 2, nan.data()), InvalidArgument);
}

}  // namespace
}  // namespace lucent
