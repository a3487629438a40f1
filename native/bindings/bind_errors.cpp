// The core's typed errors mapped one to one onto Python exceptions (errors.h):
//   InvalidArgument -> ValueError, BudgetExceeded / std::bad_alloc -> MemoryError,
//   IoError -> OSError, BackendUnavailable -> RuntimeError, Cancelled -> lucent_native.Cancelled
//   (or the Python error, e.g. KeyboardInterrupt, that caused it: run_released).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "lucent/errors.h"

namespace lucent::bindings {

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

}  // namespace lucent::bindings
