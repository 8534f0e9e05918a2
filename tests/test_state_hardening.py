"""The pythonfmu FMUs and the system FMUs under hostile FMU states and steps (docs/fmu-guarantees.md): a too
small serialisation array and a deeply nested JSON state give fmi2Error, never fmi2Fatal, and the instance
lives on; a system FMU's doStep refuses more than MAX_INNER_STEPS inner steps instead of running for ever."""
import hashlib

import pytest
from fmpy.fmi1 import FMICallException

from auv_cosim.builder.system_fmus import build_system_fmus
from auv_cosim.fmi import fmu_state
from auv_cosim.system_fmu.slave import MAX_INNER_STEPS, STATE_HEADER as SYSTEM_STATE_HEADER
from tests.native_support import FMI_ERROR, Driven

SYSTEM = "benchmark-fast-sta"
H = 1e-4  # s, the step of the benchmark system


@pytest.fixture(scope="module")
def system_fmu(fmu_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp("system_fmu")
    return build_system_fmus(fmu_dir, [SYSTEM], folder)[0]


def _sealed(payload, header=fmu_state.STATE_HEADER):
    return header + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload


def _initialised(path, name):
    driven = Driven(path, name)
    assert driven.initialise() == 0, driven.errors()
    return driven


def test_a_too_small_serialisation_array_is_fmi2error(fmu_dir):
    import ctypes

    driven = _initialised(fmu_dir / "ThirdOrderPlant.fmu", "plant")
    state = driven.fmu.getFMUstate()
    size = len(driven.fmu.serializeFMUstate(state))
    small = (ctypes.c_char * (size - 1))()
    with pytest.raises(FMICallException) as refused:
        driven.fmu.fmi2SerializeFMUstate(driven.fmu.component, state, small, size - 1)
    assert refused.value.status == FMI_ERROR
    assert driven.errors()[-1] == (f"plant: fmi2SerializeFMUstate: the array holds {size - 1} bytes, the state "
                                   f"needs {size} (fmi2SerializedFMUstateSize)")
    driven.fmu.setFMUstate(state)  # the state leaves the error state, as FMI 2.0 allows
    assert len(driven.fmu.serializeFMUstate(state)) == size


@pytest.mark.parametrize("depth", [40, 100_000])
def test_a_deeply_nested_state_is_fmi2error_not_fatal(fmu_dir, depth):
    driven = _initialised(fmu_dir / "UdeSmc.fmu", "controller")
    state = driven.fmu.getFMUstate()
    nested = _sealed(b"[" * depth + b"]" * depth)
    assert driven.status("setFMUstate", driven.fmu.deSerializeFMUstate(nested)) == FMI_ERROR
    assert f"its JSON nests {depth} deep: a state nests at most {fmu_state.MAX_NESTING}" in driven.errors()[-1]
    driven.fmu.setFMUstate(state)  # alive: a saved state takes it on
    driven.fmu.doStep(0.0, H)


def test_a_deeply_nested_state_of_a_system_fmu_is_fmi2error_not_fatal(system_fmu):
    driven = _initialised(system_fmu, "system")
    state = driven.fmu.getFMUstate()
    nested = _sealed(b"{\"a\": " * 100_000 + b"1" + b"}" * 100_000, SYSTEM_STATE_HEADER)
    assert driven.status("setFMUstate", driven.fmu.deSerializeFMUstate(nested)) == FMI_ERROR
    assert "its JSON nests 100000 deep" in driven.errors()[-1]
    driven.fmu.setFMUstate(state)
    driven.fmu.doStep(0.0, H)


@pytest.mark.parametrize("step", [1e300, 1e6, (MAX_INNER_STEPS + 1) * H])
def test_a_system_fmu_refuses_a_step_of_more_inner_steps_than_the_bound(system_fmu, step):
    driven = _initialised(system_fmu, "system")
    assert driven.status("doStep", 0.0, step) == FMI_ERROR
    assert driven.errors()[-1].endswith(f"communication step size {step!r} s needs {step / H:.6g} inner steps of {H!r} s: "
                                        f"at most {MAX_INNER_STEPS} per doStep (take shorter communication steps)")


def _with_guid(source, target, guid):
    """A copy of the FMU at source whose modelDescription.xml names another GUID."""
    import re
    import zipfile

    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w") as copy:
        for info in original.infolist():
            data = original.read(info.filename)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'guid="[^"]*"', f'guid="{guid}"'.encode(), data, count=1)
            copy.writestr(info, data)
    return target


def test_a_pythonfmu_fmu_refuses_a_guid_its_binary_was_not_built_with(fmu_dir, tmp_path):
    """The GUID of the modelDescription an importer passes to fmi2Instantiate is checked by the FMU against the
    one it was built with (FMI 2.0, fmi2Instantiate); pythonfmu alone runs any."""
    path = _with_guid(fmu_dir / "ThirdOrderPlant.fmu", tmp_path / "ThirdOrderPlant.fmu", "{not-its-guid}")
    with pytest.raises(Exception):
        Driven(path, "plant")
    from tests.native_support import MESSAGES

    assert any(instance == "plant" and "fmi2Instantiate: GUID {not-its-guid} is not this FMU's" in text
               for instance, _, text in MESSAGES), MESSAGES[-3:]
