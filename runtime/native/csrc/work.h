/*
 * work.h - the work of the hub torque as one more state of the integration.
 *
 * The power balance d(T + U)/dt = tau Omega - 2 R (docs/physics.md section 5)
 * is checked against the work W(t) = int_0^t tau Omega dt and the energy
 * D(t) = int_0^t 2 R dt that structural damping takes out, integrated by the
 * same steps as the motion: the state is y = [system state (n), V, D].  V and
 * D are quadratures: they do not enter the step size control
 * (ode_options.n_err = n), so the motion and its step sequence are the same
 * bits as without them, and their values at an output time come from the
 * integrator's dense output, not from a rule on the output grid.
 *
 *   free hub (torque-driven or free): V' = tau(t) Omega, V = W;
 *   prescribed Omega(t):              the hub equation is tau = dH/dt
 *       (H = dT/dOmega; theta is cyclic), so by parts
 *       W = Omega H - Omega(0) H(0) - V  with  V' = H Omegadot,
 *       which needs the hub momentum only while the hub accelerates
 *       (nothing at all at constant speed) instead of the drive torque at
 *       every stage;
 *   damping (C, J x J, the damping forces are -C qd): D' = qd^T C qd;
 *       without damping D' = 0.
 */
#ifndef ROTPLATE_WORK_H
#define ROTPLATE_WORK_H

#include "ode.h"
#include "system.h"

/* Hub angular momentum dT/dOmega [kg m^2/s] at (q, qd, Omega). */
typedef double (*hub_momentum_fn)(const void *model, const double *q, const double *qd, double Omega);

typedef struct {
    system_ctx *system;
    hub_momentum_fn hub_momentum;   /* prescribed motion; NULL for a free hub */
    const double *damping;          /* C (J x J, row-major) or NULL: no damping */
} work_ctx;

/* V' at (t, y): tau Omega (free hub) or H Omegadot (prescribed). */
double work_rate(const work_ctx *w, double t, const double *y);

/* 2 R = qd^T C qd [W] at state y (0 without damping). */
double work_dissipation(const work_ctx *w, const double *y);

/* f(t, [y, V, D]) = [system_rhs(t, y), work_rate(t, y), work_dissipation(y)]. */
int work_rhs(void *ctx, double t, const double *y, double *dydt);

/* system_check on the system part of the state. */
int work_check(void *ctx, double t, const double *y);

/* ode_integrate of [y, V, D] (n + 2 components; n_err = n unless opt sets it). */
long work_integrate(work_ctx *w, double t0, double *y, long n_out, const double *t_out,
                    double *y_out, const ode_options *opt, ode_stats *stats);

#endif
