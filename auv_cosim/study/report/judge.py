"""The paper's claims, the checks that test them, the rules and thresholds, and the verdicts.

Each claim is a list of checks (a measured number against a documented threshold); a
claim is evaluated under every setting that changes one of the runs its checks use (and
that has all of those runs). It "holds" when it passes under all of them, "holds only
under" the passing settings when some pass, and "does not hold" when none does.
A check on a failed or missing run has the value NaN and fails.
"""
import dataclasses
import math

from auv_cosim.study import metrics
from auv_cosim.study.report.plan import (BENCHMARK_DISTURBANCES, PAPER_AUV_CURRENTS, PAPER_BENCHMARK_CURRENTS,
                                         PAPER_CONTROLLERS, PAPER_FAST_CURRENTS, READINGS, label, reference_amplitudes)
from auv_cosim.study.run_metrics import PLANES

# readings a claim may be judged under; "sta-printed" (destabilising when S B < 0, and equal to
# "input" on the benchmark where S B > 0) and "nominal" (no disturbance) are shown in tables only
CLAIM_READINGS = ("sta-input", "signdo-sigma", "fin-saturation")

# Thresholds of the verdict rules (documented in report.md, section "Rules").
CONVERGED = 1e-3  # benchmark: max |x| over the last quarter below 0.1 % of |x0| = 1: "converges"
NOT_CONVERGED = 1e-2  # ... above 1 % of |x0|: "does not converge"
SMOOTHER = 10.0  # "smooth compared to X": chattering RMS at most 1/10 of X's
PRECISE = 0.02  # "tracks precisely": tracking RMS at most 2 % of the reference's amplitude
BETTER = 0.5  # "better accuracy than X": tracking RMS at most half of X's
DETERIORATES = 2.0  # "deteriorates under fast currents": RMS at least twice the slow-current RMS
ESTIMATES = 0.1  # "estimates e precisely": RMS(e - e_hat) at most 10 % of RMS(e)
SETTLING_SLACK = 0.1  # s: "faster convergence": depth settling time at most the others' + 0.1 s


def fmt(value):
    """A number as the report prints it: 3 significant digits, exponent form below 1e-2 and from 1e4."""
    if isinstance(value, float) and math.isnan(value):
        return "NaN"
    if isinstance(value, (float, int)) and value != 0 and (abs(value) < 1e-2 or abs(value) >= 1e4):
        return f"{value:.2e}"
    return f"{value:.3g}"


RELATIONS = {"<=": lambda value, bound: value <= bound, ">=": lambda value, bound: value >= bound,
             "<": lambda value, bound: value < bound}


@dataclasses.dataclass
class Check:
    """A measured number against a bound: passes when value <relation> bound, never when either is NaN."""

    label: str
    value: float
    relation: str  # "<=", ">=" or "<" (strictly below: a target such as "RMS < 1 deg")
    bound: float
    runs: tuple  # the runs the check uses

    @property
    def passed(self):
        if math.isnan(self.value) or math.isnan(self.bound):
            return False
        return RELATIONS[self.relation](self.value, self.bound)

    def text(self):
        return f"{self.label} = {fmt(self.value)} (rule: {self.relation} {fmt(self.bound)})"


class Setting:
    """A reading or a step size applied to the default runs: maps a default run to the run it replaces it with."""

    def __init__(self, name, text, substitute):
        self.name, self.text, self.substitute = name, text, substitute


def _reading_setting(reading):
    """The reading replaces the runs of the controllers it changes and, if it changes a plant-side component
    (fin saturation), every AUV run."""
    _, controllers, components = READINGS[reading]

    def substitute(run):
        touched = run.controller in controllers or (components and run.family == "auv")
        return dataclasses.replace(run, reading=reading) if touched else run

    return Setting(reading, READINGS[reading][0], substitute)


