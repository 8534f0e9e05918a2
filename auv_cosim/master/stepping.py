"""The stepping loop: CHUNK steps per buffer fill, in C (master_loop.c) or, without a C compiler, in Python.

Hot path: per component and step, its inputs are gathered from the buffer
(factor * value + offset) into a small staging array, then one fmi2SetReal, one
fmi2DoStep and one fmi2GetReal that writes the component's outputs directly
into the buffer; every status is checked. All column indices and value
references are precomputed. The loop runs in C (auv_cosim/master/master_loop.c,
compiled once per content hash into ~/.cache/auv-cosim and called through
ctypes.PyDLL, so the GIL stays held while the Python FMUs re-enter the
interpreter); without a C compiler the same loop runs in Python on ctypes
prototypes of the FMU's functions, with the same numbers.

Integer and Boolean connections (auv_cosim.master.plan.DiscreteWiring) add, for the
components that have them only, one fmi2SetInteger and one fmi2SetBoolean after the
fmi2SetReal and one fmi2GetInteger and one fmi2GetBoolean after the fmi2GetReal, and
per step one copy of the latest int slots over those of the step's start.

A component with a communication step of its own, every m base steps (Plan.factors, m > 1), is set and
stepped (doStep of m h) at the first base step of each period and read at its last; in between its output
columns are copied from the previous row (its Integer and Boolean slots keep their values): the zero-order
hold auv_cosim.master.run describes. Components with m = 1 take the single-rate path unchanged.
"""
import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections import namedtuple
from pathlib import Path

CHUNK = 2000  # steps per buffer fill: recorders and the progress bar are fed once a chunk
COUPLINGS = ("gauss-seidel", "jacobi")  # the coupling of the components over a step (auv_cosim.master.run)


def reads_current_row(coupling, source, target):
    """True when component target, stepped after source in Gauss-Seidel, sees source's new outputs."""
    return coupling == "gauss-seidel" and source < target
CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2GetInteger",
         "fmi2GetBoolean")  # the failing call's number in a stepper's failure (master_loop.c)


def load_loop(path):
    """run_steps of a compiled master_loop.c library at path, loaded through ctypes.PyDLL (the GIL stays held)."""
    library = ctypes.PyDLL(str(path))  # keeps the GIL: the Python FMUs re-enter it cheaply
    run_steps = library.run_steps
    run_steps.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_long, ctypes.c_long,
                          ctypes.c_long, ctypes.c_long, ctypes.c_double, ctypes.c_double, ctypes.c_void_p,
                          ctypes.c_void_p, ctypes.c_long]
    run_steps.restype = ctypes.c_int
    return run_steps


def compile_loop(target, compiler, source_name="master_loop.c"):
    """Compile auv_cosim/master/<source_name> (default master_loop.c) into the shared library target (written
    atomically); False when the compiler fails."""
    source = Path(__file__).with_name(source_name)
    partial = target.with_name(f".{target.stem}.{os.getpid()}{target.suffix}")
    done = subprocess.run([compiler, "-shared", "-fPIC", "-O2", "-ffp-contract=off", "-o", str(partial),
                           str(source)], capture_output=True)
    if done.returncode != 0:
        partial.unlink(missing_ok=True)
        return False
    os.replace(partial, target)
    return True


def compiled_library(source_name, load):
    """load(path) of auv_cosim/master/<source_name> compiled once per content hash (in the user's cache folder,
    else the temporary folder); None without a C compiler."""
    source = Path(__file__).with_name(source_name)
    digest = hashlib.sha256(source.read_bytes()).hexdigest()[:16]
    compiler = shutil.which("gcc") or shutil.which("cc")
    for cache in (Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "auv-cosim",
                  Path(tempfile.gettempdir()) / f"auv-cosim-{os.getuid()}"):
        target = cache / f"{source.stem}-{digest}.so"
        try:
            if cache.is_dir() and cache.stat().st_uid != os.getuid():
                continue  # never load a library another user could have placed
            if not target.is_file():
                if compiler is None:
                    return None
                cache.mkdir(parents=True, exist_ok=True)
                if not compile_loop(target, compiler, source_name):
                    return None
            return load(target)
        except OSError:
            continue
    return None


