"""The FMUs and .ssp archives in other FMI importers: libcosim, Ecos and a plain C host.

fmpy's FMU2Slave is the reference importer. Every FMU is driven by the same
recorded input sequence (inputs changing at every step) in each importer and
must give the same outputs. The .ssp archives run unchanged in libcosim and
Ecos and are compared with the project's master under the same coupling scheme.
A mixed system (one of our controllers and a plant FMU built here from an
independent script) is checked against an independent solution of the
sampled loop.

libcosim and Ecos run in child processes (auv_cosim.importers.drivers.run_isolated), so a
crash of a native importer fails a test instead of killing pytest.
"""
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from lxml import etree
from pythonfmu import FmuBuilder

from auv_cosim.vehicle import paper_gains as paper
from auv_cosim.plant_fmu.third_order_plant import model as third_order
from auv_cosim.plant_fmu.reference import model as reference
from auv_cosim.plant_fmu.auv_sensors.model import CHANNEL_NAMES
from auv_cosim.importers import drivers as importers
from auv_cosim.master import simulate
from auv_cosim.ssp.scenarios import OBSERVER_PARAMETERS, plane_parameters
from auv_cosim.ssp.writer import NAMESPACES, OSP_ANNOTATION, PARAMETER_SET
from tests.native_support import native_folder

ROOT = Path(__file__).resolve().parent.parent
C_HOST_SOURCE = ROOT / "tests" / "c_host" / "fmi2_host.c"

H = 1e-3
STEPS = 300
TIMES = np.arange(STEPS) * H


def _accumulated_times():
    """Ecos' communication points: t_k+1 = t_k + h by floating-point addition (not k h)."""
    times, t = [], 0.0
    for _ in range(STEPS):
        times.append(t)
        t += H
    return np.array(times)


ECOS_TIMES = _accumulated_times()
# Same FMU code, same inputs: what may differ is only how an importer represents
# time and the step. libcosim counts integer nanoseconds and converts them to
# double (measured: <= 1e-15 relative, 2e-13 on the Reference FMU's steep
# derivative outputs). Ecos accumulates t += h (0.3 + 2e-16 after
# 300 steps): it is compared with fmpy run at the same accumulated times, and
# then matches bit for bit.
TOLERANCE = 1e-12  # on |a - b| / max(1, |reference|)

BENCHMARK_PLANE = dict(plane_parameters(third_order.A, third_order.B, paper.SURFACE_BENCHMARK))
CONTROLLER_INPUTS = ("x1", "x2", "x3", "x_r1", "x_r2", "x_r3", "dx_r1", "dx_r2", "dx_r3")
CONTROLLER_OUTPUTS = ("u", "u_eq", "u_n", "sigma", "e_hat")


def _controller_inputs():
    """A deterministic synthetic sequence: smooth x with a fast ripple and a switching part."""
    t = TIMES
    return np.column_stack([
        np.cos(3 * t) + 0.01 * np.sin(97 * t), -3 * np.sin(3 * t), -9 * np.cos(3 * t) + 0.2 * np.sign(np.sin(40 * t)),
        0.2 * np.sin(t), 0.2 * np.cos(t), -0.2 * np.sin(t), 0.2 * np.cos(t), -0.2 * np.sin(t), -0.2 * np.cos(t)])


def _controller(key):
    return dict(BENCHMARK_PLANE, **dict(OBSERVER_PARAMETERS["benchmark"][key])), CONTROLLER_INPUTS, \
        _controller_inputs(), CONTROLLER_OUTPUTS


