/*
 * quadmpc_step: Python's call into a fused engine update without ctypes (quadmpc/engine/pystep.py).
 *
 * bind(update, ctx, inp, nx, u, nu) -> capsule holds the addresses of an engine's qe_update, its
 * context, its input buffer [t, x] (1 + nx doubles) and the applied input inside its output buffer
 * (nu doubles); the Python Engine that owns them keeps the capsule. step(capsule, t, x) writes t and
 * x into the input buffer, runs the update (without the GIL, as ctypes did) and returns a new
 * float64 array of the applied input. A t that is not a real number or an x that is not a
 * C-contiguous float64 array of nx entries raises TypeError before anything is written: the caller's
 * general path converts or rejects it.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <stdint.h>
#include <string.h>

#define QS_CAPSULE "quadmpc_step.binding"

typedef int (*qs_update_fn)(const void*);

typedef struct {
  qs_update_fn update;
  const void* ctx;
  double* inp;
  Py_ssize_t nx;
  const double* u;
  npy_intp nu;
} qs_binding;

static void qs_free(PyObject* capsule) { PyMem_Free(PyCapsule_GetPointer(capsule, QS_CAPSULE)); }

static PyObject* qs_bind(PyObject* self, PyObject* args) {
  unsigned long long update, ctx, inp, u;
  Py_ssize_t nx, nu;
  qs_binding* b;
  PyObject* capsule;
  (void)self;
  if (!PyArg_ParseTuple(args, "KKKnKn", &update, &ctx, &inp, &nx, &u, &nu)) return NULL;
  if (!update || !ctx || !inp || !u || nx < 0 || nu < 1) {
    PyErr_SetString(PyExc_ValueError, "bind: null address or nx < 0 or nu < 1");
    return NULL;
  }
  b = (qs_binding*)PyMem_Malloc(sizeof(qs_binding));
  if (!b) return PyErr_NoMemory();
  b->update = (qs_update_fn)(uintptr_t)update;
  b->ctx = (const void*)(uintptr_t)ctx;
  b->inp = (double*)(uintptr_t)inp;
  b->nx = nx;
  b->u = (const double*)(uintptr_t)u;
  b->nu = (npy_intp)nu;
  capsule = PyCapsule_New(b, QS_CAPSULE, qs_free);
  if (!capsule) PyMem_Free(b);
  return capsule;
}

static PyObject* qs_step(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
  qs_binding* b;
  PyArrayObject* x;
  PyObject* out;
  double t;
  (void)self;
  if (nargs != 3) {
    PyErr_SetString(PyExc_TypeError, "step(binding, t, x) takes 3 arguments");
    return NULL;
  }
  b = (qs_binding*)PyCapsule_GetPointer(args[0], QS_CAPSULE);
  if (!b) return NULL;
  t = PyFloat_AsDouble(args[1]);
  if (t == -1.0 && PyErr_Occurred()) return NULL;
  if (!PyArray_Check(args[2])) {
    PyErr_SetString(PyExc_TypeError, "x must be a numpy array");
    return NULL;
  }
  x = (PyArrayObject*)args[2];
  if (PyArray_TYPE(x) != NPY_DOUBLE || PyArray_NDIM(x) != 1 || PyArray_DIM(x, 0) != b->nx ||
      !PyArray_IS_C_CONTIGUOUS(x)) {
    PyErr_SetString(PyExc_TypeError, "x must be a C-contiguous float64 array of nx entries");
    return NULL;
  }
  out = PyArray_SimpleNew(1, &b->nu, NPY_DOUBLE);
  if (!out) return NULL;
  b->inp[0] = t;
  memcpy(b->inp + 1, PyArray_DATA(x), (size_t)b->nx * sizeof(double));
  Py_BEGIN_ALLOW_THREADS
  b->update(b->ctx);
  Py_END_ALLOW_THREADS
  memcpy(PyArray_DATA((PyArrayObject*)out), b->u, (size_t)b->nu * sizeof(double));
  return out;
}

static PyMethodDef qs_methods[] = {
    {"bind", qs_bind, METH_VARARGS, "bind(update, ctx, inp, nx, u, nu) -> binding of an engine's buffers"},
    {"step", (PyCFunction)(void (*)(void))qs_step, METH_FASTCALL, "step(binding, t, x) -> applied input"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef qs_module = {PyModuleDef_HEAD_INIT, "quadmpc_step", NULL, -1, qs_methods,
                                       NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_quadmpc_step(void) {
  import_array();
  return PyModule_Create(&qs_module);
}
