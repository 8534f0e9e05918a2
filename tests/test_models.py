"""Model code against the design notes' numbers, closed forms and scipy."""
import math

import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm
from scipy import signal

from auv_cosim.vehicle import paper_gains as paper
from auv_cosim.vehicle import nps_auv2
from auv_cosim.plant_fmu.auv_plant.model import auv_planes, uncertainty_factors
from auv_cosim.vehicle.planes import diving_matrices, dimensional, steering_matrices
from auv_cosim.plant_fmu.ocean_current.model import GaussMarkov, current_profile
from auv_cosim.plant_fmu.common.linear3 import LinearPlant3, expm, zoh_discretise
from auv_cosim.plant_fmu.reference.model import Signal, SwayDynamics, diving_reference, steering_reference
from auv_cosim.plant_fmu.third_order_plant.model import third_order_plant

# Design notes, "Linearised planes (eqs. 2-5) at u0 = 1.8288 m/s, rho = 1000", 5 significant digits
A_Y = [[-0.27172, -0.64536, 0], [-0.05489, -0.57255, 0], [0, 1, 0]]
B_Y = [0.12521, -0.15352, 0]
A_Z = [[-0.99855, -0.0663, 0], [1, 0, 0], [0, 1.8288, 0]]
B_Z = [-0.20775, 0, 0]


def test_planes_match_the_design_notes():
    a_y, b_y = steering_matrices()
    a_z, b_z = diving_matrices()
    np.testing.assert_allclose(a_y, A_Y, atol=6e-6)
    np.testing.assert_allclose(b_y, B_Y, atol=6e-6)
    np.testing.assert_allclose(a_z, A_Z, atol=6e-5)
    np.testing.assert_allclose(b_z, B_Z, atol=6e-6)


def test_ned_depth_flips_the_kinematic_row():
    a_z, _ = diving_matrices(depth_sign=-1)
    assert a_z[2][1] == pytest.approx(-1.8288)


def test_dimensional_coefficients_scale_with_speed():
    # Mq has k = 4, j = 1: it must grow linearly with U; Mq_dot (j = 0) must not change
    assert dimensional("Mq", -6.8e-2, 1000, 2.0) == pytest.approx(2 * dimensional("Mq", -6.8e-2, 1000, 1.0))
    assert dimensional("Mq", -6.8e-2, 1000, 1.0) == pytest.approx(-6.8e-2 * 500 * 5.3 ** 4)
    assert dimensional("Mq_dot", -1.7e-2, 1000, 2.0) == dimensional("Mq_dot", -1.7e-2, 1000, 1.0)


def test_s_times_b_is_negative_on_both_planes():
    _, b_y = steering_matrices()
    _, b_z = diving_matrices()
    assert np.dot(paper.SURFACE_Y, b_y) == pytest.approx(-0.0105, abs=5e-5)
    assert np.dot(paper.SURFACE_Z, b_z) == pytest.approx(-0.0033, abs=5e-5)


def _sliding_poles(a, b, s, k=paper.K):
    """Poles of x' = A x + b u_eq (eq. 16, x_r = 0): -K and the sliding dynamics."""
    a, b, s = np.array(a), np.array(b), np.array(s)
    closed = a - np.outer(b, s @ a + k * s) / (s @ b)
    return np.linalg.eigvals(closed)


def test_sliding_surfaces_are_stable_with_z_positive_up():
    for u0 in (1.0, 1.8288, 2.5):
        poles = _sliding_poles(*steering_matrices(u0), paper.SURFACE_Y)
        assert np.all(poles.real < 0), poles
    poles_y = _sliding_poles(*steering_matrices(), paper.SURFACE_Y)
    for expected in (-paper.K, -0.426 - 0.236j, -0.426 + 0.236j):  # design notes
        assert np.min(np.abs(poles_y - expected)) < 2e-3, poles_y
    poles_z = _sliding_poles(*diving_matrices(), paper.SURFACE_Z)
    assert np.all(poles_z.real < 0) and np.any(np.isclose(poles_z, -2.03 + 0.58j, atol=0.01))
    poles_ned = _sliding_poles(*diving_matrices(depth_sign=-1), paper.SURFACE_Z)
    assert np.max(poles_ned.real) == pytest.approx(0.90, abs=0.01)


