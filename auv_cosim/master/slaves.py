"""One component of a run: its FMU instance, its variables, its raw FMI entry points and the log of its messages.

Each FMU runs through fmpy's FMU2Slave; the master calls fmi2SetReal, fmi2DoStep and
fmi2GetReal (and fmi2Set/GetInteger, fmi2Set/GetBoolean for Integer and Boolean
connections) through raw ctypes prototypes (see auv_cosim.master.stepping). After
fmi2Fatal no further call is made to any instance of that FMU, not even to free it.
The FMUs' libraries stay loaded: unloading a pythonfmu library runs its
use-after-free at unload (see auv_cosim/fmi/c/fmi2_status_shim.c). So a freed instance's fmpy handle (the
FMU2Slave, with the binary's functions set up: 2.8 ms each, an eighth of a 1 s native run of a five-component
system) is kept for the next instance of the same extracted FMU (_handle); after fmi2Fatal, or a free that
failed, it is not.
"""
import collections
import ctypes
import itertools
import os
import re
import threading
import weakref
from pathlib import Path

from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)

from auv_cosim.master.errors import CosimError
from auv_cosim.ssp_format.reader import SspError

STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
SSV_TO_FMI = {"Real": ("Real",), "Integer": ("Integer", "Enumeration"), "Enumeration": ("Enumeration", "Integer"),
              "Boolean": ("Boolean",), "String": ("String",)}
# SSD connector kind -> FMI causality; SSD connector type -> FMI variable type
CONNECTOR_CAUSALITY = {"input": "input", "output": "output", "parameter": "parameter",
                       "calculatedParameter": "calculatedParameter"}

_c_status_call = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
_c_do_step = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


_EXIT_GUARDED = set()  # paths of FMU binaries whose pythonfmu finaliser runs from an exit handler


def _guard_pythonfmu_exit(fmu):
    """For a pythonfmu FMU built without the project's status shim: reset pythonfmu's interpreter state
    from an exit handler, before the destructor that otherwise writes into freed memory at process exit
    (see auv_cosim/fmi/c/fmi2_status_shim.c); the library is pinned so that the handler stays valid."""
    try:
        finalize = fmu.dll.finalizePythonInterpreter
    except AttributeError:
        return  # not pythonfmu's library (the project's FMUs do this in their shim)
    path = fmu.dll._name
    if path in _EXIT_GUARDED:
        return
    ctypes.CDLL(path, mode=os.RTLD_NOW | os.RTLD_NODELETE)
    libc = ctypes.CDLL(None)
    libc.__cxa_atexit.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    libc.__cxa_atexit(ctypes.cast(finalize, ctypes.c_void_p), None, None)
    _EXIT_GUARDED.add(path)


KEPT_HANDLES = 64  # extracted FMUs whose idle fmpy handles a process keeps (_handle), 0 to inf
_IDLE_HANDLES = collections.OrderedDict()  # (folder, model identifier, GUID) -> [FMU2Slave with no instance]
_HANDLES_LOCK = threading.Lock()


def _handle_key(md, folder):
    return str(folder), md.coSimulation.modelIdentifier, md.guid


def _handle(md, folder, name):
    """fmpy's handle (FMU2Slave) of the FMU extracted into folder, for a new instance named name: one a freed
    instance of this process left (module docstring), else a new one."""
    key = _handle_key(md, folder)
    with _HANDLES_LOCK:
        idle = _IDLE_HANDLES.get(key)
        fmu = idle.pop() if idle else None
    if fmu is None:
        return FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=key[1], instanceName=name)
    fmu.instanceName = name
    return fmu


def _keep_handle(fmu, md, folder):
    """Keep the handle of a cleanly freed instance for the FMU's next one (the last KEPT_HANDLES FMUs')."""
    fmu.component = fmu.callbacks = None
    key = _handle_key(md, folder)
    with _HANDLES_LOCK:
        _IDLE_HANDLES.setdefault(key, []).append(fmu)
        _IDLE_HANDLES.move_to_end(key)
        while len(_IDLE_HANDLES) > KEPT_HANDLES:
            _IDLE_HANDLES.popitem(last=False)


def _raw(fmu, name, prototype):
    return prototype(ctypes.cast(getattr(fmu.dll, name), ctypes.c_void_p).value)


def _dispatch(environment, instance, status, category, message):
    """The one logger of the process: hands a message to the Log whose callbacks the FMU instance got.

    fmpy's message proxy (fmpy.logging.addLoggerProxy, which formats the variadic message in C) keeps a
    single logger for the whole process, the last one it was given: with one logger per Log, a second Log
    took every message of the first one's FMUs, and a Log gone left the proxy calling freed memory. The
    FMI componentEnvironment says which Log a message belongs to.
    """
    log = _LOGS.get(environment or 0)
    if log is not None:
        log.record(instance, status, message)


_LOGS = weakref.WeakValueDictionary()  # componentEnvironment -> Log
_KEYS = itertools.count(1)
_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)


