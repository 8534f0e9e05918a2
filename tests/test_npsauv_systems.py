"""The npsauv systems: the -fins controllers on the nonlinear 6-DOF NPS AUV II in physical currents.

The numbers are checked against the SSP schema, the monolithic reference (no FMI), the fins' stops and
the linear models of the design note nonlinear-npsauv.md, re-derived here: the 4-state diving model
(section 3, item 1) predicts the depth offset the 3-state plane's heave omission causes in a steady dive,
and the roll mode (section 3, item 2) the roll a turn induces.
"""
import math
import zipfile

import numpy as np
import pytest
from lxml import etree

from auv_cosim.master import simulate
from auv_cosim.vehicle import nps_auv2
from auv_cosim.ssp_format.archive import SAFE_XML
from auv_cosim.ssp_format.reader import parameter_values
from auv_cosim.ssp.scenarios import NPSAUV_CURRENTS, SYSTEMS, fins_design_path, with_parameters
from auv_cosim.ssp.writer import write_archive
from auv_cosim.study.monolithic import simulate_monolithic
from tests.test_systems import SCHEMA_DIR

NAMES = [f"npsauv-{c}-{k}" for c in ("beam", "gm", "fast1") for k in ("signdo", "ude", "sta", "lqi", "mixed")]
FIN_LIMIT = nps_auv2.FIN_LIMIT  # 0.349 rad
U0 = 1.8288  # m/s, trim speed
STILL = {"Vc_profile": "none", "beta_c_profile": "none", "wc_profile": "none"}
# The 4-state diving model of nonlinear-npsauv.md (section 3, item 1): x = [w q theta z], z down, b for delta_s.
A4 = np.array([[-0.36461, -0.27633, 0.00768, 0.0], [0.29709, -0.98383, -0.06674, 0.0], [0.0, 1.0, 0.0, 0.0],
               [1.0, 0.0, -1.8288, 0.0]])
B4 = np.array([-0.12392, -0.20106, 0.0, 0.0])
# The roll mode of the same note (section 3, item 2): p_dot = -1.925 p - 0.792 phi + 0.079 v - 0.047 r + 0.0147 dr.
ROLL = (-1.925, -0.792, 0.079, -0.047, 0.0147)
DIVE_RATE = 0.2  # m/s, the diving design's rate limit
DIVE = {"heading_mode": "constant", "heading_amplitude": 0.0, "depth_mode": "steps_limited",
        "depth_amplitude": -12.0, "depth_start_time": 5.0, "depth_period": 0.0, "depth_rate_limit": DIVE_RATE}
DIVE_STOP, DIVE_WINDOW = 64.0, (35.0, 63.0)  # s: full rate from about 14 s to 65 s; the window settled


def _variant(fmu_dir, tmp_path, name, overrides, tag):
    """The system name with overrides, as an archive of the FMUs of fmu_dir: the long manoeuvres below run on the
    native FMUs, the pythonfmu FMUs' numbers bit for bit (tests/test_native_crosscheck.py)."""
    return write_archive(with_parameters(SYSTEMS[name], overrides, f"{name}-{tag}"), fmu_dir, tmp_path)


