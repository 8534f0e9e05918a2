"""The report section "On a vehicle with real fins": the -fins systems beside the paper's.

The systems auv-<current>-<controller>-fins of the scenario table (auv_cosim.ssp.scenarios): the
plant's fin actuator on (+-0.349 rad, 0.52 rad/s, 0.1 s lag), the paper currents scaled to a
0.175 rad peak, every controller designed by the one rule of auv_cosim.design.rule and limited to
the fins. They run under two forms of the 20 % uncertainty: "default" (every coefficient scaled by
1 + p, seed 0, as the systems are) and "per-coefficient" (each by 1 + p U(-1, 1), uncertainty_seed
PER_COEFFICIENT_SEED). Nothing here enters the paper's claims, verdicts or metrics.csv: the section
has its own runs, its own table (fins/fins-metrics.csv), its figure (fins/) and asks the paper's
claims again with the report's rule functions (auv_cosim.study.report.judge) on these systems.

Numbers: the paper systems' plane metrics (auv_cosim.study.run_metrics.plane_metrics, t >= 5 s), and
- acceptance_rms: RMS tracking error after ACCEPTANCE_AFTER = 10 s, against TARGETS (the fins issue's
  acceptance targets: heading < 1 deg, depth < 0.1 m for every controller; STA < 0.25 deg, < 0.02 m);
- fin_saturated_time [s]: time the plant's fin deflection limit binds (plant.delta_*_saturated);
- clamped_fraction: fraction of the samples where the controller's raw demand (SMC u_eq + u_n, LQI
  u_ff + u_fb) lies beyond its u_limit, so that u is the limit; raw_max: its largest |value| [rad].
"""
import dataclasses
import functools
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from auv_cosim import registry
from auv_cosim.design.parameter_set import read_parameter_set
from auv_cosim.vehicle import nps_auv2
from auv_cosim.master.errors import NotBuilt
from auv_cosim.ssp.scenarios import FINS_CURRENT_PEAK, SYSTEMS, fins_design_path, sinusoid_text, fins_current, \
    with_parameters
from auv_cosim.study import metrics
from auv_cosim.study.report.judge import Claim, Setting, better, estimates, evaluate, faster, fmt, precise, smoother
from auv_cosim.study.report.plan import (AUV_CURRENT_TEXTS, BASELINE_CONTROLLERS, PAPER_AUV_CURRENTS,
                                         PAPER_CONTROLLERS, Run, label, reference_amplitudes)
from auv_cosim.study.report.run import Results, _decimate, engine_context
from auv_cosim.study.run_metrics import AUV_OUTPUTS, PLANES, plane_metrics

FINS_CONTROLLERS = PAPER_CONTROLLERS + BASELINE_CONTROLLERS  # signDO, UDE, STA and the LQI baseline
PER_COEFFICIENT_SEED = 1
FORMS = {"default": (0, "20 % uncertainty, every coefficient scaled by 1 + p (seed 0, as the systems are)"),
         "per-coefficient": (PER_COEFFICIENT_SEED, f"20 % uncertainty, each coefficient scaled by 1 + p U(-1, 1) "
                                                   f"(uncertainty_seed {PER_COEFFICIENT_SEED})")}
PLAN = {"full": (PAPER_AUV_CURRENTS, 100.0), "quick": (("fast2",), 30.0)}  # mode -> (currents, stop time [s])
FIGURE_CURRENT = "fast2"
ACCEPTANCE_AFTER = 10.0  # s
TARGETS = {"steering": math.radians(1.0), "diving": 0.1}  # rad, m: RMS after 10 s, every controller
STA_TARGETS = {"steering": math.radians(0.25), "diving": 0.02}  # rad, m: RMS after 10 s, STA
FINS = {"steering": ("plant.delta_r_applied", "plant.delta_r_saturated"),
        "diving": ("plant.delta_s_applied", "plant.delta_s_saturated")}
