/*
 * ode.c - adaptive explicit Runge-Kutta integrators DOPRI5 and DOP853.
 *
 * Reference for everything below (cited as [HNW]):
 *   E. Hairer, S. P. Norsett, G. Wanner, "Solving Ordinary Differential
 *   Equations I: Nonstiff Problems", 2nd revised ed., Springer 1993.
 *     Sec. II.4  automatic step size control, error norm (4.11), starting
 *                step size (the "hinit" algorithm)
 *     Sec. II.5  Table 5.2 (DOPRI5 = Dormand-Prince 5(4)), DOP853
 *     Sec. II.6  dense output (continuous Runge-Kutta methods)
 *     Sec. IV.2  PI step size control ("beta" stabilisation)
 *   and Hairer's Fortran codes DOPRI5 and DOP853 (same algorithms, same
 *   coefficients, same default constants).
 *
 * The DOP853 tables are the ones of Hairer's dop853.f, copied digit for
 * digit from scipy/integrate/_ivp/dop853_coefficients.py, which uses the
 * same 0-based stage numbering as this file:
 *   stages 0..11   the 12 stages of the basic step,
 *   stage  12      f(t+h, y_new) (row 12 of A are the weights b),
 *   stages 13..15  the three extra stages of the 7th-order dense output.
 *
 * No global mutable state: reentrant and thread-safe.
 */
#include "ode.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define MAX_STAGES 16       /* DOP853 with dense output */
#define MAX_DENSE 8         /* coefficient vectors of the DOP853 interpolant */
#define DEFAULT_MAX_STEPS 100000L

/* ======================================================================
 * DOPRI5: Dormand & Prince 5(4) [HNW Table II.5.2], dense output of order
 * 4 by Shampine (1986) as coded in Hairer's dopri5.f (subroutine CONTD5).
 * Stage 6 is evaluated at y_new (row 6 of A = b): first same as last.
 * ====================================================================== */
static const double dp5_c[7] = {
    0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0
};

static const double dp5_a[7][7] = {
    [1] = { 1.0 / 5.0 },
    [2] = { 3.0 / 40.0, 9.0 / 40.0 },
    [3] = { 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0 },
    [4] = { 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0,
            -212.0 / 729.0 },
    [5] = { 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
            -5103.0 / 18656.0 },
    /* b: the 5th-order solution */
    [6] = { 35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0,
            -2187.0 / 6784.0, 11.0 / 84.0 },
};

/* e = b - b_hat (b_hat: embedded 4th-order solution), Hairer's E1..E7. */
static const double dp5_e[7] = {
    71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0,
    -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0
};

/* Dense output, Hairer's D1..D7 (dopri5.f). */
static const double dp5_d[7] = {
    -12715105075.0 / 11282082432.0, 0.0, 87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0
};

/* ======================================================================
 * DOP853: Dormand & Prince 8(5,3) [HNW Sec. II.5, "DOP853"], with the
 * 7th-order dense output of Hairer's dop853.f.
 * ====================================================================== */
static const double dp8_c[16] = {
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
    1.0,  /* stage 12: f(t+h, y_new) */
    0.1,
    0.2,
    0.777777777777777777777777777778
};