@pytest.mark.parametrize("scale", [0.01, 1.0, 30.0])
def test_expm_matches_scipy(scale):
    rng = np.random.default_rng(3)
    a = rng.normal(size=(4, 4)) * scale
    np.testing.assert_allclose(expm(tuple(map(tuple, a))), scipy_expm(a), rtol=1e-12, atol=1e-12 * np.abs(scipy_expm(a)).max())


def test_zoh_discretisation_matches_scipy():
    a, b = steering_matrices()
    phi, (gamma,) = zoh_discretise(a, (b,), 0.37)
    ad, bd, *_ = signal.cont2discrete((np.array(a), np.array(b)[:, None], np.eye(3), 0), 0.37, method="zoh")
    np.testing.assert_allclose(phi, ad, atol=1e-14)
    np.testing.assert_allclose(gamma, bd[:, 0], atol=1e-14)


def test_third_order_plant_matches_the_closed_form():
    plant = third_order_plant()
    u, d, t = 0.7, -0.2, 0.0
    for h in (1e-4, 0.03, 0.5, 2.0):  # any step size, exactly
        plant.step(u, d, h)
        t += h
    w = u + d
    assert plant.x1 == pytest.approx(1 + t + t * t / 2 + w * t ** 3 / 6, rel=1e-13)
    assert plant.x2 == pytest.approx(1 + t + w * t * t / 2, rel=1e-13)
    assert plant.x3 == pytest.approx(1 + w * t, rel=1e-13)


def test_linear_plant_matches_an_ode_solution():
    from scipy.integrate import solve_ivp

    a, b = diving_matrices()
    b_d = (0.3, 0.0, 0.1)
    plant = LinearPlant3(a, b, b_d, (0.1, -0.05, 2.0))
    u, d = 0.05, -0.4
    for _ in range(50):
        plant.step(u, d, 0.02)
    rhs = lambda t, x: np.array(a) @ x + np.array(b) * u + np.array(b_d) * d
    ref = solve_ivp(rhs, (0, 1.0), [0.1, -0.05, 2.0], rtol=1e-12, atol=1e-12).y[:, -1]
    np.testing.assert_allclose((plant.x1, plant.x2, plant.x3), ref, atol=1e-9)


def test_uncertainty_scales_the_plant_only():
    factors = uncertainty_factors(0.2)
    assert set(factors) == set(nps_auv2.HYDRODYNAMIC_COEFFICIENTS) and set(factors.values()) == {1.2}
    random_factors = uncertainty_factors(0.2, seed=7)
    assert random_factors == uncertainty_factors(0.2, seed=7)
    assert all(0.8 <= f <= 1.2 for f in random_factors.values()) and len(set(random_factors.values())) > 10
    steering, diving = auv_planes(uncertainty=0.2)
    assert steering.nominal == steering_matrices()
    assert diving.nominal == diving_matrices()
    assert diving.plant.b_u[0] != pytest.approx(diving_matrices()[1][0])


@pytest.mark.parametrize("plane_index", [0, 1])
def test_lumped_uncertainty_is_what_sigma_sees(plane_index):
    """S x'_true = S A x + S b (delta + e): e is the matched lumped term of eq. (11)."""
    planes = auv_planes(uncertainty=0.2, seed=3, x0_y=(0.1, 0.02, 0.3), x0_z=(0.01, 0.05, -1.0))
    plane = planes[plane_index]
    surface = (paper.SURFACE_Y, paper.SURFACE_Z)[plane_index]
    a, b = plane.nominal
    plane.delta, plane.d = 0.13, -0.4
    x = np.array((plane.plant.x1, plane.plant.x2, plane.plant.x3))
    plant = plane.plant
    x_dot_true = np.array(plant.a) @ x + np.array(plant.b_u) * plane.delta + np.array(plant.b_d) * plane.d
    lhs = np.dot(surface, x_dot_true)
    rhs = np.dot(surface, np.array(a) @ x) + np.dot(surface, b) * (plane.delta + plane.e)
    assert lhs == pytest.approx(rhs, rel=1e-12)


