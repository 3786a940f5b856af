// The arithmetic of seiko.qp_layout, compiled: what stacks the blocks' rows into one QP.
//
//   gram_into(A, w, P):   P = Aᵀ diag(w) A      (the Hessian's dense part, once per state)
//
//   assemble_into(P_dense, A, w, b, diagonal, diagonal_weights, diagonal_targets,
//                 box, box_lower, box_upper, P, c, x_lower, x_upper):
//       P = P_dense + Σ_d diag(w_d)       at the columns ``diagonal`` (repeats add up)
//       c = −Aᵀ (w ∘ b) − Σ_d w_d ∘ b_d
//       x_lower = max over the bounds at each column ``box`` (−inf where none), x_upper = min (+inf)
//
// Eigen's products are as fast as numpy's BLAS at these sizes only when built for the CPU
// (SEIKO_MARCH=native, see setup.py): Talos' 50 × 46 Gram product takes ~4 µs then, against
// ~10 µs in Eigen's portable SSE2 build and ~8 µs for numpy's two calls. The layout owns every
// buffer (C-contiguous float64, int64 column indices) and fills the diagonal terms and the bounds
// from its blocks before the call. Plain CPython and numpy C API: one call per step replaces some
// thirty numpy calls on small slices, whose per-call overhead was most of their cost. Wrong shapes,
// dtypes or layouts raise ValueError; a column index out of range raises IndexError.

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include "_numpy_arguments.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>

namespace {

using seiko::checked;

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatrixMap = Eigen::Map<RowMatrix>;
using VectorMap = Eigen::Map<Eigen::VectorXd>;

MatrixMap matrix(PyArrayObject* a) {
  return MatrixMap(static_cast<double*>(PyArray_DATA(a)), PyArray_DIM(a, 0), PyArray_DIM(a, 1));
}
VectorMap vector(PyArrayObject* a) { return VectorMap(static_cast<double*>(PyArray_DATA(a)), PyArray_DIM(a, 0)); }
const npy_int64* indices(PyArrayObject* a) { return static_cast<const npy_int64*>(PyArray_DATA(a)); }

bool in_range(const npy_int64* columns, npy_intp count, npy_intp n) {
  for (npy_intp i = 0; i < count; ++i) {
    if (columns[i] < 0 || columns[i] >= n) {
      PyErr_Format(PyExc_IndexError, "column %lld outside the %lld variables", static_cast<long long>(columns[i]),
                   static_cast<long long>(n));
      return false;
    }
  }
  return true;
}

PyObject* gram_into(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 3) {
    PyErr_SetString(PyExc_TypeError, "gram_into(A, w, P)");
    return nullptr;
  }
  PyArrayObject *A, *w, *P;
  if (!(A = checked(args[0], NPY_DOUBLE, 2, -1, -1, "A"))) return nullptr;
  const npy_intp m = PyArray_DIM(A, 0), n = PyArray_DIM(A, 1);
  if (!(w = checked(args[1], NPY_DOUBLE, 1, m, -1, "w")) || !(P = checked(args[2], NPY_DOUBLE, 2, n, n, "P")))
    return nullptr;
  const MatrixMap a = matrix(A);
  matrix(P).noalias() = a.transpose() * (vector(w).asDiagonal() * a);
  Py_RETURN_NONE;
}