RAW_DEMAND = {"SignDoSmc": ("u_eq", "u_n"), "UdeSmc": ("u_eq", "u_n"), "StaSmc": ("u_eq", "u_n"),
              "LqiController": ("u_ff", "u_fb")}  # the parts of u before the clamp
COLOURS = {"signdo": "tab:red", "ude": "tab:blue", "sta": "tab:green", "lqi": "tab:purple"}
FOLDER = "fins"  # the section's files, beside report.md
CSV_COLUMNS = ("scenario", "plane", "controller", "form", "step", "stop_time", "status", "tracking_rms",
               "acceptance_rms", "tracking_iae", "tracking_max", "settling_max", "settling_reference", "u_rms",
               "chatter_rms", "du_sign_changes_per_s", "u_variation_per_s", "fin_saturated_time", "clamped_fraction",
               "raw_max", "estimation_rms", "e_rms")


def fins_system(controller):
    """'sta' -> 'sta-fins': the controller tag of a -fins system (its Run.controller)."""
    return f"{controller}-fins"


def fins_runs(mode):
    """Every -fins run of a report mode: each current of PLAN, controller and uncertainty form."""
    currents, stop = PLAN[mode.name]
    return [Run("auv", current, fins_system(controller), form, mode.auv_step, stop)
            for current in currents for controller in FINS_CONTROLLERS for form in FORMS]


class FinsResults(Results):
    """The -fins runs' metrics, looked up by the paper's controller names: run("auv", "fast2", "sta") is the run of
    auv-fast2-sta-fins, so the report's rule functions judge these systems unchanged."""

    def run(self, family, scenario, controller, reading="default", step=None, stop_time=None):
        return Run(family, scenario, fins_system(controller), reading, step or self.mode.auv_step,
                   stop_time or PLAN[self.mode.name][1])


# --- one run ------------------------------------------------------------------------------------------------

def _raw_columns(system, plane):
    """The raw-demand columns of the plane's controller (RAW_DEMAND of its FMU)."""
    return tuple(f"{plane}.{part}" for part in RAW_DEMAND[system.component(plane).fmu])


def recorded_outputs(run):
    """The paper's AUV outputs the system has, its fins' angles and saturation flags, the raw demand's parts."""
    system = SYSTEMS[run.system]
    has_observer = "e_hat" in {v.name for v in registry.fmu(system.component("diving").fmu).outputs}
    paper = tuple(name for name in AUV_OUTPUTS if has_observer or not name.endswith((".sigma", ".e_hat")))
    return paper + sum(FINS.values(), ()) + sum((_raw_columns(system, plane) for plane in PLANES), ())


def fins_metrics(table, system, plane):
    """acceptance_rms, fin_saturated_time, clamped_fraction and raw_max of one plane (module docstring)."""
    t = table["time"]
    _, output, reference, _, _ = PLANES[plane]
    after = t >= ACCEPTANCE_AFTER
    limit = dict(system.component(plane).parameters)["u_limit"]
    raw = sum(table[column] for column in _raw_columns(system, plane))
    _, saturated = FINS[plane]
    return {"acceptance_rms": metrics.rms(table[output][after] - table[reference][after]),
            "fin_saturated_time": float(np.mean(table[saturated] > 0.5) * (t[-1] - t[0])),
            "clamped_fraction": float(np.mean(np.abs(raw) > limit)), "raw_max": metrics.max_abs(raw)}


def fins_archive(run, fmus_dir, directory):
    """The built archive of the run's system, or for the per-coefficient form one derived into directory."""
    from auv_cosim.ssp.writer import write_archive

    seed = FORMS[run.reading][0]
    if not seed:
        return Path(fmus_dir) / f"{run.system}.ssp"
    system = with_parameters(SYSTEMS[run.system], {"plant": {"uncertainty_seed": seed}}, f"{run.system}-{run.reading}")
    return write_archive(system, fmus_dir, directory)


