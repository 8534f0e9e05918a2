"""The benchmark claims of section 3.2.4 as measured facts, and the report command end to end.

The benchmark runs use the paper's setting (h = 1e-4, 40 s: design notes, the
claims need h = 1e-4) through auv_cosim.master on the project's .ssp archives. Six runs
of 400k steps cost about 7 s each through the master; run two at a time (the report's
own process pool) they take about 22 s on two cores, so the paper's horizon is kept
(no shorter horizon or coarser step is needed; h = 1e-3 would not test the claims).
The thresholds are the paper's wording made numeric: "converges" = max |x| over the
last quarter of the run below 1e-3 (0.1 % of |x0|), "does not converge" = above
1e-2; "chatters" = at least 10x the high-frequency RMS of the others.

Also: the plan holds the paper's sets only and takes its names from the scenario table,
the figures and metrics.csv, and the quick report end to end with its verdicts.
(The rules and reductions on hand-made cases: test_judgement.py.)
"""
import csv
import math
import re

import numpy as np
import pytest

from auv_cosim import cli
from auv_cosim.ssp.scenarios import CONTROLLER_TITLES, SYSTEMS
from auv_cosim.study import metrics
from auv_cosim.study import report
from auv_cosim.study.report import figures, plan, render
from auv_cosim.study.report.plan import PAPER_AUV_CURRENTS, PAPER_BENCHMARK_CURRENTS, PAPER_CONTROLLERS, Run
from auv_cosim.study.run_metrics import PLANES
from auv_cosim.study.run_metrics import AUV_OUTPUTS

STEP, STOP = 1e-4, 40.0


# The report's runs here are on the native FMUs (auv-cosim report --native), which give the pythonfmu FMUs' numbers
# bit for bit (tests/test_native_crosscheck.py): these tests are about the report and the controllers, not pythonfmu.
@pytest.fixture(scope="module")
def benchmark(native_fmu_dir):
    runs = [Run("benchmark", scenario, controller, "default", STEP, STOP)
            for scenario in ("slow", "fast") for controller in ("signdo", "ude", "sta")]
    outcomes = report.run_all(runs, native_fmu_dir, jobs=2, progress=False)
    by_run = {o["run"]: o for o in outcomes}
    for run, outcome in by_run.items():
        assert outcome["status"] == "ok", (run.key, outcome["status"])
    return {(run.scenario, run.controller): by_run[run]["rows"][0] for run in runs}


@pytest.mark.parametrize("controller", ["signdo", "ude", "sta"])
def test_every_controller_converges_under_the_slow_disturbance(benchmark, controller):
    assert benchmark[("slow", controller)]["last_quarter_max"] < 1e-3


def test_only_sta_converges_under_the_fast_disturbance(benchmark):
    assert benchmark[("fast", "sta")]["last_quarter_max"] < 1e-3
    assert benchmark[("fast", "ude")]["last_quarter_max"] > 1e-2
    assert benchmark[("fast", "signdo")]["last_quarter_max"] > 1e-2


@pytest.mark.parametrize("smooth", ["ude", "sta"])
def test_signdo_chatters_ten_times_more_than_the_others(benchmark, smooth):
    rough = benchmark[("slow", "signdo")]["chatter_rms"]
    assert rough >= 10 * benchmark[("slow", smooth)]["chatter_rms"]
    # u_n = -K1 sign(sigma), K1 = 2, switching at the sampling rate: u minus its average is about +-K1
    assert rough == pytest.approx(2.0, rel=0.2)


