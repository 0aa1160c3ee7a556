/* The Kalman engine's kernels in C (estimate._kernels), the fast path of the compiled engine;
 * see estimate/kernels.py, which chooses them (or the numba kernels where this extension could
 * not be built) and documents the Python signatures.
 *
 * The same algorithms, arguments and status codes as the numba kernels (estimate/kalman_jit.py,
 * rts_jit.py, discretise_jit.py, covariance_jit.py, which document the algebra): Joseph-form
 * scalar updates, Cholesky factorisations as definiteness checks, the innovation gate with
 * re-acquisition, the lean RTS pass recomputing each predicted covariance from the filtered one
 * by the forward pass's own operations. The small matrix algebra is _kernels_linalg.h. The
 * numbers agree with the numba kernels' and the NumPy reference's to rounding
 * (tests/test_kernels_c.py).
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

static int small_enough(Py_ssize_t k, Py_ssize_t q) {
    if (k < 1 || k > MAXK || q > (1 << 20)) {
        PyErr_Format(PyExc_ValueError, "%zd states: the C kernels take 1 to %d", k, MAXK);
        return 0;
    }
    return 1;
}

#define KK(k) ((Py_ssize_t)(k) * (k))

/* ---- the forward filter --------------------------------------------------------------------- */

typedef struct {
    const double *Phi, *Qd, *z, *H, *R, *x0, *P0;
    double gate;
    Py_ssize_t reacquire_after;
    int predict_first, keep_pred;
    int64_t *streak;
    double *x_pred, *P_pred, *x_filt, *P_filt, *innov, *innov_var, *nis;
    int64_t *dof;
    uint8_t *rejected;
    Py_ssize_t n, m;
    int k;
} Forward;

/* Each kernel's body is an always-inlined function of k, called through SPECIALISE: with k a
 * constant (16, the 3-D model; 10, the channel model) the compiler unrolls and vectorises the
 * k-long loops, ~20 % faster than with k a variable. */
#define INLINE static inline __attribute__((always_inline))
#define SPECIALISE(body, k, ...) \
    ((k) == 16 ? body(__VA_ARGS__, 16) : (k) == 10 ? body(__VA_ARGS__, 10) : body(__VA_ARGS__, (k)))

/* estimate.kalman_jit.forward: the filter over all epochs; 0 or a status with *epoch */
INLINE int forward_body(const Forward *f, double *work, Py_ssize_t *epoch, const int k) {
    const Py_ssize_t n = f->n, m = f->m;
    double *x = work, *xt = x + k, *Ph = xt + k, *K = Ph + k, *Mh = K + k;
    double *P = Mh + k, *L = P + KK(k), *M = L + KK(k), *T = M + KK(k), *Ft = T + KK(k);
    double *nu = Ft + KK(k), *sd = nu + m;
    int64_t *idx = (int64_t *)(sd + m), *cnt = idx + m, *nz = cnt + m; /* nz: m × k */
    uint8_t *ok = (uint8_t *)(nz + m * k);
    memcpy(x, f->x0, sizeof(double) * k);
    for (int i = 0; i < k; i++)
        for (int j = 0; j < k; j++)
            P[i * k + j] = 0.5 * (f->P0[i * k + j] + f->P0[j * k + i]);
    memset(L, 0, sizeof(double) * KK(k));
    if (!chol(P, L, k, k)) {
        *epoch = 0;
        return 1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        if (i > 0 || f->predict_first) {
            const double *F = f->Phi + i * KK(k);
            for (int a = 0; a < k; a++) { /* x ← F x */
                double t = 0.0;
                for (int b = 0; b < k; b++)
                    t += F[a * k + b] * x[b];
                xt[a] = t;
            }
            memcpy(x, xt, sizeof(double) * k);
            predict(F, P, f->Qd + i * KK(k), T, Ft, P, k);
        }
        memcpy(f->x_pred + i * k, x, sizeof(double) * k);
        memcpy(f->P_pred + (f->keep_pred ? i : 0) * KK(k), P, sizeof(double) * KK(k));
        const double *zi = f->z + i * m, *Hi = f->H + i * m * k, *Ri = f->R + i * m;
        Py_ssize_t a = 0;
        for (Py_ssize_t j = 0; j < m; j++)
            if (isfinite(zi[j])) {
                idx[a] = j;
                cnt[a] = nonzeros(Hi + j * k, nz + a * k, k);
                a++;
            }
        if (a > 0) {
            for (Py_ssize_t r = 0; r < a; r++) { /* each component against the prediction */
                const Py_ssize_t j = idx[r];
                const double *h = Hi + j * k;
                const double hPh = project(P, h, nz + r * k, (int)cnt[r], Ph, k);
                double t = zi[j];
                for (int e = 0; e < cnt[r]; e++)
                    t -= h[nz[r * k + e]] * x[nz[r * k + e]];
                nu[r] = t;
                sd[r] = hPh + Ri[j];
                if (!(sd[r] > 0.0)) {
                    *epoch = i;
                    return 2;
                }
                f->innov[i * m + j] = nu[r];
                f->innov_var[i * m + j] = sd[r];
            }
            Py_ssize_t n_ok = 0;
            for (Py_ssize_t r = 0; r < a; r++) {
                int good = fabs(nu[r]) <= f->gate * sqrt(sd[r]);
                const Py_ssize_t j = idx[r];
                if (good)
                    f->streak[j] = 0;
                else {
                    f->streak[j] += 1;
                    if (f->streak[j] > f->reacquire_after)
                        good = 1;
                }
                ok[r] = (uint8_t)good;
                if (good)
                    n_ok++;
                else
                    f->rejected[i * m + j] = 1;
            }
            if (n_ok > 0) {
                double t = 0.0;
                for (Py_ssize_t r = 0; r < a; r++) {
                    if (!ok[r])
                        continue;
                    const Py_ssize_t j = idx[r];
                    double v;
                    const double sr = scalar_update(x, P, Hi + j * k, nz + r * k, (int)cnt[r],
                                                    zi[j], Ri[j], Ph, K, Mh, M, &v, k);
                    if (!(sr > 0.0)) {
                        *epoch = i;
                        return 3;
                    }
                    t += v * v / sr;
                }
                f->nis[i] = t;
                f->dof[i] = n_ok;
            }
        }
        if (!chol(P, L, k, k)) {
            *epoch = i;
            return 4;
        }
        memcpy(f->x_filt + i * k, x, sizeof(double) * k);
        memcpy(f->P_filt + i * KK(k), P, sizeof(double) * KK(k));
    }
    *epoch = 0;
    return 0;
}

