"""Implicit super-twisting (laws.implicit_sta_step, Sta(discretisation="implicit")) against hand-computed
steps, its defining generalised equation, and the design note's table B (sta-discretisation.md, section 3);
the explicit STA stays eq. (31) with explicit Euler, bit for bit."""
import json
import math

import pytest

from auv_cosim.controller_fmu.common.sliding_mode import SlidingModeController
from auv_cosim.controller_fmu.sta_smc.model import Sta, implicit_sta_step
from auv_cosim.controller_fmu.sta_smc.fmu import FMU
from tests.fmu_runner import FmuInstance

H, K1, K2 = 0.01, 0.2, 5.0  # the cell |b| <= h^2 k2 is |b| <= 5e-4


@pytest.mark.parametrize("sigma, v, b, r, w", [
    # b = sigma + h v; r = (-h k1 + sqrt((h k1)^2 + 4 (|b| - h^2 k2))) / 2; w = -k1 r s + v - h k2 s
    (0.3, -1.0, 0.29, 0.53705297136992, -1.157410594273984),  # 0.29 - 5e-4 = 0.2895: sqrt(1.158004) = 1.0761059
    (-0.05, 0.5, -0.045, 0.20995260131128984, 0.591990520262258),  # s = -1: w = +k1 r + 0.5 + 0.05
])
def test_step_outside_the_cell(sigma, v, b, r, w):
    got_w, selection = implicit_sta_step(sigma, v, H, K1, K2)
    assert got_w == pytest.approx(w, rel=1e-13) and selection == math.copysign(1.0, b)
    s_tilde = selection * r * r  # the prediction solves s~ + h k1 |s~|^(1/2) sgn s~ + h^2 k2 Sgn s~ = b
    assert s_tilde + H * K1 * math.sqrt(abs(s_tilde)) * selection + H * H * K2 * selection == pytest.approx(b,
                                                                                                           rel=1e-13)
    assert got_w == pytest.approx(-K1 * r * selection + (v - H * K2 * selection), rel=1e-13)  # w = -k1 r s + v_{k+1}


def test_step_inside_the_cell_is_dead_beat():
    """sigma = 2e-4, v = 0.01: b = 3e-4 <= 5e-4, so s~ = 0, Sgn = b/(h^2 k2) = 0.6 and w = v_{k+1} = -sigma/h."""
    w, selection = implicit_sta_step(2e-4, 0.01, H, K1, K2)
    assert w == pytest.approx(-0.02, rel=1e-12)
    assert selection == pytest.approx(0.6, rel=1e-12)
    assert 0.01 - H * K2 * selection == pytest.approx(w, rel=1e-12)  # v_{k+1} = v_k - h k2 g = w


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_step_is_continuous_at_the_cell_edge(side):
    v = 0.3
    edge = side * H * H * K2  # b on the edge: sigma = b - h v
    for epsilon in (1e-6, 1e-9, 1e-12):
        inside = implicit_sta_step(edge * (1 - epsilon) - H * v, v, H, K1, K2)
        outside = implicit_sta_step(edge * (1 + epsilon) - H * v, v, H, K1, K2)
        assert abs(inside[0] - outside[0]) < 10 * epsilon + 1e-12
        assert abs(inside[1] - outside[1]) < 2 * epsilon + 1e-12
    assert implicit_sta_step(edge - H * v, v, H, K1, K2)[0] == pytest.approx(v - H * K2 * side, rel=1e-12)


def test_zero_k2_has_no_cell_but_a_point():
    w, selection = implicit_sta_step(-0.01 * 2.0, 2.0, H, K1, 0.0)  # b = 0
    assert (w, selection) == (2.0, 0.0)


# -- the sigma dynamics of the design note's table B ----------------------------------------------------
SB, K = -0.0105, 5.0  # S b_y of the AUV steering plane, K of eq. (16)


def _sigma_loop(discretisation, h, gamma=1.0, seconds=20.0):
    """sigma' = -K sigma + gamma SB (e + u_n), e = 5 sin(1.2 t), exact ZOH per sample, u_n of the law class;
    (TV(u)/TV(u*), max |u - u*|, max |sigma|) over the second half, u* = -e."""
    sta, sigma = Sta(0.2, 5.0, "sigma", SB, discretisation), 0.0
    phi, gain = math.exp(-K * h), -math.expm1(-K * h) / K * gamma * SB
    steps = round(seconds / h)
    u, ideal, deviation, sigma_max = [], [], 0.0, 0.0
    for k in range(steps):
        e = 5.0 * math.sin(1.2 * k * h)
        u_n = sta.u_n(sigma)
        if k >= steps // 2:
            u.append(u_n)
            ideal.append(-e)
            deviation, sigma_max = max(deviation, abs(u_n + e)), max(sigma_max, abs(sigma))
        sta.advance(sigma, h)
        sigma = phi * sigma + gain * (e + u_n)
    variation = lambda x: sum(abs(b - a) for a, b in zip(x, x[1:]))
    return variation(u) / variation(ideal), deviation, sigma_max


