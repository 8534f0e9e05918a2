"""The shared FMI layer of the native FMUs (auv_cosim/fmi/c/): the FMI 2.0 state machine, argument and value checks
with the messages of the Python FMUs, the doStep time check, the FMU state bit for bit and damaged states
refused, determinism."""
import math
import random

import pytest

from tests.native_support import FMI_ERROR, Driven, native_folder, recorded_inputs, run

# FMI 2.0.4, section 4.2.4 (the table of the co-simulation calling sequence): the states in which each
# function may be called, written here from the standard, independently of auv_cosim/fmi/c/fmi2_layer.c.
ALL = {"instantiated", "initializationMode", "stepComplete", "terminated", "error"}
LEGAL = {
    "setupExperiment": {"instantiated"},
    "enterInitializationMode": {"instantiated"},
    "exitInitializationMode": {"initializationMode"},
    "doStep": {"stepComplete"},
    "terminate": {"stepComplete"},
    "getReal": {"initializationMode", "stepComplete", "terminated", "error"},
    "setReal": {"instantiated", "initializationMode", "stepComplete"},
    "reset": ALL,
    "getFMUstate": ALL,
}
H = 1e-3  # s


@pytest.fixture(scope="module")
def native(fmu_dir):
    return native_folder(fmu_dir)


def _in_state(path, state):
    """A fresh instance of the FMU at path brought into the named FMI state."""
    driven = Driven(path)
    if state == "instantiated":
        return driven
    driven.fmu.setupExperiment(startTime=0.0)
    driven.fmu.enterInitializationMode()
    if state == "initializationMode":
        return driven
    if state == "error":
        driven.set("x1_0", math.inf)
        assert driven.status("exitInitializationMode") == FMI_ERROR
        return driven
    driven.fmu.exitInitializationMode()
    if state == "terminated":
        driven.fmu.terminate()
    return driven


def _call(driven, function):
    arguments = {"setupExperiment": (None, 0.0), "doStep": (0.0, H), "getReal": ([driven.vr("x1")],),
                 "setReal": ([driven.vr("u")], [0.5])}
    return driven.status(function, *arguments.get(function, ()))


@pytest.mark.parametrize("state", sorted(ALL))
@pytest.mark.parametrize("function", sorted(LEGAL))
def test_each_function_is_legal_exactly_in_the_states_of_the_standard(native, function, state):
    driven = _in_state(native / "ThirdOrderPlant.fmu", state)
    before = len(driven.errors())
    status = _call(driven, function)
    refusals = [m for m in driven.errors()[before:] if "is not allowed in state" in m]
    if state in LEGAL[function]:
        assert not refusals, refusals
    else:
        assert status == FMI_ERROR
        assert len(refusals) == 1 and f"fmi2{function[0].upper()}{function[1:]}" in refusals[0] \
            and f"in state {state}" in refusals[0], refusals
    driven.free()


def test_set_fmu_state_is_legal_in_the_instantiated_state_and_continues_bit_for_bit(native):
    """A state serialised from an instance mid-run, set into a fresh instance that was only instantiated,
    continues as the first instance does."""
    path = native / "ThirdOrderPlant.fmu"
    inputs = recorded_inputs(2, 200, seed=1)
    first = Driven(path)
    first.initialise()
    for n, row in enumerate(inputs[:100]):
        first.fmu.setReal([first.vr("u"), first.vr("d")], row)
        first.fmu.doStep(n * H, H)
    state = first.fmu.getFMUstate()
    serialised = first.fmu.serializeFMUstate(state)
    fresh = Driven(path, "fresh")
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(serialised))
    rows = {"first": [], "fresh": []}
    for driven, key in ((first, "first"), (fresh, "fresh")):
        for n, row in enumerate(inputs[100:], start=100):
            driven.fmu.setReal([driven.vr("u"), driven.vr("d")], row)
            driven.fmu.doStep(n * H, H)
            rows[key].append(driven.outputs())
    assert rows["first"] == rows["fresh"] and fresh.errors() == []
    first.free()
    fresh.free()


