"""Which runs, planes, controllers and settings each claim of the report reads, written from its sentence.

Every claim's checks are evaluated on Results holding every run of the full report's plan
(auv_cosim.study.report.plan.plan_runs(FULL)) with synthetic metrics, recording each number a
check reads: (family, current, controller, plane or "states", metric). The expected reads are
written below from the claim's sentence in the paper and the definitions of the rules'
phrases (judge.py's rule docstrings: "tracks precisely" is the plane's RMS tracking error,
"within acceptable control signals" its max |u|, ...), with the paper's currents: (49) the
slow current (Figs. 11-12), (50) fast1 (Figs. 13-14), (51) fast2 (Figs. 15-16); the
benchmark's sin(0.2 t) and 5 sin(1.2 t) (Sec. 3.2.4). Any change of a current, plane,
controller, metric or relation in a claim changes what it reads, and fails here; so does a
check that ignores the setting it is evaluated under.
"""
import math

import pytest

from auv_cosim.study.report import judge
from auv_cosim.study.report.plan import AUV_CURRENT_TEXTS, BENCHMARK_DISTURBANCES, FULL, plan_runs
from auv_cosim.study.report.run import Results

PLANES = ("diving", "steering")
PAPER = ("sta", "ude", "signdo")


# --- the phrases of the sentences, as the numbers they read (judge.py's rule docstrings) ---------------------

def tracks(current, plane, controller):
    """"tracks precisely": the plane's RMS tracking error (over the reference's amplitude) is small."""
    return "<=", {("auv", current, controller, plane, "tracking_rms")}


def fails_to_track(current, plane, controller):
    """"fails to reject it": the same number, large."""
    return ">=", tracks(current, plane, controller)[1]


def estimates(current, plane, controller):
    """"estimates the lumped uncertainty": RMS(e - e_hat) against RMS(e) on the plane."""
    return "<=", {("auv", current, controller, plane, "estimation_rms"), ("auv", current, controller, plane, "e_rms")}


def within_fins(current, plane, controller):
    """"within acceptable control signals": the plane's max |u|."""
    return "<=", {("auv", current, controller, plane, "u_max")}


def smoother(family, current, scope, smooth, rough="signdo"):
    """"smooth compared to signDO" / "signDO chatters": the two controllers' chattering RMS."""
    return ">=", {(family, current, smooth, scope, "chatter_rms"), (family, current, rough, scope, "chatter_rms")}


def better(current, plane):
    """"STA counters the uncertainties better / fast following accuracy as compared to UDE and signDO": the
    three paper controllers' RMS tracking errors."""
    return "<=", {("auv", current, controller, plane, "tracking_rms") for controller in PAPER}


def deteriorates(current, plane, controller):
    """"deteriorates" under a fast current: its RMS tracking error there and under the slow current (49)."""
    return ">=", {("auv", current, controller, plane, "tracking_rms"),
                  ("auv", "slow", controller, plane, "tracking_rms")}


def converges(disturbance, controller):
    """Benchmark "states converge": max |x| over the last quarter, small."""
    return "<=", {("benchmark", disturbance, controller, "states", "last_quarter_max")}


def does_not_converge(disturbance, controller):
    return ">=", converges(disturbance, controller)[1]


def settles_first(current):
    """"faster convergence": the depth settling times of the three paper controllers."""
    return "<=", {("auv", current, controller, "diving", "settling_max") for controller in PAPER}


# --- each claim: its source in the paper, the current tags its sentence names, and its checks ----------------

