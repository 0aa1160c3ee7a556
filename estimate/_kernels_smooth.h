/* The RTS smoother's kernels (estimate/_kernels.c includes this once). */
#ifndef NAVCERT_KERNELS_SMOOTH_H
#define NAVCERT_KERNELS_SMOOTH_H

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
    double *C, *D, *T, *L, *Wt, *At, *AW, *d, *Cd;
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
    s.Wt = s.L + k * k;
    s.At = s.Wt + k * q;
    s.AW = s.At + k * q;
    s.d = s.AW + q * q;
    s.Cd = s.d + k;
    return s;
}

/* The RTS step of epoch i in place (rts_jit._smooth_step): x[i]/P[i] filtered on entry and
 * smoothed on return, x[i+1]/P[i+1] smoothed, from the gain's Pp and B = Cᵀ; the flight mean's
 * cross terms carried in s->Wt = Wᵀ (q × k) and cross (q × q) (A: (n or 1) × q × k); 0 when the
 * smoothed covariance is not positive definite. W is kept transposed, so that its recursion
 * Wᵀ ← (A[i+1] P_s[i+1] + Wᵀ) Cᵀ runs along rows of k (the kernel's constant) instead of q
 * (~2.5x faster for the 3-D model's 12 rows); the callers transpose it in and out. */
INLINE int smooth_step(double *x, double *P, const double *x_pred, Py_ssize_t i, const double *Pp,
                       const double *B, const double *A, int per_epoch, int q, double *cross,
                       const SmoothWork *s, const int k) {
    double *Pi = P + i * KK(k);
    const double *Pn = Pi + KK(k);
    for (int a = 0; a < k; a++)
        for (int b = 0; b < k; b++)
            s->C[a * k + b] = B[b * k + a];
    if (q > 0) { /* W ← C (P_s[i+1] A[i+1]ᵀ + W), cross += A[i] W; P_s[i+1] is smoothed now */
        const double *An = A + (per_epoch ? i + 1 : 0) * (Py_ssize_t)q * k;
        const double *Ai = A + (per_epoch ? i : 0) * (Py_ssize_t)q * k;
        double *Wt = s->Wt, *At = s->At, *AW = s->AW;
        mat_mul_rect(An, Pn, At, q, k, k); /* (P_s A[i+1]ᵀ)ᵀ = A[i+1] P_s: A is sparse */
        for (Py_ssize_t e = 0; e < (Py_ssize_t)q * k; e++)
            At[e] += Wt[e];
        mat_mul_rect(At, B, Wt, q, k, k); /* Wᵀ = (…)ᵀ Cᵀ, B = Cᵀ */
        for (int r = 0; r < q; r++) {     /* A[i] W, over A's non-zero entries */
            double *aw = AW + (Py_ssize_t)r * q;
            for (int c = 0; c < q; c++)
                aw[c] = 0.0;
            for (int p = 0; p < k; p++) {
                const double a = Ai[r * k + p];
                if (a == 0.0)
                    continue;
                for (int c = 0; c < q; c++)
                    aw[c] += a * Wt[c * k + p];
            }
        }
        for (Py_ssize_t e = 0; e < (Py_ssize_t)q * q; e++)
            cross[e] += AW[e];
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
    const double *x_filt, *P_filt; /* rts only: the filtered states, kept */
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
        if (!smooth_step(r->x, r->P, r->x_pred, i, Pp, B, r->A, r->per_epoch, r->q, r->cross,
                         &s, k)) {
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
                         r->cross, &s, k)) {
            *epoch = i;
            return 6;
        }
    }
    return 0;
}

/* rts_jit.rts: the full-storage pass (kept predicted covariances Pp, n × k × k), gains into G */
INLINE int rts_body(const Smooth *r, double *work, Py_ssize_t *epoch, const int k) {
    const double *x_filt = r->x_filt, *P_filt = r->P_filt;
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
        if (!smooth_step(r->x, r->P, r->x_pred, i, Pp, B, NULL, 0, 0, NULL, &s, k)) {
            *epoch = i;
            return 6;
        }
    }
    return 0;
}

/* W (k × q) into the work space's Wᵀ (q × k) (in), or back (out) */
static void transpose_w(const Smooth *r, double *Wt, int in) {
    for (int p = 0; p < r->k; p++)
        for (int c = 0; c < r->q; c++) {
            if (in)
                Wt[c * r->k + p] = r->W[p * r->q + c];
            else
                r->W[p * r->q + c] = Wt[c * r->k + p];
        }
}

static int rts_lean_run(const void *ctx, double *w, Py_ssize_t *e) {
    const Smooth *r = ctx;
    double *Wt = smooth_work(w + 4 * KK(r->k), r->k, r->q).Wt;
    transpose_w(r, Wt, 1);
    const int status = SPECIALISE(rts_lean_body, r->k, r, w, e);
    transpose_w(r, Wt, 0);
    return status;
}
static int rts_gains_run(const void *r, double *w, Py_ssize_t *e) {
    return SPECIALISE(rts_gains_body, ((const Smooth *)r)->k, r, w, e);
}
static int rts_recursion_run(const void *ctx, double *w, Py_ssize_t *e) {
    const Smooth *r = ctx;
    double *Wt = smooth_work(w, r->k, r->q).Wt;
    transpose_w(r, Wt, 1);
    const int status = SPECIALISE(rts_recursion_body, r->k, r, w, e);
    transpose_w(r, Wt, 0);
    return status;
}
static int rts_run(const void *r, double *w, Py_ssize_t *e) {
    return SPECIALISE(rts_body, ((const Smooth *)r)->k, r, w, e);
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
    if (!small_enough(k) || !(r.P = take(&a, o[1], 'd', 1, "P", 3, n, k, k, 0)) ||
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
    return call(&a, rts_lean_run, &r, sizeof(double) * (4 * KK(k) + smooth_work_doubles(k, r.q)), 0);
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
    if (!small_enough(k) || dim(&a, 2) != k) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "P: (n, k, k) expected");
        goto fail;
    }
    if (!(r.Phi = take(&a, o[1], 'd', 0, "Phi", 3, n, k, k, 0)) ||
        !(r.Qd = take(&a, o[2], 'd', 0, "Qd", 3, n, k, k, 0)) ||
        !(r.Pp = take(&a, o[3], 'd', 1, "Pp", 3, n, k, k, 0)) ||
        !(r.B = take(&a, o[4], 'd', 1, "B", 3, n, k, k, 0)))
        goto fail;
    return call(&a, rts_gains_run, &r, sizeof(double) * 2 * KK(k), 0);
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
    if (!small_enough(k) || !(r.P = take(&a, o[1], 'd', 1, "P", 3, n, k, k, 0)) ||
        !(r.x_pred = take(&a, o[2], 'd', 0, "x_pred", 2, n, k, 0, 0)) ||
        !(r.Pp = take(&a, o[3], 'd', 0, "Pp", 3, n, k, k, 0)) ||
        !(r.B = take(&a, o[4], 'd', 0, "B", 3, n, k, k, 0)) ||
        !take_mean_rows(&a, &r, o[5], o[6], o[7]))
        goto fail;
    return call(&a, rts_recursion_run, &r, sizeof(double) * smooth_work_doubles(k, r.q), 0);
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
    if (!small_enough(k) || !(Pf = take(&a, o[1], 'd', 0, "P_filt", 3, n, k, k, 0)) ||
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
    r.x_filt = xf;
    r.P_filt = Pf;
    return call(&a, rts_run, &r, sizeof(double) * (2 * KK(k) + smooth_work_doubles(k, 0)), 0);
fail:
    release(&a);
    return NULL;
}

#endif