def test_fin_saturation_clamps_the_applied_angle():
    steering, _ = auv_planes(fin_limit=0.349)
    steering.step(2.0, 0.0, 0.01)
    assert steering.delta == 0.349
    unlimited, _ = auv_planes()
    unlimited.step(2.0, 0.0, 0.01)
    assert unlimited.delta == 2.0


@pytest.mark.parametrize("kwargs, word", [({"u0": 0.0}, "u0"), ({"rho": math.nan}, "rho"),
                                          ({"depth_sign": 0}, "depth_sign"), ({"uncertainty": 1.5}, "uncertainty"),
                                          ({"fin_limit": -1.0}, "fin_limit"),
                                          ({"surface_y": (0.0, 0.0, 1.0)}, "S*b")])
def test_bad_plant_parameters_are_named(kwargs, word):
    with pytest.raises(ValueError, match=word.replace("*", r"\*")):
        auv_planes(**kwargs)


@pytest.mark.parametrize("name, formula", [
    ("slow", lambda t: math.sin(0.2 * t)),
    ("fast1", lambda t: 2.5 * math.sin(t + math.pi / 2)),
    ("fast2", lambda t: 2 + 5 * math.sin(1.8 * t - math.pi / 2)),
    ("benchmark_fast", lambda t: 5 * math.sin(1.2 * t)),
    ("none", lambda t: 0.0),
])
def test_current_profiles_follow_the_paper(name, formula):
    profile = current_profile(name)
    for t in np.linspace(0, 50, 37):
        assert profile.value(t) == pytest.approx(formula(t), abs=1e-12)


def test_gauss_markov_is_seeded_saturated_and_step_independent():
    make = lambda: current_profile("gauss_markov", gm_mean=0.1, gm_std=0.3, gm_time_constant=5.0,
                                   gm_limit=0.4, gm_sample_time=0.1, seed=11)
    fine, coarse = make(), make()
    times = np.arange(0, 200, 1e-2)
    fine_values = [fine.value(t) for t in times]
    coarse_values = [coarse.value(t) for t in times[::50]]
    np.testing.assert_allclose(fine_values[::50], coarse_values, atol=1e-12)
    values = np.array(fine_values)
    assert values.min() >= 0.1 - 0.4 - 1e-12 and values.max() <= 0.1 + 0.4 + 1e-12
    assert make().value(3.33) == fine.value(3.33)  # going back in time recomputes the same process
    assert current_profile("gauss_markov", seed=12).value(50.0) != current_profile("gauss_markov", seed=11).value(50.0)


def test_gauss_markov_has_the_stated_statistics():
    process = GaussMarkov(mean=0.0, std=0.2, time_constant=2.0, limit=100.0, sample_time=0.1, seed=5)
    samples = np.array([process.value(0.1 * n) for n in range(200_000)])
    assert samples.std() == pytest.approx(0.2, rel=0.05)
    lag = 20  # 2 s = one time constant: correlation e^-1
    corr = np.corrcoef(samples[:-lag], samples[lag:])[0, 1]
    assert corr == pytest.approx(math.exp(-1), abs=0.03)


def test_unknown_profile_is_named():
    with pytest.raises(ValueError, match="storm"):
        current_profile("storm")


def test_smoothed_steps_follow_a_third_order_filter():
    tau, amplitude, start = 1.5, -2.0, 10.0
    steps = Signal("steps", offset=1.0, amplitude=amplitude, start_time=start, period=0.0, tau=tau)
    t = np.linspace(start, 40, 3001)
    _, response = signal.step(signal.lti([tau ** -3], np.poly([-1 / tau] * 3)), T=t - start)
    expected = 1.0 + amplitude * response
    assert steps.derivatives(start - 1.0)[0] == 1.0
    got = np.array([steps.derivatives(ti)[0] for ti in t])
    np.testing.assert_allclose(got, expected, atol=1e-9)


@pytest.mark.parametrize("mode, kwargs", [
    ("steps", {"amplitude": 2.0, "start_time": 5.0, "period": 7.0, "tau": 0.8}),
    ("sine", {"offset": 0.2, "amplitude": 0.5, "omega": 0.3, "phase": 0.4}),
])
def test_signal_derivatives_are_consistent(mode, kwargs):
    sig = Signal(mode, **kwargs)
    eps = 1e-5
    for t in np.linspace(0.3, 60, 97):
        values = sig.derivatives(t)
        ahead, behind = sig.derivatives(t + eps), sig.derivatives(t - eps)
        for order in range(3):
            numeric = (ahead[order] - behind[order]) / (2 * eps)
            assert numeric == pytest.approx(values[order + 1], abs=1e-5 * max(1.0, abs(values[order + 1])))


