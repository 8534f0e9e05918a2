"""Bad parameters, inputs, steps and states give fmi2Error with a message, never a crash or a NaN.

Every refusal is provoked in a worker process (tests/fmu_host.py), so that a crash
inside an FMU fails one case instead of taking pytest down; a hang fails on the
worker's timeout. The time grids that must pass run in this process (saved states
and determinism are in tests/test_fmus.py).
"""
import hashlib
import json
import math
import re

import pytest
from fmpy import read_model_description
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from auv_cosim.fmi.fmu_state import STATE_HEADER
from auv_cosim.registry import fmu, fmus
from tests.fmu_host import ERROR, FATAL, FmuHost, run_calls
from tests.fmu_runner import FmuInstance
from tests.test_fmus import BENCH, STEP_PARAMETERS

FMUS = tuple(fmus())  # every FMU of the project (auv_cosim.registry)

NON_FINITE = (math.nan, math.inf, -math.inf)
RANGE = r"\((?:-?inf|-?\d+(?:\.\d+)?) <=? {name} <=? (?:inf|-?\d+(?:\.\d+)?)\)"  # e.g. (0 < tau < inf)


@pytest.fixture(scope="module")
def host():
    worker = FmuHost()
    yield worker
    worker.close()


def _variables(fmu_dir, name, causality, kind="Real"):
    description = read_model_description(str(fmu_dir / f"{name}.fmu"))
    return [v for v in description.modelVariables if v.causality == causality and v.type == kind]


def _result(results, call, occurrence=-1):
    matching = [r for r in results if r["call"] == call]
    assert matching, f"no {call} among {[r['call'] for r in results]}"
    return matching[occurrence]


def _errors(result):
    return " | ".join(message for status, message in result["log"] if status == ERROR)


def assert_refused(result, *fragments):
    """fmi2Error, with a logged error that contains every fragment."""
    assert result["status"] == ERROR, result
    text = _errors(result)
    for fragment in fragments:
        assert fragment in text, f"{fragment!r} not in {text!r}"
    return text


def assert_finite(outputs):
    assert all(math.isfinite(v) for v in outputs.values()), outputs


def assert_alive(host):
    assert host.alive(), "the FMU host died"


# -- parameters: every one is checked, the message names it and the accepted range ---------
@pytest.mark.parametrize("name", FMUS)
def test_every_real_parameter_refuses_non_finite_values(fmu_dir, host, name):
    path = fmu_dir / f"{name}.fmu"
    parameters = _variables(fmu_dir, name, "parameter")
    assert parameters
    for variable in parameters:
        for value in NON_FINITE:
            results = host.request(path, run_calls({variable.name: value}) + [["step", 0.0, 0.1], ["get_outputs"]],
                                   go_on=True)
            text = assert_refused(_result(results, "exit"), f"{variable.name} = {value!r} must be")
            assert re.search(RANGE.format(name=re.escape(variable.name)), text), text
            assert_refused(_result(results, "step"), "initialisation failed", f"{variable.name} = {value!r}")
            assert_finite(_result(results, "get_outputs")["value"])
    assert_alive(host)


