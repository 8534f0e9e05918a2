"""auv-cosim sweep and its engine: determinism over workers and chunks, failures, a real scheduler, bad
specifications, resume, and every run equal to auv_cosim.master.simulate of the same parameters. On the native
FMUs, which give the pythonfmu FMUs' numbers bit for bit (tests/test_native_crosscheck.py), but for the Ctrl-C
test, whose runs must last long enough to be interrupted."""
import csv
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from auv_cosim import cli
from auv_cosim.master import simulate, simulate_to_csv
from auv_cosim.master.session import Session
from auv_cosim.ssp.scenarios import SYSTEMS, with_parameters
from auv_cosim.ssp.writer import write_archive
from auv_cosim.study.run_metrics import plane_metrics
from auv_cosim.study.sweep import SweepError, sweep
from auv_cosim.study.sweep import campaign
from auv_cosim.study.sweep.sampling import samples, stream
from auv_cosim.study.sweep.spec import parse_vary

SYSTEM = "auv-slow-sta"
STOP = 0.5  # s: 500 steps of the AUV systems
# plant.uncertainty must lie in (-1, 1): the value 1.5 makes its run fail at initialisation, on purpose
VARY = ["plant.uncertainty=choice(0.1,0.3,1.5)", "diving.K=uniform(0.5,2)", "plant.uncertainty_seed=seed"]
METRICS = ["tracking_rms", "u_max"]


def options(native_fmu_dir, out, **extra):
    base = dict(vary=VARY, sampling="random", runs=8, seed=7, stop_time=STOP, metrics=METRICS, out=out,
                fmus_dir=native_fmu_dir, progress=False)
    base.update(extra)
    return base


def rows(path, drop=("wall_s",)):
    with open(path, newline="") as handle:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(handle)]


