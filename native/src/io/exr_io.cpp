// OpenEXR output (libopenexr 3.1), behind io::write_exr: 32-bit float RGBA, zip compression.
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>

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

}  // namespace lucent::io
