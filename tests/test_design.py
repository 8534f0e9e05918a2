"""`auv-cosim design` and auv_cosim.design: the surface gives the poles it promises, the gains follow their
stated rules (checked against closed forms, independent loop formulas and simulations of the sliding
variable), the verdict's numbers are consistent, the command refuses what does not fit, and the .ssv is
valid SSP 1.0 that binds into a system the master runs."""
import math
from pathlib import Path

import numpy as np
import pytest
from lxml import etree
from scipy.optimize import brentq

from auv_cosim.cli import main
from auv_cosim.design.lqi import INTEGRAL_TIME, bryson_weights, lqi_gains
from auv_cosim.design.parameter_set import read_parameter_set, write_parameter_set
from auv_cosim.design.errors import DesignError
from auv_cosim.design.rule import mismatches, plane_design, specify
from auv_cosim.design.surface import sliding_surface
from auv_cosim.master import simulate
from auv_cosim.vehicle import nps_auv2
from auv_cosim.vehicle.planes import diving_matrices, steering_matrices
from auv_cosim.plant_fmu.auv_plant.model import uncertainty_factors
from auv_cosim.plant_fmu.reference.model import Signal, diving_reference
from auv_cosim.ssp.scenarios import SYSTEMS, bind_design
from auv_cosim.ssp.writer import write_archive

FIN_LIMIT, FIN_RATE, FIN_LAG = 0.349, 0.52, 0.1  # rad, rad/s, s: the design note's fin
FAST2_AT_0175 = dict(current="fast2", current_scale=0.175 / 7.0)  # 2 + 5 sin(1.8 t - pi/2) scaled to a 0.175 peak
FITTING = dict(plane="diving", current="fast2", current_scale=0.02, uncertainty=0.2)  # 0.14 rad peak: it fits
MATRICES = {"steering": steering_matrices, "diving": diving_matrices}
DESIGN_DIGITS = 5e-8  # relative: half a unit in the 8th significant digit, to which a .ssv holds the designed gains


@pytest.fixture(scope="module")
def designs():
    """The designs of both planes with the 0.175 rad current and +-20 % uncertainty, and a fitting one."""
    found = {plane: plane_design(plane=plane, uncertainty=0.2, **FAST2_AT_0175) for plane in MATRICES}
    found["fitting"] = plane_design(**FITTING)
    return found


def _sliding_eigenvalues(a, b, s):
    """Eigenvalues of the sliding dynamics (I - b (S b)^-1 S) A without the one at 0 (the sigma direction)."""
    eigenvalues = np.linalg.eigvals((np.eye(3) - np.outer(b, s) / (s @ b)) @ a)
    return np.sort_complex(np.delete(eigenvalues, np.argmin(np.abs(eigenvalues))))


@pytest.mark.parametrize("plane", MATRICES)
@pytest.mark.parametrize("poles", [(-0.6, -0.6), (-0.3, -1.2), (-0.5 + 0.3j, -0.5 - 0.3j)])
def test_surface_gives_the_sliding_poles_it_promises_with_s_b_one(plane, poles):
    a, b = (np.array(m) for m in MATRICES[plane]())
    s = sliding_surface(a, b, poles)
    assert s @ b == pytest.approx(1.0, abs=1e-12)
    tolerance = 1e-6 if poles[0] == poles[1] else 1e-9  # a double eigenvalue is found to sqrt(rounding)
    assert _sliding_eigenvalues(a, b, s) == pytest.approx(np.sort_complex(np.array(poles)), abs=tolerance)
    k = 1.7  # and u_eq (eq. 16) closes the loop on them and on -K
    closed = np.linalg.eigvals(a - np.outer(b, s @ a + k * s))
    assert np.sort_complex(closed) == pytest.approx(np.sort_complex(np.array([*poles, -k])), abs=tolerance)


@pytest.mark.parametrize("plane", MATRICES)
def test_designed_surface_has_the_double_pole_of_the_rule(designs, plane):
    d = designs[plane]
    a, b = (np.array(m) for m in MATRICES[plane]())
    w = d.smc.bandwidth
    assert np.array(d.smc.surface) @ b == pytest.approx(1.0, abs=1e-12)
    assert _sliding_eigenvalues(a, b, np.array(d.smc.surface)) == pytest.approx([-w, -w], abs=1e-6)
    assert (d.smc.k, d.smc.tau, d.smc.k2) == pytest.approx((2.0 * w, 1.0 / (4.0 * w), 2.0 * w), rel=1e-12)
    assert 0.5 < w < 0.7  # the note found "a double pole at about -0.6 rad/s" with the same rule


