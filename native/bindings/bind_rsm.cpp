// Reflective shadow maps (rsm.h), Fresnel terms (fresnel.h) and point sampling (radiance.h).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "lucent/fresnel.h"
#include "lucent/lights.h"
#include "lucent/radiance.h"
#include "lucent/rsm.h"

namespace lucent::bindings {

void bind_radiance(py::module_& m) {
  m.def("fresnel_transmittance", &fresnel_transmittance, py::arg("eta"), py::arg("cos_i"),
        "Unpolarized Fresnel transmittance of a dielectric of relative index eta at incidence cosine cos_i.");
  m.def("diffuse_transmittance", &diffuse_transmittance, py::arg("eta"),
        "1 - F_dr(eta), the hemispherically averaged transmittance (Egan-Hilgeman fit, as in Cycles).");
  m.def(
      "sample_points",
      [](py::handle field_obj, py::handle valid_obj, py::handle origin, double voxel_size, py::handle points_obj) {
        auto field = as_float(field_obj, "field");
        glm::ivec3 dims;
        int channels;
        field_shape(field, "field", dims, channels);
        auto valid = mask_from(valid_obj, dims, "valid");
        auto pts = as_float(points_obj, "points");
        require_rows(pts, 3, "points");
        require(std::isfinite(voxel_size) && voxel_size > 0, "voxel_size must be finite and > 0");
        GridSpec spec;
        spec.origin = to_vec3(origin, "origin");
        spec.voxel_size = voxel_size;
        spec.dims = dims;
        std::vector<py::ssize_t> shape{pts.shape(0)};
        if (field.ndim() == 4) shape.push_back(channels);
        py::array_t<float> out(shape);
        const float* f = field.data();
        const float* p = pts.data();
        float* o = out.mutable_data();
        std::size_t n = static_cast<std::size_t>(pts.shape(0));
        py::gil_scoped_release release;
        sample_points(spec, channels, f, valid.data(), p, n, o);
        return out;
      },
      py::arg("field"), py::arg("valid"), py::arg("origin"), py::arg("voxel_size"), py::arg("points"),
      "Trilinear sampling of a voxel field at (N,3) points, drawing only on voxels where valid is True.");
}

void bind_rsm(py::module_& m) {
  m.def(
      "render_rsm",
      [](py::handle vertices, py::handle triangles, py::handle light, py::handle origin, double voxel_size,
         std::array<int, 3> dims, int factor) {
        auto v = as_float(vertices, "vertices");
        auto t = as_index(triangles, "triangles");
        MeshView mesh = mesh_view(v, t);
        Light l = light_from(light, "light");
        GridSpec spec = spec_from(origin, voxel_size, {dims[0], dims[1], dims[2]});
        RsmParams p;
        p.factor = factor;
        std::vector<RsmTexel> texels;
        {
          py::gil_scoped_release release;
          validate_mesh(mesh);
          texels = render_rsm(mesh, l, spec, p);
        }
        return texels_dict(texels);
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("light"), py::arg("origin"), py::arg("voxel_size"),
      py::arg("dims"), py::arg("factor") = 2,
      "Reflective shadow map of the mesh from one light: dict of position (T,3) metres, normal (T,3) facing the "
      "light,\n"
      "flux (T,3) W, cos_theta (T,) and triangle (T,) per lit texel, in a fixed order.");
}

}  // namespace lucent::bindings
