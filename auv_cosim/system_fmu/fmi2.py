"""FMI 2.0 co-simulation FMUs called through plain ctypes: one library, one instance, the importer's callbacks.

A system FMU runs inside whatever interpreter its importer has, so it calls its inner
FMUs without fmpy: fmpy pulls in attrs and numpy, which that interpreter need not have
(bundling all three made a 53.7 MB FMU tied to one Python version and platform), and a
bundled copy would shadow the importer's own fmpy in libcosimpy and ecospy
(docs/design/composite-fmu.md). Only the functions the system FMU calls are declared.
"""
import ctypes
import platform
import sys
from pathlib import Path

STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
CO_SIMULATION = 1  # fmi2Type fmi2CoSimulation

# the prototypes the master's stepping loop calls (auv_cosim.master.stepping): set/get Real, doStep
values_call = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
do_step_call = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
# fmi2CallbackLogger with the first variadic argument read as a string: exact for the format "%s"
text_logger = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                               ctypes.c_char_p, ctypes.c_char_p)
# what format_logger (format_logger.c) forwards: the message already formatted
formatted_logger = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                    ctypes.c_char_p)


class CallbackFunctions(ctypes.Structure):
    """fmi2CallbackFunctions."""

    _fields_ = [("logger", ctypes.c_void_p), ("allocateMemory", ctypes.c_void_p), ("freeMemory", ctypes.c_void_p),
                ("stepFinished", ctypes.c_void_p), ("componentEnvironment", ctypes.c_void_p)]


class LoggerEnvironment(ctypes.Structure):
    """struct logger_environment of format_logger.c."""

    _fields_ = [("forward", ctypes.c_void_p), ("context", ctypes.c_void_p)]


class FmiCallError(Exception):
    """An FMI call returned fmi2Error or worse (or fmi2Instantiate returned NULL)."""

    def __init__(self, call, status):
        super().__init__(f"{call} returned {STATUS[status] if 0 <= status < len(STATUS) else status}")
        self.call, self.status = call, status


