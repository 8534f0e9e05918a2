"""The output files of a run, checked before it starts: folders, the input itself, long names, the free disk."""
import os
import re
import shutil
import sys
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies

import auv_cosim.master.recorders
import auv_cosim.master.run
from auv_cosim import cli
from auv_cosim.master import simulate, simulate_to_csv
from auv_cosim.master.errors import OutputError
from auv_cosim.master.recorders import VALUE_BYTES

SYSTEM = "benchmark-fast-sta"
SHORT = ["--stop-time", "0.01"]  # 100 steps at the system's 1e-4 s


@pytest.fixture
def never_run(monkeypatch):
    """Any attempt to read a system file fails the test: a refusal must come before the run."""
    def forbidden(*args, **kwargs):
        raise AssertionError("the system file was read although the output was refused")

    monkeypatch.setattr(auv_cosim.master.run, "read_ssp", forbidden)


@pytest.fixture
def system_copy(fmu_dir, tmp_path):
    """A copy of the system file in the test's own folder, and its bytes."""
    path = tmp_path / "system.ssp"
    shutil.copyfile(fmu_dir / f"{SYSTEM}.ssp", path)
    return path, path.read_bytes()


def run_cli(capsys, *arguments):
    code = cli.main(["run", *map(str, arguments)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_line(err):
    assert err.count("\n") == 1, err
    return err.rstrip("\n")


def hidden(folder):
    return sorted(p.name for p in Path(folder).iterdir() if p.name.startswith("."))


def test_out_naming_a_folder_is_refused_before_the_run(fmu_dir, tmp_path, capsys, never_run):
    folder = tmp_path / "results"
    folder.mkdir()
    code, _, err = run_cli(capsys, SYSTEM, "--fmus", fmu_dir, "--out", folder, *SHORT)
    assert code == 2
    assert one_line(err) == f"auv-cosim run: results file {folder}: is a folder; give the name of a file in it"
    assert list(folder.iterdir()) == [] and hidden(tmp_path) == []


@pytest.mark.parametrize("link", ["itself", "symbolic link", "hard link"])
def test_out_naming_the_input_is_refused_and_the_input_kept(tmp_path, capsys, never_run, system_copy, link):
    system, original = system_copy
    out = {"itself": system, "symbolic link": tmp_path / "link.csv", "hard link": tmp_path / "hard.csv"}[link]
    if link == "symbolic link":
        out.symlink_to(system)
    elif link == "hard link":
        os.link(system, out)
    code, _, err = run_cli(capsys, system, "--out", out, *SHORT)
    assert code == 2
    assert one_line(err) == (f"auv-cosim run: results file {out}: is the same file as {system}, which the run needs; "
                             "choose another name")
    assert system.read_bytes() == original and hidden(tmp_path) == []


def test_simulate_to_csv_refuses_the_same_paths_with_the_masters_error(tmp_path, never_run, system_copy):
    system, original = system_copy
    for out, words in ((tmp_path, "is a folder"), (system, "is the same file as")):
        with pytest.raises(OutputError, match=re.escape(f"results file {out}: {words}")):
            simulate_to_csv(system, out)
    assert system.read_bytes() == original


def name_of_bytes(size, letter):
    """A file name of exactly size bytes in UTF-8: letters (of 1 or 2 bytes each) padded with 'r', then .csv."""
    body = size - len(".csv")
    count = body // len(letter.encode())
    return letter * count + "r" * (body - count * len(letter.encode())) + ".csv"


@pytest.mark.parametrize("letter", ["r", "\u00e9"])  # one-byte letters, two-byte letters (the cut of the
def test_a_name_the_file_system_takes_is_written(fmu_dir, tmp_path, capsys, letter):  # temporary name)
    limit = os.pathconf(tmp_path, "PC_NAME_MAX")
    name = name_of_bytes(limit, letter)
    assert len(os.fsencode(name)) == limit
    out = tmp_path / name
    code, stdout, err = run_cli(capsys, SYSTEM, "--fmus", fmu_dir, "--out", out, *SHORT)
    assert code == 0, err
    assert len(out.read_text().splitlines()) == 1 + 101 and hidden(tmp_path) == []


def test_a_name_longer_than_the_file_system_takes_is_refused_before_the_run(fmu_dir, tmp_path, capsys, never_run):
    limit = os.pathconf(tmp_path, "PC_NAME_MAX")
    out = tmp_path / name_of_bytes(limit + 1, "r")
    code, _, err = run_cli(capsys, SYSTEM, "--fmus", fmu_dir, "--out", out, *SHORT)
    assert code == 2
    assert one_line(err) == (f"auv-cosim run: results file {out}: its name is {limit + 1} bytes long, more than the "
                             f"{limit} bytes the file system allows in a name")


def test_the_plot_is_checked_like_the_results(fmu_dir, tmp_path, capsys, never_run, system_copy):
    system, original = system_copy
    out = tmp_path / "run.csv"
    folder = tmp_path / "figures"
    folder.mkdir()
    for plot, words in ((folder, "is a folder; give the name of a file in it"),
                        (system, f"is the same file as {system}"), (out, f"is the same file as {out}")):
        code, _, err = run_cli(capsys, system, "--out", out, "--plot", plot, *SHORT)
        assert code == 2 and one_line(err).startswith(f"auv-cosim run: plot {plot}: {words}"), err
    assert system.read_bytes() == original and not out.exists() and list(folder.iterdir()) == []


@pytest.mark.parametrize("name, words", [("p.xyz", ".xyz is not a format matplotlib writes; end the name in one of "),
                                         ("p", "the name has no suffix; end the name in one of ")])
def test_a_plot_in_no_format_matplotlib_writes_is_refused_before_the_run(fmu_dir, tmp_path, capsys, never_run, name,
                                                                         words):
    plot, out = tmp_path / name, tmp_path / "run.csv"
    code, _, err = run_cli(capsys, SYSTEM, "--fmus", fmu_dir, "--out", out, "--plot", plot, *SHORT)
    assert code == 2 and one_line(err).startswith(f"auv-cosim run: plot {plot}: {words}"), err
    assert ".png" in err and not out.exists() and not plot.exists()


def test_a_step_longer_than_the_run_is_refused_not_run_with_zero_steps(fmu_dir, tmp_path, capsys):
    out = tmp_path / "run.csv"
    code, _, err = run_cli(capsys, SYSTEM, "--fmus", fmu_dir, "--out", out, "--step", "1e12", *SHORT)
    assert code == 2 and one_line(err) == ("auv-cosim run: communication step 1000000000000.0 s is longer than the run "
                                           "from 0.0 s to the stop time 0.01 s: it would take no step; choose a step "
                                           "that divides the run"), err
    assert not out.exists()


def written_header(fmu_dir, tmp_path):
    """The header line of a real run's CSV of the system, and its number of columns."""
    out = tmp_path / "reference.csv"
    simulate_to_csv(SYSTEM, out, stop_time=0.01, fmus_dir=fmu_dir)
    header = out.read_text().splitlines(keepends=True)[0]
    return header, header.count(",") + 1


def test_a_csv_larger_than_the_free_disk_is_refused_with_the_numbers(fmu_dir, tmp_path, monkeypatch):
    header, columns = written_header(fmu_dir, tmp_path)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(auv_cosim.master.recorders.shutil, "disk_usage", lambda folder: usage(10**6, 10**6 - 1000,
                                                                                             1000))
    out = tmp_path / "new" / "run.csv"
    rows = 101
    need = rows * columns * VALUE_BYTES + len(header.encode())
    with pytest.raises(OutputError) as error:
        simulate_to_csv(SYSTEM, out, stop_time=0.01, fmus_dir=fmu_dir)
    assert str(error.value) == (f"results file {out}: {rows} rows of {columns} columns need up to {need} bytes "
                                f"({VALUE_BYTES} bytes a value at most), more than the 1000 bytes free in {tmp_path}: "
                                "shorten the run or free the disk")
    assert not out.parent.exists()


def test_a_billion_step_run_is_refused_when_the_disk_cannot_hold_it(fmu_dir, tmp_path, capsys):
    header, columns = written_header(fmu_dir, tmp_path)
    rows = 10**9 + 1
    need = rows * columns * VALUE_BYTES + len(header.encode())
    free = shutil.disk_usage(tmp_path).free
    if free >= need:
        pytest.skip(f"{free / 1e9:.0f} GB free: the disk would hold the {need / 1e9:.0f} GB CSV")
    out = tmp_path / "huge.csv"
    code, _, err = run_cli(capsys, SYSTEM, "--fmus", fmu_dir, "--out", out, "--stop-time", "1e5", "--step", "1e-4")
    assert code == 2
    match = re.fullmatch(rf"auv-cosim run: results file {re.escape(str(out))}: {rows} rows of {columns} columns need "
                         rf"up to {need / 1e9:.1f} GB \({VALUE_BYTES} bytes a value at most\), more than the "
                         rf"(\S+) GB free in {re.escape(str(tmp_path))}: shorten the run or free the disk",
                         one_line(err))
    assert match and abs(float(match[1]) - free / 1e9) < 1.0, err  # others may write to the disk meanwhile
    assert not out.exists() and hidden(tmp_path) == []


def test_the_bound_on_a_value_holds_for_the_files_written(fmu_dir, tmp_path):
    """The estimate is an upper bound: a real CSV is smaller; no double's text is longer than the bound allows."""
    header, columns = written_header(fmu_dir, tmp_path)
    size = (tmp_path / "reference.csv").stat().st_size
    assert size <= 101 * columns * VALUE_BYTES + len(header.encode())
    extremes = [-sys.float_info.min, -5e-324, -sys.float_info.max, -2.2250738585072014e-308, -1.2345678901234567e-100]
    assert max(len(repr(x)) for x in extremes) == VALUE_BYTES - 1


@given(strategies.floats(allow_nan=False, allow_infinity=False))
def test_every_double_is_written_in_at_most_the_bound(value):
    assert len(repr(value)) + 1 <= VALUE_BYTES


def test_a_table_larger_than_the_memory_is_still_refused_with_the_numbers(fmu_dir, tmp_path):
    _, columns = written_header(fmu_dir, tmp_path)
    with pytest.raises(auv_cosim.master.run.SspError) as error:
        simulate(SYSTEM, stop_time=1e5, step=1e-4, fmus_dir=fmu_dir)
    rows = 10**9 + 1
    match = re.fullmatch(rf"{rows} rows of {columns} columns need ([\d.]+) GiB, more than the ([\d.]+) GiB of memory "
                         r"available: record fewer outputs, or stream the results to a CSV file \(auv-cosim run\)",
                         str(error.value))
    assert match, str(error.value)
    assert float(match[1]) == round(rows * columns * 8 / 2**30, 1) and float(match[2]) < float(match[1]) / 0.8
    assert np.isfinite(float(match[2]))
