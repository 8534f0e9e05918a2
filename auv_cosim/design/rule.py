"""The controller design of one plane within its fins: one rule for every controller (`auv-cosim design`).

Numbers marked [note] come from the design note fin-limited-design.md, which measured them on a
monolithic simulation of these planes with a 0.1 s fin lag, a 0.52 rad/s rate limit and +-0.349 rad
stops (the AuvPlant's fin actuator).

1. Surface (auv_cosim.design.surface): regular form S b = 1, so every gain below is in rad of fin;
   the sliding dynamics a double pole at -w_s (critically damped) [note: about -0.6 rad/s].
   With --integral (integral=True) the surface is an integral surface sigma = S (x - x_r) + S_I int (x3 - x_r3)
   (auv_cosim.controller_fmu.common.sliding_mode) placed on the plane augmented with that integral
   (auv_cosim.design.surface.integral_surface): the double pole becomes a triple pole at -w_s, the same place;
   with poles given, the third goes to -sqrt(|p1 p2|), their natural frequency. Nothing else is tuned: K, tau,
   K2 and the margin search of point 3 are the rule's, the loops of point 3 then carrying the integral.
2. Reaching and estimation: K = 2 w_s (eq. 16); UDE 1/tau = 4 w_s with K2 = K (eq. 26 is derived
   with K2 = K) [note].
3. Bandwidth: w_s is the largest for which every linear loop of the sliding-mode controllers keeps
   a phase margin of 55 deg at the fin input with the fin lag in the loop (auv_cosim.design.loops):
   u_eq alone (the linear part of signDO and STA) and u_eq + UDE, which binds. [note: at 45 deg the
   rate limit turned the start-up transient into rail-to-rail fin limit cycles, at 55-60 deg none;
   the rate limit, not the deflection, caps the usable bandwidth. The 55 deg were measured at
   fin_rate / fin_limit = 1.49 rad/s; a slower fin may need more.] With poles given, w_s is their
   natural frequency sqrt(|p1 p2|) and the margin is checked instead. LQI (the linear baseline,
   no observer): auv_cosim.design.lqi's Bryson weights with the acceptable error e_max the smallest
   that keeps the same margin.
4. Lumped disturbance (eqs. 10, 42 with S b = 1): e = S (dA x + db delta) + d, bounded by
       |e|  <= |d|max  + sum_j |(S dA)_j| |x_j|max  + |S db| fin_limit
       |e'| <= |d'|max + sum_j |(S dA)_j| |x_j'|max + |S db| fin_rate
   over plants with every hydrodynamic coefficient scaled by 1 + p', p' on a grid of [-p, p] (the
   AuvPlant's uncertainty with seed 0), the states at what the reference needs (the plane tracks it:
   auv_cosim.design.bounds) and the fin anywhere within its limits.
5. Robust gains, one margin m on every one (default 1.2): signDO K1 = m |e|max (sliding needs
   K1 > |e|, eq. 21); STA L = m |e'|max, K3 = 1.5 sqrt(L), K4 = 1.1 L, Levant's choice (A. Levant,
   "Higher-order sliding modes, differentiation and output-feedback control", Int. J. Control
   76(9-10), 2003: lambda_1 = 1.5, lambda_0 = 1.1 for the first-order differentiator, whose error
   equation is the STA's), with K4 > L, which v' = -K4 sign(sigma) needs to outrun e'. [note: 1.44 =
   1.2 plant gain x 1.2 on |d|max; here the plant gain is in the bound (|S db| fin_limit), so only the
   1.2 remains.]
6. Fin budget (on the reference, sigma' = 0: (1 + S db) delta = delta_ff - d - S dA x_r):
       angle: (|delta_ff|max + |d|max + sum_j |(S dA)_j| |x_j|max) / (1 + S db) <= fin_limit
       rate:  (|d'|max + sum_j |(S dA)_j| |x_j'|max) / (1 + S db) <= fin_rate
   for every p' (the feedforward's own rate is left out: a jerk-limited reference steps it, and the
   fin lag smooths the steps). It fits, or the verdict names the largest disturbance and the largest
   scaling of the reference limits that fit.
7. The budget is linear, blind to the rate limit and the lag in the large and to limit cycles: the verdict of
   `auv-cosim design` also simulates every controller once on the worst plant (auv_cosim.design.simulation,
   which adds its problems to design()'s).
8. Measurement noise (--v-noise-std ... --z-noise-std, the AuvSensors' noise_std of the plane's channels): the
   bandwidth searches of point 3 (w_s, hence the UDE filter 1/tau = 4 w_s and K; LQI's 1/e_max) take a second
   condition beside the phase margin, for every linear loop alike: the noise must not drive the fin onto its
   rate limit. White noise of std sigma_j on the measured x_j, one draw per sample held Ts (as AuvSensors
   draws it), reaches the fin command through the law's direct gain D (delta_c = -(H xi + D x): the integral
   states see it only integrated) as c_k = D n_k, of std sigma_D = sqrt(sum_j (D_j sigma_j)^2). Through the fin
   lag T, over a hold the fin moves from delta_k towards c_k, delta_{k+1} = a delta_k + (1 - a) c_k with
   a = exp(-Ts / T); in the stationary state Var(delta_k) = sigma_D^2 (1 - a) / (1 + a), independent of c_k, so
   the fin's rate just after a sample, (c_k - delta_k) / T, is Gaussian with std
       sigma_rate = sqrt(2 / (1 + a)) sigma_D / T                          (NOISE_RATE_STD, noise_fin_rate_std)
   (Ts -> 0: sigma_D / T). The rule keeps NOISE_SIGMAS = 2 of it within the rate limit,
       2 sigma_rate <= fin_rate,  i.e.  sigma_D <= fin_rate T sqrt(1 + a) / (2 sqrt 2),
   so that the noise alone puts the fin on its rate limit in at most 4.6 % of the samples (the Gaussian's mass
   beyond 2 sigma): the rate limit, once the noise drives it, is a nonlinear phase lag the margin of point 3
   does not see [note: the rate limit, not the deflection, caps the usable bandwidth]. The fin's mean rate from
   the noise is then (2 / sqrt(pi)) sigma_D (1 - a) / (Ts sqrt(1 + a)) (noise_fin_mean_rate: each hold moves it
   |c_k - delta_k| (1 - a)). The STA's K3, K4 and signDO's K1 are robustness bounds (point 5), not bandwidths:
   the rule does not lower them (K4 > L must hold); their nonlinear terms' noise is measured, not budgeted
   (docs/sensors.md). With every sigma_j = 0 the condition holds everywhere and the design is the noise-free
   one, bit for bit.
"""
import math
from dataclasses import dataclass

