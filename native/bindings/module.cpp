// lucent_native: the only file that sees Python. It validates shapes and dtypes, releases the GIL
// around compute, and maps the core's typed errors one to one onto Python exceptions:
//   InvalidArgument -> ValueError, BudgetExceeded / std::bad_alloc -> MemoryError,
//   IoError -> OSError, BackendUnavailable -> RuntimeError, Cancelled -> lucent_native.Cancelled
//   (or KeyboardInterrupt when Ctrl-C caused it).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <string>

#include "lucent/bake.h"
#include "lucent/errors.h"
#include "lucent/fresnel.h"
#include "lucent/gpu.h"
#include "lucent/grid_sample.h"
#include "lucent/io.h"
#include "lucent/lights.h"
#include "lucent/material_coords.h"
#include "lucent/mesh.h"
#include "lucent/model.h"
#include "lucent/radiance.h"
#include "lucent/rsm.h"
#include "lucent/shortest_paths.h"
#include "lucent/surface_field.h"
#include "lucent/voxelize.h"

namespace py = pybind11;
using namespace lucent;

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using IntArray = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;
using ByteArray = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;

constexpr float kInf = std::numeric_limits<float>::infinity();

// ---------------------------------------------------------------------------------------------
// Progress and cancellation: the calling thread (the only one that polls) takes the GIL at most
// every 50 ms, runs the user's progress callback and checks for Ctrl-C.
class PyInterrupter : public Interrupter {
 public:
  explicit PyInterrupter(py::object callback) : callback_(std::move(callback)) {}

  bool poll(double fraction) override {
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
        if (!r.is_none() && r.cast<bool>()) return true;
      } catch (py::error_already_set&) {
        pending_ = std::make_unique<py::error_already_set>();
        return true;
      }
    }
    return false;
  }

  // After the core threw Cancelled: re-raise the Python error that caused it, if any.
  void rethrow_pending() {
    if (pending_) {
      auto e = std::move(pending_);
      throw *e;
    }
  }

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

// ---------------------------------------------------------------------------------------------
// Argument checks.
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

py::array_t<float> make_field(const std::vector<float>& data, const glm::ivec3& dims, int channels) {
  std::vector<py::ssize_t> shape{dims.x, dims.y, dims.z};
  if (channels > 1) shape.push_back(channels);
  py::array_t<float> out(shape);
  std::memcpy(out.mutable_data(), data.data(), data.size() * sizeof(float));
  return out;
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
  auto b = ByteArray::ensure(a);
  std::vector<std::uint8_t> m(b.data(), b.data() + b.size());
  for (auto& x : m) x = x != 0;
  return m;
}