# FMU -> (parameters, inputs, input values (STEPS x inputs), outputs)
RUNS = {
    "SignDoSmc": _controller("signdo"),
    "UdeSmc": _controller("ude"),
    "StaSmc": _controller("sta"),
    "ThirdOrderPlant": ({"x1_0": 1.0, "x2_0": 0.5, "x3_0": -0.2}, ("u", "d"),
                        np.column_stack([np.sin(5 * TIMES), 0.5 * np.cos(2 * TIMES)]), ("x1", "x2", "x3", "e")),
    "AuvPlant": ({"uncertainty": 0.2, "v_0": 0.01, "psi_0": 0.1, "z_0": -1.0, "fin_saturation": True},
                 ("delta_r", "delta_s", "d_y", "d_z"),
                 np.column_stack([0.5 * np.sin(5 * TIMES), -0.3 * np.cos(4 * TIMES), 0.1 + 0 * TIMES,
                                  0.5 * np.sin(TIMES)]),
                 ("v", "r", "psi", "q", "theta", "z", "e_y", "e_z", "delta_r_applied", "delta_s_applied")),
    "OceanCurrent": ({"profile_y": "fast1", "profile_z": "gauss_markov", "gm_sample_time": 0.01, "seed": 7},
                     (), np.zeros((STEPS, 0)), ("d_y", "d_z")),
    # depth switches off the communication grid: a switch exactly at a grid time
    # would move by one step under Ecos' accumulated time (0.05 + 4e-17)
    "Reference": ({"heading_mode": "sine", "heading_omega": 3.0, "depth_mode": "steps", "depth_start_time": 0.0505,
                   "depth_period": 0.1, "depth_tau": 0.05}, (),
                  np.zeros((STEPS, 0)), ("psi_r", "r_r", "dr_r", "z_r", "theta_r", "q_r", "dq_r", "dz_r")),
    # every channel sampled at every step (Ecos' accumulated steps differ from H by ulps: taken as H)
    "AuvSensors": ({**{f"{name}_sample_period": H for name in CHANNEL_NAMES}, "psi_noise_std": 0.01,
                    "z_bias_walk": 0.05, "r_resolution": 1e-4, "v_latency": 2, "seed": 3}, CHANNEL_NAMES,
                   np.column_stack([np.sin(5.0 * (i + 1) * TIMES) for i in range(6)]),
                   tuple(f"{name}_m" for name in CHANNEL_NAMES)),
}


def _run_arguments(fmu_dir, name, times=TIMES):
    parameters, inputs, values, outputs = RUNS[name]
    return {"fmu_path": str(fmu_dir / f"{name}.fmu"), "parameters": parameters, "inputs": list(inputs),
            "input_rows": np.column_stack([times, values]), "outputs": list(outputs), "step": H}


def _assert_close(actual, reference, what):
    actual, reference = np.asarray(actual), np.asarray(reference)
    assert actual.shape == reference.shape, f"{what}: shape {actual.shape} != {reference.shape}"
    error = np.abs(actual - reference) / np.maximum(1.0, np.abs(reference))
    worst = np.unravel_index(np.argmax(error), error.shape)
    assert error.max() <= TOLERANCE, f"{what}: relative difference {error.max():.3g} at row/column {worst}"


@pytest.fixture(scope="module")
def reference_runs(fmu_dir):
    return {name: importers.run_fmu_fmpy(**_run_arguments(fmu_dir, name)) for name in RUNS}


@pytest.fixture(scope="module")
def reference_runs_ecos_times(fmu_dir):
    return {name: importers.run_fmu_fmpy(**_run_arguments(fmu_dir, name, ECOS_TIMES)) for name in RUNS}


def _isolated_runs(tool, fmu_dir):
    names = list(RUNS)
    results = importers.run_isolated(importers.run_fmus, tool, [_run_arguments(fmu_dir, n) for n in names])
    return dict(zip(names, results))


@pytest.fixture(scope="module")
def libcosim_runs(fmu_dir):
    return _isolated_runs("libcosim", fmu_dir)


@pytest.fixture(scope="module")
def ecos_runs(fmu_dir):
    return _isolated_runs("ecos", fmu_dir)


