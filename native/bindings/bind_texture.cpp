// The radiance grid as a texture (issue 10): padding, the z-slice atlas and the half-float EXR
// writer (grid_pad.h, slice_atlas.h, io.h).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstring>
#include <string>

#include "bindings.h"
#include "convert.h"

#include "lucent/errors.h"
#include "lucent/grid_pad.h"
#include "lucent/io.h"
#include "lucent/slice_atlas.h"

namespace py = pybind11;

namespace lucent::bindings {

namespace {

py::dict layout_dict(const SliceAtlas& a) {
  py::dict d;
  d["dims"] = py::make_tuple(a.dims.x, a.dims.y, a.dims.z);
  d["border"] = a.border;
  d["tile_width"] = a.tile_width;
  d["tile_height"] = a.tile_height;
  d["columns"] = a.columns;
  d["rows"] = a.rows;
  d["width"] = a.width;
  d["height"] = a.height;
  return d;
}

io::ExrCompression parse_compression(const std::string& s) {
  if (s == "zip") return io::ExrCompression::Zip;
  if (s == "piz") return io::ExrCompression::Piz;
  if (s == "none") return io::ExrCompression::None;
  throw InvalidArgument("compression must be 'zip', 'piz' or 'none', got '" + s + "'");
}

}  // namespace

void bind_texture(py::module_& m) {
  m.def(
      "pad_grid",
      [](py::handle volume_obj, py::handle mask_obj, int rings) {
        FloatArray volume = as_float(volume_obj, "volume");
        glm::ivec3 dims;
        int channels = 1;
        field_shape(volume, "volume", dims, channels);
        std::vector<std::uint8_t> mask = mask_from(mask_obj, dims, "mask");
        GridSpec spec;
        spec.dims = dims;
        // The padded copy and pad_grid's per-voxel work arrays (four masks).
        check_budget(double(spec.count()) * (4.0 * channels + 4.0), 0, "pad_grid");
        std::vector<float> out(spec.count() * static_cast<std::size_t>(channels));
        {
          py::gil_scoped_release release;
          pad_grid_into(spec, channels, volume.data(), mask.data(), rings, out.data());
        }
        return make_field(std::move(out), dims, channels);
      },
      py::arg("volume"), py::arg("mask"), py::arg("rings") = 1,
      R"doc(Pad a grid outward from its medium (grid_pad.h): every empty voxel within `rings`
26-neighbour steps of mask takes the value of its nearest filled voxel (ties: lowest index), so
trilinear lookups at the surface never mix in the empty outside. volume: (nx,ny,nz[,C]) float32;
mask: (nx,ny,nz) bool, True = medium. Returns a padded float32 copy of volume's shape.)doc");

  m.def(
      "slice_atlas",
      [](py::handle dims, int border, int max_size) {
        // dims_from, not py::sequence casts: "abc" or (1.5, 2, 3) were pybind11 cast errors (issue 17).
        return layout_dict(slice_atlas_layout(dims_from(dims, "dims"), border, max_size));
      },
      py::arg("dims"), py::arg("border") = 1, py::arg("max_size") = 16384,
      R"doc(The z-slice atlas layout of slice_atlas.h for a grid of dims (nx, ny, nz): dict with dims,
border, tile_width, tile_height, columns, rows, width, height. MemoryError when it does not fit max_size,
ValueError for a border outside [0, 16] (only the GPU filter's one texel needs a border).)doc");

  m.def(
      "pack_slices",
      [](py::handle volume_obj, int border, int max_size) {
        FloatArray volume = as_float(volume_obj, "volume");
        glm::ivec3 dims;
        int channels = 1;
        field_shape(volume, "volume", dims, channels);
        require(channels == 1 || channels == 3, "volume must have 1 or 3 channels");
        SliceAtlas a = slice_atlas_layout(dims, border, max_size);
        // The atlas is height x width RGBA float32: a wide border makes it far larger than the grid.
        check_budget(16.0 * a.height * a.width, 0, "pack_slices: the atlas");
        py::array_t<float> out({a.height, a.width, 4});
        float* dst = out.mutable_data();
        {
          py::gil_scoped_release release;
          pack_slices(a, channels, volume.data(), dst);
        }
        return py::make_tuple(out, layout_dict(a));
      },
      py::arg("volume"), py::arg("border") = 1, py::arg("max_size") = 16384,
      R"doc(Pack a (nx,ny,nz[,C]) grid (C = 1 or 3) into a 2D atlas of z-slices (slice_atlas.h gives the
exact texel mapping). Returns (rgba (height, width, 4) float32, row 0 at the bottom as Blender's
Image.pixels, alpha 1; layout dict as slice_atlas()).)doc");

  m.def(
      "write_exr_half",
      [](const std::string& path, py::handle rgba_obj, const std::string& compression) {
        FloatArray rgba = as_float(rgba_obj, "rgba");
        require(rgba.ndim() == 3 && rgba.shape(2) == 4, "rgba must have shape (height, width, 4)");
        io::ExrCompression c = parse_compression(compression);
        py::gil_scoped_release release;
        io::write_exr_half(path, static_cast<int>(rgba.shape(1)), static_cast<int>(rgba.shape(0)), rgba.data(), c);
      },
      py::arg("path"), py::arg("rgba"), py::arg("compression") = "zip",
      R"doc(Write a (height, width, 4) image, row 0 at the bottom, as a half-float OpenEXR file with
'zip' (default), 'piz' or 'none' compression. Values must be finite; they are clamped to +-65504.)doc");
}

}  // namespace lucent::bindings