def test_the_systems_are_in_the_table():
    """The 6-DOF systems of the table: these, and their -sensors variants (tests/test_sensor_systems.py)."""
    assert sorted(n for n in SYSTEMS if n.startswith("npsauv-") and not n.endswith("-sensors")) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_a_system_flies_the_fins_designs_on_the_6dof_vehicle(name):
    system = SYSTEMS[name]
    _, current, controller = name.split("-")
    assert [c.name for c in system.components] == ["plant", "current", "reference", "steering", "diving"]
    plant = dict(system.component("plant").parameters)
    assert system.component("plant").fmu == "NpsAuv"
    assert (plant["fin_actuator"], plant["fin_limit"], plant["fin_rate_limit"], plant["fin_time_constant"]) == \
        (True, 0.349, 0.52, 0.1)
    assert "n" not in plant and "uncertainty" not in plant  # trim shaft speed, the vehicle itself is the mismatch
    keys = {"mixed": ("ude", "sta")}.get(controller, (controller, controller))
    for plane, key in zip(("steering", "diving"), keys):
        path = fins_design_path(NPSAUV_CURRENTS[current].design, plane, ".ssv")
        root = etree.parse(str(path), etree.XMLParser(**SAFE_XML)).getroot()
        design = {n.partition(".")[2]: v for n, _, v in parameter_values(root, str(path)) if n.startswith(f"{key}.")}
        bound = dict(system.component(plane).parameters)
        assert design and all(bound[k] == v for k, v in design.items())
        assert bound["u_saturation"] is True and bound["u_limit"] == FIN_LIMIT
        assert bound.get("discretisation") == ("implicit" if key == "sta" else None)
        assert bound.get("anti_windup", key in ("signdo", "lqi")) is True
    wires = set(system.connections)
    for plane, states, references, fin in (("steering", ("v", "r", "psi"), ("v", "r", "psi"), "delta_r"),
                                           ("diving", ("q", "theta", "z_up"), ("q", "theta", "z"), "delta_s")):
        for i, (state, reference) in enumerate(zip(states, references), start=1):
            assert {("plant", state, plane, f"x{i}"), ("reference", f"{reference}_r", plane, f"x_r{i}"),
                    ("reference", f"d{reference}_r", plane, f"dx_r{i}")} <= wires
        assert (plane, "u", "plant", fin) in wires
    assert {("current", v, "plant", v) for v in ("Vc", "beta_c", "wc")} <= wires
    driven = {end for _, _, element, end in wires if element == "plant"}
    assert driven == {"delta_r", "delta_s", "Vc", "beta_c", "wc"}  # bow planes and n keep their defaults
    assert len(wires) == len(system.connections) == 23


def test_every_archive_validates_against_the_ssp_schema(fmu_dir):
    schema = etree.XMLSchema(etree.parse(str(SCHEMA_DIR / "SystemStructureDescription.xsd")))
    for name in NAMES:
        with zipfile.ZipFile(fmu_dir / f"{name}.ssp") as archive:
            root = etree.fromstring(archive.read("SystemStructure.ssd"))
            assert "resources/plot.json" in archive.namelist()
        assert schema.validate(root), f"{name}: {schema.error_log}"


@pytest.mark.parametrize("name", NAMES)
def test_every_system_runs_with_its_fins_within_the_stops(native_fmu_dir, name):
    """On the native FMUs, which give the pythonfmu FMUs' numbers bit for bit (tests/test_native_crosscheck.py)."""
    table = simulate(native_fmu_dir / f"{name}.ssp", stop_time=3.0, fmus_dir=native_fmu_dir)
    assert all(np.all(np.isfinite(table[c])) for c in table.dtype.names)
    for fin in ("delta_r", "delta_s"):
        assert np.max(np.abs(table[f"plant.{fin}_applied"])) <= FIN_LIMIT + 1e-12
    for plane in ("steering", "diving"):
        assert np.max(np.abs(table[f"{plane}.u"])) <= FIN_LIMIT + 1e-12
    assert np.all(table["plant.n_applied"] == table["plant.n_applied"][0])  # the propeller holds trim


def test_the_master_matches_the_monolithic_reference(fmu_dir):
    archive = fmu_dir / "npsauv-gm-mixed.ssp"
    cosim = simulate(archive, stop_time=4.0, fmus_dir=fmu_dir)
    mono = simulate_monolithic(archive, stop_time=4.0, fmus_dir=fmu_dir)
    assert set(cosim.dtype.names) == set(mono.dtype.names)
    worst = max(float(np.max(np.abs(cosim[c] - mono[c]))) for c in cosim.dtype.names)
    assert worst <= 1e-12
    assert np.ptp(cosim["current.Vc"]) > 0.0 and np.ptp(cosim["current.beta_c"]) > 0.0  # the water does move


def _predicted_dive_offset(surface, rate):
    """Offset z_up - z_r of an SMC in a steady dive at rate [m/s, down], from the 4-state model: the steady state
    [w theta delta_s] with q = 0 and z_dot = rate solves rows w, q, z; sigma = 0 then gives the offset."""
    rows = np.array([[A4[0, 0], A4[0, 2], B4[0]], [A4[1, 0], A4[1, 2], B4[1]], [A4[3, 0], A4[3, 2], B4[3]]])
    _, theta, _ = np.linalg.solve(rows, [0.0, 0.0, rate])
    theta_r = -rate / U0  # the 3-state reference: z_up' = u0 theta_r with z_up' = -rate
    _, s2, s3 = surface
    return -(s2 / s3) * (theta - theta_r)


