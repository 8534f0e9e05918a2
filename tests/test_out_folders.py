"""Commands that write several files into a folder (report, sweep, check --out) never write through a symbolic link
that leads out of it (refused before any simulation, the file outside untouched) and never overwrite a file that no
command wrote (a user's report.md or notes.png: refused by name, or left alone when the command writes no such
name); a command replaces only the files its folder's list of written files names."""
import pytest

from auv_cosim import cli
from auv_cosim.master.errors import OutputError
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


# --- never overwrite a file no command wrote (auv_cosim.master.recorders.refuse_foreign) ---------------------------

def test_report_refuses_a_users_own_report_md_before_any_simulation_and_keeps_it(tmp_path, capsys):
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.md").write_text("my notes\n")
    code = cli.main(["report", "--out", str(out), "--quick"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f"auv-cosim report: --out {out}: {out / 'report.md'} is there and was not written by "
                          "auv-cosim"), err
    assert (out / "report.md").read_text() == "my notes\n"


def _staged(out, names):
    """A report's staging folder inside out holding names (relative paths), each with the text 'new'."""
    stage = out / ".auv-cosim-report-test"
    for name in names:
        (stage / name).parent.mkdir(parents=True, exist_ok=True)
        (stage / name).write_text("new\n")
    return stage


def test_a_report_replaces_only_the_files_it_wrote_and_keeps_the_users_own(tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    (out / "notes.png").write_text("mine\n")
    first = report_package._move_in(_staged(out, ["report.md", "fins/fins-metrics.csv"]), out)
    assert sorted(p.relative_to(out).as_posix() for p in first) == ["fins/fins-metrics.csv", "report.md"]
    (out / "report.md").write_text("old\n")
    report_package._move_in(_staged(out, ["report.md", "fins/fins-metrics.csv"]), out)  # its own: replaced
    assert (out / "report.md").read_text() == "new\n" and (out / "notes.png").read_text() == "mine\n"
    assert sorted(p.name for p in out.iterdir()) == [".auv-cosim-written", "fins", "notes.png", "report.md"]
    assert (out / ".auv-cosim-written").read_text() == "fins/fins-metrics.csv\nreport.md\n"


def test_a_report_whose_file_is_a_users_own_moves_nothing_and_keeps_the_new_report(tmp_path):
    out = tmp_path / "report"
    (out / "fins").mkdir(parents=True)
    (out / "fins" / "fins-metrics.csv").write_text("mine\n")
    stage = _staged(out, ["report.md", "fins/fins-metrics.csv"])
    with pytest.raises(OutputError, match=r"fins-metrics.csv is there and was not written by "
                                                         r"auv-cosim .* the new files are kept in "):
        report_package._move_in(stage, out)
    assert (out / "fins" / "fins-metrics.csv").read_text() == "mine\n" and not (out / "report.md").exists()
    assert (stage / "report.md").read_text() == "new\n"  # nothing lost


def test_sweep_refuses_a_users_own_figure_or_table_before_any_run(fmu_dir, tmp_path, capsys):
    for name in ("metrics.png", "results.csv"):
        out = tmp_path / name.replace(".", "-")
        out.mkdir()
        (out / name).write_text("mine\n")
        code = cli.main(["sweep", "benchmark-fast-sta", "--fmus", str(fmu_dir), "--out", str(out), "--stop-time",
                         "0.01", "--metrics", "none"])
        err = capsys.readouterr().err
        assert code == 2 and f"{out / name} is there and was not written by auv-cosim" in err, err
        assert (out / name).read_text() == "mine\n"


def test_check_refuses_a_users_summary_or_a_link_out_before_any_run(tmp_path, capsys, victim):
    out = tmp_path / "check"
    out.mkdir()
    (out / "summary.md").write_text("mine\n")
    code = cli.main(["check", str(tmp_path / "controller.fmu"), "--plane", "diving", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and f"{out / 'summary.md'} is there and was not written by auv-cosim" in err, err
    (out / "summary.md").unlink()
    (out / "worst.png").symlink_to(victim)
    code = cli.main(["check", str(tmp_path / "controller.fmu"), "--plane", "diving", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "is a symbolic link to" in err and victim.read_text() == "not the report's\n", err


def test_sweep_with_edits_refuses_a_users_file_where_it_writes_the_edited_system(fmu_dir, tmp_path, capsys):
    out = tmp_path / "sweep"
    (out / "systems").mkdir(parents=True)
    mine = out / "systems" / "benchmark-fast-sta-edited.ssp"
    mine.write_text("mine\n")
    code = cli.main(["sweep", "benchmark-fast-sta", "--fmus", str(fmu_dir), "--out", str(out), "--stop-time", "0.01",
                     "--metrics", "none", "--set", "plant.d_amplitude=1.0"])
    err = capsys.readouterr().err
    assert code == 2 and f"{mine} is there and was not written by auv-cosim" in err, err
    assert mine.read_text() == "mine\n"
