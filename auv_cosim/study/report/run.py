"""Executing a report's runs and reducing each table to its metrics.

Every number comes from a co-simulation of an .ssp archive through auv_cosim.master
(the paper's systems as `auv-cosim build` writes them; variants - another gain domain,
the plant's fin saturation - as archives derived from the scenario table into a
temporary folder). The runs go to local Dask worker processes through the sweeps' engine
(auv_cosim.study.sweep.engine: each archive shipped to the workers, its FMUs extracted and
instantiated once per worker, reset per run); each worker simulates one run and reduces it to
its metrics (auv_cosim.study.metrics) and decimated traces for the figures.
"""
import functools
import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from auv_cosim import registry
from auv_cosim.master.errors import NotBuilt
from auv_cosim.ssp.scenarios import SYSTEMS, with_parameters
from auv_cosim.study.report.plan import Run
from auv_cosim.study.run_metrics import AUV_OUTPUTS, BENCHMARK_OUTPUTS, PLANES, benchmark_metrics, plane_metrics

TRACE_POINTS = 8000  # samples per trace kept for the figures
ZOOM = 0.5  # s of full-resolution control signal kept for the step-size figure



# --- archives of the variants -------------------------------------------------------------------------

def variant_system(run):
    """The scenario-table system of a run with its reading's parameter overrides applied."""
    system = SYSTEMS[run.system]
    overrides = {name: dict(changes) for name, changes in run.overrides().items()}
    return with_parameters(system, overrides, f"{system.name}-{run.reading}") if overrides else system


def write_variant_archive(run, fmus_dir, directory):
    """<directory>/<system>-<reading>.ssp from the table entry and the FMUs built in fmus_dir."""
    from auv_cosim.ssp.writer import write_archive

    system = variant_system(run)
    target = Path(directory) / f"{system.name}.ssp"
    return target if target.is_file() else write_archive(system, fmus_dir, directory)


# --- one table reduced to metrics -----------------------------------------------------------------------