def settings(mode):
    """The default setting, then each claim reading, each coarser benchmark step and each other AUV step."""
    result = [Setting("default", f"default readings; benchmark h = {mode.benchmark_step:g} s, "
                                 f"{mode.benchmark_stop:g} s; AUV h = {mode.auv_step:g} s, {mode.auv_stop:g} s",
                      lambda run: run)]
    result += [_reading_setting(reading) for reading in CLAIM_READINGS]
    for h in mode.benchmark_coarse_steps:
        result.append(Setting(f"benchmark-h={h:g}", f"benchmark at h = {h:g} s (default readings)",
                              lambda run, h=h: dataclasses.replace(run, step=h) if run.family == "benchmark" else run))
    scenario, stop, steps = mode.step_effect
    for h in steps:
        if h == mode.auv_step:
            continue
        result.append(Setting(f"auv-h={h:g}", f"AUV at h = {h:g} s over {stop:g} s (default readings)",
                              lambda run, h=h, stop=stop: dataclasses.replace(run, step=h, stop_time=stop)
                              if run.family == "auv" else run))
    return result


class Claim:
    """A statement of the paper, the checks that test it and their settings."""

    def __init__(self, identifier, source, quote, rule, checks, settings=None):
        self.identifier, self.source, self.quote, self.rule = identifier, source, quote, rule
        self.checks = checks  # function (results, run lookup) -> [Check]
        self.settings = settings  # names of the settings it may be evaluated under (None: all)


def _under(claim, results, setting, base):
    """(checks, scope) of a claim under a setting: a check whose substituted runs were all simulated replaces its
    default; scope is "" if every check was replaced, "*" if some were, None if none was."""
    checks, covered = [], 0
    for check, default in zip(claim.checks(results, setting.substitute), base):
        if check.runs != default.runs and all(results.has(r) for r in check.runs):
            checks.append(check)
            covered += 1
        else:
            checks.append(default)
    if covered == 0:
        return checks, None
    return checks, "" if covered == len(base) else "*"


def verdict(evaluated):
    """'holds', 'holds only under <passing> (fails under <failing>)' or 'does not hold'."""
    passing = [f"{s.name}{scope}" for s, _, scope, ok in evaluated if ok]
    failing = [f"{s.name}{scope}" for s, _, scope, ok in evaluated if not ok]
    if not failing:
        return "holds"
    if passing:
        return f"holds only under {', '.join(passing)} (fails under {', '.join(failing)})"
    return "does not hold"


def evaluate(claim, results, all_settings):
    """([(setting, [Check], scope, passed)], verdict) for the default and every setting that changes one of the
    claim's runs.

    Under a setting, a check whose runs were not simulated in that setting keeps its
    default runs (the setting then applies to part of the claim, scope "*").
    Verdict: "holds" if every evaluated setting passes, "holds only under ..." if some
    do, "does not hold" if none does.
    """
    base = claim.checks(results, lambda run: run)
    evaluated = [(all_settings[0], base, "", all(c.passed for c in base))]
    for setting in all_settings[1:]:
        if claim.settings is not None and setting.name not in claim.settings:
            continue
        checks, scope = _under(claim, results, setting, base)
        if scope is not None:  # None: the setting does not touch this claim (or none of its runs were simulated)
            evaluated.append((setting, checks, scope, all(c.passed for c in checks)))
    return evaluated, verdict(evaluated)


# --- the rules: one Check each --------------------------------------------------------------------------

def _bench(results, substitute, scenario, controller):
    return substitute(results.run("benchmark", scenario, controller))


def _auv(results, substitute, scenario, controller):
    return substitute(results.run("auv", scenario, controller))


def _where(run):
    return f"[{run.reading}, h={run.step:g}]"


def converged(results, sub, scenario, controller):
    """Benchmark "converges": max_i |x_i| over the last quarter of the run <= CONVERGED (section 3.2.4)."""
    run = _bench(results, sub, scenario, controller)
    return Check(f"max|x| last quarter, {BENCHMARK_DISTURBANCES[scenario]}, {label(controller)} {_where(run)}",
                 results.measured(run, "states", "last_quarter_max"), "<=", CONVERGED, (run,))


def not_converged(results, sub, scenario, controller):
    """Benchmark "does not converge": max_i |x_i| over the last quarter >= NOT_CONVERGED."""
    check = converged(results, sub, scenario, controller)
    return dataclasses.replace(check, relation=">=", bound=NOT_CONVERGED)