BAD_PARAMETERS = [  # FMU, the parameters set: each refused by a check, by the combination or by the model
    ("ThirdOrderPlant", {"x2_0": math.nan}),
    ("StaSmc", {"K": -1.0}),
    ("StaSmc", {"K3": -0.25}),
    ("StaSmc", {"gain_domain": "storm"}),
    ("StaSmc", {"discretisation": "implicit", "gain_domain": "input"}),  # implicit needs the sigma reading
    ("UdeSmc", {"tau": 0.0}),
    ("UdeSmc", {"tau": 1e-320}),  # 1/(S B tau) overflows
    ("SignDoSmc", {"S1": 1e300, "A11": 1e10}),  # S A overflows
    ("SignDoSmc", {"B1": 0.0, "B2": 0.0, "B3": 0.0}),  # S B = 0
    ("OceanCurrent", {"profile_y": "50%s"}),
    ("OceanCurrent", {"seed": -3}),
    ("OceanCurrent", {"gm_limit": -1.0}),
    ("OceanCurrent", {"Vc_time_constant": math.inf}),
    ("AuvPlant", {"uncertainty": 1.0}),
    ("AuvPlant", {"S_z1": 0.0, "S_z2": 0.0, "S_z3": 0.0}),  # the surface does not see b
    ("AuvPlant", {"fin_actuator": True, "fin_time_constant": -0.1}),
    ("Reference", {"depth_tau": 0.0}),
    ("Reference", {"depth_period": 0.5}),  # shorter than 0.6 time constants of the smoothing
    ("Reference", {"heading_mode": "steps", "heading_period": 1.0}),  # shorter than the sway response allows
    ("Reference", {"heading_mode": "steps_limited", "heading_period": 3.0}),  # shorter than a transition
    ("Reference", {"depth_mode": "steps_limited", "depth_jerk_time": 1e-320}),  # the jerk limit overflows
    ("LqiController", {"B1": 0.0, "B2": 0.0, "B3": 0.0}),
    ("NpsAuv", {"variant": "mss2019", "rho": 1025.0}),  # the file's rounded inverse fits its own M only
    ("NpsAuv", {"Xudot": 100.0}),  # M no longer positive definite
    ("NpsAuv", {"internal_step": 0.0}),
]


@pytest.mark.parametrize("fmu, parameters", BAD_PARAMETERS)
def test_a_bad_parameter_gives_fmi2error_with_the_python_fmus_message(fmu_dir, native, fmu, parameters):
    """The native FMU refuses what the Python FMU refuses, with the very same message (naming the variable,
    its value and the accepted range): the Python FMU is the independent reference here."""
    messages = {}
    for variant, path in (("python", fmu_dir / f"{fmu}.fmu"), ("native", native / f"{fmu}.fmu")):
        driven = Driven(path, "component")
        status = driven.initialise(parameters)
        messages[variant] = (status, driven.errors())
        driven.free()
    assert messages["native"][0] == FMI_ERROR and messages["python"][0] == FMI_ERROR
    assert messages["native"][1] == messages["python"][1], messages


def test_values_are_named_as_python_repr_names_them(native):
    """Every double in a message is written as Python's repr writes it (shortest round trip, its exponent
    rules): checked on 300 values from 5e-324 to 1e308 through the message of a refused K3 = -|v|."""
    rng = random.Random(7)
    values = [5e-324, 1e-5, 1e-4, 0.1, 0.5, 1.0, 2.0, 100.0, 1e15, 1e16, 1.5e16, 123456789012345680.0, 1e308,
              0.30000000000000004, 2 ** -1074 * 3]
    values += [rng.uniform(0, 10) for _ in range(100)] + [10 ** rng.uniform(-320, 308) for _ in range(185)]
    driven = Driven(native / "StaSmc.fmu", "component")
    for value in values:
        driven.fmu.reset()
        assert driven.initialise({"K3": -value}) == FMI_ERROR
        assert driven.errors()[-1] == (f"component: initialisation failed: K3 = {-value!r} must be non-negative "
                                       "and finite (0 <= K3 < inf)"), value
    driven.free()


def test_a_non_finite_input_is_refused_by_name_and_the_outputs_keep_their_values(native):
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise()
    driven.fmu.doStep(0.0, H)
    before = driven.outputs()
    driven.fmu.setReal([driven.vr("u"), driven.vr("d")], [math.inf, math.nan])
    assert driven.status("doStep", H, H) == FMI_ERROR
    assert driven.errors() == ["plant at t = 0.001: input u = inf, d = nan: inputs must be finite"]
    assert driven.outputs() == before  # in the Error state, outputs may be read for diagnostics
    driven.free()


