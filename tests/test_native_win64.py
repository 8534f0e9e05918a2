"""The native FMUs' and the native system FMUs' win64 binaries (cross-compiled with mingw-w64), run under wine by
a plain Windows C host (tests/c_host/win64_host.c: LoadLibrary, no Python).

Skipped, with the reason, where mingw-w64 or wine is missing. The Windows C library's transcendental
functions (sin, exp, log, ...) are not glibc's, so the win64 numbers are compared with the Linux binary's
to 1e-12 (relative to max(1, |value|)), and are equal bit for bit where a model needs only arithmetic and
sqrt. A native system FMU's win64 binary loads its inner FMUs' DLLs with LoadLibrary (system_fmu.c): its
outputs are the linux64 native system FMU's, bit for bit where no inner FMU uses the functions that differ.
"""
import os
import re
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from auv_cosim.builder.native import WIN64_COMPILER, native_fmus, win64_compiler
from auv_cosim.builder.native_system_fmus import build_native_system_fmus
from tests.native_support import native_folder, recorded_inputs, run

WINE = shutil.which("wine64") or shutil.which("wine")
pytestmark = [
    pytest.mark.skipif(win64_compiler() is None, reason=f"{WIN64_COMPILER} (mingw-w64) is not installed: no win64 "
                       "binaries (apt-get install gcc-mingw-w64-x86-64)"),
    pytest.mark.skipif(WINE is None, reason="wine is not installed: the win64 binaries cannot run here "
                       "(apt-get install wine64)"),
]
H = 1e-2  # s
STEPS = 300
ARITHMETIC_ONLY = ("ThirdOrderPlant", "SignDoSmc", "UdeSmc", "StaSmc", "LqiController")  # +, -, *, /, sqrt

HOST_SOURCE = Path(__file__).resolve().parent / "c_host" / "win64_host.c"  # LoadLibrary, no dlopen


@pytest.fixture(scope="module")
def native(fmu_dir):
    return native_folder(fmu_dir)


@pytest.fixture(scope="module")
def windows(tmp_path_factory):
    """(the Windows host, the environment wine runs it in: its own prefix, no debug output)."""
    import fmpy

    folder = tmp_path_factory.mktemp("win64_host")
    host = folder / "host.exe"
    headers = os.path.join(os.path.dirname(fmpy.__file__), "c-code")
    subprocess.run([win64_compiler(), "-std=c99", "-O2", "-I", headers, "-o", str(host), str(HOST_SOURCE)],
                   check=True, capture_output=True, text=True)
    environment = {**os.environ, "WINEPREFIX": str(folder / "prefix"), "WINEDEBUG": "-all", "WINEDLLOVERRIDES":
                   "mscoree,mshtml="}
    return host, environment


