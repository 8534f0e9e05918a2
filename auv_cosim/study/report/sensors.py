"""The report section "With real sensors at 20 Hz": the -sensors systems beside their noise-free twins (issue 22).

The systems auv-<current>-<controller>-sensors and npsauv-beam-<controller>-sensors of the scenario table
(auv_cosim.ssp.scenarios): each -fins (npsauv-beam) system with one AuvSensors between the plant and the
controllers (white noise on the heading and the depth, every channel sampled and held at 20 Hz) and the
controllers stepped at 20 Hz, holding their fin commands in between. Which runs is data (PLAN): per report mode the
systems, the sensor seeds and the variants; every -sensors system runs beside its noise-free twin (the -fins or
npsauv-beam system it is made from: twin_of), and the variants (VARIANTS) separate the causes: the noise alone
(every channel sampled and the controllers stepped every base step) and the 20 Hz alone (no noise). Nothing here
enters the paper's claims, verdicts or metrics.csv; the section has its own table (sensors/sensors-metrics.csv).

Numbers, from auv_cosim.study.run_metrics: over t >= AFTER (10 s) of the plant's TRUE states, the RMS of the heading
and depth errors, the mean heading error (the steady offset) and the total variation per second of each applied fin
and of each command (true_state_metrics); on the plane systems (AuvPlant, which outputs the lumped uncertainty e)
the report's estimation metrics RMS(e - e_hat) and RMS(e) (plane_metrics), judged by judge.estimates.

Targets, issue 22's (TIERS, TV_RATIO, BEAM_OFFSET): every controller < 1 deg and < 0.1 m; UDE, STA and LQI < 0.25 deg
and < 2 cm; STA < 0.1 deg; the applied fins' TV at most 1.5x the twin's; on the 6-DOF vehicle in the beam current a
steady heading offset |mean(psi - psi_r)| < 0.5 deg. Each is a Claim of auv_cosim.study.report.judge, judged under
every seed of the plan (one Setting per seed).
"""
import dataclasses
import functools
import math
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from auv_cosim import registry
from auv_cosim.master.errors import NotBuilt
from auv_cosim.plant_fmu.auv_sensors.model import CHANNEL_NAMES
from auv_cosim.ssp.scenarios import SENSORS_CONTROLLER_STEP, SENSORS_SEED, SYSTEMS, with_parameters
from auv_cosim.study.report.fins import ACCEPTANCE_AFTER, run_on_engine
from auv_cosim.study.report.judge import ESTIMATES, Check, Claim, Setting, estimates, evaluate, fmt
from auv_cosim.study.report.plan import label
from auv_cosim.study.report.run import _decimate
from auv_cosim.study.run_metrics import AUV_OUTPUTS, FIN_SIGNALS, PLANES, plane_metrics, true_state_metrics, \
    true_state_outputs

AFTER = ACCEPTANCE_AFTER  # s: the "RMS after 10 s", the -fins section's acceptance window
# The accuracy targets, loosest first: (controllers, heading RMS bound [rad], depth RMS bound [m]; None: no bound).
TIERS = ((("signdo", "ude", "sta", "lqi"), math.radians(1.0), 0.1),
         (("ude", "sta", "lqi"), math.radians(0.25), 0.02),
         (("sta",), math.radians(0.1), None))
TV_RATIO = 1.5  # the applied fins' TV of a -sensors run at most this many times the noise-free twin's
BEAM_OFFSET = math.radians(0.5)  # rad: |mean heading error| on the 6-DOF vehicle in the beam current
FOLDER = "sensors"  # the section's files, beside report.md
FIGURE_SYSTEM = "auv-fast2-sta-sensors"  # the figure's system (beside its twin), in both plans
MEASURED = {"steering": "sensors.psi_m", "diving": "sensors.z_m"}  # what the controllers read of psi and z
VEHICLE = "vehicle"  # the scope of a run's true-state metrics (the planes' scopes hold the estimation metrics)


