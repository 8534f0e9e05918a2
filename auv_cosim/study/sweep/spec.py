"""What a sweep varies, measures and judges, parsed from text and checked against the system before any run.

--vary COMPONENT.PARAMETER=DIST, DIST one of (numbers in the parameter's own unit):
    uniform(a,b)        a < b; a Real drawn uniformly in [a, b)
    normal(mu,sigma)    sigma > 0; a Real drawn from N(mu, sigma^2)
    choice(v1,v2,...)   one of the values (of the parameter's type: numbers, true/false, text)
    grid(a,b,n)         a < b, n >= 2; n evenly spaced values from a to b (numpy.linspace; whole numbers on an
                        Integer)
    seed                the run's own seed (an Integer parameter such as plant.uncertainty_seed; see sampling)
--spec METRIC<=VALUE (also <, >=, >): a run is within spec when every spec holds.
--metrics NAME: a metric of the report's metrics.csv (auv_cosim.study.report.render.METRIC_COLUMNS) for
    every scope of the system that has it, or SCOPE.NAME for one scope (states; diving, steering).

Every problem raises SweepError naming the text, the value and what is accepted.
"""
import math
import operator
import re
from dataclasses import dataclass

import numpy as np

from auv_cosim.ssp_format.reader import SspError

INT32 = (-2**31, 2**31 - 1)  # an FMI 2.0 Integer is a C int
KINDS = {"uniform": 2, "normal": 2, "grid": 3, "choice": None, "seed": 0}  # distribution -> number of arguments
TYPES_OF = {"uniform": ("Real",), "normal": ("Real",), "grid": ("Real", "Integer"),
            "choice": ("Real", "Integer", "Boolean", "String"), "seed": ("Integer",)}
OPERATORS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}


class SweepError(SspError):
    """A sweep specification that does not fit the system (the CLI exits 2 with its one line)."""


@dataclass(frozen=True)
class Vary:
    """One varied parameter: component.parameter, its FMU type and its distribution."""

    component: str
    parameter: str
    type: str  # the FMU variable's type: Real, Integer, Boolean or String
    kind: str  # one of KINDS
    arguments: tuple  # uniform/normal: (a, b) floats; grid/choice: the values, of the parameter's type
    text: str  # as given, for messages

    @property
    def name(self):
        return f"{self.component}.{self.parameter}"

    @property
    def factorial(self):
        """grid and choice have a finite set of values: the axes of a full-factorial sweep."""
        return self.kind in ("grid", "choice")

    def draw(self, rng, seed):
        """One value from the numpy Generator rng (seed: the run's own seed)."""
        if self.kind == "uniform":
            return float(rng.uniform(*self.arguments))
        if self.kind == "normal":
            return float(rng.normal(*self.arguments))
        if self.kind == "seed":
            return seed
        return self.arguments[int(rng.integers(len(self.arguments)))]


@dataclass(frozen=True)
class Spec:
    """A bound on one metric column: column OPERATOR value."""

    column: str
    operator: str
    value: float

    def holds(self, measured):
        return measured is not None and not math.isnan(measured) and OPERATORS[self.operator](measured, self.value)

    def __str__(self):
        return f"{self.column}{self.operator}{self.value:g}"


def count(text, what, least):
    """A whole number >= least given as text or int (--runs, --workers, ...)."""
    try:
        value = int(str(text).strip())
    except ValueError:
        raise SweepError(f"{what} {text!r} is not a whole number") from None
    if value < least:
        raise SweepError(f"{what} {value} must be at least {least}")
    return value


def _number(text, where):
    try:
        value = float(text)
    except ValueError:
        raise SweepError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise SweepError(f"{where}: {text!r} is not a finite number")
    return value


def _typed(text, kind, where):
    """A value of an FMU type from text: a finite Real, an Integer within a C int, a Boolean, a String."""
    text = text.strip()
    if kind == "Real":
        return _number(text, where)
    if kind == "Integer":
        value = _number(text, where)
        if value != int(value) or not INT32[0] <= value <= INT32[1]:
            raise SweepError(f"{where}: {text!r} is not an Integer (a whole number in [{INT32[0]}, {INT32[1]}])")
        return int(value)
    if kind == "Boolean":
        if text.lower() in ("true", "1"):
            return True
        if text.lower() in ("false", "0"):
            return False
        raise SweepError(f"{where}: {text!r} is not a Boolean (true, false, 1, 0)")
    return text[1:-1] if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"" else text