static const double dp8_a[16][16] = {
    [1] = { [0] = 5.26001519587677318785587544488e-2 },
    [2] = { [0] = 1.97250569845378994544595329183e-2,
            [1] = 5.91751709536136983633785987549e-2 },
    [3] = { [0] = 2.95875854768068491816892993775e-2,
            [2] = 8.87627564304205475450678981324e-2 },
    [4] = { [0] = 2.41365134159266685502369798665e-1,
            [2] = -8.84549479328286085344864962717e-1,
            [3] = 9.24834003261792003115737966543e-1 },
    [5] = { [0] = 3.7037037037037037037037037037e-2,
            [3] = 1.70828608729473871279604482173e-1,
            [4] = 1.25467687566822425016691814123e-1 },
    [6] = { [0] = 3.7109375e-2,
            [3] = 1.70252211019544039314978060272e-1,
            [4] = 6.02165389804559606850219397283e-2,
            [5] = -1.7578125e-2 },
    [7] = { [0] = 3.70920001185047927108779319836e-2,
            [3] = 1.70383925712239993810214054705e-1,
            [4] = 1.07262030446373284651809199168e-1,
            [5] = -1.53194377486244017527936158236e-2,
            [6] = 8.27378916381402288758473766002e-3 },
    [8] = { [0] = 6.24110958716075717114429577812e-1,
            [3] = -3.36089262944694129406857109825,
            [4] = -8.68219346841726006818189891453e-1,
            [5] = 2.75920996994467083049415600797e1,
            [6] = 2.01540675504778934086186788979e1,
            [7] = -4.34898841810699588477366255144e1 },
    [9] = { [0] = 4.77662536438264365890433908527e-1,
            [3] = -2.48811461997166764192642586468,
            [4] = -5.90290826836842996371446475743e-1,
            [5] = 2.12300514481811942347288949897e1,
            [6] = 1.52792336328824235832596922938e1,
            [7] = -3.32882109689848629194453265587e1,
            [8] = -2.03312017085086261358222928593e-2 },
    [10] = { [0] = -9.3714243008598732571704021658e-1,
             [3] = 5.18637242884406370830023853209,
             [4] = 1.09143734899672957818500254654,
             [5] = -8.14978701074692612513997267357,
             [6] = -1.85200656599969598641566180701e1,
             [7] = 2.27394870993505042818970056734e1,
             [8] = 2.49360555267965238987089396762,
             [9] = -3.0467644718982195003823669022 },
    [11] = { [0] = 2.27331014751653820792359768449,
             [3] = -1.05344954667372501984066689879e1,
             [4] = -2.00087205822486249909675718444,
             [5] = -1.79589318631187989172765950534e1,
             [6] = 2.79488845294199600508499808837e1,
             [7] = -2.85899827713502369474065508674,
             [8] = -8.87285693353062954433549289258,
             [9] = 1.23605671757943030647266201528e1,
             [10] = 6.43392746015763530355970484046e-1 },
    /* b: the 8th-order solution */
    [12] = { [0] = 5.42937341165687622380535766363e-2,
             [5] = 4.45031289275240888144113950566,
             [6] = 1.89151789931450038304281599044,
             [7] = -5.8012039600105847814672114227,
             [8] = 3.1116436695781989440891606237e-1,
             [9] = -1.52160949662516078556178806805e-1,
             [10] = 2.01365400804030348374776537501e-1,
             [11] = 4.47106157277725905176885569043e-2 },
    /* extra stages for dense output */
    [13] = { [0] = 5.61675022830479523392909219681e-2,
             [6] = 2.53500210216624811088794765333e-1,
             [7] = -2.46239037470802489917441475441e-1,
             [8] = -1.24191423263816360469010140626e-1,
             [9] = 1.5329179827876569731206322685e-1,
             [10] = 8.20105229563468988491666602057e-3,
             [11] = 7.56789766054569976138603589584e-3,
             [12] = -8.298e-3 },
    [14] = { [0] = 3.18346481635021405060768473261e-2,
             [5] = 2.83009096723667755288322961402e-2,
             [6] = 5.35419883074385676223797384372e-2,
             [7] = -5.49237485713909884646569340306e-2,
             [10] = -1.08347328697249322858509316994e-4,
             [11] = 3.82571090835658412954920192323e-4,
             [12] = -3.40465008687404560802977114492e-4,
             [13] = 1.41312443674632500278074618366e-1 },
    [15] = { [0] = -4.28896301583791923408573538692e-1,
             [5] = -4.69762141536116384314449447206,
             [6] = 7.68342119606259904184240953878,
             [7] = 4.06898981839711007970213554331,
             [8] = 3.56727187455281109270669543021e-1,
             [12] = -1.39902416515901462129418009734e-3,
             [13] = 2.9475147891527723389556272149,
             [14] = -9.15095847217987001081870187138 },
};

/* 5th-order error estimator, Hairer's ER1, ER6..ER12. */
static const double dp8_e5[12] = {
    [0] = 0.1312004499419488073250102996e-1,
    [5] = -0.1225156446376204440720569753e+1,
    [6] = -0.4957589496572501915214079952,
    [7] = 0.1664377182454986536961530415e+1,
    [8] = -0.3503288487499736816886487290,
    [9] = 0.3341791187130174790297318841,
    [10] = 0.8192320648511571246570742613e-1,
    [11] = -0.2235530786388629525884427845e-1,
};

/* 3rd-order error estimator b - bhh, Hairer's BHH1, BHH2, BHH3. */
static const double dp8_bhh[3] = {
    0.244094488188976377952755905512,      /* stage 0  */
    0.733846688281611857341361741547,      /* stage 8  */
    0.220588235294117647058823529412e-1    /* stage 11 */
};

