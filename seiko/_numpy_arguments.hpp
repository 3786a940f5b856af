// What the plain CPython/numpy kernels of seiko (_qp_layout.cpp, _pose_command.cpp) share: the
// check of an array argument they read and write in place. Include after <numpy/arrayobject.h>
// (each kernel is one translation unit, with its own import_array()).
#pragma once

namespace seiko {

// A writable C-contiguous array of ``type`` with ``ndim`` dimensions (rows, cols; -1: any), or
// nullptr with a ValueError set.
inline PyArrayObject* checked(PyObject* object, int type, int ndim, npy_intp rows, npy_intp cols, const char* name) {
  auto* array = reinterpret_cast<PyArrayObject*>(object);
  if (!PyArray_Check(object) || PyArray_TYPE(array) != type || PyArray_NDIM(array) != ndim ||
      !PyArray_IS_C_CONTIGUOUS(array) || !PyArray_ISWRITEABLE(array) ||
      (rows >= 0 && PyArray_DIM(array, 0) != rows) || (ndim == 2 && cols >= 0 && PyArray_DIM(array, 1) != cols)) {
    PyErr_Format(PyExc_ValueError, "%s: expected a writable C-contiguous %s array of %d dimension(s) of the expected size",
                 name, type == NPY_DOUBLE ? "float64" : "int64", ndim);
    return nullptr;
  }
  return array;
}

}  // namespace seiko
