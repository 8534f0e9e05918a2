"""The OceanCurrent FMU's water velocity (Vc, beta_c, wc; plant_fmu/ocean_current/model.py) against its formulas, its
seeded processes and the paper's shapes read in m/s; the matched outputs d_y, d_z keep their paper values."""
import math

import numpy as np
import pytest

from auv_cosim.plant_fmu.ocean_current.model import GaussMarkov, water_profile
from auv_cosim.plant_fmu.ocean_current.fmu import FMU
from tests.fmu_runner import FmuInstance

WATER = ("Vc", "beta_c", "wc")


def times(steps, h=0.1):
    """The communication points of run: 0, then the end k h + h of every step, as the FMU computes it."""
    return np.array([0.0] + [k * h + h for k in range(steps)])


def run(fmu_dir, steps, h=0.1, **parameters):
    """(d_y, d_z, Vc, beta_c, wc) at the times(steps, h)."""
    current = FmuInstance(fmu_dir / "OceanCurrent.fmu", **parameters).initialize()
    names = ("d_y", "d_z", *WATER)
    trace = [current.get(*names)]
    for k in range(steps):
        current.step(k * h, h)
        trace.append(current.get(*names))
    current.close()
    return np.array(trace)


def test_defaults_are_a_realistic_steady_beam_current(fmu_dir):
    trace = run(fmu_dir, 50)
    assert np.all(trace[:, 2] == 0.5) and np.all(trace[:, 4] == 0.0)
    assert np.all(trace[:, 3] == math.pi / 2)  # flowing east
    t = 0.1 * np.arange(51)
    np.testing.assert_allclose(trace[:, 0], np.sin(0.2 * t), atol=1e-15)  # d_y, d_z: eq. (49) as before
    np.testing.assert_allclose(trace[:, 1], np.sin(0.2 * t), atol=1e-15)
    defaults = FMU.defaults()
    for name in ("Vc_mean", "Vc_amplitude", "Vc_std"):  # typical ocean currents: 0.1-1 m/s
        assert 0.0 < defaults[name] <= 1.0
    low, high = defaults["Vc_mean"] - defaults["Vc_limit"], defaults["Vc_mean"] + defaults["Vc_limit"]
    assert (low, high) == pytest.approx((0.1, 0.9), abs=1e-15)  # a Gauss-Markov speed within 0.1-0.9 m/s


def test_sine_and_constant_follow_their_formulas(fmu_dir):
    trace = run(fmu_dir, 200, Vc_profile="sine", Vc_mean=0.4, Vc_amplitude=0.3, Vc_omega=0.7, Vc_phase=0.2,
                beta_c_profile="sine", beta_c_mean=1.0, beta_c_amplitude=0.25, beta_c_omega=0.1,
                wc_profile="constant", wc_mean=0.02)
    t = 0.1 * np.arange(201)
    np.testing.assert_allclose(trace[:, 2], 0.4 + 0.3 * np.sin(0.7 * t + 0.2), atol=1e-15)
    np.testing.assert_allclose(trace[:, 3], 1.0 + 0.25 * np.sin(0.1 * t), atol=1e-15)
    assert np.all(trace[:, 4] == 0.02)


@pytest.mark.parametrize("profile, formula", [
    ("slow", lambda t: np.sin(0.2 * t)),  # eq. (49)
    ("fast1", lambda t: 2.5 * np.sin(t + math.pi / 2)),  # eq. (50)
    ("fast2", lambda t: 2.0 + 5.0 * np.sin(1.8 * t - math.pi / 2)),  # eq. (51)
])
def test_the_papers_shapes_read_in_metres_per_second(fmu_dir, profile, formula):
    trace = run(fmu_dir, 300, Vc_profile=profile, wc_profile=profile, profile_y=profile, profile_z=profile)
    t = 0.1 * np.arange(301)
    np.testing.assert_allclose(trace[:, 2], formula(t), atol=1e-14)  # Vc [m/s] = d_y's shape
    np.testing.assert_allclose(trace[:, 4], formula(t), atol=1e-14)  # wc [m/s] = d_z's shape
    np.testing.assert_array_equal(trace[:, 2], trace[:, 0])
    np.testing.assert_array_equal(trace[:, 4], trace[:, 1])
    if profile == "fast2":  # from -3 to 7 m/s: faster than the vehicle (1.83 m/s), as the docstring warns
        assert trace[:, 2].max() > 6.9 and trace[:, 2].min() < -2.9


def test_gauss_markov_speed_and_direction_are_seeded_and_bounded(fmu_dir):
    parameters = dict(Vc_profile="gauss_markov", beta_c_profile="gauss_markov", wc_profile="gauss_markov",
                      Vc_time_constant=5.0, beta_c_time_constant=5.0, wc_time_constant=5.0, seed=7)
    first, again = run(fmu_dir, 600, **parameters), run(fmu_dir, 600, **parameters)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, run(fmu_dir, 600, **{**parameters, "seed": 8}))
    # each channel is GaussMarkov(mean, std, time constant, limit, sample time) with seed + 2, + 3, + 4
    defaults = {**FMU.defaults(), **parameters}
    t = times(600)
    for column, name in enumerate(WATER, start=2):
        process = GaussMarkov(defaults[f"{name}_mean"], defaults[f"{name}_std"], 5.0, defaults[f"{name}_limit"],
                              defaults["gm_sample_time"], 7 + column)
        np.testing.assert_array_equal(first[:, column], [process.value(time) for time in t])
        mean, limit = defaults[f"{name}_mean"], defaults[f"{name}_limit"]
        assert np.all(np.abs(first[:, column] - mean) <= limit + 1e-15)
        assert len(np.unique(first[:, column])) > 500  # a random process, not a constant
    assert np.all(first[:, 2] >= 0.1 - 1e-15) and np.all(first[:, 2] <= 0.9 + 1e-15)  # 0.5 +- 0.4 m/s


def test_gauss_markov_speed_has_the_stated_statistics():
    """Stationary std and correlation time of the speed process, against the first-order Gauss-Markov
    closed forms: variance std^2, autocorrelation exp(-lag / time constant)."""
    process = water_profile("gauss_markov", mean=0.5, std=0.1, time_constant=1.0, limit=1.0, sample_time=0.1,
                            seed=3)
    samples = np.array([process.value(0.1 * n) for n in range(200_000)]) - 0.5
    assert samples.std() == pytest.approx(0.1, rel=0.05)
    lag = 10  # 1 s = one time constant
    correlation = np.corrcoef(samples[:-lag], samples[lag:])[0, 1]
    assert correlation == pytest.approx(math.exp(-1.0), abs=0.03)


def test_bad_water_profile_is_named():
    with pytest.raises(ValueError, match="profile 'tide' is not one of benchmark_fast, constant, fast1, fast2, "
                                         "gauss_markov, none, sine, slow"):
        water_profile("tide")
    with pytest.raises(Exception, match="beta_c_profile = 'storm' is not one of"):
        FMU.build({"beta_c_profile": "storm"})
    with pytest.raises(Exception, match=r"Vc_time_constant = 0.0 must be positive and finite \(0 < Vc_time_constant "
                                        r"< inf\) \[s\]"):
        FMU.build({"Vc_time_constant": 0.0})
