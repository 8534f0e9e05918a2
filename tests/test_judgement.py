"""The report's judgement on hand-made cases: every rule, every metric reduction, the verdict logic.

Rules are fed fake Results holding hand-written metric values; reductions are fed synthetic
tables whose metrics are known in closed form (an alternating command, a sine, first-order
step responses, e_hat = e minus a constant). Each case is chosen so that a rule that is
inverted or always passes, or a reduction that computes another number, fails a test.
"""
import dataclasses
import math

import numpy as np
import pytest

from auv_cosim.ssp.scenarios import SYSTEMS, with_parameters
from auv_cosim.study import metrics
from auv_cosim.study import run_metrics
from auv_cosim.study.report import judge, plan
from auv_cosim.study.report.plan import QUICK, Run
from auv_cosim.study.report.run import Results
from auv_cosim.study.run_metrics import benchmark_metrics, depth_settling, plane_metrics

SAME = lambda run: run  # noqa: E731 - the default setting: every run is itself
LN50 = math.log(50.0)  # a first-order response enters the 2 % band after tau ln 50
H = 2.0 ** -10  # a binary step: every grid time and span boundary below is exact


def grid(duration, h=H):
    return np.arange(int(round(duration / h)) + 1) * h


def auv_results(values):
    """Results whose AUV runs (QUICK step and horizon) hold {(current, controller[, reading]): {plane: metrics}}."""
    outcomes = []
    for key, planes in values.items():
        current, controller, reading = key if len(key) == 3 else key + ("default",)
        run = Run("auv", current, controller, reading, QUICK.auv_step, QUICK.auv_stop)
        outcomes.append({"run": run, "status": "ok", "rows": [dict(row, scope=p) for p, row in planes.items()]})
    return Results(QUICK, outcomes)


def bench_results(values):
    """Results whose benchmark runs (QUICK step and horizon) hold {(disturbance, controller[, reading]): metrics}."""
    outcomes = []
    for key, row in values.items():
        scenario, controller, reading = key if len(key) == 3 else key + ("default",)
        run = Run("benchmark", scenario, controller, reading, QUICK.benchmark_step, QUICK.benchmark_stop)
        outcomes.append({"run": run, "status": "ok", "rows": [dict(row, scope="states")]})
    return Results(QUICK, outcomes)


# The paper's reference (section 6): heading 0.5 sin(0.1 t) rad, depth steps of 2 m (z up: to -2 m)
# every 40 s from t = 10 s, smoothed by 1/(1.5 s + 1)^3.
PAPER_REFERENCE = {
    "heading": {"mode": "sine", "offset": 0.0, "amplitude": 0.5, "start_time": 0.0, "period": 0.0, "tau": 1.0,
                "omega": 0.1, "phase": 0.0},
    "depth": {"mode": "steps", "offset": 0.0, "amplitude": -2.0, "start_time": 10.0, "period": 40.0, "tau": 1.5,
              "omega": 0.0, "phase": 0.0},
}


def use_reference(monkeypatch, **changes):
    """Make run_metrics.reference_defaults() return the paper's reference with {signal: {parameter: value}} changed."""
    reference = {signal: dict(values, **changes.get(signal, {})) for signal, values in PAPER_REFERENCE.items()}
    monkeypatch.setattr(run_metrics, "reference_defaults", lambda: reference)


def test_the_reference_fmu_defaults_are_the_papers_reference():
    """The rules below scale tracking errors by these amplitudes: 2 m depth steps, 0.5 rad heading."""
    defaults = run_metrics.reference_defaults()
    for signal, expected in PAPER_REFERENCE.items():
        for key in ("mode", "offset", "amplitude", "start_time", "period", "omega"):
            assert defaults[signal][key] == expected[key], (signal, key)
    assert plan.reference_amplitudes() == {"diving": 2.0, "steering": 0.5}


# --- the rules ------------------------------------------------------------------------------------------

