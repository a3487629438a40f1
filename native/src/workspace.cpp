// The persistent bake workspace (see workspace.h).
#include "lucent/workspace.h"

#include <algorithm>
#include <new>

#include "populated_allocator.h"

namespace lucent {

BakeWorkspace::BakeWorkspace(std::size_t cap_bytes) : cap_(cap_bytes) {}

BakeWorkspace::~BakeWorkspace() { release(); }

void BakeWorkspace::begin(double key) {
  if (key != key_) release();
  key_ = key;
  ++stats_.bakes;
}

void* BakeWorkspace::take_bytes(WorkspaceSlot slot, std::size_t bytes) {
  Buffer& b = buffers_[static_cast<std::size_t>(slot)];
  const std::size_t held = b.data ? mapped_size(b.bytes) : 0;
  // A smaller grid keeps its buffer unless it would leave three quarters of it unused.
  if (b.data && bytes <= held && 4 * mapped_size(bytes) > held) return b.data;
  unmap_pages(b.data, b.bytes);
  b = Buffer{};
  void* p = map_pages(bytes ? bytes : 1);
  if (!p) throw std::bad_alloc();
  b.data = p;
  b.bytes = bytes ? bytes : 1;
  ++stats_.maps;
  return p;
}

void BakeWorkspace::end(std::size_t budget) {
  if (bytes() > std::min(cap_, budget)) release();
}

void BakeWorkspace::release() {
  bool held = !paths_.empty();
  for (Buffer& b : buffers_) {
    held = held || b.data;
    unmap_pages(b.data, b.bytes);
    b = Buffer{};
  }
  std::vector<PathScratch>().swap(paths_);
  held = held || edges_.bytes() > 0;
  edges_.clear();
  if (held) ++stats_.releases;
}

std::size_t BakeWorkspace::bytes() const {
  std::size_t n = 0;
  for (const Buffer& b : buffers_) n += b.data ? mapped_size(b.bytes) : 0;
  for (const PathScratch& s : paths_) n += s.bytes();
  return n + edges_.bytes();
}

}  // namespace lucent
