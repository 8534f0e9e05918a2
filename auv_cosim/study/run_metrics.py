"""A run's table reduced to the metrics the report and the sweeps both read: where a plane's signals are in a
system (PLANES), the depth reference's steps, and the benchmark's and each AUV plane's metric row
(auv_cosim.study.metrics). Below both auv_cosim.study.report and auv_cosim.study.sweep, which import it."""
import math
from typing import NamedTuple

import numpy as np

from auv_cosim import registry
from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.study import metrics

AUV_TRANSIENT = 5.0  # s: AUV metrics over t >= 5 s (observers start from zero)
BENCHMARK_OUTPUTS = ("plant.x1", "plant.x2", "plant.x3", "plant.e", "controller.u", "controller.sigma",
                     "controller.e_hat")
AUV_OUTPUTS = ("plant.psi", "plant.r", "plant.z", "plant.q", "plant.e_y", "plant.e_z", "reference.psi_r",
               "reference.z_r", "steering.u", "steering.sigma", "steering.e_hat", "diving.u", "diving.sigma",
               "diving.e_hat")


class Plane(NamedTuple):
    """Where one AUV plane's signals are in a system: controller component and the plant's variables."""

    component: str  # the controller component, whose u, sigma and e_hat are recorded
    output: str  # the tracked output
    reference: str  # its reference
    rate: str  # the angular rate shown in the figures
    lumped: str  # the lumped uncertainty e the controller's observer estimates


PLANES = {
    "diving": Plane("diving", "plant.z", "reference.z_r", "plant.q", "plant.e_z"),
    "steering": Plane("steering", "plant.psi", "reference.psi_r", "plant.r", "plant.e_y"),
}
# Each plane's fin: the controller's command and the angle the plant's actuator applies (the -fins plants).
FIN_SIGNALS = {"steering": ("rudder", "steering.u", "plant.delta_r_applied"),
               "diving": ("stern", "diving.u", "plant.delta_s_applied")}


def reference_defaults():
    """{"heading": {...}, "depth": {...}}: the Reference FMU's default signal parameters (mode, offset,
    amplitude, start_time, period, tau, omega, phase), from the FMU's description. The one place the report
    reads them."""
    defaults = registry.fmu("Reference").defaults()
    keys = ("mode", "offset", "amplitude", "start_time", "period", "tau", "omega", "phase")
    return {signal: {key: defaults[f"{signal}_{key}"] for key in keys} for signal in ("heading", "depth")}


def reference_parameters(system, signal):
    """The signal's parameters in the system: the Reference FMU's defaults, overridden by the table's bindings."""
    bound = dict(SYSTEMS[system].component("reference").parameters)
    return {key: bound.get(f"{signal}_{key}", value) for key, value in reference_defaults()[signal].items()}


def depth_steps(system, stop_time):
    """[(time, level before, level after)] of the depth reference's switches up to stop_time.

    A 'steps' or 'steps_limited' signal switches at start_time + k period between offset and offset + amplitude
    (one switch only if period is 0); any other mode has no steps.
    """
    params = reference_parameters(system, "depth")
    if params["mode"] not in ("steps", "steps_limited"):
        return []
    switches, t, k = [], params["start_time"], 0
    while t < stop_time:
        before = params["offset"] + params["amplitude"] * (k % 2)
        after = params["offset"] + params["amplitude"] * ((k + 1) % 2)
        switches.append((t, before, after))
        if params["period"] <= 0.0:
            break
        k += 1
        t = params["start_time"] + k * params["period"]
    return switches


def benchmark_metrics(table, h):
    """The benchmark row (scope "states"), everything over the last quarter of the run (section 3.2.4):
    max_i |x_i|, RMS and max |u|, chattering, RMS(e - e_hat) and RMS(e) of the lumped disturbance e."""
    t = table["time"]
    quarter = t[0] + 0.75 * (t[-1] - t[0])
    u = metrics.control(t, table["controller.u"], h, t_transient=quarter, limit=math.inf)
    states = (table[f"plant.x{i}"] for i in (1, 2, 3))
    return {"scope": "states", "last_quarter_max": metrics.last_quarter_max(t, *states),
            "u_rms": u["u_rms"], "u_max": u["u_max"], "chatter_rms": u["chatter_rms"],
            "du_sign_changes_per_s": u["du_sign_changes_per_s"], "u_variation_per_s": u["u_variation_per_s"],
            "estimation_rms": metrics.estimation_error_rms(t, table["plant.e"], table["controller.e_hat"], quarter),
            "e_rms": metrics.rms(table["plant.e"][t >= quarter])}


