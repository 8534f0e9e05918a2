"""Fixed-step co-simulation master for SSP 1.0 systems of FMI 2.0 co-simulation FMUs.

The system is read by ssp.ssd_reader (components, connections with
ssc:LinearTransformation, parameter bindings, DefaultExperiment, the OSP step
annotation); each FMU is run through fmpy's FMU2Slave.

Time grid: t_n = t0 + n h (computed, never accumulated). Result row n holds
the values that belong to t_n: row 0 the outputs after initialisation, row n
the outputs after the n-th step [t_{n-1}, t_n].

Initialisation: every component is instantiated, set up (start and stop
time), enters initialization mode and gets its parameters; then the
components exit initialization mode one after the other in SSD Element order,
each after its inputs were set from the outputs of the components that have
already exited. So a controller placed after the plant computes its first
output from the plant's initial state. Connector values start from the
outputs after initialisation, never from zeros.

Coupling over one step [t_n, t_n+1], components in SSD Element order:
  gauss-seidel (default): before its doStep a component's inputs are set from
      the latest outputs: those at t_n+1 of the components already stepped in
      this step, those at t_n of the others. With the order plant, current,
      reference, controllers and no direct feedthrough this is the ideal sampled
      loop u_n+1 = f(x_n+1, r_n+1), the plant integrated over the step with
      u_n and d_n held.
  jacobi: every component reads the outputs at t_n of all the others, so all
      components could step in parallel; a controller then sees the plant one
      step late (u_n+1 = f(x_n, r_n)).
A connection end receives factor * start + offset (ssc:LinearTransformation).

Each run extracts the FMUs once into a temporary folder (removed at the end)
and terminates and frees every instance at the end, also after an error. The
FMUs' libraries stay loaded: dlclose of a pythonfmu library corrupts the heap.

Hot path: per component and step, its inputs are gathered from the result
array into a small buffer (factor * value + offset), then one fmi2SetReal, one
fmi2DoStep and one fmi2GetReal that writes the component's outputs directly
into the preallocated result array; every status is checked. All column
indices and value references are precomputed. The loop runs in C
(ssp/master_loop.c, compiled once per content hash into ~/.cache/auv-cosim and
called through ctypes.PyDLL, so the GIL stays held while the Python FMUs
re-enter the interpreter); without a C compiler the same loop runs in Python
on ctypes prototypes of the FMU's functions.
"""
import ctypes
import hashlib
import io
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)

from ssp.ssd_reader import SspError, read_ssp

COUPLINGS = ("gauss-seidel", "jacobi")
STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
SSV_TO_FMI = {"Real": ("Real",), "Integer": ("Integer", "Enumeration"), "Enumeration": ("Enumeration", "Integer"),
              "Boolean": ("Boolean",), "String": ("String",)}
PROGRESS_CHUNK = 2000  # steps between progress-bar updates

_c_status_call = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
_c_do_step = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


class CosimError(RuntimeError):
    """A failure while simulating: which component, when, and what the FMU logged."""


def _raw(fmu, name, prototype):
    return prototype(ctypes.cast(getattr(fmu.dll, name), ctypes.c_void_p).value)


