/* The 3-D model's discretisation, the covariance-only propagation, the flight mean's cross
 * terms from kept gains and the channel model's transition rows (estimate/_kernels.c includes
 * this once). */
#ifndef NAVCERT_KERNELS_MODEL_H
#define NAVCERT_KERNELS_MODEL_H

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

static int series_run(const void *ctx, double *w, Py_ssize_t *e) {
    const Series *a = ctx;
    (void)e;
    SPECIALISE(series_body, a->k, a, w);
    return 0;
}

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
    if (!small_enough(k) || dim(&a, 2) != k) {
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
    return call(&a, series_run, &s, sizeof(double) * 8 * KK(k), 1);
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

static int compose_run(const void *ctx, double *w, Py_ssize_t *e) {
    const Compose *a = ctx;
    (void)e;
    SPECIALISE(compose_body, a->k, a, w);
    return 0;
}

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
    if (!small_enough(k) || dim(&a, 2) != k) {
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
    return call(&a, compose_run, &s, sizeof(double) * 5 * KK(k), 1);
fail:
    release(&a);
    return NULL;
}

/* ---- covariance propagation, flight-mean cross terms, transition rows (covariance_jit) ---- */

typedef struct {
    const double *Phi, *Qd, *P0;
    double *out;
    Py_ssize_t n, k, lo, bsz;
} Propagate;

static int propagate_run(const void *ctx, double *w, Py_ssize_t *e) {
    const Propagate *a = ctx;
    const Py_ssize_t k = a->k, bsz = a->bsz;
    double *P = w, *T = P + KK(k), *Ft = T + KK(k);
    (void)e;
    memcpy(P, a->P0, sizeof(double) * KK(k));
    for (Py_ssize_t i = 0; i < a->n; i++) {
        if (i > 0)
            predict(a->Phi + i * KK(k), P, a->Qd + i * KK(k), T, Ft, P, (int)k);
        for (Py_ssize_t r = 0; r < bsz; r++)
            memcpy(a->out + (i * bsz + r) * bsz, P + (a->lo + r) * k + a->lo, sizeof(double) * bsz);
    }
    return 0;
}

/* covariance_jit.propagate: P_i = Φ_i P_{i−1} Φ_iᵀ + Q_d,i, the block lo:hi of each into out */
static PyObject *py_propagate(PyObject *self, PyObject *args) {
    PyObject *o[4];
    Py_ssize_t hi;
    (void)self;
    Propagate s;
    if (!PyArg_ParseTuple(args, "OOOnnO", &o[0], &o[1], &o[2], &s.lo, &hi, &o[3]))
        return NULL;
    Arrays a = {.n = 0};
    if (!(s.Phi = take(&a, o[0], 'd', 0, "Phi", 3, ANY, ANY, ANY, 0)))
        goto fail;
    const Py_ssize_t n = s.n = dim(&a, 0), k = s.k = dim(&a, 1), bsz = s.bsz = hi - s.lo;
    if (!small_enough(k) || dim(&a, 2) != k || s.lo < 0 || hi > k || bsz <= 0) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "Phi: (n, k, k) and 0 <= lo < hi <= k expected");
        goto fail;
    }
    if (!(s.Qd = take(&a, o[1], 'd', 0, "Qd", 3, n, k, k, 0)) ||
        !(s.P0 = take(&a, o[2], 'd', 0, "P0", 2, k, k, 0, 0)) ||
        !(s.out = take(&a, o[3], 'd', 1, "out", 3, n, bsz, bsz, 0)))
        goto fail;
    return call(&a, propagate_run, &s, sizeof(double) * 3 * KK(k), 1);
fail:
    release(&a);
    return NULL;
}

typedef struct {
    const double *A, *G, *Ps;
    double *cross;
    Py_ssize_t n, k, q;
    int per_epoch;
} MeanCross;

static int mean_cross_run(const void *ctx, double *w, Py_ssize_t *e_) {
    const MeanCross *a = ctx;
    const Py_ssize_t k = a->k, q = a->q;
    double *U = w, *V = U + q * k, *UP = V + q * k, *At = UP + q * k, *UPA = At + q * k;
    const int qi = (int)q, ki = (int)k;
    (void)e_;
    memset(U, 0, sizeof(double) * q * k);
    memset(a->cross, 0, sizeof(double) * q * q);
    for (Py_ssize_t j = 1; j < a->n; j++) {
        const double *Aj1 = a->A + (a->per_epoch ? j - 1 : 0) * q * k;
        const double *Aj = a->A + (a->per_epoch ? j : 0) * q * k;
        for (Py_ssize_t e = 0; e < q * k; e++)
            V[e] = U[e] + Aj1[e];
        mat_mul_rect(V, a->G + (j - 1) * k * k, U, qi, ki, ki); /* U = (U + A_{j−1}) G_{j−1} */
        mat_mul_rect(U, a->Ps + j * k * k, UP, qi, ki, ki);
        for (Py_ssize_t p = 0; p < k; p++)
            for (Py_ssize_t r = 0; r < q; r++)
                At[p * q + r] = Aj[r * k + p];
        mat_mul_rect(UP, At, UPA, qi, ki, qi);
        for (Py_ssize_t e = 0; e < q * q; e++)
            a->cross[e] += UPA[e];
    }
    return 0;
}

