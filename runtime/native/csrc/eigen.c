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

/* ------------------------------------------------------------------------
 * A sweep of the pencil A(gamma) = A0 + gamma^2 A2 over many spins: the n
 * lowest eigenpairs at each (runtime/vibration/pencil.py, StandardPencil).
 *
 * Once per problem (in Python, per parity block): A0 = L L^T,
 * H = L^-1 A2 L^-T = Q diag(dg) Q^T, U = L^-T Q, so that
 *
 *     A(gamma) = L Q (I + gamma^2 diag(dg)) Q^T L^T,
 *     A(gamma)^-1 = U S^2 U^T,   S = (I + gamma^2 diag(dg))^-1/2,
 *
 * and the largest eigenvalues mu = 1/lam of A^-1 are those of the SPD
 *
 *     B(gamma) = S C S,   C = U^T U (fixed),   with y = U S z / |U S z|
 *
 * for B z = mu z.  A(gamma) is positive definite exactly when every
 * 1 + gamma^2 dg_i > 0.  Forming B costs m^2 multiplications instead of the
 * Cholesky factor, triangular inverse and Gram product of A(gamma), with the
 * same relative accuracy: B's entries carry the rounding of C's (rounded once
 * from extended precision), and a backward-stable solver errs by ~ eps mu_1
 * in every mu, i.e. lam_k by ~ eps lam_k / lam_1 relatively.
 *
 * Per spin and parity block: B is reduced to tridiagonal T (Householder, the
 * two blocks' steps alternated).  Eigenvalues: next to a solved spin, only the
 * K largest that can be wanted (the block's count at the previous spin +
 * KGUARD), by safeguarded Newton on the Sturm sequence of T, from the
 * previous spins' lam = 1/mu extrapolated in gamma^2 (degree <= 4; usually one
 * Newton step suffices), every lane of every block in the same SIMD passes;
 * each result CERTIFIED by two Sturm counts (it is the eigenvalue of its index
 * to within cert_delta ~ 8 eps mu + 4 eps ||T||), the counts of the two
 * factorizations a twisted eigenvector needs.  Otherwise (the first spin of a
 * segment, a failed certificate, a block whose selection grew past K) all
 * eigenvalues of T by implicit QL.
 * Eigenvectors of T: one twisted factorization each (Fernando; Parlett &
 * Dhillon 1997: the twist index minimizing |gamma_r|), accepted when the
 * Davis-Kahan bound |T z - mu z| / gap on the angle to the exact eigenvector
 * is at most THETA_MAX; else the block's vectors come from the full
 * Householder + QL eigensolver above (eigen_symmetric on B).  Then z = Q_T s
 * (the reflectors, two per pass) and y = U S z, normalized.
 *
 * Cost per spin (5 x 7 modes: blocks of 20 and 15, 12 pairs, one core): about
 * 6 us, a third of it the two Householder reductions (a loop calling LAPACK's
 * dsyevr for the 8 lowest pairs of the 35 x 35 matrix: about 130 us a spin).
 *
 * The spins are solved in segments of `seg` spins (the first of each from
 * scratch), so a result depends only on the spins of its own segment: a sweep
 * split at segment boundaries (threads) gives the same bits.  Eigenvalues
 * never depend on whether vectors are computed (Y == NULL).
 *
 * Arguments: G spins, g2[G] = gamma^2; nb blocks of sizes msz[nb]; per block,
 * concatenated: C (m x m), dg (m), U (m x m, row-major), rows (m: the
 * coordinate of each block row in 0..J-1), bpar (the block's parity).
 * Outputs: lam (G, n) ascending, Y (G, J, n) or NULL, par (G, n), flags (G):
 * 0 solved; 1 A(gamma) not positive definite (or not finite); 2 QL did not
 * converge (the caller solves flagged spins otherwise).  fix_signs: each
 * vector's largest coordinate positive.  stats (NULL or 8 ints, accumulated):
 * [0] spins solved, [1] block solves by Newton, [2] by QL (all values),
 * [3] failed Newton solves (then QL), [4] blocks whose vectors needed the
 * full eigensolver, [5] Newton passes, [6] selections that needed all values.
 * mode: 0 automatic; bit 0: never Newton (QL for every block); bit 1: never
 * the twisted vectors (the full eigensolver for every block with vectors).
 * Returns 0, or -1 when out of memory.
 * ------------------------------------------------------------------------ */

#define LN 16                       /* SIMD lanes of the Newton and twisted passes (at most) */
#define NEWTON_MAX 12
#ifndef KGUARD
#define KGUARD 1                    /* values beyond the previous spin's selection that Newton computes */
#endif
#define THETA_MAX 1e-9              /* accepted bound on the angle of a twisted vector */

#define ALWAYS_INLINE inline __attribute__((always_inline))
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wpsabi"     /* v4d in static inline functions only: no ABI is crossed */
#endif

static const double EPS = 2.220446049250313e-16;

/* Four doubles (GCC / Clang vector extension: AVX registers where the target
 * has them, SSE2 pairs or scalars otherwise).  Element-wise IEEE arithmetic,
 * so every lane computes exactly what the scalar code would. */
typedef double v4d __attribute__((vector_size(32), aligned(8), may_alias));
typedef long long v4l __attribute__((vector_size(32), aligned(8), may_alias));

static ALWAYS_INLINE v4d ld4(const double *p) { return *(const v4d *)p; }
static ALWAYS_INLINE void st4(double *p, v4d v) { *(v4d *)p = v; }
static ALWAYS_INLINE v4d splat(double x) { v4d v = {x, x, x, x}; return v; }
static ALWAYS_INLINE v4d vabs(v4d x)
{
    const v4l m = {0x7fffffffffffffffLL, 0x7fffffffffffffffLL, 0x7fffffffffffffffLL, 0x7fffffffffffffffLL};
    return (v4d)((v4l)x & m);
}
/* mask ? a : b, for a mask from a vector comparison (all bits set or clear) */
static ALWAYS_INLINE v4d vsel(v4l mask, v4d a, v4d b) { return (v4d)(((v4l)a & mask) | ((v4l)b & ~mask)); }
/* |D| < pivmin: -pivmin (a zero pivot perturbed, as LAPACK's Sturm counts do) */
static ALWAYS_INLINE v4d guard(v4d D, v4d pm) { return vsel(vabs(D) < pm, -pm, D); }

/* Householder reduction of the symmetric B (m x m, row stride mp >= m + 3,
 * both triangles, zero beyond column m; overwritten) to tridiagonal T: d (m),
 * e (m-1: e[i] couples i and i+1), and reflectors H_i = I - tau_i u_i u_i^T
 * (u_i = x - beta e_0 over rows i+1..m-1 for the column x below the diagonal,
 * unnormalized, zero-padded) in the rows of V (stride mp), so that
 * B = Q T Q^T with Q = H_0 H_1 ... H_{m-3}.  The trailing matrix is kept full,
 * so every step is a few contiguous row operations in chunks of four (the zero
 * padding makes the last chunk of a row harmless); the exact symmetry is kept
 * (no contractions).  A22 x is formed while |x| and beta are (A22 u =
 * A22 x - beta A22 e_0), which keeps the square root and the division off the
 * matrix-vector product's path.  w: mp + 4 doubles of workspace. */