CONTRIBUTIONS = {
    "contribution-i": [converges(d, "sta") for d in ("slow", "fast")],
    "contribution-ii": [tracks(c, p, "sta") for c in ("slow", "fast1", "fast2") for p in PLANES]
    + [settles_first(c) for c in ("slow", "fast1", "fast2")],
    "contribution-iii": [smoother("benchmark", d, "states", "sta") for d in ("slow", "fast")]
    + [smoother("auv", c, p, "sta") for c in ("slow", "fast1", "fast2") for p in PLANES],
    "contribution-iv": [better(c, p) for c in ("fast1", "fast2") for p in PLANES],
}
SENTENCES = {
    # "STA-SMC is effective in compensating the uncertainties in hydrodynamic parameters": the slow current (49),
    # both planes tracked, the lumped uncertainty estimated on both planes
    "abstract-a": ("Abstract", [tracks("slow", p, "sta") for p in PLANES] + [estimates("slow", p, "sta")
                                                                             for p in PLANES]),
    # "it rejects ... fast and high magnitude underwater ocean currents": (50) and (51), both planes, within the fins
    "abstract-b": ("Abstract", [tracks(c, p, "sta") for c in ("fast1", "fast2") for p in PLANES]
                   + [within_fins(c, p, "sta") for c in ("fast1", "fast2") for p in PLANES]),
    "contribution-i": ("Contribution (i)", CONTRIBUTIONS["contribution-i"]),
    "contribution-ii": ("Contribution (ii)", CONTRIBUTIONS["contribution-ii"]),
    "contribution-iii": ("Contribution (iii)", CONTRIBUTIONS["contribution-iii"]),
    "contribution-iv": ("Contribution (iv)", CONTRIBUTIONS["contribution-iv"]),
    "contribution-v": ("Contribution (v)", [check for checks in CONTRIBUTIONS.values() for check in checks]),
    "bench-signdo": ("Sec. 3.2.4, Figs. 4, 7", [converges("slow", "signdo"), does_not_converge("fast", "signdo"),
                                                smoother("benchmark", "slow", "states", "ude"),
                                                smoother("benchmark", "slow", "states", "sta")]),
    "bench-ude": ("Sec. 3.2.4, Figs. 5, 8", [smoother("benchmark", d, "states", "ude") for d in ("slow", "fast")]
                  + [converges("slow", "ude"), does_not_converge("fast", "ude")]),
    "bench-sta": ("Sec. 3.2.4, Figs. 6, 9", [converges(d, "sta") for d in ("slow", "fast")]
                  + [smoother("benchmark", d, "states", "sta") for d in ("slow", "fast")]),
    # Fig. 11: depth (the diving plane) under the slow current
    "fig-11": ("Sec. 6, Fig. 11", [tracks("slow", "diving", c) for c in PAPER]
               + [smoother("auv", "slow", "diving", c) for c in ("sta", "ude")]),
    # Fig. 12: steering under the slow current, and the estimates of STA and UDE
    "fig-12": ("Sec. 6, Fig. 12", [tracks("slow", "steering", c) for c in PAPER]
               + [smoother("auv", "slow", "steering", c) for c in ("sta", "ude")]
               + [estimates("slow", "steering", c) for c in ("sta", "ude")]),
    # Figs. 13-14: the fast current (50), fast1
    "figs-13-14": ("Sec. 6, Figs. 13, 14", [better("fast1", p) for p in PLANES]
                   + [deteriorates("fast1", p, c) for p in PLANES for c in ("ude", "signdo")]
                   + [smoother("auv", "fast1", p, "ude") for p in PLANES]),
    # Figs. 15-16: the fast current (51), fast2
    "figs-15-16": ("Sec. 6, Figs. 15, 16", [fails_to_track("fast2", p, c) for p in PLANES for c in ("ude", "signdo")]
                   + [tracks("fast2", p, "sta") for p in PLANES]
                   + [smoother("auv", "fast2", p, "sta") for p in PLANES]
                   + [within_fins("fast2", p, "sta") for p in PLANES]),
}

# The settings each claim is judged under, in the full report (judge.evaluate): a setting counts when the plan
# simulated it for some of the claim's runs ("*" when for only part of its checks). The plan (plan.FULL)
# simulates: sta-input for STA everywhere, signdo-sigma for signDO on the benchmark only, fin saturation for
# every AUV run, the coarser benchmark steps for every benchmark run, and h = 1e-4 on the AUV under (51) only.
SETTINGS = {
    "abstract-a": ["default", "sta-input", "fin-saturation"],
    "abstract-b": ["default", "sta-input", "fin-saturation", "auv-h=0.0001*"],
    "contribution-i": ["default", "sta-input", "benchmark-h=0.001", "benchmark-h=0.01"],
    "contribution-ii": ["default", "sta-input", "fin-saturation", "auv-h=0.0001*"],
    "contribution-iii": ["default", "sta-input", "signdo-sigma*", "fin-saturation*", "benchmark-h=0.001*",
                         "benchmark-h=0.01*", "auv-h=0.0001*"],
    "contribution-iv": ["default", "sta-input", "fin-saturation", "auv-h=0.0001*"],
    "contribution-v": ["default", "sta-input", "signdo-sigma*", "fin-saturation*", "benchmark-h=0.001*",
                       "benchmark-h=0.01*", "auv-h=0.0001*"],
    "bench-signdo": ["default", "sta-input*", "signdo-sigma", "benchmark-h=0.001", "benchmark-h=0.01"],
    "bench-ude": ["default", "signdo-sigma*", "benchmark-h=0.001", "benchmark-h=0.01"],
    "bench-sta": ["default", "sta-input", "signdo-sigma*", "benchmark-h=0.001", "benchmark-h=0.01"],
    "fig-11": ["default", "sta-input*", "fin-saturation"],
    "fig-12": ["default", "sta-input*", "fin-saturation"],
    "figs-13-14": ["default", "sta-input*", "fin-saturation"],
    "figs-15-16": ["default", "sta-input*", "fin-saturation", "auv-h=0.0001"],
}


