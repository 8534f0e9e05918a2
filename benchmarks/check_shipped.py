"""`auv-cosim check` of every shipped controller and of the C template over the full default matrix: what
tests/test_check_templates.py checks on one scenario over short runs, here on all 15 scenarios of 100 s.

    python benchmarks/check_shipped.py [--fmus fmus] [--kinds native,pythonfmu] [--scenarios PATTERN] [--stop-time T]
                                       [--workers N]

Each controller FMU of <fmus>/native (kind native) and of <fmus> (kind pythonfmu) runs on both planes with its own
-fins design (auv_cosim.study.check.shipped_design: the parameters the shipped auv-fast2-<controller>-fins system
binds), the pythonfmu ones with the two waivers a pythonfmu FMU needs; the C template (docs/templates/c, built
here with make) runs on both planes with the base system's bindings. One Dask cluster of --workers runs them all.
Prints per FMU and plane: the exit code check would give, the failing verdicts (scenario criterion = value), the
wall time, and the machine's load average beside it (the machine is shared: the times are under that load).
Default kinds: native (the pythonfmu controllers over the full matrix take about ten times as long).
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from auv_cosim.study.check import SHIPPED, run_check, shipped_design  # noqa: E402
from auv_cosim.study.sweep.engine import Engine  # noqa: E402

C_TEMPLATE = ROOT / "docs" / "templates" / "c"
PYTHONFMU_WAIVERS = ("validate_fmu", "calling_sequence")


def build_c_template(folder):
    """The C template built with make in a copy of its folder; returns the FMU's path."""
    for name in ("model.c", "modelDescription.xml", "Makefile", "fmi2_calling_sequence.h"):
        shutil.copyfile(C_TEMPLATE / name, Path(folder) / name)
    subprocess.run(["make", "-s", f"LAYER={ROOT / 'auv_cosim' / 'fmi' / 'c'}"], cwd=folder, check=True)
    return Path(folder) / "Controller.fmu"


def cases(fmus, kinds, template):
    """(label, FMU, plane, sets, waivers) of every check to run."""
    for plane in ("steering", "diving"):
        yield f"C template ({plane})", template, plane, (), ()
        for kind in kinds:
            folder = fmus / "native" if kind == "native" else fmus
            for controller in SHIPPED:
                waive = PYTHONFMU_WAIVERS if kind == "pythonfmu" else ()
                yield (f"{kind} {controller} ({plane})", folder / f"{controller}.fmu", plane,
                       shipped_design(fmus / "native", controller, plane), waive)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus")
    parser.add_argument("--kinds", default="native", help="comma-separated: native, pythonfmu (default: native)")
    parser.add_argument("--scenarios", action="append", default=[], help="check's --scenarios (default: all 15)")
    parser.add_argument("--stop-time", type=float, help="check's --stop-time (default: the systems' 100 s)")
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    args = parser.parse_args()
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    with tempfile.TemporaryDirectory(prefix="auvcosim_check_shipped_") as folder, \
            Engine(workers=args.workers) as engine:
        template = build_c_template(folder)
        for label, fmu, plane, sets, waive in cases(args.fmus, kinds, template):
            began = time.perf_counter()
            result = run_check(fmu, plane, args.scenarios, args.stop_time, sets=sets, fmus_dir=args.fmus / "native",
                               waive=waive, worst_table=False, engine=engine)
            wall = time.perf_counter() - began
            failed = [f"{v.scenario} {v.message}" for v in result.verdicts if not (v.passed or v.waived)]
            print(f"{label:34s} exit {0 if result.passed else 1}  {wall:6.1f} s  load {os.getloadavg()[0]:.1f}  "
                  f"{len(failed)} of {len(result.verdicts)} verdicts fail", flush=True)
            for line in failed:
                print(f"    FAIL {line}", flush=True)


if __name__ == "__main__":
    main()