static int forward_run(const Forward *f, double *work, Py_ssize_t *epoch) {
    return SPECIALISE(forward_body, f->k, f, work, epoch);
}

static PyObject *py_forward(PyObject *self, PyObject *args) {
    PyObject *o[20];
    double gate;
    Py_ssize_t reacquire;
    int predict_first;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOOdnpOOOOOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5],
                          &o[6], &gate, &reacquire, &predict_first, &o[10], &o[11], &o[12],
                          &o[13], &o[14], &o[15], &o[16], &o[17], &o[18], &o[19]))
        return NULL;
    Arrays a = {.n = 0};
    Forward f = {.gate = gate, .reacquire_after = reacquire, .predict_first = predict_first};
    if (!(f.z = take(&a, o[2], 'd', 0, "z", 2, ANY, ANY, 0, 0)))
        goto fail;
    f.n = dim(&a, 0);
    f.m = dim(&a, 1);
    if (!(f.x0 = take(&a, o[5], 'd', 0, "x0", 1, ANY, 0, 0, 0)))
        goto fail;
    const Py_ssize_t n = f.n, m = f.m, k = dim(&a, 0);
    f.k = (int)k;
    if (!small_enough(k, 0) || !(f.Phi = take(&a, o[0], 'd', 0, "Phi", 3, n, k, k, 0)) ||
        !(f.Qd = take(&a, o[1], 'd', 0, "Qd", 3, n, k, k, 0)) ||
        !(f.H = take(&a, o[3], 'd', 0, "H", 3, n, m, k, 0)) ||
        !(f.R = take(&a, o[4], 'd', 0, "R", 2, n, m, 0, 0)) ||
        !(f.P0 = take(&a, o[6], 'd', 0, "P0", 2, k, k, 0, 0)) ||
        !(f.streak = take(&a, o[10], 'q', 1, "streak", 1, m, 0, 0, 0)) ||
        !(f.x_pred = take(&a, o[11], 'd', 1, "x_pred", 2, n, k, 0, 0)) ||
        !(f.P_pred = take(&a, o[12], 'd', 1, "P_pred", 3, ANY, k, k, 0)))
        goto fail;
    f.keep_pred = dim(&a, 0) == n;
    if ((!f.keep_pred && dim(&a, 0) != 1) ||
        !(f.x_filt = take(&a, o[13], 'd', 1, "x_filt", 2, n, k, 0, 0)) ||
        !(f.P_filt = take(&a, o[14], 'd', 1, "P_filt", 3, n, k, k, 0)) ||
        !(f.innov = take(&a, o[15], 'd', 1, "innov", 2, n, m, 0, 0)) ||
        !(f.innov_var = take(&a, o[16], 'd', 1, "innov_var", 2, n, m, 0, 0)) ||
        !(f.nis = take(&a, o[17], 'd', 1, "nis", 1, n, 0, 0, 0)) ||
        !(f.dof = take(&a, o[18], 'q', 1, "dof", 1, n, 0, 0, 0)) ||
        !(f.rejected = take(&a, o[19], '?', 1, "rejected", 2, n, m, 0, 0))) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "P_pred: (n, k, k) or (1, k, k) expected");
        goto fail;
    }
    size_t bytes = sizeof(double) * (5 * k + 5 * KK(k) + 2 * m) + sizeof(int64_t) * (2 * m + m * k) + m;
    double *work = malloc(bytes);
    if (!work)
        return no_memory(&a);
    Py_ssize_t epoch = 0;
    int status;
    Py_BEGIN_ALLOW_THREADS
    status = forward_run(&f, work, &epoch);
    Py_END_ALLOW_THREADS
    free(work);
    release(&a);
    return Py_BuildValue("(in)", status, epoch);
fail:
    release(&a);
    return NULL;
}

/* ---- the RTS smoother ------------------------------------------------------------------------ */

/* One epoch's smoother gain from its filtered covariance Pf (rts_jit._gain_step): the
 * predicted covariance Pp = (Φ P_f) Φᵀ + Q_d by the forward pass's own predict(), and
 * B = Cᵀ = P_p⁻¹ Φ P_f; 0 when P_p is not positive definite. L, Ft work space. */
INLINE int gain_step(const double *F, const double *Q, const double *Pf, double *Pp, double *B,
                     double *L, double *Ft, const int k) {
    predict(F, Pf, Q, B, Ft, Pp, k);
    if (!chol(Pp, L, k, k))
        return 0;
    chol_solve(L, k, B, k, k);
    return 1;
}

typedef struct {
    double *C, *D, *T, *L, *PA, *At, *AW, *d, *Cd;
} SmoothWork;

static size_t smooth_work_doubles(Py_ssize_t k, Py_ssize_t q) {
    return (size_t)(4 * k * k + 2 * k * q + q * q + 2 * k);
}

static SmoothWork smooth_work(double *w, Py_ssize_t k, Py_ssize_t q) {
    SmoothWork s;
    s.C = w;
    s.D = s.C + k * k;
    s.T = s.D + k * k;
    s.L = s.T + k * k;
    s.PA = s.L + k * k;
    s.At = s.PA + k * q;
    s.AW = s.At + k * q;
    s.d = s.AW + q * q;
    s.Cd = s.d + k;
    return s;
}

