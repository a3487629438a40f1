// What rsm_batch.cpp (the rasterizer) hands rsm.cpp (the gather) for each view. Private to the
// core: the key buffer's allocator (populated_allocator.h) is not part of the public headers.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/rsm.h"
#include "lucent/rsm_views.h"
#include "populated_allocator.h"

namespace lucent::detail {

// One view's w*h depth keys, as rsm_batch.cpp's rasterizer leaves them: (float bits of t) << 32 |
// triangle, kNoHit where no triangle covers the texel. Up to max_texels (2^25) of them, 256 MiB,
// mapped in huge pages up front (populated_allocator.h): faulted in 4 KiB pages they were a third
// of a full map's time.
constexpr std::uint64_t kNoHit = ~std::uint64_t(0);
using RsmKeyBuffer = std::vector<std::uint64_t, PopulatedAllocator<std::uint64_t>>;

// Appends the lit texels of one rasterized view to out, on `threads` threads (1 inside a parallel
// region). Defined in rsm.cpp beside the gather it runs.
void gather_rsm_view(const MeshView& mesh, const Light& light, const RsmView& view, const RsmKeyBuffer& keys,
                     int threads, std::vector<RsmTexel>& out);

}  // namespace lucent::detail