def smoother(results, sub, family, scenario, scope, smooth, rough):
    """"smooth compared to rough": chatter(rough) / chatter(smooth) >= SMOOTHER, chattering RMS = RMS of u minus
    its centred 50 ms moving average."""
    pick = _bench if family == "benchmark" else _auv
    a, b = pick(results, sub, scenario, smooth), pick(results, sub, scenario, rough)
    ratio = results.measured(b, scope, "chatter_rms") / results.measured(a, scope, "chatter_rms")
    where = BENCHMARK_DISTURBANCES[scenario] if family == "benchmark" else f"{scenario} {scope}"
    return Check(f"chatter({label(rough)}) / chatter({label(smooth)}), {where} [{a.reading}/{b.reading}, "
                 f"h={a.step:g}]", ratio, ">=", SMOOTHER, (a, b))


def precise(results, sub, scenario, plane, controller):
    """"tracks precisely": RMS tracking error (psi - psi_r or z - z_r, t >= AUV_TRANSIENT) / reference amplitude
    <= PRECISE."""
    run = _auv(results, sub, scenario, controller)
    scale = reference_amplitudes()[plane]
    return Check(f"RMS error / amplitude, {scenario} {plane}, {label(controller)} {_where(run)}",
                 results.measured(run, plane, "tracking_rms") / scale, "<=", PRECISE, (run,))


def imprecise(results, sub, scenario, plane, controller):
    """"fails to track": RMS tracking error / reference amplitude >= PRECISE."""
    return dataclasses.replace(precise(results, sub, scenario, plane, controller), relation=">=")


def better(results, sub, scenario, plane, controller="sta"):
    """"better accuracy": the controller's RMS tracking error / the smaller of the other two paper controllers'
    <= BETTER."""
    run = _auv(results, sub, scenario, controller)
    others = [_auv(results, sub, scenario, c) for c in PAPER_CONTROLLERS if c != controller]
    best = min(results.measured(r, plane, "tracking_rms") for r in others)
    ratio = results.measured(run, plane, "tracking_rms") / best
    return Check(f"RMS error {label(controller)} / best other, {scenario} {plane} {_where(run)}",
                 ratio, "<=", BETTER, (run,) + tuple(others))


def deteriorates(results, sub, scenario, plane, controller):
    """"deteriorates under a fast current": RMS tracking error under it / under the slow current (49)
    >= DETERIORATES."""
    fast, slow = _auv(results, sub, scenario, controller), _auv(results, sub, "slow", controller)
    ratio = results.measured(fast, plane, "tracking_rms") / results.measured(slow, plane, "tracking_rms")
    return Check(f"RMS error {scenario} / slow, {plane}, {label(controller)} {_where(fast)}",
                 ratio, ">=", DETERIORATES, (fast, slow))


def estimates(results, sub, scenario, plane, controller):
    """"estimates the lumped uncertainty precisely": RMS(e - e_hat) / RMS(e) <= ESTIMATES (t >= AUV_TRANSIENT)."""
    run = _auv(results, sub, scenario, controller)
    ratio = results.measured(run, plane, "estimation_rms") / results.measured(run, plane, "e_rms")
    return Check(f"RMS(e - e_hat) / RMS(e), {scenario} {plane}, {label(controller)} {_where(run)}",
                 ratio, "<=", ESTIMATES, (run,))


def within_fins(results, sub, scenario, plane, controller):
    """"within acceptable control signals": max |u| (t >= AUV_TRANSIENT) <= metrics.FIN_LIMIT, the +-20 deg
    fin limit of the NPS AUV II."""
    run = _auv(results, sub, scenario, controller)
    return Check(f"max|u| [rad], {scenario} {plane}, {label(controller)} {_where(run)}",
                 results.measured(run, plane, "u_max"), "<=", metrics.FIN_LIMIT, (run,))


def faster(results, sub, scenario, controller="sta"):
    """"faster convergence": the controller's depth settling time (2 % band, the longest over the depth steps)
    <= the shortest of the other paper controllers' + SETTLING_SLACK; others that never settle are ignored."""
    run = _auv(results, sub, scenario, controller)
    others = [_auv(results, sub, scenario, c) for c in PAPER_CONTROLLERS if c != controller]
    times = [t for t in (results.measured(r, "diving", "settling_max") for r in others) if not math.isnan(t)]
    best = min(times) if times else math.nan
    return Check(f"depth settling time [s] {label(controller)}, {scenario} (others' best {fmt(best)} s + "
                 f"{SETTLING_SLACK} s) {_where(run)}",
                 results.measured(run, "diving", "settling_max"), "<=", best + SETTLING_SLACK, (run,) + tuple(others))


