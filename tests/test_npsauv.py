"""The nonlinear 6-DOF NPS AUV II (plant_fmu/npsauv/model.py, the NpsAuv FMU) against physics and the design note.

Reference numbers are those of docs/design/nonlinear-npsauv.md (measured there from the equations
of MSS npsauv.m, 2019), copied with their section: the mass matrix (2.1), the cross-flow check values (2.4),
the head-current deceleration (2.6), the trim and Jacobian table (3), the open-loop rudder step (5). The
project's own reference is the linear planes of plant_fmu/auv_plant/model.py (eqs. 2-5).
"""
import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from auv_cosim.vehicle import paper_gains as paper
from auv_cosim.importers import drivers as importers
from auv_cosim.master import simulate
from auv_cosim.plant_fmu.npsauv import model as npsauv
from auv_cosim.vehicle.planes import diving_matrices, steering_matrices
from auv_cosim.plant_fmu.npsauv.model import NpsAuvDynamics, NpsAuvModel, current_ned, rk4_step
from auv_cosim.plant_fmu.npsauv.fmu import FMU, PLANE_OUTPUTS
from auv_cosim.ssp.scenarios import Component, System, controller_component
from auv_cosim.ssp.writer import write_archive
from auv_cosim.study.monolithic import simulate_monolithic
from tests.fmu_host import ERROR, FmuHost, run_calls
from tests.fmu_runner import FmuInstance

U0 = npsauv.DESIGN_SPEED
TRIM = [U0] + [0.0] * 11
U, V, W, P, Q, R, X, Y, Z, PHI, THETA, PSI = range(12)
TEN_DEGREES = math.radians(10.0)


def held(delta_r=0.0, delta_s=0.0, n=npsauv.TRIM_SPEED, current=(0.0, 0.0, 0.0)):
    """The held-input tuple of NpsAuvDynamics: fins, n [rad/s], the current in NED [m/s]."""
    return (delta_r, delta_s, 0.0, 0.0, 0.0, n, *current)


def rates(dynamics, state, inputs):
    return np.array(dynamics.derivatives(list(state), inputs, dynamics.fin_terms(*inputs[:5])))


def integrate(dynamics, state, inputs, duration, dt=0.01):
    """RK4 at dt with the inputs held: the states at every step, (steps + 1) x 12."""
    fins, s, trace = dynamics.fin_terms(*inputs[:5]), list(state), [list(state)]
    for _ in range(round(duration / dt)):
        s = rk4_step(dynamics, s, inputs, fins, dt)
        trace.append(s)
    return np.array(trace)


def jacobian(dynamics, step=1e-6):
    """(A, B) at trim by central differences (the note's step 1e-6), B for (delta_r, delta_s)."""
    a, b = np.zeros((12, 12)), np.zeros((12, 2))
    for i in range(12):
        plus, minus = np.array(TRIM), np.array(TRIM)
        plus[i] += step
        minus[i] -= step
        a[:, i] = (rates(dynamics, plus, held()) - rates(dynamics, minus, held())) / (2 * step)
    for j in range(2):
        plus, minus = list(held()), list(held())
        plus[j] += step
        minus[j] -= step
        b[:, j] = (rates(dynamics, TRIM, tuple(plus)) - rates(dynamics, TRIM, tuple(minus))) / (2 * step)
    return a, b


# -- mass matrix, section 2.1 ---------------------------------------------------------------------
NOTE_MASS = {  # the note's table, rounded to 0.1
    (U, U): 6020.3, (U, Q): 332.7, (V, V): 9548.7, (V, P): -380.1, (V, R): -473.4, (W, W): 23319.8,
    (W, Q): 2682.8, (P, P): 4129.0, (P, Q): 13.6, (P, R): 84.7, (Q, Q): 49133.6, (Q, R): 13.6, (R, R): 20696.3,
}


def test_mass_matrix_is_the_notes_and_the_2019_inverse_is_its_rounding():
    mass = np.array(NpsAuvDynamics().mass)
    expected = np.zeros((6, 6))
    for (i, j), value in NOTE_MASS.items():
        expected[i, j] = expected[j, i] = value
    np.testing.assert_allclose(mass, expected, atol=0.051)
    exact = np.linalg.inv(mass)
    np.testing.assert_allclose(np.array(NpsAuvDynamics().inverse_mass), exact, rtol=1e-12, atol=1e-18)
    deviation = np.max(np.abs(exact - np.array(npsauv.MSS2019_INVERSE))) / np.max(np.abs(exact))
    assert 1.0e-4 < deviation < 1.4e-4  # the note: 1.3e-4, four significant digits
    assert NpsAuvDynamics(variant="mss2019").inverse_mass == npsauv.MSS2019_INVERSE


