"""The native system FMU (auv_cosim/builder/native_system_fmus.py, auv_cosim/system_fmu/c/system_fmu.c): a whole
system as one FMU in C, no Python inside.

Two independent references: the project's master on the native .ssp (auv_cosim.master.simulate, what `auv-cosim
run --native` writes), which reads the SSD itself and steps the FMUs through fmpy, for the numbers; and the
pythonfmu system FMU of the same native system (auv_cosim/system_fmu/slave.py), for the variables and the
messages. A handful of systems here (one per kind of plant and controller mix); every system in
scripts/check_native_system_fmus.py.
"""
import os
import shutil
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from auv_cosim.builder.native_system_fmus import build_native_system_fmus
from auv_cosim.master import simulate
from auv_cosim.master.session import Session
from tests.fmu_host import ERROR, initialised_calls
from tests.native_support import Driven
from tests.shared_builds import built_once, session_folder

ROOT = Path(__file__).resolve().parent.parent
C_HOST_SOURCE = ROOT / "tests" / "c_host" / "fmi2_host.c"
SYSTEMS = ("benchmark-fast-sta", "auv-fast2-sta-fins", "auv-fast2-mixed", "npsauv-gm-ude")
SHORT_STEPS = 120  # the horizon of the comparisons, in system steps


@pytest.fixture(scope="session")
def both(native_system_fmu_dir, tmp_path_factory):
    """(folder of the pythonfmu system FMUs of the native systems, folder of the native system FMUs of SYSTEMS),
    built once."""
    python = native_system_fmu_dir
    native = built_once(session_folder(tmp_path_factory) / "c_system_fmus",
                        lambda folder: build_native_system_fmus(python, folder, SYSTEMS))
    return python, native


def _h(path):
    return float(fmpy.read_model_description(str(path)).defaultExperiment.stepSize)


def _different(ours, theirs, columns=None):
    """The columns (default: all, time included) that are not bit-identical."""
    assert theirs.dtype.names == ours.dtype.names
    return [name for name in columns or ours.dtype.names if not np.array_equal(ours[name], theirs[name])]


# -- the numbers ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("system", SYSTEMS)
def test_fmpy_gives_the_native_runs_numbers_bit_for_bit(system, native_fmu_dir, both):
    path = both[1] / f"{system}.fmu"
    h = _h(path)
    ours = simulate(native_fmu_dir / f"{system}.ssp", stop_time=SHORT_STEPS * h)
    theirs = fmpy.simulate_fmu(str(path), stop_time=SHORT_STEPS * h, output_interval=h)
    assert len(theirs) == len(ours) == SHORT_STEPS + 1
    assert _different(ours, theirs) == []


def test_jacobi_and_a_bound_parameter_and_many_inner_steps_per_dostep(native_fmu_dir, both):
    """coupling and a bound parameter set as start values; a communication step of 7 system steps (one doStep
    runs 7 inner steps): the rows at every 7th step, past the FMU's buffer of 1024 rows."""
    path, h = both[1] / "auv-fast2-sta-fins.fmu", 1e-3
    stop = 1400 * h
    with Session(native_fmu_dir / "auv-fast2-sta-fins.ssp") as session:
        ours = session.run([("plant", "uncertainty", 0.1)], stop_time=stop, coupling="jacobi")
        default = session.run([], stop_time=stop)
    theirs = fmpy.simulate_fmu(str(path), stop_time=stop, output_interval=7 * h,
                               start_values={"coupling": "jacobi", "plant.uncertainty": 0.1})
    assert len(theirs) == 201
    columns = [name for name in ours.dtype.names if name != "time"]  # fmpy adds up its own time
    assert _different(ours[::7], theirs, columns) == []
    assert not np.array_equal(default["plant.psi"][::7], theirs["plant.psi"])  # both choices matter


