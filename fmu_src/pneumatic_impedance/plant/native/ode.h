/* Error-controlled Dormand-Prince 5(4) integration with event location: mirrors ode.py
 * (dopri_step, error_norm, integrate, _locate) for the plant's four integrated states. */
#ifndef PLANT_ODE_H
#define PLANT_ODE_H

#include "pymath.h"
#include "system.h"

#define ODE_MAX_EVENTS 8  /* event functions at most */

/* Dormand-Prince coefficients (Hairer, Norsett & Wanner, Solving ODEs I, table 5.2) */
static const double C2 = 1.0 / 5, C3 = 3.0 / 10, C4 = 4.0 / 5, C5 = 8.0 / 9;
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561, A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247, A64 = 49.0 / 176,
                    A65 = -5103.0 / 18656;
static const double B1 = 35.0 / 384, B3 = 500.0 / 1113, B4 = 125.0 / 192, B5 = -2187.0 / 6784, B6 = 11.0 / 84;
static const double E1 = 71.0 / 57600, E3 = -71.0 / 16695, E4 = 71.0 / 1920, E5 = -17253.0 / 339200,
                    E6 = 22.0 / 525, E7 = -1.0 / 40;

/* The step-size control: ode.py's constants of the same names, explained there */
static const double STEP_SAFETY = 0.9, STEP_EXPONENT = -0.2, STEP_MIN_FACTOR = 0.2, STEP_MAX_FACTOR = 5.0,
                    STEP_FAILED_ERROR_NORM = 1e10, STEP_END_SLACK = 1e-12;

typedef struct {
    double t, y[PLANT_N], h_next;
    int event;          /* index of the event that fired, -1: t_end reached */
    double dydt[PLANT_N];     /* f(t_end, y) when t_end was reached */
} OdeResult;

/* StepBudget */
typedef struct { double left; const char *subject; } StepBudget;

static void budget_spend(Raise *r, StepBudget *b, double t, double h)
{
    b->left -= 1;
    if (b->left < 0) {
        char bt[40], bh[40];
        py_raise(r, PY_TOO_MANY_STEPS, "the internal step budget ran out at t = %s s (step size %s s): "
                 "%s is too stiff for these parameters", py_fmt(bt, sizeof bt, "%.9g", t),
                 py_fmt(bh, sizeof bh, "%.3g", h), b->subject);
    }
}