/* The RTS step of epoch i in place (rts_jit._smooth_step): x[i]/P[i] filtered on entry and
 * smoothed on return, x[i+1]/P[i+1] smoothed, from the gain's Pp and B = Cᵀ; the flight mean's
 * cross terms W (k × q), cross (q × q) carried (A: (n or 1) × q × k); 0 when the smoothed
 * covariance is not positive definite. */
INLINE int smooth_step(double *x, double *P, const double *x_pred, Py_ssize_t i, const double *Pp,
                       const double *B, const double *A, int per_epoch, int q, double *W,
                       double *cross, const SmoothWork *s, const int k) {
    double *Pi = P + i * KK(k);
    const double *Pn = Pi + KK(k);
    for (int a = 0; a < k; a++)
        for (int b = 0; b < k; b++)
            s->C[a * k + b] = B[b * k + a];
    if (q > 0) { /* W ← C (P_s[i+1] A[i+1]ᵀ + W), cross += A[i] W; P_s[i+1] is smoothed now */
        const double *An = A + (per_epoch ? i + 1 : 0) * (Py_ssize_t)q * k;
        const double *Ai = A + (per_epoch ? i : 0) * (Py_ssize_t)q * k;
        mat_mul_rect(An, Pn, s->At, q, k, k); /* (P_s A[i+1]ᵀ)ᵀ = A[i+1] P_s: A is sparse */
        for (int p = 0; p < k; p++)
            for (int r = 0; r < q; r++)
                s->PA[p * q + r] = s->At[r * k + p] + W[p * q + r];
        mat_mul_rect(s->C, s->PA, W, k, k, q);
        mat_mul_rect(Ai, W, s->AW, q, k, q);
        for (Py_ssize_t e = 0; e < (Py_ssize_t)q * q; e++)
            cross[e] += s->AW[e];
    }
    const double *xn = x + (i + 1) * k, *xp = x_pred + (i + 1) * k;
    double *xi = x + i * k;
    for (int p = 0; p < k; p++)
        s->d[p] = xn[p] - xp[p];
    for (int a = 0; a < k; a++) { /* x_s = x_f + C (x_s[i+1] − x_p[i+1]) */
        double t = 0.0;
        for (int b = 0; b < k; b++)
            t += s->C[a * k + b] * s->d[b];
        s->Cd[a] = t;
    }
    for (int p = 0; p < k; p++)
        xi[p] += s->Cd[p];
    for (Py_ssize_t e = 0; e < KK(k); e++)
        s->D[e] = Pn[e] - Pp[e];
    mat_mul(s->C, s->D, s->T, k);
    mat_mul_sym(s->T, B, Pi, s->D, k); /* P_s = P_f + C (P_s[i+1] − P_p) Cᵀ, symmetric */
    if (!chol(s->D, s->L, k, k))
        return 0;
    memcpy(Pi, s->D, sizeof(double) * KK(k));
    return 1;
}

typedef struct {
    double *x, *P;
    const double *x_pred, *Phi, *Qd, *A;
    double *Pp, *B, *G, *W, *cross;
    Py_ssize_t n, lowest;
    int q, per_epoch, keep_gain;
    int k;
} Smooth;

/* rts_jit.rts_lean: gains and recursion epoch by epoch */
INLINE int rts_lean_body(const Smooth *r, double *work, Py_ssize_t *epoch, const int k) {
    double *L = work, *Ft = L + KK(k), *Pp = Ft + KK(k), *B = Pp + KK(k);
    SmoothWork s = smooth_work(B + KK(k), k, r->q);
    memset(L, 0, sizeof(double) * KK(k));
    for (Py_ssize_t i = r->n - 2; i >= 0; i--) {
        const Py_ssize_t j = (i + 1) * KK(k);
        if (!gain_step(r->Phi + j, r->Qd + j, r->P + i * KK(k), Pp, B, L, Ft, k)) {
            *epoch = i + 1;
            return 5;
        }
        if (r->keep_gain)
            for (int a = 0; a < k; a++)
                for (int b = 0; b < k; b++)
                    r->G[i * KK(k) + a * k + b] = B[b * k + a];
        if (!smooth_step(r->x, r->P, r->x_pred, i, Pp, B, r->A, r->per_epoch, r->q, r->W,
                         r->cross, &s, k)) {
            *epoch = i;
            return 6;
        }
    }
    return 0;
}

/* rts_jit.rts_gains: every epoch i < n − 1's Pp[i], B[i] from the filtered P */
INLINE int rts_gains_body(const Smooth *r, double *work, Py_ssize_t *epoch, const int k) {
    double *L = work, *Ft = L + KK(k);
    memset(L, 0, sizeof(double) * KK(k));
    for (Py_ssize_t i = r->n - 2; i >= 0; i--) {
        const Py_ssize_t j = (i + 1) * KK(k), e = i * KK(k);
        if (!gain_step(r->Phi + j, r->Qd + j, r->P + e, r->Pp + e, r->B + e, L, Ft, k)) {
            *epoch = i + 1;
            return 5;
        }
    }
    return 0;
}

/* rts_jit.rts_recursion: the smoothing steps n − 2 … lowest from rts_gains' Pp, B */
INLINE int rts_recursion_body(const Smooth *r, double *work, Py_ssize_t *epoch, const int k) {
    SmoothWork s = smooth_work(work, k, r->q);
    for (Py_ssize_t i = r->n - 2; i >= r->lowest; i--) {
        const Py_ssize_t e = i * KK(k);
        if (!smooth_step(r->x, r->P, r->x_pred, i, r->Pp + e, r->B + e, r->A, r->per_epoch, r->q,
                         r->W, r->cross, &s, k)) {
            *epoch = i;
            return 6;
        }
    }
    return 0;
}

