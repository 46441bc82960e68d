/* ensemble.c - see ensemble.h.
 *
 * Each lane runs ode.c's ode_integrate (DOP853, with work.c's quadratures) as
 * a state machine that stops at every evaluation of the right-hand side: the
 * lane states what it wants evaluated (an input vector, a time, where the
 * derivative goes) and waits.  One iteration evaluates the pending request of
 * every lane, W lanes per kernel call, then moves each lane on to its next
 * request.  The lanes need not be at the same stage: a lane that rejects its
 * step starts the next attempt while its neighbours evaluate their f(t_new,
 * y_new) or the three extra stages of the dense output, so every lane of a
 * kernel call does an evaluation its one-point run makes (only the idle lanes
 * of the queue's tail do not).  Between evaluations a lane executes the
 * one-point code on its own contiguous vectors: ode.c's dense_eval, err_scale
 * and all_finite themselves; the stage sums (rk_combine), the error estimate
 * (error_dop853) and dense_prepare's coefficients with the same products
 * summed in the same order, four components at a time; the starting step and
 * the step size controller statement for statement.
 */
#define _POSIX_C_SOURCE 200112L
#include <time.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ensemble.h"

/* ode.c's DOP853 tables, constants and step helpers, the same code: included with its two
 * public functions renamed (the module links ode.c's own copy). */
#define ode_integrate ensemble_unused_ode_integrate
#define ode_status_text ensemble_unused_ode_status_text
#include "ode.c"
#undef ode_integrate
#undef ode_status_text

/* K lanes (ENSEMBLE_BATCH) in blocks of W (ENSEMBLE_LANES, the kernel's SIMD width, which
 * divides K): the kernel and the Cholesky solve run once per block on packed [..][W] copies. */
#ifndef ENSEMBLE_LANES
#define ENSEMBLE_LANES 4
#endif
#ifndef ENSEMBLE_BATCH
#define ENSEMBLE_BATCH ENSEMBLE_LANES
#endif
#define K ENSEMBLE_BATCH
#define W ENSEMBLE_LANES
#if K % W != 0
#error "ENSEMBLE_BATCH must be a multiple of ENSEMBLE_LANES"
#endif
#define NB (K / W)                                 /* blocks */

/* W doubles, one per lane of a block (as contract_lanes.h's lane_t).  Their operations are
 * element-wise and IEEE (square root and division correctly rounded), so each lane's
 * result is the scalar one.  pivot_root(a, ok): sqrt(a) where a is positive and finite
 * (ok[l] = 1), else sqrt(1) (ok[l] = 0), as linalg.c's cholesky_factor tests a pivot. */
#if W == 1
typedef double vd;
static inline vd pivot_root(vd a, int *ok)
{
    ok[0] = a > 0.0 && a <= DBL_MAX;
    return sqrt(ok[0] ? a : 1.0);
}
#else
typedef double vd __attribute__((vector_size(8 * W), aligned(8)));
typedef long long vdm __attribute__((vector_size(8 * W), aligned(8)));
static inline vd pivot_root(vd a, int *ok)
{
    const vdm m = (a > 0.0) & (a <= DBL_MAX);
    const vd one = (vd){0} + 1.0;
    vd x = (vd)(((vdm)a & m) | ((vdm)one & ~m));
    for (int l = 0; l < W; ++l) ok[l] = m[l] != 0;
    for (int l = 0; l < W; ++l) x[l] = sqrt(x[l]);      /* one vsqrtpd with -O3 -fno-math-errno */
    return x;
}
#endif

enum { FAIL_NONE, FAIL_ERROR, FAIL_RHS, FAIL_NONFINITE };

/* What a lane waits for.  STEP: stage `stage` of the step (1..11 the stages, 12 f(t_new,
 * y_new), 13..15 the dense output's extra stages). */
enum { LANE_IDLE, LANE_F0, LANE_EULER, LANE_STEP };