BAD_PARAMETERS = [  # FMU, parameters, fragments of the message (naming the variable and the accepted range)
    ("ThirdOrderPlant", {"x2_0": 1e308 * 10}, ["x2_0 = inf must be a finite number (-inf < x2_0 < inf)"]),
    ("AuvPlant", {"u0": 0.0}, ["u0 = 0.0 must be positive and finite (0 < u0 < inf) [m/s]"]),
    ("AuvPlant", {"rho": -1000.0}, ["rho = -1000.0 must be positive and finite (0 < rho < inf) [kg/m3]"]),
    ("AuvPlant", {"depth_sign": 0}, ["depth_sign = 0 is not one of -1, 1"]),
    ("AuvPlant", {"uncertainty": 2.0}, ["uncertainty = 2.0 must be in (-1, 1) (-1 < uncertainty < 1)"]),
    ("AuvPlant", {"uncertainty": -1.0}, ["uncertainty = -1.0 must be in (-1, 1)"]),
    ("AuvPlant", {"uncertainty_seed": -1},
     ["uncertainty_seed = -1 must be a non-negative integer (0 <= uncertainty_seed <= 2147483647)"]),
    ("AuvPlant", {"fin_limit": 0.0}, ["fin_limit = 0.0 must be positive and finite (0 < fin_limit < inf) [rad]"]),
    ("AuvPlant", {"S_z1": 0.0}, ["S*b = 0.0 for the surface S_z = (0.0, 0.065, 0.039)", "must be non-zero"]),
    ("AuvPlant", {"S_y1": 0.0, "S_y2": 0.0, "S_y3": 0.0}, ["S*b = 0.0 for the surface S_y"]),
    ("AuvPlant", {"S_z1": 1e-320}, ["S*b = ", "must be non-zero with a finite inverse"]),
    ("AuvPlant", {"u0": 1e200}, ["u0 = 1e+200, rho = 1000.0: the plane matrices overflow floating point"]),
    ("AuvPlant", {"u0": 1e-300}, ["S*b = 0.0 for the surface S_y", "and the input b = (0.0, 0.0, 0.0)"]),
    ("OceanCurrent", {"profile_z": "storm%s"},
     ["profile_z = 'storm%s' is not one of benchmark_fast, fast1, fast2, gauss_markov, none, sine, slow"]),
    ("OceanCurrent", {"profile_y": "gauss_markov", "gm_time_constant": -1.0},
     ["gm_time_constant = -1.0 must be positive and finite (0 < gm_time_constant < inf) [s]"]),
    ("OceanCurrent", {"gm_std": -0.1}, ["gm_std = -0.1 must be non-negative and finite (0 <= gm_std < inf) [rad]"]),
    ("OceanCurrent", {"gm_limit": 0.0}, ["gm_limit = 0.0 must be positive and finite"]),
    ("OceanCurrent", {"gm_sample_time": 0.0}, ["gm_sample_time = 0.0 must be positive and finite"]),
    ("OceanCurrent", {"seed": -2}, ["seed = -2 must be a non-negative integer (0 <= seed <= 2147483647)"]),
    ("Reference", {"depth_mode": "zigzag"}, ["depth_mode = 'zigzag' is not one of constant, sine, steps"]),
    ("Reference", {"heading_mode": "Sine"}, ["heading_mode = 'Sine' is not one of constant, sine, steps"]),
    ("Reference", {"heading_tau": 0.0}, ["heading_tau = 0.0 must be positive and finite (0 < heading_tau < inf) [s]"]),
    ("Reference", {"depth_period": -40.0}, ["depth_period = -40.0 must be non-negative and finite"]),
    ("Reference", {"depth_period": 0.5, "depth_tau": 1.5},  # 100 switches within 60 tau = 90 s
     ["depth_period = 0.5 must be 0 (a single step) or at least 0.9 s", "depth_tau = 1.5 s"]),
    ("Reference", {"depth_period": 1e-9}, ["depth_period = 1e-09 must be 0"]),
    ("Reference", {"heading_mode": "steps", "heading_period": 1.0, "heading_tau": 1.0},  # 0.6 tau < 1 s < 0.6 / |p|
     ["heading_period = 1.0 must be 0 (a single step) or at least", "the sway response"]),
    ("Reference", {"heading_omega": 1e308}, ["output v_r = nan", "dr_r = nan", "not finite"]),  # -a w w sin 0
    ("Reference", {"u0": -1.8}, ["u0 = -1.8 must be positive and finite (0 < u0 < inf) [m/s]"]),
    ("Reference", {"depth_sign": 2}, ["depth_sign = 2 is not one of -1, 1"]),
    ("Reference", {"depth_mode": "steps", "depth_start_time": 0.0, "depth_amplitude": 1e308, "depth_tau": 1e-3},
     ["output dq_r = inf", "not finite"]),
    ("SignDoSmc", {"K1": -1.0}, ["K1 = -1.0 must be non-negative and finite (0 <= K1 < inf)"]),
    ("SignDoSmc", {"gain_domain": "wrong"}, ["gain_domain = 'wrong' is not one of input, printed, sigma"]),
    ("SignDoSmc", {"S1": 0.0, "S2": 0.0, "S3": 0.0}, ["S*B = 0.0", "must be non-zero with a finite inverse"]),
    ("UdeSmc", {"tau": -1.0}, ["tau = -1.0 must be positive and finite (0 < tau < inf) [s]"]),
    ("UdeSmc", {"tau": 0.0}, ["tau = 0.0 must be positive"]),
    ("UdeSmc", {"tau": 1e-320}, ["1/(S B tau) = -inf", "tau too small"]),
    ("UdeSmc", {"K2": -5.0}, ["K2 = -5.0 must be non-negative and finite (0 <= K2 < inf) [1/s]"]),
    ("UdeSmc", {"u_limit": 0.0}, ["u_limit = 0.0 must be positive and finite (0 < u_limit < inf)"]),
    ("UdeSmc", {**BENCH, "B3": 1e-320}, ["S*B = ", "must be non-zero with a finite inverse"]),
    ("StaSmc", {"K": -5.0}, ["K = -5.0 must be positive and finite (0 < K < inf) [1/s]"]),
    ("StaSmc", {"K3": -0.2}, ["K3 = -0.2 must be non-negative and finite (0 <= K3 < inf)"]),
    ("StaSmc", {"K4": -5.0}, ["K4 = -5.0 must be non-negative and finite (0 <= K4 < inf) [1/s]"]),
    ("StaSmc", {"gain_domain": ""}, ["gain_domain = '' is not one of input, printed, sigma"]),
    ("StaSmc", {**BENCH, "A21": 1e308, "S2": 1e308}, ["S A = ", "is not finite: A or S too large"]),
]