/* Step i of tridiag_full (i + 2 < m). */
/* p = A22 x and A22 -= u w^T + w u^T for the rows of one step (chunks of four;
 * nc <= 5 chunks held in registers) */
static ALWAYS_INLINE void symv_n(const int nc, int l, int mp, const double *A22, const double *u, double *w)
{
    v4d P[5], Q[5];
    for (int q = 0; q < nc; ++q) P[q] = Q[q] = splat(0.0);
    int c = 0;
    for (; c + 2 <= l; c += 2) {
        const double *r0 = A22 + (size_t)c * mp, *r1 = r0 + mp;
        const v4d x0 = splat(u[c]), x1 = splat(u[c + 1]);
        for (int q = 0; q < nc; ++q) {
            P[q] += x0 * ld4(r0 + 4 * q);
            Q[q] += x1 * ld4(r1 + 4 * q);
        }
    }
    if (c < l) {
        const double *r0 = A22 + (size_t)c * mp;
        const v4d x0 = splat(u[c]);
        for (int q = 0; q < nc; ++q) P[q] += x0 * ld4(r0 + 4 * q);
    }
    for (int q = 0; q < nc; ++q) st4(w + 4 * q, P[q] + Q[q]);
}
static ALWAYS_INLINE void rank2_n(const int nc, int l, int mp, double *A22, const double *u, const double *w)
{
    v4d W[5], U[5];
    for (int q = 0; q < nc; ++q) {
        W[q] = ld4(w + 4 * q);
        U[q] = ld4(u + 4 * q);
    }
    for (int r = 0; r < l; ++r) {
        double *ar = A22 + (size_t)r * mp;
        const v4d ur = splat(u[r]), wr = splat(w[r]);
        for (int q = 0; q < nc; ++q) st4(ar + 4 * q, ld4(ar + 4 * q) - (ur * W[q] + wr * U[q]));
    }
}
static void symv_any(int nc, int l, int mp, const double *A22, const double *u, double *w)
{
    switch (nc) {
    case 1: symv_n(1, l, mp, A22, u, w); return;
    case 2: symv_n(2, l, mp, A22, u, w); return;
    case 3: symv_n(3, l, mp, A22, u, w); return;
    case 4: symv_n(4, l, mp, A22, u, w); return;
    case 5: symv_n(5, l, mp, A22, u, w); return;
    }
    for (int q0 = 0; q0 < nc; q0 += 5) {          /* five chunks at a time */
        const int k = nc - q0 < 5 ? nc - q0 : 5;
        if (k == 5) symv_n(5, l, mp, A22 + 4 * q0, u, w + 4 * q0);
        else if (k == 4) symv_n(4, l, mp, A22 + 4 * q0, u, w + 4 * q0);
        else if (k == 3) symv_n(3, l, mp, A22 + 4 * q0, u, w + 4 * q0);
        else if (k == 2) symv_n(2, l, mp, A22 + 4 * q0, u, w + 4 * q0);
        else symv_n(1, l, mp, A22 + 4 * q0, u, w + 4 * q0);
    }
}
static void rank2_any(int nc, int l, int mp, double *A22, const double *u, const double *w)
{
    switch (nc) {
    case 1: rank2_n(1, l, mp, A22, u, w); return;
    case 2: rank2_n(2, l, mp, A22, u, w); return;
    case 3: rank2_n(3, l, mp, A22, u, w); return;
    case 4: rank2_n(4, l, mp, A22, u, w); return;
    case 5: rank2_n(5, l, mp, A22, u, w); return;
    }
    for (int r = 0; r < l; ++r) {
        double *ar = A22 + (size_t)r * mp;
        const v4d ur = splat(u[r]), wr = splat(w[r]);
        for (int c = 0; c < nc; ++c) st4(ar + 4 * c, ld4(ar + 4 * c) - (ur * ld4(w + 4 * c) + wr * ld4(u + 4 * c)));
    }
}
static ALWAYS_INLINE void tridiag_step(int m, int mp, double *B, double *d, double *e, double *V, double *tau,
                                       double *w, int i)
{
    const int l = m - i - 1, nc = (l + 3) / 4;
    double *u = V + (size_t)i * mp;
    const double *bi = B + (size_t)i * mp + i + 1;
    double *A22 = B + (size_t)(i + 1) * mp + (i + 1);
    for (int c = 0; c < nc; ++c) st4(u + 4 * c, ld4(bi + 4 * c));   /* x (B's row padding is zero) */
    const double alpha = u[0];
    v4d x0 = ld4(u), ax = splat(0.0);
    x0[0] = 0.0;
    v4d xa = x0 * x0;
    for (int c = 1; c < nc; ++c) {
        const v4d x = ld4(u + 4 * c);
        xa += x * x;
    }
    for (int c = 0; c < nc; ++c) ax += ld4(A22 + 4 * c) * ld4(u + 4 * c);     /* (A22 e_0) . x */
    const double xn = (xa[0] + xa[1]) + (xa[2] + xa[3]);                     /* |x|^2 - alpha^2 */
    d[i] = B[(size_t)i * mp + i];
    symv_any(nc, l, mp, A22, u, w);              /* p = A22 x, while beta is computed */
    if (xn == 0.0) {                             /* already reduced: no reflection */
        tau[i] = 0.0;
        e[i] = alpha;
        return;
    }
    v4d pa = splat(0.0);
    for (int c = 0; c < nc; ++c) pa += ld4(w + 4 * c) * ld4(u + 4 * c);      /* p . x */
    const double beta = -copysign(sqrt(alpha * alpha + xn), alpha);
    const double t = 1.0 / (beta * (beta - alpha));
    const double px = (pa[0] + pa[1]) + (pa[2] + pa[3]), axs = (ax[0] + ax[1]) + (ax[2] + ax[3]);
    /* u = x - beta e_0, H = I - t u u^T; w = t A22 u = t (p - beta A22 e_0), and
     * w . u from the dot products above, off the path of the square root */
    const double wu = t * ((px - beta * w[0]) - beta * (axs - beta * A22[0]));
    tau[i] = t;
    e[i] = beta;
    u[0] = alpha - beta;
    const v4d t4 = splat(t), b4 = splat(beta), k4 = splat(-0.5 * t * wu);
    for (int c = 0; c < nc; ++c) st4(w + 4 * c, (ld4(w + 4 * c) - b4 * ld4(A22 + 4 * c)) * t4 + k4 * ld4(u + 4 * c));
    rank2_any(nc, l, mp, A22, u, w);             /* A22 -= u w^T + w u^T */
}

static void tridiag_finish(int m, int mp, const double *B, double *d, double *e, double *tau)
{
    if (m >= 2) {
        d[m - 2] = B[(size_t)(m - 2) * mp + (m - 2)];
        e[m - 2] = B[(size_t)(m - 2) * mp + (m - 1)];
        tau[m - 2] = 0.0;
    }
    if (m >= 1) d[m - 1] = B[(size_t)(m - 1) * mp + (m - 1)];
}


static void tridiag_full(int m, int mp, double *B, double *d, double *e, double *V, double *tau, double *w)
{
    for (int i = 0; i + 2 < m; ++i) tridiag_step(m, mp, B, d, e, V, tau, w, i);
    tridiag_finish(m, mp, B, d, e, tau);
}

/* tridiag_full of two matrices, their steps alternated: each step is a chain
 * of dependent reductions, a square root and a division, which the other
 * matrix's step overlaps. */
