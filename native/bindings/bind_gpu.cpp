// Information about the GPU backend's GL context (gpu.h).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "lucent/gpu.h"

namespace lucent::bindings {

void bind_gpu(py::module_& m) {
  m.def(
      "gpu_info",
      [] {
        py::gil_scoped_release release;
        return gpu::device_info();
      },
      "The GL context the GPU backend uses; raises RuntimeError if GL 4.3 compute is unavailable.");
}

}  // namespace lucent::bindings