def _grid(arguments, kind, where):
    """The n values of grid(a,b,n), a < b and n >= 2 (fewer points, or a < b not holding, is no grid)."""
    a, b = (_number(x, where) for x in arguments[:2])
    if not a < b:
        raise SweepError(f"{where}: grid(a,b,n) needs a < b, got a = {a:g}, b = {b:g}")
    n = count(arguments[2].strip(), f"{where}: the number of grid points", 1)
    if n < 2:
        raise SweepError(f"{where}: grid(a,b,n) needs n >= 2 points, got n = {n}")
    values = [float(v) for v in np.linspace(a, b, n)]
    if kind == "Integer":
        return tuple(_typed(repr(v), "Integer", where) for v in values)
    return tuple(values)


def _distribution(kind, arguments, variable_type, where):
    """The arguments of a distribution, checked and typed."""
    if kind == "uniform":
        a, b = (_number(x, where) for x in arguments)
        if not a < b:
            raise SweepError(f"{where}: uniform(a,b) needs a < b, got a = {a:g}, b = {b:g}")
        return (a, b)
    if kind == "normal":
        mu, sigma = (_number(x, where) for x in arguments)
        if not sigma > 0.0:
            raise SweepError(f"{where}: normal(mu,sigma) needs sigma > 0, got sigma = {sigma:g}")
        return (mu, sigma)
    if kind == "grid":
        return _grid(arguments, variable_type, where)
    if kind == "choice":
        if not arguments or any(not x.strip() for x in arguments):
            raise SweepError(f"{where}: choice(v1,v2,...) needs at least one value and no empty one")
        return tuple(_typed(x, variable_type, where) for x in arguments)
    return ()


def parse_vary(text, variable_type):
    """A Vary from 'component.parameter=DIST' for a parameter of FMU type variable_type."""
    component, parameter, body = split_vary(text)
    where = f"--vary {text!r}"
    match = re.fullmatch(r"\s*([a-z]+)\s*(?:\((.*)\))?\s*", body)
    if match is None or match.group(1) not in KINDS:
        raise SweepError(f"{where}: {body!r} is not a distribution (uniform(a,b), normal(mu,sigma), "
                         "choice(v1,...), grid(a,b,n) or seed)")
    kind, inside = match.group(1), match.group(2)
    arguments = [] if inside is None or (not inside.strip() and kind != "choice") else inside.split(",")
    expected = KINDS[kind]
    if expected is not None and len(arguments) != expected:
        raise SweepError(f"{where}: {kind} takes {expected} arguments, got {len(arguments)}")
    if variable_type not in TYPES_OF[kind]:
        raise SweepError(f"{where}: {component}.{parameter} is {variable_type}; {kind} gives "
                         f"{' or '.join(TYPES_OF[kind])} values")
    return Vary(component, parameter, variable_type, kind, _distribution(kind, arguments, variable_type, where), text)


def split_vary(text):
    """(component, parameter, distribution text) of 'component.parameter=DIST'."""
    target, equals, body = text.partition("=")
    component, dot, parameter = target.strip().partition(".")
    if not equals or not dot or not component or not parameter:
        raise SweepError(f"--vary {text!r}: expected COMPONENT.PARAMETER=DIST, e.g. plant.uncertainty=uniform(0,0.2)")
    return component, parameter.strip(), body.strip()


def parse_spec(text, columns):
    """A Spec from 'column<=value' for one of the table's metric columns."""
    match = re.fullmatch(r"\s*([\w.]+)\s*(<=|>=|<|>)\s*(\S+)\s*", text)
    if match is None:
        raise SweepError(f"--spec {text!r}: expected METRIC<=VALUE (or <, >=, >), e.g. diving.tracking_rms<=0.05")
    column, op, value = match.groups()
    if column not in columns:
        raise SweepError(f"--spec {text!r}: {column!r} is not a metric of this sweep (metrics: {', '.join(columns)})")
    return Spec(column, op, _number(value, f"--spec {text!r}"))


def metric_columns(requested, available):
    """The table's metric columns: every available one (requested None), or those requested ('none': none).

    available: the metric columns 'scope.metric' the systems give, in their order.
    """
    if requested is None:
        return list(available)
    chosen = []
    for name in requested:
        if name == "none":
            continue
        matches = [c for c in available if c == name or c.split(".", 1)[1] == name]
        if not matches:
            raise SweepError(f"--metrics {name!r}: not a metric of this system (metrics: {', '.join(available)}; "
                             "or none)")
        chosen += [c for c in matches if c not in chosen]
    return chosen