def test_inputs_change_every_step(fmu_dir, reference_runs):
    """The comparisons below catch an importer that applies the inputs one step late, or never: the inputs
    change at every step, so do the outputs each FMU records, and the same FMU run with its inputs one step
    late or never set leaves the reference run by far more than TOLERANCE."""
    for name, (_, inputs, values, _) in RUNS.items():
        recorded = reference_runs[name]
        assert np.all(np.any(np.diff(recorded, axis=0) != 0.0, axis=1)), f"{name}: an output row repeats"
        if not inputs:
            continue
        assert np.all(np.any(np.diff(values, axis=0) != 0.0, axis=1)), name
        arguments = _run_arguments(fmu_dir, name)
        late = np.column_stack([TIMES, np.vstack([values[:1], values[:-1]])])  # step k gets the inputs of k - 1
        for what, changed in (("one step late", {"input_rows": late}),
                              ("never", {"inputs": [], "input_rows": TIMES[:, None]})):
            result = importers.run_fmu_fmpy(**dict(arguments, **changed))
            difference = np.abs(result - recorded) / np.maximum(1.0, np.abs(recorded))
            assert difference.max() > 1e6 * TOLERANCE, f"{name}: inputs applied {what} give the same outputs"


@pytest.mark.parametrize("name", RUNS)
def test_libcosim_matches_fmpy(name, reference_runs, libcosim_runs):
    # libcosim initialises inside its first step: its rows start after step 1
    _assert_close(libcosim_runs[name], reference_runs[name][1:], f"libcosim {name}")


@pytest.mark.parametrize("name", RUNS)
def test_ecos_matches_fmpy(name, reference_runs_ecos_times, ecos_runs):
    _assert_close(ecos_runs[name], reference_runs_ecos_times[name], f"Ecos {name}")


def test_reference_runs_are_not_trivial(reference_runs):
    """The comparisons above would pass for constant outputs: make sure every output moves."""
    for name, result in reference_runs.items():
        moving = np.ptp(result, axis=0) > 0.0
        assert moving.all(), f"{name}: outputs {np.array(RUNS[name][3])[~moving]} never change"


# -- the C host ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    """tests/c_host/fmi2_host.c compiled with the system C compiler and fmpy's FMI 2.0 headers."""
    compiler = shutil.which("gcc") or shutil.which("cc")
    assert compiler, "no C compiler (gcc or cc): needed for the C host"
    import fmpy

    output = tmp_path_factory.mktemp("c_host") / "fmi2_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    build = subprocess.run([compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(headers),
                            "-o", str(output), str(C_HOST_SOURCE), "-ldl"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    return output


def _c_host_command(host, unzipped, fmu_path, parameters, inputs, outputs, input_file, step=H):
    description = read_model_description(str(fmu_path))
    variables = {v.name: v for v in description.modelVariables}
    command = [str(host), "-d", str(unzipped), "-m", description.coSimulation.modelIdentifier,
               "-g", description.guid, "-h", repr(step), "-n", Path(fmu_path).stem, "-f", str(input_file)]
    for name, value in parameters.items():
        variable = variables[name]
        kind = {"Real": "r", "Integer": "i", "Boolean": "b", "String": "s"}[variable.type]
        text = repr(float(value)) if kind == "r" else str(int(value)) if kind in "ib" else str(value)
        command += ["-p", f"{kind}:{variable.valueReference}={text}"]
    if inputs:
        command += ["-i", ",".join(str(variables[n].valueReference) for n in inputs)]
    command += ["-o", ",".join(str(variables[n].valueReference) for n in outputs)]
    return command


def _run_c_host(host, fmu_path, parameters, inputs, input_rows, outputs, folder, environment):
    unzipped = Path(extract(str(fmu_path), unzipdir=str(folder / Path(fmu_path).stem)))
    input_file = folder / f"{Path(fmu_path).stem}_inputs.txt"
    input_file.write_text("".join(" ".join(repr(float(v)) for v in row) + "\n" for row in input_rows))
    command = _c_host_command(host, unzipped, fmu_path, parameters, inputs, outputs, input_file)
    return subprocess.run(command, capture_output=True, text=True, env=environment, timeout=120)