def _phase_margin(loop, low=1e-3, high=1e3):
    """180 deg + arg L at the single gain crossover of loop(w) in [low, high] (brentq on log|L|)."""
    w = np.geomspace(low, high, 4001)
    gain = np.log(np.abs(loop(w)))
    crossings = np.flatnonzero(np.sign(gain[:-1]) != np.sign(gain[1:]))
    assert len(crossings) == 1
    k = crossings[0]
    crossover = brentq(lambda x: math.log(abs(loop(np.array([x]))[0])), w[k], w[k + 1], xtol=1e-14)
    return 180.0 + math.degrees(np.angle(loop(np.array([crossover]))[0]))


def _ude_loop(a, w, lag=FIN_LAG):
    """L(s) of u_eq + UDE broken at the fin input, from polynomials: with S b = 1, S G = (s + w)^2 / D and
    (S A + K S) G = (s + K) S G - 1, so L = [(s + K) (s + w)^2 (1 + 1/(tau s)) - D] / D / (T s + 1)."""
    k, tau, d = 2.0 * w, 1.0 / (4.0 * w), np.poly(a)

    def loop(frequencies):
        s = 1j * frequencies
        return (((s + k) * (s + w) ** 2 * (1.0 + 1.0 / (tau * s)) - np.polyval(d, s)) / np.polyval(d, s)
                / (lag * s + 1.0))
    return loop


@pytest.mark.parametrize("plane", MATRICES)
def test_bandwidth_is_the_fastest_that_keeps_55_degrees_in_the_ude_loop(designs, plane):
    a = np.array(MATRICES[plane]()[0])
    w = designs[plane].smc.bandwidth
    assert _phase_margin(_ude_loop(a, w)) == pytest.approx(55.0, abs=0.01)
    assert _phase_margin(_ude_loop(a, 1.02 * w)) < 55.0 - 0.1  # a faster surface breaks the rule
    assert designs[plane].margins["u_eq + UDE"].phase_margin == pytest.approx(55.0, abs=0.01)


@pytest.mark.parametrize("plane", MATRICES)
def test_lqi_gains_come_from_the_lqi_design_at_the_same_margin(designs, plane):
    d = designs[plane]
    a, b = (np.array(m) for m in MATRICES[plane]())
    kx, ki = lqi_gains(a, b, *bryson_weights(d.lqi.error_weight, INTEGRAL_TIME, FIN_LIMIT))
    assert (d.lqi.kx, d.lqi.ki) == (kx, ki)

    def loop(frequencies):
        s = 1j * frequencies
        g = np.array([np.linalg.solve(x * np.eye(3) - a, b) for x in s])
        return (g @ np.array(kx) + ki / s * g[:, 2]) / (FIN_LAG * s + 1.0)
    assert _phase_margin(loop) == pytest.approx(55.0, abs=0.01)


def _diving_bounds(p, d, d_rate):
    """|e|max and |e'|max on the diving plane in closed form, for the plant scaled by 1 + p (seed 0).

    b = (b1, 0, 0) so S1 = 1 / b1 (S b = 1) and only row 1 of A, b changes; on the depth reference
    q = z''/c, theta = z'/c, q' = z'''/c (c = u0), and the note's limits 0.2 m/s, 0.025 m/s2, 0.025 m/s3."""
    a, b = diving_matrices()
    factors = uncertainty_factors(p, 0)
    a_p, b_p = diving_matrices(coefficients={k: v * factors[k] for k, v in nps_auv2.DIVING.items()})
    c, (rate, acceleration, jerk) = nps_auv2.DESIGN_SPEED, (0.2, 0.025, 0.025)
    da11, da12, db = ((a_p[0][0] - a[0][0]) / b[0], (a_p[0][1] - a[0][1]) / b[0], (b_p[0] - b[0]) / b[0])
    lumped = d + abs(da11) * acceleration / c + abs(da12) * rate / c + abs(db) * FIN_LIMIT
    lumped_rate = d_rate + abs(da11) * jerk / c + abs(da12) * acceleration / c + abs(db) * FIN_RATE
    return lumped, lumped_rate