# -- trim, section 3 ------------------------------------------------------------------------------
def test_trim_rpm_and_residual():
    assert npsauv.TRIM_SPEED * 60 / (2 * math.pi) == pytest.approx(1455.31, abs=0.005)
    assert npsauv.TRIM_SPEED == pytest.approx(152.4, abs=1e-12)
    for variant in npsauv.VARIANTS:
        derivative = rates(NpsAuvDynamics(variant=variant), TRIM, held())
        assert derivative[X] == U0
        assert np.max(np.abs(np.delete(derivative, X))) < 1e-9


def test_trim_holds_for_100_s():
    plant = NpsAuvModel(NpsAuvDynamics(), TRIM)
    inputs = (0.0, 0.0, 0.0, 0.0, 0.0, npsauv.TRIM_SPEED, 0.0, 0.0, 0.0)
    plant.start(0.0, inputs)
    for k in range(1000):
        outputs = plant.step(k * 0.1, 0.1, inputs)
    state = np.array(outputs[:12])
    assert state[X] == pytest.approx(100.0 * U0, rel=1e-12)
    assert abs(state[U] - U0) < 1e-9 and np.max(np.abs(np.delete(state, [U, X]))) < 1e-9


# -- linearisation, section 3 ---------------------------------------------------------------------
def reduced_planes():
    """The note's reduced derivation from npsauv's own coefficients and vehicle: steering on the 2x2 (v, r)
    mass block, diving from pitch alone, z in NED (z' = -u0 theta)."""
    c, (r2, r3, r4, r5) = npsauv.COEFFICIENTS, npsauv.prime_scales(npsauv.RHO)
    m, xg, zg, iy, iz = npsauv.MASS, npsauv.CG[0], npsauv.CG[2], npsauv.INERTIA[1], npsauv.INERTIA[2]
    mass = np.array([[m - r3 * c["Yvdot"], m * xg - r4 * c["Yrdot"]], [m * xg - r4 * c["Nvdot"], iz - r5 * c["Nrdot"]]])
    damping = np.array([[r2 * c["Yv"] * U0, (r3 * c["Yr"] - m) * U0], [r3 * c["Nv"] * U0, r4 * c["Nr"] * U0]])
    a_s, b_s = np.linalg.solve(mass, damping), np.linalg.solve(mass, [r2 * c["Ydr"] * U0 ** 2, r3 * c["Ndr"] * U0 ** 2])
    steering = (np.array([[*a_s[0], 0], [*a_s[1], 0], [0, 1, 0]]), np.array([*b_s, 0]))
    inertia = iy - r5 * c["Mqdot"]
    diving = (np.array([[r4 * c["Muq"] * U0 / inertia, -zg * npsauv.WEIGHT / inertia, 0], [1, 0, 0], [0, -U0, 0]]),
              np.array([r3 * c["Mds"] * U0 ** 2 / inertia, 0, 0]))
    return steering, diving


def test_reduced_derivation_reproduces_the_project_planes():
    (a_s, b_s), (a_d, b_d) = reduced_planes()
    a_y, b_y = steering_matrices()
    a_z, b_z = diving_matrices(depth_sign=-1)  # NED depth, as the 6-DOF state
    np.testing.assert_allclose(a_s, np.array(a_y), atol=1e-5)
    np.testing.assert_allclose(b_s, np.array(b_y), atol=1e-5)
    np.testing.assert_allclose(a_d, np.array(a_z), atol=1e-5)
    np.testing.assert_allclose(b_d, np.array(b_z), atol=1e-5)
    assert np.array(NpsAuvDynamics().mass)[Q, Q] == pytest.approx(49133.6, abs=0.05)  # Iy' of the reduction


# The note's Jacobian table at trim: (row, column or "b", full 6-DOF, full with the 2019 M^-1); b is the
# column of the plane's fin (delta_r for v and r, delta_s for q).
NOTE_JACOBIAN = [
    (V, V, -0.26860, -0.26853), (V, R, -0.64723, -0.64707), (V, "b", 0.12580, 0.12576),
    (R, V, -0.05514, -0.05515), (R, R, -0.57240, -0.57246), (R, "b", -0.15356, -0.15358), (PSI, R, 1, 1),
    (Q, Q, -0.98383, -0.98388), (Q, THETA, -0.06674, -0.06674), (Q, "b", -0.20106, -0.20107),
    (THETA, Q, 1, 1), (Z, THETA, -1.8288, -1.8288),
]
# The note's recommended 4-state diving model (full M^-1), x = [w q theta z], last column delta_s
NOTE_DIVING_4 = [(W, [-0.36461, -0.27633, 0.00768, 0, -0.12392]), (Q, [0.29709, -0.98383, -0.06674, 0, -0.20106])]


