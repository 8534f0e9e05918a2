"""The FMI 3.0 co-simulation FMUs (auv_cosim.builder.fmi3): valid for fmpy, the FMI 2.0 native FMUs' variables
in FMI 3.0's terms, the FMI 2.0 native FMUs' numbers and FMU states bit for bit, and FMI 3.0's own refusals."""
import ctypes
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave, fmi3Float64, fmi3ValueReference
from fmpy.validation import validate_fmu

from auv_cosim.builder.native import native_fmus

FMUS = native_fmus()
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
STEPS = 200  # communication steps of a run: short, and long enough for every model's dynamics to move
FMI_ERROR = 3


def _input_signals(md, steps):
    """A structured array of the inputs of a model description: a sine of its own frequency on each input."""
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    if not inputs:
        return None
    step = float(md.defaultExperiment.stepSize)
    time = np.arange(steps + 1) * step
    signals = np.zeros(len(time), dtype=[("time", np.float64)] + [(name, np.float64) for name in inputs])
    signals["time"] = time
    for k, name in enumerate(inputs):
        signals[name] = 0.1 * np.sin(2 * np.pi * (k + 1) * time / (steps * step))
    return signals


def _bits(array):
    return np.ascontiguousarray(array, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("fmu", FMUS)
def test_fmpy_validates_each_fmi3_fmu_clean(fmi3_fmu_dir, fmu):
    path = fmi3_fmu_dir / f"{fmu}.fmu"
    assert read_model_description(str(path)).fmiVersion == "3.0"
    assert validate_fmu(str(path)) == []


@pytest.mark.parametrize("fmu", FMUS)
def test_variables_are_the_fmi2_native_fmus_in_fmi3_terms(native_fmu_dir, fmi3_fmu_dir, fmu):
    fmi2 = read_model_description(str(native_fmu_dir / f"{fmu}.fmu"))
    fmi3 = read_model_description(str(fmi3_fmu_dir / f"{fmu}.fmu"))
    independent = [v for v in fmi3.modelVariables if v.causality == "independent"]
    assert [(v.name, v.type, v.unit, v.valueReference) for v in independent] == [
        ("time", "Float64", "s", len(fmi2.modelVariables))]
    pairs = list(zip(fmi2.modelVariables, [v for v in fmi3.modelVariables if v.causality != "independent"],
                     strict=True))
    for old, new in pairs:
        assert (new.name, new.valueReference, new.causality, new.description, new.unit) == (
            old.name, old.valueReference, old.causality, old.description, old.unit)
        assert new.type == FMI3_TYPES[old.type]
        assert new.start == old.start, old.name  # fmpy's text of the start value, None for outputs
        assert new.initial == old.initial or (old.initial is None and new.causality == "input")
        assert new.variability == old.variability
    assert sorted(u.name for u in fmi3.unitDefinitions) == sorted({u.name for u in fmi2.unitDefinitions} | {"s"})
    experiment = (fmi3.defaultExperiment.startTime, fmi3.defaultExperiment.stopTime, fmi3.defaultExperiment.stepSize)
    assert experiment == (fmi2.defaultExperiment.startTime, fmi2.defaultExperiment.stopTime,
                          fmi2.defaultExperiment.stepSize)
    with zipfile.ZipFile(fmi3_fmu_dir / f"{fmu}.fmu") as archive:  # fmpy reads these two under FMI 2.0's names
        co_simulation = ET.fromstring(archive.read("modelDescription.xml")).find("CoSimulation").attrib
    assert co_simulation["canGetAndSetFMUState"] == co_simulation["canSerializeFMUState"] == "true"
    assert fmi3.coSimulation.modelIdentifier == fmu


@pytest.mark.parametrize("fmu", FMUS)
def test_fmpy_gets_the_fmi2_native_fmus_numbers_bit_for_bit(native_fmu_dir, fmi3_fmu_dir, fmu):
    md = read_model_description(str(native_fmu_dir / f"{fmu}.fmu"))
    step = float(md.defaultExperiment.stepSize)
    options = dict(stop_time=STEPS * step, step_size=step, output_interval=step, input=_input_signals(md, STEPS))
    fmi2 = fmpy.simulate_fmu(str(native_fmu_dir / f"{fmu}.fmu"), **options)
    fmi3 = fmpy.simulate_fmu(str(fmi3_fmu_dir / f"{fmu}.fmu"), **options)
    assert fmi3.dtype.names == fmi2.dtype.names and len(fmi3) == len(fmi2) == STEPS + 1
    outputs = [name for name in fmi2.dtype.names if name != "time"]
    moving = [name for name in outputs if np.ptp(fmi2[name]) > 0]
    assert moving, f"{fmu}: no output moves in {STEPS} steps: the comparison would prove nothing"
    for name in ["time", *outputs]:
        assert np.array_equal(_bits(fmi3[name]), _bits(fmi2[name])), f"{fmu}.{name} differs"


def test_boolean_and_string_parameters_reach_the_model(native_fmu_dir, fmi3_fmu_dir):
    """fmi3Boolean is a bool, not FMI 2.0's int: a Boolean and a String parameter set through fmpy change the
    run as they change the FMI 2.0 FMU's."""
    path = {2: native_fmu_dir / "SignDoSmc.fmu", 3: fmi3_fmu_dir / "SignDoSmc.fmu"}
    md = read_model_description(str(path[2]))
    step = float(md.defaultExperiment.stepSize)
    options = dict(stop_time=STEPS * step, step_size=step, output_interval=step, input=_input_signals(md, STEPS))
    changed = {"u_saturation": True, "u_limit": 0.05, "gain_domain": "sigma"}
    runs = {version: fmpy.simulate_fmu(str(path[version]), start_values=changed, **options) for version in path}
    default = fmpy.simulate_fmu(str(path[3]), **options)
    assert np.abs(runs[3]["u"]).max() <= 0.05 < np.abs(default["u"]).max()
    assert np.array_equal(_bits(runs[3]["u"]), _bits(runs[2]["u"]))


class Fmi3:
    """One instance of an FMI 3.0 FMU in fmpy, with the messages it logs."""

    def __init__(self, path, name="fmi3", **instantiate):
        self.md = read_model_description(str(path))
        self.messages = []
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=extract(str(path), tempfile.mkdtemp()),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(logMessage=self._log, **instantiate)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}

    def _log(self, environment, status, category, message):
        self.messages.append((status, message.decode()))

    def start(self):
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()
        return self

    def raw(self, name):
        return getattr(self.fmu.dll, name)


