"""What an FMU is, described once: its variables, its model factory and its slave class.

An FmuDescription is plain data. Everything that needs to know an FMU reads it
instead of building or instantiating the FMU: the FMU build (auv_cosim.builder),
the SSD writer's view of the interface (causality, type, unit), the variable
reference docs/fmus.md, the monolithic reference simulation (which calls the same
model factory as the FMU slave) and the tests. auv_cosim.registry finds every
description of the project.

The component model that ``model(parameters)`` returns is plain Python, FMI-free,
and keeps this contract (plants and controllers promise more:
auv_cosim.plant_fmu.common.plant, auv_cosim.controller_fmu.common.controller):
    start(t0, inputs) -> outputs   the outputs at the start time t0, from the inputs set so far
    step(t, h, inputs) -> outputs  advance from t over h with the inputs held; the outputs at t + h
    save() -> state                its whole internal state, JSON-serialisable
    restore(state)                 back to a saved state, to continue bit for bit
``inputs`` and ``outputs`` are sequences of floats in the declaration order of the
FMU's inputs and outputs. ``parameters`` maps every parameter name to its value,
each already checked by its own check. The factory and the model raise ValueError
naming what is wrong (a combination of parameters, an overflow).

An FMU's ``experiment`` is the DefaultExperiment of its modelDescription.xml: the
horizon and communication step of the systems it serves, so that an importer given
the FMU alone (``fmpy.simulate_fmu(path)``, ``fmpy simulate``) runs a meaningful run.
"""
import math
from dataclasses import dataclass, field

from auv_cosim.fmi.checks import finite, one_of

CAUSALITIES = ("parameter", "input", "output")
TYPES = ("Real", "Integer", "Boolean", "String")


@dataclass(frozen=True)
class Variable:
    """One FMI variable: name, causality, type, start value, unit (Reals), description and the check of its values."""

    name: str
    causality: str  # one of CAUSALITIES
    type: str  # one of TYPES
    start: object
    description: str
    unit: str | None = None  # every Real has one ("1" when dimensionless)
    check: object = None  # parameters: check(name, value, unit) raising ModelError (auv_cosim.fmi.checks)
    tunable: bool = False  # parameters: may change after initialisation


def real_parameter(name, start, unit, description, check=finite, tunable=False):
    return Variable(name, "parameter", "Real", float(start), description, unit, check, tunable)


def integer_parameter(name, start, description, check):
    return Variable(name, "parameter", "Integer", int(start), description, None, check)


def boolean_parameter(name, start, description):
    return Variable(name, "parameter", "Boolean", bool(start), description)


def string_parameter(name, start, description, choices):
    return Variable(name, "parameter", "String", str(start), description, None, one_of(*choices))


def real_input(name, start, unit, description):
    return Variable(name, "input", "Real", float(start), description, unit)


def real_output(name, start, unit, description):
    """An output computed in initialisation mode (initial="calculated"); start is its value before."""
    return Variable(name, "output", "Real", float(start), description, unit)


@dataclass(frozen=True)
class Experiment:
    """A DefaultExperiment: start and stop time [s] (0 <= start < stop < inf) and communication step [s]
    (0 < step <= stop - start)."""

    start: float  # [s], >= 0
    stop: float  # [s], > start, finite
    step: float  # [s], in (0, stop - start]

    def __post_init__(self):
        if not (0.0 <= self.start < self.stop < math.inf):
            raise ValueError(f"experiment start = {self.start!r} s, stop = {self.stop!r} s: "
                             "need 0 <= start < stop < inf")
        if not 0.0 < self.step <= self.stop - self.start:
            raise ValueError(f"experiment step = {self.step!r} s must be in (0, stop - start = "
                             f"{self.stop - self.start!r}] s")


@dataclass(eq=False)
class FmuDescription:
    """One FMU: its name (the FMU's modelName), one-line summary, role, variables and model factory.

    role: "plant", "controller", "source" (a current or a reference: outputs only) or "sensor" (measures what a
    plant outputs for a controller).
    model: factory(parameters) -> component model (see the module docstring).
    experiment: its DefaultExperiment (Experiment: start, stop, step in s), or None for none.
    slave: the FMU's slave class, set when that class is defined (auv_cosim.fmi.slave.ModelSlave).
    """

    name: str
    summary: str
    role: str
    variables: tuple
    model: object
    experiment: Experiment = None  # the DefaultExperiment [s]: horizon and step of the systems the FMU serves
    slave: type = field(default=None, repr=False)

    def __post_init__(self):
        names = [v.name for v in self.variables]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"FMU {self.name}: variables declared twice: {', '.join(duplicates)}")
        for v in self.variables:
            if v.causality not in CAUSALITIES or v.type not in TYPES:
                raise ValueError(f"FMU {self.name}: variable {v.name} has causality {v.causality!r} and type "
                                 f"{v.type!r}; expected one of {CAUSALITIES} and one of {TYPES}")
            if v.type == "Real" and not v.unit:
                raise ValueError(f"FMU {self.name}: Real variable {v.name} has no unit")

    def of(self, causality):
        """The variables of one causality, in declaration order."""
        return tuple(v for v in self.variables if v.causality == causality)

    @property
    def parameters(self):
        return self.of("parameter")

    @property
    def inputs(self):
        return self.of("input")

    @property
    def outputs(self):
        return self.of("output")

    def defaults(self):
        """{parameter: start value}."""
        return {v.name: v.start for v in self.parameters}

    def interface(self):
        """{variable: (causality, type, unit or None)} in declaration order, as the built FMU declares it."""
        return {v.name: (v.causality, v.type, v.unit) for v in self.variables}

    def check_parameters(self, parameters):
        """Run every parameter's check on parameters (a mapping); ModelError names the first bad one."""
        for v in self.parameters:
            if v.check is not None:
                v.check(v.name, parameters[v.name], v.unit)

    def build(self, overrides=None):
        """The component model with the default parameters updated by overrides, every value checked."""
        parameters = self.defaults()
        unknown = sorted(set(overrides or ()) - set(parameters))
        if unknown:
            raise KeyError(f"FMU {self.name} has no parameter {', '.join(unknown)} "
                           f"(parameters: {', '.join(parameters)})")
        parameters.update(overrides or {})
        self.check_parameters(parameters)
        return self.model(parameters)