/* Dense output, Hairer's D4*, D5*, D6*, D7* (rows of rcont5..rcont8). */
static const double dp8_d[4][16] = {
    { [0] = -0.84289382761090128651353491142e+1,
      [5] = 0.56671495351937776962531783590,
      [6] = -0.30689499459498916912797304727e+1,
      [7] = 0.23846676565120698287728149680e+1,
      [8] = 0.21170345824450282767155149946e+1,
      [9] = -0.87139158377797299206789907490,
      [10] = 0.22404374302607882758541771650e+1,
      [11] = 0.63157877876946881815570249290,
      [12] = -0.88990336451333310820698117400e-1,
      [13] = 0.18148505520854727256656404962e+2,
      [14] = -0.91946323924783554000451984436e+1,
      [15] = -0.44360363875948939664310572000e+1 },
    { [0] = 0.10427508642579134603413151009e+2,
      [5] = 0.24228349177525818288430175319e+3,
      [6] = 0.16520045171727028198505394887e+3,
      [7] = -0.37454675472269020279518312152e+3,
      [8] = -0.22113666853125306036270938578e+2,
      [9] = 0.77334326684722638389603898808e+1,
      [10] = -0.30674084731089398182061213626e+2,
      [11] = -0.93321305264302278729567221706e+1,
      [12] = 0.15697238121770843886131091075e+2,
      [13] = -0.31139403219565177677282850411e+2,
      [14] = -0.93529243588444783865713862664e+1,
      [15] = 0.35816841486394083752465898540e+2 },
    { [0] = 0.19985053242002433820987653617e+2,
      [5] = -0.38703730874935176555105901742e+3,
      [6] = -0.18917813819516756882830838328e+3,
      [7] = 0.52780815920542364900561016686e+3,
      [8] = -0.11573902539959630126141871134e+2,
      [9] = 0.68812326946963000169666922661e+1,
      [10] = -0.10006050966910838403183860980e+1,
      [11] = 0.77771377980534432092869265740,
      [12] = -0.27782057523535084065932004339e+1,
      [13] = -0.60196695231264120758267380846e+2,
      [14] = 0.84320405506677161018159903784e+2,
      [15] = 0.11992291136182789328035130030e+2 },
    { [0] = -0.25693933462703749003312586129e+2,
      [5] = -0.15418974869023643374053993627e+3,
      [6] = -0.23152937917604549567536039109e+3,
      [7] = 0.35763911791061412378285349910e+3,
      [8] = 0.93405324183624310003907691704e+2,
      [9] = -0.37458323136451633156875139351e+2,
      [10] = 0.10409964950896230045147246184e+3,
      [11] = 0.29840293426660503123344363579e+2,
      [12] = -0.43533456590011143754432175058e+2,
      [13] = 0.96324553959188282948394950600e+2,
      [14] = -0.39177261675615439165231486172e+2,
      [15] = -0.14972683625798562581422125276e+3 },
};

/* ======================================================================
 * Method descriptions
 * ====================================================================== */
typedef struct {
    int s;          /* stages 0..s-1 form the step; row s of a = weights b, */
                    /* stage s = f(t+h, y_new) (FSAL)                       */
    int s_total;    /* stages including the extra dense-output ones         */
    int n_dense;    /* interpolant coefficient vectors incl. y_old          */
    int fsal_in_error;  /* stage s is needed by the error estimate          */
    const double *c;
    const double *a;    /* row-major, row length lda                        */
    int lda;
    /* step size control, Hairer's defaults [HNW II.4, IV.2] */
    double safe, facmin, facmax, beta;
    double expo1;   /* exponent on err: 1/(q+1) - beta*(...) as in Hairer   */
    int iord;       /* order used by the starting step algorithm            */
} rk_method;

static const rk_method method_dopri5 = {
    .s = 6, .s_total = 7, .n_dense = 5, .fsal_in_error = 1,
    .c = dp5_c, .a = &dp5_a[0][0], .lda = 7,
    .safe = 0.9, .facmin = 0.2, .facmax = 10.0, .beta = 0.04,
    .expo1 = 0.2 - 0.04 * 0.75,
    .iord = 5,
};

static const rk_method method_dop853 = {
    .s = 12, .s_total = 16, .n_dense = 8, .fsal_in_error = 0,
    .c = dp8_c, .a = &dp8_a[0][0], .lda = 16,
    .safe = 0.9, .facmin = 0.333, .facmax = 6.0, .beta = 0.0,
    .expo1 = 1.0 / 8.0 - 0.0 * 0.2,
    .iord = 8,
};

