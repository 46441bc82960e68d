/* system.c - see system.h. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "linalg.h"
#include "system.h"

static const double TWO_PI = 6.283185307179586476925286766559;

static void table_eval(const motion *m, double t, double *v, double *dv, double *iv)
{
    const int n = m->n, s = n - 1;
    const double *x = m->x, *c = m->c;
    /* integral over whole segments, then the partial one */
    double acc = 0.0;
    if (t <= x[0]) {
        double v0 = c[3 * s + 0];
        *v = v0; *dv = 0.0; *iv = v0 * t;          /* held constant before x[0] (x[0] >= 0 is not assumed) */
        return;
    }
    acc = c[3 * s] * x[0];                           /* 0 .. x[0] at the first value */
    for (int i = 0; i < s; ++i) {
        double h = x[i + 1] - x[i];
        double a3 = c[i], a2 = c[s + i], a1 = c[2 * s + i], a0 = c[3 * s + i];
        if (t < x[i + 1] || i == s - 1) {
            double u = (t < x[i + 1]) ? t - x[i] : h;
            *v = ((a3 * u + a2) * u + a1) * u + a0;
            *dv = (t < x[i + 1]) ? (3.0 * a3 * u + 2.0 * a2) * u + a1 : 0.0;
            acc += (((a3 / 4.0 * u + a2 / 3.0) * u + a1 / 2.0) * u + a0) * u;
            if (t >= x[i + 1]) acc += *v * (t - x[i + 1]);
            *iv = acc;
            return;
        }
        acc += (((a3 / 4.0 * h + a2 / 3.0) * h + a1 / 2.0) * h + a0) * h;
    }
}

void motion_eval(const motion *m, double t, double *value, double *rate, double *integral)
{
    const double *p = m->p;
    switch (m->type) {
    case MOTION_CONSTANT:
        *value = p[0]; *rate = 0.0; *integral = p[0] * t;
        return;
    case MOTION_SPINUP:
        if (t <= p[1]) {
            double ph = TWO_PI * t / p[1];
            *value = p[0] * (t / p[1] - sin(ph) / TWO_PI);
            *rate = p[0] / p[1] * (1.0 - cos(ph));
            *integral = p[0] * (t * t / (2.0 * p[1]) + p[1] * (cos(ph) - 1.0) / (TWO_PI * TWO_PI));
        } else {
            *value = p[0]; *rate = 0.0; *integral = p[0] * (p[1] / 2.0 + (t - p[1]));
        }
        return;
    case MOTION_RAMP:
        if (t <= p[2]) {
            *value = p[0] + (p[1] - p[0]) * t / p[2];
            *rate = (p[1] - p[0]) / p[2];
            *integral = p[0] * t + (p[1] - p[0]) * t * t / (2.0 * p[2]);
        } else {
            *value = p[1]; *rate = 0.0;
            *integral = (p[0] + p[1]) * p[2] / 2.0 + p[1] * (t - p[2]);
        }
        return;
    case MOTION_SINE_PULSE:
        if (t <= p[1]) {
            double ph = TWO_PI * t / p[1];
            *value = p[0] * sin(ph);
            *rate = p[0] * TWO_PI / p[1] * cos(ph);
            *integral = p[0] * p[1] / TWO_PI * (1.0 - cos(ph));
        } else {
            *value = 0.0; *rate = 0.0; *integral = 0.0;   /* a full period integrates to 0 */
        }
        return;
    case MOTION_TABLE:
        table_eval(m, t, value, rate, integral);
        return;
    default:
        *value = 0.0; *rate = 0.0; *integral = 0.0;
        return;
    }
}

int system_rhs(void *vctx, double t, const double *y, double *dydt)
{
    system_ctx *c = (system_ctx *)vctx;
    const int J = c->J;
    double v, dv, iv;
    motion_eval(&c->drive, t, &v, &dv, &iv);
    if (c->prescribed) {
        const double *q = y, *qd = y + J;
        c->prescribed_mf(c->model, q, qd, v, dv, c->M, c->Q);
        int bad = c->solve ? c->solve(c->model, J, c->M, c->Q) : cholesky_solve(J, c->M, c->Q);
        if (bad) { c->fail_pivot = bad - 1; return SYSTEM_MASS_NOT_PD; }
        memcpy(dydt, qd, sizeof(double) * (size_t)J);
        memcpy(dydt + J, c->Q, sizeof(double) * (size_t)J);
    } else {
        const double *q = y + 1, *qd = y + J + 2;
        const double Omega = y[J + 1];
        c->free_mf(c->model, q, qd, Omega, v, c->M, c->Q);
        int bad = c->solve ? c->solve(c->model, J + 1, c->M, c->Q) : cholesky_solve(J + 1, c->M, c->Q);
        if (bad) { c->fail_pivot = bad - 1; return SYSTEM_MASS_NOT_PD; }
        memcpy(dydt, y + J + 1, sizeof(double) * (size_t)(J + 1));   /* theta' = Omega, q' = qd */
        memcpy(dydt + J + 1, c->Q, sizeof(double) * (size_t)(J + 1));
    }
    return 0;
}