static void tridiag_pair(int m0, int mp0, double *B0, double *d0, double *e0, double *V0, double *tau0, double *w0,
                         int m1, int mp1, double *B1, double *d1, double *e1, double *V1, double *tau1, double *w1)
{
    for (int i = 0; i + 2 < m0 || i + 2 < m1; ++i) {
        if (i + 2 < m0) tridiag_step(m0, mp0, B0, d0, e0, V0, tau0, w0, i);
        if (i + 2 < m1) tridiag_step(m1, mp1, B1, d1, e1, V1, tau1, w1, i);
    }
    tridiag_finish(m0, mp0, B0, d0, e0, tau0);
    tridiag_finish(m1, mp1, B1, d1, e1, tau1);
}

/* --- lane kernels ------------------------------------------------------------
 * ng (1..4) groups of four lanes, each lane a shift; every group works on its
 * own tridiagonal (tgroup), so the independent recurrences of several parity
 * blocks run interleaved (each pass is a chain of divisions: alone, a block
 * leaves most of the core idle).  Row arrays are (rows x LN), lane-major. */

typedef struct {
    const double *d, *e, *e2;      /* the tridiagonal: diagonal, off-diagonal, its squares */
    int m;
    double pivmin;
    double *Lp, *Um, *Dp, *Dm;     /* twisted factorizations: rows of stride LN, this group's 4 lanes */
    double *rt;                    /* the twist index of each of the group's lanes */
} tgroup;

/* Sturm pass: cnt = number of eigenvalues below x, and S = d/dx log |det(T - x)|
 * = sum_i 1 / (x - lam_i) (the Newton step is 1/S). */
static ALWAYS_INLINE void sturm_newton_g(const int ng, const tgroup *tg, const double *x, double *cnt, double *S)
{
    v4d X[4], R[4], Sv[4], Sm[4], PM[4];
    v4l C[4];
    const v4d one = splat(1.0), zero = splat(0.0);
    int mx = 0;
    for (int j = 0; j < ng; ++j) {
        PM[j] = splat(tg[j].pivmin);
        X[j] = ld4(x + 4 * j);
        const v4d D = guard(splat(tg[j].d[0]) - X[j], PM[j]);
        C[j] = -(D < zero);
        R[j] = one / D;
        Sv[j] = -R[j];
        Sm[j] = Sv[j];
        if (tg[j].m > mx) mx = tg[j].m;
    }
    for (int i = 1; i < mx; ++i)
        for (int j = 0; j < ng; ++j) {
            if (i >= tg[j].m) continue;
            const v4d q = splat(tg[j].e2[i - 1]) * R[j];
            const v4d D = guard((splat(tg[j].d[i]) - X[j]) - q, PM[j]);
            C[j] -= D < zero;
            const v4d rn = one / D;
            Sv[j] = (q * Sv[j] - one) * rn;
            Sm[j] += Sv[j];
            R[j] = rn;
        }
    for (int j = 0; j < ng; ++j)
        for (int k = 0; k < 4; ++k) {
            cnt[4 * j + k] = (double)C[j][k];
            S[4 * j + k] = Sm[j][k];
        }
}

/* The two factorizations of twisted-factorization eigenvectors, at two shifts
 * per lane: forward T - xb = L+ D+ L+^T (tg.Lp[i] = e_i / D+_i, tg.Dp = D+)
 * and backward T - xa = U- D- U-^T (tg.Um[i] = e_{i-1} / D-_i).  Their
 * negative pivots count the eigenvalues below xb (cb) and below xa (ca): with
 * xa = x - delta, xb = x + delta they certify the eigenvalue x as well (two
 * Sturm counts).  The twist (tg.rt): r minimizing |gamma_r|, gamma_r =
 * D+_r + D-_r - (d_r - x) the pivot of the factorization twisted at r for the
 * centre x, formed once both pivots of a row exist (the two recurrences cross
 * in the middle).  twisted_vectors_g then gives vectors whose residual for the
 * shift x is |gamma_r| and delta |z| at most. */
static ALWAYS_INLINE void twisted_factor_g(const int ng, const tgroup *tg, const double *xa, const double *xb,
                                           double *ca, double *cb)
{
    v4d Xa[4], Xb[4], Xc[4], Df[4], Db[4], PM[4], gm[4], rt[4];
    v4l Na[4], Nb[4];
    const v4d zero = splat(0.0), half = splat(0.5);
    int mx = 0;
    for (int j = 0; j < ng; ++j) {
        const int m = tg[j].m;
        PM[j] = splat(tg[j].pivmin);
        Xa[j] = ld4(xa + 4 * j);
        Xb[j] = ld4(xb + 4 * j);
        Xc[j] = (Xa[j] + Xb[j]) * half;
        Df[j] = guard(splat(tg[j].d[0]) - Xb[j], PM[j]);
        st4(tg[j].Dp, Df[j]);
        Db[j] = guard(splat(tg[j].d[m - 1]) - Xa[j], PM[j]);
        st4(tg[j].Dm + (size_t)(m - 1) * LN, Db[j]);
        Nb[j] = -(Df[j] < zero);
        Na[j] = -(Db[j] < zero);
        gm[j] = m == 1 ? vabs(Df[j] + Db[j] - (splat(tg[j].d[0]) - Xc[j])) : splat(INFINITY);
        rt[j] = zero;
        if (m > mx) mx = m;
    }
    for (int i = 1; i < mx; ++i)
        for (int j = 0; j < ng; ++j) {
            const int m = tg[j].m;
            if (i >= m) continue;
            const int ib = m - 1 - i;                  /* the backward row */
            const double *d = tg[j].d, *e = tg[j].e;
            const v4d ef = splat(e[i - 1]), eb = splat(e[ib]), di = splat(d[i]), db = splat(d[ib]);
            const v4d lp = ef / Df[j];
            st4(tg[j].Lp + (size_t)(i - 1) * LN, lp);
            Df[j] = guard((di - Xb[j]) - ef * lp, PM[j]);
            st4(tg[j].Dp + (size_t)i * LN, Df[j]);
            Nb[j] -= Df[j] < zero;
            const v4d um = eb / Db[j];
            st4(tg[j].Um + (size_t)(ib + 1) * LN, um);
            Db[j] = guard((db - Xa[j]) - eb * um, PM[j]);
            st4(tg[j].Dm + (size_t)ib * LN, Db[j]);
            Na[j] -= Db[j] < zero;
            if (ib <= i) {                             /* crossed: rows i and ib have both pivots */
                const v4d ti = vabs(Df[j] + ld4(tg[j].Dm + (size_t)i * LN) - (di - Xc[j]));
                const v4d tb = vabs(ld4(tg[j].Dp + (size_t)ib * LN) + Db[j] - (db - Xc[j]));
                v4l better = ti < gm[j];
                gm[j] = vsel(better, ti, gm[j]);
                rt[j] = vsel(better, splat((double)i), rt[j]);
                better = tb < gm[j];
                gm[j] = vsel(better, tb, gm[j]);
                rt[j] = vsel(better, splat((double)ib), rt[j]);
            }
        }
    for (int j = 0; j < ng; ++j) {
        st4(tg[j].rt, rt[j]);
        for (int k = 0; k < 4; ++k) {
            ca[4 * j + k] = (double)Na[j][k];
            cb[4 * j + k] = (double)Nb[j][k];
        }
    }
}