def test_converged_and_not_converged():
    results = bench_results({("slow", "sta"): {"last_quarter_max": 5e-4}, ("fast", "sta"): {"last_quarter_max": 2e-2},
                             ("slow", "ude"): {"last_quarter_max": 5e-3}})
    check = judge.converged(results, SAME, "slow", "sta")
    assert (check.value, check.relation, check.bound, check.passed) == (5e-4, "<=", 1e-3, True)
    assert not judge.converged(results, SAME, "fast", "sta").passed
    assert judge.not_converged(results, SAME, "fast", "sta").passed  # 2e-2 >= 1e-2
    assert not judge.not_converged(results, SAME, "slow", "sta").passed
    # 5e-3 lies between the bounds: it neither converges nor fails to
    assert not judge.converged(results, SAME, "slow", "ude").passed
    assert not judge.not_converged(results, SAME, "slow", "ude").passed


def test_smoother_is_the_ratio_of_chattering_rms():
    results = bench_results({("slow", "signdo"): {"chatter_rms": 1.0}, ("slow", "sta"): {"chatter_rms": 0.05},
                             ("slow", "ude"): {"chatter_rms": 0.2}})
    smooth = judge.smoother(results, SAME, "benchmark", "slow", "states", "sta", "signdo")
    assert smooth.value == pytest.approx(20.0) and smooth.passed
    rough = judge.smoother(results, SAME, "benchmark", "slow", "states", "ude", "signdo")
    assert rough.value == pytest.approx(5.0) and not rough.passed
    auv = auv_results({("fast1", "signdo"): {"diving": {"chatter_rms": 0.3}, "steering": {"chatter_rms": 0.3}},
                       ("fast1", "sta"): {"diving": {"chatter_rms": 0.01}, "steering": {"chatter_rms": 0.1}}})
    assert judge.smoother(auv, SAME, "auv", "fast1", "diving", "sta", "signdo").value == pytest.approx(30.0)
    assert judge.smoother(auv, SAME, "auv", "fast1", "diving", "sta", "signdo").passed
    assert not judge.smoother(auv, SAME, "auv", "fast1", "steering", "sta", "signdo").passed  # ratio 3


def test_precise_divides_by_each_planes_own_amplitude():
    """0.03 is 1.5 % of the 2 m depth step but 6 % of the 0.5 rad heading amplitude."""
    results = auv_results({("slow", "sta"): {"diving": {"tracking_rms": 0.03}, "steering": {"tracking_rms": 0.03}}})
    diving = judge.precise(results, SAME, "slow", "diving", "sta")
    assert diving.value == pytest.approx(0.015) and diving.passed
    steering = judge.precise(results, SAME, "slow", "steering", "sta")
    assert steering.value == pytest.approx(0.06) and not steering.passed
    assert judge.imprecise(results, SAME, "slow", "steering", "sta").passed
    assert not judge.imprecise(results, SAME, "slow", "diving", "sta").passed


def test_better_compares_with_the_best_of_the_others():
    plane = lambda rms: {"steering": {"tracking_rms": rms}}  # noqa: E731
    rms = {("fast1", "sta"): 0.15, ("fast1", "ude"): 0.4, ("fast1", "signdo"): 0.25,
           ("fast2", "sta"): 0.1, ("fast2", "ude"): 0.4, ("fast2", "signdo"): 0.25}
    results = auv_results({key: plane(value) for key, value in rms.items()})
    close = judge.better(results, SAME, "fast1", "steering")
    assert close.value == pytest.approx(0.6) and not close.passed  # 0.15 / 0.25: not half of the best other
    assert close.runs[1:] == (results.run("auv", "fast1", "signdo"), results.run("auv", "fast1", "ude"))
    clear = judge.better(results, SAME, "fast2", "steering")
    assert clear.value == pytest.approx(0.4) and clear.passed


def test_deteriorates_is_fast_over_slow():
    plane = lambda rms: {"diving": {"tracking_rms": rms}}  # noqa: E731
    results = auv_results({("fast1", "ude"): plane(0.5), ("slow", "ude"): plane(0.2),
                           ("fast1", "signdo"): plane(0.3), ("slow", "signdo"): plane(0.2)})
    worse = judge.deteriorates(results, SAME, "fast1", "diving", "ude")
    assert worse.value == pytest.approx(2.5) and worse.passed
    mild = judge.deteriorates(results, SAME, "fast1", "diving", "signdo")
    assert mild.value == pytest.approx(1.5) and not mild.passed


