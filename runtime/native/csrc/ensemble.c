/* ensemble.c - see ensemble.h.
 *
 * The step of each lane is ode.c's ode_integrate (DOP853) statement for
 * statement; the lanes go through the stages together (every lane attempts
 * one step per iteration), and a stage's evaluations are one kernel call for
 * all lanes.  Counts follow what the one-point run evaluates: a lane whose
 * step already failed, or that rejects the step, or needs no dense output,
 * is evaluated with the others (SIMD) but those evaluations are not counted.
 */
#define _POSIX_C_SOURCE 200112L
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ensemble.h"

/* ode.c's DOP853 tables and constants, the same digits: included with its two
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
#define AT(a, i) ((a) + (size_t)(i) * K)          /* row i of a [..][K] array */

enum { FAIL_NONE, FAIL_ERROR, FAIL_RHS, FAIL_NONFINITE };
enum { LANE_IDLE = 0, LANE_INIT = 1, LANE_RUN = 2 };

typedef struct {
    int n, n2, ne;                 /* system state, with V and D, error components */
    double *y, *ynew, *ytmp;       /* [n2][K] */
    double *k[MAX_STAGES];         /* [n2][K] each */
    double *rc[MAX_DENSE];         /* rc[1..7]: [n2][K] */
    double *M, *Q, *work, *pk;     /* kernel: [(J+1)^2][W], [J+1][K], scratch, packed block */
    double *F;                     /* [n2][K] scratch for init */
    motion drive[K];
    int phase[K], point[K], alive[K], r[K], rcode[K], fail[K], reject[K], last[K], want[K];
    int bad[K], pivot[K];
    long steps[K];
    double t[K], h[K], h_want[K], t_new[K], facold[K], err[K], ts[K], tau[K], hinit[K];
    double d1[K];
    int next;                      /* next point of the queue */
} lanes_state;

int ensemble_lanes(void) { return K; }

static int finite_lane(const double *a, int n, int l)
{
    for (int i = 0; i < n; ++i)
        if (!isfinite(a[(size_t)i * K + l])) return 0;
    return 1;
}

/* ok[l] = every a[i][l] finite (0 * x is NaN exactly for x infinite or NaN), lanes innermost */
static void finite_lanes(const double *a, int n, int *ok)
{
    double acc[K];
    for (int l = 0; l < K; ++l) acc[l] = 0.0;
    for (int i = 0; i < n; ++i)
        for (int l = 0; l < K; ++l) acc[l] += 0.0 * a[(size_t)i * K + l];
    for (int l = 0; l < K; ++l) ok[l] = acc[l] == acc[l];
}

/* M x = Q per lane (M overwritten), linalg.c's cholesky_solve with the lanes innermost;
 * bad[l] = 0 or 1 + the first failing pivot row of lane l (that lane's result is void). */
static void cholesky_lanes(int n, double *A, double *b, int *bad)
{
#undef K
#define K W
    double inv[K], d[K];
    for (int l = 0; l < K; ++l) bad[l] = 0;
    for (int k = 0; k < n; ++k) {
        double *ak = A + (size_t)k * n * K;
        for (int l = 0; l < K; ++l) d[l] = ak[(size_t)k * K + l];
        for (int j = 0; j < k; ++j)
            for (int l = 0; l < K; ++l) d[l] -= ak[(size_t)j * K + l] * ak[(size_t)j * K + l];
        for (int l = 0; l < K; ++l) {
            const int no = !(d[l] > 0.0) || !isfinite(d[l]);
            if (no && !bad[l]) bad[l] = k + 1;
            if (no) d[l] = 1.0;
        }
        for (int l = 0; l < K; ++l) {
            d[l] = sqrt(d[l]);
            ak[(size_t)k * K + l] = d[l];
            inv[l] = 1.0 / d[l];
        }
        for (int i = k + 1; i < n; ++i) {
            double *ai = A + (size_t)i * n * K;
            double s[K];
            for (int l = 0; l < K; ++l) s[l] = ai[(size_t)k * K + l];
            for (int j = 0; j < k; ++j)
                for (int l = 0; l < K; ++l) s[l] -= ai[(size_t)j * K + l] * ak[(size_t)j * K + l];
            for (int l = 0; l < K; ++l) ai[(size_t)k * K + l] = s[l] * inv[l];
        }
    }
    double invd[n][K];
    for (int i = 0; i < n; ++i)
        for (int l = 0; l < K; ++l) invd[i][l] = 1.0 / A[((size_t)i * n + i) * K + l];
    for (int i = 0; i < n; ++i) {                     /* L z = b */
        const double *ai = A + (size_t)i * n * K;
        double s[K];
        for (int l = 0; l < K; ++l) s[l] = b[(size_t)i * K + l];
        for (int j = 0; j < i; ++j)
            for (int l = 0; l < K; ++l) s[l] -= ai[(size_t)j * K + l] * b[(size_t)j * K + l];
        for (int l = 0; l < K; ++l) b[(size_t)i * K + l] = s[l] * invd[i][l];
    }
    for (int i = n - 1; i >= 0; --i) {                /* L^T x = z */
        const double *ai = A + (size_t)i * n * K;
        double x[K];
        for (int l = 0; l < K; ++l) {
            x[l] = b[(size_t)i * K + l] * invd[i][l];
            b[(size_t)i * K + l] = x[l];
        }
        for (int j = 0; j < i; ++j)
            for (int l = 0; l < K; ++l) b[(size_t)j * K + l] -= ai[(size_t)j * K + l] * x[l];
    }
#undef K
#define K ENSEMBLE_BATCH
}

