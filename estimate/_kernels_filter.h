/* The forward filter and the candidate models' likelihood (estimate/_kernels.c includes this
 * once). */
#ifndef NAVCERT_KERNELS_FILTER_H
#define NAVCERT_KERNELS_FILTER_H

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

static int forward_run(const void *ctx, double *work, Py_ssize_t *epoch) {
    const Forward *f = ctx;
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
    if (!small_enough(k) || !(f.Phi = take(&a, o[0], 'd', 0, "Phi", 3, n, k, k, 0)) ||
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
    return call(&a, forward_run, &f, bytes, 0);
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

static int likelihood_run(const void *ctx, double *w, Py_ssize_t *e) {
    const Likelihood *a = ctx;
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
    if (!small_enough(k) || dim(&a, 3) != k) {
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
    return call(&a, likelihood_run, &l, sizeof(double) * (5 * k + 4 * KK(k)) + sizeof(int64_t) * k,
                0);
fail:
    release(&a);
    return NULL;
}

#endif
