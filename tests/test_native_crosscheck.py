"""The native FMUs against the pythonfmu FMUs: the same model description, and the same numbers bit for bit,
FMU by FMU with the same recorded inputs, and system by system through the project's master."""
import math
import random
import struct
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from auv_cosim.builder.native import GENERATION_TOOL, native_fmus
from auv_cosim.master import simulate
from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.ssp_format.edits import Edits
from tests.native_support import Driven, native_folder, recorded_inputs, run

NATIVE = tuple(native_fmus())
NATIVE_SYSTEMS = tuple(name for name, system in SYSTEMS.items()
                       if {component.fmu for component in system.components} <= set(NATIVE))
BENCHMARK = {"A11": 0.0, "A12": 1.0, "A13": 0.0, "A21": 0.0, "A22": 0.0, "A23": 1.0, "A31": 0.0, "A32": 0.0,
             "A33": 0.0, "B1": 0.0, "B2": 0.0, "B3": 1.0, "S1": 1.0, "S2": 0.96, "S3": 0.2}
LIMITED = {"u_saturation": True, "u_limit": 0.3}
FINS = {"fin_actuator": True, "fin_limit": 0.3}
CASES = {  # FMU -> parameter sets, each run with recorded inputs in both variants
    "AuvPlant": [{}, {"uncertainty": 0.2}, {"uncertainty": -0.35, "uncertainty_seed": 7, "depth_sign": -1},
                 {"fin_saturation": True, "u0": 1.5, "rho": 1025.0, "psi_0": 0.3, "z_0": -2.0}, FINS,
                 {**FINS, "fin_time_constant": 0.0, "fin_rate_limit": 2.0}, {**FINS, "fin_time_constant": 0.8}],
    "Reference": [
        {"depth_start_time": 1.0, "depth_period": 6.0},
        {"heading_mode": "steps", "heading_amplitude": 0.3, "heading_start_time": 0.5, "heading_period": 8.0,
         "depth_mode": "constant", "depth_offset": -3.0, "depth_sign": -1, "u0": 1.5},
        {"heading_mode": "steps_limited", "heading_amplitude": -0.1, "heading_rate_limit": 0.2,
         "heading_acceleration_limit": 0.5, "heading_jerk_time": 0.5, "heading_start_time": 2.0,
         "depth_mode": "steps_limited", "depth_start_time": 0.5},
        {"heading_mode": "steps_limited", "heading_amplitude": 0.05, "heading_rate_limit": 0.1,
         "heading_acceleration_limit": 0.2, "heading_jerk_time": 0.1, "heading_start_time": 0.0,
         "heading_period": 9.0, "depth_mode": "sine", "depth_amplitude": 1.5, "depth_omega": 0.7},
        {"heading_mode": "constant", "heading_offset": 0.4, "depth_mode": "steps_limited", "depth_amplitude": 0.4,
         "depth_period": 10.0, "depth_start_time": 0.2},
    ],
    "LqiController": [{}, LIMITED, {"Kx1": -1.0, "Kx2": -2.0, "Kx3": -0.5, "Ki": -0.3, **LIMITED}],
    "ThirdOrderPlant": [{}, {"x1_0": -0.3, "x2_0": 2.5, "x3_0": 1e-3}],
    "OceanCurrent": [
        {},
        {"profile_y": "fast1", "profile_z": "fast2", "Vc_profile": "slow", "beta_c_profile": "sine",
         "wc_profile": "benchmark_fast"},
        {"profile_y": "sine", "bias_y": 0.1, "amplitude_y": 0.7, "omega_y": 3.0, "phase_y": 1.0, "profile_z": "none"},
        {"profile_y": "gauss_markov", "profile_z": "gauss_markov", "gm_sample_time": 0.013, "gm_limit": 0.2,
         "seed": 0, "Vc_profile": "gauss_markov", "beta_c_profile": "gauss_markov", "wc_profile": "gauss_markov"},
        {"profile_y": "gauss_markov", "seed": 2 ** 31 - 1, "gm_std": 0.5, "gm_time_constant": 0.7,
         "gm_sample_time": 0.004},
    ],
    "AuvSensors": [
        {},
        {"v_noise_std": 0.01, "v_bias_walk": 0.003, "v_latency": 3, "v_sample_period": 0.02, "r_resolution": 0.01,
         "r_bias_0": 0.002, "psi_latency": 7, "q_bias_walk": 0.1, "q_noise_std": 0.2, "q_resolution": 0.05,
         "theta_sample_period": 0.01, "z_latency": 250, "z_bias_walk": 0.01, "seed": 2 ** 31 - 6},
    ],
    "SignDoSmc": [{}, {"gain_domain": "sigma", **LIMITED}, {"gain_domain": "printed", **BENCHMARK, "K1": 2.0},
                  {"integral_gain": 0.4, **LIMITED}, {"integral_gain": -0.3, **LIMITED, "anti_windup": False}],
    "UdeSmc": [{}, LIMITED, {**LIMITED, "anti_windup": False}, BENCHMARK, {"integral_gain": 0.5, **LIMITED},
               {"integral_gain": 0.5, **BENCHMARK}],
    "StaSmc": [{}, {"discretisation": "implicit"}, {"discretisation": "implicit", **LIMITED},
               {"gain_domain": "input", **LIMITED, "anti_windup": False}, {"gain_domain": "printed", **BENCHMARK},
               {"integral_gain": 0.3, "discretisation": "implicit", **LIMITED}, {"integral_gain": 0.2}],
}
H = 1e-2  # s