def test_signdo_and_sta_gains_follow_their_rules_on_the_diving_plane(designs):
    d = designs["diving"]
    peak, peak_rate = 0.175, 0.225  # 0.025 (2 + 5 sin(1.8 t - pi/2)): 0.025 * 7, 0.025 * 5 * 1.8
    lumped, lumped_rate = (max(v) for v in zip(*(_diving_bounds(p, peak, peak_rate) for p in (-0.2, 0.2))))
    assert d.k1 == pytest.approx(1.2 * lumped, rel=1e-9)  # signDO: K1 = m |e|max
    assert d.sta_l == pytest.approx(1.2 * lumped_rate, rel=1e-9)  # STA: L = m |e'|max
    assert (d.k3, d.k4) == pytest.approx((1.5 * math.sqrt(d.sta_l), 1.1 * d.sta_l), rel=1e-12)  # Levant
    assert d.k4 > d.sta_l > lumped_rate


def _sigma_run(k, observer, e, e_rate, h=1e-4, stop=40.0):
    """max |sigma| over the last quarter of sigma' = -K sigma + e(t) + u_n (S b = 1, explicit Euler), with e a
    sine of amplitude e and rate amplitude e_rate, from sigma = 0.5."""
    omega = e_rate / e
    sigma, v, worst = 0.5, 0.0, 0.0
    for n in range(int(stop / h)):
        t = n * h
        u_n, dv = observer(sigma, v)
        sigma, v = sigma + h * (-k * sigma + e * math.sin(omega * t) + u_n), v + h * dv
        if t > 0.75 * stop:
            worst = max(worst, abs(sigma))
    return worst


def test_the_robust_gains_hold_the_sliding_variable_under_the_bounded_disturbance(designs):
    d = designs["fitting"]
    e, e_rate, k = d.budget.lumped, d.budget.lumped_rate, d.smc.k
    sign = lambda x: (x > 0) - (x < 0)
    signdo = _sigma_run(k, lambda s, v: (-d.k1 * sign(s), 0.0), e, e_rate)
    sta = lambda k4: (lambda s, v: (-d.k3 * math.sqrt(abs(s)) * sign(s) + v, -k4 * sign(s)))
    assert signdo < 2e-4 * (d.k1 + e)  # within the chattering band of the step, O(h (K1 + |e|))
    assert _sigma_run(k, sta(d.k4), e, e_rate) < 1e-6  # second-order sliding: O(h^2)
    assert _sigma_run(k, sta(0.5 * e_rate), e, e_rate) > 1e-3  # with K4 < |e'| v cannot follow e: no sliding


def _diving_feedforward(signal, t):
    a, b = diving_matrices()
    (q, theta, _), (dq, _, _) = diving_reference(signal, t, nps_auv2.DESIGN_SPEED, 1)
    return (dq - a[0][0] * q - a[0][1] * theta) / b[0]


def test_feedforward_bound_covers_the_limited_steps_and_is_tight_on_the_heading_sine(designs):
    diving = designs["diving"].budget.needs.fin
    a, b = diving_matrices()
    triangle = (0.025 + abs(a[0][0]) * 0.025 + abs(a[0][1]) * 0.2) / (nps_auv2.DESIGN_SPEED * abs(b[0]))
    for amplitude in (0.05, 0.5, 2.0, 10.0):
        step = Signal("steps_limited", amplitude=amplitude, rate_limit=0.2, acceleration_limit=0.025, jerk_time=1.0)
        fin = max(abs(_diving_feedforward(step, t)) for t in np.linspace(0.0, step.transition.duration, 4001))
        assert fin <= diving
    assert diving <= triangle  # no worse than adding the three peaks
    a, b = (np.array(m) for m in steering_matrices())
    s = 0.1j  # 0.5 sin(0.1 t): rate 0.05, acceleration 0.005, jerk 0.0005, the heading limits; delta = psi / G
    exact = 0.5 / abs(np.linalg.solve(s * np.eye(3) - a, b)[2])
    assert exact <= designs["steering"].budget.needs.fin <= 1.02 * exact


def test_verdict_names_the_largest_disturbance_that_fits(designs):
    d = designs["diving"]
    assert not d.feasible and d.budget.fin > FIN_LIMIT
    largest = d.budget.largest_disturbance
    at = lambda disturbance: plane_design(plane="diving", uncertainty=0.2, disturbance=disturbance,
                                          disturbance_rate=0.225)
    assert at(largest).budget.fin == pytest.approx(FIN_LIMIT, rel=1e-9)
    assert at(0.99 * largest).feasible and not at(1.01 * largest).feasible
    scale = d.budget.reference_scale
    limits = d.spec.reference.scaled(scale)
    scaled = plane_design(plane="diving", uncertainty=0.2, reference_rate=limits.rate,
                          reference_acceleration=limits.acceleration, reference_jerk=limits.jerk, **FAST2_AT_0175)
    assert scaled.budget.fin == pytest.approx(FIN_LIMIT, rel=1e-9)


