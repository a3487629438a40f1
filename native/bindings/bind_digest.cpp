// Digest (issue 16): the add-on's input hash of a frame's geometry, at memory speed (digest.h).
#include <pybind11/pybind11.h>

#include <string>

#include "bindings.h"
#include "lucent/digest.h"
#include "lucent/errors.h"

namespace lucent::bindings {

namespace py = pybind11;

void bind_digest(py::module_& m) {
  py::class_<ContentDigest>(m, "Digest", R"doc(A 128-bit XXH3 digest of a byte stream (xxHash 0.8).

Stable across runs and machines (the add-on keys its frame cache with it); not a cryptographic
hash. update() takes anything with the buffer protocol that is C-contiguous (bytes, a numpy array)
and hashes its bytes as they lie in memory; feeding a stream in pieces gives the digest of the
whole. hexdigest() gives 32 hex digits and may be called more than once.)doc")
      .def(py::init<>())
      .def(
          "update",
          [](ContentDigest& d, const py::object& obj) {
            // A ValueError naming what it needs, not pybind11's TypeError, for anything without the
            // buffer protocol (str, None, numbers): the bindings' error contract.
            if (!PyObject_CheckBuffer(obj.ptr()))
              throw InvalidArgument("Digest.update: data must be bytes or a C-contiguous array, got " +
                                    std::string(Py_TYPE(obj.ptr())->tp_name));
            py::buffer_info info = py::reinterpret_borrow<py::buffer>(obj).request();
            // The bytes as they lie: a strided view would hash other memory than its elements.
            py::ssize_t expect = info.itemsize;
            for (py::ssize_t k = info.ndim - 1; k >= 0; --k) {
              if (info.shape[k] > 1 && info.strides[k] != expect)
                throw InvalidArgument("Digest.update: the buffer is not C-contiguous (pass np.ascontiguousarray(a))");
              expect *= info.shape[k];
            }
            const std::size_t n = static_cast<std::size_t>(info.size) * static_cast<std::size_t>(info.itemsize);
            py::gil_scoped_release release;
            d.update(info.ptr, n);
          },
          py::arg("data"), "Appends data's bytes.")
      .def("hexdigest", &ContentDigest::hex, "32 hex digits of everything appended so far.");
}

}  // namespace lucent::bindings
