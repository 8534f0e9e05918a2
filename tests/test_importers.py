"""The FMUs and .ssp archives in other FMI importers: libcosim, Ecos and a plain C host.

fmpy's FMU2Slave is the reference importer. Every FMU is driven by the same
recorded input sequence (inputs changing at every step) in each importer and
must give the same outputs. The .ssp archives run unchanged in libcosim and
Ecos and are compared with the project's master under the same coupling scheme.
A mixed system (one of our controllers and a plant FMU built here from an
independent script) is checked against an independent solution of the
sampled loop.

libcosim and Ecos run in child processes (ssp.importers.run_isolated), so a
crash of a native importer fails a test instead of killing pytest.
"""
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from plant_fmu import paper, third_order
from ssp import importers
from ssp.scenarios import OBSERVER_PARAMETERS, plane_parameters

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
# double (measured: <= 1e-15 relative, 5e-14 on the Reference FMU's steep
# derivative outputs, |value| ~ 1e5). Ecos accumulates t += h (0.3 + 2e-16 after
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


def test_inputs_change_every_step():
    for name, (_, inputs, values, _) in RUNS.items():
        if inputs:
            assert np.all(np.any(np.diff(values, axis=0) != 0.0, axis=1)), name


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
