// The calibrated model and the scene-driven settings (model.h; issue 4).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "lucent/medium.h"
#include "lucent/model.h"

namespace lucent::bindings {

void bind_model(py::module_& m) {
  m.def(
      "calibrated_edge_sigma",
      [](py::handle medium) {
        Medium md = medium_from(medium, "medium");
        validate_medium(md, 0);
        CalibratedParams p = fitted_calibrated_params();
        std::array<double, 3> s;
        for (int c = 0; c < 3; ++c) s[c] = calibrated_edge_sigma(md.sigma_t[c], md.albedo[c], md.anisotropy, p);
        return s;
      },
      py::arg("medium"),
      "Per-channel edge extinction (1/m) that model='calibrated' charges per metre for a medium dict.");
  m.def(
      "calibrated_normalization",
      [](py::handle medium) {
        return calibrated_normalization(medium_from(medium, "medium"), fitted_calibrated_params());
      },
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
        for (auto md : media_obj) {
          media.push_back(medium_from(md, "media[" + std::to_string(media.size()) + "]"));
          validate_medium(media.back(), media.size() - 1);
        }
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

}  // namespace lucent::bindings