def _decimate(table, names):
    stride = max(1, len(table) // TRACE_POINTS)
    return {name: np.ascontiguousarray(table[name][::stride]) for name in ("time",) + tuple(names)}


def _zoom(table, names, start):
    t = table["time"]
    mask = (t >= start) & (t <= start + ZOOM)
    return {name: np.ascontiguousarray(table[name][mask]) for name in ("time",) + tuple(names)}


def _reduce(run, table, outputs):
    """The metric rows of a finished run; none if an output is not finite."""
    if not all(np.all(np.isfinite(table[name])) for name in outputs):
        return "failed: non-finite outputs", []
    if run.family == "benchmark":
        return "ok", [benchmark_metrics(table, run.step)]
    return "ok", [plane_metrics(table, plane, run.system, run.step, run.stop_time) for plane in PLANES]


def recorded_outputs(run):
    """The outputs a run records: the family's list, less those its system's FMUs do not have (an LQI
    controller has no sigma or e_hat)."""
    wanted = BENCHMARK_OUTPUTS if run.family == "benchmark" else AUV_OUTPUTS
    fmus = {c.name: c.fmu for c in SYSTEMS[run.system].components}
    present = {f"{name}.{v.name}" for name, fmu in fmus.items() for v in registry.fmu(fmu).outputs}
    return tuple(name for name in wanted if name in present)


def reduce_report_run(run, outputs, table):
    """A finished run's status, metric rows, decimated traces and the zoom of its control signals."""
    status, rows = _reduce(run, table, outputs)
    zoom_start = max(0.0, table["time"][-1] - 2 * ZOOM)
    return {"status": status, "rows": rows, "traces": _decimate(table, outputs),
            "zoom": _zoom(table, [n for n in outputs if n.endswith(".u")], zoom_start)}


def _failed(run, error, wall):
    """The outcome of a run whose simulation failed: a diverging loop ends in an FMU error, a measured outcome."""
    return {"run": run, "status": f"failed: {str(error).splitlines()[0]}", "rows": [], "traces": None, "zoom": None,
            "wall": wall}


def execute(run, archive, fmus_dir):
    """Simulate one run through auv_cosim.master.simulate and reduce it (the engine's runs give the same)."""
    from auv_cosim.master import simulate

    began = time.perf_counter()
    outputs = recorded_outputs(run)
    try:
        table = simulate(archive, stop_time=run.stop_time, step=run.step, fmus_dir=fmus_dir, outputs=outputs)
    except Exception as error:
        return _failed(run, error, time.perf_counter() - began)
    return {"run": run, **reduce_report_run(run, outputs, table), "wall": time.perf_counter() - began}


# --- every run ------------------------------------------------------------------------------------------

def _archives(runs, fmus_dir, variants):
    """{run: archive}: the built archive of a default run, a derived one in variants for the others."""
    archives = {}
    for run in runs:
        if run.reading == "default":
            archive = fmus_dir / f"{run.system}.ssp"
            if not archive.is_file():
                raise NotBuilt(archive, fmus_dir)
        else:
            archive = write_variant_archive(run, fmus_dir, variants)
        archives[run] = archive
    return archives


def engine_context(engine, jobs):
    """A context giving the Engine to run on: the caller's (left running, so that every section of a report shares
    its workers), or a new one of jobs local workers (auv_cosim.study.sweep.engine)."""
    import contextlib

    from auv_cosim.study.sweep import Engine

    return contextlib.nullcontext(engine) if engine is not None else Engine(workers=jobs)


def run_all(runs, fmus_dir, jobs, progress=True, engine=None):
    """Simulate every run on the engine given, else on jobs local Dask workers (auv_cosim.study.sweep.engine), the
    longest first; returns the outcomes in completion order."""
    from auv_cosim.study.sweep import Job

    fmus_dir = Path(fmus_dir)
    if not fmus_dir.is_dir():
        raise NotBuilt(f"FMU folder {fmus_dir}", fmus_dir)
    variants = Path(tempfile.mkdtemp(prefix="auvcosim_report_"))
    try:
        archives = _archives(runs, fmus_dir, variants)
        ordered = sorted(runs, key=lambda r: -r.cost)
        with engine_context(engine, jobs) as running:
            work = []
            for run in ordered:
                outputs = recorded_outputs(run)
                job = Job(run, (), run.stop_time, run.step, outputs, functools.partial(reduce_report_run, run, outputs))
                work.append((running.load(archives[run]), job))
            return [_report_outcome(outcome) for outcome in running.run(work, chunk=1, progress=progress)]
    finally:
        shutil.rmtree(variants, ignore_errors=True)


def _report_outcome(outcome):
    """An engine Outcome as the report's outcome dict."""
    if outcome.status != "ok":
        return _failed(outcome.key, outcome.error, outcome.wall)
    return {"run": outcome.key, **outcome.result, "wall": outcome.wall}


class Results:
    """Metrics of every run, looked up by (family, scenario, controller, reading, step, stop, scope)."""

    def __init__(self, mode, outcomes):
        self.mode = mode
        self.outcomes = {o["run"]: o for o in outcomes}

    def run(self, family, scenario, controller, reading="default", step=None, stop_time=None):
        """The Run of a system under a reading; step and stop time default to the mode's for the family."""
        if family == "benchmark":
            step = step or self.mode.benchmark_step
            stop_time = stop_time or self.mode.benchmark_stop
        else:
            step = step or self.mode.auv_step
            stop_time = stop_time or self.mode.auv_stop
        return Run(family, scenario, controller, reading, step, stop_time)

    def has(self, run):
        return run in self.outcomes

    def value(self, run, scope, metric):
        """A metric of a simulated run; NaN if the run failed (every check on it then fails)."""
        outcome = self.outcomes[run]
        for row in outcome["rows"]:
            if row["scope"] == scope:
                return row.get(metric, math.nan)
        return math.nan

    def measured(self, run, scope, metric):
        """value(), or NaN for a run that was not simulated."""
        return self.value(run, scope, metric) if self.has(run) else math.nan

    def status(self, run):
        return self.outcomes[run]["status"]