@pytest.mark.parametrize("name, parameters, fragments", BAD_PARAMETERS,
                         ids=[f"{n}-{'-'.join(p)}" for n, p, _ in BAD_PARAMETERS])
def test_bad_parameter_gives_fmi2_error(fmu_dir, host, name, parameters, fragments):
    calls = run_calls(parameters) + [["step", 0.0, 0.1], ["get_outputs"]]
    calls.insert(calls.index(["exit"]), ["get_outputs"])
    results = host.request(fmu_dir / f"{name}.fmu", calls, go_on=True)
    assert_refused(_result(results, "exit"), *fragments)
    # after fmi2Error the FMU is in state error (FMI 2.0, section 4.2.4): no step, and the message says why
    assert_refused(_result(results, "step"), "fmi2DoStep is not allowed in state error (entered on: instance: "
                                             "initialisation failed: " + fragments[0])
    # the outputs keep the finite values they had in initialisation mode
    before, after = _result(results, "get_outputs", 0)["value"], _result(results, "get_outputs")["value"]
    assert after == before
    assert_finite(after)
    assert_alive(host)


def test_bad_start_time_gives_fmi2_error(fmu_dir, host):
    results = host.request(fmu_dir / "OceanCurrent.fmu", run_calls(start_time=math.nan))
    assert_refused(_result(results, "exit"), "start time (fmi2SetupExperiment) = nan must be a finite number")
    # sin(omega t + phase) at a start time where omega t overflows
    results = host.request(fmu_dir / "Reference.fmu", run_calls({"heading_omega": 1e299, "heading_amplitude": 1e-300},
                                                                start_time=1e10))
    assert_refused(_result(results, "exit"), "sin(omega t + phase) at t = 10000000000.0 with omega = 1e+299: the "
                                             "angle overflows floating point")


# -- inputs: every one is checked at every step --------------------------------------------
@pytest.mark.parametrize("name", [n for n in FMUS if n not in ("OceanCurrent", "Reference")])
def test_every_input_refuses_non_finite_values(fmu_dir, host, name):
    path = fmu_dir / f"{name}.fmu"
    inputs = _variables(fmu_dir, name, "input")
    assert inputs
    for variable in inputs:
        for value in NON_FINITE:
            expected = f"input {variable.name} = {value!r}: inputs must be finite"
            results = host.request(path, run_calls(STEP_PARAMETERS.get(name), steps=[(0.1, {})]) + [
                ["get_state"], ["set", {variable.name: value}], ["step", 0.1, 0.1], ["get_outputs"],
                ["step", 0.2, 0.1], ["set_state", 0], ["set", {variable.name: 0.0}], ["step", 0.1, 0.1]], go_on=True)
            assert_refused(_result(results, "step", 1), f"instance at t = 0.1: {expected}")
            # the refused step changes nothing: outputs as before it
            assert _result(results, "get_outputs", 2)["value"] == _result(results, "get_outputs", 1)["value"]
            # the FMU is in state error until a state saved before is set (FMI 2.0): then it steps from t = 0.1
            assert_refused(_result(results, "step", 2), "fmi2DoStep is not allowed in state error (entered on: "
                                                        f"instance at t = 0.1: {expected}")
            assert [_result(results, "set_state")["status"], _result(results, "step", 3)["status"]] == [0, 0]
            # at initialisation too
            results = host.request(path, run_calls(inputs={variable.name: value}) + [["get_outputs"]], go_on=True)
            assert_refused(_result(results, "exit"), expected)
            assert_finite(_result(results, "get_outputs")["value"])
    assert_alive(host)


