"""The fin actuator (plant_fmu/common/fin_actuator.py) against its closed forms, an ODE solution of the plane with
the servo, and the AuvPlant FMU; with the actuator off, the plant is today's (the command as is)."""
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import quad, solve_ivp

from auv_cosim.vehicle.paper_gains import SURFACE_Y
from auv_cosim.plant_fmu.common.fin_actuator import FinActuator
from auv_cosim.plant_fmu.auv_plant.model import auv_planes
from auv_cosim.plant_fmu.auv_plant.fmu import FMU
from auv_cosim.plant_fmu.common.linear3 import LinearPlant3
from tests.fmu_runner import FmuInstance

L, R, T = 0.349, 0.52, 0.1  # rad, rad/s, s: the AuvPlant defaults


def _steps(actuator, command, times):
    """(angle, mean) after each step of the actuator from times[i] to times[i + 1] under the held command."""
    out = []
    for t0, t1 in zip(times[:-1], times[1:]):
        mean = actuator.step(command, t1 - t0)
        out.append((actuator.angle, mean))
    return out


def _ramp_then_lag(c, t):
    """From rest, |c| > R T: ramp at R for t_r = (|c| - R T) / R, then c - delta = R T e^{-(t - t_r)/T}."""
    t_r = (abs(c) - R * T) / R
    if t <= t_r:
        return math.copysign(R * t, c)
    return c - math.copysign(R * T * math.exp(-(t - t_r) / T), c)


# irregular step sizes: the solution is exact for any h
TIMES = np.cumsum([0.0, 0.013, 0.2, 0.05, 0.31, 0.007, 0.1, 0.4, 0.25, 0.6, 1.0])


@pytest.mark.parametrize("c", [0.3, -0.3, 0.04])
def test_ramp_and_exponential_tail_in_closed_form(c):
    actuator = FinActuator(L, R, T)
    for t, (angle, mean) in zip(TIMES[1:], _steps(actuator, c, TIMES)):
        if abs(c) > R * T:
            expected = _ramp_then_lag(c, t)
        else:  # within the band from the start: the plain lag c (1 - e^{-t/T})
            expected = c * -math.expm1(-t / T)
        assert angle == pytest.approx(expected, rel=1e-13, abs=1e-15)


def test_mean_over_each_step_is_the_integral_of_the_closed_form():
    c = 0.3
    curve = lambda t: _ramp_then_lag(c, t)
    t_r = (c - R * T) / R
    for t0, t1, (_, mean) in zip(TIMES[:-1], TIMES[1:], _steps(FinActuator(L, R, T), c, TIMES)):
        integral, _ = quad(curve, t0, t1, points=[t_r] if t0 < t_r < t1 else None, epsabs=1e-14, epsrel=1e-13)
        assert mean == pytest.approx(integral / (t1 - t0), rel=1e-11)


def test_stop_reached_on_the_ramp():
    """c = 1 rad: the ramp (c - delta > R T until delta = 0.948) reaches the stop at t = L / R and stays."""
    actuator = FinActuator(L, R, T)
    t_hit = L / R
    h = 0.05
    times = np.arange(0.0, 1.5 + h / 2, h)
    for t0, t1 in zip(times[:-1], times[1:]):
        mean = actuator.step(1.0, h)
        angle = actuator.angle
        if t1 <= t_hit:  # on the ramp R t
            expected_mean = R * (t0 + t1) / 2
        elif t0 < t_hit:  # the ramp, then the stop
            expected_mean = (R * (t_hit ** 2 - t0 ** 2) / 2 + L * (t1 - t_hit)) / h
        else:
            expected_mean = L
        assert angle == pytest.approx(min(R * t1, L), rel=1e-13)
        assert mean == pytest.approx(expected_mean, rel=1e-12)
        assert (angle == L) == (t1 >= t_hit)  # on the stop exactly, from the step that reaches it


def test_stop_reached_on_the_exponential_tail():
    """c = 0.38 rad: the ramp ends at delta = c - R T = 0.328 < L, the lag reaches L at
    t = t_r + T ln(R T / (c - L)) and the fin stays there."""
    c = 0.38
    t_hit = (c - R * T) / R + T * math.log(R * T / (c - L))
    actuator = FinActuator(L, R, T)
    actuator.step(c, t_hit * (1 - 1e-9))
    assert actuator.angle == pytest.approx(_ramp_then_lag(c, t_hit * (1 - 1e-9)), rel=1e-12)
    assert actuator.angle < L
    actuator.step(c, 2e-9 * t_hit)
    assert actuator.angle == L
    actuator.step(c, 1.0)
    assert actuator.angle == L
    actuator.step(0.0, 0.01)  # the fin leaves the stop at once when the command comes back
    assert actuator.angle == pytest.approx(L - R * 0.01, rel=1e-13)