typedef struct {
    int phase, stage, point;
    /* the pending evaluation: out = f(ts, in) */
    double ts;
    const double *in;
    double *out;
    /* ode_integrate's locals */
    double *y, *ynew, *ytmp;       /* n2 each */
    double *k[MAX_STAGES];         /* stages, n2 each */
    double *rc[MAX_DENSE];         /* rc[1..7]: the interpolant's coefficients */
    double t, h, h_want, t_new, facold, err;
    int reject, last, fail, rcode;
    long steps;
    /* initial_step's */
    double hinit, d1;
    int attempt;
    motion drive;
} lane;

typedef struct {
    int n, n2, ne;                 /* system state, with V and D, error components */
    lane ln[K];
    double *zero, *sink;           /* an idle lane's input (zeros) and output */
    double *M[NB], *pk[NB];        /* per block: the kernel's M [(J+1)^2][W], packed q, qd, Omega, tau, Q */
    double *work;                  /* the kernel's scratch */
    double *buf;                   /* the one allocation */
    int next;                      /* next point of the queue */
    long attempts;                 /* step attempts begun, all lanes */
} lanes_state;

int ensemble_lanes(void) { return K; }

/* M x = Q per lane for nb blocks of W lanes at once (A[q], b[q]: block q; M overwritten):
 * linalg.c's cholesky_solve with the lanes innermost; bad[q * W + l] = 0 or 1 + the first
 * failing pivot row of that lane (whose result is then void).  Every element takes its
 * products in linalg.c's order and roundings, so the bits are those of cholesky_solve; only
 * the order of independent work differs, to keep more of it in flight: the nb blocks side
 * by side, column k of L made four rows at a time, and the forward substitution by columns
 * (after z_j, b_i -= L_ij z_j for every i > j).  Inlined with nb a constant (1 or 2). */
static inline __attribute__((always_inline))
void cholesky_blocks(int n, int nb, double *const *A, double *const *b, int *bad)
{
#define A_(q, i, j) (*(vd *)(A[q] + ((size_t)(i) * n + (j)) * W))
#define B_(q, i) (*(vd *)(b[q] + (size_t)(i) * W))
    vd inv[nb][n];
    for (int l = 0; l < nb * W; ++l) bad[l] = 0;
    for (int k = 0; k < n; ++k) {
        vd ivk[nb];
        for (int q = 0; q < nb; ++q) {
            vd dk = A_(q, k, k);
            for (int j = 0; j < k; ++j) dk -= A_(q, k, j) * A_(q, k, j);
            int ok[W];
            const vd d = pivot_root(dk, ok);
            A_(q, k, k) = d;
            ivk[q] = inv[q][k] = 1.0 / d;
            for (int l = 0; l < W; ++l)
                if (!ok[l] && !bad[q * W + l]) bad[q * W + l] = k + 1;
        }
        int i = k + 1;
        for (; i + 4 <= n; i += 4) {
            vd s[nb][4];
            for (int q = 0; q < nb; ++q)
                for (int r = 0; r < 4; ++r) s[q][r] = A_(q, i + r, k);
            for (int j = 0; j < k; ++j)
                for (int q = 0; q < nb; ++q) {
                    const vd akj = A_(q, k, j);
                    for (int r = 0; r < 4; ++r) s[q][r] -= A_(q, i + r, j) * akj;
                }
            for (int q = 0; q < nb; ++q)
                for (int r = 0; r < 4; ++r) A_(q, i + r, k) = s[q][r] * ivk[q];
        }
        for (; i < n; ++i)
            for (int q = 0; q < nb; ++q) {
                vd s0 = A_(q, i, k);
                for (int j = 0; j < k; ++j) s0 -= A_(q, i, j) * A_(q, k, j);
                A_(q, i, k) = s0 * ivk[q];
            }
    }
    for (int j = 0; j < n; ++j)                       /* L z = b */
        for (int q = 0; q < nb; ++q) {
            const vd zj = B_(q, j) *= inv[q][j];
            for (int i = j + 1; i < n; ++i) B_(q, i) -= A_(q, i, j) * zj;
        }
    for (int i = n - 1; i >= 0; --i)                  /* L^T x = z */
        for (int q = 0; q < nb; ++q) {
            const vd xi = B_(q, i) *= inv[q][i];
            for (int j = 0; j < i; ++j) B_(q, j) -= A_(q, i, j) * xi;
        }
#undef A_
#undef B_
}