@pytest.mark.parametrize("name", RUNS)
def test_c_host_matches_fmpy(name, c_host, fmu_dir, reference_runs, tmp_path):
    arguments = _run_arguments(fmu_dir, name)
    run = _run_c_host(c_host, arguments["fmu_path"], arguments["parameters"], arguments["inputs"],
                      arguments["input_rows"], arguments["outputs"], tmp_path, importers.native_host_environment())
    assert run.returncode == 0, f"C host failed ({run.returncode}): {run.stderr}"
    table = np.array([[float(v) for v in line.split()] for line in run.stdout.splitlines()])
    assert table.shape == (STEPS + 1, 1 + len(RUNS[name][3]))
    np.testing.assert_allclose(table[:, 0], np.concatenate([[0.0], TIMES + H]), rtol=0, atol=1e-15)
    _assert_close(table[:, 1:], reference_runs[name], f"C host {name}")


def test_c_host_reports_a_bad_parameter_as_fmi2error(c_host, fmu_dir, tmp_path):
    arguments = _run_arguments(fmu_dir, "UdeSmc")
    parameters = dict(arguments["parameters"], tau=-1.0)
    run = _run_c_host(c_host, arguments["fmu_path"], parameters, arguments["inputs"], arguments["input_rows"],
                      arguments["outputs"], tmp_path, importers.native_host_environment())
    assert run.returncode == 1, f"exit code {run.returncode} (negative: killed by a signal)\n{run.stderr}"
    assert "fmi2ExitInitializationMode returned fmi2Error" in run.stderr
    assert "[fmi2Error]" in run.stderr and "tau = -1.0 must be positive" in run.stderr
    assert run.stdout == ""


def test_c_host_without_libpython_fails_cleanly(c_host, fmu_dir, tmp_path):
    """Without LD_PRELOAD the FMU's library cannot resolve the Python C API: a clear error, no crash."""
    arguments = _run_arguments(fmu_dir, "ThirdOrderPlant")
    environment = importers.native_host_environment()
    del environment["LD_PRELOAD"]
    run = _run_c_host(c_host, arguments["fmu_path"], arguments["parameters"], arguments["inputs"],
                      arguments["input_rows"], arguments["outputs"], tmp_path, environment)
    assert run.returncode == 1, run.stderr
    assert "undefined symbol" in run.stderr and "fmi2Instantiate failed" in run.stderr


# -- .ssp archives in libcosim and Ecos -------------------------------------------------
# Both tools step every FMU from the outputs of the previous communication point
# (fixed-step Jacobi), so they are compared with the project's master run with
# coupling="jacobi". They initialise alike, and unlike the master: outputs read
# during initialization mode are propagated to the inputs, then all FMUs exit
# initialization mode (libcosim: in parallel), then the outputs are propagated
# once more. A controller computes its first output when it exits initialization
# mode, so under libcosim and Ecos it sees the other FMUs' outputs as they read in
# initialization mode (for pythonfmu slaves: their start values), under the master
# the outputs after initialisation of the components before it.
SSP_STOP = 1.5  # s: the runs of the archives below; at 1.0 s, `ecos simulate` stops a step short (its last row is t = 0.999)
SSP_STEP = 1e-3


def _ssp_runs(path, names):
    """Trajectories of names from the master (both couplings), libcosim and Ecos; rows at t = h .. stop."""
    runs = {coupling: simulate(path, stop_time=SSP_STOP, step=SSP_STEP, coupling=coupling, outputs=names)[1:]
            for coupling in ("jacobi", "gauss-seidel")}
    runs["libcosim"] = importers.run_isolated(importers.run_ssp_libcosim, str(path), SSP_STOP, SSP_STEP, names)
    runs["ecos"] = importers.run_isolated(importers.run_ssp_ecos, str(path), SSP_STOP, SSP_STEP, names)
    return runs


