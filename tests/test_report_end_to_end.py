"""The report's numbers for real AUV runs, recomputed from the master's tables by a few lines of numpy.

Six systems (the slow current (49) and the fast current (51), each paper controller) run
through the report's process pool for 30 s - long enough for the depth step at 10 s to
settle - and once more through the master here. The key numbers of the AUV checks
(tracking RMS after the transient, max |u|, RMS(e - e_hat) / RMS(e), the depth settling
time, the chattering ratio) are computed from the tables below without
auv_cosim.study.metrics, and compared with the report's metric rows and with the values
and bounds of its checks.
"""
import math

import numpy as np
import pytest

from auv_cosim.master import simulate
from auv_cosim.study.report import judge
from auv_cosim.study.report.plan import PAPER_CONTROLLERS, QUICK, Run
from auv_cosim.study.run_metrics import PLANES, reference_defaults
from auv_cosim.study.report.run import Results, run_all
from auv_cosim.study.run_metrics import AUV_OUTPUTS, AUV_TRANSIENT

STOP, STEP = 30.0, 1e-3  # the quick report's AUV horizon and step, so its Results look these runs up
CURRENTS = ("slow", "fast2")
RUNS = [Run("auv", current, controller, "default", STEP, STOP)
        for current in CURRENTS for controller in PAPER_CONTROLLERS]
SAME = lambda run: run  # noqa: E731 - the default setting
CHATTER_WINDOW = 0.05  # s: the report's documented 50 ms centred moving average
BAND = 0.02  # the documented settling band, 2 % of the step


@pytest.fixture(scope="module")
def runs(native_fmu_dir):
    """(the report's Results of RUNS, {run: the master's table of the same run}), both on the native FMUs (the
    pythonfmu FMUs' numbers bit for bit, tests/test_native_crosscheck.py)."""
    assert (QUICK.auv_stop, QUICK.auv_step) == (STOP, STEP)
    outcomes = run_all(RUNS, native_fmu_dir, jobs=2, progress=False)
    tables = {run: simulate(native_fmu_dir / f"{run.system}.ssp", stop_time=STOP, step=STEP, fmus_dir=native_fmu_dir,
                            outputs=AUV_OUTPUTS) for run in RUNS}
    return Results(QUICK, outcomes), tables


def _after_transient(table, name):
    return np.asarray(table[name])[table["time"] >= AUV_TRANSIENT]


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def tracking_rms(table, plane):
    return _rms(_after_transient(table, PLANES[plane].output) - _after_transient(table, PLANES[plane].reference))


def max_u(table, plane):
    return float(np.max(np.abs(_after_transient(table, f"{PLANES[plane].component}.u"))))


def estimation_ratio(table, plane):
    e = _after_transient(table, PLANES[plane].lumped)
    e_hat = _after_transient(table, f"{PLANES[plane].component}.e_hat")
    return _rms(e - e_hat) / _rms(e)


def chatter_rms(table, plane):
    """RMS of u minus its centred moving average over 2m + 1 samples, where the whole window fits."""
    u = _after_transient(table, f"{PLANES[plane].component}.u")
    m = round(CHATTER_WINDOW / (2 * STEP))
    average = np.convolve(u, np.ones(2 * m + 1) / (2 * m + 1), mode="valid")
    return _rms(u[m:-m] - average)


def depth_settling(table):
    """Time after the (one) depth step from which z stays within 2 % of the step around the new level; NaN if z is
    outside at the end of the run (signDO under the fast current (51) within 30 s)."""
    depth = reference_defaults()["depth"]
    assert depth["mode"] == "steps" and depth["start_time"] < STOP <= depth["start_time"] + depth["period"]
    start, level = depth["start_time"], depth["offset"] + depth["amplitude"]
    t, z = table["time"], table[PLANES["diving"].output]
    outside = np.flatnonzero((t >= start) & (np.abs(z - level) > BAND * abs(depth["amplitude"])))
    return math.nan if outside[-1] == len(t) - 1 else float(t[outside[-1] + 1] - start)


def _row(results, run, plane):
    return next(row for row in results.outcomes[run]["rows"] if row["scope"] == plane)


@pytest.mark.parametrize("run", RUNS, ids=lambda run: run.system)
def test_the_reports_metrics_are_the_independent_reduction(runs, run):
    results, tables = runs
    assert results.status(run) == "ok"
    for plane in PLANES:
        row, table = _row(results, run, plane), tables[run]
        assert row["tracking_rms"] == pytest.approx(tracking_rms(table, plane), rel=1e-9), plane
        assert row["u_max"] == max_u(table, plane), plane
        assert row["estimation_rms"] / row["e_rms"] == pytest.approx(estimation_ratio(table, plane), rel=1e-9), plane
        assert row["chatter_rms"] == pytest.approx(chatter_rms(table, plane), rel=1e-6), plane
    settling = _row(results, run, "diving")["settling_max"]
    assert settling == pytest.approx(depth_settling(tables[run]), abs=1e-9, nan_ok=True)


@pytest.mark.parametrize("current", CURRENTS)
def test_the_checks_judge_the_independent_numbers(runs, current):
    results, tables = runs
    table = {c: tables[Run("auv", current, c, "default", STEP, STOP)] for c in PAPER_CONTROLLERS}
    depth, heading = reference_defaults()["depth"], reference_defaults()["heading"]
    amplitude = {"diving": abs(depth["amplitude"]), "steering": abs(heading["amplitude"])}
    for plane in PLANES:
        precise = judge.precise(results, SAME, current, plane, "sta")
        assert precise.value == pytest.approx(tracking_rms(table["sta"], plane) / amplitude[plane], rel=1e-9)
        assert judge.within_fins(results, SAME, current, plane, "sta").value == max_u(table["sta"], plane)
        estimates = judge.estimates(results, SAME, current, plane, "sta")
        assert estimates.value == pytest.approx(estimation_ratio(table["sta"], plane), rel=1e-9)
        smoother = judge.smoother(results, SAME, "auv", current, plane, "sta", "signdo")
        expected = chatter_rms(table["signdo"], plane) / chatter_rms(table["sta"], plane)
        assert smoother.value == pytest.approx(expected, rel=1e-6)
        better = judge.better(results, SAME, current, plane)
        best_other = min(tracking_rms(table[c], plane) for c in ("signdo", "ude"))
        assert better.value == pytest.approx(tracking_rms(table["sta"], plane) / best_other, rel=1e-9)
    faster = judge.faster(results, SAME, current)
    assert faster.value == pytest.approx(depth_settling(table["sta"]), abs=1e-9)
    best = min(t for t in (depth_settling(table[c]) for c in ("signdo", "ude")) if not math.isnan(t))
    assert faster.bound == pytest.approx(best + judge.SETTLING_SLACK, abs=1e-9)


def test_deteriorates_judges_the_independent_ratio(runs):
    results, tables = runs
    for plane in PLANES:
        fast, slow = (tables[Run("auv", current, "ude", "default", STEP, STOP)] for current in ("fast2", "slow"))
        check = judge.deteriorates(results, SAME, "fast2", plane, "ude")
        assert check.value == pytest.approx(tracking_rms(fast, plane) / tracking_rms(slow, plane), rel=1e-9)