import numpy as np

from auv_cosim.design.bounds import ReferenceLimits, peak
from auv_cosim.design.errors import DesignError
from auv_cosim.design.linear import as_plane, divide_by_s, numerators
from auv_cosim.design.loops import LinearLaw, margin
from auv_cosim.design.lqi import INTEGRAL_TIME, bryson_weights, lqi_gains
from auv_cosim.design.surface import check_poles, integral_surface, sliding_surface
from auv_cosim.vehicle import nps_auv2
from auv_cosim.vehicle.planes import diving_matrices, steering_matrices
from auv_cosim.plant_fmu.auv_plant.model import uncertainty_factors
from auv_cosim.vehicle.nps_auv2 import FIN_RATE_LIMIT, FIN_TIME_CONSTANT
from auv_cosim.plant_fmu.ocean_current.model import PROFILES
from auv_cosim.plant_fmu.reference.fmu import DEFAULTS as REFERENCE_DEFAULTS

PHASE_MARGIN = 55.0  # deg at the fin input, with the fin lag [note]
MARGIN = 1.2  # on every robust gain (point 5 of the module docstring)
REACHING_RATIO = 2.0  # K / w_s [note]
UDE_RATIO = 4.0  # (1 / tau) / w_s [note]
LEVANT_K3, LEVANT_K4 = 1.5, 1.1  # K3 = 1.5 sqrt(L), K4 = 1.1 L (point 5)
UNCERTAINTY_GRID = 21  # plants scaled by 1 + p', p' evenly over [-p, p]
BANDWIDTHS = np.geomspace(1e-3, 1e2, 51)  # rad/s, searched for w_s (then refined by bisection)
TIGHTNESS = np.geomspace(1e-4, 1e6, 41)  # 1 / e_max of the LQI weights, searched (then refined)
FINER_GRID = 20  # the grid of a search that finds nothing on its own grid, this many times finer
SEARCH_REFINEMENT = 24  # bisection steps in log scale: 1e-7 relative on these grids
SIGNALS = {"steering": "heading", "diving": "depth"}  # the Reference FMU signal each plane tracks
PLANE_CHANNELS = {"steering": ("v", "r", "psi"), "diving": ("q", "theta", "z")}  # AuvSensors' channels of x1..x3
NOISE_SIGMAS = 2.0  # the fin's rate after a noise sample within the rate limit at this many std (point 8)