class Recording(Results):
    """Every run of the full report's plan, each metric 1.0; records each (run, scope, metric) a check reads."""

    def __init__(self):
        super().__init__(FULL, [{"run": run, "status": "ok", "rows": []} for run in plan_runs(FULL)])
        self.reads = []

    def measured(self, run, scope, metric):
        self.reads.append((run, scope, metric))
        return 1.0 if self.has(run) else math.nan


def _what(run):
    return run.family, run.scenario, run.controller


def _read_by(claim, results, substitute):
    """(the claim's checks, {(family, current, controller, scope, metric)} they read, [the runs they read])."""
    results.reads = []
    checks = claim.checks(results, substitute)
    reads = list(results.reads)
    return checks, {_what(run) + (scope, metric) for run, scope, metric in reads}, [run for run, _, _ in reads]


def test_every_claim_has_its_sentence_here():
    assert {claim.identifier for claim in judge.CLAIMS} == set(SENTENCES) == set(SETTINGS)


def test_the_currents_the_sentences_name_are_the_plans_tags():
    """The figures' currents: (49) slow, (50) fast1, (51) fast2; the benchmark's two disturbances."""
    assert AUV_CURRENT_TEXTS == {"slow": "slow current (49)", "fast1": "fast current (50)",
                                 "fast2": "fast current (51)"}
    assert BENCHMARK_DISTURBANCES == {"slow": "sin(0.2 t)", "fast": "5 sin(1.2 t)"}
    assert "(50)" in judge.claim_named("figs-13-14").quote and "(51)" in judge.claim_named("figs-15-16").quote
    assert "slow current" in judge.claim_named("fig-11").quote + judge.claim_named("fig-12").quote


@pytest.mark.parametrize("identifier", SENTENCES)
def test_a_claim_reads_exactly_what_its_sentence_names(identifier):
    source, expected = SENTENCES[identifier]
    claim = judge.claim_named(identifier)
    assert claim.source == source
    checks, reads, runs = _read_by(claim, Recording(), lambda run: run)
    assert reads == set().union(*(numbers for _, numbers in expected)), "what the claim reads"
    # check by check: the relation and the runs it uses (the same check twice counts twice)
    by_check = sorted((c.relation, sorted(_what(r) for r in c.runs)) for c in checks)
    assert by_check == sorted((relation, sorted({n[:3] for n in numbers})) for relation, numbers in expected)
    # under the default setting: the default readings at the report's own step and horizon
    for run in runs:
        step, stop = (FULL.auv_step, FULL.auv_stop) if run.family == "auv" else (FULL.benchmark_step,
                                                                                 FULL.benchmark_stop)
        assert (run.reading, run.step, run.stop_time) == ("default", step, stop), run


@pytest.mark.parametrize("identifier", SETTINGS)
def test_a_claim_is_judged_under_the_settings_that_change_its_runs(identifier):
    evaluated, _ = judge.evaluate(judge.claim_named(identifier), Recording(), judge.settings(FULL))
    assert [f"{setting.name}{scope}" for setting, _, scope, _ in evaluated] == SETTINGS[identifier]


@pytest.mark.parametrize("identifier", SETTINGS)
def test_under_a_setting_every_check_reads_the_runs_it_substitutes(identifier):
    """A check that ignored the setting (read a default run under it) would judge the default twice."""
    claim, results = judge.claim_named(identifier), Recording()
    for setting in judge.settings(FULL)[1:]:
        _, _, defaults = _read_by(claim, results, lambda run: run)
        _, _, runs = _read_by(claim, results, setting.substitute)
        assert runs == [setting.substitute(run) for run in defaults], setting.name
