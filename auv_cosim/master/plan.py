"""What a run will do, computed once before it starts: its time grid, its recorded outputs and its wiring.

Time grid: t_n = t0 + n h (computed, never accumulated); the step must divide the
run from start to stop time. The plan precomputes, per component, the value
references of its connected inputs, the buffer columns they read (this step's row
or the previous one, by coupling) and the columns its outputs fill.

Integer and Boolean connections (DiscreteWiring) pass the source's value unchanged,
in the same coupling order as the Real ones: SSP 1.0 connects variables of one type
only, with no conversion, and allows only ssc:IntegerMappingTransformation /
ssc:BooleanMappingTransformation on them (not supported here), never an
ssc:LinearTransformation. Their values are not recorded (the results stay Real).
"""
import ctypes
import difflib
import fnmatch
import math

import numpy as np

from auv_cosim.master.stepping import reads_current_row
from auv_cosim.ssp_format.reader import SspError, step_factor

DISCRETE_TYPES = ("Integer", "Boolean")  # connected through fmi2Get/SetInteger and fmi2Get/SetBoolean
MAX_STEPS = 10**9  # a longer grid is almost surely a unit mistake in the stop time or the step
GLOB_CHARACTERS = "*?["  # an output pattern holding one of these is an fnmatch glob, else a column name
CLOSE_MATCHES = 5  # names offered for an output that names none


def grid(structure, stop_time, step):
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
    ratio = (stop - start) / h
    if not ratio <= MAX_STEPS:  # also catches an overflow to inf
        raise SspError(f"stop time {stop!r} s and communication step {h!r} s give {ratio:.3g} steps, more than the "
                       f"{MAX_STEPS:.0e} the master runs (check the units of both)")
    steps = round(ratio)
    if steps == 0 and stop > start:
        raise SspError(f"communication step {h!r} s is longer than the run from {start!r} s to the stop time "
                       f"{stop!r} s: it would take no step; choose a step that divides the run")
    if abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        raise SspError(f"communication step {h!r} s does not divide the time from {start!r} s to the stop time "
                       f"{stop!r} s ({ratio:.6g} steps): choose a step or a stop time that makes it a whole number")
    return start, float(h), steps


def step_factors(structure, h):
    """Base steps per communication step of each component (SSD Element order), from its osp:StepSizeHint
    and the run's base step h [s] (auv_cosim.ssp_format.reader.step_factor: 1 without a hint; SspError naming
    the component for a hint that is no whole multiple of h)."""
    return [step_factor(component.name, component.step_size, h) for component in structure.components]


def column_name(component, variable):
    """The result column of a component's variable: "<component>.<variable>", the component quoted when its
    name holds a "." or a '"' ('"c.a".b', each '"' in it doubled), so every name splits back one way only
    (split_column): component c's variable a.b is c.a.b, component c.a's variable b is "c.a".b."""
    if "." in component or '"' in component:
        return '"' + component.replace('"', '""') + '".' + variable
    return f"{component}.{variable}"


def split_column(name):
    """(component, variable) of a column name written by column_name; SspError when it is none."""
    if not name.startswith('"'):
        component, dot, variable = name.partition(".")
        if not dot:
            raise SspError(f"output {name!r} is not <component>.<variable>")
        return component, variable
    k = 1
    while True:
        k = name.find('"', k)
        if k < 0:
            raise SspError(f"output {name!r}: the quoted component name has no closing quote")
        if name.startswith('""', k):
            k += 2
            continue
        break
    if not name.startswith('".', k):
        raise SspError(f"output {name!r}: a quoted component name must be followed by '.' and the variable")
    return name[1:k].replace('""', '"'), name[k + 2:]


