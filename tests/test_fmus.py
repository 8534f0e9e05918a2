"""Each FMU built, validated and stepped through fmpy, against the model code and closed forms."""
import math
import zipfile
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from scipy.linalg import expm as scipy_expm

from controller_fmu.laws import SignDo, SlidingModeController, Sta, Ude
from plant_fmu import paper
from plant_fmu.auv import auv_planes, diving_matrices, steering_matrices
from plant_fmu.reference import Signal, SwayDynamics, diving_reference, steering_reference
from ssp.fmu_build import FMUS
from tests.fmu_runner import FmuInstance

BENCH = {"A11": 0.0, "A12": 1.0, "A13": 0.0, "A21": 0.0, "A22": 0.0, "A23": 1.0, "A31": 0.0, "A32": 0.0,
         "A33": 0.0, "B1": 0.0, "B2": 0.0, "B3": 1.0, "S1": 1.0, "S2": 0.96, "S3": 0.2}


def model_description(path):
    with zipfile.ZipFile(path) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


@pytest.mark.parametrize("name", FMUS)
def test_fmu_is_valid_and_fully_described(fmu_dir, name):
    path = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(path)) == []
    root = model_description(path)
    cosim = root.find("CoSimulation")
    assert cosim.get("needsExecutionTool") == "false"
    assert cosim.get("canGetAndSetFMUstate") == "true" and cosim.get("canSerializeFMUstate") == "true"
    assert root.find("UnitDefinitions") is not None
    for variable in root.iter("ScalarVariable"):
        assert variable.get("causality") and variable.get("variability") and variable.get("description"), \
            variable.get("name")
        if variable.get("causality") == "parameter":
            assert variable.get("initial") == "exact", variable.get("name")
        if variable.get("causality") == "output":
            assert variable.get("initial") == "calculated", variable.get("name")
        real = variable.find("Real")
        if real is not None:
            assert real.get("unit"), variable.get("name")
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    slave_module = f"auvcosim_{name.lower()}"
    assert f"resources/{slave_module}.py" in names and f"resources/{slave_module}_lib/__init__.py" in names
    assert "binaries/linux64/libpythonfmu-export.so" in names


def _propagate(a, b_list, x, w_list, h):
    """Exact ZOH step with scipy's expm (independent of the project's expm)."""
    n = len(x)
    m = np.zeros((n + len(b_list), n + len(b_list)))
    m[:n, :n] = a
    for i, b in enumerate(b_list):
        m[:n, n + i] = b
    e = scipy_expm(m * h)
    return e[:n, :n] @ x + e[:n, n:] @ np.array(w_list)


def test_third_order_plant_honours_any_step_size(fmu_dir):
    plant = FmuInstance(fmu_dir / "ThirdOrderPlant.fmu", x1_0=1.0, x2_0=-0.5, x3_0=0.25).initialize()
    assert plant.get("x1", "x2", "x3") == [1.0, -0.5, 0.25]
    a = np.array([[0, 1, 0], [0, 0, 1], [0, 0, 0]], float)
    b = np.array([0, 0, 1.0])
    x, t, rng = np.array([1.0, -0.5, 0.25]), 0.0, np.random.default_rng(1)
    for h in (1e-4, 0.01, 0.37, 1e-3, 2.0, 0.05):
        u, d = rng.normal(size=2)
        plant.step(t, h, u=u, d=d)
        x = _propagate(a, [b], x, [u + d], h)
        t += h
        np.testing.assert_allclose(plant.get("x1", "x2", "x3"), x, rtol=1e-12, atol=1e-12)
        assert plant.get("e") == [d]
    plant.close()


