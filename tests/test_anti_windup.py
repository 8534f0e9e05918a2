"""Conditional integration of the observers' integrators behind the output limit (controller_fmu/common/sliding_mode.py, anti_windup):
it freezes exactly in the two windup cases, and on a fin-limited depth step it prevents the windup that
otherwise makes the UDE overshoot without end and the STA overshoot and recover late."""
import math

import pytest

from auv_cosim.controller_fmu.common.sliding_mode import SlidingModeController
from auv_cosim.controller_fmu.sta_smc.model import Sta
from auv_cosim.controller_fmu.ude_smc.model import Ude
from auv_cosim.controller_fmu.ude_smc.fmu import FMU as UDE_FMU
from auv_cosim.vehicle.planes import diving_matrices
from auv_cosim.plant_fmu.common.linear3 import LinearPlant3
from tests.fmu_runner import FmuInstance

LIMIT = 0.349  # rad, the NPS AUV II fin limit
TAU, K2, K3, K4 = 0.1, 5.0, 0.2, 5.0
H = 0.01


OBSERVERS = {"ude": lambda sb: Ude(TAU, K2, sb), "sta": lambda sb: Sta(K3, K4, "sigma", sb),
             "sta-implicit": lambda sb: Sta(K3, K4, "sigma", sb, "implicit")}


def _integrator(observer):
    return observer.integral if isinstance(observer, Ude) else observer.v


def _demand_change(name, sb, sigma, observer):
    """The change of u_n the integrator increment of one step would cause, from the laws' equations:
    UDE (26) u_n = -(S B tau)^-1 (sigma + K2 int sigma), int += h sigma; STA (31) u_n = w / (S B),
    v -= h K4 g with g = sign(sigma) (explicit) or the implicit step's selection."""
    if name == "ude":
        return -K2 * H * sigma / (sb * TAU)
    selection = observer.selection if name == "sta-implicit" else math.copysign(1.0, sigma)
    return -H * K4 * selection / sb