@pytest.fixture(scope="module")
def two_workers(native_fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep2")
    result = sweep(SYSTEM, workers=2, chunk=3, specs=["steering.tracking_rms<=0.016"], keep_traces=3,
                   **options(native_fmu_dir, out))
    return result, out


# --- the distributions' bounds (spec.py's docstring: uniform a < b, normal sigma > 0, grid a < b and n >= 2,
# choice at least one value), each refused by name at its boundary and accepted just inside it ---------------

def _refused(text, kind="Real"):
    with pytest.raises(SweepError) as caught:
        parse_vary(text, kind)
    return str(caught.value)


def test_uniform_needs_a_below_b():
    assert parse_vary("a.x=uniform(0.2,0.2000001)", "Real").arguments == (0.2, 0.2000001)
    assert "uniform(a,b) needs a < b, got a = 0.2, b = 0.2" in _refused("a.x=uniform(0.2,0.2)")
    assert "uniform(a,b) needs a < b, got a = 0.3, b = 0.1" in _refused("a.x=uniform(0.3,0.1)")


def test_normal_needs_a_positive_sigma():
    assert parse_vary("a.x=normal(1,1e-9)", "Real").arguments == (1.0, 1e-9)
    assert "normal(mu,sigma) needs sigma > 0, got sigma = 0" in _refused("a.x=normal(1,0)")
    assert "normal(mu,sigma) needs sigma > 0, got sigma = -1" in _refused("a.x=normal(1,-1)")


def test_grid_needs_a_below_b_and_two_points():
    assert parse_vary("a.x=grid(0,1,2)", "Real").arguments == (0.0, 1.0)
    assert parse_vary("a.n=grid(1,3,3)", "Integer").arguments == (1, 2, 3)
    assert "grid(a,b,n) needs n >= 2 points, got n = 1" in _refused("a.x=grid(0,1,1)")
    assert "the number of grid points 0 must be at least 1" in _refused("a.x=grid(0,1,0)")
    assert "grid(a,b,n) needs a < b, got a = 0.5, b = 0.5" in _refused("a.x=grid(0.5,0.5,3)")
    assert "grid(a,b,n) needs a < b, got a = 1, b = 0" in _refused("a.x=grid(1,0,3)")


def test_choice_needs_at_least_one_value():
    assert parse_vary("a.x=choice(0.5)", "Real").arguments == (0.5,)
    for text in ("a.x=choice()", "a.x=choice", "a.x=choice(1,,2)", "a.x=choice( )"):
        assert "choice(v1,v2,...) needs at least one value and no empty one" in _refused(text), text


# --- sampling -------------------------------------------------------------------------------------------

def test_a_runs_stream_is_the_spawned_child_of_its_index_whatever_the_number_of_runs():
    children = np.random.SeedSequence(7).spawn(5)
    for i, child in enumerate(children):
        seed, rng = stream(7, i)
        assert seed == int(child.generate_state(1)[0]) % (2**31 - 1) + 1
        assert rng.random() == np.random.default_rng(child).random()
    varies = [parse_vary("plant.uncertainty=uniform(0,0.2)", "Real"), parse_vary("plant.uncertainty_seed=seed",
                                                                                "Integer")]
    assert samples(varies, "random", 3, 7) == samples(varies, "random", 5, 7)[:3]


def test_factorial_sampling_is_every_combination_repeated():
    varies = [parse_vary("a.x=grid(0,1,3)", "Real"), parse_vary("a.n=choice(1,2)", "Integer"),
              parse_vary("a.y=normal(0,1)", "Real")]
    drawn = samples(varies, "factorial", 2, 0)
    assert len(drawn) == 12 and [s.index for s in drawn] == list(range(12))
    combos = [(s.values[0], s.values[1]) for s in drawn]
    assert combos == [(x, n) for x in (0.0, 0.5, 1.0) for n in (1, 2) for _ in range(2)]
    assert len({s.values[2] for s in drawn}) == 12  # the normal draws differ per run


# --- a sweep run is a simulate() of the same parameters ------------------------------------------------------

def test_session_runs_equal_simulate_bit_for_bit_after_resets(native_fmu_dir):
    archive = native_fmu_dir / f"{SYSTEM}.ssp"
    expected = simulate(archive, stop_time=STOP)
    with Session(archive) as session:
        first = session.run(stop_time=STOP)
        session.run([("plant", "uncertainty", 0.4)], stop_time=STOP)  # another run in between
        again = session.run(stop_time=STOP)
    for table in (first, again):
        assert table.dtype.names == expected.dtype.names
        assert all(np.array_equal(table[n], expected[n]) for n in expected.dtype.names)


def test_sweep_runs_equal_simulate_of_an_archive_with_those_parameters_bound(two_workers, native_fmu_dir, tmp_path):
    """The kept traces (3 runs on one instance: the 2nd and 3rd start from fmi2Reset) against simulate_to_csv of
    archives written by the SSP writer with the run's values bound: byte-identical CSVs, and the same metrics."""
    result, out = two_workers
    table = {int(r["run"]): r for r in rows(result.table)}
    for index in range(3):
        row = table[index]
        uncertainty, gain, seed = float(row["plant.uncertainty"]), float(row["diving.K"]), int(row["seed"])
        assert int(row["plant.uncertainty_seed"]) == seed
        bound = with_parameters(SYSTEMS[SYSTEM], {"plant": {"uncertainty": uncertainty, "uncertainty_seed": seed},
                                                 "diving": {"K": gain}}, f"{SYSTEM}-run{index}")
        archive = write_archive(bound, native_fmu_dir, tmp_path)
        trace = out / "traces" / f"{SYSTEM}-run{index:06d}.csv"
        if row["status"] != "ok":
            assert uncertainty == 1.5 and not trace.exists()
            with pytest.raises(Exception, match="uncertainty = 1.5 must be in"):
                simulate(archive, stop_time=STOP)
            continue
        reference = tmp_path / f"run{index}.csv"
        simulate_to_csv(archive, reference, stop_time=STOP)
        assert trace.read_bytes() == reference.read_bytes()
        expected = simulate(archive, stop_time=STOP)
        for plane in ("steering", "diving"):
            metrics = plane_metrics(expected, plane, SYSTEM, 1e-3, STOP)
            assert float(row[f"{plane}.tracking_rms"]) == metrics["tracking_rms"]
            assert float(row[f"{plane}.u_max"]) == metrics["u_max"]


# --- determinism, failures, figures --------------------------------------------------------------------------

def test_same_seed_same_table_for_one_and_two_workers_and_any_chunk_size(two_workers, native_fmu_dir, tmp_path):
    result, _ = two_workers
    one = sweep(SYSTEM, workers=1, chunk=1, **options(native_fmu_dir, tmp_path / "one"))
    assert rows(one.table) == rows(result.table)
    assert len(rows(one.table)) == 8


def test_a_failing_run_is_recorded_and_the_others_complete(two_workers):
    result, _ = two_workers
    table = rows(result.table)
    failed = [r for r in table if r["status"] == "failed"]
    assert failed and result.failed == len(failed)
    assert all(r["plant.uncertainty"] == "1.5" for r in failed)
    assert all("uncertainty = 1.5 must be in (-1, 1)" in r["error"] and r["steering.u_max"] == "" for r in failed)
    done = [r for r in table if r["status"] == "ok"]
    assert len(done) + len(failed) == 8 and all(r["plant.uncertainty"] != "1.5" for r in done)
    assert all(math.isfinite(float(r["steering.tracking_rms"])) for r in done)


def test_the_share_within_spec_counts_the_table(two_workers):
    result, out = two_workers
    table = rows(result.table)
    within = sum(r["status"] == "ok" and float(r["steering.tracking_rms"]) <= 0.016 for r in table)
    assert result.shares[SYSTEM] == [within / 8, within / 8]
    assert {p.name for p in result.figures} == {"metrics.png", "metrics_vs_parameters.png", "within_spec.png"}


# --- resume --------------------------------------------------------------------------------------------------

def test_resume_runs_only_what_the_table_lacks(two_workers, native_fmu_dir, tmp_path):
    result, _ = two_workers
    out = tmp_path / "resumed"
    out.mkdir()
    shutil.copy(result.table.parent / "sweep.json", out / "sweep.json")
    lines = result.table.read_text().splitlines(keepends=True)
    # runs 0..4 finished; run 5 was cut off inside its last cell (wall_s) while its row was written; 6 and 7
    # never ran
    assert lines[6].endswith("\n") and len(lines[6].rsplit(",", 1)[1]) > 3
    (out / "results.csv").write_text("".join(lines[:6]) + lines[6][:-3])
    again = sweep(SYSTEM, workers=1, **options(native_fmu_dir, out))
    assert again.skipped == 5 and again.runs == 8
    assert rows(again.table) == rows(result.table)
    kept = [r["wall_s"] for r in rows(again.table, drop=())][:5]
    assert kept == [r["wall_s"] for r in rows(result.table, drop=())][:5]  # not run again


# results.csv as its format is documented (auv_cosim.study.sweep.table): system, run, the varied values, seed,
# the metrics, status (ok or failed), error, wall_s; every row ends with a newline
HEADER = ("system,run,plant.uncertainty,plant.fin_saturation,plant.uncertainty_seed,seed,diving.u_max,status,error,"
          "wall_s\n")
COMPLETE = ["auv-slow-sta,0,0.1,true,3,11,0.25,ok,,0.5\n", "auv-slow-sta,1,1.5,false,4,12,,failed,bad value,0.25\n"]
VARIED = {"plant.uncertainty": "Real", "plant.fin_saturation": "Boolean", "plant.uncertainty_seed": "Integer"}


def _table(path, text):
    from auv_cosim.study.sweep.table import ResultsTable

    path.write_text(text)
    return ResultsTable(path, VARIED, ["diving.u_max"], ["auv-slow-sta"])


@pytest.mark.parametrize("cut", range(1, len("ok,,0.75\n")))
def test_a_last_row_cut_anywhere_in_its_tail_is_not_done(tmp_path, cut):
    """The third row loses its last `cut` characters: its newline, then digits of wall_s, then its status."""
    row = "auv-slow-sta,2,0.2,true,5,13,0.5,ok,,0.75\n"
    table = _table(tmp_path / "results.csv", HEADER + "".join(COMPLETE) + row[:-cut])
    assert [table.done("auv-slow-sta", run) for run in range(3)] == [True, True, False]


def test_a_row_counts_only_when_every_cell_parses_and_its_status_is_known(tmp_path):
    broken = ["auv-slow-sta,2,0.2,true,5,13,0.5,running,,0.75\n",  # status neither ok nor failed
              "auv-slow-sta,3,0.2,true,5,13,0.5,ok,,\n",  # no wall time
              "auv-slow-sta,4,0.2,true,5,13,0.5,ok,,-1.0\n",  # a negative wall time
              "auv-slow-sta,5,0.2,true,5,13,0.5x,ok,,0.75\n",  # a metric that is no number
              "auv-slow-sta,6,abc,true,5,13,0.5,ok,,0.75\n",  # a Real parameter that is no number
              "auv-slow-sta,7,0.2,maybe,5,13,0.5,ok,,0.75\n",  # a Boolean that is not true or false
              "auv-slow-sta,8,0.2,true,5.5,13,0.5,ok,,0.75\n",  # an Integer that is not whole
              "auv-slow-sta,9,0.2,true,5,,0.5,ok,,0.75\n",  # no seed
              "auv-slow-sta,10,0.2,true,5,13,0.5,ok,0.75\n",  # a cell missing
              "auv-slow-sta,11,0.2,true,5,13,0.5,ok,,0.75,1\n"]  # a cell too many
    table = _table(tmp_path / "results.csv", HEADER + "".join(COMPLETE + broken))
    assert [run for run in range(12) if table.done("auv-slow-sta", run)] == [0, 1]


def test_a_cut_row_is_written_again_once(tmp_path):
    """The run of a cut row is added again: the finished table holds every run once, each row complete."""
    path = tmp_path / "results.csv"
    table = _table(path, HEADER + "".join(COMPLETE) + "auv-slow-sta,2,0.2,true,5,13,0.5,ok,,0.7")
    assert not table.done("auv-slow-sta", 2)
    table.add({"system": "auv-slow-sta", "run": 2, "plant.uncertainty": 0.2, "plant.fin_saturation": True,
               "plant.uncertainty_seed": 5, "seed": 13, "diving.u_max": 0.5, "status": "ok", "error": "",
               "wall_s": 0.75})
    table.finish()
    assert path.read_text() == HEADER + "".join(COMPLETE) + "auv-slow-sta,2,0.2,true,5,13,0.5,ok,,0.75\n"
    assert all(_table(path, path.read_text()).done("auv-slow-sta", run) for run in range(3))


# --- a real scheduler and worker ------------------------------------------------------------------------

def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port, limit):
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise TimeoutError(f"no scheduler on 127.0.0.1:{port} after {limit} s")