@pytest.mark.parametrize("variant, column", [("corrected", 2), ("mss2019", 3)])
def test_jacobian_at_trim_is_the_notes_table(variant, column):
    a, b = jacobian(NpsAuvDynamics(variant=variant))
    for entry in NOTE_JACOBIAN:
        row, col, expected = entry[0], entry[1], entry[column]
        got = b[row, 0 if row in (V, R) else 1] if col == "b" else a[row, col]
        assert got == pytest.approx(expected, abs=1e-4), (variant, row, col)
    steering, diving = [V, R, PSI], [Q, THETA, Z]
    for plane in (steering, diving):  # every other entry of the two 3x3 blocks is 0
        listed = {(e[0], e[1]) for e in NOTE_JACOBIAN}
        for i in plane:
            for j in plane:
                if (i, j) not in listed:
                    assert abs(a[i, j]) < 1e-9, (variant, i, j)
    assert a[U, U] == pytest.approx(-0.0329, abs=5e-5)  # d(u_dot)/du, section 3


def test_full_model_couplings_and_modes_are_the_notes():
    a, b = jacobian(NpsAuvDynamics())
    for row, expected in NOTE_DIVING_4:
        got = [*a[row, [W, Q, THETA, Z]], b[row, 1]]
        np.testing.assert_allclose(got, expected, atol=1e-4)
    roll = [*a[P, [P, PHI, V, R]], b[P, 0]]  # p' = -1.925 p - 0.792 phi + 0.079 v - 0.047 r + 0.0147 delta_r
    np.testing.assert_allclose(roll, [-1.925, -0.792, 0.079, -0.047, 0.0147], atol=5e-4)
    eigenvalues = np.sort_complex(np.linalg.eigvals(a))
    nonzero = [e for e in eigenvalues if abs(e) > 1e-9]
    expected = np.sort_complex([-1.33, -0.68, -0.649 + 0.146j, -0.649 - 0.146j, -0.574, -0.183, -0.050, -0.033])
    assert len(nonzero) == 8  # four zeros: x, y, z, psi
    np.testing.assert_allclose(nonzero, expected, atol=5e-3)


# -- open-loop rudder step, section 5 ---------------------------------------------------------------
NOTE_RUDDER_STEP = {  # t = 60 s after delta_r = +10 deg from trim: r [rad/s], phi [deg], z [m], u [m/s]
    "corrected": (-0.055, 2.0, 2.5, 1.60),
    "mss2019": (-0.054, 1.94, 2.49, 1.61),
}


@pytest.mark.parametrize("variant", npsauv.VARIANTS)
def test_rudder_step_is_the_notes_manoeuvre(variant):
    plant = NpsAuvModel(NpsAuvDynamics(variant=variant), TRIM)
    inputs = (TEN_DEGREES, 0.0, 0.0, 0.0, 0.0, npsauv.TRIM_SPEED, 0.0, 0.0, 0.0)
    assert plant.start(0.0, inputs)[U] == pytest.approx(1.83, abs=0.005)
    for k in range(600):
        outputs = plant.step(k * 0.1, 0.1, inputs)
    r, phi, z, u = NOTE_RUDDER_STEP[variant]
    assert outputs[R] == pytest.approx(r, rel=0.03)
    assert math.degrees(outputs[PHI]) == pytest.approx(phi, rel=0.03)
    assert outputs[Z] == pytest.approx(z, rel=0.03)
    assert outputs[U] == pytest.approx(u, rel=0.03)
    assert outputs[12] == -outputs[Z]  # z_up


# -- cross-flow drag, section 2.4 and item E -----------------------------------------------------
def test_crossflow_check_values():
    assert NpsAuvDynamics()._crossflow(0.0, 0.5, 0.1, 0.0) == pytest.approx((0.0, -230.35, -196.77, 0.0), abs=0.01)
    y, z, m, n = NpsAuvDynamics(variant="mss2019")._crossflow(0.0, 0.5, 0.1, 0.0)
    assert (y, z, n) == pytest.approx((0.0, 486.4, 0.0), abs=0.05) and abs(m) < 1e-9  # item E2: M_cf = 0


