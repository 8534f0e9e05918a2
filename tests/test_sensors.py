"""The AuvSensors FMU (plant_fmu/auv_sensors/) against closed forms and statistics: pass-through, latency,
quantisation, white noise, the bias random walk, sample-and-hold, Python and C bit for bit, FMU states, and
hostile parameters and states refused by name. Most runs are on the native FMU (the pythonfmu FMU gives the
same numbers bit for bit, checked here and in tests/test_native_crosscheck.py)."""
import json
import math
import struct

import numpy as np
import pytest

from auv_cosim.plant_fmu.auv_sensors.model import CHANNEL_NAMES, CHANNELS, MAX_LATENCY_STEPS
from tests.native_support import FMI_ERROR, Driven, recorded_inputs, run
from tests.test_native_hostile_states import _model_span, _refused, _signed

H = 1e-3  # s, the base step
QUIET = {f"{name}_{key}": 0.0 for name in CHANNEL_NAMES for key in ("noise_std", "bias_0", "bias_walk", "resolution")}


def quiet(**settings):
    """Parameters of a sensor with no noise, bias or quantisation, sampling every step of H, no latency; then
    the given settings."""
    parameters = {**QUIET, **{f"{name}_sample_period": H for name in CHANNEL_NAMES}}
    return {**parameters, **settings}


@pytest.fixture(scope="module")
def variants(fmu_dir, native_fmu_dir):
    return {"python": fmu_dir / "AuvSensors.fmu", "native": native_fmu_dir / "AuvSensors.fmu"}


def _bits(rows):
    return [struct.pack(f"{len(row)}d", *row) for row in rows]


def _signal(k, i):
    """A known input: channel i at step k."""
    return math.sin(0.01 * (i + 1) * k) + 0.1 * i


@pytest.mark.parametrize("variant", ["python", "native"])
def test_with_nothing_added_and_the_period_of_the_step_the_input_passes_through_bit_for_bit(variants, variant):
    inputs = recorded_inputs(6, 300, seed=3) + [[-0.0, 5e-324, -1e300, 1e-310, math.pi, -math.e]]
    rows = run(variants[variant], quiet(), inputs, H)
    # after initialisation the output is the input set so far (0.0), after step k the input held over it
    assert _bits(rows) == _bits([[0.0] * 6] + inputs)


def _known_run(path, parameters, steps):
    """The outputs after initialisation (the input set to the signal at step 0) and after steps 1..steps (the
    input held over step k: the signal at k)."""
    start = {name: _signal(0, i) for i, name in enumerate(CHANNEL_NAMES)}
    return run(path, {**parameters, **start}, [[_signal(k, i) for i in range(6)] for k in range(1, steps + 1)], H)


def test_a_latency_of_n_steps_shifts_a_known_signal_by_n_steps(variants):
    latencies = (0, 1, 5, 17, 100, MAX_LATENCY_STEPS)
    steps = 1300
    rows = _known_run(variants["native"], quiet(**{f"{n}_latency": L for n, L in zip(CHANNEL_NAMES, latencies)}),
                      steps)
    for i, latency in enumerate(latencies):
        expected = [_signal(max(k - latency, 0), i) for k in range(steps + 1)]
        assert [row[i] for row in rows] == expected, CHANNEL_NAMES[i]


def test_quantisation_rounds_to_the_nearest_multiple_of_the_resolution_half_to_even(variants):
    resolutions = (0.25, 1e-3, math.radians(0.01), 0.1, 0.05, 0.005)
    inputs = recorded_inputs(6, 2000, seed=4)
    halves = (0.625, -0.625, 0.875, 0.125, -0.125)  # (2k + 1) / 2 steps of 0.25: to the even k
    inputs += [[x, 0.0, 0.0, 0.0, 0.0, 0.0] for x in halves]
    rows = np.array(run(variants["native"], quiet(**{f"{n}_resolution": r for n, r in zip(CHANNEL_NAMES,
                                                                                          resolutions)}),
                        inputs, H)[1:])
    x = np.array(inputs)
    r = np.array(resolutions)
    assert np.array_equal(rows, r * np.round(x / r))  # numpy rounds half to even
    assert np.all(np.abs(rows - x) <= r / 2 * (1 + 1e-12))
    assert _bits([rows[-5:, 0]]) == _bits([[0.5, -0.5, 1.0, 0.0, 0.0]])  # +0.0, as Python's round gives it
    # the output is a whole multiple of the resolution
    assert np.allclose(rows / r, np.round(rows / r), rtol=0, atol=1e-6)


