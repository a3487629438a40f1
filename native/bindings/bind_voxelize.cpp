// Grid (SolidGrid) and voxelize (voxelize.h).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "lucent/voxelize.h"

namespace lucent::bindings {

void bind_grid(py::module_& m) {
  py::class_<SolidGrid>(m, "Grid", "A solid voxel grid. Voxel (i,j,k) spans origin + [i,i+1)*voxel_size.")
      .def_property_readonly(
          "solid", [](const SolidGrid& g) { return make_flags(g.solid, g.spec.dims); },
          "bool (nx,ny,nz): voxel centre inside the mesh")
      .def_property_readonly(
          "surface", [](const SolidGrid& g) { return make_flags(g.surface, g.spec.dims); },
          "bool (nx,ny,nz): voxels that a triangle passes through (centre inside or not)")
      .def_property_readonly(
          "origin",
          [](const SolidGrid& g) {
            py::array_t<double> o(3);
            for (int i = 0; i < 3; ++i) o.mutable_data()[i] = g.spec.origin[i];
            return o;
          },
          "(3,) world-space corner of voxel (0,0,0), metres")
      .def_property_readonly(
          "voxel_size", [](const SolidGrid& g) { return g.spec.voxel_size; }, "metres")
      .def_property_readonly(
          "shape", [](const SolidGrid& g) { return py::make_tuple(g.spec.dims.x, g.spec.dims.y, g.spec.dims.z); })
      .def_property_readonly(
          "closed", [](const SolidGrid& g) { return g.closed; },
          "the mesh was closed (every edge shared by two triangles)")
      .def_property_readonly(
          "inside_test", [](const SolidGrid& g) { return inside_name(g.used); },
          "'parity', 'vote' or 'winding': the test that was used")
      .def_property_readonly(
          "ambiguous", [](const SolidGrid& g) { return g.ambiguous; },
          "'vote' only: voxels the three-axis vote left tied, decided by winding number")
      .def("__repr__", [](const SolidGrid& g) {
        return "<lucent_native.Grid " + std::to_string(g.spec.dims.x) + "x" + std::to_string(g.spec.dims.y) + "x" +
               std::to_string(g.spec.dims.z) + " voxel_size=" + std::to_string(g.spec.voxel_size) + ">";
      });
}

void bind_voxelize(py::module_& m) {
  m.def(
      "voxelize",
      [](py::handle vertices, py::handle triangles, int resolution, std::optional<double> voxel_size, double margin,
         const std::string& inside, std::optional<double> memory_budget, py::object progress) {
        auto v = as_float(vertices, "vertices");
        auto t = as_index(triangles, "triangles");
        MeshView mesh = mesh_view(v, t);
        VoxelizeParams p;
        p.resolution = resolution;
        if (voxel_size) {
          require(std::isfinite(*voxel_size) && *voxel_size > 0, "voxel_size must be finite and > 0");
          p.voxel_size = *voxel_size;
        }
        p.margin = margin;
        p.inside = parse_inside(inside);
        if (memory_budget) {
          p.memory_budget = bytes_from_double(*memory_budget, "memory_budget");
        }
        PyInterrupter intr(progress);
        return run_released(intr, [&] { return voxelize(mesh, p, &intr); });
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("resolution") = 64, py::arg("voxel_size") = py::none(),
      py::arg("margin") = 1.0, py::arg("inside") = "auto", py::arg("memory_budget") = py::none(),
      py::arg("progress") = py::none(),
      R"doc(Solid-voxelize a triangle mesh on a grid fitted to its bounds.

vertices: float (V,3) world-space positions, metres. triangles: int (T,3) vertex indices.
resolution: voxels along the longest axis (4 to 2048), used when voxel_size is None.
voxel_size: metres; overrides resolution. margin: empty voxels on every side.
inside: 'auto' (parity for closed meshes, 'vote' otherwise), 'parity' (z columns), 'vote' (parity
  along x, y and z, majority of the even columns, winding number where tied), 'winding' (generalized
  winding number >= 0.5 at every centre: robust, slow). See docs/voxelization.md.
Grid.solid: voxel centre inside; Grid.surface: voxels a triangle passes through.
memory_budget: bytes; a larger grid raises MemoryError before allocating.
progress: optional callable(fraction) -> bool; returning True cancels (raises Cancelled).
Returns a Grid. Raises ValueError for NaN/Inf, bad indices, empty or zero-extent meshes.)doc");
}

}  // namespace lucent::bindings
