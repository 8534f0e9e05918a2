"""The pythonfmu slave of a system FMU: the system's outputs and bound parameters as FMI variables.

Variables (value references in this order):
  outputs      every Real output of every component, named "<component>.<variable>" as the
               CSV of ``auv-cosim run`` names its columns, in the same order;
  coupling     String parameter, "gauss-seidel" (default) or "jacobi";
  parameters   every parameter the SSD binds, "<component>.<parameter>", its bound value as
               start; fixed: settable until initialisation, then read-only.
The DefaultExperiment is the system's start and stop time and its step. A doStep runs
communicationStepSize / step inner steps, which must be a whole number, at most MAX_INNER_STEPS. Errors are
logged with status fmi2Error and the slave returns; the build's status shim
(auv_cosim/fmi/c/fmi2_status_shim.c) hands fmi2Error to the importer.
"""
import json
import math
import sys
from pathlib import Path

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from auv_cosim.fmi import fmu_state
from auv_cosim.fmi.calling_sequence import STATE_REPORT_CATEGORY
from auv_cosim.fmi.slave import UnitReal
from auv_cosim.master.stepping import COUPLINGS
from auv_cosim.system_fmu.system import InnerFailure, System

CONFIG = "system.json"  # in the FMU's resources, written by auv_cosim.builder.system_fmus
STATE_HEADER = b"auv-cosim system FMU state 1 sha256:"  # then 64 hex digits of the JSON's digest, a newline, JSON
MAX_INNER_STEPS = 1_000_000  # per doStep (1000 s at a 1 ms step): a longer communication step is refused
TYPES = {"Real": (Real, float), "Integer": (Integer, int), "Boolean": (Boolean, bool), "String": (String, str)}
# pythonfmu 0.7 releases one reference to the slave module's namespace per fmi2Instantiate (see
# auv_cosim.fmi.slave): each instance adds the reference that fmi2Instantiate takes back
_MODULE_NAMESPACES = []


