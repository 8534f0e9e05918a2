"""The design's verdict simulates the design on the worst-case plant with the fin's stop, rate limit and lag
(auv_cosim.design.simulation): a fin too slow for the gains and a 45 deg design that passes the linear budget
are caught with their numbers, and what the verdict simulates is what the native FMUs do in a system bound to
the written parameter set (an independent run: the C models through the co-simulation master)."""
import contextlib
import io

import numpy as np
import pytest
from lxml import etree

from auv_cosim.cli import main
from auv_cosim.design import simulation
from auv_cosim.design.rule import plane_design
from auv_cosim.master import simulate
from auv_cosim.ssp.scenarios import SYSTEMS, bind_design, with_parameters
from auv_cosim.ssp.writer import write_archive

NS = {"ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
# the heading at half its default limits with the fast current (50) at a 0.175 rad peak, +-20 %: the linear budget
# fits at 45 deg and at the rule's 55 deg
HALF_HEADING = dict(plane="steering", current="fast1", current_scale=0.07, uncertainty=0.2, reference_rate=0.025,
                    reference_acceleration=0.0025, reference_jerk=0.00025)


@pytest.fixture(scope="module")
def slow_fin(tmp_path_factory):
    """(what it prints, the .ssv it writes) of `auv-cosim design --plane diving --fin-rate 0.1 --out ...`."""
    path = tmp_path_factory.mktemp("slow-fin") / "diving.ssv"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["design", "--plane", "diving", "--fin-rate", "0.1", "--out", str(path)]) == 0
    return printed.getvalue(), path


def _simulated(path):
    """{controller: (stop_share, rate_share, tracking_rms)} and p' of the verdict's Simulation in a written .ssv."""
    (verdict,) = etree.parse(str(path)).getroot().findall(
        "ssv:Annotations/ssc:Annotation[@type='auv_cosim.design.verdict']/Verdict", NS)
    (simulated,) = verdict.findall("Simulation")
    runs = {run.get("controller"): tuple(float(run.get(k)) for k in ("stop_share", "rate_share", "tracking_rms"))
            for run in simulated.findall("Run")}
    return verdict, runs, float(simulated.get("plant"))


def test_a_fin_too_slow_for_the_gains_does_not_fit_with_its_share_on_the_stop(slow_fin):
    out, path = slow_fin
    verdict, runs, plant = _simulated(path)
    assert verdict.get("fits") == "false" and plant == 0.0
    stop, rate, rms = runs["ude"]
    assert stop > simulation.STOP_SHARE_LIMIT and rms > simulation.TRACKING_BOUNDS["diving"]
    (problem,) = [p.text for p in verdict.findall("Problem")]
    assert problem.startswith("simulated on the worst-case plant (p' = +0) with the fin's stop, rate limit and lag, "
                              f"UDE sits on the stop {stop:.1%} of the time after 10 s (at most 50%), on the rate "
                              f"limit {rate:.1%}")
    assert f"verdict: does not fit: {problem}" in out
    # the linear budget alone says it fits: the gains are those of the 0.52 rad/s fin, the rate budget is blind
    assert plane_design(plane="diving", fin_rate=0.1).problems == ()


def test_the_verdicts_simulation_is_what_the_native_fmus_do_in_a_system_bound_to_the_design(slow_fin, native_fmu_dir,
                                                                                          tmp_path):
    _, path = slow_fin
    _, runs, plant = _simulated(path)
    system = bind_design(SYSTEMS["auv-slow-ude"], path, "auv-slow-ude-slow-fin")
    system = with_parameters(system, {"plant": {"uncertainty": plant},
                                      "current": {"profile_y": "none", "profile_z": "none"}}, system.name)
    table = simulate(write_archive(system, native_fmu_dir, tmp_path), stop_time=simulation.SIMULATION_TIME,
                     fmus_dir=native_fmu_dir, outputs=["plant.z", "reference.z_r", "plant.delta_s_saturated"])
    after = table["time"] > simulation.SETTLED_AFTER + 1e-9  # the ends of the steps that start at t >= 10 s
    stop = np.mean(table["plant.delta_s_saturated"][after])
    rms = np.sqrt(np.mean((table["plant.z"] - table["reference.z_r"])[after] ** 2))
    assert (stop, rms) == pytest.approx(runs["ude"][::2], rel=1e-3)  # the .ssv's 4 significant digits


def test_a_45_degree_design_that_passes_the_budget_and_sits_on_the_stop_is_caught():
    fast = plane_design(**HALF_HEADING, phase_margin=45.0)
    assert fast.problems == ()  # the linear budget and the margins pass
    checked = simulation.with_simulation(fast)
    signdo = checked.simulation.runs[0]
    assert signdo.controller == "signdo" and signdo.stop_share > simulation.STOP_SHARE_LIMIT
    assert checked.problems == (checked.simulation.problems[0],) and "signDO sits on the stop" in checked.problems[0]
    # the rule's 55 deg on the same specification: a slower sliding pole, the fin off its stop most of the time
    rule = simulation.simulate(plane_design(**HALF_HEADING), groups=("signdo",)).runs[0]
    assert rule.stop_share < simulation.STOP_SHARE_LIMIT < signdo.stop_share


@pytest.mark.parametrize("plane, offset", [("steering", 0), ("diving", 6)])
def test_the_simulated_reference_is_what_the_reference_fmus_model_steps_to_the_bit(plane, offset):
    """The verdict's reference (one plane of the model, kept for the next design of the plane) against the model's
    outputs as the FMU steps it, both planes computed, from t_(n-1) to t_(n-1) + STEP."""
    from auv_cosim import registry
    from auv_cosim.design.parameter_set import REFERENCE_GROUP, parameter_groups

    design = plane_design(plane=plane, current="fast1", uncertainty=0.2)
    steps = 12000  # past the depth step at 10 s
    model = registry.fmu("Reference").build(dict(parameter_groups(design)[REFERENCE_GROUP], u0=design.spec.u0))
    stepped = [tuple(model.start(0.0, ())[offset:offset + 6])]
    stepped += [tuple(model.step((n - 1) * simulation.STEP, simulation.STEP, ())[offset:offset + 6])
                for n in range(1, steps + 1)]
    for _ in range(2):  # computed, then kept
        assert simulation.reference_trajectory(design, steps) == tuple(stepped)
    assert len({point[2] for point in stepped}) > 100  # the tracked signal moves
