"""The report section "On a vehicle with real fins": its rules on hand-made cases, and the quick report writing it."""
import csv
import math
import re

import numpy as np
import pytest

from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.study import report
from auv_cosim.study.report import fins

MODE = report.QUICK
CURRENT = fins.PLAN[MODE.name][0][0]


def _results(values):
    """FinsResults whose runs have the given metrics: {(controller, form): {plane: {metric: value}}}."""
    outcomes = []
    for (controller, form), planes in values.items():
        run = fins.FinsResults(MODE, []).run("auv", CURRENT, controller, form)
        outcomes.append({"run": run, "status": "ok", "traces": None,
                         "rows": [{"scope": plane} | metrics for plane, metrics in planes.items()]})
    return fins.FinsResults(MODE, outcomes)


def _accepted(heading, depth, controller):
    results = _results({(controller, "default"): {"steering": {"acceptance_rms": heading},
                                                  "diving": {"acceptance_rms": depth}}})
    return [passed for _, _, _, passed in fins.acceptance(results, CURRENT, controller, "default")]


def test_a_fins_run_is_the_table_system_of_the_paper_controller():
    run = fins.FinsResults(MODE, []).run("auv", "slow", "sta", "per-coefficient")
    assert run.system == "auv-slow-sta-fins" and run.system in SYSTEMS
    assert run.stop_time == fins.PLAN[MODE.name][1] and run.step == MODE.auv_step


@pytest.mark.parametrize("controller", ("signdo", "ude", "lqi"))
def test_every_controller_is_held_to_1_deg_and_10_cm(controller):
    assert _accepted(math.radians(0.99), 0.099, controller) == [True, True]
    assert _accepted(math.radians(1.0), 0.05, controller) == [False, True]  # strictly below the target
    assert _accepted(math.radians(0.5), 0.1, controller) == [True, False]
    assert _accepted(math.radians(0.3), 0.03, controller) == [True, True]  # what STA would fail


def test_sta_is_held_to_a_quarter_degree_and_2_cm():
    assert _accepted(math.radians(0.24), 0.019, "sta") == [True, True]
    assert _accepted(math.radians(0.3), 0.019, "sta") == [False, True]
    assert _accepted(math.radians(0.24), 0.03, "sta") == [True, False]


def test_the_headline_counts_the_runs_that_miss():
    values = {(c, form): {"steering": {"acceptance_rms": math.radians(0.2)}, "diving": {"acceptance_rms": 0.01}}
              for c in fins.FINS_CONTROLLERS for form in fins.FORMS}
    values[("lqi", "per-coefficient")]["diving"]["acceptance_rms"] = 0.2
    rows, summary = fins._acceptance_rows(_results(values))
    assert summary == (7, 8, [f"LQI {CURRENT} per-coefficient"])
    assert [row[-1] for row in rows].count("FAIL") == 1
    assert fins.headline(summary, []).startswith("**7 of 8 runs meet the acceptance targets (missed: LQI")


def _table(n=1000, h=0.01):
    """A closed-form record of auv-fast2-sta-fins: 10 s, the stern plane saturated over [2, 4.5) s, the raw
    diving demand 0.4 rad over the first 30 % of the samples and 0.1 after, the depth error 1 m before 10 s."""
    names = ["time", "plant.z", "reference.z_r", "plant.delta_s_saturated", "diving.u_eq", "diving.u_n"]
    table = np.zeros(n + 1, dtype=[(name, float) for name in names])
    t = np.arange(n + 1) * h
    table["time"] = t
    table["plant.z"] = np.where(t < 5.0, 1.0, 0.02)
    table["plant.delta_s_saturated"] = (t >= 2.0) & (t < 4.5)
    raw = np.where(np.arange(n + 1) < 0.3 * (n + 1), 0.4, 0.1)
    table["diving.u_eq"], table["diving.u_n"] = raw - 0.05, 0.05
    return table