/* F = f(ts, Y) for all lanes (work_rhs of every lane); per lane in `use`: counts the
 * evaluation and sets r (EV_OK / EV_RHS / EV_NONFINITE) and rcode. */
static void rhs_lanes(ensemble_ctx *e, lanes_state *s, const double *Y, double *F, const int *use)
{
    const int J = e->J, n = s->n;
    double v, dv, iv;
    for (int l = 0; l < K; ++l) {
        motion_eval(&s->drive[l], s->ts[l], &v, &dv, &iv);
        s->tau[l] = v;
    }
    for (int b = 0; b < K / W; ++b) {                 /* one kernel call per block of W lanes */
        const int o = b * W;
        double *qb = s->pk, *qdb = qb + (size_t)J * W, *Omb = qdb + (size_t)J * W, *taub = Omb + W;
        double *Qb = taub + W;
        int badb[W];
        for (int i = 0; i < J; ++i)
            for (int w = 0; w < W; ++w) {
                qb[(size_t)i * W + w] = Y[(size_t)(1 + i) * K + o + w];
                qdb[(size_t)i * W + w] = Y[(size_t)(J + 2 + i) * K + o + w];
            }
        for (int w = 0; w < W; ++w) { Omb[w] = Y[(size_t)(J + 1) * K + o + w]; taub[w] = s->tau[o + w]; }
        e->mass_forces(e->model, s->work, qb, qdb, Omb, taub, s->M, Qb);
        cholesky_lanes(J + 1, s->M, Qb, badb);
        for (int i = 0; i <= J; ++i)
            for (int w = 0; w < W; ++w) s->Q[(size_t)i * K + o + w] = Qb[(size_t)i * W + w];
        for (int w = 0; w < W; ++w) s->bad[o + w] = badb[w];
    }
    e->batches++;
    memcpy(F, AT(Y, J + 1), sizeof(double) * (size_t)(J + 1) * K);     /* theta' = Omega, q' = qd */
    memcpy(AT(F, J + 1), s->Q, sizeof(double) * (size_t)(J + 1) * K);
    double *fv = AT(F, n), *fd = AT(F, n + 1);
    const double *Om = AT(Y, J + 1);
    for (int l = 0; l < K; ++l) fv[l] = s->tau[l] * Om[l];              /* V' = tau Omega */
    if (e->damping) {                                                  /* D' = qd^T C qd */
        const double *qd = AT(Y, J + 2);
        double acc[K];
        for (int l = 0; l < K; ++l) acc[l] = 0.0;
        for (int i = 0; i < J; ++i) {
            double ci[K];
            for (int l = 0; l < K; ++l) ci[l] = 0.0;
            for (int j = 0; j < J; ++j)
                for (int l = 0; l < K; ++l) ci[l] += e->damping[(size_t)i * J + j] * qd[(size_t)j * K + l];
            for (int l = 0; l < K; ++l) acc[l] += qd[(size_t)i * K + l] * ci[l];
        }
        for (int l = 0; l < K; ++l) fd[l] = acc[l];
    } else {
        for (int l = 0; l < K; ++l) fd[l] = 0.0;
    }
    int fin[K];
    finite_lanes(F, s->n2, fin);
    for (int l = 0; l < K; ++l) {
        if (!use[l]) continue;
        const int p = s->point[l];
        e->nfev[p]++;
        e->lane_evals++;
        if (s->bad[l]) {
            e->fail_pivot[p] = s->bad[l] - 1;
            s->r[l] = EV_RHS;
            s->rcode[l] = SYSTEM_MASS_NOT_PD;
        } else {
            s->r[l] = fin[l] ? EV_OK : EV_NONFINITE;
        }
    }
}