Backend parse_backend(const std::string& s) {
  if (s == "cpu") return Backend::Cpu;
  if (s == "gpu") return Backend::Gpu;
  throw InvalidArgument("backend must be 'cpu' or 'gpu', got '" + s + "'");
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

glm::dvec3 vec3_from(py::handle obj, const char* name) {
  auto a = as_float(obj, name);
  require(a.size() == 3, std::string(name) + " must have 3 components");
  return {a.data()[0], a.data()[1], a.data()[2]};
}

// ---------------------------------------------------------------------------------------------
// Lights and media arrive as dicts, which is what the add-on builds from Blender's data.
Light light_from(py::handle obj) {
  require(py::isinstance<py::dict>(obj), "each light must be a dict");
  auto d = py::reinterpret_borrow<py::dict>(obj);
  require(d.contains("type"), "a light needs a 'type' (SUN, POINT, SPOT or AREA)");
  Light l;
  std::string type = py::str(d["type"]);
  if (type == "SUN")
    l.type = LightType::Sun;
  else if (type == "POINT")
    l.type = LightType::Point;
  else if (type == "SPOT")
    l.type = LightType::Spot;
  else if (type == "AREA")
    l.type = LightType::Area;
  else
    throw InvalidArgument("unknown light type '" + type + "'");
  for (auto item : d) {
    std::string key = py::str(item.first);
    py::handle v = item.second;
    if (key == "type")
      continue;
    else if (key == "position")
      l.position = vec3_from(v, "light position");
    else if (key == "direction")
      l.direction = vec3_from(v, "light direction");
    else if (key == "color")
      l.color = vec3_from(v, "light color");
    else if (key == "strength")
      l.strength = v.cast<double>();
    else if (key == "spot_angle")
      l.spot_angle = v.cast<double>();
    else if (key == "spot_blend")
      l.spot_blend = v.cast<double>();
    else if (key == "area_u")
      l.area_u = vec3_from(v, "light area_u");
    else if (key == "area_v")
      l.area_v = vec3_from(v, "light area_v");
    else if (key == "area_samples")
      l.area_samples = v.cast<int>();
    else if (key == "name")
      continue;
    else
      throw InvalidArgument("unknown light key '" + key + "'");
  }
  validate_light(l);
  return l;
}

std::array<float, 3> rgb_from(py::handle obj, const char* name) {
  auto a = as_float(obj, name);
  require(a.size() == 1 || a.size() == 3, std::string(name) + " must be a number or 3 numbers");
  std::array<float, 3> c;
  for (int i = 0; i < 3; ++i) c[i] = a.data()[a.size() == 1 ? 0 : i];
  return c;
}

Medium medium_from(py::handle obj) {
  require(py::isinstance<py::dict>(obj), "each medium must be a dict");
  auto d = py::reinterpret_borrow<py::dict>(obj);
  Medium m;
  for (auto item : d) {
    std::string key = py::str(item.first);
    py::handle v = item.second;
    if (key == "sigma_t")
      m.sigma_t = rgb_from(v, "sigma_t");
    else if (key == "albedo")
      m.albedo = rgb_from(v, "albedo");
    else if (key == "anisotropy")
      m.anisotropy = v.cast<float>();
    else if (key == "ior")
      m.ior = v.cast<float>();
    else if (key == "name")
      continue;
    else
      throw InvalidArgument("unknown medium key '" + key + "'");
  }
  for (int c = 0; c < 3; ++c) {
    require(std::isfinite(m.sigma_t[c]) && m.sigma_t[c] >= 0.f, "sigma_t must be finite and >= 0");
    require(std::isfinite(m.albedo[c]) && m.albedo[c] >= 0.f && m.albedo[c] <= 1.f, "albedo must be in [0,1]");
  }
  require(std::isfinite(m.ior) && m.ior >= 1.f && m.ior <= 4.f, "ior must be in [1,4]");
  require(std::isfinite(m.anisotropy) && m.anisotropy > -1.f && m.anisotropy < 1.f, "anisotropy must be in (-1,1)");
  return m;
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

// ---------------------------------------------------------------------------------------------
void bind_errors(py::module_& m) {
  static py::exception<Cancelled> cancelled(m, "Cancelled", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Cancelled& e) {
      PyErr_SetString(cancelled.ptr(), "cancelled");
    } catch (const InvalidArgument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const BudgetExceeded& e) {
      PyErr_SetString(PyExc_MemoryError, e.what());
    } catch (const IoError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    } catch (const BackendUnavailable& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    } catch (const std::bad_alloc&) {
      PyErr_SetString(PyExc_MemoryError, "out of memory");
    }
  });
}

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
          require(std::isfinite(*memory_budget) && *memory_budget > 0, "memory_budget must be > 0 bytes");
          p.memory_budget = static_cast<std::size_t>(*memory_budget);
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
        require(std::isfinite(voxel_size) && voxel_size > 0, "voxel_size must be finite and > 0");
        require(!std::isnan(cutoff), "cutoff must not be NaN");
        std::vector<std::uint8_t> mask;
        if (!mask_obj.is_none()) mask = mask_from(mask_obj, dims, "mask");
        PathParams p;
        p.connectivity = connectivity;
        p.cutoff = cutoff;
        p.threads = threads;
        Backend b = parse_backend(backend);
        std::vector<py::ssize_t> shape(sigma.shape(), sigma.shape() + sigma.ndim());
        py::array_t<float> out(shape);
        float* o = out.mutable_data();
        const float* s = sigma.data();
        const float* q = seeds.data();
        const std::uint8_t* mk = mask.empty() ? nullptr : mask.data();
        PyInterrupter intr(progress);
        run_released(intr, [&] {
          if (b == Backend::Gpu)
            gpu::shortest_paths(dims, channels, s, q, mk, voxel_size, p, o, &intr);
          else
            lucent::shortest_paths(dims, channels, s, q, mk, voxel_size, p, o, &intr);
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
        spec.origin = vec3_from(origin, "origin");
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
        Light l = light_from(light);
        GridSpec spec;
        spec.origin = vec3_from(origin, "origin");
        require(std::isfinite(voxel_size) && voxel_size > 0, "voxel_size must be finite and > 0");
        spec.voxel_size = voxel_size;
        spec.dims = {dims[0], dims[1], dims[2]};
        RsmParams p;
        p.factor = factor;
        std::vector<RsmTexel> texels;
        {
          py::gil_scoped_release release;
          validate_mesh(mesh);
          texels = render_rsm(mesh, l, spec, p);
        }
        py::ssize_t n = static_cast<py::ssize_t>(texels.size());
        py::array_t<float> pos({n, py::ssize_t(3)}), nrm({n, py::ssize_t(3)}), flux({n, py::ssize_t(3)}), cs(n);
        py::array_t<std::int32_t> tri(n);
        for (py::ssize_t i = 0; i < n; ++i) {
          for (int c = 0; c < 3; ++c) {
            pos.mutable_at(i, c) = texels[i].position[c];
            nrm.mutable_at(i, c) = texels[i].normal[c];
            flux.mutable_at(i, c) = texels[i].flux[c];
          }
          cs.mutable_at(i) = texels[i].cos_theta;
          tri.mutable_at(i) = texels[i].triangle;
        }
        py::dict d;
        d["position"] = pos;
        d["normal"] = nrm;
        d["flux"] = flux;
        d["cos_theta"] = cs;
        d["triangle"] = tri;
        return d;
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("light"), py::arg("origin"), py::arg("voxel_size"),
      py::arg("dims"), py::arg("factor") = 2,
      "Reflective shadow map of the mesh from one light: dict of position (T,3) metres, normal (T,3) facing the "
      "light,\n"
      "flux (T,3) W, cos_theta (T,) and triangle (T,) per lit texel, in a fixed order.");
}