/* dopri_step: one step of size h from t; y_new, k7 = f(t_new, y_new), error vector */
static void dopri_step(Raise *r, struct System *sys, double t, const double *y, const double *k1, double h,
                       double t_end, double *y_new, double *k7, double *err)
{
    double k2[PLANT_N], k3[PLANT_N], k4[PLANT_N], k5[PLANT_N], k6[PLANT_N], s[PLANT_N];
    int i;
    for (i = 0; i < PLANT_N; i++) s[i] = y[i] + h * A21 * k1[i];
    rhs(r, sys, t + C2 * h, s, k2);
    for (i = 0; i < PLANT_N; i++) s[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
    rhs(r, sys, t + C3 * h, s, k3);
    for (i = 0; i < PLANT_N; i++) s[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    rhs(r, sys, t + C4 * h, s, k4);
    for (i = 0; i < PLANT_N; i++) s[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    rhs(r, sys, t + C5 * h, s, k5);
    for (i = 0; i < PLANT_N; i++)
        s[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
    rhs(r, sys, t_end, s, k6);
    for (i = 0; i < PLANT_N; i++) y_new[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
    rhs(r, sys, t_end, y_new, k7);
    for (i = 0; i < PLANT_N; i++)
        err[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
}

/* error_norm: Hairer's RMS norm of the local error, scaled by atol + rtol |y| */
static double error_norm(Raise *r, const double *err, const double *y0, const double *y1, double rtol,
                         const double *atol)
{
    double s = 0.0;
    int i;
    for (i = 0; i < PLANT_N; i++) {
        double sc = atol[i] + rtol * py_max(py_abs(y0[i]), py_abs(y1[i]));
        s += py_pow(r, err[i] / sc, 2.0);
    }
    return py_sqrt(r, s / PLANT_N);
}

/* _locate: Illinois regula falsi on the step length; tau just past the root, y(tau) */
static double locate(Raise *r, struct System *sys, int ev, double t0, const double *y0, const double *k1,
                     double h, double g0, double g1, const double *y1, double tol, double *y_hi)
{
    double lo = 0.0, hi = h, g_lo = g0, g_hi = g1;
    double y_tau[PLANT_N], k7[PLANT_N], err[PLANT_N];
    int side = 0, it, i;
    for (i = 0; i < PLANT_N; i++) y_hi[i] = y1[i];
    for (it = 0; it < 60; it++) {
        double tau, g_tau;
        if (hi - lo <= tol)
            break;
        tau = g_hi != g_lo ? hi - g_hi * (hi - lo) / (g_hi - g_lo) : 0.5 * (lo + hi);
        if (!(lo < tau && tau < hi))
            tau = 0.5 * (lo + hi);
        dopri_step(r, sys, t0, y0, k1, tau, t0 + tau, y_tau, k7, err);
        g_tau = event(sys, ev, y_tau);
        if (g_tau != 0.0 && (g_tau > 0.0) == (g0 > 0.0)) {
            lo = tau;
            g_lo = g_tau;
            if (side == -1)
                g_hi *= 0.5;
            side = -1;
        } else {
            hi = tau;
            g_hi = g_tau;
            for (i = 0; i < PLANT_N; i++) y_hi[i] = y_tau[i];
            if (side == 1)
                g_lo *= 0.5;
            side = 1;
        }
    }
    return hi;
}

/* The "try" of integrate: the error norm of a trial step, or infinity where a stage raised
 * a FloatingPointError (it left the physical states, e.g. a negative volume); any other
 * exception goes on up. */
static double trial_step(Raise *r, struct System *sys, double t, const double *y, const double *k1, double h,
                         double t_new, double rtol, const double *atol, double *y_new, double *k7, double *err)
{
    jmp_buf here, *outer = r->handler;
    double en;
    r->handler = &here;
    if (setjmp(here) != 0) {
        r->handler = outer;
        if (r->kind != PY_FLOATING_POINT_ERROR)
            longjmp(*outer, 1);
        return INFINITY;
    }
    dopri_step(r, sys, t, y, k1, h, t_new, y_new, k7, err);
    en = error_norm(r, err, y, y_new, rtol, atol);
    r->handler = outer;
    return en;
}

/* integrate: from t to t_end or to the first of n_events events; dydt_in: f(t, y) or NULL */
static void integrate(Raise *r, struct System *sys, double t, const double *y_in, double t_end, double h,
                      double rtol, const double *atol, double h_max, int n_events, double event_tol,
                      double h_min, StepBudget *budget, const double *dydt_in, OdeResult *res)
{
    double y[PLANT_N], k1[PLANT_N], y_new[PLANT_N], k7[PLANT_N], err[PLANT_N], g_old[ODE_MAX_EVENTS];
    int i;
    for (i = 0; i < PLANT_N; i++) y[i] = y_in[i];
    if (dydt_in == NULL)
        rhs(r, sys, t, y, k1);
    else
        for (i = 0; i < PLANT_N; i++) k1[i] = dydt_in[i];
    for (i = 0; i < n_events; i++) g_old[i] = event(sys, i, y);
    h = py_min(py_max(h, h_min), h_max);
    while (t < t_end) {
        double remaining, h_try, t_new, en, factor;
        int last;
        if (budget != NULL)
            budget_spend(r, budget, t, h);
        remaining = t_end - t;
        last = h >= remaining * (1.0 - STEP_END_SLACK);
        h_try = last ? remaining : h;
        t_new = last ? t_end : t + h_try;
        en = trial_step(r, sys, t, y, k1, h_try, t_new, rtol, atol, y_new, k7, err);
        if (!isfinite(en))
            en = STEP_FAILED_ERROR_NORM;  /* overflow or an unphysical stage in a too-large trial step: shrink and retry */
        if (en > 1.0) {
            h = h_try * py_max(STEP_MIN_FACTOR, STEP_SAFETY * py_pow(r, en, STEP_EXPONENT));
            if (h < h_min) {
                char bh[40], bm[40], bt[40];
                py_raise(r, PY_STEP_SIZE_UNDERFLOW, "step size %s s below %s s at t = %s s",
                         py_fmt(bh, sizeof bh, "%.3g", h), py_fmt(bm, sizeof bm, "%g", h_min),
                         py_fmt(bt, sizeof bt, "%.9g", t));
            }
            continue;
        }
        for (i = 0; i < n_events; i++) {
            double g_new = event(sys, i, y_new);
            if (g_old[i] != 0.0 && (g_new == 0.0 || (g_new > 0.0) != (g_old[i] > 0.0))) {
                double tau = locate(r, sys, i, t, y, k1, h_try, g_old[i], g_new, y_new, event_tol, res->y);
                res->t = t + tau;
                res->h_next = py_max(h_try, h_min);
                res->event = i;
                return;
            }
        }
        factor = en == 0.0 ? STEP_MAX_FACTOR
                 : py_min(STEP_MAX_FACTOR, py_max(STEP_MIN_FACTOR, STEP_SAFETY * py_pow(r, en, STEP_EXPONENT)));
        t = t_new;
        for (i = 0; i < PLANT_N; i++) {
            y[i] = y_new[i];
            k1[i] = k7[i];
        }
        for (i = 0; i < PLANT_N; i++)
            if (!isfinite(y[i])) {
                char bt[40];
                py_raise(r, PY_FLOATING_POINT_ERROR, "non-finite state at t = %s s", py_fmt(bt, sizeof bt, "%.9g", t));
            }
        for (i = 0; i < n_events; i++) g_old[i] = event(sys, i, y);
        h = py_min(h_try * factor, h_max);
    }
    res->t = t;
    for (i = 0; i < PLANT_N; i++) {
        res->y[i] = y[i];
        res->dydt[i] = k1[i];
    }
    res->h_next = h;
    res->event = -1;
}

#endif