OVERFLOWS = [  # FMU, parameters, steps (h, inputs), fragments of the refusal of the last step
    ("ThirdOrderPlant", {}, [(10.0, {"u": 1e308})], ["output x1 = inf, x2 = inf, x3 = inf: not finite"]),
    ("AuvPlant", {"theta_0": 1e308}, [(1.0, {})], ["output", "z = ", "not finite: floating-point overflow"]),
    ("OceanCurrent", {"profile_y": "sine", "bias_y": 1.5e308, "amplitude_y": 1e308, "omega_y": 1.0},
     [(1.0, {})], ["output d_y = inf: not finite"]),
    ("OceanCurrent", {"profile_z": "sine", "omega_z": 1e308}, [(1.0, {}), (1.0, {})],
     ["sin(omega t + phase) at t = 2.0 with omega = 1e+308: the angle overflows"]),
    ("OceanCurrent", {"profile_y": "gauss_markov", "gm_sample_time": 1e-9}, [(1.0, {})],
     ["Gauss-Markov samples", "at most 1000000"]),
    ("Reference", {"depth_mode": "steps", "depth_start_time": 1.0, "depth_amplitude": 1e308, "depth_tau": 1e-3},
     [(1.0, {})], ["output dq_r = inf", "not finite"]),
    ("SignDoSmc", BENCH, [(0.1, {"x3": 1e308})], ["output u = -inf, u_eq = -inf"]),
    ("UdeSmc", BENCH, [(1e10, {"x1": 1e300}), (1e10, {"x1": 1e300})], ["output", "u_n = ", "not finite"]),
    ("StaSmc", {**BENCH, "u_saturation": True, "u_limit": 1.0}, [(0.1, {"x3": 1e308})],
     ["output u_eq = -inf"]),  # u itself is clamped to -1: the overflow in u_eq is still refused
]


@pytest.mark.parametrize("name, parameters, steps, fragments", OVERFLOWS,
                         ids=[f"{n}-{'-'.join(p) or 'inputs'}" for n, p, _, _ in OVERFLOWS])
def test_overflow_gives_fmi2_error_not_an_infinite_output(fmu_dir, host, name, parameters, steps, fragments):
    results = host.request(fmu_dir / f"{name}.fmu", run_calls(parameters, steps=steps) + [["get_outputs"]],
                           go_on=True)
    assert [r["status"] for r in results if r["call"] == "step"] == [0] * (len(steps) - 1) + [ERROR]
    assert_refused(_result(results, "step"), *fragments)
    before, after = _result(results, "get_outputs", -3)["value"], _result(results, "get_outputs", -1)["value"]
    assert_finite(after)
    assert after == before  # the outputs keep their values from before the refused step
    assert_alive(host)


# -- doStep: step size, communication point, initialisation --------------------------------
@pytest.mark.parametrize("step", [0.0, -1e-3, math.nan, math.inf])
def test_bad_step_size_gives_fmi2_error(fmu_dir, host, step):
    results = host.request(fmu_dir / "ThirdOrderPlant.fmu", run_calls() + [["step", 0.0, step]])
    assert_refused(_result(results, "step"), f"communication step size {step!r} must be positive and finite")


@pytest.mark.parametrize("start, calls, fragment", [
    (0.0, [["step", 0.5, 0.1]], "doStep from t = 0.5, but the FMU is at t = 0.0 (the start time)"),
    (5.0, [["step", 0.0, 0.1]], "doStep from t = 0.0, but the FMU is at t = 5.0 (the start time)"),
    (0.0, [["step", math.nan, 0.1]], "doStep from t = nan"),
    (0.0, [["step", 0.0, 0.1], ["step", 0.3, 0.1]], "doStep from t = 0.3, but the FMU is at t = 0.1 "
                                                    "(the end of the previous step)"),
    (0.0, [["step", 0.0, 0.1], ["step", 0.0, 0.1]], "doStep from t = 0.0, but the FMU is at t = 0.1"),
    # beyond the tolerance of 1e-6 of the previous step (+ ulps): refused
    (0.0, [["step", 0.0, 0.1], ["step", 0.1 + 2e-7, 0.1]], "must match it to 1e-07 s"),
    (1e308, [["step", 1e308, 1e308]], "the end of the step overflows floating point"),
])
def test_communication_point_must_match_the_fmu_time(fmu_dir, host, start, calls, fragment):
    results = host.request(fmu_dir / "UdeSmc.fmu", run_calls(start_time=start) + calls)
    assert [r["status"] for r in results if r["call"] == "step"] == [0] * (len(calls) - 1) + [ERROR]
    assert_refused(_result(results, "step"), fragment)