@dataclass(frozen=True)
class Specification:
    """What a plane design starts from (see specify() for the units and ranges)."""

    plane: str  # "steering", "diving", or "given" for an explicit (A, b)
    a: np.ndarray  # nominal A
    b: np.ndarray  # nominal b [per rad of fin]
    plants: tuple  # ((p', A_p, b_p), ...): the plants the mismatch is bounded over
    fin_limit: float  # rad
    fin_rate: float  # rad/s
    fin_lag: float  # s
    disturbance: float  # |d|max [rad of fin]
    disturbance_rate: float  # |d'|max [rad/s]
    disturbance_source: str  # where the two come from, for the printout
    disturbance_shape: tuple | None  # (bias [rad], amplitude [rad], omega [rad/s], phase [rad]) of a current profile
    uncertainty: float  # p [1]
    reference: ReferenceLimits  # of the plane's tracked state x3 (rad or m per s, s^2, s^3)
    poles: tuple | None  # sliding poles [rad/s], or None for the bandwidth rule
    phase_margin: float  # deg
    margin: float  # [1]
    u0: float  # m/s (named planes)
    integral: bool = False  # an integral sliding surface (point 1)
    sample_period: float = 0.0  # s: the controllers' sample period Ts (0: continuous, as the 1 ms systems)
    latency: float = 0.0  # s: the sensors' latency L
    noise: tuple = (0.0, 0.0, 0.0)  # std of the white noise on the measured x1..x3 [their units], per sample (point 8)

    @property
    def delay(self):
        """The pure delay [s] the phase margin takes in: the hold's half period plus the latency, Ts / 2 + L
        (auv_cosim.design.loops)."""
        return self.sample_period / 2.0 + self.latency

    def margin_text(self):
        """What the phase margin is measured with, for the messages: the fin lag, and the delay if any."""
        delay = (f" and the delay {self.delay:g} s (sample period {self.sample_period:g} s / 2 + latency "
                 f"{self.latency:g} s)" if self.delay else "")
        noise = (f" and the measurement noise within {NOISE_SIGMAS:g} std of the fin rate limit" if any(self.noise)
                 else "")
        return f"{self.phase_margin:g} deg of phase margin with the fin lag {self.fin_lag:g} s{delay}{noise}"


