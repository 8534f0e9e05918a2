"""`auv-cosim sweep`: a Monte Carlo or parameter sweep of one or more systems, from specification to figures.

Order of work: every input is checked in the client first (counts, systems, --vary against the
archive's components and the FMUs' parameters, metrics, specs, stop time, an --out holding another
sweep), so a bad specification fails before any worker starts; then the runs not yet in the
results table go to the engine (auv_cosim.study.sweep.engine); each row is written as its run
completes; at the end the table is sorted and the figures drawn.

Every system gets the same samples (the same values and seeds by run index): the systems are
compared on common random numbers.
"""
import csv
import functools
import hashlib
import io
import json
import math
import os
import signal
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auv_cosim.master import resolve_system
from auv_cosim.master.errors import OutputError
from auv_cosim.master.plan import OutputGrid, choose_columns, column_name, grid, output_every
from auv_cosim.master.recorders import (RunInfo, check_out_folder, check_output, record_written, recorder_for,
                                       refuse_foreign)
from auv_cosim.master.session import Session
from auv_cosim.ssp_format.reader import SspError
from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.stop_signals import Interrupted
from auv_cosim.study.sweep import reduction
from auv_cosim.study.sweep.engine import Engine
from auv_cosim.study.sweep.figures import spec_shares, write_figures
from auv_cosim.study.sweep.sampling import SAMPLINGS, run_count, samples
from auv_cosim.study.sweep.spec import SweepError, count, metric_columns, parse_spec, parse_vary, split_vary
from auv_cosim.study.sweep.table import ResultsTable
from auv_cosim.study.sweep.worker import Job

TABLE = "results.csv"
SETTINGS = "sweep.json"  # what the sweep in an --out folder is: a resumed sweep must be the same one
TRACES = "traces"
# the files of the folder itself (figures: auv_cosim.study.sweep.figures), refused before any run when they are there
# and no command wrote them (auv_cosim.master.recorders.refuse_foreign); the kept traces are checked once known
OWN_FILES = (SETTINGS, TABLE, f".{TABLE}.partial", "metrics.png", "metrics_vs_parameters.png", "within_spec.png")
MAX_RUNS = 100_000  # runs of all systems together: a bigger plan runs only with --yes
# s per communication step, at most, of a system of native FMUs and of pythonfmu FMUs (README: 0.2-1.6 us and
# 15-245 us a macro step in the master), for the plan's time estimate
STEP_COST = {"native": 2e-6, "pythonfmu": 2.5e-4}


@dataclass
class System:
    """One swept system as the client checked it."""

    name: str  # the SSD's system name (the scenario-table name of a built system)
    archive: Path
    kind: str  # reduction.family: "benchmark", "auv" or None (no metrics)
    step: float  # the communication step [s]
    stop_time: float  # [s]
    outputs: tuple  # the recorded outputs its metrics need
    metrics: list  # the metric columns it gives
    steps: int  # communication steps of a run
    native: bool  # every FMU of the archive a native one (auv_cosim.builder.native)
    specification: str  # SHA-256 of the archive's SSD, parameter sets and plot description (not its FMUs)
    columns: tuple = ()  # every Real output's column name, in the order of a full trace


@dataclass(frozen=True)
class Traces:
    """How the kept traces are written: seconds between rows (None: every step), the columns (names or
    globs, None: all) and the file format (auv_cosim.master.recorders.FORMATS), as `auv-cosim run` takes them."""

    interval: float = None
    outputs: tuple = None
    file_format: str = "csv"


@dataclass
class SweepResult:
    """What a sweep wrote and counted."""

    table: Path
    figures: list
    runs: int  # runs in the table
    failed: int
    skipped: int  # runs found complete in the table and not run again
    shares: dict  # {system: [share within all specs, within each]} (empty without specs)


def _inspect(text, fmus_dir, stop_time, depth_varied):
    """A System for a name or .ssp path: its FMUs' interface read once in the client."""
    path = resolve_system(text, fmus_dir)
    with Session(path) as session:
        structure = session.structure
        outputs = {f"{slave.name}.{name}" for slave in session.slaves for name in slave.outputs}
        every = tuple(column_name(slave.name, name) for slave in session.slaves for name in slave.outputs)
        types = {(slave.name, name): variable.type for slave in session.slaves
                 for name, variable in slave.variables.items() if variable.causality == "parameter"}
        components = {slave.name: sorted(n for (c, n) in types if c == slave.name) for slave in session.slaves}
    start, h, steps = grid(structure, stop_time, None)
    kind = reduction.family(outputs)
    metrics = reduction.available(outputs, kind, structure.name in SYSTEMS, depth_varied) if kind else []
    system = System(structure.name, path, kind, h, start + steps * h,
                    reduction.recorded(outputs, kind) if kind else None, metrics, steps, *_archive_identity(path),
                    every)
    return system, components, types