/* ======================================================================
 * Small helpers
 * ====================================================================== */
enum { EV_OK = 0, EV_RHS = 1, EV_NONFINITE = 2 };

typedef struct {
    ode_rhs f;
    void *ctx;
    int n;
    ode_stats *st;
    int code;       /* last nonzero rhs return value */
} rhs_caller;

static int all_finite(int n, const double *v)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

/* dydt = f(t, y); counts the evaluation and classifies the outcome. */
static int call_rhs(rhs_caller *rc, double t, const double *y, double *dydt)
{
    rc->st->nfev++;
    int code = rc->f(rc->ctx, t, y, dydt);
    if (code != 0) {
        rc->code = code;
        return EV_RHS;
    }
    return all_finite(rc->n, dydt) ? EV_OK : EV_NONFINITE;
}

/* out = y + h * sum_{j<s} a[j] k[j] (zero coefficients skipped). */
static void rk_combine(int n, const double *y, double h, const double *a,
                       int s, double *const *k, double *out)
{
    memcpy(out, y, (size_t)n * sizeof *out);
    for (int j = 0; j < s; j++) {
        if (a[j] == 0.0)
            continue;
        const double ha = h * a[j];
        const double *kj = k[j];
        for (int i = 0; i < n; i++)
            out[i] += ha * kj[i];
    }
}

/* Stages first..last-1: k_s = f(t + c_s h, y + h sum_{j<s} a_sj k_j).
 * Stages with c_s = 1 are evaluated at t_new exactly. */
static int rk_stages(const rk_method *m, rhs_caller *rc, double t, double h,
                     double t_new, const double *y, double *const *k,
                     int first, int last, double *ytmp)
{
    for (int s = first; s < last; s++) {
        rk_combine(rc->n, y, h, m->a + (size_t)s * (size_t)m->lda, s, k, ytmp);
        if (!all_finite(rc->n, ytmp))
            return EV_NONFINITE;
        const double ts = (m->c[s] == 1.0) ? t_new : t + m->c[s] * h;
        int r = call_rhs(rc, ts, ytmp, k[s]);
        if (r != EV_OK)
            return r;
    }
    return EV_OK;
}

/* Error scale [HNW (4.10)]: sk = atol + rtol * max(|y|, |y_new|). */
static double err_scale(double atol, double rtol, double y, double ynew)
{
    double sk = atol + rtol * fmax(fabs(y), fabs(ynew));
    return sk > 0.0 ? sk : DBL_MIN;
}

/* DOPRI5 error norm: RMS of h * sum_j e_j k_j / sk  [HNW (4.11)]. */
static double error_dopri5(int n, double h, const double *y,
                           const double *ynew, double *const *k,
                           double rtol, double atol)
{
    double sum = 0.0;
    for (int i = 0; i < n; i++) {
        double e = 0.0;
        for (int j = 0; j < 7; j++)
            e += dp5_e[j] * k[j][i];
        e *= h / err_scale(atol, rtol, y[i], ynew[i]);
        sum += e * e;
    }
    return sqrt(sum / n);
}

/* The last step of error_dop853 below, from its two sums of squares; shared with
 * the ensemble driver (ensemble.c), which forms the sums four components at a time. */
static double error_dop853_norm(int n, double h, double sum5, double sum3)
{
    double deno = sum5 + 0.01 * sum3;
    if (deno <= 0.0)
        deno = 1.0;
    return fabs(h) * sum5 * sqrt(1.0 / (n * deno));
}

/* DOP853 error norm: the 5th-order estimate err5 corrected with the
 * 3rd-order estimate err3 as in Hairer's dop853.f [HNW II.5]:
 *   err = |h| * ||err5||^2 / sqrt(n * (||err5||^2 + 0.01 ||err3||^2)),
 * with ||.||^2 the sum of squares of the scaled components. */
static double error_dop853(int n, double h, const double *y,
                           const double *ynew, double *const *k,
                           double rtol, double atol)
{
    const double *b = dp8_a[12];
    double sum5 = 0.0, sum3 = 0.0;
    for (int i = 0; i < n; i++) {
        double e5 = 0.0, bk = 0.0;
        for (int j = 0; j < 12; j++) {
            e5 += dp8_e5[j] * k[j][i];
            bk += b[j] * k[j][i];
        }
        double e3 = bk - dp8_bhh[0] * k[0][i] - dp8_bhh[1] * k[8][i]
                    - dp8_bhh[2] * k[11][i];
        const double sk = err_scale(atol, rtol, y[i], ynew[i]);
        e5 /= sk;
        e3 /= sk;
        sum5 += e5 * e5;
        sum3 += e3 * e3;
    }
    return error_dop853_norm(n, h, sum5, sum3);
}

