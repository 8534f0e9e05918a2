"""The LQI baseline: the law against closed forms, the design against the Riccati equation, the FMU, a system run."""
import json
import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from scipy.linalg import expm

from auv_cosim.controller_fmu.lqi_controller.model import LqiLaw
from auv_cosim.controller_fmu.lqi_controller.fmu import FMU
from auv_cosim.design.lqi import (INTEGRAL_TIME, acceptable_error, augmented, bryson_weights, lqi_gains,
                                  plane_gains)
from auv_cosim.master import simulate
from auv_cosim.plant_fmu.auv_plant.model import auv_planes
from auv_cosim.vehicle.planes import diving_matrices
from auv_cosim.vehicle.nps_auv2 import DESIGN_SPEED, FIN_LIMIT
from auv_cosim.plant_fmu.reference.model import Signal, SwayDynamics, diving_reference, steering_reference
from auv_cosim.ssp.scenarios import AUV_CURRENTS, AUV_UNCERTAINTY, SYSTEMS, nominal_plane
from auv_cosim.study.monolithic import simulate_monolithic
from tests.fmu_host import FmuHost, run_calls
from tests.fmu_runner import FmuInstance
from tests.test_fmu_robustness import _result, assert_alive, assert_finite, assert_refused

PLANES = ("steering", "diving")
PLANE_STATES = {"steering": ("v", "r", "psi"), "diving": ("q", "theta", "z")}
PLANE_CURRENT = {"steering": "current.d_y", "diving": "current.d_z"}
INPUTS = ("x1", "x2", "x3", "x_r1", "x_r2", "x_r3", "dx_r1", "dx_r2", "dx_r3")

# A plane small enough to compute by hand: b.b = 4, b^T A / (b.b) = (-0.5, 0, 0), b / (b.b) = (0.5, 0, 0).
HAND_A = ((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 2.0, 0.0))
HAND_B = (2.0, 0.0, 0.0)
HAND_KX, HAND_KI = (2.0, 3.0, 4.0), 0.5


# -- the law -------------------------------------------------------------------------------------------
def test_law_sample_by_hand():
    law = LqiLaw(HAND_A, HAND_B, HAND_KX, HAND_KI)
    # x_r = (1, 2, 3), dx_r = (4, 1, 4): dx_r - A x_r = (5, 0, 0), u_ff = b.(5, 0, 0) / 4 = 2.5;
    # x = (1.5, 2, 2): e = (0.5, 0, -1), u_fb = -(2 * 0.5 + 3 * 0 + 4 * -1) - 0.5 * 0 = 3, u = 5.5
    inputs = (1.5, 2.0, 2.0, 1.0, 2.0, 3.0, 4.0, 1.0, 4.0)
    assert law.start(0.0, inputs) == (5.5, 2.5, 3.0, 0.0)
    # one step of h = 0.1: xi = 0.1 * (y - y_r) = 0.1 * -1; u_fb = 3 - 0.5 * -0.1 = 3.05
    assert law.step(0.0, 0.1, inputs) == pytest.approx((5.55, 2.5, 3.05, -0.1), rel=1e-15)
    # x = x_r: no feedback but the integral, u_fb = -0.5 * xi; xi moved by 0.2 * -1 first
    on_reference = (1.0, 2.0, 3.0, 1.0, 2.0, 3.0, 4.0, 1.0, 4.0)
    assert law.step(0.1, 0.2, on_reference) == pytest.approx((2.65, 2.5, 0.15, -0.3), rel=1e-15)
    assert law.step(0.3, 0.2, on_reference)[3] == pytest.approx(-0.3, rel=1e-15)  # y = y_r: xi holds


def _nominal_trajectory_point(a, b, rng):
    """(x_r, dx_r, u*) with dx_r = A x_r + b u*: a point of a trajectory of the nominal plane."""
    x_r, u_star = rng.normal(size=3), rng.normal()
    return x_r, np.asarray(a) @ x_r + np.asarray(b) * u_star, u_star


@pytest.mark.parametrize("plane", PLANES)
def test_feedforward_is_exact_on_a_nominal_trajectory(plane):
    a, b, _ = nominal_plane(plane)
    law = LqiLaw(a, b, *plane_gains(plane, a, b))
    rng = np.random.default_rng(4)
    for _ in range(20):
        x_r, dx_r, u_star = _nominal_trajectory_point(a, b, rng)
        u, u_ff, u_fb, xi = law.sample((*x_r, *x_r, *dx_r))
        assert u_ff == pytest.approx(u_star, rel=1e-12, abs=1e-15)
        assert (u_fb, xi) == (0.0, 0.0) and u == u_ff  # on the reference, no feedback