def _outputs(fmu, md, vrs, t, steps):
    """Step an initialised FMU (fmpy FMU2Slave or FMU3Slave) from t, inputs a function of time; its outputs."""
    step = float(md.defaultExperiment.stepSize)
    inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    rows = []
    for k in range(steps):
        now = t + k * step
        values = [0.1 * np.sin(3.0 * now + i) for i in range(len(inputs))]
        if isinstance(fmu, FMU3Slave):
            fmu.setFloat64(inputs, values)
            fmu.doStep(now, step)
            rows.append(fmu.getFloat64(vrs))
        else:
            fmu.setReal(inputs, values)
            fmu.doStep(now, step)
            rows.append(fmu.getReal(vrs))
    return np.array(rows)


@pytest.mark.parametrize("fmu", FMUS)
def test_fmu_state_round_trip_bit_for_bit_and_the_fmi2_fmus_bytes(native_fmu_dir, fmi3_fmu_dir, fmu):
    one = Fmi3(fmi3_fmu_dir / f"{fmu}.fmu").start()
    md, step = one.md, float(one.md.defaultExperiment.stepSize)
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    _outputs(one.fmu, md, outputs, 0.0, 20)
    saved = one.fmu.serializeFMUState(one.fmu.getFMUState())
    ahead = _outputs(one.fmu, md, outputs, 20 * step, 30)
    other = Fmi3(fmi3_fmu_dir / f"{fmu}.fmu", name="other").start()  # a fresh instance continues from the bytes
    other.fmu.setFMUState(other.fmu.deserializeFMUState(saved))
    assert np.array_equal(_bits(_outputs(other.fmu, md, outputs, 20 * step, 30)), _bits(ahead))
    assert one.fmu.getFloat64([len(md.modelVariables) - 1]) == [50 * step]  # time, the independent variable

    fmi2_md = read_model_description(str(native_fmu_dir / f"{fmu}.fmu"))
    fmi2 = FMU2Slave(guid=fmi2_md.guid, unzipDirectory=extract(str(native_fmu_dir / f"{fmu}.fmu"), tempfile.mkdtemp()),
                     modelIdentifier=fmu, instanceName="fmi3")
    fmi2.instantiate()
    fmi2.setupExperiment(startTime=0.0)
    fmi2.enterInitializationMode()
    fmi2.exitInitializationMode()
    _outputs(fmi2, fmi2_md, outputs, 0.0, 20)
    assert fmi2.serializeFMUstate(fmi2.getFMUstate()) == saved  # one FMU state, whichever FMI