@pytest.mark.parametrize("fmu", native_fmus())
def test_the_win64_binary_runs_under_wine_with_the_linux_numbers(native, windows, fmu, tmp_path):
    host, environment = windows
    path = native / f"{fmu}.fmu"
    with zipfile.ZipFile(path) as archive:
        dll = tmp_path / f"{fmu}.dll"
        dll.write_bytes(archive.read(f"binaries/win64/{fmu}.dll"))
    description = read_model_description(str(path))
    inputs = [v.valueReference for v in description.modelVariables if v.causality == "input"]
    outputs = [v.valueReference for v in description.modelVariables if v.causality == "output"]
    rows = recorded_inputs(len(inputs), STEPS, seed=3, scale=0.3) if inputs else [[]] * STEPS
    input_file = tmp_path / "inputs.txt"
    input_file.write_text("".join(" ".join(repr(v) for v in row) + "\n" for row in rows))
    command = [WINE, str(host), str(dll), description.guid, "", repr(H), str(STEPS), str(input_file), str(len(inputs)),
               *map(str, inputs), str(len(outputs)), *map(str, outputs)]
    done = subprocess.run(command, capture_output=True, text=True, env=environment, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    windows_rows = [[float(v) for v in line.split()] for line in done.stdout.splitlines() if line.strip()]
    linux_rows = run(path, (), rows, H)[1:]
    assert len(windows_rows) == len(linux_rows) == STEPS
    for windows_row, linux_row in zip(windows_rows, linux_rows):
        for a, b in zip(windows_row, linux_row):
            assert abs(a - b) <= 1e-12 * max(1.0, abs(b)), (fmu, a, b)
    if fmu in ARITHMETIC_ONLY:
        assert [struct.pack("d", v) for row in windows_rows for v in row] == \
            [struct.pack("d", v) for row in linux_rows for v in row]


# -- the native system FMU (auv_cosim/system_fmu/c/system_fmu.c): its win64 binary loads the inner FMUs' DLLs --
SYSTEMS = ("benchmark-fast-sta", "auv-fast2-sta-fins", "npsauv-gm-ude", "auv-fast2-lqi-sensors")
SYSTEM_STEPS = 200  # one wine process per system, 200 system steps
# the FMUs whose own win64 numbers differ from Linux's in the last bits (Windows' sin, cos, exp...); every other FMU
# gave the Linux numbers bit for bit (docs/native.md), and so does a system of them
TRANSCENDENTAL = ("NpsAuv", "Reference")


@pytest.fixture(scope="module")
def win64_system_fmus(native_system_fmu_dir, tmp_path_factory):
    """{system: its native system FMU}, with linux64 and win64 binaries, for SYSTEMS."""
    paths = build_native_system_fmus(native_system_fmu_dir, tmp_path_factory.mktemp("win64_systems"), SYSTEMS,
                                     win64=True)
    return {path.stem: path for path in paths}


def _windows_uri(folder):
    """The file: URI a Windows importer gives for folder (wine maps the drive Z: to /)."""
    return "file:///Z:" + Path(folder).as_uri()[len("file://"):]


def _run_under_wine(windows, path, folder, steps, remove=None):
    """The win64 host's run of the native system FMU at path, extracted into folder (without the file remove):
    (the completed process, the inner FMUs' model identifiers)."""
    host, environment = windows
    description = read_model_description(str(path))
    with zipfile.ZipFile(path) as archive:
        archive.extractall(folder)
        names = archive.namelist()
    if remove:
        (folder / remove).unlink()
    inner = {name.split("/")[2] for name in names if name.startswith("resources/fmus/")}
    dlls = {name.split("/")[2]: Path(name).stem for name in names if "/binaries/win64/" in name}
    assert set(dlls) == inner  # every inner FMU has its win64 binary
    outputs = [v.valueReference for v in description.modelVariables if v.causality == "output"]
    dll = folder / "binaries" / "win64" / f"{description.coSimulation.modelIdentifier}.dll"
    command = [WINE, str(host), "-0", str(dll), description.guid, _windows_uri(folder / "resources"),
               repr(float(description.defaultExperiment.stepSize)), str(steps), "-", "0", str(len(outputs)),
               *map(str, outputs)]
    done = subprocess.run(command, capture_output=True, text=True, env=environment, timeout=300)
    return done, set(dlls.values())


@pytest.mark.parametrize("system", SYSTEMS)
def test_the_native_system_fmus_win64_binary_gives_the_linux_numbers(win64_system_fmus, windows, system, tmp_path):
    """Under wine, from the outputs after initialisation on, every output at every step; bit for bit unless an
    inner FMU is one whose own win64 numbers differ in the last bits (TRANSCENDENTAL, above)."""
    path = win64_system_fmus[system]
    done, inner = _run_under_wine(windows, path, tmp_path, SYSTEM_STEPS)
    assert done.returncode == 0, done.stderr[-2000:]
    windows_rows = [[float(v) for v in line.split()] for line in done.stdout.splitlines() if line.strip()]
    linux_rows = run(path, (), [[]] * SYSTEM_STEPS, float(read_model_description(str(path)).defaultExperiment.stepSize))
    assert len(windows_rows) == len(linux_rows) == SYSTEM_STEPS + 1
    pairs = [(a, b) for windows_row, linux_row in zip(windows_rows, linux_rows) for a, b in zip(windows_row, linux_row)]
    assert len(pairs) == len(linux_rows) * len(linux_rows[0])
    assert max(abs(a - b) / max(1.0, abs(b)) for a, b in pairs) <= 1e-12, system
    if not inner & set(TRANSCENDENTAL):
        assert [struct.pack("d", a) for a, _ in pairs] == [struct.pack("d", b) for _, b in pairs], system


def test_a_missing_inner_dll_is_fmi2error_naming_the_component(win64_system_fmus, windows, tmp_path):
    """The win64 binary of an inner FMU deleted from the extracted FMU: initialisation fails with fmi2Error and a
    message naming the component, its FMU and LoadLibrary's error; no crash."""
    path = win64_system_fmus[SYSTEMS[0]]
    with zipfile.ZipFile(path) as archive:
        (victim,) = [name for name in archive.namelist() if name.endswith("/binaries/win64/StaSmc.dll")]
    done, _ = _run_under_wine(windows, path, tmp_path, 1, remove=victim)
    assert done.returncode == 1
    assert "cannot load its binary" in done.stderr and "StaSmc.dll: LoadLibrary failed with error" in done.stderr
    assert "fmi2ExitInitializationMode failed" in done.stderr


# -- the FMI 3.0 FMUs' win64 binaries (auv_cosim.builder.fmi3): the fmi3 functions only, the Linux numbers ------
FMI3_HOST_SOURCE = Path(__file__).resolve().parent / "c_host" / "fmi3_host.c"  # LoadLibrary where _WIN32
FMI3_HEADERS = Path(__file__).resolve().parent.parent / "auv_cosim" / "fmi" / "c"
FMI3_FMUS = ("StaSmc", "OceanCurrent", "NpsAuv")  # arithmetic only, the Gauss-Markov draws, the 6-DOF vehicle
FMI3_STEPS = 300


@pytest.fixture(scope="module")
def fmi3_windows_host(tmp_path_factory):
    host = tmp_path_factory.mktemp("win64_fmi3_host") / "fmi3_host.exe"
    subprocess.run([win64_compiler(), "-std=c99", "-O2", "-I", str(FMI3_HEADERS), "-o", str(host),
                    str(FMI3_HOST_SOURCE)], check=True, capture_output=True, text=True)
    return host


def _exports(dll):
    listed = subprocess.run([WIN64_COMPILER.replace("gcc", "objdump"), "-p", str(dll)], capture_output=True,
                            text=True, check=True).stdout
    table = listed.split("[Ordinal/Name Pointer] Table", 1)[1]
    return {match.group(1) for match in re.finditer(r"^\s*\[\s*\d+\]\s+(\w+)\s*$", table, re.MULTILINE)}


def test_the_fmi3_dll_exports_the_fmi3_functions_only(fmi3_fmu_dir, tmp_path):
    with zipfile.ZipFile(fmi3_fmu_dir / "StaSmc.fmu") as archive:
        archive.extractall(tmp_path)
    linux = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries/x86_64-linux/StaSmc.so")],
                           capture_output=True, text=True, check=True).stdout
    fmi3 = {line.split()[-1] for line in linux.splitlines() if line.split()[-1].startswith("fmi3")}
    assert len(fmi3) == 75 and _exports(tmp_path / "binaries/x86_64-windows/StaSmc.dll") == fmi3


