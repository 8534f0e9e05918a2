"""The thin FMI layer shared by every auv-cosim FMU slave.

A slave declares its variables with units and descriptions through the helpers
below and implements ``initialize`` (build the model from the parameters) and
``step``. Errors never escape as Python exceptions (pythonfmu turns those into
fmi2Fatal): they are logged with status fmi2Error, which the build's status
shim (ssp/fmi2_status_shim.c) returns to the importer as fmi2Error.
"""
import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status


class ModelError(ValueError):
    """A bad parameter or input; the message names it."""


class UnitReal(Real):
    """A Real variable that writes its unit into modelDescription.xml."""

    def __init__(self, name, unit, **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self):
        element = super().to_xml()
        element.find("Real").set("unit", self.unit)
        return element


def finite(name, value):
    """value as a float, or ModelError naming the variable."""
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ModelError(f"{name} = {value!r} is not a finite number")
    return float(value)


def positive(name, value):
    value = finite(name, value)
    if value <= 0.0:
        raise ModelError(f"{name} = {value!r} must be positive")
    return value


def non_negative(name, value):
    value = finite(name, value)
    if value < 0.0:
        raise ModelError(f"{name} = {value!r} must not be negative")
    return value


def choice(name, value, choices):
    if value not in choices:
        raise ModelError(f"{name} = {value!r} is not one of {', '.join(sorted(choices))}")
    return value


class CosimSlave(Fmi2Slave):
    """Base of the project's slaves: declared variables, validated steps, saved state."""

    author = "auv-cosim"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.failure = None
        self.start_time = 0.0
        self.initialized = False  # exitInitializationMode was called
        self.initializing = False
        self.ready = False  # ... and initialize() succeeded: the model exists
        # value reference -> attribute name, per FMI type: readable variables, and the
        # settable ones (inputs and parameters); fixed parameters refuse changes after init
        self._readable = {kind: {} for kind in ("Real", "Integer", "Boolean", "String")}
        self._settable = {kind: {} for kind in ("Real", "Integer", "Boolean", "String")}
        self._fixed = set()

    # -- declarations -----------------------------------------------------------
    def _declare(self, variable, start):
        setattr(self, variable.local_name, start)
        self.register_variable(variable, nested=False)
        kind = "Real" if isinstance(variable, Real) else type(variable).__name__
        reference, name = variable.value_reference, variable.local_name
        self._readable[kind][reference] = name
        if variable.causality in (Fmi2Causality.input, Fmi2Causality.parameter):
            self._settable[kind][reference] = name
        if variable.variability == Fmi2Variability.fixed:
            self._fixed.add(name)

    def real_parameter(self, name, start, unit, description, tunable=False):
        variability = Fmi2Variability.tunable if tunable else Fmi2Variability.fixed
        self._declare(UnitReal(name, unit, causality=Fmi2Causality.parameter, variability=variability,
                               initial=Fmi2Initial.exact, description=description), float(start))

    def integer_parameter(self, name, start, description):
        self._declare(Integer(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                              initial=Fmi2Initial.exact, description=description), int(start))

    def boolean_parameter(self, name, start, description):
        self._declare(Boolean(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                              initial=Fmi2Initial.exact, description=description), bool(start))

    def string_parameter(self, name, start, description):
        self._declare(String(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                             initial=Fmi2Initial.exact, description=description), str(start))

    def real_input(self, name, start, unit, description):
        self._declare(UnitReal(name, unit, causality=Fmi2Causality.input,
                               variability=Fmi2Variability.continuous, description=description), float(start))

    def real_output(self, name, start, unit, description):
        """An output computed in initialisation mode (initial="calculated"); start is its value before."""
        self._declare(UnitReal(name, unit, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                               initial=Fmi2Initial.calculated, description=description), float(start))

    # -- what a slave implements ------------------------------------------------
    def initialize(self):
        """Validate the parameters, build the model and set the initial outputs."""
        raise NotImplementedError

    def step(self, current_time, step_size):
        """Advance from current_time by step_size and update the outputs."""
        raise NotImplementedError

    def save_state(self):
        """JSON-serialisable internal state beyond the FMI variables."""
        raise NotImplementedError

    def restore_state(self, state):
        raise NotImplementedError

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
            self._initial_outputs()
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

    def _initial_outputs(self):
        """Outputs read in initialisation mode follow the parameters and inputs set so far.

        Importers such as libcosim and Ecos propagate outputs read in initialisation
        mode before they leave it. A bad parameter is reported when leaving it.
        """
        try:
            self.initialize()
        except Exception:
            pass

    def exit_initialization_mode(self):
        self.initializing = False
        self.initialized = True
        try:
            self.initialize()
        except ModelError as error:
            self.failure = str(error)
        except Exception as error:  # a bug must not become fmi2Fatal and kill the host
            self.failure = f"{type(error).__name__}: {error}"
        if self.failure is not None:
            self._error(f"{self.instance_name}: {self.failure}")
        self.ready = self.failure is None

    def _not_ready(self, action):
        if self.failure is not None:
            return self._error(f"{self.instance_name}: {action}: initialisation failed: {self.failure}")
        return self._error(f"{self.instance_name}: {action}: not initialised (call fmi2ExitInitializationMode "
                           "first)")

    def do_step(self, current_time, step_size):
        if not self.ready:
            return self._not_ready("not stepped")
        if not 0.0 < step_size < math.inf:
            return self._error(f"{self.instance_name}: communication step size {step_size!r} must be "
                               "positive and finite")
        try:
            self.step(current_time, step_size)
        except ModelError as error:
            return self._error(f"{self.instance_name} at t = {current_time!r}: {error}")
        except Exception as error:
            return self._error(f"{self.instance_name} at t = {current_time!r}: {type(error).__name__}: {error}")
        return True

    def _get_fmu_state(self):
        variables = {v.name: v.getter() for v in self.vars.values()}
        if not self.ready:
            self._not_ready("no FMU state to get")
            return {"variables": variables, "internal": None}
        return {"variables": variables, "internal": self.save_state()}

    def _set_fmu_state(self, state):
        if not self.ready:
            self._not_ready("FMU state not set")
            return
        if state["internal"] is None:
            self._error(f"{self.instance_name}: FMU state not set: it was taken before a successful "
                        "initialisation")
            return
        for name, value in state["variables"].items():
            setattr(self, name, value)
        self.restore_state(state["internal"])
