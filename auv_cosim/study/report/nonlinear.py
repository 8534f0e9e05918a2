"""The report section "Linear design on the nonlinear vehicle": the -fins controllers flying the 6-DOF NpsAuv.

The systems npsauv-<current>-<controller> of the scenario table (auv_cosim.ssp.scenarios): the -fins designs
(3-state planes, auv_cosim.design.rule) on the nonlinear NPS AUV II (plant_fmu/npsauv/model.py) with its fin
actuator, the propeller at trim, in physical currents. Nothing here enters the paper's claims, verdicts or
metrics.csv: the section has its own runs, its table (nonlinear/npsauv-metrics.csv) and its figure
(nonlinear/npsauv.png).

Numbers per run (after TRANSIENT = 10 s, the -fins section's acceptance window):
- heading and depth RMS tracking error [rad, m] (psi - psi_r, z_up - z_r);
- max |applied fin| [rad] and the time the fin stops bind [s] (plant.delta_*_saturated);
- max |phi| [rad]: the roll the rudder induces (the 3-state steering plane has no roll);
- speed loss: 1 - min u_r / u0, u_r the surge speed through the water (u over ground carries the current).

The depth offset of the heave omission, from the 4-state diving model [w q theta z] of the design note
nonlinear-npsauv.md (section 3, item 1; full M^-1, z down): in a dive at a constant rate c [m/s, z up] the
steady state has q = 0, w_dot = q_dot = 0, so w = k theta with k from the w and q rows (independent of the
stern plane), and z_dot = w - u0 theta gives theta = c / (u0 - k) where the 3-state reference has
theta_r = c / u0. An SMC holds sigma = S1 q + S2 theta + S3 (z - z_r) = 0, hence the offset
z - z_r = -(S2 / S3) (theta - theta_r); the LQI's integral of z - z_r removes it. Measured on a DIVE: one
long 'steps_limited' dive at the design's 0.2 m/s, heading constant, still water, over the samples where the
reference descends at its full rate and has done so for DIVE_SETTLE seconds.
"""
import functools
import math
import shutil
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from auv_cosim.plant_fmu.npsauv import model as npsauv
from auv_cosim.vehicle import nps_auv2
from auv_cosim.ssp.scenarios import (NPSAUV_CONTROLLERS, NPSAUV_CURRENTS, SYSTEMS, with_parameters)
from auv_cosim.study import metrics
from auv_cosim.study.report.judge import fmt
from auv_cosim.study.report.plan import label

U0 = npsauv.DESIGN_SPEED  # m/s, trim surge speed 1.8288
TRANSIENT = 10.0  # s: metrics over t >= 10 s
# The recommended 4-state diving model of nonlinear-npsauv.md (section 3, item 1), x = [w q theta z], z down:
# the rows of w_dot and q_dot (columns w, q, theta); the column z is 0, the stern-plane column drops out.
W_ROW = (-0.36461, -0.27633, 0.00768)  # d(w_dot)/d(w, q, theta) [1/s, m/s per rad/s, m/s2 per rad]
Q_ROW = (0.29709, -0.98383, -0.06674)  # d(q_dot)/d(w, q, theta)
B_W, B_Q = -0.12392, -0.20106  # d(w_dot)/d(delta_s) [m/s2 per rad], d(q_dot)/d(delta_s) [1/s2]
DIVE_RATE = 0.2  # m/s: the depth rate limit of the diving design (Reference 'steps_limited' default)
DIVE = {"full": (-12.0, 64.0), "quick": (-8.0, 44.0)}  # mode -> (dive height [m, z up], stop time [s])
DIVE_START = 5.0  # s: the dive begins
DIVE_SETTLE = 15.0  # s at the full rate before the offset is read (the sliding and pitch modes have settled)
STILL_WATER = {"Vc_profile": "none", "beta_c_profile": "none", "wc_profile": "none"}
PLAN = {"full": (tuple(NPSAUV_CURRENTS), 100.0), "quick": (("beam",), 30.0)}  # mode -> (currents, stop [s])
FIGURE_CURRENT = "beam"
FOLDER = "nonlinear"  # the section's files, beside report.md
COLOURS = {"signdo": "tab:red", "ude": "tab:blue", "sta": "tab:green", "lqi": "tab:purple", "mixed": "tab:orange"}
OUTPUTS = ("plant.psi", "reference.psi_r", "plant.z_up", "reference.z_r", "reference.dz_r", "plant.phi",
           "plant.r", "plant.u_r", "plant.theta", "plant.delta_r_applied", "plant.delta_s_applied",
           "plant.delta_r_saturated", "plant.delta_s_saturated")