/* Eigenvectors from twisted_factor_g's factorizations and twists, for the
 * eigenvalues x (the centre of its shifts): z_r = 1, z_i = -Lp_i z_{i+1}
 * (i < r), z_i = -Um_i z_{i-1} (i > r).  On return Z (rows of stride LN,
 * group j in lanes 4j..4j+3) holds the vectors, NOT normalized (what follows
 * is linear and the result is normalized at the end), and res the relative
 * residuals |(T - x) z| / |z|. */
static ALWAYS_INLINE void twisted_vectors_g(const int ng, const tgroup *tg, const double *x, double *Z, double *res)
{
    v4d X[4], rt[4], nz[4], nr[4];
    const v4d zero = splat(0.0), one = splat(1.0);
    int mx = 0;
    for (int j = 0; j < ng; ++j) {
        const int m = tg[j].m;
        X[j] = ld4(x + 4 * j);
        rt[j] = ld4(tg[j].rt);
        st4(Z + (size_t)(m - 1) * LN + 4 * j, vsel(rt[j] == splat((double)(m - 1)), one, zero));
        if (m > mx) mx = m;
    }
    for (int i = mx - 2; i >= 0; --i) {                /* z downwards from the twist */
        const v4d fi = splat((double)i);
        double *z = Z + (size_t)i * LN;
        for (int j = 0; j < ng; ++j) {
            if (i > tg[j].m - 2) continue;
            st4(z + 4 * j, vsel(fi < rt[j], -ld4(tg[j].Lp + (size_t)i * LN) * ld4(z + LN + 4 * j),
                                vsel(fi == rt[j], one, zero)));
        }
    }
    for (int j = 0; j < ng; ++j) nz[j] = nr[j] = zero;
    /* upwards, and with each row final, |z|^2 and |(T - x) z|^2 of the row before */
    for (int i = 1; i <= mx; ++i) {
        const v4d fi = splat((double)i);
        double *z = Z + (size_t)i * LN;
        for (int j = 0; j < ng; ++j) {
            const int m = tg[j].m;
            if (i > m) continue;
            v4d zi = zero;
            if (i < m) {
                zi = vsel(fi > rt[j], -ld4(tg[j].Um + (size_t)i * LN) * ld4(z - LN + 4 * j), ld4(z + 4 * j));
                st4(z + 4 * j, zi);
            }
            const double *d = tg[j].d, *e = tg[j].e;
            const v4d zp = ld4(z - LN + 4 * j);                          /* row i - 1 */
            const v4d zpp = i >= 2 ? ld4(z - 2 * LN + 4 * j) : zero;
            const v4d rp = (splat(d[i - 1]) - X[j]) * zp + splat(i >= 2 ? e[i - 2] : 0.0) * zpp
                           + splat(i < m ? e[i - 1] : 0.0) * zi;
            nz[j] += zp * zp;
            nr[j] += rp * rp;
        }
    }
    for (int j = 0; j < ng; ++j)
        for (int k = 0; k < 4; ++k) {
            const double a = nz[j][k], b = nr[j][k];
            res[4 * j + k] = a > 0.0 && isfinite(a) && isfinite(b) ? sqrt(b / a) : INFINITY;
        }
}

/* Z <- Q Z for the lanes of Z (m x LN): H_{m-3} first (V: stride mp), two
 * reflectors per pass over Z: H_{i-1} H_i Z = Z - u1 (t1 a - t1 t2 c b)
 * - u2 (t2 b) with a = u1^T Z, b = u2^T Z, c = u1^T u2 (u1 = u_{i-1} over
 * rows i.., u2 = u_i over rows i+1..). */
static ALWAYS_INLINE void apply_q_v(const int nv, int m, int mp, const double *V, const double *tau, double *Z)
{
    int i = m - 3;
    for (; i >= 1; i -= 2) {
        const double t1 = tau[i - 1], t2 = tau[i];
        const double *u1 = V + (size_t)(i - 1) * mp, *u2 = V + (size_t)i * mp;   /* rows i.. and i+1.. */
        const int l1 = m - i;
        double c = 0.0;
        for (int r = 1; r < l1; ++r) c += u1[r] * u2[r - 1];
        double *Zi = Z + (size_t)i * LN;
        v4d A[4], Bv[4];
        for (int j = 0; j < nv; ++j) {
            A[j] = splat(u1[0]) * ld4(Zi + 4 * j);
            Bv[j] = splat(0.0);
        }
        for (int r = 1; r < l1; ++r) {
            const v4d a1 = splat(u1[r]), a2 = splat(u2[r - 1]);
            const double *z = Zi + (size_t)r * LN;
            for (int j = 0; j < nv; ++j) {
                const v4d zj = ld4(z + 4 * j);
                A[j] += a1 * zj;
                Bv[j] += a2 * zj;
            }
        }
        const v4d T1 = splat(t1), T2 = splat(t2), T12c = splat(t1 * t2 * c);
        for (int j = 0; j < nv; ++j) {
            const v4d b2 = Bv[j];
            A[j] = T1 * A[j] - T12c * b2;         /* coefficient of u1 */
            Bv[j] = T2 * b2;                      /* coefficient of u2 */
        }
        {
            const v4d a1 = splat(u1[0]);
            for (int j = 0; j < nv; ++j) st4(Zi + 4 * j, ld4(Zi + 4 * j) - A[j] * a1);
        }
        for (int r = 1; r < l1; ++r) {
            const v4d a1 = splat(u1[r]), a2 = splat(u2[r - 1]);
            double *z = Zi + (size_t)r * LN;
            for (int j = 0; j < nv; ++j) st4(z + 4 * j, ld4(z + 4 * j) - (A[j] * a1 + Bv[j] * a2));
        }
    }
    if (i == 0) {                                 /* H_0 alone */
        const double t = tau[0];
        const int l = m - 1;
        const double *v = V;
        double *Zi = Z + LN;
        v4d W[4];
        for (int j = 0; j < nv; ++j) W[j] = splat(0.0);
        for (int r = 0; r < l; ++r) {
            const v4d vr = splat(v[r]);
            for (int j = 0; j < nv; ++j) W[j] += vr * ld4(Zi + (size_t)r * LN + 4 * j);
        }
        const v4d tv = splat(t);
        for (int j = 0; j < nv; ++j) W[j] *= tv;
        for (int r = 0; r < l; ++r) {
            const v4d vr = splat(v[r]);
            double *z = Zi + (size_t)r * LN;
            for (int j = 0; j < nv; ++j) st4(z + 4 * j, ld4(z + 4 * j) - W[j] * vr);
        }
    }
}

/* X = U S Z (all m x LN but U, m x m row-major): rows of X four at a time
 * (two for 16 lanes). */