def output_every(h, interval):
    """Steps between two result rows for an output interval [s] (None: every step); SspError when the interval
    is no whole multiple of the communication step h [s]."""
    if interval is None:
        return 1
    if not (isinstance(interval, (int, float)) and math.isfinite(interval) and interval > 0.0):
        raise SspError(f"output interval {interval!r} must be a positive finite number [s]")
    ratio = interval / h
    every = round(ratio)
    if every < 1 or abs(ratio - every) > 1e-9 * max(1.0, ratio):
        raise SspError(f"output interval {interval!r} s is not a whole multiple of the communication step {h!r} s "
                       f"({ratio:.6g} steps): choose a multiple of the step")
    return every


class OutputGrid:
    """The rows of a results file, as fmpy's output_interval gives them: the steps at whole multiples of the
    interval from the start, row m at t = start + m * interval, and the last step at the stop time when the
    interval does not divide the run. Without an interval (or with the step), every step at t_n = start + n h.
    """

    def __init__(self, time_grid, interval=None):
        self.start, self.h, self.steps = time_grid
        self.every = output_every(self.h, interval)  # steps per row
        self.interval = self.h if self.every == 1 else float(interval)  # [s]
        self.rows = self.steps // self.every + 1 + (self.steps % self.every != 0)

    def select(self, first, count):
        """The rows among steps first..first + count - 1: (their positions there, a slice or an index array;
        the result row of the first one, or None when there is none; their times [s])."""
        steps = np.arange(first, first + count)
        if self.every == 1:
            return slice(None), first, self.start + steps * self.h
        kept = steps[(steps % self.every == 0) | (steps == self.steps)]
        if not len(kept):
            return kept - first, None, kept * 1.0
        on_grid = kept % self.every == 0
        times = np.where(on_grid, self.start + (kept // self.every) * self.interval, self.start + kept * self.h)
        return kept - first, -(-int(kept[0]) // self.every), times


def choose_columns(names, patterns, unknown=None):
    """The names (in their order per pattern, each once) that patterns choose: column names, else fnmatch globs
    (holding one of GLOB_CHARACTERS); "time" (always recorded) is passed over. SspError for a glob matching nothing or a name
    that is none of names (unknown(name): the message for it, default "no output ..."), with the close matches."""
    chosen = []
    for pattern in map(str, patterns):
        if pattern == "time":
            continue
        if pattern in names:
            matched = [pattern]
        elif any(c in pattern for c in GLOB_CHARACTERS):
            matched = [name for name in names if fnmatch.fnmatchcase(name, pattern)]
            if not matched:
                raise SspError(f"output pattern {pattern!r} matches no output{_close_matches(pattern, names)}")
        else:
            message = unknown(pattern) if unknown else f"output {pattern!r}: no such output"
            raise SspError(message + _close_matches(pattern, names))
        chosen += [name for name in matched if name not in chosen]
    return chosen


def _close_matches(text, names):
    close = difflib.get_close_matches(text, names, n=CLOSE_MATCHES)
    return f"; close matches: {', '.join(close)}" if close else f"; outputs: {', '.join(names[:CLOSE_MATCHES])}, ..."


def outputs_wanted(slaves, outputs):
    """[(slave index, variable name)] of the recorded outputs, in result-column order; outputs: column names or
    fnmatch globs over them (choose_columns), or None for every Real output."""
    index = {s.name: i for i, s in enumerate(slaves)}
    every = {column_name(s.name, name): (i, name) for i, s in enumerate(slaves) for name in s.outputs}
    if outputs is None:
        return list(every.values())

    def unknown(full):
        owner, name = split_column(full)
        if owner not in index:
            return f"output {full!r}: unknown component {owner!r} (components: {', '.join(index)})"
        return f"output {full!r}: {owner!r} has no Real output {name!r} (outputs: {', '.join(slaves[index[owner]].outputs)})"

    return [every[name] for name in choose_columns(list(every), outputs, unknown)]


class Plan:
    """Precomputed per-step work: value references, result columns and staging buffers.

    inputs, blocks and width describe the Real connections (the result buffer); discrete the Integer and
    Boolean ones (a DiscreteWiring), or None when the system has none; factors the base steps per
    communication step of each component (step_factors of the base step h [s]).
    """

    def __init__(self, structure, slaves, wanted, coupling, h):
        self.factors = step_factors(structure, h)  # base steps per communication step of each component
        index = {s.name: i for i, s in enumerate(slaves)}
        connections = []
        discrete = []
        for c in structure.connections:
            source, target = slaves[index[c.start_element]], slaves[index[c.end_element]]
            kind = _connection_type(c, source.variable(c.start_connector, ("output",), f"connection {c}: start"),
                                    target.variable(c.end_connector, ("input",), f"connection {c}: end"))
            entry = (index[c.start_element], c.start_connector, index[c.end_element],
                     target.variables[c.end_connector], c)
            (connections if kind == "Real" else discrete).append(entry)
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
        self.inputs = []  # per slave: [(source index, column, vr, factor, offset)] sorted by vr
        for i in range(len(slaves)):
            mine = [(s, self.columns[(s, name)], v.valueReference, c.factor, c.offset)
                    for s, name, t, v, c in connections if t == i]
            self.inputs.append(sorted(mine, key=lambda entry: entry[2]))
        self.coupling = coupling
        self.discrete = DiscreteWiring(slaves, discrete) if discrete else None

    def reads_current_row(self, source, target):
        """True when target, stepped after source in Gauss-Seidel, sees source's new outputs."""
        return reads_current_row(self.coupling, source, target)


def _connection_type(connection, start, end):
    """The type of a connection from variable start to variable end: Real, Integer or Boolean; SspError for
    two types, another type, or a linear transformation of an Integer or Boolean."""
    if start.type != end.type:
        raise SspError(f"connection {connection}: the start is {start.type} and the end {end.type}; SSP connects "
                       "variables of one type only (no conversion)")
    if start.type != "Real" and start.type not in DISCRETE_TYPES:
        raise SspError(f"connection {connection}: {start.type} variables cannot be connected (Real, Integer and "
                       "Boolean can)")
    if start.type in DISCRETE_TYPES and (connection.factor, connection.offset) != (1.0, 0.0):
        raise SspError(f"connection {connection}: an ssc:LinearTransformation (factor {connection.factor!r}, offset "
                       f"{connection.offset!r}) applies to Real connections only, this one is {start.type} (SSP "
                       f"allows an ssc:{start.type}MappingTransformation there, which the master does not support)")
    return start.type


class DiscreteWiring:
    """The Integer and Boolean connections of a plan, in int slots (fmi2Integer and fmi2Boolean are C ints).

    Each connected source output has a slot; values holds two rows of slots, [values at the start of
    the step | latest values], as the result buffer holds the previous and the current row: a target reads
    a source's latest value when it is stepped after it in Gauss-Seidel (Plan.reads_current_row), else
    the value at the start of the step. The master copies the latest row over the first before each step.
    blocks: per slave, {type: (first slot, [output names])}; inputs: per slave, {type: [(source index,
    slot, vr)] sorted by vr}.
    """

    def __init__(self, slaves, connections):
        """connections: [(source index, source output, target index, target variable, connection)]."""
        needed = {(s, name) for s, name, _, _, _ in connections}
        self.slots = {}  # (slave index, output name) -> slot
        self.blocks = []
        for i, slave in enumerate(slaves):
            block = {}
            for kind in DISCRETE_TYPES:
                names = [v.name for v in slave.md.modelVariables
                         if v.causality == "output" and v.type == kind and (i, v.name) in needed]
                block[kind] = (len(self.slots), names)
                self.slots.update({(i, name): len(self.slots) + k for k, name in enumerate(names)})
            self.blocks.append(block)
        self.count = len(self.slots)  # slots per row
        self.inputs = []
        for i in range(len(slaves)):
            self.inputs.append({kind: sorted([(s, self.slots[(s, name)], v.valueReference)
                                              for s, name, t, v, _ in connections if t == i and v.type == kind],
                                             key=lambda entry: entry[2]) for kind in DISCRETE_TYPES})
        self.values = (ctypes.c_int * (2 * self.count))()