class Variant(NamedTuple):
    """A way of running a -sensors archive: what changes in its sensor and its controllers."""

    text: str
    sensor: tuple  # ((AuvSensors setting of every channel, value; None: the system's base step), ...)
    controllers_at_base_step: bool  # the controllers step every base step instead of at 20 Hz
    noisy: bool  # draws noise, so that each seed is a run of its own


VARIANTS = {
    "sensors": Variant("the -sensors system as built", (), False, True),
    "noise-only": Variant("the noise alone (every channel sampled and the controllers stepped every base step)",
                          (("sample_period", None),), True, True),
    "20Hz-only": Variant("the 20 Hz alone (no noise)", (("noise_std", 0.0),), False, False),
}


class Plan(NamedTuple):
    """The runs of one report mode."""

    systems: tuple  # -sensors systems of the table; () every one
    seeds: tuple  # AuvSensors seeds, the table's first
    variants: tuple  # keys of VARIANTS besides "sensors"
    stop_time: float  # s


PLAN = {"full": Plan((), (SENSORS_SEED, SENSORS_SEED + 1), ("noise-only", "20Hz-only"), 100.0),
        "quick": Plan(("auv-fast2-sta-sensors", "npsauv-beam-sta-sensors"), (SENSORS_SEED,), (), 20.0)}


class SensorsRun(NamedTuple):
    """One co-simulation of the section: a system of the table (a -sensors system or its twin), a variant and a seed."""

    system: str
    variant: str  # "twin" or a key of VARIANTS
    seed: int  # the AuvSensors seed; 0 for a twin (no sensor)
    stop_time: float  # s

    @property
    def reading(self):
        """How the run differs from its system, as judge's check texts name it."""
        return "no sensor" if self.variant == "twin" else f"{self.variant}, seed {self.seed}"

    @property
    def step(self):
        return SYSTEMS[self.system].step_size

    @property
    def key(self):
        return f"{self.system}@{self.variant}@seed={self.seed}@T={self.stop_time:g}"


def twin_of(name):
    """The noise-free system a -sensors system is made from: auv-fast2-sta-sensors -> auv-fast2-sta-fins,
    npsauv-beam-sta-sensors -> npsauv-beam-sta."""
    stem = name.removesuffix("-sensors")
    return f"{stem}-fins" if SYSTEMS[name].family == "auv" else stem


def controller_of(name):
    """The controller key of a system whose planes have one controller each (the -sensors systems)."""
    keys = {c.controller for c in SYSTEMS[name].components if c.controller is not None}
    if len(keys) != 1:
        raise ValueError(f"system {name}: controllers {sorted(keys)}, the section judges systems of one controller")
    return keys.pop()


def plan_systems(plan):
    """The -sensors systems of a plan (every one of the table for an empty list), in table order."""
    return plan.systems or tuple(name for name in SYSTEMS if name.endswith("-sensors"))


def sensors_runs(mode):
    """Every run of a report mode: per system its twin, then each variant under each seed (one seed where the
    variant draws no noise)."""
    plan = PLAN[mode.name]
    runs = []
    for name in plan_systems(plan):
        runs.append(SensorsRun(twin_of(name), "twin", 0, plan.stop_time))
        for variant in ("sensors",) + plan.variants:
            seeds = plan.seeds if VARIANTS[variant].noisy else plan.seeds[:1]
            runs += [SensorsRun(name, variant, seed, plan.stop_time) for seed in seeds]
    return runs


def variant_settings(name, variant):
    """(((component, parameter, value), ...), ((controller component, own step [s]), ...)) of a variant of a
    -sensors system: what an Edits (auv_cosim.ssp_format.edits) or a derived system sets."""
    system, entry = SYSTEMS[name], VARIANTS[variant]
    values = tuple(("sensors", f"{channel}_{setting}", system.step_size if value is None else value)
                   for setting, value in entry.sensor for channel in CHANNEL_NAMES)
    steps = tuple((c.name, system.step_size) for c in system.components
                  if c.controller is not None and entry.controllers_at_base_step)
    return values, steps


