"""The FMI 3.0 FMUs (auv_cosim.builder.fmi3) in a plain C FMI 3.0 importer, tests/c_host/fmi3_host.c: our own code,
since the Reference-FMUs' fmusim cannot be built here (its sources are not on this machine, and building it would
need the network). The host loads binaries/x86_64-linux/<id>.so with dlopen in a process without Python, sets
start values in initialisation mode, steps with recorded inputs and reads the Float64 outputs: every output at
every step equals the FMI 2.0 native FMU's in fmpy (an independent importer of another standard) bit for bit."""
import os
import shutil
import struct
import subprocess
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

from auv_cosim.builder.native import native_fmus
from tests.native_support import recorded_inputs, run

ROOT = Path(__file__).resolve().parent.parent
HOST_SOURCE = ROOT / "tests" / "c_host" / "fmi3_host.c"
HEADERS = ROOT / "auv_cosim" / "fmi" / "c"  # the Modelica Association's FMI 3.0 headers
H = 1e-3  # s
STEPS = 300
# start values set through the FMI 3.0 setters in initialisation mode (Float64 and Boolean), per FMU
START_VALUES = {"StaSmc": {"K": 2.5, "u_saturation": True}, "ThirdOrderPlant": {"x1_0": 0.5}}
CODES = {"Float64": "r", "Int32": "i", "Boolean": "b", "String": "s"}


@pytest.fixture(scope="module")
def fmi3_host(tmp_path_factory):
    compiler = shutil.which("gcc") or shutil.which("cc")
    assert compiler, "no C compiler (gcc or cc): needed for the C host"
    output = tmp_path_factory.mktemp("fmi3_c_host") / "fmi3_host"
    build = subprocess.run([compiler, "-std=c99", "-O2", "-Wall", "-Werror", "-I", str(HEADERS), "-o", str(output),
                            str(HOST_SOURCE), "-ldl"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    return output


def _start_value(variable, value):
    text = str(int(value)) if variable.type in ("Boolean", "Int32") else repr(value)
    return f"{CODES[variable.type]}:{variable.valueReference}={text}"


def _host_run(host, fmu_path, folder, inputs, start_values):
    """The host's output rows (after initialisation, then after each step) and the libraries its process
    loaded (LD_DEBUG=libs)."""
    md = read_model_description(str(fmu_path))
    assert md.fmiVersion == "3.0"
    unzipped = extract(str(fmu_path), unzipdir=str(folder / "unzipped"))
    variables = {v.name: v for v in md.modelVariables}
    input_vrs = [str(v.valueReference) for v in md.modelVariables if v.causality == "input"]
    output_vrs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"]
    input_file = folder / "inputs.txt"
    input_file.write_text("".join(" ".join(repr(float(v)) for v in [n * H, *row]) + "\n"
                                  for n, row in enumerate(inputs)))
    command = [str(host), "-d", unzipped, "-m", md.coSimulation.modelIdentifier, "-g", md.guid, "-h", repr(H),
               "-f", str(input_file), "-o", ",".join(output_vrs)]
    command += ["-i", ",".join(input_vrs)] if input_vrs else []
    for name, value in start_values.items():
        command += ["-p", _start_value(variables[name], value)]
    environment = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LD_DEBUG": "libs"}  # no Python anywhere
    result = subprocess.run(command, capture_output=True, text=True, env=environment, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    rows = [[float(v) for v in line.split()[1:]] for line in result.stdout.splitlines() if line.strip()]
    loaded = {line.split("calling init:")[1].strip() for line in result.stderr.splitlines() if "calling init:" in line}
    return rows, loaded


def _bits(rows):
    return [struct.pack(f"{len(row)}d", *row) for row in rows]


@pytest.mark.parametrize("fmu", native_fmus())
def test_the_c_fmi3_host_gives_the_fmi2_native_fmus_numbers_bit_for_bit(fmi3_host, fmi3_fmu_dir, native_fmu_dir, fmu,
                                                                       tmp_path):
    fmi2 = native_fmu_dir / f"{fmu}.fmu"
    count = len([v for v in read_model_description(str(fmi2)).modelVariables if v.causality == "input"])
    inputs = recorded_inputs(count, STEPS, seed=11, scale=0.3) if count else [[]] * STEPS
    start_values = START_VALUES.get(fmu, {})
    rows, loaded = _host_run(fmi3_host, fmi3_fmu_dir / f"{fmu}.fmu", tmp_path, inputs, start_values)
    assert any(library.endswith(f"{fmu}.so") for library in loaded), loaded
    assert not [library for library in loaded if "python" in library.lower()], loaded
    expected = run(fmi2, start_values, inputs, H)
    assert len(rows) == len(expected) == STEPS + 1
    assert _bits(rows) == _bits(expected)
    assert any(row != rows[0] for row in rows), f"{fmu}: no output moves: the comparison would prove nothing"
    if start_values:  # the start values reached the model: the defaults give other numbers
        assert _bits(run(fmi2, {}, inputs, H)) != _bits(expected)
