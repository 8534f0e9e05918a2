"""The design rule's measurement noise (auv_cosim.design.rule, point 8), against a simulation of the held noise
through the fin lag and against the Gaussian's own numbers, never against the rule's printout.

The simulation is independent of the rule: a Gaussian command c_k = D n_k drawn every Ts and held, a first-order
fin lag T integrated exactly over each hold, the fin's rate just after each sample (c_k - delta_k) / T and its
path length over each hold |c_k - delta_k| (1 - exp(-Ts / T)) measured on 100,000 samples (well under 1 s)."""
import math
import numpy as np
import pytest

from auv_cosim.cli import main
from auv_cosim.design.loops import LinearLaw
from auv_cosim.design.rule import (NOISE_SIGMAS, keeps_noise, noise_fin_mean_rate, noise_fin_rate_std,
                                   plane_design, smc_laws, specify)

SAMPLES = 100_000
TS, LAG = 0.05, 0.1  # s: the -sensors systems' 20 Hz, the AuvPlant's fin lag
HEADING_NOISE = math.radians(0.2)  # rad: AuvSensors' default psi_noise_std
FAST2 = {"current": "fast2", "current_scale": 0.025, "uncertainty": 0.2}  # the -fins fast2 specification


def _held_noise_through_the_lag(d, noise, ts, lag, seed=1):
    """(rates just after each sample, fin path length per hold) of c_k = D n_k held ts through the lag."""
    rng = np.random.default_rng(seed)
    command = rng.standard_normal((SAMPLES, len(d))) @ (np.asarray(d) * np.asarray(noise))
    a = math.exp(-ts / lag)
    fin = np.empty(SAMPLES)
    delta = 0.0
    for k, c in enumerate(command):  # delta_k at the sample, then the exact lag over the hold
        fin[k] = delta
        delta = a * delta + (1.0 - a) * c
    gap = (command - fin)[1000:]  # the start-up from rest left out
    return gap / lag, np.abs(gap) * (1.0 - a)


@pytest.mark.parametrize("ts", [TS, 0.01, 0.2])
def test_the_fin_rate_std_and_mean_rate_are_those_of_the_held_noise_through_the_lag(ts):
    d, noise = (0.3, -13.0, -20.0), (0.01, 0.002, HEADING_NOISE)
    spec = specify(plane="steering", sample_period=ts, noise=noise)
    law = LinearLaw.static(d)
    rates, path = _held_noise_through_the_lag(d, noise, ts, LAG)
    assert noise_fin_rate_std(spec, law) == pytest.approx(float(np.std(rates)), rel=0.01)
    assert noise_fin_mean_rate(spec, law) == pytest.approx(float(np.mean(path)) / ts, rel=0.01)


def test_without_a_lag_the_mean_rate_is_the_commands_2_over_sqrt_pi_sigma_over_ts_and_ts_0_its_limit():
    """The held command itself (no lag): E|c_k - c_k-1| / Ts = (2 / sqrt(pi)) sigma_D / Ts, the closed form
    docs/sensors.md checks LQI's command TV with; Ts -> 0 is the limit sqrt(2 / pi) sigma_D / T of the rule."""
    law, noise = LinearLaw.static((0.0, 0.0, -20.0)), (0.0, 0.0, HEADING_NOISE)
    sigma_d = 20.0 * HEADING_NOISE
    tiny = specify(plane="steering", sample_period=1e-9, noise=noise)
    zero = specify(plane="steering", sample_period=0.0, noise=noise)
    assert noise_fin_mean_rate(zero, law) == pytest.approx(math.sqrt(2.0 / math.pi) * sigma_d / LAG, rel=1e-12)
    assert noise_fin_mean_rate(tiny, law) == pytest.approx(noise_fin_mean_rate(zero, law), rel=1e-6)
    slow_lag = specify(plane="steering", sample_period=TS, noise=noise, fin_lag=1e-6)  # a = exp(-5e4) = 0
    assert noise_fin_mean_rate(slow_lag, law) == pytest.approx(2.0 / math.sqrt(math.pi) * sigma_d / TS, rel=1e-12)


@pytest.fixture(scope="module")
def clean():
    """The fast2 steering design at 20 Hz without noise (about 1 s of CPU)."""
    return plane_design(plane="steering", sample_period=TS, **FAST2)


@pytest.fixture(scope="module")
def noisy():
    """The same with the AuvSensors' heading noise."""
    return plane_design(plane="steering", sample_period=TS, noise=(0.0, 0.0, HEADING_NOISE), **FAST2)


def test_a_noisy_design_puts_the_fin_on_its_rate_limit_in_at_most_the_gaussian_share_beyond_2_std(noisy):
    """The fast2 steering design at 20 Hz with the AuvSensors' heading noise: each loop's held noise, simulated
    through the lag, drives the fin beyond its rate limit in at most erfc(2 / sqrt 2) = 4.55 % of the samples, and
    the binding loop (UDE's, as for the margin) in about that share: the rule caps the bandwidth there."""
    design = noisy
    beyond_2_std = math.erfc(NOISE_SIGMAS / math.sqrt(2.0))
    shares = {}
    for name, law in smc_laws(design.spec.a, design.smc).items():
        rates, _ = _held_noise_through_the_lag(law.d, design.spec.noise, TS, design.spec.fin_lag)
        shares[name] = float(np.mean(np.abs(rates) > design.spec.fin_rate))
    assert max(shares.values()) == pytest.approx(beyond_2_std, abs=0.003), shares
    assert all(share <= beyond_2_std + 0.003 for share in shares.values()), shares


def test_noise_slows_the_design_and_noise_that_does_not_bind_leaves_it_as_it_was(clean, noisy):
    assert noisy.smc.bandwidth < 0.9 * clean.smc.bandwidth and noisy.lqi.error_weight > clean.lqi.error_weight
    # 1 mrad of heading noise keeps the fin rate's 2 std within the limit at the noise-free w_s: nothing changes
    quiet = plane_design(plane="steering", sample_period=TS, noise=(0.0, 0.0, 1e-3), **FAST2)
    assert all(keeps_noise(quiet.spec, law) for law in smc_laws(clean.spec.a, clean.smc).values())
    assert quiet.smc == clean.smc and quiet.lqi == clean.lqi


def test_given_poles_that_let_the_noise_drive_the_fin_rate_are_named_in_the_verdict():
    design = plane_design(plane="steering", poles=(-0.5717, -0.5717), sample_period=TS,
                          noise=(0.0, 0.0, HEADING_NOISE), **FAST2)
    assert not all(keeps_noise(design.spec, law) for law in smc_laws(design.spec.a, design.smc).values())
    assert any("the noise drives the u_eq + UDE loop's fin rate" in p for p in design.problems), design.problems


@pytest.mark.parametrize("arguments, message", [
    (["--plane", "steering", "--z-noise-std", "0.02"],
     "--z-noise-std = 0.02: z is not measured on the steering plane (its channels: v, r, psi)"),
    (["--plane", "diving", "--z-noise-std", "-1"], "--z-noise-std = -1.0 must be in [0, 10]"),
    (["--plane", "steering", "--psi-noise-std", "0.01", "--fin-lag", "0", "--poles", "-1", "-1"],
     "--fin-lag = 0: the noise rule (the fin's rate after a noise sample) needs a fin lag"),
])
def test_bad_noise_exits_2_with_one_line_naming_it(arguments, message, capsys):
    assert main(["design", *arguments]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().splitlines() == [f"auv-cosim design: {message}"]