/* rts_jit.rts: the full-storage pass (kept predicted covariances Pp, n × k × k), gains into G */
INLINE int rts_body(const Smooth *r, const double *x_filt, const double *P_filt, double *work,
                    Py_ssize_t *epoch, const int k) {
    double *L = work, *B = L + KK(k);
    SmoothWork s = smooth_work(B + KK(k), k, 0);
    const Py_ssize_t n = r->n;
    memcpy(r->x, x_filt, sizeof(double) * n * k);
    memcpy(r->P, P_filt, sizeof(double) * n * KK(k));
    memset(r->G + (n - 1) * KK(k), 0, sizeof(double) * KK(k));
    memset(L, 0, sizeof(double) * KK(k));
    for (Py_ssize_t i = n - 2; i >= 0; i--) {
        const double *Pp = r->Pp + (i + 1) * KK(k);
        if (!chol(Pp, L, k, k)) {
            *epoch = i + 1;
            return 5;
        }
        mat_mul(r->Phi + (i + 1) * KK(k), P_filt + i * KK(k), B, k);
        chol_solve(L, k, B, k, k); /* Cᵀ = P_p⁻¹ Φ P_f */
        for (int a = 0; a < k; a++)
            for (int b = 0; b < k; b++)
                r->G[i * KK(k) + a * k + b] = B[b * k + a];
        if (!smooth_step(r->x, r->P, r->x_pred, i, Pp, B, NULL, 0, 0, NULL, NULL, &s, k)) {
            *epoch = i;
            return 6;
        }
    }
    return 0;
}

static int rts_lean_run(const Smooth *r, double *w, Py_ssize_t *e) {
    return SPECIALISE(rts_lean_body, r->k, r, w, e);
}
static int rts_gains_run(const Smooth *r, double *w, Py_ssize_t *e) {
    return SPECIALISE(rts_gains_body, r->k, r, w, e);
}
static int rts_recursion_run(const Smooth *r, double *w, Py_ssize_t *e) {
    return SPECIALISE(rts_recursion_body, r->k, r, w, e);
}
static int rts_run(const Smooth *r, const double *xf, const double *Pf, double *w, Py_ssize_t *e) {
    return SPECIALISE(rts_body, r->k, r, xf, Pf, w, e);
}

/* the flight-mean rows A ((n or 1) × q × k), W (k × q) and cross (q × q) of a smoothing pass */
static int take_mean_rows(Arrays *a, Smooth *r, PyObject *A, PyObject *W, PyObject *cross) {
    if (!(r->A = take(a, A, 'd', 0, "A", 3, ANY, ANY, r->k, 0)))
        return 0;
    const Py_ssize_t rows = dim(a, 0), q = dim(a, 1);
    if (rows != 1 && rows != r->n) {
        PyErr_Format(PyExc_ValueError, "A: %zd or 1 epochs expected, got %zd", r->n, rows);
        return 0;
    }
    r->per_epoch = rows > 1;
    r->q = (int)q;
    return (r->W = take(a, W, 'd', 1, "W", 2, r->k, q, 0, 0)) &&
           (r->cross = take(a, cross, 'd', 1, "cross", 2, q, q, 0, 0));
}

typedef int (*SmoothRun)(const Smooth *, double *, Py_ssize_t *);

static PyObject *run_smooth(Arrays *a, Smooth *r, SmoothRun run, size_t doubles) {
    double *work = malloc(sizeof(double) * doubles);
    if (!work)
        return no_memory(a);
    Py_ssize_t epoch = 0;
    int status = 0;
    Py_BEGIN_ALLOW_THREADS
    status = run(r, work, &epoch);
    Py_END_ALLOW_THREADS
    free(work);
    release(a);
    return Py_BuildValue("(in)", status, epoch);
}

static PyObject *py_rts_lean(PyObject *self, PyObject *args) {
    PyObject *o[9];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6],
                          &o[7], &o[8]))
        return NULL;
    Arrays a = {.n = 0};
    Smooth r = {.lowest = 0};
    if (!(r.x = take(&a, o[0], 'd', 1, "x", 2, ANY, ANY, 0, 0)))
        goto fail;
    r.n = dim(&a, 0);
    r.k = (int)dim(&a, 1);
    const Py_ssize_t n = r.n, k = r.k;
    if (!small_enough(k, 0) || !(r.P = take(&a, o[1], 'd', 1, "P", 3, n, k, k, 0)) ||
        !(r.x_pred = take(&a, o[2], 'd', 0, "x_pred", 2, n, k, 0, 0)) ||
        !(r.Phi = take(&a, o[3], 'd', 0, "Phi", 3, n, k, k, 0)) ||
        !(r.Qd = take(&a, o[4], 'd', 0, "Qd", 3, n, k, k, 0)) ||
        !(r.G = take(&a, o[5], 'd', 1, "G", 3, ANY, k, k, 0)))
        goto fail;
    r.keep_gain = dim(&a, 0) == n;
    if (!r.keep_gain && dim(&a, 0) != 1) {
        PyErr_SetString(PyExc_ValueError, "G: (n, k, k) or (1, k, k) expected");
        goto fail;
    }
    if (!take_mean_rows(&a, &r, o[6], o[7], o[8]))
        goto fail;
    if (n == 0) {
        release(&a);
        return Py_BuildValue("(in)", 0, (Py_ssize_t)0);
    }
    memset(r.G + (r.keep_gain ? n - 1 : 0) * KK(k), 0, sizeof(double) * KK(k));
    return run_smooth(&a, &r, rts_lean_run, 4 * KK(k) + smooth_work_doubles(k, r.q));
fail:
    release(&a);
    return NULL;
}

static PyObject *py_rts_gains(PyObject *self, PyObject *args) {
    PyObject *o[5];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOO", &o[0], &o[1], &o[2], &o[3], &o[4]))
        return NULL;
    Arrays a = {.n = 0};
    Smooth r = {.lowest = 0};
    if (!(r.P = take(&a, o[0], 'd', 0, "P", 3, ANY, ANY, ANY, 0)))
        goto fail;
    r.n = dim(&a, 0);
    r.k = (int)dim(&a, 1);
    const Py_ssize_t n = r.n, k = r.k;
    if (!small_enough(k, 0) || dim(&a, 2) != k) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "P: (n, k, k) expected");
        goto fail;
    }
    if (!(r.Phi = take(&a, o[1], 'd', 0, "Phi", 3, n, k, k, 0)) ||
        !(r.Qd = take(&a, o[2], 'd', 0, "Qd", 3, n, k, k, 0)) ||
        !(r.Pp = take(&a, o[3], 'd', 1, "Pp", 3, n, k, k, 0)) ||
        !(r.B = take(&a, o[4], 'd', 1, "B", 3, n, k, k, 0)))
        goto fail;
    return run_smooth(&a, &r, rts_gains_run, 2 * KK(k));