def _run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


INFEASIBLE = ["design", "--plane", "diving", "--current", "fast2", "--current-scale", "0.025", "--uncertainty", "0.2"]
INFEASIBLE_NEEDS = "the reference and the disturbance need 0.374 rad of fin"  # > the 0.349 rad fin limit


@pytest.mark.parametrize("argv, fragments", [
    (INFEASIBLE, (f"auv-cosim design: {INFEASIBLE_NEEDS}", "the largest current that fits is 0.152 rad")),
    (["design", "--plane", "steering", "--poles", "-3", "-3"],
     ("auv-cosim design: the u_eq (signDO, STA) loop has",
      "the fastest double sliding pole that keeps it is -0.5717 rad/s")),
])
def test_under_strict_a_design_that_does_not_fit_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, argv,
                                                                                         fragments):
    path = tmp_path / "design.ssv"
    code, out, err = _run([*argv, "--strict", "--out", str(path)], capsys)
    assert code == 2 and out == "" and not path.exists()
    assert len(err.splitlines()) == 1
    assert err.startswith(fragments[0]) and fragments[1] in err


def _file_verdict(path):
    (verdict,) = etree.parse(str(path)).getroot().findall(
        "ssv:Annotations/ssc:Annotation[@type='auv_cosim.design.verdict']/Verdict",
        {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
         "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"})
    return verdict.get("fits"), [problem.text for problem in verdict.findall("Problem")]


def test_a_design_that_does_not_fit_is_printed_and_written_marked_with_its_numbers(tmp_path, capsys):
    path = tmp_path / "diving.ssv"
    code, out, err = _run([*INFEASIBLE, "--out", str(path)], capsys)
    assert code == 0 and err == ""
    assert f"verdict: does not fit: {INFEASIBLE_NEEDS}" in out
    assert f"wrote {path} (does not fit, marked so in the file)" in out
    assert _ssv_schema().validate(etree.parse(str(path))), _ssv_schema().error_log
    fits, problems = _file_verdict(path)
    assert fits == "false" and len(problems) == 1
    assert problems[0].startswith(INFEASIBLE_NEEDS) and "the largest current that fits is 0.152 rad" in problems[0]
    plane, groups = read_parameter_set(path)  # the gains are written whatever the verdict
    assert plane == "diving" and {"signdo", "ude", "sta", "lqi", "reference"} <= set(groups)


@pytest.mark.parametrize("argv, fragment", [
    (["--fin-limit", "-1"], "--fin-limit = -1.0 must be in (0, 1.5708] rad"),
    (["--fin-limit", "1e308"], "--fin-limit = 1e+308 must be in (0, 1.5708] rad"),  # was OverflowError, exit 1
    (["--u0", "1e300"], "--u0 = 1e+300 must be in (0, 10] m/s"),
    (["--fin-rate", "1e308"], "--fin-rate = 1e+308 must be in (0, 100] rad/s"),
    (["--fin-lag", "1e300"], "--fin-lag = 1e+300 must be in [0, 100] s"),
    (["--margin", "1e300"], "--margin = 1e+300 must be in [1, 100]"),
    (["--uncertainty", "1.5"], "--uncertainty = 1.5 must be in [0, 0.99]"),
    (["--disturbance", "0.1"], "needs both |d|max (disturbance) and |d'|max (disturbance_rate)"),
    (["--current", "storm"], "--current = 'storm' is not one of"),
    (["--poles", "0.5", "-0.5"], "every sliding pole must have a negative real part"),
    (["--disturbance", "1e308", "--disturbance-rate", "1"], "--disturbance = 1e+308 must be in [0, 100] rad"),
    (["--disturbance", "1", "--disturbance-rate", "1e308"], "--disturbance-rate = 1e+308 must be in [0, 1000] rad/s"),
    (["--current", "fast2", "--current-scale", "1e300"], "--current-scale = 1e+300: the current's bounds"),
    (["--reference-rate", "1e308"], "--reference-rate = 1e+308 must be in (0, 10]"),
    (["--reference-acceleration", "1e308"], "--reference-acceleration = 1e+308 must be in (0, 1000]"),
    (["--reference-jerk", "1e300"], "--reference-jerk = 1e+300 must be in (0, 1000]"),
    (["--phase-margin", "1e308"], "--phase-margin = 1e+308 must be in (0, 90] deg"),
])
def test_a_malformed_specification_exits_2_with_one_line(capsys, argv, fragment):
    code, out, err = _run(["design", "--plane", "steering", *argv], capsys)
    assert code == 2 and out == "" and len(err.splitlines()) == 1
    assert fragment in err