def test_auv_plant_matches_the_model_and_scipy(fmu_dir):
    p, seed = 0.2, 4
    plant = FmuInstance(fmu_dir / "AuvPlant.fmu", uncertainty=p, uncertainty_seed=seed, psi_0=0.1, z_0=-1.0,
                        theta_0=0.02).initialize()
    steering, diving = auv_planes(uncertainty=p, seed=seed, x0_y=(0, 0, 0.1), x0_z=(0, 0.02, -1.0))
    x_y, x_z = np.array([0, 0, 0.1]), np.array([0, 0.02, -1.0])
    a_y, b_y = map(np.array, steering_matrices())
    a_z, b_z = map(np.array, diving_matrices())
    t, h, rng = 0.0, 0.05, np.random.default_rng(2)
    for n in range(40):
        dr, ds, dy, dz = rng.normal(scale=0.2, size=4)
        plant.step(t, h, delta_r=dr, delta_s=ds, d_y=dy, d_z=dz)
        steering.step(dr, dy, h)
        diving.step(ds, dz, h)
        x_y = _propagate(np.array(steering.plant.a), [steering.plant.b_u, b_y], x_y, [dr, dy], h)
        x_z = _propagate(np.array(diving.plant.a), [diving.plant.b_u, b_z], x_z, [ds, dz], h)
        t += h
    got = plant.get("v", "r", "psi", "q", "theta", "z", "e_y", "e_z")
    np.testing.assert_allclose(got[:3], x_y, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(got[3:6], x_z, rtol=1e-10, atol=1e-13)
    assert got[6:] == pytest.approx([steering.e, diving.e], rel=1e-12)
    # the nominal planes are not the plant: the uncertainty shows in e beyond the current
    assert abs(got[6] - dy) > 1e-6 and abs(got[7] - dz) > 1e-6
    plant.close()


def test_auv_plant_fin_saturation(fmu_dir):
    plant = FmuInstance(fmu_dir / "AuvPlant.fmu", fin_saturation=True).initialize()
    plant.step(0.0, 0.01, delta_r=1.0, delta_s=-0.2)
    assert plant.get("delta_r_applied", "delta_s_applied") == [0.349, -0.2]
    plant.close()


def test_ocean_current_outputs_the_formulas(fmu_dir):
    current = FmuInstance(fmu_dir / "OceanCurrent.fmu", profile_y="sine", bias_y=0.3, amplitude_y=0.7,
                          omega_y=0.9, phase_y=0.2, profile_z="fast2").initialize()
    assert current.get("d_y", "d_z") == pytest.approx([0.3 + 0.7 * math.sin(0.2), 2 + 5 * math.sin(-math.pi / 2)])
    h = 0.1
    for n in range(200):
        current.step(n * h, h)
        t = (n + 1) * h
        assert current.get("d_y", "d_z") == pytest.approx(
            [0.3 + 0.7 * math.sin(0.9 * t + 0.2), 2 + 5 * math.sin(1.8 * t - math.pi / 2)], abs=1e-12)
    current.close()


def test_reference_outputs_the_signals(fmu_dir):
    reference = FmuInstance(fmu_dir / "Reference.fmu").initialize()
    heading, depth = Signal("sine", amplitude=0.5, omega=0.1), Signal("steps", amplitude=-2.0, start_time=10.0,
                                                                      period=40.0, tau=1.5)
    sway = SwayDynamics(*steering_matrices())
    names = ("v_r", "r_r", "psi_r", "dv_r", "dr_r", "dpsi_r", "q_r", "theta_r", "z_r", "dq_r", "dtheta_r", "dz_r")
    h = 0.25
    for n in range(400):
        reference.step(n * h, h)
        t = (n + 1) * h
        (xy, dxy), (xz, dxz) = steering_reference(heading, sway, t), diving_reference(depth, t, 1.8288, 1)
        assert reference.get(*names) == pytest.approx([*xy, *dxy, *xz, *dxz], abs=1e-12)
    reference.close()


CONTROLLERS = {
    "SignDoSmc": ({"K1": 2.0, "gain_domain": "input"}, lambda sb: SignDo(2.0, "input", sb)),
    "UdeSmc": ({"tau": 0.1, "K2": 5.0}, lambda sb: Ude(0.1, 5.0, sb)),
    "StaSmc": ({"K3": 0.2, "K4": 5.0, "gain_domain": "sigma"}, lambda sb: Sta(0.2, 5.0, "sigma", sb)),
}


@pytest.mark.parametrize("name", CONTROLLERS)
def test_controller_fmu_follows_the_law(fmu_dir, name):
    parameters, observer = CONTROLLERS[name]
    inputs = ["x1", "x2", "x3", "x_r1", "x_r2", "x_r3", "dx_r1", "dx_r2", "dx_r3"]
    samples = np.random.default_rng(3).normal(size=(301, 9))
    controller = FmuInstance(fmu_dir / f"{name}.fmu", **BENCH, **parameters).initialize(
        **dict(zip(inputs, samples[0])))
    law = SlidingModeController(((0, 1, 0), (0, 0, 1), (0, 0, 0)), (0, 0, 1), paper.SURFACE_BENCHMARK, paper.K,
                                observer)
    law.update(*samples[0])
    outputs = ("u", "u_eq", "u_n", "sigma", "e_hat")
    assert controller.get(*outputs) == pytest.approx([law.u, law.u_eq, law.u_n, law.sigma, law.e_hat], rel=1e-14)
    h = 1e-3
    for n, sample in enumerate(samples[1:]):
        controller.step(n * h, h, **dict(zip(inputs, sample)))
        law.advance(h)
        law.update(*sample)
        assert controller.get(*outputs) == pytest.approx([law.u, law.u_eq, law.u_n, law.sigma, law.e_hat],
                                                         rel=1e-14, abs=1e-15)
    controller.close()


def test_controller_defaults_are_the_diving_plane(fmu_dir):
    controller = FmuInstance(fmu_dir / "StaSmc.fmu").initialize(x3=1.0)
    a, b = diving_matrices()
    law = SlidingModeController(a, b, paper.SURFACE_Z, paper.K, lambda sb: Sta(paper.K3, paper.K4, "sigma", sb))
    law.update(0, 0, 1.0, 0, 0, 0, 0, 0, 0)
    assert controller.get("u_eq", "sigma") == pytest.approx([law.u_eq, law.sigma])
    controller.close()


BAD_PARAMETERS = [
    ("UdeSmc", {"tau": -1.0}, "tau"),
    ("UdeSmc", {"tau": 0.0}, "tau"),
    ("StaSmc", {"K4": math.nan}, "K4"),
    ("SignDoSmc", {"S1": 0.0, "S2": 0.0, "S3": 0.0}, "S*B"),
    ("SignDoSmc", {"gain_domain": "wrong"}, "gain_domain"),
    ("StaSmc", {"K": -5.0}, "K"),
    ("UdeSmc", {"u_saturation": True, "u_limit": 0.0}, "u_limit"),
    ("OceanCurrent", {"profile_z": "storm%s"}, "profile_z"),
    ("OceanCurrent", {"profile_y": "gauss_markov", "gm_time_constant": -1.0}, "gm_time_constant"),
    ("OceanCurrent", {"omega_y": math.inf}, "omega_y"),
    ("OceanCurrent", {"profile_y": "gauss_markov", "seed": -2}, "seed = -2"),
    ("AuvPlant", {"uncertainty_seed": -1}, "uncertainty_seed"),
    ("AuvPlant", {"u0": 0.0}, "u0"),
    ("AuvPlant", {"depth_sign": 0}, "depth_sign"),
    ("AuvPlant", {"uncertainty": math.nan}, "uncertainty"),
    ("AuvPlant", {"S_z1": 0.0}, "S*b"),
    ("AuvPlant", {"psi_0": math.nan}, "psi_0"),
    ("Reference", {"depth_mode": "zigzag"}, "depth_mode"),
    ("Reference", {"heading_mode": "steps", "heading_tau": 0.0}, "tau"),
    ("ThirdOrderPlant", {"x2_0": math.nan}, "x2_0"),
]


@pytest.mark.parametrize("name, parameters, word", BAD_PARAMETERS)
def test_bad_parameter_gives_fmi2_error(fmu_dir, capsys, name, parameters, word):
    instance = FmuInstance(fmu_dir / f"{name}.fmu", **parameters)
    with pytest.raises(FMICallException) as error:
        instance.slave.exitInitializationMode()
    assert error.value.status == 3  # fmi2Error, not fmi2Fatal
    assert word in capsys.readouterr().out
    with pytest.raises(FMICallException) as error:  # a failed instance refuses to step, still no crash
        instance.slave.doStep(0.0, 0.1)
    assert error.value.status == 3
    instance.close()


@pytest.mark.parametrize("name, inputs, word", [
    ("StaSmc", {"x2": math.nan}, "x2"),
    ("ThirdOrderPlant", {"u": math.inf}, "u ="),
    ("AuvPlant", {"d_z": math.nan}, "d_z"),
])
def test_bad_input_gives_fmi2_error(fmu_dir, capsys, name, inputs, word):
    instance = FmuInstance(fmu_dir / f"{name}.fmu").initialize()
    with pytest.raises(FMICallException) as error:
        instance.step(0.0, 0.01, **inputs)
    assert error.value.status == 3
    assert word in capsys.readouterr().out
    instance.close()


@pytest.mark.parametrize("step", [0.0, -1e-3, math.nan])
def test_bad_step_size_gives_fmi2_error(fmu_dir, capsys, step):
    plant = FmuInstance(fmu_dir / "ThirdOrderPlant.fmu").initialize()
    with pytest.raises(FMICallException) as error:
        plant.slave.doStep(0.0, step)
    assert error.value.status == 3 and "step size" in capsys.readouterr().out
    plant.close()


STATEFUL = {
    "ThirdOrderPlant": ({}, {"u": 0.3, "d": -0.1}),
    "AuvPlant": ({"uncertainty": 0.2}, {"delta_r": 0.1, "delta_s": -0.05, "d_y": 0.2, "d_z": 0.1}),
    "OceanCurrent": ({"profile_y": "gauss_markov", "profile_z": "fast1"}, {}),
    "Reference": ({}, {}),
    "SignDoSmc": (BENCH, {"x1": 0.4, "x2": -0.2}),
    "UdeSmc": (BENCH, {"x1": 0.4, "x2": -0.2}),
    "StaSmc": (BENCH, {"x1": 0.4, "x2": -0.2}),
}


@pytest.mark.parametrize("name", STATEFUL)
def test_fmu_state_restores_everything(fmu_dir, name):
    parameters, inputs = STATEFUL[name]
    instance = FmuInstance(fmu_dir / f"{name}.fmu", **parameters).initialize()
    outputs = [v.name for v in instance.description.modelVariables if v.causality == "output"]
    h = 0.05
    for n in range(20):
        instance.step(n * h, h, **inputs)
    saved = instance.slave.getFMUstate()
    serialized = instance.slave.serializeFMUstate(saved)

    def continue_run():
        trace = []
        for n in range(20, 60):
            instance.step(n * h, h, **{k: v * math.cos(n) for k, v in inputs.items()})
            trace.append(instance.get(*outputs))
        return trace

    first = continue_run()
    instance.slave.setFMUstate(saved)
    assert continue_run() == first
    instance.slave.setFMUstate(instance.slave.deSerializeFMUstate(serialized))
    assert continue_run() == first
    instance.slave.freeFMUstate(saved)
    instance.close()


def test_all_fmus_and_two_instances_run_side_by_side(fmu_dir):
    instances = {name: FmuInstance(fmu_dir / f"{name}.fmu").initialize() for name in FMUS}
    slow = FmuInstance(fmu_dir / "OceanCurrent.fmu", profile_y="slow").initialize()
    fast = FmuInstance(fmu_dir / "OceanCurrent.fmu", profile_y="fast2").initialize()
    h = 0.1
    for n in range(50):
        for instance in (*instances.values(), slow, fast):
            instance.step(n * h, h)
    t = 50 * h
    assert slow.get("d_y") == pytest.approx([math.sin(0.2 * t)])
    assert fast.get("d_y") == pytest.approx([2 + 5 * math.sin(1.8 * t - math.pi / 2)])
    assert instances["ThirdOrderPlant"].get("x3") == [1.0]  # u = d = 0: x3 stays at x3_0
    for instance in (*instances.values(), slow, fast):
        instance.close()


def test_variable_reference_is_current():
    from ssp.fmu_docs import DOC, fmu_reference

    assert DOC.read_text() == fmu_reference(), "docs/fmus.md is stale: run python -m ssp.fmu_docs"


def test_wrong_references_and_late_parameter_changes_give_fmi2_error(fmu_dir, capsys):
    controller = FmuInstance(fmu_dir / "UdeSmc.fmu", **BENCH).initialize()
    slave, variables = controller.slave, controller.variables
    checks = [
        (lambda: slave.setReal([variables["tau"].valueReference], [0.5]), "tau is fixed"),
        (lambda: slave.setReal([variables["u"].valueReference], [1.0]), "not a Real input or parameter"),
        (lambda: slave.getReal([9999]), "9999 is not a Real"),
        (lambda: slave.getInteger([variables["u"].valueReference]), "is not a Integer"),
    ]
    for call, message in checks:
        with pytest.raises(FMICallException) as error:
            call()
        assert error.value.status == 3 and message in capsys.readouterr().out
    controller.step(0.0, 1e-3, x1=0.5)  # the instance is still usable
    assert controller.get("sigma") == [0.5]
    controller.close()


def test_outputs_in_initialisation_mode_follow_parameters_and_inputs(fmu_dir):
    """Importers that propagate during initialisation mode (libcosim, Ecos) see the initial outputs."""
    reference = FmuInstance(fmu_dir / "Reference.fmu", heading_amplitude=0.4, heading_omega=0.2)
    assert reference.get("psi_r", "r_r") == pytest.approx([0.0, 0.4 * 0.2])
    plant = FmuInstance(fmu_dir / "ThirdOrderPlant.fmu", x1_0=0.5)
    plant.set(d=0.7)
    assert plant.get("x1", "e") == [0.5, 0.7]
    auv = FmuInstance(fmu_dir / "AuvPlant.fmu", fin_saturation=True)  # no uncertainty: e = d
    auv.set(d_y=2.5, d_z=-3.0, delta_r=1.0)
    assert auv.get("e_y", "e_z", "delta_r_applied") == pytest.approx([2.5, -3.0, 0.349])
    controller = FmuInstance(fmu_dir / "StaSmc.fmu", **BENCH)
    controller.set(x1=0.5, x2=1.0, x3=1.0)
    law = SlidingModeController(((0, 1, 0), (0, 0, 1), (0, 0, 0)), (0, 0, 1), paper.SURFACE_BENCHMARK, paper.K,
                                lambda sb: Sta(0.2, 5.0, "sigma", sb))
    law.update(0.5, 1.0, 1.0, 0, 0, 0, 0, 0, 0)
    assert controller.get("u", "sigma") == pytest.approx([law.u, law.sigma])
    for instance in (reference, plant, auv, controller):
        instance.slave.exitInitializationMode()
        instance.close()


def test_freed_fmu_libraries_stay_loaded(fmu_dir):
    """fmpy's freeInstance dlcloses the FMU's binary; unloading pythonfmu's library corrupts
    the heap (an abort at exit in about one run of six), so the shim must stay mapped."""
    instance = FmuInstance(fmu_dir / "SignDoSmc.fmu").initialize()
    binaries = Path(instance.slave.unzipDirectory) / "binaries" / "linux64"
    instance.close()
    maps = Path("/proc/self/maps").read_text()
    assert str(binaries / "SignDoSmc.so") in maps and str(binaries / "libpythonfmu-export.so") in maps


@pytest.mark.parametrize("name, parameters", [("ThirdOrderPlant", {}), ("AuvPlant", {}), ("StaSmc", {}),
                                              ("UdeSmc", {"tau": -1.0})])
def test_state_and_steps_before_a_successful_initialisation_give_fmi2_error(fmu_dir, capsys, name, parameters):
    instance = FmuInstance(fmu_dir / f"{name}.fmu", **parameters)  # in initialisation mode
    for call, message in ((instance.slave.getFMUstate, "no FMU state to get"),
                          (lambda: instance.slave.doStep(0.0, 0.1), "not stepped")):
        with pytest.raises(FMICallException) as error:
            call()
        assert error.value.status == 3 and message in capsys.readouterr().out
    if parameters:  # a failed initialisation is named as the reason
        with pytest.raises(FMICallException):
            instance.slave.exitInitializationMode()
        with pytest.raises(FMICallException) as error:
            instance.slave.getFMUstate()
        assert error.value.status == 3 and "initialisation failed: tau" in capsys.readouterr().out
    instance.close()
