"""Each system as one FMU (auv_cosim.builder.system_fmus): fmpy runs it and gets the master's numbers.

The reference is the project's master, ``auv_cosim.master.simulate`` on the system's
.ssp, an independent path to the same numbers: it reads the SSD, loads the FMUs
through fmpy's FMU2Slave and steps them itself; the system FMU was built from the
archive and runs inside fmpy, libcosim, Ecos or a C host as any FMU does.
"""
import json
import re
import subprocess
from ctypes import byref
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
from fmpy.model_description import ValidationError
from fmpy.validation import validate_fmu

from auv_cosim.builder.system_fmus import build_system_fmus
from auv_cosim.master import simulate
from auv_cosim.master.session import Session
from tests.conftest import NATIVE_SYSTEM_FMUS, PYTHONFMU_SYSTEM_FMUS
from tests.fmu_host import ERROR, initialised_calls
from tests.structures import SYSTEM_FILES

SHORT_STEPS = 120  # the horizon of the every-system comparisons, in system steps


def _config(path):
    with zipfile.ZipFile(path) as archive:
        return json.loads(archive.read("resources/system.json"))


def _same(ours, theirs, rows=slice(None)):
    """Names of the columns that are not bit-identical (time included)."""
    assert theirs.dtype.names == ours.dtype.names
    return [name for name in ours.dtype.names if not np.array_equal(ours[name][rows], theirs[name])]


def _fmpy_gives_the_masters_numbers(folder, system_folder, system):
    path = system_folder / f"{system}.fmu"
    h = _config(path)["step_size"]
    stop = SHORT_STEPS * h
    ours = simulate(folder / f"{system}.ssp", stop_time=stop)
    theirs = fmpy.simulate_fmu(str(path), stop_time=stop, output_interval=h)
    assert len(theirs) == len(ours) == SHORT_STEPS + 1
    assert _same(ours, theirs) == []


@pytest.mark.parametrize("system", PYTHONFMU_SYSTEM_FMUS)
def test_fmpy_runs_the_system_fmu_bit_for_bit(system, fmu_dir, system_fmu_dir):
    _fmpy_gives_the_masters_numbers(fmu_dir, system_fmu_dir, system)


@pytest.mark.parametrize("system", NATIVE_SYSTEM_FMUS)
def test_fmpy_runs_the_system_fmu_of_each_native_structure_bit_for_bit(system, native_fmu_dir, native_system_fmu_dir):
    """One system per structure (tests/structures.py; scripts/check_native_system_fmus.py runs all, per stop)."""
    _fmpy_gives_the_masters_numbers(native_fmu_dir, native_system_fmu_dir, system)


def test_one_system_per_structure_collapses_the_currents_only():
    """The slow, fast1 and fast2 systems of a controller and family are one structure; a family, a controller
    or the vehicle makes another; every FMU any system uses is in one of the systems chosen."""
    chosen = set(NATIVE_SYSTEM_FMUS)
    for family in ("auv-{}-sta", "auv-{}-ude-fins", "auv-{}-lqi-sensors"):
        assert len(chosen & {family.format(current) for current in ("slow", "fast1", "fast2")}) == 1
    assert len(chosen & {"benchmark-slow-sta", "benchmark-fast-sta"}) == 1
    assert {"npsauv-beam-sta", "npsauv-gm-sta", "npsauv-fast1-sta"} <= chosen  # other current FMUs' parameters
    every = SYSTEM_FILES.glob("*.ssd")
    assert _fmus_used(every) == _fmus_used(SYSTEM_FILES / f"{name}.ssd" for name in chosen)


def _fmus_used(ssds):
    """The FMUs (resources/<name>.fmu) the components of the SSD files name as their sources."""
    return {source for ssd in ssds for source in re.findall(r'source="(resources/[^"]+\.fmu)"', ssd.read_text())}


