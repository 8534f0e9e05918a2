"""auv_cosim.master.extracted: a run reuses the FMUs an earlier run of the process extracted from the same bytes,
extracts an FMU of other bytes (or one whose folder is gone) anew, and past MAX_FMUS extracts into its own
temporary folder, removed with it; the numbers are the same either way. The kept folders go before the
process could end without atexit, and a stop signal during their removal changes nothing."""
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from auv_cosim.master import extracted, run, simulate

SYSTEM = "auv-fast2-sta"
STOP = 0.05


@pytest.fixture
def kept(monkeypatch, tmp_path):
    """A fresh ExtractedFmus for the test (and its own temporary folder)."""
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    fresh = extracted.ExtractedFmus()
    monkeypatch.setattr(run, "EXTRACTED", fresh)
    return fresh


def _same(one, other):
    return one.dtype.names == other.dtype.names and all(np.array_equal(one[c], other[c]) for c in one.dtype.names)


def test_a_second_run_reuses_the_folders_and_gives_the_same_numbers(kept, native_fmu_dir):
    first = simulate(native_fmu_dir / f"{SYSTEM}.ssp", stop_time=STOP)
    folders = dict(kept.folders)
    assert len(folders) == 4 and all(folder.is_dir() for folder, _ in folders.values())  # plant, current, ref, STA
    second = simulate(native_fmu_dir / f"{SYSTEM}.ssp", stop_time=STOP)
    assert kept.folders == folders and _same(first, second)


def test_other_bytes_or_a_removed_folder_are_extracted_anew(kept, fmu_dir, native_fmu_dir):
    native = simulate(native_fmu_dir / f"{SYSTEM}.ssp", stop_time=STOP)
    python = simulate(fmu_dir / f"{SYSTEM}.ssp", stop_time=STOP)  # the pythonfmu FMUs: other bytes
    assert len(kept.folders) == 8 and _same(native, python)
    gone = next(iter(kept.folders.values()))[0]
    extracted.shutil.rmtree(gone)
    assert _same(simulate(native_fmu_dir / f"{SYSTEM}.ssp", stop_time=STOP), native)
    assert len(kept.folders) == 8 and all(folder.is_dir() for folder, _ in kept.folders.values())
    assert gone not in [folder for folder, _ in kept.folders.values()]


def test_past_the_limit_a_run_extracts_into_its_own_folder_and_removes_it(kept, native_fmu_dir, tmp_path,
                                                                          monkeypatch):
    monkeypatch.setattr(extracted, "MAX_FMUS", 0)
    table = simulate(native_fmu_dir / f"{SYSTEM}.ssp", stop_time=STOP)
    assert kept.folders == {} and kept.root is None and len(table) == 51
    assert list(tmp_path.glob("auvcosim_master_*")) == []


def test_a_stop_signal_during_the_removal_neither_cuts_it_short_nor_escapes(kept, native_fmu_dir, monkeypatch):
    simulate(native_fmu_dir / f"{SYSTEM}.ssp", stop_time=STOP)
    root, rmtree = kept.root, extracted.shutil.rmtree

    def interrupted_rmtree(folder, **options):  # a Ctrl-C as the removal starts (the process is ending)
        os.kill(os.getpid(), signal.SIGINT)
        rmtree(folder, **options)

    monkeypatch.setattr(extracted.shutil, "rmtree", interrupted_rmtree)
    kept.remove()
    assert not root.exists() and kept.folders == {} and kept.root is None


def test_a_command_removes_its_fmus_before_a_late_sigterm_could_end_it(native_fmu_dir, tmp_path):
    """A SIGTERM the moment `auv-cosim run` returns ends the process by its default action, with no atexit."""
    program = ("import os, signal, sys; from auv_cosim.cli import main; "
               f"main(['run', '{SYSTEM}', '--fmus', sys.argv[1], '--stop-time', '{STOP}', '--out', sys.argv[2]]); "
               "os.kill(os.getpid(), signal.SIGTERM)")
    ended = subprocess.run([sys.executable, "-c", program, str(native_fmu_dir), str(tmp_path / "run.csv")],
                           env={**os.environ, "TMPDIR": str(tmp_path)}, capture_output=True, text=True)
    assert ended.returncode == -signal.SIGTERM, ended.stderr
    assert (tmp_path / "run.csv").is_file() and list(tmp_path.glob(f"{extracted.PREFIX}*")) == []