def test_feedforward_of_the_reference_fmus_trajectories_leaves_no_residual():
    """The Reference model's x_r are nominal trajectories: dx_r - A x_r - b u_ff = 0 on both planes."""
    a_y, b_y, _ = nominal_plane("steering")
    a_z, b_z, _ = nominal_plane("diving")
    heading = Signal("sine", amplitude=0.5, omega=0.1)
    depth = Signal("steps", amplitude=-2.0, start_time=10.0, period=40.0, tau=1.5)
    sway = SwayDynamics(a_y, b_y)
    for a, b, reference in ((a_y, b_y, lambda t: steering_reference(heading, sway, t)),
                            (a_z, b_z, lambda t: diving_reference(depth, t, DESIGN_SPEED, 1))):
        law = LqiLaw(a, b, (0.0, 0.0, 0.0), 0.0)
        for t in np.linspace(0.0, 100.0, 101):
            x_r, dx_r = reference(t)
            u_ff = law.sample((*x_r, *x_r, *dx_r))[1]
            residual = np.asarray(dx_r) - np.asarray(a) @ x_r - np.asarray(b) * u_ff
            assert np.max(np.abs(residual)) <= 1e-12, (t, residual)


def test_integrator_advances_by_h_times_the_output_error_of_the_last_sample():
    law = LqiLaw(HAND_A, HAND_B, HAND_KX, HAND_KI)
    rng = np.random.default_rng(5)
    samples = rng.normal(size=(30, 9))
    steps = rng.uniform(1e-3, 0.5, size=29)
    law.start(0.0, samples[0])
    xi = 0.0
    for previous, sample, h in zip(samples, samples[1:], steps):
        xi += h * (previous[2] - previous[5])  # h (y - y_r) with y = x3 of the previous sample
        assert law.step(0.0, h, sample)[3] == xi


def _windup_law(demand, error, ki, limit=1.0):
    """A law whose last sample left a raw demand and an output error y - y_r, with xi = 0.

    A = 0, b = (1, 0, 0), Kx = 0: u_ff = dx_r1 is the whole demand; y - y_r = x3 - x_r3."""
    law = LqiLaw(((0.0,) * 3,) * 3, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), ki, limit)
    law.sample((0.0, 0.0, error, 0.0, 0.0, 0.0, demand, 0.0, 0.0))
    return law


# demand, y - y_r, Ki, frozen: the increment h (y - y_r) moves the demand by -Ki h (y - y_r)
WINDUP_CASES = [
    (2.0, 1.0, -1.0, True),  # beyond +limit, pushed up: frozen
    (2.0, -1.0, 1.0, True),
    (-2.0, 1.0, 1.0, True),  # beyond -limit, pushed down: frozen
    (-2.0, -1.0, -1.0, True),
    (2.0, 1.0, 1.0, False),  # beyond +limit, pulled back in: integrates
    (2.0, -1.0, -1.0, False),
    (-2.0, 1.0, -1.0, False),  # beyond -limit, pulled back in
    (-2.0, -1.0, 1.0, False),
    (0.5, 1.0, -1.0, False),  # within the limit: integrates, whatever the direction
    (-0.5, 1.0, 1.0, False),
    (1.0, 1.0, -1.0, False),  # at the limit exactly: not beyond it
]


@pytest.mark.parametrize("demand, error, ki, frozen", WINDUP_CASES)
def test_conditional_integration_freezes_exactly_when_winding_up(demand, error, ki, frozen):
    law = _windup_law(demand, error, ki)
    assert law.u == max(-1.0, min(1.0, demand))  # the output is clamped in every case
    law.advance(0.1)
    assert law.xi == (0.0 if frozen else 0.1 * error)


def test_without_a_limit_the_integral_never_freezes():
    law = _windup_law(2.0, 1.0, -1.0, limit=None)
    assert law.u == 2.0
    law.advance(0.1)
    assert law.xi == 0.1


def test_save_and_restore_continue_bit_for_bit():
    def run(law, samples):
        return [law.step(0.0, 0.01, sample) for sample in samples]

    samples = np.random.default_rng(6).normal(scale=3.0, size=(200, 9)).tolist()
    law = LqiLaw(HAND_A, HAND_B, HAND_KX, HAND_KI, u_limit=2.0)
    law.start(0.0, samples[0])
    before = run(law, samples[1:100])
    state = json.loads(json.dumps(law.save()))  # as an FMU state travels
    expected = run(law, samples[100:])
    assert sum(abs(u) == 2.0 for u, _, _, _ in before + expected) > 10  # the limit (and freezing) took part
    fresh = LqiLaw(HAND_A, HAND_B, HAND_KX, HAND_KI, u_limit=2.0)
    fresh.restore(state)
    assert run(fresh, samples[100:]) == expected
    law.restore(state)
    assert run(law, samples[100:]) == expected