def test_estimates_is_the_estimation_error_relative_to_e():
    results = auv_results({("slow", "sta"): {"steering": {"estimation_rms": 0.05, "e_rms": 1.0}},
                           ("slow", "ude"): {"steering": {"estimation_rms": 0.3, "e_rms": 1.0}}})
    good = judge.estimates(results, SAME, "slow", "steering", "sta")
    assert (good.value, good.bound, good.passed) == (0.05, judge.ESTIMATES, True)
    poor = judge.estimates(results, SAME, "slow", "steering", "ude")
    assert poor.value == pytest.approx(0.3) and not poor.passed


def test_within_fins_is_max_u_against_the_fin_limit():
    assert metrics.FIN_LIMIT == pytest.approx(math.radians(20.0), abs=1e-3)  # +-20 deg of the NPS AUV II
    results = auv_results({("fast2", "sta"): {"diving": {"u_max": 0.3}, "steering": {"u_max": 0.5}}})
    inside = judge.within_fins(results, SAME, "fast2", "diving", "sta")
    assert (inside.value, inside.relation, inside.bound, inside.passed) == (0.3, "<=", metrics.FIN_LIMIT, True)
    assert not judge.within_fins(results, SAME, "fast2", "steering", "sta").passed


def _settling(sta, ude, signdo):
    return auv_results({("slow", c): {"diving": {"settling_max": value}}
                        for c, value in (("sta", sta), ("ude", ude), ("signdo", signdo))})


def test_faster_allows_the_slack_over_the_best_other():
    check = judge.faster(_settling(3.0, 3.05, 5.0), SAME, "slow")
    assert check.value == 3.0 and check.bound == pytest.approx(3.05 + judge.SETTLING_SLACK) and check.passed
    assert judge.faster(_settling(3.1, 3.05, 5.0), SAME, "slow").passed  # within 0.1 s of the best
    late = judge.faster(_settling(3.3, 3.05, 5.0), SAME, "slow")
    assert late.bound == pytest.approx(3.15) and not late.passed


def test_faster_ignores_others_that_never_settle():
    assert judge.faster(_settling(3.0, math.nan, 2.95), SAME, "slow").bound == pytest.approx(3.05)
    assert not judge.faster(_settling(3.0, math.nan, math.nan), SAME, "slow").passed  # no one to compare with
    assert not judge.faster(_settling(math.nan, 3.0, 3.0), SAME, "slow").passed  # STA never settles


RULES = {
    "converged": lambda r: judge.converged(r, SAME, "slow", "sta"),
    "not_converged": lambda r: judge.not_converged(r, SAME, "fast", "sta"),
    "smoother": lambda r: judge.smoother(r, SAME, "benchmark", "slow", "states", "sta", "signdo"),
    "precise": lambda r: judge.precise(r, SAME, "slow", "diving", "sta"),
    "imprecise": lambda r: judge.imprecise(r, SAME, "fast2", "diving", "ude"),
    "better": lambda r: judge.better(r, SAME, "fast1", "steering"),
    "deteriorates": lambda r: judge.deteriorates(r, SAME, "fast1", "steering", "ude"),
    "estimates": lambda r: judge.estimates(r, SAME, "slow", "steering", "sta"),
    "within_fins": lambda r: judge.within_fins(r, SAME, "fast2", "diving", "sta"),
    "faster": lambda r: judge.faster(r, SAME, "slow"),
}


@pytest.mark.parametrize("rule", RULES)
def test_a_rule_on_runs_that_were_not_simulated_fails(rule):
    check = RULES[rule](Results(QUICK, []))
    assert math.isnan(check.value) and not check.passed


