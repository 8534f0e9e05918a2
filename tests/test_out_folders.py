"""Commands that write several files into a folder (report, sweep) never write through a symbolic link that
leads out of it: refused before any simulation, the file outside untouched."""
import pytest

from auv_cosim import cli
from auv_cosim.study import report as report_package
from auv_cosim.study.sweep import campaign


@pytest.fixture
def victim(tmp_path):
    path = tmp_path / "elsewhere" / "precious.txt"
    path.parent.mkdir()
    path.write_text("not the report's\n")
    return path


@pytest.fixture(autouse=True)
def nothing_runs(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("a simulation was started")

    monkeypatch.setattr(report_package, "run_all", forbidden)
    monkeypatch.setattr(campaign, "Engine", forbidden)


@pytest.mark.parametrize("where", ["metrics.csv", "fins/fins-metrics.csv", "fins"])
def test_report_refuses_a_link_out_of_its_folder(tmp_path, capsys, victim, where):
    out = tmp_path / "report"
    link = out / where
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(victim if where != "fins" else victim.parent)
    code = cli.main(["report", "--out", str(out), "--quick"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"auv-cosim report: --out {out}: {link} is a symbolic link to "), err
    assert "outside the output folder" in err and victim.read_text() == "not the report's\n"


def test_a_link_inside_the_folder_is_allowed(tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    (out / "old.csv").write_text("x\n")
    (out / "latest.csv").symlink_to(out / "old.csv")
    report_package.check_out_folder(out)  # no error


def test_sweep_refuses_a_link_out_of_its_folder(fmu_dir, tmp_path, capsys, victim):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "results.csv").symlink_to(victim)
    code = cli.main(["sweep", "benchmark-fast-sta", "--fmus", str(fmu_dir), "--out", str(out), "--stop-time", "0.01",
                     "--metrics", "none"])
    err = capsys.readouterr().err
    assert code == 2 and "is a symbolic link to" in err and "outside the output folder" in err, err
    assert victim.read_text() == "not the report's\n"
