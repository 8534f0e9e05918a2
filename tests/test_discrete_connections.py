"""Integer and Boolean connections between third-party FMUs, against their closed form.

A counter steps count = start + n (Integer) and odd = count is odd (Boolean), and a Real ramp = count / 2;
a receiver holds, as Real outputs, the Integer, Boolean and Real inputs it was given before its step (and
before exitInitializationMode). So row n of the receiver shows what the master passed it in step n, under
Gauss-Seidel (the counter's new values when the counter steps first, else those at the step's start) and
Jacobi (always those at the step's start).
"""
import re
import zipfile

import numpy as np
import pytest

import auv_cosim.master.stepping
from auv_cosim.builder.fmus import compile_shim, complete_fmu
from auv_cosim.master import CosimError, simulate
from auv_cosim.ssp_format.reader import SspError
from tests.test_master import build_plain_pythonfmu, ssd

COUNTER_SLAVE = '''
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class Counter(Fmi2Slave):
    """count = start + the steps taken, odd = count is odd, ramp = count / 2."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.start, self.count, self.odd, self.ramp = 0, 0, False, 0.0
        self.register_variable(Integer("start", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Integer("count", causality=Fmi2Causality.output))
        self.register_variable(Boolean("odd", causality=Fmi2Causality.output))
        self.register_variable(Real("ramp", causality=Fmi2Causality.output))

    def show(self):
        self.odd = self.count % 2 == 1
        self.ramp = self.count / 2

    def exit_initialization_mode(self):
        self.count = self.start
        self.show()

    def do_step(self, current_time, step_size):
        self.count += 1
        self.show()
        return True
'''

RECEIVER_SLAVE = '''
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Integer, Real


class Receiver(Fmi2Slave):
    """k_seen, flag_seen (1 or 0) and x_seen: the inputs k, flag and x it holds (set before the step);
    fmi2SetInteger fails for a k above k_max."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.flag, self.x, self.k_max = -7, False, -1.5, 2**31 - 1
        self.k_seen, self.flag_seen, self.x_seen = 0.0, 0.0, 0.0
        self.register_variable(Integer("k_max", causality=Fmi2Causality.parameter, variability="fixed"))
        self.register_variable(Integer("k", causality=Fmi2Causality.input, setter=self.set_k))
        self.register_variable(Boolean("flag", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.input))
        for name in ("k_seen", "flag_seen", "x_seen"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def set_k(self, value):
        if value > self.k_max:
            raise ValueError(f"receiver: k = {value} is above k_max = {self.k_max}")
        self.k = value

    def show(self):
        self.k_seen, self.flag_seen, self.x_seen = float(self.k), 1.0 if self.flag else 0.0, self.x

    def exit_initialization_mode(self):
        self.show()

    def do_step(self, current_time, step_size):
        self.show()
        return True
'''
START, H, STEPS = 5, 0.1, 4500  # three chunks of 2000 steps (the slots carry over chunk boundaries)
COUNTER = ("counter", "Counter", [("count", "output"), ("odd", "output"), ("ramp", "output")],
           [("start", "Integer", START)])
RECEIVER = ("receiver", "Receiver", [("k", "input"), ("flag", "input"), ("x", "input"), ("k_seen", "output"),
                                     ("flag_seen", "output"), ("x_seen", "output")], [])
WIRES = [("counter", "count", "receiver", "k"), ("counter", "odd", "receiver", "flag"),
         ("counter", "ramp", "receiver", "x")]
UNTYPED = ("count", "odd", "k", "flag")  # connectors without a type: the master takes the FMU variable's
TYPED = {"count": "Integer", "k": "Integer", "odd": "Boolean", "flag": "Boolean"}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("discrete")
    receiver = build_plain_pythonfmu(folder, "thirdparty_discrete_receiver", RECEIVER_SLAVE, "Receiver")
    complete_fmu(receiver, compile_shim(folder))  # the project's status shim: the FMU's messages are logged
    return {"Counter": build_plain_pythonfmu(folder, "thirdparty_discrete_counter", COUNTER_SLAVE, "Counter"),
            "Receiver": receiver}


def system(path, fmus, components, wires, body=None, typed=False):
    """An .ssp of the components and wires; body: (text, replacement) applied to the SSD first. The Integer
    and Boolean connectors are untyped, or with typed typed as ssc:Integer and ssc:Boolean."""
    text = ssd(components, wires, 0.0, STEPS * H, H)
    for name in UNTYPED:
        kind = f"<ssc:{TYPED[name]}/>" if typed else ""
        text = re.sub(rf'(<ssd:Connector name="{name}" kind="\w+">)<ssc:Real/>', rf"\1{kind}", text)
    if body is not None:
        assert body[0] in text
        text = text.replace(*body)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("SystemStructure.ssd", text)
        for name, fmu in fmus.items():
            archive.write(fmu, f"resources/{name}.fmu")
    return path


def expected(seen):
    """The receiver's columns in closed form, from the counts it saw per row: k, odd(k), k / 2."""
    seen = np.asarray(seen, dtype=float)
    return {"receiver.k_seen": seen, "receiver.flag_seen": seen % 2.0, "receiver.x_seen": seen / 2.0}


def check(result, columns):
    for name, values in columns.items():
        assert np.array_equal(result[name], values), (name, result[name][:4], values[:4])


n = np.arange(STEPS + 1)


def test_gauss_seidel_passes_the_new_values_of_a_component_stepped_before(fmus, tmp_path):
    result = simulate(system(tmp_path / "gs.ssp", fmus, [COUNTER, RECEIVER], WIRES))
    assert np.array_equal(result["counter.ramp"], (START + n) / 2.0)
    check(result, expected(START + n))  # row 0: fed before exitInitializationMode


