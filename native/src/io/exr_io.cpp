// OpenEXR output (libopenexr 3.1), behind io::write_exr (32-bit float RGBA, zip compression) and
// io::write_exr_half (16-bit half RGBA, zip or piz).
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>

#include <Imath/half.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "lucent/errors.h"
#include "lucent/io.h"

namespace lucent::io {

void write_exr(const std::string& path, int width, int height, const float* rgba) {
  if (width <= 0 || height <= 0 || !rgba) throw InvalidArgument("write_exr needs a non-empty image");
  // Blender stores row 0 at the bottom; EXR's data window runs top to bottom, so flip the rows.
  std::vector<float> flipped(static_cast<std::size_t>(width) * height * 4);
  for (int y = 0; y < height; ++y)
    std::copy(rgba + static_cast<std::size_t>(height - 1 - y) * width * 4,
              rgba + static_cast<std::size_t>(height - y) * width * 4,
              flipped.begin() + static_cast<std::ptrdiff_t>(y) * width * 4);
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    const char* names[4] = {"R", "G", "B", "A"};
    for (const char* n : names) header.channels().insert(n, Imf::Channel(Imf::FLOAT));
    Imf::OutputFile file(path.c_str(), header);
    Imf::FrameBuffer fb;
    const std::size_t xs = 4 * sizeof(float), ys = xs * static_cast<std::size_t>(width);
    for (int c = 0; c < 4; ++c)
      fb.insert(names[c], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(flipped.data() + c), xs, ys));
    file.setFrameBuffer(fb);
    file.writePixels(height);
  } catch (const std::exception& e) {
    throw IoError("could not write " + path + ": " + e.what());
  }
}

void write_exr_half(const std::string& path, int width, int height, const float* rgba, ExrCompression compression) {
  if (width <= 0 || height <= 0 || !rgba) throw InvalidArgument("write_exr_half needs a non-empty image");
  const std::size_t n = static_cast<std::size_t>(width) * height * 4;
  std::vector<half> flipped(n);
  for (int y = 0; y < height; ++y) {
    const float* src = rgba + static_cast<std::size_t>(height - 1 - y) * width * 4;
    half* dst = flipped.data() + static_cast<std::size_t>(y) * width * 4;
    for (std::size_t i = 0; i < static_cast<std::size_t>(width) * 4; ++i) {
      if (!std::isfinite(src[i])) throw InvalidArgument("write_exr_half: the image has NaN or Inf values");
      dst[i] = half(std::clamp(src[i], -float(HALF_MAX), float(HALF_MAX)));
    }
  }
  try {
    Imf::Header header(width, height);
    header.compression() = compression == ExrCompression::Piz   ? Imf::PIZ_COMPRESSION
                           : compression == ExrCompression::Zip ? Imf::ZIP_COMPRESSION
                                                                : Imf::NO_COMPRESSION;
    const char* names[4] = {"R", "G", "B", "A"};
    for (const char* c : names) header.channels().insert(c, Imf::Channel(Imf::HALF));
    Imf::OutputFile file(path.c_str(), header);
    Imf::FrameBuffer fb;
    const std::size_t xs = 4 * sizeof(half), ys = xs * static_cast<std::size_t>(width);
    for (int c = 0; c < 4; ++c)
      fb.insert(names[c], Imf::Slice(Imf::HALF, reinterpret_cast<char*>(flipped.data() + c), xs, ys));
    file.setFrameBuffer(fb);
    file.writePixels(height);
  } catch (const std::exception& e) {
    throw IoError("could not write " + path + ": " + e.what());
  }
}

}  // namespace lucent::io