def test_a_whole_run_with_a_coarser_output_interval(native_fmu_dir, tmp_path):
    """auv-fast2-sta over its whole horizon; fmpy's default output interval (the DefaultExperiment step
    doubled until there are at most 1000 rows) makes every doStep run many inner steps. The system FMU of the
    native system (the system FMU's stepping is the same whatever its inner FMUs; the native ones give the
    pythonfmu FMUs' numbers bit for bit, tests/test_native_crosscheck.py)."""
    (path,) = build_system_fmus(native_fmu_dir, ["auv-fast2-sta"], destination=tmp_path)
    ours = simulate(native_fmu_dir / "auv-fast2-sta.ssp")
    theirs = fmpy.simulate_fmu(str(path))
    stride = round((theirs["time"][1] - theirs["time"][0]) / _config(path)["step_size"])
    # 100 s at 1e-3 s: 100000 steps, 781 outputs every 128 steps, then one of 32 steps to the stop time
    assert stride == 128 and len(theirs) == 783 and theirs["time"][-1] == 100.0
    assert _same(ours[::stride], theirs[:-1]) == []
    assert _same(ours[-1:], theirs[-1:]) == []


def test_fmpy_command_line_writes_the_masters_numbers(fmu_dir, system_fmu_dir, tmp_path):
    out = tmp_path / "x.csv"
    stop = SHORT_STEPS * 1e-3
    done = subprocess.run([sys.executable, "-m", "fmpy.cli", "simulate",
                           str(system_fmu_dir / "auv-fast2-sta.fmu"), "--output-file", str(out), "--stop-time",
                           repr(stop), "--output-interval", "0.001"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    written = np.genfromtxt(out, delimiter=",", names=True, deletechars="")
    ours = simulate(fmu_dir / "auv-fast2-sta.ssp", stop_time=stop)
    names = [name.strip('"') for name in out.read_text().splitlines()[0].split(",")]
    assert names == list(ours.dtype.names)
    for index, name in enumerate(names):
        assert np.array_equal(written[written.dtype.names[index]], ours[name]), name


def test_jacobi_coupling_is_a_parameter(fmu_dir, system_fmu_dir):
    stop = SHORT_STEPS * 1e-4
    ours = simulate(fmu_dir / "benchmark-fast-sta.ssp", stop_time=stop, coupling="jacobi")
    theirs = fmpy.simulate_fmu(str(system_fmu_dir / "benchmark-fast-sta.fmu"), stop_time=stop, output_interval=1e-4,
                               start_values={"coupling": "jacobi"})
    assert _same(ours, theirs) == []
    gauss_seidel = simulate(fmu_dir / "benchmark-fast-sta.ssp", stop_time=stop)
    assert not np.array_equal(gauss_seidel["controller.u"], theirs["controller.u"])  # the choice matters


def test_a_bound_parameter_changes_the_run_as_the_master_does(fmu_dir, system_fmu_dir):
    """Over 2500 steps of one doStep each, past the end of the system FMU's buffer of 2000 rows."""
    stop = 2500 * 1e-3
    with Session(fmu_dir / "auv-fast2-sta.ssp") as session:
        ours = session.run([("plant", "uncertainty", 0.1)], stop_time=stop)
        default = session.run([], stop_time=stop)
    theirs = fmpy.simulate_fmu(str(system_fmu_dir / "auv-fast2-sta.fmu"), stop_time=stop, output_interval=1e-3,
                               start_values={"plant.uncertainty": 0.1})
    assert _same(ours, theirs) == []
    assert not np.array_equal(default["plant.psi"], theirs["plant.psi"])


def _validation_problems(paths):
    """{path: fmpy's validate_fmu problems} of paths, each name's grammar checked once: every check but that one on
    each FMU, and validate_fmu in full on the fewest FMUs that hold every variable name of them all (greedily; its
    Earley parser takes most of validate_fmu's time, and a name's validity depends on the name alone)."""
    problems, names = {}, {}
    for path in paths:
        with zipfile.ZipFile(path) as archive:
            entries = [info.orig_filename for info in archive.infolist()]
        problems[path] = [f"{entry}: a backslash in the path" for entry in entries if "\\" in entry]
        try:
            md = fmpy.read_model_description(str(path), validate=True, validate_variable_names=False,
                                             validate_model_structure=True)
            names[path] = {v.name for v in md.modelVariables}
        except ValidationError as error:
            problems[path] += error.problems
    missing = set().union(*names.values())
    while missing:
        best = max(names, key=lambda path: len(names[path] & missing))
        problems[best] = validate_fmu(str(best))
        missing -= names[best]
    return {path: found for path, found in problems.items() if found}


def test_model_description(fmu_dir, system_fmu_dir, native_system_fmu_dir):
    """validate_fmu is clean; the DefaultExperiment is the system's; the outputs are the CSV's columns, the
    parameters the SSD's bindings at their bound values."""
    paths = [system_fmu_dir / f"{system}.fmu" for system in PYTHONFMU_SYSTEM_FMUS] + \
        [native_system_fmu_dir / f"{system}.fmu" for system in NATIVE_SYSTEM_FMUS]
    assert _validation_problems(paths) == {}
    path = system_fmu_dir / "auv-fast2-sta.fmu"
    md = fmpy.read_model_description(str(path))
    experiment = md.defaultExperiment
    assert (float(experiment.startTime), float(experiment.stopTime), float(experiment.stepSize)) == (0.0, 100.0, 1e-3)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outputs == list(simulate(fmu_dir / "auv-fast2-sta.ssp", stop_time=1e-3).dtype.names[1:])
    parameters = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert parameters["coupling"].start == "gauss-seidel"
    assert float(parameters["plant.uncertainty"].start) == 0.2  # the paper's 20 % uncertainty
    assert parameters["current.profile_y"].start == "fast2"
    assert {v.variability for v in parameters.values()} == {"fixed"}
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.needsExecutionTool


def test_fmpy_plots_the_result(system_fmu_dir, tmp_path):
    """fmpy.util.plot_result draws with plotly (the figure it shows, or writes with kaleido); the same figure
    written as HTML here, since a static image needs a browser."""
    from fmpy.util import create_plotly_figure

    result = fmpy.simulate_fmu(str(system_fmu_dir / "auv-fast2-sta.fmu"), stop_time=1.0)
    figure = create_plotly_figure(result, names=["plant.psi", "plant.delta_r_applied"])
    assert len(figure.data) == 2  # one subplot per variable
    assert np.array_equal(figure.data[0].y, result["plant.psi"])
    assert np.array_equal(figure.data[1].y, result["plant.delta_r_applied"])
    figure.write_html(tmp_path / "plot.html")
    assert (tmp_path / "plot.html").stat().st_size > 1000


# -- errors --------------------------------------------------------------------------------
def _errors(results):
    failed = [r for r in results if r["status"] >= ERROR]
    assert failed, "expected an fmi2Error"
    return failed[0]["call"], " ".join(message for _, message in failed[0]["log"])


def test_a_bad_parameter_is_fmi2error_naming_the_component_and_variable(host, system_fmu_dir):
    call, message = _errors(host.request(system_fmu_dir / "benchmark-fast-sta.fmu",
                                         initialised_calls({"controller.K": -1.0})))
    assert call == "exit"
    assert "component 'controller' (SignDoSmc.fmu)" not in message  # the STA system's controller is StaSmc
    assert "component 'controller' (StaSmc.fmu)" in message and "K = -1.0" in message


def test_a_bad_coupling_is_fmi2error(host, system_fmu_dir):
    call, message = _errors(host.request(system_fmu_dir / "benchmark-fast-sta.fmu",
                                         initialised_calls({"coupling": "parallel"})))
    assert call == "exit" and "coupling = 'parallel' must be one of gauss-seidel, jacobi" in message


@pytest.mark.parametrize("steps, expected", [
    ([(0.0, 1.5e-4)], "not a whole multiple of the system's step 0.0001"),
    ([(0.0, -1e-4)], "must be positive"),
    ([(1e-4, 1e-4)], "the system is at t = 0.0"),
])
def test_a_bad_step_is_fmi2error(host, system_fmu_dir, steps, expected):
    calls = [["instantiate"], ["setup", 0.0], ["enter"], ["exit"]] + [["step", t, h] for t, h in steps]
    call, message = _errors(host.request(system_fmu_dir / "benchmark-fast-sta.fmu", calls))
    assert call == "step" and expected in message


def test_an_inner_failure_names_the_component_the_call_and_the_time(host, system_fmu_dir):
    """A sliding surface of 1e308 makes the controller's output overflow."""
    calls = initialised_calls({"controller.S1": 1e308}, [(0.0, 1e-4), (1e-4, 1e-4)])
    call, message = _errors(host.request(system_fmu_dir / "benchmark-fast-sta.fmu", calls))
    assert call in ("exit", "step")
    assert "component 'controller' (StaSmc.fmu)" in message and "failed with fmi2Error" in message


def test_a_step_past_the_stop_time_is_fmi2error(system_fmu_dir, tmp_path):
    slave, _ = _instance(system_fmu_dir / "benchmark-fast-sta.fmu", tmp_path, "stop")
    slave.setupExperiment(startTime=0.0, stopTime=2e-4)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=2e-4)
    with pytest.raises(Exception, match="status 3"):
        slave.doStep(currentCommunicationPoint=2e-4, communicationStepSize=1e-4)
    slave.freeInstance()  # after fmi2Error, FMI 2.0 allows no fmi2Terminate


# -- FMU state -------------------------------------------------------------------------------
MESSAGES = []  # what the FMUs of the tests below log


def _keep(environment, instance, status, category, message):
    MESSAGES.append((status, message.decode("utf-8", "replace")))


KEEP = fmi2CallbackLoggerTYPE(_keep)
CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)