# --- the claims -----------------------------------------------------------------------------------------

FAST = PAPER_FAST_CURRENTS
BOTH = tuple(PLANES)


def _all(*groups):
    return [check for group in groups for check in group]


def _checks_of(*identifiers):
    """The conjunction of other claims: every check of each, in order."""
    return lambda r, s: _all(*(claim_named(identifier).checks(r, s) for identifier in identifiers))


def claim_named(identifier):
    """The claim with that identifier; KeyError listing the identifiers otherwise."""
    for candidate in CLAIMS:
        if candidate.identifier == identifier:
            return candidate
    raise KeyError(f"claim {identifier!r}: no such claim (claims: {', '.join(c.identifier for c in CLAIMS)})")


CLAIMS = [
    Claim("abstract-a", "Abstract",
          "STA-SMC is effective in compensating the uncertainties in hydrodynamic parameters",
          "under the slow current (49) with 20 % uncertainty, STA tracks both planes precisely and estimates e",
          lambda r, s: _all([precise(r, s, "slow", p, "sta") for p in BOTH],
                            [estimates(r, s, "slow", p, "sta") for p in BOTH])),
    Claim("abstract-b", "Abstract",
          "it rejects unpredictable disturbances due to fast and high magnitude underwater ocean currents",
          "under the fast currents (50), (51), STA tracks both planes precisely with commands within the fins",
          lambda r, s: _all([precise(r, s, sc, p, "sta") for sc in FAST for p in BOTH],
                            [within_fins(r, s, sc, p, "sta") for sc in FAST for p in BOTH])),
    Claim("contribution-i", "Contribution (i)",
          "a robust STA-DO based SMC is designed and validated for slow and fast disturbances",
          "benchmark: STA's states converge under "
          + " and ".join(BENCHMARK_DISTURBANCES[sc] for sc in PAPER_BENCHMARK_CURRENTS),
          lambda r, s: [converged(r, s, sc, "sta") for sc in PAPER_BENCHMARK_CURRENTS]),
    Claim("contribution-ii", "Contribution (ii)",
          "employed for motion control of AUV, due to faster convergence it precisely tracks the desired trajectory",
          f"STA tracks both planes precisely under every current, and settles after depth steps no later than "
          f"{SETTLING_SLACK:g} s after the best other",
          lambda r, s: _all([precise(r, s, sc, p, "sta") for sc in PAPER_AUV_CURRENTS for p in BOTH],
                            [faster(r, s, sc) for sc in PAPER_AUV_CURRENTS])),
    Claim("contribution-iii", "Contribution (iii)",
          "the STA-SMC generates smooth and continuous control signal, consequently overcomes the chattering in SMC",
          f"STA's chattering RMS is at most 1/{SMOOTHER:g} of signDO's, on the benchmark and on both AUV planes under "
          f"every current",
          lambda r, s: _all([smoother(r, s, "benchmark", sc, "states", "sta", "signdo")
                             for sc in PAPER_BENCHMARK_CURRENTS],
                            [smoother(r, s, "auv", sc, p, "sta", "signdo")
                             for sc in PAPER_AUV_CURRENTS for p in BOTH])),
    Claim("contribution-iv", "Contribution (iv)",
          "the STA-SMC has fast following accuracy under fast disturbances as compared to UDE-SMC and DO based SMC",
          f"under the fast currents, STA's RMS tracking error is at most {BETTER:g} x the better of UDE's and "
          f"signDO's, both planes",
          lambda r, s: [better(r, s, sc, p) for sc in FAST for p in BOTH]),
    Claim("contribution-v", "Contribution (v)",
          "the efficacy of the control scheme is validated through extensive numeric simulation",
          "every check of contributions (i)-(iv) passes (the conjunction)",
          _checks_of("contribution-i", "contribution-ii", "contribution-iii", "contribution-iv")),
    Claim("bench-signdo", "Sec. 3.2.4, Figs. 4, 7",
          "signDO: states converge under sin(0.2 t) but the control chatters; under 5 sin(1.2 t) they do not converge",
          f"signDO converges under slow, does not under fast, and chatters >= {SMOOTHER:g}x UDE and STA under slow",
          lambda r, s: [converged(r, s, "slow", "signdo"), not_converged(r, s, "fast", "signdo"),
                        smoother(r, s, "benchmark", "slow", "states", "ude", "signdo"),
                        smoother(r, s, "benchmark", "slow", "states", "sta", "signdo")]),
    Claim("bench-ude", "Sec. 3.2.4, Figs. 5, 8",
          "UDE: chattering addressed, smooth control; states converge for slow, not for fast disturbance",
          f"UDE chatters <= 1/{SMOOTHER:g} of signDO under both disturbances, converges under slow and does not "
          f"under fast",
          lambda r, s: [smoother(r, s, "benchmark", sc, "states", "ude", "signdo") for sc in PAPER_BENCHMARK_CURRENTS]
          + [converged(r, s, "slow", "ude"), not_converged(r, s, "fast", "ude")]),
    Claim("bench-sta", "Sec. 3.2.4, Figs. 6, 9",
          "STA: states converge to origin for slow as well as fast disturbance with smooth control",
          f"STA converges under both disturbances and chatters <= 1/{SMOOTHER:g} of signDO under both",
          lambda r, s: [converged(r, s, sc, "sta") for sc in PAPER_BENCHMARK_CURRENTS]
          + [smoother(r, s, "benchmark", sc, "states", "sta", "signdo") for sc in PAPER_BENCHMARK_CURRENTS]),
    Claim("fig-11", "Sec. 6, Fig. 11",
          "depth trajectory is tracked precisely; STA and UDE give smooth control compared to signDO (slow current)",
          f"all three track depth precisely under (49); STA and UDE chatter <= 1/{SMOOTHER:g} of signDO on the diving "
          f"plane",
          lambda r, s: [precise(r, s, "slow", "diving", c) for c in PAPER_CONTROLLERS]
          + [smoother(r, s, "auv", "slow", "diving", c, "signdo") for c in ("sta", "ude")]),
    Claim("fig-12", "Sec. 6, Fig. 12",
          "precise steering tracking for slow current; signDO chatters; STA and UDE precisely estimate the lumped uncertainty",
          f"all three track heading precisely under (49); STA and UDE chatter <= 1/{SMOOTHER:g} of signDO; STA, UDE "
          f"estimate e",
          lambda r, s: [precise(r, s, "slow", "steering", c) for c in PAPER_CONTROLLERS]
          + [smoother(r, s, "auv", "slow", "steering", c, "signdo") for c in ("sta", "ude")]
          + [estimates(r, s, "slow", "steering", c) for c in ("sta", "ude")]),
    Claim("figs-13-14", "Sec. 6, Figs. 13, 14",
          "fast current (50): STA counters the uncertainties better; UDE and signDO deteriorate, UDE's control is smooth",
          f"under (50): STA's RMS tracking error <= {BETTER:g} x the better other's, UDE's and signDO's >= "
          f"{DETERIORATES:g}x their slow-current ones, UDE chatters <= 1/{SMOOTHER:g} of signDO; both planes",
          lambda r, s: [better(r, s, "fast1", p) for p in BOTH]
          + [deteriorates(r, s, "fast1", p, c) for p in BOTH for c in ("ude", "signdo")]
          + [smoother(r, s, "auv", "fast1", p, "ude", "signdo") for p in BOTH]),
    Claim("figs-15-16", "Sec. 6, Figs. 15, 16",
          "fast current (51): UDE and signDO fail to reject it; STA tracks smoothly and accurately within acceptable control signals",
          f"under (51): UDE and signDO do not track precisely, STA does, chatters <= 1/{SMOOTHER:g} of signDO, "
          f"|u| <= {metrics.FIN_LIMIT:g} rad; both planes",
          lambda r, s: [imprecise(r, s, "fast2", p, c) for p in BOTH for c in ("ude", "signdo")]
          + [precise(r, s, "fast2", p, "sta") for p in BOTH]
          + [smoother(r, s, "auv", "fast2", p, "sta", "signdo") for p in BOTH]
          + [within_fins(r, s, "fast2", p, "sta") for p in BOTH]),
]
