// PLACEHOLDER: replaced by the GLSL backend.
#include "lucent/gpu.h"
#include "lucent/errors.h"
namespace lucent::gpu {
std::string device_info() { throw BackendUnavailable("gpu backend: not implemented yet"); }
void shortest_paths(const glm::ivec3&, int, const float*, const float*, const std::uint8_t*, double, const PathParams&, float*, Interrupter*) { throw BackendUnavailable("gpu backend: not implemented yet"); }
BakeResult bake(const MeshView&, const std::vector<Light>&, const std::vector<Medium>&, const std::int32_t*, const DensityField*, const float*, std::size_t, const BakeParams&, Interrupter*) { throw BackendUnavailable("gpu backend: not implemented yet"); }
}