@pytest.mark.parametrize("name", ["ude", "sta", "sta-implicit"])
@pytest.mark.parametrize("b3", [1.0, -1.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("where, sigma, feedforward", [("above", 0.1, 20.0), ("below", 0.1, -20.0),
                                                       ("inside", 1e-3, 0.0)])
def test_freezes_exactly_in_the_two_windup_cases(name, b3, sign, where, sigma, feedforward):
    """Integration is skipped iff the raw demand is above +limit and the increment raises it, or below
    -limit and the increment lowers it. The feedforward S dx_r / (S B) puts the demand above, below or
    inside the limit; the sign of sigma and of S B set the direction of the increment."""
    a, b, s = ((0, 1, 0), (0, 0, 1), (0, 0, 0)), (0, 0, b3), (1.0, 0.96, 0.2)
    sb, sigma = s[2] * b3, sign * sigma
    law = SlidingModeController(a, b, s, 5.0, OBSERVERS[name], 0.5)
    for x1 in (1e-4, -1e-4):  # two steps inside the limit first, so that the implicit law has an h
        law.update(x1, 0, 0, 0, 0, 0, 0, 0, 0)
        law.advance(H)
    law.update(sigma, 0, 0, 0, 0, 0, 0, 0, feedforward * sb / s[2])
    assert {"above": law.demand > 0.5, "below": law.demand < -0.5, "inside": abs(law.demand) <= 0.5}[where]
    before = _integrator(law.observer)
    change = _demand_change(name, sb, sigma, law.observer)
    law.advance(H)
    frozen = _integrator(law.observer) == before
    assert change != 0.0 and frozen == ((where == "above" and change > 0.0) or (where == "below" and change < 0.0))


def test_without_limit_or_with_anti_windup_off_the_integrator_runs_free():
    a, b, s = ((0, 1, 0), (0, 0, 1), (0, 0, 0)), (0, 0, 1.0), (1.0, 0.96, 0.2)
    for limit, anti_windup in ((None, True), (0.5, False)):
        law = SlidingModeController(a, b, s, 5.0, lambda sb: Ude(TAU, K2, sb), limit, anti_windup)
        law.update(-0.1, 0, 0, 0, 0, 0, 0, 0, 10.0)  # demand far above the limit, increment raising it
        law.advance(H)
        assert law.observer.integral == H * -0.1


# -- a fin-limited 10 m depth step on the diving plane ---------------------------------------------------
# Design rule of docs/design/fin-limited-design.md: surface in regular form with S b = 1 and the
# sliding dynamics a double pole at -0.6 rad/s, K = 2 w_s, UDE 1/tau = 4 w_s, STA L = 1.44 |d'|max,
# k1 = 1.5 sqrt(L), k2 = 1.1 L; plant rows 1-2 of A and b scaled by 1.2; the matched current of the
# paper's fast2 shape scaled to a 0.175 rad peak. The unshaped step comes at 20 s, once the observers
# hold the current.
A, B = diving_matrices()
U0, W_S = 1.8288, 0.6
SURFACE = (1.0 / B[0], 2.0 * W_S / B[0], W_S * W_S / (U0 * B[0]))  # z'' + 2 w_s z' + w_s^2 z = 0 on sigma = 0
CURRENT = lambda t: 0.025 * (2.0 + 5.0 * math.sin(1.8 * t - math.pi / 2))  # rad, |d'| <= 0.225 rad/s
L_STA = 1.44 * 0.225
STEP, T_STEP, T_END = 10.0, 20.0, 100.0
DESIGN = {"ude": lambda sb: Ude(1.0 / (4.0 * W_S), 2.0 * W_S, sb),
          "sta": lambda sb: Sta(1.5 * math.sqrt(L_STA), 1.1 * L_STA, "sigma", sb),
          "sta-implicit": lambda sb: Sta(1.5 * math.sqrt(L_STA), 1.1 * L_STA, "sigma", sb, "implicit")}


def _depth_step(name, anti_windup):
    """(time the demand stays beyond the limit after the step, recovery: from then to the last exit from
    the 2 % band, overshoot) of one run."""
    plant = LinearPlant3(tuple(tuple(1.2 * v for v in row) for row in A[:2]) + (A[2],), tuple(1.2 * v for v in B),
                         B, (0.0, 0.0, 0.0))
    law = SlidingModeController(A, B, SURFACE, 2.0 * W_S, DESIGN[name], LIMIT, anti_windup)
    saturated_until = settled_after = T_STEP
    peak = 0.0
    for n in range(round(T_END / H)):
        t = n * H
        z_r = STEP if t >= T_STEP else 0.0
        if n:
            law.advance(H)
        law.update(plant.x1, plant.x2, plant.x3, 0.0, 0.0, z_r, 0.0, 0.0, 0.0)
        if t >= T_STEP:
            if abs(law.demand) > LIMIT:
                saturated_until = t + H
            if abs(plant.x3 - STEP) > 0.02 * STEP:
                settled_after = t + H
            peak = max(peak, plant.x3)
        plant.step(law.u, CURRENT(t), H)
    return saturated_until - T_STEP, settled_after - saturated_until, peak - STEP


@pytest.mark.parametrize("name", ["ude", "sta", "sta-implicit"])
def test_depth_step_recovers_within_5_s_of_leaving_saturation(name):
    saturated, recovery, overshoot = _depth_step(name, anti_windup=True)
    assert saturated > 5.0  # the step really saturates the demand for several seconds
    assert recovery <= 5.0 and overshoot < 0.02 * STEP, (saturated, recovery, overshoot)


def test_without_conditional_integration_the_ude_winds_up_and_never_settles():
    saturated, recovery, overshoot = _depth_step("ude", anti_windup=False)
    assert saturated > 0.95 * (T_END - T_STEP) and overshoot > 0.5 * STEP, (saturated, overshoot)


@pytest.mark.parametrize("name", ["sta", "sta-implicit"])
def test_without_conditional_integration_the_sta_overshoots_and_recovers_late(name):
    saturated, recovery, overshoot = _depth_step(name, anti_windup=False)
    frozen_saturated, _, _ = _depth_step(name, anti_windup=True)
    assert overshoot > 0.05 * STEP and recovery > 5.0 and saturated > frozen_saturated + 2.0, \
        (saturated, recovery, overshoot)


def test_ude_fmu_integrates_conditionally_by_default(fmu_dir):
    bench = {"A11": 0.0, "A12": 1.0, "A13": 0.0, "A21": 0.0, "A22": 0.0, "A23": 1.0, "A31": 0.0, "A32": 0.0,
             "A33": 0.0, "B1": 0.0, "B2": 0.0, "B3": 1.0, "S1": 1.0, "S2": 0.96, "S3": 0.2, "u_saturation": True,
             "u_limit": 0.5}
    inputs = [v.name for v in UDE_FMU.inputs]
    for anti_windup in (True, False):
        parameters = dict(bench, **({} if anti_windup else {"anti_windup": False}))
        model = UDE_FMU.build(parameters)
        controller = FmuInstance(fmu_dir / "UdeSmc.fmu", **parameters).initialize()
        model.start(0.0, (0.0,) * 9)
        assert model.anti_windup is anti_windup
        for n in range(60):
            x = (-0.1 * math.cos(0.1 * n), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0 * math.sin(0.05 * n))
            controller.step(n * H, H, **dict(zip(inputs, x)))
            assert controller.get("u", "u_n") == list(model.step(n * H, H, x)[:3:2])
        controller.close()
