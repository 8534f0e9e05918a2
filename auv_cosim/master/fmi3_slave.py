"""FMI 3.0 co-simulation FMUs in the master: a system may mix FMI 2.0 and FMI 3.0 components.

An Fmi3Slave is a Slave (auv_cosim.master.slaves) whose FMU runs through fmpy's FMU3Slave. What the master
asks of a slave keeps its FMI 2.0 form: the variables in FMI 2.0's type names (Float64 as Real, Int32 as
Integer: auv_cosim.ssp_format.fmi_versions), the set-up calls through Fmi2Terms (fmi2SetupExperiment's
experiment goes with fmi3EnterInitializationMode, setReal is fmi3SetFloat64, ...), and the raw entry points
of the stepping loops (set_real, do_step, get_real, ... with FMI 2.0's prototypes) are the functions of
fmi3_calls.c, given as the component handle the address of a struct that holds the instance and its fmi3
entry points. So master_loop.c and the Python loop run an FMI 3.0 instance as they run an FMI 2.0 one, with
the same arithmetic and the same order of calls. The instance is created with eventModeUsed = false and
earlyReturnAllowed = false: its step mode follows initialisation mode directly. fmi3_calls.c is compiled
once per content hash, as master_loop.c is; without a C compiler an FMI 3.0 component is refused by name.
"""
import ctypes

from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave

from auv_cosim.master.errors import CosimError
from auv_cosim.master.slaves import Slave, _c_do_step, _c_status_call
from auv_cosim.master.stepping import compiled_library
from auv_cosim.ssp_format import fmi_versions


class _Fmi3Calls(ctypes.Structure):
    """struct fmi3_slave of auv_cosim/master/fmi3_calls.c: an instance and its fmi3 entry points."""

    _fields_ = [(name, ctypes.c_void_p) for name in ("instance", "set_float64", "get_float64", "do_step",
                                                      "set_int32", "get_int32", "set_boolean", "get_boolean")]


FMI3_FUNCTIONS = {"set_float64": "fmi3SetFloat64", "get_float64": "fmi3GetFloat64", "do_step": "fmi3DoStep",
                  "set_int32": "fmi3SetInt32", "get_int32": "fmi3GetInt32", "set_boolean": "fmi3SetBoolean",
                  "get_boolean": "fmi3GetBoolean"}
# the Slave's raw entry point -> (the function of fmi3_calls.c, its prototype)
ADAPTERS = {"set_real": ("fmi3_set_real", _c_status_call), "get_real": ("fmi3_get_real", _c_status_call),
            "do_step": ("fmi3_do_step", _c_do_step), "set_integer": ("fmi3_set_integer", _c_status_call),
            "get_integer": ("fmi3_get_integer", _c_status_call), "set_boolean": ("fmi3_set_boolean", _c_status_call),
            "get_boolean": ("fmi3_get_boolean", _c_status_call)}


def _calls_library():
    global _LIBRARY
    if _LIBRARY is False:
        _LIBRARY = compiled_library("fmi3_calls.c", lambda path: ctypes.PyDLL(str(path)))
    return _LIBRARY


_LIBRARY = False  # not looked for yet


class Fmi2Terms:
    """An FMU3Slave behind the FMI 2.0 calls the master makes of a slave's fmu (auv_cosim.master.run, session)."""

    def __init__(self, fmu):
        self.fmu = fmu
        self.experiment = {}
        self.setReal, self.getReal = fmu.setFloat64, fmu.getFloat64
        self.setInteger, self.getInteger = fmu.setInt32, fmu.getInt32
        self.setBoolean, self.getBoolean, self.setString = fmu.setBoolean, fmu.getBoolean, fmu.setString
        self.exitInitializationMode, self.terminate, self.reset = (fmu.exitInitializationMode, fmu.terminate,
                                                                   fmu.reset)

    @property
    def component(self):
        return self.fmu.component

    def setupExperiment(self, tolerance=None, startTime=0.0, stopTime=None):
        """FMI 3.0 has no such call: the experiment goes with fmi3EnterInitializationMode."""
        self.experiment = {"tolerance": tolerance, "startTime": startTime, "stopTime": stopTime}

    def enterInitializationMode(self):
        return self.fmu.enterInitializationMode(**self.experiment)

    def fmi2FreeInstance(self, component):
        self.fmu.fmi3FreeInstance(component)  # FMU3Slave.freeInstance's dlclose too, as for FMI 2.0: not done


class Fmi3Slave(Slave):
    """One FMI 3.0 co-simulation component of a run."""

    def checked_description(self, md):
        return fmi_versions.in_fmi2_terms(md)

    def freed(self, fmu):
        """Nothing kept: each FMI 3.0 instance sets up its own fmpy handle (Fmi2Terms adapts it)."""

    def instantiate(self, callbacks):
        library = _calls_library()
        if library is None:
            raise CosimError(f"{self.label}: an FMI 3.0 FMU needs a C compiler (gcc or cc) for the master's FMI 3.0 "
                             "calls (auv_cosim/master/fmi3_calls.c)")
        md = self.md
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(self.unzip_dir),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        self._log_message = self._recorder()
        self.call("fmi3InstantiateCoSimulation", fmu.instantiate, False, False, False, False, self._log_message)
        self.fmu = Fmi2Terms(fmu)
        self.calls = _Fmi3Calls(fmu.component, *(ctypes.cast(getattr(fmu.dll, FMI3_FUNCTIONS[field]),
                                                             ctypes.c_void_p).value
                                                 for field, _ in _Fmi3Calls._fields_[1:]))
        self.handle = ctypes.addressof(self.calls)
        for entry, (function, prototype) in ADAPTERS.items():
            setattr(self, entry, prototype(ctypes.cast(getattr(library, function), ctypes.c_void_p).value))

    def _recorder(self):
        """The instance's logMessage: its messages into the run's log under the component's name."""
        name, log = self.name.encode(), self.log

        def record(environment, status, category, message):
            log.record(name, status, message)

        return record


def slave_for(component, unzip_dir, log, md=None):
    """The Slave of a component: an Fmi3Slave for an FMI 3.0 FMU, else a Slave (which refuses all but FMI 2.0);
    md: the FMU's ModelDescription (default: read from unzip_dir)."""
    md = read_model_description(str(unzip_dir), validate=False) if md is None else md
    return (Fmi3Slave if md.fmiVersion.startswith("3.") else Slave)(component, unzip_dir, log, md)
