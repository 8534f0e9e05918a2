"""Run the project's FMUs and .ssp archives in other FMI importers.

Three in-process importers are driven the same way, one FMU at a time:
fmpy's ``FMU2Slave`` (the reference), libcosimpy (OSP libcosim) and ecospy (Ecos).
For each row ``(t_k, inputs...)`` of a recorded input sequence the inputs are set,
the FMU is stepped from t_k by h and the outputs are read. libcosim runs the FMU
as a one-slave execution whose inputs are set between steps by an override
manipulator (applied when the next step commences); Ecos runs a one-model
simulation whose inputs are set through ``set_real`` (applied before its next step).

Whole .ssp archives run unchanged through ``CosimExecution.from_ssp_file`` (their OSP configuration,
ssp/osp.py, through ``CosimExecution.from_osp_config_file``) and
``EcosSimulation(ssp_path=...)``. Both tools use a fixed-step Jacobi scheme: every
FMU steps from the outputs of the previous communication point. Both initialise
alike: start values and parameters are set, all FMUs enter initialization mode,
outputs are propagated to connected inputs once per FMU (while still in
initialization mode), then every FMU exits initialization mode and the outputs
after initialisation are propagated once more before the first step. So a
controller that computes its first output when it exits initialization mode sees
the other FMUs' outputs as read in initialization mode (for the project's slaves:
their start values). Time: libcosim counts integer nanoseconds; Ecos accumulates
t += h in floating point (3000 steps of 1e-3 end 2e-13 away from 3.0).

A crash (e.g. a segfault) inside a native importer would take the calling process
with it; :func:`run_isolated` runs any function of this module in a child process.

A non-Python host (a C program, the Ecos command line) needs the interpreter the
FMUs run on: :func:`native_host_environment` gives LD_PRELOAD, PYTHONHOME and PYTHONPATH.
"""
import ctypes
import importlib
import math
import os
import pickle
import shutil
import site
import subprocess
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[2]  # the project folder (a clone's root)
NANOSECONDS = 1_000_000_000  # libcosim counts time in integer nanoseconds
SSV_NAMESPACE = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"


class ImporterError(RuntimeError):
    """An importer refused a model, a variable or a step; the message names it."""


# -- environment of a non-Python host ----------------------------------------------
def libpython():
    """Path of the shared libpython of the running interpreter (the FMUs run on it)."""
    name = sysconfig.get_config_var("LDLIBRARY")
    folder = sysconfig.get_config_var("LIBDIR")
    path = Path(folder or "") / (name or "")
    shared = bool(name) and (name.endswith(".so") or ".so." in name)
    if not shared or not path.is_file():
        raise ImporterError(f"this Python ({sys.executable}) has no shared libpython "
                            f"(LDLIBRARY = {name!r}, LIBDIR = {folder!r}): a non-Python host cannot load the FMUs")
    return path


def native_host_environment(base=None):
    """Environment for a non-Python FMI host running the project's pythonfmu FMUs.

    The FMUs' library is not linked against libpython: preload it (LD_PRELOAD),
    and point PYTHONHOME at the interpreter's installation (its stdlib) and
    PYTHONPATH at this environment's site-packages.
    """
    environment = dict(os.environ if base is None else base)
    preload = str(libpython())
    if environment.get("LD_PRELOAD"):
        preload = f"{preload}:{environment['LD_PRELOAD']}"
    environment["LD_PRELOAD"] = preload
    environment["PYTHONHOME"] = sys.base_prefix
    paths = [p for p in site.getsitepackages() if os.path.isdir(p)]
    if environment.get("PYTHONPATH"):
        paths.append(environment["PYTHONPATH"])
    environment["PYTHONPATH"] = os.pathsep.join(paths)
    return environment


# -- model description --------------------------------------------------------------
def fmu_variables(fmu_path):
    """name -> fmpy ScalarVariable of the FMU at fmu_path."""
    return {v.name: v for v in read_model_description(str(fmu_path)).modelVariables}


