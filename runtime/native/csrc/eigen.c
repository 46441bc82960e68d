/* Lowest eigenpairs of a stack of small symmetric matrices, for the modal
 * sweep (A(gamma) = A0 + gamma^2 A2 at many spins).
 *
 * Per matrix, the algorithm of runtime/modal.py (lowest_eigenpairs_numpy):
 *
 *   A = L L^T (Cholesky, linalg.c), Li = L^-1, B = Li^T Li = A^-1,
 *   all eigenpairs of B, keep the k LARGEST mu, lam = 1 / mu ascending.
 *
 * Computing the lowest eigenvalues of a graded SPD matrix as the largest of
 * its inverse keeps their relative accuracy: any backward-stable solver
 * errs by ~ eps mu_1 in every mu, i.e. relatively by eps lam_k / lam_1.
 *
 * The dense symmetric eigensolver is the classic pair: Householder reduction
 * to tridiagonal form with the transformation accumulated, then the implicit
 * QL algorithm with Wilkinson-type shifts (Bowdler, Martin, Reinsch &
 * Wilkinson, Handbook for Automatic Computation II, 1971: tred2 / tql2).
 * Both are backward stable like LAPACK's dsyevd, but written for the sizes
 * here (m <= ~40) they run without LAPACK's per-call overhead, which
 * dominates at 15 x 15 and 20 x 20; the eigenvector rotations act on
 * contiguous rows.
 *
 * With V == NULL only the eigenvalues are computed (the Householder
 * reduction without Q, QL without rotations: the same eigenvalues, bit for
 * bit, at about 60 % of the cost).
 *
 * Shapes (row-major): A (G, m, m); lam (G, k); V (G, m, k) or NULL; flags (G,):
 * 1 where A[g] is not positive definite, 2 where QL did not converge (lam
 * and V of those spins are left for the caller's fallback).
 * Returns 0, or -1 when out of memory.
 */
#include "eigen.h"
#include "linalg.h"

#include <math.h>
#include <stdlib.h>

#define QL_MAX_ITER 60

/* sqrt(a^2 + b^2): the plain formula where it can neither overflow nor
 * underflow (every value of the modal pencil), hypot's careful scaling only
 * outside that range (hypot alone was most of the QL time). */
static inline double norm2(double a, double b)
{
    const double fa = fabs(a), fb = fabs(b), big = fa > fb ? fa : fb, small = fa > fb ? fb : fa;
    if (big < 1e150 && (small > 1e-150 || small == 0.0) && big > 1e-150) return sqrt(a * a + b * b);
    return hypot(a, b);
}

/* X = L^-1 for the lower triangular L (lower triangle of S), by forward
 * substitution; X is lower triangular, its upper triangle zero. */
static void lower_inverse(int m, const double *L, double *X)
{
    for (int i = 0; i < m * m; ++i) X[i] = 0.0;
    for (int i = 0; i < m; ++i) {
        const double inv = 1.0 / L[i * m + i];
        for (int j = 0; j < i; ++j) {
            double s = 0.0;
            for (int p = j; p < i; ++p) s -= L[i * m + p] * X[p * m + j];
            X[i * m + j] = s * inv;
        }
        X[i * m + i] = inv;
    }
}

/* B = X^T X for the lower triangular X (B symmetric, both triangles filled). */
static void gram_lower(int m, const double *X, double *B)
{
    for (int i = 0; i < m; ++i)
        for (int j = 0; j <= i; ++j) {
            double s = 0.0;
            for (int r = i; r < m; ++r) s += X[r * m + i] * X[r * m + j];
            B[i * m + j] = s;
            B[j * m + i] = s;
        }
}

/* Householder reduction of the symmetric Z (m x m, row-major) to tridiagonal
 * form T (tred2 without the accumulation): d the diagonal and e[1..m-1] the
 * subdiagonal of T (e[0] = 0); the reflectors stay in Z (row i: u_i over
 * 0..i-1, column i: u_i / h_i) and h_out[i] (0: no reflection). */