def test_benchmark_reduction_matches_a_direct_metric(native_fmu_dir):
    """The report's reduction of a run equals auv_cosim.study.metrics applied to the master's table."""
    from auv_cosim.master import simulate

    run = Run("benchmark", "fast", "ude", "default", 1e-3, 8.0)
    outcome = report.execute(run, str(native_fmu_dir / f"{run.system}.ssp"), str(native_fmu_dir))
    table = simulate(native_fmu_dir / f"{run.system}.ssp", stop_time=8.0, step=1e-3, fmus_dir=native_fmu_dir)
    t = table["time"]
    expected = metrics.last_quarter_max(t, table["plant.x1"], table["plant.x2"], table["plant.x3"])
    assert outcome["rows"][0]["last_quarter_max"] == expected
    tail = t >= 6.0
    assert outcome["rows"][0]["u_rms"] == pytest.approx(metrics.rms(table["controller.u"][tail]))


def _fake_results(values):
    """Results whose benchmark runs report the given (scenario, controller, reading, step) -> metrics."""
    outcomes = []
    for (scenario, controller, reading, step), row in values.items():
        run = Run("benchmark", scenario, controller, reading, step, report.QUICK.benchmark_stop)
        outcomes.append({"run": run, "status": "ok", "rows": [dict(row, scope="states")]})
    return report.Results(report.QUICK, outcomes)


def _claim(identifier):
    return next(claim for claim in report.CLAIMS if claim.identifier == identifier)


def test_verdict_rules():
    good = {"last_quarter_max": 1e-4, "chatter_rms": 0.01}
    rough = {"last_quarter_max": 1e-4, "chatter_rms": 1.0}
    values = {}
    for scenario in ("slow", "fast"):
        for step in (1e-4, 1e-3):
            values[(scenario, "signdo", "default", step)] = rough
            values[(scenario, "sta", "default", step)] = good
        values[(scenario, "sta", "sta-input", 1e-4)] = good
    all_settings = report.settings(report.QUICK)
    _, verdict = report.evaluate(_claim("bench-sta"), _fake_results(values), all_settings)
    assert verdict == "holds"
    values[("fast", "sta", "sta-input", 1e-4)] = {"last_quarter_max": 0.07, "chatter_rms": 0.01}
    evaluated, verdict = report.evaluate(_claim("bench-sta"), _fake_results(values), all_settings)
    assert verdict == "holds only under default, benchmark-h=0.001 (fails under sta-input)"
    assert [s.name for s, _, _, _ in evaluated] == ["default", "sta-input", "benchmark-h=0.001"]
    for step in (1e-4, 1e-3):
        values[("slow", "sta", "default", step)] = {"last_quarter_max": 2e-3, "chatter_rms": 0.01}
    _, verdict = report.evaluate(_claim("bench-sta"), _fake_results(values), all_settings)
    assert verdict == "does not hold"


def test_a_failed_run_fails_its_checks():
    values = {(s, c, "default", 1e-4): {"last_quarter_max": 1e-4, "chatter_rms": 0.01}
              for s in ("slow", "fast") for c in ("signdo", "sta")}
    results = _fake_results(values)
    failed = Run("benchmark", "fast", "sta", "default", 1e-4, report.QUICK.benchmark_stop)
    results.outcomes[failed] = {"run": failed, "status": "failed: diverged", "rows": []}
    check = report.converged(results, lambda run: run, "fast", "sta")
    assert math.isnan(check.value) and not check.passed


def _fake_auv_results(values):
    """Results whose AUV runs report the given (scenario, controller, reading) -> {plane: metrics}."""
    outcomes = []
    for (scenario, controller, reading), planes in values.items():
        run = Run("auv", scenario, controller, reading, report.QUICK.auv_step, report.QUICK.auv_stop)
        outcomes.append({"run": run, "status": "ok", "rows": [dict(row, scope=plane) for plane, row in planes.items()]})
    return report.Results(report.QUICK, outcomes)


