// The world-frame pose errors of the QP's pose rows, compiled (seiko.pose_error documents them).
//
//   position_error_into(p_t, p, c, s, out):  out = s · clampNorm(p_t − p, c)
//   rotation_error_into(R_t, R, c, s, out):  out = s · clampNorm(log3(R_t Rᵀ), c)
//
// clampNorm(e, c) = e · min(1, c / |e|). log3 is Pinocchio's (header-only here). Plain CPython
// and numpy C API rather than Boost.Python: the functions run a few times per 2 ms step on
// 3-vectors, where a call's conversions would cost more than the arithmetic. Arrays of any
// strides are read (a transposed rotation is a view); ``out`` is any writable float64 array of
// three elements.

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <pinocchio/spatial.hpp>

#include <cmath>

namespace {

// A float64 numpy array of the given shape (rows × 3, or 3 when rows == 0), or a Python error.
PyArrayObject* float_array(PyObject* object, int rows, const char* name, bool writable = false) {
  auto* array = reinterpret_cast<PyArrayObject*>(object);
  const bool vector = rows == 0;
  if (!PyArray_Check(object) || PyArray_TYPE(array) != NPY_DOUBLE || PyArray_NDIM(array) != (vector ? 1 : 2) ||
      PyArray_DIM(array, 0) != (vector ? 3 : rows) || (!vector && PyArray_DIM(array, 1) != 3)) {
    PyErr_Format(PyExc_ValueError, "%s must be a float64 array of shape %s", name, vector ? "(3,)" : "(3, 3)");
    return nullptr;
  }
  if (writable && !PyArray_ISWRITEABLE(array)) {
    PyErr_Format(PyExc_ValueError, "%s must be writable", name);
    return nullptr;
  }
  return array;
}

Eigen::Vector3d vector3(PyArrayObject* array) {
  const char* data = PyArray_BYTES(array);
  const npy_intp stride = PyArray_STRIDE(array, 0);
  return {*reinterpret_cast<const double*>(data), *reinterpret_cast<const double*>(data + stride),
          *reinterpret_cast<const double*>(data + 2 * stride)};
}

Eigen::Matrix3d matrix3(PyArrayObject* array) {
  Eigen::Matrix3d m;
  const char* data = PyArray_BYTES(array);
  const npy_intp row = PyArray_STRIDE(array, 0), column = PyArray_STRIDE(array, 1);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = *reinterpret_cast<const double*>(data + i * row + j * column);
  return m;
}

// out = scale · clampNorm(error, max_norm); None on success.
PyObject* write_clamped(const Eigen::Vector3d& error, double max_norm, double scale, PyArrayObject* out) {
  const double norm = error.norm();
  const double factor = norm > max_norm ? scale * (max_norm / norm) : scale;
  char* data = PyArray_BYTES(out);
  const npy_intp stride = PyArray_STRIDE(out, 0);
  for (int i = 0; i < 3; ++i) *reinterpret_cast<double*>(data + i * stride) = factor * error[i];
  Py_RETURN_NONE;
}

// The arguments (target, current, max_norm, scale, out): ``rows`` 0 for 3-vectors, 3 for rotations.
struct Arguments {
  PyArrayObject *target, *current, *out;
  double max_norm, scale;
};

bool parse(PyObject* const* args, Py_ssize_t nargs, int rows, const char* usage, const char* current, Arguments& a) {
  if (nargs != 5) {
    PyErr_SetString(PyExc_TypeError, usage);
    return false;
  }
  a.target = float_array(args[0], rows, "target");
  a.current = a.target ? float_array(args[1], rows, current) : nullptr;
  a.out = a.current ? float_array(args[4], 0, "out", true) : nullptr;
  if (!a.out) return false;
  a.max_norm = PyFloat_AsDouble(args[2]);
  a.scale = PyFloat_AsDouble(args[3]);
  return !PyErr_Occurred();
}

PyObject* position_error_into(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  Arguments a;
  if (!parse(args, nargs, 0, "position_error_into(target, position, max_norm, scale, out)", "position", a)) return nullptr;
  return write_clamped(vector3(a.target) - vector3(a.current), a.max_norm, a.scale, a.out);
}

PyObject* rotation_error_into(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  Arguments a;
  if (!parse(args, nargs, 3, "rotation_error_into(target, rotation, max_norm, scale, out)", "rotation", a)) return nullptr;
  const Eigen::Matrix3d difference = matrix3(a.target) * matrix3(a.current).transpose();
  return write_clamped(pinocchio::log3(difference), a.max_norm, a.scale, a.out);
}

PyMethodDef methods[] = {
    {"position_error_into", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)()>(position_error_into)),
     METH_FASTCALL, "out = scale * clampNorm(target - position, max_norm)"},
    {"rotation_error_into", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)()>(rotation_error_into)),
     METH_FASTCALL, "out = scale * clampNorm(log3(target @ rotation.T), max_norm)"},
    {nullptr, nullptr, 0, nullptr},
};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_pose_error", "Pose errors of the QP's pose rows.", -1, methods};

}  // namespace

PyMODINIT_FUNC PyInit__pose_error() {
  import_array();
  return PyModule_Create(&module);
}
