// File formats (io.h): OpenVDB grids in and out, OpenEXR images out.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "lucent/io.h"

namespace lucent::bindings {

namespace {
// Bytes from a file (a .vdb's grid name) as str, undecodable bytes as \xNN escapes: pybind11's
// std::string cast raised UnicodeDecodeError for a damaged name.
py::str text_from(const std::string& bytes) {
  PyObject* s = PyUnicode_DecodeUTF8(bytes.data(), Py_ssize_t(bytes.size()), "backslashreplace");
  if (!s) throw py::error_already_set();  // MemoryError only
  return py::reinterpret_steal<py::str>(s);
}
}  // namespace

void bind_io(py::module_& m) {
  m.def(
      "list_vdb_grids",
      [](const std::string& path, py::object progress) {
        PyInterrupter intr(progress);
        std::vector<io::VdbGridInfo> l = run_released(intr, [&] { return io::list_vdb_grids(path, &intr); });
        py::list out;
        for (auto& g : l) {
          py::dict d;
          d["name"] = text_from(g.name);  // the file's bytes: maybe not UTF-8
          d["value_type"] = g.value_type;
          d["channels"] = g.channels;
          out.append(d);
        }
        return out;
      },
      py::arg("path"), py::arg("progress") = py::none(),
      "The grids of a .vdb file: list of {'name', 'value_type', 'channels' (0: unsupported)}. Read in a child\n"
      "process with limits (docs/reliability.md): OSError for a damaged file; progress may cancel.");

  m.def(
      "read_vdb",
      [](const std::string& path, const std::string& name, std::optional<double> max_bytes, py::object progress) {
        std::size_t budget = std::size_t(1) << 30;
        if (max_bytes) {
          budget = bytes_from_double(*max_bytes, "max_bytes");
        }
        PyInterrupter intr(progress);
        io::VdbDense g = run_released(intr, [&] { return io::read_vdb_grid(path, name, budget, &intr); });
        py::dict out;
        out["name"] = text_from(g.name);
        out["data"] = make_field(std::move(g.data), g.dims, g.channels);
        out["index_to_local"] = mat4_to_numpy(g.index_to_local);
        out["background"] = g.background;
        return out;
      },
      py::arg("path"), py::arg("name") = "", py::arg("max_bytes") = py::none(), py::arg("progress") = py::none(),
      R"doc(Read one float/double/vec3 grid of a .vdb file (the first one when name is '') as a dense
array over its active bounding box: {'name', 'data' float32 (nx,ny,nz[,3]), 'index_to_local' (4,4)
row-major (dense index = voxel centre -> grid space), 'background'}. OSError for an unreadable file,
ValueError for a missing grid, wrong type, frustum transform or empty grid, MemoryError over max_bytes.
The file is read by a separate reader process with a memory limit and a deadline, so a damaged or
hostile file gives OSError and cannot harm this process (docs/reliability.md); progress(fraction)
-> True cancels.)doc");

  m.def(
      "write_vdb",
      [](const std::string& path, py::dict grids, py::handle origin, double voxel_size) {
        GridSpec spec;
        spec.origin = to_vec3(origin, "origin");
        require(std::isfinite(voxel_size) && voxel_size > 0, "voxel_size must be finite and > 0");
        spec.voxel_size = voxel_size;
        std::vector<FloatArray> keep;
        std::vector<io::VdbGrid> list;
        bool first = true;
        for (auto item : grids) {
          auto a = as_float(item.second, "grid");
          glm::ivec3 dims;
          int channels;
          field_shape(a, "grid", dims, channels);
          require(channels == 1 || channels == 3, "a VDB grid must have 1 or 3 channels");
          if (first) spec.dims = dims;
          require(dims == spec.dims, "all grids must share one shape");
          first = false;
          keep.push_back(a);
          list.push_back({std::string(py::str(item.first)), channels, keep.back().data()});
        }
        require(!list.empty(), "write_vdb needs at least one grid");
        py::gil_scoped_release release;
        io::write_vdb(path, spec, list);
      },
      py::arg("path"), py::arg("grids"), py::arg("origin"), py::arg("voxel_size"),
      "Write {name: (nx,ny,nz[,3]) float array} as OpenVDB grids placed at origin with voxel_size (metres).");
  m.def(
      "write_exr",
      [](const std::string& path, py::handle image) {
        auto a = as_float(image, "image");
        require(a.ndim() == 3 && a.shape(2) == 4, "image must have shape (height, width, 4)");
        int h = static_cast<int>(a.shape(0)), w = static_cast<int>(a.shape(1));
        const float* d = a.data();
        py::gil_scoped_release release;
        io::write_exr(path, w, h, d);
      },
      py::arg("path"), py::arg("image"),
      "Write a (height, width, 4) float RGBA image as OpenEXR (row 0 at the bottom).");
}

}  // namespace lucent::bindings