CSV_COLUMNS = ("current", "controller", "stop_time", "status", "heading_rms", "depth_rms", "rudder_max",
               "stern_max", "rudder_saturated_time", "stern_saturated_time", "roll_max", "yaw_rate_max",
               "speed_loss", "offset_measured", "offset_predicted")
TRACE_POINTS = 4000


class NonlinearRun(NamedTuple):
    """One co-simulation of the section: a system, "tracking" (as in the table) or "dive", and its horizon."""

    current: str  # key of NPSAUV_CURRENTS
    controller: str  # key of NPSAUV_CONTROLLERS
    kind: str  # "tracking" or "dive"
    stop_time: float  # s

    @property
    def system(self):
        return f"npsauv-{self.current}-{self.controller}"


def nonlinear_runs(mode):
    """The section's runs: every controller in every current of the mode, and one dive per controller."""
    currents, stop = PLAN[mode.name]
    height, dive_stop = DIVE[mode.name]
    runs = [NonlinearRun(c, k, "tracking", stop) for c in currents for k in NPSAUV_CONTROLLERS]
    return runs + [NonlinearRun(currents[0], k, "dive", dive_stop) for k in NPSAUV_CONTROLLERS]


# --- the prediction of the 4-state diving model -------------------------------------------------------------

def heave_per_pitch():
    """k = w / theta [m/s per rad] of a steady state with q = 0: the w and q rows of the 4-state model with the
    stern plane eliminated, B_Q (W_ROW . x) = B_W (Q_ROW . x) with x = (w, 0, theta)."""
    return -(B_Q * W_ROW[2] - B_W * Q_ROW[2]) / (B_Q * W_ROW[0] - B_W * Q_ROW[0])


def predicted_offset(rate, surface):
    """Steady depth offset z_up - z_r [m] of an SMC with surface (S1, S2, S3) in a dive at rate [m/s, z up]:
    -(S2 / S3) (theta - theta_r), theta = rate / (u0 - k) (z_dot = w - u0 theta), theta_r = rate / u0."""
    theta = rate / (U0 - heave_per_pitch())
    return -(surface[1] / surface[2]) * (theta - rate / U0)


def _diving_surface(system):
    bound = dict(SYSTEMS[system].component("diving").parameters)
    return tuple(bound.get(f"S{i}", math.nan) for i in (1, 2, 3))


def dive_prediction(run):
    """The predicted offset of a dive run: the model's for an SMC, 0 for the LQI (integral action on z)."""
    if NPSAUV_CONTROLLERS[run.controller][1] == "lqi":
        return 0.0
    return predicted_offset(-DIVE_RATE, _diving_surface(run.system))


# --- runs ---------------------------------------------------------------------------------------------------

def dive_overrides(height):
    """Still water, a constant heading, one 'steps_limited' dive of height [m, z up] from DIVE_START."""
    return {"current": dict(STILL_WATER),
            "reference": {"heading_mode": "constant", "heading_amplitude": 0.0, "heading_offset": 0.0,
                          "depth_mode": "steps_limited", "depth_amplitude": height, "depth_start_time": DIVE_START,
                          "depth_period": 0.0, "depth_rate_limit": DIVE_RATE}}


def steady_dive(table, settle=DIVE_SETTLE):
    """Mask of the samples where the reference has descended at the full DIVE_RATE for at least settle seconds."""
    t, rate = table["time"], table["reference.dz_r"]
    full = np.abs(rate + DIVE_RATE) < 1e-9
    if not full.any():
        return full
    return full & (t >= t[np.argmax(full)] + settle)


def _archive(run, fmus_dir, directory, mode_name):
    if run.kind == "tracking":
        return Path(fmus_dir) / f"{run.system}.ssp"
    from auv_cosim.ssp.writer import write_archive

    system = with_parameters(SYSTEMS[run.system], dive_overrides(DIVE[mode_name][0]), f"{run.system}-dive")
    return write_archive(system, fmus_dir, directory)


