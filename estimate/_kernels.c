/* The Kalman engine's kernels in C (estimate._kernels), the fast path of the compiled engine;
 * see estimate/kernels.py, which chooses them (or the numba kernels where this extension could
 * not be built) and documents the Python signatures.
 *
 * The same algorithms, arguments and status codes as the numba kernels (estimate/kalman_jit.py,
 * rts_jit.py, discretise_jit.py, covariance_jit.py, which document the algebra): Joseph-form
 * scalar updates, Cholesky factorisations as definiteness checks, the innovation gate with
 * re-acquisition, the lean RTS pass recomputing each predicted covariance from the filtered one
 * by the forward pass's own operations. This file holds the arguments' checks and the module;
 * the kernels are in _kernels_filter.h (the forward filter, the likelihood), _kernels_smooth.h
 * (the RTS passes) and _kernels_model.h (the discretisation, the covariance-only propagation,
 * the flight mean's cross terms, the transition rows), their small matrix algebra in
 * _kernels_linalg.h. The numbers agree with the numba kernels' and the NumPy reference's to
 * rounding (tests/test_kernels_c.py; estimate/kernels_check.py checks a build on load).
 *
 * Every array is taken through the buffer protocol, C-contiguous, of the kind and shape the
 * kernel needs (else ValueError naming the argument; nothing is written); the GIL is released
 * while a kernel runs, so that the streamed run's threads overlap. A kernel returns
 * (status, epoch): 0 fine, else the code of estimate.kalman_jit.FAILURES and where.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "_kernels_linalg.h"

/* ---- arguments: arrays through the buffer protocol ------------------------------------------ */

#define MAX_ARRAYS 24
#define ANY (-1)

typedef struct {
    Py_buffer v[MAX_ARRAYS];
    int n;
} Arrays;

static void release(Arrays *a) {
    for (int i = 0; i < a->n; i++)
        PyBuffer_Release(&a->v[i]);
    a->n = 0;
}

/* o as a C-contiguous array of `kind` ('d' float64, 'q' int64, '?' bool) with nd dimensions of
 * the sizes s0..s3 (ANY: any size); its data, or NULL with an exception set. */
static void *take(Arrays *a, PyObject *o, char kind, int writable, const char *name, int nd,
                  Py_ssize_t s0, Py_ssize_t s1, Py_ssize_t s2, Py_ssize_t s3) {
    Py_buffer *v = &a->v[a->n];
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, v, flags) < 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s: not a C-contiguous%s array", name,
                     writable ? " writable" : "");
        return NULL;
    }
    a->n++;
    const char *f = v->format ? v->format : "B";
    if (*f == '@' || *f == '=' || *f == '<')
        f++;
    int ok;
    if (kind == 'd')
        ok = f[0] == 'd' && f[1] == 0 && v->itemsize == 8;
    else if (kind == 'q')
        ok = (f[0] == 'q' || f[0] == 'l') && f[1] == 0 && v->itemsize == 8;
    else
        ok = f[0] == '?' && f[1] == 0 && v->itemsize == 1;
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "%s: dtype %s expected, got format '%s'", name,
                     kind == 'd' ? "float64" : kind == 'q' ? "int64" : "bool", v->format);
        return NULL;
    }
    const Py_ssize_t want[4] = {s0, s1, s2, s3};
    if (v->ndim != nd) {
        PyErr_Format(PyExc_ValueError, "%s: %d dimensions expected, got %d", name, nd, v->ndim);
        return NULL;
    }
    for (int d = 0; d < nd; d++)
        if (want[d] != ANY && v->shape[d] != want[d]) {
            PyErr_Format(PyExc_ValueError, "%s: size %zd expected in dimension %d, got %zd", name,
                         want[d], d, v->shape[d]);
            return NULL;
        }
    return v->buf;
}

/* the size of dimension d of the array taken last */
static Py_ssize_t dim(const Arrays *a, int d) { return a->v[a->n - 1].shape[d]; }