# -- what the FMU is ---------------------------------------------------------------------------------------------
def _variables(path):
    md = fmpy.read_model_description(str(path))
    return [(v.name, v.valueReference, v.causality, v.variability, v.initial, v.type, v.unit, v.description,
             v.start) for v in md.modelVariables], md


@pytest.mark.parametrize("system", SYSTEMS)
def test_the_pythonfmu_system_fmus_variables_and_experiment_and_validation_clean(system, both):
    python, native = (folder / f"{system}.fmu" for folder in both)
    (theirs, their_md), (ours, md) = _variables(python), _variables(native)
    assert ours == theirs
    assert (md.defaultExperiment.startTime, md.defaultExperiment.stopTime, md.defaultExperiment.stepSize) == \
        (their_md.defaultExperiment.startTime, their_md.defaultExperiment.stopTime, their_md.defaultExperiment.stepSize)
    assert md.coSimulation.modelIdentifier == their_md.coSimulation.modelIdentifier
    assert md.guid != their_md.guid and md.coSimulation.canSerializeFMUstate
    if system == SYSTEMS[0]:  # fmpy's validation of every system: scripts/check_native_system_fmus.py
        assert validate_fmu(str(native)) == []
    with zipfile.ZipFile(native) as archive:
        names = archive.namelist()
    inner = {name.split("/")[2] for name in names if name.startswith("resources/fmus/")}
    inner_platforms = set.intersection(*({name.split("/")[4] for name in names if name.startswith(
        f"resources/fmus/{folder}/binaries/")} for folder in inner))
    platforms = {name.split("/")[1] for name in names if name.startswith("binaries/")}
    assert "linux64" in platforms and platforms == inner_platforms & {"linux64", "win64"}  # win64 where mingw-w64 is
    assert not [name for name in names if "pythonfmu" in name.lower() or name.endswith(".py")]
    assert "sources/master_loop.c" in names and "sources/system_table.c" in names
    assert {"documentation/licenses/auv-cosim-MIT.txt", "documentation/licenses/fmi2-headers-BSD-2-Clause.txt"} <= \
        set(names)  # no pythonfmu inside: no pythonfmu licence


def test_the_binary_needs_the_c_library_and_libm_only(both, tmp_path):
    with zipfile.ZipFile(both[1] / "benchmark-fast-sta.fmu") as archive:
        binary = tmp_path / "system.so"
        binary.write_bytes(archive.read("binaries/linux64/BenchmarkFastStaSystem.so"))
    dynamic = subprocess.run(["readelf", "-d", str(binary)], capture_output=True, text=True, check=True).stdout
    needed = {line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "(NEEDED)" in line}
    assert needed <= {"libc.so.6", "libm.so.6", "libdl.so.2"} and "libc.so.6" in needed


