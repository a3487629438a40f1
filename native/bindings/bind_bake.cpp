// MediumSource and bake (issue 9): one call per object and frame, with typed settings. The engine
// validates once, voxelizes once, evaluates the medium on its own grid (medium_source.h) and runs
// the backend params.backend names (engine.h).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <string>
#include <vector>

#include "bindings.h"
#include "convert.h"
#include "lucent/diffusion_bake.h"
#include "lucent/engine.h"
#include "lucent/medium_source.h"

namespace lucent::bindings {

namespace {

struct PyInclusion {
  FloatArray vertices;
  IntArray triangles;
  std::array<float, 3> ratio{1, 1, 1};
};

// The Python-side MediumSource: the arrays, converted and shape-checked when set, that the C++
// MediumSource points into during a bake.
struct PyMediumSource {
  std::string kind = "NONE";
  FloatArray data;                 // WORLD_GRID, REST_FIELD: (nx,ny,nz[,C])
  glm::dmat4 index_to_world{1.0};  // row-major (4,4) in Python
  bool has_transform = false;
  float background = 1.f;
  FloatArray rest_vertices;  // REST_FIELD: (V,3)
  FloatArray values;         // VERTEX_FIELD: (V,) or (V,C)
  float strength = 1.f;
  std::vector<PyInclusion> inclusions;
};

const char* const kKinds[] = {"NONE", "WORLD_GRID", "REST_FIELD", "VERTEX_FIELD"};

void set_source_key(PyMediumSource& s, const std::string& key, py::handle v) {
  const std::string k = "MediumSource." + key;
  if (key == "kind") {
    std::string kind = to_string(v, k);
    bool known = false;
    for (const char* name : kKinds) known = known || kind == name;
    require(known, k + " must be 'NONE', 'WORLD_GRID', 'REST_FIELD' or 'VERTEX_FIELD', got '" + kind + "'");
    s.kind = kind;
  } else if (key == "data") {
    s.data = as_float(v, k.c_str());
    glm::ivec3 dims;
    int channels;
    field_shape(s.data, k.c_str(), dims, channels);
  } else if (key == "index_to_world") {
    s.index_to_world = mat4_from(v, k.c_str());
    s.has_transform = true;
  } else if (key == "background") {
    s.background = static_cast<float>(to_number(v, k));
  } else if (key == "rest_vertices") {
    s.rest_vertices = as_float(v, k.c_str());
    require_rows(s.rest_vertices, 3, k.c_str());
  } else if (key == "values") {
    s.values = as_float(v, k.c_str());
    require(s.values.ndim() == 1 || s.values.ndim() == 2, k + " must have shape (V,) or (V,C)");
  } else if (key == "strength") {
    s.strength = static_cast<float>(to_number(v, k));
  } else if (key == "inclusions") {
    require(py::isinstance<py::sequence>(v) && !PyUnicode_Check(v.ptr()),
            k + " must be a list of (vertices, triangles, ratio), got " + type_name(v));
    std::vector<PyInclusion> list;
    for (auto item : py::reinterpret_borrow<py::sequence>(v)) {
      const std::string who = k + "[" + std::to_string(list.size()) + "]";
      require(py::isinstance<py::sequence>(item) && py::len(item) == 3,
              who + " must be (vertices, triangles, ratio), got " + type_name(item));
      auto t = py::reinterpret_borrow<py::sequence>(item);
      PyInclusion inc;
      inc.vertices = as_float(t[0], (who + " vertices").c_str());
      require_rows(inc.vertices, 3, (who + " vertices").c_str());
      inc.triangles = as_index(t[1], (who + " triangles").c_str());
      require_rows(inc.triangles, 3, (who + " triangles").c_str());
      inc.ratio = to_rgb(t[2], who + " ratio");
      list.push_back(std::move(inc));
    }
    s.inclusions = std::move(list);
  } else {
    throw InvalidArgument("unknown MediumSource key '" + key + "'");
  }
}

// The C++ MediumSource over s's arrays, for a bake of a mesh with num_vertices vertices.
MediumSource source_view(const PyMediumSource& s, std::int64_t num_vertices) {
  MediumSource out;
  out.strength = s.strength;
  out.background = s.background;
  if (s.kind == "WORLD_GRID" || s.kind == "REST_FIELD") {
    out.kind = s.kind == "WORLD_GRID" ? MediumSourceKind::WorldGrid : MediumSourceKind::RestField;
    require(static_cast<bool>(s.data), "MediumSource " + s.kind + " needs data");
    require(s.has_transform, "MediumSource " + s.kind + " needs index_to_world");
    field_shape(s.data, "MediumSource.data", out.field.dims, out.field.channels);
    out.field.data = s.data.data();
    out.field.index_to_world = s.index_to_world;
    if (out.kind == MediumSourceKind::RestField) {
      require(static_cast<bool>(s.rest_vertices), "MediumSource REST_FIELD needs rest_vertices");
      require(s.rest_vertices.shape(0) == num_vertices,
              "MediumSource.rest_vertices must have one row per bake vertex (" + std::to_string(num_vertices) + ")");
      out.rest_vertices = s.rest_vertices.data();
    }
  } else if (s.kind == "VERTEX_FIELD") {
    out.kind = MediumSourceKind::VertexField;
    require(static_cast<bool>(s.values), "MediumSource VERTEX_FIELD needs values");
    require(s.values.shape(0) == num_vertices,
            "MediumSource.values must have one row per bake vertex (" + std::to_string(num_vertices) + ")");
    out.vertex_values = s.values.data();
    out.vertex_channels = s.values.ndim() == 2 ? static_cast<int>(s.values.shape(1)) : 1;
  }
  for (const PyInclusion& inc : s.inclusions)
    out.inclusions.push_back({mesh_view(inc.vertices, inc.triangles), inc.ratio});
  return out;
}

py::object array_or_none(const py::array& a) { return a ? py::object(a) : py::object(py::none()); }

}  // namespace

void bind_bake(py::module_& m) {
  py::class_<DiffusionState>(m, "DiffusionState",
                             R"doc(What a live preview keeps per object between frames under model='diffusion': the
solver's multigrid hierarchy and the last fluence, which starts the next bake's solve (warm start;
CPU backend), resampled to the nearest voxel when the grid moved or was resized. Pass the same
object to bake(..., diffusion_state=) every frame.
frames: bakes that used it; warm: the last one started from the previous fluence; iterations and
residual: of its last solve.)doc")
      .def(py::init<>())
      .def_property_readonly("frames", [](const DiffusionState& s) { return s.frames; })
      .def_property_readonly("warm", [](const DiffusionState& s) { return s.warm; })
      .def_property_readonly("iterations", [](const DiffusionState& s) { return s.stats.iterations; })
      .def_property_readonly("residual", [](const DiffusionState& s) { return s.stats.residual; })
      .def("__repr__", [](const DiffusionState& s) {
        return "lucent_native.DiffusionState(frames=" + std::to_string(s.frames) +
               ", warm=" + (s.warm ? "True" : "False") + ")";
      });

  py::class_<PyMediumSource>(m, "MediumSource",
                             R"doc(The heterogeneous medium of a bake, evaluated by the engine on the bake's own grid.

kind: 'NONE' | 'WORLD_GRID' | 'REST_FIELD' | 'VERTEX_FIELD'.
WORLD_GRID: data (nx,ny,nz[,3]) float32 and index_to_world (4,4) row-major (sample (i,j,k) sits at
  index_to_world @ (i,j,k,1), world metres); background: the value more than half a sample outside.
REST_FIELD: rest_vertices (V,3) (the rest pose placed with the object's current transform, world
  metres; the bake's vertex order), data and index_to_world (field index -> that rest world space),
  background. Each medium voxel maps through its nearest deformed triangle to a rest point
  (map_to_surface + material_coords) and samples the field there.
VERTEX_FIELD: values (V,) or (V,3) per bake vertex, carried inward (carry_vertex_field; 1 outside).
strength (>= 0) multiplies the density after it is clamped to >= 0; outside the medium it is 1.
inclusions: list of (vertices (N,3) world metres, triangles (M,3), ratio (3,)): closed meshes voxelized
  on the bake grid; inside them the density is ratio. An open one is a ValueError naming inclusion i.)doc")
      .def(py::init([](const py::kwargs& kw) {
        PyMediumSource s;
        for (auto item : kw) set_source_key(s, py::str(item.first).cast<std::string>(), item.second);
        return s;
      }))
#define LUCENT_SOURCE(name, getter)                          \
  def_property(                                              \
      #name, [](const PyMediumSource& s) { return getter; }, \
      [](PyMediumSource& s, py::handle v) { set_source_key(s, #name, v); })
      .LUCENT_SOURCE(kind, s.kind)
      .LUCENT_SOURCE(data, array_or_none(s.data))
      .LUCENT_SOURCE(index_to_world,
                     s.has_transform ? py::object(mat4_to_numpy(s.index_to_world)) : py::object(py::none()))
      .LUCENT_SOURCE(background, s.background)
      .LUCENT_SOURCE(rest_vertices, array_or_none(s.rest_vertices))
      .LUCENT_SOURCE(values, array_or_none(s.values))
      .LUCENT_SOURCE(strength, s.strength)
#undef LUCENT_SOURCE
      .def_property(
          "inclusions",
          [](const PyMediumSource& s) {
            py::list l;
            for (const PyInclusion& inc : s.inclusions)
              l.append(py::make_tuple(inc.vertices, inc.triangles,
                                      py::make_tuple(inc.ratio[0], inc.ratio[1], inc.ratio[2])));
            return l;
          },
          [](PyMediumSource& s, py::handle v) { set_source_key(s, "inclusions", v); })
      .def("__repr__", [](const PyMediumSource& s) {
        return "lucent_native.MediumSource(kind='" + s.kind + "', " + std::to_string(s.inclusions.size()) +
               " inclusions)";
      });

  m.def(
      "bake",
      [](py::handle vertices, py::handle triangles, py::handle lights_obj, py::handle media_obj,
         const BakeParams& params, py::object points_obj, py::object triangle_media_obj, py::object medium_obj,
         py::object progress, py::object workspace_obj, py::object state_obj) {
        auto v = as_float(vertices, "vertices");
        auto t = as_index(triangles, "triangles");
        MeshView mesh = mesh_view(v, t);
        require(py::isinstance<py::sequence>(lights_obj),
                "lights must be a list of Light, got " + type_name(lights_obj));
        std::vector<Light> lights;
        for (auto l : py::reinterpret_borrow<py::sequence>(lights_obj)) {
          const std::string who = "lights[" + std::to_string(lights.size()) + "]";
          require(py::isinstance<Light>(l), who + " must be a lucent_native.Light, got " + type_name(l));
          lights.push_back(l.cast<Light>());
        }
        require(py::isinstance<py::sequence>(media_obj), "media must be a list of Medium, got " + type_name(media_obj));
        std::vector<Medium> media;
        for (auto md : py::reinterpret_borrow<py::sequence>(media_obj)) {
          const std::string who = "media[" + std::to_string(media.size()) + "]";
          require(py::isinstance<Medium>(md), who + " must be a lucent_native.Medium, got " + type_name(md));
          media.push_back(md.cast<Medium>());
        }
        IntArray tri_media;
        const std::int32_t* tm = nullptr;
        if (!triangle_media_obj.is_none()) {
          tri_media = as_index(triangle_media_obj, "triangle_media");
          require(tri_media.ndim() == 1 && tri_media.shape(0) == t.shape(0), "triangle_media must have shape (T,)");
          tm = tri_media.data();  // the ids' range is the plan's check (plan.cpp)
        }
        FloatArray pts = points_obj.is_none() ? v : as_float(points_obj, "points");
        require_rows(pts, 3, "points");
        std::optional<MediumSource> source;
        if (!medium_obj.is_none()) {
          require(py::isinstance<PyMediumSource>(medium_obj),
                  "medium must be a lucent_native.MediumSource, got " + type_name(medium_obj));
          source = source_view(medium_obj.cast<const PyMediumSource&>(), mesh.num_vertices);
        }

        BakeWorkspace* workspace = nullptr;
        if (!workspace_obj.is_none()) {
          require(py::isinstance<BakeWorkspace>(workspace_obj),
                  "workspace must be a lucent_native.BakeWorkspace, got " + type_name(workspace_obj));
          workspace = &workspace_obj.cast<BakeWorkspace&>();
        }
        PyInterrupter intr(progress);
        const float* pp = pts.data();
        std::size_t np = static_cast<std::size_t>(pts.shape(0));
        const MediumSource* src = source ? &*source : nullptr;
        DiffusionState* state = nullptr;
        if (!state_obj.is_none()) {
          require(py::isinstance<DiffusionState>(state_obj),
                  "diffusion_state must be a lucent_native.DiffusionState, got " + type_name(state_obj));
          state = state_obj.cast<DiffusionState*>();
        }
        BakeResult r = run_released(
            intr, [&] { return engine::bake(mesh, lights, media, tm, src, pp, np, params, &intr, workspace, state); });

        py::dict out;
        out["radiance"] = owned_array(std::move(r.point_radiance),
                                      {static_cast<py::ssize_t>(np), static_cast<py::ssize_t>(r.channels)});
        out["times"] = times_dict(r.times);
        if (params.return_volume) {
          out["volume"] = make_field(std::move(r.volume), r.grid.spec.dims, r.channels);
          out["paths"] = make_field(std::move(r.paths), r.grid.spec.dims, r.channels);
          if (src) out["density"] = make_field(std::move(r.density), r.grid.spec.dims, r.density_channels);
        }
        out["grid"] = py::cast(std::move(r.grid));
        return out;
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("lights"), py::arg("media"), py::arg("params") = BakeParams(),
      py::arg("points") = py::none(), py::arg("triangle_media") = py::none(), py::arg("medium") = py::none(),
      py::arg("progress") = py::none(), py::arg("workspace") = py::none(), py::arg("diffusion_state") = py::none(),
      R"doc(Bake one frame: voxelize, evaluate the medium, render an RSM per light, seed (Eqs. 2-3), solve,
emit (Eq. 1), sample.

vertices: float (V,3) world-space positions, metres. triangles: int (T,3).
lights: list of Light. media: list of Medium (at least one).
params: BakeParams (resolution, voxel_size, margin, rsm_factor, connectivity, cutoff, channels, model,
  backend, return_volume, threads, memory_budget; BakeParams.limits() gives the ranges).
points: float (P,3) sample positions (default: the vertices).
triangle_media: int (T,) ids into media (default: media[0] everywhere).
medium: an optional MediumSource (the density of a heterogeneous medium and its inclusions).
progress: optional callable(fraction) -> bool; True cancels (raises Cancelled).
workspace: an optional BakeWorkspace kept by the caller between bakes of one object (CPU backend).
diffusion_state: an optional DiffusionState kept per object (model='diffusion': warm start from the
  previous frame on the CPU; ignored by the other models and the GPU).
Returns a dict: 'radiance' float32 (P,C) in emission-shader units, 'grid', 'times' (ms per stage),
and with return_volume 'volume' and 'paths' of shape (nx,ny,nz[,C]) (and 'density', the medium's
density on the grid, when a medium source was given).)doc");
}

}  // namespace lucent::bindings