static PyObject *no_memory(Arrays *a) {
    release(a);
    return PyErr_NoMemory();
}

/* 1 when k states fit the kernels' work space (k ≤ MAXK), else 0 with ValueError */
static int small_enough(Py_ssize_t k) {
    if (k < 1 || k > MAXK) {
        PyErr_Format(PyExc_ValueError, "%zd states: the C kernels take 1 to %d", k, MAXK);
        return 0;
    }
    return 1;
}

#define KK(k) ((Py_ssize_t)(k) * (k))

/* Each kernel's body is an always-inlined function of k, called through SPECIALISE: with k a
 * constant (16, the 3-D model; 10, the channel model) the compiler unrolls and vectorises the
 * k-long loops, ~20 % faster than with k a variable. */
#define INLINE static inline __attribute__((always_inline))
#define SPECIALISE(body, k, ...) \
    ((k) == 16 ? body(__VA_ARGS__, 16) : (k) == 10 ? body(__VA_ARGS__, 10) : body(__VA_ARGS__, (k)))

/* a kernel: its arguments (a struct of the kernel's own), work space; returns its status (0
 * fine) and sets *epoch where it failed */
typedef int (*Kernel)(const void *ctx, double *work, Py_ssize_t *epoch);

/* run(ctx) with `bytes` of work space, the GIL released, then the arrays released: (status,
 * epoch), or None for a kernel without a status (`none`); NULL out of memory */
static PyObject *call(Arrays *a, Kernel run, const void *ctx, size_t bytes, int none) {
    double *work = malloc(bytes ? bytes : sizeof(double));
    if (!work)
        return no_memory(a);
    Py_ssize_t epoch = 0;
    int status;
    Py_BEGIN_ALLOW_THREADS
    status = run(ctx, work, &epoch);
    Py_END_ALLOW_THREADS
    free(work);
    release(a);
    if (none)
        Py_RETURN_NONE;
    return Py_BuildValue("(in)", status, epoch);
}

#include "_kernels_filter.h"
#include "_kernels_smooth.h"
#include "_kernels_model.h"

/* ---- the module ------------------------------------------------------------------------------ */

static PyMethodDef methods[] = {
    {"forward", py_forward, METH_VARARGS,
     "forward(Phi, Qd, z, H, R, x0, P0, gate, reacquire_after, predict_first, streak, x_pred, "
     "P_pred, x_filt, P_filt, innov, innov_var, nis, dof, rejected) -> (status, epoch)"},
    {"rts", py_rts, METH_VARARGS,
     "rts(x_filt, P_filt, x_pred, P_pred, Phi, xs, Ps, G) -> (status, epoch)"},
    {"rts_lean", py_rts_lean, METH_VARARGS,
     "rts_lean(x, P, x_pred, Phi, Qd, G, A, W, cross) -> (status, epoch)"},
    {"rts_gains", py_rts_gains, METH_VARARGS, "rts_gains(P, Phi, Qd, Pp, B) -> (status, epoch)"},
    {"rts_recursion", py_rts_recursion, METH_VARARGS,
     "rts_recursion(x, P, x_pred, Pp, B, A, W, cross, lowest) -> (status, epoch)"},
    {"series", py_series, METH_VARARGS, "series(F, Q, h, Phi, Qd, symmetrise) -> None"},
    {"compose", py_compose, METH_VARARGS, "compose(Phi, Qd, j) -> None"},
    {"log_likelihood", py_log_likelihood, METH_VARARGS,
     "log_likelihood(Phi, Qd, x0, P0, z, H, R, ll) -> (status, epoch)"},
    {"propagate", py_propagate, METH_VARARGS, "propagate(Phi, Qd, P0, lo, hi, out) -> None"},
    {"mean_cross", py_mean_cross, METH_VARARGS, "mean_cross(A, G, Ps, out) -> None"},
    {"transition_rows", py_transition_rows, METH_VARARGS,
     "transition_rows(Phi_u, step, H, A) -> None"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels", "The Kalman engine's kernels in C.", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
