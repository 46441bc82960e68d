/* work.c - see work.h. */
#include <stddef.h>

#include "work.h"

static int system_size(const system_ctx *c)
{
    return c->prescribed ? 2 * c->J : 2 * (c->J + 1);
}

double work_rate(const work_ctx *w, double t, const double *y)
{
    const system_ctx *c = w->system;
    double v, dv, iv;
    motion_eval(&c->drive, t, &v, &dv, &iv);
    if (!c->prescribed)
        return v * y[c->J + 1];                   /* tau(t) Omega */
    if (dv == 0.0 || !w->hub_momentum)
        return 0.0;                               /* constant speed: H Omegadot = 0 */
    return w->hub_momentum(c->model, y, y + c->J, v) * dv;
}

double work_dissipation(const work_ctx *w, const double *y)
{
    const system_ctx *c = w->system;
    if (!w->damping)
        return 0.0;
    const int J = c->J;
    const double *qd = c->prescribed ? y + J : y + J + 2;
    double s = 0.0;
    for (int i = 0; i < J; ++i) {
        double ci = 0.0;
        for (int j = 0; j < J; ++j)
            ci += w->damping[(size_t)i * J + j] * qd[j];
        s += qd[i] * ci;
    }
    return s;
}

int work_rhs(void *ctx, double t, const double *y, double *dydt)
{
    work_ctx *w = (work_ctx *)ctx;
    const int code = system_rhs(w->system, t, y, dydt);
    if (code)
        return code;
    const int n = system_size(w->system);
    dydt[n] = work_rate(w, t, y);
    dydt[n + 1] = work_dissipation(w, y);
    return 0;
}

int work_check(void *ctx, double t, const double *y)
{
    return system_check(((work_ctx *)ctx)->system, t, y);
}

long work_integrate(work_ctx *w, double t0, double *y, long n_out, const double *t_out,
                    double *y_out, const ode_options *opt, ode_stats *stats)
{
    const int n = system_size(w->system);
    ode_options o = *opt;
    if (o.n_err <= 0)
        o.n_err = n;
    return ode_integrate(work_rhs, work_check, w, n + 2, t0, y, n_out, t_out, y_out, &o, stats);
}
