// PLACEHOLDER: replaced by the lights implementation.
#include "lucent/lights.h"
#include "lucent/errors.h"
namespace lucent {
void validate_light(const Light&) { throw Error("lights: not implemented yet"); }
}
