// The UV-space texture export's rasterizer (uv_raster.h).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cstring>

#include "bindings.h"
#include "convert.h"

#include "lucent/uv_raster.h"

namespace py = pybind11;

namespace lucent::bindings {

void bind_uv_raster(py::module_& m) {
  m.def(
      "rasterize_uv",
      [](py::handle uv_obj, py::handle values_obj, int size, int seam_rings, py::object progress) {
        FloatArray uv = as_float(uv_obj, "uv");
        FloatArray values = as_float(values_obj, "corner_values");
        require(uv.ndim() == 3 && uv.shape(1) == 3 && uv.shape(2) == 2, "uv must have shape (T, 3, 2)");
        require(values.ndim() == 3 && values.shape(0) == uv.shape(0) && values.shape(1) == 3 && values.shape(2) >= 1,
                "corner_values must have shape (T, 3, C), T as uv");
        require(values.shape(2) <= 64, "corner_values must have 1 to 64 channels");
        require(size >= 1 && size <= 16384, "size must be in 1..16384");
        require(seam_rings >= 0, "seam_rings must be >= 0");
        const int channels = int(values.shape(2));
        // The image and its copy out, the covered flags, and fill_seams' flags and border lists.
        check_budget(double(size) * size * (2.0 * channels * sizeof(float) + 3 + 2 * sizeof(std::size_t)), 0,
                     "rasterize_uv");
        UvImage img;
        PyInterrupter intr(progress);  // Ctrl-C and the callback, between triangles (T * size^2 work)
        run_released(intr, [&] {
          img = rasterize_uv(uv.data(), values.data(), std::size_t(uv.shape(0)), channels, size, &intr);
          fill_seams(img, seam_rings);
          return 0;
        });
        py::array_t<float> out({size, size, channels});
        std::memcpy(out.mutable_data(), img.values.data(), img.values.size() * sizeof(float));
        py::array_t<bool> covered({size, size});
        std::copy(img.covered.begin(), img.covered.end(), covered.mutable_data());
        return py::make_tuple(out, covered);
      },
      py::arg("uv"), py::arg("corner_values"), py::arg("size"), py::arg("seam_rings") = 0,
      py::arg("progress") = py::none(),
      R"doc(Rasterize per-corner values over a UV layout (uv_raster.h). uv: (T,3,2) corner UVs;
corner_values: (T,3,C) values at the same corners; size: image width = height. Texel (row y from
the bottom, column x) samples uv ((x+0.5)/size, (y+0.5)/size) and takes the barycentric value of a
covering triangle (the last where UV islands overlap). seam_rings: rings of uncovered texels that
take their covered 4-neighbours' mean. Returns (values (size, size, C) float32, covered (size, size)
bool: the texels a triangle covers, before seam padding). progress: optional callable(fraction) ->
bool; True cancels (Cancelled). MemoryError past the memory budget.)doc");

  m.def(
      "fill_seams",
      [](py::handle values_obj, py::handle covered_obj, int rings) {
        FloatArray values = as_float(values_obj, "values");
        require(values.ndim() == 3 && values.shape(0) == values.shape(1) && values.shape(2) >= 1,
                "values must have shape (size, size, C)");
        require(values.shape(0) <= 16384 && values.shape(2) <= 64,
                "values must be at most 16384^2 texels of 64 channels");
        require(rings >= 0, "rings must be >= 0");
        // The copy in and out, the flags, and the border lists of fill_seams.
        check_budget(double(values.size()) * 2 * sizeof(float) +
                         double(values.shape(0)) * values.shape(1) * (3 + 2 * sizeof(std::size_t)),
                     0, "fill_seams");
        py::array a = py::array::ensure(covered_obj);
        require(static_cast<bool>(a), "covered must be array-like");
        py::array_t<bool, py::array::c_style | py::array::forcecast> covered = a.attr("astype")("bool");
        require(covered.ndim() == 2 && covered.shape(0) == values.shape(0) && covered.shape(1) == values.shape(1),
                "covered must have shape (size, size)");
        UvImage img;
        img.size = int(values.shape(0));
        img.channels = int(values.shape(2));
        img.values.assign(values.data(), values.data() + values.size());
        img.covered.assign(covered.data(), covered.data() + covered.size());
        {
          py::gil_scoped_release release;
          fill_seams(img, rings);
        }
        py::array_t<float> out({img.size, img.size, img.channels});
        std::memcpy(out.mutable_data(), img.values.data(), img.values.size() * sizeof(float));
        return out;
      },
      py::arg("values"), py::arg("covered"), py::arg("rings") = 2,
      R"doc(Seam padding of a UV-space image (uv_raster.h): `rings` times, each texel not yet filled
(covered: (size, size) bool) with a filled 4-neighbour takes their mean. values: (size, size, C).
Returns a padded float32 copy.)doc");
}

}  // namespace lucent::bindings