def _stop(process):
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(10)


def test_a_sweep_through_a_scheduler_address(two_workers, native_fmu_dir, tmp_path):
    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    started = []
    try:
        started.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                         "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                        start_new_session=True))
        _wait_for_port(port, 30)
        started.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard"],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        out = tmp_path / "remote"
        code = cli.main(["sweep", SYSTEM, *[f"--vary={v}" for v in VARY], "--sampling", "random", "--runs", "8",
                         "--seed", "7", "--stop-time", str(STOP), *[f"--metrics={m}" for m in METRICS],
                         "--out", str(out), "--fmus", str(native_fmu_dir), "--scheduler", address])
        assert code == 0
        assert rows(out / "results.csv") == rows(two_workers[0].table)
    finally:
        for process in reversed(started):
            _stop(process)


# --- bad specifications -----------------------------------------------------------------------------------

BAD = [
    (["--vary", "rudder.K=uniform(0,1)"], "has no component 'rudder'"),
    (["--vary", "plant.K=uniform(0,1)"], "'K' is not a parameter of auv-slow-sta's component 'plant'"),
    (["--vary", "plant.uncertainty=uniform(0.2)"], "uniform takes 2 arguments, got 1"),
    (["--vary", "plant.uncertainty=uniform(0.3,0.1)"], "needs a < b"),
    (["--vary", "plant.uncertainty=normal(0,-1)"], "needs sigma > 0"),
    (["--vary", "plant.uncertainty=triangle(0,1)"], "is not a distribution"),
    (["--vary", "plant.uncertainty"], "expected COMPONENT.PARAMETER=DIST"),
    (["--vary", "plant.uncertainty=grid(0,1,-3)"], "the number of grid points -3 must be at least 1"),
    (["--vary", "plant.uncertainty=grid(0,0.3,1)"], "grid(a,b,n) needs n >= 2 points, got n = 1"),
    (["--runs", "-2"], "--runs -2 must be at least 1"),
    (["--keep-traces", "-1"], "--keep-traces -1 must be at least 0"),
    (["--workers", "0"], "--workers 0 must be at least 1"),
    (["--vary", "plant.uncertainty_seed=choice(2.5)"], "'2.5' is not an Integer"),
    (["--vary", "plant.uncertainty_seed=choice(3000000000)"], "is not an Integer"),
    (["--vary", "plant.fin_saturation=uniform(0,1)"], "plant.fin_saturation is Boolean; uniform gives Real"),
    (["--vary", "plant.fin_saturation=choice(maybe)"], "'maybe' is not a Boolean"),
    (["--vary", "plant.uncertainty=seed"], "plant.uncertainty is Real; seed gives Integer"),
    (["--metrics", "overshoot"], "--metrics 'overshoot': not a metric of this system"),
    (["--spec", "steering.u_max=3"], "expected METRIC<=VALUE"),
    (["--sampling", "latin"], "--sampling 'latin' is not one of factorial, random"),
]