static void householder_reflectors(int m, double *Z, double *d, double *e, double *h_out)
{
    for (int i = m - 1; i > 0; --i) {
        const int l = i - 1;
        double h = 0.0;
        double *zi = Z + i * m;
        if (l > 0) {
            double scale = 0.0;
            for (int k = 0; k <= l; ++k) scale += fabs(zi[k]);
            if (scale == 0.0) {
                e[i] = zi[l];
            } else {
                for (int k = 0; k <= l; ++k) {
                    zi[k] /= scale;
                    h += zi[k] * zi[k];
                }
                double f = zi[l];
                double g = f >= 0.0 ? -sqrt(h) : sqrt(h);
                e[i] = scale * g;
                h -= f * g;
                zi[l] = f - g;
                f = 0.0;
                for (int j = 0; j <= l; ++j) {
                    Z[j * m + i] = zi[j] / h;
                    g = 0.0;
                    for (int k = 0; k <= j; ++k) g += Z[j * m + k] * zi[k];
                    for (int k = j + 1; k <= l; ++k) g += Z[k * m + j] * zi[k];
                    e[j] = g / h;
                    f += e[j] * zi[j];
                }
                const double hh = f / (h + h);
                for (int j = 0; j <= l; ++j) {
                    f = zi[j];
                    e[j] = g = e[j] - hh * f;
                    for (int k = 0; k <= j; ++k) Z[j * m + k] -= f * e[k] + g * zi[k];
                }
            }
        } else {
            e[i] = zi[l];
        }
        h_out[i] = h;
    }
    h_out[0] = 0.0;
    for (int i = 0; i < m; ++i) d[i] = Z[i * m + i];
    e[0] = 0.0;
}

/* Q from the reflectors householder_reflectors left in Z and h (tred2's
 * accumulation), stored TRANSPOSED: on return Z = Q^T with Z_in = Q T Q^T, so
 * that the QL rotations act on contiguous rows.  The diagonal d it took from
 * Z is the one the accumulation would read (step i touches rows and columns
 * below i only). */
static void accumulate_q_transposed(int m, double *Z, const double *h)
{
    for (int i = 0; i < m; ++i) {
        const int l = i - 1;
        if (h[i] != 0.0) {
            for (int j = 0; j <= l; ++j) {
                double g = 0.0;
                for (int k = 0; k <= l; ++k) g += Z[i * m + k] * Z[k * m + j];
                for (int k = 0; k <= l; ++k) Z[k * m + j] -= g * Z[k * m + i];
            }
        }
        Z[i * m + i] = 1.0;
        for (int j = 0; j <= l; ++j) Z[j * m + i] = Z[i * m + j] = 0.0;
    }
    for (int i = 0; i < m; ++i)
        for (int j = 0; j < i; ++j) {
            const double t = Z[i * m + j];
            Z[i * m + j] = Z[j * m + i];
            Z[j * m + i] = t;
        }
}

/* Implicit QL on the tridiagonal (d, e[1..m-1]); the rotations are applied to
 * the ROWS of W (W = Q^T on entry), so on return row j of W is the unit
 * eigenvector of eigenvalue d[j].  0 on success, 1 if an eigenvalue did not
 * converge in QL_MAX_ITER iterations. */
static int implicit_ql(int m, double *d, double *e, double *W)
{
    for (int i = 1; i < m; ++i) e[i - 1] = e[i];
    e[m - 1] = 0.0;
    for (int l = 0; l < m; ++l) {
        int iter = 0, mm;
        do {
            for (mm = l; mm < m - 1; ++mm) {
                const double dd = fabs(d[mm]) + fabs(d[mm + 1]);
                if (fabs(e[mm]) + dd == dd) break;
            }
            if (mm == l) break;
            if (iter++ == QL_MAX_ITER) return 1;
            double g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            double r = norm2(g, 1.0);
            g = d[mm] - d[l] + e[l] / (g + copysign(r, g));
            double s = 1.0, c = 1.0, p = 0.0;
            int i;
            for (i = mm - 1; i >= l; --i) {
                double f = s * e[i], b = c * e[i];
                e[i + 1] = r = norm2(f, g);
                if (r == 0.0) {                 /* recover from underflow */
                    d[i + 1] -= p;
                    e[mm] = 0.0;
                    break;
                }
                const double ir = 1.0 / r;
                s = f * ir;
                c = g * ir;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                double *wi = W + i * m, *wj = W + (i + 1) * m;
                for (int k = 0; k < m; ++k) {
                    const double t = wj[k];
                    wj[k] = s * wi[k] + c * t;
                    wi[k] = c * wi[k] - s * t;
                }
            }
            if (r == 0.0 && i >= l) continue;
            d[l] -= p;
            e[l] = g;
            e[mm] = 0.0;
        } while (1);
    }
    return 0;
}