def variant_system(name, variant):
    """The table's system with the variant's settings bound (the system itself for "sensors")."""
    values, steps = variant_settings(name, variant)
    if not values and not steps:
        return SYSTEMS[name]
    overrides = {}
    for component, parameter, value in values:
        overrides.setdefault(component, {})[parameter] = value
    system = with_parameters(SYSTEMS[name], overrides, f"{name}-{variant}")
    own = dict(steps)
    return replace(system, components=tuple(replace(c, step_size=own[c.name]) if c.name in own else c
                                            for c in system.components))


# --- running ------------------------------------------------------------------------------------------------------

def system_outputs(name):
    """Every output of a system of the table, component.variable."""
    return {f"{c.name}.{v.name}" for c in SYSTEMS[name].components for v in registry.fmu(c.fmu).outputs}


def recorded_outputs(run):
    """The true-state outputs, on a plane system the report's AUV outputs its FMUs have (LQI has no e_hat), and
    what the sensor measures of the heading and the depth (for the figure)."""
    system = SYSTEMS[run.system]
    present = system_outputs(run.system)
    extra = tuple(name for name in AUV_OUTPUTS if name in present) if system.family == "auv" else ()
    measured = tuple(name for name in MEASURED.values() if name in present)
    return tuple(dict.fromkeys(true_state_outputs(present) + extra + measured))


def figure_runs(plan):
    """The runs the figure draws: FIGURE_SYSTEM (if the plan has it) under the first seed, and its twin."""
    if FIGURE_SYSTEM not in plan_systems(plan):
        return ()
    return (SensorsRun(FIGURE_SYSTEM, "sensors", plan.seeds[0], plan.stop_time),
            SensorsRun(twin_of(FIGURE_SYSTEM), "twin", 0, plan.stop_time))


def reduce_sensors_run(run, outputs, table, traces=False):
    """A finished run's status, metric rows (scope VEHICLE: true_state_metrics after AFTER; on a plane system one
    row per plane, plane_metrics: the estimation metrics) and, if asked, its outputs decimated for the figure. Runs
    on a worker."""
    if not all(np.all(np.isfinite(table[name])) for name in outputs):
        return {"status": "failed: non-finite outputs", "rows": [], "traces": None}
    rows = [{"scope": VEHICLE} | true_state_metrics(table, AFTER)]
    if SYSTEMS[run.system].family == "auv":
        rows += [plane_metrics(table, plane, run.system, run.step, run.stop_time) for plane in PLANES]
    return {"status": "ok", "rows": rows, "traces": _decimate(table, outputs) if traces else None}


class SensorsResults:
    """The section's runs and their outcomes; run() answers judge's rule functions (judge.estimates) with the
    -sensors run of the paper's naming: run("auv", "fast2", "sta") is auv-fast2-sta-sensors under the plan's
    first seed."""

    def __init__(self, mode, outcomes):
        self.mode, self.plan = mode, PLAN[mode.name]
        self.outcomes = {o["run"]: o for o in outcomes}

    def run(self, family, scenario, controller, reading="default", step=None, stop_time=None):
        return self.sensors_run(f"{family}-{scenario}-{controller}-sensors")

    def sensors_run(self, name, variant="sensors", seed=None):
        seed = self.plan.seeds[0] if seed is None else seed
        return SensorsRun(name, variant, seed if VARIANTS[variant].noisy else self.plan.seeds[0], self.plan.stop_time)

    def twin_run(self, name):
        return SensorsRun(twin_of(name), "twin", 0, self.plan.stop_time)

    def has(self, run):
        return run in self.outcomes

    def status(self, run):
        return self.outcomes[run]["status"] if self.has(run) else "not simulated"

    def measured(self, run, scope, metric):
        """A metric of a run; NaN if the run was not simulated, failed or has no such metric."""
        for row in self.outcomes[run]["rows"] if self.has(run) else ():
            if row["scope"] == scope:
                return row.get(metric, math.nan)
        return math.nan

    value = measured


