"""The -sensors systems (issue 22): each -fins (npsauv-beam) twin with AuvSensors between the plant and the
controllers, the controllers at 20 Hz.

Structure against the twin in the table; the held command in a native run; and the wiring proved by the twin
itself: with the sensor's noise at 0, its channels sampled every base step and the controllers stepped every base
step, the sensor passes its input through exactly (plant_fmu/auv_sensors/README.md) and the -sensors system must
give its twin's plant states bit for bit, the twin given the -sensors designs (ssp/designs/sensors-*) as edits. Native FMUs, runs of 3-4 s.
"""
import numpy as np
import pytest

from auv_cosim.master import simulate
from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.ssp_format.edits import Edits
from auv_cosim.ssp_format.reader import read_ssp

CHANNELS = ("v", "r", "psi", "q", "theta", "z")
SENSORS = sorted(name for name in SYSTEMS if name.endswith("-sensors"))
CONTROLLER_STEP = 0.05  # s: 20 Hz, the sampled autopilot
BASE_STEP = 1e-3  # s: the AUV systems' step


def _twin(name):
    stem = name.removesuffix("-sensors")
    return stem if stem.startswith("npsauv-") else f"{stem}-fins"


def test_every_fins_system_and_every_designed_controller_on_the_beam_current_has_a_sensors_system():
    expected = {f"auv-{c}-{k}-sensors" for c in ("slow", "fast1", "fast2") for k in ("signdo", "ude", "sta", "lqi")}
    expected |= {f"npsauv-beam-{k}-sensors" for k in ("signdo", "ude", "sta", "lqi")}
    assert set(SENSORS) == expected


@pytest.mark.parametrize("name", SENSORS)
def test_the_controllers_read_the_sensor_only_and_everything_else_is_the_twin(name):
    system, twin = SYSTEMS[name], SYSTEMS[_twin(name)]
    controllers = [c.name for c in system.components if c.controller is not None]
    assert controllers == ["steering", "diving"]
    states = [(start, connector, end, inp) for start, connector, end, inp in system.connections
              if end in controllers and inp in ("x1", "x2", "x3")]
    assert len(states) == 6 and {start for start, *_ in states} == {"sensors"}
    assert not [c for c in system.connections if c[0] == "plant" and c[2] in controllers]
    # each controller input reads the channel that measures the plant output its twin's input read
    twin_reads = {(end, inp): connector for start, connector, end, inp in twin.connections
                  if start == "plant" and end in controllers and inp in ("x1", "x2", "x3")}
    sensor_of = {channel: output for start, output, end, channel in system.connections if end == "sensors"}
    for _, measured, end, inp in states:
        assert sensor_of[measured.removesuffix("_m")] == twin_reads[end, inp]
    assert set(sensor_of) == set(CHANNELS)
    kept = {c for c in system.connections if c[0] != "sensors" and c[2] != "sensors"}
    assert kept == set(twin.connections) - {("plant", o, e, i) for (e, i), o in twin_reads.items()}
    # the same components, with the sensor before the controllers and the controllers at 20 Hz
    assert [c.name for c in system.components] == [c.name for c in twin.components if c.controller is None] + [
        "sensors"] + controllers
    for component in system.components:
        if component.name == "sensors":
            assert component.fmu == "AuvSensors" and dict(component.parameters) == {"seed": 1}
            assert component.step_size is None  # it samples at 20 Hz itself, from the 1 ms base step
        else:  # the designs for the sensors (tests/test_sensors_designs.py) change the gains and surfaces only
            original = twin.component(component.name)
            step = CONTROLLER_STEP if component.controller is not None else None
            assert (component.fmu, component.step_size) == (original.fmu, step)
            if component.controller is None:
                designed = {f"S_{tag}{i}" for tag in "yz" for i in (1, 2, 3)}
                assert {k: v for k, v in component.parameters if k not in designed} == \
                    {k: v for k, v in original.parameters if k not in designed}
    assert (system.start_time, system.stop_time, system.step_size) == (twin.start_time, twin.stop_time,
                                                                       twin.step_size)


def test_the_archive_carries_the_controllers_step(native_fmu_dir):
    steps = {c.name: c.step_size for c in read_ssp(native_fmu_dir / "auv-fast2-sta-sensors.ssp").components}
    assert steps == {"plant": None, "current": None, "reference": None, "sensors": None,
                     "steering": CONTROLLER_STEP, "diving": CONTROLLER_STEP}


@pytest.mark.parametrize("name", ["auv-fast2-ude-sensors", "npsauv-beam-lqi-sensors"])
def test_the_fin_commands_are_held_between_the_controllers_samples(native_fmu_dir, name):
    # 4 s: the rudder leaves its stop after about 2.7 s (the start's heading error saturates it)
    table = simulate(native_fmu_dir / f"{name}.ssp", stop_time=4.0, outputs=["steering.u", "diving.u",
                                                                              "sensors.psi_m", "plant.psi"])
    every = round(CONTROLLER_STEP / BASE_STEP)
    for column in ("steering.u", "diving.u"):
        changes = np.flatnonzero(np.diff(table[column])) + 1  # rows whose command differs from the row before
        assert len(changes) >= 3 and set(changes) <= set(range(every, len(table), every)), column
    # the heading the controllers read is the sensor's: held for 50 steps, and noisy (not the plant's psi)
    measured = table["sensors.psi_m"]
    assert set(np.flatnonzero(np.diff(measured)) + 1) <= set(range(every, len(table), every))
    assert np.max(np.abs(measured - table["plant.psi"])) > 1e-3


def _pass_through():
    """The edits under which the sensor passes its input through and the controllers step every base step."""
    values = [(f"sensors.{c}_noise_std", 0.0) for c in CHANNELS]
    values += [(f"sensors.{c}_sample_period", BASE_STEP) for c in CHANNELS]
    return Edits(set=tuple(values), step_of=(("steering", BASE_STEP), ("diving", BASE_STEP)))


def _designs_of(name):
    """The edits that give the twin the -sensors system's designs: its controllers' parameters and the plant's
    surfaces."""
    system, twin = SYSTEMS[name], SYSTEMS[_twin(name)]
    values = []
    for component in system.components:
        if component.name != "sensors":
            bound = dict(twin.component(component.name).parameters)
            values += [(f"{component.name}.{k}", v) for k, v in component.parameters if bound.get(k, None) != v]
    return Edits(set=tuple(values))


@pytest.mark.parametrize("name", ["auv-fast1-signdo-sensors", "auv-slow-sta-sensors", "npsauv-beam-ude-sensors"])
def test_with_the_sensor_passing_through_the_system_is_its_twin_bit_for_bit(native_fmu_dir, name):
    sensed = simulate(native_fmu_dir / f"{name}.ssp", stop_time=3.0, edits=_pass_through())
    twin = simulate(native_fmu_dir / f"{_twin(name)}.ssp", stop_time=3.0, edits=_designs_of(name))
    plant = [column for column in twin.dtype.names if column.startswith(("plant.", "steering.", "diving."))]
    assert len(plant) > 10
    for column in plant:
        assert np.array_equal(sensed[column], twin[column]), column
    for column in ("steering.u", "diving.u"):  # the controllers acted, more often than 20 Hz allows in 3 s
        assert np.count_nonzero(np.diff(twin[column])) > 3.0 / CONTROLLER_STEP, column