def test_the_white_noise_has_the_standard_deviation_of_its_parameter_and_no_memory(variants):
    stds = (0.01, 0.002, math.radians(0.2), 0.003, math.radians(0.1), 0.02)  # psi, z: the design note's
    n = 20000
    rows = np.array(run(variants["native"], quiet(**{f"{c}_noise_std": s for c, s in zip(CHANNEL_NAMES, stds)}),
                        [[0.0] * 6] * n, H)[1:])
    for i, std in enumerate(stds):
        samples = rows[:, i]
        # the sample std of n normal draws has the standard error std / sqrt(2 (n - 1)); the mean std / sqrt(n)
        assert abs(samples.std(ddof=1) - std) < 5 * std / math.sqrt(2 * (n - 1)), CHANNEL_NAMES[i]
        assert abs(samples.mean()) < 5 * std / math.sqrt(n)
        lag1 = np.corrcoef(samples[:-1], samples[1:])[0, 1]
        assert abs(lag1) < 5 / math.sqrt(n)
    assert len({tuple(column) for column in rows.T}) == 6  # each channel draws its own numbers


def test_the_bias_random_walk_grows_its_variance_as_its_parameter_squared_times_time(variants):
    """Input 0, no noise: the output is the bias b(t_j). Its increments over tau are independent with variance
    bias_walk^2 tau, for every tau: checked for tau = 1, 10 and 100 sample periods on non-overlapping spans,
    at two sample periods (the walk per sqrt(s), not per sample)."""
    walks = (0.01, 0.002, math.radians(0.05), 0.001, 0.003, 0.004)
    periods = (H, 10 * H, H, 5 * H, 2 * H, H)
    n = 40000
    parameters = quiet(**{f"{c}_bias_walk": w for c, w in zip(CHANNEL_NAMES, walks)},
                       **{f"{c}_sample_period": p for c, p in zip(CHANNEL_NAMES, periods)})
    rows = np.array(run(variants["native"], parameters, [[0.0] * 6] * n, H))
    for i, (walk, period) in enumerate(zip(walks, periods)):
        every = round(period / H)
        bias = rows[::every, i]  # one value per sample period (the first at t0: the bias 0)
        assert bias[0] == 0.0
        for lag in (1, 10, 100):
            increments = np.diff(bias[::lag])
            count = len(increments)
            expected = walk ** 2 * lag * period
            # the variance estimate of count normal values has the relative standard error sqrt(2 / count)
            assert abs(np.mean(increments ** 2) / expected - 1) < 5 * math.sqrt(2 / count), (CHANNEL_NAMES[i], lag)


