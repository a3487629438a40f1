// name_argument_errors (convert.h): pybind11's overload TypeError ("incompatible function arguments",
// which lists the signature and the types it was given) becomes a ValueError that names the one
// argument that is wrong and what it must be, as the typed scalars of convert.cpp do (issue 17:
// every error is a documented type with a message naming what was wrong). Done once for the whole
// module, after every bind_* function, so no binding carries its own checks.
#include <pybind11/pybind11.h>

#include <algorithm>
#include <limits>
#include <string>
#include <vector>

#include "convert.h"

namespace lucent::bindings {

namespace {

struct Parameter {
  std::string name;
  std::string type;  // as pybind11 prints it: "int", "Optional[float]", "lucent_native.BakeParams", ...
  bool has_default = false;
};

struct Signature {
  std::string function;
  std::string line;  // "f(a: int, ...) -> T", for the message when no one argument is to blame
  std::vector<Parameter> parameters;
  bool plain = true;  // no *args, **kwargs or keyword-only marker: positions map to names
};

// Splits "a: int, b: Dict[str, int] = {'x': 1}" at the commas outside brackets and quotes.
std::vector<std::string> split_top(const std::string& s) {
  std::vector<std::string> parts;
  int depth = 0;
  char quote = 0;
  std::string cur;
  for (char c : s) {
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '\'' || c == '"') {
      quote = c;
    } else if (c == '[' || c == '(' || c == '{') {
      ++depth;
    } else if (c == ']' || c == ')' || c == '}') {
      --depth;
    } else if (c == ',' && depth == 0) {
      parts.push_back(cur);
      cur.clear();
      continue;
    }
    cur += c;
  }
  if (cur.find_first_not_of(' ') != std::string::npos) parts.push_back(cur);
  return parts;
}

std::string trim(const std::string& s) {
  auto b = s.find_first_not_of(' '), e = s.find_last_not_of(' ');
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

// The signature line pybind11 puts first in a function's __doc__: "f(a: int, b: str = 'x') -> T".
Signature parse_signature(const std::string& name, const std::string& doc) {
  Signature sig{name, doc.substr(0, doc.find('\n')), {}, true};
  if (doc.rfind(name + "(", 0) != 0) {
    sig.plain = false;  // an overload set, or no signature: leave pybind11's message alone
    return sig;
  }
  std::size_t open = name.size(), depth = 0, close = open;
  for (; close < doc.size(); ++close) {
    if (doc[close] == '(' || doc[close] == '[') ++depth;
    if ((doc[close] == ')' || doc[close] == ']') && --depth == 0) break;
  }
  for (const std::string& part : split_top(doc.substr(open + 1, close - open - 1))) {
    std::string p = trim(part);
    if (p.empty() || p[0] == '*') sig.plain = false;
    Parameter a;
    auto colon = p.find(": "), eq = p.find(" = ");
    a.name = trim(p.substr(0, std::min(colon, eq)));
    if (colon != std::string::npos) a.type = trim(p.substr(colon + 2, eq == std::string::npos ? eq : eq - colon - 2));
    a.has_default = eq != std::string::npos;
    sig.parameters.push_back(a);
  }
  return sig;
}

// Whether pybind11 could convert value to type; "" when it could, else what it must be. As
// permissive as pybind11's own casters (convert mode), so the argument named is the one it refused.
std::string mismatch(py::handle value, const std::string& type, const py::module_& m) {
  PyObject* o = value.ptr();
  const std::string opt = "Optional[";
  if (type.rfind(opt, 0) == 0)
    return value.is_none() ? "" : mismatch(value, type.substr(opt.size(), type.size() - opt.size() - 1), m);
  if (type == "int") {
    if (PyFloat_Check(o) || !(PyLong_Check(o) || PyIndex_Check(o))) return "an integer";
    py::object index = py::reinterpret_steal<py::object>(PyNumber_Index(o));
    if (!index) {
      PyErr_Clear();
      return "an integer";
    }
    int overflow = 0;
    long long v = PyLong_AsLongLongAndOverflow(index.ptr(), &overflow);
    if (v == -1 && PyErr_Occurred()) PyErr_Clear();
    if (overflow != 0 || v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
      return "an integer in the int32 range";
    return "";
  }
  if (type == "float") {
    if (PyFloat_Check(o) || PyLong_Check(o)) return "";
    double d = PyFloat_AsDouble(o);
    if (d == -1.0 && PyErr_Occurred()) {
      PyErr_Clear();
      return "a number";
    }
    return "";
  }
  if (type == "str") return PyUnicode_Check(o) || PyBytes_Check(o) ? "" : "a string";
  if (type == "bool") {
    if (PyBool_Check(o) || value.is_none()) return "";
    PyNumberMethods* n = Py_TYPE(o)->tp_as_number;
    return n && n->nb_bool ? "" : "a bool";
  }
  if (type == "dict") return PyDict_Check(o) ? "" : "a dict";
  if (type == "list") return PyList_Check(o) ? "" : "a list";
  if (type.rfind("Callable", 0) == 0) return PyCallable_Check(o) ? "" : "callable";
  const std::string own = "lucent_native.";
  if (type.rfind(own, 0) == 0 && py::hasattr(m, type.substr(own.size()).c_str())) {
    py::object cls = m.attr(type.substr(own.size()).c_str());
    return py::isinstance(value, cls) ? "" : "a " + type;
  }
  return "";  // handle, object, arrays and containers: the body checks them and names them itself
}

// The message for a call pybind11 refused: a wrong count or keyword, or the first wrong-typed value.
std::string diagnose(const Signature& sig, const py::args& args, const py::kwargs& kwargs, const py::module_& m) {
  const std::string f = sig.function + "(): ";
  const auto& ps = sig.parameters;
  if (args.size() > ps.size())
    return f + "takes at most " + std::to_string(ps.size()) + " arguments, got " + std::to_string(args.size());
  std::vector<py::handle> given(ps.size());
  for (std::size_t i = 0; i < args.size(); ++i) given[i] = args[i];
  for (auto kv : kwargs) {
    std::string key = py::str(kv.first);
    std::size_t i = 0;
    while (i < ps.size() && ps[i].name != key) ++i;
    if (i == ps.size()) return f + "unknown keyword argument '" + key + "'";
    if (given[i]) return f + "got two values for '" + key + "'";
    given[i] = kv.second;
  }
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (!given[i]) {
      if (!ps[i].has_default) return f + "missing argument '" + ps[i].name + "'";
      continue;
    }
    std::string want = mismatch(given[i], ps[i].type, m);
    if (!want.empty()) return f + ps[i].name + " must be " + want + ", got " + type_name(given[i]);
  }
  return f + "the arguments do not match " + sig.line;
}

}  // namespace

void name_argument_errors(py::module_& m) {
  py::dict attrs = m.attr("__dict__");
  std::vector<std::pair<std::string, py::object>> functions;
  for (auto kv : attrs) {
    // Module-level pybind11 functions only (classes and their methods keep pybind11's behaviour).
    if (!PyCFunction_Check(kv.second.ptr()) || !py::hasattr(kv.second, "__doc__")) continue;
    functions.emplace_back(py::str(kv.first), py::reinterpret_borrow<py::object>(kv.second));
  }
  for (auto& [name, original] : functions) {
    std::string doc = original.attr("__doc__").is_none() ? "" : py::str(original.attr("__doc__"));
    Signature sig = parse_signature(name, doc);
    if (!sig.plain) continue;
    py::options options;
    options.disable_function_signatures();  // the wrapper's __doc__ is the original's, signature included
    m.attr(name.c_str()) = py::cpp_function(
        [sig, original, m](const py::args& args, const py::kwargs& kwargs) -> py::object {
          try {
            return original(*args, **kwargs);
          } catch (py::error_already_set& e) {
            if (!e.matches(PyExc_TypeError) ||
                std::string(e.what()).find("incompatible function arguments") == std::string::npos)
              throw;
            throw InvalidArgument(diagnose(sig, args, kwargs, m));
          }
        },
        py::name(name.c_str()), py::scope(m), py::doc(doc.c_str()));
  }
}

}  // namespace lucent::bindings