def _archive_identity(path):
    """(native, specification) of an .ssp archive: whether every FMU in it is a native one, and the SHA-256 of
    everything in it but the FMUs (the SSD, parameter values, plot description): what a resumed sweep must
    share, whereas a rebuild gives the FMUs new GUIDs."""
    digest, native = hashlib.sha256(), True
    with zipfile.ZipFile(path) as archive:
        for name in sorted(archive.namelist()):
            if name.endswith(".fmu"):
                with zipfile.ZipFile(io.BytesIO(archive.read(name))) as fmu:
                    native &= b'generationTool="auv-cosim native' in fmu.read("modelDescription.xml")
            else:
                digest.update(name.encode() + b"\0" + archive.read(name))
    return native, digest.hexdigest()


def plan_summary(systems, runs, workers):
    """One line: the plan's size and an upper estimate of its time on the workers (STEP_COST a step)."""
    steps = sum(system.steps for system in systems) * runs
    seconds = sum(system.steps * STEP_COST["native" if system.native else "pythonfmu"] for system in systems) * runs
    seconds /= max(1, workers)
    shown = f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min" if seconds < 7200 else \
        f"{seconds / 3600:.1f} h"
    return (f"{runs * len(systems)} runs ({runs} of each of {len(systems)} system{'s' * (len(systems) > 1)}), "
            f"{steps:.3g} steps: at most about {shown} on {workers} worker{'s' * (workers > 1)}")


def _varies(texts, components, types, label):
    """The Vary of each --vary text, checked against one system's components and parameters."""
    varies, seen = [], set()
    for text in texts:
        component, parameter, _ = split_vary(text)
        if component not in components:
            raise SweepError(f"--vary {text!r}: {label} has no component {component!r} "
                             f"(components: {', '.join(components)})")
        if (component, parameter) not in types:
            raise SweepError(f"--vary {text!r}: {parameter!r} is not a parameter of {label}'s component "
                             f"{component!r} (parameters: {', '.join(components[component])})")
        if (component, parameter) in seen:
            raise SweepError(f"--vary {text!r}: {component}.{parameter} is varied twice")
        seen.add((component, parameter))
        varies.append(parse_vary(text, types[(component, parameter)]))
    return varies


def _check_out(out, settings, names):
    """An --out folder may hold this sweep (resumed) or nothing yet, and its table must be writable; SweepError
    for another sweep (naming what differs), rows of another system, a table the sweep cannot write, or (in a
    folder that is not this sweep's: no sweep.json of its settings) a file of OWN_FILES that auv-cosim did not
    write (auv_cosim.master.recorders.refuse_foreign)."""
    try:
        check_out_folder(out)
        check_output(out / TABLE, role="--out: the results table")
        check_output(out / f".{TABLE}.partial", role="--out: the results table's temporary file")
    except OutputError as error:
        raise SweepError(str(error)) from None
    path = out / SETTINGS
    if path.is_file():
        try:
            before = json.loads(path.read_text())
        except (ValueError, UnicodeDecodeError):
            before = None
        if not isinstance(before, dict):
            raise SweepError(f"--out {out}: {path} is not the settings of a sweep (a JSON object): it is not "
                             "overwritten; move it away or give another --out")
        if before != settings:
            changed = sorted(k for k in settings if before.get(k) != settings[k])
            details = "; ".join(f"{k}: {before.get(k)!r} there, {settings[k]!r} here" for k in changed
                                if k != "specifications")
            if "specifications" in changed:
                details += ("; " if details else "") + "the systems' SSD or parameter values differ"
            raise SweepError(f"--out {out} holds another sweep ({details}): give another --out, or the same "
                             "options and systems to resume it")
        return  # this sweep's folder, resumed: its files are the sweep's own
    if (out / TABLE).is_file():
        others = sorted({row["system"] for row in _table_rows(out / TABLE)} - set(names))
        if others:
            raise SweepError(f"--out {out}: its {TABLE} holds runs of {', '.join(others)}, not a system of this "
                             "sweep (and no sweep.json says what it is): give another --out")
    try:
        refuse_foreign(out, OWN_FILES)
    except OutputError as error:
        raise SweepError(str(error)) from None


