"""What a sweep refuses before any worker starts (docs/fmu-guarantees.md): an output it cannot write, a resume
from another system or specification, a plan bigger than MAX_RUNS without --yes, a scheduler address where
nothing answers."""
import json

import pytest

from auv_cosim import cli
from auv_cosim.ssp.scenarios import SYSTEMS, with_parameters
from auv_cosim.ssp.writer import write_archive
from auv_cosim.study.sweep import SweepError, campaign, sweep

SYSTEM = "benchmark-fast-sta"
SHORT = dict(stop_time=0.01, metrics=["none"], progress=False)


@pytest.fixture(autouse=True)
def no_engine(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("a worker was started")

    monkeypatch.setattr(campaign, "Engine", forbidden)


def _started(system, out, fmu_dir, **options):
    """A sweep whose settings are written, stopped where its first worker would start."""
    with pytest.raises(AssertionError, match="a worker was started"):
        sweep(system, out=out, fmus_dir=fmu_dir, **{**SHORT, **options})


def test_a_results_table_that_is_a_folder_is_refused_before_any_run(fmu_dir, tmp_path, capsys):
    (tmp_path / "results.csv").mkdir()
    code = cli.main(["sweep", SYSTEM, "--fmus", str(fmu_dir), "--out", str(tmp_path), "--stop-time", "0.01",
                     "--metrics", "none"])
    err = capsys.readouterr().err
    assert code == 2 and err == (f"auv-cosim sweep: --out: the results table {tmp_path / 'results.csv'}: is a "
                                 "folder; give the name of a file in it\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.csv"]


def test_a_resume_with_another_system_names_the_difference(fmu_dir, tmp_path):
    _started(SYSTEM, tmp_path, fmu_dir)
    assert json.loads((tmp_path / "sweep.json").read_text())["systems"] == [SYSTEM]
    with pytest.raises(SweepError, match=r"holds another sweep \(systems: \['benchmark-fast-sta'\] there, "
                                         r"\['benchmark-fast-signdo'\] here"):
        sweep("benchmark-fast-signdo", out=tmp_path, fmus_dir=fmu_dir, **SHORT)


def test_a_resume_with_the_same_name_but_other_parameters_is_refused(fmu_dir, tmp_path):
    _started(SYSTEM, tmp_path / "sweep", fmu_dir)
    other = with_parameters(SYSTEMS[SYSTEM], {"controller": {"K": 3.0}}, SYSTEM)  # same name, another K
    archive = write_archive(other, fmu_dir, tmp_path)
    with pytest.raises(SweepError, match="holds another sweep \\(the systems' SSD or parameter values differ\\)"):
        sweep(str(archive), out=tmp_path / "sweep", fmus_dir=fmu_dir, **SHORT)


def test_a_results_table_of_another_system_without_settings_is_refused(fmu_dir, tmp_path):
    (tmp_path / "results.csv").write_text("system,run,seed,status,error,wall_s\nauv-slow-sta,0,1,ok,,0.5\n")
    with pytest.raises(SweepError, match="its results.csv holds runs of auv-slow-sta, not a system of this sweep"):
        sweep(SYSTEM, out=tmp_path, fmus_dir=fmu_dir, **SHORT)


def test_a_plan_bigger_than_the_limit_needs_yes(fmu_dir, tmp_path):
    runs = campaign.MAX_RUNS + 1
    with pytest.raises(SweepError, match=f"the plan has {runs} runs, more than {campaign.MAX_RUNS}: {runs} runs "
                                         f"\\({runs} of each of 1 system\\), 1e\\+07 steps: at most about .* on "
                                         ".*; give --yes to run it"):
        sweep(SYSTEM, runs=runs, out=tmp_path, fmus_dir=fmu_dir, **SHORT)
    _started(SYSTEM, tmp_path, fmu_dir, runs=runs, yes=True)  # with yes it goes on to the workers


def test_the_plan_summary_estimates_from_the_step_costs(fmu_dir):
    system, _, _ = campaign._inspect(SYSTEM, fmu_dir, 1.0, False)
    assert system.steps == 10_000 and not system.native  # benchmark: 1e-4 s steps, pythonfmu FMUs
    # 3 runs x 1e4 steps x 250 us on 2 workers: 3.75 s
    assert campaign.plan_summary([system], 3, 2) == "3 runs (3 of each of 1 system), 3e+04 steps: at most about 4 s " \
                                                   "on 2 workers"


def test_a_scheduler_address_where_nothing_answers_fails_naming_it(fmu_dir, capsys):
    """Probed with a TCP connection of at most 5 s before anything else (it took 36 s through Dask)."""
    import socket

    with socket.socket() as probe:  # a port that was free a moment ago: nothing listens there
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(SystemExit) as exited:
        cli.main(["sweep", SYSTEM, "--fmus", str(fmu_dir), "--scheduler", f"tcp://127.0.0.1:{port}"])
    err = capsys.readouterr().err
    assert exited.value.code == 2 and f"argument --scheduler: tcp://127.0.0.1:{port}: no scheduler answers at 127.0.0.1:{port}" \
                         in err, err