def test_communication_point_within_the_tolerance_passes(fmu_dir, host):
    h = 0.1
    calls = run_calls() + [["step", 0.0, h], ["step", h + 0.9e-6 * h, h], ["step", 2 * h, h]]  # 0.9e-6 h off
    results = host.request(fmu_dir / "UdeSmc.fmu", calls)
    assert [r["status"] for r in results if r["call"] == "step"] == [0, 0, 0]


@pytest.mark.parametrize("name, parameters", [("ThirdOrderPlant", {}), ("AuvPlant", {}), ("StaSmc", {}),
                                              ("Reference", {}), ("UdeSmc", {"tau": -1.0})])
def test_steps_before_initialisation_are_refused_and_a_failed_one_leaves_no_state_to_go_on_from(fmu_dir, host, name,
                                                                                                 parameters):
    path = fmu_dir / f"{name}.fmu"
    results = host.request(path, [["instantiate"], ["setup", 0.0], ["step", 0.0, 0.1]])
    assert_refused(_result(results, "step"), "fmi2DoStep is not allowed in state instantiated")
    results = host.request(path, [["instantiate"], ["setup", 0.0], ["enter"], ["set", parameters], ["get_state"],
                                  ["step", 0.0, 0.1]])
    assert _result(results, "get_state")["status"] == 0  # FMI 2.0 allows it in initializationMode
    assert_refused(_result(results, "step"), "fmi2DoStep is not allowed in state initializationMode")
    results = host.request(path, [["instantiate"], ["setup", 0.0], ["enter"], ["set", parameters], ["exit"],
                                  ["get_state"], ["serialize", 0]], go_on=True)
    assert _result(results, "get_state")["status"] == 0  # in stepComplete or, after a failure, in error
    if parameters:  # the state of a failed initialisation is for debugging only: setting it is refused
        assert_refused(_result(results, "exit"), "initialisation failed: tau = -1.0")
        set_state = host.request(path, run_calls() + [["deserialize", _result(results, "serialize")["value"]],
                                                      ["set_state", 0]], go_on=True)
        assert_refused(_result(set_state, "set_state"), "it was taken after the FMU failed (initialisation failed: "
                                                        "tau = -1.0")


def test_wrong_references_and_late_parameter_changes_give_fmi2_error(fmu_dir, host):
    variables = {v.name: v.valueReference for v in read_model_description(str(fmu_dir / "UdeSmc.fmu")).modelVariables}
    for call, fragment in [
        (["set_references", "Real", [variables["tau"]], [0.5]], "parameter tau is fixed: it cannot change after init"),
        (["set_references", "Real", [variables["u"]], [1.0]], f"value reference {variables['u']} is not a Real input"),
        (["get_references", "Real", [9999]], "getReal: value reference 9999 is not a Real variable"),
        (["get_references", "Integer", [variables["u"]]], "is not a Integer variable"),
    ]:
        # refused, the FMU is in state error; a state saved before takes it on (FMI 2.0, fmi2Error)
        results = host.request(fmu_dir / "UdeSmc.fmu", run_calls(BENCH) + [
            ["get_state"], call, ["step", 0.0, 1e-3], ["set_state", 0], ["set", {"x1": 0.5}], ["step", 0.0, 1e-3],
            ["get", ["sigma"]]], go_on=True)
        assert_refused(_result(results, call[0]), fragment)
        assert_refused(_result(results, "step", 0), "fmi2DoStep is not allowed in state error")
        assert _result(results, "step", 1)["status"] == 0 and _result(results, "get")["value"] == [0.5]