def _instance(path, tmp_path, name):
    """An instance through FMU2Slave, with a logger that lives as long as the tests: fmpy's message proxy
    (fmpy.logging.addLoggerProxy) keeps one logger for the whole process, the last one given to it, and
    fmpy.simulate_fmu gives it one that is freed when it returns, so an FMU that logs through fmpy's default
    callbacks after a simulate_fmu calls freed memory."""
    from fmpy.logging import addLoggerProxy

    md = fmpy.read_model_description(str(path))
    unzipped = fmpy.extract(str(path), unzipdir=str(tmp_path / name))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
    CALLBACKS.logger = KEEP
    addLoggerProxy(byref(CALLBACKS))  # the proxy forwards to _keep again
    slave.instantiate(callbacks=CALLBACKS)
    references = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    return slave, references


def _run(slave, references, first, steps, h):
    rows = []
    for n in range(first, first + steps):
        slave.doStep(currentCommunicationPoint=n * h, communicationStepSize=h)
        rows.append(slave.getReal(references))
    return rows


def test_state_get_set_serialise_bit_for_bit(system_fmu_dir, tmp_path):
    path, h = system_fmu_dir / "auv-fast2-sta-fins.fmu", 1e-3
    slave, refs = _instance(path, tmp_path, "original")
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    _run(slave, refs, 0, 300, h)
    state = slave.getFMUstate()
    data = slave.serializeFMUstate(state)
    after = _run(slave, refs, 300, 200, h)
    slave.setFMUstate(state)
    assert _run(slave, refs, 300, 200, h) == after
    slave.setFMUstate(slave.deSerializeFMUstate(data))
    assert _run(slave, refs, 300, 200, h) == after
    damaged = bytearray(data)
    damaged[len(damaged) // 2] ^= 0x01
    slave.setFMUstate(slave.deSerializeFMUstate(data))
    outputs = slave.getReal(refs)
    with pytest.raises(Exception, match="status 3"):
        slave.setFMUstate(slave.deSerializeFMUstate(bytes(damaged)))
    assert slave.getReal(refs) == outputs  # the refused state changed nothing (the instance is in state error)
    slave.setFMUstate(state)  # which an FMU state leaves, as FMI 2.0 allows
    assert _run(slave, refs, 300, 200, h) == after
    slave.freeFMUstate(state)
    slave.terminate()
    slave.freeInstance()


def test_state_restored_into_a_fresh_instance(system_fmu_dir, tmp_path):
    path, h = system_fmu_dir / "benchmark-fast-sta.fmu", 1e-4
    slave, refs = _instance(path, tmp_path, "original")
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    _run(slave, refs, 0, 100, h)
    data = slave.serializeFMUstate(slave.getFMUstate())
    after = _run(slave, refs, 100, 100, h)
    fresh, _ = _instance(path, tmp_path, "fresh")
    fresh.setFMUstate(fresh.deSerializeFMUstate(data))
    assert _run(fresh, refs, 100, 100, h) == after
    for instance in (slave, fresh):
        instance.terminate()
        instance.freeInstance()


def test_the_python_loop_gives_the_same_numbers(fmu_dir, system_fmu_dir, tmp_path):
    """Without the compiled loop it ships (another platform), the FMU steps in Python: the same numbers."""
    source, stripped = system_fmu_dir / "benchmark-fast-sta.fmu", tmp_path / "benchmark-fast-sta.fmu"
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(stripped, "w", zipfile.ZIP_DEFLATED) as copy:
        for info in original.infolist():
            if not info.filename.startswith("resources/system_support-"):
                copy.writestr(info, original.read(info))
    stop = SHORT_STEPS * 1e-4
    ours = simulate(fmu_dir / "benchmark-fast-sta.ssp", stop_time=stop)
    theirs = fmpy.simulate_fmu(str(stripped), stop_time=stop, output_interval=1e-4)
    assert _same(ours, theirs) == []


# -- other importers -----------------------------------------------------------------------
def _recorded(fmu_dir, system, steps, h):
    ours = simulate(fmu_dir / f"{system}.ssp", stop_time=steps * h)
    names = list(ours.dtype.names[1:])
    return names, np.column_stack([ours[name] for name in names])


@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
def test_libcosim_and_ecos_run_the_system_fmu(tool, fmu_dir, system_fmu_dir):
    from auv_cosim.importers import drivers as importers

    h = 1e-4
    names, ours = _recorded(fmu_dir, "benchmark-fast-sta", SHORT_STEPS, h)
    rows = (np.arange(SHORT_STEPS) * h)[:, None]
    theirs = importers.run_isolated(importers.run_fmu, tool, str(system_fmu_dir / "benchmark-fast-sta.fmu"), {}, [],
                                    rows, names, h)
    # libcosim initialises inside its first step: its rows start after step 1
    assert np.array_equal(theirs, ours[1:] if tool == "libcosim" else ours)


def test_the_c_host_runs_the_system_fmu(fmu_dir, system_fmu_dir, tmp_path):
    from auv_cosim.importers import drivers as importers
    from tests.test_importers import C_HOST_SOURCE, _c_host_command

    host = tmp_path / "fmi2_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    build = subprocess.run(["gcc", "-std=c99", "-O2", "-I", str(headers), "-o", str(host), str(C_HOST_SOURCE),
                            "-ldl"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    h, path = 1e-3, system_fmu_dir / "auv-fast2-sta.fmu"
    names, ours = _recorded(fmu_dir, "auv-fast2-sta", SHORT_STEPS, h)
    unzipped = Path(fmpy.extract(str(path), unzipdir=str(tmp_path / "unzipped")))
    inputs = tmp_path / "inputs.txt"
    inputs.write_text("".join(f"{k * h!r}\n" for k in range(SHORT_STEPS)))
    command = _c_host_command(host, unzipped, path, {}, [], names, inputs, step=h)
    run = subprocess.run(command, capture_output=True, text=True, env=importers.native_host_environment(),
                         timeout=120)
    assert run.returncode == 0, run.stderr
    table = np.array([[float(v) for v in line.split()] for line in run.stdout.splitlines()])
    assert np.array_equal(table[:, 1:], ours)


def test_an_instance_never_freed_does_not_crash_the_exit(system_fmu_dir):
    code = ("import fmpy, sys; from fmpy.fmi2 import FMU2Slave\n"
            f"path = {str(system_fmu_dir / 'benchmark-fast-sta.fmu')!r}\n"
            "md = fmpy.read_model_description(path)\n"
            "slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(path),"
            " modelIdentifier=md.coSimulation.modelIdentifier, instanceName='kept')\n"
            "slave.instantiate(); slave.setupExperiment(startTime=0.0)\n"
            "slave.enterInitializationMode(); slave.exitInitializationMode()\n"
            "slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