@pytest.fixture(scope="module")
def native(fmu_dir):
    return native_folder(fmu_dir)


def _bits(rows):
    return [struct.pack(f"{len(row)}d", *row) for row in rows]


def _description(path):
    with zipfile.ZipFile(path) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


@pytest.mark.parametrize("fmu", NATIVE)
def test_the_model_description_is_the_pythonfmu_ones_but_for_guid_tool_and_sources(fmu_dir, native, fmu):
    python, native_root = _description(fmu_dir / f"{fmu}.fmu"), _description(native / f"{fmu}.fmu")
    assert native_root.get("generationTool") == GENERATION_TOOL and native_root.get("guid") != python.get("guid")
    sources = native_root.find("CoSimulation").find("SourceFiles")
    with zipfile.ZipFile(native / f"{fmu}.fmu") as archive:
        assert {f"sources/{f.get('name')}" for f in sources} <= set(archive.namelist())
        assert f"binaries/linux64/{fmu}.so" in archive.namelist()
    native_root.find("CoSimulation").remove(sources)
    for root in (python, native_root):
        for attribute in ("guid", "generationTool"):
            del root.attrib[attribute]
        for element in root.iter():
            element.text = element.tail = None
    assert ET.tostring(native_root) == ET.tostring(python)


@pytest.mark.parametrize("fmu, case", [(fmu, i) for fmu in NATIVE if fmu in CASES for i in range(len(CASES[fmu]))])
def test_both_variants_give_the_same_outputs_bit_for_bit(fmu_dir, native, fmu, case):
    parameters = CASES[fmu][case]
    count = len(Driven(native / f"{fmu}.fmu").names("input"))
    inputs = recorded_inputs(count, 1500, seed=case) if count else [[]] * 1500
    python = run(fmu_dir / f"{fmu}.fmu", parameters, inputs, H, start=-0.05)
    native_rows = run(native / f"{fmu}.fmu", parameters, inputs, H, start=-0.05)
    assert len(python) == len(native_rows) == 1501
    assert _bits(native_rows) == _bits(python)


NPSAUV_CASES = [{}, {"variant": "mss2019"}, {"fin_saturation": True, "fin_limit": 0.1},
                {"fin_actuator": True, "fin_time_constant": 0.3}, {"uncertainty": 0.2, "uncertainty_seed": 5},
                {"internal_step": 0.004, "w_0": 0.1, "phi_0": 0.05, "theta_0": -0.1, "psi_0": 1.0},
                {"variant": "mss2019", "v_0": 0.2, "r_0": 0.05}]


@pytest.mark.parametrize("case", range(len(NPSAUV_CASES)))
def test_the_6dof_vehicle_gives_the_same_outputs_bit_for_bit(fmu_dir, native, case):
    """Fins within +-0.4 rad, the propeller around its trim 152.4 rad/s, a current of up to 0.8 m/s from any
    direction and a vertical flow, recorded; 8 s in steps of 0.01 s (one RK4 substep, or three)."""
    rng = random.Random(case)
    inputs = [[rng.uniform(-0.4, 0.4) for _ in range(5)] + [rng.uniform(140.0, 160.0), rng.uniform(0.0, 0.8),
                                                            rng.uniform(-math.pi, math.pi), rng.uniform(-0.05, 0.05)]
              for _ in range(800)]
    python = run(fmu_dir / "NpsAuv.fmu", NPSAUV_CASES[case], inputs, H)
    native_rows = run(native / "NpsAuv.fmu", NPSAUV_CASES[case], inputs, H)
    assert _bits(native_rows) == _bits(python)


def test_the_plant_follows_a_changing_step_size_bit_for_bit(fmu_dir, native):
    """Each new step size recomputes the zero-order-hold map (the pure-Python expm, mirrored)."""
    rng = random.Random(4)
    steps = [rng.choice((1e-4, 1e-3, 0.0137, 0.5, 3.0)) for _ in range(300)]
    commands = [rng.uniform(-1, 1) for _ in steps]
    rows = {}
    for variant, path in (("python", fmu_dir / "ThirdOrderPlant.fmu"), ("native", native / "ThirdOrderPlant.fmu")):
        driven = Driven(path, variant)
        driven.initialise()
        t, rows[variant] = 0.0, []
        for h, u in zip(steps, commands):
            driven.fmu.setReal([driven.vr("u"), driven.vr("d")], [u, 0.25])
            driven.fmu.doStep(t, h)
            t += h
            rows[variant].append(driven.outputs())
        driven.free()
    assert _bits(rows["native"]) == _bits(rows["python"])