class Log:
    """Collects the messages the FMUs log, per instance, through the FMI logger callback."""

    def __init__(self):
        self.messages = []
        self.key = next(_KEYS)
        _LOGS[self.key] = self
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _DISPATCH
        self.callbacks.componentEnvironment = self.key
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.claim()

    def claim(self):
        """Make _DISPATCH the proxy's logger again (fmpy.simulate_fmu, for one, gives it its own and frees it)."""
        from fmpy.logging import addLoggerProxy

        self.callbacks.logger = _DISPATCH
        addLoggerProxy(ctypes.byref(self.callbacks))

    def record(self, instance, status, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append((instance.decode("utf-8", "replace") if instance else "", status, text))

    def last(self, instance):
        """The error messages instance logged (else its last message), as one line."""
        own = [(s, m) for i, s, m in self.messages if i == instance]
        errors = [m for s, m in own if s >= 3]
        chosen = errors or [m for _, m in own[-1:]]
        return " | ".join(" ".join(m.split()) for m in chosen) or "no message logged"


class Slave:
    """One component: its FMU instance, variables and raw FMI entry points."""

    def __init__(self, component, unzip_dir, log, md):
        """md: the FMU's ModelDescription as fmpy reads it from unzip_dir (auv_cosim.master.fmi3_slave.slave_for);
        the Slaves of one FMU share it, read-only."""
        self.name = component.name
        self.source = component.source
        self.component = component
        self.log = log
        md = self.checked_description(md)
        if md.coSimulation is None:
            raise SspError(f"component {self.name!r} ({Path(self.source).name}) does not support co-simulation")
        self.variables = {v.name: v for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.md = md
        self.unzip_dir = unzip_dir
        self.fmu = None
        self.initialized = False
        self.siblings = [self]  # the instances sharing this FMU's library: an fmi2Fatal ends them all
        self.fatal = False

    def checked_description(self, md):
        """fmpy's ModelDescription of the FMU; SspError unless FMI 2.0 (FMI 3.0: auv_cosim.master.fmi3_slave)."""
        if md.fmiVersion != "2.0":
            raise SspError(f"component {self.name!r} ({Path(self.source).name}): FMI {md.fmiVersion} FMUs are not "
                           "supported (FMI 2.0 and 3.0 only)")
        return md

    @property
    def label(self):
        return f"component {self.name!r} ({Path(self.source).name})"

    def check_connectors(self):
        """Every SSD connector must be a variable of the FMU with the kind and type the SSD declares."""
        for connector in self.component.connectors.values():
            variable = self.variables.get(connector.name)
            if variable is None:
                raise SspError(f"{self.label}: connector {connector.name!r} is not a variable of the FMU")
            if connector.kind not in CONNECTOR_CAUSALITY:
                raise SspError(f"{self.label}: connector {connector.name!r} has kind {connector.kind!r}; supported: "
                               f"{', '.join(CONNECTOR_CAUSALITY)}")
            if variable.causality != CONNECTOR_CAUSALITY[connector.kind]:
                raise SspError(f"{self.label}: connector {connector.name!r} is declared {connector.kind} but the "
                               f"FMU's variable has causality {variable.causality}")
            if connector.type and connector.type != variable.type:
                raise SspError(f"{self.label}: connector {connector.name!r} is declared {connector.type} but the "
                               f"FMU's variable is {variable.type}")

    def variable(self, name, causalities, role):
        variable = self.variables.get(name)
        if variable is None:
            raise SspError(f"{self.label}: {role} {name!r} is not a variable of the FMU")
        if variable.causality not in causalities:
            raise SspError(f"{self.label}: {role} {name!r} has causality {variable.causality}, expected "
                           f"{' or '.join(causalities)}")
        return variable

    def fail(self, call, t, status=None):
        if status == 4:  # fmi2Fatal: no further call to any instance of this FMU
            for sibling in self.siblings:
                sibling.fatal = True
        where = f" at t = {t!r}" if t is not None else ""
        label = f" with {STATUS[status]}" if status is not None and 0 <= status < len(STATUS) else " "
        raise CosimError(f"{self.label}: {call} failed{label.rstrip()}{where}: {self.log.last(self.name)}")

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
        self.fmu = _handle(md, self.unzip_dir, self.name)
        _guard_pythonfmu_exit(self.fmu)
        self.call("fmi2Instantiate", self.fmu.instantiate, False, callbacks, False)
        self.handle = self.fmu.component
        self.set_real = _raw(self.fmu, "fmi2SetReal", _c_status_call)
        self.get_real = _raw(self.fmu, "fmi2GetReal", _c_status_call)
        self.do_step = _raw(self.fmu, "fmi2DoStep", _c_do_step)
        self.set_integer = _raw(self.fmu, "fmi2SetInteger", _c_status_call)  # Integer and Boolean connections
        self.get_integer = _raw(self.fmu, "fmi2GetInteger", _c_status_call)
        self.set_boolean = _raw(self.fmu, "fmi2SetBoolean", _c_status_call)
        self.get_boolean = _raw(self.fmu, "fmi2GetBoolean", _c_status_call)

    def parameter_variable(self, parameter):
        """The FMU variable a parameter binding sets: a parameter, or an input's start value (an input connected to
        nothing keeps it for the whole run), of a matching type."""
        variable = self.variable(parameter.name, ("parameter", "input"), f"parameter ({parameter.origin})")
        if variable.type not in SSV_TO_FMI[parameter.type]:
            raise SspError(f"{self.label}: parameter {parameter.name!r} is {variable.type} in the FMU but bound as "
                           f"{parameter.type} ({parameter.origin})")
        return variable

    def set_parameter(self, parameter):
        variable = self.parameter_variable(parameter)
        vr, value, fmu = [variable.valueReference], parameter.value, self.fmu
        setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Enumeration": fmu.setInteger,
                  "Boolean": fmu.setBoolean, "String": fmu.setString}[variable.type]
        self.call(f"setting parameter {parameter.name} = {value!r}: fmi2Set{variable.type}", setter, vr, [value])

    def release(self):
        if self.fmu is None:
            return
        fmu, self.fmu = self.fmu, None
        if self.fatal:
            return  # after fmi2Fatal the FMU may not be called again, not even to free it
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
            return
        self.freed(fmu)

    def freed(self, fmu):
        """The handle of an instance freed cleanly: kept for the FMU's next instance (module docstring)."""
        _keep_handle(fmu, self.md, self.unzip_dir)