/* Every lane's pending request out = f(ts, in) (work_rhs: system_rhs, then V' = tau Omega
 * and D' = qd^T C qd), W lanes per kernel call; r[l] = EV_OK / EV_RHS / EV_NONFINITE and,
 * for EV_RHS, bad[l] = 1 + the failed pivot row.  The copied components of out (Omega, qd)
 * are those of the input, which the lane made sure is finite before asking (as ode.c
 * checks a stage's input), so the finiteness test of out runs over Q, V' and D'. */
static void evaluate(ensemble_ctx *e, lanes_state *s, int *r, int *bad)
{
    const int J = e->J, n = s->n;
    double *qb[NB], *qdb[NB], *Omb[NB], *taub[NB], *Qb[NB];
    for (int c = 0; c < NB; ++c) {                    /* one kernel call per block of W lanes */
        qb[c] = s->pk[c];
        qdb[c] = qb[c] + (size_t)J * W;
        Omb[c] = qdb[c] + (size_t)J * W;
        taub[c] = Omb[c] + W;
        Qb[c] = taub[c] + W;
        for (int w = 0; w < W; ++w) {
            const lane *L = &s->ln[c * W + w];
            const double *Y = L->in;
            double v, dv, iv;
            for (int i = 0; i < J; ++i) {
                qb[c][(size_t)i * W + w] = Y[1 + i];
                qdb[c][(size_t)i * W + w] = Y[J + 2 + i];
            }
            Omb[c][w] = Y[J + 1];
            motion_eval(&L->drive, L->ts, &v, &dv, &iv);
            taub[c][w] = v;
        }
        e->mass_forces(e->model, s->work, qb[c], qdb[c], Omb[c], taub[c], s->M[c], Qb[c]);
    }
    int c = 0;
    for (; c + 2 <= NB; c += 2) cholesky_blocks(J + 1, 2, s->M + c, Qb + c, bad + c * W);
    if (c < NB) cholesky_blocks(J + 1, 1, s->M + c, Qb + c, bad + c * W);
    for (c = 0; c < NB; ++c) {
        double fv[W], fd[W], acc[W];
        for (int w = 0; w < W; ++w) fv[w] = taub[c][w] * Omb[c][w];    /* V' = tau Omega */
        if (e->damping) {                                              /* D' = qd^T C qd */
            const double *qd = qdb[c];
            for (int w = 0; w < W; ++w) fd[w] = 0.0;
            for (int i = 0; i < J; ++i) {
                double ci[W];
                for (int w = 0; w < W; ++w) ci[w] = 0.0;
                for (int j = 0; j < J; ++j)
                    for (int w = 0; w < W; ++w) ci[w] += e->damping[(size_t)i * J + j] * qd[(size_t)j * W + w];
                for (int w = 0; w < W; ++w) fd[w] += qd[(size_t)i * W + w] * ci[w];
            }
        } else {
            for (int w = 0; w < W; ++w) fd[w] = 0.0;
        }
        for (int w = 0; w < W; ++w) acc[w] = 0.0 * fv[w] + 0.0 * fd[w];  /* NaN iff some term is not finite */
        for (int i = 0; i <= J; ++i)
            for (int w = 0; w < W; ++w) acc[w] += 0.0 * Qb[c][(size_t)i * W + w];
        for (int w = 0; w < W; ++w) {
            const int l = c * W + w;
            const lane *L = &s->ln[l];
            double *F = L->out;
            memcpy(F, L->in + J + 1, sizeof(double) * (size_t)(J + 1));  /* theta' = Omega, q' = qd */
            for (int i = 0; i <= J; ++i) F[J + 1 + i] = Qb[c][(size_t)i * W + w];
            F[n] = fv[w];
            F[n + 1] = fd[w];
            r[l] = bad[l] ? EV_RHS : acc[w] == acc[w] ? EV_OK : EV_NONFINITE;
        }
    }
    e->batches++;
}

/* out = y + h sum_{j<st} a[j] k[j], ode.c's rk_combine (per element the same products, summed
 * in the same order, so the same bits) with the components four at a time and the zero
 * coefficients dropped once; returns all_finite(n, out). */