@pytest.mark.parametrize("rule", RULES)
def test_a_rule_on_a_failed_run_fails(rule):
    failed = [{"run": run, "status": "failed: diverged", "rows": []} for run in plan.plan_runs(QUICK)]
    check = RULES[rule](Results(QUICK, failed))
    assert math.isnan(check.value) and not check.passed


def test_check_relations_and_nan():
    assert judge.Check("x", 1.0, "<=", 1.0, ()).passed and not judge.Check("x", 1.1, "<=", 1.0, ()).passed
    assert judge.Check("x", 1.0, ">=", 1.0, ()).passed and not judge.Check("x", 0.9, ">=", 1.0, ()).passed
    assert not judge.Check("x", math.nan, ">=", 1.0, ()).passed
    assert not judge.Check("x", 1.0, "<=", math.nan, ()).passed
    assert judge.Check("max|u|", 0.5, "<=", 0.349, ()).text() == "max|u| = 0.5 (rule: <= 0.349)"


# --- settings and the verdict ---------------------------------------------------------------------------

def _reading(name, controllers):
    return judge.Setting(name, name, lambda run: dataclasses.replace(run, reading=name)
                         if run.controller in controllers else run)


HAND_SETTINGS = [judge.Setting("default", "as built", SAME), _reading("alt", ("sta",)), _reading("other", ("ude",)),
                 _reading("part", ("sta",))]
TWO_CONVERGE = judge.Claim("two", "test", "STA converges under both", "both converge",
                           lambda r, s: [judge.converged(r, s, "slow", "sta"), judge.converged(r, s, "fast", "sta")])


def _verdict_of(values, claim=TWO_CONVERGE):
    """evaluate() on benchmark runs {(disturbance, reading): last_quarter_max} of STA."""
    results = bench_results({(scenario, "sta", reading): {"last_quarter_max": value}
                             for (scenario, reading), value in values.items()})
    return judge.evaluate(claim, results, HAND_SETTINGS)


def test_a_claim_holds_when_every_setting_passes():
    evaluated, verdict = _verdict_of({("slow", "default"): 1e-4, ("fast", "default"): 2e-4,
                                      ("slow", "alt"): 3e-4, ("fast", "alt"): 4e-4})
    assert verdict == "holds"
    # "other" changes no run of the claim and "part" has none of its runs: neither is evaluated
    assert [(s.name, scope, passed) for s, _, scope, passed in evaluated] == [("default", "", True), ("alt", "", True)]
    assert [c.value for c in evaluated[1][1]] == [3e-4, 4e-4]


def test_a_claim_holds_only_under_the_passing_settings():
    _, verdict = _verdict_of({("slow", "default"): 1e-4, ("fast", "default"): 2e-4,
                              ("slow", "alt"): 3e-4, ("fast", "alt"): 5e-3})
    assert verdict == "holds only under default (fails under alt)"
    _, verdict = _verdict_of({("slow", "default"): 1e-4, ("fast", "default"): 5e-3,
                              ("slow", "alt"): 3e-4, ("fast", "alt"): 4e-4})
    assert verdict == "holds only under alt (fails under default)"


def test_a_setting_simulated_for_part_of_the_runs_is_starred():
    """'part' has only the slow run: its fast check keeps the default run, and its name gets a *."""
    evaluated, verdict = _verdict_of({("slow", "default"): 1e-4, ("fast", "default"): 2e-4,
                                      ("slow", "alt"): 3e-4, ("fast", "alt"): 5e-3, ("slow", "part"): 6e-4})
    assert verdict == "holds only under default, part* (fails under alt)"
    part = evaluated[-1]
    assert part[0].name == "part" and part[2] == "*"
    assert [(c.runs[0].reading, c.value) for c in part[1]] == [("part", 6e-4), ("default", 2e-4)]


def test_a_claim_does_not_hold_when_no_setting_passes():
    _, verdict = _verdict_of({("slow", "default"): 1e-4, ("fast", "default"): 5e-3,
                              ("slow", "alt"): 2e-3, ("fast", "alt"): 4e-4})
    assert verdict == "does not hold"