def test_jacobi_passes_the_values_at_the_start_of_the_step(fmus, tmp_path):
    result = simulate(system(tmp_path / "jacobi.ssp", fmus, [COUNTER, RECEIVER], WIRES), coupling="jacobi")
    check(result, expected(np.concatenate(([START], START + n[1:] - 1))))


def test_a_component_stepped_first_sees_the_values_at_the_start_of_the_step(fmus, tmp_path):
    result = simulate(system(tmp_path / "late.ssp", fmus, [RECEIVER, COUNTER], WIRES))
    # row 0: the receiver exits initialisation before the counter, with its own start values
    assert (result["receiver.k_seen"][0], result["receiver.flag_seen"][0], result["receiver.x_seen"][0]) == \
        (-7.0, 0.0, -1.5)
    check(result[1:], {name: values[1:] for name, values in expected(START + n - 1).items()})


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_the_python_loop_passes_the_same_values_as_the_c_loop(fmus, tmp_path, monkeypatch, coupling):
    path = system(tmp_path / "loops.ssp", fmus, [COUNTER, RECEIVER], WIRES)
    assert auv_cosim.master.stepping._loop_library() is not None
    compiled = simulate(path, coupling=coupling)
    monkeypatch.setattr(auv_cosim.master.stepping, "_LOOP", None)
    python = simulate(path, coupling=coupling)
    assert all(np.array_equal(python[name], compiled[name]) for name in compiled.dtype.names)


@pytest.mark.parametrize("loop", ["C", "Python"])
def test_a_refused_integer_names_the_call_and_keeps_the_rows_before(fmus, tmp_path, monkeypatch, loop):
    limit = START + 2500  # refused in step 2501 (second chunk), from t = 2500 h, where k = START + 2501
    receiver = (*RECEIVER[:3], [("k_max", "Integer", limit)])
    path = system(tmp_path / "refused.ssp", fmus, [COUNTER, receiver], WIRES)
    if loop == "Python":
        monkeypatch.setattr(auv_cosim.master.stepping, "_LOOP", None)
    with pytest.raises(CosimError) as error:
        simulate(path)
    text = str(error.value)
    # pythonfmu reports an exception in a setter as fmi2Fatal
    assert f"component 'receiver' (Receiver.fmu): fmi2SetInteger failed with fmi2Fatal at t = {2500 * H!r}" in text
    assert f"k = {limit + 1} is above k_max = {limit}" in text
    partial = error.value.partial
    assert len(partial) == 2501
    check(partial, {name: values[:2501] for name, values in expected(START + n).items()})


WRONG = [
    ("Integer to Real", [("counter", "count", "receiver", "x")], None,
     "connection counter.count -> receiver.x: the start is Integer and the end Real; SSP connects variables of "
     "one type only (no conversion)"),
    ("Boolean to Integer", [("counter", "odd", "receiver", "k")], None,
     "connection counter.odd -> receiver.k: the start is Boolean and the end Integer"),
    ("linear transformation on an Integer", [("counter", "count", "receiver", "k", (2.0, 0.0))], None,
     "connection counter.count -> receiver.k: an ssc:LinearTransformation (factor 2.0, offset 0.0) applies to "
     "Real connections only, this one is Integer (SSP allows an ssc:IntegerMappingTransformation there, which the "
     "master does not support)"),
    ("linear transformation on a Boolean", [("counter", "odd", "receiver", "flag", (1.0, 1.0))], None,
     "this one is Boolean (SSP allows an ssc:BooleanMappingTransformation there"),
    ("integer mapping", [("counter", "count", "receiver", "k")],
     ('endConnector="k">', 'endConnector="k"><ssc:IntegerMappingTransformation><ssc:MapEntry source="1" '
                           'target="2"/></ssc:IntegerMappingTransformation>'),
     "connection counter.count -> receiver.k: ssc:IntegerMappingTransformation is not supported"),
]


@pytest.mark.parametrize("label, wires, body, message", WRONG, ids=[w[0] for w in WRONG])
def test_connections_ssp_does_not_allow_or_the_master_does_not_support_are_refused(fmus, tmp_path, label, wires,
                                                                                    body, message):
    path = system(tmp_path / "wrong.ssp", fmus, [COUNTER, RECEIVER], wires, body)
    with pytest.raises(SspError) as error:
        simulate(path)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_typed_integer_and_boolean_connectors_pass_the_same_values(fmus, tmp_path):
    path = system(tmp_path / "typed.ssp", fmus, [COUNTER, RECEIVER], WIRES, typed=True)
    with zipfile.ZipFile(path) as archive:
        assert b'<ssc:Integer/>' in archive.read("SystemStructure.ssd")
    result = simulate(path)
    check(result, expected(START + n))


@pytest.mark.parametrize("wires, body, message", [
    ([("counter", "odd", "receiver", "k")], None,
     "connection counter.odd -> receiver.k: joins a Boolean and a Integer connector (SSP converts no type)"),
    ([("counter", "count", "receiver", "k", (2.0, 0.0))], None,
     "connection counter.count -> receiver.k: ssc:LinearTransformation applies to Real connections only, this "
     "one is Integer"),
])
def test_typed_connectors_the_reader_refuses(fmus, tmp_path, wires, body, message):
    with pytest.raises(SspError) as error:
        simulate(system(tmp_path / "wrong-typed.ssp", fmus, [COUNTER, RECEIVER], wires, body, typed=True))
    assert message in str(error.value) and "\n" not in str(error.value)