def reduce_fins_run(run, outputs, table):
    """A finished -fins run reduced to a row per plane and its decimated traces (runs on a worker)."""
    if not all(np.all(np.isfinite(table[name])) for name in outputs):
        return {"status": "failed: non-finite outputs", "rows": [], "traces": None}
    system = SYSTEMS[run.system]
    rows = [plane_metrics(table, plane, run.system, run.step, run.stop_time) | fins_metrics(table, system, plane)
            for plane in PLANES]
    return {"status": "ok", "rows": rows, "traces": _decimate(table, outputs)}


def run_on_engine(work, jobs, progress=False, engine=None):
    """The Outcomes of [(archive, Job)] on the engine given, else on jobs local Dask workers
    (auv_cosim.study.sweep.engine, as run_all), in the order of work; a run whose simulation failed has status
    "failed: <first line of its error>"."""
    with engine_context(engine, jobs) as running:
        submitted = [(running.load(archive), job) for archive, job in work]
        done = {outcome.key: outcome for outcome in running.run(submitted, chunk=1, progress=progress)}
    outcomes = [done[job.key] for _, job in work]
    for outcome in outcomes:
        if outcome.status != "ok":
            outcome.status = f"failed: {outcome.error.splitlines()[0] if outcome.error else 'no message'}"
    return outcomes


def _fins_outcome(run, outcome):
    """An engine Outcome as the section's outcome dict."""
    if outcome.result is None:
        return {"run": run, "status": outcome.status, "rows": [], "traces": None}
    return {"run": run, **outcome.result}


def run_fins(mode, fmus_dir, jobs, engine=None):
    """FinsResults of every run of fins_runs(mode), simulated on the engine given, else on jobs local Dask workers
    (run_on_engine)."""
    from auv_cosim.study.sweep import Job

    runs = fins_runs(mode)
    directory = Path(tempfile.mkdtemp(prefix="auvcosim_fins_"))
    try:
        archives = {run: fins_archive(run, fmus_dir, directory) for run in runs}
        for archive in archives.values():
            if not archive.is_file():
                raise NotBuilt(archive, fmus_dir)
        work = []
        for run in runs:
            outputs = recorded_outputs(run)
            reduce = functools.partial(reduce_fins_run, run, outputs)
            work.append((archives[run], Job(run, (), run.stop_time, run.step, outputs, reduce)))
        outcomes = run_on_engine(work, jobs, engine=engine)
        return FinsResults(mode, [_fins_outcome(run, outcome) for run, outcome in zip(runs, outcomes)])
    finally:
        shutil.rmtree(directory, ignore_errors=True)


# --- the acceptance targets and the paper's claims asked again ------------------------------------------------

def acceptance(results, scenario, controller, form):
    """[(plane, RMS after 10 s, target, passed)] of one -fins run, heading then depth; the STA targets for STA."""
    run = results.run("auv", scenario, controller, form)
    targets = STA_TARGETS if controller == "sta" else TARGETS
    rows = []
    for plane in ("steering", "diving"):
        value = results.measured(run, plane, "acceptance_rms")
        rows.append((plane, value, targets[plane], value < targets[plane]))
    return rows


def fins_settings(mode):
    """The default form, then the per-coefficient one substituted into every run of a claim."""
    _, stop = PLAN[mode.name]
    return [Setting("default", f"-fins systems as built: {FORMS['default'][1]}; h = {mode.auv_step:g} s, {stop:g} s",
                    lambda run: run),
            Setting("per-coefficient", FORMS["per-coefficient"][1],
                    lambda run: dataclasses.replace(run, reading="per-coefficient"))]