static ALWAYS_INLINE void u_times_v(const int nv, int m, const double *U, const double *sc, double *Z, double *X)
{
    for (int c = 0; c < m; ++c) {
        const v4d s = splat(sc[c]);
        for (int j = 0; j < nv; ++j) st4(Z + (size_t)c * LN + 4 * j, ld4(Z + (size_t)c * LN + 4 * j) * s);
    }
    enum { RB = 4 };
    const int rb = nv <= 2 ? RB : 2;
    int i = 0;
    for (; i + rb <= m; i += rb) {
        v4d a[RB][4];
        for (int k = 0; k < rb; ++k)
            for (int j = 0; j < nv; ++j) a[k][j] = splat(0.0);
        for (int c = 0; c < m; ++c) {
            const double *z = Z + (size_t)c * LN;
            v4d zj[4];
            for (int j = 0; j < nv; ++j) zj[j] = ld4(z + 4 * j);
            for (int k = 0; k < rb; ++k) {
                const v4d p = splat(U[(size_t)(i + k) * m + c]);
                for (int j = 0; j < nv; ++j) a[k][j] += p * zj[j];
            }
        }
        for (int k = 0; k < rb; ++k)
            for (int j = 0; j < nv; ++j) st4(X + (size_t)(i + k) * LN + 4 * j, a[k][j]);
    }
    for (; i < m; ++i) {
        v4d a[4];
        const double *u0 = U + (size_t)i * m;
        for (int j = 0; j < nv; ++j) a[j] = splat(0.0);
        for (int c = 0; c < m; ++c) {
            const v4d p = splat(u0[c]);
            for (int j = 0; j < nv; ++j) a[j] += p * ld4(Z + (size_t)c * LN + 4 * j);
        }
        for (int j = 0; j < nv; ++j) st4(X + (size_t)i * LN + 4 * j, a[j]);
    }
}

#define GROUP_DISPATCH(ng, F, ...)                \
    do {                                          \
        if ((ng) <= 1) F(1, __VA_ARGS__);         \
        else if ((ng) == 2) F(2, __VA_ARGS__);    \
        else if ((ng) == 3) F(3, __VA_ARGS__);    \
        else F(4, __VA_ARGS__);                   \
    } while (0)

static void sturm_newton(int ng, const tgroup *tg, const double *x, double *cnt, double *S)
{
    GROUP_DISPATCH(ng, sturm_newton_g, tg, x, cnt, S);
}

static void twisted_factor(int ng, const tgroup *tg, const double *xa, const double *xb, double *ca, double *cb)
{
    GROUP_DISPATCH(ng, twisted_factor_g, tg, xa, xb, ca, cb);
}

static void twisted_vectors(int ng, const tgroup *tg, const double *x, double *Z, double *res)
{
    GROUP_DISPATCH(ng, twisted_vectors_g, tg, x, Z, res);
}

static void apply_q(int nv, int m, int mp, const double *V, const double *tau, double *Z)
{
    GROUP_DISPATCH(nv, apply_q_v, m, mp, V, tau, Z);
}

static void u_times(int nv, int m, const double *U, const double *sc, double *Z, double *X)
{
    GROUP_DISPATCH(nv, u_times_v, m, U, sc, Z, X);
}

static inline int groups_for(int k)
{
    return (k + 3) / 4;
}

/* Sort v[0..k-1] descending (insertion; k is small). */
static void sort_desc(int k, double *v)
{
    for (int i = 1; i < k; ++i) {
        const double t = v[i];
        int j = i;
        while (j > 0 && v[j - 1] < t) {
            v[j] = v[j - 1];
            --j;
        }
        v[j] = t;
    }
}

/* Certification tolerance of an eigenvalue x of T (||T|| <= tnorm). */
static inline double cert_delta(double x, double tnorm)
{
    return 8.0 * EPS * fabs(x) + 4.0 * EPS * tnorm;
}

/* All eigenvalues of T (d, e) by implicit QL without vectors, descending into
 * vals, their uncertainty into unc; wd, we (m each) workspace.  0 when QL did
 * not converge.  T is graded with its large entries last (the order of the
 * block's coordinates): QL meets it reversed, large end first. */
static int tridiag_values_ql(int m, const double *d, const double *e, double tnorm, double *vals, double *unc,
                             double *wd, double *we)
{
    for (int i = 0; i < m; ++i) wd[i] = d[m - 1 - i];
    we[0] = 0.0;
    for (int i = 0; i + 1 < m; ++i) we[i + 1] = e[m - 2 - i];
    ql_state q = {0};
    ql_start(&q, m, wd, we, NULL);
    ql_multi(1, m, &q);
    if (q.phase == QL_FAILED) return 0;
    for (int i = 0; i < m; ++i) vals[i] = wd[i];
    sort_desc(m, vals);
    for (int i = 0; i < m; ++i) unc[i] = cert_delta(vals[i], tnorm) + 4.0 * m * EPS * tnorm;
    return 1;
}

/* One block's Newton problem: the K (<= LN) largest eigenvalues of its T. */
typedef struct {
    tgroup t;
    double tnorm;
    int K;
    const double *guess;
    double *out, *unc;      /* the values descending, their certified uncertainty */
    int ok;                 /* result: solved and certified */
} newton_job;

/* The jobs' values by safeguarded Newton on the Sturm sequence from the
 * guesses, all lanes of all jobs (at most 4 groups of 4) in the same passes,
 * each result certified by two Sturm counts (jobs[k].ok): those of
 * twisted_factor_g at x -/+ delta, whose factorizations (in the jobs' arrays)
 * then give the vectors.  A lane stops when
 * its Newton step is below 1e-10 of its value, or when the error after the
 * step, ~ step^2 sum_i 1 / |x - lam_i| (the job's other lanes, and m - K
 * eigenvalues below its last lane), is below eps x / 4.  The last lane of a
 * job with K < m (a guard: it bounds the values not computed and is never
 * reported) stops at a step below 1e-7 of its value, certified to within
 * that step. */
