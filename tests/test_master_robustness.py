"""The master and the command line under failure: FMUs failing mid-run, bad command lines, determinism."""
import os
import re
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from auv_cosim import cli
from auv_cosim.builder.fmus import compile_shim, complete_fmu
from auv_cosim.master import CosimError, simulate
from auv_cosim.ssp.scenarios import SYSTEMS, with_parameters
from auv_cosim.ssp.writer import write_archive
from tests.test_master import A_CHAIN, B_CHAIN, BENCH_WIRES, CURRENT, PLANT, S_BENCH, build_plain_pythonfmu, \
    controller_parameters, ssd, write_ssp

H, STOP = 1e-3, 6.0
FAIL_TIME = 4.6155  # the monitor fails in the step that would pass it: the one from t = 4.615 (third chunk)
FAILING_STEP_START = 4615 * H  # the master's t_n = t0 + n h

MONITOR_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real, String
from pythonfmu.enums import Fmi2Status


class faultcheck_monitor(Fmi2Slave):
    """Passes x to y; the step that would pass fail_time logs an error (fmi2Error) or raises (fmi2Fatal)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x = 0.0
        self.y = 0.0
        self.fail_time = 1e300
        self.fail_with = "error"
        self.register_variable(Real("x", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter, variability="fixed"))
        self.register_variable(String("fail_with", causality=Fmi2Causality.parameter, variability="fixed"))

    def do_step(self, t, h):
        if t + h > self.fail_time:
            if self.fail_with == "fatal":
                raise RuntimeError("monitor: corrupted beyond repair")
            self.log("monitor: x = " + repr(self.x) + " out of bounds", Fmi2Status.error)
            return False
        self.y = self.x
        return True
'''


@pytest.fixture(scope="module")
def monitor_fmu(tmp_path_factory):
    """A third-party FMU that fails on purpose, with the project's status shim (so errors are fmi2Error)."""
    folder = tmp_path_factory.mktemp("monitor")
    path = build_plain_pythonfmu(folder, "faultcheck_monitor", MONITOR_SLAVE, "FaultMonitor")
    complete_fmu(path, compile_shim(folder))
    return path


def monitored_ssp(path, fmu_dir, monitor_fmu, fail_time, fail_with="error"):
    """The benchmark loop (plant, current, UdeSmc) plus a monitor of plant.x1 stepped last."""
    controller = ("controller", "UdeSmc", [("x1", "input"), ("x2", "input"), ("x3", "input"), ("u", "output")],
                  controller_parameters(A_CHAIN, B_CHAIN, S_BENCH))
    monitor = ("monitor", "FaultMonitor", [("x", "input"), ("y", "output")],
               [("fail_time", "Real", fail_time), ("fail_with", "String", fail_with)])
    text = ssd([PLANT, CURRENT, controller, monitor], BENCH_WIRES + [("plant", "x1", "monitor", "x")], 0.0, STOP, H)
    write_ssp(path, text, ["ThirdOrderPlant", "OceanCurrent", "UdeSmc"], fmu_dir)
    with zipfile.ZipFile(path, "a") as archive:
        archive.write(monitor_fmu, "resources/FaultMonitor.fmu")
    return path


@pytest.fixture(scope="module")
def full_run(fmu_dir, monitor_fmu, tmp_path_factory):
    """The monitored system with a monitor that never fails."""
    path = monitored_ssp(tmp_path_factory.mktemp("full") / "full.ssp", fmu_dir, monitor_fmu, 1e300)
    return simulate(path)