def test_a_claim_is_evaluated_only_under_its_own_settings():
    restricted = judge.Claim("two", "test", "quote", "rule", TWO_CONVERGE.checks, settings=("part",))
    evaluated, verdict = _verdict_of({("slow", "default"): 1e-4, ("fast", "default"): 2e-4,
                                      ("slow", "alt"): 3e-4, ("fast", "alt"): 5e-3, ("slow", "part"): 6e-4},
                                     restricted)
    assert [s.name for s, _, _, _ in evaluated] == ["default", "part"] and verdict == "holds"


def test_the_reports_settings_substitute_the_documented_runs():
    """Readings change their own controllers' runs (fin saturation: every AUV run); steps change one family."""
    by_name = {s.name: s.substitute for s in judge.settings(QUICK)}
    assert list(by_name) == ["default", "sta-input", "signdo-sigma", "fin-saturation", "benchmark-h=0.001",
                             "auv-h=0.0001"]
    bench = lambda c: Run("benchmark", "fast", c, "default", 1e-4, 10.0)  # noqa: E731
    auv = lambda c: Run("auv", "fast2", c, "default", 1e-3, 30.0)  # noqa: E731
    assert by_name["sta-input"](bench("sta")).reading == "sta-input" and by_name["sta-input"](auv("ude")) == auv("ude")
    assert by_name["signdo-sigma"](auv("signdo")).reading == "signdo-sigma"
    assert by_name["signdo-sigma"](bench("sta")) == bench("sta")
    assert {by_name["fin-saturation"](auv(c)).reading for c in ("signdo", "ude", "sta")} == {"fin-saturation"}
    assert by_name["fin-saturation"](bench("sta")) == bench("sta")
    assert by_name["benchmark-h=0.001"](bench("ude")).step == 1e-3
    assert by_name["benchmark-h=0.001"](auv("ude")) == auv("ude")
    assert (by_name["auv-h=0.0001"](auv("sta")).step, by_name["auv-h=0.0001"](auv("sta")).stop_time) == (1e-4, 10.0)
    assert by_name["auv-h=0.0001"](bench("sta")) == bench("sta")


def test_contribution_v_is_the_conjunction_of_i_to_iv():
    results = Results(QUICK, [])
    parts = [judge.claim_named(f"contribution-{n}").checks(results, SAME) for n in ("i", "ii", "iii", "iv")]
    joined = judge.claim_named("contribution-v").checks(results, SAME)
    assert [c.label for c in joined] == [c.label for part in parts for c in part]
    with pytest.raises(KeyError, match="claim 'contribution-vi': no such claim"):
        judge.claim_named("contribution-vi")


# --- the reference steps and amplitudes -----------------------------------------------------------------

def test_depth_steps_alternate_between_offset_and_offset_plus_amplitude(monkeypatch):
    use_reference(monkeypatch)
    assert run_metrics.depth_steps("auv-slow-sta", 100.0) == [(10.0, 0.0, -2.0), (50.0, -2.0, 0.0), (90.0, 0.0, -2.0)]
    assert run_metrics.depth_steps("auv-slow-sta", 10.0) == []  # the first switch is at the stop time
    assert run_metrics.depth_steps("auv-slow-sta", 10.5) == [(10.0, 0.0, -2.0)]
    use_reference(monkeypatch, depth={"period": 0.0, "offset": 1.0})
    assert run_metrics.depth_steps("auv-slow-sta", 100.0) == [(10.0, 1.0, -1.0)]  # period 0: one switch only
    use_reference(monkeypatch, depth={"mode": "sine"})
    assert run_metrics.depth_steps("auv-slow-sta", 100.0) == []


def test_reference_amplitudes_are_each_signals_own(monkeypatch):
    use_reference(monkeypatch, heading={"amplitude": 0.7}, depth={"amplitude": -3.0})
    assert plan.reference_amplitudes() == {"diving": 3.0, "steering": 0.7}
    system = SYSTEMS["auv-slow-sta"]
    bound = with_parameters(system, {"reference": {"heading_amplitude": -0.4}}, system.name)
    table = {**SYSTEMS, "auv-slow-sta": bound}  # a binding in the table wins over the default
    monkeypatch.setattr(run_metrics, "SYSTEMS", table)
    assert plan.reference_amplitudes() == {"diving": 3.0, "steering": 0.4}