static void newton_multi(int nj, newton_job *jobs, int *passes)
{
    double x[LN], lo[LN], hi[LN], cnt[LN], S[LN], xf[LN], xa[LN], xb[LN], dl[LN];
    int act[LN], a[LN], jl[LN], li[LN];
    tgroup tg[4];
    int ng = 0;
    for (int k = 0; k < nj; ++k) {
        newton_job *J = jobs + k;
        const int g = groups_for(J->K);
        /* an upper bound above the spectrum with room: Newton from below the largest
         * eigenvalue overshoots it (then converges from above), and a bound at the
         * Gershgorin value itself (reached by diagonal T) would turn that into bisection */
        const double gub = 2.0 * J->tnorm + J->t.pivmin;
        J->ok = 1;
        for (int q = 0; q < g; ++q, ++ng) {
            tg[ng] = J->t;
            tg[ng].Lp += 4 * q;                        /* this group's lanes of the job's arrays */
            tg[ng].Um += 4 * q;
            tg[ng].Dp += 4 * q;
            tg[ng].Dm += 4 * q;
            tg[ng].rt += 4 * q;
            for (int r = 0; r < 4; ++r) {
                const int l = 4 * ng + r, i = 4 * q + r;
                jl[l] = k;
                li[l] = i;
                act[l] = i < J->K;
                a[l] = J->t.m - 1 - i;                 /* ascending index of the i-th largest */
                lo[l] = 0.0;                           /* T is positive definite: N(0) = 0 */
                hi[l] = gub;                           /* N(gub) = m */
                x[l] = act[l] ? J->guess[i] : -1.0 - J->tnorm;   /* idle: far below the spectrum */
                if (act[l] && !(x[l] > 0.0 && x[l] < gub)) x[l] = 0.5 * gub;
                xf[l] = x[l];
                dl[l] = 0.0;
            }
        }
    }
    const int nl = 4 * ng;
    int any = 1;
    for (int it = 0; it < NEWTON_MAX && any; ++it) {
        sturm_newton(ng, tg, x, cnt, S);
        ++*passes;
        any = 0;
        for (int l = 0; l < nl; ++l) {
            if (!act[l]) continue;
            const newton_job *J = jobs + jl[l];
            const int K = J->K, m = J->t.m, first = l - li[l], last = first + K - 1;
            if (cnt[l] >= a[l] + 1) {
                if (x[l] < hi[l]) hi[l] = x[l];
            } else if (x[l] > lo[l]) {
                lo[l] = x[l];
            }
            const double step = 1.0 / S[l], xn = x[l] - step, as = fabs(step);
            const int inside = xn > lo[l] && xn < hi[l], guard_lane = l == last && K < m;
            int conv = as <= 1e-10 * x[l];
            if (!conv && inside) {
                if (guard_lane) {
                    conv = as <= 1e-7 * x[l];
                } else {
                    double R = 0.0;
                    for (int k = first; k <= last; ++k)
                        if (k != l) R += 1.0 / fabs(x[l] - x[k]);
                    if (K < m) R += (m - K) / fabs(x[l] - x[last]);
                    conv = step * step * R <= 0.25 * EPS * x[l];
                }
            }
            if (conv) {
                xf[l] = xn >= lo[l] && xn <= hi[l] ? xn : x[l];
                dl[l] = cert_delta(xf[l], J->tnorm) + (guard_lane ? as : 0.0);
                x[l] = xf[l];
                act[l] = 0;
            } else if (inside) {
                x[l] = xn;
            } else {                                   /* Newton left the bracket: bisect */
                x[l] = 0.5 * (lo[l] + hi[l]);
                if (hi[l] - lo[l] <= 1e-10 * x[l]) {
                    xf[l] = x[l];
                    dl[l] = cert_delta(xf[l], J->tnorm) + (hi[l] - lo[l]);
                    act[l] = 0;
                }
            }
            any |= act[l];
        }
    }
    for (int l = 0; l < nl; ++l) {
        const int used = li[l] < jobs[jl[l]].K;
        if (used && act[l]) jobs[jl[l]].ok = 0;       /* not converged */
        xa[l] = used ? xf[l] - dl[l] : -1.0 - jobs[jl[l]].tnorm;
        xb[l] = used ? xf[l] + dl[l] : -1.0 - jobs[jl[l]].tnorm;
    }
    twisted_factor(ng, tg, xa, xb, cnt, S);            /* the counts, and the vectors' factorizations */
    for (int l = 0; l < nl; ++l) {
        newton_job *J = jobs + jl[l];
        const int i = li[l];
        if (i >= J->K) continue;
        if (!(cnt[l] <= a[l] && S[l] >= a[l] + 1)) J->ok = 0;
        if (i > 0 && xf[l] > xf[l - 1]) J->ok = 0;     /* descending (ties of a degenerate pair) */
        J->out[i] = xf[l];
        J->unc[i] = dl[l];
    }
}

/* B = S C S (full, row stride ld >= m, zero beyond column m) for the block scaling S. */
static void form_b(int m, int ld, const double *C, const double *sc, double *B)
{
    for (int i = 0; i < m; ++i) {
        const double si = sc[i];
        const double *ci = C + (size_t)i * m;
        double *bi = B + (size_t)i * ld;
        for (int j = 0; j < m; ++j) bi[j] = si * ci[j] * sc[j];
        for (int j = m; j < ld; ++j) bi[j] = 0.0;
    }
}

static inline int padded(int m)
{
    return (m + 6) & ~3;             /* a row stride >= m + 3, a multiple of 4 */
}

static double tridiag_norm(int m, const double *d, const double *e)
{
    double tnorm = 0.0;
    for (int i = 0; i < m; ++i) {
        double t = fabs(d[i]);
        if (i > 0) t += fabs(e[i - 1]);
        if (i + 1 < m) t += fabs(e[i]);
        if (t > tnorm) tnorm = t;
    }
    return tnorm;
}

typedef struct {
    double *mu, *lam;    /* values, descending, and their reciprocals */
    int K, ksel, valid;  /* values stored, of them selected */
    double g2;
} sweep_state;

#define NSTATE 5                    /* spins remembered per block: extrapolation of degree <= 4 */

/* Guesses gs[0..K-1] for the values of a block at gamma^2 = t from its last
 * NSTATE spins (s[0] the latest): lam = 1/mu (nearly linear in gamma^2)
 * extrapolated in gamma^2 by the polynomial through the valid spins that have
 * the value (Lagrange; the weights depend only on how many); none across a
 * jump (t farther from the last spin than 4 of its steps). */
static void guess_values(const sweep_state *s, int K, double t, double *gs)
{
    int np = 1;                                 /* spins usable: valid, distinct gamma */
    while (np < NSTATE && s[np].valid) {
        int distinct = 1;
        for (int k = 0; k < np; ++k) distinct &= s[np].g2 != s[k].g2;
        if (!distinct) break;
        ++np;
    }
    if (np > 1 && !(fabs(t - s[0].g2) <= 4.0 * fabs(s[0].g2 - s[1].g2))) np = 1;
    double w[NSTATE + 1][NSTATE];               /* w[p][k]: weight of spin k through p spins */
    int have[NSTATE + 1] = {0};
    for (int j = 0; j < K; ++j) {
        int p = 1;
        while (p < np && j < s[p].K) ++p;
        if (p == 1) {
            gs[j] = s[0].mu[j];
            continue;
        }
        if (!have[p]) {                         /* (usually one p for all the values) */
            for (int k = 0; k < p; ++k) {
                double num = 1.0, den = 1.0;
                for (int q = 0; q < p; ++q)
                    if (q != k) {
                        num *= t - s[q].g2;
                        den *= s[k].g2 - s[q].g2;
                    }
                w[p][k] = num / den;
            }
            have[p] = 1;
        }
        double lam = 0.0;
        for (int k = 0; k < p; ++k) lam += w[p][k] * s[k].lam[j];
        gs[j] = lam > 0.0 && isfinite(lam) ? 1.0 / lam : s[0].mu[j];
    }
}

/* Normalize the lanes 0..sj-1 of X (block b's values j0.., m x LN), fix
 * their signs (largest coordinate positive) if asked, and write them into
 * their output columns of Yg (J x n). */
static void scatter_lanes(int sj, int m, const double *X, int fix_signs, const int *rowsb, const int *selb,
                          const int *selj, int b, int j0, int n, double *Yg)
{
    v4d nrm[4], big[4], sgn[4];
    const int nv = (sj + 3) / 4;
    const v4d zero = splat(0.0);
    for (int j = 0; j < nv; ++j) nrm[j] = big[j] = sgn[j] = zero;
    for (int i = 0; i < m; ++i)                      /* |x|^2 and the sign of the largest |x_i| */
        for (int j = 0; j < nv; ++j) {
            const v4d x = ld4(X + (size_t)i * LN + 4 * j), ax = vabs(x);
            const v4l more = ax > big[j];
            nrm[j] += x * x;
            big[j] = vsel(more, ax, big[j]);
            sgn[j] = vsel(more, x, sgn[j]);
        }
    double f[LN];
    int col[LN];
    for (int l = 0; l < sj; ++l) {
        const double s = 1.0 / sqrt(nrm[l / 4][l % 4]);
        f[l] = fix_signs && sgn[l / 4][l % 4] < 0.0 ? -s : s;
        int t = 0;                                   /* the output column of (b, j0 + l) */
        while (!(selb[t] == b && selj[t] == j0 + l)) ++t;
        col[l] = t;
    }
    for (int i = 0; i < m; ++i) {
        double *yr = Yg + (size_t)rowsb[i] * n;
        const double *xi = X + (size_t)i * LN;
        for (int l = 0; l < sj; ++l) yr[col[l]] = f[l] * xi[l];
    }
}

