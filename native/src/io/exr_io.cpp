// PLACEHOLDER
#include "lucent/io.h"
#include "lucent/errors.h"
namespace lucent::io {
void write_exr(const std::string&, int, int, const float*) { throw IoError("not implemented yet"); }
}
