// PLACEHOLDER: replaced by the radiance implementation.
#include "lucent/radiance.h"
#include "lucent/errors.h"
namespace lucent {
void inject_seeds(const std::vector<RsmTexel>&, const GridSpec&, const std::uint8_t*, int, double, int, float*) { throw Error("radiance: not implemented yet"); }
void emit_radiance(const float*, std::size_t, double, float*) { throw Error("radiance: not implemented yet"); }
void sample_points(const GridSpec&, int, const float*, const std::uint8_t*, const float*, std::size_t, float*) { throw Error("radiance: not implemented yet"); }
}