def test_a_plain_c_host_runs_it_with_no_libpython_in_its_process(native_fmu_dir, both, tmp_path):
    """tests/c_host/fmi2_host.c in an environment without Python (no PYTHONHOME, no LD_PRELOAD): the dynamic
    loader loads the system FMU's binary and its inner FMUs' and nothing of Python; the master's numbers."""
    host = tmp_path / "fmi2_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    build = subprocess.run(["gcc", "-std=c99", "-O2", "-I", str(headers), "-o", str(host), str(C_HOST_SOURCE),
                            "-ldl"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    path, h = both[1] / "auv-fast2-mixed.fmu", 1e-3
    md = fmpy.read_model_description(str(path))
    unzipped = fmpy.extract(str(path), unzipdir=str(tmp_path / "unzipped"))
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    inputs = tmp_path / "inputs.txt"
    inputs.write_text("".join(f"{k * h!r}\n" for k in range(SHORT_STEPS)))
    command = [str(host), "-d", unzipped, "-m", md.coSimulation.modelIdentifier, "-g", md.guid, "-h", repr(h),
               "-f", str(inputs), "-o", ",".join(str(v.valueReference) for v in outputs)]
    environment = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LD_DEBUG": "libs"}
    run = subprocess.run(command, capture_output=True, text=True, env=environment, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    loaded = {line.split("calling init:")[1].strip() for line in run.stderr.splitlines() if "calling init:" in line}
    assert any(library.endswith("AuvFast2MixedSystem.so") for library in loaded), loaded
    assert any(library.endswith("AuvPlant.so") for library in loaded), loaded
    assert not [library for library in loaded if "python" in library.lower()], loaded
    ours = simulate(native_fmu_dir / "auv-fast2-mixed.ssp", stop_time=SHORT_STEPS * h)
    # each row: the host's time (its own t + h), then the outputs
    table = [[float(v) for v in line.split()[1:]] for line in run.stdout.splitlines() if line.strip()]
    expected = [[ours[v.name][k] for v in outputs] for k in range(SHORT_STEPS + 1)]
    assert [struct.pack(f"{len(r)}d", *r) for r in table] == [struct.pack(f"{len(r)}d", *r) for r in expected]


@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
def test_libcosim_and_ecos_give_the_same_numbers(tool, native_fmu_dir, both):
    from auv_cosim.importers import drivers as importers

    h, system = 1e-4, "benchmark-fast-sta"
    ours = simulate(native_fmu_dir / f"{system}.ssp", stop_time=SHORT_STEPS * h)
    names = list(ours.dtype.names[1:])
    rows = (np.arange(SHORT_STEPS) * h)[:, None]
    theirs = importers.run_isolated(importers.run_fmu, tool, str(both[1] / f"{system}.fmu"), {}, [], rows, names, h)
    table = np.column_stack([ours[name] for name in names])
    # libcosim initialises inside its first step: its rows start after step 1
    assert np.array_equal(theirs, table[1:] if tool == "libcosim" else table)


# -- the FMU state ------------------------------------------------------------------------------------------------
def _steps(driven, first, count, h):
    rows = []
    for n in range(first, first + count):
        assert driven.status("doStep", n * h, h) == 0, driven.errors()
        rows.append(driven.outputs())
    return rows


def test_state_save_restore_and_serialise_continue_bit_for_bit(both):
    path, h = both[1] / "npsauv-gm-ude.fmu", 1e-3
    driven = Driven(path, "original")
    fresh = Driven(path, "fresh")
    try:
        assert driven.initialise() == 0, driven.errors()
        _steps(driven, 0, 150, h)
        state = driven.fmu.getFMUstate()
        data = driven.fmu.serializeFMUstate(state)
        after = _steps(driven, 150, 100, h)
        driven.fmu.setFMUstate(state)
        assert _steps(driven, 150, 100, h) == after
        fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(data))  # a fresh instance, never initialised
        assert _steps(fresh, 150, 100, h) == after
        outputs = driven.outputs()
        for position in (0, 60, len(data) // 2, len(data) - 1):  # the header, the parameters, an inner state, the sum
            damaged = bytearray(data)
            damaged[position] ^= 0x01
            assert driven.status("setFMUstate", driven.fmu.deSerializeFMUstate(bytes(damaged))) == ERROR
            assert driven.outputs() == outputs  # the refused state changed nothing
        assert "FMU state not set" in driven.errors()[0]
        assert driven.status("setFMUstate", driven.fmu.deSerializeFMUstate(data[:-9] + data[-8:])) == ERROR
        driven.fmu.setFMUstate(state)  # which a good state leaves, as FMI 2.0 allows
        assert _steps(driven, 150, 100, h) == after
        driven.fmu.freeFMUstate(state)
    finally:
        driven.free()
        fresh.free()


def test_a_state_of_another_system_is_refused_naming_both(both):
    ours, other = Driven(both[1] / "benchmark-fast-sta.fmu", "ours"), Driven(both[1] / "npsauv-gm-ude.fmu", "other")
    try:
        assert other.initialise() == 0 and ours.initialise() == 0
        data = other.fmu.serializeFMUstate(other.fmu.getFMUstate())
        assert ours.status("setFMUstate", ours.fmu.deSerializeFMUstate(data)) == ERROR
        assert "it is a state of 'npsauv-gm-ude', not of the system 'benchmark-fast-sta'" in ours.errors()[0]
    finally:
        ours.free()
        other.free()


# -- errors: the pythonfmu system FMU's messages -------------------------------------------------------------------
def _failure(host, path, calls):
    results = host.request(path, calls)
    failed = [r for r in results if r["status"] >= ERROR]
    assert failed, "expected an fmi2Error"
    return failed[0]["call"], [message for status, message in failed[0]["log"] if status >= ERROR]


@pytest.mark.parametrize("parameters, steps", [
    ({"controller.K": -1.0}, ()),  # an inner FMU refuses its parameter at initialisation
    ({"controller.S1": 1e308}, [(0.0, 1e-4), (1e-4, 1e-4)]),  # the controller's output overflows
    ({"coupling": "parallel"}, ()),
    ({}, [(0.0, 1.5e-4)]),  # no whole multiple of the step
    ({}, [(0.0, -1e-4)]),
    ({}, [(1e-4, 1e-4)]),  # not the system's time
    ({}, [(0.0, 1e300)]),  # 1e304 inner steps: refused at once
    ({}, [(0.0, 1e-4), (1e-4, 1e-4), (3e-4, 1e-4)]),  # the fast path, then a step from the wrong time
])
def test_errors_are_the_pythonfmu_system_fmus_messages(host, both, parameters, steps):
    python, native = (folder / "benchmark-fast-sta.fmu" for folder in both)
    theirs = _failure(host, python, initialised_calls(parameters, steps))
    started = time.perf_counter()
    ours = _failure(host, native, initialised_calls(parameters, steps))
    assert time.perf_counter() - started < 30.0  # never a hang (the host's own timeout is 60 s)
    assert ours == theirs


def test_calls_out_of_sequence_and_after_an_error_are_refused_as_the_shim_does(host, both):
    calls = [["instantiate"], ["step", 0.0, 1e-4]]
    python, native = (folder / "benchmark-fast-sta.fmu" for folder in both)
    assert _failure(host, native, calls) == _failure(host, python, calls)
    calls = initialised_calls({"controller.K": -1.0}) + [["step", 0.0, 1e-4]]
    ours = host.request(native, calls, go_on=True)
    theirs = host.request(python, calls, go_on=True)
    assert [(r["status"], r["log"]) for r in ours[-2:]] == [(r["status"], r["log"]) for r in theirs[-2:]]
    assert "(entered on:" in ours[-1]["log"][0][1]


def test_a_step_past_the_stop_time_is_fmi2error_naming_both_times(both):
    driven = Driven(both[1] / "benchmark-fast-sta.fmu", "stop")
    try:
        driven.fmu.setupExperiment(startTime=0.0, stopTime=5e-4)
        driven.fmu.enterInitializationMode()
        driven.fmu.exitInitializationMode()
        assert [driven.status("doStep", n * 2e-4, 2e-4) for n in range(3)] == [0, 0, ERROR]
        assert "by 0.0002 s ends at 0.0006" in driven.errors()[0]
        assert "after the stop time 0.0005 s set by fmi2SetupExperiment" in driven.errors()[0]
    finally:
        driven.free()


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake (which fmpy's source build runs) is not installed")
def test_fmpy_rebuilds_the_binary_from_its_sources_with_the_same_numbers(native_fmu_dir, both, tmp_path):
    """sources/ are honest: fmpy.build.build_platform_binary compiles them (CMake, -O3) into a binary that gives
    the shipped one's numbers bit for bit."""
    from fmpy.build import build_platform_binary

    unzipped = tmp_path / "unzipped"
    fmpy.extract(str(both[1] / "benchmark-fast-sta.fmu"), unzipdir=str(unzipped))
    binary = unzipped / "binaries" / "linux64" / "BenchmarkFastStaSystem.so"
    binary.unlink()
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, tmp_path / "build", cmake_options={
        "CMAKE_C_FLAGS:STRING": "-ffp-contract=off", "CMAKE_SHARED_LINKER_FLAGS:STRING": "-ldl -lm"})
    assert binary.is_file()
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as archive:
        for file in sorted(unzipped.rglob("*")):
            if file.is_file():
                archive.write(file, file.relative_to(unzipped).as_posix())
    h = 1e-4
    ours = simulate(native_fmu_dir / "benchmark-fast-sta.ssp", stop_time=SHORT_STEPS * h)
    assert _different(ours, fmpy.simulate_fmu(str(rebuilt), stop_time=SHORT_STEPS * h, output_interval=h)) == []


def test_instantiate_refuses_a_foreign_guid_and_a_resource_location_that_is_no_local_file(both, tmp_path):
    """fmi2Instantiate returns NULL with the reason logged: another GUID (the modelDescription.xml and the binary
    do not belong together), and a resource location that is no file: URI of this machine."""
    import ctypes

    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    path = both[1] / "benchmark-fast-sta.fmu"
    md = fmpy.read_model_description(str(path))
    unzipped = Path(fmpy.extract(str(path), unzipdir=str(tmp_path / "unzipped")))
    library = ctypes.CDLL(str(unzipped / "binaries" / "linux64" / "BenchmarkFastStaSystem.so"))
    library.fmi2Instantiate.restype = ctypes.c_void_p
    library.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                        ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
    messages = []
    logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message: messages.append(message.decode()))
    callbacks = fmi2CallbackFunctions(logger=logger)
    addLoggerProxy(ctypes.byref(callbacks))  # a C logger that formats the message, then calls ours
    resources = (unzipped / "resources").as_uri().encode()
    for guid, location, expected in ((b"{not-this-one}", resources, "GUID {not-this-one} is not this FMU's"),
                                     (md.guid.encode(), b"http://example.org/resources", "is not a local file: URI")):
        messages.clear()
        assert library.fmi2Instantiate(b"x", 1, guid, location, ctypes.byref(callbacks), 0, 0) is None
        assert len(messages) == 1 and expected in messages[0], messages
    instance = library.fmi2Instantiate(b"x", 1, md.guid.encode(), resources, ctypes.byref(callbacks), 0, 0)
    assert instance is not None  # the same call with its own GUID and location
    library.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
    library.fmi2FreeInstance(instance)