static int combine(int n, const double *y, double h, const double *a, int st, double *const *k, double *out)
{
    typedef double v4 __attribute__((vector_size(32), aligned(8)));
    double ha[MAX_STAGES];
    const double *kj[MAX_STAGES];
    int m = 0;
    for (int j = 0; j < st; j++)
        if (a[j] != 0.0) {
            ha[m] = h * a[j];
            kj[m++] = k[j];
        }
    v4 nan4 = {0.0, 0.0, 0.0, 0.0};                   /* 0 * x is NaN exactly for x not finite */
    int i = 0;
    for (; i + 4 <= n; i += 4) {
        v4 acc = *(const v4 *)(y + i);
        for (int t = 0; t < m; t++) acc += ha[t] * *(const v4 *)(kj[t] + i);
        *(v4 *)(out + i) = acc;
        nan4 += 0.0 * acc;
    }
    double nan1 = nan4[0] + nan4[1] + nan4[2] + nan4[3];
    for (; i < n; i++) {
        double acc = y[i];
        for (int t = 0; t < m; t++) acc += ha[t] * kj[t][i];
        out[i] = acc;
        nan1 += 0.0 * acc;
    }
    return nan1 == nan1;
}

/* ode.c's error_dop853, the same sums: the stage combinations e5 and e3 of every
 * component four components at a time, then the scaled sums of squares in component order. */
static double error_estimate(int n, double h, const double *y, const double *ynew, double *const *k,
                             double rtol, double atol)
{
    typedef double v4 __attribute__((vector_size(32), aligned(8)));
    const double *b = dp8_a[12];
    double e5a[n], e3a[n];
    int i = 0;
    for (; i + 4 <= n; i += 4) {
        v4 e5 = {0.0, 0.0, 0.0, 0.0}, bk = {0.0, 0.0, 0.0, 0.0};
        for (int j = 0; j < 12; j++) {
            const v4 kj = *(const v4 *)(k[j] + i);
            e5 += dp8_e5[j] * kj;
            bk += b[j] * kj;
        }
        const v4 e3 = bk - dp8_bhh[0] * *(const v4 *)(k[0] + i) - dp8_bhh[1] * *(const v4 *)(k[8] + i)
                      - dp8_bhh[2] * *(const v4 *)(k[11] + i);
        *(v4 *)(e5a + i) = e5;
        *(v4 *)(e3a + i) = e3;
    }
    for (; i < n; i++) {
        double e5 = 0.0, bk = 0.0;
        for (int j = 0; j < 12; j++) {
            e5 += dp8_e5[j] * k[j][i];
            bk += b[j] * k[j][i];
        }
        e5a[i] = e5;
        e3a[i] = bk - dp8_bhh[0] * k[0][i] - dp8_bhh[1] * k[8][i] - dp8_bhh[2] * k[11][i];
    }
    double sum5 = 0.0, sum3 = 0.0;
    for (i = 0; i < n; i++) {
        const double sk = err_scale(atol, rtol, y[i], ynew[i]);
        const double e5 = e5a[i] / sk, e3 = e3a[i] / sk;
        sum5 += e5 * e5;
        sum3 += e3 * e3;
    }
    return error_dop853_norm(n, h, sum5, sum3);
}

static void request(lane *L, int phase, double ts, const double *in, double *out)
{
    L->phase = phase;
    L->ts = ts;
    L->in = in;
    L->out = out;
}

/* The point of lane l ends: its status and last state. */
static void finish(ensemble_ctx *e, lanes_state *s, int l, int status, int code)
{
    lane *L = &s->ln[l];
    const int p = L->point;
    e->status[p] = status;
    e->code[p] = code;
    e->t_reached[p] = L->t;
    e->h_last[p] = L->h;
    memcpy(e->y_last + (size_t)p * s->n2, L->y, sizeof(double) * (size_t)s->n2);
    L->phase = LANE_IDLE;
}

/* Put point p into lane l (ode_integrate's set-up): its state, its drive, the rows at t0.
 * 1: the run needs f(t0, y0); 0: the point is already done. */