def _lookup(variables, names, fmu_path, causalities):
    found = []
    for name in names:
        variable = variables.get(name)
        if variable is None:
            raise ImporterError(f"{Path(fmu_path).name} has no variable {name!r}")
        if variable.causality not in causalities:
            raise ImporterError(f"{Path(fmu_path).name}: {name!r} is a {variable.causality}, "
                                f"expected {' or '.join(causalities)}")
        found.append(variable)
    return found


def _typed(variable, value):
    kind = variable.type
    if kind == "Real":
        return float(value)
    if kind in ("Integer", "Enumeration"):
        return int(value)
    if kind == "Boolean":
        return bool(value)
    return str(value)


def _check_rows(input_rows, n_inputs, step, start_time):
    rows = np.asarray(input_rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != n_inputs + 1:
        raise ImporterError(f"input rows must have shape (steps, 1 + {n_inputs}), got {rows.shape}")
    if not step > 0.0:
        raise ImporterError(f"step {step!r} must be positive")
    expected = start_time + step * np.arange(len(rows))
    if not np.allclose(rows[:, 0], expected, rtol=0.0, atol=1e-9 * step):
        raise ImporterError("the input rows' times must be start_time + k * step (fixed-step importers)")
    return rows


# -- one FMU, recorded inputs ---------------------------------------------------------
def run_fmu_fmpy(fmu_path, parameters, inputs, input_rows, outputs, step, start_time=0.0):
    """Outputs of one FMU under fmpy's FMU2Slave, the reference importer.

    Returns an array (1 + steps, len(outputs)): row 0 after initialisation, row k+1
    after the step from input_rows[k, 0] with the inputs input_rows[k, 1:].
    """
    variables = fmu_variables(fmu_path)
    rows = _check_rows(input_rows, len(inputs), step, start_time)
    input_refs = [v.valueReference for v in _lookup(variables, inputs, fmu_path, ("input",))]
    output_refs = [v.valueReference for v in _lookup(variables, outputs, fmu_path, ("output", "local"))]
    description = read_model_description(str(fmu_path))
    unzipped = extract(str(fmu_path))
    slave = FMU2Slave(guid=description.guid, unzipDirectory=unzipped,
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="fmu")
    slave.instantiate()
    try:
        for name, value in parameters.items():
            variable = _lookup(variables, [name], fmu_path, ("parameter",))[0]
            setter = {"Real": slave.setReal, "Integer": slave.setInteger, "Enumeration": slave.setInteger,
                      "Boolean": slave.setBoolean, "String": slave.setString}[variable.type]
            setter([variable.valueReference], [_typed(variable, value)])
        slave.setupExperiment(startTime=start_time)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        result = np.empty((len(rows) + 1, len(outputs)))
        result[0] = slave.getReal(output_refs)
        for k, row in enumerate(rows):
            slave.setReal(input_refs, list(row[1:]))
            slave.doStep(currentCommunicationPoint=row[0], communicationStepSize=step)
            result[k + 1] = slave.getReal(output_refs)
        slave.terminate()
    finally:
        slave.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
    return result


def _quiet_libcosim():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)


def _libcosim_set_initial(execution, index, variable, value):
    setter = {"Real": execution.real_initial_value, "Integer": execution.integer_initial_value,
              "Enumeration": execution.integer_initial_value, "Boolean": execution.boolean_initial_value,
              "String": execution.string_initial_value}[variable.type]
    if not setter(index, variable.valueReference, _typed(variable, value)):
        raise ImporterError(f"libcosim refused the initial value {variable.name} = {value!r}")


