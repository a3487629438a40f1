// Backend dispatch (see engine.h).
#include "lucent/engine.h"

#include "lucent/errors.h"
#include "lucent/gpu.h"

namespace lucent::engine {

BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter, BakeWorkspace* workspace,
                DiffusionState* diffusion_state) {
  switch (params.backend) {
    case Backend::Cpu:
      return cpu::bake(mesh, lights, media, triangle_media, medium, points, num_points, params, interrupter, workspace,
                       diffusion_state);
    case Backend::Gpu:
      return gpu::bake(mesh, lights, media, triangle_media, medium, points, num_points, params, interrupter);
  }
  throw InvalidArgument("unknown backend");
}

void shortest_paths(Backend backend, const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                    const std::uint8_t* mask, double voxel_size, const PathParams& params, float* out,
                    Interrupter* interrupter) {
  switch (backend) {
    case Backend::Cpu:
      return lucent::shortest_paths(dims, channels, sigma, seeds, mask, voxel_size, params, out, interrupter);
    case Backend::Gpu:
      return gpu::shortest_paths(dims, channels, sigma, seeds, mask, voxel_size, params, out, interrupter);
  }
  throw InvalidArgument("unknown backend");
}

}  // namespace lucent::engine