def fins_claims(mode):
    """The paper's claims about STA, asked again on the -fins systems with the report's rules."""
    currents, _ = PLAN[mode.name]
    planes = tuple(PLANES)
    return [
        Claim("fins-accuracy", "Contribution (iv), Figs. 13-16",
              "the STA-SMC has fast following accuracy under fast disturbances as compared to UDE-SMC and DO based SMC",
              "STA's RMS tracking error <= 0.5 x the better of UDE's and signDO's, every current and plane",
              lambda r, s: [better(r, s, sc, p) for sc in currents for p in planes]),
        Claim("fins-precise", "Abstract, contribution (ii)", "it precisely tracks the desired trajectory",
              "STA's RMS tracking error <= 2 % of the reference amplitude, every current and plane",
              lambda r, s: [precise(r, s, sc, p, "sta") for sc in currents for p in planes]),
        Claim("fins-faster", "Contribution (ii)", "due to faster convergence",
              "STA's depth settling time <= the best other paper controller's + 0.1 s, every current",
              lambda r, s: [faster(r, s, sc) for sc in currents]),
        Claim("fins-smooth", "Contribution (iii)", "the STA-SMC generates smooth and continuous control signal",
              "STA's chattering RMS <= 1/10 of signDO's, every current and plane",
              lambda r, s: [smoother(r, s, "auv", sc, p, "sta", "signdo") for sc in currents for p in planes]),
        Claim("fins-estimates", "Figs. 12, abstract", "STA and UDE precisely estimate the lumped uncertainty",
              "RMS(e - e_hat) <= 0.1 RMS(e) for STA and UDE, every current and plane",
              lambda r, s: [estimates(r, s, sc, p, c) for sc in currents for p in planes for c in ("sta", "ude")]),
    ]


def fins_verdicts(results):
    """[(claim, (evaluated, verdict))] of fins_claims under fins_settings."""
    all_settings = fins_settings(results.mode)
    return [(claim, evaluate(claim, results, all_settings)) for claim in fins_claims(results.mode)]


# --- files: the CSV and the figure ----------------------------------------------------------------------------

def metric_rows(results):
    """One row per run and plane, in plan order; metrics a failed run lacks are empty."""
    rows = []
    for run, outcome in results.outcomes.items():
        by_plane = {row["scope"]: row for row in outcome["rows"]}
        for plane in PLANES:
            row = by_plane.get(plane, {})
            rows.append({"scenario": run.scenario, "plane": plane, "controller": run.controller.removesuffix("-fins"),
                         "form": run.reading, "step": run.step, "stop_time": run.stop_time,
                         "status": outcome["status"]} | {c: row.get(c, "") for c in CSV_COLUMNS[7:]})
    return rows


def write_fins_csv(results, out):
    """out/fins/fins-metrics.csv, floats with 6 significant digits."""
    from auv_cosim.study.report.render import write_csv

    return write_csv(metric_rows(results), Path(out) / FOLDER / "fins-metrics.csv", CSV_COLUMNS)


def write_fins_figure(results, out):
    """out/fins/fins-<current>.png: depth and heading, their errors and the applied fins of the four controllers."""
    from auv_cosim.study.report.figures import _pyplot, _save

    plt = _pyplot()
    figure, axes = plt.subplots(3, 2, figsize=(12, 10), sharex=True)
    texts = {"diving": ("depth z [m] (up)", "z - z_r [m]", "stern plane applied [rad]"),
             "steering": ("heading psi [rad]", "psi - psi_r [rad]", "rudder applied [rad]")}
    for column, plane in enumerate(("diving", "steering")):
        _, output, reference, _, _ = PLANES[plane]
        for controller in FINS_CONTROLLERS:
            traces = results.outcomes[results.run("auv", FIGURE_CURRENT, controller)]["traces"]
            if traces is None:
                continue
            style = {"color": COLOURS[controller], "linewidth": 0.7, "label": label(controller)}
            axes[0][column].plot(traces["time"], traces[output], **style)
            axes[1][column].plot(traces["time"], traces[output] - traces[reference], **style)
            axes[2][column].plot(traces["time"], traces[FINS[plane][0]], **style)
        axes[0][column].plot(traces["time"], traces[reference], "k--", linewidth=1.0, label="reference")
        for limit in (metrics.FIN_LIMIT, -metrics.FIN_LIMIT):
            axes[2][column].axhline(limit, color="k", linestyle=":", linewidth=0.8)
        for ax, text in zip(axes[:, column], texts[plane]):
            ax.set_ylabel(text, fontsize="small")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize="x-small")
        axes[2][column].set_xlabel("time [s]")
    figure.suptitle(f"-fins systems, {AUV_CURRENT_TEXTS[FIGURE_CURRENT]} scaled to {FINS_CURRENT_PEAK:g} rad, "
                    f"{FORMS['default'][1]}; dotted: fin limit", fontsize="medium")
    path = Path(out) / FOLDER / f"fins-{FIGURE_CURRENT}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    return _save(plt, figure, path)