int eigen_pencil_sweep(int G, const double *g2, int nb, const int *msz, const double *C, const double *dg,
                       const double *U, const int *rows, const int *bpar, int J, int n, int seg, int fix_signs,
                       int mode, double *lam, double *Y, int *par, int *flags, int *stats)
{
    int status = 0, mmax = 1, msum = 0, vsum = 0;
    for (int b = 0; b < nb; ++b) {
        if (msz[b] > mmax) mmax = msz[b];
        msum += msz[b];
        vsum += msz[b] * padded(msz[b]);
    }
    if (seg < 1) seg = 1;
    const int n1 = n > 0 ? n : 1, nb1 = nb > 0 ? nb : 1;
    int st_local[8] = {0};
    int *st = stats ? stats : st_local;
    const size_t mm = (size_t)mmax * padded(mmax), mL = (size_t)mmax * LN, mw = (size_t)padded(mmax) + 4;
    /* per block: T (d, e, e2), reflectors (V, tau), scaling, guesses, values
     * and their uncertainty, NSTATE states, the twisted factorizations and
     * twists; work: two B, the vectors (Z, X), Householder workspace */
    double *blk = malloc(sizeof(double) * ((size_t)vsum + (8 + 2 * NSTATE + 4 * LN) * (size_t)msum
                                           + (size_t)LN * nb1 + 1));
    double *work = malloc(sizeof(double) * (2 * mm + 2 * mL + 2 * mw + 2 * (size_t)mmax + LN + 1));
    int *sel = malloc(sizeof(int) * (2 * (size_t)n1 + 6 * (size_t)nb1 + (size_t)mmax + 1));
    sweep_state *sts = malloc(sizeof(sweep_state) * NSTATE * (size_t)nb1);
    newton_job *jobs = malloc(sizeof(newton_job) * (size_t)nb1);
    tgroup *tgs = malloc(sizeof(tgroup) * (size_t)nb1);
    if (!blk || !work || !sel || !sts || !jobs || !tgs) {
        status = -1;
        goto done;
    }
    double *V0 = blk, *d0 = V0 + vsum, *e0 = d0 + msum, *e20 = e0 + msum, *tau0 = e20 + msum,
           *sc0 = tau0 + msum, *val0 = sc0 + msum, *unc0 = val0 + msum, *gs0 = unc0 + msum, *mus = gs0 + msum,
           *LpA = mus + 2 * NSTATE * (size_t)msum, *UmA = LpA + (size_t)msum * LN, *DpA = UmA + (size_t)msum * LN,
           *DmA = DpA + (size_t)msum * LN, *rtA = DmA + (size_t)msum * LN;
    double *B = work, *B2 = B + mm, *Z = B2 + mm, *X = Z + mL, *wv = X + mL, *wv2 = wv + mw, *wd = wv2 + mw,
           *we = wd + mmax, *res = we + mmax;
    int *selb = sel, *selj = sel + n1, *K = selj + n1, *cntb = K + nb1, *offv = cntb + nb1, *offm = offv + nb1,
        *offm2 = offm + nb1, *newt = offm2 + nb1, *order = newt + nb1;
    for (int b = 0, ov = 0, om = 0, om2 = 0; b < nb; ++b) {
        offv[b] = ov;
        offm[b] = om;
        offm2[b] = om2;
        ov += msz[b] * padded(msz[b]);
        om += msz[b];
        om2 += msz[b] * msz[b];
    }
    for (int b = 0; b < nb; ++b)
        for (int k = 0; k < NSTATE; ++k) {
            sts[NSTATE * b + k].mu = mus + 2 * NSTATE * (size_t)offm[b] + (size_t)(2 * k) * msz[b];
            sts[NSTATE * b + k].lam = sts[NSTATE * b + k].mu + msz[b];
            sts[NSTATE * b + k].valid = 0;
        }
    for (int gi = 0; gi < G; ++gi) {
        const double q2 = g2[gi];
        if (gi % seg == 0)
            for (int k = 0; k < NSTATE * nb; ++k) sts[k].valid = 0;
        flags[gi] = 0;
        double *lg = lam + (size_t)gi * n;
        int *pg = par + (size_t)gi * n;
        double *Yg = Y ? Y + (size_t)gi * J * n : NULL;
        int bad = !isfinite(q2);
        for (int b = 0; b < nb && !bad; ++b)
            for (int i = 0; i < msz[b]; ++i) {
                const double t = 1.0 + q2 * dg[offm[b] + i];
                if (!(t > 0.0) || !isfinite(t)) {
                    bad = 1;
                    break;
                }
                sc0[offm[b] + i] = 1.0 / sqrt(t);
            }
        /* B(gamma) and its tridiagonal form, per block (two at a time) */
        for (int b = 0; b + 1 < nb && !bad; b += 2) {
            const int m = msz[b], om = offm[b], m1 = msz[b + 1], om1 = offm[b + 1];
            form_b(m, padded(m), C + offm2[b], sc0 + om, B);
            form_b(m1, padded(m1), C + offm2[b + 1], sc0 + om1, B2);
            tridiag_pair(m, padded(m), B, d0 + om, e0 + om, V0 + offv[b], tau0 + om, wv,
                         m1, padded(m1), B2, d0 + om1, e0 + om1, V0 + offv[b + 1], tau0 + om1, wv2);
        }
        if (nb % 2 && !bad) {
            const int b = nb - 1, m = msz[b], om = offm[b];
            form_b(m, padded(m), C + offm2[b], sc0 + om, B);
            tridiag_full(m, padded(m), B, d0 + om, e0 + om, V0 + offv[b], tau0 + om, wv);
        }
        for (int b = 0; b < nb && !bad; ++b) {
            const int m = msz[b], om = offm[b];
            double *d = d0 + om, *e = e0 + om, *e2 = e20 + om;
            const double tnorm = tridiag_norm(m, d, e);
            if (!isfinite(tnorm)) {
                bad = 1;
                break;
            }
            for (int i = 0; i + 1 < m; ++i) e2[i] = e[i] * e[i];
            tgs[b].d = d;
            tgs[b].e = e;
            tgs[b].e2 = e2;
            tgs[b].m = m;
            tgs[b].pivmin = EPS * EPS * tnorm + 1e-300;
            tgs[b].Lp = LpA + (size_t)om * LN;
            tgs[b].Um = UmA + (size_t)om * LN;
            tgs[b].Dp = DpA + (size_t)om * LN;
            tgs[b].Dm = DmA + (size_t)om * LN;
            tgs[b].rt = rtA + (size_t)b * LN;
            jobs[b].t = tgs[b];
            jobs[b].tnorm = tnorm;
            const sweep_state *sb = sts + NSTATE * b;
            const int Kw = sb[0].valid ? (sb[0].ksel + KGUARD < m ? sb[0].ksel + KGUARD : m) : 0;
            newt[b] = !(mode & 1) && sb[0].valid && Kw <= LN && Kw <= sb[0].K;
            if (newt[b]) {
                guess_values(sb, Kw, q2, gs0 + om);
                jobs[b].K = Kw;
                jobs[b].guess = gs0 + om;
                jobs[b].out = val0 + om;
                jobs[b].unc = unc0 + om;
            }
        }
        /* the values: Newton for the blocks next to a solved spin, their lanes
         * interleaved (at most 4 groups of 4 per pass), QL for the others */
        for (int b0 = 0; b0 < nb && !bad;) {
            if (!newt[b0]) {
                ++b0;
                continue;
            }
            newton_job batch[4];
            int idx[4], nj = 0, ng = 0, b = b0;
            for (; b < nb && nj < 4; ++b) {
                if (!newt[b]) continue;
                const int g = groups_for(jobs[b].K);
                if (ng + g > 4) break;
                idx[nj] = b;
                batch[nj++] = jobs[b];
                ng += g;
            }
            newton_multi(nj, batch, &st[5]);
            for (int k = 0; k < nj; ++k) {
                newt[idx[k]] = batch[k].ok ? 2 : 0;
                if (batch[k].ok) {
                    K[idx[k]] = batch[k].K;
                    ++st[1];
                } else {
                    ++st[3];
                }
            }
            b0 = b;
        }
        for (int b = 0; b < nb && !bad; ++b) {
            if (newt[b] == 2) continue;
            const int om = offm[b];
            if (!tridiag_values_ql(msz[b], d0 + om, e0 + om, jobs[b].tnorm, val0 + om, unc0 + om, wd, we)) {
                bad = 2;
                break;
            }
            K[b] = msz[b];
            ++st[2];
        }
        /* the n largest mu over the blocks (ties: the lower block first); a
         * block whose computed values all got selected is solved fully */
        for (int pass = 0; !bad && pass <= nb; ++pass) {
            int need = -1;
            for (int b = 0; b < nb; ++b) cntb[b] = 0;
            for (int t = 0; t < n; ++t) {
                int best = -1;
                double bv = 0.0;
                for (int b = 0; b < nb; ++b)
                    if (cntb[b] < K[b] && (best < 0 || val0[offm[b] + cntb[b]] > bv)) {
                        best = b;
                        bv = val0[offm[b] + cntb[b]];
                    }
                if (best < 0) {
                    bad = 2;
                    break;
                }
                selb[t] = best;
                selj[t] = cntb[best]++;
            }
            for (int b = 0; b < nb && need < 0; ++b)
                if (cntb[b] == K[b] && K[b] < msz[b]) need = b;
            if (need < 0 || bad) break;
            ++st[6];
            newt[need] = 0;                          /* its factorizations (if any) are not for these values */
            const int om = offm[need];
            if (!tridiag_values_ql(msz[need], d0 + om, e0 + om, jobs[need].tnorm, val0 + om, unc0 + om, wd, we))
                bad = 2;
            K[need] = msz[need];
        }
        if (bad) {
            flags[gi] = bad;
            for (int k = 0; k < NSTATE * nb; ++k) sts[k].valid = 0;
            for (int t = 0; t < n; ++t) {
                lg[t] = NAN;
                pg[t] = 0;
            }
            if (Yg)
                for (size_t i = 0; i < (size_t)J * n; ++i) Yg[i] = 0.0;
            continue;
        }
        ++st[0];
        for (int t = 0; t < n; ++t) {
            lg[t] = 1.0 / val0[offm[selb[t]] + selj[t]];
            pg[t] = bpar[selb[t]];
        }
        for (int b = 0; b < nb; ++b) {               /* the states for the next spin */
            sweep_state *sb = sts + NSTATE * b, oldest = sb[NSTATE - 1];
            for (int k = NSTATE - 1; k > 0; --k) sb[k] = sb[k - 1];
            sb[0] = oldest;
            sb[0].K = K[b];
            sb[0].ksel = cntb[b];
            sb[0].g2 = q2;
            sb[0].valid = 1;
            for (int j = 0; j < K[b]; ++j) {
                sb[0].mu[j] = val0[offm[b] + j];
                sb[0].lam[j] = 1.0 / val0[offm[b] + j];
            }
        }
        if (!Yg) continue;
        for (size_t i = 0; i < (size_t)J * n; ++i) Yg[i] = 0.0;
        /* the vectors: twisted factorizations (those of Newton's certificates, or
         * at the QL values), accepted by their Davis-Kahan bounds */
        for (int b = 0; b < nb; ++b) {
            const int m = msz[b], s = cntb[b], om = offm[b];
            if (s == 0) continue;
            const double *val = val0 + om, *unc = unc0 + om, *sc = sc0 + om;
            int ok = !(mode & 2) && s <= LN;
            if (ok) {
                const int g = groups_for(s);
                tgroup tg[4];
                double x[LN], ca[LN], cb[LN];
                for (int q = 0; q < g; ++q) {
                    tg[q] = tgs[b];
                    tg[q].Lp += 4 * q;
                    tg[q].Um += 4 * q;
                    tg[q].Dp += 4 * q;
                    tg[q].Dm += 4 * q;
                    tg[q].rt += 4 * q;
                }
                for (int l = 0; l < 4 * g; ++l) x[l] = l < K[b] ? val[l] : -1.0 - jobs[b].tnorm;
                if (newt[b] != 2) twisted_factor(g, tg, x, x, ca, cb);
                twisted_vectors(g, tg, x, Z, res);
                for (int l = 0; l < s && ok; ++l) {  /* Davis-Kahan */
                    double gap = INFINITY;
                    if (l > 0) gap = val[l - 1] - val[l] - unc[l - 1] - unc[l];
                    if (l + 1 < m) {
                        const double gl = val[l] - val[l + 1] - unc[l] - unc[l + 1];
                        if (gl < gap) gap = gl;
                    }
                    ok = gap > 0.0 && res[l] <= THETA_MAX * gap;
                }
                if (ok) {
                    apply_q(g, m, padded(m), V0 + offv[b], tau0 + om, Z);
                    u_times(g, m, U + offm2[b], sc, Z, X);
                    scatter_lanes(s, m, X, fix_signs, rows + om, selb, selj, b, 0, n, Yg);
                    continue;
                }
            }
            ++st[4];                                 /* the full eigensolver on B */
            form_b(m, m, C + offm2[b], sc, B);
            if (eigen_symmetric(m, B, wv) != 0) {
                status = -1;
                goto done;
            }
            for (int i = 0; i < m; ++i) {            /* indices by descending value */
                int t = i;
                while (t > 0 && wv[order[t - 1]] < wv[i]) {
                    order[t] = order[t - 1];
                    --t;
                }
                order[t] = i;
            }
            for (int j0 = 0; j0 < s; j0 += LN) {     /* LN vectors at a time */
                const int sj = s - j0 < LN ? s - j0 : LN, g = groups_for(sj);
                for (int i = 0; i < m; ++i)
                    for (int l = 0; l < 4 * g; ++l)
                        Z[(size_t)i * LN + l] = l < sj ? B[(size_t)order[j0 + l] * m + i] : 0.0;
                u_times(g, m, U + offm2[b], sc, Z, X);
                scatter_lanes(sj, m, X, fix_signs, rows + om, selb, selj, b, j0, n, Yg);
            }
        }
    }
done:
    free(blk); free(work); free(sel); free(sts); free(jobs); free(tgs);
    return status;
}