@pytest.mark.parametrize("h, explicit_dev, implicit_dev", [(1e-3, 7.10, 0.025), (1e-2, 33.2, 0.24)])
def test_table_b_implicit_removes_the_numerical_chattering(h, explicit_dev, implicit_dev):
    """Design note table B: TV ratio 123 / 122 explicit against 0.995 / 0.95 implicit; dev 7.1 / 33.2 rad
    against 0.025 / 0.24 rad (the runs here hold e over each sample)."""
    tv_explicit, dev_explicit, _ = _sigma_loop("explicit", h)
    tv_implicit, dev_implicit, sigma_max = _sigma_loop("implicit", h)
    assert 110 < tv_explicit < 135 and dev_explicit == pytest.approx(explicit_dev, rel=0.1)
    assert 0.9 < tv_implicit < 1.05 and dev_implicit == pytest.approx(implicit_dev, rel=0.1)
    assert sigma_max < 1.1 * h * 5.0 * abs(SB)  # O(h) sliding: |sigma| ~ h |SB e|


@pytest.mark.parametrize("gamma, smooth", [(0.5, True), (1.9, True), (2.1, False)])
def test_implicit_cell_needs_input_gain_ratio_below_two(gamma, smooth):
    """In the cell sigma_{k+1} = (1 - gamma) sigma_k + ...: stable for 0 < gamma < 2 (design note 2.3)."""
    tv, _, _ = _sigma_loop("implicit", 1e-3, gamma, seconds=10.0)
    assert (tv < 1.1) == smooth, tv


# -- the law in the controller contract -----------------------------------------------------------------
def test_implicit_step_uses_the_h_of_the_step_just_made():
    """advance(h) then sample: sample k takes the implicit step with h_{k-1}; v advances over the step
    actually made with the selection held; the first sample, before any step, is the explicit one."""
    sta, v = Sta(K1, K2, "sigma", SB, "implicit"), 0.0
    sigmas, steps = (0.02, 1e-4, -0.3, 5e-5, 0.1), (0.01, 0.002, 0.05, 0.01)
    assert sta.u_n(sigmas[0]) == pytest.approx((-K1 * math.sqrt(0.02) + 0.0) / SB, rel=1e-14)
    selection = 1.0
    for sigma_before, sigma, h in zip(sigmas, sigmas[1:], steps):
        sta.advance(sigma_before, h)
        v -= h * K2 * selection
        assert sta.v == pytest.approx(v, rel=1e-14, abs=1e-16)
        w, selection = implicit_sta_step(sigma, v, h, K1, K2)
        assert sta.u_n(sigma) == pytest.approx(w / SB, rel=1e-14)


def test_implicit_state_restores_bit_for_bit():
    a, b, s = ((0, 1, 0), (0, 0, 1), (0, 0, 0)), (0, 0, 1), (1.0, 0.96, 0.2)

    def run(law, first, last):
        out = []
        for n in range(first, last):
            law.advance(0.01)
            law.update(math.sin(0.1 * n), math.cos(0.3 * n), 0.1, 0, 0, 0, 0, 0, 0)
            out.append((law.u, law.sigma))
        return out

    make = lambda: SlidingModeController(a, b, s, 5.0, lambda sb: Sta(0.2, 5.0, "sigma", sb, "implicit"), 0.5)
    law = make()
    law.update(0.3, 0, 0, 0, 0, 0, 0, 0, 0)
    run(law, 0, 30)
    saved = json.loads(json.dumps(law.save()))
    expected = run(law, 30, 80)
    fresh = make()
    fresh.restore(saved)
    assert run(fresh, 30, 80) == expected


def test_explicit_is_eq_31_with_explicit_euler_bit_for_bit():
    """The default: w = -K3 sqrt|sigma| sign(sigma) + v, v -= h K4 sign(sigma), u_n = w / (S B), as before."""
    sb, k3, k4, h = -0.0105, 0.2, 5.0, 1e-3
    sta, v = Sta(k3, k4, "sigma", sb), 0.0
    for n in range(2000):
        sigma = 1e-3 * math.sin(0.37 * n) - 2e-4
        assert sta.u_n(sigma) == (1.0 / sb) * (-k3 * math.sqrt(abs(sigma)) * math.copysign(1.0, sigma) + v)
        sta.advance(sigma, h)
        v -= h * k4 * math.copysign(1.0, sigma)
        assert sta.v == v


def test_implicit_needs_the_sigma_domain():
    with pytest.raises(ValueError, match="discretisation = 'implicit' needs gain_domain = 'sigma', not 'input'"):
        Sta(0.2, 5.0, "input", -0.01, "implicit")
    with pytest.raises(ValueError, match="discretisation 'semi' is not one of explicit, implicit"):
        Sta(0.2, 5.0, "sigma", -0.01, "semi")


BENCH = {"A11": 0.0, "A12": 1.0, "A13": 0.0, "A21": 0.0, "A22": 0.0, "A23": 1.0, "A31": 0.0, "A32": 0.0,
         "A33": 0.0, "B1": 0.0, "B2": 0.0, "B3": 1.0, "S1": 1.0, "S2": 0.96, "S3": 0.2}


def test_sta_fmu_implicit_is_the_law(fmu_dir):
    model = FMU.build({**BENCH, "discretisation": "implicit"})
    controller = FmuInstance(fmu_dir / "StaSmc.fmu", **BENCH, discretisation="implicit").initialize(x1=0.2)
    names = [v.name for v in FMU.outputs]
    inputs = [v.name for v in FMU.inputs]
    assert controller.get(*names) == list(model.start(0.0, (0.2,) + (0.0,) * 8))
    for n, h in enumerate((0.01,) * 50 + (0.002,) * 50):
        x = (0.2 * math.cos(0.05 * n), -0.01 * math.sin(0.05 * n), 0.0) + (0.0,) * 6
        controller.step(n * h if n < 50 else 0.5 + (n - 50) * h, h, **dict(zip(inputs, x)))
        assert controller.get(*names) == list(model.step(0.0, h, x))
    controller.close()