def _max_difference(a, b, name):
    return float(np.max(np.abs(a[name] - b[name])))


def _rms_difference(a, b, name):
    return float(np.sqrt(np.mean((a[name] - b[name]) ** 2)))


BENCHMARK_STATES = ("plant.x1", "plant.x2", "plant.x3")


@pytest.fixture(scope="module")
def benchmark_runs(fmu_dir):
    return _ssp_runs(fmu_dir / "benchmark-slow-sta.ssp", list(BENCHMARK_STATES) + ["controller.u"])


@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
def test_benchmark_archive_in_tool_equals_master_jacobi(benchmark_runs, tool):
    ours, theirs = benchmark_runs["jacobi"], benchmark_runs[tool]
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-12)
    # The benchmark's initial outputs equal the FMUs' start values (x0 = [1 1 1], d(0) = 0),
    # so both initialisations agree and only rounding differs: measured <= 3e-15 on
    # the states, <= 3e-13 on u (|u| ~ 10; STA's sqrt|sigma| is steep near sigma = 0).
    for name in BENCHMARK_STATES:
        assert _max_difference(theirs, ours, name) <= 1e-12, name
        assert abs(theirs[name][-1] - ours[name][-1]) <= 1e-12, name
    assert _max_difference(theirs, ours, "controller.u") <= 1e-10


@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
def test_benchmark_archive_in_tool_is_not_gauss_seidel(benchmark_runs, tool):
    """The comparison can tell the schemes apart: the one-step loop delay of Jacobi is visible."""
    assert _rms_difference(benchmark_runs[tool], benchmark_runs["gauss-seidel"], "plant.x1") > 1e-4


def test_benchmark_archive_in_ecos_command_line(benchmark_runs, fmu_dir, tmp_path):
    """A non-Python host running the whole archive: `ecos simulate` (LD_PRELOAD, PYTHONHOME, PYTHONPATH)."""
    names = list(BENCHMARK_STATES) + ["controller.u"]
    theirs = importers.run_ssp_ecos_cli(fmu_dir / "benchmark-slow-sta.ssp", SSP_STOP, SSP_STEP, names, tmp_path)
    ours = benchmark_runs["jacobi"]
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-12)
    for name in names:  # its CSV holds 6 decimals: half a unit of the last one, plus rounding
        assert _max_difference(theirs, ours, name) <= 5e-7 + 1e-12, name


AUV_STEERING = ("plant.v", "plant.r", "plant.psi", "steering.u")
AUV_DIVING = ("plant.q", "plant.theta", "plant.z", "diving.u")
AUV_SYSTEM = "auv-slow-sta"


@pytest.fixture(scope="module")
def auv_runs(fmu_dir):
    return _ssp_runs(fmu_dir / f"{AUV_SYSTEM}.ssp", list(AUV_STEERING + AUV_DIVING))


def test_auv_archive_libcosim_equals_ecos(auv_runs):
    """Same scheme, same initialisation: libcosim and Ecos agree on every trajectory."""
    for name in AUV_STEERING + AUV_DIVING:
        tolerance = 1e-10 if name.endswith(".u") else 1e-12  # measured 4e-12 on u (|u| ~ 30), 2e-14 on states
        assert _max_difference(auv_runs["libcosim"], auv_runs["ecos"], name) <= tolerance, name


