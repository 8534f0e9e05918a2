"""The integral sliding surface of the three SMCs (controller_fmu/common/sliding_mode.py, issue 22 part 3):
sigma = S (x - x_r) + S_I int (x3 - x_r3) dt, u_eq of eq. (16) with S_I (x3 - x_r3) in its bracket, the
integral frozen on the fin's stop, and auv-cosim design --integral placing one more sliding pole.

Against closed forms (the sums of a constant error, the characteristic polynomial s (s + w)^3) and physics
(on the linear steering plane a constant sway force leaves a heading offset on the plain surface, which the
integral removes)."""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from auv_cosim import registry
from auv_cosim.design.parameter_set import parameter_groups, parameter_set
from auv_cosim.design.rule import plane_design
from auv_cosim.design.surface import augmented_plane
from auv_cosim.plant_fmu.common.fin_actuator import FinActuator
from auv_cosim.ssp.scenarios import fins_specification

SMCS = {"signdo": "SignDoSmc", "ude": "UdeSmc", "sta": "StaSmc"}
H = 0.01  # s


@pytest.fixture(scope="module")
def designs():
    """The fast2 -fins steering design, plain and with --integral (about 3 s each)."""
    spec = fins_specification("fast2", "steering")
    return plane_design(**spec), plane_design(**spec, integral=True)


def _controller(fmu, **parameters):
    return registry.fmu(fmu).build(parameters)


@pytest.mark.parametrize("fmu", SMCS.values())
def test_with_integral_gain_zero_the_law_is_eqs_12_and_16(fmu):
    plain, zero = _controller(fmu), _controller(fmu, integral_gain=0.0)
    s = [plain.s[0], plain.s[1], plain.s[2]]
    inputs = (0.1, -0.2, 0.3, 0.05, -0.1, 0.2, 0.01, 0.02, -0.03)
    out = zero.start(0.0, inputs)
    assert plain.start(0.0, inputs) == out
    sa = plain._sa
    sigma = s[0] * (0.1 - 0.05) + s[1] * (-0.2 + 0.1) + s[2] * (0.3 - 0.2)
    u_eq = -(1.0 / plain.sb) * (sa[0] * 0.1 + sa[1] * -0.2 + sa[2] * 0.3 + plain.k * sigma
                                - (s[0] * 0.01 + s[1] * 0.02 + s[2] * -0.03))
    assert out[3] == sigma and out[1] == u_eq
    for n in range(50):
        assert zero.step(n * H, H, inputs) == plain.step(n * H, H, inputs)
    assert zero.xi == 0.0


