// The reflective shadow maps of many lights at once (issue 14): a world sampled into K suns costs K
// maps, each a few views of the same mesh. Batched, the views of all the lights share one triangle
// set-up (the plane normal of every triangle, computed once instead of once per view) and one
// parallel region in which each thread rasterizes whole views (vertices projected once per view,
// into buffers it reuses), so K small views no longer run one after another on one thread
// (render_rsm parallelizes only inside a view, and only a large one).
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "lucent/rsm.h"
#include "lucent/rsm_views.h"

namespace lucent {

// Receives the texels of one light, in light order: exactly what render_rsm(mesh, lights[light],
// grid, params) returns, bit for bit and in the same order. It may keep them (std::move).
using RsmSink = std::function<void(std::size_t light, std::vector<RsmTexel>& texels)>;

struct RsmBatchParams {
  // Texels one batch may hold before its lights go to the sink (counted at 40 bytes per texel of
  // their views): lights are taken in light order while they fit, at least one at a time. Small, so
  // that batch after batch reuses the same memory: at 16 MB (all 128 suns of the bunny at once)
  // every frame touched fresh pages, whose faults on this VM cost more than the batching saved
  // (2x slower than separate calls at one thread); at 4 MB it was 20-25 % faster in the same run
  // (bench/results_world.md). Results never depend on it.
  std::size_t max_bytes = std::size_t(1) << 22;
};

// The maps of every light, handed to sink light by light. Throws as render_rsm does (InvalidArgument,
// BudgetExceeded for a sun over params.max_texels, Cancelled), before any sink call for a bad
// argument or an over-budget light; an exception the sink throws passes through.
void render_rsm_batch(const MeshView& mesh, const std::vector<Light>& lights, const GridSpec& grid,
                      const RsmParams& params, const RsmSink& sink, Interrupter* interrupter = nullptr,
                      const RsmBatchParams& batch = RsmBatchParams());

// The same, every light's texels returned together (lights.size() lists).
std::vector<std::vector<RsmTexel>> render_rsm_batch(const MeshView& mesh, const std::vector<Light>& lights,
                                                    const GridSpec& grid, const RsmParams& params,
                                                    Interrupter* interrupter = nullptr);

}  // namespace lucent
