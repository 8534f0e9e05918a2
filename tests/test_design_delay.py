"""The design tool's phase margin with a sampled controller and a sensor latency (issue 22): the loop takes in
the pure delay T = Ts / 2 + L, which lags its phase by w T rad at the crossover (auv_cosim.design.loops)."""
import math

import numpy as np
import pytest

from auv_cosim.cli import main
from auv_cosim.design.loops import LinearLaw, margin
from auv_cosim.design.rule import plane_design, specify


@pytest.mark.parametrize("delay", [0.0, 0.01, 0.3, 1.0])
def test_an_integrator_loop_loses_omega_t_of_its_90_degrees(delay):
    """L(s) = k e^{-s T} / s: |L| = 1 at w = k whatever T, arg L = -90 deg - k T rad, so the phase margin is
    90 deg - k T in deg (closed form; a delay margin of pi / (2 k))."""
    k = 2.0  # rad/s
    m = margin(np.zeros((1, 1)), np.ones(1), LinearLaw.static([k]), 0.0, delay)
    assert m.crossover == pytest.approx(k, rel=1e-6)
    assert m.phase_margin == pytest.approx(90.0 - math.degrees(k * delay), abs=1e-6)


def test_past_its_delay_margin_the_integrator_loop_has_no_margin_left():
    k = 2.0
    law = LinearLaw.static([k])
    assert margin(np.zeros((1, 1)), np.ones(1), law, 0.0, 0.99 * math.pi / (2 * k)).phase_margin > 0.0
    assert margin(np.zeros((1, 1)), np.ones(1), law, 0.0, 1.01 * math.pi / (2 * k)).phase_margin < 0.0


def test_a_sampled_design_is_slower_and_keeps_the_margin_with_the_hold_and_the_latency():
    """Ts = 0.05 s and L = 0.02 s: T = 0.045 s. Each loop's margin measured without the delay, minus w_c T at
    its crossover (the closed form), still keeps the rule's 55 deg, and the sliding bandwidth is lower."""
    free = plane_design(**{"plane": "diving", "current": "none"})
    sampled = plane_design(**{"plane": "diving", "current": "none", "sample_period": 0.05, "latency": 0.02})
    assert sampled.spec.delay == pytest.approx(0.045)
    assert sampled.smc.bandwidth < free.smc.bandwidth
    spec = sampled.spec
    for name, law in {"LQI": LinearLaw.integral(np.eye(3)[-1], sampled.lqi.ki, sampled.lqi.kx)}.items():
        undelayed = margin(spec.a, spec.b, law, spec.fin_lag)
        assert undelayed.phase_margin - math.degrees(undelayed.crossover * 0.045) >= 55.0 - 1e-6, name


def test_the_command_line_takes_the_sample_period_and_refuses_a_negative_latency(capsys):
    assert main(["design", "--plane", "diving", "--current", "none", "--sample-period", "0.05"]) in (0, None)
    assert "a delay of 0.025 s in the phase margin" in capsys.readouterr().out
    assert main(["design", "--plane", "diving", "--latency", "-0.1"]) == 2
    assert capsys.readouterr().err.strip().endswith("--latency = -0.1 must be in [0, 10] s")