class _Log:
    """Collects the messages the FMUs log, per instance, through one FMI logger callback."""

    def __init__(self):
        self.messages = []
        self.callbacks = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(self._record)
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        from fmpy.logging import addLoggerProxy  # formats the variadic message in C

        addLoggerProxy(ctypes.byref(self.callbacks))

    def _record(self, environment, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append((instance.decode("utf-8", "replace") if instance else "", status, text))

    def last(self, instance):
        """The error messages instance logged (else its last message), as one line."""
        own = [(s, m) for i, s, m in self.messages if i == instance]
        errors = [m for s, m in own if s >= 3]
        chosen = errors or [m for _, m in own[-1:]]
        return " | ".join(" ".join(m.split()) for m in chosen) or "no message logged"


class _Slave:
    """One component: its FMU instance, variables and raw FMI entry points."""

    def __init__(self, component, unzip_dir, log):
        self.name = component.name
        self.source = component.source
        self.component = component
        self.log = log
        md = read_model_description(str(unzip_dir), validate=False)
        if md.fmiVersion != "2.0":
            raise SspError(f"component {self.name!r} ({Path(self.source).name}): FMI {md.fmiVersion} FMUs are not "
                           "supported (FMI 2.0 only)")
        if md.coSimulation is None:
            raise SspError(f"component {self.name!r} ({Path(self.source).name}) does not support co-simulation")
        self.variables = {v.name: v for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.md = md
        self.unzip_dir = unzip_dir
        self.fmu = None
        self.initialized = False

    def variable(self, name, causalities, role):
        variable = self.variables.get(name)
        if variable is None:
            raise SspError(f"component {self.name!r} ({Path(self.source).name}): {role} {name!r} is not a variable "
                           "of the FMU")
        if variable.causality not in causalities:
            raise SspError(f"component {self.name!r} ({Path(self.source).name}): {role} {name!r} has causality "
                           f"{variable.causality}, expected {' or '.join(causalities)}")
        return variable

    def fail(self, call, t, status=None):
        where = f" at t = {t!r}" if t is not None else ""
        label = f" with {STATUS[status]}" if status is not None and 0 <= status < len(STATUS) else " "
        raise CosimError(f"component {self.name!r} ({Path(self.source).name}): {call} failed{label.rstrip()}{where}: "
                         f"{self.log.last(self.name)}")

    def call(self, call, function, *args, t=None):
        try:
            function(*args)
        except Exception as error:
            status = getattr(error, "status", None)
            if status is None:
                match = re.search(r"status (\d)", str(error))
                status = int(match.group(1)) if match else None
            self.fail(call, t, status)

    def instantiate(self, callbacks):
        md = self.md
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(self.unzip_dir),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        self.call("fmi2Instantiate", self.fmu.instantiate, False, callbacks, False)
        self.handle = self.fmu.component
        self.set_real = _raw(self.fmu, "fmi2SetReal", _c_status_call)
        self.get_real = _raw(self.fmu, "fmi2GetReal", _c_status_call)
        self.do_step = _raw(self.fmu, "fmi2DoStep", _c_do_step)

    def set_parameter(self, parameter):
        variable = self.variable(parameter.name, ("parameter", "input"), f"parameter ({parameter.origin})")
        if variable.type not in SSV_TO_FMI[parameter.type]:
            raise SspError(f"component {self.name!r} ({Path(self.source).name}): parameter {parameter.name!r} is "
                           f"{variable.type} in the FMU but bound as {parameter.type} ({parameter.origin})")
        vr, value, fmu = [variable.valueReference], parameter.value, self.fmu
        setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Enumeration": fmu.setInteger,
                  "Boolean": fmu.setBoolean, "String": fmu.setString}[variable.type]
        self.call(f"setting parameter {parameter.name} = {value!r}: fmi2Set{variable.type}", setter, vr, [value])

    def release(self):
        if self.fmu is None:
            return
        fmu, self.fmu = self.fmu, None
        if self.initialized:
            try:
                fmu.terminate()
            except Exception:
                pass  # the run failed already; freeing matters more than a clean terminate
        try:
            # fmi2FreeInstance without FMU2Slave.freeInstance's dlclose: unloading a pythonfmu library
            # while the interpreter lives on corrupts the heap (glibc aborts at exit in ~40 % of runs)
            fmu.fmi2FreeInstance(fmu.component)
        except Exception:
            pass


def resolve_system(system, fmus_dir="fmus"):
    """Path of the .ssp for a path or a system name (looked up as <fmus_dir>/<name>.ssp)."""
    path = Path(system)
    if path.suffix == ".ssp" or len(path.parts) > 1 or path.is_file():
        return path
    candidate = Path(fmus_dir) / f"{system}.ssp"
    if candidate.is_file():
        return candidate
    known = sorted(p.stem for p in Path(fmus_dir).glob("*.ssp")) if Path(fmus_dir).is_dir() else []
    listing = ", ".join(known) if known else f"none in {fmus_dir} (run 'auv-cosim build')"
    raise SspError(f"unknown system {system!r}; known systems: {listing}")


def _grid(structure, stop_time, step):
    start = structure.start_time
    stop = structure.stop_time if stop_time is None else stop_time
    h = structure.step_size if step is None else step
    if stop is None:
        raise SspError(f"{structure.path.name}: no stop time (the SSD has no DefaultExperiment stopTime); "
                       "give one (--stop-time)")
    if h is None:
        raise SspError(f"{structure.path.name}: no communication step (no osp:FixedStepAlgorithm baseStepSize "
                       "annotation); give one (--step)")
    if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0.0):
        raise SspError(f"communication step {h!r} must be a positive finite number")
    if not (isinstance(stop, (int, float)) and math.isfinite(stop)):
        raise SspError(f"stop time {stop!r} must be a finite number")
    if stop < start:
        raise SspError(f"stop time {stop!r} is before the start time {start!r}")
    steps = int(math.floor((stop - start) / h * (1.0 + 1e-12) + 1e-9))
    return start, float(h), steps