fail:
    release(&a);
    return NULL;
}

static PyObject *py_rts_recursion(PyObject *self, PyObject *args) {
    PyObject *o[8];
    Py_ssize_t lowest;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOOOn", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6],
                          &o[7], &lowest))
        return NULL;
    Arrays a = {.n = 0};
    Smooth r = {.lowest = lowest < 0 ? 0 : lowest};
    if (!(r.x = take(&a, o[0], 'd', 1, "x", 2, ANY, ANY, 0, 0)))
        goto fail;
    r.n = dim(&a, 0);
    r.k = (int)dim(&a, 1);
    const Py_ssize_t n = r.n, k = r.k;
    if (!small_enough(k, 0) || !(r.P = take(&a, o[1], 'd', 1, "P", 3, n, k, k, 0)) ||
        !(r.x_pred = take(&a, o[2], 'd', 0, "x_pred", 2, n, k, 0, 0)) ||
        !(r.Pp = take(&a, o[3], 'd', 0, "Pp", 3, n, k, k, 0)) ||
        !(r.B = take(&a, o[4], 'd', 0, "B", 3, n, k, k, 0)) ||
        !take_mean_rows(&a, &r, o[5], o[6], o[7]))
        goto fail;
    return run_smooth(&a, &r, rts_recursion_run, smooth_work_doubles(k, r.q));
fail:
    release(&a);
    return NULL;
}

static PyObject *py_rts(PyObject *self, PyObject *args) {
    PyObject *o[8];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6],
                          &o[7]))
        return NULL;
    Arrays a = {.n = 0};
    Smooth r = {.lowest = 0};
    const double *xf, *Pf;
    if (!(xf = take(&a, o[0], 'd', 0, "x_filt", 2, ANY, ANY, 0, 0)))
        goto fail;
    r.n = dim(&a, 0);
    r.k = (int)dim(&a, 1);
    const Py_ssize_t n = r.n, k = r.k;
    if (!small_enough(k, 0) || !(Pf = take(&a, o[1], 'd', 0, "P_filt", 3, n, k, k, 0)) ||
        !(r.x_pred = take(&a, o[2], 'd', 0, "x_pred", 2, n, k, 0, 0)) ||
        !(r.Pp = take(&a, o[3], 'd', 0, "P_pred", 3, n, k, k, 0)) ||
        !(r.Phi = take(&a, o[4], 'd', 0, "Phi", 3, n, k, k, 0)) ||
        !(r.x = take(&a, o[5], 'd', 1, "xs", 2, n, k, 0, 0)) ||
        !(r.P = take(&a, o[6], 'd', 1, "Ps", 3, n, k, k, 0)) ||
        !(r.G = take(&a, o[7], 'd', 1, "G", 3, n, k, k, 0)))
        goto fail;
    if (n == 0) {
        release(&a);
        return Py_BuildValue("(in)", 0, (Py_ssize_t)0);
    }
    double *work = malloc(sizeof(double) * (2 * KK(k) + smooth_work_doubles(k, 0)));
    if (!work)
        return no_memory(&a);
    Py_ssize_t epoch = 0;
    int status = 0;
    Py_BEGIN_ALLOW_THREADS
    status = rts_run(&r, xf, Pf, work, &epoch);
    Py_END_ALLOW_THREADS
    free(work);
    release(&a);
    return Py_BuildValue("(in)", status, epoch);
fail:
    release(&a);
    return NULL;
}

/* ---- the 3-D model's discretisation (discretise_jit) ----------------------------------------- */

static int is_diagonal(const double *Q, int k) {
    for (int i = 0; i < k; i++)
        for (int j = 0; j < k; j++)
            if (i != j && Q[i * k + j] != 0.0)
                return 0;
    return 1;
}

typedef struct {
    const double *F, *Q, *h;
    double *Phi, *Qd;
    Py_ssize_t c;
    int per_epoch, symmetrise;
    int k;
} Series;

/* discretise_jit.series: the third-order series per epoch, the products over F's non-zeros */
INLINE void series_body(const Series *a, double *w, const int k) {
    double *Fh = w, *Qh = Fh + KK(k), *F2 = Qh + KK(k), *F3 = F2 + KK(k), *FQ = F3 + KK(k);
    double *FQ_t = FQ + KK(k), *FQFt_t = FQ_t + KK(k), *F2Q = FQFt_t + KK(k);
    int diagonal = 0;
    for (Py_ssize_t e = 0; e < a->c; e++) {
        const double he = a->h[e];
        const double *Fe = a->F + e * KK(k), *Qe = a->Q + (a->per_epoch ? e : 0) * KK(k);
        if (e == 0 || a->per_epoch)
            diagonal = is_diagonal(Qe, k);
        for (Py_ssize_t p = 0; p < KK(k); p++) {
            Fh[p] = Fe[p] * he;
            Qh[p] = Qe[p] * he;
        }
        mat_mul(Fh, Fh, F2, k);
        mat_mul(Fh, F2, F3, k); /* F³ = F F² (sparse left factor) */
        if (diagonal) {
            for (int i = 0; i < k; i++)
                for (int j = 0; j < k; j++)
                    FQ[i * k + j] = 0.0 + Fh[i * k + j] * Qh[j * k + j];
        } else
            mat_mul(Fh, Qh, FQ, k);
        for (int i = 0; i < k; i++)
            for (int p = 0; p < k; p++)
                FQ_t[p * k + i] = FQ[i * k + p];
        /* row j of (F Q Fᵀ)ᵀ: Σ over the non-zero Fh[j, p] of FQ[:, p] Fh[j, p] */
        mat_mul(Fh, FQ_t, FQFt_t, k);
        mat_mul(Fh, FQ, F2Q, k);
        double *Pe = a->Phi + e * KK(k), *De = a->Qd + e * KK(k);
        for (int i = 0; i < k; i++)
            for (int j = 0; j < k; j++) {
                const int ij = i * k + j, ji = j * k + i;
                Pe[ij] = (i == j ? 1.0 : 0.0) + Fh[ij] + F2[ij] / 2.0 + F3[ij] / 6.0;
                De[ij] = Qh[ij] + (FQ[ij] + FQ[ji]) / 2.0 + (F2Q[ij] + F2Q[ji] + 2 * FQFt_t[ji]) / 6.0;
            }
        if (a->symmetrise)
            symmetrise(De, k);
    }
}

