/*
 * Observer-based sliding-mode control, eqs. (12)-(31): controller_fmu/common/sliding_mode.py in C, operation for
 * operation. One plane of order 3:
 *     sigma = S (x - x_r) + S_I xi,  xi = int (x3 - x_r3) dt            (12), integral surface
 *     u     = u_eq + u_n                                                (14)
 *     u_eq  = -(S B)^-1 [S A x + K sigma - S dx_r/dt + S_I (x3 - x_r3)]  (16)
 *     u_n   = -e_hat                                                    (17)
 * with e_hat from signDO (21), UDE (26) or STA (31), in a gain domain ("sigma", "input", "printed"), an
 * optional output limit with conditional integration of the observer's integrator and of xi (anti-windup).
 * With S_I = 0 the integral terms are not evaluated: eqs. (12) and (16) operation for operation.
 * Inputs x1..x3, x_r1..x_r3, dx_r1..dx_r3; outputs u, u_eq, u_n, sigma, e_hat.
 */
#ifndef AUV_COSIM_SLIDING_MODE_H
#define AUV_COSIM_SLIDING_MODE_H

#include "model.h"

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

typedef enum { OBSERVER_SIGN_DO, OBSERVER_UDE, OBSERVER_STA } ObserverKind;

typedef struct {
    ObserverKind kind;
    double factor;              /* signDO, STA: the factor of w(sigma) in the gain domain */
    double k1;                  /* signDO: K1 of eq. (21) */
    double gain, k2, integral;  /* UDE: 1/(S B tau), K2 of eq. (26), int sigma */
    double k3, k4;              /* STA: K3, K4 of eq. (31) */
    int implicit;               /* STA: the implicit step of Brogliato, Polyakov & Efimov (2020) */
    double v, selection, h;     /* STA: v of eq. (31), g_k in [-1, 1], the last step [s] (0: none yet) */
} Observer;

typedef struct {
    double s[3], sb, inv_sb, sa[3], k;
    int limited;        /* u_saturation */
    double u_limit;
    int anti_windup;
    double integral_gain; /* S_I of the integral surface [1/s] (0: eq. 12) */
    double xi, error;     /* int (x3 - x_r3) dt and x3 - x_r3 of the last sample; 0 while S_I = 0 */
    double sigma, u_eq, u_n, e_hat, u, demand; /* of the last sample; demand = u_eq + u_n before the clamp */
    Observer observer;
} SlidingMode;

/* The common part of an SMC FMU from its parameters A, B, S, K, u_saturation, u_limit, anti_windup,
 * integral_gain: S B invertible and S A finite, as laws.SlidingModeController checks them. */
int sliding_mode_build(SlidingMode *smc, const Values *p, Message *message);
/* domain_factor(domain, S B) of sliding_mode.py for "sigma", "input" or "printed". */
double domain_factor(const char *domain, double sb);

void sign_do_build(Observer *observer, double k1, const char *domain, double sb);
int ude_build(Observer *observer, double tau, double k2, double sb, Message *message);
int sta_build(Observer *observer, double k3, double k4, const char *domain, double sb, const char *discretisation,
              Message *message);

/* The controller contract: start = sample; step = advance(h), then sample. */
int sliding_mode_start(void *state, double t0, const double *inputs, double *outputs, Message *message);
int sliding_mode_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message);
/* model_check_state of every SMC FMU. */
int sliding_mode_check_state(const SlidingMode *state, const SlidingMode *built, const Values *values,
                             Message *message);

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif
