"""The 'steps_limited' reference: within its rate, acceleration and jerk limits, consistent with its own
derivatives, at the commanded level, a trajectory of the nominal planes, and the same through the FMU."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auv_cosim.vehicle.planes import diving_matrices, steering_matrices
from auv_cosim.plant_fmu.reference.model import (LimitedTransition, Signal, SwayDynamics, diving_reference, steering_reference)
from auv_cosim.plant_fmu.reference.fmu import FMU as REFERENCE
from tests.fmu_runner import FmuInstance

NOTE_DEPTH = dict(rate_limit=0.2, acceleration_limit=0.025, jerk_time=1.0)  # the design note's 2 m steps
TRANSITIONS = [  # height, rate, acceleration, jerk: every limit reached; no cruise; neither; a small jerk
    (2.0, 0.2, 0.025, 0.025), (0.1, 0.2, 0.025, 0.025), (0.001, 0.2, 0.025, 0.025), (2.0, 0.2, 0.025, 5e-4),
    (5.0, 0.05, 0.005, 5e-4), (30.0, 1.0, 4.0, 2.0),
]


def _samples(transition, count=20001):
    ages = np.linspace(-0.1 * transition.duration, 1.1 * transition.duration, count)
    return ages, np.array([transition.at(s) for s in ages])


@pytest.mark.parametrize("height, rate, acceleration, jerk", TRANSITIONS)
def test_transition_stays_within_its_limits_and_reaches_the_height(height, rate, acceleration, jerk):
    transition = LimitedTransition(height, rate, acceleration, jerk)
    _, values = _samples(transition)
    for column, limit in ((1, rate), (2, acceleration), (3, jerk)):
        assert np.max(np.abs(values[:, column])) <= limit * (1.0 + 1e-12)
    assert np.all(np.diff(values[:, 0]) >= -1e-15)  # monotone: no overshoot
    assert transition.at(transition.duration) == (height, 0.0, 0.0, 0.0)
    end = transition.at(transition.duration * (1.0 - 1e-12))  # the last cubic arrives at the height at rest
    assert end[0] == pytest.approx(height, rel=1e-9) and abs(end[1]) < 1e-9 * rate and abs(end[2]) < 1e-9 * acceleration


def test_transition_durations_are_the_time_optimal_closed_forms():
    long = LimitedTransition(2.0, 0.2, 0.025, 0.025)  # cruises: T = D/V + V/A + A/J
    assert long.duration == pytest.approx(2.0 / 0.2 + 0.2 / 0.025 + 0.025 / 0.025, rel=1e-12)
    tiny = LimitedTransition(0.001, 0.2, 0.025, 0.025)  # jerk only: D = 2 J T_j^3, T = 4 T_j
    assert tiny.duration == pytest.approx(4.0 * (0.001 / (2.0 * 0.025)) ** (1.0 / 3.0), rel=1e-12)


@pytest.mark.parametrize("height, rate, acceleration, jerk", TRANSITIONS)
def test_transition_derivatives_match_finite_differences_of_its_own_signal(height, rate, acceleration, jerk):
    transition = LimitedTransition(height, rate, acceleration, jerk)
    knots = [k[0] for k in transition.knots] + [transition.duration]
    h = 1e-4 * transition.duration
    for s in np.linspace(0.0, transition.duration, 97)[1:-1]:
        if min(abs(s - k) for k in knots) < 3 * h:
            continue  # the jerk jumps at a knot
        y = [transition.at(s + k * h) for k in (-1, 0, 1)]
        for order in range(3):  # a central difference is exact on a quadratic and off by h^2 J / 6 on a cubic
            difference = (y[2][order] - y[0][order]) / (2 * h)
            truncation = h * h * jerk / 6.0 if order == 0 else 0.0
            assert difference == pytest.approx(y[1][order + 1], abs=1.01 * truncation + 1e-12 * max(height, 1.0) / h)


def test_square_wave_of_limited_steps_alternates_and_settles_on_the_levels():
    depth = Signal("steps_limited", offset=1.0, amplitude=-2.0, start_time=10.0, period=40.0, **NOTE_DEPTH)
    assert depth.transition.duration == pytest.approx(19.0)
    assert depth.derivatives(9.9) == (1.0, 0.0, 0.0, 0.0)
    assert depth.derivatives(10.0 + 19.0) == pytest.approx((-1.0, 0.0, 0.0, 0.0), abs=1e-12)  # down by 2 m
    assert depth.derivatives(50.0 + 19.0) == pytest.approx((1.0, 0.0, 0.0, 0.0), abs=1e-12)  # and back
    assert depth.derivatives(10.0 + 40.0 * 1001 + 19.0)[0] == pytest.approx(1.0, abs=1e-9)  # stays periodic
    assert depth.derivatives(20.0)[1] < 0.0 < depth.derivatives(60.0)[1]  # moving down, then up
    peaks = np.max(np.abs([depth.derivatives(t)[1:] for t in np.linspace(0.0, 200.0, 40001)]), axis=0)
    assert peaks == pytest.approx([0.2, 0.025, 0.025], rel=1e-9)


@pytest.mark.parametrize("signal", [
    Signal("steps_limited", amplitude=0.5, start_time=2.0, period=60.0, rate_limit=0.05,
           acceleration_limit=0.005, jerk_time=10.0),
    Signal("steps_limited", amplitude=-0.3, start_time=0.0, period=0.0, rate_limit=0.1,
           acceleration_limit=0.05, jerk_time=0.5),
])
def test_limited_heading_sway_is_the_ode_solution_and_a_trajectory_of_the_plane(signal):
    a, b = steering_matrices()
    sway = SwayDynamics(a, b)
    rhs = lambda t, v: [sway.p * v[0] + sway.q1 * signal.derivatives(t)[1] + sway.q2 * signal.derivatives(t)[2]]
    solution = solve_ivp(rhs, (0.0, 150.0), [0.0], rtol=1e-11, atol=1e-13, dense_output=True, max_step=0.05)
    for t in np.linspace(0.0, 150.0, 151):
        (v, r, psi), (dv, dr, dpsi) = steering_reference(signal, sway, t)
        assert v == pytest.approx(solution.sol(t)[0], abs=1e-8)
        delta = (dr - a[1][0] * v - a[1][1] * r) / b[1]  # the rudder angle of the r row ...
        assert dv == pytest.approx(a[0][0] * v + a[0][1] * r + b[0] * delta, abs=1e-12)  # ... makes the v row hold


def test_limited_depth_is_a_trajectory_of_the_diving_plane():
    a, b = diving_matrices()
    depth = Signal("steps_limited", amplitude=-2.0, start_time=10.0, period=40.0, **NOTE_DEPTH)
    for t in np.linspace(0.0, 100.0, 501):
        (q, theta, z), (dq, dtheta, dz) = diving_reference(depth, t, 1.8288, 1)
        delta = (dq - a[0][0] * q - a[0][1] * theta) / b[0]
        assert abs(delta) <= 0.2  # within the fins, and:
        assert (dtheta, dz) == pytest.approx((q, 1.8288 * theta), abs=1e-15)


def test_too_short_period_and_bad_limits_are_refused():
    with pytest.raises(ValueError, match=r"depth_period = 10.0 must be 0 \(a single step\) or at least 19 s"):
        Signal("steps_limited", amplitude=2.0, period=10.0, name="depth", **NOTE_DEPTH)
    with pytest.raises(ValueError, match="depth_rate_limit = 0.0 must be positive"):
        Signal("steps_limited", amplitude=2.0, name="depth", **{**NOTE_DEPTH, "rate_limit": 0.0})
    with pytest.raises(ValueError, match="heading_jerk_time = None must be positive"):
        Signal("steps_limited", amplitude=2.0, name="heading", rate_limit=1.0, acceleration_limit=1.0)
    with pytest.raises(ValueError, match="heading_period = 20.0 must be 0 .* or at least 31.7"):  # one transition
        REFERENCE.build({"heading_mode": "steps_limited", "heading_period": 20.0})
    with pytest.raises(ValueError, match="heading_period = 1.0 .* while the sway response settles"):  # 60/|p| = 190 s
        REFERENCE.build({"heading_mode": "steps_limited", "heading_period": 1.0, "heading_amplitude": 0.001,
                         "heading_rate_limit": 1.0, "heading_acceleration_limit": 1.0, "heading_jerk_time": 0.1})


def test_fmu_outputs_the_limited_signals_at_any_step(fmu_dir):
    parameters = {"heading_mode": "steps_limited", "heading_amplitude": 0.4, "heading_start_time": 1.0,
                  "heading_period": 300.0, "depth_mode": "steps_limited", "depth_start_time": 3.0}
    heading = Signal("steps_limited", amplitude=0.4, start_time=1.0, period=300.0, rate_limit=0.05,
                     acceleration_limit=0.005, jerk_time=10.0)
    depth = Signal("steps_limited", amplitude=-2.0, start_time=3.0, period=40.0, **NOTE_DEPTH)
    sway = SwayDynamics(*steering_matrices())
    names = ("v_r", "r_r", "psi_r", "dv_r", "dr_r", "dpsi_r", "q_r", "theta_r", "z_r", "dq_r", "dtheta_r", "dz_r")
    for h in (0.5, 0.125):
        reference = FmuInstance(fmu_dir / "Reference.fmu", **parameters).initialize()
        for n in range(int(round(60.0 / h))):
            reference.step(n * h, h)
            t = (n + 1) * h
            (xy, dxy), (xz, dxz) = steering_reference(heading, sway, t), diving_reference(depth, t, 1.8288, 1)
            assert reference.get(*names) == pytest.approx([*xy, *dxy, *xz, *dxz], abs=1e-12)
        reference.close()
    assert math.isclose(depth.derivatives(3.0 + 19.0)[0], -2.0, abs_tol=1e-12)  # the commanded level