def _ssv_schema():
    import fmpy.ssp

    return etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / "SystemStructureParameterValues.xsd"))


def test_a_fitting_design_prints_and_writes_a_valid_parameter_set(tmp_path, capsys):
    path = tmp_path / "diving.ssv"
    code, out, err = _run(["design", "--plane", "diving", "--current", "fast2", "--current-scale", "0.02",
                           "--uncertainty", "0.2", "--out", str(path)], capsys)
    assert code == 0 and err == ""
    assert "verdict: fits the fins" in out and f"wrote {path} (fits the fins)" in out
    root = etree.parse(str(path)).getroot()
    assert _ssv_schema().validate(root), _ssv_schema().error_log
    assert _file_verdict(path) == ("true", [])
    assert root.tag == "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}ParameterSet"
    assert root.prefix == "ssv" and root.get("name") == "diving"
    plane, groups = read_parameter_set(path)
    assert plane == "diving" and {"signdo", "ude", "sta", "lqi", "reference"} <= set(groups)
    units = {p.get("name"): p[0].get("unit") for p in root.iter("{*}Parameter")}
    assert (units["ude.tau"], units["sta.K4"], units["signdo.K"], units["reference.depth_rate_limit"]) == (
        "s", "1/s", "1/s", "m/s")  # the units of the FMU variables


def test_the_parameter_set_binds_into_a_system_the_master_runs(designs, native_fmu_dir, tmp_path):
    """The bound system run on the native FMUs (the pythonfmu FMUs' numbers bit for bit)."""
    d = designs["fitting"]
    path = write_parameter_set(d, tmp_path / "diving.ssv")
    system = bind_design(SYSTEMS["auv-slow-sta"], path, "auv-slow-sta-designed")
    diving = dict(system.component("diving").parameters)
    designed = pytest.approx((d.k3, d.k4, d.smc.surface[0]), rel=DESIGN_DIGITS)  # the set's 8 significant digits
    assert (diving["K3"], diving["K4"], diving["S1"]) == designed and diving["u_saturation"] is True
    assert (diving["A11"], diving["B1"]) == (d.spec.a[0][0], d.spec.b[0])  # the plane's model, exactly
    assert dict(system.component("steering").parameters) == dict(SYSTEMS["auv-slow-sta"].component("steering")
                                                                 .parameters)  # the other plane is left alone
    ude = dict(bind_design(SYSTEMS["auv-slow-ude"], path, "ude-designed").component("diving").parameters)
    assert (ude["tau"], ude["K2"]) == pytest.approx((d.smc.tau, d.smc.k2), rel=DESIGN_DIGITS)
    result = simulate(write_archive(system, native_fmu_dir, tmp_path), stop_time=14.0)
    s = np.array([diving[f"S{i}"] for i in (1, 2, 3)])
    error = np.stack([result[f"plant.{x}"] - result[f"reference.{x}_r"] for x in ("q", "theta", "z")], axis=1)
    assert result["diving.sigma"][1:] == pytest.approx(error[1:] @ s, abs=1e-9)  # the designed surface is in use
    assert np.max(np.abs(result["diving.u"])) <= FIN_LIMIT  # u_saturation with u_limit = the fin limit
    depth = Signal("steps_limited", amplitude=-2.0, start_time=10.0, period=40.0, rate_limit=0.2,
                   acceleration_limit=0.025, jerk_time=1.0)
    assert result["reference.z_r"][-1] == pytest.approx(depth.derivatives(14.0)[0], abs=1e-12)