@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
def test_auv_archive_in_tool_against_master_jacobi(auv_runs, tool):
    """The tools propagate outputs read in initialisation mode and then leave it all at
    once; the master leaves it component by component. The FMUs compute their outputs
    in initialisation mode from what is set so far, so both start alike (the heading
    reference's r_r(0) = 0.05 rad/s included) and differ by rounding only (measured
    2e-14 on states, 2e-11 on u, |u| ~ 30)."""
    ours, theirs = auv_runs["jacobi"], auv_runs[tool]
    assert np.ptp(ours["plant.psi"]) > 1e-4 and np.ptp(ours["steering.u"]) > 1.0  # both planes move
    for name in AUV_STEERING + AUV_DIVING:
        tolerance = 1e-10 if name.endswith(".u") else 1e-12
        assert _max_difference(theirs, ours, name) <= tolerance, name



def test_a_switch_on_an_accumulated_time_is_not_a_step_late():
    """Ecos' communication points are accumulated (its fixed_step_algorithm returns currentTime + stepSize): the
    10000th is 10 - 1e-13. The depth step at 10 s must be there at that point as at 10.0, the master's."""
    accumulated = 0.0
    for _ in range(10000):
        accumulated += 1e-3
    assert accumulated < 10.0
    signal = reference.Signal("steps_limited", amplitude=1.0, start_time=10.0, period=20.0, rate_limit=0.1,
                              acceleration_limit=0.1, jerk_time=1.0)
    assert signal.switches(accumulated, 0.0) == signal.switches(10.0, 0.0) == (1, [(1.0, 0.0)])


def test_auv_archive_in_ecos_over_the_whole_run(fmu_dir):
    """The native variant of the AUV system, 100 s in Ecos and in our master (Jacobi): the depth steps at 10, 50
    and 90 s, which Ecos' accumulated t reaches 1e-13 s and 3e-11 s early and 7e-11 s late, come at the same step. Measured:
    3e-11 on the states, 2e-9 on u (|u| ~ 30); with the step one step late, diving.u differed by 64 rad."""
    path = str(native_folder(fmu_dir) / f"{AUV_SYSTEM}.ssp")
    names = list(AUV_STEERING + AUV_DIVING) + ["reference.z_r"]
    ours = simulate(path, step=SSP_STEP, coupling="jacobi", outputs=names)[1:]
    theirs = importers.run_isolated(importers.run_ssp_ecos, path, 100.0, SSP_STEP, names)
    assert len(theirs) == len(ours) == 100000
    for name in names:
        tolerance = 1e-8 if name.endswith(".u") else 1e-10
        assert _max_difference(theirs, ours, name) <= tolerance, name

# -- a mixed system: our controller, a plant FMU from an independent script ------------
# The plant is written here from eq. (32) alone (x1' = x2, x2' = x3, x3' = u + d)
# and built by pythonfmu directly (no project build, no status shim), under a
# module name no other FMU uses. Its step is the closed form of the chain of
# integrators with u + d held. Its parameters set its outputs at once, so its
# outputs in initialization mode are the initial state (as FMI expects), and
# libcosim's initialisation then agrees with the master's.
INDEPENDENT_PLANT = '''
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class IndependentTripleIntegrator(Fmi2Slave):
    description = "x1' = x2, x2' = x3, x3' = u + d; exact for u and d held over the step"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x = [0.5, -0.2, 0.1]
        self.u = 0.0
        self.d = 0.0
        for i in range(3):
            self.register_variable(Real(
                f"x{i + 1}_0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                initial=Fmi2Initial.exact, getter=lambda i=i: self.x[i],
                setter=lambda value, i=i: self.x.__setitem__(i, value)))
        self.register_variable(Real("d", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    initial=Fmi2Initial.exact))
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for i in range(3):
            self.register_variable(Real(
                f"x{i + 1}", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.exact, getter=lambda i=i: self.x[i]))

    def do_step(self, current_time, step_size):
        h, w = step_size, self.u + self.d
        x1, x2, x3 = self.x
        self.x = [x1 + h * x2 + h * h / 2 * x3 + h ** 3 / 6 * w, x2 + h * x3 + h * h / 2 * w, x3 + h * w]
        return True
'''
MIXED_X0 = (0.5, -0.2, 0.1)
MIXED_D = 0.4
MIXED_STOP = 6.0
MIXED_NAMES = ["plant.x1", "plant.x2", "plant.x3", "controller.u", "controller.e_hat"]