# -- FMU states --------------------------------------------------------------------------------
def test_a_state_from_elsewhere_is_refused(fmu_dir, host):
    def serialised(name, parameters):
        results = host.request(fmu_dir / f"{name}.fmu", run_calls(parameters, steps=[(0.1, {})])
                               + [["get_state"], ["serialize", 0]])
        return _result(results, "serialize")["value"]

    def set_into(name, parameters, data):
        """The result of setting data, after asserting that a refusal left the FMU's own state as it was."""
        results = host.request(fmu_dir / f"{name}.fmu", run_calls(parameters) + [
            ["get_state"], ["serialize", 0], ["deserialize", data], ["set_state", 1], ["get_state"],
            ["serialize", 2]], go_on=True)
        refused = _result(results, "set_state")
        if refused["status"] == ERROR:
            assert _result(results, "serialize", 0)["value"] == _result(results, "serialize", 1)["value"]
        return refused

    assert_refused(set_into("UdeSmc", {}, serialised("ThirdOrderPlant", {})),
                   "FMU state not set: it is a state of 'ThirdOrderPlant', not of a UdeSmc")
    assert_refused(set_into("UdeSmc", {"tau": 0.1}, serialised("UdeSmc", {"tau": 0.2})),
                   "it was taken with other parameters: tau = 0.2 (here 0.1)")
    assert_refused(set_into("UdeSmc", {}, sealed(b"\xff\xfe")),
                   "the serialised bytes are not an FMU state (UnicodeDecodeError")
    assert_refused(set_into("UdeSmc", {}, sealed(b"[1, 2]")), "it is not an FMU state")
    assert_refused(set_into("UdeSmc", {}, sealed(b"{]")), "not an FMU state (JSONDecodeError")
    assert_refused(set_into("UdeSmc", {}, sealed(b'{"fmu": "UdeSmc", "internal": [], "variables": 3}')),
                   "FMU state not set: its fields are fmu, internal, variables; an FMU state has damage, fmu, internal")
    assert_refused(set_into("UdeSmc", {}, b"{}".hex()), "not an FMU state (no auv-cosim state header")


def test_bytes_that_are_not_utf8_and_a_null_state_give_fmi2_error(fmu_dir, host):
    profile = next(v for v in read_model_description(str(fmu_dir / "OceanCurrent.fmu")).modelVariables
                   if v.name == "profile_y")
    results = host.request(fmu_dir / "OceanCurrent.fmu", [["instantiate"], ["setup", 0.0], ["enter"],
                                                          ["set_string_bytes", profile.valueReference, "ff fe 41"],
                                                          ["get_references", "String", [profile.valueReference]],
                                                          ["set_null_state"], ["exit"]], go_on=True)
    assert_refused(_result(results, "set_string_bytes"),
                   f"fmi2SetString: the value for value reference {profile.valueReference} is not UTF-8 text")
    assert _result(results, "get_references")["value"] == ["slow"]  # the refused string left the profile as it was
    assert_refused(_result(results, "set_null_state"), "fmi2SetFMUstate: the FMU state is NULL")
    assert_refused(_result(results, "exit"), "fmi2ExitInitializationMode is not allowed in state error")
    results = host.request(fmu_dir / "OceanCurrent.fmu", run_calls(steps=[(0.1, {})]) + [["set_null_state"]])
    assert_refused(_result(results, "set_null_state"), "fmi2SetFMUstate: the FMU state is NULL")
    assert_alive(host)


def sealed(payload):
    """payload behind the header and digest auv_cosim.fmi.slave writes, as hex: bytes past the integrity check."""
    return (STATE_HEADER + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload).hex()


# inputs that move each FMU away from the state of a run without inputs, so that a set state shows
STATE_INPUTS = {"ThirdOrderPlant": {"u": 1.0}, "AuvPlant": {"delta_r": 0.2, "delta_s": 0.1},
                "StaSmc": {"x1": 0.3, "x2": 0.1}}


def _saved(fmu_dir, host, name):
    """(serialised state as bytes, outputs after one more step) of a run of one step of 0.1 with STATE_INPUTS."""
    results = host.request(fmu_dir / f"{name}.fmu", run_calls(steps=[(0.1, STATE_INPUTS[name])])
                           + [["get_state"], ["serialize", 0], ["step", 0.1, 0.1], ["get_outputs"]])
    return bytes.fromhex(_result(results, "serialize")["value"]), _result(results, "get_outputs")["value"]