void bind_bake(py::module_& m) {
  m.def(
      "bake",
      [](py::handle vertices, py::handle triangles, py::list lights_obj, py::object media_obj, py::object points_obj,
         py::object triangle_media_obj, py::object density_obj, py::object density_origin, double density_voxel_size,
         int resolution, std::optional<double> voxel_size, double margin, int rsm_factor, int connectivity,
         float cutoff, int channels, const std::string& model, const std::string& backend, bool return_volume,
         int threads, std::optional<double> memory_budget, py::object progress) {
        auto v = as_float(vertices, "vertices");
        auto t = as_index(triangles, "triangles");
        MeshView mesh = mesh_view(v, t);
        std::vector<Light> lights;
        for (auto l : lights_obj) lights.push_back(light_from(l));
        std::vector<Medium> media;
        if (media_obj.is_none())
          media.push_back(Medium{});
        else if (py::isinstance<py::dict>(media_obj))
          media.push_back(medium_from(media_obj));
        else
          for (auto md : media_obj) media.push_back(medium_from(md));
        require(!media.empty(), "media must hold at least one medium");

        IntArray tri_media;
        const std::int32_t* tm = nullptr;
        if (!triangle_media_obj.is_none()) {
          tri_media = as_index(triangle_media_obj, "triangle_media");
          require(tri_media.ndim() == 1 && tri_media.shape(0) == t.shape(0), "triangle_media must have shape (T,)");
          for (py::ssize_t i = 0; i < tri_media.shape(0); ++i)
            require(tri_media.data()[i] >= 0 && tri_media.data()[i] < static_cast<int>(media.size()),
                    "triangle_media holds an id outside media");
          tm = tri_media.data();
        }

        FloatArray pts = points_obj.is_none() ? v : as_float(points_obj, "points");
        require_rows(pts, 3, "points");

        FloatArray dens;
        DensityField field;
        bool has_density = !density_obj.is_none();
        if (has_density) {
          dens = as_float(density_obj, "density");
          field_shape(dens, "density", field.spec.dims, field.channels);
          require(field.channels == 1 || field.channels == 3, "density must have 1 or 3 channels");
          require(std::isfinite(density_voxel_size) && density_voxel_size > 0,
                  "density_voxel_size must be finite and > 0");
          field.spec.origin = vec3_from(density_origin, "density_origin");
          field.spec.voxel_size = density_voxel_size;
          field.data = dens.data();
        }

        BakeParams p;
        p.voxelize.resolution = resolution;
        if (voxel_size) {
          require(std::isfinite(*voxel_size) && *voxel_size > 0, "voxel_size must be finite and > 0");
          p.voxelize.voxel_size = *voxel_size;
        }
        p.voxelize.margin = margin;
        if (memory_budget) {
          require(std::isfinite(*memory_budget) && *memory_budget > 0, "memory_budget must be > 0 bytes");
          p.voxelize.memory_budget = static_cast<std::size_t>(*memory_budget);
        }
        p.rsm_factor = rsm_factor;
        p.connectivity = connectivity;
        require(!std::isnan(cutoff), "cutoff must not be NaN");
        p.cutoff = cutoff;
        p.channels = channels;
        if (model == "paper")
          p.model = Model::Paper;
        else if (model == "calibrated")
          p.model = Model::Calibrated;
        else
          throw InvalidArgument("model must be 'paper' or 'calibrated', got '" + model + "'");
        p.backend = parse_backend(backend);
        p.return_volume = return_volume;
        p.threads = threads;

        PyInterrupter intr(progress);
        const float* pp = pts.data();
        std::size_t np = static_cast<std::size_t>(pts.shape(0));
        BakeResult r = run_released(intr, [&] {
          if (p.backend == Backend::Gpu)
            return gpu::bake(mesh, lights, media, tm, has_density ? &field : nullptr, pp, np, p, &intr);
          return lucent::bake(mesh, lights, media, tm, has_density ? &field : nullptr, pp, np, p, &intr);
        });

        py::dict out;
        py::array_t<float> rad({static_cast<py::ssize_t>(np), static_cast<py::ssize_t>(r.channels)});
        std::memcpy(rad.mutable_data(), r.point_radiance.data(), r.point_radiance.size() * sizeof(float));
        out["radiance"] = rad;
        out["times"] = times_dict(r.times);
        if (return_volume) {
          out["volume"] = make_field(r.volume, r.grid.spec.dims, r.channels);
          out["paths"] = make_field(r.paths, r.grid.spec.dims, r.channels);
        }
        out["grid"] = py::cast(std::move(r.grid));
        return out;
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("lights"), py::arg("media") = py::none(),
      py::arg("points") = py::none(), py::arg("triangle_media") = py::none(), py::arg("density") = py::none(),
      py::arg("density_origin") = py::none(), py::arg("density_voxel_size") = 0.0, py::arg("resolution") = 64,
      py::arg("voxel_size") = py::none(), py::arg("margin") = 1.0, py::arg("rsm_factor") = 2,
      py::arg("connectivity") = 26, py::arg("cutoff") = kInf, py::arg("channels") = 3, py::arg("model") = "paper",
      py::arg("backend") = "cpu", py::arg("return_volume") = false, py::arg("threads") = 0,
      py::arg("memory_budget") = py::none(), py::arg("progress") = py::none(),
      R"doc(Bake one frame: voxelize, render an RSM per light, seed (Eq. 2-3), solve, emit (Eq. 1), sample.

vertices: float (V,3) world-space positions, metres. triangles: int (T,3).
lights: list of dicts, each with 'type' ('SUN', 'POINT', 'SPOT', 'AREA') and, as the type needs,
  'position' (3,), 'direction' (3,) the way light travels, 'color' (3,), 'strength'
  (sun: W/m^2; point/spot/area: W/sr), 'spot_angle' (rad), 'spot_blend', 'area_u'/'area_v' (3,)
  half-extents, 'area_samples'.
media: a dict or a list of dicts with 'sigma_t' (1/m, 1 or 3 numbers), 'albedo', 'anisotropy', 'ior'.
points: float (P,3) sample positions (default: the vertices).
triangle_media: int (T,) ids into media (default: media[0] everywhere).
density: optional float (nx,ny,nz[,C]) multiplier of sigma on its own grid (density_origin,
  density_voxel_size), sampled at the bake grid's voxel centres.
resolution / voxel_size / margin / memory_budget: as voxelize(). rsm_factor: N, RSM texels per voxel.
connectivity: 6/18/26. cutoff: optical-path cutoff. channels: 1 or 3. model: 'paper' or 'calibrated'.
backend: 'cpu' or 'gpu'. return_volume: also return 'volume' (radiance) and 'paths' (n).
progress: optional callable(fraction) -> bool; True cancels.
Returns a dict: 'radiance' float32 (P,C) in emission-shader units, 'grid', 'times' (ms per stage),
and with return_volume 'volume' and 'paths' of shape (nx,ny,nz[,C]).)doc");
}

// Heterogeneous media sources (issue 5): surface map, carried vertex attributes, rest-pose material
// coordinates, affine grid sampling, VDB reading and voxelizing an inclusion on a given grid.
GridSpec spec_from(py::handle origin, double voxel_size, const glm::ivec3& dims) {
  GridSpec s;
  s.origin = vec3_from(origin, "origin");
  require(std::isfinite(voxel_size) && voxel_size > 0, "voxel_size must be finite and > 0");
  s.voxel_size = voxel_size;
  s.dims = dims;
  return s;
}

glm::ivec3 dims_from(py::handle shape) {
  py::tuple t = py::tuple(py::reinterpret_borrow<py::object>(shape));
  require(t.size() == 3, "shape must be (nx, ny, nz)");
  glm::ivec3 d;
  for (int i = 0; i < 3; ++i) {
    d[i] = t[i].cast<int>();
    require(d[i] >= 1 && d[i] <= 4096, "shape entries must be in [1, 4096]");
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

void bind_media(py::module_& m) {
  m.def(
      "material_coords",
      [](py::handle vertices, py::handle triangles, py::handle rest_vertices, py::handle origin, double voxel_size,
         py::handle mask_obj) {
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
        {
          py::gil_scoped_release release;
          SurfaceMap map = map_to_surface(mesh, spec, mask.data());
          coords = material_coords(mesh, r.data(), map, spec);
          tri = std::move(map.triangle);
        }
        py::dict out;
        out["coords"] = make_field(coords, spec.dims, 3);
        py::array_t<std::int32_t> ta({spec.dims.x, spec.dims.y, spec.dims.z});
        std::memcpy(ta.mutable_data(), tri.data(), tri.size() * sizeof(std::int32_t));
        out["triangle"] = ta;
        return out;
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("rest_vertices"), py::arg("origin"), py::arg("voxel_size"),
      py::arg("mask"),
      R"doc(Rest-pose material coordinates of every voxel of a grid (issue 5; material_coords.h).

vertices: float (V,3) deformed positions (the bake's space). triangles: int (T,3).
rest_vertices: float (V,3) rest-pose positions (same topology). origin (3,), voxel_size, mask
(nx,ny,nz) bool: the grid (usually a Grid from voxelize(): solid | surface).
Returns {'coords': float32 (nx,ny,nz,3) rest-space point per voxel (0 outside mask),
'triangle': int32 (nx,ny,nz) the surface triangle each voxel maps through (-1 outside)}.)doc");

  m.def(
      "carry_vertex_field",
      [](py::handle vertices, py::handle triangles, py::handle values_obj, py::handle origin, double voxel_size,
         py::handle mask_obj, float outside) {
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
        {
          py::gil_scoped_release release;
          SurfaceMap map = map_to_surface(mesh, spec, mask.data());
          out = carry_vertex_field(mesh, map, spec, vals.data(), C, outside);
        }
        return make_field(out, spec.dims, C);
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("values"), py::arg("origin"), py::arg("voxel_size"),
      py::arg("mask"), py::arg("outside") = 0.f,
      R"doc(Carry a per-vertex attribute (V,) or (V,C) into the mask voxels (surface_field.h): surface
voxels take the barycentric value at the closest point of their nearest triangle, interior voxels the
value of their nearest surface voxel. Returns float32 (nx,ny,nz[,C]); `outside` off the mask.)doc");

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
      "list_vdb_grids",
      [](const std::string& path) {
        std::vector<io::VdbGridInfo> l;
        {
          py::gil_scoped_release release;
          l = io::list_vdb_grids(path);
        }
        py::list out;
        for (auto& g : l) {
          py::dict d;
          d["name"] = g.name;
          d["value_type"] = g.value_type;
          d["channels"] = g.channels;
          out.append(d);
        }
        return out;
      },
      py::arg("path"), "The grids of a .vdb file: list of {'name', 'value_type', 'channels' (0: unsupported)}.");

  m.def(
      "read_vdb",
      [](const std::string& path, const std::string& name, std::optional<double> max_bytes) {
        std::size_t budget = std::size_t(1) << 30;
        if (max_bytes) {
          require(std::isfinite(*max_bytes) && *max_bytes > 0, "max_bytes must be > 0");
          budget = static_cast<std::size_t>(*max_bytes);
        }
        io::VdbDense g;
        {
          py::gil_scoped_release release;
          g = io::read_vdb_grid(path, name, budget);
        }
        py::dict out;
        out["name"] = g.name;
        out["data"] = make_field(g.data, g.dims, g.channels);
        out["index_to_local"] = mat4_to_numpy(g.index_to_local);
        out["background"] = g.background;
        return out;
      },
      py::arg("path"), py::arg("name") = "", py::arg("max_bytes") = py::none(),
      R"doc(Read one float/double/vec3 grid of a .vdb file (the first one when name is '') as a dense
array over its active bounding box: {'name', 'data' float32 (nx,ny,nz[,3]), 'index_to_local' (4,4)
row-major (dense index = voxel centre -> grid space), 'background'}. OSError for an unreadable file,
ValueError for a missing grid, wrong type, frustum transform or empty grid, MemoryError over max_bytes.)doc");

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

void bind_io(py::module_& m) {
  m.def(
      "write_vdb",
      [](const std::string& path, py::dict grids, py::handle origin, double voxel_size) {
        GridSpec spec;
        spec.origin = vec3_from(origin, "origin");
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

// The calibrated model and the scene-driven settings (model.h; issue 4).
void bind_model(py::module_& m) {
  m.def(
      "calibrated_edge_sigma",
      [](py::handle medium) {
        Medium md = medium_from(medium);
        CalibratedParams p = fitted_calibrated_params();
        std::array<double, 3> s;
        for (int c = 0; c < 3; ++c) s[c] = calibrated_edge_sigma(md.sigma_t[c], md.albedo[c], md.anisotropy, p);
        return s;
      },
      py::arg("medium"),
      "Per-channel edge extinction (1/m) that model='calibrated' charges per metre for a medium dict.");
  m.def(
      "calibrated_normalization",
      [](py::handle medium) { return calibrated_normalization(medium_from(medium), fitted_calibrated_params()); },
      py::arg("medium"),
      "Per-channel radiometric normalization N that model='calibrated' applies to the seed irradiance.");
  m.def(
      "calibrated_params",
      [] {
        CalibratedParams p = fitted_calibrated_params();
        py::dict d;
        d["scale"] = p.scale;
        d["absorption_floor"] = p.absorption_floor;
        d["norm_scale"] = p.norm_scale;
        d["norm_power"] = p.norm_power;
        return d;
      },
      "The fitted constants of the calibrated model (docs/model.md).");
  m.def(
      "auto_resolution",
      [](double extent, py::list media_obj, double mean_chord, double voxels_per_length, double voxels_per_chord,
         int min_res, int max_res) {
        std::vector<Medium> media;
        for (auto md : media_obj) media.push_back(medium_from(md));
        return auto_resolution(extent, media, mean_chord, voxels_per_length, voxels_per_chord, min_res, max_res);
      },
      py::arg("extent"), py::arg("media"), py::arg("mean_chord") = 0.0, py::arg("voxels_per_length") = 2.0,
      py::arg("voxels_per_chord") = 6.0, py::arg("min_res") = 16, py::arg("max_res") = 256,
      "Voxels on the longest axis: max(extent * voxels_per_length * min sigma_edge, extent * voxels_per_chord /\n"
      "mean_chord), clamped to [min_res, max_res]. extent, mean_chord: metres (mean_chord 0: ignored).");
  m.def(
      "mean_chord_length",
      [](py::handle vertices, py::handle triangles) {
        auto v = as_float(vertices, "vertices");
        auto t = as_index(triangles, "triangles");
        MeshView mesh = mesh_view(v, t);
        return mean_chord_length(mesh);
      },
      py::arg("vertices"), py::arg("triangles"), "Mean chord length 4V/A of a closed mesh, metres.");
  m.def("display_cutoff", &display_cutoff, py::arg("max_irradiance"), py::arg("eta"), py::arg("bits") = 8,
        py::arg("normalization") = 1.0,
        "Optical-path cutoff past which a voxel emits under half a step of a bits-deep display scaled to\n"
        "the brightest seed: -ln(N Ft(eta,1) E_max) + ln(2 (2^bits - 1)).");
}

void bind_gpu(py::module_& m) {
  m.def(
      "gpu_info",
      [] {
        py::gil_scoped_release release;
        return gpu::device_info();
      },
      "The GL context the GPU backend uses; raises RuntimeError if GL 4.3 compute is unavailable.");
}

}  // namespace

PYBIND11_MODULE(lucent_native, m) {
  m.doc() = "Lucent: real-time heterogeneous translucency by shortest optical paths (Ozawa et al. 2016).";
  m.attr("__version__") = "0.1.0";
  bind_errors(m);
  bind_grid(m);
  bind_voxelize(m);
  bind_paths(m);
  bind_radiance(m);
  bind_rsm(m);
  bind_bake(m);
  bind_io(m);
  bind_media(m);
  bind_model(m);
  bind_gpu(m);
}