def test_tracking_rules_judge_the_plain_tracking_error():
    """precise / better / deteriorates read tracking_rms relative to the reference amplitude; no nominal run needed."""
    amplitude = report.reference_amplitudes()["steering"]
    results = _fake_auv_results({
        ("fast1", "sta", "default"): {"steering": {"tracking_rms": 0.5 * report.PRECISE * amplitude}},
        ("fast1", "ude", "default"): {"steering": {"tracking_rms": 1.5 * report.PRECISE * amplitude}},
        ("fast1", "signdo", "default"): {"steering": {"tracking_rms": 3.0 * report.PRECISE * amplitude}},
        ("slow", "ude", "default"): {"steering": {"tracking_rms": 0.5 * report.PRECISE * amplitude}}})
    same = lambda run: run  # noqa: E731 - the default setting
    sta = report.precise(results, same, "fast1", "steering", "sta")
    assert sta.passed and sta.value == pytest.approx(0.5 * report.PRECISE)
    assert not report.precise(results, same, "fast1", "steering", "ude").passed
    assert report.imprecise(results, same, "fast1", "steering", "ude").passed
    better = report.better(results, same, "fast1", "steering")
    assert better.value == pytest.approx(1 / 3) and better.passed
    worse = report.deteriorates(results, same, "fast1", "steering", "ude")
    assert worse.value == pytest.approx(3.0) and worse.passed
    missing = report.deteriorates(results, same, "fast1", "steering", "signdo")  # no slow-current run
    assert math.isnan(missing.value) and not missing.passed


def test_nominal_planes_track_precisely_through_the_report(native_fmu_dir, tmp_path):
    """No current, no uncertainty: the references are trajectories of the nominal planes, so after the start-up
    transient psi - psi_r and z - z_r vanish (the old heading reference with v_r = 0 left 0.03 rad), and the report's
    reduction of the run is metrics.tracking of the master's table."""
    from auv_cosim.master import simulate

    run = Run("auv", "slow", "sta", "nominal", 1e-3, 30.0)
    archive = report.write_variant_archive(run, native_fmu_dir, tmp_path)
    outcome = report.execute(run, str(archive), str(native_fmu_dir))
    assert outcome["status"] == "ok"
    table = simulate(archive, stop_time=30.0, step=1e-3, fmus_dir=native_fmu_dir)
    t = table["time"]
    for plane, output, reference in (("steering", "plant.psi", "reference.psi_r"), ("diving", "plant.z", "reference.z_r")):
        assert metrics.tracking(t, table[output], table[reference], 20.0)["max"] < 1e-3, plane
        row = next(row for row in outcome["rows"] if row["scope"] == plane)
        assert row["tracking_rms"] == pytest.approx(metrics.tracking(t, table[output], table[reference], 5.0)["rms"])
        results = report.Results(report.QUICK, [outcome])
        check = report.precise(results, lambda default: run, "slow", plane, "sta")
        assert check.value == pytest.approx(row["tracking_rms"] / report.reference_amplitudes()[plane])
        assert check.passed, check.text()


def _verdicts_of_nothing():
    """Every claim evaluated on results without runs: every check fails, the table still lists every claim."""
    all_settings = report.settings(report.QUICK)
    results = report.Results(report.QUICK, [])
    return [(claim, report.evaluate(claim, results, all_settings)) for claim in report.CLAIMS], all_settings


def test_readme_section_replaces_only_the_marked_lines(tmp_path):
    readme = tmp_path / "README.md"
    before, after = "# Project\n\ntext before\n\n", "\n## Next\ntext after\n"
    readme.write_text(before + report.README_BEGIN + "\nstale\n" + report.README_END + after)
    verdicts, all_settings = _verdicts_of_nothing()
    summary = tmp_path / "docs" / "report" / "summary.png"
    report.update_readme(readme, verdicts, all_settings, report.QUICK, summary)
    text = readme.read_text()
    assert text.startswith(before + report.README_BEGIN + "\n") and text.endswith(report.README_END + after)
    inside = text[len(before):-len(after)]
    assert "stale" not in inside and "(docs/report/summary.png)" in inside
    assert sum(line.startswith("| ") for line in inside.splitlines()) == len(report.CLAIMS) + 1
    report.update_readme(readme, verdicts, all_settings, report.QUICK, summary)
    assert readme.read_text() == text  # rewriting replaces, never appends