int system_jacobian(void *vctx, double t, const double *y, double *jac)
{
    system_ctx *c = (system_ctx *)vctx;
    const int J = c->J, prescribed = c->prescribed;
    const int m = prescribed ? J : J + 1;          /* rows of M */
    const int n = prescribed ? 2 * J : 2 * (J + 1);  /* state size */
    const int ncol_q = J, ncol_v = prescribed ? J : J + 1;
    double v, dv, iv;
    int code = 0;
    motion_eval(&c->drive, t, &v, &dv, &iv);
    const double *q = prescribed ? y : y + 1;
    const double *qd = prescribed ? y + J : y + J + 2;
    const double Omega = prescribed ? v : y[J + 1];
    double *Jq = malloc(sizeof(double) * (size_t)m * ncol_q);
    double *Jv = malloc(sizeof(double) * (size_t)m * ncol_v);
    double *col = malloc(sizeof(double) * (size_t)m);
    if (!Jq || !Jv || !col) { code = -1; goto done; }
    if (prescribed) c->prescribed_mf(c->model, q, qd, v, dv, c->M, c->Q);
    else c->free_mf(c->model, q, qd, Omega, v, c->M, c->Q);
    int bad = cholesky_factor(m, c->M);
    if (bad) { c->fail_pivot = bad - 1; code = SYSTEM_MASS_NOT_PD; goto done; }
    cholesky_substitute(m, c->M, c->Q);              /* accelerations */
    const double Omegadot = prescribed ? dv : c->Q[0];
    const double *qdd = prescribed ? c->Q : c->Q + 1;
    c->jacobian(c->model, q, qd, Omega, Omegadot, qdd, Jq, Jv);
    memset(jac, 0, sizeof(double) * (size_t)n * n);
    /* kinematic rows: d(theta, q)/dt = (Omega, qd) */
    const int nv = n / 2;                            /* first velocity column */
    for (int i = 0; i < nv; ++i) jac[(size_t)i * n + nv + i] = 1.0;
    /* accelerations: da/dx = -M^-1 dr/dx; the theta column (free hub) stays 0 */
    const int q0 = prescribed ? 0 : 1;
    for (int k = 0; k < ncol_q + ncol_v; ++k) {
        const double *src = k < ncol_q ? Jq + k : Jv + (k - ncol_q);
        const int ld = k < ncol_q ? ncol_q : ncol_v;
        for (int i = 0; i < m; ++i) col[i] = -src[(size_t)i * ld];
        cholesky_substitute(m, c->M, col);
        const int ycol = k < ncol_q ? q0 + k : nv + (k - ncol_q);
        for (int i = 0; i < m; ++i) jac[(size_t)(nv + i) * n + ycol] = col[i];
    }
done:
    free(Jq); free(Jv); free(col);
    return code;
}

int system_check(void *vctx, double t, const double *y)
{
    system_ctx *c = (system_ctx *)vctx;
    (void)t;
    if (c->max_tip <= 0.0 || c->tip == NULL) return 0;
    const double *q = c->prescribed ? y : y + 1;
    double w = 0.0;
    for (int j = 0; j < c->J; ++j) w += c->tip[j] * q[j];
    return fabs(w) > c->max_tip ? SYSTEM_DEFLECTION : 0;
}

long system_integrate(system_ctx *ctx, double t0, double *y, long n_out, const double *t_out,
                      double *y_out, const ode_options *opt, ode_stats *stats)
{
    int n = ctx->prescribed ? 2 * ctx->J : 2 * (ctx->J + 1);
    return ode_integrate(system_rhs, system_check, ctx, n, t0, y, n_out, t_out, y_out, opt, stats);
}

static double thread_seconds(void)
{
    struct timespec a;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    return (double)a.tv_sec + 1e-9 * (double)a.tv_nsec;
}

double system_cpu_rhs(system_ctx *ctx, double t, const double *y, double *dydt, long n)
{
    double t0 = thread_seconds();
    for (long k = 0; k < n; ++k) system_rhs(ctx, t, y, dydt);
    return thread_seconds() - t0;
}

double system_cpu_mass_forces(system_ctx *c, double t, const double *y, long n)
{
    const int J = c->J;
    double v, dv, iv;
    motion_eval(&c->drive, t, &v, &dv, &iv);
    double t0 = thread_seconds();
    if (c->prescribed)
        for (long k = 0; k < n; ++k) c->prescribed_mf(c->model, y, y + J, v, dv, c->M, c->Q);
    else
        for (long k = 0; k < n; ++k) c->free_mf(c->model, y + 1, y + J + 2, y[J + 1], v, c->M, c->Q);
    return thread_seconds() - t0;
}

double system_time_rhs(system_ctx *ctx, double t, const double *y, double *dydt, long n)
{
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long k = 0; k < n; ++k) system_rhs(ctx, t, y, dydt);
    clock_gettime(CLOCK_MONOTONIC, &b);
    return (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec);
}
