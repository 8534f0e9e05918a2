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
The variants, the metrics (auv_cosim.study.run_metrics.true_state_metrics) and the targets are those of the report's
section "With real sensors at 20 Hz" (auv_cosim.study.report.sensors), run here through Edits, one run at a time.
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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from auv_cosim.study.report.sensors import (AFTER, TV_RATIO, VARIANTS, controller_of, system_outputs,  # noqa: E402
                                            targets, twin_of, variant_settings)
from auv_cosim.study.run_metrics import FIN_SIGNALS, true_state_metrics, true_state_outputs  # noqa: E402

FINS = tuple(fin for fin, _, _ in FIN_SIGNALS.values())  # rudder, stern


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


def variant_edits(name, variant, seed, extra=()):
    """The edits of a run of a -sensors archive: the variant's settings (auv_cosim.study.report.sensors.VARIANTS:
    "sensors" as the table has it, "noise-only", "20Hz-only") with the sensor's seed and the extra settings."""
    from auv_cosim.ssp_format.edits import Edits

    values, steps = variant_settings(name, variant)
    settings = (("sensors.seed", seed),) + tuple((f"{c}.{p}", v) for c, p, v in values) + tuple(extra)
    return Edits(set=settings, step_of=steps)


def run(native, name, stop_time, edits=None):
    """true_state_metrics after AFTER of one run of the system's native archive (native/<name>.ssp)."""
    from auv_cosim.master import simulate

    outputs = true_state_outputs(system_outputs(name))
    return true_state_metrics(simulate(native / f"{name}.ssp", stop_time=stop_time, outputs=outputs, edits=edits),
                              AFTER)


def estimation(archive, stop_time, edits=None):
    """{plane: RMS(e - e_hat) / RMS(e)} over t >= AFTER (the report's estimation ratio)."""
    from auv_cosim.master import simulate
    from auv_cosim.study import metrics as study_metrics

    table = simulate(archive, stop_time=stop_time, edits=edits,
                     outputs=["plant.e_y", "plant.e_z", "steering.e_hat", "diving.e_hat"])
    t = table["time"]
    return {plane: study_metrics.estimation_error_rms(t, table[lumped], table[f"{plane}.e_hat"], AFTER)
            / study_metrics.rms(table[lumped][t >= AFTER - 1e-9])
            for plane, lumped in (("steering", "plant.e_y"), ("diving", "plant.e_z"))}


def estimation_markdown(results, seeds):
    lines = [f"RMS(e - e_hat) / RMS(e) over t >= 10 s (the report's rule: at most 0.1); the -fins twin / **the "
             f"-sensors system**, seeds {', '.join(str(s) for s in seeds)}.", "",
             "| system | steering | diving |", "|---|---|---|"]
    for name, (twin, rows) in results.items():
        cells = [f"{twin[p]:.3f} / **{', '.join(f'{r[p]:.3f}' for r in rows)}**" for p in ("steering", "diving")]
        lines.append(f"| {name} | {' | '.join(cells)} |")
    return "\n".join(lines)


def verdicts(name, rows, twin):
    """The targets missed by the worst seed, as text ('all met' when every target is met); the fin TV target on
    the applied fins (what the actuator does; the command's TV is printed beside it)."""
    heading_target, depth_target = targets(controller_of(name))
    heading, depth = max(r["heading_rms"] for r in rows), max(r["depth_rms"] for r in rows)
    missed = []
    if heading >= heading_target:
        missed.append(f"heading {math.degrees(heading):.3f} >= {math.degrees(heading_target):g} deg "
                      f"(x{heading / heading_target:.2f})")
    if depth >= depth_target:
        missed.append(f"depth {depth * 100:.2f} >= {depth_target * 100:g} cm (x{depth / depth_target:.2f})")
    for fin in FINS:
        ratio = max(r[f"{fin}_tv"] for r in rows) / twin[f"{fin}_tv"]
        if ratio > TV_RATIO:
            missed.append(f"{fin} TV x{ratio:.2f} > x{TV_RATIO:g}")
    return "; ".join(missed) or "all met"


def _cells(twin, runs, key, scale, digits):
    """'twin / noise only / 20 Hz only / sensors' with the seeds' values separated by commas."""
    def values(rows):
        return ", ".join(f"{r[key] * scale:.{digits}f}" for r in rows)
    return (f"{twin[key] * scale:.{digits}f} / {values(runs['noise-only'])} / {values(runs['20Hz-only'])} / "
            f"**{values(runs['sensors'])}**")


def markdown(results, seeds):
    seeds_text = ", ".join(str(s) for s in seeds)
    lines = ["Each cell: the -fins twin (no sensor) / noise only (sensor sampled and controllers stepped every 1 ms) / "
             f"20 Hz only (no noise) / **the -sensors system**; seeds {seeds_text} where there is noise (the 20 Hz "
             "run without noise draws nothing: its seeds agree). RMS over t >= 10 s of the true states; fin TV of "
             "the applied fins over t >= 10 s.", "",
             "| system | heading RMS [deg] | depth RMS [mm] | rudder TV [rad/s] | stern-plane TV [rad/s] | "
             "commands' TV [rad/s] twin -> sensors (rudder; stern) | targets (worst seed) |",
             "|---|---|---|---|---|---|---|"]
    for name, (twin, runs) in results.items():
        commands = "; ".join(f"{twin[f'{fin}_command_tv']:.3f} -> "
                             f"{max(r[f'{fin}_command_tv'] for r in runs['sensors']):.3f}" for fin in FINS)
        lines.append(f"| {name} | {_cells(twin, runs, 'heading_rms', math.degrees(1.0), 3)} | "
                     f"{_cells(twin, runs, 'depth_rms', 1000, 1)} | "
                     f"{_cells(twin, runs, 'rudder_tv', 1, 3)} | {_cells(twin, runs, 'stern_tv', 1, 3)} "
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
                          [estimation(native / f"{name}.ssp", args.stop_time, variant_edits(name, "sensors", seed))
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
        twin = run(native, twin_of(name), args.stop_time, Edits(set=extra) if extra else None)
        runs = {variant: [run(native, name, args.stop_time, variant_edits(name, variant, seed, extra + explicit))
                          for seed in (args.seeds if VARIANTS[variant].noisy else args.seeds[:1])]
                for variant in ("noise-only", "20Hz-only", "sensors")}
        results[name] = (twin, runs)
        print(f"{name}: {verdicts(name, runs['sensors'], twin)}", file=sys.stderr, flush=True)
    table = markdown(results, args.seeds)
    print(table)
    if args.markdown:
        args.markdown.write_text(table + "\n")


if __name__ == "__main__":
    main()