def run_sensors(mode, fmus_dir, jobs, engine=None):
    """SensorsResults of every run of sensors_runs(mode) on the engine given, else on jobs local Dask workers
    (fins.run_on_engine): the built archive of each system, the seed and the variant's sensor settings as start
    values; a variant that changes the controllers' step runs on an archive derived with it (variant_system)."""
    from auv_cosim.ssp.writer import write_archive
    from auv_cosim.study.sweep import Job

    runs = sensors_runs(mode)
    drawn = figure_runs(PLAN[mode.name])
    directory = Path(tempfile.mkdtemp(prefix="auvcosim_sensors_"))
    try:
        work = []
        for run in runs:
            built = Path(fmus_dir) / f"{run.system}.ssp"
            if not built.is_file():
                raise NotBuilt(built, fmus_dir)
            parameters, archive = (), built
            if run.variant != "twin":
                values, steps = variant_settings(run.system, run.variant)
                parameters = (("sensors", "seed", run.seed),) + values
                if steps:  # a component's own step is the SSD's: an archive of its own
                    archive = directory / f"{run.system}-{run.variant}.ssp"
                    if not archive.is_file():
                        write_archive(variant_system(run.system, run.variant), fmus_dir, directory)
            outputs = recorded_outputs(run)
            reduce = functools.partial(reduce_sensors_run, run, outputs, traces=run in drawn)
            work.append((archive, Job(run, parameters, run.stop_time, None, outputs, reduce)))
        outcomes = run_on_engine(work, jobs, engine=engine)
    finally:
        shutil.rmtree(directory, ignore_errors=True)
    return SensorsResults(mode, [{"run": run, **(outcome.result or {"status": outcome.status, "rows": [],
                                                                     "traces": None})}
                                 for run, outcome in zip(runs, outcomes)])


# --- the targets and the paper's claims asked again ---------------------------------------------------------------

def targets(controller):
    """(heading RMS bound [rad], depth RMS bound [m]) of a controller: the strictest tier that holds it."""
    heading = depth = math.inf
    for controllers, heading_bound, depth_bound in TIERS:
        if controller in controllers:
            heading = min(heading, heading_bound)
            depth = min(depth, depth_bound if depth_bound is not None else math.inf)
    return heading, depth


def _twin_text(results, name, metric, scale, unit):
    return f"twin {fmt(results.measured(results.twin_run(name), VEHICLE, metric) * scale)} {unit}"


def accuracy(results, sub, name, heading_bound, depth_bound):
    """The true heading (deg) and depth (cm) RMS after AFTER of a -sensors run against the bounds (None: none),
    strictly below; the twin's value in the label."""
    run = sub(results.sensors_run(name))
    checks = []
    for metric, bound, scale, unit in (("heading_rms", heading_bound, math.degrees(1.0), "deg"),
                                       ("depth_rms", depth_bound, 100.0, "cm")):
        if bound is None:
            continue
        value = results.measured(run, VEHICLE, metric) * scale
        checks.append(Check(f"{metric.split('_')[0]} RMS after {AFTER:g} s [{unit}], {name} [{run.reading}] "
                            f"({_twin_text(results, name, metric, scale, unit)})", value, "<", bound * scale, (run,)))
    return checks


def smoothness(results, sub, name):
    """Each applied fin's TV per second after AFTER over the twin's <= TV_RATIO."""
    run, twin = sub(results.sensors_run(name)), results.twin_run(name)
    checks = []
    for fin, _, _ in FIN_SIGNALS.values():
        own, base = results.measured(run, VEHICLE, f"{fin}_tv"), results.measured(twin, VEHICLE, f"{fin}_tv")
        checks.append(Check(f"applied {fin} TV / the twin's, {name} [{run.reading}] ({fmt(base)} -> {fmt(own)} "
                            "rad/s)", own / base, "<=", TV_RATIO, (run, twin)))
    return checks