def _set_and_step(fmu_dir, host, name, data):
    """(set_state result, outputs after one more step) in an instance one step of 0.1 into a run without inputs.

    After the set, the FMU's own state is got and set again before the step: a refused set leaves the FMU in
    state error (FMI 2.0), from which an FMU state takes it on; so the step shows what the FMU holds after the
    set, accepted or refused."""
    results = host.request(fmu_dir / f"{name}.fmu", run_calls(steps=[(0.1, {})])
                           + [["deserialize", data.hex()], ["set_state", 0], ["get_state"], ["set_state", 1],
                              ["step", 0.1, 0.1], ["get_outputs"]], go_on=True)
    assert [r["status"] for r in results[-4:]] == [0, 0, 0, 0], results[-4:]
    return _result(results, "set_state", 0), _result(results, "get_outputs")["value"]


@pytest.mark.parametrize("name", ["ThirdOrderPlant", "AuvPlant", "StaSmc"])
def test_a_damaged_state_is_refused_and_leaves_the_fmu_as_it_was(fmu_dir, host, name):
    data, after = _saved(fmu_dir, host, name)
    result, outputs = _set_and_step(fmu_dir, host, name, data)
    assert result["status"] == 0 and outputs == after  # the intact state continues bit for bit
    _, untouched = _set_and_step(fmu_dir, host, name, b"not a state")  # refused: the instance goes on its own way
    assert untouched != after  # so a damaged state that were accepted would show
    header, payload = data.split(b"\n", 1)
    state = json.loads(payload)
    real = fmu(name).outputs[0].name  # an output: a fixed parameter would be refused as "other parameters" first
    for damaged, fragment in [
        (data[:-7], "digest does not match"),  # truncated
        (data[:len(header) + 20] + bytes([data[len(header) + 20] ^ 0x04]) + data[len(header) + 21:],
         "digest does not match"),  # one bit flipped in the JSON
        (bytes.fromhex(sealed(json.dumps({**state, "variables": {**state["variables"], real: math.nan}}).encode())),
         f"{real} = nan is not finite"),
        (bytes.fromhex(sealed(json.dumps({**state, "variables": {**state["variables"], real: "1.0"}}).encode())),
         f"{real} = '1.0' is not a Real"),
        (bytes.fromhex(sealed(json.dumps({**state, "time": math.inf}).encode())), "its time = inf is not a finite"),
        (bytes.fromhex(sealed(json.dumps({**state, "internal": _poison(state["internal"])}).encode())),
         "= nan is not finite"),
    ]:
        result, outputs = _set_and_step(fmu_dir, host, name, damaged)
        assert_refused(result, "FMU state not set", fragment)
        assert outputs == untouched  # as if no state had been set: the instance stepped on from its own


def _poison(internal):
    """The internal state with its first number replaced by NaN."""
    if isinstance(internal, float):
        return math.nan
    if isinstance(internal, dict):
        key = next(k for k, v in internal.items() if _has_number(v))
        return {**internal, key: _poison(internal[key])}
    index = next(i for i, v in enumerate(internal) if _has_number(v))
    return internal[:index] + [_poison(internal[index])] + internal[index + 1:]


def _has_number(value):
    return isinstance(value, float) or isinstance(value, (list, dict)) and any(
        _has_number(v) for v in (value.values() if isinstance(value, dict) else value))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_no_damaged_serialised_state_changes_what_the_fmu_computes(fmu_dir, host, data):
    """Random truncations and bit flips of a serialised state: each is refused (fmi2Error) or, never in
    practice, accepted with exactly the numbers of the intact state."""
    name = data.draw(st.sampled_from(["ThirdOrderPlant", "AuvPlant", "StaSmc"]), label="fmu")
    state, after = _saved(fmu_dir, host, name)
    if data.draw(st.booleans(), label="truncate"):
        damaged = state[:data.draw(st.integers(0, len(state) - 1), label="length")]
    else:
        position = data.draw(st.integers(0, len(state) - 1), label="byte")
        damaged = state[:position] + bytes([state[position] ^ (1 << data.draw(st.integers(0, 7)))]) \
            + state[position + 1:]
    result, outputs = _set_and_step(fmu_dir, host, name, damaged)
    assert result["status"] == ERROR or outputs == after