def run_metrics(table, run):
    """The section's numbers of one table (see the module docstring)."""
    t = table["time"]
    after = t >= TRANSIENT
    row = {"heading_rms": metrics.rms((table["plant.psi"] - table["reference.psi_r"])[after]),
           "depth_rms": metrics.rms((table["plant.z_up"] - table["reference.z_r"])[after]),
           "rudder_max": float(np.max(np.abs(table["plant.delta_r_applied"]))),
           "stern_max": float(np.max(np.abs(table["plant.delta_s_applied"]))),
           "roll_max": float(np.max(np.abs(table["plant.phi"][after]))),
           "yaw_rate_max": float(np.max(np.abs(table["plant.r"][after]))),
           "speed_loss": float(1.0 - np.min(table["plant.u_r"][after]) / U0)}
    h = float(t[1] - t[0])
    for fin, column in (("rudder", "plant.delta_r_saturated"), ("stern", "plant.delta_s_saturated")):
        row[f"{fin}_saturated_time"] = float(np.sum(table[column][1:] > 0.5) * h)
    if run.kind == "dive":
        steady = steady_dive(table)
        offset = (table["plant.z_up"] - table["reference.z_r"])[steady]
        row["offset_measured"] = float(np.mean(offset)) if offset.size else math.nan
        row["offset_predicted"] = dive_prediction(run)
    return row


