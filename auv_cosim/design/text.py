"""A plane design as the text `auv-cosim design` prints: specification, gains, margins, budget, verdict."""
import math

from auv_cosim.design.rule import (LEVANT_K3, LEVANT_K4, NOISE_SIGMAS, PLANE_CHANNELS, REACHING_RATIO, SIGNALS,
                                   UDE_RATIO, design_laws, noise_command_std, noise_fin_mean_rate, noise_fin_rate_std)
from auv_cosim.design.simulation import SETTLED_AFTER, SIMULATION_TIME, TITLES, TRACKED

UNITS = {"steering": "rad", "diving": "m"}  # of the tracked state x3 (heading, depth)
CHANNEL_UNITS = {"steering": ("m/s", "rad/s", "rad"), "diving": ("rad/s", "rad", "m")}  # of x1..x3 (PLANE_CHANNELS)
NOTE_RATE_BANDWIDTH = 0.52 / 0.349  # rad/s: fin_rate / fin_limit at which the note measured the 55 deg


def _poles_text(poles):
    return ", ".join(f"{p.real:.4g}" if p.imag == 0.0 else f"{p.real:.4g}{p.imag:+.4g}j" for p in poles)


def _vector(values, digits=6):
    return "[" + " ".join(f"{v:.{digits}g}" for v in values) + "]"


def specification_lines(spec):
    unit = UNITS.get(spec.plane, "unit")
    signal = SIGNALS.get(spec.plane, "x3")
    r = spec.reference
    return [
        f"plane {spec.plane}" + (f" at u0 = {spec.u0:g} m/s" if spec.plane in SIGNALS else " (A, b given)"),
        f"fins: limit {spec.fin_limit:g} rad, rate {spec.fin_rate:g} rad/s, lag {spec.fin_lag:g} s"
        + (f"; controllers sampled every {spec.sample_period:g} s, sensor latency {spec.latency:g} s: a delay of "
           f"{spec.delay:g} s in the phase margin" if spec.delay else ""),
    ] + _noise_spec_lines(spec) + [
        f"current: |d| <= {spec.disturbance:.4g} rad, |d'| <= {spec.disturbance_rate:.4g} rad/s "
        f"({spec.disturbance_source}); uncertainty +-{spec.uncertainty:.0%} ({len(spec.plants)} plants)",
        f"{signal} reference: |rate| <= {r.rate:g} {unit}/s, |acceleration| <= {r.acceleration:g} {unit}/s2, "
        f"|jerk| <= {r.jerk:g} {unit}/s3",
    ]


def _noise_spec_lines(spec):
    if not any(spec.noise):
        return []
    names = PLANE_CHANNELS.get(spec.plane, ("x1", "x2", "x3"))
    units = CHANNEL_UNITS.get(spec.plane, ("", "", ""))
    noise = ", ".join(f"{name} {std:g}{f' {unit}' if unit else ''}"
                      for name, std, unit in zip(names, spec.noise, units) if std)
    return [f"measurement noise (std per sample, white): {noise}; 2 std of the fin rate it causes within "
            f"{spec.fin_rate:g} rad/s (auv_cosim.design.rule, point 8)"]


def noise_lines(design):
    """Per loop: the fin command's std sigma_D, the fin rate's std and mean rate the noise alone gives (point 8)."""
    spec = design.spec
    if not any(spec.noise):
        return []
    return [f"noise through {name}: command std {noise_command_std(law, spec.noise):.3g} rad, fin rate std "
            f"{noise_fin_rate_std(spec, law):.3g} rad/s ({NOISE_SIGMAS:g} std <= {spec.fin_rate:g}: "
            f"{'yes' if NOISE_SIGMAS * noise_fin_rate_std(spec, law) <= spec.fin_rate else 'no'}), mean fin rate "
            f"{noise_fin_mean_rate(spec, law):.3g} rad/s"
            for name, law in design_laws(spec, design.smc, design.lqi).items()]