/* out = y + h sum_{j<st} a[j] k[j] for every lane (rk_combine per lane). */
static void combine_lanes(lanes_state *s, const double *y, const double *h, const double *a, int st, double *out)
{
    const int n2 = s->n2;
    memcpy(out, y, sizeof(double) * (size_t)n2 * K);
    for (int j = 0; j < st; ++j) {
        if (a[j] == 0.0) continue;
        double ha[K];
        for (int l = 0; l < K; ++l) ha[l] = h[l] * a[j];
        const double *kj = s->k[j];
        for (int i = 0; i < n2; ++i)
            for (int l = 0; l < K; ++l) out[(size_t)i * K + l] += ha[l] * kj[(size_t)i * K + l];
    }
}

static void finish(ensemble_ctx *e, lanes_state *s, int l, int status, int code)
{
    const int p = s->point[l];
    e->status[p] = status;
    e->code[p] = code;
    e->t_reached[p] = s->t[l];
    e->h_last[p] = s->h[l];
    for (int i = 0; i < s->n2; ++i) {
        e->y_last[(size_t)p * s->n2 + i] = s->y[(size_t)i * K + l];
        s->y[(size_t)i * K + l] = 0.0;       /* an idle lane rests at a harmless state */
    }
    memset(&s->drive[l], 0, sizeof s->drive[l]);
    s->phase[l] = LANE_IDLE;
}

/* Put point p into lane l: its state, its drive, the rows at t0. 1: needs the start. */
static int load(ensemble_ctx *e, lanes_state *s, int l, int p)
{
    const int n = s->n, n2 = s->n2;
    s->point[l] = p;
    s->drive[l] = e->drives[p];
    e->lane_of[p] = l;
    e->rows[p] = 0; e->nfev[p] = e->nstep[p] = e->naccept[p] = e->nreject[p] = 0;
    e->status[p] = ODE_OK; e->code[p] = 0; e->fail_pivot[p] = -1;
    for (int i = 0; i < n; ++i) s->y[(size_t)i * K + l] = e->y0[(size_t)p * n + i];
    s->y[(size_t)n * K + l] = 0.0;
    s->y[(size_t)(n + 1) * K + l] = 0.0;
    s->t[l] = e->t_out[0];
    s->h[l] = 0.0;
    s->facold[l] = 1e-4;
    s->reject[l] = 0;
    s->fail[l] = FAIL_NONE;
    s->steps[l] = 0;
    double *out = e->y_out + (size_t)p * e->n_out * n2;
    long nrow = 0;
    while (nrow < e->n_out && e->t_out[nrow] <= s->t[l]) {
        for (int i = 0; i < n2; ++i) out[(size_t)nrow * n2 + i] = s->y[(size_t)i * K + l];
        nrow++;
    }
    e->rows[p] = nrow;
    if (!finite_lane(s->y, n2, l)) {
        e->status[p] = ODE_NONFINITE;
        finish(e, s, l, ODE_NONFINITE, 0);
        return 0;
    }
    if (nrow == e->n_out) {
        finish(e, s, l, ODE_OK, 0);
        return 0;
    }
    s->phase[l] = LANE_INIT;
    return 1;
}

/* Fill idle lanes from the queue and start them: f(t0, y0) and Hairer's starting
 * step (ode.c: initial_step), the new lanes' evaluations batched. */
