// PLACEHOLDER
#include "lucent/shortest_paths.h"
#include "lucent/errors.h"
namespace lucent {
void shortest_paths(const glm::ivec3&, int, const float*, const float*, const std::uint8_t*, double, const PathParams&, float*, Interrupter*) { throw Error("not implemented yet"); }
}
