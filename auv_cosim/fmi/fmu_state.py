"""FMU states of the project's slaves: what one holds, its bytes, and why a state cannot be set.

A state (a dict, JSON-serialisable) holds every field of FIELDS: the FMU's name, the
state of the calling sequence it was taken in (mode, one of MODES), why the model failed
before it was taken (damage, or None), the start time, the FMU's time and last step, every
variable's value and the model's internal state (None before initialisation). Serialised, it is
the JSON behind a header with its SHA-256 digest, so damaged bytes are refused; every value of
a readable state is validated before anything of it is set (state_problem, internal_problem).
"""
import hashlib
import itertools
import json
import math
import re

from auv_cosim.fmi.checks import ModelError

STATE_HEADER = b"auv-cosim FMU state 2 sha256:"  # then 64 hex digits of the JSON's digest, a newline, the JSON
FIELDS = frozenset({"fmu", "mode", "damage", "start_time", "time", "previous_step", "variables", "internal"})
INITIALISED_MODES = ("stepComplete", "terminated")  # a state taken in these holds the model's internal state
MODES = ("instantiated", "initializationMode") + INITIALISED_MODES
GENERATOR_WORD = 2 ** 32  # the integers of an internal state (counters, indices, generator words) are below it
GENERATOR_WORDS = 625  # random.Random.getstate(): 624 words of the Mersenne Twister and its position
MAX_STATE_BYTES = 64 * 2 ** 20  # a serialised state is refused beyond (the largest, a system FMU's, is < 1 MB)
MAX_NESTING = 32  # a state's JSON nests at most this deep (the project's states: 6 at most)
_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')  # a JSON string, escapes and all
_BRACKET = re.compile(rb"[\[\]{}]")


def to_bytes(state, header=STATE_HEADER):
    """The state as JSON behind the header and the SHA-256 digest of the JSON."""
    payload = json.dumps(state).encode("utf-8")
    return header + hashlib.sha256(payload).hexdigest().encode("ascii") + b"\n" + payload


def from_bytes(data, header=STATE_HEADER):
    """The state of to_bytes, or {"unreadable": why} when the bytes are too many, the header is missing, the
    digest does not match, the JSON nests deeper than MAX_NESTING or does not parse (refused when set, with
    fmi2Error: never an exception into pythonfmu, which would make it fmi2Fatal)."""
    digest_end = len(header) + 64
    if len(data) > MAX_STATE_BYTES:
        return {"unreadable": f"{len(data)} bytes: a state has at most {MAX_STATE_BYTES}"}
    if not data.startswith(header) or data[digest_end:digest_end + 1] != b"\n":
        return {"unreadable": f"no auv-cosim state header ({header.decode('ascii').removesuffix(' sha256:')})"}
    payload = data[digest_end + 1:]
    if hashlib.sha256(payload).hexdigest().encode("ascii") != data[len(header):digest_end]:
        return {"unreadable": "its SHA-256 digest does not match: the bytes were changed or cut"}
    depth = _nesting(payload)
    if depth > MAX_NESTING:
        return {"unreadable": f"its JSON nests {depth} deep: a state nests at most {MAX_NESTING}"}
    try:
        return json.loads(payload.decode("utf-8"))
    except (ValueError, RecursionError) as error:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        return {"unreadable": f"{type(error).__name__}: {error}"}


def _nesting(payload):
    """How deep the arrays and objects of a JSON text nest at most (brackets inside strings not counted)."""
    brackets = _BRACKET.findall(_JSON_STRING.sub(b"", payload))
    return max(itertools.accumulate(1 if b in b"[{" else -1 for b in brackets), default=0)