@pytest.mark.parametrize("fail_with, status", [("error", "fmi2Error"), ("fatal", "fmi2Fatal")])
def test_an_fmu_failing_mid_run_stops_the_run_and_keeps_the_rows_before(fmu_dir, monitor_fmu, full_run, tmp_path,
                                                                          fail_with, status):
    path = monitored_ssp(tmp_path / "failing.ssp", fmu_dir, monitor_fmu, FAIL_TIME, fail_with)
    with pytest.raises(CosimError) as error:
        simulate(path)
    text = str(error.value)
    assert f"component 'monitor' (FaultMonitor.fmu): fmi2DoStep failed with {status} at t = {FAILING_STEP_START!r}" \
        in text and "\n" not in text
    assert ("out of bounds" if fail_with == "error" else "corrupted beyond repair") in text
    partial = error.value.partial
    rows = 4616  # t_0 .. t_4615: every row complete before the failing step
    assert len(partial) == rows and partial["time"][-1] == FAILING_STEP_START
    for name in full_run.dtype.names:  # the kept rows are those of the run that did not fail, bit for bit
        assert np.array_equal(partial[name], full_run[name][:rows]), name
    # the same through the command line: exit code 1, one line, the CSV holds exactly those rows
    out = tmp_path / "results" / "failing.csv"
    code = cli.main(["run", str(path), "--out", str(out)])
    assert code == 1
    csv = read_csv(out)
    assert len(csv) == rows
    assert all(np.array_equal(csv[name], full_run[name][:rows]) for name in full_run.dtype.names)
    assert sorted(p.name for p in out.parent.iterdir()) == ["failing.csv"]  # no temporary file left
    # the host lives on and runs the next system
    assert len(simulate("benchmark-fast-ude", stop_time=0.01, step=1e-3, fmus_dir=fmu_dir)) == 11