static int load(ensemble_ctx *e, lanes_state *s, int l, int p)
{
    lane *L = &s->ln[l];
    const int n = s->n, n2 = s->n2;
    L->point = p;
    L->drive = e->drives[p];
    e->lane_of[p] = l;
    e->rows[p] = 0; e->nfev[p] = e->nstep[p] = e->naccept[p] = e->nreject[p] = 0;
    e->status[p] = ODE_OK; e->code[p] = 0; e->fail_pivot[p] = -1;
    memcpy(L->y, e->y0 + (size_t)p * n, sizeof(double) * (size_t)n);
    L->y[n] = 0.0;
    L->y[n + 1] = 0.0;
    L->t = e->t_out[0];
    L->h = 0.0;
    L->facold = 1e-4;
    L->reject = 0;
    L->fail = FAIL_NONE;
    L->rcode = 0;
    L->steps = 0;
    if (!all_finite(n2, L->y)) {
        finish(e, s, l, ODE_NONFINITE, 0);
        return 0;
    }
    double *out = e->y_out + (size_t)p * e->n_out * n2;
    long nrow = 0;
    while (nrow < e->n_out && e->t_out[nrow] <= L->t) {
        memcpy(out + (size_t)nrow * n2, L->y, sizeof(double) * (size_t)n2);
        nrow++;
    }
    e->rows[p] = nrow;
    if (nrow == e->n_out) {
        finish(e, s, l, ODE_OK, 0);
        return 0;
    }
    return 1;
}

/* Lane l takes the next point of the queue that needs integrating (and asks for its
 * f(t0, y0)), or rests at a harmless input when the queue is empty. */
static void take_next(ensemble_ctx *e, lanes_state *s, int l)
{
    lane *L = &s->ln[l];
    while (s->next < e->n_points)
        if (load(e, s, l, s->next++)) {
            request(L, LANE_F0, L->t, L->y, L->k[0]);
            return;
        }
    memset(&L->drive, 0, sizeof L->drive);
    request(L, LANE_IDLE, 0.0, s->zero, s->sink);
}

static void begin_step(ensemble_ctx *e, lanes_state *s, int l);

/* Stage L->stage of the step: its input (rk_stages), then the request. */
static void stage(ensemble_ctx *e, lanes_state *s, int l);

/* initial_step's Euler trial point y0 + h f0, up to 8 of them, h cut by 10 after each
 * failure; when none could be evaluated the run starts with the last h. */
static void euler_trial(ensemble_ctx *e, lanes_state *s, int l)
{
    lane *L = &s->ln[l];
    const int n2 = s->n2;
    while (L->attempt < 8) {
        for (int i = 0; i < n2; i++) L->ytmp[i] = L->y[i] + L->hinit * L->k[0][i];
        if (all_finite(n2, L->ytmp)) {
            request(L, LANE_EULER, L->t + L->hinit, L->ytmp, L->k[1]);
            return;
        }
        L->hinit *= 0.1;
        L->attempt++;
    }
    const double hmax = e->max_step > 0.0 ? e->max_step : INFINITY;
    L->h = fmin(L->hinit, hmax);
    begin_step(e, s, l);
}

/* The rejected step (ode_integrate: "Rejected"): r says why (EV_OK: the error). */
static void reject_step(ensemble_ctx *e, lanes_state *s, int l, int r)
{
    lane *L = &s->ln[l];
    const rk_method *m = &method_dop853;
    L->fail = (r == EV_RHS) ? FAIL_RHS : (r == EV_NONFINITE) ? FAIL_NONFINITE : FAIL_ERROR;
    const double fac11 = pow(L->err, m->expo1);
    L->h = L->h / fmin(1.0 / m->facmin, fac11 / m->safe);
    L->reject = 1;
    e->nreject[L->point]++;
    begin_step(e, s, l);
}