# --- the verdict, part by part (point 6 of auv_cosim.design.rule and the margin of given poles) -----------------
# On the nominal diving plane (no uncertainty: S dA = 0, S db = 0) with a reference of negligible limits
# (delta_ff ~ 1e-8 rad), point 6 needs exactly |d|max of fin angle and |d'|max of fin rate: each case below
# fails one part alone, or fits every part just inside its bound. The poles are given, inside the bandwidth
# the rule allows with the 0.1 s fin lag (checked on the closed-form loop), so the margin holds unless a case
# breaks it.
STILL = dict(plane="diving", reference_rate=1e-9, reference_acceleration=1e-9, reference_jerk=1e-9)
SLOW_POLES, FAST_POLES = (-0.5, -0.5), (-0.66, -0.66)  # rad/s: the rule's w_s is about 0.6
ANGLE, RATE, MARGIN = ("the reference and the disturbance need", "the disturbance needs the fin to move at",
                       "the u_eq + UDE loop has")


def _verdict(**case):
    """The problems of the design of the still-reference diving plane, each named by the part it is about."""
    problems = plane_design(**STILL, **case).problems
    parts = [part for part in (ANGLE, RATE, MARGIN) for problem in problems if problem.startswith(part)]
    assert len(parts) == len(problems), problems
    return parts


def test_the_poles_of_these_cases_keep_or_break_the_margin_of_the_closed_form_loop():
    a = np.array(diving_matrices()[0])
    assert _phase_margin(_ude_loop(a, -SLOW_POLES[0])) > 55.0 + 1.0
    assert _phase_margin(_ude_loop(a, -FAST_POLES[0])) < 55.0 - 1.0
    assert _phase_margin(_ude_loop(a, -SLOW_POLES[0], lag=0.15)) < 55.0 - 1.0  # a slower fin: the same poles fail


@pytest.mark.parametrize("fin_rate", [0.2, 0.52])  # rad/s: below and above the 0.349 rad fin limit's number
def test_a_design_just_inside_every_bound_fits(fin_rate):
    assert _verdict(disturbance=0.99 * FIN_LIMIT, disturbance_rate=0.99 * fin_rate, fin_rate=fin_rate,
                    poles=SLOW_POLES) == []


def test_only_the_angle_fails_when_the_fin_angle_needed_passes_the_fin_limit():
    assert _verdict(disturbance=1.01 * FIN_LIMIT, disturbance_rate=0.5 * FIN_RATE, poles=SLOW_POLES) == [ANGLE]


def test_only_the_rate_fails_when_the_fin_rate_needed_passes_the_rate_limit():
    """A 0.2 rad/s fin: 0.202 rad/s needed is beyond its rate limit, though below the fin limit's 0.349."""
    assert _verdict(disturbance=0.5 * FIN_LIMIT, disturbance_rate=1.01 * 0.2, fin_rate=0.2, poles=SLOW_POLES) == [RATE]


def test_only_the_margin_fails_with_poles_too_fast_or_a_fin_too_slow_for_them():
    assert _verdict(disturbance=0.5 * FIN_LIMIT, disturbance_rate=0.5 * FIN_RATE, poles=FAST_POLES) == [MARGIN]
    assert _verdict(disturbance=0.5 * FIN_LIMIT, disturbance_rate=0.5 * FIN_RATE, poles=SLOW_POLES,
                    fin_lag=0.15) == [MARGIN]


# --- a plant whose fins act the other way (point 4: e = S (dA x + db delta) + d needs 1 + S db > 0) --------------

def _given(b_scale):
    """The diving plane given by (A, b), with one perturbed plant (p' = 0.5) whose fin column is b_scale b."""
    a, b = (np.array(m) for m in diving_matrices())
    return dict(plane="given", a=a, b=b, plants=((0.5, a, b_scale * b),), uncertainty=0.5, reference_rate=0.2,
                reference_acceleration=0.025, reference_jerk=0.025, poles=SLOW_POLES)


@pytest.mark.parametrize("b_scale, value", [(-1.0, "-1"), (0.0, "0")])  # S b_p = b_scale: 1 + S db = b_scale
def test_a_plant_whose_fins_act_the_other_way_is_refused_by_name(b_scale, value):
    with pytest.raises(DesignError) as refused:
        plane_design(**_given(b_scale))
    assert str(refused.value) == f"the plant at p' = 0.5 has 1 + S db = {value}: its fins act the other way"


def test_a_plant_with_weak_fins_that_still_act_the_right_way_is_designed_for():
    spec = specify(**_given(0.01))
    (plant,) = mismatches(spec, sliding_surface(spec.a, spec.b, SLOW_POLES))
    assert 1.0 + plant.s_db == pytest.approx(0.01, abs=1e-12)
