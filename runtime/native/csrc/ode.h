/*
 * ode.h - adaptive explicit Runge-Kutta integration (DOPRI5, DOP853) in C99.
 *
 * The time loop runs entirely in C so that a C right-hand side (generated
 * physics kernels) is never called back through Python.  The methods, step
 * size control and dense output follow
 *
 *   E. Hairer, S. P. Norsett, G. Wanner, "Solving Ordinary Differential
 *   Equations I: Nonstiff Problems", 2nd ed., Springer 1993,
 *   Sec. II.4 (step size control, starting step), II.5 (DOPRI5, DOP853),
 *   II.6 (dense output),
 *
 * and Hairer's Fortran codes DOPRI5 / DOP853.
 *
 * The implementation keeps no global state: it is reentrant and thread-safe
 * as long as the callbacks are.
 */
#ifndef ROTPLATE_ODE_H
#define ROTPLATE_ODE_H

#ifdef __cplusplus
extern "C" {
#endif

/* Right-hand side y' = f(t, y).  Writes dydt[0..n-1].
 * Returns 0 on success.  A positive code reports a failure at this trial
 * point (e.g. mass matrix not positive definite): the step is rejected and
 * retried with a smaller step, so the integration closes in on the point
 * where f stops being evaluable; if the step collapses there the run stops
 * with ODE_RHS_FAILED and stats->code = that code.  A negative code stops
 * the run at once (ODE_RHS_FAILED, stats->code = the code). */
typedef int (*ode_rhs)(void *ctx, double t, const double *y, double *dydt);

/* Called after every accepted step with the new state; a nonzero return
 * stops the run with ODE_CHECK_FAILED (stats->code = the return value). */
typedef int (*ode_check)(void *ctx, double t, const double *y);

enum ode_method { ODE_DOPRI5 = 0, ODE_DOP853 = 1 };

enum ode_status {
    ODE_OK = 0,
    ODE_RHS_FAILED = 1,     /* rhs returned nonzero (code in stats->code)    */
    ODE_NONFINITE = 2,      /* NaN/Inf in y or f that step reduction cannot  */
                            /* get rid of (or in the initial state)          */
    ODE_STEP_COLLAPSE = 3,  /* h < min_step_rel * (|t| + 1)                  */
    ODE_MAX_STEPS = 4,      /* more than max_steps step attempts in one call */
    ODE_CHECK_FAILED = 5,   /* check callback returned nonzero               */
    ODE_BAD_INPUT = 6,      /* invalid arguments (nothing was integrated)    */
    ODE_NO_MEMORY = 7,      /* workspace allocation failed                   */
    ODE_PAUSED = 8          /* pause_steps accepted steps done: resume with  */
                            /* opt->resume = 1 (not a failure)               */
};

typedef struct {
    int method;           /* enum ode_method                                 */
    double rtol, atol;    /* rtol >= 0, atol >= 0, not both zero             */
    double h0;            /* initial step; 0 = automatic (Hairer's hinit),   */
                          /* > 0 resumes with that step (e.g. stats->h)      */
    double max_step;      /* 0 = unlimited                                   */
    double min_step_rel;  /* step collapse threshold relative to the time    */
                          /* scale max(|t|, |t_end|), e.g. 1e-14; values     */
                          /* below 4*DBL_EPSILON are raised                  */
    long max_steps;       /* step attempts (accepted + rejected) per call;   */
                          /* <= 0 means 100000 (Hairer's default NMAX)       */
    long pause_steps;     /* > 0: return ODE_PAUSED after this many accepted */
                          /* steps of this call (0: never pause)             */
    int resume;           /* 1: continue a paused (or completed) call        */
                          /* exactly where it stopped: step size and step    */
                          /* controller memory from stats, f(t, y) from fsal */
                          /* (not re-evaluated), so a run split into pauses  */
                          /* is bit for bit the run in one call              */
    double *fsal;         /* NULL or n doubles: f(t, y) at the time reached  */
                          /* is written here on return, read on resume       */
    int n_err;            /* 0 < n_err < n: only y[0..n_err-1] enter the     */
                          /* error norm and the starting step; the rest are  */
                          /* quadratures (integrals of functions of the      */
                          /* state) that are integrated by the same steps    */
                          /* but do not steer them (0: every component)      */
} ode_options;

typedef struct {
    long nfev, nstep, naccept, nreject;  /* accumulated, never reset         */
    int status;           /* enum ode_status of the last call                */
    int code;             /* rhs or check code (ODE_RHS_FAILED/CHECK_FAILED) */
    double t;             /* time reached                                    */
    double h;             /* proposed next step size, so a chunked run can   */
                          /* resume with opt->h0 = stats->h                  */
    double facold;        /* step controller memory (Hairer's FACOLD)        */
    int reject;           /* 1 if the last step attempt was rejected         */
} ode_stats;

/* Integrate y' = f(t, y) from t0 through the output times
 * t_out[0..n_out-1] (non-decreasing, all >= t0), writing y at each output
 * time into y_out[k*n + i] using the method's dense output (DOPRI5: 4th
 * order, DOP853: 7th order continuous extension), so output times do not
 * restrict the step size; only the last output time is hit exactly.
 *
 * y (length n) is updated in place to the state at the time reached
 * (stats->t): on ODE_CHECK_FAILED that is the accepted state the check
 * rejected, on every other failure the last accepted state.  Rows are
 * written for exactly those output times <= stats->t, also on failure.
 * y_out may be NULL (nothing stored, no dense output work).  check may be
 * NULL.
 *
 * Returns the number of output rows written (0 for ODE_BAD_INPUT, -1 if
 * stats is NULL); stats->status says why the run stopped and stats->t when.
 * The counters in stats accumulate over calls. */
long ode_integrate(ode_rhs f, ode_check check, void *ctx, int n, double t0,
                   double *y, long n_out, const double *t_out, double *y_out,
                   const ode_options *opt, ode_stats *stats);

/* Static English text for a status code (never NULL). */
const char *ode_status_text(int status);

#ifdef __cplusplus
}
#endif

#endif /* ROTPLATE_ODE_H */
