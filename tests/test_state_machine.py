"""Every FMU follows the FMI 2.0 calling sequence: every function in every reachable state, against the table.

The table is auv_cosim.fmi.calling_sequence (FMI 2.0.4, section 4.2.4); a few of its entries are also
checked here against the standard's own words, so that a wrong table fails too. Calls run in a worker
process (tests/fmu_host.py): a crash fails a case, not pytest.
"""
import math

import fmpy
import pytest

from auv_cosim.fmi.calling_sequence import ALLOWED, REACHABLE_STATES, STATES
from auv_cosim.registry import fmus
from tests.fmu_host import ERROR, FmuHost, run_calls
from tests.test_fmus import BENCH, STEP_PARAMETERS

FMUS = tuple(fmus())
H = 0.1  # the communication step of the runs here [s]
DISCARD = 2  # fmi2Discard

# after ["instantiate"], the calls that bring an instance into each reachable state
REACH = {
    "instantiated": [],
    "initializationMode": [["setup", 0.0], ["enter"]],
    "stepComplete": [["setup", 0.0], ["enter"], ["exit"], ["step", 0.0, H]],
    "terminated": [["setup", 0.0], ["enter"], ["exit"], ["step", 0.0, H], ["fmi", "fmi2Terminate"]],
    "error": [["setup", 0.0], ["enter"], ["exit"], ["step", 0.0, H], ["step", 5.0, H]],  # t is not the FMU's time
}
def reach(name, state):
    """The calls that bring an instance of the FMU into the state, with the parameters it needs to take steps of
    H (STEP_PARAMETERS)."""
    calls = REACH[state]
    if name in STEP_PARAMETERS and ["enter"] in calls:
        at = calls.index(["enter"]) + 1
        calls = calls[:at] + [["set", STEP_PARAMETERS[name]]] + calls[at:]
    return calls


# legal calls the FMUs cannot serve: their capability flags exclude them (fmi2Error, naming the flag)
UNSUPPORTED = {"fmi2GetDirectionalDerivative": "providesDirectionalDerivative is false",
               "fmi2SetRealInputDerivatives": "canInterpolateInputs is false",
               "fmi2GetRealOutputDerivatives": "maxOutputDerivativeOrder is 0"}
# legal status inquiries: FMI 2.0, section 4.2.3, answers a status the slave cannot give with fmi2Discard
STATUS = ("fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
          "fmi2GetStringStatus")


@pytest.fixture(scope="module")
def host():
    worker = FmuHost()
    yield worker
    worker.close()


def _errors(result):
    return " | ".join(message for status, message in result["log"] if status == ERROR)


def _mismatch(function, state, result):
    """Why the result of calling function in state disagrees with the table, or None."""
    if state not in ALLOWED[function]:
        expected = f"instance: {function} is not allowed in state {state}"
        return None if result["status"] == ERROR and expected in _errors(result) else f"expected {expected!r}"
    if function in UNSUPPORTED:
        ok = result["status"] == ERROR and UNSUPPORTED[function] in _errors(result)
        return None if ok else f"expected fmi2Error naming {UNSUPPORTED[function]!r}"
    if function in STATUS:
        return None if result["status"] == 0 and result["value"] == DISCARD else "expected fmi2Discard"
    return None if result["status"] == 0 else "expected a call that works"


@pytest.mark.parametrize("name", FMUS)
def test_every_function_in_every_reachable_state_follows_the_table(fmu_dir, host, name):
    mismatches = []
    for state in REACHABLE_STATES:
        for function in ALLOWED:
            calls = [["instantiate"]] + reach(name, state) + [["get_state"], ["fmi", function, H]]
            results = host.request(fmu_dir / f"{name}.fmu", calls, go_on=True)
            reached = [0] * len(reach(name, state)) + [0]  # the calls up to the state, then fmi2GetFMUstate
            if state == "error":
                reached[-2] = ERROR
            assert [r["status"] for r in results[1:-1]] == reached, (state, results)
            problem = _mismatch(function, state, results[-1])
            if problem is not None:
                mismatches.append(f"{function} in {state}: {problem}, got {results[-1]}")
    assert not mismatches, "\n".join(mismatches)