def _table_rows(path):
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def plan(systems, vary=(), sampling="factorial", runs=1, seed=0, stop_time=None, metrics=None, out="sweep",
         specs=(), fmus_dir="fmus", yes=False, workers=None):
    """Everything checked, nothing run: (systems, varies, samples, metric columns, specs, settings). A plan of
    more than MAX_RUNS runs is refused unless yes."""
    if sampling not in SAMPLINGS:
        raise SweepError(f"--sampling {sampling!r} is not one of {', '.join(SAMPLINGS)}")
    runs, seed = count(runs, "--runs", 1), count(seed, "--seed", 0)
    if stop_time is not None and not (isinstance(stop_time, (int, float)) and math.isfinite(stop_time)
                                      and stop_time > 0):
        raise SweepError(f"--stop-time {stop_time!r} must be a positive finite number [s]")
    if not systems:
        raise SweepError("no system to sweep")
    depth_varied = any(c == "reference" and p.startswith("depth_") for c, p, _ in map(split_vary, vary))
    checked, varies = [], None
    for text in systems:
        system, components, types = _inspect(text, fmus_dir, stop_time, depth_varied)
        own = _varies(vary, components, types, system.name)
        if varies is not None and [v.type for v in own] != [v.type for v in varies]:
            raise SweepError(f"--vary: the parameters have other types in {system.name} than in {checked[0].name}")
        varies = own
        checked.append(system)
    names = [s.name for s in checked]
    if len(set(names)) != len(names):
        raise SweepError(f"a system is given twice: {', '.join(names)}")
    common = [c for c in checked[0].metrics if all(c in s.metrics for s in checked)]
    columns = metric_columns(metrics, common)
    for system in checked:
        if system.kind is None and columns:
            raise SweepError(f"{system.name} is neither a benchmark nor an AUV system of the report: it has no "
                             "metrics (give --metrics none)")
    spec_list = [parse_spec(text, columns) for text in specs]
    settings = {"systems": names, "vary": list(vary), "sampling": sampling, "runs": runs, "seed": seed,
                "stop_time": [s.stop_time for s in checked], "metrics": columns,
                "specifications": [s.specification for s in checked]}
    _check_out(Path(out), settings, names)
    total = run_count(varies, sampling, runs) * len(checked)
    if total > MAX_RUNS and not yes:
        raise SweepError(f"the plan has {total} runs, more than {MAX_RUNS}: "
                         f"{plan_summary(checked, total // len(checked), workers or os.cpu_count() or 1)}; "
                         "give --yes to run it")
    return checked, varies, samples(varies, sampling, runs, seed), columns, spec_list, settings


def _job(system, sample, varies, columns, keep):
    reduce = (functools.partial(reduction.reduce_run, system.kind, system.name, system.step, system.stop_time,
                                system.outputs, columns) if columns else None)
    parameters = tuple((v.component, v.parameter, value) for v, value in zip(varies, sample.values))
    return Job((system.name, sample.index), parameters, system.stop_time, None,
               None if keep else system.outputs, reduce, keep)


def _check_traces(traces, systems):
    """SweepError unless every system takes the trace options: an interval that is a whole multiple of its
    step, output patterns that name its outputs, a known format."""
    for system in systems:
        try:
            output_every(system.step, traces.interval)
            if traces.outputs is not None:
                choose_columns(list(system.columns), traces.outputs)
            recorder_for(Path("trace"), traces.file_format)
        except SspError as error:
            raise SweepError(f"the traces of {system.name}: {error}") from None


def _trace_name(system, index, traces):
    """traces/<system>-run<index>.<format>: a kept run's file, relative to the --out folder."""
    return f"{TRACES}/{system}-run{index:06d}.{traces.file_format}"


def _write_trace(table, path, system, traces):
    """A kept run's full table as the results file `auv-cosim run` writes with the same options."""
    every = [n for n in table.dtype.names if n != "time"]
    names = every if traces.outputs is None else choose_columns(every, traces.outputs)
    rows = OutputGrid((float(table["time"][0]), system.step, len(table) - 1), traces.interval)
    positions, _, times = rows.select(0, len(table))
    values = np.column_stack([table[n][positions] for n in names]) if names else np.empty((len(times), 0))
    recorder = recorder_for(path, traces.file_format)
    recorder.open(names, list(range(len(names))), rows.rows,
                  RunInfo(system.name, rows.start, rows.h, rows.start + rows.steps * rows.h, rows.interval,
                          "gauss-seidel"))
    recorder.write(0, times, values)
    recorder.close()


