"""Each FMU built, validated and stepped through fmpy, against the model code and closed forms."""
import math
import zipfile
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from scipy.linalg import expm as scipy_expm

from auv_cosim.controller_fmu.sign_do_smc.model import SignDo
from auv_cosim.controller_fmu.common.sliding_mode import SlidingModeController
from auv_cosim.controller_fmu.sta_smc.model import Sta
from auv_cosim.controller_fmu.ude_smc.model import Ude
from auv_cosim.vehicle import paper_gains as paper
from auv_cosim.plant_fmu.auv_plant.model import auv_planes
from auv_cosim.plant_fmu.auv_sensors.model import CHANNEL_NAMES
from auv_cosim.vehicle.planes import diving_matrices, steering_matrices
from auv_cosim.plant_fmu.reference.model import Signal, SwayDynamics, diving_reference, steering_reference
from auv_cosim import registry
from auv_cosim.registry import fmus
from tests.fmu_runner import FmuInstance

FMUS = tuple(fmus())  # every FMU of the project (auv_cosim.registry)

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


def test_an_fmu_ships_the_modules_it_imports_and_no_other_components(fmu_dir):
    """The Reference FMU runs the reference model and the FMI layer, not a controller or the 6-DOF vehicle; a
    controller its law and the sliding-mode helpers, not the plants."""
    def bundled(fmu):
        with zipfile.ZipFile(fmu_dir / f"{fmu}.fmu") as archive:
            prefix = f"resources/auvcosim_{fmu.lower()}_lib/"
            return {name[len(prefix):] for name in archive.namelist() if name.startswith(prefix)}

    reference, signdo = bundled("Reference"), bundled("SignDoSmc")
    assert {"plant_fmu/reference/model.py", "fmi/slave.py", "plant_fmu/__init__.py"} <= reference
    assert not any(name.startswith(("controller_fmu/", "plant_fmu/npsauv/")) for name in reference), reference
    assert {"controller_fmu/sign_do_smc/model.py", "controller_fmu/common/sliding_mode.py"} <= signdo
    assert not any(name.startswith(("plant_fmu/auv_plant/", "controller_fmu/sta_smc/")) for name in signdo), signdo


def _propagate(a, b_list, x, w_list, h):
    """Exact ZOH step with scipy's expm (independent of the project's expm)."""
    n = len(x)
    m = np.zeros((n + len(b_list), n + len(b_list)))
    m[:n, :n] = a
    for i, b in enumerate(b_list):
        m[:n, n + i] = b
    e = scipy_expm(m * h)
    return e[:n, :n] @ x + e[:n, n:] @ np.array(w_list)


@pytest.mark.parametrize("name", FMUS)
def test_start_values_round_trip_through_the_model_description(fmu_dir, name):
    """Every parameter and input start in modelDescription.xml reads back to the very double the FMU starts from
    (an importer that sets the start values it read, and the monolithic reference, which reads them there,
    must run the FMU's own model). pythonfmu alone writes 16 digits: pi/2 would not survive."""
    written = {v.get("name"): v.find("Real").get("start") for v in model_description(fmu_dir / f"{name}.fmu").iter(
        "ScalarVariable") if v.find("Real") is not None and v.find("Real").get("start") is not None}
    fmu = registry.fmu(name)
    assert set(written) == {v.name for v in fmu.variables if v.type == "Real" and v.causality != "output"}
    for variable in fmu.variables:
        if variable.name in written:
            assert float(written[variable.name]) == variable.start, variable.name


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


# parameters an FMU needs to take steps of 0.1 s, the step of the generic runs here and of the state-machine,
# robustness and state tests: the sensors sample at 20 Hz by default, and 0.1 s is no whole fraction of 0.05 s
# (refused, as it must be); at 10 Hz it is
STEP_PARAMETERS = {"AuvSensors": {f"{channel}_sample_period": 0.1 for channel in CHANNEL_NAMES}}
SENSING = {"psi_noise_std": 0.01, "psi_latency": 2, "z_bias_walk": 0.02, "r_resolution": 0.01, "v_sample_period": 0.1}