def test_readme_without_markers_is_a_one_line_error(fmu_dir, tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text("# Project\n\n" + report.README_BEGIN + "\nno end marker\n")
    out = tmp_path / "r"
    argv = ["report", "--quick", "--out", str(out), "--fmus", str(fmu_dir), "--readme", str(readme)]
    assert cli.main(argv) == 1
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "README.md" in error and report.README_END in error
    assert not out.exists()  # refused before any simulation
    assert cli.main(argv[:-1] + [str(tmp_path / "missing.md")]) == 1
    assert "missing.md" in capsys.readouterr().err


# Verdicts of the quick report that hold with a wide margin whatever the FMUs' fine detail:
CERTAIN_QUICK_VERDICTS = {
    # Every setting keeps STA's max|u| checks under (50), (51): the currents are 1 rad and more in input units,
    # so rejecting them takes commands of several rad, an order of magnitude above the 0.349 rad fins (the
    # fin-saturation reading clamps the plant's fins, not the commands).
    "abstract-b": "does not hold",
    "figs-15-16": "does not hold",
    # STA under both benchmark disturbances: below 1e-3 at h = 1e-4 in the sigma domain; 0.07 with the gains in
    # the input domain and 3e-3 at h = 1e-3 (the scenario table's notes on the gain domain and the step).
    "contribution-i": "holds only under default (fails under sta-input, benchmark-h=0.001)",
    # UDE's control is continuous, signDO's switches +-K1 at every step: chatter ratios above 1e3; its low-pass
    # observer leaves several 1e-2 under 5 sin(1.2 t) and a fraction of 1e-3 under sin(0.2 t).
    "bench-ude": "holds",
}


def _printed_verdicts(text):
    """{claim identifier: verdict} from the verdict table of report.md."""
    verdicts = {}
    for claim in report.CLAIMS:
        line = next(line for line in text.splitlines() if line.startswith("|") and f'"{claim.quote}"' in line)
        verdicts[claim.identifier] = re.search(r"\| \*\*(.*)\*\* \|", line).group(1)
    return verdicts


def _results_from_csv(rows):
    """The quick report's Results rebuilt from its metrics.csv (an empty cell: a metric the row does not have)."""
    outcomes = {}
    for row in rows:
        run = Run(row["family"], row["scenario"], row["controller"], row["reading"], float(row["step"]),
                  float(row["stop_time"]))
        outcome = outcomes.setdefault(run, {"run": run, "status": row["status"], "rows": []})
        if row["status"] == "ok":
            values = {m: float(row[m]) for m in render.METRIC_COLUMNS if row[m] != ""}
            outcome["rows"].append(dict(values, scope=row["plane"]))
    return report.Results(report.QUICK, list(outcomes.values()))


def test_quick_report_writes_every_file(quick_report):
    """auv-cosim report --quick (the session's, tests/conftest.py) wrote every figure, the CSV, the report and the
    README's section."""
    out, readme = quick_report / "docs" / "report", quick_report / "README.md"
    import matplotlib.image

    figures = sorted(p.name for p in out.glob("*.png"))
    expected = ["benchmark-fast-sta-domains.png", "benchmark-fast.png", "benchmark-slow.png", "step-effect.png",
                "summary.png"] + [f"auv-{s}-{p}.png" for s in ("slow", "fast1", "fast2") for p in ("diving", "steering")]
    assert figures == sorted(expected)
    for name in figures:
        image = matplotlib.image.imread(out / name)
        assert image.shape[0] > 300 and image.shape[1] > 300
        assert np.ptp(image[..., :3]) > 0.5  # not a blank canvas
    with open(out / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    runs = report.plan_runs(report.QUICK)
    expected_rows = sum(1 if run.family == "benchmark" else 2 for run in runs)
    assert len(rows) == expected_rows
    default_auv = [r for r in rows if r["family"] == "auv" and r["reading"] == "default" and r["step"] == "0.001"
                   and r["controller"] in ("signdo", "ude", "sta")]
    assert {(r["scenario"], r["plane"], r["controller"]) for r in default_auv} == {
        (s, p, c) for s in ("slow", "fast1", "fast2") for p in ("diving", "steering") for c in ("signdo", "ude", "sta")}
    assert all(r["status"] == "ok" and float(r["tracking_rms"]) >= 0.0 for r in default_auv)
    text = (out / "report.md").read_text()
    baseline = text.split("## Beside the paper: the table's other controllers")[1].split("\n## ")[0]
    lqi_rows = [line for line in baseline.splitlines() if line.startswith("| ") and "| LQI |" in line]
    assert len(lqi_rows) == 6 and all("diverged" not in row and " - |" not in row for row in lqi_rows)
    printed = _printed_verdicts(text)
    assert set(printed) == {claim.identifier for claim in report.CLAIMS}
    recomputed = _results_from_csv(rows)  # 6 significant digits move a value by 5e-7; the closest check is 0.9 % off
    for claim in report.CLAIMS:
        _, verdict = report.evaluate(claim, recomputed, report.settings(report.QUICK))
        assert printed[claim.identifier] == verdict, claim.identifier
    for identifier, verdict in CERTAIN_QUICK_VERDICTS.items():
        assert printed[identifier] == verdict, identifier
    fins = [line for line in text.splitlines() if line.startswith("  - ") and ": max|u| [rad]" in line]
    assert fins and all(line.startswith("  - FAIL: ") for line in fins)
    assert "h = 0.0001" in text and "h = 0.001" in text
    assert "v_r = 0" not in text and "deviation" not in text
    snippet = (out / "readme-section.md").read_text()
    assert "![summary](summary.png)" in snippet and snippet.count("\n|") >= len(report.CLAIMS) + 1
    section = readme.read_text()
    assert "![summary](docs/report/summary.png)" in section and (readme.parent / "docs/report/summary.png").is_file()
    inside = section.split(report.README_BEGIN + "\n")[1].split(report.README_END)[0]
    assert inside.strip() == snippet.replace("(summary.png)", "(docs/report/summary.png)").strip()


def test_report_errors_are_one_line(tmp_path, capsys):
    # built systems that are not there: bad input, exit 2 as for `run` (after the usage line)
    assert cli.main(["report", "--quick", "--out", str(tmp_path / "r"), "--fmus", str(tmp_path / "none")]) == 2
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit:  # a command-line error: the usage, exit code 2
        cli.main(["report", "--quick", "--out", str(tmp_path / "r"), "--jobs", "0", "--fmus", str(tmp_path)])
    assert exit.value.code == 2 and "argument --jobs: '0' must be at least 1" in capsys.readouterr().err
    with pytest.raises(ValueError, match="--jobs 0: need at least one process"):
        report.report(tmp_path / "r", quick=True, jobs=0, fmus_dir=tmp_path)


def test_the_full_plan_runs_only_the_papers_sets_once_each():
    """Counted from FULL: benchmark 2 disturbances x 3 controllers x 3 steps, and sta-input, signdo-sigma for
    their own controller under both (2 x 2): 22. AUV 9 default runs, the mixed one, sta-input 3, sta-printed 1,
    the step comparison at h = 1e-4: 3 (at 1e-3 over 100 s it is the default runs), fin saturation 9, nominal 3:
    29. Beside them, the table's other AUV controller (the LQI baseline) under the paper's 3 currents: 3."""
    runs = report.plan_runs(report.FULL)
    assert plan.BASELINE_CONTROLLERS == ("lqi",)
    assert len(runs) == len(set(runs)) == 54
    assert sum(run.family == "benchmark" for run in runs) == 22
    baseline = [run for run in runs if run.controller in plan.BASELINE_CONTROLLERS]
    assert sorted(run.system for run in baseline) == ["auv-fast1-lqi", "auv-fast2-lqi", "auv-slow-lqi"]
    assert all(run.reading == "default" for run in baseline)
    for run in runs:
        assert run.system in SYSTEMS
        currents = PAPER_BENCHMARK_CURRENTS if run.family == "benchmark" else PAPER_AUV_CURRENTS
        assert run.scenario in currents, run.key
        assert run.controller in PAPER_CONTROLLERS + plan.BASELINE_CONTROLLERS or run.system == "auv-fast2-mixed", \
            run.key


def test_the_baseline_enters_no_claim():
    """Every check of every claim uses runs of the paper's controllers (or the paper's mixed system) only."""
    class Everything:
        mode = report.FULL

        def run(self, family, scenario, controller, reading="default", step=None, stop_time=None):
            return report.Results(report.FULL, []).run(family, scenario, controller, reading, step, stop_time)

        def has(self, run):
            return False

        def measured(self, run, scope, metric):
            return float("nan")

        value = measured

    for claim in report.CLAIMS:
        for check in claim.checks(Everything(), lambda run: run):
            assert all(run.controller in PAPER_CONTROLLERS for run in check.runs), claim.identifier


def test_names_come_from_the_scenario_table():
    for controller, equation in (("signdo", 21), ("ude", 26), ("sta", 31)):
        assert CONTROLLER_TITLES[controller] == f"{plan.label(controller)} ({equation})"
    assert plan.label("mixed") == "mixed"
    for tag in PAPER_BENCHMARK_CURRENTS:
        assert f"d = {plan.BENCHMARK_DISTURBANCES[tag]}," in SYSTEMS[f"benchmark-{tag}-sta"].description
    for tag, equation in zip(PAPER_AUV_CURRENTS, (49, 50, 51)):
        assert plan.AUV_CURRENT_TEXTS[tag].endswith(f"current ({equation})")
        assert plan.AUV_CURRENT_TEXTS[tag] in SYSTEMS[f"auv-{tag}-sta"].description


def test_figure_of_a_current_the_paper_does_not_show(tmp_path, monkeypatch):
    """A current added to the scenario table gets its figure, without a paper figure number."""
    monkeypatch.setitem(plan.AUV_CURRENT_TEXTS, "fast3", "fast current (52)")
    t = np.linspace(0.0, 30.0, 301)
    traces = dict({name: np.sin(t + k) for k, name in enumerate(AUV_OUTPUTS)}, time=t)
    outcomes = [{"run": Run("auv", "fast3", c, "default", 1e-3, 30.0), "status": "ok", "rows": [], "traces": traces,
                 "zoom": None} for c in PAPER_CONTROLLERS]
    results = report.Results(report.QUICK, outcomes)
    assert figures.auv_title(results, "fast3", "diving") == (
        "AUV diving, fast current (52), 20 % uncertainty; h = 0.001 s, default readings (dotted: fin limit)")
    assert figures.auv_title(results, "slow", "steering") == ("AUV steering, slow current (49), 20 % uncertainty: "
                                                              "paper Fig. 12; h = 0.001 s, default readings (dotted: "
                                                              "fin limit)")
    path = figures.figure_auv(results, "fast3", "diving", tmp_path / "auv-fast3-diving.png")
    assert path.is_file() and path.stat().st_size > 10_000


def test_metric_rows_do_not_depend_on_the_completion_order():
    """Runs equal but for the horizon (the step comparison at the default step): the longer first."""
    longer, shorter = (Run("auv", "fast2", "sta", "default", 1e-3, stop) for stop in (30.0, 10.0))
    rows_of = [{"scope": plane, "u_max": 1.0} for plane in PLANES]
    for completed in ((longer, shorter), (shorter, longer)):
        outcomes = [{"run": run, "status": "ok", "rows": rows_of} for run in completed]
        rows = render.metric_rows(report.Results(report.QUICK, outcomes))
        assert [(row["plane"], row["stop_time"]) for row in rows] == [
            ("diving", 30.0), ("diving", 10.0), ("steering", 30.0), ("steering", 10.0)]