@pytest.mark.parametrize("seed", [0, 1, 12345, 2 ** 31 - 1])
def test_the_gauss_markov_current_is_cpythons_gauss_stream(native, seed):
    """At t = n Ts the output is mean + c_n of c_0 = 0, c_{n+1} = clamp(a c_n + std sqrt(1 - a^2) w_n, +-limit),
    w_n the stream of random.Random(seed).gauss(0, 1) (CPython's Mersenne Twister and gauss, the second
    value of each pair cached), a = exp(-Ts / time_constant): computed here with CPython's own generator."""
    mean, std, time_constant, limit, sample_time = 0.1, 0.3, 2.0, 0.45, 1.0
    parameters = {"profile_y": "gauss_markov", "gm_mean": mean, "gm_std": std, "gm_time_constant": time_constant,
                  "gm_limit": limit, "gm_sample_time": sample_time, "seed": seed}
    rows = run(native / "OceanCurrent.fmu", parameters, [[]] * 500, h=sample_time)
    generator = random.Random(seed)
    a = math.exp(-sample_time / time_constant)
    gain = std * math.sqrt(1.0 - a * a)
    c, expected = 0.0, []
    for _ in range(501):
        expected.append(mean + c)
        c = min(limit, max(-limit, a * c + gain * generator.gauss(0.0, 1.0)))
    assert [row[0] for row in rows] == expected


def _native_systems(native):
    return sorted(path.stem for path in native.glob("*.ssp"))


def test_every_system_whose_fmus_all_are_native_has_a_native_variant(native):
    assert _native_systems(native) == sorted(NATIVE_SYSTEMS)
    assert len(NATIVE_SYSTEMS) == 62  # 6 benchmark, 13 AUV, 12 AUV with designed fins, 15 on the 6-DOF NpsAuv,
    # 16 on sensors (12 -fins and 4 npsauv-beam twins)


def _covering(systems):
    """Systems of which every family (benchmark, auv, auv -fins, npsauv) has each of its currents and each of its
    controllers in at least one: greedily, the system that adds most of what is not yet covered."""
    def parts(name):
        family, current, *rest = name.split("-")
        return {(family, rest[-1] == "fins", "current", current), (family, rest[-1] == "fins", "controller", rest[0])}
    missing, chosen = set().union(*(parts(name) for name in systems)), []
    while missing:
        best = max(sorted(systems), key=lambda name: len(parts(name) & missing))
        chosen.append(best)
        missing -= parts(best)
    return tuple(sorted(chosen))


COVERING = _covering(NATIVE_SYSTEMS)  # the systems run through the AUV's depth step
DEPTH_STEP = 1.0  # s: the covering systems' depth step, moved from the references' 10 s (a start value)
THROUGH_THE_STEP = 3.0  # s: their horizon, the step and 2 s of its transient
EVERY_SYSTEM = 0.3  # s: every other system's horizon, 300 steps (the benchmark 3000): its wiring and parameters


def test_the_covering_systems_hold_every_current_and_controller_of_each_family():
    for family in ("benchmark", "auv", "npsauv"):
        members = [name for name in NATIVE_SYSTEMS if name.startswith(family + "-")]
        for index in (1, 2):
            assert {name.split("-")[index] for name in members} == \
                {name.split("-")[index] for name in COVERING if name.startswith(family + "-")}


@pytest.mark.parametrize("system", NATIVE_SYSTEMS)
def test_every_native_system_gives_every_column_bit_for_bit(fmu_dir, native, system):
    """EVERY_SYSTEM of the benchmark at 1e-4 and of every AUV system at 1e-3, and for the systems of COVERING,
    which hold every current and every controller of each family, 3 s with the reference's depth step at 1 s
    instead of 10 s (the same start value set in both): every system's wiring and parameters, and every model
    through the step's transient."""
    stop, edits = EVERY_SYSTEM, None
    if system in COVERING and not system.startswith("benchmark"):
        stop, edits = THROUGH_THE_STEP, Edits(set={"reference.depth_start_time": DEPTH_STEP})
    python = simulate(fmu_dir / f"{system}.ssp", stop_time=stop, edits=edits)
    native_table = simulate(native / f"{system}.ssp", stop_time=stop, edits=edits)
    assert python.dtype.names == native_table.dtype.names and len(python) in (301, 3001)
    if edits:  # the depth reference steps inside the horizon
        depth = python["reference.z_r"]
        assert depth[round(DEPTH_STEP / 1e-3)] == 0.0 and depth[-1] != 0.0
    for column in python.dtype.names:
        assert np.array_equal(python[column].view(np.uint64), native_table[column].view(np.uint64)), column


def test_a_native_system_is_the_same_archive_with_the_native_fmus(fmu_dir, native):
    """Every entry of the pythonfmu archive is in the native one, byte for byte (SSD, parameter values, plot
    description), but the FMUs, which are the native FMUs' files."""
    for system in _native_systems(native):
        with zipfile.ZipFile(fmu_dir / f"{system}.ssp") as python, zipfile.ZipFile(native / f"{system}.ssp") as ours:
            assert python.namelist() == ours.namelist()
            for name in python.namelist():
                if name.endswith(".fmu"):
                    assert ours.read(name) == (native / Path(name).name).read_bytes(), name
                else:
                    assert ours.read(name) == python.read(name), name
