"""Loops broken at the fin input, with the fin lag in them: phase margins and closed-loop stability.

Every controller of a plane is, in its linear part, a state-space law from the plane state x
(reference at rest) to the fin command:
    xi' = F xi + G x,   delta_c = -(H xi + D x)                       (LinearLaw)
SMC (eqs. 14, 16 with S b = 1): no state, D = S A + K S; signDO and STA add a discontinuous or
super-twisting term whose gains are set from bounds, not from the loop, so this is their loop.
UDE (eq. 26, S b = 1): u_n = -(sigma + K2 int sigma) / tau, so xi = int sigma: F = 0, G = S,
H = K2 / tau, D = S A + K S + S / tau.
LQI (auv_cosim.design.lqi): xi = int x3: F = 0, G = e3, H = Ki, D = Kx.
The fin is the lag delta' = (delta_c - delta) / T of the plant's actuator (auv_cosim.plant_fmu.common.fin_actuator;
its rate limit and stops are left to the phase-margin rule's margin, see auv_cosim.design.rule). Broken at
the fin input the loop gain is
    L(i w) = [H (i w - F)^-1 G + D] (i w I - A)^-1 b / (i w T + 1),
its phase margin 180 deg + arg L at every gain crossover |L| = 1 (the smallest one counts). The loop
counts only if its closed loop (x, delta, xi) is stable: then, by the Nyquist criterion, the phase margin
measures how much more phase lag (a slower fin, a delay) it takes to destabilise it.
A sampled controller adds a pure delay T to the loop: the zero-order hold of a controller sampled every Ts
delays its command by Ts / 2 on average, and a sensor's latency L adds itself, T = Ts / 2 + L (issue 22; the
hold's half period, e.g. Franklin, Powell and Workman, Digital Control of Dynamic Systems, section 6.3). The
delay e^{-i w T} leaves |L| and the crossovers as they are and lags the phase by w T rad at each: the margin
with the delay is the delay-free one minus w_c T (in deg) at the crossover where that is smallest; the delayed
loop is stable while it stays positive (the delay margin of each crossover, pm / w_c, is not reached).
"""
import functools
import math
from dataclasses import dataclass

import numpy as np

FREQUENCIES = np.logspace(-4.0, 4.0, 2001)  # rad/s, where gain crossovers are looked for
REFINEMENT = 1001  # points of the finer grid between the two frequencies that bracket a crossover
PLANT_RESPONSES = 256  # plane responses kept (plant_response), 0 to inf: 2001 frequencies are 96 KiB


@dataclass(frozen=True)
class LinearLaw:
    """delta_c = -(H xi + D x), xi' = F xi + G x: the linear part of a controller (module docstring)."""

    f: np.ndarray  # (m, m)
    g: np.ndarray  # (m, n)
    h: np.ndarray  # (m,)
    d: np.ndarray  # (n,)

    @staticmethod
    def static(d):
        """A law without state: delta_c = -D x."""
        n = len(d)
        return LinearLaw(np.zeros((0, 0)), np.zeros((0, n)), np.zeros(0), np.asarray(d, dtype=float))

    @staticmethod
    def integral(row, gain, d):
        """delta_c = -(gain xi + D x), xi' = row . x."""
        return LinearLaw(np.zeros((1, 1)), np.asarray(row, dtype=float)[None, :], np.array([float(gain)]),
                         np.asarray(d, dtype=float))


@dataclass(frozen=True)
class Margin:
    """The phase margin [deg] of a loop at its smallest one, and that gain crossover [rad/s]
    (inf and nan when |L| < 1 everywhere; -inf when the closed loop is unstable)."""

    phase_margin: float
    crossover: float


def loop_gain(a, b, law, lag, w):
    """L(i w) of the module docstring for an array of frequencies w [rad/s]."""
    w = np.asarray(w, dtype=float)
    s, n = 1j * w, b.size
    plant = plant_response(a, b, w)
    row = np.broadcast_to(law.d.astype(complex), (s.size, n)).copy()
    if law.h.size:
        inner = np.linalg.solve(s[:, None, None] * np.eye(law.h.size) - law.f,
                                np.broadcast_to(law.g, (s.size,) + law.g.shape))
        row += np.einsum("m,kmn->kn", law.h, inner)
    return np.einsum("kn,kn->k", row, plant) / (s * lag + 1.0)


def plant_response(a, b, w):
    """(i w I - A)^-1 b for the array of frequencies w [rad/s], one row per frequency (read-only).

    A design's searches evaluate the loops of many laws on one plane and mostly on the same frequencies (the grid
    FREQUENCIES, the refinement between the same two of them), and the plane's part of L does not depend on the
    law: the last PLANT_RESPONSES of them are kept, by the bytes of (A, b, w), and are the very arrays computing
    them again would give."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return _kept_response(a.shape, a.tobytes(), b.tobytes(), w.tobytes())


@functools.lru_cache(maxsize=PLANT_RESPONSES)
def _kept_response(shape, a, b, w):
    a, b, s = np.frombuffer(a).reshape(shape), np.frombuffer(b), 1j * np.frombuffer(w)
    n = b.size
    response = np.linalg.solve(s[:, None, None] * np.eye(n) - a, np.broadcast_to(b, (s.size, n))[..., None])[..., 0]
    response.flags.writeable = False
    return response


def closed_loop(a, b, law, lag):
    """The state matrix of (x, delta, xi) under the law and the fin lag (delta = delta_c when lag = 0)."""
    n, m = b.size, law.h.size
    if lag == 0.0:
        top = np.hstack([a - np.outer(b, law.d), -np.outer(b, law.h)])
        return np.vstack([top, np.hstack([law.g, law.f])])
    rows = [np.hstack([a, b[:, None], np.zeros((n, m))]),
            np.hstack([-law.d[None, :] / lag, [[-1.0 / lag]], -law.h[None, :] / lag]),
            np.hstack([law.g, np.zeros((m, 1)), law.f])]
    return np.vstack(rows)


def margin(a, b, law, lag, delay=0.0):
    """The Margin of the loop broken at the fin input, with a pure delay [s] in it (module docstring; 0: none)."""
    if not np.all(np.linalg.eigvals(closed_loop(a, b, law, lag)).real < 0.0):
        return Margin(-math.inf, math.nan)
    magnitude = np.abs(loop_gain(a, b, law, lag, FREQUENCIES)) - 1.0
    crossings = np.flatnonzero(np.sign(magnitude[:-1]) != np.sign(magnitude[1:]))
    best = Margin(math.inf, math.nan)
    for k in crossings:
        w = _crossover(a, b, law, lag, FREQUENCIES[k], FREQUENCIES[k + 1])
        phase = math.degrees(np.angle(loop_gain(a, b, law, lag, [w])[0]))
        pm = (phase + 180.0) % 360.0
        pm = (pm - 360.0 if pm > 180.0 else pm) - math.degrees(w * delay)
        if pm < best.phase_margin:
            best = Margin(pm, w)
    return best


def _crossover(a, b, law, lag, low, high):
    """The frequency in [low, high] where |L| = 1: on a finer grid, then interpolated in log(w) and log|L|."""
    w = np.geomspace(low, high, REFINEMENT)
    gain = np.log(np.abs(loop_gain(a, b, law, lag, w)))
    k = int(np.flatnonzero(np.sign(gain[:-1]) != np.sign(gain[1:]))[0])
    fraction = gain[k] / (gain[k] - gain[k + 1])
    return float(w[k] * (w[k + 1] / w[k]) ** fraction)