@pytest.mark.parametrize("b, fragment", [((0.0, 0.0, 0.0), "B.B = 0.0"), ((1e-170, 0.0, 0.0), "B.B = 0.0"),
                                         ((1e155, 0.0, 0.0), "B.B = inf")])
def test_an_input_vector_that_cannot_carry_the_feedforward_is_refused(b, fragment):
    with pytest.raises(ValueError, match="must be non-zero with a finite inverse") as error:
        LqiLaw(HAND_A, b, HAND_KX, HAND_KI)
    assert fragment in str(error.value)


# -- the design ----------------------------------------------------------------------------------------
def _riccati_by_hamiltonian(a, b, q, r):
    """P of the continuous ARE from the stable invariant subspace of the Hamiltonian (not scipy's solver)."""
    n = a.shape[0]
    hamiltonian = np.block([[a, -b @ np.linalg.inv(r) @ b.T], [-q, -a.T]])
    values, vectors = np.linalg.eig(hamiltonian)
    stable = vectors[:, values.real < 0.0]
    assert stable.shape[1] == n
    return np.real(stable[n:] @ np.linalg.inv(stable[:n]))


@pytest.mark.parametrize("plane", PLANES)
def test_design_gain_solves_the_riccati_equation_and_stabilises(plane):
    a, b, _ = nominal_plane(plane)
    q_y, q_i, r = bryson_weights(acceptable_error(plane), INTEGRAL_TIME, FIN_LIMIT)
    kx, ki = lqi_gains(a, b, q_y, q_i, r)
    a_aug = np.block([[np.asarray(a), np.zeros((3, 1))], [np.array([[0.0, 0.0, 1.0, 0.0]])]])
    b_aug = np.append(np.asarray(b), 0.0)[:, None]
    q, rr = np.diag([0.0, 0.0, q_y, q_i]), np.array([[r]])
    p = _riccati_by_hamiltonian(a_aug, b_aug, q, rr)
    residual = a_aug.T @ p + p @ a_aug - p @ b_aug @ np.linalg.inv(rr) @ b_aug.T @ p + q
    assert np.max(np.abs(residual)) <= 1e-9 * np.max(np.abs(q))
    k = (np.linalg.inv(rr) @ b_aug.T @ p)[0]
    assert (*kx, ki) == pytest.approx(tuple(k), rel=1e-9)
    closed = np.linalg.eigvals(a_aug - b_aug @ np.array([[*kx, ki]]))
    assert np.all(closed.real < 0.0), closed
    # the (4, 4) entry of the ARE: A_aug's last column is zero, so q_i = (B^T P)_4^2 / r, |Ki| = sqrt(q_i / r)
    assert abs(ki) == pytest.approx(FIN_LIMIT / (acceptable_error(plane) * INTEGRAL_TIME), rel=1e-12)


def test_bryson_weights_are_inverse_squares_of_the_acceptable_values():
    assert bryson_weights(0.2, 10.0, 0.349) == pytest.approx((25.0, 0.25, 1.0 / 0.349 ** 2), rel=1e-15)
    assert acceptable_error("steering") == pytest.approx(0.05) and acceptable_error("diving") == pytest.approx(0.2)
    with pytest.raises(ValueError, match=r"max_error = 0.0 must be positive and finite \(0 < max_error < inf\)"):
        bryson_weights(0.0, 10.0, 0.349)


def test_the_design_refuses_the_benchmark():
    """On eq. (32) x3 = x1'', so xi - x2 is constant whatever u: the augmented pair is not stabilisable."""
    a, b, _ = nominal_plane("benchmark")
    a_aug, b_aug = augmented(a, b)
    controllability = np.hstack([np.linalg.matrix_power(a_aug, k) @ b_aug for k in range(4)])
    assert np.linalg.matrix_rank(controllability) == 3
    with pytest.raises(ValueError, match="not stabilisable: its mode 0 is not reached by b"):
        lqi_gains(a, b, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="no LQI design for plane 'benchmark'"):
        plane_gains("benchmark", a, b)


@pytest.mark.parametrize("plane", PLANES)
def test_the_design_loop_is_stable_on_the_uncertain_plant(plane):
    """With 20 % on every hydrodynamic coefficient the true closed loop of the table's systems stays stable."""
    matrix = _true_error_dynamics(plane)
    assert np.all(np.linalg.eigvals(matrix).real < 0.0)


