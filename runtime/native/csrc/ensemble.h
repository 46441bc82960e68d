/*
 * ensemble.h - DOP853 for K points of a study at once (free hub).
 *
 * K lanes (ENSEMBLE_BATCH, compiled in) advance K points of the same model
 * (structure, effect set, modes) with their own initial states and drive
 * laws.  Each lane is ode.c's ode_integrate (work_integrate) of its point:
 * its own t, h, accept/reject, controller memory, status and step and
 * evaluation counts; a lane that fails stops alone.  The lanes run as state
 * machines that stop at each right-hand-side evaluation: one iteration
 * evaluates every lane's pending request, W lanes (ENSEMBLE_LANES, the SIMD
 * width) per call of the lane-batched kernel (generated/<prefix>_lanes.c,
 * inputs and M packed [component][lane], lane innermost) and of the
 * Cholesky solve across the lanes, then moves each lane on to its next
 * request.  Lanes need not be at the same stage (one rejects its step and
 * starts the next attempt while another evaluates its dense output), so
 * every evaluation a lane takes part in is one its one-point run makes.  A
 * lane's arithmetic never depends on its neighbours: its run is the run
 * ode_integrate makes of that point with the same kernel arithmetic,
 * whatever the other lanes do and whatever K.  A lane whose point is done
 * takes the next point of the queue at once.
 *
 * State per point: y = [theta, q[J], Omega, qd[J], V, D] (V: the work of the
 * hub torque, D: the energy damping takes out; quadratures that do not steer
 * the steps, as in work.h).
 */
#ifndef ROTPLATE_ENSEMBLE_H
#define ROTPLATE_ENSEMBLE_H

#include <stddef.h>
#include "system.h"

/* The lane kernel: M ((J+1)^2 x K) and Q ((J+1) x K) at K states. */
typedef void (*lanes_mf_fn)(const void *model, double *work, const double *q, const double *qd,
                            const double *Omega, const double *tau, double *M, double *Q);

typedef struct {
    /* the model (bound by ensemble_bind, the per-variant glue) */
    const void *model;
    int J;
    lanes_mf_fn mass_forces;
    size_t work_per_lane;     /* kernel scratch doubles per lane               */
    const double *tip;        /* psi_j at the deflection monitor point (J)     */
    double max_tip;           /* |w_tip| bound [m]; <= 0: no check             */
    const double *damping;    /* C (J x J) or NULL                             */
    /* the integrator, shared by the points (ode_options of ode.h)              */
    double rtol, atol, max_step, min_step_rel;
    long max_steps;           /* step attempts per point                       */
    long n_out;
    const double *t_out;      /* n_out output times, t_out[0] = t0             */
    /* the points */
    int n_points;
    const double *y0;         /* n_points x (2 J + 2): [theta, q, Omega, qd]   */
    const motion *drives;     /* n_points hub torque laws                      */
    double *y_out;            /* n_points x n_out x (2 J + 4)                  */
    /* per point results */
    long *rows;               /* output rows written                           */
    int *status, *code;       /* enum ode_status, rhs/check code               */
    int *fail_pivot;          /* row of the last failed pivot, or -1           */
    long *nfev, *nstep, *naccept, *nreject;
    double *t_reached, *h_last;
    double *y_last;           /* n_points x (2 J + 4): the state at t_reached  */
    int *lane_of;             /* the lane each point ran in (diagnostics)      */
    /* batch counters */
    long batches;             /* iterations: evaluations of all K lanes        */
    long lane_evals;          /* lane evaluations that counted for a point     */
    void *state;              /* internal (ensemble_start)                     */
} ensemble_ctx;

/* The lane count K this module was compiled for. */
int ensemble_lanes(void);

/* Allocate the lanes and take the first points: 0, or ODE_BAD_INPUT / ODE_NO_MEMORY. */
int ensemble_start(ensemble_ctx *e);

/* Advance the lanes until every point is done (1) or, when max_iterations > 0,
 * until they have begun about max_iterations step attempts each (0: paused;
 * call again: the run goes on exactly as without the pause). */
int ensemble_advance(ensemble_ctx *e, long max_iterations);

/* Diagnostics: thread CPU seconds per iteration of n repeats of the lanes' pending
 * evaluations (what = 1: all of it, counted in batches; what = 0: only the kernel calls,
 * on the inputs last packed).  The pending requests get the same results again: call
 * it between ensemble_start and ensemble_free, the run is unchanged. */
double ensemble_cpu_evaluate(ensemble_ctx *e, long n, int what);

/* Release what ensemble_start allocated. */
void ensemble_free(ensemble_ctx *e);

#endif