@pytest.mark.parametrize("controller", ["sta", "lqi"])
def test_the_heave_omission_leaves_the_predicted_depth_offset_in_a_steady_dive(native_fmu_dir, tmp_path, controller):
    name = f"npsauv-beam-{controller}"
    table = simulate(_variant(native_fmu_dir, tmp_path, name, {"current": STILL, "reference": DIVE}, "dive"),
                     stop_time=DIVE_STOP, fmus_dir=native_fmu_dir)
    t = table["time"]
    window = (t >= DIVE_WINDOW[0]) & (t <= DIVE_WINDOW[1])
    assert np.all(np.abs(table["reference.dz_r"][window] + DIVE_RATE) < 1e-9)  # the reference dives at full rate
    offset = float(np.mean((table["plant.z_up"] - table["reference.z_r"])[window]))
    bound = dict(SYSTEMS["npsauv-beam-sta"].component("diving").parameters)  # the SMCs' designed surface
    predicted = _predicted_dive_offset([bound[f"S{i}"] for i in (1, 2, 3)], DIVE_RATE)
    assert predicted == pytest.approx(0.0344, abs=5e-4)  # +3.4 cm: the vehicle lags above the reference
    if controller == "lqi":  # the integral of z - z_r removes the offset the SMC keeps
        assert abs(offset) < 0.05 * predicted
        return
    # 15 %: the linear model holds u = u0; at the fixed shaft speed the vehicle dives 0.3 % slower through the
    # water, which alone raises |theta - theta_r| and so the offset by 7 %
    u_r = float(np.mean(table["plant.u_r"][window]))
    assert abs(u_r / U0 - 1.0) < 0.01
    assert offset == pytest.approx(predicted, rel=0.15)


def test_a_turn_rolls_the_vehicle_as_the_notes_roll_mode_predicts(native_fmu_dir, tmp_path):
    level = {"depth_mode": "constant", "depth_amplitude": 0.0}
    turn = simulate(_variant(native_fmu_dir, tmp_path, "npsauv-beam-ude", {"current": STILL, "reference": level},
                             "turn"), stop_time=60.0, fmus_dir=native_fmu_dir)
    straight = simulate(_variant(native_fmu_dir, tmp_path, "npsauv-beam-ude",
                                 {"current": STILL, "reference": level | {"heading_mode": "constant",
                                                                          "heading_amplitude": 0.0}}, "straight"),
                        stop_time=10.0, fmus_dir=native_fmu_dir)
    # straight and level: the rudder stays at rounding (1e-24 rad) and so does the roll
    assert np.max(np.abs(straight["plant.delta_r_applied"])) < 1e-15 and np.max(np.abs(straight["plant.phi"])) < 1e-15
    t, h = turn["time"], turn["time"][1] - turn["time"][0]
    v, r, rudder, phi = (turn[c] for c in ("plant.v", "plant.r", "plant.delta_r_applied", "plant.phi"))
    # the note's roll mode driven by the simulated sway, yaw rate and rudder (exact for a linear ODE per step: the
    # 1 ms step is far below its 0.6 s and 1.3 s time constants, forward Euler suffices for a 10 % check)
    p_model, phi_model = np.zeros_like(t), np.zeros_like(t)
    a_p, a_phi, b_v, b_r, b_d = ROLL
    for k in range(len(t) - 1):
        p_dot = a_p * p_model[k] + a_phi * phi_model[k] + b_v * v[k] + b_r * r[k] + b_d * rudder[k + 1]
        p_model[k + 1] = p_model[k] + h * p_dot
        phi_model[k + 1] = phi_model[k] + h * p_model[k]
    after = t >= 20.0
    assert np.max(np.abs(phi[after])) > math.radians(1.0)  # the turn rolls the vehicle by more than a degree
    assert np.sqrt(np.mean((phi - phi_model)[after] ** 2)) < 0.1 * np.sqrt(np.mean(phi[after] ** 2))
    turning = after & (np.abs(r) > 0.02)
    assert np.all(np.sign(phi[turning]) == -np.sign(r[turning]))  # out of the turn
