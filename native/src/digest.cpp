#include "lucent/digest.h"

#include <new>

// Header-only: the module carries no run-time dependency on libxxhash.
#define XXH_INLINE_ALL
#include <xxhash.h>

#include "lucent/errors.h"

namespace lucent {

struct ContentDigest::State {
  XXH3_state_t* xxh = nullptr;
  ~State() { XXH3_freeState(xxh); }
};

ContentDigest::ContentDigest() : state_(std::make_unique<State>()) {
  state_->xxh = XXH3_createState();  // aligned as XXH3 needs; null only when out of memory
  if (!state_->xxh) throw std::bad_alloc();
  if (XXH3_128bits_reset(state_->xxh) != XXH_OK) throw Error("ContentDigest: xxHash reset failed");
}

ContentDigest::~ContentDigest() = default;

void ContentDigest::update(const void* data, std::size_t n) {
  if (n == 0) return;
  if (!data) throw InvalidArgument("ContentDigest.update: null data");
  if (XXH3_128bits_update(state_->xxh, data, n) != XXH_OK) throw Error("ContentDigest: xxHash update failed");
}

std::string ContentDigest::hex() const {
  XXH128_canonical_t c;
  XXH128_canonicalFromHash(&c, XXH3_128bits_digest(state_->xxh));
  static const char kHex[] = "0123456789abcdef";
  std::string s(2 * sizeof(c.digest), '0');
  for (std::size_t i = 0; i < sizeof(c.digest); ++i) {
    s[2 * i] = kHex[c.digest[i] >> 4];
    s[2 * i + 1] = kHex[c.digest[i] & 15];
  }
  return s;
}

}  // namespace lucent
