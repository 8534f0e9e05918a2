"""Cost per step of a system FMU run by fmpy.simulate_fmu, against ``auv-cosim run`` on the same system.

    python benchmarks/bench_system_fmu.py [--fmus DIR] [--systems NAME ...] [--seconds S ...] [--repeats R]

Each run is a fresh child process; its cost per step is (wall(T) - wall(T/5)) /
(steps(T) - steps(T/5)), which removes start-up, loading and initialisation alike;
each wall time is the fastest of --repeats runs (the machine may be shared). Runs:
  auv-cosim run          the command line, writing the CSV (the baseline);
  simulate()             the master in memory;
  fmpy, interval = h     fmpy.simulate_fmu(<system>.fmu, output_interval=h): one doStep of
                         one inner step per system step, every output recorded by fmpy;
  fmpy, interval = k h   one doStep of k inner steps per recorded row (k = 10, 100).
  fmpy default           no output_interval: fmpy's DefaultExperiment step doubled to <= 1000 rows.

Targets: fmpy at interval h within 1.2x of auv-cosim run; coarser intervals cheaper than that.
The system FMUs are <fmus>/<system>.fmu (auv-cosim build writes them).
"""
import argparse
import json
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SYSTEMS = {"benchmark-fast-sta": 8.0, "auv-fast2-sta": 40.0}  # name -> simulated seconds


def _child(kind, fmus, system, stop, interval):
    """Code for a child process that runs once and prints its wall time."""
    if kind == "cli":
        return None
    if kind == "simulate":
        body = f"from auv_cosim.master import simulate\nsimulate({str(fmus / (system + '.ssp'))!r}, stop_time={stop!r})"
    else:
        body = (f"import fmpy\nfmpy.simulate_fmu({str(fmus / (system + '.fmu'))!r}, stop_time={stop!r}, "
                f"output_interval={interval!r})")
    return f"import time\nstart = time.perf_counter()\n{body}\nprint(time.perf_counter() - start)"


def _wall(kind, fmus, system, stop, interval, repeats, scratch):
    best = float("inf")
    for _ in range(repeats):
        if kind == "cli":
            start = time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "run", system, "--fmus", str(fmus),
                                   "--stop-time", repr(stop), "--out", str(scratch / "run.csv")],
                                  capture_output=True, text=True)
            wall = time.perf_counter() - start
        else:
            done = subprocess.run([sys.executable, "-c", _child(kind, fmus, system, stop, interval)],
                                  capture_output=True, text=True)
            wall = float(done.stdout.split()[-1]) if done.returncode == 0 else None
        if done.returncode != 0:
            raise RuntimeError(f"{kind} on {system} failed: {done.stderr.strip()[-500:]}")
        best = min(best, wall)
    return best


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus")
    parser.add_argument("--systems", nargs="+", default=list(DEFAULT_SYSTEMS))
    parser.add_argument("--seconds", nargs="+", type=float, help="simulated seconds per system")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    seconds = args.seconds or [DEFAULT_SYSTEMS.get(s, 10.0) for s in args.systems]
    with tempfile.TemporaryDirectory() as scratch:
        for system, stop in zip(args.systems, seconds):
            with zipfile.ZipFile(args.fmus / f"{system}.fmu") as fmu:
                h = json.loads(fmu.read("resources/system.json"))["step_size"]
            steps = round(stop / h)
            short = stop / 5
            runs = [("auv-cosim run (CSV)", "cli", None), ("simulate() in memory", "simulate", None),
                    ("fmpy, interval = h", "fmpy", h), ("fmpy, interval = 10 h", "fmpy", 10 * h),
                    ("fmpy, interval = 100 h", "fmpy", 100 * h), ("fmpy default interval", "fmpy", None)]
            print(f"\n{system}: {stop} s at h = {h} s ({steps} steps), cost per step from {short} s and {stop} s")
            baseline = None
            for label, kind, interval in runs:
                long_wall = _wall(kind, args.fmus, system, stop, interval, args.repeats, Path(scratch))
                short_wall = _wall(kind, args.fmus, system, short, interval, args.repeats, Path(scratch))
                per_step = (long_wall - short_wall) / (steps - round(short / h)) * 1e6
                baseline = per_step if baseline is None else baseline
                print(f"  {label:<24} {per_step:8.2f} us/step   {per_step / baseline:5.2f} x auv-cosim run   "
                      f"(wall {long_wall:.2f} s)")


if __name__ == "__main__":
    main()