def test_square_wave_settles_on_alternating_levels():
    sig = Signal("steps", offset=0.0, amplitude=3.0, start_time=1.0, period=100.0, tau=0.5)
    assert sig.derivatives(0.5)[0] == 0.0
    assert sig.derivatives(99.0)[0] == pytest.approx(3.0, abs=1e-12)
    assert sig.derivatives(199.0)[0] == pytest.approx(0.0, abs=1e-12)
    assert sig.derivatives(1e5 + 99.0)[0] == pytest.approx(sig.derivatives(99.0)[0], abs=1e-12)


def test_plane_references_are_kinematically_consistent():
    depth = Signal("steps", amplitude=-2.0, start_time=2.0, period=30.0, tau=1.5)
    heading = Signal("sine", amplitude=0.5, omega=0.1)
    for sign in (1, -1):
        for t in np.linspace(0, 60, 31):
            (q, theta, z), (dq, dtheta, dz) = diving_reference(depth, t, 1.8288, sign)
            assert dz == pytest.approx(sign * 1.8288 * theta)  # z' = depth_sign u0 theta (eq. 4)
            assert dtheta == pytest.approx(q)
    (v, r, psi), (dv, dr, dpsi) = steering_reference(heading, SwayDynamics(*steering_matrices()), 3.0)
    assert dpsi == pytest.approx(r) and psi == pytest.approx(0.5 * math.sin(0.3))


@pytest.mark.parametrize("heading", [
    Signal("sine", amplitude=0.5, omega=0.1, phase=0.3),
    Signal("steps", amplitude=0.5, start_time=2.0, period=30.0, tau=1.5),
    Signal("steps", amplitude=-0.3, start_time=0.0, period=0.0, tau=1 / 0.3164876),  # a + p = 0: series branch
    Signal("constant", offset=0.2),
])
def test_steering_reference_is_a_trajectory_of_the_nominal_plane(heading):
    """Some rudder angle makes x_r' = A_y x_r + b_y delta exactly: solve it from the r row,
    the v row must then hold too, and v_r' must be the time derivative of v_r."""
    a, b = steering_matrices()
    sway = SwayDynamics(a, b)
    eps = 1e-5
    for t in np.linspace(0.0, 95.0, 39):
        (v, r, psi), (dv, dr, dpsi) = steering_reference(heading, sway, t)
        delta = (dr - a[1][0] * v - a[1][1] * r) / b[1]
        assert dv == pytest.approx(a[0][0] * v + a[0][1] * r + b[0] * delta, abs=1e-12)
        numeric = (steering_reference(heading, sway, t + eps)[0][0] - steering_reference(heading, sway, t - eps)[0][0])
        assert numeric / (2 * eps) == pytest.approx(dv, abs=1e-7)
    if heading.mode == "steps":  # the sway starts from rest and settles after the switch
        assert steering_reference(heading, sway, heading.start_time - 0.5)[0][0] == 0.0
        late = heading.start_time + 28.0 * max(heading.tau, 1 / 0.3164876)
        assert abs(steering_reference(heading, sway, late)[0][0]) < 1e-2 * abs(heading.amplitude)


def test_sine_sway_reference_is_the_steady_state_of_an_ode_solution():
    from scipy.integrate import solve_ivp

    a, b = steering_matrices()
    sway, heading = SwayDynamics(a, b), Signal("sine", amplitude=0.5, omega=0.1)
    rhs = lambda t, v: [sway.p * v[0] + sway.q1 * heading.derivatives(t)[1] + sway.q2 * heading.derivatives(t)[2]]
    solution = solve_ivp(rhs, (0.0, 120.0), [0.0], rtol=1e-11, atol=1e-12, dense_output=True)
    for t in (100.0, 110.0, 120.0):  # 120 s = 38 time constants: the initial condition is forgotten
        assert solution.sol(t)[0] == pytest.approx(steering_reference(heading, sway, t)[0][0], abs=1e-9)