/* The top of ode_integrate's loop: the step's limits, then its first stage. */
static void begin_step(ensemble_ctx *e, lanes_state *s, int l)
{
    lane *L = &s->ln[l];
    const double t_end = e->t_out[e->n_out - 1];
    const double t_scale = fmax(fabs(e->t_out[0]), fabs(t_end));
    const double min_rel = fmax(e->min_step_rel, 4.0 * DBL_EPSILON);
    const long max_steps = e->max_steps > 0 ? e->max_steps : DEFAULT_MAX_STEPS;
    if (L->steps >= max_steps) {
        finish(e, s, l, ODE_MAX_STEPS, 0);
        take_next(e, s, l);
        return;
    }
    if (L->h < min_rel * fmax(fabs(L->t), t_scale)) {
        const int f = L->fail;
        finish(e, s, l, f == FAIL_RHS ? ODE_RHS_FAILED : f == FAIL_NONFINITE ? ODE_NONFINITE : ODE_STEP_COLLAPSE,
               f == FAIL_RHS ? L->rcode : 0);
        take_next(e, s, l);
        return;
    }
    L->h_want = L->h;
    L->last = 0;
    if (L->t + 1.01 * L->h >= t_end) {
        L->h = t_end - L->t;
        L->last = 1;
    }
    L->t_new = L->last ? t_end : L->t + L->h;
    L->steps++;
    e->nstep[L->point]++;
    s->attempts++;
    L->err = INFINITY;
    L->stage = 1;
    stage(e, s, l);
}

static void stage(ensemble_ctx *e, lanes_state *s, int l)
{
    lane *L = &s->ln[l];
    const rk_method *m = &method_dop853;
    const int st = L->stage;
    if (!combine(s->n2, L->y, L->h, m->a + (size_t)st * (size_t)m->lda, st, L->k, L->ytmp)) {
        reject_step(e, s, l, EV_NONFINITE);
        return;
    }
    request(L, LANE_STEP, (m->c[st] == 1.0) ? L->t_new : L->t + m->c[st] * L->h, L->ytmp, L->k[st]);
}

/* The accepted step: controller, output rows in (t, t_new], commit, check. */
static void accept_step(ensemble_ctx *e, lanes_state *s, int l, int dense)
{
    lane *L = &s->ln[l];
    const rk_method *m = &method_dop853;
    const int n2 = s->n2, J = e->J, p = L->point;
    const double hmax = e->max_step > 0.0 ? e->max_step : INFINITY;
    const double facc1 = 1.0 / m->facmin, facc2 = 1.0 / m->facmax;
    const double h = L->h;
    if (dense) {                                      /* dense_prepare's coefficients */
        const double *fnew = L->k[m->s];
        for (int i = 0; i < n2; i++) {
            const double ydiff = L->ynew[i] - L->y[i];
            const double bspl = h * L->k[0][i] - ydiff;
            L->rc[1][i] = ydiff;
            L->rc[2][i] = bspl;
            L->rc[3][i] = ydiff - h * fnew[i] - bspl;
        }
        for (int q = 0; q < 4; q++)                   /* 0 + sum_j (h d_qj) k_j, as ode.c sums it */
            combine(n2, s->zero, h, dp8_d[q], m->s_total, L->k, L->rc[4 + q]);
    }
    const double err = L->err;
    const double fac11 = pow(err, m->expo1);
    double fac = fac11 / pow(L->facold, m->beta) / m->safe;
    const int growth_capped = !(fac > facc2);
    fac = fmax(facc2, fmin(facc1, fac));
    double hnew = fmin(h / fac, hmax);
    if (L->reject) hnew = fmin(hnew, h);
    L->facold = fmax(err, 1e-4);
    L->reject = 0;
    L->fail = FAIL_NONE;
    e->naccept[p]++;
    double *out = e->y_out + (size_t)p * e->n_out * n2;
    while (e->rows[p] < e->n_out && e->t_out[e->rows[p]] <= L->t_new) {
        double *row = out + (size_t)e->rows[p] * n2;
        if (e->t_out[e->rows[p]] == L->t_new)
            memcpy(row, L->ynew, (size_t)n2 * sizeof *row);
        else
            dense_eval(n2, m->n_dense, (e->t_out[e->rows[p]] - L->t) / h, L->y, L->rc, row);
        e->rows[p]++;
    }
    /* commit: y <- y_new, k0 <- f(t_new, y_new) (FSAL), by swapping the vectors */
    double *tmp = L->y;
    L->y = L->ynew;
    L->ynew = tmp;
    tmp = L->k[0];
    L->k[0] = L->k[m->s];
    L->k[m->s] = tmp;
    L->t = L->t_new;
    if (L->last && h < L->h_want && growth_capped) hnew = fmax(hnew, fmin(L->h_want, hmax));
    L->h = hnew;
    if (e->max_tip > 0.0 && e->tip) {                 /* system_check */
        double w = 0.0;
        for (int j = 0; j < J; ++j) w += e->tip[j] * L->y[1 + j];
        if (fabs(w) > e->max_tip) {
            finish(e, s, l, ODE_CHECK_FAILED, SYSTEM_DEFLECTION);
            take_next(e, s, l);
            return;
        }
    }
    if (L->last) {
        finish(e, s, l, ODE_OK, 0);
        take_next(e, s, l);
        return;
    }
    begin_step(e, s, l);
}

