// The bind_* functions, one per area, that module.cpp calls in order (types before their users).
#pragma once

#include <pybind11/pybind11.h>

namespace lucent::bindings {

void bind_errors(pybind11::module_& m);     // bind_errors.cpp
void bind_params(pybind11::module_& m);     // bind_params.cpp: Model, Backend, Light, Medium, BakeParams
void bind_grid(pybind11::module_& m);       // bind_voxelize.cpp: Grid
void bind_voxelize(pybind11::module_& m);   // bind_voxelize.cpp: voxelize
void bind_paths(pybind11::module_& m);      // bind_paths.cpp
void bind_radiance(pybind11::module_& m);   // bind_rsm.cpp: Fresnel, sample_points
void bind_rsm(pybind11::module_& m);        // bind_rsm.cpp: render_rsm
void bind_rsm_batch(pybind11::module_& m);  // bind_rsm_batch.cpp: render_rsm_batch
void bind_media(pybind11::module_& m);      // bind_media.cpp: media helpers
void bind_bake(pybind11::module_& m);       // bind_bake.cpp: MediumSource, bake
void bind_io(pybind11::module_& m);         // bind_io.cpp
void bind_model(pybind11::module_& m);      // bind_model.cpp
void bind_gpu(pybind11::module_& m);        // bind_gpu.cpp
void bind_texture(pybind11::module_& m);    // bind_texture.cpp: pad_grid, slice_atlas, pack_slices, write_exr_half
void bind_uv_raster(pybind11::module_& m);  // bind_uv_raster.cpp: rasterize_uv, fill_seams
void bind_workspace(pybind11::module_& m);  // bind_workspace.cpp: BakeWorkspace
void bind_digest(pybind11::module_& m);     // bind_digest.cpp: Digest

}  // namespace lucent::bindings
