"""The master's cost per base step, single-rate and with the controllers at a step of their own.

    python benchmarks/bench_multirate.py [--fmus DIR] [--systems NAME ...] [--steps N] [--every M] [--repeats R]

Each system's native archive (FMUS/native/<name>.ssp: the FMUs cost least there, so the master's own work shows)
runs through auv_cosim.master.simulate over --steps base steps and a fifth of them, --repeats times each after a
warm-up; the cost per base step is the difference of the fastest process CPU times over the difference of the
steps (CPU time, not wall: on a shared machine other processes stretch the wall time far more than the CPU time). "multi-rate" runs the same archive with every controller
component (steering, diving, controller) at M base steps (--step-of, auv_cosim.ssp_format.edits): they step once
per period and their outputs are held in between (auv_cosim.master.run).

Before/after a change of the master: run this script with the baseline's interpreter too (an install of the
baseline commit; it prints the single-rate column only when its master has no --step-of) and compare the
single-rate columns, alternating the two a few times.
"""
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONTROLLERS = ("steering", "diving", "controller")  # the controller components of the project's systems


def cost_per_step(system, steps, repeats, edits=None):
    """Process CPU time [us] per base step of simulate(): (cpu(T) - cpu(T/5)) / (steps(T) - steps(T/5)), each
    the fastest of repeats runs, T = steps base steps, which removes extraction, loading and initialisation."""
    from auv_cosim.master import simulate
    from auv_cosim.ssp_format.reader import read_ssp

    h = read_ssp(system).step_size
    simulate(system, stop_time=100 * h, edits=edits)  # warm up: the loop's library, the FMUs' files cached
    best = {}
    for _ in range(repeats):
        for count in (steps // 5, steps):
            start = time.process_time()
            simulate(system, stop_time=count * h, outputs=["plant.*"], edits=edits)
            best[count] = min(best.get(count, float("inf")), time.process_time() - start)
    return (best[steps] - best[steps // 5]) / (steps - steps // 5) * 1e6


def controllers_every(system, every):
    """Edits putting every controller component of system at every base steps, or None when the master has
    no per-component step (a baseline before the multi-rate master)."""
    from auv_cosim.ssp_format.edits import Edits
    from auv_cosim.ssp_format.reader import read_ssp

    if "step_of" not in Edits.__dataclass_fields__:
        return None
    structure = read_ssp(system)
    return Edits(step_of={c.name: every * structure.step_size for c in structure.components
                          if c.name in CONTROLLERS})


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus", help="folder of the built archives (its native/)")
    parser.add_argument("--systems", nargs="+", default=["benchmark-fast-sta", "auv-slow-sta"])
    parser.add_argument("--steps", type=int, default=200_000, help="base steps per run (default 200000)")
    parser.add_argument("--every", type=int, default=50, help="the controllers' step in base steps (default 50)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per case; the fastest counts (default 5)")
    args = parser.parse_args(argv)
    print(f"{'system':24s} {'single-rate':>12s} {'multi-rate':>12s}  (us of CPU per base step; controllers every "
          f"{args.every} steps)")
    for name in args.systems:
        system = args.fmus / "native" / f"{name}.ssp"
        single = cost_per_step(system, args.steps, args.repeats)
        edits = controllers_every(system, args.every)
        multi = "-" if edits is None else f"{cost_per_step(system, args.steps, args.repeats, edits):.3f}"
        print(f"{name:24s} {single:12.3f} {multi:>12s}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
