/*
 * system.h - the hub-plate system as an ODE y' = f(t, y) for ode.h.
 *
 * Hand-written and generic: the physics comes from a generated kernel
 * variant (<structure>_<variant>_free_mass_forces / _prescribed_mass_forces),
 * bound to the context by the per-variant glue the cffi build emits.
 *
 * State vectors (J modes):
 *   free hub (torque-driven or free rotation):  y = [theta, q[J], Omega, qd[J]]
 *   prescribed Omega(t):                        y = [q[J], qd[J]]
 * Units: rad, m, rad/s, m/s.
 */
#ifndef ROTPLATE_SYSTEM_H
#define ROTPLATE_SYSTEM_H

#include "ode.h"

/* A drive law: hub speed Omega(t) (prescribed) or hub torque tau(t) (free). */
enum motion_type {
    MOTION_ZERO = 0,        /* 0                                                */
    MOTION_CONSTANT = 1,    /* p0                                               */
    MOTION_SPINUP = 2,      /* p0 (t/p1 - sin(2 pi t/p1)/(2 pi)) for t <= p1, p0 after (paper eq. 17) */
    MOTION_RAMP = 3,        /* p0 + (p1 - p0) t/p2 for t <= p2, p1 after        */
    MOTION_SINE_PULSE = 4,  /* p0 sin(2 pi t/p1) for t <= p1, 0 after (paper eq. 18) */
    MOTION_TABLE = 5        /* cubic spline through (x[i], value), held constant outside */
};

typedef struct {
    int type;
    double p[3];
    int n;                  /* table: number of breakpoints                    */
    const double *x;        /* table: breakpoints, increasing                  */
    const double *c;        /* table: c[k*(n-1) + i], value = sum_k c[k,i] (t - x_i)^(3-k) */
} motion;

/* Value, time derivative and integral from 0 of a drive law at t. */
void motion_eval(const motion *m, double t, double *value, double *rate, double *integral);

typedef void (*free_mf_fn)(const void *model, const double *q, const double *qd,
                           double Omega, double tau, double *M, double *Q);
typedef void (*prescribed_mf_fn)(const void *model, const double *q, const double *qd,
                                 double Omega, double Omegadot, double *M, double *Q);
/* Jacobian of the residual r = M vdot - Q at the accelerations (Omegadot, qdd). */
typedef void (*jacobian_fn)(const void *model, const double *q, const double *qd, double Omega,
                            double Omegadot, const double *qdd, double *Jq, double *Jv);

enum system_code {
    SYSTEM_MASS_NOT_PD = 1,      /* rhs: Cholesky pivot <= 0 or not finite     */
    SYSTEM_DEFLECTION = 1        /* check: |w_tip| beyond max_tip              */
};

/* Solve M vdot = Q in place (Q becomes vdot); 0, or 1 + the row of the failing pivot. */
typedef int (*mass_solve_fn)(const void *model, int n, double *M, double *Q);

typedef struct {
    const void *model;      /* <structure>_model*, with its work buffer         */
    int J;
    int prescribed;         /* 1: y = [q, qd] under drive = Omega(t); 0: free hub, drive = tau(t) */
    free_mf_fn free_mf;
    prescribed_mf_fn prescribed_mf;
    jacobian_fn jacobian;   /* free: Jq (J+1)xJ, Jv (J+1)x(J+1); prescribed: Jq, Jqd JxJ */
    mass_solve_fn solve;    /* the model's solver (constant blocks factored once), or NULL: Cholesky */
    motion drive;
    double *M, *Q;          /* scratch: (J+1)^2 and J+1 doubles                */
    const double *tip;      /* psi_j at the deflection monitor point, J doubles */
    double max_tip;         /* |w_tip| bound (m); <= 0 disables the check      */
    int fail_pivot;         /* diagnostics: row of the last failed pivot, or -1 */
} system_ctx;

/* f(t, y) for ode_integrate: solves M(q) vdot = Q by Cholesky. */
int system_rhs(void *ctx, double t, const double *y, double *dydt);

/* Analytic Jacobian df/dy of system_rhs (n x n, row-major), from the derived
 * Jacobian of the residuals: da/dx = -M^-1 dr/dx.  Returns as system_rhs. */
int system_jacobian(void *ctx, double t, const double *y, double *jac);

/* Domain check after each accepted step: SYSTEM_DEFLECTION when |w_tip| > max_tip. */
int system_check(void *ctx, double t, const double *y);

/* ode_integrate with system_rhs and system_check. */
long system_integrate(system_ctx *ctx, double t0, double *y, long n_out, const double *t_out,
                      double *y_out, const ode_options *opt, ode_stats *stats);

/* Wall-clock seconds of n evaluations of system_rhs at (t, y) (benchmarks). */
double system_time_rhs(system_ctx *ctx, double t, const double *y, double *dydt, long n);

/* Thread CPU seconds of n evaluations of system_rhs (assembly + solve), and of
 * n evaluations of the mass matrix and forces alone (benchmarks). */
double system_cpu_rhs(system_ctx *ctx, double t, const double *y, double *dydt, long n);
double system_cpu_mass_forces(system_ctx *ctx, double t, const double *y, long n);

#endif
