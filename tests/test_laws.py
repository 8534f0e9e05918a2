"""Control laws against their equations (12), (16), (18), (21), (26), (31)."""
import math

import numpy as np
import pytest

from auv_cosim.controller_fmu.sign_do_smc.model import SignDo
from auv_cosim.controller_fmu.common.sliding_mode import SlidingModeController, domain_factor
from auv_cosim.controller_fmu.sta_smc.model import Sta
from auv_cosim.controller_fmu.ude_smc.model import Ude
from auv_cosim.vehicle import paper_gains as paper
from auv_cosim.vehicle.planes import diving_matrices, steering_matrices

BENCH_A = ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
BENCH_B = (0.0, 0.0, 1.0)
X = (0.3, -1.2, 0.8)
XR = (0.1, 0.4, -0.2)
DXR = (0.05, -0.3, 0.7)


def _numpy_u_eq(a, b, s, k, x, xr, dxr):
    """Eq. (16) written with numpy from the paper."""
    a, b, s, x, xr, dxr = map(np.array, (a, b, s, x, xr, dxr))
    sigma = s @ (x - xr)
    return -(s @ a @ x + k * sigma - s @ dxr) / (s @ b)


def _u_eq(a, b, s):
    """u_eq of the controller alone (an observer whose u_n is 0: signDO with K1 = 0)."""
    law = SlidingModeController(a, b, s, paper.K, lambda sb: SignDo(0.0, "input", sb))
    law.update(*X, *XR, *DXR)
    assert law.u_n == 0.0 and law.u == law.u_eq
    return law


@pytest.mark.parametrize("a, b, s", [(BENCH_A, BENCH_B, paper.SURFACE_BENCHMARK),
                                     (*steering_matrices(), paper.SURFACE_Y),
                                     (*diving_matrices(), paper.SURFACE_Z)])
def test_equivalent_control_is_eq_16(a, b, s):
    law = _u_eq(a, b, s)
    assert law.sigma == pytest.approx(np.dot(s, np.subtract(X, XR)), rel=1e-14)  # eq. (12)
    assert law.u_eq == pytest.approx(_numpy_u_eq(a, b, s, paper.K, X, XR, DXR), rel=1e-12)


@pytest.mark.parametrize("a, b, s", [(BENCH_A, BENCH_B, paper.SURFACE_BENCHMARK),
                                     (*diving_matrices(), paper.SURFACE_Z)])
def test_equivalent_control_gives_sigma_dot_minus_k_sigma(a, b, s):
    """Eq. (18) with e = e_hat = 0: sigma' = S (A x + B u_eq - dx_r) = -K sigma."""
    law = _u_eq(a, b, s)
    x_dot = np.array(a) @ X + np.array(b) * law.u_eq
    sigma_dot = np.dot(s, x_dot - np.array(DXR))
    assert sigma_dot == pytest.approx(-paper.K * np.dot(s, np.subtract(X, XR)), rel=1e-10)


def test_controller_combines_u_eq_and_u_n():
    a, b = diving_matrices()
    law = SlidingModeController(a, b, paper.SURFACE_Z, paper.K, lambda sb: SignDo(1.0, "input", sb))
    law.update(*X, *XR, *DXR)
    assert law.u_eq == pytest.approx(_numpy_u_eq(a, b, paper.SURFACE_Z, paper.K, X, XR, DXR), rel=1e-12)
    assert law.u_n == -np.sign(np.dot(paper.SURFACE_Z, np.subtract(X, XR))) * np.sign(np.dot(paper.SURFACE_Z, b))
    assert law.u == pytest.approx(law.u_eq + law.u_n) and law.e_hat == -law.u_n


def test_singular_s_times_b_is_refused():
    with pytest.raises(ValueError, match="singular"):
        SlidingModeController(BENCH_A, BENCH_B, (1.0, 1.0, 0.0), 5.0, lambda sb: Ude(0.1, 5.0, sb))