def test_the_table_says_what_the_standard_says():
    """Entries of FMI 2.0.4, section 4.2.4, in the standard's words, checked against the table."""
    assert set(STATES) == {"instantiated", "initializationMode", "stepComplete", "stepInProgress", "stepFailed",
                           "stepCanceled", "terminated", "error", "fatal"}
    assert ALLOWED["fmi2DoStep"] == ("stepComplete",)  # "fmi2DoStep ... only in stepComplete"
    assert ALLOWED["fmi2EnterInitializationMode"] == ("instantiated",)  # and fmi2SetupExperiment
    assert ALLOWED["fmi2ExitInitializationMode"] == ("initializationMode",)
    assert set(ALLOWED["fmi2Terminate"]) == {"stepComplete", "stepFailed"}
    for function in ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"):
        assert {"instantiated", "terminated", "error"} <= set(ALLOWED[function])  # "x" in those columns
    assert "instantiated" not in ALLOWED["fmi2GetReal"] and "error" in ALLOWED["fmi2GetReal"]  # 7: debugging only
    assert "terminated" not in ALLOWED["fmi2SetReal"] and "error" not in ALLOWED["fmi2SetReal"]
    assert all("fatal" not in states for states in ALLOWED.values())  # "not possible to call any other function"


def test_after_terminate_steps_and_sets_are_refused_and_the_state_can_still_be_got(fmu_dir, host):
    inputs = {"u": 1.0}
    results = host.request(fmu_dir / "ThirdOrderPlant.fmu", run_calls(steps=[(H, inputs)]) + [
        ["fmi", "fmi2Terminate"], ["get_state"], ["serialize", 0], ["get_outputs"], ["step", H, H]], go_on=True)
    assert [r["status"] for r in results[-5:-1]] == [0] * 4  # fmi2Terminate, fmi2GetFMUstate, serialise, get
    step = results[-1]
    assert step["status"] == ERROR and "fmi2DoStep is not allowed in state terminated" in _errors(step)
    results = host.request(fmu_dir / "ThirdOrderPlant.fmu", run_calls(steps=[(H, inputs)]) + [
        ["fmi", "fmi2Terminate"], ["set", {"u": 2.0}]], go_on=True)
    assert results[-1]["status"] == ERROR and "fmi2SetReal is not allowed in state terminated" in _errors(
        results[-1])


def test_initialisation_mode_cannot_be_entered_again_and_nothing_rewinds(fmu_dir, host):
    """Entering initialisation mode after steps is refused; the FMU keeps its time and state (read in state
    error, where FMI 2.0 allows getting values)."""
    results = host.request(fmu_dir / "ThirdOrderPlant.fmu", run_calls(steps=[(H, {"u": 1.0})] * 3) + [
        ["enter"], ["exit"], ["get_outputs"], ["step", 0.0, H]], go_on=True)
    enter = [r for r in results if r["call"] == "enter"][-1]
    assert enter["status"] == ERROR and "fmi2EnterInitializationMode is not allowed in state stepComplete" in \
        _errors(enter)
    after = results[-2]["value"]
    assert after == results[-5]["value"]  # the outputs after the third step: x3 = 1 + 0.3
    assert after["x3"] == pytest.approx(1.3, abs=1e-14)
    assert results[-1]["status"] == ERROR  # no step from t = 0, nor from anywhere: the FMU is in state error


# parameters that move each FMU away from its defaults (so a fresh instance would run another model) and inputs
# (each scaled by cos(n) at step n)
RUNS = {
    "ThirdOrderPlant": ({"x1_0": 0.3}, {"u": 0.3, "d": -0.1}),
    "AuvPlant": ({"uncertainty": 0.2, "uncertainty_seed": 3, "fin_actuator": True},
                 {"delta_r": 0.1, "delta_s": -0.05, "d_y": 0.2, "d_z": 0.1}),
    "NpsAuv": ({"fin_actuator": True}, {"delta_r": 0.05, "delta_s": -0.05, "n": 100.0}),
    "OceanCurrent": ({"profile_y": "gauss_markov", "profile_z": "gauss_markov", "gm_sample_time": 0.02, "seed": 7},
                     {}),
    "Reference": ({"depth_start_time": 0.5, "depth_period": 1.0, "depth_tau": 0.2}, {}),
    "SignDoSmc": (BENCH, {"x1": 0.4, "x2": -0.2}),
    "UdeSmc": ({**BENCH, "tau": 0.3}, {"x1": 0.4, "x2": -0.2}),
    "StaSmc": ({**BENCH, "discretisation": "implicit"}, {"x1": 0.4, "x2": -0.2}),
    "LqiController": ({"u_saturation": True, "u_limit": 0.1}, {"x3": 0.5, "x_r3": -0.2}),
    "AuvSensors": ({**STEP_PARAMETERS["AuvSensors"], "psi_sample_period": 2 * H, "psi_noise_std": 0.01, "psi_latency": 3,
                    "z_bias_walk": 0.02, "r_resolution": 0.01, "seed": 9}, {"psi": 0.3, "z": -2.0, "r": 0.05}),
}


