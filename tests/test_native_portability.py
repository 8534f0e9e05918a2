"""The native FMUs outside Python: valid for fmpy's validator, loaded by a plain C host with no libpython in the
process, and rebuilt from their own sources/ by fmpy's source-FMU build."""
import os
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import extract, read_model_description
from fmpy.build import build_platform_binary
from fmpy.validation import validate_fmu

from auv_cosim.builder.native import native_fmus
from tests.native_support import native_folder, recorded_inputs, run

ROOT = Path(__file__).resolve().parents[1]
C_HOST_SOURCE = ROOT / "tests" / "c_host" / "fmi2_host.c"
NATIVE = tuple(native_fmus())
H = 1e-3  # s
STEPS = 400


@pytest.fixture(scope="module")
def native(fmu_dir):
    return native_folder(fmu_dir)


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    """tests/c_host/fmi2_host.c, a plain C importer, compiled with fmpy's FMI 2.0 headers."""
    compiler = shutil.which("gcc") or shutil.which("cc")
    assert compiler, "no C compiler (gcc or cc): needed for the C host"
    output = tmp_path_factory.mktemp("native_c_host") / "fmi2_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    build = subprocess.run([compiler, "-std=c99", "-O2", "-I", str(headers), "-o", str(output), str(C_HOST_SOURCE),
                            "-ldl"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    return output


@pytest.mark.parametrize("fmu", NATIVE)
def test_native_fmus_pass_fmpys_validation(native, fmu):
    assert validate_fmu(str(native / f"{fmu}.fmu")) == []


@pytest.mark.parametrize("fmu", NATIVE)
def test_the_binary_needs_only_the_c_library_and_libm(native, fmu, tmp_path):
    with zipfile.ZipFile(native / f"{fmu}.fmu") as archive:
        binary = tmp_path / f"{fmu}.so"
        binary.write_bytes(archive.read(f"binaries/linux64/{fmu}.so"))
    dynamic = subprocess.run(["readelf", "-d", str(binary)], capture_output=True, text=True, check=True).stdout
    needed = sorted(line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "(NEEDED)" in line)
    assert needed == ["libc.so.6", "libm.so.6"]


def _c_host_run(host, fmu_path, folder, inputs):
    """The C host's output rows and the libraries the dynamic loader loaded into its process (LD_DEBUG=libs)."""
    description = read_model_description(str(fmu_path))
    unzipped = extract(str(fmu_path), unzipdir=str(folder / "unzipped"))
    variables = description.modelVariables
    input_vrs = [str(v.valueReference) for v in variables if v.causality == "input"]
    output_vrs = [str(v.valueReference) for v in variables if v.causality == "output"]
    input_file = folder / "inputs.txt"
    input_file.write_text("".join(" ".join(repr(float(v)) for v in [n * H, *row]) + "\n"
                                  for n, row in enumerate(inputs)))
    command = [str(host), "-d", unzipped, "-m", description.coSimulation.modelIdentifier, "-g", description.guid,
               "-h", repr(H), "-f", str(input_file), "-o", ",".join(output_vrs)]
    if input_vrs:
        command += ["-i", ",".join(input_vrs)]
    environment = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LD_DEBUG": "libs"}  # no Python anywhere
    result = subprocess.run(command, capture_output=True, text=True, env=environment, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    rows = [[float(v) for v in line.split()[1:]] for line in result.stdout.splitlines() if line.strip()]
    loaded = sorted({line.split("calling init:")[1].strip() for line in result.stderr.splitlines()
                     if "calling init:" in line})
    return rows, loaded


@pytest.mark.parametrize("fmu", NATIVE)
def test_a_plain_c_host_runs_the_native_fmu_with_no_libpython_in_its_process(native, c_host, fmu, tmp_path):
    """The C host (no Python, an environment without PYTHONHOME or LD_PRELOAD) loads the FMU: the dynamic
    loader loads the FMU's binary, libc and libm and nothing of Python, and the outputs are fmpy's, bit for
    bit."""
    path = native / f"{fmu}.fmu"
    count = len([v for v in read_model_description(str(path)).modelVariables if v.causality == "input"])
    inputs = recorded_inputs(count, STEPS, seed=8) if count else [[]] * STEPS
    rows, loaded = _c_host_run(c_host, path, tmp_path, inputs)
    assert any(library.endswith(f"{fmu}.so") for library in loaded), loaded
    assert not [library for library in loaded if "python" in library.lower()], loaded
    expected = run(path, (), inputs, H)
    assert [struct.pack(f"{len(r)}d", *r) for r in rows] == [struct.pack(f"{len(r)}d", *r) for r in expected]


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake (which fmpy's source build runs) is not installed")
@pytest.mark.parametrize("fmu", ["ThirdOrderPlant", "OceanCurrent", "StaSmc"])
def test_fmpy_rebuilds_the_binary_from_the_sources_and_it_gives_the_same_numbers(native, fmu, tmp_path):
    """fmpy.build.build_platform_binary (fmpy's compile_platform_binary of this fmpy version) reads
    sources/buildDescription.xml and compiles the sources with CMake: the rebuilt FMU gives the shipped
    binary's outputs bit for bit. CMake's release flags are -O3; libm is named as buildDescription.xml asks."""
    unzipped = tmp_path / "unzipped"
    extract(str(native / f"{fmu}.fmu"), unzipdir=str(unzipped))
    (unzipped / "binaries" / "linux64" / f"{fmu}.so").unlink()
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, tmp_path / "build", cmake_options={
        "CMAKE_C_FLAGS:STRING": "-ffp-contract=off", "CMAKE_SHARED_LINKER_FLAGS:STRING": "-lm"})
    assert (unzipped / "binaries" / "linux64" / f"{fmu}.so").is_file()
    rebuilt = tmp_path / f"{fmu}-rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as archive:
        for file in sorted(unzipped.rglob("*")):
            if file.is_file():
                archive.write(file, file.relative_to(unzipped).as_posix())
    parameters = {"profile_y": "gauss_markov", "gm_sample_time": 0.01} if fmu == "OceanCurrent" else {}
    count = len([v for v in read_model_description(str(rebuilt)).modelVariables if v.causality == "input"])
    inputs = recorded_inputs(count, STEPS, seed=6) if count else [[]] * STEPS
    assert run(rebuilt, parameters, inputs, H) == run(native / f"{fmu}.fmu", parameters, inputs, H)
