"""Every native system FMU against `auv-cosim run --native`: fmpy runs <fmus>/native-system/<system>.fmu and must
give the master's numbers on <fmus>/native/<system>.ssp bit for bit, every column at every step, in both couplings;
libcosim (libcosimpy) and Ecos (ecospy) run it too, over --tool-seconds of simulated time, with the same numbers
bit for bit; and fmpy's validate_fmu finds nothing wrong with it. The same for the pythonfmu system FMU the C one
is built from, <fmus>/native/<system>.fmu, in fmpy (validated, both couplings): the tests run it for one system
per structure (tests/structures.py), this for every one.

    python scripts/check_native_system_fmus.py [--fmus fmus] [--steps N] [--tool-seconds S] [--tools ...]
                                               [--systems NAME ...]

Run after `auv-cosim build`. The tests (tests/test_native_system_fmus.py) check a handful of systems; this checks
them all (62 systems: 500 steps each in both couplings in fmpy, 2 s in libcosim and Ecos: a few minutes). Prints one
line per system and check; exit 1 if any column differs.
"""
import argparse
import sys
from pathlib import Path

import fmpy
import numpy as np
from fmpy.validation import validate_fmu

from auv_cosim.builder.native_system_fmus import NATIVE_SYSTEM_FOLDER
from auv_cosim.importers import drivers
from auv_cosim.master import simulate
from auv_cosim.master.stepping import COUPLINGS

TOOLS = ("libcosim", "ecos")
BATCH = 8  # systems per child process of a tool (auv_cosim.importers.drivers.run_isolated)


def _step(system_fmu):
    return float(fmpy.read_model_description(str(system_fmu)).defaultExperiment.stepSize)


def differing(system_fmu, ssp, steps, coupling):
    """The columns of fmpy's run of the system FMU that differ from the master's run of the archive."""
    h = _step(system_fmu)
    ours = simulate(ssp, stop_time=steps * h, coupling=coupling)
    theirs = fmpy.simulate_fmu(str(system_fmu), stop_time=steps * h, output_interval=h,
                               start_values={"coupling": coupling})
    if theirs.dtype.names != ours.dtype.names or len(theirs) != len(ours):
        return ["(the columns or rows differ)"]
    return [name for name in ours.dtype.names if not np.array_equal(ours[name], theirs[name])]


def _tool_run(system_fmu, seconds):
    """drivers.run_fmu's arguments for the system FMU over seconds, every output column."""
    h = _step(system_fmu)
    steps = int(round(seconds / h))
    names = [v.name for v in fmpy.read_model_description(str(system_fmu)).modelVariables if v.causality == "output"]
    return dict(fmu_path=str(system_fmu), parameters={}, inputs=[], input_rows=(np.arange(steps) * h)[:, None],
                outputs=names, step=h)


def tool_differing(tool, runs, archives):
    """Per run: the columns of the tool's run of the system FMU that differ from the master's run of its archive."""
    try:
        results = drivers.run_isolated(drivers.run_fmus, tool, runs)
    except (drivers.ImporterError, drivers.ImporterCrash) as error:
        return [[f"({tool} failed: {error})"] for _ in runs]
    found = []
    for run, ssp, theirs in zip(runs, archives, results):
        steps = len(run["input_rows"])
        ours = simulate(ssp, stop_time=steps * run["step"])
        table = np.column_stack([ours[name] for name in run["outputs"]])
        table = table[1:] if tool == "libcosim" else table  # libcosim initialises inside its first step
        if theirs.shape != table.shape:
            found.append([f"(shape {theirs.shape} against {table.shape})"])
        else:
            found.append([name for k, name in enumerate(run["outputs"])
                          if not np.array_equal(theirs[:, k], table[:, k])])
    return found


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", type=Path, default=Path("fmus"), help="the folder auv-cosim build wrote")
    parser.add_argument("--steps", type=int, default=500, help="system steps per fmpy run (default 500)")
    parser.add_argument("--tool-seconds", type=float, default=2.0,
                        help="simulated seconds of each libcosim and Ecos run (default 2)")
    parser.add_argument("--tools", nargs="*", default=list(TOOLS), choices=TOOLS,
                        help="the other importers (default: libcosim ecos; none: fmpy only)")
    parser.add_argument("--systems", nargs="*", help="system names (default: every native system FMU)")
    args = parser.parse_args(argv)
    folder = args.fmus / NATIVE_SYSTEM_FOLDER
    names = args.systems or sorted(path.stem for path in folder.glob("*.fmu"))
    if not names:
        sys.exit(f"check_native_system_fmus: no native system FMU in {folder} (run auv-cosim build first)")
    failures = 0
    for name in names:
        for kind, system_fmu in (("", folder / f"{name}.fmu"), ("pythonfmu ", args.fmus / "native" / f"{name}.fmu")):
            problems = validate_fmu(str(system_fmu))
            failures += bool(problems)
            print(f"{name:28s} {kind + 'validate_fmu':22s} "
                  f"{'clean' if not problems else 'PROBLEMS: ' + '; '.join(problems)}")
            for coupling in COUPLINGS:
                columns = differing(system_fmu, args.fmus / "native" / f"{name}.ssp", args.steps, coupling)
                failures += bool(columns)
                print(f"{name:28s} {kind + coupling:22s} "
                      f"{'bit for bit' if not columns else 'DIFFERS: ' + ', '.join(columns)}", flush=True)
    for tool in args.tools:
        for first in range(0, len(names), BATCH):
            batch = names[first:first + BATCH]
            runs = [_tool_run(folder / f"{name}.fmu", args.tool_seconds) for name in batch]
            archives = [args.fmus / "native" / f"{name}.ssp" for name in batch]
            for name, columns in zip(batch, tool_differing(tool, runs, archives)):
                failures += bool(columns)
                print(f"{name:28s} {tool:22s} {'bit for bit' if not columns else 'DIFFERS: ' + ', '.join(columns)}",
                      flush=True)
    print(f"{len(names)} systems, C and pythonfmu system FMUs (validated; fmpy in {len(COUPLINGS)} couplings, "
          f"{args.steps} steps each; C ones in "
          f"{', '.join(args.tools) or 'no other tool'} over {args.tool_seconds:g} s each): {failures} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