def run_fmu_libcosim(fmu_path, parameters, inputs, input_rows, outputs, step, start_time=0.0):
    """Outputs of one FMU run as a one-slave libcosim execution.

    Parameters are libcosim initial values; the inputs of each row are set by an
    override manipulator before the step. libcosim initialises inside its first
    step, so there is no row for the outputs after initialisation: the array has
    shape (steps, len(outputs)), row k after the step from input_rows[k, 0].
    """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    if start_time != 0.0:
        raise ImporterError("libcosimpy's from_step_size executions start at t = 0")
    _quiet_libcosim()
    variables = fmu_variables(fmu_path)
    rows = _check_rows(input_rows, len(inputs), step, start_time)
    input_refs = [v.valueReference for v in _lookup(variables, inputs, fmu_path, ("input",))]
    output_refs = [v.valueReference for v in _lookup(variables, outputs, fmu_path, ("output", "local"))]
    execution = CosimExecution.from_step_size(step_nanoseconds(step))
    slave = CosimLocalSlave(str(fmu_path), "fmu")
    index = execution.add_local_slave(slave)
    if index < 0:
        raise ImporterError(f"libcosim could not load {fmu_path}")
    for name, value in parameters.items():
        _libcosim_set_initial(execution, index, _lookup(variables, [name], fmu_path, ("parameter",))[0], value)
    override = CosimManipulator.create_override()
    execution.add_manipulator(override)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    result = np.empty((len(rows), len(outputs)))
    for k, row in enumerate(rows):
        if input_refs and not override.slave_real_values(index, input_refs, list(row[1:])):
            raise ImporterError(f"libcosim refused the inputs at t = {row[0]!r}")
        if not execution.step():
            raise ImporterError(f"libcosim step from t = {row[0]!r} failed: {_libcosim_error()}")
        result[k] = observer.last_real_values(index, output_refs)
    return result


def _libcosim_error():
    from libcosimpy._internal import get_last_error_message

    return get_last_error_message()


def load_ecospy():
    """Import ecospy; its library needs oneTBB loaded globally first (the tbb wheel)."""
    tbb = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if not tbb.is_file():
        raise ImporterError(f"ecospy needs oneTBB: {tbb} is missing (pip install tbb)")
    ctypes.CDLL(str(tbb), mode=ctypes.RTLD_GLOBAL)
    import ecospy

    ecospy.EcosLib.set_log_level("warn")
    return ecospy


def _ecos_set(simulation, identifier, variable, value):
    setter = {"Real": simulation.set_real, "Integer": simulation.set_integer,
              "Enumeration": simulation.set_integer, "Boolean": simulation.set_bool,
              "String": simulation.set_string}[variable.type]
    setter(identifier, _typed(variable, value))


def run_fmu_ecos(fmu_path, parameters, inputs, input_rows, outputs, step, start_time=0.0):
    """Outputs of one FMU run as a one-model Ecos simulation.

    Parameters are set before ``init`` (Ecos applies them in initialization mode);
    the inputs of each row are set with ``set_real`` before the step. Same shape
    as :func:`run_fmu_fmpy` (row 0 after initialisation).
    """
    ecospy = load_ecospy()
    variables = fmu_variables(fmu_path)
    rows = _check_rows(input_rows, len(inputs), step, start_time)
    _lookup(variables, inputs, fmu_path, ("input",))
    _lookup(variables, outputs, fmu_path, ("output", "local"))
    structure = ecospy.EcosSimulationStructure()
    structure.add_model("fmu", str(fmu_path))
    with ecospy.EcosSimulation(structure=structure, step_size=step) as simulation:
        for name, value in parameters.items():
            variable = _lookup(variables, [name], fmu_path, ("parameter",))[0]
            _ecos_set(simulation, f"fmu::{name}", variable, value)
        if not simulation.init(start_time):
            raise ImporterError(f"Ecos could not initialise {Path(fmu_path).name}: "
                                f"{ecospy.EcosLib.get_last_error()}")
        input_ids = [f"fmu::{name}" for name in inputs]
        output_ids = [f"fmu::{name}" for name in outputs]
        result = np.empty((len(rows) + 1, len(outputs)))
        result[0] = [simulation.get_real(i) for i in output_ids]
        for k, row in enumerate(rows):
            for identifier, value in zip(input_ids, row[1:]):
                simulation.set_real(identifier, float(value))
            simulation.step()
            result[k + 1] = [simulation.get_real(i) for i in output_ids]
        simulation.terminate()
    return result


