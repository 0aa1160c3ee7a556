/* Small dense linear algebra of the C kernels (estimate/_kernels.c): k × k row-major matrices,
 * k the number of states (10-18 here, k ≤ MAXK), where a LAPACK or BLAS call costs more in
 * overhead than the arithmetic. The same algebra as estimate/jit_linalg.py (the numba kernels).
 *
 * Every product is made row by row: out[i, :] = Σ_p A[i, p] B[p, :], the sum over p in the
 * order p = 0, 1, ... (as a plain loop makes it), in a local accumulator row, skipping the
 * zero entries of A. The inner loop runs along a row, which the compiler vectorises; the
 * zero test (F of the 3-D model is ~75 % zeros, Φ ~40 %, the flight-mean rows ~85 %) also keeps
 * GCC from vectorising across p instead, with transposing permutes, which measured ~4x slower
 * for a dense 16 × 16 product. Adding 0 · b is exact, so the skip changes no number.
 *
 * predict() uses that a Kalman prediction P ← F P Fᵀ + Q is symmetric: its upper triangle is
 * taken for both (the result is symmetric to the bit, which the numba kernel reaches by
 * symmetrising a full product). The numbers differ from the numba kernels' at rounding only.
 */
#ifndef NAVCERT_KERNELS_LINALG_H
#define NAVCERT_KERNELS_LINALG_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#ifndef MAXK
#define MAXK 64
#endif

/* acc[:c] ← Σ_p a[p] B[p, :c] over p < s, in that order, skipping a's zero entries: one row
 * of every product here (B row-major with c columns; acc must not alias a or B). */
static inline void row_times(const double *restrict a, const double *restrict B,
                             double *restrict acc, int s, int c) {
    for (int j = 0; j < c; j++)
        acc[j] = 0.0;
    for (int p = 0; p < s; p++) {
        const double x = a[p];
        if (x == 0.0)
            continue;
        const double *b = B + (Py_ssize_t)p * c;
        for (int j = 0; j < c; j++)
            acc[j] += x * b[j];
    }
}

/* out ← A B for A (r × s), B (s × c), out (r × c), all row-major and contiguous; A's zero
 * entries skipped (the flight-mean rows are sparse). out must not alias A or B. */
static inline void mat_mul_rect(const double *restrict A, const double *restrict B,
                                double *restrict out, int r, int s, int c) {
    if (c > MAXK) { /* rows too long for the accumulator: summed in out itself */
        for (int i = 0; i < r; i++)
            row_times(A + (Py_ssize_t)i * s, B, out + (Py_ssize_t)i * c, s, c);
        return;
    }
    for (int i = 0; i < r; i++) {
        double acc[MAXK];
        row_times(A + (Py_ssize_t)i * s, B, acc, s, c);
        for (int j = 0; j < c; j++)
            out[i * c + j] = acc[j];
    }
}

/* out ← A B (k × k); A's zero entries skipped. out must not alias A or B. */
static inline void mat_mul(const double *restrict A, const double *restrict B,
                           double *restrict out, int k) {
    mat_mul_rect(A, B, out, k, k, k);
}

/* out ← A B + C for a product known to be symmetric (A B = (A B)ᵀ, C symmetric): the rows
 * summed as mat_mul's, the upper triangle plus C's kept and mirrored, so that out is symmetric
 * to the bit. out must not alias A or B (it may be C: only its upper triangle is read, each
 * entry before it is written). */
static inline void mat_mul_sym(const double *restrict A, const double *restrict B,
                               const double *C, double *out, int k) {
    for (int i = 0; i < k; i++) {
        double acc[MAXK];
        row_times(A + (Py_ssize_t)i * k, B, acc, k, k);
        for (int j = i; j < k; j++)
            out[i * k + j] = acc[j] + C[i * k + j];
    }
    for (int i = 0; i < k; i++)
        for (int j = i + 1; j < k; j++)
            out[j * k + i] = out[i * k + j];
}

/* out ← A Bᵀ (k × k), via Bt work space (Bᵀ); out must not alias A or B. */
static inline void mat_mul_t(const double *A, const double *B, double *Bt, double *out, int k) {
    for (int i = 0; i < k; i++)
        for (int j = 0; j < k; j++)
            Bt[j * k + i] = B[i * k + j];
    mat_mul(A, Bt, out, k);
}

/* A ← (A + Aᵀ) / 2 */
static inline void symmetrise(double *A, int k) {
    for (int i = 0; i < k; i++)
        for (int j = i + 1; j < k; j++) {
            const double v = 0.5 * (A[i * k + j] + A[j * k + i]);
            A[i * k + j] = v;
            A[j * k + i] = v;
        }
}

/* out ← (F P) Fᵀ + Q, symmetric (the upper triangle summed, mirrored); T ← F P and Ft ← Fᵀ
 * (k × k work space; T is the smoother's Φ P_f). out may be P (P is not read after T is made).
 * Q must be symmetric. */
static inline void predict(const double *restrict F, const double *P, const double *Q,
                           double *restrict T, double *restrict Ft, double *out, int k) {
    mat_mul(F, P, T, k);
    for (int i = 0; i < k; i++)
        for (int j = 0; j < k; j++)
            Ft[j * k + i] = F[i * k + j];
    mat_mul_sym(T, Ft, Q, out, k);
}

/* Lower Cholesky factor of A[:a, :a] into L[:a, :a] (both with row stride k); 0 when A is not
 * positive definite. */
