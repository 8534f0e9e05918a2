"""One fin stop: the plant's fin (stop, rate, lag) and the controllers' clip come from one specification, the
design's, and a system whose controllers clip at another angle than its fins stop is refused by name."""
import pytest

from auv_cosim.design.parameter_set import read_parameter_set, write_parameter_set
from auv_cosim.design.rule import plane_design
from auv_cosim.ssp import scenarios
from auv_cosim.ssp.scenarios import SYSTEMS, TableError, bind_design, check_fin_stop, fin_stop, with_parameters
from auv_cosim.vehicle import nps_auv2


@pytest.fixture(scope="module")
def narrow_fin_design(tmp_path_factory):
    """A diving design for a 0.3 rad fin stop (not the NPS AUV II's 0.349), 0.4 rad/s and a 0.15 s lag."""
    design = plane_design(plane="diving", current="slow", current_scale=0.02, uncertainty=0.2, fin_limit=0.3,
                          fin_rate=0.4, fin_lag=0.15)
    return write_parameter_set(design, tmp_path_factory.mktemp("design") / "narrow.ssv")


def test_a_design_carries_the_fin_it_is_for(narrow_fin_design):
    _, groups = read_parameter_set(narrow_fin_design)
    assert groups["plant"] == {"fin_actuator": True, "fin_limit": 0.3, "fin_rate_limit": 0.4, "fin_time_constant": 0.15}
    for group in ("signdo", "ude", "sta", "lqi"):
        assert groups[group]["u_limit"] == 0.3


def test_binding_a_design_sets_the_plants_stop_where_the_controllers_clip(narrow_fin_design):
    system = bind_design(SYSTEMS["auv-slow-sta"], narrow_fin_design, "auv-slow-sta-narrow")
    plant, diving = (dict(system.component(name).parameters) for name in ("plant", "diving"))
    assert plant["fin_limit"] == diving["u_limit"] == 0.3
    assert (plant["fin_actuator"], plant["fin_rate_limit"], plant["fin_time_constant"]) == (True, 0.4, 0.15)


def test_the_fins_systems_take_their_fin_from_their_designs():
    for name in ("auv-fast2-sta-fins", "npsauv-beam-lqi"):
        system = SYSTEMS[name]
        plant = dict(system.component("plant").parameters)
        assert (plant["fin_limit"], plant["fin_rate_limit"], plant["fin_time_constant"]) == \
            (nps_auv2.FIN_LIMIT, nps_auv2.FIN_RATE_LIMIT, nps_auv2.FIN_TIME_CONSTANT)
        for plane in ("steering", "diving"):
            assert dict(system.component(plane).parameters)["u_limit"] == plant["fin_limit"]


def test_a_controller_clipping_at_another_angle_than_the_fin_stops_is_refused():
    system = with_parameters(SYSTEMS["auv-slow-ude-fins"], {"steering": {"u_limit": 0.3}}, "clips-early")
    with pytest.raises(TableError, match=r"steering.u_limit = 0.3 rad, but plant.fin_limit = 0.349 rad"):
        check_fin_stop(system)
    assert check_fin_stop(SYSTEMS["auv-slow-ude-fins"]) is SYSTEMS["auv-slow-ude-fins"]


def test_designs_of_two_planes_for_different_fins_are_refused():
    steering, diving = (scenarios._fins_groups("slow", plane) for plane in ("steering", "diving"))
    diving = dict(diving, plant=dict(diving["plant"], fin_rate_limit=0.3))
    with pytest.raises(TableError, match="designs of 'slow' are for different fins"):
        fin_stop({"steering": steering, "diving": diving}, "slow")
    without = {key: value for key, value in steering.items() if key != "plant"}
    with pytest.raises(TableError, match="has no 'plant' group"):
        fin_stop({"steering": without, "diving": diving}, "slow")


def test_the_cli_design_writes_the_fin_of_its_options(tmp_path):
    from auv_cosim import cli

    out = tmp_path / "d.ssv"
    status = cli.main(["design", "--plane", "steering", "--fin-limit", "0.3", "--current", "slow",
                       "--current-scale", "0.02", "--uncertainty", "0.2", "--out", str(out)])
    assert status in (0, None)  # this small current fits a 0.3 rad fin
    _, groups = read_parameter_set(out)
    assert groups["plant"]["fin_limit"] == groups["sta"]["u_limit"] == 0.3

