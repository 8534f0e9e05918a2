"""`auv-cosim run` under the stop signals a user or a scheduler sends (SIGINT, SIGTERM, SIGHUP), at random moments.

Each case is a real subprocess of the command with its own TMPDIR; the signals are sent once the process has
started up (its /proc status lists handlers for them, or STARTUP has passed), after a random delay that lands
while it imports, reads the system file, initialises, steps or writes. Whatever the moment: no temporary file is
left (no .partial beside the CSV, no extracted FMUs in TMPDIR), the CSV is absent or whole up to its last
row, and the process says so in one line with the exit code 128 + the first signal (130 for SIGINT), or,
for a signal that comes once that line is written, ends by the signal's default action.
"""
import os
import random
import re
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from auv_cosim.ssp_format.reader import read_ssp

SYSTEM, STOP, H = "benchmark-fast-sta", 1.0, 1e-4  # 10000 steps: five chunks; the command takes about 1 s
STARTUP = 0.6  # s: an upper bound of the interpreter's start-up before the command handles signals (0.07 s here)
STEPS = round(STOP / H)
HANDLED = (1 << (signal.SIGTERM - 1)) | (1 << (signal.SIGHUP - 1)) | (1 << (signal.SIGINT - 1))
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def cases(count, seed=20):
    """(first signal, second signal or None, delay before the first [s], gap to the second [s]), drawn once."""
    draw = random.Random(seed)
    chosen = []
    for k in range(count):
        first = SIGNALS[k % len(SIGNALS)]
        second = (None, signal.SIGINT, first, signal.SIGTERM)[draw.randrange(4)]
        chosen.append((first, second, draw.uniform(0.0, 1.0), draw.uniform(0.06, 0.08)))
    return chosen


CASES = cases(12)


def caught_signals(pid):
    """The mask of signals the process has handlers for (SigCgt of /proc/<pid>/status); 0 once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("SigCgt:"):
                    return int(line.split()[1], 16)
    except OSError:
        pass
    return 0


def default_signals():
    for signum in SIGNALS:  # the test runner may ignore some; the command must see them as a shell would
        signal.signal(signum, signal.SIG_DFL)


def expected_columns(fmu_dir):
    """time, then <component>.<variable> of every Real output of the system's FMUs, in Element order."""
    structure = read_ssp(fmu_dir / f"{SYSTEM}.ssp")
    names = ["time"]
    with zipfile.ZipFile(structure.path) as archive:
        for component in structure.components:
            with archive.open(component.source) as fmu:
                description = read_model_description(fmu, validate=False)
            names += [f"{component.name}.{v.name}" for v in description.modelVariables
                      if v.causality == "output" and v.type == "Real"]
    return names


def check_csv(out, columns):
    """The CSV's rows: each parses, has every column, and its time is t_n = n h of the grid; returns the count."""
    lines = out.read_text().splitlines()
    assert lines[0].split(",") == columns
    rows = [line.split(",") for line in lines[1:]]
    assert rows and all(len(row) == len(columns) for row in rows)
    values = np.array(rows, dtype=float)
    assert np.all(np.isfinite(values))
    assert np.array_equal(values[:, 0], 0.0 + np.arange(len(rows)) * H)
    return len(rows)


@pytest.mark.parametrize("first, second, delay, gap", CASES,
                         ids=[f"{signal.Signals(a).name}-{signal.Signals(b).name if b else 'once'}-{d:.2f}s"
                              for a, b, d, _ in CASES])
def test_a_stop_signal_at_any_moment_leaves_whole_rows_and_no_temporary_file(fmu_dir, tmp_path, first, second,
                                                                             delay, gap):
    scratch, results = tmp_path / "tmp", tmp_path / "results"
    scratch.mkdir()
    out = results / "run.csv"
    run = subprocess.Popen([sys.executable, "-m", "auv_cosim.cli", "run", SYSTEM, "--fmus", str(fmu_dir),
                            "--stop-time", str(STOP), "--out", str(out)], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, cwd=Path(__file__).parent.parent,
                           env={**os.environ, "TMPDIR": str(scratch)}, preexec_fn=default_signals)
    started = time.monotonic()  # start-up: until its handlers are in place (else the first STARTUP seconds)
    while caught_signals(run.pid) & HANDLED != HANDLED and time.monotonic() < started + STARTUP:
        time.sleep(0.002)
    time.sleep(delay)
    if run.poll() is None:
        run.send_signal(first)
        if second is not None:
            time.sleep(gap)
            if run.poll() is None:
                run.send_signal(second)
    stdout, stderr = run.communicate(timeout=60)
    assert not results.exists() or list(results.glob(".*")) == [], list(results.iterdir())
    assert list(scratch.glob("auvcosim_master_*")) == [] and list(scratch.glob("auvcosim_fmus_*")) == []
    columns = expected_columns(fmu_dir)
    rows = check_csv(out, columns) if out.exists() else 0
    finished = f"{SYSTEM}: {STEPS} steps (gauss-seidel) to t = {STOP:g} s"
    sent = {first, second} - {None}
    # a signal that comes after the command has said its last word ends the process by its default action,
    # which a shell reports as 128 + the signal too
    if stdout.startswith(finished):  # every signal came after the run's last check point: it is complete
        assert run.returncode == 0 or -run.returncode in sent, (run.returncode, stderr)
        assert rows == STEPS + 1 and stderr == "", stderr
        return
    assert run.returncode == 128 + first or -run.returncode in sent, (run.returncode, stderr)
    assert stderr.count("\n") == 1 and re.fullmatch(r"auv-cosim run: interrupted \S.*\n", stderr), stderr
    told = re.search(r"the (\d+) rows up to t = (\S+) are in (\S+)$", stderr.strip())
    if rows:
        assert told and int(told[1]) == rows and float(told[2]) == (rows - 1) * H and told[3] == str(out), stderr
    else:
        assert told is None, stderr
    if first != signal.SIGINT:
        assert f"by {signal.Signals(first).name}" in stderr