def _outputs_wanted(slaves, outputs):
    """[(slave index, variable name)] of the recorded outputs, in result-column order."""
    index = {s.name: i for i, s in enumerate(slaves)}
    if outputs is None:
        return [(i, name) for i, s in enumerate(slaves) for name in s.outputs]
    chosen = []
    for full in outputs:
        owner, _, name = str(full).partition(".")
        if owner not in index:
            raise SspError(f"output {full!r}: unknown component {owner!r} (components: {', '.join(index)})")
        slave = slaves[index[owner]]
        if name not in slave.outputs:
            raise SspError(f"output {full!r}: {owner!r} has no Real output {name!r} "
                           f"(outputs: {', '.join(slave.outputs)})")
        chosen.append((index[owner], name))
    return chosen


class _Plan:
    """Precomputed per-step work: value references, result columns and staging buffers."""

    def __init__(self, structure, slaves, wanted, coupling):
        index = {s.name: i for i, s in enumerate(slaves)}
        connections = []
        for c in structure.connections:
            source, target = slaves[index[c.start_element]], slaves[index[c.end_element]]
            source.variable(c.start_connector, ("output",), f"connection {c}: start")
            variable = target.variable(c.end_connector, ("input",), f"connection {c}: end")
            if variable.type != "Real" or source.variables[c.start_connector].type != "Real":
                raise SspError(f"connection {c}: only Real variables can be connected")
            connections.append((index[c.start_element], c.start_connector, index[c.end_element], variable, c))
        # recorded columns: the wanted outputs plus every connected source, grouped per component
        needed = {(i, name) for i, name in wanted} | {(i, name) for i, name, _, _, _ in connections}
        self.columns = {}  # (slave index, name) -> column
        self.blocks = []  # per slave: (first column, [vr])
        column = 0
        for i, slave in enumerate(slaves):
            names = [n for n in slave.outputs if (i, n) in needed]
            self.blocks.append((column, names))
            for name in names:
                self.columns[(i, name)] = column
                column += 1
        self.width = column
        self.wanted = wanted
        self.inputs = []  # per slave: [(source index, column, vr, factor, offset)] sorted by vr
        for i in range(len(slaves)):
            mine = [(s, self.columns[(s, name)], v.valueReference, c.factor, c.offset)
                    for s, name, t, v, c in connections if t == i]
            self.inputs.append(sorted(mine, key=lambda entry: entry[2]))
        self.coupling = coupling

    def reads_current_row(self, source, target):
        """True when target, stepped after source in Gauss-Seidel, sees source's new outputs."""
        return self.coupling == "gauss-seidel" and source < target


def simulate(system, stop_time=None, step=None, coupling="gauss-seidel", fmus_dir="fmus", outputs=None,
             progress=False):
    """Co-simulate an SSP system; returns a structured array with "time" then "<component>.<variable>".

    system: path of an .ssp archive or a system name (resolved to <fmus_dir>/<name>.ssp).
    stop_time, step: override the DefaultExperiment stop time and the OSP step annotation.
    outputs: list of "<component>.<variable>" to record (default: every Real output).
    """
    if coupling not in COUPLINGS:
        raise SspError(f"coupling {coupling!r} is not one of {', '.join(COUPLINGS)}")
    structure = read_ssp(resolve_system(system, fmus_dir))
    start, h, steps = _grid(structure, stop_time, step)
    workdir = Path(tempfile.mkdtemp(prefix="auvcosim_master_"))
    slaves = []
    log = _Log()
    try:
        unzipped = {}
        with zipfile.ZipFile(structure.path) as archive:
            for component in structure.components:
                if component.source not in unzipped:
                    target = workdir / f"fmu{len(unzipped)}"
                    try:
                        with zipfile.ZipFile(io.BytesIO(archive.read(component.source))) as fmu:
                            fmu.extractall(target)
                    except zipfile.BadZipFile:
                        raise SspError(f"component {component.name!r}: {component.source} is not an FMU "
                                       "(not a ZIP file)") from None
                    if not (target / "modelDescription.xml").is_file():
                        raise SspError(f"component {component.name!r}: {component.source} has no "
                                       "modelDescription.xml")
                    unzipped[component.source] = target
                slaves.append(_Slave(component, unzipped[component.source], log))
        wanted = _outputs_wanted(slaves, outputs)
        plan = _Plan(structure, slaves, wanted, coupling)
        for slave in slaves:
            for parameter in slave.component.parameters:
                slave.variable(parameter.name, ("parameter", "input"), f"parameter ({parameter.origin})")
        data = np.empty((steps + 1, max(plan.width, 1)))
        stop = start + steps * h
        for slave in slaves:
            slave.instantiate(log.callbacks)
            slave.call("fmi2SetupExperiment", slave.fmu.setupExperiment, None, start, stop, t=start)
            slave.call("fmi2EnterInitializationMode", slave.fmu.enterInitializationMode, t=start)
            slave.initialized = True
            for parameter in slave.component.parameters:
                slave.set_parameter(parameter)
        _initialise(slaves, plan, data, start)
        _run(slaves, plan, data, start, h, steps, progress)
    finally:
        for slave in slaves:
            slave.release()
        shutil.rmtree(workdir, ignore_errors=True)
    return _table(slaves, plan, data, start, h, steps)