/* covariance_jit.mean_cross, into out (q × q): Σ_{i<j} A_i G_i ⋯ G_{j−1} P_s[j] A_jᵀ */
static PyObject *py_mean_cross(PyObject *self, PyObject *args) {
    PyObject *o[4];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOO", &o[0], &o[1], &o[2], &o[3]))
        return NULL;
    Arrays a = {.n = 0};
    MeanCross s;
    if (!(s.Ps = take(&a, o[2], 'd', 0, "Ps", 3, ANY, ANY, ANY, 0)))
        goto fail;
    const Py_ssize_t n = s.n = dim(&a, 0), k = s.k = dim(&a, 1);
    if (!small_enough(k) || dim(&a, 2) != k) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "Ps: (n, k, k) expected");
        goto fail;
    }
    if (!(s.G = take(&a, o[1], 'd', 0, "G", 3, n, k, k, 0)) ||
        !(s.A = take(&a, o[0], 'd', 0, "A", 3, ANY, ANY, k, 0)))
        goto fail;
    const Py_ssize_t rows = dim(&a, 0), q = s.q = dim(&a, 1);
    s.per_epoch = rows > 1;
    if ((rows != 1 && rows != n) || !(s.cross = take(&a, o[3], 'd', 1, "out", 2, q, q, 0, 0))) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "A: (n, q, k) or (1, q, k) expected");
        goto fail;
    }
    return call(&a, mean_cross_run, &s, sizeof(double) * (size_t)(4 * q * k + q * q), 1);
fail:
    release(&a);
    return NULL;
}

typedef struct {
    const double *Phi_u, *H;
    const int64_t *step;
    double *A;
    Py_ssize_t n, m, k;
} TransitionRows;

static int transition_rows_run(const void *ctx, double *w, Py_ssize_t *e) {
    const TransitionRows *a = ctx;
    const Py_ssize_t k = a->k, m = a->m;
    double *cum = w, *nxt = w + KK(k);
    const int mi = (int)m, ki = (int)k;
    (void)e;
    memset(cum, 0, sizeof(double) * KK(k));
    for (Py_ssize_t p = 0; p < k; p++)
        cum[p * k + p] = 1.0;
    for (Py_ssize_t i = 0; i < a->n; i++) {
        if (i > 0) {
            mat_mul_rect(a->Phi_u + a->step[i - 1] * KK(k), cum, nxt, ki, ki, ki);
            double *t = cum;
            cum = nxt;
            nxt = t;
        }
        mat_mul_rect(a->H + i * m * k, cum, a->A + i * m * k, mi, ki, ki);
    }
    return 0;
}

/* covariance_jit.transition_rows: A[i] = H[i] Φ(t_i), Φ(t_i) = Phi_u[step[i − 1]] Φ(t_{i−1}) */
static PyObject *py_transition_rows(PyObject *self, PyObject *args) {
    PyObject *o[4];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOO", &o[0], &o[1], &o[2], &o[3]))
        return NULL;
    Arrays a = {.n = 0};
    TransitionRows s;
    if (!(s.H = take(&a, o[2], 'd', 0, "H", 3, ANY, ANY, ANY, 0)))
        goto fail;
    const Py_ssize_t n = s.n = dim(&a, 0), m = s.m = dim(&a, 1), k = s.k = dim(&a, 2);
    if (!small_enough(k) || !(s.Phi_u = take(&a, o[0], 'd', 0, "Phi_u", 3, ANY, k, k, 0)))
        goto fail;
    const Py_ssize_t u = dim(&a, 0);
    if (!(s.step = take(&a, o[1], 'q', 0, "step", 1, n > 0 ? n - 1 : 0, 0, 0, 0)) ||
        !(s.A = take(&a, o[3], 'd', 1, "A", 3, n, m, k, 0)))
        goto fail;
    for (Py_ssize_t i = 0; i + 1 < n; i++)
        if (s.step[i] < 0 || s.step[i] >= u) {
            PyErr_Format(PyExc_ValueError, "step[%zd] = %lld: not an index of Phi_u (%zd)", i,
                         (long long)s.step[i], u);
            goto fail;
        }
    return call(&a, transition_rows_run, &s, sizeof(double) * 2 * KK(k), 1);
fail:
    release(&a);
    return NULL;
}

#endif