def beam_offset(results, sub, name):
    """|mean heading error| after AFTER [deg] < BEAM_OFFSET."""
    run = sub(results.sensors_run(name))
    value = abs(results.measured(run, VEHICLE, "heading_mean"))
    twin = abs(results.measured(results.twin_run(name), VEHICLE, "heading_mean"))
    return Check(f"|mean heading error| after {AFTER:g} s [deg], {name} [{run.reading}] (twin {fmt(math.degrees(twin))}"
                 " deg)", math.degrees(value), "<", math.degrees(BEAM_OFFSET), (run,))


def _scenario(name):
    """auv-fast2-sta-sensors -> fast2."""
    return SYSTEMS[name].current


def observed(name):
    """Whether the report judges a system's estimation: a plane system (its AuvPlant outputs e) of STA or UDE."""
    return SYSTEMS[name].family == "auv" and controller_of(name) in ("sta", "ude")


def estimation(results, sub, name):
    """judge.estimates on both planes of an observed -sensors system, RMS(e - e_hat) <= ESTIMATES RMS(e); the twin's
    ratio in the label."""
    twin = results.twin_run(name)
    checks = []
    for plane in PLANES:
        check = estimates(results, sub, _scenario(name), plane, controller_of(name))
        ratio = results.measured(twin, plane, "estimation_rms") / results.measured(twin, plane, "e_rms")
        checks.append(dataclasses.replace(check, label=f"{check.label} (twin {fmt(ratio)})"))
    return checks


def sensors_claims(mode):
    """The claims of the section, each with the checks on the plan's systems it applies to (a claim none applies to
    is left out)."""
    names = plan_systems(PLAN[mode.name])
    candidates = []
    for controllers, heading, depth in TIERS:
        held = [n for n in names if controller_of(n) in controllers]
        bounds = " and ".join(f"{text} < {fmt(scale * b)} {unit}" for text, b, scale, unit in
                              (("heading", heading, math.degrees(1.0), "deg"), ("depth", depth, 100.0, "cm"))
                              if b is not None)
        who = "every controller" if len(controllers) == len(TIERS[0][0]) else ", ".join(map(label, controllers))
        candidates.append((f"sensors-accuracy-{fmt(math.degrees(heading))}deg", "Abstract, contribution (ii); issue 22",
                           "it precisely tracks the desired trajectory",
                           f"{who}: RMS after {AFTER:g} s of the true states, {bounds}", held,
                           lambda r, s, held=held, heading=heading, depth=depth:
                           [c for n in held for c in accuracy(r, s, n, heading, depth)]))
    candidates.append(("sensors-smooth", "Contribution (iii), Sec. 6",
                       "the STA-SMC generates smooth and continuous control signal",
                       f"every controller: the applied fins' TV per second after {AFTER:g} s at most {TV_RATIO:g}x the "
                       "noise-free twin's", names, lambda r, s: [c for n in names for c in smoothness(r, s, n)]))
    watched = [n for n in names if observed(n)]
    candidates.append(("sensors-estimates", "Figs. 12, abstract",
                       "STA and UDE precisely estimate the lumped uncertainty",
                       f"STA and UDE on the plane systems: RMS(e - e_hat) <= {fmt(ESTIMATES)} RMS(e), both planes (the "
                       "report's rule)", watched, lambda r, s: [c for n in watched for c in estimation(r, s, n)]))
    beam = [n for n in names if SYSTEMS[n].family == "npsauv" and SYSTEMS[n].current == "beam"]
    candidates.append(("sensors-beam-offset", "Sec. 6; issue 22",
                       "it rejects unpredictable disturbances due to fast and high magnitude underwater ocean currents",
                       "every controller on the 6-DOF vehicle in the beam current: |mean heading error| after "
                       f"{AFTER:g} s < {fmt(math.degrees(BEAM_OFFSET))} deg", beam,
                       lambda r, s: [beam_offset(r, s, n) for n in beam]))
    return [Claim(identifier, source, quote, rule, checks) for identifier, source, quote, rule, held, checks
            in candidates if held]


