"""The -sensors systems against their noise-free -fins (npsauv-beam) twins over the full horizon (issue 22).

    python benchmarks/sensors_accuracy.py [--fmus DIR] [--seeds 1 2] [--stop-time 100] [--markdown FILE] [--integral]

Each -sensors system's native archive (FMUS/native/<name>.ssp) runs for every seed (the AuvSensors seed, set with
the edit sensors.seed=S; the table binds 1), its twin once (it has no noise). Per run, over t >= 10 s: the RMS of
the true heading error psi - psi_r [deg] and of the true depth error z - z_r [m] (the plant's states, not the
sensor's), and the total variation per second of each applied fin (plant.delta_r_applied, delta_s_applied: the
target's; the design note's fin TV is the applied rudder's) and of each fin command (steering.u, diving.u) [rad/s].
Beside the -sensors runs, two runs of the same archive separate the causes: the noise alone (every channel sampled
and the controllers stepped every base step) and the 20 Hz alone (no noise). The targets are issue 22's: every controller < 1 deg and
< 0.1 m; UDE, STA and LQI < 0.25 deg and < 2 cm; STA < 0.1 deg; fin TV at most 1.5x the twin's. Prints a Markdown
table (and writes it to --markdown). Deterministic: the numbers do not depend on the machine's load.
--integral: the SMC systems only, each plane's controller (in the twin and in every run) with the parameters of the
same rule's design with the integral sliding surface (auv_cosim.design.rule, integral=True, for the system's design
current), set as edits as benchmarks/integral_surface.py does (the -fins designs with the integral surface: since
the -sensors systems bind their own designs, ssp/designs/sensors-*, this is the "before" of docs/sensors.md).
--explicit-sta: the STA systems only, their -sensors runs (not the twin) with discretisation = explicit on both
planes instead of the table's implicit, to measure what the implicit super-twisting step does at 50 ms.
--estimation: instead, for the -sensors systems on the AUV planes with an observer (signDO, UDE, STA; the NpsAuv
has no lumped-disturbance output), RMS(e - e_hat) / RMS(e) per plane over t >= 10 s, as the report's "estimates"
rule measures it (auv_cosim.study.report.judge.estimates, run_metrics.plane_metrics), for the twin and each seed.
"""
import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
TRANSIENT = 10.0  # s: the "RMS after 10 s"
HEADING_TARGET = {"signdo": 1.0, "ude": 0.25, "sta": 0.1, "lqi": 0.25}  # deg
DEPTH_TARGET = {"signdo": 0.1, "ude": 0.02, "sta": 0.02, "lqi": 0.02}  # m
TV_RATIO_TARGET = 1.5  # fin TV of a -sensors run over its noise-free twin's
FINS = (("rudder", "steering.u", "plant.delta_r_applied"), ("stern", "diving.u", "plant.delta_s_applied"))


def twin_of(name):
    stem = name.removesuffix("-sensors")
    return stem if stem.startswith("npsauv-") else f"{stem}-fins"


def controller_of(name):
    return name.removesuffix("-sensors").split("-")[2]


def metrics(table):
    """RMS heading [deg] and depth [m] errors of the true states and the fins' TV [rad/s], over t >= TRANSIENT."""
    t = table["time"]
    keep = t >= TRANSIENT - 1e-9
    depth = "plant.z_up" if "plant.z_up" in table.dtype.names else "plant.z"
    row = {"heading": math.degrees(math.sqrt(np.mean((table["plant.psi"] - table["reference.psi_r"])[keep] ** 2))),
           "depth": math.sqrt(np.mean((table[depth] - table["reference.z_r"])[keep] ** 2))}
    span = t[keep][-1] - t[keep][0]
    for fin, command, applied in FINS:
        row[f"{fin}_tv"] = float(np.sum(np.abs(np.diff(table[command][keep]))) / span)
        row[f"{fin}_applied_tv"] = float(np.sum(np.abs(np.diff(table[applied][keep]))) / span)
    return row


CHANNELS = ("v", "r", "psi", "q", "theta", "z")
BASE_STEP = 1e-3  # s: the systems' step


