"""LQI gains of a plane of order 3 (design time, numpy/scipy): continuous-time LQR on the plane augmented with the
integral of the tracked output error, in the sign convention of auv_cosim.controller_fmu.lqi_controller.model.

    z = (e, xi),  e = x - x_r,  xi' = C e,  C = (0, 0, 1)       the tracked output is the third state
    z' = A_aug z + B_aug u_fb,  A_aug = [[A, 0], [C, 0]],  B_aug = [b; 0]
    J = int (q_y e3^2 + q_i xi^2 + r u_fb^2) dt,  Q = diag(0, 0, q_y, q_i),  R = r
    A_aug^T P + P A_aug - P B_aug R^-1 B_aug^T P + Q = 0       (continuous algebraic Riccati equation)
    (Kx1, Kx2, Kx3, Ki) = R^-1 B_aug^T P,  u_fb = -Kx e - Ki xi

On a trajectory of the nominal plane the law's feedforward leaves exactly e' = A e + b u_fb,
so these are the error dynamics the gains stabilise.

Weighting rule, the same for every plane: Bryson's rule, each weight the inverse square of
the largest acceptable value of its variable (A. E. Bryson and Y.-C. Ho, "Applied Optimal
Control", 1975; G. F. Franklin, J. D. Powell, A. Emami-Naeini, "Feedback Control of
Dynamic Systems", ch. 7):
    q_y = 1 / e_max^2,  q_i = 1 / (e_max T_i)^2,  r = 1 / u_max^2
    u_max = 0.349 rad: the fin limit of the NPS AUV II (auv_cosim.vehicle.nps_auv2.FIN_LIMIT)
    e_max = 10 % of the excursion of the plane's default reference (the Reference FMU's
            defaults): heading amplitude 0.5 rad -> 0.05 rad, depth step 2 m -> 0.2 m
    T_i   = 10 s: an error e_max may persist for 10 s before the integral weighs as much
The state errors e1, e2 are not weighted: the rule names what matters (the tracked
output, its integral and the fin), and the loop observes them through y.
"""
import numpy as np

from auv_cosim.vehicle.nps_auv2 import FIN_LIMIT
from auv_cosim.plant_fmu.reference.fmu import DEFAULTS as REFERENCE_DEFAULTS

ERROR_FRACTION = 0.1  # e_max as a fraction of the default reference excursion [1]
INTEGRAL_TIME = 10.0  # T_i of the integral weight [s]
SIGNIFICANT_DIGITS = 12  # of the gains a plane is given (plane_gains)
REFERENCE_SIGNAL = {"steering": "heading", "diving": "depth"}  # the Reference FMU signal each plane tracks


def augmented(a, b):
    """(A_aug, B_aug) of the plane augmented with xi' = e3 (module docstring)."""
    a_aug = np.zeros((4, 4))
    a_aug[:3, :3] = np.asarray(a, dtype=float)
    a_aug[3, 2] = 1.0
    b_aug = np.zeros((4, 1))
    b_aug[:3, 0] = np.asarray(b, dtype=float)
    return a_aug, b_aug


def bryson_weights(max_error, integral_time, max_input):
    """(q_y, q_i, r) by Bryson's rule from e_max [unit of y], T_i [s] and u_max [unit of u]."""
    for name, value in (("max_error", max_error), ("integral_time", integral_time), ("max_input", max_input)):
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} = {value!r} must be positive and finite (0 < {name} < inf)")
    return 1.0 / max_error ** 2, 1.0 / (max_error * integral_time) ** 2, 1.0 / max_input ** 2


def _check_stabilisable(a_aug, b_aug):
    """ValueError naming an uncontrollable mode with Re >= 0 (Popov-Belevitch-Hautus test)."""
    for mode in np.linalg.eigvals(a_aug):
        if mode.real >= -1e-9 and np.linalg.matrix_rank(np.hstack([a_aug - mode * np.eye(4), b_aug])) < 4:
            raise ValueError(f"the plane augmented with the integral of x3 is not stabilisable: its mode {mode:.3g} "
                             "is not reached by b (e.g. when x3 is a derivative of another state, as on the "
                             "benchmark of eq. 32)")


def lqi_gains(a, b, output_weight, integral_weight, input_weight):
    """((Kx1, Kx2, Kx3), Ki) minimising J (module docstring) for the nominal plane (a, b); u_fb = -Kx e - Ki xi."""
    for name, value in (("output_weight", output_weight), ("integral_weight", integral_weight),
                        ("input_weight", input_weight)):
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} = {value!r} must be positive and finite (0 < {name} < inf)")
    from scipy.linalg import solve_continuous_are  # here: importing the design does not import scipy (design.bounds)

    a_aug, b_aug = augmented(a, b)
    _check_stabilisable(a_aug, b_aug)
    p = solve_continuous_are(a_aug, b_aug, np.diag([0.0, 0.0, output_weight, integral_weight]),
                             np.array([[input_weight]]))
    k = (b_aug.T @ p)[0] / input_weight
    closed = np.linalg.eigvals(a_aug - b_aug @ k[None, :])
    if not np.all(closed.real < 0.0):
        raise ValueError(f"the LQI closed loop has eigenvalues {closed}: not stable (is x3 observable in J?)")
    return tuple(float(v) for v in k[:3]), float(k[3])


def acceptable_error(plane):
    """e_max of a plane [rad or m]: ERROR_FRACTION of its default reference excursion (module docstring)."""
    if plane not in REFERENCE_SIGNAL:
        raise ValueError(f"no LQI design for plane {plane!r}: one of {', '.join(REFERENCE_SIGNAL)}")
    return ERROR_FRACTION * abs(REFERENCE_DEFAULTS[REFERENCE_SIGNAL[plane]]["amplitude"])


def plane_gains(plane, a, b):
    """((Kx1, Kx2, Kx3), Ki) of a plane ("steering" or "diving") with nominal (a, b), by the module's rule,
    to SIGNIFICANT_DIGITS: the generated systems and the FMU's defaults must not depend on the last bits of
    the LAPACK build that solved the Riccati equation."""
    kx, ki = lqi_gains(a, b, *bryson_weights(acceptable_error(plane), INTEGRAL_TIME, FIN_LIMIT))
    return tuple(_rounded(k) for k in kx), _rounded(ki)


def _rounded(value):
    return float(f"{value:.{SIGNIFICANT_DIGITS}g}")
