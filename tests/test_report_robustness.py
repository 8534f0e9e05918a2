"""The report's robustness section: the Wilson interval, the counting of the probability table, and a small sweep
on the Dask engine whose section agrees with its runs' CSV."""
import csv
import math

import pytest

from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.study.report import robustness
from auv_cosim.study.report.plan import QUICK

CONTROLLERS = ("signdo", "ude", "sta", "lqi")


@pytest.mark.parametrize("k, n, low, high", [
    (8, 10, 0.4902, 0.9433),  # by hand: (0.8 + 1.96^2/20 -+ 1.96 sqrt(0.016 + 1.96^2/400)) / (1 + 1.96^2/10)
    (81, 263, 0.2553, 0.3662),  # Newcombe, Stat. Med. 17 (1998) 857-872, Table II, method 3 (Wilson score)
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718),
])
def test_wilson_interval_matches_hand_and_published_values(k, n, low, high):
    got = robustness.wilson_interval(k, n)
    assert got == pytest.approx((low, high), abs=6e-5)


def test_wilson_interval_of_all_successes_ends_at_one_and_refuses_bad_counts():
    z2 = robustness.Z_95 ** 2
    assert robustness.wilson_interval(10, 10) == pytest.approx((10 / (10 + z2), 1.0), rel=1e-12)  # k = n: n/(n + z^2)
    for k, n in ((1, 0), (-1, 5), (6, 5)):
        with pytest.raises(ValueError, match=f"successes {k} of trials {n}"):
            robustness.wilson_interval(k, n)


def test_meets_needs_both_planes_strictly_below_and_fails_nan():
    targets = {"steering": math.radians(1.0), "diving": 0.1}
    assert robustness.meets(math.radians(0.9), 0.05, targets)
    assert not robustness.meets(math.radians(1.1), 0.05, targets)
    assert not robustness.meets(math.radians(0.9), 0.1, targets)  # at the target is not below it
    assert not robustness.meets(math.nan, math.nan, targets)


def _row(controller, status, spec, sta_spec):
    return {"controller": controller, "status": status, "meets_spec": spec, "meets_sta_spec": sta_spec}


def test_probabilities_count_hand_made_rows():
    rows = [_row("sta", "ok", True, True), _row("sta", "ok", True, False), _row("sta", "failed: x", False, False),
            _row("lqi", "ok", False, False), _row("lqi", "ok", True, False)]
    table = robustness.probabilities(rows)
    assert list(table) == ["sta", "lqi"]
    assert (table["sta"]["runs"], table["sta"]["failed"]) == (3, 1)
    assert table["sta"]["spec"] == (2, *robustness.wilson_interval(2, 3))
    assert table["sta"]["sta_spec"][0] == 1
    assert (table["lqi"]["runs"], table["lqi"]["failed"], table["lqi"]["spec"][0], table["lqi"]["sta_spec"][0]) \
        == (2, 0, 1, 0)


def _read(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_small_sweep_draws_within_bounds_and_its_section_agrees_with_its_csv(native_fmu_dir, tmp_path):
    study = robustness.run_robustness(QUICK, native_fmu_dir, jobs=2, runs=2, stop_time=12.0)  # native: same numbers
    path = robustness.write_robustness_csv(study, tmp_path)
    text = "\n".join(robustness.robustness_section(study, "quick"))
    rows = _read(path)
    assert [(r["controller"], int(r["run"])) for r in rows] == [(c, i) for c in CONTROLLERS for i in range(2)]
    current = dict(SYSTEMS["auv-fast2-sta-fins"].component("current").parameters)
    for row in rows:
        assert row["status"] == "ok", row
        assert float(row["plant.uncertainty"]) == 0.2 and int(row["plant.uncertainty_seed"]) == int(row["seed"]) > 0
        for name in robustness.CURRENT_PARAMETERS:
            assert 0.8 * current[name] <= float(row[f"current.{name}"]) <= 1.2 * current[name]
    by_run = {}
    for row in rows:  # run i of every controller got the same draws
        by_run.setdefault(row["run"], set()).add(tuple(v for k, v in row.items() if "." in k or k == "seed"))
    assert all(len(draws) == 1 for draws in by_run.values()) and len(by_run) == 2
    assert len({row["seed"] for row in rows}) == 2
    for controller in CONTROLLERS:
        own = [row for row in rows if row["controller"] == controller]
        spec = sum(float(r["heading_rms"]) < math.radians(1.0) and float(r["depth_rms"]) < 0.1 for r in own)
        strict = sum(float(r["heading_rms"]) < math.radians(0.25) and float(r["depth_rms"]) < 0.02 for r in own)
        assert [r["meets_spec"] == "True" for r in own].count(True) == spec
        assert [r["meets_sta_spec"] == "True" for r in own].count(True) == strict
        line = next(line for line in text.splitlines() if line.startswith(f"| {robustness.label(controller)} |"))
        assert f"| 2 | 0 | {spec}/2 = " in line and f"| {strict}/2 = " in line
    assert "## Robustness: the probability of meeting the spec" in text and "2 runs per controller of 12 s" in text
