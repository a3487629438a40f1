// The memory of repeated bakes of one object or one live preview (issue 16): its big per-voxel
// arrays (mask, sigma, seeds, paths and the solver's scratch) stay mapped from one frame to the
// next, so a frame reuses pages instead of faulting in fresh ones (5-45 us a page on this
// project's VMs; keeping them gave 3.9x on a warm dragon @256 bake). A buffer is handed out with
// unspecified contents: every stage that takes one overwrites all of it, so nothing is zero-filled.
//
// It also keeps the voxelizer's edge counts while the mesh's topology stays the same.
//
// When memory is given back (release()):
//   * the bake's grid key (resolution, or voxel size) differs from the last bake's;
//   * after a bake, the workspace holds more than its cap (the memory_budget of the bake, and never
//     more than cap_bytes);
//   * a bake's memory plan does not fit the budget while the workspace holds memory (it is given
//     back and the plan checked again, so held pages never make a bake fail);
//   * release() is called (the add-on: on a new file, on unregister, when the preview stops);
//   * the workspace is destroyed.
// Not thread-safe: one bake at a time per workspace (the add-on keeps one per object).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "lucent/mesh_topology.h"
#include "lucent/shortest_paths.h"

namespace lucent {

// The arrays a CPU bake keeps, one buffer each.
enum class WorkspaceSlot { Mask, Sigma, Seeds, Paths, Count };

struct WorkspaceStats {
  std::int64_t bakes = 0;     // bakes begun
  std::int64_t maps = 0;      // buffers mapped (a reused buffer maps nothing)
  std::int64_t releases = 0;  // times every buffer was given back (release(), a key change, the cap)
};

class BakeWorkspace {
 public:
  static constexpr std::size_t kDefaultCap = std::size_t(2) << 30;  // bytes

  explicit BakeWorkspace(std::size_t cap_bytes = kDefaultCap);
  ~BakeWorkspace();
  BakeWorkspace(const BakeWorkspace&) = delete;
  BakeWorkspace& operator=(const BakeWorkspace&) = delete;

  // Starts a bake whose grid is set by `key` (the resolution, or the voxel size when one is given):
  // a key other than the last one releases everything first, since the arrays' sizes change.
  void begin(double key);
  // n elements of T in slot's buffer, contents unspecified (the caller overwrites them). Grows the
  // buffer when too small and maps a smaller one when n needs under a quarter of it. Throws
  // std::bad_alloc when the system refuses the memory.
  template <class T>
  T* take(WorkspaceSlot slot, std::size_t n) {
    return static_cast<T*>(take_bytes(slot, n * sizeof(T)));
  }
  std::vector<PathScratch>& path_scratch() { return paths_; }
  // The voxelizer's edge counts, kept while the topology stays (mesh_topology.h).
  EdgeCountCache& edge_counts() { return edges_; }
  // Ends a bake: over min(cap, budget) bytes held, everything is given back.
  void end(std::size_t budget);
  void release();

  std::size_t bytes() const;  // held now, the solver's scratch included
  std::size_t cap() const { return cap_; }
  const WorkspaceStats& stats() const { return stats_; }

 private:
  struct Buffer {
    void* data = nullptr;
    std::size_t bytes = 0;  // requested when mapped (mapped_size of it is held)
  };
  void* take_bytes(WorkspaceSlot slot, std::size_t bytes);

  std::size_t cap_;
  double key_ = 0;
  std::array<Buffer, static_cast<std::size_t>(WorkspaceSlot::Count)> buffers_{};
  std::vector<PathScratch> paths_;
  EdgeCountCache edges_;
  WorkspaceStats stats_;
};

}  // namespace lucent