def sensors_settings(mode):
    """The plan's first seed (the table's), then each other seed substituted into every noisy run."""
    plan = PLAN[mode.name]
    first = Setting(f"seed {plan.seeds[0]}", f"AuvSensors seed {plan.seeds[0]} (as the systems bind it)",
                    lambda run: run)
    return [first] + [Setting(f"seed {seed}", f"AuvSensors seed {seed}",
                              lambda run, seed=seed: run._replace(seed=seed) if _noisy(run) else run)
                      for seed in plan.seeds[1:]]


def _noisy(run):
    """Whether a run draws sensor noise (a twin has no sensor)."""
    return run.variant in VARIANTS and VARIANTS[run.variant].noisy


def sensors_verdicts(results):
    """[(claim, (evaluated, verdict))] of sensors_claims under sensors_settings."""
    all_settings = sensors_settings(results.mode)
    return [(claim, evaluate(claim, results, all_settings)) for claim in sensors_claims(results.mode)]


# --- files: the CSV -----------------------------------------------------------------------------------------------

TRUE_STATE_COLUMNS = ("heading_rms", "heading_mean", "depth_rms", "rudder_tv", "stern_tv", "rudder_command_tv",
                      "stern_command_tv")
ESTIMATION_COLUMNS = tuple(f"{plane}_{metric}" for plane in PLANES for metric in ("estimation_rms", "e_rms"))
CSV_COLUMNS = ("system", "variant", "seed", "stop_time", "status") + TRUE_STATE_COLUMNS + ESTIMATION_COLUMNS


def metric_rows(results):
    """One row per run, in plan order; a metric the run lacks (or a failed run's) empty."""
    rows = []
    for run, outcome in results.outcomes.items():
        row = {"system": run.system, "variant": run.variant, "seed": run.seed, "stop_time": run.stop_time,
               "status": outcome["status"]}
        row |= {c: results.measured(run, VEHICLE, c) for c in TRUE_STATE_COLUMNS}
        row |= {f"{p}_{m}": results.measured(run, p, m) for p in PLANES for m in ("estimation_rms", "e_rms")}
        rows.append({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()})
    return rows


def write_sensors_csv(results, out):
    """out/sensors/sensors-metrics.csv, floats with 6 significant digits."""
    from auv_cosim.study.report.render import write_csv

    return write_csv(metric_rows(results), Path(out) / FOLDER / "sensors-metrics.csv", CSV_COLUMNS)


def write_sensors_figure(results, out):
    """out/sensors/sensors-<system>.png (FIGURE_SYSTEM beside its twin): per plane the true error (and the measured
    one, what the controller reads) and the applied fin; None if the plan has no FIGURE_SYSTEM."""
    from auv_cosim.study import metrics
    from auv_cosim.study.report.figures import _pyplot, _save
    from auv_cosim.study.run_metrics import depth_output

    drawn = figure_runs(results.plan)
    if not drawn:
        return None
    plt = _pyplot()
    figure, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for column, plane in enumerate(("steering", "diving")):
        _, _, reference, _, _ = PLANES[plane]
        _, _, applied = FIN_SIGNALS[plane]
        for run, colour, text in zip(drawn, ("tab:green", "k"), ("on sensors", "noise-free twin")):
            traces = results.outcomes[run].get("traces")
            if traces is None:
                continue
            output = PLANES[plane].output if plane == "steering" else depth_output(tuple(traces))
            if MEASURED[plane] in traces:
                axes[0][column].plot(traces["time"], traces[MEASURED[plane]] - traces[reference], color="tab:orange",
                                     linewidth=0.4, alpha=0.6, label="measured (what the controller reads)")
            axes[0][column].plot(traces["time"], traces[output] - traces[reference], color=colour, linewidth=0.8,
                                 label=f"true, {text}")
            axes[1][column].plot(traces["time"], traces[applied], color=colour, linewidth=0.7, label=text)
        for limit in (metrics.FIN_LIMIT, -metrics.FIN_LIMIT):
            axes[1][column].axhline(limit, color="k", linestyle=":", linewidth=0.8)
        units = {"steering": ("psi - psi_r [rad]", "rudder applied [rad]"),
                 "diving": ("z - z_r [m]", "stern plane applied [rad]")}[plane]
        for ax, text in zip(axes[:, column], units):
            ax.set_ylabel(text, fontsize="small")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize="x-small")
        axes[1][column].set_xlabel("time [s]")
    figure.suptitle(f"{FIGURE_SYSTEM} (seed {drawn[0].seed}) and its noise-free twin {drawn[1].system}; dotted: fin "
                    "limit", fontsize="medium")
    path = Path(out) / FOLDER / f"sensors-{FIGURE_SYSTEM}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    return _save(plt, figure, path)


