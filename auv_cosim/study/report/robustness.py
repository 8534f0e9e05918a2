"""The report section "Robustness: the probability of meeting the spec": a Monte Carlo sweep of the -fins systems.

The systems auv-<CURRENT>-<controller>-fins (auv_cosim.ssp.scenarios), CURRENT = fast2, the four controllers of
the fins section. Run i of every controller gets the same values, drawn by the sweeps' sampling
(auv_cosim.study.sweep.sampling: the stream SeedSequence(ROOT_SEED, spawn_key=(i,)), 'random' sampling):
- plant.uncertainty = UNCERTAINTY (0.2, the paper's 20 %) and plant.uncertainty_seed = the run's own seed, so each
  of the plant's coefficients is scaled by its own 1 + 0.2 U(-1, 1) (AuvPlant's per-coefficient form);
- the current's bias, amplitude and angular frequency of each plane (current.bias_y/_z, amplitude_y/_z,
  omega_y/_z), each uniform within +-SPREAD (20 %) of the system's value (a zero value stays zero); the phase
  is the system's.
The runs go to the sweeps' Dask engine (auv_cosim.study.report.fins.run_on_engine, as run_all's).

The spec is the fins issue's acceptance targets (auv_cosim.study.report.fins): RMS tracking error after
ACCEPTANCE_AFTER = 10 s below 1 deg of heading and 0.1 m of depth (TARGETS), both planes; the STA's stricter
0.25 deg / 0.02 m (STA_TARGETS) is counted too, for every controller. A failed run meets neither. The
probability of meeting a spec is estimated as k / n with the Wilson score interval at 95 % (wilson_interval).
"""
import csv
import math
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from auv_cosim.master.errors import NotBuilt
from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.study import metrics
from auv_cosim.study.report.fins import (ACCEPTANCE_AFTER, FINS_CONTROLLERS, STA_TARGETS, TARGETS, fins_system,
                                         run_on_engine)
from auv_cosim.study.report.judge import fmt
from auv_cosim.study.report.plan import label
from auv_cosim.study.run_metrics import PLANES

CURRENT = "fast2"  # the -fins current of the sweep
UNCERTAINTY = 0.2  # plant.uncertainty: the bound p of each coefficient's 1 + p U(-1, 1), (0, 1)
SPREAD = 0.2  # the current's parameters drawn uniformly within (1 +- SPREAD) x the system's value
CURRENT_PARAMETERS = ("bias_y", "amplitude_y", "omega_y", "bias_z", "amplitude_z", "omega_z")  # of OceanCurrent
ROOT_SEED = 2024  # the sweep's root seed (numpy SeedSequence)
PLAN = {"quick": (6, 20.0), "full": (30, 100.0)}  # mode -> (runs per controller, stop time [s])
Z_95 = 1.959963984540054  # the standard normal's 97.5 % quantile: a two-sided 95 % interval
FOLDER = "robustness"  # the section's files, beside report.md
SPECS = {"spec": TARGETS, "sta_spec": STA_TARGETS}  # name -> {plane: RMS bound [rad, m]}
CSV_FIXED = ("controller", "run", "seed", "status", "heading_rms", "depth_rms", "meets_spec", "meets_sta_spec")


class Study(NamedTuple):
    """The sweep's rows (one per controller and run, CSV_FIXED plus the varied values), its size and wall time."""

    runs: int  # runs per controller
    stop_time: float  # s
    varied: tuple  # names of the varied parameters, component.parameter
    rows: list  # dicts
    wall: float  # s, the sweep's wall time (with the cluster's start and stop when it starts its own)