def sweep(systems, vary=(), sampling="factorial", runs=1, seed=0, stop_time=None, metrics=None, out="sweep",
          keep_traces=0, workers=None, scheduler=None, chunk=None, specs=(), fmus_dir="fmus", progress=True,
          yes=False, traces=Traces()):
    """Run a sweep (see the module docstring and docs/sweeps.md); returns a SweepResult.

    systems: names or .ssp paths; vary: 'component.parameter=DIST' texts; metrics: None (every one the
    systems give) or names; specs: 'metric<=value' texts; workers: local processes (default: the cores);
    scheduler: an existing Dask scheduler's address instead; chunk: runs per task (default: runs spread
    over 4 tasks per worker, at most 50); yes: run a plan of more than MAX_RUNS runs; traces: how the kept traces
    are written (Traces). With progress, prints the plan's size and time estimate (plan_summary) first.
    """
    if isinstance(systems, (str, Path)):
        systems = [systems]
    keep_traces = count(keep_traces, "--keep-traces", 0)
    workers = None if workers is None else count(workers, "--workers", 1)
    chunk = None if chunk is None else count(chunk, "--chunk", 1)
    checked, varies, drawn, columns, spec_list, settings = plan(
        systems, vary, sampling, runs, seed, stop_time, metrics, out, specs, fmus_dir, yes, workers)
    if progress:
        print(f"sweep: {plan_summary(checked, len(drawn), workers or os.cpu_count() or 1)}", flush=True)
    _check_traces(traces, checked)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record_written(out, [out / name for name in OWN_FILES])  # before they are written: a resumed sweep owns them
    table = ResultsTable(out / TABLE, {v.name: v.type for v in varies}, columns, [s.name for s in checked])
    (out / SETTINGS).write_text(json.dumps(settings, indent=1) + "\n")
    todo = [(s, sample) for s in checked for sample in drawn if not table.done(s.name, sample.index)]
    skipped = len(checked) * len(drawn) - len(todo)
    kept = {(s.name, sample.index) for s, sample in todo[:keep_traces]}
    trace_files = [out / _trace_name(name, index, traces) for name, index in sorted(kept)]
    refuse_foreign(out, [path.relative_to(out).as_posix() for path in trace_files])
    record_written(out, trace_files)
    if todo:
        try:
            with Engine(workers, scheduler) as engine:
                plugins = {s.name: engine.load(s.archive) for s in checked}
                size = chunk or max(1, min(50, math.ceil(len(todo) / (4 * engine.worker_count()))))
                work = [(plugins[s.name], _job(s, sample, varies, columns, (s.name, sample.index) in kept))
                        for s, sample in todo]
                by_key = {(s.name, sample.index): sample for s, sample in todo}
                by_name = {s.name: s for s in checked}
                for outcome in engine.run(work, size, progress):
                    _record(table, outcome, by_key[outcome.key], varies, columns, out, by_name[outcome.key[0]],
                            traces)
        except KeyboardInterrupt as error:
            raise Interrupted(f"interrupted: the {len(table.rows)} runs done are kept in {table.finish()}; the "
                              "same command resumes the sweep", getattr(error, "signum", signal.SIGINT)) from None
    path = table.finish()
    records = table.records()
    figures = write_figures(records, [s.name for s in checked], columns, [v.name for v in varies], spec_list, out)
    failed = sum(r["status"] != "ok" for r in records)
    return SweepResult(path, figures, len(records), failed, skipped,
                       spec_shares(records, [s.name for s in checked], spec_list) if spec_list else {})


def _record(table, outcome, sample, varies, columns, out, system, traces):
    """One outcome as a row of the table (and its trace file when kept, written as traces says)."""
    index = outcome.key[1]
    row = {"system": system.name, "run": index, "seed": sample.seed, "status": outcome.status,
           "error": outcome.error.splitlines()[0] if outcome.error else "", "wall_s": outcome.wall}
    row.update({v.name: value for v, value in zip(varies, sample.values)})
    if outcome.result:
        row.update(outcome.result)
    if outcome.table is not None:
        _write_trace(outcome.table, out / _trace_name(system.name, index, traces), system, traces)
    table.add(row)


def sweep_cli(args):
    """`auv-cosim sweep`: run it, print the table, the figures and the counts (and the spec shares); returns the
    exit code: 1 when, with --spec, a run is out of spec (a failed run is; one line on stderr), else 0."""
    result = sweep(args.system, vary=args.vary, sampling=args.sampling, runs=args.runs, seed=args.seed,
                   stop_time=args.stop_time, metrics=args.metrics, out=args.out, keep_traces=args.keep_traces,
                   workers=args.workers, scheduler=args.scheduler, chunk=args.chunk, specs=args.spec,
                   fmus_dir=args.fmus, yes=args.yes, traces=Traces(args.output_interval, args.outputs, args.format))
    print(f"sweep: {result.runs} runs ({result.failed} failed, {result.skipped} already done) in {result.table}")
    for path in result.figures:
        print(path)
    for system, shares in result.shares.items():
        print(f"{system}: {shares[0]:.1%} of runs within every spec")
    outside = [f"{system} {1.0 - shares[0]:.1%}" for system, shares in result.shares.items() if shares[0] < 1.0]
    if outside:
        print(f"auv-cosim sweep: runs out of spec (failed runs included): {', '.join(outside)}; see {result.table}",
              file=sys.stderr)
        return 1
    return 0
