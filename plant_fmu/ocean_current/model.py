"""Ocean currents: the paper's lumped, matched disturbances (eqs. 49-51), and the water velocity itself.

Matched form: each plane gets d(t) in input units (rad of equivalent fin angle): the
plant sees b (delta + d). Physical form, for a plant that takes the current as moving
water (the 6-DOF NpsAuv): the speed Vc [m/s] and the direction beta_c [rad, where the
water flows towards, from north, NED] of the horizontal current, and the vertical water
velocity wc [m/s, positive down], each from its own generator (water_profile): constant,
a sinusoid, a seeded Gauss-Markov process, or one of the paper's shapes read in m/s.

The paper's shapes in m/s (a documented mapping, so that they can be run on the 6-DOF
vehicle): the steering plane's d_y becomes the speed of a beam current (Vc with the
profile's name, beta_c = pi/2, across a vehicle heading north), the diving plane's d_z the
vertical velocity (wc with the profile's name); a negative value flows the other way.
Realistic currents are far weaker: ocean currents are typically 0.1-1 m/s, surface
currents rarely exceed 2 m/s, vertical velocities are mm/s to cm/s. Read in m/s,
(49) sin(0.2 t) stays within 1 m/s, (50) 2.5 sin(t + pi/2) exceeds any ocean current, and
(51) 2 + 5 sin(1.8 t - pi/2), from -3 to 7 m/s, is faster than the vehicle itself
(u0 = 1.83 m/s): the shapes test a controller, they are not a sea state.

Profiles are pure functions of time, or a seeded Gauss-Markov process sampled on a fixed
grid, so the output never depends on wall time nor on the communication step.
"""
import math
import random

# Disturbance profiles d = bias + amplitude * sin(omega t + phase), eqs. (49)-(51)
# and the benchmark's disturbances of section 3.2.4.
PROFILES = {
    "slow": (0.0, 1.0, 0.2, 0.0),  # eq. (49): sin(0.2 t)
    "fast1": (0.0, 2.5, 1.0, math.pi / 2),  # eq. (50): 2.5 sin(t + pi/2)
    "fast2": (2.0, 5.0, 1.8, -math.pi / 2),  # eq. (51): 2 + 5 sin(1.8 t - pi/2)
    "benchmark_fast": (0.0, 5.0, 1.2, 0.0),  # section 3.2.4: 5 sin(1.2 t)
}
PROFILE_NAMES = frozenset(PROFILES) | {"none", "sine", "gauss_markov"}
WATER_PROFILE_NAMES = PROFILE_NAMES | {"constant"}  # the physical channels Vc, beta_c, wc (water_profile)
MAX_SAMPLES_PER_CALL = 1_000_000  # a Gauss-Markov value that needs more draws is refused (about 1 s)


class Sinusoid:
    """d = bias + amplitude * sin(omega t + phase)."""

    def __init__(self, bias, amplitude, omega, phase):
        self.bias, self.amplitude, self.omega, self.phase = bias, amplitude, omega, phase

    def value(self, t):
        try:
            return self.bias + self.amplitude * math.sin(self.omega * t + self.phase)
        except ValueError:  # math.sin(inf): omega t overflowed
            raise ValueError(f"sin(omega t + phase) at t = {t!r} with omega = {self.omega!r}: the angle overflows "
                             "floating point") from None

    def save(self):
        return None

    def restore(self, state):
        pass