# --- the section of report.md -------------------------------------------------------------------------------------

def _values(results, runs, number):
    """number(run) of each run, comma-separated ('-' for none; 'failed' for a failed run)."""
    if not runs:
        return "-"
    return ", ".join(fmt(number(r)) if results.status(r) == "ok" else "failed" for r in runs)


def _variant_cells(results, name, number):
    """'twin / noise only / 20 Hz only / **sensors**' (the variants the plan runs) of number(run), each seed's."""
    plan = results.plan
    parts = [_values(results, [results.twin_run(name)], number)]
    for variant in plan.variants + ("sensors",):
        seeds = plan.seeds if VARIANTS[variant].noisy else plan.seeds[:1]
        text = _values(results, [results.sensors_run(name, variant, s) for s in seeds], number)
        parts.append(f"**{text}**" if variant == "sensors" else text)
    return " / ".join(parts)


def _cell(results, name, metric, scale=1.0):
    """_variant_cells of a true-state metric times scale."""
    return _variant_cells(results, name, lambda run: results.measured(run, VEHICLE, metric) * scale)


def _estimation_cell(results, name, plane):
    """_variant_cells of RMS(e - e_hat) / RMS(e); '-' where the report does not judge estimation (observed)."""
    if not observed(name):
        return "-"
    return _variant_cells(results, name, lambda run: results.measured(run, plane, "estimation_rms")
                          / results.measured(run, plane, "e_rms"))


def _commands_cell(results, name):
    """The commands' TV of the twin -> the -sensors runs (seeds), rudder; stern."""
    runs = [results.sensors_run(name, "sensors", s) for s in results.plan.seeds]
    parts = []
    for fin in ("rudder", "stern"):
        def number(run, fin=fin):
            return results.measured(run, VEHICLE, f"{fin}_command_tv")
        parts.append(f"{_values(results, [results.twin_run(name)], number)} -> {_values(results, runs, number)}")
    return "; ".join(parts)


def surface(name):
    """The sliding surface a system's controllers bind, read from the table: "integral" where integral_gain (unbound:
    the FMU's default) is nonzero, "the paper's" where it is zero, "-" for a controller without one (LQI); one
    word if both planes agree, else per plane."""
    kinds = {}
    for component in SYSTEMS[name].components:
        if component.controller is None:
            continue
        defaults = registry.fmu(component.fmu).defaults()
        if "integral_gain" not in defaults:
            kinds[component.name] = "-"
            continue
        gain = dict(component.parameters).get("integral_gain", defaults["integral_gain"])
        kinds[component.name] = "integral" if gain else "the paper's"
    if len(set(kinds.values())) == 1:
        return next(iter(kinds.values()))
    return ", ".join(f"{plane} {kind}" for plane, kind in kinds.items())


def _table_rows(results):
    rows = []
    for name in plan_systems(results.plan):
        offset = _cell(results, name, "heading_mean", math.degrees(1.0)) if SYSTEMS[name].family == "npsauv" else "-"
        rows.append((name, surface(name), _cell(results, name, "heading_rms", math.degrees(1.0)),
                     _cell(results, name, "depth_rms", 100.0),
                     _cell(results, name, "rudder_tv"), _cell(results, name, "stern_tv"), _commands_cell(results, name),
                     offset, _estimation_cell(results, name, "steering"), _estimation_cell(results, name, "diving")))
    return rows


