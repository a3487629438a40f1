// Heterogeneous media helpers (issue 5): surface map, carried vertex attributes, rest-pose material
// coordinates, affine grid sampling and voxelizing an inclusion on a given grid. The bake evaluates
// MediumSource with the same functions (medium_source.h); these stay for tests, exports and scripts.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "lucent/grid_sample.h"
#include "lucent/material_coords.h"
#include "lucent/surface_field.h"
#include "lucent/voxelize.h"

namespace lucent::bindings {

void bind_media(py::module_& m) {
  m.def(
      "material_coords",
      [](py::handle vertices, py::handle triangles, py::handle rest_vertices, py::handle origin, double voxel_size,
         py::handle mask_obj, py::object progress) {
        auto v = as_float(vertices, "vertices");
        auto t = as_index(triangles, "triangles");
        MeshView mesh = mesh_view(v, t);
        auto r = as_float(rest_vertices, "rest_vertices");
        require(r.ndim() == 2 && r.shape(0) == v.shape(0) && r.shape(1) == 3,
                "rest_vertices must have the shape of vertices (V,3)");
        GridSpec spec = spec_from(origin, voxel_size, mask_dims(mask_obj));
        auto mask = mask_from(mask_obj, spec.dims, "mask");
        std::vector<float> coords;
        std::vector<std::int32_t> tri;
        PyInterrupter intr(progress);
        run_released(intr, [&] {
          SurfaceMap map = map_to_surface(mesh, spec, mask.data(), &intr);
          coords = material_coords(mesh, r.data(), map, spec, &intr);
          tri = std::move(map.triangle);
          return 0;
        });
        py::dict out;
        out["coords"] = make_field(std::move(coords), spec.dims, 3);
        py::array_t<std::int32_t> ta({spec.dims.x, spec.dims.y, spec.dims.z});
        std::memcpy(ta.mutable_data(), tri.data(), tri.size() * sizeof(std::int32_t));
        out["triangle"] = ta;
        return out;
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("rest_vertices"), py::arg("origin"), py::arg("voxel_size"),
      py::arg("mask"), py::arg("progress") = py::none(),
      R"doc(Rest-pose material coordinates of every voxel of a grid (issue 5; material_coords.h).

vertices: float (V,3) deformed positions (the bake's space). triangles: int (T,3).
rest_vertices: float (V,3) rest-pose positions (same topology). origin (3,), voxel_size, mask
(nx,ny,nz) bool: the grid (usually a Grid from voxelize(): solid | surface).
Returns {'coords': float32 (nx,ny,nz,3) rest-space point per voxel (0 outside mask),
'triangle': int32 (nx,ny,nz) the surface triangle each voxel maps through (-1 outside)}.
progress: optional callable(fraction) -> bool; True cancels (Cancelled). MemoryError past the machine's memory.)doc");

  m.def(
      "carry_vertex_field",
      [](py::handle vertices, py::handle triangles, py::handle values_obj, py::handle origin, double voxel_size,
         py::handle mask_obj, float outside, py::object progress) {
        auto v = as_float(vertices, "vertices");
        auto t = as_index(triangles, "triangles");
        MeshView mesh = mesh_view(v, t);
        auto vals = as_float(values_obj, "values");
        require((vals.ndim() == 1 || vals.ndim() == 2) && vals.shape(0) == v.shape(0),
                "values must have shape (V,) or (V,C) with one row per vertex");
        int C = vals.ndim() == 2 ? int(vals.shape(1)) : 1;
        require(C >= 1 && C <= 16, "values must have 1 to 16 channels");
        GridSpec spec = spec_from(origin, voxel_size, mask_dims(mask_obj));
        auto mask = mask_from(mask_obj, spec.dims, "mask");
        std::vector<float> out;
        PyInterrupter intr(progress);
        run_released(intr, [&] {
          SurfaceMap map = map_to_surface(mesh, spec, mask.data(), &intr);
          out = carry_vertex_field(mesh, map, spec, vals.data(), C, outside, &intr);
          return 0;
        });
        return make_field(std::move(out), spec.dims, C);
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("values"), py::arg("origin"), py::arg("voxel_size"),
      py::arg("mask"), py::arg("outside") = 0.f, py::arg("progress") = py::none(),
      R"doc(Carry a per-vertex attribute (V,) or (V,C) into the mask voxels (surface_field.h): surface
voxels take the barycentric value at the closest point of their nearest triangle, interior voxels the
value of their nearest surface voxel. Returns float32 (nx,ny,nz[,C]); `outside` off the mask.
progress: optional callable(fraction) -> bool; True cancels (Cancelled).)doc");

  m.def(
      "sample_grid",
      [](py::handle data_obj, py::handle index_to_world, py::handle points_obj, float background) {
        auto d = as_float(data_obj, "data");
        AffineGrid g;
        field_shape(d, "data", g.dims, g.channels);
        g.data = d.data();
        g.index_to_world = mat4_from(index_to_world, "index_to_world");
        auto p = as_float(points_obj, "points");
        require_rows(p, 3, "points");
        std::size_t n = std::size_t(p.shape(0));
        std::vector<py::ssize_t> shape{py::ssize_t(n)};
        if (g.channels > 1) shape.push_back(g.channels);
        check_budget(double(n) * g.channels * sizeof(float), 0, "sample_grid");
        py::array_t<float> out(shape);
        float* o = out.mutable_data();
        {
          py::gil_scoped_release release;
          sample_affine_grid(g, p.data(), n, background, o);
        }
        return out;
      },
      py::arg("data"), py::arg("index_to_world"), py::arg("points"), py::arg("background") = 0.f,
      R"doc(Trilinear samples of a dense (nx,ny,nz[,C]) grid whose sample (i,j,k) sits at
index_to_world @ (i,j,k,1) ((4,4), row-major, e.g. Volume.matrix_world @ read_vdb()['index_to_local']),
at points (P,3). `background` more than half a voxel outside. Returns float32 (P[,C]).)doc");

  m.def(
      "voxelize_on",
      [](py::handle vertices, py::handle triangles, py::handle origin, double voxel_size, py::handle shape,
         const std::string& inside, bool require_closed) {
        auto v = as_float(vertices, "vertices");
        auto t = as_index(triangles, "triangles");
        MeshView mesh = mesh_view(v, t);
        GridSpec spec = spec_from(origin, voxel_size, dims_from(shape));
        InsideTest it = parse_inside(inside);
        py::gil_scoped_release release;
        SolidGrid g = voxelize_on(mesh, spec, it);
        if (require_closed && !g.closed)
          throw InvalidArgument(
              "the inclusion mesh is not closed (some edge is not shared by exactly two triangles); "
              "an inclusion must be a closed mesh, so that its inside is defined");
        return g;
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("origin"), py::arg("voxel_size"), py::arg("shape"),
      py::arg("inside") = "auto", py::arg("require_closed") = false,
      "Voxelize a mesh on a given grid (e.g. an inclusion on the bake's grid). require_closed: ValueError unless "
      "closed.");
}

}  // namespace lucent::bindings
