"""Every native system FMU against `auv-cosim run --native`: fmpy runs <fmus>/native-system/<system>.fmu and must
give the master's numbers on <fmus>/native/<system>.ssp bit for bit, every column at every step, in both couplings;
and fmpy's validate_fmu finds nothing wrong with it.

    python scripts/check_native_system_fmus.py [--fmus fmus] [--steps N] [--systems NAME ...]

Run after `auv-cosim build`. The tests (tests/test_native_system_fmus.py) check a handful of systems; this checks
them all (46 systems, 500 steps each in both couplings: about a minute). Prints one line per system and coupling;
exit 1 if any column differs.
"""
import argparse
import sys
from pathlib import Path

import fmpy
import numpy as np
from fmpy.validation import validate_fmu

from auv_cosim.builder.native_system_fmus import NATIVE_SYSTEM_FOLDER
from auv_cosim.master import simulate
from auv_cosim.master.stepping import COUPLINGS


def differing(system_fmu, ssp, steps, coupling):
    """The columns of fmpy's run of the system FMU that differ from the master's run of the archive."""
    h = float(fmpy.read_model_description(str(system_fmu)).defaultExperiment.stepSize)
    ours = simulate(ssp, stop_time=steps * h, coupling=coupling)
    theirs = fmpy.simulate_fmu(str(system_fmu), stop_time=steps * h, output_interval=h,
                               start_values={"coupling": coupling})
    if theirs.dtype.names != ours.dtype.names or len(theirs) != len(ours):
        return ["(the columns or rows differ)"]
    return [name for name in ours.dtype.names if not np.array_equal(ours[name], theirs[name])]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", type=Path, default=Path("fmus"), help="the folder auv-cosim build wrote")
    parser.add_argument("--steps", type=int, default=500, help="system steps per run (default 500)")
    parser.add_argument("--systems", nargs="*", help="system names (default: every native system FMU)")
    args = parser.parse_args(argv)
    folder = args.fmus / NATIVE_SYSTEM_FOLDER
    names = args.systems or sorted(path.stem for path in folder.glob("*.fmu"))
    if not names:
        sys.exit(f"check_native_system_fmus: no native system FMU in {folder} (run auv-cosim build first)")
    failures = 0
    for name in names:
        problems = validate_fmu(str(folder / f"{name}.fmu"))
        failures += bool(problems)
        print(f"{name:28s} {'validate_fmu':12s} {'clean' if not problems else 'PROBLEMS: ' + '; '.join(problems)}")
        for coupling in COUPLINGS:
            columns = differing(folder / f"{name}.fmu", args.fmus / "native" / f"{name}.ssp", args.steps, coupling)
            failures += bool(columns)
            print(f"{name:28s} {coupling:12s} {'bit for bit' if not columns else 'DIFFERS: ' + ', '.join(columns)}")
    print(f"{len(names)} systems (validated, {len(COUPLINGS)} couplings, {args.steps} steps each): {failures} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