def wilson_interval(successes, trials, z=Z_95):
    """(low, high): the Wilson score interval of a binomial proportion (E. B. Wilson, JASA 22 (1927) 209-212):
    (p + z^2/2n -+ z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n), p = successes / trials."""
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"successes {successes} of trials {trials}: need trials >= 1 and 0 <= successes <= trials")
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def varies(system):
    """The sweep's distributions (auv_cosim.study.sweep.spec.Vary) on one -fins system's values."""
    from auv_cosim.study.sweep.spec import parse_vary

    current = dict(system.component("current").parameters)
    result = [parse_vary(f"plant.uncertainty=choice({UNCERTAINTY!r})", "Real"),
              parse_vary("plant.uncertainty_seed=seed", "Integer")]
    for name in CURRENT_PARAMETERS:
        value = current[name]
        if value:
            low, high = sorted((value * (1 - SPREAD), value * (1 + SPREAD)))
            result.append(parse_vary(f"current.{name}=uniform({low!r},{high!r})", "Real"))
    return result


def meets(heading_rms, depth_rms, targets):
    """Whether both planes' RMS after 10 s lie below the targets (NaN, a failed run's, never does)."""
    return bool(heading_rms < targets["steering"] and depth_rms < targets["diving"])


def reduce_robustness_run(table):
    """(heading RMS [rad], depth RMS [m]) after ACCEPTANCE_AFTER of one run (on a worker); ValueError if not finite."""
    t = table["time"]
    after = t >= ACCEPTANCE_AFTER
    errors = {}
    for plane in ("steering", "diving"):
        error = table[PLANES[plane].output][after] - table[PLANES[plane].reference][after]
        if not np.all(np.isfinite(error)):
            raise ValueError("non-finite outputs")
        errors[plane] = metrics.rms(error)
    return errors["steering"], errors["diving"]


def _row(controller, sample, names, outcome):
    """One CSV row of a run."""
    heading, depth = outcome.result if outcome.status == "ok" else (math.nan, math.nan)
    row = {"controller": controller, "run": sample.index, "seed": sample.seed, "status": outcome.status,
           "heading_rms": heading, "depth_rms": depth}
    row.update({f"meets_{name}": meets(heading, depth, targets) for name, targets in SPECS.items()})
    return row | dict(zip(names, sample.values))


def run_robustness(mode, fmus_dir, jobs, runs=None, stop_time=None, engine=None):
    """The Study of a report mode (PLAN; runs and stop_time override it) on the engine given, else on jobs local
    Dask workers."""
    from auv_cosim.study.sweep import Job
    from auv_cosim.study.sweep.sampling import samples

    began = time.perf_counter()
    planned_runs, planned_stop = PLAN[mode.name]
    runs, stop_time = runs or planned_runs, stop_time or planned_stop
    outputs = tuple(name for plane in ("steering", "diving") for name in (PLANES[plane].output,
                                                                           PLANES[plane].reference))
    work, keys = [], []
    for controller in FINS_CONTROLLERS:
        system = SYSTEMS[f"auv-{CURRENT}-{fins_system(controller)}"]
        archive = Path(fmus_dir) / f"{system.name}.ssp"
        if not archive.is_file():
            raise NotBuilt(archive, fmus_dir)
        distributions = varies(system)
        names = tuple(vary.name for vary in distributions)
        for sample in samples(distributions, "random", runs, ROOT_SEED):
            parameters = tuple((v.component, v.parameter, value) for v, value in zip(distributions, sample.values))
            work.append((archive, Job((controller, sample.index), parameters, stop_time, mode.auv_step, outputs,
                                      reduce_robustness_run)))
            keys.append((controller, sample, names))
    outcomes = run_on_engine(work, jobs, engine=engine)
    rows = [_row(controller, sample, names, outcome) for (controller, sample, names), outcome in zip(keys, outcomes)]
    return Study(runs, stop_time, names, rows, time.perf_counter() - began)


# --- the probability table --------------------------------------------------------------------------------------