def depth_settling(table, system, stop_time):
    """{"settling_max", "settling_reference"}: the longest settling time of z and of z_r over the depth steps.

    Each step is judged up to the next one (or the end). A step after which the smoothed
    reference itself does not settle is left out; if z does not settle after a step that
    is kept, settling_max is NaN.
    """
    t, z, z_r = table["time"], table[PLANES["diving"].output], table[PLANES["diving"].reference]
    steps = depth_steps(system, stop_time)
    output, reference = [], []
    for k, (start, before, after) in enumerate(steps):
        until = steps[k + 1][0] if k + 1 < len(steps) else None
        own = metrics.settling_time(t, z_r, start, before, after, until=until)
        if math.isnan(own):
            continue
        output.append(metrics.settling_time(t, z, start, before, after, until=until))
        reference.append(own)
    settled = output and not any(math.isnan(s) for s in output)
    return {"settling_max": max(output) if settled else math.nan,
            "settling_reference": max(reference) if reference else math.nan}


def columns(table):
    """The column names of a recorded table (a numpy structured array, or a dict of arrays)."""
    return table.dtype.names if hasattr(table, "dtype") else tuple(table)


def plane_metrics(table, plane, system, h, stop_time):
    """One AUV plane's row over t >= min(AUV_TRANSIENT, half the run): tracking RMS, IAE and max of
    y - y_r, the control metrics of u (auv_cosim.study.metrics.control), RMS(e - e_hat) and RMS(e);
    on the diving plane also the depth settling times (depth_settling)."""
    component, output, reference, _, lumped = PLANES[plane]
    t = table["time"]
    transient = min(AUV_TRANSIENT, 0.5 * t[-1])
    row = {"scope": plane}
    track = metrics.tracking(t, table[output], table[reference], transient)
    row.update({"tracking_rms": track["rms"], "tracking_iae": track["iae"], "tracking_max": track["max"]})
    row.update(metrics.control(t, table[f"{component}.u"], h, transient))
    estimate = f"{component}.e_hat"  # a controller without an observer (LQI) has none: no estimation metric
    if estimate in columns(table):
        row["estimation_rms"] = metrics.estimation_error_rms(t, table[lumped], table[estimate], transient)
    row["e_rms"] = metrics.rms(table[lumped][t >= transient])
    if plane == "diving":
        row.update(depth_settling(table, system, stop_time))
    return row


def depth_output(names):
    """The tracked depth of a table with these columns: the NpsAuv's z_up where it has one, else the AuvPlant's z
    (both positive up, as reference.z_r)."""
    return "plant.z_up" if "plant.z_up" in names else PLANES["diving"].output


def true_state_outputs(names):
    """The outputs true_state_metrics reads, from a system's output names (depth_output's choice of depth)."""
    fins = tuple(name for _, command, applied in FIN_SIGNALS.values() for name in (command, applied))
    return (PLANES["steering"].output, PLANES["steering"].reference, depth_output(names),
            PLANES["diving"].reference) + fins


def true_state_metrics(table, after):
    """Over t >= after [s], of the plant's true states (not what a sensor measured): the RMS and the mean of the
    heading error psi - psi_r [rad] (the mean: a steady offset), the RMS of the depth error z - z_r [m], and per
    fin (FIN_SIGNALS) the total variation per second of the applied angle, "<fin>_tv", and of the command,
    "<fin>_command_tv" [rad/s] (auv_cosim.study.metrics.total_variation_rate)."""
    t = table["time"]
    keep = t >= after
    if np.count_nonzero(keep) < 2:
        raise ValueError(f"fewer than two samples after t = {after:g} s (record spans {t[0]:g}..{t[-1]:g} s)")
    heading = (table[PLANES["steering"].output] - table[PLANES["steering"].reference])[keep]
    depth = (table[depth_output(columns(table))] - table[PLANES["diving"].reference])[keep]
    row = {"heading_rms": metrics.rms(heading), "heading_mean": float(np.mean(heading)),
           "depth_rms": metrics.rms(depth)}
    for fin, command, applied in FIN_SIGNALS.values():
        row[f"{fin}_tv"] = metrics.total_variation_rate(t[keep], table[applied][keep])
        row[f"{fin}_command_tv"] = metrics.total_variation_rate(t[keep], table[command][keep])
    return row