@pytest.mark.parametrize("arguments, message", BAD)
def test_bad_specifications_exit_2_with_one_line_before_any_worker(arguments, message, native_fmu_dir, tmp_path, capsys,
                                                                     monkeypatch):
    def no_engine(*args, **kwargs):
        raise AssertionError("a worker was started")

    monkeypatch.setattr(campaign, "Engine", no_engine)
    code = cli.main(["sweep", SYSTEM, "--fmus", str(native_fmu_dir), "--out", str(tmp_path / "s"), *arguments])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err


def test_an_out_folder_of_another_sweep_is_refused(two_workers, native_fmu_dir, monkeypatch):
    monkeypatch.setattr(campaign, "Engine", None)
    _, out = two_workers
    with pytest.raises(SweepError, match=r"holds another sweep \(seed: 7 there, 8 here\)"):
        sweep(SYSTEM, **options(native_fmu_dir, out, seed=8))


# --- exit codes and Ctrl-C ------------------------------------------------------------------------------------

def test_a_spec_no_run_meets_exits_1_and_one_every_run_meets_exits_0(native_fmu_dir, tmp_path, capsys):
    command = ["sweep", "benchmark-fast-sta", "--fmus", str(native_fmu_dir), "--stop-time", "1", "--workers", "1",
               "--metrics", "states.u_max", "--out", str(tmp_path / "s")]
    assert cli.main(command + ["--spec", "states.u_max<0"]) == 1  # a max |u| is never negative: 0 % within spec
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "out of spec" in err[0] and "100.0%" in err[0], err
    assert cli.main(command + ["--spec", "states.u_max>=0"]) == 0  # the run is kept: no worker starts again