# --- the section of report.md ---------------------------------------------------------------------------------

def _design_rows(mode):
    """(current, plane, K, K1, tau, K3, K4, LQI Ki, fin budget and verdict) of each committed design."""
    currents, _ = PLAN[mode.name]
    rows = []
    for current in currents:
        for plane in PLANES:
            _, groups = read_parameter_set(fins_design_path(current, plane, ".ssv"))
            lines = fins_design_path(current, plane, ".txt").read_text().splitlines()
            budget = next(line for line in lines if line.startswith("fin angle needed"))
            verdict = "fits" if lines[-1] == "verdict: fits the fins" else "does not fit"
            rows.append((current, plane, fmt(groups["signdo"]["K"]), fmt(groups["signdo"]["K1"]),
                         fmt(groups["ude"]["tau"]), fmt(groups["sta"]["K3"]), fmt(groups["sta"]["K4"]),
                         fmt(groups["lqi"]["Ki"]), f"{verdict}: {budget}"))
    return rows


def _acceptance_rows(results):
    """The acceptance table's rows and (passed, total, failures)."""
    currents, _ = PLAN[results.mode.name]
    rows, passed, total, failures = [], 0, 0, []
    units = {"steering": (math.degrees, "deg"), "diving": (float, "m")}
    for current in currents:
        for controller in FINS_CONTROLLERS:
            for form in FORMS:
                cells = []
                ok = True
                for plane, value, target, fine in acceptance(results, current, controller, form):
                    convert, unit = units[plane]
                    cells.append(f"{fmt(convert(value))} (< {fmt(convert(target))} {unit})")
                    ok &= fine
                total += 1
                passed += ok
                if not ok:
                    failures.append(f"{label(controller)} {current} {form}")
                rows.append((current, label(controller), form, *cells, "pass" if ok else "FAIL"))
    return rows, (passed, total, failures)


FINS_TABLE_METRICS = ("tracking_rms", "acceptance_rms", "tracking_max", "settling_max", "u_rms", "chatter_rms",
                      "u_variation_per_s", "fin_saturated_time", "clamped_fraction", "raw_max", "estimation_rms")


def _metric_rows(results):
    from auv_cosim.study.report.render import cell

    rows = []
    for run in results.outcomes:
        base = run.controller.removesuffix("-fins")
        for plane in PLANES:
            rows.append((run.scenario, plane, label(base), run.reading)
                        + tuple("" if metric == "settling_max" and plane != "diving"
                                else cell(results, run, plane, metric) for metric in FINS_TABLE_METRICS))
    return sorted(rows, key=lambda r: (PAPER_AUV_CURRENTS.index(r[0]), r[1], r[3], r[2]))


def headline(acceptance_summary, verdicts):
    """One line: how many runs meet the acceptance targets, and each re-asked claim's verdict."""
    passed, total, failures = acceptance_summary
    missed = f" (missed: {', '.join(failures)})" if failures else ""
    claims = "; ".join(f"{claim.identifier}: {verdict}" for claim, (_, verdict) in verdicts)
    return f"**{passed} of {total} runs meet the acceptance targets{missed}.** The paper's claims on real fins: {claims}."