static void series_run(const Series *a, double *w) { SPECIALISE(series_body, a->k, a, w); }

static PyObject *py_series(PyObject *self, PyObject *args) {
    PyObject *o[5];
    int symmetrise_;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOp", &o[0], &o[1], &o[2], &o[3], &o[4], &symmetrise_))
        return NULL;
    Arrays a = {.n = 0};
    Series s = {.symmetrise = symmetrise_};
    if (!(s.F = take(&a, o[0], 'd', 0, "F", 3, ANY, ANY, ANY, 0)))
        goto fail;
    s.c = dim(&a, 0);
    s.k = (int)dim(&a, 1);
    const Py_ssize_t c = s.c, k = s.k;
    if (!small_enough(k, 0) || dim(&a, 2) != k) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "F: (c, k, k) expected");
        goto fail;
    }
    if (!(s.Q = take(&a, o[1], 'd', 0, "Q", 3, ANY, k, k, 0)))
        goto fail;
    s.per_epoch = dim(&a, 0) > 1;
    if ((dim(&a, 0) != 1 && dim(&a, 0) != c) || (c > 0 && dim(&a, 0) == 0)) {
        PyErr_SetString(PyExc_ValueError, "Q: (c, k, k) or (1, k, k) expected");
        goto fail;
    }
    if (!(s.h = take(&a, o[2], 'd', 0, "h", 1, c, 0, 0, 0)) ||
        !(s.Phi = take(&a, o[3], 'd', 1, "Phi", 3, c, k, k, 0)) ||
        !(s.Qd = take(&a, o[4], 'd', 1, "Qd", 3, c, k, k, 0)))
        goto fail;
    double *w = malloc(sizeof(double) * 8 * KK(k));
    if (!w)
        return no_memory(&a);
    Py_BEGIN_ALLOW_THREADS
    series_run(&s, w);
    Py_END_ALLOW_THREADS
    free(w);
    release(&a);
    Py_RETURN_NONE;
fail:
    release(&a);
    return NULL;
}

typedef struct {
    double *Phi, *Qd;
    const int64_t *j;
    Py_ssize_t c;
    int k;
} Compose;

/* discretise_jit.compose: each epoch squared j[e] times, Q_d ← Φ Q_d Φᵀ + Q_d, Φ ← Φ Φ */
INLINE void compose_body(const Compose *a, double *w, const int k) {
    double *A = w, *B = A + KK(k), *T = B + KK(k), *U = T + KK(k), *Pt = U + KK(k);
    for (Py_ssize_t e = 0; e < a->c; e++) {
        if (a->j[e] <= 0)
            continue;
        double *P0 = a->Phi + e * KK(k), *Q = a->Qd + e * KK(k);
        const double *P = P0;
        for (int64_t level = 0; level < a->j[e]; level++) {
            mat_mul(P, Q, T, k);
            mat_mul_t(T, P, Pt, U, k);
            for (Py_ssize_t p = 0; p < KK(k); p++)
                Q[p] += U[p];
            double *P2 = level % 2 == 0 ? A : B;
            mat_mul(P, P, P2, k);
            P = P2;
        }
        memcpy(P0, P, sizeof(double) * KK(k));
        symmetrise(Q, k);
    }
}

static void compose_run(const Compose *a, double *w) { SPECIALISE(compose_body, a->k, a, w); }

static PyObject *py_compose(PyObject *self, PyObject *args) {
    PyObject *o[3];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOO", &o[0], &o[1], &o[2]))
        return NULL;
    Arrays a = {.n = 0};
    Compose s;
    if (!(s.Phi = take(&a, o[0], 'd', 1, "Phi", 3, ANY, ANY, ANY, 0)))
        goto fail;
    s.c = dim(&a, 0);
    s.k = (int)dim(&a, 1);
    const Py_ssize_t c = s.c, k = s.k;
    if (!small_enough(k, 0) || dim(&a, 2) != k) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "Phi: (c, k, k) expected");
        goto fail;
    }
    if (!(s.Qd = take(&a, o[1], 'd', 1, "Qd", 3, c, k, k, 0)) ||
        !(s.j = take(&a, o[2], 'q', 0, "j", 1, c, 0, 0, 0)))
        goto fail;
    for (Py_ssize_t e = 0; e < c; e++)
        if (s.j[e] > 64) {
            PyErr_Format(PyExc_ValueError, "j: %lld squarings at epoch %zd", (long long)s.j[e], e);
            goto fail;
        }
    double *w = malloc(sizeof(double) * 5 * KK(k));
    if (!w)
        return no_memory(&a);
    Py_BEGIN_ALLOW_THREADS
    compose_run(&s, w);
    Py_END_ALLOW_THREADS
    free(w);
    release(&a);
    Py_RETURN_NONE;
fail:
    release(&a);
    return NULL;
}

/* ---- covariance kernels (covariance_jit) ----------------------------------------------------- */