def strip_dissipation(v, w, q, r, dynamics):
    """-(rho/2) sum D U dx over the strips: the power of a drag that opposes the local flow (numpy)."""
    x = np.array(dynamics.stations)
    vl, wl = v + x * r, w - x * q
    return -dynamics.drag_weight * np.sum((dynamics.drag_cy * vl ** 2 + dynamics.drag_cz * wl ** 2)
                                          * np.hypot(vl, wl))


def test_crossflow_drag_never_injects_energy():
    """Power of the corrected drag on (v, w, q, r) = -(rho/2) int D U dx <= 0; the 2019 file's injects."""
    corrected, mss2019 = NpsAuvDynamics(), NpsAuvDynamics(variant="mss2019")
    rng = np.random.default_rng(11)
    injected = 0
    for v, w, q, r in rng.normal(scale=[0.5, 0.5, 0.2, 0.2], size=(2000, 4)):
        y, z, m, n = corrected._crossflow(v, w, q, r)
        power = v * y + w * z + q * m + r * n
        assert power <= 0.0
        assert power == pytest.approx(strip_dissipation(v, w, q, r, corrected), rel=1e-9, abs=1e-12)
        y, z, m, n = mss2019._crossflow(v, w, q, r)
        injected += v * y + w * z + q * m + r * n > 0.0
    assert injected > 100  # item E: the 2019 heave drag pushes along w


def energy(dynamics, s):
    """Kinetic 1/2 nu^T M nu plus the potential zG W (1 - cos phi cos theta) of the righting moment."""
    nu = s[:6]
    kinetic = 0.5 * sum(nu[i] * dynamics.mass[i][j] * nu[j] for i in range(6) for j in range(6))
    return kinetic + npsauv.CG[2] * npsauv.WEIGHT * (1.0 - math.cos(s[PHI]) * math.cos(s[THETA]))