STATEFUL = {  # parameters, inputs (scaled by cos(n) at step n)
    "ThirdOrderPlant": ({}, {"u": 0.3, "d": -0.1}),
    "AuvPlant": ({"uncertainty": 0.2, "uncertainty_seed": 3},
                 {"delta_r": 0.1, "delta_s": -0.05, "d_y": 0.2, "d_z": 0.1}),
    "OceanCurrent": ({"profile_y": "gauss_markov", "profile_z": "gauss_markov", "gm_sample_time": 0.02}, {}),
    "Reference": ({"depth_start_time": 0.5, "depth_period": 1.0, "depth_tau": 0.2}, {}),
    "SignDoSmc": (BENCH, {"x1": 0.4, "x2": -0.2}),
    "UdeSmc": (BENCH, {"x1": 0.4, "x2": -0.2}),
    "StaSmc": (BENCH, {"x1": 0.4, "x2": -0.2}),
    "AuvSensors": (SENSING, {"psi": 0.3, "z": -2.0, "r": 0.05, "v": 0.1}),
}


def _outputs(instance):
    return [v.name for v in instance.description.modelVariables if v.causality == "output"]


def _run(instance, first, last, inputs, h=0.05):
    """Outputs after the steps first..last-1 from t = n h, with the inputs scaled by cos(n)."""
    trace = []
    for n in range(first, last):
        instance.step(n * h, h, **{k: v * math.cos(n) for k, v in inputs.items()})
        trace.append(instance.get(*_outputs(instance)))
    return trace


@pytest.mark.parametrize("name", STATEFUL)
def test_fmu_state_restores_everything(fmu_dir, name):
    parameters, inputs = STATEFUL[name]
    instance = FmuInstance(fmu_dir / f"{name}.fmu", **parameters).initialize()
    _run(instance, 0, 20, inputs)
    saved = instance.slave.getFMUstate()
    serialized = instance.slave.serializeFMUstate(saved)
    first = _run(instance, 20, 60, inputs)
    instance.slave.setFMUstate(saved)  # back at t = 20 h
    assert _run(instance, 20, 60, inputs) == first
    instance.slave.setFMUstate(instance.slave.deSerializeFMUstate(serialized))
    assert _run(instance, 20, 60, inputs) == first
    instance.slave.freeFMUstate(saved)
    instance.close()


@pytest.mark.parametrize("name", STATEFUL)
def test_serialised_state_continues_bitwise_in_a_fresh_instance(fmu_dir, name):
    parameters, inputs = STATEFUL[name]
    first = FmuInstance(fmu_dir / f"{name}.fmu", **parameters).initialize()
    _run(first, 0, 20, inputs)
    serialised = first.slave.serializeFMUstate(first.slave.getFMUstate())
    expected = _run(first, 20, 60, inputs)
    first.close()
    fresh = FmuInstance(fmu_dir / f"{name}.fmu", **parameters).initialize()
    fresh.slave.setFMUstate(fresh.slave.deSerializeFMUstate(serialised))
    assert _run(fresh, 20, 60, inputs) == expected  # from t = 20 h on, as the first instance was
    fresh.close()


def test_all_fmus_and_two_instances_run_side_by_side(fmu_dir):
    instances = {name: FmuInstance(fmu_dir / f"{name}.fmu", **STEP_PARAMETERS.get(name, {})).initialize()
                 for name in FMUS}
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
    from auv_cosim.builder.docs import DOC, fmu_reference

    assert DOC.read_text() == fmu_reference(), "docs/fmus.md is stale: run python -m auv_cosim.builder.docs"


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