/* Lane l's request was evaluated with outcome r: go on to its next request. */
static void on_result(ensemble_ctx *e, lanes_state *s, int l, int r)
{
    lane *L = &s->ln[l];
    const rk_method *m = &method_dop853;
    const int n2 = s->n2, ne = s->ne, p = L->point;
    const double rtol = e->rtol, atol = e->atol;
    const double hmax = e->max_step > 0.0 ? e->max_step : INFINITY;
    const double t_end = e->t_out[e->n_out - 1];
    switch (L->phase) {
    case LANE_F0: {                                   /* k0 = f(t0, y0): initial_step */
        if (r != EV_OK) {
            finish(e, s, l, r == EV_RHS ? ODE_RHS_FAILED : ODE_NONFINITE, r == EV_RHS ? L->rcode : 0);
            take_next(e, s, l);
            return;
        }
        L->hinit = fmin(starting_step_h0(ne, atol, rtol, L->y, L->k[0], &L->d1), fmin(hmax, t_end - L->t));
        L->attempt = 0;
        euler_trial(e, s, l);
        return;
    }
    case LANE_EULER: {
        if (r != EV_OK) {
            L->hinit *= 0.1;
            L->attempt++;
            euler_trial(e, s, l);
            return;
        }
        const double h1 = starting_step_h1(m, ne, atol, rtol, L->y, L->k[0], L->k[1], L->hinit, L->d1);
        L->h = fmin(fmin(h1, fmin(hmax, t_end - L->t)), hmax);
        begin_step(e, s, l);
        return;
    }
    case LANE_STEP:
        if (r != EV_OK) {
            reject_step(e, s, l, r);
            return;
        }
        if (L->stage < m->s - 1) {                    /* the next stage */
            L->stage++;
            stage(e, s, l);
        } else if (L->stage == m->s - 1) {            /* y_new, the error, then f(t_new, y_new) */
            if (!combine(n2, L->y, L->h, m->a + (size_t)m->s * (size_t)m->lda, m->s, L->k, L->ynew)) {
                reject_step(e, s, l, EV_NONFINITE);
                return;
            }
            double err = error_estimate(ne, L->h, L->y, L->ynew, L->k, rtol, atol);
            if (!(err <= DBL_MAX)) err = INFINITY;
            L->err = err;
            if (!(err <= 1.0)) {
                reject_step(e, s, l, EV_OK);
                return;
            }
            L->stage = m->s;
            request(L, LANE_STEP, L->t_new, L->ynew, L->k[m->s]);
        } else if (L->stage == m->s) {                /* the dense output if an output time is inside */
            if (e->rows[p] < e->n_out && e->t_out[e->rows[p]] < L->t_new) {
                L->stage = m->s + 1;
                stage(e, s, l);
            } else {
                accept_step(e, s, l, 0);
            }
        } else if (L->stage < m->s_total - 1) {
            L->stage++;
            stage(e, s, l);
        } else {
            accept_step(e, s, l, 1);
        }
        return;
    default:
        return;
    }
}