def test_mechanical_energy_falls_with_the_propeller_off():
    """Propeller off, fins 0, random initial velocities: the energy falls at every step.

    The total, not the kinetic energy alone: the righting moment zG W turns roll and pitch into potential
    energy and back. u stays positive: with n = 0 the surge term r2 Cd0 u^2 (|eta| eta - 1) = -r2 Cd0 u^2 of
    npsauv.m opposes forward motion only (a reversing vehicle would be pushed further back).
    """
    dynamics = NpsAuvDynamics()
    inputs = held(n=0.0)
    fins = dynamics.fin_terms(*inputs[:5])
    rng = np.random.default_rng(5)
    for _ in range(6):
        s = [rng.uniform(1.0, 2.0), *rng.normal(scale=[0.3, 0.3, 0.1, 0.1, 0.1]), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        before = start = energy(dynamics, s)
        for _ in range(800):  # 40 s
            s = rk4_step(dynamics, s, inputs, fins, 0.05)
            now = energy(dynamics, s)
            assert now < before and s[U] > 0.0
            before = now
        assert now < 0.5 * start


# -- current, section 2.6 -------------------------------------------------------------------------
def test_head_current_decelerates_as_the_note_says():
    """0.5 m/s flowing south against a vehicle heading north at trim rpm: u' = -0.0187 m/s^2 (more speed
    through the water, more drag; the water-relative speed is 2.3288 m/s)."""
    inputs = (0.0, 0.0, 0.0, 0.0, 0.0, npsauv.TRIM_SPEED, 0.5, math.pi, 0.0)
    plant = NpsAuvModel(NpsAuvDynamics(), TRIM, internal_step=1e-3)
    assert plant.start(0.0, inputs)[13] == pytest.approx(U0 + 0.5, abs=1e-15)  # u_r
    h = 1e-3
    u = plant.step(0.0, h, inputs)[U]
    assert (u - U0) / h == pytest.approx(-0.0187, abs=5e-5)


def test_constant_current_moves_the_vehicle_with_the_water():
    """Galilean invariance: in a current constant in NED, the motion relative to the water is the motion in
    still water, and the ground track is that plus the current: x(t) = x_still(t) + v_c t (to 1e-9)."""
    dynamics = NpsAuvDynamics()
    current = current_ned(0.7, 2.2, 0.05)
    turning = dict(delta_r=0.2, delta_s=-0.1)
    still = integrate(dynamics, TRIM, held(**turning), 30.0)
    initial = list(TRIM)
    initial[U], initial[V], initial[W] = U0 + current[0], current[1], current[2]  # nu = nu_r + R^T v_c, R = I
    moving = integrate(dynamics, initial, held(**turning, current=current), 30.0)
    assert np.max(np.abs(still[-1, [R, Q]])) > 0.05  # it turns and pitches: omega x nu_c matters
    t = 0.01 * np.arange(len(still))
    for k in range(0, len(still), 50):
        relative = np.array(moving[k, :3]) - npsauv.body_current(moving[k], current)
        np.testing.assert_allclose(relative, still[k, :3], atol=1e-9)
        np.testing.assert_allclose(moving[k, 3:6], still[k, 3:6], atol=1e-9)
        np.testing.assert_allclose(moving[k, 9:], still[k, 9:], atol=1e-9)
        np.testing.assert_allclose(moving[k, 6:9], still[k, 6:9] + np.array(current) * t[k], atol=1e-9)


def test_outputs_split_ground_velocity_into_water_relative_and_current():
    dynamics = NpsAuvDynamics()
    plant = NpsAuvModel(dynamics, [1.5, 0.1, -0.05, 0.01, 0.02, -0.03, 0, 0, 0, 0.1, -0.05, 0.4])
    inputs = (0.1, -0.05, 0.0, 0.0, 0.0, 140.0, 0.6, 1.0, 0.02)
    plant.start(0.0, inputs)
    for k in range(20):
        outputs = plant.step(k * 0.05, 0.05, inputs)
    nu_c = npsauv.body_current(outputs[:12], current_ned(0.6, 1.0, 0.02))
    np.testing.assert_allclose(np.array(outputs[13:16]) + nu_c, outputs[:3], atol=1e-15)
    assert np.linalg.norm(nu_c) == pytest.approx(math.hypot(0.6, 0.02), rel=1e-12)  # a rotation keeps the speed


# -- the plant model ---------------------------------------------------------------------------------
def test_substeps_and_their_limit():
    plant = NpsAuvModel(NpsAuvDynamics(), TRIM)  # internal step 0.01 s
    assert [plant.substeps(h) for h in (1e-3, 0.01, 0.03, 0.07, 0.075, 1.0)] == [1, 1, 3, 7, 8, 100]
    with pytest.raises(ValueError, match=r"h = 1000.0 needs 1e\+05 RK4 substeps of internal_step = 0.01 s"):
        plant.substeps(1000.0)
    a = NpsAuvModel(NpsAuvDynamics(), TRIM, internal_step=0.01)
    b = NpsAuvModel(NpsAuvDynamics(), TRIM, internal_step=0.02)
    inputs = (TEN_DEGREES, 0.0, 0.0, 0.0, 0.0, npsauv.TRIM_SPEED, 0.3, 0.5, 0.0)
    for plant in (a, b):
        plant.start(0.0, inputs)
    a_out = [a.step(k * 0.02, 0.02, inputs) for k in range(3)][-1]
    b_out = [b.step(k * 0.02, 0.02, inputs) for k in range(3)][-1]
    assert a_out != b_out  # two substeps of 0.01 s are not one of 0.02 s ...
    assert a_out == pytest.approx(b_out, abs=1e-8)  # ... but RK4 agrees to its order


def test_fins_and_shaft_are_clamped():
    plant = NpsAuvModel(NpsAuvDynamics(), TRIM, fin_limit=npsauv.FIN_LIMIT)
    outputs = plant.start(0.0, (1.0, -0.2, -0.5, 0.3, 0.349, 200.0, 0.0, 0.0, 0.0))
    assert outputs[16:22] == (0.349, -0.2, -0.349, 0.3, 0.349, npsauv.N_MAX)
    assert outputs[22:] == (1.0, 0.0, 1.0, 0.0, 1.0)  # saturated: |command| >= fin_limit
    assert npsauv.N_MAX == 1500 * 2 * math.pi / 60
    free = NpsAuvModel(NpsAuvDynamics(), TRIM).start(0.0, (1.0, -0.2, -0.5, 0.3, 0.36, -170.0, 0.0, 0.0, 0.0))
    assert free[16:22] == (1.0, -0.2, -0.5, 0.3, 0.36, -npsauv.N_MAX) and free[22:] == (0.0,) * 5


def test_fin_actuator_ramps_the_fins():
    """A 10 deg rudder step through the actuator (0.52 rad/s, T = 0.1 s): the rate limit binds while the gap
    exceeds R T = 0.052 rad, so over the first 0.1 s the fin ramps from 0 to 0.052 rad, mean 0.026 rad; the
    yaw rate lags the unfiltered step early and reaches the same turn (the fin is at 10 deg after 1 s)."""
    inputs = (TEN_DEGREES, 0.0, 0.0, 0.0, 0.0, npsauv.TRIM_SPEED, 0.0, 0.0, 0.0)
    servo = NpsAuvModel(NpsAuvDynamics(), TRIM, fin_limit=npsauv.FIN_LIMIT, fin_dynamics=(0.52, 0.1))
    direct = NpsAuvModel(NpsAuvDynamics(), TRIM)
    assert servo.start(0.0, inputs)[16] == 0.0  # the fins start centred
    direct.start(0.0, inputs)
    first = servo.step(0.0, 0.1, inputs)
    assert first[16] == pytest.approx(0.5 * 0.52 * 0.1, abs=1e-15) and first[22] == 0.0
    direct.step(0.0, 0.1, inputs)
    for k in range(1, 600):
        slow, fast = servo.step(k * 0.1, 0.1, inputs), direct.step(k * 0.1, 0.1, inputs)
        if k == 5:
            assert abs(slow[R]) < 0.8 * abs(fast[R])
    assert slow[16] == pytest.approx(TEN_DEGREES, abs=1e-12)
    assert slow[R] == pytest.approx(fast[R], rel=1e-3)


def test_a_fast_actuator_is_the_clamp():
    inputs = (0.5, -0.1, 0.0, 0.0, 0.0, npsauv.TRIM_SPEED, 0.2, 1.0, 0.0)
    servo = NpsAuvModel(NpsAuvDynamics(), TRIM, fin_limit=npsauv.FIN_LIMIT, fin_dynamics=(1e6, 0.0))
    clamp = NpsAuvModel(NpsAuvDynamics(), TRIM, fin_limit=npsauv.FIN_LIMIT)
    for plant in (servo, clamp):
        plant.start(0.0, inputs)
    for k in range(100):
        a, b = servo.step(k * 0.1, 0.1, inputs), clamp.step(k * 0.1, 0.1, inputs)
    np.testing.assert_allclose(a[:22], b[:22], rtol=1e-6, atol=1e-8)
    assert a[22:] == b[22:] == (1.0, 0.0, 0.0, 0.0, 0.0)


def test_uncertainty_scales_the_derivatives():
    uniform = npsauv.uncertainty_factors(0.2)
    assert set(uniform.values()) == {1.2} and set(uniform) == set(npsauv.COEFFICIENTS)
    seeded = npsauv.uncertainty_factors(0.2, seed=3)
    assert all(0.8 <= f <= 1.2 for f in seeded.values()) and len(set(seeded.values())) == len(seeded)
    assert seeded == npsauv.uncertainty_factors(0.2, seed=3) != npsauv.uncertainty_factors(0.2, seed=4)
    scaled = {name: value * uniform[name] for name, value in npsauv.COEFFICIENTS.items()}
    # scaling every derivative by 1.2 scales the hydrodynamic damping of the sway equation: A[v, v] changes
    a_nominal, _ = jacobian(NpsAuvDynamics())
    a_scaled, _ = jacobian(NpsAuvDynamics(scaled))
    assert a_scaled[V, V] < a_nominal[V, V] < 0


def test_mss2019_refuses_a_mass_matrix_its_inverse_does_not_belong_to():
    coefficients = dict(npsauv.COEFFICIENTS, Zwdot=-0.3)
    with pytest.raises(ValueError, match=r"variant = 'mss2019' .* M\[Z\]\[w\] = 27786.1 instead of 23319.8"):
        NpsAuvDynamics(coefficients, variant="mss2019")
    with pytest.raises(ValueError, match="rho"):
        NpsAuvDynamics(rho=1025.0, variant="mss2019")
    NpsAuvDynamics(dict(npsauv.COEFFICIENTS, Yv=-0.2), variant="mss2019")  # not in M: allowed
    with pytest.raises(ValueError, match="not positive definite"):
        NpsAuvDynamics(dict(npsauv.COEFFICIENTS, Xudot=1.0))


# -- the FMU ---------------------------------------------------------------------------------------
def test_fmu_is_valid_and_every_real_has_a_unit(fmu_dir):
    assert validate_fmu(str(fmu_dir / "NpsAuv.fmu")) == []
    assert all(v.unit for v in FMU.variables if v.type == "Real")
    assert {"v", "r", "psi", "q", "theta", "z_up"} <= {v.name for v in FMU.outputs}
    assert tuple(v.name for v in FMU.inputs) == npsauv.INPUTS  # the model's input order


def test_fmu_runs_the_model_bit_for_bit(fmu_dir):
    parameters = {"uncertainty": 0.1, "uncertainty_seed": 2, "psi_0": 0.3, "internal_step": 0.02}
    fmu = FmuInstance(fmu_dir / "NpsAuv.fmu", **parameters).initialize()
    plant = FMU.build(parameters)
    names = [v.name for v in FMU.inputs]
    outputs = [v.name for v in FMU.outputs]
    rng = np.random.default_rng(4)
    plant.start(0.0, [v.start for v in FMU.inputs])
    for k in range(30):
        inputs = dict(zip(names, [*rng.normal(scale=0.1, size=5), 150.0, 0.4, 1.0, 0.0]))
        fmu.step(k * 0.05, 0.05, **inputs)
        expected = plant.step(k * 0.05, 0.05, list(inputs.values()))
        assert fmu.get(*outputs) == list(expected)
    fmu.close()


def test_fmu_state_restores_bit_for_bit(fmu_dir):
    fmu = FmuInstance(fmu_dir / "NpsAuv.fmu", variant="mss2019", fin_actuator=True).initialize()
    outputs = [v.name for v in FMU.outputs]

    def run(first, last):
        trace = []
        for k in range(first, last):
            fmu.step(k * 0.1, 0.1, delta_r=0.5 * math.cos(k), delta_s=0.1 * math.sin(k), Vc=0.3 + 0.1 * math.cos(k),
                     beta_c=0.2 * k, wc=0.01)
            trace.append(fmu.get(*outputs))
        return trace

    run(0, 10)
    saved = fmu.slave.getFMUstate()
    serialized = fmu.slave.serializeFMUstate(saved)
    first = run(10, 30)
    fmu.slave.setFMUstate(saved)
    assert run(10, 30) == first
    fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(serialized))
    assert run(10, 30) == first
    fmu.slave.freeFMUstate(saved)
    fmu.close()