def test_sample_and_hold_with_latency_follows_the_closed_form(variants):
    """y_k = x at the sample N floor((k - L) / N) for k >= L, the first sample before: N = 1..7, L = 0..5."""
    everies, latencies = (4, 1, 7, 2, 3, 5), (3, 0, 5, 1, 2, 0)
    steps = 400
    parameters = quiet(**{f"{c}_sample_period": N * H for c, N in zip(CHANNEL_NAMES, everies)},
                       **{f"{c}_latency": L for c, L in zip(CHANNEL_NAMES, latencies)})
    rows = _known_run(variants["native"], parameters, steps)
    for i, (N, L) in enumerate(zip(everies, latencies)):
        expected = [_signal(N * ((k - L) // N) if k >= L else 0, i) for k in range(steps + 1)]
        assert [row[i] for row in rows] == expected, CHANNEL_NAMES[i]


EVERYTHING = {"v_noise_std": 0.01, "v_bias_walk": 0.003, "v_latency": 3, "v_sample_period": 0.02,
              "r_resolution": 0.01, "r_bias_0": 0.002, "psi_latency": 7, "psi_bias_walk": 0.001,
              "q_bias_walk": 0.1, "q_noise_std": 0.2, "q_resolution": 0.05, "theta_sample_period": 0.01,
              "z_latency": 250, "z_bias_walk": 0.01, "seed": 2 ** 31 - 6}


def test_python_and_c_give_the_same_measurements_bit_for_bit(variants):
    inputs = recorded_inputs(6, 3000, seed=5)
    python, native = (run(variants[v], EVERYTHING, inputs, 1e-2, start=-0.05) for v in ("python", "native"))
    assert _bits(python) == _bits(native)
    assert len(set(map(tuple, python))) > 2000  # every step moves some channel


@pytest.mark.parametrize("variant", ["python", "native"])
def test_a_saved_state_set_into_a_fresh_instance_continues_bit_for_bit(variants, variant):
    inputs = recorded_inputs(6, 400, seed=6)
    path = variants[variant]
    original = Driven(path, "original")
    assert original.initialise(EVERYTHING) == 0
    vrs = [original.vr(n) for n in CHANNEL_NAMES]
    rows = []
    for k, row in enumerate(inputs):
        if k == 137:
            saved = bytes(original.fmu.serializeFMUstate(original.fmu.getFMUstate()))
        original.fmu.setReal(vrs, row)
        original.fmu.doStep(k * H, H)
        rows.append(original.outputs())
    fresh = Driven(path, "fresh")  # neither parameters nor initialisation: the state brings both
    assert fresh.status("setFMUstate", fresh.fmu.deSerializeFMUstate(saved)) == 0, fresh.errors()
    continued = []
    for k, row in enumerate(inputs[137:], start=137):
        fresh.fmu.setReal(vrs, row)
        fresh.fmu.doStep(k * H, H)
        continued.append(fresh.outputs())
    assert _bits(continued) == _bits(rows[137:])
    original.free()
    fresh.free()


HOSTILE_PARAMETERS = [
    ({"psi_latency": MAX_LATENCY_STEPS + 1}, "psi_latency = 251 must be in [0, 250] base steps"),
    ({"z_noise_std": -0.02}, "z_noise_std = -0.02 must be non-negative and finite (0 <= z_noise_std < inf) [m]"),
    ({"r_bias_walk": math.inf}, "r_bias_walk = inf must be non-negative and finite"),
    ({"q_resolution": math.nan}, "q_resolution = nan must be non-negative and finite"),
    ({"v_bias_0": -math.inf}, "v_bias_0 = -inf must be a finite number"),
    ({"theta_sample_period": 0.0}, "theta_sample_period = 0.0 must be positive and finite"),
    ({"v_latency": -1}, "v_latency = -1 must be a non-negative integer"),
]


@pytest.mark.parametrize("variant", ["python", "native"])
@pytest.mark.parametrize("parameters, message", HOSTILE_PARAMETERS)
def test_hostile_parameters_are_refused_by_name(variants, variant, parameters, message):
    driven = Driven(variants[variant], "sensors")
    assert driven.initialise(parameters) == FMI_ERROR
    assert any(message in text for text in driven.errors()), driven.errors()
    driven.free()


STEP_REFUSALS = [
    ({"psi_sample_period": 0.0015}, [H], "psi_sample_period = 0.0015 s is not a whole multiple of the step 0.001 s "
                                         "(1.5 steps)"),
    ({}, [0.1], "v_sample_period = 0.05 s is not a whole multiple of the step 0.1 s (0.5 steps)"),
    ({"z_sample_period": 1e300}, [H], "z_sample_period = 1e+300 s is 1e+303 steps of 0.001 s: at most 1000000"),
    ({}, [H, H, 2 * H], "step 0.002 s differs from the base step 0.001 s of the first step: the sensor counts "
                        "v_latency and v_sample_period in base steps"),
]


@pytest.mark.parametrize("variant", ["python", "native"])
@pytest.mark.parametrize("parameters, steps, message", STEP_REFUSALS)
def test_a_step_that_the_sample_period_is_no_whole_multiple_of_is_refused_by_name(variants, variant, parameters,
                                                                                  steps, message):
    driven = Driven(variants[variant], "sensors")
    assert driven.initialise(parameters) == 0
    t = 0.0
    for h in steps[:-1]:
        assert driven.status("doStep", t, h) == 0
        t += h
    before = driven.outputs()
    assert driven.status("doStep", t, steps[-1]) == FMI_ERROR
    assert any(message in text for text in driven.errors()), driven.errors()
    assert driven.outputs() == before
    driven.free()


@pytest.mark.parametrize("variant", ["python", "native"])
def test_steps_within_1e_6_of_the_base_step_count_as_base_steps(variants, variant):
    """fmpy's steps between communication points, t_{n+1} - t_n from 2.0 by 1 ms, differ from 1 ms by ulps:
    they are taken, and a channel at 2 ms still samples every second step."""
    grid = [2.0 + n * H for n in range(41)]
    steps = [t_next - t for t, t_next in zip(grid, grid[1:])]
    assert len(set(steps)) > 1
    driven = Driven(variants[variant], "sensors")
    assert driven.initialise(quiet(psi_sample_period=2 * H), start=2.0) == 0
    psi = []
    for k, (t, h) in enumerate(zip(grid, steps), start=1):
        driven.set("psi", float(k))
        assert driven.status("doStep", t, h) == 0, driven.errors()
        psi.append(driven.outputs()[CHANNEL_NAMES.index("psi")])
    assert psi == [float(2 * (k // 2)) for k in range(1, 41)]
    driven.free()


# -- crafted states ------------------------------------------------------------------------------------------
def _python_state(driven):
    blob = bytes(driven.fmu.serializeFMUstate(driven.fmu.getFMUstate()))
    return json.loads(blob.split(b"\n", 1)[1])  # behind the header and its digest


def _python_blob(state):
    from auv_cosim.fmi.fmu_state import to_bytes

    return to_bytes(state)


PYTHON_DAMAGE = [
    (lambda channel: channel.update(head=9), "psi.head = 9 is outside [0, 7]"),
    (lambda channel: channel.update(every=3), "psi.every = 3 is not the steps per sample of its base step 0.001 s"),
    (lambda channel: channel.update(phase=50), "psi.phase = 50 is outside [0, 49]"),
    (lambda channel: channel.update(base_step=0.003), "psi.base_step = 0.003"),
    (lambda channel: channel.update(bias=0.5), "psi.bias = 0.5 is not bias_0 = 0.0, but the bias does not walk"),
]


@pytest.mark.parametrize("damage, message", PYTHON_DAMAGE)
def test_a_python_state_whose_counters_the_channel_cannot_hold_is_refused_by_name(variants, damage, message):
    driven = Driven(variants["python"], "sensors")
    assert driven.initialise({"psi_latency": 7}) == 0
    for k in range(5):
        driven.fmu.doStep(k * H, H)
    state = _python_state(driven)
    damage(state["internal"][CHANNEL_NAMES.index("psi")])
    before = driven.outputs()
    assert driven.status("setFMUstate", driven.fmu.deSerializeFMUstate(_python_blob(state))) == FMI_ERROR
    assert any(message in text for text in driven.errors()), driven.errors()
    assert driven.outputs() == before
    driven.free()


CHANNEL_FIELDS = struct.Struct("<5d2i2d4i")  # model.c's Channel up to the ring: 5 settings, size, has_bias,
# bias, base_step, every, phase, head, unused


def _channel_offset(blob, index):
    start, end = _model_span(blob)
    size = (end - start) // len(CHANNELS)
    return start + index * size


NATIVE_DAMAGE = [  # field index in CHANNEL_FIELDS, value, words of the refusal
    (9, 3, "psi.every = 3 is not the steps per sample of its base step (50)"),
    (10, 50, "psi.phase = 50 is outside [0, 49]"),
    (11, 8, "psi.head = 8 is outside [0, 7]"),
    (7, 0.5, "psi.bias = 0.5 is not bias_0 = 0.0, but the bias does not walk"),
    (8, -1e-3, "psi.base_step = -0.001 s is no base step of its sample period"),
    (0, 1.0, "channels[2] (psi: its settings) is not what the state's parameters build"),
    (7, math.nan, "psi.bias = nan is not finite"),
]


@pytest.mark.parametrize("field, value, words", NATIVE_DAMAGE)
def test_a_native_state_whose_channel_data_the_model_cannot_hold_is_refused_by_name(variants, field, value, words):
    driven = Driven(variants["native"], "sensors")
    assert driven.initialise({"psi_latency": 7}) == 0
    for k in range(5):
        driven.fmu.doStep(k * H, H)
    blob = bytearray(driven.fmu.serializeFMUstate(driven.fmu.getFMUstate()))
    at = _channel_offset(blob, CHANNEL_NAMES.index("psi"))
    fields = list(CHANNEL_FIELDS.unpack_from(blob, at))
    assert fields[5] == 8 and fields[9] == 50 and fields[8] == H  # size, every, base_step as built and stepped
    fields[field] = value
    CHANNEL_FIELDS.pack_into(blob, at, *fields)
    _refused(driven, _signed(blob), words)
    driven.free()


def test_a_native_state_with_a_sample_beyond_the_latency_is_refused(variants):
    driven = Driven(variants["native"], "sensors")
    assert driven.initialise({"psi_latency": 7}) == 0
    driven.fmu.doStep(0.0, H)
    blob = bytearray(driven.fmu.serializeFMUstate(driven.fmu.getFMUstate()))
    ring = _channel_offset(blob, CHANNEL_NAMES.index("psi")) + CHANNEL_FIELDS.size
    struct.pack_into("<d", blob, ring + 8 * 9, 0.25)  # slot 9 of a ring of 8
    _refused(driven, _signed(blob), "psi.ring[9] is beyond the latency but not empty")
    driven.free()
