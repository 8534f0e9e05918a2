"""Crafted FMU states of the native FMUs (docs/fmu-guarantees.md): the model's internal data is checked
against what the model can hold, whatever CRC the bytes carry. Each case takes a real serialised state,
changes one field as an attacker would and signs it again (CRC-32 recomputed), and expects fmi2Error naming
the field, the instance as it was; and the counters of the reference past 2^53 switches, which used to
hang."""
import json
import math
import struct
import subprocess
import sys
import zlib

import pytest

from auv_cosim import registry
from tests.native_support import FMI_ERROR, Driven, native_folder

H = 1e-3  # s
PAYLOAD_HEADER = struct.Struct("<iddd i")  # mode, start time, time, previous step, model flag


@pytest.fixture(scope="module")
def native(fmu_dir):
    return native_folder(fmu_dir)


def _payload_start(blob):
    identifier_end = blob.index(b"\0", blob.index(b"\n") + 1)
    return identifier_end + 1 + 4  # the payload length (uint32) follows the identifier


def _model_span(blob):
    """(start, end) of the model's data: the last field of the payload, behind its size (uint32)."""
    end, payload = len(blob) - 4, _payload_start(blob)
    sizes = [size for size in range(8, end - payload - 4, 8)
             if struct.unpack_from("<I", blob, end - size - 4)[0] == size]
    return end - max(sizes), end


def _signed(blob):
    blob = bytes(blob[:-4])
    return blob + struct.pack("<I", zlib.crc32(blob))


def _replace_double(blob, old, new, start=0, count=1):
    """blob with the double old (found exactly count times from start) replaced by new, signed again."""
    data = bytearray(blob)
    needle, found = struct.pack("<d", old), []
    at = data.find(needle, start)
    while at >= 0:
        found.append(at)
        at = data.find(needle, at + 1)
    assert len(found) == count, found
    for at in found:
        data[at:at + 8] = struct.pack("<d", new)
    return _signed(data)


def _state(driven, steps=5):
    for k in range(steps):
        driven.fmu.doStep(k * H, H)
    return bytes(driven.fmu.serializeFMUstate(driven.fmu.getFMUstate()))


def _refused(driven, blob, *words):
    """Set blob: fmi2Error whose message holds every word, the instance's state unchanged."""
    before = bytes(driven.fmu.serializeFMUstate(driven.fmu.getFMUstate()))
    count = len(driven.errors())
    assert driven.status("setFMUstate", driven.fmu.deSerializeFMUstate(blob)) == FMI_ERROR
    message = driven.errors()[count]
    assert message.startswith(f"{driven.name}: FMU state not set: ") and all(w in message for w in words), message
    assert bytes(driven.fmu.serializeFMUstate(driven.fmu.getFMUstate())) == before
    return message


def test_a_negative_internal_step_of_the_npsauv_is_refused(native):
    driven = Driven(native / "NpsAuv.fmu", "auv")
    driven.initialise({"internal_step": 0.000123456})
    blob = _state(driven)
    _refused(driven, _replace_double(blob, 0.000123456, -1.0, _model_span(blob)[0]), "model data internal_step")


def test_a_negative_sample_time_of_the_current_is_refused(native):
    driven = Driven(native / "OceanCurrent.fmu", "current")
    driven.initialise({"profile_y": "gauss_markov", "gm_sample_time": 0.00123})
    blob = _state(driven)
    _refused(driven, _replace_double(blob, 0.00123, -1e-3, _model_span(blob)[0]), "generators[0]")


def test_a_signal_mode_the_reference_never_has_is_refused(native):
    driven = Driven(native / "Reference.fmu", "reference")
    driven.initialise()
    blob = bytearray(_state(driven))
    start = _model_span(blob)[0]
    assert struct.unpack_from("<i", blob, start)[0] == 2  # the heading's mode: sine, the first field
    struct.pack_into("<i", blob, start, 99)
    _refused(driven, _signed(blob), "model data heading")