BAD = [  # parameters or inputs, fragments of the fmi2Error message
    ({"variant": "mss2020"}, ["variant = 'mss2020' is not one of corrected, mss2019"]),
    ({"internal_step": 0.0}, ["internal_step = 0.0 must be positive and finite (0 < internal_step < inf) [s]"]),
    ({"rho": -1.0}, ["rho = -1.0 must be positive and finite (0 < rho < inf) [kg/m3]"]),
    ({"n_max": math.inf}, ["n_max = inf must be positive and finite (0 < n_max < inf) [rad/s]"]),
    ({"Zwdot": math.nan}, ["Zwdot = nan must be a finite number (-inf < Zwdot < inf)"]),
    ({"Cdz": -0.6}, ["Cdz = -0.6 must be non-negative and finite (0 <= Cdz < inf)"]),
    ({"uncertainty": 1.0}, ["uncertainty = 1.0 must be in (-1, 1) (-1 < uncertainty < 1)"]),
    ({"variant": "mss2019", "uncertainty": 0.1}, ["variant = 'mss2019' multiplies by the 2019 file's rounded M^-1",
                                                  "M[X][u] = 6076.85 instead of 6020.27"]),
    ({"Mqdot": 1.0}, ["the mass matrix M = M_RB + M_A is not positive definite (pivot 5"]),
]