def test_a_bad_value_reference_among_parameters_sets_none_of_them(both):
    driven = Driven(both[1] / "benchmark-fast-sta.fmu", "several")
    try:
        gain, output = driven.vr("controller.K"), driven.vr("plant.x1")
        driven.fmu.setupExperiment(startTime=0.0)
        driven.fmu.enterInitializationMode()  # where parameters may be read (FMI 2.0) and still set
        start = driven.fmu.getReal([gain])
        assert driven.status("setReal", [gain, output], [7.0, 1.0]) == ERROR
        assert driven.errors() == [f"several: setReal: value reference {output} is not a Real parameter"]
        assert driven.fmu.getReal([gain]) == start != [7.0]  # the good one is not set either
    finally:
        driven.free()


MUTATION_CHILD = r"""
import random, struct, sys
import fmpy
from fmpy.fmi2 import FMU2Slave

path, h, count = sys.argv[1], 1e-4, int(sys.argv[2])
md = fmpy.read_model_description(path)
slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="mutated")
slave.instantiate()
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
slave.exitInitializationMode()
for n in range(50):
    slave.doStep(n * h, h)
outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
good = slave.serializeFMUstate(slave.getFMUstate())
after = [slave.doStep(50 * h, h), slave.getReal(outputs)][1]


def fnv1a(data):
    value = 14695981039346656037
    for byte in data:
        value = ((value ^ byte) * 1099511628211) % 2**64
    return value


rng = random.Random(3)
refused = 0
for k in range(count):
    body = bytearray(good[:-8])
    kind = k % 4
    if kind == 0:  # one byte changed anywhere
        body[rng.randrange(len(body))] ^= 1 << rng.randrange(8)
    elif kind == 1:  # a run of bytes replaced by 0xff (lengths and counts become huge)
        at = rng.randrange(len(body) - 8)
        body[at:at + 8] = b"\xff" * 8
    elif kind == 2:  # cut short
        del body[rng.randrange(len(body)):]
    else:  # bytes added
        body[rng.randrange(len(body)):rng.randrange(len(body))] = bytes(rng.randrange(256) for _ in range(9))
    data = bytes(body) + struct.pack("=Q", fnv1a(body))  # the checksum made right: the fields are checked
    try:
        slave.setFMUstate(slave.deSerializeFMUstate(data))
        slave.doStep(50 * h, h)  # a state accepted must step, or refuse the step
    except Exception:
        refused += 1
    slave.setFMUstate(slave.deSerializeFMUstate(good))  # which any state leaves
assert [slave.doStep(50 * h, h), slave.getReal(outputs)][1] == after
print(refused)
"""


