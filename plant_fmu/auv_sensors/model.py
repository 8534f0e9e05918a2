"""The AUV's sensors: the six plane states the controllers read, each measured by its own channel.

A channel measures one quantity x (its input, held over each step) at its own sample period Ts, a whole
multiple N of the base step h the FMU is called with (N = Ts / h, fixed by the first step):
    sample j (at step k = j N):  s_j = Q(x_k + w_j + b_j),   w_j ~ N(0, noise_std^2)      (white noise)
                                 b_0 = bias_0,  b_{j+1} = b_j + bias_walk sqrt(Ts) n_j,  n_j ~ N(0, 1)
                                 so Var(b_j) = bias_walk^2 j Ts: bias_walk is the std per sqrt(s)
    quantisation:                Q(y) = resolution round(y / resolution) (half to even; none at resolution 0)
    sample-and-hold:             z_k = s_floor(k / N)
    latency of L base steps:     y_k = z_max(k - L, 0)   (before the first sample arrives: the first sample)
y_k is the output after the k-th step (k = 0: initialisation, from the inputs set so far). With noise,
bias, resolution and latency zero and Ts = h the output is the input, bit for bit: a term that is zero is
not added. w_j is drawn before n_j, each channel from its own random.Random(seed + channel index); the C
twin draws the same numbers (plant_fmu/common/python_random.c).

The defaults are the sensing of the measured study of issue 22 (docs/design/sensors.md): white noise of
0.2 deg on the heading and 2 cm on the depth, every controller input sampled at 20 Hz, nothing else; the other
channels have no noise by default, as in that study.
"""
import math
import random

MAX_LATENCY_STEPS = 250  # latency [base steps], 0..250: 0.25 s at the AUV systems' 1 ms step
MAX_SAMPLE_STEPS = 1_000_000  # base steps per sample period, 1..1e6 (the counter stays a 32-bit integer)
STEP_TOLERANCE = 1e-6  # relative: a step differs from the base step, a period from N steps, beyond this
TWO_52 = 2.0 ** 52  # a double of at least this magnitude is an integer: quantisation leaves it as it is
HEADING_NOISE = math.radians(0.2)  # rad: the design note's heading noise (0.2 deg)
DEPTH_NOISE = 0.02  # m: the design note's depth noise (2 cm)
SAMPLE_PERIOD = 0.05  # s: the design note's 20 Hz

# The channels, in the order of the inputs and outputs: name, unit, unit of the bias walk, what measures it,
# and the default noise std [unit]. The names are the AuvPlant's outputs (the NpsAuv's z_up is the diving x3).
CHANNELS = (
    ("v", "m/s", "m/s/sqrt(s)", "sway velocity (steering x1; a DVL)", 0.0),
    ("r", "rad/s", "rad/s/sqrt(s)", "yaw rate (steering x2; the AHRS's gyro)", 0.0),
    ("psi", "rad", "rad/sqrt(s)", "heading (steering x3; AHRS or compass), unwrapped as the controllers take it",
     HEADING_NOISE),
    ("q", "rad/s", "rad/s/sqrt(s)", "pitch rate (diving x1; the AHRS's gyro)", 0.0),
    ("theta", "rad", "rad/sqrt(s)", "pitch angle (diving x2; the AHRS)", 0.0),
    ("z", "m", "m/sqrt(s)", "depth or vertical position (diving x3; a pressure sensor)", DEPTH_NOISE),
)
CHANNEL_NAMES = tuple(channel[0] for channel in CHANNELS)
SETTINGS = ("noise_std", "bias_0", "bias_walk", "resolution", "latency", "sample_period")  # per channel


def quantise(value, resolution):
    """resolution round(value / resolution), rounding half to even; value itself at resolution 0."""
    if resolution == 0.0:
        return value
    steps = value / resolution
    return resolution * (float(round(steps)) if abs(steps) < TWO_52 else steps)


def samples_per_period(name, sample_period, h):
    """N = sample_period / h, a whole number of steps (to STEP_TOLERANCE of h); ValueError naming the channel's
    sample period otherwise."""
    ratio = sample_period / h
    if not ratio < MAX_SAMPLE_STEPS + 0.5:
        raise ValueError(f"{name}_sample_period = {sample_period!r} s is {ratio:.6g} steps of {h!r} s: at most "
                         f"{MAX_SAMPLE_STEPS} steps per sample")
    every = round(ratio)
    if every < 1 or abs(sample_period - every * h) > STEP_TOLERANCE * h:
        raise ValueError(f"{name}_sample_period = {sample_period!r} s is not a whole multiple of the step {h!r} s "
                         f"({ratio:.6g} steps): the sensor samples every N steps (to 1e-6 of a step)")
    return every


