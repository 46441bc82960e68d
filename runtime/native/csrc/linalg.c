/* Small dense linear algebra shared by the runtime C (see linalg.h). */
#include <math.h>
#include <stddef.h>

#include "linalg.h"

int cholesky_factor(int n, double *A)
{
    for (int k = 0; k < n; ++k) {
        double *ak = A + (size_t)k * n;
        double d = ak[k];
        for (int j = 0; j < k; ++j) d -= ak[j] * ak[j];
        if (!(d > 0.0) || !isfinite(d)) return k + 1;
        d = sqrt(d);
        ak[k] = d;
        const double inv = 1.0 / d;                    /* one division per pivot */
        for (int i = k + 1; i < n; ++i) {
            double *ai = A + (size_t)i * n;
            double s = ai[k];
            for (int j = 0; j < k; ++j) s -= ai[j] * ak[j];
            ai[k] = s * inv;
        }
    }
    return 0;
}

void cholesky_substitute(int n, const double *A, double *b)
{
    if (n <= 0) return;
    double inv[n];                                     /* the divisions, off the dependent chain */
    for (int i = 0; i < n; ++i) inv[i] = 1.0 / A[(size_t)i * n + i];
    for (int i = 0; i < n; ++i) {                      /* L z = b */
        const double *ai = A + (size_t)i * n;
        double s = b[i];
        for (int j = 0; j < i; ++j) s -= ai[j] * b[j];
        b[i] = s * inv[i];
    }
    for (int i = n - 1; i >= 0; --i) {                 /* L^T x = z, by rows of L (contiguous) */
        const double *ai = A + (size_t)i * n;
        const double x = b[i] * inv[i];
        b[i] = x;
        for (int j = 0; j < i; ++j) b[j] -= ai[j] * x;
    }
}

int cholesky_solve(int n, double *A, double *b)
{
    int bad = cholesky_factor(n, A);
    if (bad) return bad;
    cholesky_substitute(n, A, b);
    return 0;
}

int block_solve_hub(int J, const double *L, const double *x0, double sxs, double *M, double *b)
{
    const int n = J + 1;
    const double *s = M + 1;                          /* M[0][1..J] */
    double *y = b + 1;
    cholesky_substitute(J, L, y);                     /* y = M[1:,1:]^-1 b[1:] */
    if (!x0) {
        double *x = M + n;                            /* scratch: the modal rows are not needed */
        for (int i = 0; i < J; ++i) x[i] = s[i];
        cholesky_substitute(J, L, x);
        sxs = 0.0;
        for (int i = 0; i < J; ++i) sxs += s[i] * x[i];
        x0 = x;
    }
    const double piv = M[0] - sxs;
    if (!(piv > 0.0) || !isfinite(piv)) return 1;
    double sy = 0.0;
    for (int i = 0; i < J; ++i) sy += s[i] * y[i];
    const double a0 = (b[0] - sy) / piv;
    b[0] = a0;
    for (int i = 0; i < J; ++i) y[i] -= x0[i] * a0;
    return 0;
}
