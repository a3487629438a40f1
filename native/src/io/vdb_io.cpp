// PLACEHOLDER
#include "lucent/io.h"
#include "lucent/errors.h"
namespace lucent::io {
void write_vdb(const std::string&, const GridSpec&, const std::vector<VdbGrid>&, float) { throw IoError("not implemented yet"); }
}
