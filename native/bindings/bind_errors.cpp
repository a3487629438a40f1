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
namespace {
// PyErr_SetString decodes the message as strict UTF-8 and, when that fails, raises the type with no
// arguments: a damaged .vdb's grid name or the reader's stderr line in the message gave a bare
// `OSError()` (fuzz seed 101 input 231). Undecodable bytes are kept as \xNN escapes instead.
void set_error(PyObject* type, const char* what) {
  PyObject* text = PyUnicode_DecodeUTF8(what, Py_ssize_t(std::strlen(what)), "backslashreplace");
  if (!text) return;  // only MemoryError: it is set
  PyErr_SetObject(type, text);
  Py_DECREF(text);
}
}  // namespace

void bind_errors(py::module_& m) {
  static py::exception<Cancelled> cancelled(m, "Cancelled", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Cancelled& e) {
      PyErr_SetString(cancelled.ptr(), "cancelled");
    } catch (const InvalidArgument& e) {
      set_error(PyExc_ValueError, e.what());
    } catch (const BudgetExceeded& e) {
      set_error(PyExc_MemoryError, e.what());
    } catch (const IoError& e) {
      set_error(PyExc_OSError, e.what());
    } catch (const BackendUnavailable& e) {
      set_error(PyExc_RuntimeError, e.what());
    } catch (const std::bad_alloc&) {
      PyErr_SetString(PyExc_MemoryError, "out of memory");
    }
  });
}

}  // namespace lucent::bindings
