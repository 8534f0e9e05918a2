"""`auv-cosim report`: re-run the paper's simulations, write figures, metrics and verdicts.

One module per job:
- plan: which runs (the paper's controllers and currents, readings, the FULL and QUICK modes);
- run: executing them in a process pool through auv_cosim.master and reducing each table to metrics;
- judge: the paper's claims, the rules and thresholds that test them, the verdicts;
- render: report.md, metrics.csv and the README section;
- figures: the matplotlib figures;
- fins: the section "On a vehicle with real fins" (the -fins systems beside the paper: runs, targets, claims, figure);
- nonlinear: the section "Linear design on the nonlinear vehicle" (the npsauv systems: runs, depth offset, figure);
- robustness: the section "Robustness: the probability of meeting the spec" (a Monte Carlo sweep of -fins systems);
- sensors: the section "With real sensors at 20 Hz" (the -sensors systems beside their noise-free twins).
"""
import os
import shutil
import tempfile
import time
from pathlib import Path

from auv_cosim.master.errors import NotBuilt, OutputError
from auv_cosim.master.recorders import check_out_folder, record_written, refuse_foreign
from auv_cosim.study.report.figures import write_figures
from auv_cosim.study.report.fins import fins_section, run_fins, write_fins_csv, write_fins_figure
from auv_cosim.study.report.judge import (CLAIMS, PRECISE, better, converged, deteriorates, evaluate, imprecise,
                                          precise, settings)
from auv_cosim.study.report.nonlinear import nonlinear_section, run_nonlinear, write_nonlinear_csv, \
    write_nonlinear_figure
from auv_cosim.study.report.plan import FULL, QUICK, Run, plan_runs, reference_amplitudes
from auv_cosim.study.report.render import (README_BEGIN, README_END, metric_rows, readme_markers, readme_section,
                                           update_readme, write_csv, write_report_md)
from auv_cosim.study.report.robustness import robustness_section, run_robustness, write_robustness_csv
from auv_cosim.study.report.run import Results, engine_context, execute, run_all, write_variant_archive
from auv_cosim.study.report.sensors import run_sensors, sensors_section, write_sensors_csv, write_sensors_figure

REPORT_FILES = ("report.md", "metrics.csv", "readme-section.md", "summary.png")  # checked before the simulations


def report(out, quick=False, jobs=None, fmus_dir="fmus", progress=True, readme=None):
    """Run every simulation of the report and write its files into out (and the section of the markdown file
    readme between its report markers, if given); returns the paths written.

    The files are written into a new folder inside out first, then moved into out: a file of the same name that
    is there and that auv-cosim did not write (auv_cosim.master.recorders.refuse_foreign: not in out's list of
    written files) is refused, OutputError naming it, before anything is moved (the new report stays in that
    folder); the names of REPORT_FILES are checked before the simulations too. Nothing else in out is touched."""
    began = time.perf_counter()
    if jobs is None:
        jobs = os.cpu_count() or 1
    if jobs < 1:
        raise ValueError(f"--jobs {jobs}: need at least one process")
    if readme is not None:
        readme_markers(readme)  # fail before the simulations, not after
    mode = QUICK if quick else FULL
    out = Path(out)
    check_out_folder(out)  # before the simulations
    refuse_foreign(out, REPORT_FILES)
    if not Path(fmus_dir).is_dir():
        raise NotBuilt(f"FMU folder {fmus_dir}", Path(fmus_dir))  # before a cluster starts
    with engine_context(None, jobs) as engine:  # one cluster for every section: its workers start once
        results = Results(mode, run_all(plan_runs(mode), fmus_dir, jobs, progress, engine))
        fins = run_fins(mode, fmus_dir, jobs, engine)
        nonlinear = run_nonlinear(mode, fmus_dir, jobs, engine)
        robustness = run_robustness(mode, fmus_dir, jobs, engine=engine)
        sensors = run_sensors(mode, fmus_dir, jobs, engine)
    all_settings = settings(mode)
    verdicts = [(claim, evaluate(claim, results, all_settings)) for claim in CLAIMS]
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".auv-cosim-report-", dir=out))
    try:
        write_figures(results, stage)
        write_csv(metric_rows(results), stage / "metrics.csv")
        write_fins_figure(fins, stage)
        write_fins_csv(fins, stage)
        write_nonlinear_figure(nonlinear, stage)
        write_nonlinear_csv(nonlinear, stage)
        write_robustness_csv(robustness, stage)
        write_sensors_csv(sensors, stage)
        write_sensors_figure(sensors, stage)
        wall = time.perf_counter() - began
        write_report_md(results, verdicts, stage, wall, jobs, fins_section(fins) + nonlinear_section(nonlinear)
                        + robustness_section(robustness, mode.name) + sensors_section(sensors))
        (stage / "readme-section.md").write_text(readme_section(verdicts, all_settings, mode, out / "summary.png",
                                                                out))
        paths = _move_in(stage, out)
    except OutputError:
        raise  # a file auv-cosim did not write is in the way: the new report stays in stage, named in the message
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    if readme is not None:
        paths.append(update_readme(readme, verdicts, all_settings, mode, out / "summary.png"))
    return paths, wall


def _move_in(stage, out):
    """Move every file of stage into out, at the same relative paths, once none of them would replace a file that
    auv-cosim did not write; list them as written; returns their paths in out."""
    names = sorted(path.relative_to(stage).as_posix() for path in stage.rglob("*") if path.is_file())
    refuse_foreign(out, names, kept=stage)
    paths = []
    for name in names:
        target = out / name
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage / name, target)  # replaces a link itself, never the file it points to
        paths.append(target)
    record_written(out, paths)
    shutil.rmtree(stage, ignore_errors=True)
    return paths


def report_cli(args):
    """`auv-cosim report`: write the report into args.out; print what was written and the wall time."""
    paths, wall = report(args.out, quick=args.quick, jobs=args.jobs, fmus_dir=args.fmus, readme=args.readme)
    print(f"report ({'quick' if args.quick else 'full'}): {len(paths)} files in {args.out} in {wall:.0f} s wall")
    if args.readme is not None:
        print(f"rewrote the section between {README_BEGIN} and {README_END} of {args.readme}")


__all__ = ["CLAIMS", "FULL", "PRECISE", "QUICK", "README_BEGIN", "README_END", "Results", "Run", "better",
           "converged", "deteriorates", "evaluate", "execute", "imprecise", "plan_runs", "precise",
           "reference_amplitudes", "report", "report_cli", "run_all", "settings", "update_readme",
           "write_variant_archive"]