def probabilities(rows):
    """{controller: {"runs", "failed", spec name: (k, low, high)}} counted from run rows (CSV_FIXED's meaning)."""
    table = {}
    for controller in dict.fromkeys(row["controller"] for row in rows):
        own = [row for row in rows if row["controller"] == controller]
        entry = {"runs": len(own), "failed": sum(row["status"] != "ok" for row in own)}
        for name in SPECS:
            k = sum(bool(row[f"meets_{name}"]) for row in own)
            entry[name] = (k, *wilson_interval(k, len(own)))
        table[controller] = entry
    return table


def _percent(value):
    return f"{100 * value:.0f} %"


def _probability_cell(k, low, high, n):
    """'k/n = P [low, high]' in percent."""
    return f"{k}/{n} = {_percent(k / n)} [{_percent(low)}, {_percent(high)}]"


def _median_and_max(rows, controller, column, convert):
    """The median and the largest value of a column over a controller's finished runs, as cells."""
    values = [row[column] for row in rows if row["controller"] == controller and row["status"] == "ok"]
    return (fmt(convert(float(np.median(values)))), fmt(convert(max(values)))) if values else ("-", "-")


def _table_rows(study):
    """One row per controller: runs, failures, both probabilities, median and max RMS of each plane."""
    rows = []
    for controller, entry in probabilities(study.rows).items():
        n = entry["runs"]
        heading = _median_and_max(study.rows, controller, "heading_rms", math.degrees)
        depth = _median_and_max(study.rows, controller, "depth_rms", float)
        rows.append((label(controller), n, entry["failed"], _probability_cell(*entry["spec"], n),
                     _probability_cell(*entry["sta_spec"], n), *heading, *depth))
    return rows


def robustness_section(study, mode_name):
    """The markdown lines of the section "Robustness: the probability of meeting the spec"."""
    from auv_cosim.study.report.render import table_md

    spread = f"+-{100 * SPREAD:g} %"
    current = ", ".join(f"`{name}`" for name in study.varied if name.startswith("current."))
    lines = ["## Robustness: the probability of meeting the spec", "",
             f"A Monte Carlo sweep of `auv-{CURRENT}-<controller>-fins` on the sweeps' Dask engine: {study.runs} runs "
             f"per controller of {study.stop_time:g} s at the report's AUV step, run i of every controller with the "
             f"same draws (root seed {ROOT_SEED}, stream i). Each plant coefficient scaled by its own 1 + "
             f"{UNCERTAINTY:g} U(-1, 1) (`plant.uncertainty` = {UNCERTAINTY:g}, `plant.uncertainty_seed` = the run's "
             f"seed); the current's bias, amplitude and angular frequency of both planes each uniform within "
             f"{spread} of the system's value ({current}). The spec is "
             f"the fins section's acceptance target: RMS error after {ACCEPTANCE_AFTER:g} s below "
             f"{math.degrees(TARGETS['steering']):g} deg of heading and {TARGETS['diving']:g} m of depth, both planes; "
             f"the STA's stricter {math.degrees(STA_TARGETS['steering']):g} deg / {STA_TARGETS['diving']:g} m is "
             "counted for every controller too; a failed run meets neither. Probability k/n with its 95 % Wilson "
             f"score interval. Runs and draws: `{FOLDER}/robustness-runs.csv`. Wall time of the sweep: "
             f"{study.wall:.0f} s.", ""]
    if mode_name == "quick":
        lines += [f"**Quick mode**: {study.runs} runs of {study.stop_time:g} s per controller: the intervals are wide.",
                  ""]
    lines += [table_md(("controller", "runs", "failed", "P(spec) [95 % CI]", "P(STA's spec) [95 % CI]",
                        "median heading RMS [deg]", "max heading RMS [deg]", "median depth RMS [m]",
                        "max depth RMS [m]"), _table_rows(study)), ""]
    return lines


def write_robustness_csv(study, out):
    """out/robustness/robustness-runs.csv: one row per run, Reals as the shortest text that reads back exactly."""
    path = Path(out) / FOLDER / "robustness-runs.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=CSV_FIXED + study.varied)
        writer.writeheader()
        for row in study.rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return path