def gain_lines(design):
    smc, spec = design.smc, design.spec
    rule = "given" if spec.poles is not None else f"fastest keeping {spec.phase_margin:g} deg at the fin input"
    if spec.poles is None and any(spec.noise):
        rule += " and the noise within the fin rate limit"
    lines = [
        f"sliding poles: {_poles_text(smc.poles)} rad/s ({rule}); w_s = {smc.bandwidth:.4g} rad/s",
        f"surface S = {_vector(smc.surface)} (S b = 1); K = {REACHING_RATIO:g} w_s = {smc.k:.4g} 1/s",
    ] + ([f"integral surface: S_I = {smc.integral_gain:.6g} 1/s on int (x3 - x_r3) (one more sliding pole at -w_s)"]
         if spec.integral else []) + [
        f"signDO: K1 = {spec.margin:g} |e|max = {design.k1:.4g} rad",
        f"UDE:    tau = 1/({UDE_RATIO:g} w_s) = {smc.tau:.4g} s, K2 = K = {smc.k2:.4g} 1/s",
        f"STA:    L = {spec.margin:g} |e'|max = {design.sta_l:.4g} rad/s, K3 = {LEVANT_K3:g} sqrt(L) = "
        f"{design.k3:.4g}, K4 = {LEVANT_K4:g} L = {design.k4:.4g} rad/s (Levant; K4 > L)",
        f"LQI:    Kx = {_vector(design.lqi.kx)}, Ki = {design.lqi.ki:.6g} 1/s "
        f"(Bryson, e_max = {design.lqi.error_weight:.4g} {UNITS.get(spec.plane, '')})",
    ]
    return lines


def margin_lines(design):
    lines = []
    for name, m in design.margins.items():
        if math.isfinite(m.crossover):
            lines.append(f"phase margin {name}: {m.phase_margin:.1f} deg at the crossover {m.crossover:.4g} rad/s "
                         f"(a fin oscillation there stays within the rate limit up to "
                         f"{design.spec.fin_rate / m.crossover:.3g} rad)")
        else:
            lines.append(f"phase margin {name}: {m.phase_margin:.1f} deg, no gain crossover")
    rate_bandwidth = design.spec.fin_rate / design.spec.fin_limit
    if rate_bandwidth < NOTE_RATE_BANDWIDTH * (1.0 - 1e-9):
        lines.append(f"note: fin_rate / fin_limit = {rate_bandwidth:.3g} rad/s, below the {NOTE_RATE_BANDWIDTH:.3g} "
                     f"rad/s at which {design.spec.phase_margin:g} deg was measured free of limit cycles: the "
                     "simulation below checks it")
    return lines


def budget_lines(design):
    b, spec = design.budget, design.spec
    unit = UNITS.get(spec.plane, "unit")
    needs = b.needs
    return [
        f"the reference needs: feedforward fin <= {needs.fin:.4g} rad, states x1, x2 <= {_vector(needs.states, 4)}, "
        f"their rates <= {_vector(needs.rates, 4)} (per s; x3 in {unit})",
        f"lumped disturbance: |e| <= {b.lumped:.4g} rad, |e'| <= {b.lumped_rate:.4g} rad/s",
        f"fin angle needed {b.fin:.4g} rad (at p' = {b.worst:+.3g}) of {spec.fin_limit:g} rad; fin rate needed "
        f"{b.fin_rate:.4g} rad/s of {spec.fin_rate:g} rad/s",
        (f"signDO's demand |u_eq| + K1 reaches the fin limit once |u_eq| > {spec.fin_limit - design.k1:.4g} rad"
         if design.k1 < spec.fin_limit else f"signDO's K1 alone reaches the fin limit {spec.fin_limit:g} rad"),
    ]


def simulation_lines(design):
    """What the verdict's simulation measured (auv_cosim.design.simulation), one line per controller."""
    spec, simulation = design.spec, design.simulation
    if spec.plane not in SIGNALS:
        return ["simulation: none (a plane given by (A, b) has no Reference model): the verdict is the budget's alone"]
    if simulation is None:
        return ["simulation: not run (auv_cosim.design.simulation.with_simulation): the verdict is the budget's alone"]
    signal, unit = TRACKED[spec.plane]
    lines = [f"simulated {SIMULATION_TIME:g} s on the worst-case plant p' = {simulation.plant:+.3g} with the fin "
             f"actuator ({spec.fin_limit:g} rad, {spec.fin_rate:g} rad/s, {spec.fin_lag:g} s lag), "
             f"{spec.disturbance_source} and the 'steps_limited' {signal} reference; after {SETTLED_AFTER:g} s:"]
    for run in simulation.runs:
        lines.append(f"  {TITLES[run.controller]}: on the stop {run.stop_share:.1%}, on the rate limit "
                     f"{run.rate_share:.1%}, {signal} error {run.tracking_rms:.3g} {unit} RMS")
    return lines


def design_lines(design):
    """Every line of the printout; the last one is the verdict."""
    verdict = (["verdict: fits the fins"] if design.feasible
               else [f"verdict: does not fit: {problem}" for problem in design.problems])
    return (specification_lines(design.spec) + gain_lines(design) + margin_lines(design) + noise_lines(design)
            + budget_lines(design)
            + simulation_lines(design) + verdict)