typedef struct {
    const double *Phi, *Qd, *x0, *P0, *z, *H, *R;
    double *ll;
    Py_ssize_t b, n, m;
    int k;
} Likelihood;

/* covariance_jit.log_likelihood: each model's innovation log-likelihood, no gate */
INLINE int likelihood_body(const Likelihood *a, double *w, Py_ssize_t *epoch, const int k) {
    const Py_ssize_t n = a->n, m = a->m;
    const double log_2pi = log(2.0 * M_PI);
    double *x = w, *xt = x + k, *Ph = xt + k, *K = Ph + k, *Mh = K + k;
    double *P = Mh + k, *M = P + KK(k), *T = M + KK(k), *Ft = T + KK(k);
    int64_t *nz = (int64_t *)(Ft + KK(k));
    for (Py_ssize_t c = 0; c < a->b; c++) {
        memcpy(x, a->x0, sizeof(double) * k);
        for (int i = 0; i < k; i++)
            for (int j = 0; j < k; j++)
                P[i * k + j] = 0.5 * (a->P0[i * k + j] + a->P0[j * k + i]);
        double total = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) {
            if (i > 0) {
                const double *F = a->Phi + (c * n + i) * KK(k);
                for (int p = 0; p < k; p++) {
                    double t = 0.0;
                    for (int q = 0; q < k; q++)
                        t += F[p * k + q] * x[q];
                    xt[p] = t;
                }
                memcpy(x, xt, sizeof(double) * k);
                predict(F, P, a->Qd + (c * n + i) * KK(k), T, Ft, P, k);
            }
            Py_ssize_t used = 0;
            double t = 0.0;
            for (Py_ssize_t j = 0; j < m; j++) {
                const double zj = a->z[i * m + j];
                if (!isfinite(zj))
                    continue;
                const double *h = a->H + (i * m + j) * k;
                const int cnt = nonzeros(h, nz, k);
                double v;
                const double s = scalar_update(x, P, h, nz, cnt, zj, a->R[i * m + j], Ph, K, Mh,
                                               M, &v, k);
                if (!(s > 0.0)) {
                    *epoch = i;
                    return 3;
                }
                t += v * v / s + log(s);
                used++;
            }
            if (used > 0)
                total -= 0.5 * (t + (double)used * log_2pi);
        }
        a->ll[c] = total;
    }
    return 0;
}

static int likelihood_run(const Likelihood *a, double *w, Py_ssize_t *e) {
    return SPECIALISE(likelihood_body, a->k, a, w, e);
}

static PyObject *py_log_likelihood(PyObject *self, PyObject *args) {
    PyObject *o[8];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6],
                          &o[7]))
        return NULL;
    Arrays a = {.n = 0};
    Likelihood l;
    if (!(l.Phi = take(&a, o[0], 'd', 0, "Phi", 4, ANY, ANY, ANY, ANY)))
        goto fail;
    l.b = dim(&a, 0);
    l.n = dim(&a, 1);
    l.k = (int)dim(&a, 2);
    const Py_ssize_t b = l.b, n = l.n, k = l.k;
    if (!small_enough(k, 0) || dim(&a, 3) != k) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "Phi: (b, n, k, k) expected");
        goto fail;
    }
    if (!(l.Qd = take(&a, o[1], 'd', 0, "Qd", 4, b, n, k, k)) ||
        !(l.x0 = take(&a, o[2], 'd', 0, "x0", 1, k, 0, 0, 0)) ||
        !(l.P0 = take(&a, o[3], 'd', 0, "P0", 2, k, k, 0, 0)) ||
        !(l.z = take(&a, o[4], 'd', 0, "z", 2, n, ANY, 0, 0)))
        goto fail;
    l.m = dim(&a, 1);
    if (!(l.H = take(&a, o[5], 'd', 0, "H", 3, n, l.m, k, 0)) ||
        !(l.R = take(&a, o[6], 'd', 0, "R", 2, n, l.m, 0, 0)) ||
        !(l.ll = take(&a, o[7], 'd', 1, "ll", 1, b, 0, 0, 0)))
        goto fail;
    double *w = malloc(sizeof(double) * (5 * k + 4 * KK(k)) + sizeof(int64_t) * k);
    if (!w)
        return no_memory(&a);
    Py_ssize_t epoch = 0;
    int status;
    Py_BEGIN_ALLOW_THREADS
    status = likelihood_run(&l, w, &epoch);
    Py_END_ALLOW_THREADS
    free(w);
    release(&a);
    return Py_BuildValue("(in)", status, epoch);
fail:
    release(&a);
    return NULL;
}

/* covariance_jit.propagate: P_i = Φ_i P_{i−1} Φ_iᵀ + Q_d,i, the block lo:hi of each into out */
static PyObject *py_propagate(PyObject *self, PyObject *args) {
    PyObject *o[4];
    Py_ssize_t lo, hi;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOnnO", &o[0], &o[1], &o[2], &lo, &hi, &o[3]))
        return NULL;
    Arrays a = {.n = 0};
    const double *Phi, *Qd, *P0;
    double *out;
    if (!(Phi = take(&a, o[0], 'd', 0, "Phi", 3, ANY, ANY, ANY, 0)))
        goto fail;
    const Py_ssize_t n = dim(&a, 0), k = dim(&a, 1), bsz = hi - lo;
    if (!small_enough(k, 0) || dim(&a, 2) != k || lo < 0 || hi > k || bsz <= 0) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "Phi: (n, k, k) and 0 <= lo < hi <= k expected");
        goto fail;
    }
    if (!(Qd = take(&a, o[1], 'd', 0, "Qd", 3, n, k, k, 0)) ||
        !(P0 = take(&a, o[2], 'd', 0, "P0", 2, k, k, 0, 0)) ||
        !(out = take(&a, o[3], 'd', 1, "out", 3, n, bsz, bsz, 0)))
        goto fail;
    double *w = malloc(sizeof(double) * 3 * KK(k));
    if (!w)
        return no_memory(&a);
    Py_BEGIN_ALLOW_THREADS
    double *P = w, *T = P + KK(k), *Ft = T + KK(k);
    memcpy(P, P0, sizeof(double) * KK(k));
    for (Py_ssize_t i = 0; i < n; i++) {
        if (i > 0)
            predict(Phi + i * KK(k), P, Qd + i * KK(k), T, Ft, P, (int)k);
        for (Py_ssize_t r = 0; r < bsz; r++)
            memcpy(out + (i * bsz + r) * bsz, P + (lo + r) * k + lo, sizeof(double) * bsz);
    }
    Py_END_ALLOW_THREADS
    free(w);
    release(&a);
    Py_RETURN_NONE;