def test_no_lag_is_a_pure_rate_limit():
    actuator = FinActuator(L, R, 0.0)
    assert actuator.step(0.2, 0.2) == pytest.approx(R * 0.1)  # the mean of the ramp 0 -> 0.104
    assert actuator.angle == pytest.approx(R * 0.2)
    actuator.step(0.2, 1.0)  # reaches 0.2 at t = 0.2/R = 0.385 s and holds
    assert actuator.angle == 0.2


def test_a_rate_limit_that_never_binds_leaves_the_first_order_lag():
    actuator = FinActuator(L, 1e6, T)
    actuator.step(0.3, 0.25)
    assert actuator.angle == pytest.approx(0.3 * -math.expm1(-0.25 / T), rel=1e-13)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(-10.0, 10.0), st.floats(1e-6, 2.0)), min_size=1, max_size=40),
       st.floats(0.0, 0.5))
def test_the_fin_never_passes_its_stops_nor_its_rate(steps, time_constant):
    actuator = FinActuator(L, R, time_constant)
    for command, h in steps:
        before = actuator.angle
        mean = actuator.step(command, h)
        assert abs(actuator.angle) <= L and abs(mean) <= L
        assert abs(actuator.angle - before) <= R * h * (1 + 1e-12) + 1e-15
        low, high = sorted((before, actuator.angle))
        assert low - 1e-15 <= mean <= high + 1e-15  # a monotone trajectory: its mean lies between its ends


def test_bad_actuator_parameters_are_named():
    with pytest.raises(ValueError, match=r"fin_rate_limit = 0.0 must be positive and finite \(0 < fin_rate_limit"):
        FinActuator(L, 0.0, T)
    with pytest.raises(ValueError, match=r"fin_time_constant = -0.1 must be non-negative"):
        FinActuator(L, R, -0.1)
    with pytest.raises(ValueError, match="fin_dynamics .* needs a fin_limit"):
        auv_planes(fin_dynamics=(R, T))


# -- the plane driven by the servo ---------------------------------------------------------------------
SCHEDULE = (0.5, -0.2, 0.3, -0.6, 0.1, 0.0, 0.25, -0.05, 0.8, -0.3)  # rad, each held 0.4 s (beyond L and within)
SEGMENT = 0.4


def _reference_diving_plane():
    """x' = A_p x + b_p delta, delta' = sat_R((c - delta)/T) stopped at +-L: solve_ivp per command segment."""
    diving = auv_planes(uncertainty=0.2)[1]
    a, b = np.array(diving.plant.a), np.array(diving.plant.b_u)

    def rhs(t, y, c):
        rate = min(R, max(-R, (c - y[3]) / T))
        if abs(y[3]) >= L and rate * y[3] > 0.0:  # on a stop, pushed outwards
            rate = 0.0
        return np.concatenate([a @ y[:3] + b * y[3], [rate]])

    y = np.zeros(4)
    for n, c in enumerate(SCHEDULE):
        y = solve_ivp(rhs, (n * SEGMENT, (n + 1) * SEGMENT), y, args=(c,), rtol=1e-12, atol=1e-13,
                      max_step=1e-3).y[:, -1]
        y[3] = min(L, max(-L, y[3]))
    return y


def _cosim_diving_plane(h):
    diving = auv_planes(uncertainty=0.2, fin_limit=L, fin_dynamics=(R, T))[1]
    per_segment = round(SEGMENT / h)
    for c in SCHEDULE:
        for _ in range(per_segment):
            diving.step(c, 0.0, h)
    p = diving.plant
    return np.array([p.x1, p.x2, p.x3, diving.fin])


def test_plane_with_servo_converges_at_second_order():
    reference = _reference_diving_plane()
    steps = (0.1, 0.05, 0.025, 0.0125)
    errors = []
    for h in steps:
        got = _cosim_diving_plane(h)
        assert got[3] == pytest.approx(reference[3], abs=1e-9)  # the fin angle is exact at every point
        errors.append(np.max(np.abs(got[:3] - reference[:3])))
    orders = [math.log2(coarse / fine) for coarse, fine in zip(errors, errors[1:])]
    assert all(1.8 < order < 2.2 for order in orders), (errors, orders)


# -- the plant model with the actuator on and off ------------------------------------------------------
def _inputs(n):
    return (0.6 * math.sin(0.7 * n), -0.5 * math.cos(0.3 * n), 0.1 * math.sin(n), 0.05)


