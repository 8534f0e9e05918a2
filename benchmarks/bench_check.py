"""What `auv-cosim check` and edits cost: check of a native and of a pythonfmu controller over the default matrix,
and what editing a system and its pre-run checks add to a run.

    python benchmarks/bench_check.py [--fmus fmus] [--workers N] [--stop-time T] [--repeats R]

check: wall time of `auv-cosim check` (the command, in a child process, as the CI recipe runs it, with --junit and
--out: Dask start-up, the edited archives, 15 runs plus the determinism repeat, the FMU self-checks, the worst run
again for the summary's plot, JUnit and summary) of the native StaSmc (fmus/native/StaSmc.fmu, the diving plane)
and of the pythonfmu template docs/templates/pythonfmu/controller.py (the steering plane, built here), side by
side, each with the CPU seconds it took (the command and its Dask workers: on an idle 2-core machine the wall
time is about half of it plus what runs serially) and the machine's 1-minute load average before and after it
(the machine is shared: the wall time grows with the load, the CPU time much less).
Targets (issue 21): native within 60 s, pythonfmu within 3 min, on this 2-core machine.

edits: auv_cosim.ssp_format.edits.edit_system of auv-fast2-sta-fins (native) with the template in place of the steering
controller and two --set, the fastest of R runs, against the wall time of a 100 s run of the unedited system
(auv_cosim.master.simulate), side by side. Target: the edits add under 0.5 s to a run.
"""
import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TEMPLATE = ROOT / "docs" / "templates" / "pythonfmu" / "controller.py"


def _template_fmu(folder):
    from pythonfmu import FmuBuilder

    script = Path(folder) / "controller.py"
    script.write_text(TEMPLATE.read_text())
    return Path(FmuBuilder.build_FMU(script, dest=folder, needsExecutionTool=False))


def _check_wall(fmu, plane, fmus, workers, stop_time, folder, waive=()):
    command = [sys.executable, "-m", "auv_cosim.cli", "check", str(fmu), "--plane", plane, "--fmus", str(fmus),
               "--junit", str(Path(folder) / f"{Path(fmu).stem}.xml"), "--out", str(Path(folder) / Path(fmu).stem)]
    command += ["--workers", str(workers)] if workers else []
    command += ["--stop-time", str(stop_time)] if stop_time else []
    for name in waive:
        command += ["--waive", name]
    load = os.getloadavg()[0]
    cpu = _children_cpu()
    began = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - began
    return (wall, _children_cpu() - cpu, result.returncode, (result.stdout.strip().splitlines() or [""])[-1],
            (load, os.getloadavg()[0]))


def _children_cpu():
    """CPU seconds (user + sys) of the finished child processes and theirs (the command, its Dask nanny and workers)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _edit_overhead(fmus, fmu, repeats, folder):
    from auv_cosim.master import simulate
    from auv_cosim.ssp_format.edits import Edits, edit_system

    source = Path(fmus) / "native" / "auv-fast2-sta-fins.ssp"
    edits = Edits(replace={"steering": fmu}, set={"steering.Ki": 0.4, "plant.uncertainty": 0.1})
    walls = []
    for k in range(repeats):
        began = time.perf_counter()
        edit_system(source, edits, Path(folder) / f"edited-{k}.ssp")
        walls.append(time.perf_counter() - began)
    began = time.perf_counter()
    simulate(source)
    return min(walls), time.perf_counter() - began


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus")
    parser.add_argument("--workers", type=int, help="check's --workers (default: its own, the cores)")
    parser.add_argument("--stop-time", type=float, help="check's --stop-time (default: the systems' 100 s)")
    parser.add_argument("--repeats", type=int, default=5, help="runs of edit_system, the fastest counted")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="auvcosim_bench_check_") as folder:
        template = _template_fmu(folder)
        native = _check_wall(args.fmus / "native" / "StaSmc.fmu", "diving", args.fmus, args.workers, args.stop_time,
                             folder)
        python = _check_wall(template, "steering", args.fmus, args.workers, args.stop_time, folder,
                             ("validate_fmu", "calling_sequence"))
        edit, run = _edit_overhead(args.fmus, template, args.repeats, folder)
    print(f"{'check of':24s} {'wall [s]':>9s} {'CPU [s]':>8s} {'target [s]':>10s} {'exit':>4s} "
          f"{'load before/after':>17s}  last line")
    for label, (wall, cpu, code, line, load), target in (("native StaSmc (diving)", native, 60.0),
                                                         ("pythonfmu template", python, 180.0)):
        print(f"{label:24s} {wall:9.1f} {cpu:8.1f} {target:10.0f} {code:4d} {load[0]:8.1f}/{load[1]:<8.1f}  {line}")
    print(f"edits + pre-run checks: {edit:.3f} s (target < 0.5 s) beside a 100 s run of auv-fast2-sta-fins: "
          f"{run:.2f} s ({edit / run:.1%} of it)")


if __name__ == "__main__":
    main()
