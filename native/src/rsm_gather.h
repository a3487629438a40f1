// rsm.cpp's gather of one rasterized view, shared with the batched maps (rsm_batch.cpp). Private to
// the core: the key buffer's allocator (populated_allocator.h) is not part of the public headers.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/rsm.h"
#include "lucent/rsm_views.h"
#include "populated_allocator.h"

namespace lucent::detail {

// One view's w*h depth keys, as rsm.cpp's rasterizer leaves them (its KeyBuffer).
using RsmKeyBuffer = std::vector<std::uint64_t, PopulatedAllocator<std::uint64_t>>;

// Appends the lit texels of one rasterized view to out, as render_rsm does for that view, on
// `threads` threads (1 inside a parallel region). Defined in rsm.cpp beside the gather it runs.
void gather_rsm_view(const MeshView& mesh, const Light& light, const RsmView& view, const RsmKeyBuffer& keys,
                     int threads, std::vector<RsmTexel>& out);

}  // namespace lucent::detail
