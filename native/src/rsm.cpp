// PLACEHOLDER: replaced by the RSM implementation.
#include "lucent/rsm.h"
#include "lucent/errors.h"
namespace lucent {
std::vector<RsmTexel> render_rsm(const MeshView&, const Light&, const GridSpec&, const RsmParams&, Interrupter*) { throw Error("rsm: not implemented yet"); }
}