def test_fmu_defaults_are_the_diving_design():
    a, b = diving_matrices()
    defaults = FMU.defaults()
    kx, ki = plane_gains("diving", a, b)
    assert tuple(defaults[f"Kx{i}"] for i in (1, 2, 3)) == kx and defaults["Ki"] == ki
    assert tuple(tuple(defaults[f"A{i}{j}"] for j in (1, 2, 3)) for i in (1, 2, 3)) == a
    assert tuple(defaults[f"B{i}"] for i in (1, 2, 3)) == b
    assert (defaults["u_saturation"], defaults["u_limit"]) == (False, FIN_LIMIT)


@pytest.mark.parametrize("current", AUV_CURRENTS)
def test_table_systems_are_the_smc_systems_with_the_lqi_design(current):
    lqi, sta = SYSTEMS[f"auv-{current}-lqi"], SYSTEMS[f"auv-{current}-sta"]
    assert lqi.connections == sta.connections
    assert lqi.components[:3] == sta.components[:3]  # plant, current, reference
    for plane in PLANES:
        component = lqi.component(plane)
        assert (component.fmu, component.controller, component.plane) == ("LqiController", "lqi", plane)
        bound = dict(component.parameters)
        a, b, _ = nominal_plane(plane)
        assert ((bound["Kx1"], bound["Kx2"], bound["Kx3"]), bound["Ki"]) == plane_gains(plane, a, b)
        assert bound["A21"] == a[1][0] and bound["B1"] == b[0]
    assert "LQI (linear baseline)" in lqi.description
    assert not any(name.startswith("benchmark-") and name.endswith("-lqi") for name in SYSTEMS)


# -- the FMU -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def host():
    worker = FmuHost()
    yield worker
    worker.close()


def test_fmu_is_valid(fmu_dir):
    assert validate_fmu(str(fmu_dir / "LqiController.fmu")) == []


def test_fmu_follows_the_law_with_its_limit(fmu_dir):
    a, b, _ = nominal_plane("steering")
    kx, ki = plane_gains("steering", a, b)
    parameters = {f"A{i + 1}{j + 1}": a[i][j] for i in range(3) for j in range(3)}
    parameters.update({f"B{i + 1}": b[i] for i in range(3)}, Kx1=kx[0], Kx2=kx[1], Kx3=kx[2], Ki=ki,
                      u_saturation=True, u_limit=0.3)
    samples = np.random.default_rng(7).normal(scale=0.2, size=(301, 9))
    samples[:, 2] += 0.5  # a persistent heading error: the integral winds toward the limit
    controller = FmuInstance(fmu_dir / "LqiController.fmu", **parameters).initialize(
        **dict(zip(INPUTS, samples[0])))
    law = LqiLaw(a, b, kx, ki, 0.3)
    outputs = ("u", "u_ff", "u_fb", "xi")
    assert controller.get(*outputs) == list(law.start(0.0, samples[0]))
    clamped = 0
    h = 1e-2
    for n, sample in enumerate(samples[1:]):
        controller.step(n * h, h, **dict(zip(INPUTS, sample)))
        expected = law.step(n * h, h, sample)
        assert controller.get(*outputs) == list(expected)
        clamped += abs(expected[0]) == 0.3
    controller.close()
    assert clamped > 10  # the limit and the conditional integration were exercised


@pytest.mark.parametrize("parameters, fragment", [
    ({"u_limit": -1.0}, "u_limit = -1.0 must be positive and finite (0 < u_limit < inf)"),
    ({"Ki": math.inf}, "Ki = inf must be a finite number (-inf < Ki < inf) [1/s]"),
    ({"B1": 0.0}, "B.B = 0.0 (B = (0.0, 0.0, 0.0)) must be non-zero with a finite inverse"),
])
def test_bad_parameter_gives_fmi2_error_naming_it(fmu_dir, host, parameters, fragment):
    calls = run_calls(parameters) + [["step", 0.0, 0.1], ["get_outputs"]]
    results = host.request(fmu_dir / "LqiController.fmu", calls, go_on=True)
    assert_refused(_result(results, "exit"), fragment)
    assert_refused(_result(results, "step"), "fmi2DoStep is not allowed in state error (entered on: instance: initialisation failed: " + fragment)
    assert_finite(_result(results, "get_outputs")["value"])
    assert_alive(host)