def test_ctrl_c_on_a_sweep_prints_one_line_and_keeps_the_rows(fmu_dir, tmp_path):
    """Ctrl-C reaches the terminal's whole process group: the sweep and its workers."""
    out = tmp_path / "s"
    command = [sys.executable, "-m", "auv_cosim.cli", "sweep", SYSTEM, "--fmus", str(fmu_dir), "--workers", "1",
               "--runs", "40", "--vary", "plant.uncertainty_seed=seed", "--sampling", "random", "--stop-time", "2",
               "--metrics", "none", "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120  # a hang guard: the first row comes after a few seconds
        while len(rows(out / "results.csv") if (out / "results.csv").is_file() else []) < 1:
            assert process.poll() is None and time.monotonic() < deadline, process.stderr.read()
            time.sleep(0.2)
        os.killpg(process.pid, signal.SIGINT)
        err = process.communicate(timeout=60)[1].strip().splitlines()
    finally:
        _stop(process)
    assert process.returncode == 130 and len(err) == 1, err
    assert "runs done are kept in" in err[0] and "the same command resumes" in err[0]
    assert 1 <= len(rows(out / "results.csv")) < 40


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the fork server's /proc/<pid>/environ")
def test_a_local_clusters_workers_are_forked_under_dasks_pre_spawn_environment_and_leave_no_folder(tmp_path,
                                                                                                  monkeypatch):
    """Forked from the fork server (their parent is not this process, where the Nannies live), which was started
    with OMP_NUM_THREADS=1 (Dask's pre-spawn environment: numpy is imported there); each worker's temporary
    folder is the cluster's, and so is the scheduler's dask-scratch-space: nothing is left once it closes."""
    import tempfile

    from auv_cosim.study.sweep import Engine

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with Engine(workers=1) as engine:
        parent = engine.client.submit(os.getppid, pure=False).result()
        folder = engine.client.submit(tempfile.gettempdir, pure=False).result()
        assert folder == engine.scratch
    assert parent != os.getpid()
    server = dict(entry.split("=", 1) for entry in Path(f"/proc/{parent}/environ").read_text().split("\0") if entry)
    assert server.get("OMP_NUM_THREADS") == "1" and server.get("OPENBLAS_NUM_THREADS") == "1"
    assert [path.name for path in tmp_path.iterdir() if not path.name.startswith("pymp-")] == []
