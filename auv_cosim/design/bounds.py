"""Worst-case peaks of what a plane needs to follow a reference known only by its limits (design time).

A reference y(t) (heading or depth: the plane's third state) is known by
    |y'| <= V,  |y''| <= A,  |y'''| <= J                                  (ReferenceLimits)
and what the nominal plane needs to follow it exactly is a linear operator on y': the feedforward
fin delta_ff = (den / num_3)(s) y = (den / (s num_3)) y', a state x_j = (num_j / num_3) y = (num_j / s) / num_3 y'
and its rate (num_j / num_3) y' (x_j / u = num_j / den, auv_cosim.design.linear). For an operator
W = n / d on y' with d Hurwitz (the plane's output zeros are stable) the moment expansion
    W(s) = g_0 + g_1 s + ... + g_(k-1) s^(k-1) + s^k H_k(s)
gives  |W y'| <= sup|g_0 y' + g_1 y''| + |g_2| J + ... + ||h_k||_1 sup|y^(k+1)|:
the first k Taylor coefficients of W at s = 0 act on y', y'', ...; the remainder H_k = r / d is a stable
filter whose impulse response h_k has the L1 norm ||h_k||_1, the exact gain from the peak of its input to
the peak of its output. The pair is bounded over the states a reference within the limits can be in:
while |y''| = a the rate must still move by a^2 / (2 J) before y'' can be back at 0 (and has moved by as
much since it was), so |y'| <= V - a^2 / (2 J), and
    sup |g_0 y' + g_1 y''| = max over 0 <= a <= min(A, sqrt(2 J V)) of |g_0| (V - a^2 / (2 J)) + |g_1| a,
a concave function of a, largest at a = |g_1| J / |g_0| or at the end of the interval. Every expansion
order the limits allow gives a bound that holds for every reference within them; peak() returns the
smallest. For the heading sine 0.5 sin(0.1 t) it is within 2 % of the exact feedforward peak.
"""
import functools
import math
from dataclasses import dataclass

import numpy as np

from auv_cosim.design.errors import DesignError
from auv_cosim.design.linear import ROUNDING, divide_by_s, trim

DECAY_TIME_CONSTANTS = 40.0  # the impulse response is integrated until its slowest mode is down by e^-40
SAMPLES_PER_TIME_CONSTANT = 500  # of the slowest (and, on a first short grid, of the fastest) mode
SAMPLES_PER_PERIOD = 100  # of the fastest oscillation
MAX_SAMPLES = 2_000_000
KEPT_NORMS = 64  # L1 norms kept (l1_norm), 0 to inf


@dataclass(frozen=True)
class ReferenceLimits:
    """Bounds on the reference's derivatives, in its unit (rad or m) per s, s^2, s^3."""

    rate: float  # |y'| <= rate
    acceleration: float  # |y''| <= acceleration
    jerk: float  # |y'''| <= jerk

    def derivative_bounds(self):
        return self.rate, self.acceleration, self.jerk

    def scaled(self, factor):
        """Every limit times factor: every peak below is proportional to it."""
        return ReferenceLimits(self.rate * factor, self.acceleration * factor, self.jerk * factor)


def pair_peak(g0, g1, limits):
    """sup |g0 y' + g1 y''| over the references within the limits (module docstring)."""
    rate, acceleration, jerk = limits.derivative_bounds()
    largest = min(acceleration, math.sqrt(2.0 * jerk * rate))
    a = largest if g0 == 0.0 else min(largest, abs(g1) * jerk / abs(g0))
    return abs(g0) * (rate - a * a / (2.0 * jerk)) + abs(g1) * a


def taylor_split(numerator, denominator, order):
    """([g_0, ..., g_(order-1)], r): n / d = sum_j g_j s^j + s^order r / d, d(0) != 0."""
    d0 = denominator[-1]
    coefficients, remainder = [], np.atleast_1d(numerator)
    for _ in range(order):
        g = remainder[-1] / d0
        coefficients.append(g)
        remainder = divide_by_s(np.polysub(remainder, g * denominator))
    return coefficients, remainder


def is_zero(remainder, numerator):
    return np.max(np.abs(remainder)) <= ROUNDING * max(1.0, np.max(np.abs(numerator)))


def l1_norm(numerator, denominator):
    """int_0^inf |h(t)| dt of the strictly proper, stable r / d, by the trapezoid rule on the exact samples
    h(t_k) = C e^(F t_k) B: a short grid resolving the fastest mode, then one resolving the slowest.

    It takes 0.1 s and a plane's designs (every current, margin, fin) need the same few: the last KEPT_NORMS are
    kept, by the bytes of the two polynomials."""
    numerator, denominator = np.asarray(numerator, dtype=float), np.asarray(denominator, dtype=float)
    return _kept_norm(numerator.tobytes(), denominator.tobytes())


@functools.lru_cache(maxsize=KEPT_NORMS)
def _kept_norm(numerator, denominator):
    return _l1_norm(np.frombuffer(numerator), np.frombuffer(denominator))


def _l1_norm(numerator, denominator):
    # scipy here, not at the top: the report's and the sweeps' processes import the design for its names and tables,
    # and scipy.signal alone takes 0.8 s to import
    from scipy.linalg import expm
    from scipy.signal import tf2ss

    f, g, c, _ = tf2ss(numerator, denominator)
    modes = np.linalg.eigvals(f)
    fastest, slowest = np.max(-modes.real), np.min(-modes.real)
    oscillation = np.max(np.abs(modes.imag))
    total, start, state = 0.0, 0.0, g[:, 0]
    for rate in (fastest, slowest):
        end = DECAY_TIME_CONSTANTS / rate
        step = min(1.0 / (SAMPLES_PER_TIME_CONSTANT * max(rate, slowest)),
                   2.0 * math.pi / (SAMPLES_PER_PERIOD * oscillation) if oscillation > 0.0 else math.inf)
        count = min(MAX_SAMPLES, max(2, math.ceil((end - start) / step)))
        step = (end - start) / count
        transition = expm(f * step)
        samples = np.empty(count + 1)
        for k in range(count + 1):
            samples[k] = abs(c[0] @ state)
            if k < count:
                state = transition @ state
        total += step * (samples.sum() - 0.5 * (samples[0] + samples[-1]))
        start = end
        if fastest == slowest:
            break
    return total


def peak(numerator, denominator, limits, what):
    """Upper bound of |W y'| for every reference within the limits, W = numerator / denominator."""
    numerator, denominator = trim(numerator), trim(denominator)
    roots = np.roots(denominator)
    if denominator[-1] == 0.0 or np.any(roots.real >= 0.0):
        raise DesignError(f"{what} is unbounded for a bounded reference: the plane's output has the zeros "
                          f"{np.round(roots, 6).tolist()}, not all stable (not minimum phase)")
    bounds = limits.derivative_bounds()
    candidates = []
    for order in (1, 2, 3):
        coefficients, remainder = taylor_split(numerator, denominator, order)
        if is_zero(remainder, numerator):
            tail = 0.0
        elif order == 3 or remainder.size >= denominator.size:
            continue  # the remainder would need a bound on a higher derivative of the reference
        else:
            tail = l1_norm(remainder, denominator) * bounds[order]
        head = (abs(coefficients[0]) * bounds[0] if order == 1
                else pair_peak(coefficients[0], coefficients[1], limits))
        candidates.append(head + sum(abs(g) * bound for g, bound in zip(coefficients[2:], bounds[2:])) + tail)
    if not candidates:
        raise DesignError(f"{what} needs derivatives of the reference beyond its jerk")
    return min(candidates)
