"""The thin FMI layer shared by every auv-cosim FMU slave: ModelSlave wraps a component model.

A slave is made from its FMU's description (auv_cosim.fmi.description): it declares
the described variables, checks every parameter when initialisation mode is left,
builds the model through the description's factory, and in each doStep checks the
inputs, steps the model and checks its outputs. Errors never escape as Python
exceptions (pythonfmu turns those into fmi2Fatal): they are logged with status
fmi2Error, which the build's status shim (auv_cosim/fmi/c/fmi2_status_shim.c) returns
to the importer as fmi2Error. The shim also keeps the FMI 2.0 calling sequence
(auv_cosim.fmi.calling_sequence): a call reaches the slave only in a state that
allows it. The slave's FMU states are those of auv_cosim.fmi.fmu_state.
"""
import json
import math
import sys
from math import isfinite
from operator import attrgetter

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from auv_cosim.fmi import fmu_state
from auv_cosim.fmi.calling_sequence import STATE_REPORT_CATEGORY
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
        if self.unit:  # a variable of a third-party FMU, in a system FMU, may have none
            real.set("unit", self.unit)
        if real.get("start") is not None:
            real.set("start", repr(float(self.start)))  # the shortest text that reads back to the same double
        return element


# pythonfmu 0.7 releases one reference to the namespace of the FMU's slave module per fmi2Instantiate (a
# borrowed PyModule_GetDict, decremented): measured, the namespace of a module whose class defines no method
# is freed at the second instance of its FMU, and the next use of it crashes the process. Each instance
# adds the reference that fmi2Instantiate takes back (tests/test_fmus.py runs many instances of each FMU).
_MODULE_NAMESPACES = []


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
        self.mode = "instantiated"  # the state of the calling sequence, as far as the slave sees it (fmu_state.MODES)
        self.damage = None  # why the model failed (initialisation, a step): its values may be partly updated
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
        if not isfinite(sum(inputs)):  # refused before the model moves
            require_finite("input", self._inputs, inputs, INPUTS_MUST_BE_FINITE)
        try:
            outputs = self.model.step(current_time, step_size, inputs)
            if not isfinite(sum(outputs)):
                require_finite("output", self._outputs, outputs, OVERFLOW)
        except ValueError as error:
            self.damage = f"a step from t = {current_time!r}: {error}"
            raise ModelError(str(error)) from None
        self._write_outputs(outputs)

    def _write_outputs(self, values):
        self.__dict__.update(zip(self._outputs, values))  # the output attributes, in one C-level call

    def save_state(self):
        """JSON-serialisable internal state beyond the FMI variables."""
        return self.model.save()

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
        self.mode = "initializationMode"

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
            self.damage = f"initialisation failed: {self.failure}"
            self._error(f"{self.instance_name}: initialisation failed: {self.failure}")
        else:
            self.mode = "stepComplete"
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
            self.damage = f"a step from t = {current_time!r}: {type(error).__name__}: {error}"
            return self._error(f"{self.instance_name} at t = {current_time!r}: {type(error).__name__}: {error}")
        self.time = end
        self.previous_step = step_size
        return True

    def terminate(self):
        self.mode = "terminated"

    # -- FMU states (auv_cosim.fmi.fmu_state) --------------------------------------
    def _get_fmu_state(self):
        """The FMU state, in every state of the calling sequence that allows fmi2GetFMUstate: a copy that later
        calls do not change."""
        state = {"fmu": type(self).__name__, "mode": self.mode, "damage": self.damage, "start_time": self.start_time,
                 "time": self.time, "previous_step": self.previous_step,
                 "variables": {v.name: _held(v, getattr(self, v.name)) for v in self.fmu.variables},
                 "internal": self.save_state() if self.mode in fmu_state.INITIALISED_MODES else None}
        return json.loads(json.dumps(state))

    def _set_fmu_state(self, state):
        """Set the whole FMU state, or log why not (fmi2Error) and change nothing; then report the mode it was
        taken in to the status shim, which puts the instance in that state of the calling sequence."""
        try:
            problem = fmu_state.state_problem(state, self.fmu) or self._parameter_problem(state)
            model = None if problem else self._restored_model(state)
        except ModelError as error:
            problem = str(error)
        except Exception as error:  # a damaged state: fmi2Error, not fmi2Fatal
            problem = f"it is damaged ({type(error).__name__}: {error})"
        if problem is not None:
            self._error(f"{self.instance_name}: FMU state not set: {problem}")
            return
        self._commit(state, model)
        self.log(self.mode, Fmi2Status.ok, STATE_REPORT_CATEGORY)

    def _parameter_problem(self, state):
        """Why an initialised state cannot be set into this initialised instance: other fixed parameters, which
        FMI 2.0 does not let change after initialisation."""
        if not (self.ready and state["mode"] in fmu_state.INITIALISED_MODES):
            return None
        variables = state["variables"]
        changed = [f"{name} = {variables[name]!r} (here {getattr(self, name)!r})" for name in sorted(self._fixed)
                   if variables[name] != getattr(self, name)]
        return "it was taken with other parameters: " + ", ".join(changed) if changed else None

    def _restored_model(self, state):
        """A new model built from the state's parameters, started and restored to its internal state (None for a
        state taken before initialisation). Raises ModelError naming a value the model refuses."""
        if state["mode"] not in fmu_state.INITIALISED_MODES:
            return None
        variables = state["variables"]
        try:
            model = self.fmu.model({v.name: variables[v.name] for v in self.fmu.parameters})
            model.start(state["start_time"], tuple(variables[name] for name in self._inputs))
        except ValueError as error:
            raise ModelError(str(error)) from None
        problem = fmu_state.internal_problem(state["internal"], json.loads(json.dumps(model.save())))
        if problem is not None:
            raise ModelError(problem)
        model.restore(json.loads(json.dumps(state["internal"])))  # a copy: the state stays as it was
        return model

    def _commit(self, state, model):
        """Make the instance the state (already checked whole), with its model."""
        for name, value in state["variables"].items():
            setattr(self, name, value)
        self.start_time, self.time, self.previous_step = state["start_time"], state["time"], state["previous_step"]
        self.mode, self.model, self.failure, self.damage = state["mode"], model, None, None
        self.initializing = self.mode == "initializationMode"
        self.initialized = self.ready = model is not None

    @staticmethod
    def _fmu_state_to_bytes(state):
        return fmu_state.to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(state):
        return fmu_state.from_bytes(state)


def _held(variable, value):
    """A variable's value as an FMU state holds it: a Real as a float."""
    return float(value) if variable.type == "Real" else value