def reduce_nonlinear_run(run, table):
    """A finished run's status, metrics row and decimated traces (runs on a worker)."""
    if not all(np.all(np.isfinite(table[name])) for name in OUTPUTS):
        return {"status": "failed: non-finite outputs", "row": {}, "traces": None}
    stride = max(1, len(table) // TRACE_POINTS)
    traces = {name: np.ascontiguousarray(table[name][::stride]) for name in ("time",) + OUTPUTS}
    return {"status": "ok", "row": run_metrics(table, run), "traces": traces}


def run_nonlinear(mode, fmus_dir, jobs, engine=None):
    """Every run of the section on the engine given, else on jobs local Dask workers
    (auv_cosim.study.report.fins.run_on_engine), at the systems' own step: {NonlinearRun: outcome}, in plan order."""
    from auv_cosim.study.report.fins import run_on_engine
    from auv_cosim.study.sweep import Job

    runs = nonlinear_runs(mode)
    directory = Path(tempfile.mkdtemp(prefix="auvcosim_nonlinear_"))
    try:
        work = [(_archive(run, fmus_dir, directory, mode.name),
                 Job(run, (), run.stop_time, None, OUTPUTS, functools.partial(reduce_nonlinear_run, run)))
                for run in runs]
        outcomes = run_on_engine(work, jobs, engine=engine)
    finally:
        shutil.rmtree(directory, ignore_errors=True)
    return {run: {"run": run, **(outcome.result or {"status": outcome.status, "row": {}, "traces": None})}
            for run, outcome in zip(runs, outcomes)}


# --- files ----------------------------------------------------------------------------------------------------

def metric_rows(outcomes):
    """One CSV row per run, tracking runs first, in plan order; a failed run's numbers empty."""
    rows = []
    for run, outcome in outcomes.items():
        entry = {"current": run.current if run.kind == "tracking" else "dive (still water)",
                 "controller": run.controller, "stop_time": run.stop_time, "status": outcome["status"]}
        entry.update({column: outcome["row"].get(column, "") for column in CSV_COLUMNS[4:]})
        rows.append(entry)
    return rows


def write_nonlinear_csv(outcomes, out):
    """out/nonlinear/npsauv-metrics.csv, floats with 6 significant digits."""
    from auv_cosim.study.report.render import write_csv

    return write_csv(metric_rows(outcomes), Path(out) / FOLDER / "npsauv-metrics.csv", CSV_COLUMNS)


def write_nonlinear_figure(outcomes, out):
    """out/nonlinear/npsauv.png: FIGURE_CURRENT's tracking runs (heading and depth errors, rudder, roll, speed
    through the water) and the dives' depth offset against the 4-state prediction."""
    from auv_cosim.study.report.figures import _pyplot, _save

    plt = _pyplot()
    figure, axes = plt.subplots(3, 2, figsize=(13, 10))
    panels = ((lambda tr: tr["plant.psi"] - tr["reference.psi_r"], "heading error psi - psi_r [rad]"),
              (lambda tr: tr["plant.z_up"] - tr["reference.z_r"], "depth error z_up - z_r [m]"),
              (lambda tr: tr["plant.delta_r_applied"], "applied rudder delta_r [rad]"),
              (lambda tr: tr["plant.phi"], "roll phi [rad]"),
              (lambda tr: tr["plant.u_r"], "surge through the water u_r [m/s]"))
    for ax, (value, ylabel) in zip(axes.flat, panels):
        for run, outcome in outcomes.items():
            if run.kind == "tracking" and run.current == FIGURE_CURRENT and outcome["traces"] is not None:
                tr = outcome["traces"]
                ax.plot(tr["time"], value(tr), color=COLOURS[run.controller], linewidth=0.7,
                        label=label(run.controller))
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[2][0].axhline(U0, color="k", linestyle="--", linewidth=0.8, label="trim u0")
    axes[0][0].legend(fontsize="x-small")
    ax = axes[2][1]
    for run, outcome in outcomes.items():
        if run.kind == "dive" and outcome["traces"] is not None:
            tr = outcome["traces"]
            ax.plot(tr["time"], tr["plant.z_up"] - tr["reference.z_r"], color=COLOURS[run.controller],
                    linewidth=0.8, label=f"{label(run.controller)} (prediction {dive_prediction(run):.3g} m)")
            ax.axhline(dive_prediction(run), color=COLOURS[run.controller], linestyle=":", linewidth=0.8)
    ax.set(xlabel="t [s]", ylabel="dive: z_up - z_r [m]",
           title=f"dive at {DIVE_RATE:g} m/s in still water (dotted: 4-state prediction)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="x-small")
    figure.suptitle(f"Linear design on the nonlinear 6-DOF NPS AUV II: {NPSAUV_CURRENTS[FIGURE_CURRENT].text}")
    path = Path(out) / FOLDER / "npsauv.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    return _save(plt, figure, path)


# --- the section ------------------------------------------------------------------------------------------------

def _cell(outcome, column, scale=1.0, digits=None):
    if outcome["status"] != "ok":
        return "diverged"
    value = outcome["row"].get(column, math.nan) * scale
    return f"{value:.{digits}f}" if digits is not None else fmt(value)


def _tracking_rows(outcomes):
    rows = []
    for run, o in outcomes.items():
        if run.kind == "tracking":
            rows.append((run.current, label(run.controller), _cell(o, "heading_rms", 180 / math.pi),
                         _cell(o, "depth_rms"), _cell(o, "rudder_max"), _cell(o, "rudder_saturated_time"),
                         _cell(o, "stern_max"), _cell(o, "stern_saturated_time"),
                         _cell(o, "roll_max", 180 / math.pi), _cell(o, "yaw_rate_max"),
                         _cell(o, "speed_loss", 100.0, 1)))
    return rows


def _dive_rows(outcomes):
    rows = []
    for run, o in outcomes.items():
        if run.kind == "dive":
            measured, predicted = (o["row"].get(k, math.nan) for k in ("offset_measured", "offset_predicted"))
            rows.append((label(run.controller), f"{predicted:.4f}", _cell(o, "offset_measured", digits=4),
                         fmt(measured / predicted) if predicted else "-"))
    return rows


def _explanation():
    k = heave_per_pitch()
    theta, theta_r = DIVE_RATE / (U0 - k), DIVE_RATE / U0
    return [f"The 3-state diving plane leaves out heave. In the 4-state model of the design note "
            f"(nonlinear-npsauv.md, section 3, item 1) a steady pitch theta with q = 0 needs a heave velocity "
            f"w = k theta, k = {k:.5f} m/s per rad (the w and q rows with the stern plane eliminated), and "
            f"z_dot = w - u0 theta: a dive at {DIVE_RATE:g} m/s needs |theta| = {DIVE_RATE:g}/(u0 - k) = "
            f"{theta:.5f} rad where the 3-state reference gives {DIVE_RATE:g}/u0 = {theta_r:.5f} rad. Holding "
            "sigma = S1 q + S2 theta + S3 (z - z_r) = 0, an SMC pays the difference with a depth offset "
            "-(S2/S3)(theta - theta_r), which no matched disturbance observer removes (w enters the z row, "
            "unmatched); the LQI's integral of z - z_r does remove it (prediction 0). The 3-state model "
            "predicts no offset at all: the reference is one of its trajectories."]


def _heading_note():
    """Why an SMC's heading holds an offset in a beam current: x1 = v is the sway over ground."""
    bound = dict(SYSTEMS["npsauv-beam-sta"].component("steering").parameters)
    s1, s3 = bound["S1"], bound["S3"]
    speed = dict(SYSTEMS["npsauv-beam-sta"].component("current").parameters)["Vc_mean"]
    offset = -(s1 / s3) * speed
    return (f"The steering controllers read the sway over ground, v = v_r + Vc sin(beta_c - psi): a beam current "
            f"of {speed:g} m/s is a sway the 3-state plane cannot have at rest. Holding sigma = S1 (v - v_r) + "
            f"S3 (psi - psi_r) = 0 (r = r_r) an SMC answers with a heading offset -(S1/S3) Vc = {offset:.4f} rad "
            f"({math.degrees(offset):.2f} deg, S1 = {s1:.4g}, S3 = {s3:.4g}), the size of the SMCs' heading error "
            "in the steady beam current; the LQI's integral of psi - psi_r removes it.")


def nonlinear_section(outcomes):
    """The markdown lines of "Linear design on the nonlinear vehicle"."""
    runs = list(outcomes)
    stop = max(r.stop_time for r in runs if r.kind == "tracking")
    lines = ["## Linear design on the nonlinear vehicle", "",
             "The -fins controllers (the same designs of ssp/designs/, the 3-state planes of auv_cosim.design.rule, "
             "anti-windup on, STA implicit, u within the fins) fly the nonlinear 6-DOF NPS AUV II (NpsAuv: MSS "
             f"npsauv.m 2019, corrected cross-flow drag) with its fin actuator (+-{nps_auv2.FIN_LIMIT:g} rad, "
             f"{nps_auv2.FIN_RATE_LIMIT:g} rad/s, {nps_auv2.FIN_TIME_CONSTANT:g} s lag); "
             "the propeller holds the trim shaft speed, no surge loop; no uncertainty is added: the vehicle itself "
             "is the mismatch. Currents move the water (m/s):", ""]
    lines += [f"- `{key}`: {entry.text} (controllers from the '{entry.design}' designs)"
              for key, entry in NPSAUV_CURRENTS.items() if any(r.current == key and r.kind == "tracking" for r in runs)]
    lines += ["", f"Tracking runs of {stop:g} s at h = 1e-3 s, numbers over t >= {TRANSIENT:g} s (fin maxima and "
              "saturation times over the whole run); speed loss = 1 - min u_r / u0 with u_r the surge speed "
              f"through the water, u0 = {U0} m/s.", "",
              "| current | controller | heading RMS [deg] | depth RMS [m] | max rudder [rad] | rudder at stop [s] "
              "| max stern [rad] | stern at stop [s] | max roll [deg] | max yaw rate [rad/s] | speed loss [%] |",
              "|" + "---|" * 11]
    lines += ["| " + " | ".join(row) + " |" for row in _tracking_rows(outcomes)]
    lines += ["", _heading_note()]
    lines += ["", "### Depth offset from the heave omission", ""] + _explanation()
    lines += ["", f"Measured in still water, heading constant, one dive at {DIVE_RATE:g} m/s (the diving design's "
              f"rate limit), averaged where the reference has descended at that rate for {DIVE_SETTLE:g} s:", "",
              "| controller (diving) | predicted offset [m] | measured offset [m] | measured / predicted |",
              "|---|---|---|---|"]
    lines += ["| " + " | ".join(row) + " |" for row in _dive_rows(outcomes)]
    lines += ["", "The roll the rudder induces is the 6-DOF coupling the 3-state steering plane leaves out (the "
              "vehicle rolls out of the turn: phi and r of opposite signs); the speed loss is the added drag of "
              "turning and of the fins at a fixed shaft speed. Figure: nonlinear/npsauv.png; numbers: "
              "nonlinear/npsauv-metrics.csv.", "", f"![npsauv]({FOLDER}/npsauv.png)", ""]
    failed = [(run, o["status"]) for run, o in outcomes.items() if o["status"] != "ok"]
    lines += [f"- `{run.system}` ({run.kind}): {status}" for run, status in failed] + ([""] if failed else [])
    return lines