def test_a_damaged_fmu_state_is_refused_and_changes_nothing(fmi3_fmu_dir):
    one = Fmi3(fmi3_fmu_dir / "AuvPlant.fmu").start()
    md, step = one.md, float(one.md.defaultExperiment.stepSize)
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    _outputs(one.fmu, md, outputs, 0.0, 10)
    saved = bytearray(one.fmu.serializeFMUState(one.fmu.getFMUState()))
    saved[len(saved) // 2] ^= 0x01
    before = one.fmu.serializeFMUState(one.fmu.getFMUState())
    with pytest.raises(fmpy.fmi1.FMICallException):
        one.fmu.setFMUState(one.fmu.deserializeFMUState(bytes(saved)))
    assert one.messages[-1][0] == FMI_ERROR
    assert "fmi3: FMU state not set: its CRC-32 does not match" in one.messages[-1][1]
    assert one.fmu.serializeFMUState(one.fmu.getFMUState()) == before
    _outputs(one.fmu, md, outputs, 10 * step, 1)  # and it steps on


def test_fmi3_refusals_in_fmi3_words(fmi3_fmu_dir):
    path = fmi3_fmu_dir / "SignDoSmc.fmu"
    with pytest.raises(Exception, match="Failed to instantiate"):
        Fmi3(path, eventModeUsed=True)
    one = Fmi3(path)
    time_vr = len(one.md.modelVariables) - 1
    u = one.vr["u"]
    calls = {
        "set time": lambda: one.fmu.setFloat64([time_vr], [1.0]),
        "nValues": lambda: one.raw("fmi3GetFloat64")(one.fmu.component, (fmi3ValueReference * 1)(u), ctypes.c_size_t(1),
                                                     (fmi3Float64 * 2)(), ctypes.c_size_t(2)),
        "Float32": lambda: one.fmu.getFloat32([u]),
        "event mode": lambda: one.fmu.enterEventMode(),
        "not allowed": lambda: one.fmu.doStep(0.0, 1e-3),
    }
    for name, call in calls.items():
        status = None
        try:
            status = call()
        except fmpy.fmi1.FMICallException as error:
            status = error.status
        assert status == FMI_ERROR, name
    texts = [text for _, text in one.messages]
    assert texts == [
        f"fmi3: fmi3SetFloat64: value reference {time_vr} is time, the independent variable: it cannot be set",
        "fmi3: fmi3GetFloat64: 2 values for 1 value references (every variable is a scalar: nValues must be "
        "nValueReferences)",
        "fmi3: fmi3GetFloat32 is not allowed in state instantiated",
        "fmi3: fmi3EnterEventMode is not provided: the FMU has no event mode (hasEventMode is false)",
        "fmi3: fmi3DoStep is not allowed in state instantiated",
    ]
    one.start()
    one.fmu.terminate()
    with pytest.raises(fmpy.fmi1.FMICallException):
        one.fmu.doStep(0.0, 1e-3)
    assert one.messages[-1][1] == "fmi3: fmi3DoStep is not allowed in state terminated"
    one.fmu.reset()
    one.fmu.setFloat64([one.vr["K"]], [-1.0])
    with pytest.raises(fmpy.fmi1.FMICallException):
        one.fmu.enterInitializationMode(startTime=0.0)
        one.fmu.exitInitializationMode()
    assert one.messages[-1][1].startswith("fmi3: initialisation failed: K = -1.0 must be positive")
    assert not any("fmi2" in text for _, text in one.messages)
    assert Fmi3(path, name="later").messages == []  # a good instantiation logs nothing


@pytest.mark.skipif(shutil.which("nm") is None, reason="needs nm (binutils)")
def test_only_the_fmi3_functions_are_exported(fmi3_fmu_dir):
    unzipped = extract(str(fmi3_fmu_dir / "StaSmc.fmu"), tempfile.mkdtemp())
    listed = subprocess.run(["nm", "-D", "--defined-only", f"{unzipped}/binaries/x86_64-linux/StaSmc.so"],
                            capture_output=True, text=True, check=True).stdout.split()
    symbols = listed[2::3]  # nm's lines: address, kind, name
    with zipfile.ZipFile(fmi3_fmu_dir / "StaSmc.fmu") as archive:  # the declared functions, from the shipped header
        declared = archive.read("sources/fmi3Functions.h").decode()
    expected = sorted({line.split()[-1].rstrip(";") for line in declared.splitlines()
                       if line.startswith("FMI3_Export") and "TYPE" in line})
    assert sorted(symbols) == expected and len(expected) > 60
