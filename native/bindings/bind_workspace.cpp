// BakeWorkspace (issue 16): the memory a caller keeps between bakes of one object (workspace.h).
#include <pybind11/pybind11.h>

#include "bindings.h"
#include "convert.h"
#include "lucent/resources.h"
#include "lucent/workspace.h"

namespace lucent::bindings {

void bind_workspace(py::module_& m) {
  py::class_<BakeWorkspace>(m, "BakeWorkspace", R"doc(Memory kept between CPU bakes of one object or live preview.

Pass it as bake(..., workspace=ws) frame after frame: the per-voxel arrays and the solver's scratch
stay mapped, so a frame reuses pages instead of faulting in new ones. Results are bit-identical with
and without it. It gives its memory back when the bake's resolution (or voxel size) changes, when it
holds more than min(cap_bytes, the bake's memory_budget) after a bake, when a bake would not fit the
budget otherwise, on release(), and when it is deleted. One bake at a time per workspace.

cap_bytes: int > 0 (default 2 GiB).)doc")
      .def(py::init([](py::handle cap) {
             return std::make_unique<BakeWorkspace>(
                 bytes_from_double(to_number(cap, "BakeWorkspace cap_bytes"), "BakeWorkspace cap_bytes"));
           }),
           py::arg("cap_bytes") = double(BakeWorkspace::kDefaultCap))
      .def("release", &BakeWorkspace::release, "Gives every buffer back now.")
      .def_property_readonly("bytes", &BakeWorkspace::bytes, "Bytes held now.")
      .def_property_readonly("cap_bytes", &BakeWorkspace::cap)
      .def_property_readonly(
          "bakes", [](const BakeWorkspace& w) { return w.stats().bakes; }, "Bakes begun.")
      .def_property_readonly(
          "maps", [](const BakeWorkspace& w) { return w.stats().maps; },
          "Buffers mapped so far: a frame that reused every buffer maps none.")
      .def_property_readonly(
          "releases", [](const BakeWorkspace& w) { return w.stats().releases; },
          "Times every buffer was given back (release(), a resolution change, the cap).")
      .def("__repr__", [](const BakeWorkspace& w) {
        return "lucent_native.BakeWorkspace(" + std::to_string(w.bytes() >> 20) + " MiB held, " +
               std::to_string(w.stats().bakes) + " bakes)";
      });
}

}  // namespace lucent::bindings