def test_actuator_off_is_the_command_through_the_plane_map():
    """Off (both switches false), the plant is stepped with the command as is: the same numbers as the
    zero-order-hold map of the perturbed plane driven by the raw command (today's AuvPlant)."""
    model = FMU.build({"uncertainty": 0.2, "uncertainty_seed": 3, "psi_0": 0.1})
    steering, diving = auv_planes(uncertainty=0.2, seed=3, x0_y=(0.0, 0.0, 0.1))
    plants = [LinearPlant3(p.plant.a, p.plant.b_u, p.nominal[1], (p.plant.x1, p.plant.x2, p.plant.x3))
              for p in (steering, diving)]
    h = 0.05
    for n in range(100):
        delta_r, delta_s, d_y, d_z = _inputs(n)
        out = model.step(n * h, h, (delta_r, delta_s, d_y, d_z))
        plants[0].step(delta_r, d_y, h)
        plants[1].step(delta_s, d_z, h)
        states = [plants[0].x1, plants[0].x2, plants[0].x3, plants[1].x1, plants[1].x2, plants[1].x3]
        e = [steering.lumped.value(*states[:3], delta_r, d_y), diving.lumped.value(*states[3:], delta_s, d_z)]
        assert list(out) == states + e + [delta_r, delta_s, 0.0, 0.0]


def test_fin_saturation_alone_clamps_and_flags():
    model = FMU.build({"fin_saturation": True})
    out = model.step(0.0, 0.1, (1.0, -0.2, 0.0, 0.0))
    assert out[8:] == (L, -0.2, 1.0, 0.0)


def test_saturation_flag_says_when_the_deflection_limit_binds():
    """1.0 while the command is at or beyond the limit: the fin is driven into its stop (on its way, resting
    on it, or, under a command exactly at the limit as a clamped controller gives, approaching it)."""
    model = FMU.build({"fin_actuator": True})
    flags = [model.step(n * 0.1, 0.1, (c, 0.0, 0.0, 0.0))[10] for n, c in enumerate((0.2, 1.0, 1.0, L, 0.3, -L))]
    assert flags == [0.0, 1.0, 1.0, 1.0, 0.0, 1.0]


def test_lumped_uncertainty_uses_the_fin_angle_the_plant_has():
    """S x'_true = S A x + S b (fin + e) with the actuator's angle at the end of the step."""
    steering = auv_planes(uncertainty=0.2, seed=3, fin_limit=L, fin_dynamics=(R, T))[0]
    for _ in range(7):
        steering.step(0.3, -0.1, 0.05)
    p, (a, b) = steering.plant, steering.nominal
    x = np.array((p.x1, p.x2, p.x3))
    x_dot = np.array(p.a) @ x + np.array(p.b_u) * steering.fin + np.array(p.b_d) * -0.1
    lhs = np.dot(SURFACE_Y, x_dot)
    rhs = np.dot(SURFACE_Y, np.array(a) @ x) + np.dot(SURFACE_Y, b) * (steering.fin + steering.e)
    assert steering.fin != steering.delta  # the angle now, not the mean over the step
    assert lhs == pytest.approx(rhs, rel=1e-12)


def test_state_save_and_restore_continue_bit_for_bit():
    model = FMU.build({"fin_actuator": True, "uncertainty": 0.1})
    h = 0.02
    for n in range(30):
        model.step(n * h, h, _inputs(n))
    saved = json.loads(json.dumps(model.save()))
    hard_over = lambda n: (1.0 if n < 80 else -1.0, -0.5, 0.1, 0.05)
    first = [model.step(n * h, h, hard_over(n)) for n in range(30, 120)]
    fresh = FMU.build({"fin_actuator": True, "uncertainty": 0.1})
    fresh.restore(saved)
    assert [fresh.step(n * h, h, hard_over(n)) for n in range(30, 120)] == first
    assert any(out[10] == 1.0 for out in first)  # the run reaches a stop, and the flag says so


def test_auv_plant_fmu_with_the_actuator_is_the_model(fmu_dir):
    parameters = {"fin_actuator": True, "fin_rate_limit": 0.3, "fin_time_constant": 0.2, "uncertainty": 0.1}
    model = FMU.build(parameters)
    plant = FmuInstance(fmu_dir / "AuvPlant.fmu", **parameters).initialize()
    names = [v.name for v in FMU.outputs]
    assert plant.get(*names) == list(model.start(0.0, (0.0, 0.0, 0.0, 0.0)))
    h = 0.05
    for n in range(40):
        delta_r, delta_s, d_y, d_z = _inputs(n)
        plant.step(n * h, h, delta_r=delta_r, delta_s=delta_s, d_y=d_y, d_z=d_z)
        assert plant.get(*names) == list(model.step(n * h, h, (delta_r, delta_s, d_y, d_z)))
    saved = plant.slave.getFMUstate()
    first = []
    for n in range(40, 100):
        plant.step(n * h, h, delta_r=1.0, delta_s=-1.0)
        first.append(plant.get(*names))
    plant.slave.setFMUstate(saved)
    for n, expected in zip(range(40, 100), first):
        plant.step(n * h, h, delta_r=1.0, delta_s=-1.0)
        assert plant.get(*names) == expected
    assert first[-1][names.index("delta_r_saturated")] == 1.0 and abs(first[-1][names.index("delta_r_applied")]) == L
    plant.slave.freeFMUstate(saved)
    plant.close()