def test_restored_state_steps_from_its_own_time(fmu_dir, host):
    calls = run_calls(steps=[(0.1, {"u": 1.0})] * 3) + [["get_state"], ["step", 0.3, 0.1], ["set_state", 0],
                                                         ["step", 0.4, 0.1], ["set_state", 0], ["step", 0.3, 0.1],
                                                         ["get_outputs"]]
    results = host.request(fmu_dir / "ThirdOrderPlant.fmu", calls, go_on=True)
    assert_refused(_result(results, "step", -2), "doStep from t = 0.4, but the FMU is at t = 0.3")
    assert _result(results, "step", -1)["status"] == 0
    # x3' = u: x3 = 1 + 1.0 * 0.4 after the four steps of u = 1 that count
    assert _result(results, "get_outputs")["value"]["x3"] == pytest.approx(1.4, abs=1e-14)


# -- property: random parameters and inputs never crash, hang, go Fatal or give NaN ------------
def _real_values():
    return st.one_of(st.floats(-10.0, 10.0), st.floats(allow_nan=True, allow_infinity=True),
                     st.sampled_from([0.0, -0.0, 1e-320, -1e-300, 1e300, -1e308, 1.7e308, math.nan, math.inf]))


def _string_values(variable):
    """The start value, the names the description offers, or any text (no NUL: a C string ends there)."""
    offered = re.findall(r"'(\w+)'", variable.description or "")
    for names in re.findall(r"one of ([\w, ]+)", variable.description or ""):
        offered += [name.strip() for name in names.split(",") if name.strip()]
    return st.one_of(st.sampled_from([variable.start, *offered]),
                     st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12))


def _parameter_value(variable):
    if variable.type == "Real":
        return st.one_of(st.just(float(variable.start)), _real_values())
    if variable.type == "Integer":
        return st.one_of(st.sampled_from([int(variable.start), 0, 1, -1, 2]), st.integers(-2 ** 31, 2 ** 31 - 1))
    if variable.type == "Boolean":
        return st.booleans()
    return _string_values(variable)


@pytest.fixture(scope="module")
def descriptions(fmu_dir):
    return {name: read_model_description(str(fmu_dir / f"{name}.fmu")) for name in FMUS}


@settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_random_parameters_and_inputs_run_cleanly_or_fail_cleanly(fmu_dir, host, descriptions, data):
    name = data.draw(st.sampled_from(sorted(FMUS)), label="fmu")
    variables = descriptions[name].modelVariables
    parameters = [v for v in variables if v.causality == "parameter"]
    chosen = data.draw(st.lists(st.sampled_from(parameters), max_size=5, unique_by=lambda v: v.name),
                       label="parameters")
    values = {v.name: data.draw(_parameter_value(v), label=v.name) for v in chosen}
    inputs = [v.name for v in variables if v.causality == "input"]
    steps = data.draw(st.lists(st.tuples(st.sampled_from([1e-3, 0.1, 1.0, 37.0]) | st.floats(1e-6, 1e4),
                                         st.fixed_dictionaries({}, optional={n: _real_values() for n in inputs})),
                               min_size=1, max_size=4), label="steps")
    calls = run_calls(values, steps=steps)
    calls.insert(calls.index(["exit"]), ["get_outputs"])  # outputs read in initialisation mode too
    results = host.request(fmu_dir / f"{name}.fmu", calls, go_on=True)
    for result in results:
        assert result["status"] in (0, ERROR), result
        assert all(status < FATAL for status, _ in result["log"]), result
        if result["status"] == ERROR:
            assert _errors(result), result
        if result["call"] == "get_outputs":
            assert_finite(result["value"])
    assert_alive(host)


# -- time grids that importers use all pass ------------------------------------------------------
@pytest.mark.parametrize("start", [0.0, 0.1, 1e4])
def test_products_sums_and_nanoseconds_of_the_step_all_pass(fmu_dir, start):
    """t0 + n h (our master, fmpy), t += h (Ecos) and integer nanoseconds (libcosim), 4000 steps each."""
    h, steps = 1e-3, 4000
    grids = {
        "product": [start + n * h for n in range(steps)],
        "sum": [],
        "nanoseconds": [(round(start * 1e9) + n * 1_000_000) / 1e9 for n in range(steps)],
    }
    t = start
    for _ in range(steps):
        grids["sum"].append(t)
        t += h
    for grid, times in grids.items():
        controller = FmuInstance(fmu_dir / "StaSmc.fmu", start_time=start).initialize()
        for t in times:
            controller.slave.doStep(t, h)  # raises on a refused step
        controller.close()
