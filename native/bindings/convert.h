// Conversions between Python objects and the core's types, shared by every bind_*.cpp file: array
// checks (shape, dtype, int32 range), typed scalar conversion that names the key and the type it
// got, and the progress/cancel bridge (PyInterrupter) with the GIL released around compute.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "lucent/bake.h"
#include "lucent/errors.h"
#include "lucent/interrupt.h"
#include "lucent/lights.h"
#include "lucent/medium.h"
#include "lucent/mesh.h"
#include "lucent/resources.h"
#include "lucent/rsm.h"
#include "lucent/voxelize.h"

namespace lucent::bindings {

namespace py = pybind11;

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using IntArray = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;
using ByteArray = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;

constexpr float kInf = std::numeric_limits<float>::infinity();

// Progress and cancellation: the calling thread (the only one that polls) takes the GIL at most
// every 50 ms, runs the user's progress callback and checks for Ctrl-C.
class PyInterrupter : public Interrupter {
 public:
  explicit PyInterrupter(py::object callback) : callback_(std::move(callback)) {}
  bool poll(double fraction) override;
  // After the core threw Cancelled: re-raise the Python error that caused it, if any.
  void rethrow_pending();

 private:
  py::object callback_;
  std::chrono::steady_clock::time_point last_{};
  std::unique_ptr<py::error_already_set> pending_;
};

// Runs f with the GIL released; turns Cancelled caused by a Python error back into that error.
template <class F>
auto run_released(PyInterrupter& interrupter, F&& f) {
  try {
    py::gil_scoped_release release;
    return f();
  } catch (const Cancelled&) {
    interrupter.rethrow_pending();
    throw;
  }
}

// Throws InvalidArgument(message) unless ok.
void require(bool ok, const std::string& message);

// Arrays. as_float: any numeric array-like as float32 C order; as_index: integers that fit int32
// (the range against the vertex count is validate_mesh's, once, in the core).
FloatArray as_float(py::handle obj, const char* name);
IntArray as_index(py::handle obj, const char* name);
void require_rows(const py::array& a, py::ssize_t cols, const char* name);
MeshView mesh_view(const FloatArray& v, const IntArray& t);
// A (nx,ny,nz) or (nx,ny,nz,C) field; returns dims and channel count (1..16).
void field_shape(const py::array& a, const char* name, glm::ivec3& dims, int& channels);
// A float array of `shape` that owns `data` (moved in: no copy, and no fresh pages to fault in
// outside the engine's timed region); numpy frees it with the array.
py::array_t<float> owned_array(std::vector<float>&& data, std::vector<py::ssize_t> shape);
// The (nx,ny,nz) or (nx,ny,nz,C) field that owns `data` (owned_array).
py::array_t<float> make_field(std::vector<float>&& data, const glm::ivec3& dims, int channels);
py::array_t<bool> make_flags(const std::vector<std::uint8_t>& flags, const glm::ivec3& dims);
std::vector<std::uint8_t> mask_from(py::handle obj, const glm::ivec3& dims, const char* name);
glm::ivec3 mask_dims(py::handle mask);
GridSpec spec_from(py::handle origin, double voxel_size, const glm::ivec3& dims);
// 3 ints in [1, 4096]; errors name `name`.
glm::ivec3 dims_from(py::handle shape, const std::string& name = "shape");
py::array_t<double> mat4_to_numpy(const glm::dmat4& m);  // row-major (4,4)
glm::dmat4 mat4_from(py::handle obj, const char* name);  // row-major (4,4)

// Typed scalars: ValueError "<key> must be <what>, got <type>" for the wrong Python type.
std::string type_name(py::handle obj);
double to_number(py::handle obj, const std::string& key);
int to_int(py::handle obj, const std::string& key);
bool to_bool(py::handle obj, const std::string& key);
std::string to_string(py::handle obj, const std::string& key);
glm::dvec3 to_vec3(py::handle obj, const std::string& key);
std::array<float, 3> to_rgb(py::handle obj, const std::string& key);  // a number or 3 numbers

// Names <-> enums. Backend and Model accept the bound enum or a string in any case.
Backend to_backend(py::handle obj, const std::string& key);
Model to_model(py::handle obj, const std::string& key);
LightType to_light_type(py::handle obj, const std::string& key);
const char* light_type_name(LightType t);
InsideTest parse_inside(const std::string& s);
const char* inside_name(InsideTest t);

// Sets one keyword of a Light or Medium (ValueError for an unknown key or a wrong type).
void set_light_key(Light& l, const std::string& key, py::handle value);
void set_medium_key(Medium& m, const std::string& key, py::handle value);
// A bound Light / Medium, or (for the standalone functions that always took them) a dict of the
// same keys; 'name' in a dict is ignored. what: how to name it in errors ("lights[2]").
Light light_from(py::handle obj, const std::string& what);
Medium medium_from(py::handle obj, const std::string& what);

py::dict times_dict(const StageTimes& t);
// Shadow-map texels as render_rsm returns them: position, normal, flux (T,3), cos_theta, triangle (T,).
py::dict texels_dict(const std::vector<RsmTexel>& texels);

// A thread count for the core: negative is a ValueError; more than the hardware has is clamped to
// it (libgomp exits the process when it cannot create 40,000 threads) with a RuntimeWarning.
int threads_from(int requested, const std::string& key);

// Wraps every module-level function so that pybind11's "incompatible function arguments" TypeError
// becomes a ValueError naming the argument and what it must be ("voxelize(): resolution must be an
// integer, got str"), or the unknown keyword, missing argument or count (convert_arguments.cpp).
// module.cpp calls it once, after every bind_* function.
void name_argument_errors(py::module_& m);

}  // namespace lucent::bindings