/* Coefficients rc[1..n_dense-1] of the continuous extension on the step
 * [t, t+h] (rc[0] is y_old itself), Hairer's CONTD5 / CONTD8 form:
 *   y(t + theta h) = y + theta (rc1 + (1-theta) (rc2 + theta (rc3
 *                    + (1-theta) (rc4 + ...)))).
 * k[0] = f(t, y), k[s] = f(t+h, y_new).  For DOP853 the three extra
 * stages are computed here. */
static int dense_prepare(const rk_method *m, rhs_caller *rc, double t,
                         double h, double t_new, const double *y,
                         const double *ynew, double *const *k,
                         double *ytmp, double *const *rcont)
{
    const int n = rc->n;
    const double *fnew = k[m->s];
    const double *d[4];
    int nd;

    if (m == &method_dop853) {
        int r = rk_stages(m, rc, t, h, t_new, y, k, 13, 16, ytmp);
        if (r != EV_OK)
            return r;
        for (int q = 0; q < 4; q++)
            d[q] = dp8_d[q];
        nd = 4;
    } else {
        d[0] = dp5_d;
        nd = 1;
    }
    for (int i = 0; i < n; i++) {
        const double ydiff = ynew[i] - y[i];
        const double bspl = h * k[0][i] - ydiff;
        rcont[1][i] = ydiff;
        rcont[2][i] = bspl;
        rcont[3][i] = ydiff - h * fnew[i] - bspl;
    }
    for (int q = 0; q < nd; q++) {
        double *out = rcont[4 + q];
        memset(out, 0, (size_t)n * sizeof *out);
        for (int j = 0; j < m->s_total; j++) {
            if (d[q][j] == 0.0)
                continue;
            const double hd = h * d[q][j];
            for (int i = 0; i < n; i++)
                out[i] += hd * k[j][i];
        }
    }
    return EV_OK;
}

/* Evaluate the continuous extension at theta in [0, 1]. */
static void dense_eval(int n, int n_dense, double theta, const double *y,
                       double *const *rcont, double *out)
{
    const double theta1 = 1.0 - theta;
    for (int i = 0; i < n; i++) {
        double v = rcont[n_dense - 1][i];
        for (int r = n_dense - 2; r >= 1; r--)
            v = rcont[r][i] + ((r & 1) ? theta1 : theta) * v;
        out[i] = y[i] + theta * v;
    }
}

/* The two halves of the starting step below, shared with the ensemble driver
 * (ensemble.c), which runs them for each lane between its evaluations.
 * h0 = 0.01 ||y0|| / ||f0|| (1e-6 if either is tiny); *d1 = ||f0||. */
static double starting_step_h0(int ne, double atol, double rtol, const double *y0, const double *f0,
                               double *d1)
{
    double d0 = 0.0, s1 = 0.0;
    for (int i = 0; i < ne; i++) {
        const double sk = err_scale(atol, rtol, y0[i], 0.0);
        d0 += (y0[i] / sk) * (y0[i] / sk);
        s1 += (f0[i] / sk) * (f0[i] / sk);
    }
    d0 = sqrt(d0 / ne);
    *d1 = sqrt(s1 / ne);
    return (d0 < 1e-5 || *d1 < 1e-5) ? 1e-6 : 0.01 * d0 / *d1;
}

/* min(100 h, h1) from the Euler trial f1 = f(t0 + h, y0 + h f0): ||y''|| ~ ||f1 - f0|| / h,
 * h1 = (0.01 / max(||f0||, ||y''||))^(1/iord). */
static double starting_step_h1(const rk_method *m, int ne, double atol, double rtol, const double *y0,
                               const double *f0, const double *f1, double h, double d1)
{
    double d2 = 0.0;
    for (int i = 0; i < ne; i++) {
        const double e = (f1[i] - f0[i]) / err_scale(atol, rtol, y0[i], 0.0);
        d2 += e * e;
    }
    d2 = sqrt(d2 / ne) / h;

    const double der12 = fmax(d1, d2);
    const double h1 = (der12 <= 1e-15) ? fmax(1e-6, h * 1e-3)
                                       : pow(0.01 / der12, 1.0 / m->iord);
    return fmin(100.0 * h, h1);
}

