// The batched reflective shadow maps (rsm_batch.h): every light's map in one call.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <string>
#include <vector>

#include "bindings.h"
#include "convert.h"
#include "lucent/rsm_batch.h"

namespace lucent::bindings {

void bind_rsm_batch(py::module_& m) {
  m.def(
      "render_rsm_batch",
      [](py::handle vertices, py::handle triangles, py::handle lights_obj, py::handle origin, double voxel_size,
         std::array<int, 3> dims, int factor, int threads) {
        auto v = as_float(vertices, "vertices");
        auto t = as_index(triangles, "triangles");
        MeshView mesh = mesh_view(v, t);
        require(py::isinstance<py::sequence>(lights_obj) && !py::isinstance<py::str>(lights_obj),
                "lights must be a list of Light or dict, got " + type_name(lights_obj));
        std::vector<Light> lights;
        for (auto l : py::reinterpret_borrow<py::sequence>(lights_obj))
          lights.push_back(light_from(l, "lights[" + std::to_string(lights.size()) + "]"));
        GridSpec spec = spec_from(origin, voxel_size, {dims[0], dims[1], dims[2]});
        RsmParams p;
        p.factor = factor;
        p.threads = threads_from(threads, "threads");
        std::vector<std::vector<RsmTexel>> maps;
        {
          py::gil_scoped_release release;
          validate_mesh(mesh);
          maps = render_rsm_batch(mesh, lights, spec, p);
        }
        py::list out;
        for (const auto& texels : maps) out.append(texels_dict(texels));
        return out;
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("lights"), py::arg("origin"), py::arg("voxel_size"),
      py::arg("dims"), py::arg("factor") = 2, py::arg("threads") = 0,
      "Reflective shadow maps of the mesh from every light at once (the views share one triangle set-up and one\n"
      "parallel region): a list with one dict per light, each exactly render_rsm's for that light.");
}

}  // namespace lucent::bindings
