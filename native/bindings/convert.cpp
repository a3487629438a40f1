// Conversions shared by the bind_*.cpp files (see convert.h).
#include "convert.h"

#include <cctype>
#include <cmath>
#include <cstring>

namespace lucent::bindings {

bool PyInterrupter::poll(double fraction) {
  auto now = std::chrono::steady_clock::now();
  if (now - last_ < std::chrono::milliseconds(50) && fraction < 1.0) return false;
  last_ = now;
  py::gil_scoped_acquire gil;
  if (PyErr_CheckSignals() != 0) {
    pending_ = std::make_unique<py::error_already_set>();
    return true;
  }
  if (!callback_.is_none()) {
    try {
      py::object r = callback_(fraction);
      if (r.is_none()) return false;
      // True/False (or numpy's bool_) only: anything else is a mistake worth naming, not a
      // pybind11 cast error ("Unable to cast Python instance...") nor a truthiness guess.
      if (PyBool_Check(r.ptr())) return r.ptr() == Py_True;
      py::array a = py::array::ensure(r);
      if (a && a.ndim() == 0 && a.dtype().kind() == 'b') return a.cast<bool>();
      PyErr_SetString(PyExc_ValueError,
                      ("the progress callback must return None or a bool, got " + type_name(r)).c_str());
      pending_ = std::make_unique<py::error_already_set>();
      return true;
    } catch (py::error_already_set& e) {
      // The callback's own exception, kept as it is. A new error_already_set here would find the
      // indicator already fetched by e ("called while Python error indicator not set", issue 17).
      pending_ = std::make_unique<py::error_already_set>(std::move(e));
      return true;
    }
  }
  return false;
}

void PyInterrupter::rethrow_pending() {
  if (pending_) {
    auto e = std::move(pending_);
    throw *e;
  }
}

void require(bool ok, const std::string& message) {
  if (!ok) throw InvalidArgument(message);
}

FloatArray as_float(py::handle obj, const char* name) {
  if (obj.is_none()) throw InvalidArgument(std::string(name) + " must be an array, not None");
  py::array a = py::array::ensure(obj);
  require(static_cast<bool>(a), std::string(name) + " must be array-like");
  require(a.dtype().kind() == 'f' || a.dtype().kind() == 'i' || a.dtype().kind() == 'u' || a.dtype().kind() == 'b',
          std::string(name) + " must hold numbers, got dtype " + std::string(py::str(a.dtype())));
  return FloatArray::ensure(a);
}

IntArray as_index(py::handle obj, const char* name) {
  py::array a = py::array::ensure(obj);
  require(static_cast<bool>(a), std::string(name) + " must be array-like");
  require(a.dtype().kind() == 'i' || a.dtype().kind() == 'u',
          std::string(name) + " must hold integers, got dtype " + std::string(py::str(a.dtype())));
  if (a.size() > 0) {
    // Reject values that do not fit int32 before the cast can wrap them.
    py::array as64 = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
    auto* p = static_cast<const std::int64_t*>(as64.data());
    // Test first, build the message only on failure (a string per index cost ~30 ms on 600k indices).
    for (py::ssize_t i = 0; i < as64.size(); ++i)
      if (p[i] < std::numeric_limits<std::int32_t>::min() || p[i] > std::numeric_limits<std::int32_t>::max())
        throw InvalidArgument(std::string(name) + " has an index that does not fit int32");
  }
  return IntArray::ensure(a);
}

void require_rows(const py::array& a, py::ssize_t cols, const char* name) {
  require(a.ndim() == 2 && a.shape(1) == cols,
          std::string(name) + " must have shape (N, " + std::to_string(cols) + ")");
}

MeshView mesh_view(const FloatArray& v, const IntArray& t) {
  require_rows(v, 3, "vertices");
  require_rows(t, 3, "triangles");
  MeshView m;
  m.vertices = v.data();
  m.num_vertices = v.shape(0);
  m.triangles = t.data();
  m.num_triangles = t.shape(0);
  return m;
}

// A (nx,ny,nz) or (nx,ny,nz,C) field; returns dims and channel count.
void field_shape(const py::array& a, const char* name, glm::ivec3& dims, int& channels) {
  require(a.ndim() == 3 || a.ndim() == 4, std::string(name) + " must have shape (nx,ny,nz) or (nx,ny,nz,C)");
  for (int d = 0; d < 3; ++d) {
    require(a.shape(d) >= 1 && a.shape(d) <= std::numeric_limits<int>::max(),
            std::string(name) + " has a bad dimension");
    dims[d] = static_cast<int>(a.shape(d));
  }
  channels = a.ndim() == 4 ? static_cast<int>(a.shape(3)) : 1;
  require(channels >= 1 && channels <= 16, std::string(name) + " must have 1 to 16 channels");
}

py::array_t<float> owned_array(std::vector<float>&& data, std::vector<py::ssize_t> shape) {
  py::ssize_t n = 1;
  for (py::ssize_t d : shape) n *= d;
  require(data.size() == std::size_t(n), "internal: a result has the wrong size");
  if (data.empty()) return py::array_t<float>(shape);  // data() may be null
  auto* owned = new std::vector<float>(std::move(data));
  py::capsule free_with_array(owned, [](void* p) { delete static_cast<std::vector<float>*>(p); });
  return py::array_t<float>(shape, owned->data(), free_with_array);
}

py::array_t<float> make_field(std::vector<float>&& data, const glm::ivec3& dims, int channels) {
  std::vector<py::ssize_t> shape{dims.x, dims.y, dims.z};
  if (channels > 1) shape.push_back(channels);
  return owned_array(std::move(data), std::move(shape));
}

py::array_t<bool> make_flags(const std::vector<std::uint8_t>& flags, const glm::ivec3& dims) {
  py::array_t<bool> out({dims.x, dims.y, dims.z});
  auto* p = out.mutable_data();
  for (std::size_t i = 0; i < flags.size(); ++i) p[i] = flags[i] != 0;
  return out;
}

std::vector<std::uint8_t> mask_from(py::handle obj, const glm::ivec3& dims, const char* name) {
  py::array a = py::array::ensure(obj);
  require(static_cast<bool>(a), std::string(name) + " must be array-like");
  require(a.ndim() == 3 && a.shape(0) == dims.x && a.shape(1) == dims.y && a.shape(2) == dims.z,
          std::string(name) + " must have shape (nx,ny,nz) matching sigma");
  const char kind = a.dtype().kind();
  require(kind == 'b' || kind == 'i' || kind == 'u' || kind == 'f',
          std::string(name) + " must hold bools or numbers, got dtype " + std::string(py::str(a.dtype())));
  // As bool first: a float mask of 0.5 is True, not the byte 0 a cast to uint8 would make it.
  py::array_t<bool, py::array::c_style | py::array::forcecast> b = a.attr("astype")("bool");
  require(static_cast<bool>(b), std::string(name) + " cannot be read as bools");
  std::vector<std::uint8_t> m(std::size_t(b.size()));
  const bool* p = b.data();
  for (std::size_t i = 0; i < m.size(); ++i) m[i] = p[i] ? 1 : 0;
  return m;
}

InsideTest parse_inside(const std::string& s) {
  if (s == "auto") return InsideTest::Auto;
  if (s == "parity") return InsideTest::Parity;
  if (s == "winding") return InsideTest::WindingNumber;
  if (s == "vote") return InsideTest::Vote;
  throw InvalidArgument("inside must be 'auto', 'parity', 'winding' or 'vote', got '" + s + "'");
}

const char* inside_name(InsideTest t) {
  switch (t) {
    case InsideTest::Parity: return "parity";
    case InsideTest::WindingNumber: return "winding";
    case InsideTest::Vote: return "vote";
    default: return "auto";
  }
}

GridSpec spec_from(py::handle origin, double voxel_size, const glm::ivec3& dims) {
  GridSpec s;
  s.origin = to_vec3(origin, "origin");
  require(std::isfinite(voxel_size) && voxel_size > 0, "voxel_size must be finite and > 0");
  s.voxel_size = voxel_size;
  s.dims = dims;
  return s;
}

glm::ivec3 dims_from(py::handle shape, const std::string& name) {
  require(py::isinstance<py::sequence>(shape) && !PyUnicode_Check(shape.ptr()) && !PyBytes_Check(shape.ptr()),
          name + " must be (nx, ny, nz), got " + type_name(shape));
  py::sequence t = py::reinterpret_borrow<py::sequence>(shape);
  require(t.size() == 3, name + " must be (nx, ny, nz)");
  glm::ivec3 d;
  for (int i = 0; i < 3; ++i) {
    d[i] = to_int(t[i], name + "[" + std::to_string(i) + "]");
    require(d[i] >= 1 && d[i] <= 4096, name + " entries must be in [1, 4096]");
  }
  return d;
}

glm::ivec3 mask_dims(py::handle mask) {
  py::array a = py::array::ensure(mask);
  require(static_cast<bool>(a) && a.ndim() == 3, "mask must be a (nx,ny,nz) array");
  return {int(a.shape(0)), int(a.shape(1)), int(a.shape(2))};
}

py::array_t<double> mat4_to_numpy(const glm::dmat4& m) {  // row-major (4,4): out[r][c] = m[c][r]
  py::array_t<double> out({4, 4});
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out.mutable_data()[4 * r + c] = m[c][r];
  return out;
}

glm::dmat4 mat4_from(py::handle obj, const char* name) {
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  require(static_cast<bool>(a) && a.ndim() == 2 && a.shape(0) == 4 && a.shape(1) == 4,
          std::string(name) + " must be a (4,4) matrix");
  glm::dmat4 m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m[c][r] = a.data()[4 * r + c];
  return m;
}
// ---------------------------------------------------------------------------------------------
// Typed scalars.
std::string type_name(py::handle obj) { return py::str(py::type::handle_of(obj).attr("__name__")); }

namespace {
bool is_text(py::handle obj) { return PyUnicode_Check(obj.ptr()) || PyBytes_Check(obj.ptr()); }
[[noreturn]] void wrong_type(const std::string& key, const char* what, py::handle obj) {
  throw InvalidArgument(key + " must be " + what + ", got " + type_name(obj));
}
}  // namespace

double to_number(py::handle obj, const std::string& key) {
  if (obj.is_none() || is_text(obj) || !PyNumber_Check(obj.ptr()) || PyComplex_Check(obj.ptr()))
    wrong_type(key, "a number", obj);
  py::array a = py::array::ensure(obj);
  if (a && a.ndim() != 0) wrong_type(key, "a number", obj);
  try {
    return obj.cast<double>();
  } catch (const py::cast_error&) {
    wrong_type(key, "a number", obj);
  }
}

int to_int(py::handle obj, const std::string& key) {
  // Integers only (Python int, numpy integer, bool): 7.5 would be silently truncated.
  if (obj.is_none() || is_text(obj) || PyFloat_Check(obj.ptr()) || !PyIndex_Check(obj.ptr()))
    wrong_type(key, "an integer", obj);
  // PyNumber_Index then the overflow-reporting conversion: 2**70 is out of range, not a cast error.
  py::object index = py::reinterpret_steal<py::object>(PyNumber_Index(obj.ptr()));
  if (!index) {
    // An ndarray has __index__ but refuses unless it is an integer scalar: numpy's TypeError "only
    // integer scalar arrays can be converted to a scalar index" named neither key nor type (fuzz).
    if (!PyErr_ExceptionMatches(PyExc_TypeError)) throw py::error_already_set();
    PyErr_Clear();
    wrong_type(key, "an integer", obj);
  }
  int overflow = 0;
  long long v = PyLong_AsLongLongAndOverflow(index.ptr(), &overflow);
  if (v == -1 && PyErr_Occurred()) throw py::error_already_set();
  if (overflow != 0 || v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
    throw InvalidArgument(key + " is out of the int range");
  return static_cast<int>(v);
}

bool to_bool(py::handle obj, const std::string& key) {
  if (PyBool_Check(obj.ptr())) return obj.cast<bool>();
  py::array a = py::array::ensure(obj);
  if (a && a.ndim() == 0 && a.dtype().kind() == 'b') return obj.cast<bool>();
  wrong_type(key, "a bool", obj);
}

std::string to_string(py::handle obj, const std::string& key) {
  if (!PyUnicode_Check(obj.ptr())) wrong_type(key, "a string", obj);
  return obj.cast<std::string>();
}

glm::dvec3 to_vec3(py::handle obj, const std::string& key) {
  if (obj.is_none() || is_text(obj)) wrong_type(key, "3 numbers", obj);
  py::array a = py::array::ensure(obj);
  if (!a || !(a.dtype().kind() == 'f' || a.dtype().kind() == 'i' || a.dtype().kind() == 'u') || a.size() != 3)
    wrong_type(key, "3 numbers", obj);
  auto f = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  return {f.data()[0], f.data()[1], f.data()[2]};
}

std::array<float, 3> to_rgb(py::handle obj, const std::string& key) {
  if (obj.is_none() || is_text(obj)) wrong_type(key, "a number or 3 numbers", obj);
  py::array a = py::array::ensure(obj);
  if (!a || !(a.dtype().kind() == 'f' || a.dtype().kind() == 'i' || a.dtype().kind() == 'u') ||
      (a.size() != 1 && a.size() != 3))
    wrong_type(key, "a number or 3 numbers", obj);
  auto f = FloatArray::ensure(a);
  std::array<float, 3> c;
  for (int i = 0; i < 3; ++i) c[i] = f.data()[f.size() == 1 ? 0 : i];
  return c;
}

// ---------------------------------------------------------------------------------------------
// Names <-> enums.
namespace {
std::string upper(std::string s) {
  for (char& ch : s) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  return s;
}
}  // namespace

Backend to_backend(py::handle obj, const std::string& key) {
  if (py::isinstance<Backend>(obj)) return obj.cast<Backend>();
  if (!PyUnicode_Check(obj.ptr())) wrong_type(key, "a Backend or 'cpu'/'gpu'", obj);
  const std::string s = upper(obj.cast<std::string>());
  if (s == "CPU") return Backend::Cpu;
  if (s == "GPU") return Backend::Gpu;
  throw InvalidArgument(key + " must be 'cpu' or 'gpu', got '" + obj.cast<std::string>() + "'");
}

Model to_model(py::handle obj, const std::string& key) {
  if (py::isinstance<Model>(obj)) return obj.cast<Model>();
  if (!PyUnicode_Check(obj.ptr())) wrong_type(key, "a Model or 'paper'/'calibrated'/'diffusion'", obj);
  const std::string s = upper(obj.cast<std::string>());
  if (s == "PAPER") return Model::Paper;
  if (s == "CALIBRATED") return Model::Calibrated;
  if (s == "DIFFUSION") return Model::Diffusion;
  throw InvalidArgument(key + " must be 'paper', 'calibrated' or 'diffusion', got '" + obj.cast<std::string>() + "'");
}

LightType to_light_type(py::handle obj, const std::string& key) {
  const std::string s = to_string(obj, key);
  if (s == "SUN") return LightType::Sun;
  if (s == "POINT") return LightType::Point;
  if (s == "SPOT") return LightType::Spot;
  if (s == "AREA") return LightType::Area;
  throw InvalidArgument("unknown light type '" + s + "' (SUN, POINT, SPOT or AREA)");
}

const char* light_type_name(LightType t) {
  switch (t) {
    case LightType::Point: return "POINT";
    case LightType::Spot: return "SPOT";
    case LightType::Area: return "AREA";
    default: return "SUN";
  }
}

// ---------------------------------------------------------------------------------------------
// Lights and media.
void set_light_key(Light& l, const std::string& key, py::handle v) {
  const std::string k = "Light." + key;
  if (key == "type")
    l.type = to_light_type(v, k);
  else if (key == "position")
    l.position = to_vec3(v, k);
  else if (key == "direction")
    l.direction = to_vec3(v, k);
  else if (key == "color")
    l.color = to_vec3(v, k);
  else if (key == "strength")
    l.strength = to_number(v, k);
  else if (key == "spot_angle")
    l.spot_angle = to_number(v, k);
  else if (key == "spot_blend")
    l.spot_blend = to_number(v, k);
  else if (key == "area_u")
    l.area_u = to_vec3(v, k);
  else if (key == "area_v")
    l.area_v = to_vec3(v, k);
  else if (key == "area_samples")
    l.area_samples = to_int(v, k);
  else
    throw InvalidArgument("unknown light key '" + key + "'");
}

void set_medium_key(Medium& m, const std::string& key, py::handle v) {
  const std::string k = "Medium." + key;
  if (key == "sigma_t")
    m.sigma_t = to_rgb(v, k);
  else if (key == "albedo")
    m.albedo = to_rgb(v, k);
  else if (key == "anisotropy")
    m.anisotropy = static_cast<float>(to_number(v, k));
  else if (key == "ior")
    m.ior = static_cast<float>(to_number(v, k));
  else if (key == "diffuse_entry")
    m.diffuse_entry = to_bool(v, k);
  else
    throw InvalidArgument("unknown medium key '" + key + "'");
}

Light light_from(py::handle obj, const std::string& what) {
  if (py::isinstance<Light>(obj)) return obj.cast<Light>();
  if (!py::isinstance<py::dict>(obj)) wrong_type(what, "a lucent_native.Light or a dict", obj);
  auto d = py::reinterpret_borrow<py::dict>(obj);
  require(d.contains("type"), "a light needs a 'type' (SUN, POINT, SPOT or AREA)");
  Light l;
  for (auto item : d) {
    std::string key = py::str(item.first);
    if (key != "name") set_light_key(l, key, item.second);
  }
  validate_light(l);
  return l;
}

Medium medium_from(py::handle obj, const std::string& what) {
  if (py::isinstance<Medium>(obj)) return obj.cast<Medium>();
  if (!py::isinstance<py::dict>(obj)) wrong_type(what, "a lucent_native.Medium or a dict", obj);
  Medium m;
  for (auto item : py::reinterpret_borrow<py::dict>(obj)) {
    std::string key = py::str(item.first);
    if (key != "name") set_medium_key(m, key, item.second);
  }
  return m;
}

int threads_from(int requested, const std::string& key) {
  const int clamped = clamp_threads(requested);
  if (clamped != requested) {
    const std::string msg = key + "=" + std::to_string(requested) + " is more than this machine's " +
                            std::to_string(hardware_threads()) + " hardware threads; using " + std::to_string(clamped);
    if (PyErr_WarnEx(PyExc_RuntimeWarning, msg.c_str(), 1) != 0) throw py::error_already_set();
  }
  return clamped;
}

py::dict times_dict(const StageTimes& t) {
  py::dict d;
  d["voxelize_ms"] = t.voxelize_ms;
  d["medium_ms"] = t.medium_ms;
  d["rsm_ms"] = t.rsm_ms;
  d["inject_ms"] = t.inject_ms;
  d["solve_ms"] = t.solve_ms;
  d["radiance_ms"] = t.radiance_ms;
  d["sample_ms"] = t.sample_ms;
  d["total_ms"] = t.total_ms;
  return d;
}

py::dict texels_dict(const std::vector<RsmTexel>& texels) {
  const py::ssize_t n = static_cast<py::ssize_t>(texels.size());
  py::array_t<float> pos({n, py::ssize_t(3)}), nrm({n, py::ssize_t(3)}), flux({n, py::ssize_t(3)}), cs(n);
  py::array_t<std::int32_t> tri(n);
  float *p = pos.mutable_data(), *q = nrm.mutable_data(), *f = flux.mutable_data(), *c = cs.mutable_data();
  std::int32_t* k = tri.mutable_data();
  for (py::ssize_t i = 0; i < n; ++i) {
    const RsmTexel& x = texels[i];
    for (int j = 0; j < 3; ++j) {
      p[3 * i + j] = x.position[j];
      q[3 * i + j] = x.normal[j];
      f[3 * i + j] = x.flux[j];
    }
    c[i] = x.cos_theta;
    k[i] = x.triangle;
  }
  py::dict d;
  d["position"] = pos;
  d["normal"] = nrm;
  d["flux"] = flux;
  d["cos_theta"] = cs;
  d["triangle"] = tri;
  return d;
}

}  // namespace lucent::bindings