/* Starting step size [HNW II.4, "Starting Step Size"], with the RMS norm of
 * (4.11) and sk = atol + rtol |y0|:
 *   h0 = 0.01 ||y0|| / ||f0||  (1e-6 if either is tiny),
 *   explicit Euler step to estimate ||y''||,
 *   h1 = (0.01 / max(||f0||, ||y''||))^(1/iord),  h = min(100 h0, h1, hmax).
 * If the Euler trial point cannot be evaluated, h0 is cut by 10 (a few
 * times).  The norms run over the ne components that steer the step
 * (opt->n_err).  Returns a negative value if the rhs asked to stop at once. */
static double initial_step(const rk_method *m, rhs_caller *rc, int ne, double t0,
                           const double *y0, const double *f0, double hmax,
                           double rtol, double atol, double *y1, double *f1)
{
    const int n = rc->n;
    double d1;
    double h = fmin(starting_step_h0(ne, atol, rtol, y0, f0, &d1), hmax);

    int r = EV_NONFINITE;
    for (int attempt = 0; attempt < 8; attempt++) {
        for (int i = 0; i < n; i++)
            y1[i] = y0[i] + h * f0[i];
        r = all_finite(n, y1) ? call_rhs(rc, t0 + h, y1, f1) : EV_NONFINITE;
        if (r == EV_OK)
            break;
        if (r == EV_RHS && rc->code < 0)
            return -1.0;
        h *= 0.1;
    }
    if (r != EV_OK)
        return h;   /* let the step size control deal with it */

    return fmin(starting_step_h1(m, ne, atol, rtol, y0, f0, f1, h, d1), hmax);
}

static int valid_input(ode_rhs f, int n, double t0, const double *y,
                       long n_out, const double *t_out,
                       const ode_options *opt)
{
    if (!f || !y || !opt || n <= 0 || n_out < 0 || (n_out > 0 && !t_out))
        return 0;
    if (opt->method != ODE_DOPRI5 && opt->method != ODE_DOP853)
        return 0;
    if (!isfinite(opt->rtol) || !isfinite(opt->atol) || opt->rtol < 0.0
        || opt->atol < 0.0 || opt->rtol + opt->atol <= 0.0)
        return 0;
    if (!(opt->h0 >= 0.0) || !isfinite(opt->h0) || !(opt->max_step >= 0.0)
        || !(opt->min_step_rel >= 0.0) || !isfinite(opt->min_step_rel)
        || opt->pause_steps < 0 || (opt->resume && !opt->fsal))
        return 0;
    if (!isfinite(t0))
        return 0;
    double prev = t0;
    for (long k = 0; k < n_out; k++) {
        if (!isfinite(t_out[k]) || t_out[k] < prev)
            return 0;
        prev = t_out[k];
    }
    return 1;
}

/* ======================================================================
 * The driver
 * ====================================================================== */