def run_fmu(tool, *args, **kwargs):
    """run_fmu_<tool>(*args, **kwargs) for tool in fmpy, libcosim, ecos."""
    runners = {"fmpy": run_fmu_fmpy, "libcosim": run_fmu_libcosim, "ecos": run_fmu_ecos}
    if tool not in runners:
        raise ImporterError(f"unknown importer {tool!r}; known: {', '.join(runners)}")
    return runners[tool](*args, **kwargs)


def run_fmus(tool, runs):
    """[run_fmu(tool, **run) for run in runs]: several FMUs through one importer, e.g. in one child process."""
    return [run_fmu(tool, **run) for run in runs]


# -- whole .ssp archives ----------------------------------------------------------------
def step_nanoseconds(step):
    """A step in libcosim's integer nanoseconds; refuses steps that are not whole nanoseconds."""
    nanoseconds = round(step * NANOSECONDS)
    if nanoseconds <= 0 or not math.isclose(nanoseconds, step * NANOSECONDS, rel_tol=1e-9):
        raise ImporterError(f"step {step!r} s is not a whole number of nanoseconds")
    return nanoseconds


def _steps(stop_time, step):
    count = round(stop_time / step)
    if count <= 0 or not math.isclose(count * step, stop_time, rel_tol=1e-9):
        raise ImporterError(f"stop time {stop_time!r} is not a positive multiple of the step {step!r}")
    return count


def _split(name):
    component, dot, variable = name.partition(".")
    if not dot:
        raise ImporterError(f"variable {name!r} is not <component>.<variable>")
    return component, variable


def ssp_parameter_set_names(ssp_path):
    """Names of the inline ParameterSets of an .ssp archive's SystemStructure.ssd."""
    with zipfile.ZipFile(ssp_path) as archive:
        root = ET.fromstring(archive.read("SystemStructure.ssd"))
    return sorted({element.get("name") for element in root.iter(f"{{{SSV_NAMESPACE}}}ParameterSet")
                   if element.get("name")})


def _result_array(names, steps):
    return np.zeros(steps, dtype=[("time", float)] + [(name, float) for name in names])


def run_ssp_libcosim(ssp_path, stop_time, step, variables):
    """Real variables '<component>.<variable>' of an .ssp run by libcosim.

    Returns a structured array with "time" and one field per variable, one row per
    communication point after a step (t = h, 2h, ..., stop_time): libcosim
    initialises inside its first step.
    """
    from libcosimpy.CosimExecution import CosimExecution

    _quiet_libcosim()
    steps = _steps(stop_time, step)
    execution = CosimExecution.from_ssp_file(str(ssp_path), step_size=step_nanoseconds(step))
    return _libcosim_rows(execution, Path(ssp_path).name, steps, variables)


def run_osp_libcosim(osp_path, stop_time, step, variables):
    """Real variables '<component>.<variable>' of an OSP configuration (an OspSystemStructure.xml file, or a
    folder holding one) run by libcosim's ``CosimExecution.from_osp_config_file``, whose BaseStepSize must be
    step; rows as in :func:`run_ssp_libcosim`."""
    from libcosimpy.CosimExecution import CosimExecution

    _quiet_libcosim()
    steps = _steps(stop_time, step)
    try:
        execution = CosimExecution.from_osp_config_file(str(osp_path))
    except AssertionError as error:  # libcosimpy asserts on a configuration libcosim refuses
        raise ImporterError(f"libcosim refused {Path(osp_path).name}: {error}") from None
    return _libcosim_rows(execution, Path(osp_path).name, steps, variables)