# -- a system run --------------------------------------------------------------------------------------
def _true_plant(plane):
    """(A_p, b_p) of the plane in the table's AuvPlant: every hydrodynamic coefficient scaled by 1.2."""
    steering, diving = auv_planes(uncertainty=AUV_UNCERTAINTY)
    plant = {"steering": steering, "diving": diving}[plane].plant
    return np.array(plant.a), np.array(plant.b_u)


def _true_error_dynamics(plane):
    """M of (e, xi)' = M (e, xi) + (w, 0) on the table's plant (20 % uncertainty) under the table's gains.

    The plant is x' = A_p x + b_p u + b d (auv_cosim.plant_fmu.auv_plant.model), the reference x_r' = A x_r + b u_ff;
    with u = u_ff - Kx e - Ki xi:  e' = (A_p - b_p Kx) e - b_p Ki xi + w,  w = (A_p - A) x_r + (b_p - b) u_ff + b d.
    """
    a_p, b_p = _true_plant(plane)
    a, b, _ = nominal_plane(plane)
    kx, ki = plane_gains(plane, a, b)
    matrix = np.zeros((4, 4))
    matrix[:3, :3] = a_p - np.outer(b_p, kx)
    matrix[:3, 3] = -b_p * ki
    matrix[3, 2] = 1.0
    return matrix


def _peak_to_peak_bound(plane, result):
    """A bound on |y - y_r| over the run from linear-systems theory, independent of the law's code.

    The error system of _true_error_dynamics is linear, time-invariant and stable, started at
    e(0) = -x_r(0), xi(0) = 0 and driven by w(t) (computed here from the recorded reference and
    current; u_ff from the nominal model). By superposition and |int g w| <= int |g| sup |w|:
        |e3(t)| <= max_t |C e^(M t) z0| + sum_j ||C e^(M t) G_j||_1 sup |w_j|
    the transient of the initial error plus the peak-to-peak (L1) gain of each channel times the peak
    of its input. The impulse responses are integrated by the trapezoid rule over 40 slowest time constants.
    """
    matrix = _true_error_dynamics(plane)
    a, b, _ = (np.asarray(v) for v in nominal_plane(plane))
    states = PLANE_STATES[plane]
    x_r = np.stack([result[f"reference.{s}_r"] for s in states], axis=1)
    dx_r = np.stack([result[f"reference.d{s}_r"] for s in states], axis=1)
    u_ff = (dx_r - x_r @ a.T) @ b / (b @ b)
    a_p, b_p = _true_plant(plane)
    w = x_r @ (a_p - a).T + np.outer(u_ff, b_p - b) + np.outer(result[PLANE_CURRENT[plane]], b)
    dt = 5e-3
    steps = int(40.0 / -np.max(np.linalg.eigvals(matrix).real) / dt)
    phi = expm(matrix * dt)
    responses = np.vstack([np.eye(3), np.zeros((1, 3))])  # columns: e^(M t) G_j
    transient = np.append(-x_r[0], 0.0)
    impulse, free = np.empty((steps + 1, 3)), np.empty(steps + 1)
    for k in range(steps + 1):
        impulse[k], free[k] = responses[2], transient[2]
        responses, transient = phi @ responses, phi @ transient
    return np.max(np.abs(free)) + np.trapezoid(np.abs(impulse), dx=dt, axis=0) @ np.max(np.abs(w), axis=0)


def test_auv_slow_lqi_errors_stay_within_the_linear_bound_and_match_the_monolithic_reference(fmu_dir, native_fmu_dir):
    """Over the whole 100 s, on the native FMUs (the pythonfmu FMUs' numbers bit for bit,
    tests/test_native_crosscheck.py)."""
    result = simulate("auv-slow-lqi", fmus_dir=native_fmu_dir)
    assert result["time"][-1] == 100.0
    for plane in PLANES:
        state = PLANE_STATES[plane][2]
        error = np.abs(result[f"plant.{state}"] - result[f"reference.{state}_r"])
        bound = _peak_to_peak_bound(plane, result)
        # 2 %: the co-simulation samples the law every 1e-3 s (hold, explicit Euler for xi), the bound is the
        # continuous loop's; the loop's fastest pole is below 2 rad/s, so the sampled loop differs by ~1e-3
        assert np.max(error) <= 1.02 * bound, (plane, np.max(error), bound)
        assert np.all(np.isfinite(result[f"{plane}.xi"]))
    reference = simulate_monolithic("auv-slow-lqi", fmus_dir=fmu_dir)
    assert set(result.dtype.names) == set(reference.dtype.names)
    assert np.array_equal(result["time"], reference["time"])
    assert max(float(np.max(np.abs(result[n] - reference[n]))) for n in result.dtype.names) <= 1e-9
