// PLACEHOLDER: replaced by the bake implementation.
#include "lucent/bake.h"
#include "lucent/errors.h"
namespace lucent {
BakeResult bake(const MeshView&, const std::vector<Light>&, const std::vector<Medium>&, const std::int32_t*, const DensityField*, const float*, std::size_t, const BakeParams&, Interrupter*) { throw Error("bake: not implemented yet"); }
}
