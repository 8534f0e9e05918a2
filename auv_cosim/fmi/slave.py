"""The thin FMI layer shared by every auv-cosim FMU slave: ModelSlave wraps a component model.

A slave is made from its FMU's description (auv_cosim.fmi.description): it declares
the described variables, checks every parameter when initialisation mode is left,
builds the model through the description's factory, and in each doStep checks the
inputs, steps the model and checks its outputs. Errors never escape as Python
exceptions (pythonfmu turns those into fmi2Fatal): they are logged with status
fmi2Error, which the build's status shim (auv_cosim/build/fmi2_status_shim.c) returns
to the importer as fmi2Error.
"""
import hashlib
import json
import math
import sys
from math import isfinite
from operator import attrgetter

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from auv_cosim.fmi.checks import INF, INPUTS_MUST_BE_FINITE, OVERFLOW, ModelError, finite, require_finite


class UnitReal(Real):
    """A Real variable that writes its unit into modelDescription.xml, and its start value to the last bit.

    pythonfmu writes start values with 16 significant digits, which does not round-trip every double
    (pi/2 needs 17): an importer that sets the start values it read would run another model.
    """

    def __init__(self, name, unit, **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self):
        element = super().to_xml()
        real = element.find("Real")
        real.set("unit", self.unit)
        if real.get("start") is not None:
            real.set("start", repr(float(self.start)))  # the shortest text that reads back to the same double
        return element


# pythonfmu 0.7 releases one reference to the namespace of the FMU's slave module per fmi2Instantiate (a
# borrowed PyModule_GetDict, decremented): measured, the namespace of a module whose class defines no method
# is freed at the second instance of its FMU, and the next use of it crashes the process. Each instance
# adds the reference that fmi2Instantiate takes back (tests/test_fmus.py runs many instances of each FMU).
_MODULE_NAMESPACES = []
STATE_HEADER = b"auv-cosim FMU state 1 sha256:"  # then 64 hex digits of the JSON's digest, a newline, the JSON


def _tuple_getter(names):
    """A function of the slave returning the values of the named attributes as a tuple (in C, no loop)."""
    if not names:
        return lambda slave: ()
    if len(names) == 1:
        single = attrgetter(names[0])
        return lambda slave: (single(slave),)
    return attrgetter(*names)