def test_a_plant_state_is_accepted_only_as_the_outputs_it_gives(native):
    """x1 = 1e308 alone contradicts the output x1 and is refused; with the output it is a state the plant
    reaches under finite inputs (u = 1e308 for 2 s), so it is accepted, and the next step refuses the
    overflow with fmi2Error."""
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise()
    driven.fmu.setReal([driven.vr("u")], [0.5])
    blob = _state(driven)
    x1 = driven.fmu.getReal([driven.vr("x1")])[0]
    start, _ = _model_span(blob)
    _refused(driven, _replace_double(blob, x1, 1e308, start), "plant.x[0] = 1e+308 does not give its output x1")
    both = _replace_double(blob, x1, 1e308, count=2)  # the output x1 in the variables and x[0] in the model
    driven.fmu.setFMUstate(driven.fmu.deSerializeFMUstate(both))
    assert driven.fmu.getReal([driven.vr("x1")]) == [1e308]
    driven.fmu.setReal([driven.vr("u")], [1e308])
    assert driven.status("doStep", 5 * H, 2.0) == FMI_ERROR
    assert "floating-point overflow" in driven.errors()[-1]


@pytest.mark.parametrize("field, value, words", [
    (1, 1.0, ("its start time 1.0 is after its time 0.005",)),     # start time after the time
    (2, -0.5, ("its start time 0.0 is after its time -0.5",)),
    (4, 2.0, ("model flag 2",)),
    (0, 99.0, ("its FMI state 99 is not one of",)),
])
def test_header_fields_out_of_order_are_refused(native, field, value, words):
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise()
    blob = bytearray(_state(driven))
    start = _payload_start(blob)
    fields = list(PAYLOAD_HEADER.unpack_from(blob, start))
    fields[field] = type(fields[field])(value)
    PAYLOAD_HEADER.pack_into(blob, start, *fields)
    _refused(driven, _signed(blob), *words)


def test_a_state_taken_in_the_error_state_is_refused(native):
    driven = Driven(native / "ThirdOrderPlant.fmu", "plant")
    driven.initialise()
    driven.fmu.setReal([driven.vr("u")], [math.nan])
    assert driven.status("doStep", 0.0, H) == FMI_ERROR
    blob = bytes(driven.fmu.serializeFMUstate(driven.fmu.getFMUstate()))
    fresh = Driven(native / "ThirdOrderPlant.fmu", "fresh")
    fresh.initialise()
    _refused(fresh, blob, "taken in state error")


REFERENCE_FAR_OUT = """
import json, sys
from tests.native_support import Driven
driven = Driven(sys.argv[1], "reference")
driven.initialise(start=float(sys.argv[2]))
print(json.dumps({"outputs": driven.outputs(), "errors": driven.errors()}))
"""


@pytest.mark.parametrize("periods", [2.0 ** 54, 2.0 ** 61])
def test_the_reference_counts_switches_past_2_to_the_53_as_python_does(native, periods):
    """The depth steps every 40 s: at 2^54 periods a double counter stops counting (k + 1 == k) and the sum
    over recent switches never ended. Counted as integers, the outputs are the Python model's (whose counts
    are Python ints) bit for bit. In a subprocess, so that a hang fails the test instead of stalling it."""
    start = 40.0 * periods
    done = subprocess.run([sys.executable, "-c", REFERENCE_FAR_OUT, str(native / "Reference.fmu"), repr(start)],
                          capture_output=True, text=True, timeout=120)
    result = json.loads(done.stdout)
    assert result["errors"] == []
    assert result["outputs"] == list(registry.fmu("Reference").build().start(start, ()))


def test_the_reference_refuses_a_time_past_2_to_the_62_switches(native):
    driven = Driven(native / "Reference.fmu", "reference")
    assert driven.initialise((), 40.0 * 2.0 ** 63) == FMI_ERROR
    assert "at most 2^62 switches are counted" in driven.errors()[-1]


def test_control_characters_of_a_value_are_escaped_in_the_log(native):
    """A String parameter's terminal codes and line breaks reach the importer's log as Python's repr writes
    them, not raw."""
    driven = Driven(native / "OceanCurrent.fmu", "current")
    assert driven.initialise({"profile_y": "\x1b[2J\nslow\t\x7f"}) == FMI_ERROR
    message = driven.errors()[-1]
    assert "'\\x1b[2J\\nslow\\t\\x7f' is not one of" in message, message
    assert not any(ord(c) < 0x20 or ord(c) == 0x7f for c in message), message