def integral_settings(name):
    """((component.parameter, value), ...) of the integral-surface design of the system's SMC on both planes."""
    from auv_cosim.design.parameter_set import parameter_groups
    from auv_cosim.design.rule import plane_design
    from auv_cosim.ssp.scenarios import NPSAUV_CURRENTS, fins_specification

    _, current, key = name.removesuffix("-sensors").split("-")[:3]
    design_current = NPSAUV_CURRENTS[current].design if name.startswith("npsauv-") else current
    settings = []
    for plane in ("steering", "diving"):
        design = plane_design(**fins_specification(design_current, plane), integral=True)
        settings += [(f"{plane}.{parameter}", value) for parameter, value in parameter_groups(design)[key]]
    return tuple(settings)


def variant_edits(variant, seed, extra=()):
    """The edits of a run of a -sensors archive: "sensors" as the table has it (seed S); "sampled" the same
    without noise (20 Hz only); "noisy" the noise with every channel sampled and the controllers stepped every
    base step (noise only)."""
    from auv_cosim.ssp_format.edits import Edits

    values = [("sensors.seed", seed), *extra]
    if variant == "sampled":
        values += [(f"sensors.{c}_noise_std", 0.0) for c in CHANNELS]
    if variant == "noisy":
        values += [(f"sensors.{c}_sample_period", BASE_STEP) for c in CHANNELS]
        return Edits(set=tuple(values), step_of=(("steering", BASE_STEP), ("diving", BASE_STEP)))
    return Edits(set=tuple(values))


def estimation(archive, stop_time, edits=None):
    """{plane: RMS(e - e_hat) / RMS(e)} over t >= TRANSIENT (the report's estimation ratio)."""
    from auv_cosim.master import simulate
    from auv_cosim.study import metrics as study_metrics

    table = simulate(archive, stop_time=stop_time, edits=edits,
                     outputs=["plant.e_y", "plant.e_z", "steering.e_hat", "diving.e_hat"])
    t = table["time"]
    return {plane: study_metrics.estimation_error_rms(t, table[lumped], table[f"{plane}.e_hat"], TRANSIENT)
            / study_metrics.rms(table[lumped][t >= TRANSIENT - 1e-9])
            for plane, lumped in (("steering", "plant.e_y"), ("diving", "plant.e_z"))}


def estimation_markdown(results, seeds):
    lines = [f"RMS(e - e_hat) / RMS(e) over t >= 10 s (the report's rule: at most 0.1); the -fins twin / **the "
             f"-sensors system**, seeds {', '.join(str(s) for s in seeds)}.", "",
             "| system | steering | diving |", "|---|---|---|"]
    for name, (twin, rows) in results.items():
        cells = [f"{twin[p]:.3f} / **{', '.join(f'{r[p]:.3f}' for r in rows)}**" for p in ("steering", "diving")]
        lines.append(f"| {name} | {' | '.join(cells)} |")
    return "\n".join(lines)


def run(archive, stop_time, edits=None):
    from auv_cosim.master import simulate

    depth = "plant.z_up" if "npsauv" in archive.name else "plant.z"
    outputs = ["plant.psi", depth, "reference.psi_r", "reference.z_r", "steering.u", "diving.u",
               "plant.delta_r_applied", "plant.delta_s_applied"]
    return metrics(simulate(archive, stop_time=stop_time, outputs=outputs, edits=edits))


def verdicts(name, rows, twin):
    """The targets missed by the worst seed, as text ('all met' when every target is met); the fin TV target on
    the applied fins (what the actuator does; the command's TV is printed beside it)."""
    key = controller_of(name)
    heading, depth = max(r["heading"] for r in rows), max(r["depth"] for r in rows)
    missed = []
    if heading >= HEADING_TARGET[key]:
        missed.append(f"heading {heading:.3f} >= {HEADING_TARGET[key]:g} deg (x{heading / HEADING_TARGET[key]:.2f})")
    if depth >= DEPTH_TARGET[key]:
        missed.append(f"depth {depth * 100:.2f} >= {DEPTH_TARGET[key] * 100:g} cm (x{depth / DEPTH_TARGET[key]:.2f})")
    for fin, *_ in FINS:
        ratio = max(r[f"{fin}_applied_tv"] for r in rows) / twin[f"{fin}_applied_tv"]
        if ratio > TV_RATIO_TARGET:
            missed.append(f"{fin} TV x{ratio:.2f} > x{TV_RATIO_TARGET:g}")
    return "; ".join(missed) or "all met"