def _steps(inputs, first, last):
    calls = []
    for n in range(first, last):
        calls += [["set", {k: v * math.cos(n) for k, v in inputs.items()}], ["step", n * H, H], ["get_outputs"]]
    return calls


@pytest.mark.parametrize("name", FMUS)
def test_a_state_set_right_after_instantiation_steps_bit_for_bit_like_the_original(fmu_dir, host, name):
    """The strict importer's sequence: fmi2Instantiate, fmi2DeSerializeFMUstate, fmi2SetFMUstate, fmi2DoStep:
    no parameter set, no initialisation; the state brings its parameters and the instance to stepComplete."""
    parameters, inputs = RUNS[name]
    path = fmu_dir / f"{name}.fmu"
    original = host.request(path, run_calls(parameters) + _steps(inputs, 0, 10) + [["get_state"], ["serialize", 0]]
                            + _steps(inputs, 10, 20))
    data = next(r for r in original if r["call"] == "serialize")["value"]
    expected = [r["value"] for r in original if r["call"] == "get_outputs"][-10:]
    fresh = host.request(path, [["instantiate"], ["deserialize", data], ["set_state", 0]] + _steps(inputs, 10, 20))
    assert [r["value"] for r in fresh if r["call"] == "get_outputs"] == expected
    default = host.request(path, run_calls() + _steps(inputs, 0, 20))  # the same steps with default parameters
    assert [r["value"] for r in default if r["call"] == "get_outputs"][-10:] != expected


@pytest.mark.parametrize("name", ["ThirdOrderPlant", "UdeSmc", "OceanCurrent"])
def test_states_taken_before_initialisation_bring_the_instance_back_there(fmu_dir, host, name):
    """A state taken in instantiated (parameters set) or initializationMode (inputs set too), set into a fresh
    instance, continues as the original: initialisation and steps give the same numbers."""
    parameters, inputs = RUNS[name]
    path = fmu_dir / f"{name}.fmu"
    first = {k: 0.5 * v for k, v in inputs.items()}
    for taken_after, rest in ([["instantiate"], ["set", parameters], ["setup", 0.0]],
                              [["enter"], ["set", first], ["exit"], ["get_outputs"]]), \
                             ([["instantiate"], ["set", parameters], ["setup", 0.0], ["enter"], ["set", first]],
                              [["exit"], ["get_outputs"]]):
        original = host.request(path, taken_after + [["get_state"], ["serialize", 0]] + rest + _steps(inputs, 0, 5))
        data = next(r for r in original if r["call"] == "serialize")["value"]
        fresh = host.request(path, [["instantiate"], ["deserialize", data], ["set_state", 0]] + rest
                             + _steps(inputs, 0, 5))
        outputs = [[r["value"] for r in results if r["call"] == "get_outputs"] for results in (original, fresh)]
        assert outputs[1] == outputs[0]


@pytest.mark.parametrize("name", ["OceanCurrent", "Reference"])
def test_fmpy_runs_a_saved_state_in_a_fresh_instance(fmu_dir, host, name):
    """fmpy.simulate_fmu(fmu_state=bytes) instantiates, sets the state and steps, without initialising:
    the numbers of the original run's continuation on the same time grid."""
    parameters, _ = RUNS[name]
    path = fmu_dir / f"{name}.fmu"
    grid = [2.0 + n * H for n in range(11)]  # fmpy's communication points from 2.0 by 0.1 to 3.0
    steps = [["step", t, t_next - t] for t, t_next in zip(grid, grid[1:])]
    original = host.request(path, run_calls(parameters) + [["step", n * H, H] for n in range(20)]
                            + [["get_state"], ["serialize", 0]] + steps + [["get_outputs"]])
    data = bytes.fromhex(next(r for r in original if r["call"] == "serialize")["value"])
    result = fmpy.simulate_fmu(str(path), fmu_state=data, start_time=2.0, stop_time=3.0, output_interval=H)
    expected = original[-1]["value"]
    assert result["time"][-1] == pytest.approx(3.0) and {k: result[k][-1] for k in expected} == expected