def _initialise(slaves, plan, data, t0):
    """Exit initialization in Element order, feeding each component the outputs of those already exited."""
    row = data[0]
    for i, slave in enumerate(slaves):
        ready = [entry for entry in plan.inputs[i] if entry[0] < i]
        if ready:
            values = [row[column] * factor + offset for _, column, _, factor, offset in ready]
            slave.call("fmi2SetReal (inputs before exitInitializationMode)", slave.fmu.setReal,
                       [vr for _, _, vr, _, _ in ready], values, t=t0)
        slave.call("fmi2ExitInitializationMode", slave.fmu.exitInitializationMode, t=t0)
        first, names = plan.blocks[i]
        if names:
            values = slave.fmu.getReal([slave.variables[n].valueReference for n in names])
            row[first:first + len(names)] = values


def _loop_library():
    """run_steps of ssp/master_loop.c, compiled once per content hash; None without a C compiler."""
    global _LOOP
    if _LOOP is not False:
        return _LOOP
    _LOOP = None
    source = Path(__file__).with_name("master_loop.c")
    digest = hashlib.sha256(source.read_bytes()).hexdigest()[:16]
    compiler = shutil.which("gcc") or shutil.which("cc")
    for cache in (Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "auv-cosim",
                  Path(tempfile.gettempdir()) / f"auv-cosim-{os.getuid()}"):
        target = cache / f"master_loop-{digest}.so"
        try:
            if cache.is_dir() and cache.stat().st_uid != os.getuid():
                continue  # never load a library another user could have placed
            if not target.is_file():
                if compiler is None:
                    return None
                cache.mkdir(parents=True, exist_ok=True)
                partial = cache / f".master_loop-{digest}.{os.getpid()}.so"
                done = subprocess.run([compiler, "-shared", "-fPIC", "-O2", "-ffp-contract=off", "-o", str(partial),
                                       str(source)], capture_output=True)
                if done.returncode != 0:
                    return None
                os.replace(partial, target)
            library = ctypes.PyDLL(str(target))  # keeps the GIL: the Python FMUs re-enter it cheaply
        except OSError:
            continue
        run_steps = library.run_steps
        run_steps.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_long, ctypes.c_long,
                              ctypes.c_long, ctypes.c_double, ctypes.c_double, ctypes.c_void_p]
        run_steps.restype = ctypes.c_int
        _LOOP = run_steps
        return _LOOP
    return None


_LOOP = False  # not looked for yet