def run_libcosim_many(runs):
    """[run_osp_libcosim(...) or run_ssp_libcosim(...)] of runs [(kind "osp" or "ssp", path, stop_time, step,
    variables)]: several libcosim runs in one process (e.g. one child of run_isolated)."""
    runners = {"osp": run_osp_libcosim, "ssp": run_ssp_libcosim}
    return [runners[kind](path, stop_time, step, variables) for kind, path, stop_time, step, variables in runs]


def _libcosim_rows(execution, label, steps, variables):
    """Step a libcosim execution steps times, recording the Real variables after each step."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver

    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    references = {index: {v.name.decode(): v for v in execution.slave_variables(index)}
                  for index in slaves.values()}
    per_slave = {}  # slave index -> ([reference], [field name])
    for name in variables:
        component, variable = _split(name)
        if component not in slaves:
            raise ImporterError(f"libcosim: {label} has no component {component!r}")
        description = references[slaves[component]].get(variable)
        if description is None or description.type != CosimVariableType.REAL.value:
            raise ImporterError(f"libcosim: component {component!r} has no Real variable {variable!r}")
        wanted, names = per_slave.setdefault(slaves[component], ([], []))
        wanted.append(description.reference)
        names.append(name)
    result = _result_array(variables, steps)
    for k in range(steps):
        if not execution.step():
            raise ImporterError(f"libcosim step {k} of {label} failed: {_libcosim_error()}")
        row = result[k]
        row["time"] = execution.status().current_time / NANOSECONDS
        for index, (wanted, names) in per_slave.items():
            for name, value in zip(names, observer.last_real_values(index, wanted)):
                row[name] = value
    return result


def run_ssp_ecos(ssp_path, stop_time, step, variables, parameter_set=None):
    """Real variables '<component>.<variable>' of an .ssp run by Ecos.

    Ecos applies an inline ParameterSet only when ``init`` names it: by default the
    archive's single ParameterSet name is used. Rows as in :func:`run_ssp_libcosim`.
    """
    ecospy = load_ecospy()
    steps = _steps(stop_time, step)
    if parameter_set is None:
        names = ssp_parameter_set_names(ssp_path)
        if len(names) > 1:
            raise ImporterError(f"{Path(ssp_path).name} has several parameter sets ({', '.join(names)}): name one")
        parameter_set = names[0] if names else None
    identifiers = ["{}::{}".format(*_split(name)) for name in variables]
    with ecospy.EcosSimulation(ssp_path=str(ssp_path), step_size=step) as simulation:
        if not simulation.init(0.0, parameter_set):
            raise ImporterError(f"Ecos could not initialise {Path(ssp_path).name}: {ecospy.EcosLib.get_last_error()}")
        result = _result_array(variables, steps)
        for k in range(steps):
            result["time"][k] = simulation.step()
            for name, identifier in zip(variables, identifiers):
                result[name][k] = simulation.get_real(identifier)
        simulation.terminate()
    return result


def ecos_command_line(directory):
    """The Ecos command-line program of the ecospy wheel, copied into directory and made executable.

    The wheel ships it without the execute permission; it needs oneTBB on
    LD_LIBRARY_PATH and, being a non-Python host, native_host_environment().
    """
    source = Path(load_ecospy().__file__).parent / "binaries" / "ecos"
    if not source.is_file():
        raise ImporterError(f"the ecospy installation has no command-line program ({source})")
    target = Path(directory) / "ecos"
    shutil.copyfile(source, target)
    target.chmod(0o755)
    return target


def run_ssp_ecos_cli(ssp_path, stop_time, step, variables, directory, parameter_set=None):
    """Real variables '<component>.<variable>' of an .ssp run by the Ecos command line (`ecos simulate`).

    Runs in directory, where Ecos writes <system>.csv (values with 6 decimals).
    Rows as in :func:`run_ssp_libcosim`.
    """
    directory = Path(directory)
    program = ecos_command_line(directory)
    if parameter_set is None:
        names = ssp_parameter_set_names(ssp_path)
        if len(names) > 1:
            raise ImporterError(f"{Path(ssp_path).name} has several parameter sets ({', '.join(names)}): name one")
        parameter_set = names[0] if names else None
    environment = native_host_environment()
    tbb = str(Path(sys.prefix) / "lib")
    environment["LD_LIBRARY_PATH"] = os.pathsep.join(filter(None, [tbb, environment.get("LD_LIBRARY_PATH")]))
    command = [str(program), "simulate", "--path", str(Path(ssp_path).resolve()), "--stopTime", repr(stop_time),
               "--stepSize", repr(step), "-l", "warn"] + (["--parameterSet", parameter_set] if parameter_set else [])
    before = set(directory.glob("*.csv"))
    run = subprocess.run(command, cwd=directory, capture_output=True, text=True, env=environment, timeout=600)
    if run.returncode != 0:
        raise ImporterError(f"ecos simulate failed (exit code {run.returncode}): {run.stderr.strip()[-500:]}")
    written = sorted(set(directory.glob("*.csv")) - before)
    if len(written) != 1:
        raise ImporterError(f"ecos simulate wrote {len(written)} CSV files in {directory}, expected one")
    table = np.genfromtxt(written[0], delimiter=",", names=True, deletechars="", autostrip=True)
    columns = {name.split("[")[0].replace("::", "."): name for name in table.dtype.names}
    missing = [name for name in variables if name not in columns]
    if missing:
        raise ImporterError(f"ecos simulate wrote no column for {', '.join(missing)}")
    steps = _steps(stop_time, step)
    if len(table) != steps + 1:
        raise ImporterError(f"ecos simulate wrote {len(table)} rows, expected {steps + 1}")
    result = _result_array(variables, steps)
    result["time"] = table["time"][1:]
    for name in variables:
        result[name] = table[columns[name]][1:]
    return result


# -- crash isolation ----------------------------------------------------------------------
class ImporterCrash(RuntimeError):
    """The child process running an importer died without an answer (e.g. a segfault)."""


def _child_main(result_path):
    """Entry point of the child of run_isolated: call, pickle the answer to result_path."""
    module, name, args, kwargs = pickle.load(sys.stdin.buffer)
    try:
        answer = (True, getattr(importlib.import_module(module), name)(*args, **kwargs))
    except Exception as error:  # reported to the parent, never lost
        answer = (False, f"{type(error).__name__}: {error}")
    with open(result_path, "wb") as result:
        pickle.dump(answer, result)


def run_isolated(function, *args, timeout=600.0, **kwargs):
    """function(*args, **kwargs) in a fresh Python process; function must be module-level.

    Returns its result; raises ImporterError with the child's message if it raised,
    ImporterCrash if the child died (a signal, e.g. a segfault) or ran out of time.
    """
    payload = pickle.dumps((function.__module__, function.__qualname__, args, kwargs))
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), environment.get("PYTHONPATH")]))
    with tempfile.TemporaryDirectory(prefix="auvcosim_isolated_") as folder:
        result_path = Path(folder) / "result.pickle"
        command = [sys.executable, "-c", "import sys, auv_cosim.importers.drivers as m; m._child_main(sys.argv[1])",
                   str(result_path)]
        try:
            child = subprocess.run(command, input=payload, capture_output=True, timeout=timeout, env=environment)
        except subprocess.TimeoutExpired:
            raise ImporterCrash(f"{function.__name__} gave no answer within {timeout} s") from None
        if not result_path.is_file():
            cause = f"signal {-child.returncode}" if child.returncode < 0 else f"exit code {child.returncode}"
            tail = child.stderr.decode(errors="replace").strip().splitlines()[-5:]
            raise ImporterCrash(f"{function.__name__} died in its child process ({cause}): " + " | ".join(tail))
        with open(result_path, "rb") as result:
            ok, value = pickle.load(result)
    if not ok:
        raise ImporterError(value)
    return value