def state_problem(state, fmu):
    """Why state cannot be set into an instance of the FMU described by fmu (auv_cosim.fmi.description), or
    None: its form, its mode, and every value (type, finiteness, each parameter's check)."""
    if not isinstance(state, dict):
        return "it is not an FMU state"
    if "unreadable" in state:
        return f"the serialised bytes are not an FMU state ({state['unreadable']})"
    if set(state) != FIELDS:
        return f"its fields are {', '.join(sorted(map(str, state)))}; an FMU state has {', '.join(sorted(FIELDS))}"
    if state["fmu"] != fmu.name:
        return f"it is a state of {state['fmu']!r}, not of a {fmu.name}"
    if state["damage"] is not None:
        return f"it was taken after the FMU failed ({state['damage']}): FMI 2.0 gives its values for debugging only"
    if state["mode"] not in MODES:
        return f"its mode {state['mode']!r} is not one of {', '.join(MODES)}"
    return _variables_problem(state["variables"], fmu) or _times_problem(state)


def _variables_problem(variables, fmu):
    if not isinstance(variables, dict) or set(variables) != {v.name for v in fmu.variables}:
        return "its variables are not those of this FMU"
    for variable in fmu.variables:
        value = variables[variable.name]
        if not _of_type(variable.type, value):
            return f"{variable.name} = {value!r} is not a {variable.type}"
        if variable.type == "Real" and not math.isfinite(value):
            return f"{variable.name} = {value!r} is not finite"
        if variable.check is not None:
            try:
                variable.check(variable.name, value, variable.unit)
            except ModelError as error:
                return str(error)
    return None


def _times_problem(state):
    for name in ("start_time", "time", "previous_step"):
        if not (_of_type("Real", state[name]) and math.isfinite(state[name])):
            return f"its {name} = {state[name]!r} is not a finite number"
    if state["previous_step"] < 0.0:
        return f"its previous step {state['previous_step']!r} is negative"
    initialised = state["mode"] in INITIALISED_MODES
    if initialised == (state["internal"] is None):
        return (f"it was taken in mode {state['mode']} but holds {'no' if initialised else 'an'} internal state "
                "of the model")
    return None


def internal_problem(internal, reference, where="internal state"):
    """Why internal is not an internal state of the form of reference (the internal state of a model built
    from the same parameters), or None: the same nesting, dict keys and list lengths; at every leaf the same
    type, floats finite, integers in [0, 2^32); in the state of a random generator the cached normal deviate
    may be None or a float."""
    if _is_generator_state(reference):
        if not (isinstance(internal, list) and len(internal) == 3):
            return f"its {where} is not the state of a random generator"
        version, words, cached = internal
        problem = internal_problem([version, words], reference[:2], where)
        if problem is None and not (cached is None or (type(cached) is float and math.isfinite(cached))):
            problem = f"its {where}[2] = {cached!r} is neither None nor a finite float"
        return problem
    if isinstance(reference, dict):
        if not isinstance(internal, dict) or set(internal) != set(reference):
            return f"its {where} is not a dict with the keys {', '.join(sorted(reference))}"
        return _first(internal_problem(internal[key], reference[key], f"{where}[{key!r}]") for key in reference)
    if isinstance(reference, list):
        if not isinstance(internal, list) or len(internal) != len(reference):
            return f"its {where} is not a list of {len(reference)}"
        return _first(internal_problem(item, ref, f"{where}[{k}]") for k, (item, ref) in
                      enumerate(zip(internal, reference)))
    return _leaf_problem(internal, reference, where)


def _is_generator_state(value):
    """True for the state of Python's random.Random as a list: [version, 625 integers, cached normal deviate]."""
    return (isinstance(value, list) and len(value) == 3 and type(value[0]) is int and isinstance(value[1], list)
            and len(value[1]) == GENERATOR_WORDS and (value[2] is None or type(value[2]) is float))


def _leaf_problem(value, reference, where):
    if type(value) is not type(reference):
        return f"its {where} = {value!r} is not a {type(reference).__name__}"
    if type(value) is float and not math.isfinite(value):
        return f"its {where} = {value!r} is not finite"
    if type(value) is int and not 0 <= value < GENERATOR_WORD:
        return f"its {where} = {value!r} is not in [0, 2^32)"
    return None


def _first(problems):
    return next((problem for problem in problems if problem is not None), None)


def _of_type(kind, value):
    """True if value is a value of the FMI type kind as a state holds it (a Real is a float)."""
    return type(value) is {"Real": float, "Integer": int, "Boolean": bool, "String": str}[kind]