class _CSlave(ctypes.Structure):
    """struct slave of ssp/master_loop.c."""

    _fields_ = [("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("in_vrs", ctypes.c_void_p), ("in_count", ctypes.c_size_t),
                ("in_index", ctypes.c_void_p), ("in_factor", ctypes.c_void_p), ("in_offset", ctypes.c_void_p),
                ("stage", ctypes.c_void_p), ("out_vrs", ctypes.c_void_p), ("out_count", ctypes.c_size_t),
                ("out_index", ctypes.c_long)]


def _c_stepper(slaves, plan, data, t0, h, run_steps):
    """advance(n_first, n_last) running the steps in master_loop.c."""
    width = data.shape[1]
    table = (_CSlave * len(slaves))()
    keep = []
    for i, slave in enumerate(slaves):
        entries = plan.inputs[i]
        count = len(entries)
        arrays = [(ctypes.c_uint * max(count, 1))(*[vr for _, _, vr, _, _ in entries]),
                  (ctypes.c_long * max(count, 1))(*[column - (0 if plan.reads_current_row(s, i) else width)
                                                    for s, column, _, _, _ in entries]),
                  (ctypes.c_double * max(count, 1))(*[factor for _, _, _, factor, _ in entries]),
                  (ctypes.c_double * max(count, 1))(*[offset for _, _, _, _, offset in entries]),
                  (ctypes.c_double * max(count, 1))()]
        first, names = plan.blocks[i]
        outputs = (ctypes.c_uint * max(len(names), 1))(*[slave.variables[n].valueReference for n in names])
        keep += arrays + [outputs]
        entry = table[i]
        entry.component = slave.handle
        for field in ("set_real", "get_real", "do_step"):
            setattr(entry, field, ctypes.cast(getattr(slave, field), ctypes.c_void_p).value)
        entry.in_vrs, entry.in_index, entry.in_factor, entry.in_offset, entry.stage = map(ctypes.addressof, arrays)
        entry.in_count = count
        entry.out_vrs, entry.out_count, entry.out_index = ctypes.addressof(outputs), len(names), first
    failure = (ctypes.c_long * 3)()
    base = data.ctypes.data

    def advance(n_first, n_last):
        status = run_steps(table, len(slaves), base, width, n_first, n_last, t0, h, failure)
        if status:
            n, i, call = failure
            t = t0 + (n - 1) * h
            slaves[i].fail(("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")[call], t + h if call == 2 else t, status)

    advance.keep = (table, keep)
    return advance


def _python_stepper(slaves, plan, data, t0, h):
    """advance(n_first, n_last) in Python, when no C compiler is available."""
    width = data.shape[1]
    base = data.ctypes.data
    flat = (ctypes.c_double * data.size).from_address(base)
    keep = []
    work = []
    for i, slave in enumerate(slaves):
        entries = plan.inputs[i]
        stage = (ctypes.c_double * max(len(entries), 1))()
        in_vrs = (ctypes.c_uint * max(len(entries), 1))(*[vr for _, _, vr, _, _ in entries])
        gather = tuple((k, column - (0 if plan.reads_current_row(s, i) else width), factor, offset)
                       for k, (s, column, _, factor, offset) in enumerate(entries))
        first, names = plan.blocks[i]
        out_vrs = (ctypes.c_uint * max(len(names), 1))(*[slave.variables[n].valueReference for n in names])
        keep += [stage, in_vrs, out_vrs]
        work.append((slave, slave.handle, slave.set_real, slave.do_step, slave.get_real, ctypes.addressof(in_vrs),
                     len(entries), stage, ctypes.addressof(stage), gather, ctypes.addressof(out_vrs), len(names),
                     first * 8))
    stride = width * 8

    def advance(n_first, n_last):
        for n in range(n_first, n_last + 1):
            t = t0 + (n - 1) * h
            row = base + n * stride
            flat_row = n * width
            for slave, c, set_real, do_step, get_real, in_vrs, in_count, stage, stage_address, gather, out_vrs, \
                    out_count, out_offset in work:
                if in_count:
                    for k, index, factor, offset in gather:
                        stage[k] = flat[flat_row + index] * factor + offset
                    status = set_real(c, in_vrs, in_count, stage_address)
                    if status > 1:
                        slave.fail("fmi2SetReal", t, status)
                status = do_step(c, t, h, 1)
                if status > 1:
                    slave.fail("fmi2DoStep", t, status)
                if out_count:
                    status = get_real(c, out_vrs, out_count, row + out_offset)
                    if status > 1:
                        slave.fail("fmi2GetReal", t + h, status)

    advance.keep = keep
    return advance


def _run(slaves, plan, data, t0, h, steps, progress):
    """The stepping loop: one SetReal, DoStep and GetReal per component per step."""
    run_steps = _loop_library()
    if run_steps is not None:
        advance = _c_stepper(slaves, plan, data, t0, h, run_steps)
    else:
        advance = _python_stepper(slaves, plan, data, t0, h)
    if not progress or steps == 0:
        for n_first in range(1, steps + 1, PROGRESS_CHUNK):
            advance(n_first, min(steps, n_first + PROGRESS_CHUNK - 1))
        return
    from tqdm import tqdm

    with tqdm(total=steps, unit="step", file=sys.stderr, disable=not sys.stderr.isatty(), delay=1.0,
              leave=False) as bar:
        for n_first in range(1, steps + 1, PROGRESS_CHUNK):
            n_last = min(steps, n_first + PROGRESS_CHUNK - 1)
            advance(n_first, n_last)
            bar.update(n_last - n_first + 1)


def _table(slaves, plan, data, t0, h, steps):
    names = [f"{slaves[i].name}.{name}" for i, name in plan.wanted]
    table = np.empty(steps + 1, dtype=[("time", np.float64)] + [(name, np.float64) for name in names])
    table["time"] = t0 + np.arange(steps + 1) * h
    for (i, name), label in zip(plan.wanted, names):
        table[label] = data[:, plan.columns[(i, name)]]
    return table


def write_csv(table, path):
    """CSV with a header line: time, then <component>.<variable>; full double precision."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = table.dtype.names
    columns = np.column_stack([table[name] for name in names])
    np.savetxt(path, columns, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    return path


PLOTS = {
    "auv": [
        ("heading [rad]", [("plant.psi", "psi"), ("reference.psi_r", "psi_r")]),
        ("vertical position [m]", [("plant.z", "z"), ("reference.z_r", "z_r")]),
        ("fin commands [rad]", [("steering.u", "rudder delta_r"), ("diving.u", "stern plane delta_s")]),
        ("sliding variables", [("steering.sigma", "sigma_y"), ("diving.sigma", "sigma_z")]),
        ("steering lumped uncertainty [rad]", [("plant.e_y", "e_y"), ("steering.e_hat", "e_hat_y")]),
        ("diving lumped uncertainty [rad]", [("plant.e_z", "e_z"), ("diving.e_hat", "e_hat_z")]),
    ],
    "benchmark": [
        ("plant states", [("plant.x1", "x1"), ("plant.x2", "x2"), ("plant.x3", "x3")]),
        ("control", [("controller.u", "u")]),
        ("sliding variable", [("controller.sigma", "sigma")]),
        ("lumped uncertainty", [("plant.e", "e"), ("controller.e_hat", "e_hat")]),
    ],
}


def plot(table, path, title):
    """PNG of the main signals: AUV or benchmark layout when its columns exist, else the first component."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = set(table.dtype.names)
    panels = next((panels for panels in PLOTS.values()
                   if all(column in names for _, lines in panels for column, _ in lines)), None)
    if panels is None:
        first = table.dtype.names[1].split(".")[0] if len(table.dtype.names) > 1 else None
        panels = [(f"{first} outputs", [(n, n.split(".", 1)[1]) for n in table.dtype.names[1:]
                                        if n.split(".")[0] == first])]
    rows = (len(panels) + 1) // 2
    columns = 1 if len(panels) == 1 else 2
    figure, axes = plt.subplots(rows, columns, figsize=(6 * columns, 2.6 * rows), squeeze=False, sharex=True)
    for ax, (label, lines) in zip(axes.flat, panels):
        for order, (column, legend) in enumerate(lines):  # the first line (plant, truth) drawn on top
            ax.plot(table["time"], table[column], label=legend, linewidth=0.9, zorder=len(lines) - order,
                    alpha=1.0 if order == 0 else 0.75)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    figure.suptitle(title)
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def run_cli(args):
    """`auv-cosim run`: simulate, write the CSV (and the PNG), print a one-line summary."""
    path = resolve_system(args.system, args.fmus)
    name = path.stem
    began = time.perf_counter()
    table = simulate(path, stop_time=args.stop_time, step=args.step, coupling=args.coupling,
                     fmus_dir=args.fmus, progress=True)
    wall = time.perf_counter() - began
    out = write_csv(table, args.out or Path("results") / f"{name}.csv")
    written = [str(out)]
    if args.plot:
        written.append(str(plot(table, args.plot, f"{name} ({args.coupling})")))
    steps = len(table) - 1
    print(f"{name}: {steps} steps ({args.coupling}) to t = {table['time'][-1]:g} s in {wall:.2f} s wall; "
          f"wrote {', '.join(written)}")