def platform_folder():
    """The FMI 2.0 binaries folder of this process's platform."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    system = {"Linux": "linux", "Windows": "win", "Darwin": "darwin"}.get(platform.system(), platform.system())
    return system + bits


def library_path(unzip_dir, model_identifier):
    extension = {"win": ".dll", "dar": ".dylib"}.get(platform_folder()[:3], ".so")
    return Path(unzip_dir) / "binaries" / platform_folder() / f"{model_identifier}{extension}"


def _c_library():
    if platform.system() == "Windows":
        return ctypes.cdll.msvcrt
    return ctypes.CDLL(None)


class Messages:
    """The messages the inner FMUs log, per instance, through one fmi2CallbackFunctions.

    With format_logger (format_logger.c, shipped compiled in the system FMU) every printf
    format is honoured; without it a message logged with the format "%s" (as pythonfmu
    and the project's FMUs do) is read exactly, any other format is kept as written.
    """

    def __init__(self, format_logger=None):
        self.entries = []
        c = _c_library()
        self.callbacks = CallbackFunctions()
        self.callbacks.allocateMemory = ctypes.cast(c.calloc, ctypes.c_void_p).value
        self.callbacks.freeMemory = ctypes.cast(c.free, ctypes.c_void_p).value
        if format_logger is not None:
            self._forward = formatted_logger(self._formatted)
            self._environment = LoggerEnvironment(ctypes.cast(self._forward, ctypes.c_void_p).value, None)
            self.callbacks.logger = ctypes.cast(format_logger, ctypes.c_void_p).value
            self.callbacks.componentEnvironment = ctypes.addressof(self._environment)
        else:
            self._forward = text_logger(self._raw)
            self.callbacks.logger = ctypes.cast(self._forward, ctypes.c_void_p).value

    def _formatted(self, context, instance, status, category, text):
        self._record(instance, status, text)

    def _raw(self, environment, instance, status, category, message, first_argument):
        self._record(instance, status, first_argument if message == b"%s" else message)

    def _record(self, instance, status, text):
        self.entries.append((instance.decode("utf-8", "replace") if instance else "", status,
                             " ".join(text.decode("utf-8", "replace").split()) if text else ""))

    def take(self):
        """The messages logged since the last take, oldest first: [(instance, status, text)]."""
        entries, self.entries = self.entries, []
        return entries


class Library:
    """An FMU's shared library with the FMI 2.0 functions a system FMU calls, prototyped."""

    def __init__(self, unzip_dir, model_identifier):
        self.path = library_path(unzip_dir, model_identifier)
        self.dll = ctypes.CDLL(str(self.path))
        self._prototype("fmi2Instantiate", ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                        ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int)
        self._prototype("fmi2FreeInstance", None, ctypes.c_void_p)
        self._prototype("fmi2SetupExperiment", ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_double,
                        ctypes.c_double, ctypes.c_int, ctypes.c_double)
        for name in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate"):
            self._prototype(name, ctypes.c_int, ctypes.c_void_p)
        for kind in ("Real", "Integer", "Boolean", "String"):
            for verb in ("Set", "Get"):
                self._prototype(f"fmi2{verb}{kind}", ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                                ctypes.c_size_t, ctypes.c_void_p)
        self._prototype("fmi2GetFMUstate", ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
        self._prototype("fmi2SetFMUstate", ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
        self._prototype("fmi2FreeFMUstate", ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
        self._prototype("fmi2SerializedFMUstateSize", ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                        ctypes.c_void_p)
        self._prototype("fmi2SerializeFMUstate", ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                        ctypes.c_size_t)
        self._prototype("fmi2DeSerializeFMUstate", ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                        ctypes.c_size_t, ctypes.c_void_p)
        self.set_real = values_call(ctypes.cast(self.dll.fmi2SetReal, ctypes.c_void_p).value)
        self.get_real = values_call(ctypes.cast(self.dll.fmi2GetReal, ctypes.c_void_p).value)
        self.do_step = do_step_call(ctypes.cast(self.dll.fmi2DoStep, ctypes.c_void_p).value)

    def _prototype(self, name, restype, *argtypes):
        function = getattr(self.dll, name)
        function.restype, function.argtypes = restype, list(argtypes)


class Variable:
    """What the master's stepping loop needs of a variable: its value reference."""

    __slots__ = ("valueReference",)

    def __init__(self, value_reference):
        self.valueReference = value_reference


class Instance:
    """One instance of an FMU: every call checked; a status of fmi2Error or worse raises FmiCallError."""

    def __init__(self, library, name, guid, unzip_dir, messages, output_references):
        self.library, self.name = library, name
        self.set_real, self.get_real, self.do_step = library.set_real, library.get_real, library.do_step
        self.variables = {variable: Variable(vr) for variable, vr in output_references.items()}
        self.fatal = False
        resources = (Path(unzip_dir) / "resources").absolute().as_uri()
        self.handle = library.dll.fmi2Instantiate(name.encode("utf-8"), CO_SIMULATION, guid.encode("utf-8"),
                                                  resources.encode("utf-8"), ctypes.byref(messages.callbacks), 0, 0)
        if not self.handle:
            raise FmiCallError("fmi2Instantiate", 3)

    def _check(self, call, status):
        if status > 1:
            if status == 4:
                self.fatal = True  # no further call to this instance, not even to free it
            raise FmiCallError(call, status)

    def setup_experiment(self, start, stop):
        self._check("fmi2SetupExperiment", self.library.dll.fmi2SetupExperiment(
            self.handle, 0, 0.0, start, stop is not None, 0.0 if stop is None else stop))

    def enter_initialization_mode(self):
        self._check("fmi2EnterInitializationMode", self.library.dll.fmi2EnterInitializationMode(self.handle))

    def exit_initialization_mode(self):
        self._check("fmi2ExitInitializationMode", self.library.dll.fmi2ExitInitializationMode(self.handle))

    def set_values(self, kind, references, values):
        """fmi2Set<kind> of values (floats, ints, bools or strs) at the value references."""
        count = len(references)
        array = _values_array(kind, values)
        status = getattr(self.library.dll, f"fmi2Set{kind}")(self.handle, (ctypes.c_uint * count)(*references),
                                                              count, array)
        self._check(f"fmi2Set{kind}", status)

    def get_reals(self, references, target):
        """fmi2GetReal of the value references into target, a C array of doubles (or its address)."""
        count = len(references)
        self._check("fmi2GetReal", self.library.dll.fmi2GetReal(self.handle, (ctypes.c_uint * count)(*references),
                                                                 count, target))

    def get_state(self):
        """The FMU's state as serialised bytes (fmi2GetFMUstate, fmi2SerializeFMUstate, fmi2FreeFMUstate)."""
        dll, state, size = self.library.dll, ctypes.c_void_p(), ctypes.c_size_t()
        self._check("fmi2GetFMUstate", dll.fmi2GetFMUstate(self.handle, ctypes.byref(state)))
        try:
            self._check("fmi2SerializedFMUstateSize",
                        dll.fmi2SerializedFMUstateSize(self.handle, state, ctypes.byref(size)))
            data = ctypes.create_string_buffer(size.value)
            self._check("fmi2SerializeFMUstate", dll.fmi2SerializeFMUstate(self.handle, state, data, size.value))
            return data.raw
        finally:
            dll.fmi2FreeFMUstate(self.handle, ctypes.byref(state))

    def set_state(self, data):
        """Set the state serialised in data (fmi2DeSerializeFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate)."""
        dll, state = self.library.dll, ctypes.c_void_p()
        self._check("fmi2DeSerializeFMUstate", dll.fmi2DeSerializeFMUstate(self.handle, data, len(data),
                                                                             ctypes.byref(state)))
        try:
            self._check("fmi2SetFMUstate", dll.fmi2SetFMUstate(self.handle, state))
        finally:
            dll.fmi2FreeFMUstate(self.handle, ctypes.byref(state))

    def terminate(self):
        self._check("fmi2Terminate", self.library.dll.fmi2Terminate(self.handle))

    def free(self):
        """fmi2FreeInstance, unless the FMU returned fmi2Fatal; the library stays loaded (pythonfmu's
        library runs a use-after-free when it is unloaded while the interpreter lives on)."""
        handle, self.handle = self.handle, None
        if handle and not self.fatal:
            self.library.dll.fmi2FreeInstance(handle)


def _values_array(kind, values):
    count = len(values)
    if kind == "Real":
        return (ctypes.c_double * count)(*values)
    if kind == "Integer":
        return (ctypes.c_int * count)(*values)
    if kind == "Boolean":
        return (ctypes.c_int * count)(*[1 if value else 0 for value in values])
    return (ctypes.c_char_p * count)(*[value.encode("utf-8") for value in values])