def _loop_library():
    """run_steps of auv_cosim/master/master_loop.c, compiled once per content hash; None without a C compiler."""
    global _LOOP
    if _LOOP is False:
        _LOOP = compiled_library("master_loop.c", load_loop)
    return _LOOP


_LOOP = False  # not looked for yet


class _CPorts(ctypes.Structure):
    """struct discrete_ports of auv_cosim/master/master_loop.c: a component's Integer or Boolean connections."""

    _fields_ = [("set", ctypes.c_void_p), ("get", ctypes.c_void_p), ("in_vrs", ctypes.c_void_p),
                ("in_count", ctypes.c_size_t), ("in_index", ctypes.c_void_p), ("stage", ctypes.c_void_p),
                ("out_vrs", ctypes.c_void_p), ("out_count", ctypes.c_size_t), ("out_index", ctypes.c_long)]


class _CSlave(ctypes.Structure):
    """struct slave of auv_cosim/master/master_loop.c."""

    _fields_ = [("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("in_vrs", ctypes.c_void_p), ("in_count", ctypes.c_size_t),
                ("in_index", ctypes.c_void_p), ("in_factor", ctypes.c_void_p), ("in_offset", ctypes.c_void_p),
                ("stage", ctypes.c_void_p), ("out_vrs", ctypes.c_void_p), ("out_count", ctypes.c_size_t),
                ("out_index", ctypes.c_long), ("discrete", ctypes.c_int), ("integer", _CPorts),
                ("boolean", _CPorts), ("factor", ctypes.c_long), ("last_start", ctypes.c_long),
                ("period", ctypes.c_double)]


Port = namedtuple("Port", "set get in_vrs in_slots stage out_vrs out_count out_first")  # one type's connections


def _discrete_ports(slave, i, plan, discrete):
    """The Integer, then the Boolean Port of slave i: setter and getter, input vrs, input slots relative to
    the latest row (negative: the step's start), staging array, output vrs, their count and first slot."""
    ports = []
    for kind, setter, getter in (("Integer", slave.set_integer, slave.get_integer),
                                 ("Boolean", slave.set_boolean, slave.get_boolean)):
        entries = discrete.inputs[i][kind]
        first, names = discrete.blocks[i][kind]
        ports.append(Port(setter, getter, (ctypes.c_uint * max(len(entries), 1))(*[vr for _, _, vr in entries]),
                          tuple(slot - (0 if plan.reads_current_row(s, i) else discrete.count)
                                for s, slot, _ in entries),
                          (ctypes.c_int * max(len(entries), 1))(),
                          (ctypes.c_uint * max(len(names), 1))(*[slave.variables[n].valueReference for n in names]),
                          len(names), first))
    return ports


def _has_discrete(discrete, i):
    """True when slave i has Integer or Boolean connections (inputs or connected outputs)."""
    return discrete is not None and (any(discrete.inputs[i].values()) or
                                     any(names for _, names in discrete.blocks[i].values()))


def _slots(discrete):
    """The int slots of a DiscreteWiring, or one unused slot without one; their count per row."""
    if discrete is None:
        return (ctypes.c_int * 1)(), 0
    return discrete.values, discrete.count


UNBOUNDED = 2 ** 62  # the last base step of a run with no stop time (a system FMU without one)


def last_starts(factors, steps):
    """Per component, the last base step a period of its own may begin at so that it ends by base step steps
    (None: no stop time, any); a component with factor 1 steps at every base step up to steps anyway."""
    return [UNBOUNDED if steps is None else steps - factor + 1 for factor in factors]


def c_stepper(slaves, plan, base, width, t0, h, run_steps, discrete=None, steps=None):
    """advance(row0, n_first, n_last) running the steps in master_loop.c; None or the failure.

    base: address of a C array of doubles, width columns per row, whose first row holds step row0.
    discrete: the plan's DiscreteWiring of Integer and Boolean connections, or None.
    steps: the base steps of the run (a slower component begins no period that ends after them), None: unbounded.
    """
    table = (_CSlave * len(slaves))()
    for entry, factor, last in zip(table, plan.factors, last_starts(plan.factors, steps)):
        entry.factor, entry.last_start, entry.period = factor, last, factor * h
    keep = []
    for i, slave in enumerate(slaves):
        entries = plan.inputs[i]
        count = len(entries)
        arrays = [(ctypes.c_uint * max(count, 1))(*[vr for _, _, vr, _, _ in entries]),
                  (ctypes.c_long * max(count, 1))(*[column - (0 if plan.reads_current_row(s, i) else width)
                                                    for s, column, _, _, _ in entries]),
                  (ctypes.c_double * max(count, 1))(*[factor for _, _, _, factor, _ in entries]),
                  (ctypes.c_double * max(count, 1))(*[offset for _, _, _, _, offset in entries]),
                  (ctypes.c_double * max(count, 1))()]
        first, names = plan.blocks[i]
        outputs = (ctypes.c_uint * max(len(names), 1))(*[slave.variables[n].valueReference for n in names])
        keep += arrays + [outputs]
        entry = table[i]
        entry.component = slave.handle
        for field in ("set_real", "get_real", "do_step"):
            setattr(entry, field, ctypes.cast(getattr(slave, field), ctypes.c_void_p).value)
        entry.in_vrs, entry.in_index, entry.in_factor, entry.in_offset, entry.stage = map(ctypes.addressof, arrays)
        entry.in_count = count
        entry.out_vrs, entry.out_count, entry.out_index = ctypes.addressof(outputs), len(names), first
        if _has_discrete(discrete, i):
            entry.discrete = 1
            for ports, port in zip((entry.integer, entry.boolean), _discrete_ports(slave, i, plan, discrete)):
                in_index = (ctypes.c_long * max(len(port.in_slots), 1))(*port.in_slots)
                keep += [port.in_vrs, in_index, port.stage, port.out_vrs]
                ports.set, ports.get = (ctypes.cast(f, ctypes.c_void_p).value for f in (port.set, port.get))
                ports.in_vrs, ports.in_count = ctypes.addressof(port.in_vrs), len(port.in_slots)
                ports.in_index, ports.stage = ctypes.addressof(in_index), ctypes.addressof(port.stage)
                ports.out_vrs, ports.out_count, ports.out_index = ctypes.addressof(port.out_vrs), port.out_count, \
                    port.out_first
    slots, slot_count = _slots(discrete)
    failure = (ctypes.c_long * 3)()

    def advance(row0, n_first, n_last):
        status = run_steps(table, len(slaves), base, width, row0, n_first, n_last, t0, h, failure, slots,
                           slot_count)
        return (failure[0], failure[1], failure[2], status) if status else None

    advance.keep = (table, keep, slots)
    return advance


def python_stepper(slaves, plan, base, width, rows, t0, h, discrete=None, steps=None):
    """advance(row0, n_first, n_last) in Python, the same operations as c_stepper (no C compiler needed)."""
    flat = (ctypes.c_double * (rows * width)).from_address(base)
    timing = list(zip(plan.factors, last_starts(plan.factors, steps)))  # per component: (factor, last start)
    slots, slot_count = _slots(discrete)
    keep = [slots]
    work = []
    for i, slave in enumerate(slaves):
        entries = plan.inputs[i]
        stage = (ctypes.c_double * max(len(entries), 1))()
        in_vrs = (ctypes.c_uint * max(len(entries), 1))(*[vr for _, _, vr, _, _ in entries])
        gather = tuple((k, column - (0 if plan.reads_current_row(s, i) else width), factor, offset)
                       for k, (s, column, _, factor, offset) in enumerate(entries))
        first, names = plan.blocks[i]
        out_vrs = (ctypes.c_uint * max(len(names), 1))(*[slave.variables[n].valueReference for n in names])
        keep += [stage, in_vrs, out_vrs]
        ports = None
        if _has_discrete(discrete, i):  # per type: setter, getter, addresses, slots, counts
            owned = _discrete_ports(slave, i, plan, discrete)
            ports = [(port.set, port.get, ctypes.addressof(port.in_vrs), port.in_slots, port.stage,
                      ctypes.addressof(port.stage), ctypes.addressof(port.out_vrs), port.out_count,
                      ctypes.addressof(slots) + ctypes.sizeof(ctypes.c_int) * (slot_count + port.out_first))
                     for port in owned]
            keep.append(owned)
        every, last = timing[i]
        work.append((i, slave.handle, slave.set_real, slave.do_step, slave.get_real, ctypes.addressof(in_vrs),
                     len(entries), stage, ctypes.addressof(stage), gather, ctypes.addressof(out_vrs), len(names),
                     first * 8, ports, every, last, every * h))
    stride = width * 8

    def advance(row0, n_first, n_last):
        for n in range(n_first, n_last + 1):
            t = t0 + (n - 1) * h
            row = base + (n - row0) * stride
            flat_row = (n - row0) * width
            if slot_count:
                slots[:slot_count] = slots[slot_count:]
            for i, c, set_real, do_step, get_real, in_vrs, in_count, stage, stage_address, gather, out_vrs, \
                    out_count, out_offset, ports, every, last, period in work:
                stepping = reading = True  # at every base step, unless the component has a slower step
                if every != 1:  # base steps per communication step of its own
                    phase = (n - 1) % every
                    stepping, reading = phase == 0 and n <= last, phase == every - 1 and n - phase <= last
                if stepping:
                    if in_count:
                        for k, index, factor, offset in gather:
                            stage[k] = flat[flat_row + index] * factor + offset
                        status = set_real(c, in_vrs, in_count, stage_address)
                        if status > 1:
                            return n, i, 0, status
                    if ports is not None:
                        for call, (setter, _, port_vrs, port_slots, port_stage, port_stage_address, _, _, _) in \
                                zip((3, 4), ports):
                            if port_slots:
                                for k, slot in enumerate(port_slots):
                                    port_stage[k] = slots[slot_count + slot]
                                status = setter(c, port_vrs, len(port_slots), port_stage_address)
                                if status > 1:
                                    return n, i, call, status
                    status = do_step(c, t, period, 1)
                    if status > 1:
                        return n, i, 1, status
                if not reading:
                    if out_count:  # held: the outputs of the previous row
                        ctypes.memmove(row + out_offset, row - stride + out_offset, out_count * 8)
                    continue
                if out_count:
                    status = get_real(c, out_vrs, out_count, row + out_offset)
                    if status > 1:
                        return n, i, 2, status
                if ports is not None:
                    for call, (_, getter, _, _, _, _, port_out, port_count, latest) in zip((5, 6), ports):
                        if port_count:
                            status = getter(c, port_out, port_count, latest)
                            if status > 1:
                                return n, i, call, status
        return None

    advance.keep = keep
    return advance


def step_chunks(slaves, plan, buffer, t0, h, steps, progress, emit, interrupt):
    """The stepping loop, CHUNK steps per buffer fill; emit(first row, rows) after each chunk.

    buffer row 0 holds the last row of the previous chunk (the inputs of the first
    step); a failure emits the complete rows before it, then raises CosimError; after
    each chunk interrupt.check(where) raises Interrupted when a stop signal arrived.
    """
    run_steps = _loop_library()
    rows, width = buffer.shape
    if run_steps is not None:
        advance = c_stepper(slaves, plan, buffer.ctypes.data, width, t0, h, run_steps, plan.discrete, steps)
    else:
        advance = python_stepper(slaves, plan, buffer.ctypes.data, width, rows, t0, h, plan.discrete, steps)
    bar = None
    if progress and steps and sys.stderr.isatty():  # no bar (and no tqdm to import) when stderr is no terminal
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", file=sys.stderr, delay=1.0, leave=False)
    try:
        for n_first in range(1, steps + 1, CHUNK):
            n_last = min(steps, n_first + CHUNK - 1)
            failure = advance(n_first - 1, n_first, n_last)
            done = n_last if failure is None else failure[0] - 1
            if done >= n_first:
                emit(n_first, buffer[1:done - n_first + 2])
            if failure is not None:
                n, i, call, status = failure
                t = t0 + (n - 1) * h
                slaves[i].fail(CALLS[call], t + h if call in (2, 5, 6) else t, status)
            buffer[0] = buffer[n_last - n_first + 1]
            if bar is not None:
                bar.update(n_last - n_first + 1)
            interrupt.check(f"at t = {t0 + n_last * h!r}")
    finally:
        if bar is not None:
            bar.close()