def _sanitized(fmu, folder):
    """A copy of the FMU whose binary is rebuilt from its sources/ under AddressSanitizer and
    UndefinedBehaviorSanitizer, and the LD_PRELOAD that a Python process running it needs; (fmu, None) when gcc
    has no sanitizer runtime here."""
    runtimes = [subprocess.run(["gcc", f"-print-file-name={name}"], capture_output=True, text=True).stdout.strip()
                for name in ("libasan.so", "libubsan.so")]
    if not all(Path(runtime).is_absolute() and Path(runtime).exists() for runtime in runtimes):
        return fmu, None
    unzipped = Path(fmpy.extract(str(fmu), unzipdir=str(folder / "sanitized")))
    sources = unzipped / "sources"
    binary = next((unzipped / "binaries" / "linux64").glob("*.so"))
    subprocess.run(["gcc", "-std=c99", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined",
                    "-ffp-contract=off", "-fPIC", "-shared", "-I", str(sources), "-o", str(binary),
                    *[str(sources / name) for name in ("system_fmu.c", "values.c", "system_table.c")], "-ldl", "-lm"],
                   check=True)
    copy = folder / "sanitized.fmu"
    with zipfile.ZipFile(copy, "w") as archive:
        for file in sorted(unzipped.rglob("*")):
            if file.is_file():
                archive.write(file, file.relative_to(unzipped).as_posix())
    return copy, ":".join(runtimes)


def test_mutated_states_with_a_right_checksum_are_refused_or_step_never_crash(both, tmp_path):
    """400 states of the native system FMU damaged in every field (a byte changed, 8 bytes of 0xff, cut short,
    bytes inserted), their checksum made right so that every field's own check is reached: each is refused
    with fmi2Error or sets and steps (or refuses the step); the process never crashes and a good state then
    continues bit for bit. In a child process, so that a crash fails the test; the system FMU's binary rebuilt
    under AddressSanitizer and UndefinedBehaviorSanitizer where gcc has them, so that a read past the end of
    the bytes or any undefined behaviour fails it too."""
    fmu, preload = _sanitized(both[1] / "benchmark-fast-sta.fmu", tmp_path)
    environment = dict(os.environ)
    if preload:
        environment.update(LD_PRELOAD=preload, ASAN_OPTIONS="detect_leaks=0:abort_on_error=1")  # Python's own leaks
    done = subprocess.run([sys.executable, "-c", MUTATION_CHILD, str(fmu), "400"], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path, env=environment)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Sanitizer" not in done.stderr
    assert int(done.stdout.split()[-1]) > 200  # most damage is found (a changed Real parameter is a state too)