class SystemSlave(Fmi2Slave):
    """One system as one FMU; a system FMU's slave class is a subclass that sets nothing."""

    author = "auv-cosim"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        _MODULE_NAMESPACES.append(vars(sys.modules[type(self).__module__]))
        self.config = json.loads((Path(self.resources) / CONFIG).read_text(encoding="utf-8"))
        config = self.config
        self.description = f"The system {config['system']} as one FMU: {config['summary']}"
        self.default_experiment = DefaultExperiment(start_time=config["start_time"], stop_time=config["stop_time"],
                                                    step_size=config["step_size"])
        self.start_time, self.stop_time = config["start_time"], None
        self.system = None  # the inner FMUs, from initialisation (or a restored state) on
        self.failure = None  # why initialisation failed
        self.initializing = self.terminated = False
        self.coupling = COUPLINGS[0]
        self._next_time = self._last_step = self._last_count = None  # the last step, for the fast path
        self._stop_bound = math.inf
        self.values = {}  # parameter name -> value
        self._parameters = {}  # value reference -> (name, FMI type, component index, inner value reference)
        self._outputs = len(config["outputs"])
        for name, unit, description in config["outputs"]:
            self._declare(UnitReal(name, unit, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.calculated, description=description))
        self._declare_parameter("coupling", "String", None, COUPLINGS[0], "coupling of the components over a step: "
                                "gauss-seidel (in SSD order, each sees the new outputs of those before it) or "
                                "jacobi (each sees the outputs at the start of the step)", None)
        for name, kind, unit, start, description, component, vr in config["parameters"]:
            self._declare_parameter(name, kind, unit, start, description, (component, vr))

    def _declare(self, variable):
        self.register_variable(variable, nested=False)
        return variable.value_reference

    def _declare_parameter(self, name, kind, unit, start, description, inner):
        options = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                       initial=Fmi2Initial.exact, description=description)
        variable = UnitReal(name, unit, **options) if kind == "Real" else TYPES[kind][0](name, **options)
        reference = self._declare(variable)
        self.values[name] = start
        self._parameters[reference] = (name, kind) + (inner or (None, None))

    # -- messages -------------------------------------------------------------------
    def _error(self, message):
        # pythonfmu hands the message to a printf-style logger: '%' is escaped
        self.log(f"{self.instance_name}: {message}".replace("%", "%%"), Fmi2Status.error)
        return False

    def _forward_messages(self, system=None):
        """Hand the messages of the inner FMUs (of system, default this instance's) to the importer's logger."""
        system = system or self.system
        if system is not None and system.messages.entries:
            for instance, status, text in system.messages.take():
                self.log(f"{instance}: {text}".replace("%", "%%"), Fmi2Status(min(max(status, 0), 4)))

    # -- get and set ------------------------------------------------------------------
    def get_real(self, vrs):
        system = self.system
        if system is not None and max(vrs, default=-1) < self._outputs:  # the fast path: outputs only
            buffer, current = system.buffer, system.current
            return [buffer[current + vr] for vr in vrs]
        return [self._get(vr, "Real") for vr in vrs]

    def _get(self, vr, kind):
        if kind == "Real" and 0 <= vr < self._outputs:
            if self.system is None and self.initializing and self.failure is None:
                self._start()  # outputs read in initialisation mode follow the parameters set so far
            if self.system is None:
                self._error(f"getReal: output {self.config['outputs'][vr][0]} has no value before initialisation")
                return 0.0
            return self.system.buffer[self.system.current + vr]
        entry = self._parameters.get(vr)
        if entry is None or entry[1] != kind:
            self._error(f"get{kind}: value reference {vr} is not a {kind} variable")
            return TYPES[kind][1]()
        return self.values[entry[0]]

    def get_integer(self, vrs):
        return [self._get(vr, "Integer") for vr in vrs]

    def get_boolean(self, vrs):
        return [self._get(vr, "Boolean") for vr in vrs]

    def get_string(self, vrs):
        return [self._get(vr, "String") for vr in vrs]

    def _set(self, kind, vrs, values):
        for vr, value in zip(vrs, values):
            entry = self._parameters.get(vr)
            if entry is None or entry[1] != kind:
                self._error(f"set{kind}: value reference {vr} is not a {kind} parameter")
            elif self.system is not None or self.failure is not None:
                self._error(f"parameter {entry[0]} is fixed: it cannot change after initialisation")
            else:
                self.values[entry[0]] = value

    def set_real(self, vrs, values):
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("String", vrs, values)

    # -- life cycle ---------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if start_time != self.config["start_time"]:
            return self._error(f"start time {start_time!r} s is not the system's start time "
                               f"{self.config['start_time']!r} s (the inner FMUs run on the system's time grid)")
        self.stop_time = stop_time

    def enter_initialization_mode(self):
        self.initializing = True

    def exit_initialization_mode(self):
        self.initializing = False
        if self.system is None and self.failure is None:
            self._start()

    def _start(self):
        """Instantiate, parameterise and initialise the inner FMUs; on a failure log why and keep it."""
        self.coupling = self.values["coupling"]
        if self.coupling not in COUPLINGS:
            self.failure = f"coupling = {self.coupling!r} must be one of {', '.join(COUPLINGS)}"
            return self._error(self.failure)
        parameters = [[] for _ in self.config["components"]]
        for name, kind, component, vr in self._parameters.values():
            if component is not None:
                parameters[component].append((kind, vr, self.values[name], name.partition(".")[2]))
        system = System(self.config, self.resources, self.instance_name)
        try:
            system.instantiate()
            system.start(self.stop_time, parameters, self.coupling)
        except InnerFailure as error:
            self.failure = str(error)
            self._forward_messages(system)
            system.free()
            return self._error(self.failure)
        self.system = system
        self._forward_messages()
        return True

    def _not_ready(self, action):
        if self.failure is not None:
            return self._error(f"{action}: initialisation failed: {self.failure}")
        if self.terminated:
            return self._error(f"{action}: the FMU was terminated")
        return self._error(f"{action}: not initialised (call fmi2ExitInitializationMode first)")

    def do_step(self, current_time, step_size):
        system = self.system
        if current_time == self._next_time and step_size == self._last_step and \
                current_time + step_size <= self._stop_bound:  # the fast path: the same step again, checked before
            try:
                system.step(self._last_count)
            except InnerFailure as error:
                return self._step_failed(error)
            self._next_time = system.start_time + system.steps_done * system.step_size
            if system.messages.entries:
                self._forward_messages()
            return True
        if system is None or self.terminated or self.initializing:
            return self._not_ready("doStep")
        h = system.step_size
        if not 0.0 < step_size < math.inf:
            return self._error(f"communication step size {step_size!r} s must be positive and finite")
        count = round(step_size / h)
        if count > MAX_INNER_STEPS:
            return self._error(f"communication step size {step_size!r} s needs {step_size / h:.6g} inner steps of {h!r} s: at "
                               f"most {MAX_INNER_STEPS} per doStep (take shorter communication steps)")
        if count < 1 or abs(step_size - count * h) > 1e-6 * h:
            return self._error(f"communication step size {step_size!r} s is not a whole multiple of the system's "
                               f"step {h!r} s (to 1e-6 of it)")
        now = system.start_time + system.steps_done * h
        if abs(current_time - now) > 1e-6 * h + 4.0 * math.ulp(now):
            return self._error(f"doStep from t = {current_time!r} s, but the system is at t = {now!r} s: the "
                               f"communication point must match it to 1e-6 of the step {h!r} s")
        end = system.start_time + (system.steps_done + count) * h
        if self.stop_time is not None and end > self.stop_time + 1e-6 * h:
            return self._error(f"doStep from t = {current_time!r} s by {step_size!r} s ends at {end!r} s, after the "
                               f"stop time {self.stop_time!r} s set by fmi2SetupExperiment")
        try:
            system.step(count)
        except InnerFailure as error:
            return self._step_failed(error)
        self._forward_messages()
        self._next_time, self._last_step, self._last_count = end, step_size, count
        self._stop_bound = math.inf if self.stop_time is None else self.stop_time - 2.0 * step_size * 1e-6
        return True

    def _step_failed(self, error):
        self._next_time = self._last_step = None
        self._forward_messages()
        return self._error(str(error))

    def terminate(self):
        if self.system is not None and not self.terminated:
            try:
                self.system.terminate()
            except InnerFailure as error:
                self._error(str(error))
            self._forward_messages()
        self.terminated = True
        self._next_time = None

    def __del__(self):
        """fmi2FreeInstance frees the inner FMUs too; not once the interpreter is shutting down (an importer
        that never freed this instance), when calling into them is no longer safe and the process ends anyway."""
        if getattr(self, "system", None) is not None and not sys.is_finalizing():
            self.system.free()

    # -- FMU state ------------------------------------------------------------------------
    def _mode(self):
        """The state of the FMI 2.0 calling sequence this instance is in (auv_cosim.fmi.calling_sequence)."""
        if self.system is None:
            return "initializationMode" if self.initializing else "instantiated"
        return "terminated" if self.terminated else "stepComplete"

    def _get_fmu_state(self):
        """The parameters and, once initialised, the run: its step count, outputs and every inner FMU's state."""
        state = {"system": self.config["system"], "mode": self._mode(), "coupling": self.coupling,
                 "values": dict(self.values), "stop_time": self.stop_time, "run": None}
        if self.failure is not None:
            self._not_ready("no FMU state to get")
        elif self.system is not None:
            try:
                state["run"] = self.system.state()
            except InnerFailure as error:
                self._error(f"no FMU state to get: {error}")
        return state

    def _state_problem(self, state):
        """Why state cannot be set into this instance, or None."""
        if not isinstance(state, dict) or "unreadable" in state:
            return f"the serialised bytes are not a system FMU state ({state.get('unreadable', 'not a dict')})"
        if state.get("system") != self.config["system"]:
            return f"it is a state of {state.get('system')!r}, not of the system {self.config['system']!r}"
        values = state.get("values")
        if not isinstance(values, dict) or set(values) != set(self.values):
            return "its parameters are not those of this system"
        kinds = {name: kind for name, kind, _, _ in self._parameters.values()}
        wrong = [name for name, value in values.items() if not _of_type(kinds[name], value)]
        if wrong:
            return f"its parameter {wrong[0]} = {values[wrong[0]]!r} is not a {kinds[wrong[0]]}"
        if state.get("coupling") not in COUPLINGS:
            return f"its coupling {state.get('coupling')!r} is not one of {', '.join(COUPLINGS)}"
        stop = state.get("stop_time")
        if stop is not None and not (_of_type("Real", stop) and math.isfinite(stop)):
            return f"its stop time {stop!r} is not a finite number"
        mode, run = state.get("mode"), state.get("run")
        if mode in ("instantiated", "initializationMode"):
            return None if run is None else f"a state taken in {mode} holds a run"
        if mode not in ("stepComplete", "terminated"):
            return f"its mode {mode!r} is not one in which a state is taken"
        return self._run_problem(run, values)

    def _run_problem(self, run, values):
        if self.system is not None:
            changed = [f"{name} = {value!r} (here {self.values[name]!r})" for name, value in values.items()
                       if value != self.values[name]]
            if changed:  # fixed parameters: FMI 2.0 lets none change after initialisation
                return "it was taken with other parameters: " + ", ".join(changed)
        if not isinstance(run, dict):
            return "it holds no run"
        rows, inner, steps = run.get("row"), run.get("inner"), run.get("steps_done")
        if not (isinstance(rows, list) and len(rows) == max(self.config["width"], 1) and
                all(_of_type("Real", v) and math.isfinite(v) for v in rows)):
            return "its outputs are not the system's outputs (a list of finite numbers, one per output)"
        if not (isinstance(inner, list) and len(inner) == len(self.config["components"]) and
                all(isinstance(item, str) for item in inner)):
            return "it does not hold one state per component"
        if not (_of_type("Integer", steps) and steps >= 0):
            return f"its step count {steps!r} is not a whole number >= 0"
        return None

    def _set_fmu_state(self, state):
        """Set the whole state, or log why not (fmi2Error) and change nothing; then report the mode it was
        taken in to the status shim, which puts the instance in that state of the calling sequence."""
        problem = self._state_problem(state)
        if problem is not None:
            return self._error(f"FMU state not set: {problem}")
        if state["run"] is None:  # back to before initialisation: the inner FMUs go
            if self.system is not None:
                self.system.free()
            self.system = None
        else:
            fresh = self.system is None
            system = System(self.config, self.resources, self.instance_name) if fresh else self.system
            try:
                if fresh:
                    system.instantiate()
                system.restore(state["run"], state["coupling"])
            except (InnerFailure, ValueError) as error:  # binascii.Error is a ValueError
                self._forward_messages(system)
                if fresh:
                    system.free()
                return self._error(f"FMU state not set: {error}")
            self.system = system
        self.failure, self.initializing = None, state["mode"] == "initializationMode"
        self.terminated = state["mode"] == "terminated"
        self._next_time = None
        self.values, self.coupling, self.stop_time = dict(state["values"]), state["coupling"], state["stop_time"]
        self._forward_messages()
        self.log(state["mode"], Fmi2Status.ok, STATE_REPORT_CATEGORY)
        return True

    @staticmethod
    def _fmu_state_to_bytes(state):
        """The state as JSON behind a header with the SHA-256 digest of the JSON, so damaged bytes are refused."""
        return fmu_state.to_bytes(state, STATE_HEADER)

    @staticmethod
    def _fmu_state_from_bytes(state):
        """The state of _fmu_state_to_bytes, or a marker that setting it refuses."""
        return fmu_state.from_bytes(state, STATE_HEADER)

def _of_type(kind, value):
    """True if value is a value of the FMI type kind as the slave holds it (JSON gives int for 2.0: accepted)."""
    if kind == "Real":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == "Integer":
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, {"Boolean": bool, "String": str}[kind])