class GaussMarkov:
    """First-order Gauss-Markov current, saturated, linearly interpolated in time.

    Samples c_n at t = n Ts: c_0 = 0, c_{n+1} = clamp(a c_n + std sqrt(1 - a^2) w_n, +-limit),
    a = exp(-Ts / time_constant), w_n ~ N(0, 1) from random.Random(seed). The output
    is mean + c(t), interpolated linearly between samples.
    """

    def __init__(self, mean, std, time_constant, limit, sample_time, seed):
        self.mean, self.std, self.limit, self.sample_time, self.seed = mean, std, limit, sample_time, seed
        self.a = math.exp(-sample_time / time_constant)
        self.noise_gain = std * math.sqrt(1.0 - self.a * self.a)
        self._reset()

    def _reset(self):
        self.rng = random.Random(self.seed)
        self.n = 0
        self.c_n = 0.0
        self.c_next = self._draw(0.0)

    def _draw(self, c):
        c = self.a * c + self.noise_gain * self.rng.gauss(0.0, 1.0)
        return self.limit if c > self.limit else -self.limit if c < -self.limit else c

    def value(self, t):
        position = t / self.sample_time
        ahead = position - self.n if position >= self.n else position  # draws needed (from 0 after a reset)
        if not ahead <= MAX_SAMPLES_PER_CALL:
            raise ValueError(f"t = {t!r} needs {ahead:.3g} Gauss-Markov samples of {self.sample_time!r} s in one call: "
                             f"at most {MAX_SAMPLES_PER_CALL} (take shorter steps or a longer sample time)")
        n = math.floor(position)
        if n < self.n:
            self._reset()
        while self.n < n:
            self.n += 1
            self.c_n = self.c_next
            self.c_next = self._draw(self.c_n)
        fraction = position - n
        return self.mean + self.c_n + fraction * (self.c_next - self.c_n)

    def save(self):
        version, internal, gauss_next = self.rng.getstate()
        return {"n": self.n, "c_n": self.c_n, "c_next": self.c_next,
                "rng": [version, list(internal), gauss_next]}

    def restore(self, state):
        self.n, self.c_n, self.c_next = state["n"], state["c_n"], state["c_next"]
        version, internal, gauss_next = state["rng"]
        self.rng.setstate((version, tuple(internal), gauss_next))


def current_profile(name, bias=0.0, amplitude=0.0, omega=0.0, phase=0.0, gm_mean=0.0, gm_std=0.1,
                    gm_time_constant=20.0, gm_limit=0.5, gm_sample_time=0.1, seed=1):
    """The disturbance generator selected by name: a paper profile, 'sine', 'gauss_markov' or 'none'."""
    if name in PROFILES:
        return Sinusoid(*PROFILES[name])
    if name == "none":
        return Sinusoid(0.0, 0.0, 0.0, 0.0)
    if name == "sine":
        return Sinusoid(bias, amplitude, omega, phase)
    if name == "gauss_markov":
        for label, value in (("gm_time_constant", gm_time_constant), ("gm_sample_time", gm_sample_time),
                             ("gm_limit", gm_limit)):
            if not value > 0.0:
                raise ValueError(f"{label} = {value!r} must be positive")
        if not gm_std >= 0.0:
            raise ValueError(f"gm_std = {gm_std!r} must not be negative")
        return GaussMarkov(gm_mean, gm_std, gm_time_constant, gm_limit, gm_sample_time, seed)
    raise ValueError(f"profile {name!r} is not one of {', '.join(sorted(PROFILE_NAMES))}")


def water_profile(name, mean=0.0, amplitude=0.0, omega=0.0, phase=0.0, std=0.0, time_constant=60.0, limit=1.0,
                  sample_time=0.1, seed=1):
    """The generator of one physical channel (Vc [m/s], beta_c [rad] or wc [m/s]) selected by name.

    'constant': mean; 'sine': mean + amplitude sin(omega t + phase); 'gauss_markov': mean plus the
    process of GaussMarkov (std, time_constant, limit, sample_time, seed); 'none': 0; a paper profile
    (slow, fast1, fast2, benchmark_fast): its formula, read in the channel's unit (the mapping of the
    module docstring).
    """
    if name == "constant":
        return Sinusoid(mean, 0.0, 0.0, 0.0)
    if name not in WATER_PROFILE_NAMES:
        raise ValueError(f"profile {name!r} is not one of {', '.join(sorted(WATER_PROFILE_NAMES))}")
    return current_profile(name, bias=mean, amplitude=amplitude, omega=omega, phase=phase, gm_mean=mean, gm_std=std,
                           gm_time_constant=time_constant, gm_limit=limit, gm_sample_time=sample_time, seed=seed)


class CurrentModel:
    """Disturbance generators as a component model: no inputs, one output per generator, evaluated at the end of
    each step (at the start time first); a pure function of time, or a seeded process sampled on a fixed grid."""

    def __init__(self, generators):
        self.generators = tuple(generators)

    def start(self, t0, inputs):
        return tuple(g.value(t0) for g in self.generators)

    def step(self, t, h, inputs):
        end = t + h
        return tuple(g.value(end) for g in self.generators)

    def save(self):
        return [g.save() for g in self.generators]

    def restore(self, state):
        for generator, saved in zip(self.generators, state):
            generator.restore(saved)