class ModelSlave(Fmi2Slave):
    """The FMU slave of a component model, made from its description: declared and checked variables,
    validated steps, saved state.

    A slave class is one line, ``class StaSmc(ModelSlave): fmu = DESCRIPTION``; its
    pythonfmu modelName is the class name, which must be the description's name.
    """

    author = "auv-cosim"
    license = "MIT"
    version = "0.1.0"
    fmu = None  # the FmuDescription (auv_cosim.fmi.description) of the subclass

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.fmu is None or cls.fmu.name != cls.__name__:
            raise TypeError(f"slave class {cls.__name__} must set fmu to the FmuDescription named {cls.__name__!r}")
        cls.description = cls.fmu.summary
        experiment = cls.fmu.experiment
        if experiment is not None:  # pythonfmu writes it to modelDescription.xml
            cls.default_experiment = DefaultExperiment(experiment.start, experiment.stop, experiment.step)
        cls.fmu.slave = cls

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        _MODULE_NAMESPACES.append(vars(sys.modules[type(self).__module__]))
        self.failure = None
        self.start_time = 0.0
        self.time = 0.0  # the communication point the next doStep must start from
        self.previous_step = 0.0  # the step size of the last successful doStep (0: none yet)
        self.initialized = False  # exitInitializationMode was called
        self.initializing = False
        self.ready = False  # ... and initialize() succeeded: the model exists
        # value reference -> attribute name, per FMI type: readable variables, and the
        # settable ones (inputs and parameters); fixed parameters refuse changes after init
        self._readable = {kind: {} for kind in ("Real", "Integer", "Boolean", "String")}
        self._settable = {kind: {} for kind in ("Real", "Integer", "Boolean", "String")}
        self._fixed = set()
        self._checks = []  # (parameter, check, unit), in declaration order
        for variable in self.fmu.variables:
            self._declare(variable)
        self._inputs = tuple(v.name for v in self.fmu.inputs)
        self._outputs = tuple(v.name for v in self.fmu.outputs)
        self._read_inputs = _tuple_getter(self._inputs)
        self.model = None

    # -- declarations -----------------------------------------------------------
    def _declare(self, variable):
        """Register one auv_cosim.fmi.description.Variable with pythonfmu, at its start value."""
        causality = getattr(Fmi2Causality, variable.causality)
        if variable.causality == "parameter":
            variability = Fmi2Variability.tunable if variable.tunable else Fmi2Variability.fixed
            options = {"variability": variability, "initial": Fmi2Initial.exact}
        elif variable.causality == "output":  # computed in initialisation mode
            options = {"variability": Fmi2Variability.continuous, "initial": Fmi2Initial.calculated}
        else:
            options = {"variability": Fmi2Variability.continuous}
        options.update(causality=causality, description=variable.description)
        if variable.type == "Real":
            fmi_variable = UnitReal(variable.name, variable.unit, **options)
        else:
            fmi_variable = {"Integer": Integer, "Boolean": Boolean, "String": String}[variable.type](
                variable.name, **options)
        setattr(self, variable.name, variable.start)
        self.register_variable(fmi_variable, nested=False)
        reference, name = fmi_variable.value_reference, variable.name
        self._readable[variable.type][reference] = name
        if variable.causality in ("input", "parameter"):
            self._settable[variable.type][reference] = name
        if variable.causality == "parameter" and not variable.tunable:
            self._fixed.add(name)
        if variable.check is not None:
            self._checks.append((name, variable.check, variable.unit))

    # -- the component model (auv_cosim.fmi.description) --------------------------
    def initialize(self):
        """Build the model from the (individually checked) parameters and set the initial outputs.

        Raises ModelError for a combination of parameters the model refuses.
        """
        parameters = {v.name: getattr(self, v.name) for v in self.fmu.parameters}
        try:
            self.model = self.fmu.model(parameters)
            self._write_outputs(self.model.start(self.start_time, self._read_inputs(self)))
        except ValueError as error:  # ModelError included: the message names the culprit
            raise ModelError(str(error)) from None

    def step(self, current_time, step_size):
        """Advance the model from current_time by step_size and update the outputs.

        Raises ModelError naming a non-finite input, or an output that is not finite;
        the outputs and the FMU's time then keep their values from before the step
        (the model's internal state need not: after fmi2Error an importer goes on only
        from a saved FMU state, as FMI 2.0 prescribes). A sum is not finite whenever
        one of its terms is not (and, rarely, when it overflows): the fast path.
        """
        inputs = self._read_inputs(self)
        if not isfinite(sum(inputs)):
            require_finite("input", self._inputs, inputs, INPUTS_MUST_BE_FINITE)
        try:
            outputs = self.model.step(current_time, step_size, inputs)
        except ValueError as error:
            raise ModelError(str(error)) from None
        if not isfinite(sum(outputs)):
            require_finite("output", self._outputs, outputs, OVERFLOW)
        self._write_outputs(outputs)

    def _write_outputs(self, values):
        self.__dict__.update(zip(self._outputs, values))  # the output attributes, in one C-level call

    def save_state(self):
        """JSON-serialisable internal state beyond the FMI variables."""
        return self.model.save()

    def restore_state(self, state):
        self.model.restore(state)

    # -- FMI ---------------------------------------------------------------------
    def _error(self, message):
        # pythonfmu hands the message to a printf-style logger: escape '%' so that a value
        # such as a profile name '50%s' is printed, not read as a format directive
        self.log(message.replace("%", "%%"), Fmi2Status.error)
        return False

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = start_time

    # -- get and set: pythonfmu's versions raise (fmi2Fatal) on a wrong reference ---------
    def _get(self, kind, references, convert):
        if self.initializing:
            self._initialise()
        names = self._readable[kind]
        try:
            return [convert(getattr(self, names[vr])) for vr in references]
        except KeyError as error:
            self._error(f"{self.instance_name}: get{kind}: value reference {error.args[0]} is not a {kind} variable")
            return [convert(0)] * len(references)

    def _set(self, kind, references, values):
        names = self._settable[kind]
        for vr, value in zip(references, values):
            name = names.get(vr)
            if name is None:
                self._error(f"{self.instance_name}: set{kind}: value reference {vr} is not a {kind} input "
                            "or parameter")
            elif self.initialized and name in self._fixed:
                self._error(f"{self.instance_name}: parameter {name} is fixed: it cannot change after "
                            "initialisation")
            else:
                setattr(self, name, value)

    def get_real(self, vrs):
        return self._get("Real", vrs, float)

    def get_integer(self, vrs):
        return self._get("Integer", vrs, int)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs, bool)

    def get_string(self, vrs):
        return self._get("String", vrs, str)

    def set_real(self, vrs, values):
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("String", vrs, values)

    def enter_initialization_mode(self):
        self.initializing = True

    def _initialise(self):
        """Check every parameter, build the model, check the inputs and outputs: None, or why it failed.

        Called when leaving initialisation mode, and for every get in it: importers such
        as libcosim and Ecos propagate outputs read in initialisation mode before they
        leave it, so those follow the parameters and inputs set so far. On a failure
        the outputs keep the values they had: an output is never NaN or infinite.
        """
        before = [getattr(self, name) for name in self._outputs]
        try:
            finite("start time (fmi2SetupExperiment)", self.start_time, "s")
            for name, check, unit in self._checks:
                check(name, getattr(self, name), unit)
            self.initialize()
            require_finite("input", self._inputs, [getattr(self, name) for name in self._inputs],
                           INPUTS_MUST_BE_FINITE)
            require_finite("output", self._outputs, [getattr(self, name) for name in self._outputs], OVERFLOW)
            return None
        except ModelError as error:
            failure = str(error)
        except Exception as error:  # a bug must not become fmi2Fatal and kill the host
            failure = f"{type(error).__name__}: {error}"
        for name, value in zip(self._outputs, before):
            setattr(self, name, value)
        return failure

    def exit_initialization_mode(self):
        self.initializing = False
        self.initialized = True
        self.failure = self._initialise()
        if self.failure is not None:
            self._error(f"{self.instance_name}: {self.failure}")
        self.ready = self.failure is None
        self.time, self.previous_step = self.start_time, 0.0

    def _not_ready(self, action):
        if self.failure is not None:
            return self._error(f"{self.instance_name}: {action}: initialisation failed: {self.failure}")
        return self._error(f"{self.instance_name}: {action}: not initialised (call fmi2ExitInitializationMode "
                           "first)")

    def _time_mismatch(self, current_time, step_size):
        """Why current_time is not the FMU's time, or None if it is, to rounding.

        Accepted: |t - time| <= 1e-6 of the previous step (of this step, for the first)
        + 4 ulps of time, so that t0 + n h and an accumulated t += h both pass.
        """
        tolerance = 1e-6 * (self.previous_step or step_size) + 4.0 * math.ulp(self.time)
        if abs(current_time - self.time) <= tolerance:
            return None
        origin, step = ("the end of the previous step", "previous") if self.previous_step else ("the start time",
                                                                                               "first")
        return (f"{self.instance_name}: doStep from t = {current_time!r}, but the FMU is at t = {self.time!r} "
                f"({origin}): the communication point must match it to {tolerance:.3g} s (1e-6 of the {step} "
                "step + 4 ulps)")

    def do_step(self, current_time, step_size):
        if not self.ready:
            return self._not_ready("not stepped")
        if not 0.0 < step_size < INF:
            return self._error(f"{self.instance_name}: communication step size {step_size!r} must be "
                               "positive and finite")
        if current_time != self.time:
            mismatch = self._time_mismatch(current_time, step_size)
            if mismatch is not None:
                return self._error(mismatch)
        end = current_time + step_size
        if end == INF:
            return self._error(f"{self.instance_name}: doStep from t = {current_time!r} by {step_size!r}: the end "
                               "of the step overflows floating point")
        try:
            self.step(current_time, step_size)
        except ModelError as error:
            return self._error(f"{self.instance_name} at t = {current_time!r}: {error}")
        except Exception as error:
            return self._error(f"{self.instance_name} at t = {current_time!r}: {type(error).__name__}: {error}")
        self.time = end
        self.previous_step = step_size
        return True

    def _get_fmu_state(self):
        variables = {v.name: v.getter() for v in self.vars.values()}
        state = {"fmu": type(self).__name__, "variables": variables, "time": self.time,
                 "previous_step": self.previous_step, "internal": None}
        if not self.ready:
            self._not_ready("no FMU state to get")
            return state
        state["internal"] = self.save_state()
        return state

    def _state_problem(self, state):
        """Why state cannot be set into this instance, or None."""
        if not isinstance(state, dict) or "fmu" not in state:
            return "it is not an FMU state"
        if "unreadable" in state:
            return f"the serialised bytes are not an FMU state ({state['unreadable']})"
        if state["fmu"] != type(self).__name__:
            return f"it is a state of {state['fmu']!r}, not of a {type(self).__name__}"
        if state["internal"] is None:
            return "it was taken before a successful initialisation"
        variables = state["variables"]
        if set(variables) != {v.name for v in self.vars.values()}:
            return "its variables are not those of this FMU"
        changed = [f"{name} = {variables[name]!r} (here {getattr(self, name)!r})" for name in sorted(self._fixed)
                   if variables[name] != getattr(self, name)]
        if changed:
            return "it was taken with other parameters: " + ", ".join(changed)
        return self._value_problem(state)

    def _value_problem(self, state):
        """Why the values of a state are not values this FMU can hold (type, range, finiteness), or None."""
        for variable in self.fmu.variables:
            value = state["variables"][variable.name]
            if not _of_type(variable.type, value):
                return f"{variable.name} = {value!r} is not a {variable.type}"
            if variable.type == "Real" and not math.isfinite(value):
                return f"{variable.name} = {value!r} is not finite"
            if variable.check is not None:
                try:
                    variable.check(variable.name, value, variable.unit)
                except ModelError as error:
                    return str(error)
        for name in ("time", "previous_step"):
            if not (_of_type("Real", state[name]) and math.isfinite(state[name])):
                return f"its {name} = {state[name]!r} is not a finite number"
        if state["previous_step"] < 0.0:
            return f"its previous step {state['previous_step']!r} is negative"
        bad = _first_non_finite(state["internal"])
        return None if bad is None else f"its internal state holds {bad!r}: not a finite number"

    def _set_fmu_state(self, state):
        if not self.ready:
            self._not_ready("FMU state not set")
            return
        before = json.loads(json.dumps(self._get_fmu_state()))  # a deep copy: what a refused state leaves
        try:
            problem = self._state_problem(state)
            if problem is None:
                self._apply_state(state)
        except (KeyError, TypeError, ValueError, IndexError) as error:  # a damaged state: fmi2Error, not fmi2Fatal
            problem = f"it is damaged ({type(error).__name__}: {error})"
            self._apply_state(before)
        if problem is not None:
            self._error(f"{self.instance_name}: FMU state not set: {problem}")

    def _apply_state(self, state):
        for name, value in state["variables"].items():
            setattr(self, name, value)
        self.time, self.previous_step = state["time"], state["previous_step"]
        self.restore_state(state["internal"])

    @staticmethod
    def _fmu_state_to_bytes(state):
        """The state as JSON behind a header with the SHA-256 digest of the JSON, so damaged bytes are refused."""
        payload = json.dumps(state).encode("utf-8")
        return STATE_HEADER + hashlib.sha256(payload).hexdigest().encode("ascii") + b"\n" + payload

    @staticmethod
    def _fmu_state_from_bytes(state):
        """The state of _fmu_state_to_bytes, or a marker that setting it refuses (pythonfmu's version raises:
        fmi2Fatal) when the header is missing, the digest does not match or the JSON does not parse."""
        digest_end = len(STATE_HEADER) + 64
        if not state.startswith(STATE_HEADER) or state[digest_end:digest_end + 1] != b"\n":
            return {"fmu": None, "unreadable": "no auv-cosim state header"}
        payload = state[digest_end + 1:]
        if hashlib.sha256(payload).hexdigest().encode("ascii") != state[len(STATE_HEADER):digest_end]:
            return {"fmu": None, "unreadable": "its SHA-256 digest does not match: the bytes were changed or cut"}
        try:
            return json.loads(payload.decode("utf-8"))
        except ValueError as error:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
            return {"fmu": None, "unreadable": f"{type(error).__name__}: {error}"}


def _of_type(kind, value):
    """True if value is a value of the FMI type kind as the slave holds it."""
    if kind == "Real":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == "Integer":
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, {"Boolean": bool, "String": str}[kind])


def _first_non_finite(value):
    """The first number in a nested structure of lists and dicts that is not finite, or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else value
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, (list, tuple)):
        for item in value:
            bad = _first_non_finite(item)
            if bad is not None:
                return bad
    return None
