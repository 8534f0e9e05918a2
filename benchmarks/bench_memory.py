"""Peak memory of long runs: streamed to CSV (auv-cosim run) against kept in memory (simulate()).

    python benchmarks/bench_memory.py [--fmus DIR] [--system NAME] [--steps N ...]

Each run is a fresh child process; its peak resident set size comes from
wait4(). The streamed run writes the CSV through auv_cosim.master.simulate_to_csv into
a temporary folder; the in-memory run keeps every row in simulate()'s table.
Ratios are against the shortest run of the same mode, side by side.

Target: the streamed run's peak at 1e6 steps within 1.2x of its peak at 1e4 steps.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CHILD = """
import sys
from pathlib import Path
from auv_cosim.master import simulate, simulate_to_csv
mode, system, steps, fmus, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5]
from auv_cosim.ssp_format.reader import read_ssp
h = read_ssp(Path(fmus) / f"{system}.ssp").step_size
if mode == "csv":
    rows = simulate_to_csv(system, out, stop_time=steps * h, fmus_dir=fmus)[0]
else:
    rows = len(simulate(system, stop_time=steps * h, fmus_dir=fmus))
assert rows == steps + 1, rows
"""


def peak_mib(mode, system, steps, fmus):
    """(peak resident MiB, wall seconds, CSV MiB) of one child run."""
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "run.csv"
        began = time.perf_counter()
        child = subprocess.Popen([sys.executable, "-c", CHILD, mode, system, str(steps), str(fmus), str(out)],
                                 cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
        _, status, usage = os.wait4(child.pid, 0)
        child.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - began
        if child.returncode != 0:
            raise SystemExit(f"{mode} run of {steps} steps failed with exit code {child.returncode}")
        size = out.stat().st_size / 2**20 if out.exists() else 0.0
    return usage.ru_maxrss / 1024, wall, size


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus", help="folder of the built .ssp archives")
    parser.add_argument("--system", default="auv-slow-sta")
    parser.add_argument("--steps", nargs="+", type=int, default=[10_000, 100_000, 1_000_000])
    args = parser.parse_args()
    print(f"{args.system}: peak resident memory of one run, MiB (ratio to the {args.steps[0]}-step run of the "
          "same mode)")
    print(f"{'steps':>9}  {'streamed to CSV':>22}  {'kept in memory':>22}  {'CSV size':>9}  {'wall (csv / memory)':>20}")
    first = {}
    for steps in args.steps:
        row = {}
        for mode in ("csv", "memory"):
            row[mode] = peak_mib(mode, args.system, steps, args.fmus)
            first.setdefault(mode, row[mode][0])
        cells = [f"{row[m][0]:8.1f} ({row[m][0] / first[m]:5.2f}x)" for m in ("csv", "memory")]
        print(f"{steps:>9}  {cells[0]:>22}  {cells[1]:>22}  {row['csv'][2]:7.1f} M  "
              f"{row['csv'][1]:8.1f} / {row['memory'][1]:.1f} s")


if __name__ == "__main__":
    main()