def fins_section(results):
    """The markdown lines of the section "On a vehicle with real fins"."""
    from auv_cosim.study.report.render import claim_lines, table_md

    mode = results.mode
    currents, stop = PLAN[mode.name]
    acceptance_rows, summary = _acceptance_rows(results)
    verdicts = fins_verdicts(results)
    amplitudes = reference_amplitudes()
    scaled = "; ".join(f"{current}: d = {sinusoid_text(*fins_current(current))}" for current in currents)
    lines = ["## On a vehicle with real fins", "", headline(summary, verdicts), "",
             "The systems `auv-<current>-<controller>-fins` (`auv-cosim list`): the paper's planes with the plant's "
             f"fin actuator on (+-{metrics.FIN_LIMIT:g} rad, {nps_auv2.FIN_RATE_LIMIT:g} rad/s, "
             f"{nps_auv2.FIN_TIME_CONSTANT:g} s lag), the paper currents keeping "
             f"their shape and frequency but scaled to a {FINS_CURRENT_PEAK:g} rad peak, half the fin ({scaled}); "
             "every controller designed by the one rule of `auv_cosim.design.rule` (`auv-cosim design`), its "
             "command limited to the fins with conditional integration, STA implicit; depth steps shaped within "
             "the design's rate, acceleration and jerk limits, the heading the paper's 0.5 sin(0.1 t). "
             f"h = {mode.auv_step:g} s, {stop:g} s; forms of the uncertainty: "
             + "; ".join(f"`{name}`: {text}" for name, (_, text) in FORMS.items()) + ". These runs enter no "
             "verdict of the paper's sections above.", ""]
    if mode.name == "quick":
        lines += [f"**Quick mode**: only {', '.join(currents)}, {stop:g} s.", ""]
    lines += ["### Designs", "",
              "The rule's gains (surface S b = 1, so every gain is in rad of fin) and its worst-case verdict over "
              "the +-20 % plants: the gains are used whatever the verdict. Printouts: `ssp/designs/*.txt`.", "",
              table_md(("current", "plane", "K [1/s]", "signDO K1 [rad]", "UDE tau [s]", "STA K3", "STA K4 [rad/s]",
                        "LQI Ki [1/s]", "verdict"), _design_rows(mode)), "",
              f"### Acceptance targets (RMS tracking error after {ACCEPTANCE_AFTER:g} s)", "",
              table_md(("current", "controller", "form", "heading RMS [deg]", "depth RMS [m]", "result"),
                       acceptance_rows), "",
              "### Metrics", "",
              f"The paper systems' metrics (RMS, max error over t >= 5 s; depth settling in the 2 % band of the "
              f"{amplitudes['diving']:g} m steps), the RMS after {ACCEPTANCE_AFTER:g} s, the time the fin's "
              "deflection limit binds (plant.delta_*_saturated) and the fraction of samples where the raw demand "
              "(u_eq + u_n; LQI u_ff + u_fb) is beyond u_limit and so clamped, with its largest value. With "
              "u_limit = fin_limit the plant's fin is saturated exactly while the command sits at the clamp, so "
              "the two measure the same time from the two sides of the connection.", "",
              table_md(("current", "plane", "controller", "form", "RMS error", "RMS after 10 s", "max error",
                        "settling [s]", "RMS u", "chatter RMS", "TV(u)/s", "fin saturated [s]", "raw demand clamped",
                        "max raw demand", "RMS(e - e_hat)"), _metric_rows(results)), "",
              "### The paper's claims on real fins", "",
              "The report's rules (section Rules) on the -fins runs, under both uncertainty forms; LQI enters none "
              "(the rules compare the paper's three).", ""]
    lines += claim_lines(verdicts, "-fins")
    lines += ["Reading the estimation checks: the rule caps the observers' bandwidth with the fins (UDE 1/tau = "
              "4 w_s, w_s the sliding bandwidth that keeps 55 deg of phase margin with the fin lag), not far above "
              "the fast currents' frequencies; and an observer estimates what it sees, which includes the "
              "actuator's error (applied fin - command), while the plant's e leaves it out (AuvPlant, e_y and "
              "e_z). The two are not measured apart here.", "",
              f"![fins]({FOLDER}/fins-{FIGURE_CURRENT}.png)", ""]
    failed = [(run, o["status"]) for run, o in results.outcomes.items() if o["status"] != "ok"]
    if failed:
        lines += ["Runs that failed:", ""] + [f"- `{run.key}`: {status}" for run, status in failed] + [""]
    return lines