def test_an_overflowing_state_is_refused_by_name(native):
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise()
    driven.fmu.setReal([driven.vr("u")], [1e308])
    before = driven.outputs()
    assert driven.status("doStep", 0.0, 1e6) == FMI_ERROR
    assert driven.errors()[0].startswith("plant at t = 0.0: output x1 = inf") and "floating-point overflow" in \
        driven.errors()[0]
    assert driven.outputs() == before
    driven.free()


@pytest.mark.parametrize("start, h, t, accepted", [
    (0.0, H, 0.0, True),
    (0.0, H, 0.5e-9, True),  # within 1e-6 of the step
    (0.0, H, 2e-9, False),
    (0.0, H, -H, False),
    (0.0, 0.0, 0.0, False),  # step size must be positive
    (0.0, -H, 0.0, False),
    (0.0, math.inf, 0.0, False),
    (1e300, 1.0, 1e300, True),
    (1.7e308, 1.7e308, 1.7e308, False),  # the end of the step overflows
])
def test_do_step_checks_the_communication_point_and_the_step(native, start, h, t, accepted):
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise(start=start)
    status = driven.status("doStep", t, h)
    assert (status == 0) == accepted, driven.errors()
    if not accepted:
        assert len(driven.errors()) == 1 and driven.errors()[0].startswith("plant: ")
    driven.free()


def test_the_time_check_accepts_accumulated_time_and_names_the_mismatch(native):
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise()
    t = 0.0
    for _ in range(3000):  # t += h drifts from n h by rounding: accepted
        driven.fmu.doStep(t, H)
        t += H
    assert driven.status("doStep", t + 0.01, H) == FMI_ERROR
    message = driven.errors()[0]
    assert message.startswith(f"plant: doStep from t = {t + 0.01!r}, but the FMU is at t = {t!r} (the end of the "
                              "previous step)"), message
    driven.free()


def test_arguments_are_checked_and_a_refused_call_changes_nothing(native):
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise()
    assert driven.status("getReal", [99]) == FMI_ERROR
    assert driven.status("setReal", [driven.vr("x1")], [1.0]) == FMI_ERROR  # an output
    assert driven.status("setReal", [driven.vr("x1_0")], [2.0]) == FMI_ERROR  # fixed after initialisation
    assert driven.status("getInteger", [driven.vr("u")]) == FMI_ERROR  # a Real
    assert driven.errors() == ["plant: fmi2GetReal: value reference 99 is not a Real variable",
                               "plant: fmi2SetReal: value reference 5 (x1) is an output, not an input or parameter",
                               "plant: parameter x1_0 is fixed: it cannot change after initialisation",
                               "plant: fmi2GetInteger: value reference 3 is not a Integer variable"]
    assert driven.status("doStep", 0.0, H) == 0  # still stepping
    driven.free()


def _stepped(driven, inputs, first=0):
    rows = []
    for n, row in enumerate(inputs, start=first):
        driven.fmu.setReal([driven.vr(name) for name in driven.names("input")], row)
        driven.fmu.doStep(n * H, H)
        rows.append(driven.outputs())
    return rows


@pytest.mark.parametrize("fmu, parameters", [
    ("ThirdOrderPlant", {}),
    ("OceanCurrent", {"profile_y": "gauss_markov", "profile_z": "gauss_markov", "gm_sample_time": 0.0025,
                      "Vc_profile": "gauss_markov", "seed": 11}),
    ("StaSmc", {"discretisation": "implicit", "u_saturation": True, "u_limit": 0.3}),
    ("UdeSmc", {"u_saturation": True, "u_limit": 0.3}),
    ("AuvPlant", {"fin_actuator": True, "uncertainty": 0.2, "uncertainty_seed": 3}),
    ("Reference", {"heading_mode": "steps_limited", "heading_start_time": 0.1, "depth_start_time": 0.2}),
    ("LqiController", {"u_saturation": True, "u_limit": 0.3}),
    ("NpsAuv", {"fin_actuator": True, "uncertainty": 0.1, "uncertainty_seed": 2}),
])
def test_fmu_state_restores_everything_bit_for_bit(native, fmu, parameters):
    driven = Driven(native / f"{fmu}.fmu")
    driven.initialise(parameters)
    inputs = recorded_inputs(len(driven.names("input")), 400, seed=5)
    _stepped(driven, inputs[:150])
    state = driven.fmu.getFMUstate()
    after = _stepped(driven, inputs[150:], 150)
    driven.fmu.setFMUstate(state)
    assert _stepped(driven, inputs[150:], 150) == after
    fresh = Driven(native / f"{fmu}.fmu", "fresh")
    fresh.initialise(parameters)
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(driven.fmu.serializeFMUstate(state)))
    assert _stepped(fresh, inputs[150:], 150) == after
    driven.free()
    fresh.free()