def test_the_command_line_says_where_the_rows_before_a_failure_are(fmu_dir, monitor_fmu, tmp_path, capsys):
    path = monitored_ssp(tmp_path / "failing.ssp", fmu_dir, monitor_fmu, FAIL_TIME)
    out = tmp_path / "failing.csv"
    assert cli.main(["run", str(path), "--out", str(out), "--plot", str(tmp_path / "failing.png")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("auv-cosim run: component 'monitor' (FaultMonitor.fmu)")
    assert f"the 4616 rows up to t = {FAILING_STEP_START!r} are in {out}" in err
    assert not (tmp_path / "failing.png").exists()  # a plot only of a complete run


def test_a_run_failing_before_the_first_row_leaves_an_older_csv_alone(fmu_dir, monitor_fmu, tmp_path, capsys):
    path = monitored_ssp(tmp_path / "early.ssp", fmu_dir, monitor_fmu, 0.0)  # fails in the very first step
    out = tmp_path / "early.csv"
    out.write_text("an earlier run\n")
    assert cli.main(["run", str(path), "--out", str(out)]) == 1
    assert "fmi2DoStep failed with fmi2Error at t = 0.0" in capsys.readouterr().err
    assert read_csv(out).shape == (1,)  # the row after initialisation is kept: it is complete
    bad = tmp_path / "bad.ssp"
    bad.write_text("not a zip")
    out.write_text("an earlier run\n")
    assert cli.main(["run", str(bad), "--out", str(out)]) == 2
    assert out.read_text() == "an earlier run\n"
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


@pytest.mark.parametrize("arguments, message", [
    (["run", "benchmark-medium-sta"], "unknown system 'benchmark-medium-sta'; known systems: auv-fast1-lqi, "),
    (["run", "benchmark-fast-sta", "--stop-time", "soon"], "argument --stop-time: 'soon' is not a number"),
    (["run", "benchmark-fast-sta", "--stop-time", "inf"], "argument --stop-time: 'inf' is not a finite number"),
    (["run", "benchmark-fast-sta", "--step", "nan"], "argument --step: 'nan' is not a finite number"),
    (["run", "benchmark-fast-sta", "--step", "0"], "argument --step: '0' must be positive"),
    (["run", "benchmark-fast-sta", "--coupling", "newton"], "argument --coupling: invalid choice: 'newton'"),
    (["report", "--jobs", "0"], "argument --jobs: '0' must be at least 1"),
    (["simulate"], "argument command: invalid choice: 'simulate'"),
])
def test_command_line_errors_print_the_usage_and_exit_2(fmu_dir, tmp_path, capsys, arguments, message):
    arguments = arguments + (["--fmus", str(fmu_dir), "--out", str(tmp_path / "out.csv")]
                             if arguments[0] == "run" and len(arguments) > 1 else [])
    try:
        code = cli.main(arguments)
    except SystemExit as exit:
        code = exit.code
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("usage: auv-cosim") and message in err
    assert not (tmp_path / "out.csv").exists()


def test_a_malformed_system_file_exits_2_with_one_line_and_writes_nothing(fmu_dir, tmp_path, capsys):
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(fmu_dir / "benchmark-fast-ude.ssp") as original, zipfile.ZipFile(broken, "w") as archive:
        for name in original.namelist():
            data = original.read(name)
            if name == "SystemStructure.ssd":
                assert b'startConnector="d_y"' in data
                data = data.replace(b'startConnector="d_y"', b'startConnector="d_x"')
            archive.writestr(name, data)
    out = tmp_path / "results" / "broken.csv"
    assert cli.main(["run", str(broken), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("auv-cosim run: broken.ssp: connection current.d_x -> plant.d")
    assert not out.parent.exists()


def test_the_same_system_run_twice_writes_identical_csvs(fmu_dir, tmp_path):
    gauss = {"current": {"profile_y": "gauss_markov", "seed": 7}}
    for name in ("auv-fast2-mixed", "gauss"):
        if name == "gauss":
            write_archive(with_parameters(SYSTEMS["benchmark-slow-sta"], gauss, "gauss"), fmu_dir, tmp_path)
            system = tmp_path / "gauss.ssp"
        else:
            system = name
        outputs = []
        for run in (1, 2):
            out = tmp_path / f"{name}-{run}.csv"
            assert cli.main(["run", str(system), "--fmus", str(fmu_dir), "--stop-time", "3", "--out", str(out)]) == 0
            outputs.append(out.read_bytes())
        assert outputs[0] == outputs[1], name
    # the Gauss-Markov current is a random process: another seed gives another run
    write_archive(with_parameters(SYSTEMS["benchmark-slow-sta"], {"current": {**gauss["current"], "seed": 8}},
                                  "gauss8"), fmu_dir, tmp_path)
    seeded = [simulate(tmp_path / f"{name}.ssp", stop_time=3.0)["current.d_y"] for name in ("gauss", "gauss8")]
    assert not np.array_equal(*seeded) and np.std(seeded[0]) > 0.0


# -- process exit -----------------------------------------------------------------------------------
EXIT_RUN = """
import sys
import auv_cosim.master.slaves
from auv_cosim.master import simulate
if sys.argv[2] == "unguarded":
    auv_cosim.master.slaves._guard_pythonfmu_exit = lambda fmu: None
print(len(simulate(sys.argv[1], stop_time=0.002, step=1e-3)))
"""


@pytest.fixture(scope="module")
def poison_delete(tmp_path_factory):
    """tests/c_host/poison_delete.c compiled: makes a use of freed C++ memory a certain crash."""
    out = tmp_path_factory.mktemp("poison") / "poison_delete.so"
    source = Path(__file__).parent / "c_host" / "poison_delete.c"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-o", str(out), str(source)], check=True)
    return out


@pytest.fixture(scope="module")
def bare_monitor_ssp(tmp_path_factory):
    """Two monitors of a plain pythonfmu FMU (pythonfmu's own binary, no status shim), one feeding the other."""
    folder = tmp_path_factory.mktemp("bare")
    fmu = build_plain_pythonfmu(folder, "faultcheck_monitor", MONITOR_SLAVE, "Bare")
    text = ssd([(name, "Bare", [("x", "input"), ("y", "output")], []) for name in ("a", "b")], [("a", "y", "b", "x")],
               0.0, 1.0, 1e-3)
    with zipfile.ZipFile(folder / "bare.ssp", "w") as archive:
        archive.writestr("SystemStructure.ssd", text)
        archive.write(fmu, "resources/Bare.fmu")
    return folder / "bare.ssp"


def exit_status(system, poison_delete, mode="guarded"):
    done = subprocess.run([sys.executable, "-c", EXIT_RUN, str(system), mode], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "LD_PRELOAD": str(poison_delete)},
                          cwd=Path(__file__).parent.parent)
    return done.returncode, done.stdout.strip()


def test_pythonfmu_state_is_never_used_after_free_at_process_exit(fmu_dir, poison_delete, bare_monitor_ssp):
    """pythonfmu resets its interpreter state twice at exit, the second time in freed memory (a random heap
    corruption, "free(): corrupted unsorted chunks"); the status shim and the master reset it first."""
    assert exit_status(fmu_dir / "benchmark-fast-ude.ssp", poison_delete) == (0, "3")  # the project's FMUs
    assert exit_status(bare_monitor_ssp, poison_delete) == (0, "3")  # another pythonfmu FMU in the master
    code, _ = exit_status(bare_monitor_ssp, poison_delete, "unguarded")
    assert code == -signal.SIGSEGV  # without the master's guard the poisoned block is used: the check bites


def _rows_written(folder):
    """Whether the CSV being written in folder holds a row after its header: the run is past initialisation
    (the first rows reach the file with the first chunk of steps)."""
    for partial in folder.glob(".long.csv.*.partial"):
        with open(partial, "rb") as file:
            if file.read().count(b"\n") >= 2:
                return True
    return False


def test_an_interrupted_run_stops_cleanly_and_keeps_its_rows(fmu_dir, tmp_path):
    """SIGINT (Ctrl-C) stops the run after a whole chunk of steps, never inside an FMU (which pythonfmu
    would turn into fmi2Fatal): exit code 130, one line, and the rows so far are in the CSV."""
    out = tmp_path / "long.csv"
    stop = 400.0  # 400000 steps: far more than run before the signal, however loaded the machine
    run = subprocess.Popen([sys.executable, "-m", "auv_cosim.cli", "run", "benchmark-fast-sta", "--fmus", str(fmu_dir),
                            "--stop-time", repr(stop), "--out", str(out)], stderr=subprocess.PIPE, text=True,
                           cwd=Path(__file__).parent.parent,
                           preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120  # a hang guard only
    while not _rows_written(tmp_path) and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    run.send_signal(signal.SIGINT)  # the first chunk of rows is in the file: the run is stepping
    _, err = run.communicate(timeout=120)
    assert run.returncode == 130, err
    match = re.fullmatch(r"auv-cosim run: interrupted at t = (\S+); the (\d+) rows up to t = \1 are in (\S+)\n", err)
    assert match and match[3] == str(out), err
    t, rows = float(match[1]), int(match[2])
    csv = read_csv(out)
    assert len(csv) == rows and csv["time"][-1] == t and 0.0 < t < stop
    reference = simulate("benchmark-fast-sta", stop_time=t, fmus_dir=fmu_dir)
    assert all(np.array_equal(csv[name], reference[name]) for name in reference.dtype.names)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.csv"]


def test_each_session_gets_the_messages_of_its_own_fmus(fmu_dir):
    """fmpy's message proxy keeps one logger for the whole process: the messages of a session's FMUs must
    still reach that session, with another session open and after fmpy.simulate_fmu gave the proxy its own
    (since freed) logger."""
    import fmpy

    from auv_cosim.master.errors import CosimError
    from auv_cosim.master.session import Session

    with Session(fmu_dir / "benchmark-fast-sta.ssp") as first, Session(fmu_dir / "benchmark-fast-sta.ssp") as second:
        fmpy.simulate_fmu(str(fmu_dir / "ThirdOrderPlant.fmu"), stop_time=0.01)
        for session in (first, second):
            with pytest.raises(CosimError) as error:
                session.run([("controller", "K", -1.0)], stop_time=1e-3)
            assert "K = -1.0" in str(error.value)
        assert all(log.messages == [] or all("K = -1.0" in m for _, s, m in log.messages if s >= 3)
                   for log in (first.log, second.log))