long ode_integrate(ode_rhs f, ode_check check, void *ctx, int n, double t0,
                   double *y, long n_out, const double *t_out, double *y_out,
                   const ode_options *opt, ode_stats *stats)
{
    if (!stats)
        return -1;
    const int resume = opt && opt->resume;
    const double h_resume = stats->h, facold_resume = stats->facold;
    const int reject_resume = stats->reject;
    stats->status = ODE_OK;
    stats->code = 0;
    stats->t = t0;
    if (!resume) {
        stats->h = opt ? opt->h0 : 0.0;
        stats->facold = 1e-4;
        stats->reject = 0;
    }
    if (!valid_input(f, n, t0, y, n_out, t_out, opt)
        || (resume && !(h_resume > 0.0 && isfinite(h_resume)))) {
        stats->status = ODE_BAD_INPUT;
        return 0;
    }
    if (!all_finite(n, y)) {
        stats->status = ODE_NONFINITE;
        return 0;
    }

    const rk_method *m = (opt->method == ODE_DOP853) ? &method_dop853
                                                     : &method_dopri5;
    const size_t nn = (size_t)n;
    const double rtol = opt->rtol, atol = opt->atol;
    const double hmax = (opt->max_step > 0.0) ? opt->max_step : INFINITY;
    const double min_rel = fmax(opt->min_step_rel, 4.0 * DBL_EPSILON);
    const long max_steps = (opt->max_steps > 0) ? opt->max_steps
                                                : DEFAULT_MAX_STEPS;

    /* Rows at t0 need no integration. */
    long nrow = 0;
    while (nrow < n_out && t_out[nrow] <= t0) {
        if (y_out)
            memcpy(y_out + (size_t)nrow * nn, y, nn * sizeof *y);
        nrow++;
    }
    if (nrow == n_out)
        return nrow;
    const double t_end = t_out[n_out - 1];

    /* Workspace: stages, stage input, y_new, interpolant coefficients. */
    const int nwork = m->s_total + 2 + (m->n_dense - 1);
    double *work = malloc(nn * (size_t)nwork * sizeof *work);
    if (!work) {
        stats->status = ODE_NO_MEMORY;
        return nrow;
    }
    double *k[MAX_STAGES];
    for (int j = 0; j < m->s_total; j++)
        k[j] = work + (size_t)j * nn;
    double *ytmp = work + (size_t)m->s_total * nn;
    double *ynew = ytmp + nn;
    double *rcont[MAX_DENSE];   /* rcont[0] would be y_old: y itself */
    rcont[0] = NULL;
    for (int q = 1; q < m->n_dense; q++)
        rcont[q] = ynew + (size_t)q * nn;

    rhs_caller rc = { f, ctx, n, stats, 0 };
    /* components that steer the step size (the rest are quadratures) */
    const int ne = (opt->n_err > 0 && opt->n_err < n) ? opt->n_err : n;
    enum { FAIL_NONE, FAIL_ERROR, FAIL_RHS, FAIL_NONFINITE } fail = FAIL_NONE;
    double t = t0;
    double h = resume ? h_resume : opt->h0;
    double facold = resume ? facold_resume : 1e-4;  /* PI controller memory, Hairer's FACOLD */
    int reject = resume ? reject_resume : 0;

    /* k[0] = f(t0, y0); FSAL keeps k[0] = f(t, y) from then on.  A resumed
     * call takes it from opt->fsal: the same bits, no extra evaluation. */
    int r = EV_OK;
    if (resume)
        memcpy(k[0], opt->fsal, nn * sizeof *y);
    else
        r = call_rhs(&rc, t, y, k[0]);
    if (r != EV_OK) {
        stats->status = (r == EV_RHS) ? ODE_RHS_FAILED : ODE_NONFINITE;
        stats->code = (r == EV_RHS) ? rc.code : 0;
        goto done;
    }

    if (h <= 0.0) {
        h = initial_step(m, &rc, ne, t, y, k[0], fmin(hmax, t_end - t0), rtol,
                         atol, ytmp, k[1]);
        if (h < 0.0) {
            stats->status = ODE_RHS_FAILED;
            stats->code = rc.code;
            h = 0.0;
            goto done;
        }
    }
    h = fmin(h, hmax);

    const double facc1 = 1.0 / m->facmin, facc2 = 1.0 / m->facmax;
    long steps = 0, accepted = 0;
    const double t_scale = fmax(fabs(t0), fabs(t_end));

    for (;;) {
        if (steps >= max_steps) {
            stats->status = ODE_MAX_STEPS;
            break;
        }
        if (h < min_rel * fmax(fabs(t), t_scale)) {
            /* Report the reason the step kept being cut. */
            stats->status = (fail == FAIL_RHS)         ? ODE_RHS_FAILED
                            : (fail == FAIL_NONFINITE) ? ODE_NONFINITE
                                                       : ODE_STEP_COLLAPSE;
            if (fail == FAIL_RHS)
                stats->code = rc.code;
            break;
        }

        /* Hit t_end exactly; stretch by up to 1% rather than leave a
         * sliver (Hairer's rule). */
        const double h_want = h;
        int last = 0;
        if (t + 1.01 * h >= t_end) {
            h = t_end - t;
            last = 1;
        }
        const double t_new = last ? t_end : t + h;
        steps++;
        stats->nstep++;

        /* The step: stages, y_new = y + h sum b_j k_j, error estimate,
         * f(t_new, y_new), and, if an output time lies inside the step,
         * the interpolant.  Any failure on the way rejects the step. */
        double err = INFINITY;
        r = rk_stages(m, &rc, t, h, t_new, y, k, 1, m->s, ytmp);
        if (r == EV_OK) {
            const double *b = m->a + (size_t)m->s * (size_t)m->lda;
            rk_combine(n, y, h, b, m->s, k, ynew);
            if (!all_finite(n, ynew))
                r = EV_NONFINITE;
        }
        if (r == EV_OK && m->fsal_in_error)
            r = call_rhs(&rc, t_new, ynew, k[m->s]);
        if (r == EV_OK) {
            err = (m == &method_dop853)
                      ? error_dop853(ne, h, y, ynew, k, rtol, atol)
                      : error_dopri5(ne, h, y, ynew, k, rtol, atol);
            if (!(err <= DBL_MAX))
                err = INFINITY;   /* overflow in the estimate: reject */
        }
        const int need_dense =
            y_out && nrow < n_out && t_out[nrow] < t_new;
        if (r == EV_OK && err <= 1.0 && !m->fsal_in_error)
            r = call_rhs(&rc, t_new, ynew, k[m->s]);
        if (r == EV_OK && err <= 1.0 && need_dense)
            r = dense_prepare(m, &rc, t, h, t_new, y, ynew, k, ytmp, rcont);
        if (r == EV_RHS && rc.code < 0) {
            stats->status = ODE_RHS_FAILED;
            stats->code = rc.code;
            break;
        }

        if (r != EV_OK || !(err <= 1.0)) {
            /* Rejected [HNW II.4]: h_new = h / min(1/facmin, err^expo1/safe).
             * Failed evaluations count as err = inf, i.e. h *= facmin. */
            fail = (r == EV_RHS)         ? FAIL_RHS
                   : (r == EV_NONFINITE) ? FAIL_NONFINITE
                                         : FAIL_ERROR;
            const double fac11 = pow(err, m->expo1);
            h = h / fmin(facc1, fac11 / m->safe);
            reject = 1;
            stats->nreject++;
            continue;
        }

        /* Accepted.  PI control [HNW IV.2, (2.43c)] as in Hairer's codes:
         *   fac = err^expo1 / facold^beta,  h_new = h / fac clamped so that
         *   facmin <= h_new/h <= facmax;  no growth right after a reject. */
        const double fac11 = pow(err, m->expo1);
        double fac = fac11 / pow(facold, m->beta) / m->safe;
        const int growth_capped = !(fac > facc2);
        fac = fmax(facc2, fmin(facc1, fac));
        double hnew = fmin(h / fac, hmax);
        if (reject)
            hnew = fmin(hnew, h);
        facold = fmax(err, 1e-4);
        reject = 0;
        fail = FAIL_NONE;
        stats->naccept++;

        /* Output rows in (t, t_new]. */
        while (nrow < n_out && t_out[nrow] <= t_new) {
            if (y_out) {
                double *row = y_out + (size_t)nrow * nn;
                if (t_out[nrow] == t_new)
                    memcpy(row, ynew, nn * sizeof *row);
                else
                    dense_eval(n, m->n_dense, (t_out[nrow] - t) / h, y,
                               rcont, row);
            }
            nrow++;
        }

        /* Commit: y <- y_new, k[0] <- f(t_new, y_new) (FSAL). */
        memcpy(y, ynew, nn * sizeof *y);
        double *tmp = k[0];
        k[0] = k[m->s];
        k[m->s] = tmp;
        t = t_new;

        /* A shortened last step says little about the step the solution
         * allows: if growth was capped, keep the step the controller had
         * asked for, so that a resumed run starts at full speed. */
        if (last && h < h_want && growth_capped)
            hnew = fmax(hnew, fmin(h_want, hmax));
        h = hnew;

        if (check) {
            const int c = check(ctx, t, y);
            if (c != 0) {
                stats->status = ODE_CHECK_FAILED;
                stats->code = c;
                break;
            }
        }
        if (last)
            break;   /* status stays ODE_OK */
        if (opt->pause_steps > 0 && ++accepted >= opt->pause_steps) {
            stats->status = ODE_PAUSED;
            break;
        }
    }

done:
    stats->t = t;
    stats->h = h;
    stats->facold = facold;
    stats->reject = reject;
    if (opt->fsal)
        memcpy(opt->fsal, k[0], nn * sizeof *y);
    free(work);
    return nrow;
}

const char *ode_status_text(int status)
{
    switch (status) {
    case ODE_OK:            return "ok";
    case ODE_RHS_FAILED:    return "right-hand side failed";
    case ODE_NONFINITE:     return "non-finite state or derivative";
    case ODE_STEP_COLLAPSE: return "step size collapsed";
    case ODE_MAX_STEPS:     return "maximum number of steps exceeded";
    case ODE_CHECK_FAILED:  return "check callback stopped the run";
    case ODE_BAD_INPUT:     return "invalid input";
    case ODE_NO_MEMORY:     return "out of memory";
    case ODE_PAUSED:        return "paused";
    default:                return "unknown status";
    }
}