class Channel:
    """One measured quantity: noise, bias random walk, quantisation, sample-and-hold, latency (module docstring)."""

    def __init__(self, name, noise_std, bias_0, bias_walk, resolution, latency, sample_period, seed):
        if not 0 <= latency <= MAX_LATENCY_STEPS:
            raise ValueError(f"{name}_latency = {latency!r} must be in [0, {MAX_LATENCY_STEPS}] base steps")
        self.name, self.noise_std, self.bias_0, self.resolution = name, noise_std, bias_0, resolution
        self.sample_period, self.size, self.seed = sample_period, latency + 1, seed
        self.walk_gain = bias_walk * math.sqrt(sample_period)  # std of one sample's bias increment
        self.has_bias = bias_0 != 0.0 or bias_walk != 0.0
        self.rng = random.Random(seed)
        self.bias = bias_0
        self.base_step, self.every, self.phase, self.head = 0.0, 0, 0, 0  # no step yet
        self.ring = [0.0] * self.size  # z_k at index k mod (latency + 1)

    def _sample(self, x):
        value = x
        if self.noise_std != 0.0:
            value = value + self.noise_std * self.rng.gauss(0.0, 1.0)
        if self.has_bias:
            value = value + self.bias
        if self.walk_gain != 0.0:
            self.bias = self.bias + self.walk_gain * self.rng.gauss(0.0, 1.0)
        return quantise(value, self.resolution)

    def start(self, x):
        """Sample 0 from the input at the start time; before it reaches the output, the output is that sample."""
        self.ring = [self._sample(x)] * self.size
        return self.ring[0]

    def check_step(self, h):
        """ValueError unless h can be this channel's step: the base step (to 1e-6), or any whole fraction of the
        sample period at the first step."""
        if self.every == 0:
            samples_per_period(self.name, self.sample_period, h)
        elif abs(h - self.base_step) > STEP_TOLERANCE * self.base_step:
            raise ValueError(f"step {h!r} s differs from the base step {self.base_step!r} s of the first step: the "
                             f"sensor counts {self.name}_latency and {self.name}_sample_period in base steps (to "
                             "1e-6 of a step)")

    def step(self, x, h):
        """One base step with the input x held (check_step(h) passed); the output after it."""
        if self.every == 0:
            self.base_step, self.every = h, samples_per_period(self.name, self.sample_period, h)
        held = self.ring[self.head]
        self.phase += 1
        if self.phase == self.every:
            self.phase = 0
            held = self._sample(x)
        self.head = (self.head + 1) % self.size
        self.ring[self.head] = held
        return self.ring[(self.head + 1) % self.size]

    def save(self):
        version, internal, gauss_next = self.rng.getstate()
        return {"bias": self.bias, "base_step": self.base_step, "every": self.every, "phase": self.phase,
                "head": self.head, "ring": list(self.ring), "rng": [version, list(internal), gauss_next]}

    def restore(self, state):
        """Back to a saved state (of the form of save(), checked by the FMI layer), after checking what the
        channel keeps: its counters within their ranges and consistent with the base step, a bias that does not
        walk equal to bias_0; ValueError naming the field otherwise."""
        problem = self._state_problem(state)
        if problem:
            raise ValueError(f"its internal state {self.name}.{problem}")
        self.bias, self.base_step, self.every = state["bias"], state["base_step"], state["every"]
        self.phase, self.head, self.ring = state["phase"], state["head"], list(state["ring"])
        version, internal, gauss_next = state["rng"]
        self.rng.setstate((version, tuple(internal), gauss_next))

    def _state_problem(self, state):
        if self.walk_gain == 0.0 and state["bias"] != self.bias_0:
            return f"bias = {state['bias']!r} is not bias_0 = {self.bias_0!r}, but the bias does not walk"
        if not 0 <= state["head"] < self.size:
            return f"head = {state['head']!r} is outside [0, {self.size - 1}]"
        base_step, every = state["base_step"], state["every"]
        if base_step == 0.0:
            return None if every == 0 and state["phase"] == 0 else "every and phase must be 0 before the first step"
        try:
            expected = samples_per_period(self.name, self.sample_period, base_step) if base_step > 0.0 else None
        except ValueError as error:
            return f"base_step = {base_step!r}: {error}"
        if every != expected:
            return f"every = {every!r} is not the steps per sample of its base step {base_step!r} s ({expected})"
        return None if 0 <= state["phase"] < every else f"phase = {state['phase']!r} is outside [0, {every - 1}]"


class SensorsModel:
    """The channels as a component model: inputs and outputs in CHANNELS order (the outputs the measurements)."""

    def __init__(self, channels):
        self.channels = tuple(channels)

    def start(self, t0, inputs):
        return tuple(channel.start(x) for channel, x in zip(self.channels, inputs))

    def step(self, t, h, inputs):
        for channel in self.channels:  # every channel takes the step before any moves
            channel.check_step(h)
        return tuple(channel.step(x, h) for channel, x in zip(self.channels, inputs))

    def save(self):
        return [channel.save() for channel in self.channels]

    def restore(self, state):
        """Raises ValueError naming a field a channel refuses (the FMI layer restores into a fresh model, so
        a refused state leaves the FMU's own model as it was)."""
        for channel, saved in zip(self.channels, state):
            channel.restore(saved)


def auv_sensors(settings, seed):
    """The model from {channel: {setting: value}} (SETTINGS of every channel of CHANNEL_NAMES); channel i draws
    from random.Random(seed + i)."""
    return SensorsModel(Channel(name, *(settings[name][key] for key in SETTINGS), seed + i)
                        for i, name in enumerate(CHANNEL_NAMES))