static void refill(ensemble_ctx *e, lanes_state *s)
{
    const int n2 = s->n2, ne = s->ne;
    const double hmax = e->max_step > 0.0 ? e->max_step : INFINITY;
    const double t_end = e->t_out[e->n_out - 1];
    for (;;) {
        int use[K], any = 0;
        for (int l = 0; l < K; ++l) {
            use[l] = 0;
            while (s->phase[l] == LANE_IDLE && s->next < e->n_points)
                load(e, s, l, s->next++);
            if (s->phase[l] == LANE_INIT) { use[l] = 1; any = 1; s->ts[l] = s->t[l]; }
        }
        if (!any) return;
        rhs_lanes(e, s, s->y, s->F, use);                  /* k0 = f(t0, y0) */
        int ist[K];                  /* 1: Euler trial to evaluate, 2: evaluated, 3: gave up */
        for (int l = 0; l < K; ++l) {
            ist[l] = 0;
            if (!use[l]) continue;
            if (s->r[l] != EV_OK) {
                finish(e, s, l, s->r[l] == EV_RHS ? ODE_RHS_FAILED : ODE_NONFINITE,
                       s->r[l] == EV_RHS ? s->rcode[l] : 0);
                continue;
            }
            for (int i = 0; i < n2; i++) s->k[0][(size_t)i * K + l] = s->F[(size_t)i * K + l];
            const double *y0 = s->y, *f0 = s->k[0];
            double d0 = 0.0, d1 = 0.0;
            for (int i = 0; i < ne; i++) {
                const double yi = y0[(size_t)i * K + l], fi = f0[(size_t)i * K + l];
                const double sk = err_scale(e->atol, e->rtol, yi, 0.0);
                d0 += (yi / sk) * (yi / sk);
                d1 += (fi / sk) * (fi / sk);
            }
            d0 = sqrt(d0 / ne);
            d1 = sqrt(d1 / ne);
            double h = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
            s->hinit[l] = fmin(h, fmin(hmax, t_end - s->t[l]));
            s->d1[l] = d1;
            ist[l] = 1;
        }
        /* Euler trial points: up to 8 attempts, h cut by 10 after each failure */
        for (int attempt = 0; attempt < 8; ++attempt) {
            int trial[K], more = 0;
            for (int l = 0; l < K; ++l) {
                trial[l] = 0;
                if (ist[l] != 1) continue;
                for (int i = 0; i < n2; i++)
                    s->ytmp[(size_t)i * K + l] = s->y[(size_t)i * K + l] + s->hinit[l] * s->k[0][(size_t)i * K + l];
                s->ts[l] = s->t[l] + s->hinit[l];
                if (!finite_lane(s->ytmp, n2, l)) { s->hinit[l] *= 0.1; continue; }
                trial[l] = 1;
                more = 1;
            }
            if (more) rhs_lanes(e, s, s->ytmp, s->F, trial);
            int left = 0;
            for (int l = 0; l < K; ++l) {
                if (trial[l] && s->r[l] == EV_OK) {
                    ist[l] = 2;
                    for (int i = 0; i < n2; i++) s->k[1][(size_t)i * K + l] = s->F[(size_t)i * K + l];
                } else if (trial[l]) {
                    s->hinit[l] *= 0.1;
                }
                left |= ist[l] == 1;
            }
            if (!left) break;
        }
        for (int l = 0; l < K; ++l) {
            if (s->phase[l] != LANE_INIT) continue;
            double h = s->hinit[l];
            if (ist[l] == 2) {                           /* the trial point was evaluated */
                double d2 = 0.0;
                for (int i = 0; i < ne; i++) {
                    const double ei = (s->k[1][(size_t)i * K + l] - s->k[0][(size_t)i * K + l])
                                      / err_scale(e->atol, e->rtol, s->y[(size_t)i * K + l], 0.0);
                    d2 += ei * ei;
                }
                d2 = sqrt(d2 / ne) / h;
                const double der12 = fmax(s->d1[l], d2);
                const double h1 = (der12 <= 1e-15) ? fmax(1e-6, h * 1e-3) : pow(0.01 / der12, 1.0 / 8);
                h = fmin(fmin(100.0 * h, h1), fmin(hmax, t_end - s->t[l]));
            }
            s->h[l] = fmin(h, hmax);
            s->phase[l] = LANE_RUN;
        }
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
    const size_t row = (size_t)s->n2 * K;
    const size_t total = row * (3 + MAX_STAGES + MAX_DENSE + 1) + (size_t)(J + 1) * (J + 1) * K
                         + (size_t)(J + 1) * K + e->work_per_lane * W + (size_t)(3 * J + 4) * W + 64;
    double *buf = NULL;
    if (posix_memalign((void **)&buf, 64, total * sizeof(double)) != 0) { free(s); return ODE_NO_MEMORY; }
    memset(buf, 0, total * sizeof(double));
    double *p = buf;
    s->y = p; p += row;
    s->ynew = p; p += row;
    s->ytmp = p; p += row;
    for (int j = 0; j < MAX_STAGES; ++j) { s->k[j] = p; p += row; }
    s->rc[0] = NULL;
    for (int j = 1; j < MAX_DENSE; ++j) { s->rc[j] = p; p += row; }
    s->F = p; p += row;
    s->M = p; p += (size_t)(J + 1) * (J + 1) * K;
    s->Q = p; p += (size_t)(J + 1) * K;
    s->work = p; p += e->work_per_lane * W;
    s->pk = p;
    for (int l = 0; l < K; ++l) {
        s->phase[l] = LANE_IDLE;
        s->point[l] = -1;
        memset(&s->drive[l], 0, sizeof s->drive[l]);
    }
    e->batches = e->lane_evals = 0;
    e->state = s;
    (void)buf;
    refill(e, s);
    return 0;
}

void ensemble_free(ensemble_ctx *e)
{
    if (!e || !e->state) return;
    lanes_state *s = e->state;
    free(s->y);
    free(s);
    e->state = NULL;
}

int ensemble_advance(ensemble_ctx *e, long max_iterations)
{
    lanes_state *s = e->state;
    if (!s) return -1;
    const rk_method *m = &method_dop853;
    const int n2 = s->n2, ne = s->ne, J = e->J;
    const double rtol = e->rtol, atol = e->atol;
    const double hmax = e->max_step > 0.0 ? e->max_step : INFINITY;
    const double min_rel = fmax(e->min_step_rel, 4.0 * DBL_EPSILON);
    const long max_steps = e->max_steps > 0 ? e->max_steps : DEFAULT_MAX_STEPS;
    const double t_end = e->t_out[e->n_out - 1];
    const double t_scale = fmax(fabs(e->t_out[0]), fabs(t_end));
    const double facc1 = 1.0 / m->facmin, facc2 = 1.0 / m->facmax;
    long it = 0;
    for (;;) {
        refill(e, s);
        /* the top of ode_integrate's loop, per lane */
        int alive[K], any = 0;
        for (int l = 0; l < K; ++l) {
            alive[l] = 0;
            if (s->phase[l] != LANE_RUN) continue;
            const int p = s->point[l];
            if (s->steps[l] >= max_steps) { finish(e, s, l, ODE_MAX_STEPS, 0); continue; }
            if (s->h[l] < min_rel * fmax(fabs(s->t[l]), t_scale)) {
                const int f = s->fail[l];
                finish(e, s, l, f == FAIL_RHS ? ODE_RHS_FAILED : f == FAIL_NONFINITE ? ODE_NONFINITE
                                                                                        : ODE_STEP_COLLAPSE,
                       f == FAIL_RHS ? s->rcode[l] : 0);
                continue;
            }
            s->h_want[l] = s->h[l];
            s->last[l] = 0;
            if (s->t[l] + 1.01 * s->h[l] >= t_end) {
                s->h[l] = t_end - s->t[l];
                s->last[l] = 1;
            }
            s->t_new[l] = s->last[l] ? t_end : s->t[l] + s->h[l];
            s->steps[l]++;
            e->nstep[p]++;
            s->err[l] = INFINITY;
            s->r[l] = EV_OK;
            alive[l] = 1;
            any = 1;
        }
        if (!any) {
            int busy = 0;
            for (int l = 0; l < K; ++l) busy |= s->phase[l] != LANE_IDLE;
            if (!busy && s->next >= e->n_points) return 1;
            continue;
        }
        /* stages 1..11 */
        for (int st = 1; st < m->s; ++st) {
            combine_lanes(s, s->y, s->h, m->a + (size_t)st * m->lda, st, s->ytmp);
            int fin[K];
            finite_lanes(s->ytmp, n2, fin);
            for (int l = 0; l < K; ++l) {
                s->ts[l] = (m->c[st] == 1.0) ? s->t_new[l] : s->t[l] + m->c[st] * s->h[l];
                if (alive[l] && !fin[l]) { alive[l] = 0; s->r[l] = EV_NONFINITE; }
            }
            int use[K];
            for (int l = 0; l < K; ++l) use[l] = alive[l];
            rhs_lanes(e, s, s->ytmp, s->k[st], use);
            for (int l = 0; l < K; ++l) if (alive[l] && s->r[l] != EV_OK) alive[l] = 0;
        }
        combine_lanes(s, s->y, s->h, m->a + (size_t)m->s * m->lda, m->s, s->ynew);
        /* error estimate per lane (error_dop853), lanes innermost */
        {
            const double *b = dp8_a[12];
            double sum5[K], sum3[K];
            for (int l = 0; l < K; ++l) sum5[l] = sum3[l] = 0.0;
            for (int i = 0; i < ne; i++) {
                for (int l = 0; l < K; ++l) {
                    double e5 = 0.0, bk = 0.0;
                    for (int j = 0; j < 12; j++) {
                        const double kj = s->k[j][(size_t)i * K + l];
                        e5 += dp8_e5[j] * kj;
                        bk += b[j] * kj;
                    }
                    double e3 = bk - dp8_bhh[0] * s->k[0][(size_t)i * K + l] - dp8_bhh[1] * s->k[8][(size_t)i * K + l]
                                - dp8_bhh[2] * s->k[11][(size_t)i * K + l];
                    const double sk = err_scale(atol, rtol, s->y[(size_t)i * K + l], s->ynew[(size_t)i * K + l]);
                    e5 /= sk;
                    e3 /= sk;
                    sum5[l] += e5 * e5;
                    sum3[l] += e3 * e3;
                }
            }
            for (int l = 0; l < K; ++l) {
                if (!alive[l]) continue;
                if (!finite_lane(s->ynew, n2, l)) { alive[l] = 0; s->r[l] = EV_NONFINITE; continue; }
                double deno = sum5[l] + 0.01 * sum3[l];
                if (deno <= 0.0) deno = 1.0;
                double err = fabs(s->h[l]) * sum5[l] * sqrt(1.0 / (ne * deno));
                if (!(err <= DBL_MAX)) err = INFINITY;
                s->err[l] = err;
            }
        }
        /* f(t_new, y_new) for the lanes that accept (FSAL) */
        int use[K], anyf = 0;
        for (int l = 0; l < K; ++l) {
            use[l] = alive[l] && s->err[l] <= 1.0;
            anyf |= use[l];
            s->ts[l] = s->t_new[l];
            const int p = s->point[l];
            s->want[l] = use[l] && e->rows[p] < e->n_out && e->t_out[e->rows[p]] < s->t_new[l];
        }
        if (anyf) {
            rhs_lanes(e, s, s->ynew, s->k[m->s], use);
            for (int l = 0; l < K; ++l) if (use[l] && s->r[l] != EV_OK) { alive[l] = 0; s->want[l] = 0; }
        }
        /* the dense output's three extra stages, for the lanes with an output time in the step */
        int anyd = 0;
        for (int l = 0; l < K; ++l) anyd |= s->want[l];
        if (anyd) {
            for (int st = 13; st < 16; ++st) {
                combine_lanes(s, s->y, s->h, m->a + (size_t)st * m->lda, st, s->ytmp);
                for (int l = 0; l < K; ++l) {
                    s->ts[l] = (m->c[st] == 1.0) ? s->t_new[l] : s->t[l] + m->c[st] * s->h[l];
                    if (s->want[l] && !finite_lane(s->ytmp, n2, l)) { s->want[l] = 0; alive[l] = 0; s->r[l] = EV_NONFINITE; }
                }
                int u[K];
                for (int l = 0; l < K; ++l) u[l] = s->want[l];
                rhs_lanes(e, s, s->ytmp, s->k[st], u);
                for (int l = 0; l < K; ++l) if (s->want[l] && s->r[l] != EV_OK) { s->want[l] = 0; alive[l] = 0; }
            }
        }
        /* reject or accept, per lane */
        for (int l = 0; l < K; ++l) {
            if (s->phase[l] != LANE_RUN) continue;
            const int p = s->point[l];
            const double h = s->h[l];
            if (s->r[l] != EV_OK || !(s->err[l] <= 1.0)) {
                s->fail[l] = (s->r[l] == EV_RHS) ? FAIL_RHS : (s->r[l] == EV_NONFINITE) ? FAIL_NONFINITE : FAIL_ERROR;
                const double fac11 = pow(s->err[l], m->expo1);
                s->h[l] = h / fmin(facc1, fac11 / m->safe);
                s->reject[l] = 1;
                e->nreject[p]++;
                continue;
            }
            const double err = s->err[l];
            const double fac11 = pow(err, m->expo1);
            double fac = fac11 / pow(s->facold[l], m->beta) / m->safe;
            const int growth_capped = !(fac > facc2);
            fac = fmax(facc2, fmin(facc1, fac));
            double hnew = fmin(h / fac, hmax);
            if (s->reject[l]) hnew = fmin(hnew, h);
            s->facold[l] = fmax(err, 1e-4);
            s->reject[l] = 0;
            s->fail[l] = FAIL_NONE;
            e->naccept[p]++;
            /* output rows in (t, t_new] */
            double *out = e->y_out + (size_t)p * e->n_out * n2;
            if (s->want[l]) {                                 /* dense_prepare's coefficients */
                for (int i = 0; i < n2; i++) {
                    const size_t o = (size_t)i * K + l;
                    const double ydiff = s->ynew[o] - s->y[o];
                    const double bspl = h * s->k[0][o] - ydiff;
                    s->rc[1][o] = ydiff;
                    s->rc[2][o] = bspl;
                    s->rc[3][o] = ydiff - h * s->k[m->s][o] - bspl;
                }
                for (int q = 0; q < 4; q++) {
                    double *rq = s->rc[4 + q];
                    for (int i = 0; i < n2; i++) rq[(size_t)i * K + l] = 0.0;
                    for (int j = 0; j < m->s_total; j++) {
                        if (dp8_d[q][j] == 0.0) continue;
                        const double hd = h * dp8_d[q][j];
                        for (int i = 0; i < n2; i++) rq[(size_t)i * K + l] += hd * s->k[j][(size_t)i * K + l];
                    }
                }
            }
            while (e->rows[p] < e->n_out && e->t_out[e->rows[p]] <= s->t_new[l]) {
                double *rowp = out + (size_t)e->rows[p] * n2;
                if (e->t_out[e->rows[p]] == s->t_new[l]) {
                    for (int i = 0; i < n2; i++) rowp[i] = s->ynew[(size_t)i * K + l];
                } else {                                      /* dense_eval */
                    const double theta = (e->t_out[e->rows[p]] - s->t[l]) / h, theta1 = 1.0 - theta;
                    for (int i = 0; i < n2; i++) {
                        const size_t o = (size_t)i * K + l;
                        double v = s->rc[m->n_dense - 1][o];
                        for (int r = m->n_dense - 2; r >= 1; r--) v = s->rc[r][o] + ((r & 1) ? theta1 : theta) * v;
                        rowp[i] = s->y[o] + theta * v;
                    }
                }
                e->rows[p]++;
            }
            /* commit: y <- y_new, k0 <- f(t_new, y_new) */
            for (int i = 0; i < n2; i++) {
                const size_t o = (size_t)i * K + l;
                s->y[o] = s->ynew[o];
                s->k[0][o] = s->k[m->s][o];
            }
            s->t[l] = s->t_new[l];
            if (s->last[l] && h < s->h_want[l] && growth_capped) hnew = fmax(hnew, fmin(s->h_want[l], hmax));
            s->h[l] = hnew;
            if (e->max_tip > 0.0 && e->tip) {                 /* system_check */
                double w = 0.0;
                for (int j = 0; j < J; ++j) w += e->tip[j] * s->y[(size_t)(1 + j) * K + l];
                if (fabs(w) > e->max_tip) { finish(e, s, l, ODE_CHECK_FAILED, SYSTEM_DEFLECTION); continue; }
            }
            if (s->last[l]) finish(e, s, l, ODE_OK, 0);
        }
        if (max_iterations > 0 && ++it >= max_iterations) {
            refill(e, s);
            int busy = 0;
            for (int l = 0; l < K; ++l) busy |= s->phase[l] != LANE_IDLE;
            return (!busy && s->next >= e->n_points) ? 1 : 0;
        }
    }
}
