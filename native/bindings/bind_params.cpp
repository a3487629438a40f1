// The bound settings of a bake (issue 9): Model, Backend, Light, Medium and BakeParams, with keyword
// constructors and read/write attributes. Conversion checks the Python type of each value and names
// the key (ValueError); the ranges are checked once, by the bake plan (plan.cpp), from BakeLimits.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <sstream>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "lucent/bake_params.h"
#include "lucent/lights.h"
#include "lucent/medium.h"

namespace lucent::bindings {

namespace {

py::tuple vec3_tuple(const glm::dvec3& v) { return py::make_tuple(v.x, v.y, v.z); }
py::tuple rgb_tuple(const std::array<float, 3>& c) { return py::make_tuple(c[0], c[1], c[2]); }

const char* model_name(Model m) {
  switch (m) {
    case Model::Paper: return "PAPER";
    case Model::Calibrated: return "CALIBRATED";
    case Model::Diffusion: return "DIFFUSION";
  }
  return "?";
}
const char* backend_name(Backend b) { return b == Backend::Gpu ? "GPU" : "CPU"; }

void set_params_key(BakeParams& p, const std::string& key, py::handle v) {
  const std::string k = "BakeParams." + key;
  if (key == "resolution") {
    p.voxelize.resolution = to_int(v, k);
  } else if (key == "voxel_size") {
    p.voxelize.voxel_size = to_number(v, k);
  } else if (key == "margin") {
    p.voxelize.margin = to_number(v, k);
  } else if (key == "rsm_factor") {
    p.rsm_factor = to_int(v, k);
  } else if (key == "connectivity") {
    p.connectivity = to_int(v, k);
  } else if (key == "cutoff") {
    p.cutoff = static_cast<float>(to_number(v, k));
  } else if (key == "channels") {
    p.channels = to_int(v, k);
  } else if (key == "model") {
    p.model = to_model(v, k);
  } else if (key == "backend") {
    p.backend = to_backend(v, k);
  } else if (key == "return_volume") {
    p.return_volume = to_bool(v, k);
  } else if (key == "threads") {
    p.threads = threads_from(to_int(v, k), k);
  } else if (key == "memory_budget") {
    // Bytes do not fit a size_t unless finite and > 0: that much is conversion, not a range check.
    p.voxelize.memory_budget = bytes_from_double(to_number(v, k), k.c_str());
  } else {
    throw InvalidArgument("unknown BakeParams key '" + key + "'");
  }
}

template <class T, class Set>
T from_kwargs(const py::kwargs& kw, Set set) {
  T x;
  for (auto item : kw) set(x, py::str(item.first).cast<std::string>(), item.second);
  return x;
}

}  // namespace

void bind_params(py::module_& m) {
  py::enum_<Model>(m, "Model", "The edge-cost model of a bake (docs/model.md).")
      .value("PAPER", Model::Paper, "Eqs. 1-3 of Ozawa et al. 2016 verbatim: edge cost = length * sigma_t")
      .value("CALIBRATED", Model::Calibrated, "edge cost and normalization fitted to Cycles")
      .value("DIFFUSION", Model::Diffusion,
             "the diffusion equation on the grid with a Robin boundary, exitance J / pi (issue 11)");
  py::enum_<Backend>(m, "Backend", "Where a bake or a solve runs.")
      .value("CPU", Backend::Cpu)
      .value("GPU", Backend::Gpu, "GLSL compute in a headless EGL context of the module's own (docs/gpu.md)");

  py::class_<Light>(m, "Light",
                    "A light in the engine's units (docs/lights.md). Keyword constructor: type ('SUN', 'POINT', "
                    "'SPOT', 'AREA'), position, direction (the way light travels), color (3,), strength (sun: W/m^2; "
                    "others: W/sr), spot_angle (rad), spot_blend, area_u / area_v (half-extents, m), area_samples.")
      .def(py::init([](const py::kwargs& kw) { return from_kwargs<Light>(kw, set_light_key); }))
      .def_property(
          "type", [](const Light& l) { return light_type_name(l.type); },
          [](Light& l, py::handle v) { set_light_key(l, "type", v); })
      .def_property(
          "position", [](const Light& l) { return vec3_tuple(l.position); },
          [](Light& l, py::handle v) { set_light_key(l, "position", v); })
      .def_property(
          "direction", [](const Light& l) { return vec3_tuple(l.direction); },
          [](Light& l, py::handle v) { set_light_key(l, "direction", v); })
      .def_property(
          "color", [](const Light& l) { return vec3_tuple(l.color); },
          [](Light& l, py::handle v) { set_light_key(l, "color", v); })
      .def_property(
          "strength", [](const Light& l) { return l.strength; },
          [](Light& l, py::handle v) { set_light_key(l, "strength", v); })
      .def_property(
          "spot_angle", [](const Light& l) { return l.spot_angle; },
          [](Light& l, py::handle v) { set_light_key(l, "spot_angle", v); })
      .def_property(
          "spot_blend", [](const Light& l) { return l.spot_blend; },
          [](Light& l, py::handle v) { set_light_key(l, "spot_blend", v); })
      .def_property(
          "area_u", [](const Light& l) { return vec3_tuple(l.area_u); },
          [](Light& l, py::handle v) { set_light_key(l, "area_u", v); })
      .def_property(
          "area_v", [](const Light& l) { return vec3_tuple(l.area_v); },
          [](Light& l, py::handle v) { set_light_key(l, "area_v", v); })
      .def_property(
          "area_samples", [](const Light& l) { return l.area_samples; },
          [](Light& l, py::handle v) { set_light_key(l, "area_samples", v); })
      .def("__repr__", [](const Light& l) {
        std::ostringstream s;
        s << "lucent_native.Light(type='" << light_type_name(l.type) << "', strength=" << l.strength << ")";
        return s.str();
      });

  py::class_<Medium>(m, "Medium",
                     "Optical properties of one medium: sigma_t (1/m), albedo (a number or 3 numbers each), "
                     "anisotropy (Henyey-Greenstein g), ior.")
      .def(py::init([](const py::kwargs& kw) { return from_kwargs<Medium>(kw, set_medium_key); }))
      .def_property(
          "sigma_t", [](const Medium& md) { return rgb_tuple(md.sigma_t); },
          [](Medium& md, py::handle v) { set_medium_key(md, "sigma_t", v); })
      .def_property(
          "albedo", [](const Medium& md) { return rgb_tuple(md.albedo); },
          [](Medium& md, py::handle v) { set_medium_key(md, "albedo", v); })
      .def_property(
          "anisotropy", [](const Medium& md) { return md.anisotropy; },
          [](Medium& md, py::handle v) { set_medium_key(md, "anisotropy", v); })
      .def_property(
          "ior", [](const Medium& md) { return md.ior; },
          [](Medium& md, py::handle v) { set_medium_key(md, "ior", v); })
      .def_property(
          "diffuse_entry", [](const Medium& md) { return md.diffuse_entry; },
          [](Medium& md, py::handle v) { set_medium_key(md, "diffuse_entry", v); })
      .def("__repr__", [](const Medium& md) {
        std::ostringstream s;
        s << "lucent_native.Medium(sigma_t=(" << md.sigma_t[0] << ", " << md.sigma_t[1] << ", " << md.sigma_t[2]
          << "), ior=" << md.ior << ")";
        return s.str();
      });

  py::class_<BakeParams> bp(m, "BakeParams",
                            "The settings of a bake; the defaults are the add-on's Preview preset and "
                            "BakeParams.limits() gives the ranges the bake checks.");
  bp.def(py::init([](const py::kwargs& kw) { return from_kwargs<BakeParams>(kw, set_params_key); }));
#define LUCENT_PARAM(name, getter)                       \
  bp.def_property(                                       \
      #name, [](const BakeParams& p) { return getter; }, \
      [](BakeParams& p, py::handle v) { set_params_key(p, #name, v); })
  LUCENT_PARAM(resolution, p.voxelize.resolution);
  LUCENT_PARAM(voxel_size, p.voxelize.voxel_size);
  LUCENT_PARAM(margin, p.voxelize.margin);
  LUCENT_PARAM(rsm_factor, p.rsm_factor);
  LUCENT_PARAM(connectivity, p.connectivity);
  LUCENT_PARAM(cutoff, p.cutoff);
  LUCENT_PARAM(channels, p.channels);
  LUCENT_PARAM(model, p.model);
  LUCENT_PARAM(backend, p.backend);
  LUCENT_PARAM(return_volume, p.return_volume);
  LUCENT_PARAM(threads, p.threads);
  LUCENT_PARAM(memory_budget, p.voxelize.memory_budget);
#undef LUCENT_PARAM
  bp.def_static(
      "limits",
      [] {
        using L = BakeLimits;
        const double inf = std::numeric_limits<double>::infinity();
        py::dict d;
        d["resolution"] = py::make_tuple(L::kMinResolution, L::kMaxResolution);
        d["voxel_size"] = py::make_tuple(0.0, inf);  // 0: use resolution; else finite > 0
        d["margin"] = py::make_tuple(0.0, inf);
        d["rsm_factor"] = py::make_tuple(L::kMinRsmFactor, L::kMaxRsmFactor);
        d["connectivity"] = py::make_tuple(L::kConnectivities[0], L::kConnectivities[1], L::kConnectivities[2]);
        d["cutoff"] = py::make_tuple(0.0, inf);
        d["channels"] = py::make_tuple(L::kChannels[0], L::kChannels[1]);
        d["model"] = py::make_tuple("PAPER", "CALIBRATED", "DIFFUSION");
        d["backend"] = py::make_tuple("CPU", "GPU");
        d["threads"] = py::make_tuple(0, py::none());
        d["memory_budget"] = py::make_tuple(1, py::none());
        return d;
      },
      "The ranges and values the bake accepts: (lo, hi) for numbers (None: unbounded), the values for "
      "connectivity, channels, model and backend.");
  bp.def("__repr__", [](const BakeParams& p) {
    std::ostringstream s;
    s << "lucent_native.BakeParams(resolution=" << p.voxelize.resolution << ", voxel_size=" << p.voxelize.voxel_size
      << ", margin=" << p.voxelize.margin << ", rsm_factor=" << p.rsm_factor << ", connectivity=" << p.connectivity
      << ", cutoff=" << p.cutoff << ", channels=" << p.channels << ", model=" << model_name(p.model)
      << ", backend=" << backend_name(p.backend) << ", return_volume=" << (p.return_volume ? "True" : "False")
      << ", threads=" << p.threads << ", memory_budget=" << p.voxelize.memory_budget << ")";
    return s.str();
  });
}

}  // namespace lucent::bindings
