#include "lucent/digest.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

#include "lucent/errors.h"

namespace lucent {

TEST(Digest, EmptyStreamIsXxh3OfNothing) {
  // xxHash 0.8's XXH3_128bits of zero bytes (seed 0), canonical form: the digest is the
  // library's, not one of our own making.
  ContentDigest d;
  EXPECT_EQ(d.hex(), "99aa06d3014798d86001c324468d497f");
  d.update(nullptr, 0);  // nothing appended: unchanged, and no error for a null empty buffer
  EXPECT_EQ(d.hex(), "99aa06d3014798d86001c324468d497f");
}

TEST(Digest, PiecesGiveTheDigestOfTheWhole) {
  std::vector<std::uint8_t> bytes(1 << 20);
  std::iota(bytes.begin(), bytes.end(), std::uint8_t(7));
  ContentDigest whole;
  whole.update(bytes.data(), bytes.size());
  for (std::size_t cut : {std::size_t(1), std::size_t(63), std::size_t(240), std::size_t(4099), bytes.size() / 2}) {
    ContentDigest parts;
    parts.update(bytes.data(), cut);
    parts.update(bytes.data() + cut, bytes.size() - cut);
    EXPECT_EQ(parts.hex(), whole.hex()) << "cut at " << cut;
  }
}

TEST(Digest, OneFlippedBitChangesIt) {
  std::vector<float> vertices(3 * 100000, 0.25f);
  ContentDigest a;
  a.update(vertices.data(), vertices.size() * sizeof(float));
  const std::string before = a.hex();
  EXPECT_EQ(a.hex(), before);  // reading it does not change it
  for (std::size_t at : {std::size_t(0), std::size_t(12345), vertices.size() - 1}) {
    std::vector<float> moved = vertices;
    moved[at] = std::nextafter(moved[at], 1.f);
    ContentDigest b;
    b.update(moved.data(), moved.size() * sizeof(float));
    EXPECT_NE(b.hex(), before) << "float " << at;
  }
}

TEST(Digest, NullDataWithBytesIsAnError) { EXPECT_THROW(ContentDigest().update(nullptr, 4), InvalidArgument); }

}  // namespace lucent
