// Reflective shadow maps (Dachsbacher & Stamminger 2005) rasterized from the mesh itself in each
// light's view (step 2 of Ozawa et al. 2016). Only surfaces the light sees get texels, so light never
// leaks through the object.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "lucent/grid.h"
#include "lucent/interrupt.h"
#include "lucent/lights.h"
#include "lucent/mesh.h"

namespace lucent {

// One visible surface sample: a small light source on the surface.
struct RsmTexel {
  glm::vec3 position;     // world-space surface point, metres
  glm::vec3 normal;       // unit geometric normal facing the light
  glm::vec3 flux;         // RGB radiant flux arriving through this texel, W
  float cos_theta;        // cosine between the incoming direction and the normal
  std::int32_t triangle;  // the mesh triangle the texel sees (its medium, its IOR)
};

struct RsmParams {
  int factor = 2;  // N: texel pitch is voxel_size / N on the surface the map covers (1 to 16)
  // Texel budget per light, all views together (8 bytes each while rasterizing). A sun map over it
  // throws BudgetExceeded; point, spot and area maps coarsen their texels to fit instead (their
  // flux per texel stays exact, only the sampling of the surface gets coarser).
  std::size_t max_texels = std::size_t(1) << 25;
  int threads = 0;  // 0: OpenMP default. Results never depend on it.
};

// Rasterizes the mesh from one light; returns the lit texels (empty texels are dropped), in a fixed
// order (view by view, row by row) whatever the thread count.
//   Sun: one orthographic view along the direction over the grid's bounds, pitch voxel_size/N;
//        flux = E * pitch^2 (the texel's cross-section normal to the light).
//   Point, spot: the faces of a cube map around the light, each cut to the grid's projection, texel
//        angle chosen so the footprint at the grid's far corner is voxel_size/N; flux = I * solid
//        angle of the texel (exact for a cube-map texel), times the spot's smoothstep cone.
//   Area: area_samples^2 stratified point samples of the rectangle, each a cosine emitter of
//        intensity I * cos(theta_emit) / samples^2 into the front hemisphere.
// The mesh must be validated (validate_mesh); the light too (validate_light). Throws
// InvalidArgument for a bad factor, BudgetExceeded (sun over max_texels), Cancelled.
std::vector<RsmTexel> render_rsm(const MeshView& mesh, const Light& light, const GridSpec& grid,
                                 const RsmParams& params, Interrupter* interrupter = nullptr);

}  // namespace lucent