@pytest.fixture(scope="module")
def host():
    worker = FmuHost()
    yield worker
    worker.close()


@pytest.mark.parametrize("parameters, fragments", BAD, ids=["-".join(p) for p, _ in BAD])
def test_bad_parameters_give_fmi2_error_naming_them(fmu_dir, host, parameters, fragments):
    results = host.request(fmu_dir / "NpsAuv.fmu", run_calls(parameters) + [["step", 0.0, 0.1]], go_on=True)
    exit_, step = [r for r in results if r["call"] == "exit"][0], [r for r in results if r["call"] == "step"][0]
    assert exit_["status"] == ERROR and step["status"] == ERROR
    text = " | ".join(message for status, message in exit_["log"] if status == ERROR)
    for fragment in fragments:
        assert fragment in text


@pytest.mark.parametrize("steps, fragment", [
    ([(0.1, {"n": math.nan})], "input n = nan: inputs must be finite"),
    ([(0.1, {"beta_c": math.inf})], "input beta_c = inf: inputs must be finite"),
    ([(1000.0, {})], "h = 1000.0 needs 1e+05 RK4 substeps of internal_step = 0.01 s: at most 10000"),
    ([(0.1, {"Vc": 1e300})], "not finite"),
])
def test_bad_inputs_and_steps_give_fmi2_error(fmu_dir, host, steps, fragment):
    results = host.request(fmu_dir / "NpsAuv.fmu", run_calls(steps=steps), go_on=True)
    step = [r for r in results if r["call"] == "step"][-1]
    assert step["status"] == ERROR
    assert fragment in " | ".join(message for status, message in step["log"] if status == ERROR)
    assert host.alive()