def sensors_section(results):
    """The markdown lines of the section "With real sensors at 20 Hz"."""
    from auv_cosim.plant_fmu.auv_sensors.model import DEPTH_NOISE, HEADING_NOISE, SAMPLE_PERIOD
    from auv_cosim.study.report.render import claim_lines, table_md

    plan, mode = results.plan, results.mode
    verdicts = sensors_verdicts(results)
    variants = [VARIANTS[v].text for v in plan.variants]
    order = " / ".join(["the noise-free twin"] + variants + ["**the -sensors system**"])
    seeds = ", ".join(str(s) for s in plan.seeds)
    headline = "; ".join(f"{claim.identifier}: {verdict}" for claim, (_, verdict) in verdicts)
    lines = ["## With real sensors at 20 Hz", "", f"**The paper's claims on sensors:** {headline}.", "",
             "The systems `auv-<current>-<controller>-sensors` and `npsauv-beam-<controller>-sensors` (`auv-cosim "
             "list`, docs/sensors.md): each -fins (npsauv-beam) system with one `AuvSensors` between the plant and the "
             f"controllers, which read only the sensor: white noise of {fmt(math.degrees(HEADING_NOISE))} deg on the "
             f"heading and {fmt(DEPTH_NOISE * 100)} cm on the depth, every channel sampled and held at "
             f"{fmt(1 / SAMPLE_PERIOD)} Hz, the controllers stepped at {fmt(1 / SENSORS_CONTROLLER_STEP)} Hz with the "
             "designs the one rule gives for what they measure (ssp/designs/sensors-*: the 20 Hz, the sensors' "
             "latency and noise, the integral sliding surface for the SMCs; no gain tuned). Every number is of the "
             f"plant's TRUE states, over t >= {AFTER:g} s, "
             f"{plan.stop_time:g} s runs at the systems' step; AuvSensors seeds {seeds}. The estimation ratio RMS(e - "
             "e_hat) / RMS(e) is the report's (over t >= 5 s, the lumped uncertainty the AuvPlant outputs; the 6-DOF "
             "NpsAuv has none, so '-'). These runs enter no verdict of the paper's sections above.", ""]
    if mode.name == "quick":
        lines += [f"**Quick mode**: only {', '.join(plan_systems(plan))}, {plan.stop_time:g} s, seed {seeds}.", ""]
    lines += [f"Each cell: {order}; the seeds' values separated by commas. The estimation ratio only for the "
              "plane systems of STA and UDE (the runs the rule judges). Issue 22 sets the 0.25 deg / 2 cm and 0.1 deg "
              "targets for the SMCs with the integral sliding surface: the column 'sliding surface' says what each "
              "system's controllers bind (their integral_gain).", "",
              table_md(("system", "sliding surface", "heading RMS [deg]", "depth RMS [cm]", "applied rudder TV [rad/s]",
                        "applied stern-plane TV [rad/s]", "commands' TV [rad/s] twin -> sensors (rudder; stern)",
                        "mean heading error [deg]", "steering RMS(e - e_hat) / RMS(e)",
                        "diving RMS(e - e_hat) / RMS(e)"),
                       _table_rows(results)), "",
              "### The paper's claims on sensors", "",
              f"Issue 22's targets as the report's rules, under every seed ({seeds}): a claim holds when every check "
              "passes under every seed. Every check names the noise-free twin's number beside it.", ""]
    lines += claim_lines(verdicts, "-sensors", count_checks=True)
    if figure_runs(plan):
        lines += [f"![sensors]({FOLDER}/sensors-{FIGURE_SYSTEM}.png)", ""]
    failed = [(run, o["status"]) for run, o in results.outcomes.items() if o["status"] != "ok"]
    if failed:
        lines += ["Runs that failed:", ""] + [f"- `{run.key}`: {status}" for run, status in failed] + [""]
    return lines
