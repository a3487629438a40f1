// PLACEHOLDER: replaced by the voxelizer implementation.
#include "lucent/voxelize.h"
#include "lucent/errors.h"
namespace lucent {
GridSpec fit_grid(const MeshView&, const VoxelizeParams&) { throw Error("voxelize: not implemented yet"); }
SolidGrid voxelize(const MeshView&, const VoxelizeParams&, Interrupter*) { throw Error("voxelize: not implemented yet"); }
SolidGrid voxelize_on(const MeshView&, const GridSpec&, InsideTest, Interrupter*) { throw Error("voxelize: not implemented yet"); }
}
