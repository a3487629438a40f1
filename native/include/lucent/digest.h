// ContentDigest: a 128-bit digest of byte streams, for "did the inputs change" and cache keys.
//
// The add-on hashes every frame's evaluated geometry (3.6 MB for a 100k-vertex mesh) to decide
// whether a live-preview frame needs a bake and to key the frame cache. It needs no resistance to a
// chosen collision, only a digest that is stable across runs and machines and cheap: XXH3-128
// (xxHash 0.8, a specified, platform-independent output) runs at memory speed, where Python's
// blake2b took 3.3 ms a frame on the dragon (issue 16).
#pragma once

#include <cstddef>
#include <memory>
#include <string>

namespace lucent {

class ContentDigest {
 public:
  ContentDigest();
  ~ContentDigest();
  ContentDigest(const ContentDigest&) = delete;
  ContentDigest& operator=(const ContentDigest&) = delete;

  // Appends n bytes. Feeding a stream in pieces gives the digest of the whole stream.
  void update(const void* data, std::size_t n);
  // 32 lowercase hex digits of the stream so far (big-endian, as xxHash's canonical form).
  // The digest can be read more than once and updated after.
  std::string hex() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace lucent
