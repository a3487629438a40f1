// shortest_paths (shortest_paths.h) on the backend the core picks (engine.h).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "lucent/engine.h"
#include "lucent/shortest_paths.h"

namespace lucent::bindings {

void bind_paths(py::module_& m) {
  m.def(
      "shortest_paths",
      [](py::handle sigma_obj, py::handle seeds_obj, double voxel_size, int connectivity, py::handle mask_obj,
         float cutoff, const std::string& backend, int threads, py::object progress) {
        auto sigma = as_float(sigma_obj, "sigma");
        auto seeds = as_float(seeds_obj, "seeds");
        glm::ivec3 dims;
        int channels;
        field_shape(sigma, "sigma", dims, channels);
        require(seeds.ndim() == sigma.ndim(), "seeds must have the same shape as sigma");
        for (int d = 0; d < sigma.ndim(); ++d)
          require(seeds.shape(d) == sigma.shape(d), "seeds must have the same shape as sigma");
        std::vector<std::uint8_t> mask;
        if (!mask_obj.is_none()) mask = mask_from(mask_obj, dims, "mask");
        PathParams p;
        p.connectivity = connectivity;
        p.cutoff = cutoff;
        p.threads = threads_from(threads, "threads");
        Backend b = to_backend(py::str(backend), "backend");
        std::vector<py::ssize_t> shape(sigma.shape(), sigma.shape() + sigma.ndim());
        py::array_t<float> out(shape);
        float* o = out.mutable_data();
        const float* s = sigma.data();
        const float* q = seeds.data();
        const std::uint8_t* mk = mask.empty() ? nullptr : mask.data();
        PyInterrupter intr(progress);
        run_released(intr, [&] {
          engine::shortest_paths(b, dims, channels, s, q, mk, voxel_size, p, o, &intr);
          return 0;
        });
        return out;
      },
      py::arg("sigma"), py::arg("seeds"), py::arg("voxel_size"), py::arg("connectivity") = 26,
      py::arg("mask") = py::none(), py::arg("cutoff") = kInf, py::arg("backend") = "cpu", py::arg("threads") = 0,
      py::arg("progress") = py::none(),
      R"doc(Multi-source shortest optical paths on the voxel grid (exact, per channel).

sigma: float (nx,ny,nz) or (nx,ny,nz,C) extinction, 1/m, finite and >= 0.
seeds: same shape; initial values (may be negative), +inf where there is no source.
voxel_size: metres. connectivity: 6, 18 or 26. mask: bool (nx,ny,nz) of voxels that may be entered.
An edge a-b costs |offset| * voxel_size * (sigma_a + sigma_b) / 2.
cutoff: path values past it are not propagated (left +inf).
Returns float32 of sigma's shape; +inf where unreachable.)doc");
}

}  // namespace lucent::bindings