def test_output_limit():
    law = SlidingModeController(BENCH_A, BENCH_B, paper.SURFACE_BENCHMARK, 5.0, lambda sb: SignDo(2.0, "input", sb),
                                u_limit=0.5)
    law.update(10.0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert law.u == -0.5 and law.u_eq + law.u_n < -0.5


@pytest.mark.parametrize("sb", [0.2, -0.0033])
def test_sign_do_domains(sb):
    """Eq. (21): w = -K1 sign(sigma); the readings differ in how w reaches S B u_n."""
    sigma, k1 = 0.7, 2.0
    sigma_rate = {d: sb * SignDo(k1, d, sb).u_n(sigma) for d in ("sigma", "input", "printed")}
    assert sigma_rate["sigma"] == pytest.approx(-k1)  # gains act on sigma' directly
    assert sigma_rate["input"] == pytest.approx(-abs(sb) * k1)  # always opposes sigma
    assert sigma_rate["printed"] == pytest.approx(-sb * k1)  # pushes sigma away when S B < 0
    assert SignDo(k1, "input", sb).u_n(0.0) == 0.0


def test_sta_is_eq_31():
    sb, k3, k4, h = -0.0105, 0.2, 5.0, 1e-3
    sta = Sta(k3, k4, "sigma", sb)
    for sigma in (0.5, 0.2, -0.1):
        sta.advance(sigma, h)
    v = -k4 * h * (1 + 1 - 1)  # v' = -K4 sign(sigma), explicit Euler
    assert sta.v == pytest.approx(v)
    sigma = 0.09
    assert sb * sta.u_n(sigma) == pytest.approx(-k3 * math.sqrt(sigma) + v)
    assert Sta(k3, k4, "printed", sb).u_n(sigma) == pytest.approx(-k3 * math.sqrt(sigma))


def test_ude_is_eq_26():
    sb, tau, k2, h = 0.2, 0.1, 5.0, 1e-3
    ude = Ude(tau, k2, sb)
    for sigma in (1.0, 0.5):
        ude.advance(sigma, h)
    integral = h * 1.5
    assert ude.u_n(0.25) == pytest.approx(-(0.25 + k2 * integral) / (sb * tau))


@pytest.mark.parametrize("sb", [0.2, -0.0033])
def test_ude_estimates_a_constant_disturbance(sb):
    """Closed sigma loop of eq. (18), K2 = K: e_hat follows e with the filter of eq. (24)."""
    k, tau, h, e = 5.0, 0.1, 1e-4, 0.8
    ude, sigma = Ude(tau, k, sb), 0.0
    for n in range(int(2.0 / h)):
        u_n = ude.u_n(sigma)
        ude.advance(sigma, h)
        sigma += h * (-k * sigma + sb * (e + u_n))
    assert -ude.u_n(sigma) == pytest.approx(e * (1 - math.exp(-2.0 / tau)), rel=2e-3)


def test_unknown_domain_is_named():
    with pytest.raises(ValueError, match="gain_domain 'weird'"):
        domain_factor("weird", 1.0)


@pytest.mark.parametrize("observer", ["signdo", "ude", "sta"])
def test_nominal_planes_track_their_references(observer):
    """No uncertainty, no current: the references are trajectories of the nominal planes,
    so every controller drives x - x_r to zero on both planes (sigma -> 0 and the
    sliding dynamics are stable), here within 1e-3 after 60 s at h = 1e-3."""
    from auv_cosim.plant_fmu.auv_plant.model import auv_planes
    from auv_cosim.plant_fmu.reference.model import Signal, SwayDynamics, diving_reference, steering_reference

    heading = Signal("sine", amplitude=0.5, omega=0.1)
    depth = Signal("steps", amplitude=-2.0, start_time=10.0, period=40.0, tau=1.5)
    sway = SwayDynamics(*steering_matrices())
    planes = auv_planes()
    laws = []
    for plane, surface in zip(planes, (paper.SURFACE_Y, paper.SURFACE_Z)):
        a, b = plane.nominal
        make = {"signdo": lambda sb: SignDo(paper.K1, "input", sb), "ude": lambda sb: Ude(paper.TAU, paper.K2, sb),
                "sta": lambda sb: Sta(paper.K3, paper.K4, "sigma", sb)}[observer]
        laws.append(SlidingModeController(a, b, surface, paper.K, make))
    h, worst = 1e-3, [0.0, 0.0]
    for n in range(60_000):
        t = n * h
        references = (steering_reference(heading, sway, t), diving_reference(depth, t, 1.8288, 1))
        for i, (plane, law, (x_r, dx_r)) in enumerate(zip(planes, laws, references)):
            p = plane.plant
            if n:
                law.advance(h)
            law.update(p.x1, p.x2, p.x3, *x_r, *dx_r)
            if t > 55.0:
                worst[i] = max(worst[i], abs(p.x3 - x_r[2]))
            plane.step(law.u, 0.0, h)
    assert worst[0] < 1e-3 and worst[1] < 1e-3, worst
