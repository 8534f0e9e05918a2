"""The -sensors systems' designs (issue 22): the rule of auv_cosim.design.rule on what the controllers measure (the
20 Hz sample period, the AuvSensors defaults' latency and noise, the integral sliding surface), committed in
ssp/designs/sensors-* and bound by every -sensors system.

The specification is checked against the issue's sensing (0.2 deg, 2 cm, 20 Hz), not against the table; the
committed designs of one current against what the rule writes again (about 7 s of CPU: the other two currents
are the same code on other numbers, and `python -m auv_cosim.ssp.fin_designs` rewrites all six byte for byte)."""
import math

import pytest

from auv_cosim.ssp.fin_designs import PLANES, write_designs
from auv_cosim.design.simulation import simulated_design
from auv_cosim.ssp.scenarios import (AUV_CURRENTS, FINS_CONTROLLER_OPTIONS, FINS_DESIGNS, SYSTEMS, _design_groups,
                                     fins_specification, sensors_design_path, sensors_specification)

SENSORS = sorted(name for name in SYSTEMS if name.endswith("-sensors"))
ISSUE_NOISE = {"steering": (0.0, 0.0, math.radians(0.2)), "diving": (0.0, 0.0, 0.02)}  # rad, m: on x3 only


@pytest.mark.parametrize("plane", PLANES)
def test_a_sensors_design_is_the_fins_specification_at_20_hz_with_the_issues_noise_and_the_integral_surface(plane):
    spec = sensors_specification("fast2", plane)
    assert spec == fins_specification("fast2", plane) | {"sample_period": 0.05, "latency": 0.0, "integral": True,
                                                         "noise": pytest.approx(ISSUE_NOISE[plane], rel=1e-15)}


def test_the_committed_sensors_designs_of_one_current_are_what_the_rule_writes(tmp_path):
    designs = {("fast2", plane): simulated_design(**sensors_specification("fast2", plane)) for plane in PLANES}
    for path in write_designs(tmp_path, designs, sensors_design_path):
        assert path.read_bytes() == (FINS_DESIGNS / path.name).read_bytes(), \
            f"regenerate with python -m auv_cosim.ssp.fin_designs: {path.name}"
    assert {p.name for p in FINS_DESIGNS.glob("sensors-*")} == {
        sensors_design_path(c, p, s).name for c in AUV_CURRENTS for p in PLANES for s in (".ssv", ".txt")}


@pytest.mark.parametrize("name", SENSORS)
def test_a_sensors_system_binds_its_design_current_s_sensors_designs(name):
    system = SYSTEMS[name]
    current = "slow" if name.startswith("npsauv-beam-") else name.split("-")[1]  # npsauv-beam: the slow designs
    groups = {plane: _design_groups(sensors_design_path(current, plane, ".ssv"), plane) for plane in PLANES}
    for plane in PLANES:
        component = system.component(plane)
        key = component.controller
        assert dict(component.parameters) == groups[plane][key] | dict(FINS_CONTROLLER_OPTIONS.get(key, ()))
        if key != "lqi":  # the SMCs carry the integral surface; LQI has its integral already
            assert groups[plane][key]["integral_gain"] < 0.0
    plant = dict(system.component("plant").parameters)
    if "S_y1" in plant:  # the AuvPlant's e_y, e_z are the lumped disturbances of the designed surfaces
        assert [plant[f"S_{t}{i}"] for t, p in (("y", "steering"), ("z", "diving")) for i in (1, 2, 3)] == \
            [groups[p]["signdo"][f"S{i}"] for t, p in (("y", "steering"), ("z", "diving")) for i in (1, 2, 3)]