/* All eigenpairs of the symmetric Z (m x m, row-major; overwritten): on return
 * d holds the eigenvalues (unordered) and row j of Z the unit eigenvector of
 * d[j]; e and h (m each) are workspace.  0 on success, 1 if QL did not converge. */
static int eigen_in_place(int m, double *Z, double *d, double *e, double *h)
{
    householder_reflectors(m, Z, d, e, h);
    accumulate_q_transposed(m, Z, h);
    return implicit_ql(m, d, e, Z);
}

/* eigen_in_place for one matrix (tests call it against an independent solver):
 * 0 on success, 1 if QL did not converge, -1 out of memory. */
int eigen_symmetric(int m, double *Z, double *d)
{
    double *e = malloc(sizeof(double) * 2 * (m > 0 ? m : 1));
    if (!e) return -1;
    const int rc = eigen_in_place(m, Z, d, e, e + (m > 0 ? m : 1));
    free(e);
    return rc;
}

/* Implicit QL on several independent tridiagonals at once.  One QL rotation
 * is a chain of dependent operations (a square root, a division, a few FMAs)
 * and nothing else: run alone it leaves the core idle most of the time.
 * Stepping NQ problems round-robin, one rotation at a time, lets their
 * chains overlap.  Per problem the arithmetic is exactly implicit_ql's (the
 * same eigenvalues and, with W, eigenvectors, bit for bit). */
enum { QL_SCAN = 0, QL_ROTATE = 1, QL_DONE = 2, QL_FAILED = 3 };

typedef struct {
    double *d, *e, *W;                  /* W: rows rotated, or NULL (values only) */
    int l, mm, iter, i, phase;
    double s, c, p, g, r;
} ql_state;

static void ql_start(ql_state *q, int m, double *d, double *e, double *W)
{
    for (int i = 1; i < m; ++i) e[i - 1] = e[i];
    e[m - 1] = 0.0;
    q->d = d; q->e = e; q->W = W;
    q->l = 0; q->iter = 0; q->phase = m > 0 ? QL_SCAN : QL_DONE;
}

static inline void ql_step(ql_state *q, int m)
{
    double *d = q->d, *e = q->e;
    if (q->phase == QL_SCAN) {
        const int l = q->l;
        int mm;
        for (mm = l; mm < m - 1; ++mm) {
            const double dd = fabs(d[mm]) + fabs(d[mm + 1]);
            if (fabs(e[mm]) + dd == dd) break;
        }
        if (mm == l) {
            q->iter = 0;
            if (++q->l == m) q->phase = QL_DONE;
            return;
        }
        if (q->iter++ == QL_MAX_ITER) {
            q->phase = QL_FAILED;
            return;
        }
        double g = (d[l + 1] - d[l]) / (2.0 * e[l]);
        double r = norm2(g, 1.0);
        q->g = d[mm] - d[l] + e[l] / (g + copysign(r, g));
        q->s = 1.0; q->c = 1.0; q->p = 0.0;
        q->mm = mm; q->i = mm - 1; q->phase = QL_ROTATE;
        return;
    }
    /* QL_ROTATE: one rotation at row i */
    const int i = q->i, mm = q->mm, l = q->l;
    double s = q->s, c = q->c, p = q->p, g = q->g;
    const double f = s * e[i], b = c * e[i];
    double r;
    e[i + 1] = r = norm2(f, g);
    if (r == 0.0) {                     /* recover from underflow: scan again */
        d[i + 1] -= p;
        e[mm] = 0.0;
        q->phase = QL_SCAN;
        return;
    }
    const double ir = 1.0 / r;
    s = f * ir;
    c = g * ir;
    g = d[i + 1] - p;
    r = (d[i] - g) * s + 2.0 * c * b;
    p = s * r;
    d[i + 1] = g + p;
    g = c * r - b;
    if (q->W) {
        double *wi = q->W + i * m, *wj = q->W + (i + 1) * m;
        for (int k = 0; k < m; ++k) {
            const double t = wj[k];
            wj[k] = s * wi[k] + c * t;
            wi[k] = c * wi[k] - s * t;
        }
    }
    if (i - 1 >= l) {
        q->s = s; q->c = c; q->p = p; q->g = g; q->i = i - 1;
        return;
    }
    d[l] -= p;                          /* sweep done */
    e[l] = g;
    e[mm] = 0.0;
    q->phase = QL_SCAN;
}

