// lucent_native: the Python module. The bindings are split by area (bind_*.cpp, declared in
// bindings.h); convert.h holds what they share. They validate shapes and types, release the GIL
// around compute and map the core's typed errors onto Python exceptions (bind_errors.cpp). The
// typed stub lucent_native.pyi (next to this folder) names every public attribute.
#include <pybind11/pybind11.h>

#include "bindings.h"
#include "convert.h"

PYBIND11_MODULE(lucent_native, m) {
  using namespace lucent::bindings;
  m.doc() = "Lucent: real-time heterogeneous translucency by shortest optical paths (Ozawa et al. 2016).";
  m.attr("__version__") = "0.1.0";
  bind_errors(m);
  bind_params(m);
  bind_grid(m);
  bind_voxelize(m);
  bind_paths(m);
  bind_radiance(m);
  bind_rsm(m);
  bind_rsm_batch(m);
  bind_media(m);
  bind_bake(m);
  bind_io(m);
  bind_model(m);
  bind_gpu(m);
  bind_texture(m);
  bind_uv_raster(m);
  bind_workspace(m);
  bind_digest(m);
  name_argument_errors(m);  // last: it wraps the functions bound above
}