def _ssd_component(elements, name, fmu_path, parameters):
    ssd, ssc, ssv = (f"{{{NAMESPACES[p]}}}" for p in ("ssd", "ssc", "ssv"))
    component = etree.SubElement(elements, f"{ssd}Component", name=name, source=f"resources/{fmu_path.name}")
    connectors = etree.SubElement(component, f"{ssd}Connectors")
    for variable in read_model_description(str(fmu_path)).modelVariables:
        if variable.causality in ("input", "output", "parameter"):
            connector = etree.SubElement(connectors, f"{ssd}Connector", name=variable.name, kind=variable.causality)
            etree.SubElement(connector, f"{ssc}{variable.type}")
    if parameters:
        binding = etree.SubElement(etree.SubElement(component, f"{ssd}ParameterBindings"), f"{ssd}ParameterBinding")
        parameter_set = etree.SubElement(etree.SubElement(binding, f"{ssd}ParameterValues"), f"{ssv}ParameterSet",
                                         version="1.0", name=PARAMETER_SET)
        values = etree.SubElement(parameter_set, f"{ssv}Parameters")
        for parameter, value in parameters.items():
            kind = "String" if isinstance(value, str) else "Real"
            etree.SubElement(etree.SubElement(values, f"{ssv}Parameter", name=parameter), f"{ssv}{kind}",
                             value=value if kind == "String" else repr(float(value)))


def _write_mixed_ssp(path, plant_fmu, controller_fmu, controller_parameters):
    ssd = f"{{{NAMESPACES['ssd']}}}"
    root = etree.Element(f"{ssd}SystemStructureDescription", nsmap=NAMESPACES, name="mixed", version="1.0")
    system = etree.SubElement(root, f"{ssd}System", name="mixed")
    elements = etree.SubElement(system, f"{ssd}Elements")
    _ssd_component(elements, "plant", plant_fmu,
                   dict({f"x{i + 1}_0": x for i, x in enumerate(MIXED_X0)}, d=MIXED_D))
    _ssd_component(elements, "controller", controller_fmu, controller_parameters)
    connections = etree.SubElement(system, f"{ssd}Connections")
    for start, start_connector, end, end_connector in [("plant", x, "controller", x) for x in ("x1", "x2", "x3")] + \
            [("controller", "u", "plant", "u")]:
        etree.SubElement(connections, f"{ssd}Connection", startElement=start, startConnector=start_connector,
                         endElement=end, endConnector=end_connector)
    experiment = etree.SubElement(root, f"{ssd}DefaultExperiment", startTime="0.0", stopTime=repr(MIXED_STOP))
    annotation = etree.SubElement(etree.SubElement(experiment, f"{ssd}Annotations"),
                                  f"{{{NAMESPACES['ssc']}}}Annotation", type=OSP_ANNOTATION)
    etree.SubElement(etree.SubElement(annotation, f"{{{NAMESPACES['osp']}}}Algorithm"),
                     f"{{{NAMESPACES['osp']}}}FixedStepAlgorithm", baseStepSize=repr(SSP_STEP))
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", etree.tostring(root, xml_declaration=True, encoding="UTF-8"))
        archive.write(plant_fmu, f"resources/{plant_fmu.name}")
        archive.write(controller_fmu, f"resources/{controller_fmu.name}")
    return path