def test_wires_like_auv_plant_with_the_physical_current(fmu_dir, tmp_path):
    """The controllers' x1..x3 on PLANE_OUTPUTS, the current's Vc, beta_c, wc on the plant: each controller's
    sigma is its surface on (plant - reference) at every row, z_up included, and the current moves the plant;
    the monolithic reference gives the same numbers bit for bit.

    Only the wiring is checked, not the control: the paper's linear-plane gains command fins of tens of
    radians here, which without the fin limit stall the vehicle (Xdrdr delta_r^2 u^2) within 0.3 s.
    """
    components = (Component("plant", "NpsAuv", (("fin_saturation", True),)), Component("current", "OceanCurrent"),
                  Component("reference", "Reference"),
                  controller_component("steering", "sta", "auv", "steering"),
                  controller_component("diving", "sta", "auv", "diving"))
    connections = [("current", name, "plant", name) for name in ("Vc", "beta_c", "wc")]
    for plane, fin in (("steering", "delta_r"), ("diving", "delta_s")):
        for i, output in enumerate(PLANE_OUTPUTS[plane], start=1):
            state = "z" if output == "z_up" else output
            connections += [("plant", output, plane, f"x{i}"), ("reference", f"{state}_r", plane, f"x_r{i}"),
                            ("reference", f"d{state}_r", plane, f"dx_r{i}")]
        connections.append((plane, "u", "plant", fin))
    system = System("npsauv-test-sta", "auv", "none", components, tuple(connections), 0.0, 5.0, 0.01,
                    "NPS AUV II 6-DOF under a 0.5 m/s beam current, STA-SMC, a wiring test")
    archive = write_archive(system, fmu_dir, tmp_path)
    result = simulate(archive)
    monolithic = simulate_monolithic(archive)  # the same factories without FMI
    assert [name for name in result.dtype.names if not np.array_equal(monolithic[name], result[name])] == []
    for plane, surface in (("steering", paper.SURFACE_Y), ("diving", paper.SURFACE_Z)):
        errors = [result[f"plant.{output}"] - result[f"reference.{'z' if output == 'z_up' else output}_r"]
                  for output in PLANE_OUTPUTS[plane]]
        np.testing.assert_allclose(result[f"{plane}.sigma"], sum(s * e for s, e in zip(surface, errors)),
                                   rtol=1e-12, atol=1e-15)
    assert np.array_equal(result["plant.z_up"], -result["plant.z"])
    assert np.all(result["current.Vc"] == 0.5) and result["plant.y"][-1] > 0.5  # drifting east with the water


def test_libcosim_and_ecos_run_it_as_fmpy_does(fmu_dir):
    """The FMU in the third-party importers, with the fin actuator and a turning current, as test_importers
    checks the other FMUs: libcosim to 1e-12 (its integer nanoseconds), Ecos at its own accumulated times."""
    from tests.test_importers import ECOS_TIMES, H, TIMES, TOLERANCE

    inputs = ["delta_r", "delta_s", "Vc", "beta_c"]
    values = np.column_stack([0.3 * np.sin(5 * TIMES), -0.2 * np.cos(4 * TIMES), 0.5 + 0.2 * np.sin(3 * TIMES),
                              1.0 + TIMES])
    outputs = [v.name for v in FMU.outputs if not v.name.endswith("_saturated")]

    def arguments(times):
        return {"fmu_path": str(fmu_dir / "NpsAuv.fmu"), "parameters": {"fin_actuator": True, "psi_0": 0.2},
                "inputs": inputs, "input_rows": np.column_stack([times, values]), "outputs": outputs, "step": H}

    reference = importers.run_fmu_fmpy(**arguments(TIMES))
    assert np.all(np.any(np.diff(reference, axis=0) != 0.0, axis=1))  # the outputs move at every step
    (libcosim,) = importers.run_isolated(importers.run_fmus, "libcosim", [arguments(TIMES)])
    error = np.abs(libcosim - reference[1:]) / np.maximum(1.0, np.abs(reference[1:]))  # rows after step 1
    assert error.max() <= TOLERANCE
    (ecos,) = importers.run_isolated(importers.run_fmus, "ecos", [arguments(ECOS_TIMES)])
    np.testing.assert_array_equal(ecos, importers.run_fmu_fmpy(**arguments(ECOS_TIMES)))