# -- determinism -------------------------------------------------------------------------------------
VARIANTS = {  # per FMU, two instances with different parameters and inputs
    "ThirdOrderPlant": (({}, {"u": 0.3, "d": -0.1}), ({"x1_0": -2.0}, {"u": -1.0, "d": 0.4})),
    "AuvPlant": (STATEFUL["AuvPlant"], ({"uncertainty": -0.3, "uncertainty_seed": 9, "psi_0": 0.2},
                                        {"delta_r": -0.2, "delta_s": 0.1, "d_y": 0.0, "d_z": 0.3})),
    "OceanCurrent": (STATEFUL["OceanCurrent"], ({"profile_y": "gauss_markov", "gm_sample_time": 0.03,
                                                 "seed": 11, "profile_z": "fast2"}, {})),
    "Reference": (STATEFUL["Reference"], ({"heading_mode": "steps", "heading_period": 5.0, "depth_mode": "sine",
                                           "depth_omega": 0.7}, {})),
    "SignDoSmc": (STATEFUL["SignDoSmc"], ({**BENCH, "K1": 0.5, "gain_domain": "sigma"}, {"x3": 1.0, "x_r1": 0.2})),
    "UdeSmc": (STATEFUL["UdeSmc"], ({**BENCH, "tau": 0.3, "K2": 2.0}, {"x3": 1.0, "dx_r1": 0.2})),
    "StaSmc": (STATEFUL["StaSmc"], ({**BENCH, "K3": 1.0, "K4": 2.0}, {"x2": -0.5, "x_r3": 0.3})),
    "AuvSensors": (STATEFUL["AuvSensors"], ({**SENSING, "seed": 4, "theta_noise_std": 0.01}, {"theta": 0.2})),
}


@pytest.mark.parametrize("name", VARIANTS)
def test_two_instances_interleaved_equal_each_alone(fmu_dir, name):
    variants = VARIANTS[name]
    alone = []
    for parameters, inputs in variants:
        instance = FmuInstance(fmu_dir / f"{name}.fmu", **parameters).initialize()
        alone.append(_run(instance, 0, 40, inputs))
        instance.close()
    instances = [FmuInstance(fmu_dir / f"{name}.fmu", **parameters).initialize() for parameters, _ in variants]
    together = [[], []]
    for n in range(40):  # one step of each in turn
        for trace, instance, (_, inputs) in zip(together, instances, variants):
            trace += _run(instance, n, n + 1, inputs)
    for instance in instances:
        instance.close()
    assert together == alone
    assert alone[0] != alone[1]  # the variants differ, so sharing state would show


def _gauss_markov(fmu_dir, seed, steps=200):
    current = FmuInstance(fmu_dir / "OceanCurrent.fmu", profile_y="gauss_markov", profile_z="gauss_markov",
                          seed=seed, gm_sample_time=0.1).initialize()
    trace = []
    for n in range(steps):
        current.step(n * 0.1, 0.1)
        trace.append(current.get("d_y", "d_z"))
    current.close()
    return trace


def test_gauss_markov_current_is_reproducible_from_its_seed(fmu_dir):
    first, again, other = _gauss_markov(fmu_dir, 5), _gauss_markov(fmu_dir, 5), _gauss_markov(fmu_dir, 6)
    assert first == again
    assert first != other
    # the diving plane draws with seed + 1: seed 5's d_z is seed 6's d_y
    assert [z for _, z in first] == [y for y, _ in other]
    assert len({y for y, _ in first}) == len(first)  # a random sequence, not a constant


def _uncertain_plant(fmu_dir, seed):
    plant = FmuInstance(fmu_dir / "AuvPlant.fmu", uncertainty=0.3, uncertainty_seed=seed, psi_0=0.1,
                        theta_0=0.05).initialize()
    trace = _run(plant, 0, 20, {"delta_r": 0.1, "delta_s": 0.05})
    plant.close()
    return trace


def test_auv_uncertainty_is_reproducible_from_its_seed(fmu_dir):
    first, again = _uncertain_plant(fmu_dir, 7), _uncertain_plant(fmu_dir, 7)
    assert first == again
    assert first != _uncertain_plant(fmu_dir, 8) and first != _uncertain_plant(fmu_dir, 0)