# --- the reductions of a table --------------------------------------------------------------------------

def alternating(t, mean, amplitude):
    """mean + amplitude (-1)^k: switching every sample. Its centred (2m+1)-sample average is
    mean +- amplitude / (2m + 1), so the chattering residual is +-amplitude (1 - 1/(2m + 1))."""
    return mean + amplitude * np.where(np.arange(len(t)) % 2 == 0, 1.0, -1.0)


def window_samples(h=H):
    return 2 * int(round(metrics.CHATTER_WINDOW / (2 * h))) + 1


def test_benchmark_metrics_of_closed_form_signals():
    """8 s at h = 2^-10: the last quarter is t >= 6 s, 2049 samples starting with an even k."""
    t = grid(8.0)
    e = 2.0 + np.sin(2 * math.pi * t)  # two whole periods on the last quarter
    table = {"time": t, "plant.x1": np.exp(-t), "plant.x2": -2 * np.exp(-t), "plant.x3": 0.5 * np.exp(-2 * t),
             "controller.u": alternating(t, 3.0, 0.5), "plant.e": e, "controller.e_hat": e - 0.25}
    row = benchmark_metrics(table, H)
    assert row["scope"] == "states"
    assert row["last_quarter_max"] == pytest.approx(2 * math.exp(-6.0), rel=1e-12)
    samples, positive = 2049, 1025
    assert row["u_max"] == 3.5
    assert row["u_rms"] == pytest.approx(math.sqrt(9.0 + 0.25 + 6 * 0.5 * (2 * positive - samples) / samples))
    assert row["chatter_rms"] == pytest.approx(0.5 * (1 - 1 / window_samples()), rel=1e-9)
    assert row["du_sign_changes_per_s"] == pytest.approx((samples - 2) / 2.0)
    assert row["u_variation_per_s"] == pytest.approx(1.0 * (samples - 1) / 2.0)
    assert row["estimation_rms"] == pytest.approx(0.25, rel=1e-12)  # RMS(e - e_hat)
    # mean of (2 + sin)^2 over the samples: 4 + mean(sin^2), sin^2 summing to 1024 over 2048 of them
    assert row["e_rms"] == pytest.approx(math.sqrt(4.0 + 1024 / samples), rel=1e-9)


def steering_table(duration):
    """psi - psi_r = 0.1 sin(pi t) after t = 5 s (5 before), u = 0.2 +- 0.3, e_hat = e - 0.3."""
    t = grid(duration)
    psi_r = 0.5 * np.sin(0.1 * t)
    e = 1.0 + np.sin(2 * math.pi * t)
    return {"time": t, "plant.psi": psi_r + np.where(t >= 5.0, 0.1 * np.sin(math.pi * t), 5.0),
            "reference.psi_r": psi_r, "steering.u": alternating(t, 0.2, 0.3), "plant.e_y": e,
            "steering.e_hat": e - 0.3}


def test_plane_metrics_of_closed_form_signals():
    """25 s: the metrics span t >= 5 s, ten periods of the tracking error, 20481 samples."""
    row = plane_metrics(steering_table(25.0), "steering", "auv-slow-sta", H, 25.0)
    samples = 20481
    assert row["scope"] == "steering" and "settling_max" not in row
    assert row["tracking_rms"] == pytest.approx(0.1 / math.sqrt(2) * math.sqrt((samples - 1) / samples), rel=1e-9)
    assert row["tracking_iae"] == pytest.approx(0.1 * 20.0 * 2 / math.pi, rel=1e-5)  # int |0.1 sin(pi t)| dt
    assert row["tracking_max"] == pytest.approx(0.1, rel=1e-12)
    assert row["u_max"] == pytest.approx(0.5) and row["over_limit"] is True
    assert row["time_over_limit"] == pytest.approx(10241 / samples)  # the samples at 0.5, not those at -0.1
    assert row["chatter_rms"] == pytest.approx(0.3 * (1 - 1 / window_samples()), rel=1e-9)
    assert row["estimation_rms"] == pytest.approx(0.3, rel=1e-12)
    assert row["e_rms"] == pytest.approx(math.sqrt(1.0 + 10240 / samples), rel=1e-9)


