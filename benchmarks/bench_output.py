"""What writing the results costs: `auv-cosim run` to CSV, to Parquet and with an output interval, against the
same steps kept in memory, and against the main branch's writer; the peak memory of a long run to Parquet.

    python benchmarks/bench_output.py [--fmus DIR] [--system NAME] [--stop-time T] [--rounds N]
                                      [--baseline REF] [--long-steps N]

Each measurement is one child process; its CPU time (user + system) and peak resident set size come from
wait4(). The modes run one after the other, round after round (alternating, so that a change of the
machine's load hits every mode alike), and each mode's minimum over the rounds is kept:

    in memory      auv_cosim.master.simulate of the native system (the stepping cost: the denominator)
    csv            auv-cosim run --native SYSTEM --stop-time T (every output at every step, the default CSV)
    parquet        the same with --format parquet
    interval 0.1   the same CSV with --output-interval 0.1
    main csv       the default CSV by the --baseline commit's own code (git archive of REF, run from its
                   extracted tree on the same FMUs), for before/after

Targets (issue 25): csv within 3x of in memory, parquet within 1.5x, interval 0.1 within 1.2x. Then one run
of --long-steps steps (default 1e7) to Parquet against one of T's steps: its peak memory must stay flat.
"""
import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
from compare_paper_systems import extract  # noqa: E402  (the baseline tree laid out to run with its own code)
IN_MEMORY = """
import sys
from auv_cosim.master import simulate
table = simulate(sys.argv[1], stop_time=float(sys.argv[2]))
assert len(table) > 1
"""


def child(arguments, cwd):
    """(CPU seconds, peak resident MiB) of one child process; exits when it fails."""
    process = subprocess.Popen(arguments, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"bench_output: {' '.join(map(str, arguments))} failed: {process.stderr.read().decode()}")
    process.stderr.close()
    return usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def modes(args, folder, baseline):
    """{mode: (command, working folder)}."""
    system = args.fmus / "native" / f"{args.system}.ssp"
    run = [sys.executable, "-m", "auv_cosim.cli", "run", args.system, "--native", "--fmus", str(args.fmus),
           "--stop-time", repr(args.stop_time)]
    table = {"in memory": ([sys.executable, "-c", IN_MEMORY, str(system), repr(args.stop_time)], ROOT),
             "csv": (run + ["--out", str(folder / "run.csv")], ROOT),
             "parquet": (run + ["--format", "parquet", "--out", str(folder / "run.parquet")], ROOT),
             "interval 0.1": (run + ["--output-interval", "0.1", "--out", str(folder / "sparse.csv")], ROOT)}
    if baseline is not None:
        table["main csv"] = (run + ["--out", str(folder / "main.csv")], baseline)
    return table


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus", help="built FMUs, with native/ (auv-cosim build)")
    parser.add_argument("--system", default="auv-fast2-sta-fins")
    parser.add_argument("--stop-time", type=float, default=100.0, help="[s] (default 100: 1e5 steps)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline", default="main", help="commit whose writer to compare with ('' for none)")
    parser.add_argument("--long-steps", type=int, default=10**7, help="steps of the long Parquet run (0: none)")
    args = parser.parse_args()
    args.fmus = args.fmus.resolve()
    with tempfile.TemporaryDirectory(prefix="bench_output_") as scratch:
        folder = Path(scratch)
        baseline = extract(args.baseline, folder / "baseline") if args.baseline else None
        table = modes(args, folder, baseline)
        best = {mode: (float("inf"), 0.0) for mode in table}
        for _ in range(args.rounds):
            for mode, (command, cwd) in table.items():
                cpu, peak = child(command, cwd)
                best[mode] = min(best[mode], (cpu, peak))
        sizes = {mode: (folder / name).stat().st_size / 1e6 for mode, name in
                 (("csv", "run.csv"), ("parquet", "run.parquet"), ("interval 0.1", "sparse.csv"),
                  ("main csv", "main.csv")) if (folder / name).exists()}
        steps = round(args.stop_time / 1e-3)
        print(f"{args.system} --native, {args.stop_time:g} s: CPU time of the child process, min of {args.rounds} "
              "alternating rounds")
        print(f"{'mode':>14}  {'CPU s':>7}  {'x in memory':>11}  {'target':>6}  {'peak MiB':>8}  {'file MB':>8}")
        targets = {"csv": 3.0, "parquet": 1.5, "interval 0.1": 1.2}
        reference = best["in memory"][0]
        for mode, (cpu, peak) in best.items():
            target = f"{targets[mode]:.1f}x" if mode in targets else ""
            size = f"{sizes[mode]:8.1f}" if mode in sizes else f"{'':8}"
            print(f"{mode:>14}  {cpu:7.2f}  {cpu / reference:10.2f}x  {target:>6}  {peak:8.1f}  {size}")
        if baseline is not None:
            print(f"csv against {args.baseline}'s writer: {best['main csv'][0] / best['csv'][0]:.2f} times less CPU "
                  f"({best['main csv'][0]:.2f} s -> {best['csv'][0]:.2f} s)")
        if args.long_steps:
            stop = repr(args.long_steps * args.stop_time / steps)
            command = table["parquet"][0][:-2] + ["--out", str(folder / "long.parquet")]
            command[command.index("--stop-time") + 1] = stop
            cpu, peak = child(command, ROOT)
            size = (folder / "long.parquet").stat().st_size / 1e9
            print(f"parquet, {args.long_steps:.0e} steps: {cpu:.1f} s CPU, peak {peak:.1f} MiB against "
                  f"{best['parquet'][1]:.1f} MiB at {steps:.0e} steps ({peak / best['parquet'][1]:.2f}x), "
                  f"file {size:.2f} GB")


if __name__ == "__main__":
    main()