def test_damaged_states_are_refused_and_leave_the_fmu_unchanged(native):
    """Every single flipped byte, and every cut, of a serialised state is refused with fmi2Error; the FMU then
    continues exactly as if nothing had been set."""
    path = native / "StaSmc.fmu"
    inputs = recorded_inputs(9, 60, seed=2)
    driven = Driven(path, "controller")
    driven.initialise()
    _stepped(driven, inputs[:20])
    serialised = driven.fmu.serializeFMUstate(driven.fmu.getFMUstate())
    _stepped(driven, inputs[20:30], 20)
    reference = Driven(path, "reference")
    reference.initialise()
    _stepped(reference, inputs[:30])
    damaged = [serialised[:cut] for cut in range(0, len(serialised), 37)]
    damaged += [serialised[:i] + bytes([serialised[i] ^ (1 << (i % 8))]) + serialised[i + 1:]
                for i in range(len(serialised))]
    for broken in damaged:
        before = len(driven.errors())
        assert driven.status("setFMUstate", driven.fmu.deSerializeFMUstate(broken)) == FMI_ERROR
        assert driven.errors()[before].startswith("controller: FMU state not set: ")
    assert _stepped(driven, inputs[30:], 30) == _stepped(reference, inputs[30:], 30)
    driven.free()
    reference.free()


def test_states_of_another_fmu_or_other_parameters_are_refused(native):
    plant = Driven(native / "ThirdOrderPlant.fmu", "plant")
    plant.initialise()
    controller = Driven(native / "StaSmc.fmu", "controller")
    controller.initialise()
    other = Driven(native / "StaSmc.fmu", "other")
    other.initialise({"K4": 2.0})
    plant_state = plant.fmu.serializeFMUstate(plant.fmu.getFMUstate())
    assert controller.status("setFMUstate", controller.fmu.deSerializeFMUstate(plant_state)) == FMI_ERROR
    assert controller.status("setFMUstate", other.fmu.getFMUstate()) == FMI_ERROR
    assert controller.errors() == [
        "controller: FMU state not set: it is a state of ThirdOrderPlant, not of a StaSmc",
        "controller: FMU state not set: it was taken with other parameters: K4 = 2.0 (here 5.0)"]
    for driven in (plant, controller, other):
        driven.free()


@pytest.mark.parametrize("fmu", ["ThirdOrderPlant", "OceanCurrent", "SignDoSmc", "UdeSmc", "StaSmc", "AuvPlant",
                                 "Reference", "LqiController", "NpsAuv"])
def test_runs_are_deterministic(native, fmu):
    path = native / f"{fmu}.fmu"
    parameters = {"profile_y": "gauss_markov", "gm_sample_time": 0.002} if fmu == "OceanCurrent" else {}
    count = len(Driven(path).names("input"))
    inputs = recorded_inputs(count, 300, seed=9) if count else [[]] * 300
    assert run(path, parameters, inputs) == run(path, parameters, inputs)


def test_reset_returns_to_the_start_values(native):
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise({"x1_0": 4.0})
    first = _stepped(driven, recorded_inputs(2, 20, seed=3))
    driven.fmu.reset()
    driven.initialise({"x1_0": 4.0})
    assert _stepped(driven, recorded_inputs(2, 20, seed=3)) == first
    driven.fmu.reset()
    driven.initialise()
    assert driven.outputs()[0] == 1.0  # x1_0 back at its start value
    driven.free()


def test_an_error_state_is_left_by_setting_a_saved_state(native):
    """After fmi2Error the FMU is in the Error state (FMI 2.0): doStep is refused with the reason, and a state
    saved before brings it back."""
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise()
    state = driven.fmu.getFMUstate()
    driven.fmu.setReal([driven.vr("u")], [math.nan])
    assert driven.status("doStep", 0.0, H) == FMI_ERROR
    assert driven.status("doStep", 0.0, H) == FMI_ERROR
    assert "not allowed in state error (after: plant at t = 0.0: input u = nan" in driven.errors()[-1]
    driven.fmu.setFMUstate(state)
    driven.fmu.setReal([driven.vr("u")], [0.0])
    assert driven.status("doStep", 0.0, H) == 0
    driven.free()