def test_plane_metrics_of_a_short_run_skip_its_first_half():
    """A 6 s record: the transient is min(5 s, 3 s). The error is 5 before 3 s, 0.2 on the 2048 samples of
    [3 s, 5 s), 0.1 on the 1025 of [5 s, 6 s]."""
    table = steering_table(6.0)
    t = table["time"]
    table["plant.psi"] = table["reference.psi_r"] + np.select([t < 3.0, t < 5.0], [5.0, 0.2], 0.1)
    row = plane_metrics(table, "steering", "auv-slow-sta", H, 6.0)
    assert row["tracking_rms"] == pytest.approx(math.sqrt((2048 * 0.2 ** 2 + 1025 * 0.1 ** 2) / 3073), rel=1e-9)
    assert row["tracking_max"] == pytest.approx(0.2)


def first_order_steps(t, steps, taus):
    """Through each (time, before, after): after + (before - after) exp(-(t - time) / tau), until the next step."""
    y = np.full_like(t, steps[0][1])
    for k, ((start, before, after), tau) in enumerate(zip(steps, taus)):
        span = (t >= start) & (t < (steps[k + 1][0] if k + 1 < len(steps) else np.inf))
        y[span] = after + (before - after) * np.exp(-(t[span] - start) / tau)
    return y


def diving_table(duration, taus=(0.5, 0.8, 1.0), h=2.0 ** -8):
    """After each paper depth step (10, 50, 90 s) z_r settles with tau 0.2, 0.3, 0.25 s, z with the given taus."""
    t = grid(duration, h)
    steps = [(10.0, 0.0, -2.0), (50.0, -2.0, 0.0), (90.0, 0.0, -2.0)]
    e = np.cos(t)
    return {"time": t, "plant.z": first_order_steps(t, steps, taus),
            "reference.z_r": first_order_steps(t, steps, (0.2, 0.3, 0.25)), "diving.u": np.sin(t), "plant.e_z": e,
            "diving.e_hat": e - 0.1}


def test_depth_settling_is_the_longest_over_the_steps(monkeypatch):
    use_reference(monkeypatch)
    h = 2.0 ** -8
    times = depth_settling(diving_table(100.0), "auv-slow-sta", 100.0)
    assert times["settling_max"] == pytest.approx(1.0 * LN50, abs=h)  # the third step, the slowest
    assert times["settling_reference"] == pytest.approx(0.3 * LN50, abs=h)
    row = plane_metrics(diving_table(100.0), "diving", "auv-slow-sta", h, 100.0)
    assert (row["settling_max"], row["settling_reference"]) == (times["settling_max"], times["settling_reference"])
    assert row["estimation_rms"] == pytest.approx(0.1, rel=1e-12)


def test_depth_settling_leaves_out_a_step_the_reference_has_not_settled_after(monkeypatch):
    """Stopping at 90.5 s: z_r needs 0.25 ln 50 = 1 s after the third step, so only the first two count."""
    use_reference(monkeypatch)
    times = depth_settling(diving_table(90.5), "auv-slow-sta", 90.5)
    assert times["settling_max"] == pytest.approx(0.8 * LN50, abs=2.0 ** -8)


def test_depth_settling_is_nan_when_z_does_not_settle_after_a_step(monkeypatch):
    use_reference(monkeypatch)
    table = diving_table(100.0)
    t = table["time"]
    last = t >= 90.0
    table["plant.z"][last] = -2.0 + 0.5 * np.sin(t[last])  # around -2 m, never within 2 % of the step to the end
    times = depth_settling(table, "auv-slow-sta", 100.0)
    assert math.isnan(times["settling_max"])
    assert times["settling_reference"] == pytest.approx(0.3 * LN50, abs=2.0 ** -8)