def _independent_loop(coupling, steps):
    """The sampled loop of UDE-SMC (16), (26) on the integrator chain, from the equations alone.

    Plant: x_n+1 = Phi x_n + Gamma (u + d), the closed form of the chain.
    Controller, sampled at each communication point on the state it is given:
    sigma = S x, u = -(S A x + K sigma)/(S B) - (sigma + K2 I)/(S B tau),
    I advanced by explicit Euler on the previous sample. Gauss-Seidel: the
    controller samples x_n+1 after the plant's step; Jacobi: it samples x_n.
    Returns rows (x1, x2, x3, u, e_hat) at t = 0, h, ..., steps h.
    """
    h, s = SSP_STEP, paper.SURFACE_BENCHMARK
    k, k2, tau = paper.K, paper.K2, paper.TAU
    phi = np.array([[1.0, h, h * h / 2], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    gamma = np.array([h ** 3 / 6, h * h / 2, h])
    sb = s[2]

    def control(x, integral):
        sigma = s[0] * x[0] + s[1] * x[1] + s[2] * x[2]
        u_n = -(sigma + k2 * integral) / (sb * tau)
        return sigma, -(s[0] * x[1] + s[1] * x[2] + k * sigma) / sb + u_n, -u_n

    x = np.array(MIXED_X0)
    integral = 0.0
    sigma, u, e_hat = control(x, integral)
    rows = [(*x, u, e_hat)]
    for _ in range(steps):
        x_next = phi @ x + gamma * (u + MIXED_D)
        integral += h * sigma
        sigma, u, e_hat = control(x_next if coupling == "gauss-seidel" else x, integral)
        x = x_next
        rows.append((*x, u, e_hat))
    return np.array(rows)


@pytest.fixture(scope="module")
def mixed_ssp(fmu_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp("mixed")
    script = folder / "independent_triple_integrator_plant.py"
    script.write_text(INDEPENDENT_PLANT)
    plant = Path(FmuBuilder.build_FMU(script, dest=folder, needsExecutionTool=False))
    parameters = dict(BENCHMARK_PLANE, **dict(OBSERVER_PARAMETERS["benchmark"]["ude"]))
    return _write_mixed_ssp(folder / "mixed.ssp", plant, fmu_dir / "UdeSmc.fmu", parameters)


@pytest.fixture(scope="module")
def mixed_runs(mixed_ssp):
    runs = {coupling: simulate(mixed_ssp, coupling=coupling, outputs=MIXED_NAMES)
            for coupling in ("gauss-seidel", "jacobi")}
    runs["libcosim"] = importers.run_isolated(importers.run_ssp_libcosim, str(mixed_ssp), MIXED_STOP, SSP_STEP,
                                              MIXED_NAMES)
    runs["ecos"] = importers.run_isolated(importers.run_ssp_ecos, str(mixed_ssp), MIXED_STOP, SSP_STEP,
                                          MIXED_NAMES)
    return runs


def _table(run, names):
    return np.column_stack([run[name] for name in names])


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_mixed_system_master_matches_independent_loop(mixed_runs, coupling):
    steps = round(MIXED_STOP / SSP_STEP)
    expected = _independent_loop(coupling, steps)
    # rounding only (other order of operations) over 6000 steps of a stable loop: measured <= 8e-15
    np.testing.assert_allclose(_table(mixed_runs[coupling], MIXED_NAMES), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
def test_mixed_system_in_tool_matches_master_and_independent_loop(mixed_runs, tool):
    steps = round(MIXED_STOP / SSP_STEP)
    theirs = _table(mixed_runs[tool], MIXED_NAMES)
    np.testing.assert_allclose(theirs, _table(mixed_runs["jacobi"], MIXED_NAMES)[1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(theirs, _independent_loop("jacobi", steps)[1:], rtol=0, atol=1e-12)


def test_mixed_system_physics(mixed_runs):
    """UDE estimates the constant matched disturbance and the state goes to rest."""
    final = mixed_runs["gauss-seidel"][-1]
    assert abs(final["controller.e_hat"] - MIXED_D) < 1e-5
    assert max(abs(final[name]) for name in ("plant.x1", "plant.x2", "plant.x3")) < 1e-3
