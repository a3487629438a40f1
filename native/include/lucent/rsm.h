// Reflective shadow maps (Dachsbacher & Stamminger 2005) rasterized from the mesh itself in each
// light's view (step 2 of Ozawa et al. 2016). Only surfaces the light sees get texels, so light never
// leaks through the object.
#pragma once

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
  glm::vec3 position;  // world-space surface point, metres
  glm::vec3 normal;    // unit geometric normal facing the light
  glm::vec3 flux;      // RGB radiant flux arriving through this texel, W
  float cos_theta;     // cosine between the incoming direction and the normal
};

struct RsmParams {
  int factor = 2;  // N: texel pitch is voxel_size / N on the surface the map covers
};

// Rasterizes the mesh from one light; returns the lit texels (empty texels are dropped).
std::vector<RsmTexel> render_rsm(const MeshView& mesh, const Light& light, const GridSpec& grid,
                                 const RsmParams& params, Interrupter* interrupter = nullptr);

}  // namespace lucent
