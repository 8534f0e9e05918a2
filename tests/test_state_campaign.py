"""A hypothesis campaign over serialised FMU states of every FMU: no damaged state changes what an FMU computes.

Each example takes a state of an FMU (two steps into a run with parameters and inputs), damages it, and sets
it into an instance of the same FMU one step into a run without inputs. The set must either be refused with
fmi2Error and leave that instance as it was, or be accepted only if it has exactly the effect of the intact
state. Either way the instance's own FMU state is then got and set (a refused set leaves it in state error,
FMI 2.0) and it steps once from the time that state holds: its outputs are compared with those of the
original's next step (accepted) or of the instance's own next step (refused). Damage: truncation, one or
several bit flips, NaN or an infinity in any number, parts of another FMU's state, values out of range or of
the wrong type behind a recomputed digest, and reordered, extra or missing fields.
"""
import copy
import hashlib
import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from auv_cosim.fmi.checks import ModelError
from auv_cosim.fmi.fmu_state import STATE_HEADER
from auv_cosim.registry import fmu, fmus
from tests.fmu_host import ERROR, FmuHost, run_calls
from tests.test_state_machine import RUNS

FMUS = tuple(fmus())
H = 0.1  # [s]
CAMPAIGN = settings(max_examples=100, derandomize=True, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.fixture(scope="module")
def host():
    worker = FmuHost()
    yield worker
    worker.close()


def _outputs(results):
    return [r["value"] for r in results if r["call"] == "get_outputs"][-1]


@pytest.fixture(scope="module")
def originals(fmu_dir, host):
    """{FMU: (serialised state, outputs of the original's next step, outputs of the target's own next step)}."""
    table = {}
    for name in FMUS:
        parameters, inputs = RUNS[name]
        path = fmu_dir / f"{name}.fmu"
        original = host.request(path, run_calls(parameters, steps=[(H, inputs), (H, inputs)])
                                + [["get_state"], ["serialize", 0], ["step", 2 * H, H], ["get_outputs"]])
        data = bytes.fromhex(next(r for r in original if r["call"] == "serialize")["value"])
        _, own = _set_and_step(host, path, parameters, b"")
        table[name] = (data, _outputs(original), own)
        assert table[name][1] != own, name  # so that an accepted damaged state would show
    return table


def _set_and_step(host, path, parameters, data):
    """(the set's result, the outputs after the instance's own state is got and set and one step is done)."""
    results = host.request(path, run_calls(parameters, steps=[(H, {})]) + [
        ["deserialize", data.hex()], ["set_state", 0], ["get_state"], ["set_state", 1],
        ["step_at_state_time", 1, H], ["get_outputs"]], go_on=True)
    assert [r["status"] for r in results[-4:]] == [0, 0, 0, 0], results[-4:]
    return next(r for r in results if r["call"] == "set_state"), _outputs(results)


def _judge(fmu_dir, host, originals, name, damaged, must_refuse=False):
    """Set damaged into an instance of the FMU: refused and the instance as it was, or the intact state's effect."""
    data, after, own = originals[name]
    result, outputs = _set_and_step(host, fmu_dir / f"{name}.fmu", RUNS[name][0], damaged)
    if result["status"] == ERROR:
        assert any(status == ERROR for status, _ in result["log"]), result
        assert outputs == own  # as if nothing had been set
    else:
        assert not must_refuse, f"accepted: {damaged[:300]!r}"
        assert result["status"] == 0 and outputs == after
    return result


def _seal(state):
    """The state serialised with a recomputed digest: past the integrity check, to the validation."""
    payload = json.dumps(state).encode("utf-8")
    return STATE_HEADER + hashlib.sha256(payload).hexdigest().encode("ascii") + b"\n" + payload


def _state(data):
    return json.loads(data.split(b"\n", 1)[1])


def _paths(value, path=()):
    """The paths (keys and indices) of every number (not a bool) in a nested structure."""
    if isinstance(value, dict):
        return [p for key, item in value.items() for p in _paths(item, path + (key,))]
    if isinstance(value, list):
        return [p for index, item in enumerate(value) for p in _paths(item, path + (index,))]
    return [path] if type(value) in (int, float) else []


def _at(state, path):
    for key in path:
        state = state[key]
    return state


def _replaced(state, path, value):
    state = copy.deepcopy(state)
    container = state
    for key in path[:-1]:
        container = container[key]
    container[path[-1]] = value
    return state


names = st.sampled_from(FMUS)


@CAMPAIGN
@given(name=names, data=st.data())
def test_truncated_states_are_refused(fmu_dir, host, originals, name, data):
    state = originals[name][0]
    _judge(fmu_dir, host, originals, name, state[:data.draw(st.integers(0, len(state) - 1))], must_refuse=True)


@CAMPAIGN
@given(name=names, data=st.data())
def test_bit_flips_anywhere_are_refused(fmu_dir, host, originals, name, data):
    damaged = bytearray(originals[name][0])
    for position in data.draw(st.lists(st.integers(0, len(damaged) - 1), min_size=1, max_size=8, unique=True)):
        damaged[position] ^= 1 << data.draw(st.integers(0, 7))
    _judge(fmu_dir, host, originals, name, bytes(damaged), must_refuse=True)


@CAMPAIGN
@given(name=names, data=st.data())
def test_nan_and_infinities_in_any_number_are_refused(fmu_dir, host, originals, name, data):
    state = _state(originals[name][0])
    path = data.draw(st.sampled_from(_paths(state)))
    bad = data.draw(st.sampled_from([math.nan, math.inf, -math.inf]))
    result = _judge(fmu_dir, host, originals, name, _seal(_replaced(state, path, bad)), must_refuse=True)
    assert "FMU state not set" in str(result["log"])


@CAMPAIGN
@given(name=names, other=names, part=st.sampled_from(["fmu", "variables", "internal", "whole"]))
def test_parts_of_another_fmus_state_are_refused(fmu_dir, host, originals, name, other, part):
    if other == name:
        other = FMUS[(FMUS.index(name) + 1) % len(FMUS)]
    state, foreign = _state(originals[name][0]), _state(originals[other][0])
    damaged = foreign if part == "whole" else {**state, part: foreign[part]}
    _judge(fmu_dir, host, originals, name, _seal(damaged), must_refuse=True)


def _out_of_range(variable):
    """Values a parameter's own check refuses (the range the FMU declares), as candidates."""
    candidates = {"Real": [-1e308, -2.0, -1.0, -1e-320, 0.0, 1e-320, 2.0, 1e308],
                  "Integer": [-2 ** 31, -2, -1, 0, 2, 3, 2 ** 31 - 1], "Boolean": [], "String": ["", "storm", "%s"]}
    refused = []
    for value in candidates[variable.type]:
        try:
            variable.check(variable.name, value, variable.unit)
        except ModelError as error:
            refused.append((value, str(error)))
    return refused


WRONG_TYPES = {"Real": ["1.0", None, True, [1.0], 1], "Integer": [1.0, "1", None, True], "Boolean": [1, "true", None],
               "String": [1, None, ["slow"]]}


@CAMPAIGN
@given(name=names, data=st.data())
def test_values_out_of_range_or_of_another_type_behind_a_new_digest_are_refused(fmu_dir, host, originals, name,
                                                                               data):
    state = _state(originals[name][0])
    variable = data.draw(st.sampled_from(fmu(name).variables))
    choices = [(value, None) for value in WRONG_TYPES[variable.type]]
    if variable.check is not None:
        choices += _out_of_range(variable)
    value, message = data.draw(st.sampled_from(choices))
    damaged = _replaced(state, ("variables", variable.name), value)
    result = _judge(fmu_dir, host, originals, name, _seal(damaged), must_refuse=True)
    if message is not None:
        assert message in str(result["log"])


@CAMPAIGN
@given(name=names, data=st.data())
def test_internal_values_of_another_form_behind_a_new_digest_are_refused(fmu_dir, host, originals, name, data):
    """Another type at a leaf, integers outside [0, 2^32), a negative previous step, lists cut or grown."""
    state = _state(originals[name][0])
    paths = _paths({"internal": state["internal"]})
    lists = sorted({path[:-1] for path in paths if isinstance(path[-1], int)})
    kinds = ["previous_step"] + (["type", "integer"] if paths else []) + (["length"] if lists else [])
    kind = data.draw(st.sampled_from(kinds))
    if kind == "previous_step":
        damaged = {**state, "previous_step": -data.draw(st.floats(1e-300, 1e300))}
    elif kind == "length":
        path = data.draw(st.sampled_from(lists))
        items = _at(state, path)
        damaged = _replaced(state, path, items + [0.0] if data.draw(st.booleans()) else items[:-1])
    else:
        path = data.draw(st.sampled_from(paths))
        # None is a value of a random generator's cached normal deviate ('rng'[2]): in range, not another type
        types = ["0.5", [0.0], True] + ([] if path[-2:] == ("rng", 2) else [None])
        bad = data.draw(st.sampled_from(types if kind == "type" else [-1, 2 ** 32, -2 ** 40]))
        damaged = _replaced(state, path, bad)
    _judge(fmu_dir, host, originals, name, _seal(damaged), must_refuse=True)


@CAMPAIGN
@given(name=names, data=st.data())
def test_extra_or_missing_fields_are_refused_and_reordered_ones_have_the_same_effect(fmu_dir, host, originals, name,
                                                                                    data):
    state = _state(originals[name][0])
    where = data.draw(st.sampled_from(["top", "variables"] + (["internal"] if isinstance(state["internal"], dict)
                                                              else [])))
    part = state if where == "top" else state[where]
    change = data.draw(st.sampled_from(["reorder", "extra", "missing"]))
    if change == "reorder":
        keys = data.draw(st.permutations(list(part)))
        changed = {key: part[key] for key in keys}
    elif change == "extra":
        changed = {**part, data.draw(st.sampled_from(["extra", "x9", "mode2", ""])): 0.0}
    else:
        missing = data.draw(st.sampled_from(sorted(part)))
        changed = {key: value for key, value in part.items() if key != missing}
    damaged = changed if where == "top" else {**state, where: changed}
    result = _judge(fmu_dir, host, originals, name, _seal(damaged), must_refuse=change != "reorder")
    if change == "reorder":
        assert result["status"] == 0  # the same state: accepted, and (checked) the intact state's effect