def _cells(twin, runs, key, scale, digits):
    """'twin / noise only / 20 Hz only / sensors' with the seeds' values separated by commas."""
    def values(rows):
        return ", ".join(f"{r[key] * scale:.{digits}f}" for r in rows)
    return (f"{twin[key] * scale:.{digits}f} / {values(runs['noisy'])} / {values(runs['sampled'])} / "
            f"**{values(runs['sensors'])}**")


def markdown(results, seeds):
    seeds_text = ", ".join(str(s) for s in seeds)
    lines = [f"Each cell: the -fins twin (no sensor) / noise only (sensor sampled and controllers stepped every 1 ms) / "
             f"20 Hz only (no noise) / **the -sensors system**; seeds {seeds_text} where there is noise (the 20 Hz "
             "run without noise draws nothing: its seeds agree). RMS over t >= 10 s of the true states; fin TV of "
             "the applied fins over t >= 10 s.", "",
             "| system | heading RMS [deg] | depth RMS [mm] | rudder TV [rad/s] | stern-plane TV [rad/s] | "
             "commands' TV [rad/s] twin -> sensors (rudder; stern) | targets (worst seed) |",
             "|---|---|---|---|---|---|---|"]
    for name, (twin, runs) in results.items():
        commands = (f"{twin['rudder_tv']:.3f} -> {max(r['rudder_tv'] for r in runs['sensors']):.3f}; "
                    f"{twin['stern_tv']:.3f} -> {max(r['stern_tv'] for r in runs['sensors']):.3f}")
        lines.append(f"| {name} | {_cells(twin, runs, 'heading', 1, 3)} | {_cells(twin, runs, 'depth', 1000, 1)} | "
                     f"{_cells(twin, runs, 'rudder_applied_tv', 1, 3)} | {_cells(twin, runs, 'stern_applied_tv', 1, 3)} "
                     f"| {commands} | {verdicts(name, runs['sensors'], twin)} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus", help="the build folder (its native/ archives)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2], help="AuvSensors seeds (default 1 2)")
    parser.add_argument("--stop-time", type=float, default=100.0, help="horizon [s] (default 100, the systems')")
    parser.add_argument("--systems", nargs="*", help="-sensors systems (default: all)")
    parser.add_argument("--markdown", type=Path, help="also write the table to this file")
    parser.add_argument("--integral", action="store_true", help="the SMC systems with the integral-surface design")
    parser.add_argument("--explicit-sta", action="store_true", help="the STA systems with the explicit STA step")
    parser.add_argument("--estimation", action="store_true", help="the observers' RMS(e - e_hat) / RMS(e) instead")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from auv_cosim.ssp.scenarios import SYSTEMS
    from auv_cosim.ssp_format.edits import Edits

    names = args.systems or [name for name in SYSTEMS if name.endswith("-sensors")]
    if args.integral:
        names = [name for name in names if controller_of(name) != "lqi"]
    if args.explicit_sta:
        names = [name for name in names if controller_of(name) == "sta"]
    native = args.fmus / "native"
    if args.estimation:
        names = [name for name in names if name.startswith("auv-") and controller_of(name) != "lqi"]
        results = {name: (estimation(native / f"{twin_of(name)}.ssp", args.stop_time),
                          [estimation(native / f"{name}.ssp", args.stop_time, variant_edits("sensors", seed))
                           for seed in args.seeds]) for name in names}
        table = estimation_markdown(results, args.seeds)
        print(table)
        if args.markdown:
            args.markdown.write_text(table + "\n")
        return
    results = {}
    for name in names:
        extra = integral_settings(name) if args.integral else ()
        explicit = tuple((f"{plane}.discretisation", "explicit") for plane in ("steering", "diving")
                         if args.explicit_sta)
        twin = run(native / f"{twin_of(name)}.ssp", args.stop_time, Edits(set=extra) if extra else None)
        runs = {variant: [run(native / f"{name}.ssp", args.stop_time, variant_edits(variant, seed, extra + explicit))
                          for seed in (args.seeds if variant != "sampled" else args.seeds[:1])]
                for variant in ("noisy", "sampled", "sensors")}
        results[name] = (twin, runs)
        print(f"{name}: {verdicts(name, runs['sensors'], twin)}", file=sys.stderr, flush=True)
    table = markdown(results, args.seeds)
    print(table)
    if args.markdown:
        args.markdown.write_text(table + "\n")


if __name__ == "__main__":
    main()
