"""The ``auv-cosim`` command: build, list, run, export, check, report, design, sweep.

Exit codes: 0 done; 1 a run or build failed (an FMU reported an error, ...);
2 bad input: a command-line error (with the usage), a malformed system file, or a design
specification that is malformed, or does not fit the fins under --strict (auv_cosim.design.errors.DesignError), a
sweep specification that does not fit the system (auv_cosim.study.sweep.SweepError), an output
path `run` must not write (a folder, its input, too long a name, more than the free disk);
130 interrupted (SIGINT); `run` also stops cleanly on SIGTERM (143) and SIGHUP (129), 128 + the signal.
"""
import argparse
import contextlib
import math
import os
import signal
import sys
import time
from pathlib import Path


def _number(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _positive(text):
    value = _number(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return value


def _count(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


SCHEDULER_PROBE = 5.0  # s for a --scheduler address to accept a TCP connection


def _scheduler(address):
    """A --scheduler address at which something accepts TCP connections within SCHEDULER_PROBE (a tcp://
    address; others are left to Dask), probed before the sweep's imports and checks."""
    import socket
    import urllib.parse

    parsed = urllib.parse.urlsplit(address if "://" in address else f"tcp://{address}")
    if parsed.scheme != "tcp":
        return address
    try:
        host, port = parsed.hostname, parsed.port or 8786
        socket.create_connection((host, port), timeout=SCHEDULER_PROBE).close()
    except (OSError, ValueError) as error:
        why = getattr(error, "strerror", None) or str(error) or type(error).__name__
        raise argparse.ArgumentTypeError(f"{address}: no scheduler answers at {host}:{port} within "
                                         f"{SCHEDULER_PROBE:g} s ({why})") from None
    return address


def _build(args):
    from auv_cosim.builder.fmi3 import build_fmi3
    from auv_cosim.builder.fmus import build_all
    from auv_cosim.builder.native import build_native
    from auv_cosim.builder.native_system_fmus import NATIVE_SYSTEM_FOLDER, build_native_system_fmus
    from auv_cosim.builder.system_fmus import build_system_fmus
    from auv_cosim.ssp.osp import write_osp_configs
    from auv_cosim.ssp.writer import write_archives

    for path in build_all(args.out):
        print(path)
    for path in write_archives(args.out):
        print(path)
    for path in build_system_fmus(args.out):  # each system also as one FMU, beside its .ssp
        print(path)
    for path in build_native(args.out / "native", args.out):  # the native FMUs and their systems
        print(path)
    native_systems = build_system_fmus(args.out / "native")  # each native system as one FMU too
    for path in native_systems:
        print(path)
    for path in build_native_system_fmus(args.out / "native", args.out / NATIVE_SYSTEM_FOLDER,
                                         [path.stem for path in native_systems]):  # ... and in C, no Python inside
        print(path)
    for folder in (args.out, args.out / "native"):  # OSP's configuration beside each .ssp (ssp/osp.py)
        for path in write_osp_configs(folder):
            print(path)
    for path in build_fmi3(args.out / "fmi3", systems_from=args.out / "native"):  # FMI 3.0 FMUs and systems
        print(path)


def _list(args):
    from auv_cosim.ssp.scenarios import SYSTEMS
    from auv_cosim.ssp.writer import list_systems

    for name, text in list_systems():
        print(f"{name:28s} {text}")
    for problem in SYSTEMS.problems.values():  # systems a bad table entry leaves out, one line each
        print(f"auv-cosim list: left out {problem}", file=sys.stderr)


def _edit_options(command):
    """The options that edit a system before it runs (auv_cosim.ssp_format.edits)."""
    command.add_argument("--replace", action="append", default=[], metavar="COMPONENT=PATH.fmu",
                         help="run the component on this FMU instead (repeatable); connectors matched by name or --map")
    command.add_argument("--map", action="append", default=[], metavar="COMPONENT.CONNECTOR=VARIABLE",
                         help="the replacing FMU's variable that plays this connector or bound parameter; for an "
                              "--insert NAME: NAME.in=VARIABLE, NAME.out=VARIABLE (repeatable)")
    command.add_argument("--strict", action="store_true", help="refuse a replacing FMU that lacks a connected "
                         "input instead of dropping the connection")
    command.add_argument("--set", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                         help="start value of a parameter, or of an input no connection feeds, type- and range-checked "
                              "(repeatable)")
    command.add_argument("--insert", action="append", default=[], metavar="NAME=PATH.fmu@START.CONNECTOR:END.CONNECTOR",
                         help="put this FMU on the connection START -> END, through its input and output "
                              "(repeatable)")
    command.add_argument("--step-of", action="append", default=[], metavar="COMPONENT=SECONDS",
                         help="the component's own communication step, a whole multiple of the system's step: it "
                              "steps once per period, its outputs held in between (repeatable)")


def _edits(args):
    from auv_cosim.ssp_format.edits import Edits

    return Edits.from_arguments(replace=args.replace, map=args.map, set=args.set, insert=args.insert,
                                strict=args.strict, step_of=args.step_of)


def _edited(args, source, folder):
    """The system file to run: source, or its edited copy in folder (the notes printed to stderr)."""
    from auv_cosim.ssp_format.edits import edit_system

    edits = _edits(args)
    if not edits:
        return source
    result = edit_system(source, edits, Path(folder) / f"{source.stem}-edited.ssp")
    for note in result.notes:
        print(f"auv-cosim {args.command}: note: {note}", file=sys.stderr)
    return result.path


def _run(args):
    """`auv-cosim run`: stream the results to the CSV or Parquet file (and draw the PNG), print a one-line
    summary.

    Both output paths are checked before the run (auv_cosim.master.recorders.check_output); a stop signal
    (SIGINT, SIGTERM, SIGHUP) is acted on at the master's check points and here before the plot. With edits
    the system is edited (every edit checked) into a temporary archive first. The plotting module (and the
    scenario table it reads) is loaded only for --plot.
    """
    import tempfile

    with tempfile.TemporaryDirectory(prefix="auvcosim_run_") as folder:
        _run_system(args, folder)


def _run_system(args, folder):
    from auv_cosim.master import resolve_system, simulate_to_csv
    from auv_cosim.master.recorders import check_output
    from auv_cosim.stop_signals import StopRequests

    with StopRequests() as stops:
        stops.check("while starting")
        path = _edited(args, resolve_system(args.system, args.fmus), folder)
        name = path.stem
        out = args.out or Path("results") / f"{name}.{args.format}"
        layout = None
        if args.plot:
            from auv_cosim.plotting import check_plot_path, read_layout

            check_output(args.plot, [path, out], "plot")
            check_plot_path(args.plot)
            layout = read_layout(path)  # the archive's plot description, or the default
        stops.check("while reading the system file")
        began = time.perf_counter()
        rows, last_time, table = simulate_to_csv(path, out, stop_time=args.stop_time, step=args.step,
                                                 coupling=args.coupling, fmus_dir=args.fmus, progress=True,
                                                 keep=layout.columns_for if layout else None, outputs=args.outputs,
                                                 output_interval=args.output_interval, file_format=args.format)
        wall = time.perf_counter() - began
        written = [str(out)]
        if args.plot:
            from auv_cosim.plotting import plot

            stops.check(f"before the plot; the {rows} rows up to t = {last_time!r} are in {out}")
            written.append(str(plot(table, args.plot, f"{name} ({args.coupling})", layout)))
        done = f"{rows - 1} steps" if args.output_interval is None else f"{rows} rows every {args.output_interval:g} s"
        print(f"{name}: {done} ({args.coupling}) to t = {last_time:g} s in {wall:.2f} s wall; "
              f"wrote {', '.join(written)}")


def _export(args):
    """`auv-cosim export`: the system with its edits as a new .ssp (and with --fmu as one system FMU beside it)."""
    from auv_cosim.builder.system_fmus import build_system_fmus
    from auv_cosim.master import resolve_system
    from auv_cosim.ssp_format.edits import edit_system
    from auv_cosim.ssp_format.reader import SspError

    source = resolve_system(args.system, args.fmus)
    out = args.out
    if out.suffix != ".ssp" or out.is_dir():
        raise SspError(f"--out {out} must name an .ssp file")
    if out.exists() and out.resolve() == source.resolve():
        raise SspError(f"--out {out} is the system file itself")
    result = edit_system(source, _edits(args), out)
    for note in result.notes:
        print(f"auv-cosim export: note: {note}", file=sys.stderr)
    print(result.path)
    if args.fmu:
        for path in build_system_fmus(out.parent, [out.stem], out.parent):
            print(path)


def _check(args):
    """`auv-cosim check`: exit 0 when every verdict passes, 1 when one fails (2 for bad input, from _handle)."""
    from auv_cosim.study.check import check_cli

    return check_cli(args)


def _check_parser(commands):
    check = commands.add_parser("check", help="judge a controller FMU on the scenario matrix (for CI: JUnit, "
                                "summary, exit code)")
    check.add_argument("fmu", help="the controller FMU (FMI 2.0 co-simulation)")
    check.add_argument("--plane", choices=("steering", "diving"), required=True, help="the plane it controls")
    check.add_argument("--scenarios", action="append", default=[], metavar="NAME,...",
                       help="scenarios by name or pattern, e.g. 'fast2-*' (default: all 15, auv_cosim.study.check)")
    check.add_argument("--stop-time", type=_positive, help="stop time [s] of every run (default: the systems' 100 s)")
    check.add_argument("--map", action="append", default=[], metavar="CONNECTOR=VARIABLE",
                       help="the FMU's variable that plays a controller connector (x1, x_r3, u, ...) (repeatable)")
    check.add_argument("--set", action="append", default=[], metavar="VARIABLE=VALUE",
                       help="start value of one of the FMU's parameters, or of an input of it that no connection feeds, "
                            "type- and range-checked (repeatable)")
    check.add_argument("--limit", action="append", default=[], metavar="CRITERION=VALUE",
                       help="another limit for a criterion (tracking_rms, u_max, time_on_stop, u_variation, settling)")
    check.add_argument("--junit", type=Path, help="write JUnit XML: one testcase per scenario and criterion")
    check.add_argument("--out", type=Path, help="write summary.md and worst.png into this folder")
    check.add_argument("--against", metavar="CONTROLLER", help="a shipped controller (signdo, ude, sta, lqi) whose "
                       "numbers go beside the FMU's in the summary")
    check.add_argument("--waive", action="append", default=[], metavar="SELF_CHECK",
                       help="report a failing self-check (validate_fmu, calling_sequence, state_restore, deterministic) "
                            "without failing the check (repeatable)")
    check.add_argument("--workers", type=_count, help="local worker processes (default: number of cores)")
    check.add_argument("--fmus", type=Path, default=Path("fmus"), help="where built systems live (default: fmus); "
                       "check runs the native systems of <fmus>/native")
    check.set_defaults(handler=_check, native=True)
    return check


def _output_options(command, what):
    """--output-interval, --outputs and --format of a command writing results files (what: which files)."""
    command.add_argument("--output-interval", type=_positive, metavar="SECONDS",
                         help=f"seconds between the rows of {what}, a whole multiple of the step: rows at start + m "
                              "interval and the last at the stop time, as fmpy writes them (default: every step)")
    command.add_argument("--outputs", nargs="+", metavar="PATTERN",
                         help=f"the columns of {what}: component.variable names or fnmatch globs ('plant.*', "
                              "'*.u'); time is always written (default: every Real output)")
    command.add_argument("--format", default="csv",  # checked by auv_cosim.master.recorders.recorder_for
                         help=f"{what}: csv (the shortest text that reads back to each double) or parquet (float64 "
                              "columns, the system, step and version as metadata); default: csv")


def _report(args):
    from auv_cosim.study.report import report_cli

    report_cli(args)


def _sweep(args):
    """`auv-cosim sweep`: a bad specification (auv_cosim.study.sweep.SweepError) exits 2 before any worker starts;
    1 when, with --spec, a run is out of spec (the same rule as a check: 0 all pass, 1 a criterion fails). With
    edits every system is edited first, into <out>/systems/ (kept: a resumed sweep runs the same files)."""
    from auv_cosim.master import resolve_system
    from auv_cosim.master.recorders import check_out_folder, record_written, refuse_foreign
    from auv_cosim.study.sweep import sweep_cli

    if _edits(args):
        sources = [resolve_system(system, args.fmus) for system in args.system]
        edited = [f"systems/{source.stem}-edited.ssp" for source in sources]  # as _edited names them
        check_out_folder(args.out)
        refuse_foreign(args.out, edited)
        args.system = [str(_edited(args, source, args.out / "systems")) for source in sources]
        record_written(args.out, [args.out / name for name in edited])
    return sweep_cli(args)


def _sweep_parser(commands):
    sweep = commands.add_parser("sweep", help="Monte Carlo or parameter sweep of systems on Dask workers")
    sweep.add_argument("system", nargs="+", help="systems by name or .ssp path (each gets the same runs)")
    sweep.add_argument("--vary", action="append", default=[], metavar="COMPONENT.PARAMETER=DIST",
                       help="a varied parameter (repeatable); DIST: uniform(a,b), normal(mu,sigma), "
                            "choice(v1,v2,...), grid(a,b,n) or seed (the run's own seed)")
    sweep.add_argument("--sampling", default="factorial", help="factorial (every grid/choice combination, "
                       "--runs times each) or random (--runs runs, every parameter drawn); default factorial")
    sweep.add_argument("--runs", default="1", help="runs (random) or repetitions per combination (factorial); "
                                                   "default 1")
    sweep.add_argument("--seed", default="0", help="root seed of the runs' streams (default 0)")
    sweep.add_argument("--stop-time", type=_number, help="stop time [s] (default: the system's DefaultExperiment)")
    sweep.add_argument("--metrics", action="append", help="a metric of the report's metrics.csv, or "
                       "SCOPE.METRIC (repeatable; default: every one the systems give; none: no metrics)")
    sweep.add_argument("--spec", action="append", default=[], metavar="METRIC<=VALUE",
                       help="a bound a run must meet to be within spec (repeatable; also <, >=, >)")
    sweep.add_argument("--out", type=Path, default=Path("sweep"), help="output folder: results.csv, figures, "
                       "traces/ (default: sweep); the same command again resumes the sweep in it")
    sweep.add_argument("--keep-traces", default="0", metavar="K", help="keep the full CSV of at most K runs")
    _output_options(sweep, "the kept traces")
    sweep.add_argument("--workers", help="local worker processes, one thread each (default: number of cores)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", type=_scheduler, help="run on an existing Dask cluster instead "
                       "(e.g. tcp://host:8786; workers started with 'dask worker ADDRESS --nthreads 1')")
    sweep.add_argument("--chunk", help="runs per task (default: 4 tasks per worker, at most 50 runs each)")
    sweep.add_argument("--yes", action="store_true", help="run a plan of more than 100000 runs (MAX_RUNS of "
                       "auv_cosim.study.sweep.campaign), which is refused otherwise")
    sweep.add_argument("--fmus", type=Path, default=Path("fmus"), help="where built systems live (default: fmus)")
    sweep.add_argument("--native", action="store_true", help="the native (C) FMUs' variant of each system, "
                        "from <fmus>/native (same numbers, no Python inside the FMUs)")
    _edit_options(sweep)
    sweep.set_defaults(handler=_sweep)
    return sweep


DESIGN_OPTIONS = ("plane", "u0", "fin_limit", "fin_rate", "fin_lag", "disturbance", "disturbance_rate", "current",
                  "current_scale", "uncertainty", "reference_rate", "reference_acceleration", "reference_jerk",
                  "poles", "phase_margin", "margin", "integral", "sample_period",
                  "latency", "noise")  # the arguments of auv_cosim.design.rule.specify
# --<channel>-noise-std of each plane: the AuvSensors' <channel>_noise_std (plant_fmu/auv_sensors), on x1, x2, x3
NOISE_CHANNELS = {"steering": (("v", "m/s"), ("r", "rad/s"), ("psi", "rad")),
                  "diving": (("q", "rad/s"), ("theta", "rad"), ("z", "m"))}


# The defaults (no current, no uncertainty) give the observers nothing to estimate: said after the design.
NOTHING_TO_OBSERVE = ("note: no current (--current or --disturbance) and no --uncertainty: this design is for a "
                      "vehicle without either, so the observers get zero gains (signDO K1, STA K3 and K4) and nothing "
                      "is robust; e.g. --current slow --current-scale 0.1 --uncertainty 0.2 (the paper's slow current "
                      "at a tenth, +-20 % on the vehicle) fits the fins on both planes")


def _design(args):
    """`auv-cosim design`: print the design of a plane and its verdict, write the .ssv with its verdict (a design
    that does not fit too, marked so); with --strict a design that does not fit is a DesignError (one line,
    exit 2) and nothing is written."""
    from auv_cosim.design.errors import DesignError
    from auv_cosim.design.parameter_set import write_parameter_set
    from auv_cosim.design.simulation import simulated_design
    from auv_cosim.design.text import design_lines

    options = {key: value for key, value in vars(args).items()
               if key in DESIGN_OPTIONS and value is not None}
    noise = _noise_option(args)
    if noise is not None:
        options["noise"] = noise
    try:
        design = simulated_design(**options)
    except DesignError as error:  # named as the command line names it: fin_limit = ... -> --fin-limit = ...
        raise DesignError(_as_option(str(error))) from None
    if args.strict and not design.feasible:
        raise DesignError("; ".join(design.problems))
    print("\n".join(design_lines(design)))
    if not (options.get("disturbance") or options.get("current") not in (None, "none") or options.get("uncertainty")):
        print(NOTHING_TO_OBSERVE)
    if args.out:
        verdict = "fits the fins" if design.feasible else "does not fit, marked so in the file"
        print(f"wrote {write_parameter_set(design, args.out)} ({verdict})")


def _noise_option(args):
    """(std on x1, x2, x3) from the --<channel>-noise-std of the plane (None if none given); DesignError for a
    channel of the other plane."""
    from auv_cosim.design.errors import DesignError

    given = {name: getattr(args, f"{name}_noise_std") for channels in NOISE_CHANNELS.values()
             for name, _ in channels if getattr(args, f"{name}_noise_std") is not None}
    own = [name for name, _ in NOISE_CHANNELS[args.plane]]
    other = [name for name in given if name not in own]
    if other:
        raise DesignError(f"--{other[0]}-noise-std = {given[other[0]]!r}: {other[0]} is not measured on the "
                          f"{args.plane} plane (its channels: {', '.join(own)})")
    return tuple(given.get(name, 0.0) for name in own) if given else None


def _as_option(message):
    """A design message that starts with one of DESIGN_OPTIONS, "name = value ...", with the option's name instead."""
    name, separator, rest = message.partition(" = ")
    named = name in DESIGN_OPTIONS or name.endswith("_noise_std")
    return f"--{name.replace('_', '-')} = {rest}" if separator and named else message


def _pole(text):
    try:
        return complex(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number (a complex pole: '(-0.5+0.2j)')") from None


def _design_parser(commands):
    design = commands.add_parser("design", help="design the controllers of a plane within its fins; write a .ssv")
    design.add_argument("--plane", choices=("steering", "diving"), required=True, help="the plane to design")
    numbers = (("--u0", "surge speed [m/s] (default: the NPS AUV II design speed)"),
               ("--fin-limit", "fin deflection limit [rad] (default: the AuvPlant's fin_limit)"),
               ("--fin-rate", "fin rate limit [rad/s] (default: the AuvPlant's fin_rate_limit)"),
               ("--fin-lag", "fin lag time constant [s] (default: the AuvPlant's fin_time_constant)"),
               ("--disturbance-rate", "bound on |d'| [rad/s], with --disturbance"),
               ("--current-scale", "factor on the --current profile (default 1)"),
               ("--uncertainty", "hydrodynamic uncertainty p, the plant anywhere in [-p, p] (default 0)"),
               ("--reference-rate", "bound on the reference's rate [rad/s or m/s] (default: the Reference's "
                                    "'steps_limited' limits of the plane's signal)"),
               ("--reference-acceleration", "bound on its acceleration [rad/s2 or m/s2]"),
               ("--reference-jerk", "bound on its jerk [rad/s3 or m/s3]"),
               ("--phase-margin", "phase margin at the fin input [deg] (default: the rule's, auv_cosim.design.rule)"),
               ("--margin", "margin on every robust gain (default: the rule's)"),
               ("--sample-period", "the controllers' sample period Ts [s], 0 to 10: the phase margin takes in the "
                                   "hold's delay Ts / 2 (default 0, continuous)"),
               ("--latency", "the sensors' latency L [s], 0 to 10: a delay the phase margin takes in (default 0)"))
    for flag, text in numbers:
        design.add_argument(flag, type=_number, help=text)
    for plane, channels in NOISE_CHANNELS.items():
        for name, unit in channels:
            design.add_argument(f"--{name}-noise-std", type=_number, metavar="STD",
                                help=f"{plane}: the std [{unit}] of the white noise on the measured {name}, drawn once "
                                     f"per sample (AuvSensors' {name}_noise_std): the bandwidths are capped so that 2 "
                                     "std of the fin rate it causes stay within the fin rate limit (default 0)")
    source = design.add_mutually_exclusive_group()
    source.add_argument("--disturbance", type=_number, help="bound on the current |d| [rad of fin]")
    source.add_argument("--current", help="a current profile of the OceanCurrent FMU (a paper profile of "
                                          "auv_cosim.plant_fmu.ocean_current.model.PROFILES, or none), scaled by --current-scale")
    design.add_argument("--poles", type=_pole, nargs=2, metavar="POLE",
                        help="the two sliding poles [rad/s] instead of the bandwidth rule, e.g. --poles -0.5 -0.5, "
                             "'(-0.5+0.2j)' '(-0.5-0.2j)' or '(-1e-3)' (in brackets when not a plain number)")
    design.add_argument("--integral", action="store_true",
                        help="integral sliding surface for the three SMCs: sigma gains S_I int (x3 - x_r3), one more "
                             "sliding pole at -w_s (the rule's double pole a triple); writes integral_gain")
    design.add_argument("--out", type=Path, help="write the controllers' parameters and the verdict to this .ssv "
                                                 "(a design that does not fit too, marked so)")
    design.add_argument("--strict", action="store_true", help="refuse a design that does not fit: exit 2 naming "
                                                              "what does not fit, print and write nothing")
    design.set_defaults(handler=_design)
    return design


def parser():
    main = argparse.ArgumentParser(prog="auv-cosim", description=__doc__)
    commands = main.add_subparsers(dest="command", required=True)
    build = commands.add_parser("build", help="build every FMU, every .ssp archive, each system as one FMU, the native FMUs and their "
                                "systems (<out>/native), each native system as one FMU in C (<out>/native-system), OSP's "
                                "configuration beside each archive, and every native component and system as FMI 3.0 FMUs (<out>/fmi3)")
    build.add_argument("--out", type=Path, default=Path("fmus"), help="output folder (default: fmus)")
    build.set_defaults(handler=_build)
    listing = commands.add_parser("list", help="list the systems with a one-line description")
    listing.set_defaults(handler=_list)
    run = commands.add_parser("run", help="co-simulate an .ssp archive or a system by name")
    run.add_argument("system", help="path of an .ssp file, or the name of a system (see 'list')")
    run.add_argument("--stop-time", type=_number, help="stop time [s] (default: the system's DefaultExperiment)")
    run.add_argument("--step", type=_positive, help="communication step [s] (default: the system's step annotation)")
    run.add_argument("--out", type=Path, help="results file (default: results/<system>.csv, or .parquet)")
    _output_options(run, "the results file")
    run.add_argument("--plot", type=Path, help="also write a PNG of the main signals")
    run.add_argument("--coupling", choices=("gauss-seidel", "jacobi"), default="gauss-seidel",
                     help="coupling scheme (default: gauss-seidel)")
    run.add_argument("--fmus", type=Path, default=Path("fmus"), help="where built systems live (default: fmus)")
    run.add_argument("--native", action="store_true", help="the native (C) FMUs' variant of each system, "
                        "from <fmus>/native (same numbers, no Python inside the FMUs)")
    _edit_options(run)
    run.set_defaults(handler=_run)
    report = commands.add_parser("report", help="re-run the paper's simulations; figures, metrics, verdicts")
    report.add_argument("--out", type=Path, default=Path("report"), help="output folder (default: report)")
    report.add_argument("--quick", action="store_true", help="coarse version in under a minute")
    report.add_argument("--jobs", type=_count, help="local Dask worker processes, one thread each (default: number "
                        "of cores)")
    report.add_argument("--fmus", type=Path, default=Path("fmus"), help="where built systems live (default: fmus)")
    report.add_argument("--native", action="store_true", help="the native (C) FMUs' variant of each system, "
                        "from <fmus>/native (same numbers, no Python inside the FMUs)")
    report.add_argument("--readme", type=Path, help="also rewrite the lines between <!-- report:begin --> and "
                        "<!-- report:end --> of this markdown file (summary figure linked relative to it)")
    report.set_defaults(handler=_report)
    export = commands.add_parser("export", help="write a system with edits as a new .ssp (and as one FMU)")
    export.add_argument("system", help="path of an .ssp file, or the name of a system (see 'list')")
    export.add_argument("--out", type=Path, required=True, help="the .ssp to write (its name is the system's)")
    export.add_argument("--fmu", action="store_true", help="also write the system as one FMU, <out>.fmu beside it "
                        "(every FMU of the system must get, set and serialise its state)")
    export.add_argument("--fmus", type=Path, default=Path("fmus"), help="where built systems live (default: fmus)")
    export.add_argument("--native", action="store_true", help="the native (C) FMUs' variant of the system, "
                        "from <fmus>/native")
    _edit_options(export)
    export.set_defaults(handler=_export)
    main.subcommands = {"build": build, "list": listing, "run": run, "report": report, "export": export,
                        "check": _check_parser(commands), "design": _design_parser(commands),
                        "sweep": _sweep_parser(commands)}
    return main


def main(argv=None):
    commands = parser()
    args = commands.parse_args(argv)
    with _stop_requests(args.command):
        try:
            return _handle(commands, args)
        finally:
            _remove_kept_fmus()


def _stop_requests(command):
    """For `run`, the stop signals recorded from here until its message is printed (auv_cosim.stop_signals)."""
    if command != "run":
        return contextlib.nullcontext()
    from auv_cosim.stop_signals import StopRequests

    return StopRequests()


def _remove_kept_fmus():
    """The FMUs the command's runs extracted (auv_cosim.master.extracted), removed while `run`'s stop signals
    are still recorded: once its handlers go, a SIGTERM ends the process before any atexit function."""
    extracted = sys.modules.get("auv_cosim.master.extracted")  # absent: the command ran no system
    if extracted is not None:
        extracted.EXTRACTED.remove()


def _handle(commands, args):
    """Run the command; its exit code, with one line on stderr for any failure."""
    from auv_cosim.design.errors import DesignError
    from auv_cosim.master import UnknownSystem
    from auv_cosim.ssp_format.reader import SspError

    if getattr(args, "native", False):
        args.fmus = args.fmus / "native"  # written by auv-cosim build (auv_cosim.builder.native)
    try:
        code = args.handler(args)  # None: done; 1: done, but a criterion failed (`sweep --spec`)
    except KeyboardInterrupt as error:  # auv_cosim.master.Interrupted says when, and where the rows before are
        print(f"auv-cosim {args.command}: {str(error) or 'interrupted'}", file=sys.stderr)
        return 128 + getattr(error, "signum", signal.SIGINT)
    except UnknownSystem as error:  # a command-line error: the usage, then the message
        if os.environ.get("AUV_COSIM_TRACEBACK"):
            raise
        commands.subcommands[args.command].print_usage(sys.stderr)
        print(f"auv-cosim {args.command}: error: {error}", file=sys.stderr)
        return 2
    except Exception as error:  # one line, never a traceback, for any failure the user can fix
        if os.environ.get("AUV_COSIM_TRACEBACK"):
            raise
        print(f"auv-cosim {args.command}: {error}", file=sys.stderr)
        return 2 if isinstance(error, (SspError, DesignError)) else 1
    return code or 0


if __name__ == "__main__":
    sys.exit(main())