int ensemble_start(ensemble_ctx *e)
{
    if (!e || e->J <= 0 || !e->mass_forces || e->n_out < 1 || !e->t_out || e->n_points < 0
        || (e->n_points > 0 && (!e->y0 || !e->drives || !e->y_out)) || !(e->rtol >= 0.0)
        || !(e->atol >= 0.0) || e->rtol + e->atol <= 0.0)
        return ODE_BAD_INPUT;
    for (long k = 1; k < e->n_out; ++k)
        if (!(e->t_out[k] >= e->t_out[k - 1])) return ODE_BAD_INPUT;
    lanes_state *s = calloc(1, sizeof *s);
    if (!s) return ODE_NO_MEMORY;
    const int J = e->J;
    s->n = 2 * (J + 1);
    s->n2 = s->n + 2;
    s->ne = s->n;
    const size_t n2 = (size_t)s->n2;
#define LINES(x) (((x) + 7) / 8 * 8)                  /* doubles, rounded up to whole cache lines */
    const size_t per_lane = LINES(n2) * (3 + MAX_STAGES + MAX_DENSE - 1);
    const size_t total = LINES(e->work_per_lane * W) + NB * (LINES((size_t)(J + 1) * (J + 1) * W)
                         + LINES((size_t)(3 * J + 4) * W)) + 2 * LINES(n2) + per_lane * K;
    double *buf = NULL;
    if (posix_memalign((void **)&buf, 64, total * sizeof(double)) != 0) { free(s); return ODE_NO_MEMORY; }
    memset(buf, 0, total * sizeof(double));
    s->buf = buf;
    double *p = buf;
    s->work = p; p += LINES(e->work_per_lane * W);
    for (int c = 0; c < NB; ++c) {
        s->M[c] = p; p += LINES((size_t)(J + 1) * (J + 1) * W);
        s->pk[c] = p; p += LINES((size_t)(3 * J + 4) * W);
    }
    s->zero = p; p += LINES(n2);
    s->sink = p; p += LINES(n2);
    for (int l = 0; l < K; ++l) {
        lane *L = &s->ln[l];
        L->y = p; p += LINES(n2);
        L->ynew = p; p += LINES(n2);
        L->ytmp = p; p += LINES(n2);
        for (int j = 0; j < MAX_STAGES; ++j) { L->k[j] = p; p += LINES(n2); }
        L->rc[0] = NULL;
        for (int j = 1; j < MAX_DENSE; ++j) { L->rc[j] = p; p += LINES(n2); }
        L->point = -1;
    }
#undef LINES
    e->batches = e->lane_evals = 0;
    e->state = s;
    for (int l = 0; l < K; ++l) take_next(e, s, l);
    return 0;
}

double ensemble_cpu_evaluate(ensemble_ctx *e, long n, int what)
{
    lanes_state *s = e->state;
    if (!s || n <= 0) return -1.0;
    const int J = e->J;
    int r[K], bad[K];
    struct timespec a, b;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    for (long it = 0; it < n; ++it) {
        if (what) {
            evaluate(e, s, r, bad);
        } else {
            for (int c = 0; c < NB; ++c) {            /* the packed inputs of the last evaluation */
                double *qb = s->pk[c], *qdb = qb + (size_t)J * W, *Omb = qdb + (size_t)J * W, *taub = Omb + W;
                e->mass_forces(e->model, s->work, qb, qdb, Omb, taub, s->M[c], taub + W);
            }
        }
    }
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    return ((double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec)) / (double)n;
}

void ensemble_free(ensemble_ctx *e)
{
    if (!e || !e->state) return;
    lanes_state *s = e->state;
    free(s->buf);
    free(s);
    e->state = NULL;
}

int ensemble_advance(ensemble_ctx *e, long max_iterations)
{
    lanes_state *s = e->state;
    if (!s) return -1;
    const long goal = s->attempts + max_iterations * K;
    for (;;) {
        int busy = 0;
        for (int l = 0; l < K; ++l) busy |= s->ln[l].phase != LANE_IDLE;
        if (!busy) return 1;                          /* idle lanes: the queue is empty */
        if (max_iterations > 0 && s->attempts >= goal) return 0;
        int r[K], bad[K];
        evaluate(e, s, r, bad);
        for (int l = 0; l < K; ++l) {
            lane *L = &s->ln[l];
            if (L->phase == LANE_IDLE) continue;
            const int p = L->point;
            e->nfev[p]++;
            e->lane_evals++;
            if (r[l] == EV_RHS) {
                e->fail_pivot[p] = bad[l] - 1;
                L->rcode = SYSTEM_MASS_NOT_PD;
            }
            on_result(e, s, l, r[l]);
        }
    }
}