static void ql_multi(int nq, int m, ql_state *q)
{
    for (int active = nq; active;) {
        active = 0;
        for (int j = 0; j < nq; ++j)
            if (q[j].phase < QL_DONE) {
                ql_step(&q[j], m);
                if (q[j].phase < QL_DONE) ++active;
            }
    }
}

#define NQ 8                            /* spins whose QL runs interleaved (4: 15 % slower here) */

int eigen_lowest_pairs(int G, int m, int k, const double *A, double *lam, double *V, int *flags)
{
    double *S = malloc(sizeof(double) * NQ * m * m), *X = malloc(sizeof(double) * m * m);
    double *d = malloc(sizeof(double) * NQ * m), *e = malloc(sizeof(double) * NQ * m);
    double *hh = malloc(sizeof(double) * m);
    int *order = malloc(sizeof(int) * m);
    ql_state q[NQ];
    int status = 0;
    if (!S || !X || !d || !e || !hh || !order) {
        status = -1;
        goto done;
    }
    for (int g0 = 0; g0 < G; g0 += NQ) {
        const int ng = G - g0 < NQ ? G - g0 : NQ;
        for (int j = 0; j < ng; ++j) {
            const int g = g0 + j;
            double *Sj = S + (size_t)j * m * m, *dj = d + (size_t)j * m, *ej = e + (size_t)j * m;
            const double *Ag = A + (size_t)g * m * m;
            for (int i = 0; i < m * m; ++i) Sj[i] = Ag[i];
            q[j].phase = QL_DONE;
            flags[g] = cholesky_factor(m, Sj) != 0;
            if (flags[g]) continue;
            lower_inverse(m, Sj, X);
            gram_lower(m, X, Sj);               /* S = A^-1 */
            householder_reflectors(m, Sj, dj, ej, hh);
            if (V) accumulate_q_transposed(m, Sj, hh);   /* eigenvalues only: no Q, no rotations */
            ql_start(&q[j], m, dj, ej, V ? Sj : NULL);
        }
        ql_multi(ng, m, q);
        for (int j = 0; j < ng; ++j) {
            const int g = g0 + j;
            if (flags[g]) continue;
            if (q[j].phase == QL_FAILED) {
                flags[g] = 2;
                continue;
            }
            const double *dj = d + (size_t)j * m, *Sj = S + (size_t)j * m * m;
            for (int i = 0; i < m; ++i) {       /* indices by descending mu (insertion sort) */
                int t = i;
                while (t > 0 && dj[order[t - 1]] < dj[i]) {
                    order[t] = order[t - 1];
                    --t;
                }
                order[t] = i;
            }
            double *lg = lam + (size_t)g * k;
            for (int c = 0; c < k; ++c) lg[c] = 1.0 / dj[order[c]];
            if (!V) continue;
            double *Vg = V + (size_t)g * m * k;
            for (int c = 0; c < k; ++c) {
                const double *row = Sj + order[c] * m;
                for (int i = 0; i < m; ++i) Vg[i * k + c] = row[i];
            }
        }
    }
done:
    free(S); free(X); free(d); free(e); free(hh); free(order);
    return status;
}