static inline int chol(const double *A, double *L, int a, int k) {
    for (int j = 0; j < a; j++) {
        double s = A[j * k + j];
        for (int p = 0; p < j; p++)
            s -= L[j * k + p] * L[j * k + p];
        if (!(s > 0.0))
            return 0;
        const double d = sqrt(s);
        L[j * k + j] = d;
        for (int i = j + 1; i < a; i++) {
            double t = A[i * k + j];
            for (int p = 0; p < j; p++)
                t -= L[i * k + p] * L[j * k + p];
            L[i * k + j] = t / d;
        }
        for (int i = 0; i < j; i++)
            L[i * k + j] = 0.0;
    }
    return 1;
}

/* B[:a, :c] ← (L Lᵀ)⁻¹ B[:a, :c] in place (forward then back substitution, c ≤ MAXK), row by
 * row: each row is summed in a local accumulator (the rows of B would otherwise alias each
 * other for the compiler, ~3x slower), L's zero entries skipped. */
static inline void chol_solve(const double *restrict L, int a, double *restrict B, int c, int k) {
    double acc[MAXK];
    for (int i = 0; i < a; i++) {
        double *bi = B + (Py_ssize_t)i * k;
        for (int col = 0; col < c; col++)
            acc[col] = bi[col];
        for (int p = 0; p < i; p++) {
            const double f = L[i * k + p];
            if (f == 0.0)
                continue;
            const double *bp = B + (Py_ssize_t)p * k;
            for (int col = 0; col < c; col++)
                acc[col] -= f * bp[col];
        }
        const double d = L[i * k + i];
        for (int col = 0; col < c; col++)
            bi[col] = acc[col] / d;
    }
    for (int i = a - 1; i >= 0; i--) {
        double *bi = B + (Py_ssize_t)i * k;
        for (int col = 0; col < c; col++)
            acc[col] = bi[col];
        for (int p = i + 1; p < a; p++) {
            const double f = L[p * k + i];
            if (f == 0.0)
                continue;
            const double *bp = B + (Py_ssize_t)p * k;
            for (int col = 0; col < c; col++)
                acc[col] -= f * bp[col];
        }
        const double d = L[i * k + i];
        for (int col = 0; col < c; col++)
            bi[col] = acc[col] / d;
    }
}

/* the indices of the non-zero entries of h (k) into nz; returns their count */
static inline int nonzeros(const double *h, int64_t *nz, int k) {
    int c = 0;
    for (int p = 0; p < k; p++)
        if (h[p] != 0.0)
            nz[c++] = p;
    return c;
}

/* Ph ← P hᵀ for a symmetric P (the rows of P at h's c non-zero entries nz); returns h P hᵀ */
static inline double project(const double *P, const double *h, const int64_t *nz, int c,
                             double *Ph, int k) {
    for (int q = 0; q < k; q++)
        Ph[q] = 0.0;
    for (int e = 0; e < c; e++) {
        const int64_t p = nz[e];
        const double hp = h[p];
        const double *row = P + p * k;
        for (int q = 0; q < k; q++)
            Ph[q] += hp * row[q];
    }
    double s = 0.0;
    for (int e = 0; e < c; e++)
        s += h[nz[e]] * Ph[nz[e]];
    return s;
}

/* The Joseph-form update of x (k) and P (k × k, symmetric) in place with one scalar measurement
 * z = h x + v, var(v) = r; returns s = h P hᵀ + r (s ≤ 0: nothing updated) and the innovation
 * into *nu_out. P⁺ = (I − K h) P (I − K h)ᵀ + K r Kᵀ with K = P hᵀ / s, evaluated as
 * M = P − K (h P), then M − (M hᵀ) Kᵀ + r K Kᵀ over the upper triangle, mirrored
 * (estimate/jit_linalg.scalar_update documents it). Ph, K, Mh (k) and M (k × k) work space. */
static inline double scalar_update(double *restrict x, double *restrict P,
                                   const double *restrict h, const int64_t *restrict nz, int c,
                                   double z, double r, double *restrict Ph, double *restrict K,
                                   double *restrict Mh, double *restrict M, double *nu_out,
                                   int k) {
    const double s = project(P, h, nz, c, Ph, k) + r;
    *nu_out = 0.0;
    if (!(s > 0.0))
        return s;
    double nu = z;
    for (int e = 0; e < c; e++)
        nu -= h[nz[e]] * x[nz[e]];
    for (int q = 0; q < k; q++)
        K[q] = Ph[q] / s;
    for (int q = 0; q < k; q++)
        x[q] += K[q] * nu;
    for (int q = 0; q < k; q++) {
        const double f = K[q];
        for (int j = 0; j < k; j++)
            M[q * k + j] = P[q * k + j] - f * Ph[j];
    }
    for (int q = 0; q < k; q++) {
        double t = 0.0;
        for (int e = 0; e < c; e++)
            t += M[q * k + nz[e]] * h[nz[e]];
        Mh[q] = t;
    }
    for (int q = 0; q < k; q++) {
        const double a = Mh[q];
        const double b = r * K[q];
        for (int j = q; j < k; j++)
            P[q * k + j] = (M[q * k + j] - a * K[j]) + b * K[j];
    }
    for (int q = 0; q < k; q++)
        for (int j = q + 1; j < k; j++)
            P[j * k + q] = P[q * k + j];
    *nu_out = nu;
    return s;
}

#endif
