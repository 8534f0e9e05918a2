"""Cost per step of the native system FMU (<fmus>/native-system/<system>.fmu, C, no Python inside) against
``auv-cosim run --native`` on the same system, and the size of each kind of system file.

    python benchmarks/bench_native_system_fmu.py [--fmus DIR] [--systems NAME ...] [--repeats R] [--no-fmpy]

Each run is a fresh child process; its cost per step is (wall(T) - wall(T/5)) / (steps(T) - steps(T/5)), which
removes start-up, loading and initialisation alike; each wall time is the fastest of --repeats runs (the machine
may be shared: read the ratios, measured side by side, not the absolute numbers). Runs:
  auv-cosim run --native   the command line on <fmus>/native/<system>.ssp, writing every output at every step
                           to a CSV (the baseline);
  simulate() in memory     the master on the same archive, no file;
  C host, interval = h     benchmarks/step_host.c (plain C, no Python in the process) running the native system
                           FMU: one doStep of one inner step per system step and every output read into memory
                           after it, timed over the stepping loop only (no start-up to remove);
  C host, interval = 100 h one doStep of 100 inner steps, then every output read;
  fmpy, interval = h / 100 h   fmpy.simulate_fmu with that output_interval (fmpy's own Python loop and recorder
                           cost about 20 us a row whatever the FMU).
Target: the native system FMU in the C host at interval h within 1.2x of auv-cosim run --native.
"""
import argparse
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import fmpy

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SYSTEMS = {"benchmark-fast-sta": 8.0, "auv-fast2-sta": 40.0, "auv-fast2-mixed": 40.0,
                   "npsauv-gm-ude": 40.0}  # name -> simulated seconds
STEP_HOST = Path(__file__).with_name("step_host.c")


def compile_host(folder):
    host = Path(folder) / "step_host"
    headers = ROOT / "auv_cosim" / "fmi" / "c"
    subprocess.run(["gcc", "-std=c99", "-O2", "-I", str(headers), "-o", str(host), str(STEP_HOST), "-ldl"], check=True)
    return host


def _timed(command, **options):
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, **options)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{command[:3]} failed: {done.stderr.strip()[-500:]}")
    return wall, done.stdout


class Runs:
    """The runs of one system, each returning its wall time [s] for a stop time."""

    def __init__(self, fmus, system, scratch, host):
        self.fmus, self.system, self.scratch, self.host = fmus, system, Path(scratch), host
        self.fmu = fmus / "native-system" / f"{system}.fmu"
        self.md = fmpy.read_model_description(str(self.fmu))
        self.h = float(self.md.defaultExperiment.stepSize)
        self.unzipped = fmpy.extract(str(self.fmu), unzipdir=str(self.scratch / system))

    def cli(self, stop, every):
        return _timed([sys.executable, "-m", "auv_cosim.cli", "run", self.system, "--native", "--fmus", str(self.fmus),
                       "--stop-time", repr(stop), "--out", str(self.scratch / "run.csv")])[0]

    def simulate(self, stop, every):
        code = (f"import time\nfrom auv_cosim.master import simulate\nstart = time.perf_counter()\n"
                f"simulate({str(self.fmus / 'native' / (self.system + '.ssp'))!r}, stop_time={stop!r})\n"
                "print(time.perf_counter() - start)")
        return float(_timed([sys.executable, "-c", code])[1].split()[-1])

    def c_host(self, stop, every):
        """The cost per system step [us] (not a wall time): step_host times its stepping loop itself."""
        outputs = sum(v.causality == "output" for v in self.md.modelVariables)
        printed = _timed([str(self.host), self.unzipped, self.md.coSimulation.modelIdentifier, self.md.guid,
                          repr(self.h), str(round(stop / self.h)), str(every), str(outputs)])[1]
        return float(printed.split()[0])

    def fmpy(self, stop, every):
        code = (f"import time, fmpy\nstart = time.perf_counter()\nfmpy.simulate_fmu({str(self.fmu)!r}, "
                f"stop_time={stop!r}, output_interval={every * self.h!r})\nprint(time.perf_counter() - start)")
        return float(_timed([sys.executable, "-c", code])[1].split()[-1])


def _best(run, stop, every, repeats):
    return min(run(stop, every) for _ in range(repeats))


def sizes(fmus, system):
    """[(kind, path, bytes)] of every file a system comes as."""
    kinds = [("SSP archive (pythonfmu FMUs)", fmus / f"{system}.ssp"),
             ("SSP archive (native FMUs)", fmus / "native" / f"{system}.ssp"),
             ("system FMU (pythonfmu, pythonfmu FMUs inside)", fmus / f"{system}.fmu"),
             ("system FMU (pythonfmu, native FMUs inside)", fmus / "native" / f"{system}.fmu"),
             ("native system FMU (C, native FMUs inside)", fmus / "native-system" / f"{system}.fmu")]
    return [(kind, path, path.stat().st_size) for kind, path in kinds if path.is_file()]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus")
    parser.add_argument("--systems", nargs="+", default=list(DEFAULT_SYSTEMS))
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--no-fmpy", action="store_true", help="leave out the fmpy runs")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        host = compile_host(scratch)
        for system in args.systems:
            stop = DEFAULT_SYSTEMS.get(system, 10.0)
            runs = Runs(args.fmus, system, scratch, host)
            steps, short = round(stop / runs.h), stop / 5
            plan = [("auv-cosim run --native (CSV)", runs.cli, 1), ("simulate() in memory", runs.simulate, 1),
                    ("C host, interval = h", runs.c_host, 1), ("C host, interval = 100 h", runs.c_host, 100)]
            if not args.no_fmpy:
                plan += [("fmpy, interval = h", runs.fmpy, 1), ("fmpy, interval = 100 h", runs.fmpy, 100)]
            print(f"\n{system}: {stop} s at h = {runs.h} s ({steps} steps), cost per step from {short} s and {stop} s")
            baseline = None
            for label, run, every in plan:
                if run == runs.c_host:
                    long_wall, per_step = None, _best(run, stop, every, args.repeats)
                else:
                    long_wall, short_wall = _best(run, stop, every, args.repeats), _best(run, short, every, args.repeats)
                    per_step = (long_wall - short_wall) / (steps - round(short / runs.h)) * 1e6
                baseline = per_step if baseline is None else baseline
                wall = "" if long_wall is None else f"   (wall {long_wall:.2f} s)"
                print(f"  {label:<30} {per_step:8.3f} us/step   {per_step / baseline:5.2f} x auv-cosim run --native"
                      f"{wall}")
            print("  files:")
            for kind, path, size in sizes(args.fmus, system):
                with zipfile.ZipFile(path) as archive:
                    unpacked = sum(info.file_size for info in archive.infolist())
                print(f"    {kind:<48} {size / 1024:9.1f} KiB ({unpacked / 1024:9.1f} KiB unpacked)  "
                      f"{path.relative_to(args.fmus)}")


if __name__ == "__main__":
    main()