PyObject* assemble_into(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 14) {
    PyErr_SetString(PyExc_TypeError,
                    "assemble_into(P_dense, A, w, b, diagonal, diagonal_weights, diagonal_targets, box, box_lower, "
                    "box_upper, P, c, x_lower, x_upper)");
    return nullptr;
  }
  // Each check in turn: a failed one returns with its error set, the sizes it gives check the next.
  PyArrayObject *P_dense, *A, *w, *b, *diagonal, *dw, *db, *box, *lo, *hi, *P, *c, *x_lower, *x_upper;
  if (!(P_dense = checked(args[0], NPY_DOUBLE, 2, -1, -1, "P_dense"))) return nullptr;
  const npy_intp n = PyArray_DIM(P_dense, 0);
  if (PyArray_DIM(P_dense, 1) != n) {
    PyErr_SetString(PyExc_ValueError, "P_dense: expected a square matrix");
    return nullptr;
  }
  if (!(A = checked(args[1], NPY_DOUBLE, 2, -1, n, "A"))) return nullptr;
  const npy_intp m = PyArray_DIM(A, 0);
  if (!(w = checked(args[2], NPY_DOUBLE, 1, m, -1, "w")) || !(b = checked(args[3], NPY_DOUBLE, 1, m, -1, "b")) ||
      !(diagonal = checked(args[4], NPY_INT64, 1, -1, -1, "diagonal")))
    return nullptr;
  const npy_intp k = PyArray_DIM(diagonal, 0);
  if (!(dw = checked(args[5], NPY_DOUBLE, 1, k, -1, "diagonal_weights")) ||
      !(db = checked(args[6], NPY_DOUBLE, 1, k, -1, "diagonal_targets")) ||
      !(box = checked(args[7], NPY_INT64, 1, -1, -1, "box")))
    return nullptr;
  const npy_intp kb = PyArray_DIM(box, 0);
  if (!(lo = checked(args[8], NPY_DOUBLE, 1, kb, -1, "box_lower")) ||
      !(hi = checked(args[9], NPY_DOUBLE, 1, kb, -1, "box_upper")) || !(P = checked(args[10], NPY_DOUBLE, 2, n, n, "P")) ||
      !(c = checked(args[11], NPY_DOUBLE, 1, n, -1, "c")) || !(x_lower = checked(args[12], NPY_DOUBLE, 1, n, -1, "x_lower")) ||
      !(x_upper = checked(args[13], NPY_DOUBLE, 1, n, -1, "x_upper")))
    return nullptr;
  const npy_int64 *d = indices(diagonal), *bx = indices(box);
  if (!in_range(d, k, n) || !in_range(bx, kb, n)) return nullptr;

  MatrixMap p = matrix(P);
  p = matrix(P_dense);
  VectorMap cv = vector(c);
  cv.noalias() = -(matrix(A).transpose() * vector(w).cwiseProduct(vector(b)));
  const VectorMap weights = vector(dw), targets = vector(db);
  for (npy_intp i = 0; i < k; ++i) {
    p(d[i], d[i]) += weights[i];
    cv[d[i]] -= weights[i] * targets[i];
  }
  VectorMap lower = vector(x_lower), upper = vector(x_upper);
  lower.setConstant(-std::numeric_limits<double>::infinity());
  upper.setConstant(std::numeric_limits<double>::infinity());
  const VectorMap box_lower = vector(lo), box_upper = vector(hi);
  // As numpy's maximum and minimum: a NaN bound stays NaN (the solver refuses it), never dropped.
  for (npy_intp i = 0; i < kb; ++i) {
    double &l = lower[bx[i]], &u = upper[bx[i]];
    l = std::isnan(l) || std::isnan(box_lower[i]) ? NAN : std::max(l, box_lower[i]);
    u = std::isnan(u) || std::isnan(box_upper[i]) ? NAN : std::min(u, box_upper[i]);
  }
  Py_RETURN_NONE;
}

PyMethodDef methods[] = {
    {"gram_into", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)()>(gram_into)), METH_FASTCALL,
     "P = A^T diag(w) A, into P."},
    {"assemble_into", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)()>(assemble_into)), METH_FASTCALL,
     "The QP's P, c and variable bounds from the layout's buffers."},
    {nullptr, nullptr, 0, nullptr},
};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_qp_layout", "The arithmetic of seiko.qp_layout.", -1, methods};

}  // namespace

PyMODINIT_FUNC PyInit__qp_layout() {
  import_array();
  return PyModule_Create(&module);
}