def _require(name, value, low, high, unit, low_open=False):
    """value as a float; DesignError naming it, its value and [low, high] (or (low, high]) otherwise."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise DesignError(f"{name} = {value!r} is not a number") from None
    below = number <= low if low_open else number < low
    if not math.isfinite(number) or below or number > high:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high == math.inf else ']'}"
        raise DesignError(f"{name} = {value!r} must be in {interval}{f' {unit}' if unit else ''}")
    return number


def _named_plane(plane, u0, p):
    """(A, b) of a named plane at u0 with every hydrodynamic coefficient scaled by 1 + p."""
    factors = uncertainty_factors(p, 0)
    if plane == "steering":
        return steering_matrices(u0, nps_auv2.RHO, {k: v * factors[k] for k, v in nps_auv2.STEERING.items()})
    return diving_matrices(u0, nps_auv2.RHO, 1, {k: v * factors[k] for k, v in nps_auv2.DIVING.items()})


def _current_bound(current, scale):
    """(|d|max, |d'|max, text, (bias, amplitude, omega, phase) scaled) of a paper profile
    d = scale (bias + amplitude sin(omega t + phase))."""
    if current == "none":
        return 0.0, 0.0, "no current", None
    if current not in PROFILES:
        raise DesignError(f"current = {current!r} is not one of {', '.join(sorted(PROFILES))}, none (for another "
                          "current give its bounds: --disturbance and --disturbance-rate)")
    bias, amplitude, omega, phase = PROFILES[current]
    return (scale * (abs(bias) + abs(amplitude)), scale * abs(amplitude * omega),
            f"current {current!r} x {scale:g}", (scale * bias, scale * amplitude, omega, phase))


def _disturbance(disturbance, disturbance_rate, current, current_scale):
    """(|d|max, |d'|max, text, shape) from the bounds given (shape None) or from a current profile."""
    if current is not None:
        if disturbance is not None or disturbance_rate is not None:
            raise DesignError("give the disturbance either as a current profile or as its bounds, not both")
        bound = _current_bound(current, _require("current_scale", current_scale, 0.0, math.inf, ""))
        if not (bound[0] <= MAX_DISTURBANCE and bound[1] <= MAX_DISTURBANCE_RATE):
            raise DesignError(f"current_scale = {current_scale!r}: the current's bounds |d| <= {bound[0]:.3g} rad, "
                              f"|d'| <= {bound[1]:.3g} rad/s pass {MAX_DISTURBANCE:g} rad or "
                              f"{MAX_DISTURBANCE_RATE:g} rad/s")
        return bound
    if disturbance is None and disturbance_rate is None:
        return 0.0, 0.0, "no current", None
    if disturbance is None or disturbance_rate is None:
        raise DesignError("a disturbance bound needs both |d|max (disturbance) and |d'|max (disturbance_rate)")
    return (_require("disturbance", disturbance, 0.0, MAX_DISTURBANCE, "rad"),
            _require("disturbance_rate", disturbance_rate, 0.0, MAX_DISTURBANCE_RATE, "rad/s"), "given bounds", None)


def _reference(plane, rate, acceleration, jerk):
    """ReferenceLimits from the values given, the defaults of the plane's Reference signal otherwise."""
    defaults = REFERENCE_DEFAULTS[SIGNALS[plane]] if plane in SIGNALS else None
    values = {}
    for name, value, default in (
            ("reference_rate", rate, defaults and defaults["rate_limit"]),
            ("reference_acceleration", acceleration, defaults and defaults["acceleration_limit"]),
            ("reference_jerk", jerk, defaults and defaults["acceleration_limit"] / defaults["jerk_time"])):
        if value is None and default is None:
            raise DesignError(f"{name} is needed for a plane given by (A, b)")
        values[name] = _require(name, default if value is None else value, 0.0, MAX_REFERENCE[name], "",
                                low_open=True)
    return ReferenceLimits(*values.values())


def _plants(plane, u0, uncertainty, a, b, plants):
    """(A, b, ((p', A_p, b_p), ...)) of the specification."""
    if plane in SIGNALS:
        grid = np.linspace(-uncertainty, uncertainty, UNCERTAINTY_GRID) if uncertainty > 0.0 else [0.0]
        a, b = as_plane(*_named_plane(plane, u0, 0.0))
        return a, b, tuple((float(p),) + as_plane(*_named_plane(plane, u0, float(p))) for p in grid)
    if a is None or b is None:
        raise DesignError(f"plane = {plane!r}: not one of {', '.join(SIGNALS)}; a plane of its own needs A and b")
    a, b = as_plane(a, b)
    if uncertainty > 0.0 and plants is None:
        raise DesignError("uncertainty of a plane given by (A, b) needs its perturbed plants")
    return a, b, tuple((float(p),) + as_plane(pa, pb) for p, pa, pb in (plants or ((0.0, a, b),)))


# the ranges the design takes its numbers in: beyond them the linearised planes, the fin model and the rule's
# sums mean nothing (and overflow floating point long before): a fin turns at most a quarter turn, the NPS AUV II
# (design speed 1.83 m/s) is linearised about speeds well under 10 m/s, a fin servo's lag and rate are those of
# a motor (the AuvPlant's: 0.1 s and 0.52 rad/s), and a margin is a factor of a few
MAX_SPEED = 10.0  # m/s
MAX_FIN_LIMIT = math.pi / 2  # rad
MAX_FIN_RATE = 100.0  # rad/s
MAX_FIN_LAG = 100.0  # s
MAX_MARGIN = 100.0  # 1
MAX_DELAY = 10.0  # s: of a sample period or a latency (an autopilot samples at 1 Hz or faster)
MAX_NOISE = 10.0  # std of a measurement's noise, in its unit (rad, m, m/s, rad/s): beyond it nothing is measured
# a current of more than 100 rad of equivalent fin (the paper's largest, eq. (51), peaks at 7 rad) or changing faster
# than 1000 rad/s (eq. (51): 9 rad/s) is no current a fin can be designed for; a reference faster than the
# vehicle's speed range (10 m/s of depth, 10 rad/s of heading) or with an acceleration or jerk beyond 1000 per s^2
# or s^3 is no manoeuvre (the defaults are 0.2 m/s and 0.05 rad/s, 0.025 per s^2 and s^3 at most)
MAX_DISTURBANCE = 100.0  # rad
MAX_DISTURBANCE_RATE = 1000.0  # rad/s
MAX_REFERENCE = {"reference_rate": MAX_SPEED, "reference_acceleration": 1000.0, "reference_jerk": 1000.0}


def specify(plane="steering", u0=nps_auv2.DESIGN_SPEED, a=None, b=None, plants=None,
            fin_limit=nps_auv2.FIN_LIMIT, fin_rate=FIN_RATE_LIMIT, fin_lag=FIN_TIME_CONSTANT, disturbance=None,
            disturbance_rate=None, current=None, current_scale=1.0, uncertainty=0.0, reference_rate=None,
            reference_acceleration=None, reference_jerk=None, poles=None, phase_margin=PHASE_MARGIN,
            margin=MARGIN, integral=False, sample_period=0.0, latency=0.0, noise=(0.0, 0.0, 0.0)):
    """The Specification of a design; DesignError for anything malformed.

    plane: "steering" or "diving" (the NPS AUV II planes at u0 [m/s], z positive up), or any other name
    with a, b (3 x 3 and 3 [per unit of input]) and, for uncertainty > 0, plants ((p', A_p, b_p), ...).
    fin_limit [rad], fin_rate [rad/s], fin_lag [s] (defaults: the AuvPlant's fin actuator, the note's fin).
    The disturbance: disturbance |d|max [rad] with
    disturbance_rate |d'|max [rad/s], or current (a profile of auv_cosim.plant_fmu.ocean_current.model.PROFILES, or
    "none") times current_scale [1]. uncertainty p [1], 0 <= p < 1. The reference's limits (of x3: rad or m
    per s, s^2, s^3; default: the 'steps_limited' defaults of the plane's Reference signal). poles: the
    sliding poles [rad/s] (default: the bandwidth rule). phase_margin [deg], margin [1]. integral: an integral
    sliding surface (point 1 of the module docstring). sample_period [s] of the controllers and latency [s] of the
    sensors, 0 to MAX_DELAY each: the phase margin takes in the delay sample_period / 2 + latency
    (auv_cosim.design.loops). noise: the std of the white noise on the measured x1, x2, x3 (steering v [m/s],
    r [rad/s], psi [rad]; diving q [rad/s], theta [rad], z [m]), 0 to MAX_NOISE each, drawn once per sample
    (point 8 of the module docstring); noise needs a fin lag.
    """
    u0 = _require("u0", u0, 0.0, MAX_SPEED, "m/s", low_open=True)
    uncertainty = _require("uncertainty", uncertainty, 0.0, 0.99, "")
    a, b, plant_set = _plants(plane, u0, uncertainty, a, b, plants)
    d, d_rate, source, shape = _disturbance(disturbance, disturbance_rate, current, current_scale)
    lag = _require("fin_lag", fin_lag, 0.0, MAX_FIN_LAG, "s")
    if poles is not None:
        poles = tuple(complex(p) for p in check_poles(poles, b.size))
    elif lag == 0.0:
        raise DesignError("fin_lag = 0: the phase-margin rule sets no bandwidth without a lag; give the poles")
    noise = _noise(plane, noise)
    if any(noise) and lag == 0.0:
        raise DesignError("fin_lag = 0: the noise rule (the fin's rate after a noise sample) needs a fin lag")
    return Specification(
        plane, a, b, plant_set, _require("fin_limit", fin_limit, 0.0, MAX_FIN_LIMIT, "rad", low_open=True),
        _require("fin_rate", fin_rate, 0.0, MAX_FIN_RATE, "rad/s", low_open=True), lag, d, d_rate, source, shape,
        uncertainty, _reference(plane, reference_rate, reference_acceleration, reference_jerk), poles,
        _require("phase_margin", phase_margin, 0.0, 90.0, "deg", low_open=True),
        _require("margin", margin, 1.0, MAX_MARGIN, ""), u0, bool(integral),
        _require("sample_period", sample_period, 0.0, MAX_DELAY, "s"), _require("latency", latency, 0.0, MAX_DELAY, "s"),
        noise)


def _noise(plane, noise):
    """The noise stds (x1, x2, x3) as floats; DesignError naming a bad one (by its AuvSensors name on a named
    plane)."""
    try:
        values = tuple(noise)
    except TypeError:
        raise DesignError(f"noise = {noise!r} is not three numbers (the std on x1, x2, x3)") from None
    if len(values) != 3:
        raise DesignError(f"noise = {noise!r} has {len(values)} values, not three (the std on x1, x2, x3)")
    names = [f"{c}_noise_std" for c in PLANE_CHANNELS[plane]] if plane in PLANE_CHANNELS else ["noise[x1]", "noise[x2]",
                                                                                                "noise[x3]"]
    return tuple(_require(name, v, 0.0, MAX_NOISE, "") for name, v in zip(names, values))


# --- the sliding-mode loops and the bandwidth --------------------------------------------------------------

@dataclass(frozen=True)
class SmcGains:
    """The shared sliding-mode part: surface S (S b = 1), K [1/s], UDE tau [s] and K2 [1/s], the integral
    surface's S_I [1/s] (0: none)."""

    poles: tuple
    bandwidth: float  # w_s [rad/s]
    surface: tuple
    k: float
    tau: float
    k2: float
    integral_gain: float = 0.0


def smc_gains(a, b, poles, integral=False):
    """SmcGains of the rule for sliding poles (points 1-2); integral: the integral surface, one more pole at
    -sqrt(|p1 p2|)."""
    w = math.sqrt(abs(np.prod(poles)))
    k = REACHING_RATIO * w
    if not integral:
        s = sliding_surface(a, b, poles)
        return SmcGains(tuple(complex(p) for p in poles), w, tuple(float(v) for v in s), k, 1.0 / (UDE_RATIO * w), k)
    poles = tuple(complex(p) for p in poles) + (complex(-w),)
    s, s_i = integral_surface(a, b, poles)
    return SmcGains(poles, w, tuple(float(v) for v in s), k, 1.0 / (UDE_RATIO * w), k, s_i)


def smc_laws(a, gains):
    """{loop: LinearLaw} of the sliding-mode controllers (auv_cosim.design.loops).

    With the integral surface (S b = 1, xi' = x3, sigma = S x + S_I xi): u_eq = -(S A x + K sigma + S_I x3), so
    D = S A + K S + S_I e3, H = K S_I on xi; UDE adds zeta' = sigma and -(sigma + K2 zeta) / tau."""
    s = np.array(gains.surface)
    u_eq = s @ a + gains.k * s
    s_i = gains.integral_gain
    if not s_i:
        return {"u_eq (signDO, STA)": LinearLaw.static(u_eq),
                "u_eq + UDE": LinearLaw.integral(s, gains.k2 / gains.tau, u_eq + s / gains.tau)}
    e3 = np.eye(s.size)[-1]
    u_eq = u_eq + s_i * e3
    ude = LinearLaw(np.array([[0.0, 0.0], [s_i, 0.0]]), np.vstack([e3, s]),
                    np.array([gains.k * s_i + s_i / gains.tau, gains.k2 / gains.tau]), u_eq + s / gains.tau)
    return {"u_eq (signDO, STA)": LinearLaw.integral(e3, gains.k * s_i, u_eq), "u_eq + UDE": ude}


def smc_margins(spec, gains):
    return {name: margin(spec.a, spec.b, law, spec.fin_lag, spec.delay) for name, law in smc_laws(spec.a, gains).items()}


def _keeps_margin(spec, margins):
    return all(m.phase_margin >= spec.phase_margin for m in margins.values())


# --- the measurement noise (point 8) ---------------------------------------------------------------------------

def noise_command_std(law, noise):
    """sigma_D [rad]: the std of the fin command the noise gives through the law's direct gain D (point 8)."""
    return math.sqrt(sum((float(d) * s) ** 2 for d, s in zip(law.d, noise)))


def hold_decay(sample_period, lag):
    """a = exp(-Ts / T): what is left of the fin's distance to its command after one hold (point 8)."""
    return math.exp(-sample_period / lag)


def noise_fin_rate_std(spec, law):
    """sigma_rate [rad/s] of point 8: the std of the fin's rate just after a noise sample,
    sqrt(2 / (1 + a)) sigma_D / T."""
    a = hold_decay(spec.sample_period, spec.fin_lag)
    return math.sqrt(2.0 / (1.0 + a)) * noise_command_std(law, spec.noise) / spec.fin_lag


def noise_fin_mean_rate(spec, law):
    """The fin's mean rate [rad/s] the noise alone gives (point 8): (2 / sqrt(pi)) sigma_D (1 - a) / (Ts sqrt(1 + a)),
    and sqrt(2 / pi) sigma_D / T in the limit Ts -> 0."""
    sigma_d = noise_command_std(law, spec.noise)
    if spec.sample_period == 0.0:
        return math.sqrt(2.0 / math.pi) * sigma_d / spec.fin_lag
    a = hold_decay(spec.sample_period, spec.fin_lag)
    return 2.0 / math.sqrt(math.pi) * sigma_d * (1.0 - a) / (spec.sample_period * math.sqrt(1.0 + a))


def keeps_noise(spec, law):
    """Point 8: NOISE_SIGMAS sigma_rate within the fin rate limit (true without noise)."""
    return not any(spec.noise) or NOISE_SIGMAS * noise_fin_rate_std(spec, law) <= spec.fin_rate


def _smc_keeps(spec, gains):
    """The conditions of points 3 and 8 on every sliding-mode loop of the gains."""
    if not _keeps_margin(spec, smc_margins(spec, gains)):
        return False
    return all(keeps_noise(spec, law) for law in smc_laws(spec.a, gains).values())


def _fastest(keeps, low, high):
    """The largest x in [low, high] with keeps(x), keeps(low) true and keeps(high) false, by bisection in log."""
    for _ in range(SEARCH_REFINEMENT):
        middle = math.sqrt(low * high)
        low, high = (middle, high) if keeps(middle) else (low, middle)
    return low


def _largest_keeping(keeps, grid, what, condition):
    """The largest x (on the ascending grid, then refined) with keeps(x); DesignError if none on the grid.

    Searched from the top: the margin falls as the bandwidth grows, but very slow designs can lose it too
    (their loops cross over more than once), so the first x that keeps it from above is the answer. If no x of
    the grid keeps it (the noise of point 8 can leave a window narrower than the grid's spacing between the
    margin of a slow integral surface and the noise of a fast one), the search is repeated once on a grid
    FINER_GRID times finer."""
    if keeps(grid[-1]):
        raise DesignError(f"{what} up to {grid[-1]:g} keeps {condition}: the rule sets no limit in range")
    for search in (grid, np.geomspace(grid[0], grid[-1], (len(grid) - 1) * FINER_GRID + 1)):
        for low, high in zip(search[-2::-1], search[:0:-1]):
            if keeps(low):
                return _fastest(keeps, low, high)
    raise DesignError(f"no {what} from {grid[0]:g} to {grid[-1]:g} keeps {condition}")


def sliding_bandwidth(spec):
    """w_s of point 3: the largest double pole -w_s (triple with the integral surface) whose sliding-mode loops
    keep the phase margin and, with noise, the noise within the fin rate limit (point 8)."""
    return _largest_keeping(lambda w: _smc_keeps(spec, smc_gains(spec.a, spec.b, (-w, -w), spec.integral)),
                            BANDWIDTHS, "sliding bandwidth w_s [rad/s]", spec.margin_text())


# --- LQI at the same margin ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class LqiGains:
    kx: tuple
    ki: float  # 1/s
    error_weight: float  # Bryson's e_max [unit of x3]


def lqi_design(spec):
    """LqiGains with the smallest Bryson e_max whose loop keeps the phase margin (point 3)."""
    def gains(e_max):
        kx, ki = lqi_gains(spec.a, spec.b, *bryson_weights(e_max, INTEGRAL_TIME, spec.fin_limit))
        return LqiGains(kx, ki, e_max)

    def keeps(e_max):
        g = gains(e_max)
        law = LinearLaw.integral(np.eye(spec.b.size)[-1], g.ki, g.kx)
        return (margin(spec.a, spec.b, law, spec.fin_lag, spec.delay).phase_margin >= spec.phase_margin
                and keeps_noise(spec, law))

    return gains(1.0 / _largest_keeping(lambda x: keeps(1.0 / x), TIGHTNESS, "LQI tightness 1/e_max",
                                        spec.margin_text()))


def lqi_law(spec, lqi):
    return LinearLaw.integral(np.eye(spec.b.size)[-1], lqi.ki, lqi.kx)


def lqi_margin(spec, lqi):
    return margin(spec.a, spec.b, lqi_law(spec, lqi), spec.fin_lag, spec.delay)


def design_laws(spec, smc, lqi):
    """{loop: LinearLaw} of every controller of a design: the sliding-mode loops and LQI's."""
    return smc_laws(spec.a, smc) | {"LQI": lqi_law(spec, lqi)}


# --- what the reference needs and the lumped disturbance ---------------------------------------------------------

@dataclass(frozen=True)
class ReferenceNeeds:
    """Peaks, for every reference within the limits, of what the nominal plane needs to follow it exactly."""

    fin: float  # |delta_ff|max [rad]
    states: tuple  # |x_j|max of the states but the tracked one
    rates: tuple  # |x_j'|max of the same


def reference_needs(a, b, limits):
    """ReferenceNeeds of the nominal plane (auv_cosim.design.bounds)."""
    nums, den = numerators(a, b, np.eye(b.size))
    output = nums[-1]
    return ReferenceNeeds(
        float(peak(divide_by_s(den), output, limits, "the feedforward fin")),
        tuple(float(peak(divide_by_s(n), output, limits, f"state x{j + 1}")) for j, n in enumerate(nums[:-1])),
        tuple(float(peak(n, output, limits, f"the rate of x{j + 1}")) for j, n in enumerate(nums[:-1])))


@dataclass(frozen=True)
class Mismatch:
    """S (A_p - A) and S (b_p - b) of one plant of the uncertainty grid."""

    p: float
    s_da: tuple
    s_db: float

    def on_states(self, ranges):
        return sum(abs(v) * r for v, r in zip(self.s_da, ranges))


def mismatches(spec, surface):
    """Mismatch of every plant; DesignError if one acts through the tracked state (unbounded) or its fins act the
    other way (1 + S db <= 0)."""
    s = np.array(surface)
    found = []
    for p, a_p, b_p in spec.plants:
        s_da, s_db = s @ (a_p - spec.a), float(s @ (b_p - spec.b))
        if abs(s_da[-1]) > 1e-12 * max(1.0, np.max(np.abs(s @ spec.a))):
            raise DesignError(f"the plant at p' = {p:g} has S dA_3 = {s_da[-1]:.3g}: its mismatch acts through the "
                              "tracked state, whose range the reference does not bound")
        effectiveness = float(s @ b_p)  # 1 + S db, as S b = 1; computed so, a plant without fins gives 0 exactly
        if not effectiveness > 0.0:
            raise DesignError(f"the plant at p' = {p:g} has 1 + S db = {effectiveness:.3g}: its fins act the other way")
        found.append(Mismatch(p, tuple(float(v) for v in s_da[:-1]), s_db))
    return tuple(found)


# --- the budget and the verdict --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Budget:
    """The bounds of points 4 and 6, and what would fit."""

    needs: ReferenceNeeds
    lumped: float  # |e|max [rad]
    lumped_rate: float  # |e'|max [rad/s]
    fin: float  # fin angle needed [rad]
    fin_rate: float  # fin rate needed [rad/s]
    worst: float  # p' of the plant that needs the most fin
    largest_disturbance: float  # |d|max that fits the angle, with this reference [rad] (< 0: none does)
    reference_scale: float  # factor on the reference limits that fits the angle, with this disturbance
    largest_disturbance_rate: float  # |d'|max that fits the rate [rad/s]


def budget(spec, needs, plants):
    """Budget of points 4 and 6 of the rule."""
    lumped = max(spec.disturbance + m.on_states(needs.states) + abs(m.s_db) * spec.fin_limit for m in plants)
    lumped_rate = max(spec.disturbance_rate + m.on_states(needs.rates) + abs(m.s_db) * spec.fin_rate for m in plants)
    angle = {m.p: (needs.fin + spec.disturbance + m.on_states(needs.states)) / (1.0 + m.s_db) for m in plants}
    rate = max((spec.disturbance_rate + m.on_states(needs.rates)) / (1.0 + m.s_db) for m in plants)
    worst = max(angle, key=angle.get)
    room = [spec.fin_limit * (1.0 + m.s_db) for m in plants]
    return Budget(
        needs, float(lumped), float(lumped_rate), float(angle[worst]), float(rate), worst,
        float(min(r - needs.fin - m.on_states(needs.states) for r, m in zip(room, plants))),
        float(min(max(0.0, r - spec.disturbance) / (needs.fin + m.on_states(needs.states))
                  for r, m in zip(room, plants))),
        float(min(spec.fin_rate * (1.0 + m.s_db) - m.on_states(needs.rates) for m in plants)))


@dataclass(frozen=True)
class PlaneDesign:
    """A design by the rule of this module: gains, margins, budget and verdict."""

    spec: Specification
    smc: SmcGains
    k1: float  # signDO [rad]
    sta_l: float  # STA bound L [rad/s]
    k3: float  # STA K3 = 1.5 sqrt(L), the gain on |sigma|^(1/2) of the StaSmc FMU
    k4: float  # STA [rad/s]
    lqi: LqiGains
    margins: dict  # {loop: loops.Margin}
    budget: Budget
    problems: tuple  # one line each; empty when the design fits
    simulation: object = None  # auv_cosim.design.simulation.Simulation once simulated (with_simulation), else None

    @property
    def feasible(self):
        return not self.problems


def _margin_problems(spec, margins):
    """The loops of given poles that miss the phase margin, and the fastest double (triple) pole that keeps it."""
    short = [f"the {name} loop has {m.phase_margin:.1f} deg of phase margin at the fin input"
             for name, m in margins.items() if m.phase_margin < spec.phase_margin]
    if not short:
        return []
    poles = "triple" if spec.integral else "double"
    return [f"{', '.join(short)}, below the {spec.phase_margin:g} deg of the rule: the fastest {poles} sliding pole "
            f"that keeps it is {-sliding_bandwidth(spec):.4g} rad/s"]


def _noise_problems(spec, laws):
    """The loops (of given poles) whose noise passes point 8's bound, one line."""
    short = [f"the noise drives the {name} loop's fin rate with {noise_fin_rate_std(spec, law):.3g} rad/s std"
             for name, law in laws.items() if not keeps_noise(spec, law)]
    if not short:
        return []
    return [f"{', '.join(short)}, beyond {spec.fin_rate:g} / {NOISE_SIGMAS:g} rad/s (point 8): the fastest "
            f"{'triple' if spec.integral else 'double'} sliding pole that keeps it is {-sliding_bandwidth(spec):.4g} rad/s"]


def _problems(spec, margins, b, laws):
    """What does not fit, one line each (point 6, and the margin and noise of given poles)."""
    found = _margin_problems(spec, margins) + _noise_problems(spec, laws)
    if b.fin > spec.fin_limit:
        fits = (f"the largest current that fits is {b.largest_disturbance:.3g} rad" if b.largest_disturbance > 0.0
                else "no current fits")
        found.append(
            f"the reference and the disturbance need {b.fin:.3g} rad of fin (feedforward {b.needs.fin:.3g} + current "
            f"{spec.disturbance:.3g} + model mismatch, over 1 + S db at p' = {b.worst:+.3g}), beyond the fin limit "
            f"{spec.fin_limit:g} rad: {fits}, or the reference within {b.reference_scale:.3g} x its limits "
            f"({_limits_text(spec.reference.scaled(b.reference_scale))})")
    if b.fin_rate > spec.fin_rate:
        found.append(f"the disturbance needs the fin to move at {b.fin_rate:.3g} rad/s, beyond its rate limit "
                     f"{spec.fin_rate:g} rad/s: the largest current rate that fits is "
                     f"{max(0.0, b.largest_disturbance_rate):.3g} rad/s")
    return tuple(found)


def _limits_text(limits):
    return f"rate {limits.rate:.3g}, acceleration {limits.acceleration:.3g}, jerk {limits.jerk:.3g}"


def design(spec):
    """The PlaneDesign of a Specification."""
    poles = spec.poles
    if poles is None:
        w = sliding_bandwidth(spec)
        poles = (-w, -w)
    smc = smc_gains(spec.a, spec.b, poles, spec.integral)
    plants = mismatches(spec, smc.surface)  # a plant the rule cannot design for is refused before the searches
    margins = smc_margins(spec, smc)
    lqi = lqi_design(spec)
    margins["LQI"] = lqi_margin(spec, lqi)
    needs = reference_needs(spec.a, spec.b, spec.reference)
    b = budget(spec, needs, plants)
    sta_l = spec.margin * b.lumped_rate
    return PlaneDesign(spec, smc, spec.margin * b.lumped, sta_l, LEVANT_K3 * math.sqrt(sta_l), LEVANT_K4 * sta_l,
                       lqi, margins, b, _problems(spec, margins, b, design_laws(spec, smc, lqi)))


def plane_design(**specification):
    """design(specify(**specification)): see specify() for the arguments."""
    return design(specify(**specification))