@pytest.mark.parametrize("fmu", SMCS.values())
def test_sigma_holds_the_integral_of_a_constant_error_in_closed_form(fmu):
    s_i, error, steps = 0.7, 0.05, 200
    law = _controller(fmu, integral_gain=s_i)
    inputs = (0.0, 0.0, error, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # x = x_r but x3 - x_r3 = error
    law.start(0.0, inputs)
    for n in range(steps):
        law.step(n * H, H, inputs)
    t = steps * H
    s3 = law.s[2]
    assert law.sigma == pytest.approx(s3 * error + s_i * error * t, rel=1e-12)
    # u_eq = -(S B)^-1 [S A x + K sigma + S_I e3] (x_r at rest): the derivative of S_I xi is in the bracket
    assert law.u_eq == pytest.approx(-(law._sa[2] * error + law.k * law.sigma + s_i * error) / law.sb, rel=1e-12)


@pytest.mark.parametrize("fmu", SMCS.values())
@pytest.mark.parametrize("anti_windup", [True, False])
def test_on_the_stop_the_integral_does_not_grow_unless_anti_windup_is_off(fmu, anti_windup):
    """A large error drives the demand beyond u_limit; its integral would push it further out."""
    s_i, error, steps = 0.5, 1.0, 100
    law = _controller(fmu, integral_gain=s_i, u_saturation=True, u_limit=0.1, anti_windup=anti_windup)
    inputs = (0.0, 0.0, error, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    law.start(0.0, inputs)
    assert abs(law.demand) > 0.1 and abs(law.u) == 0.1
    for n in range(steps):
        law.step(n * H, H, inputs)
    assert law.xi == (0.0 if anti_windup else pytest.approx(steps * H * error, rel=1e-12))


def test_beyond_the_limit_the_integral_still_runs_when_it_pulls_the_demand_back():
    law = _controller("UdeSmc", integral_gain=0.5, u_saturation=True, u_limit=0.1)
    outward = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    law.start(0.0, outward)
    push = -law.k * 0.5 * 1.0 / law.sb  # the demand's change per unit xi, through u_eq's K sigma
    # with the demand beyond the other side of the limit, the same increment pulls it back in: it integrates
    law.demand = -math.copysign(1.0, push) * 1.0
    law.step(0.0, H, outward)
    assert law.xi == pytest.approx(H * 1.0, rel=1e-12)


def test_design_integral_places_a_triple_sliding_pole_at_w_s(designs):
    _, integral = designs
    smc = integral.smc
    a_i, b_i = augmented_plane(integral.spec.a, integral.spec.b)
    row = np.append(smc.surface, smc.integral_gain)
    assert row @ b_i == pytest.approx(1.0, rel=1e-12)
    sliding = (np.eye(4) - np.outer(b_i, row)) @ a_i  # the equivalent-control dynamics on sigma = 0
    w = smc.bandwidth
    assert np.poly(sliding) == pytest.approx(np.poly([0.0, -w, -w, -w]), rel=1e-6, abs=1e-9)
    assert smc.integral_gain * smc.surface[2] > 0.0  # S_I has the sign of S3 (Hurwitz)
    assert all(m.phase_margin >= 55.0 - 1e-6 for m in integral.margins.values())


def test_the_parameter_set_holds_integral_gain_only_with_integral(designs):
    plain, integral = designs
    names = lambda d: {p.get("name") for p in parameter_set(d).iter("{*}Parameter")}
    assert not any(name.endswith("integral_gain") for name in names(plain))
    assert {f"{group}.integral_gain" for group in SMCS} <= names(integral)
    assert dict(parameter_groups(integral)["ude"])["integral_gain"] == pytest.approx(integral.smc.integral_gain,
                                                                                      rel=1e-7)


def _sway_force(a, b, delta):
    """The constant sway force f [m/s^2 of v'] held by a fin delta [rad] at r = 0: the rows v', r' of
    A x + b delta + (f, 0, 0) = 0 give v = -b2 delta / a21 and f = -(a11 v + b1 delta)."""
    v = -b[1] * delta / a[1][0]
    return -(a[0][0] * v + b[0] * delta), v


def _steady_heading(design, group, force, stop=100.0):
    """The mean psi [rad] over the last 30 s (signDO's chattering averaged out), psi_r = 0, on the nominal linear steering plane x' = A x + b delta + (f, 0, 0)
    (exact zero-order-hold steps of H) behind the AuvPlant's fin actuator."""
    a, b = np.array(design.spec.a), np.array(design.spec.b)
    m = np.zeros((5, 5))  # (x, delta, f): x' = A x + b delta + e1 f, delta and f held over a step
    m[:3, :3], m[:3, 3], m[0, 4] = a, b, 1.0
    step = expm(m * H)
    fin = FinActuator(design.spec.fin_limit, design.spec.fin_rate, design.spec.fin_lag)
    law = registry.fmu(SMCS[group]).build(dict(parameter_groups(design)[group]))
    rest, x = (0.0,) * 6, np.zeros(3)
    command = law.start(0.0, tuple(x) + rest)[0]
    steps, headings = round(stop / H), []
    for n in range(steps):
        x = step[:3, :3] @ x + step[:3, 3] * fin.step(command, H) + step[:3, 4] * force
        command = law.step(n * H, H, tuple(float(v) for v in x) + rest)[0]
        if n >= steps - round(30.0 / H):
            headings.append(float(x[2]))
    return sum(headings) / len(headings)


@pytest.mark.parametrize("group", SMCS)
def test_a_constant_sway_force_leaves_a_heading_offset_that_the_integral_surface_removes(designs, group):
    """A sway force held by the fin makes a steady sway v at r = 0; on sigma = 0 the plain surface then holds
    psi - psi_r = -S1 v / S3 (the sway/yaw mismatch of issue 22, which no matched observer removes); the
    integral surface's xi' = psi - psi_r = 0 at rest drives it to zero."""
    plain, integral = designs
    force, v = _sway_force(plain.spec.a, plain.spec.b, 0.1)
    s1, _, s3 = plain.smc.surface
    offset = -s1 * v / s3
    assert abs(offset) > math.radians(0.1)  # a case that tells the two apart
    assert _steady_heading(plain, group, force) == pytest.approx(offset, rel=0.05)
    assert abs(_steady_heading(integral, group, force)) < 0.05 * abs(offset)  # signDO: its chattering leaves 3 %