fail:
    release(&a);
    return NULL;
}

/* covariance_jit.mean_cross, into out (q × q): Σ_{i<j} A_i G_i ⋯ G_{j−1} P_s[j] A_jᵀ */
static PyObject *py_mean_cross(PyObject *self, PyObject *args) {
    PyObject *o[4];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOO", &o[0], &o[1], &o[2], &o[3]))
        return NULL;
    Arrays a = {.n = 0};
    const double *A, *G, *Ps;
    double *cross;
    if (!(Ps = take(&a, o[2], 'd', 0, "Ps", 3, ANY, ANY, ANY, 0)))
        goto fail;
    const Py_ssize_t n = dim(&a, 0), k = dim(&a, 1);
    if (!small_enough(k, 0) || dim(&a, 2) != k) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "Ps: (n, k, k) expected");
        goto fail;
    }
    if (!(G = take(&a, o[1], 'd', 0, "G", 3, n, k, k, 0)) ||
        !(A = take(&a, o[0], 'd', 0, "A", 3, ANY, ANY, k, 0)))
        goto fail;
    const Py_ssize_t rows = dim(&a, 0), q = dim(&a, 1);
    if ((rows != 1 && rows != n) || !(cross = take(&a, o[3], 'd', 1, "out", 2, q, q, 0, 0))) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "A: (n, q, k) or (1, q, k) expected");
        goto fail;
    }
    double *w = calloc((size_t)(3 * q * k + q * k + q * q), sizeof(double));
    if (!w)
        return no_memory(&a);
    Py_BEGIN_ALLOW_THREADS
    double *U = w, *V = U + q * k, *UP = V + q * k, *At = UP + q * k, *UPA = At + q * k;
    const int per_epoch = rows > 1, qi = (int)q, ki = (int)k;
    memset(cross, 0, sizeof(double) * q * q);
    for (Py_ssize_t j = 1; j < n; j++) {
        const double *Aj1 = A + (per_epoch ? j - 1 : 0) * q * k, *Aj = A + (per_epoch ? j : 0) * q * k;
        for (Py_ssize_t e = 0; e < q * k; e++)
            V[e] = U[e] + Aj1[e];
        mat_mul_rect(V, G + (j - 1) * k * k, U, qi, ki, ki); /* U = (U + A_{j−1}) G_{j−1} */
        mat_mul_rect(U, Ps + j * k * k, UP, qi, ki, ki);
        for (Py_ssize_t p = 0; p < k; p++)
            for (Py_ssize_t r = 0; r < q; r++)
                At[p * q + r] = Aj[r * k + p];
        mat_mul_rect(UP, At, UPA, qi, ki, qi);
        for (Py_ssize_t e = 0; e < q * q; e++)
            cross[e] += UPA[e];
    }
    Py_END_ALLOW_THREADS
    free(w);
    release(&a);
    Py_RETURN_NONE;
fail:
    release(&a);
    return NULL;
}

/* covariance_jit.transition_rows: A[i] = H[i] Φ(t_i), Φ(t_i) = Phi_u[step[i − 1]] Φ(t_{i−1}) */
static PyObject *py_transition_rows(PyObject *self, PyObject *args) {
    PyObject *o[4];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOO", &o[0], &o[1], &o[2], &o[3]))
        return NULL;
    Arrays a = {.n = 0};
    const double *Phi_u, *H;
    const int64_t *step;
    double *A;
    if (!(H = take(&a, o[2], 'd', 0, "H", 3, ANY, ANY, ANY, 0)))
        goto fail;
    const Py_ssize_t n = dim(&a, 0), m = dim(&a, 1), k = dim(&a, 2);
    if (!small_enough(k, 0) || !(Phi_u = take(&a, o[0], 'd', 0, "Phi_u", 3, ANY, k, k, 0)))
        goto fail;
    const Py_ssize_t u = dim(&a, 0);
    if (!(step = take(&a, o[1], 'q', 0, "step", 1, n > 0 ? n - 1 : 0, 0, 0, 0)) ||
        !(A = take(&a, o[3], 'd', 1, "A", 3, n, m, k, 0)))
        goto fail;
    for (Py_ssize_t i = 0; i + 1 < n; i++)
        if (step[i] < 0 || step[i] >= u) {
            PyErr_Format(PyExc_ValueError, "step[%zd] = %lld: not an index of Phi_u (%zd)", i,
                         (long long)step[i], u);
            goto fail;
        }
    double *w = malloc(sizeof(double) * 2 * KK(k));
    if (!w)
        return no_memory(&a);
    Py_BEGIN_ALLOW_THREADS
    double *cum = w, *nxt = w + KK(k);
    const int mi = (int)m, ki = (int)k;
    memset(cum, 0, sizeof(double) * KK(k));
    for (Py_ssize_t p = 0; p < k; p++)
        cum[p * k + p] = 1.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (i > 0) {
            mat_mul_rect(Phi_u + step[i - 1] * KK(k), cum, nxt, ki, ki, ki);
            double *t = cum;
            cum = nxt;
            nxt = t;
        }
        mat_mul_rect(H + i * m * k, cum, A + i * m * k, mi, ki, ki);
    }
    Py_END_ALLOW_THREADS
    free(w);
    release(&a);
    Py_RETURN_NONE;
fail:
    release(&a);
    return NULL;
}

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