@pytest.mark.parametrize("fmu", FMI3_FMUS)
def test_the_fmi3_fmus_win64_binary_gives_the_fmi2_native_fmus_numbers(fmi3_fmu_dir, native, fmi3_windows_host,
                                                                      windows, fmu, tmp_path):
    """tests/c_host/fmi3_host.c compiled with mingw-w64, under wine, with recorded inputs: the FMI 2.0 native FMU's
    Linux numbers, bit for bit unless the model is one whose win64 numbers differ in the last bits."""
    _, environment = windows
    path = fmi3_fmu_dir / f"{fmu}.fmu"
    with zipfile.ZipFile(path) as archive:
        archive.extractall(tmp_path / "fmu")
    md = read_model_description(str(path))
    inputs = [str(v.valueReference) for v in md.modelVariables if v.causality == "input"]
    outputs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"]
    rows = recorded_inputs(len(inputs), FMI3_STEPS, seed=5, scale=0.3) if inputs else [[]] * FMI3_STEPS
    input_file = tmp_path / "inputs.txt"
    input_file.write_text("".join(" ".join(repr(v) for v in [n * H, *row]) + "\n" for n, row in enumerate(rows)))
    command = [WINE, str(fmi3_windows_host), "-d", str(tmp_path / "fmu"), "-m", fmu, "-g", md.guid, "-h", repr(H),
               "-f", str(input_file), "-o", ",".join(outputs)] + (["-i", ",".join(inputs)] if inputs else [])
    done = subprocess.run(command, capture_output=True, text=True, env=environment, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    windows_rows = [[float(v) for v in line.split()[1:]] for line in done.stdout.splitlines() if line.strip()]
    linux_rows = run(native / f"{fmu}.fmu", (), rows, H)
    assert len(windows_rows) == len(linux_rows) == FMI3_STEPS + 1
    pairs = [(a, b) for windows_row, linux_row in zip(windows_rows, linux_rows) for a, b in zip(windows_row, linux_row)]
    assert len(pairs) == len(linux_rows) * len(outputs)
    assert max(abs(a - b) / max(1.0, abs(b)) for a, b in pairs) <= 1e-12, fmu
    if fmu not in TRANSCENDENTAL:
        assert [struct.pack("d", a) for a, _ in pairs] == [struct.pack("d", b) for _, b in pairs], fmu