def test_the_fin_metrics_of_a_closed_form_record(monkeypatch):
    monkeypatch.setattr(fins, "ACCEPTANCE_AFTER", 5.0)
    table = _table()
    row = fins.fins_metrics(table, SYSTEMS["auv-fast2-sta-fins"], "diving")
    assert row["acceptance_rms"] == pytest.approx(0.02, rel=1e-12)
    assert row["fin_saturated_time"] == pytest.approx(2.5, abs=0.011)  # 250 of 1001 samples over 10 s
    assert row["clamped_fraction"] == pytest.approx(301 / 1001)
    assert row["raw_max"] == pytest.approx(0.4)


def _claim_values(sta_error_ratio, sta_chatter_ratio, estimation):
    """signDO and UDE with error 1e-2 and chatter 1e-2; STA error ratio x that, chatter / ratio; settling equal."""
    values = {}
    for form, ratio in sta_error_ratio.items():
        for controller in ("signdo", "ude", "sta"):
            sta = controller == "sta"
            metrics = {"tracking_rms": 1e-2 * (ratio if sta else 1.0),
                       "chatter_rms": 1e-2 / (sta_chatter_ratio[form] if sta else 1.0),
                       "estimation_rms": estimation, "e_rms": 1.0, "settling_max": 20.0}
            values[(controller, form)] = {plane: dict(metrics) for plane in ("steering", "diving")}
    return values


def test_the_papers_claims_are_asked_under_both_forms():
    results = _results(_claim_values({"default": 0.4, "per-coefficient": 0.6},
                                     {"default": 20.0, "per-coefficient": 5.0}, 0.05))
    verdicts = {claim.identifier: verdict for claim, (_, verdict) in fins.fins_verdicts(results)}
    assert verdicts["fins-accuracy"] == "holds only under default (fails under per-coefficient)"
    assert verdicts["fins-smooth"] == "holds only under default (fails under per-coefficient)"
    assert verdicts["fins-estimates"] == "holds" and verdicts["fins-faster"] == "holds"
    assert verdicts["fins-precise"] == "holds"  # 4e-3 and 6e-3 of 0.5 rad and 2 m: within 2 %


def test_the_claims_fail_when_sta_loses():
    results = _results(_claim_values({"default": 1.5, "per-coefficient": 1.5},
                                     {"default": 1.0, "per-coefficient": 1.0}, 0.5))
    verdicts = {claim.identifier: verdict for claim, (_, verdict) in fins.fins_verdicts(results)}
    assert all(verdicts[name] == "does not hold" for name in ("fins-accuracy", "fins-smooth", "fins-estimates"))


def test_the_quick_report_writes_the_section(quick_report):
    """In the session's auv-cosim report --quick (tests/conftest.py)."""
    out = quick_report / "docs" / "report"
    text = (out / "report.md").read_text()
    section = text.split("## On a vehicle with real fins")[1].split("\n## ")[0]
    with open(out / fins.FOLDER / "fins-metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * len(fins.fins_runs(MODE)) and all(row["status"] == "ok" for row in rows)
    # the acceptance table agrees with the CSV's RMS after 10 s and the targets, row by row
    targets = {c: (fins.STA_TARGETS if c == "sta" else fins.TARGETS) for c in fins.FINS_CONTROLLERS}
    expected = {(r["controller"], r["form"]): True for r in rows}
    for r in rows:
        expected[(r["controller"], r["form"])] &= float(r["acceptance_rms"]) < targets[r["controller"]][r["plane"]]
    passed = sum(expected.values())
    assert re.search(rf"\*\*{passed} of {len(expected)} runs meet the acceptance targets", section)
    table = [line for line in section.splitlines() if line.startswith(f"| {CURRENT} | ") and line.endswith(
        ("| pass |", "| FAIL |"))]
    assert len(table) == len(expected)
    for claim in fins.fins_claims(MODE):
        assert f"#### {claim.identifier}: " in section
    import matplotlib.image

    image = matplotlib.image.imread(out / fins.FOLDER / f"fins-{fins.FIGURE_CURRENT}.png")
    assert image.shape[0] > 300 and np.ptp(image[..., :3]) > 0.5
    assert f"]({fins.FOLDER}/fins-{fins.FIGURE_CURRENT}.png)" in section
