"""The report section "With real sensors at 20 Hz": its plan, its rules on hand-made results, and the quick report
writing it, checked against one run of the same system reduced here by a few lines of numpy."""
import csv
import math
import re

import numpy as np
import pytest

from auv_cosim.master import simulate
from auv_cosim.plant_fmu.auv_sensors.model import CHANNEL_NAMES
from auv_cosim.design.parameter_set import read_parameter_set
from auv_cosim.ssp.scenarios import (FINS_CONTROLLER_OPTIONS, SENSORS_CONTROLLER_STEP, SENSORS_SEED, SYSTEMS,
                                     sensors_design_path)
from auv_cosim.study import report
from auv_cosim.study.report import sensors

PLANE_SYSTEM, BEAM_SYSTEM = "auv-fast2-sta-sensors", "npsauv-beam-lqi-sensors"
SMALL = sensors.Plan((PLANE_SYSTEM, BEAM_SYSTEM), (SENSORS_SEED, SENSORS_SEED + 1), (), 20.0)


@pytest.fixture
def small_plan(monkeypatch):
    """The quick mode's plan replaced by SMALL: two systems, two seeds."""
    monkeypatch.setitem(sensors.PLAN, "quick", SMALL)
    return SMALL


def test_every_controller_gets_the_strictest_target_that_names_it():
    assert sensors.targets("signdo") == (math.radians(1.0), 0.1)
    assert sensors.targets("ude") == sensors.targets("lqi") == (math.radians(0.25), 0.02)
    assert sensors.targets("sta") == (math.radians(0.1), 0.02)


def _designed_names(current):
    """Every parameter name the -sensors designs of a design current bind, with and without its group's prefix
    (a controller's gains, the plant's fin and designed surfaces S_y*, S_z*, the Reference's limits)."""
    names = {f"S_{tag}{i}" for tag in "yz" for i in (1, 2, 3)}
    for plane in ("steering", "diving"):
        _, groups = read_parameter_set(sensors_design_path(current, plane, ".ssv"))
        names |= {name for group in groups.values() for name in group}
    return names | {name for options in FINS_CONTROLLER_OPTIONS.values() for name, _ in options}


def test_the_twin_is_the_system_without_the_sensor_and_with_the_fins_designs():
    """The same components, but the sensor; every parameter the twin binds bound in the -sensors system too, to the
    same value unless the -sensors designs bind it (they are made for what the controllers measure)."""
    assert sensors.twin_of(PLANE_SYSTEM) == "auv-fast2-sta-fins" and sensors.twin_of(BEAM_SYSTEM) == "npsauv-beam-lqi"
    for name, current in ((PLANE_SYSTEM, "fast2"), (BEAM_SYSTEM, "slow")):
        twin, own = SYSTEMS[sensors.twin_of(name)], SYSTEMS[name]
        assert [c.name for c in own.components if c.name != "sensors"] == [c.name for c in twin.components]
        designed = _designed_names(current)
        for component in twin.components:
            theirs, ours = dict(component.parameters), dict(own.component(component.name).parameters)
            assert set(theirs) <= set(ours), component.name
            changed = {key for key in theirs if ours[key] != theirs[key]}
            assert changed <= designed, (component.name, changed - designed)


def _with_integral_gains(system, gains):
    """The system with each controller's integral_gain bound to gains[plane] (None: unbound, the FMU's 0)."""
    from dataclasses import replace

    def bound(component):
        kept = tuple((k, v) for k, v in component.parameters if k != "integral_gain")
        gain = gains.get(component.name)
        return replace(component, parameters=kept + ((("integral_gain", gain),) if gain is not None else ()))

    return replace(system, components=tuple(bound(c) if c.controller else c for c in system.components))


@pytest.mark.parametrize("gains, text", [({"steering": 0.3, "diving": 0.2}, "integral"), ({}, "the paper's"),
                                         ({"steering": 0.3, "diving": 0.0}, "steering integral, diving the paper's")])
def test_the_surface_column_reads_the_integral_gain_from_the_table(monkeypatch, gains, text):
    monkeypatch.setitem(SYSTEMS._table(), PLANE_SYSTEM, _with_integral_gains(SYSTEMS[PLANE_SYSTEM], gains))
    assert sensors.surface(PLANE_SYSTEM) == text
    assert sensors.surface(BEAM_SYSTEM) == "-"  # LQI: no sliding surface


def test_the_full_plan_runs_every_sensors_system_beside_its_twin():
    runs = sensors.sensors_runs(report.FULL)
    names = [name for name in SYSTEMS if name.endswith("-sensors")]
    assert len(names) == 16 and len(runs) == len(set(runs))
    for name in names:
        own = {(r.variant, r.seed) for r in runs if r.system == name}
        # the noise-free 20 Hz run draws nothing: one seed is enough
        assert own == {("sensors", 1), ("sensors", 2), ("noise-only", 1), ("noise-only", 2), ("20Hz-only", 1)}
        assert sum(r.system == sensors.twin_of(name) and r.variant == "twin" for r in runs) == 1
    assert all(r.stop_time == SYSTEMS[r.system].stop_time for r in runs)  # the systems' own horizon


def test_the_variants_change_only_the_sensor_and_the_controllers_step():
    base = SYSTEMS[PLANE_SYSTEM]
    assert sensors.variant_system(PLANE_SYSTEM, "sensors") is base
    assert {c.step_size for c in base.components if c.controller} == {SENSORS_CONTROLLER_STEP}
    alone = sensors.variant_system(PLANE_SYSTEM, "noise-only")
    bound = dict(alone.component("sensors").parameters)
    assert all(bound[f"{channel}_sample_period"] == base.step_size for channel in CHANNEL_NAMES)
    assert {c.step_size for c in alone.components if c.controller} == {base.step_size}
    quiet = sensors.variant_system(PLANE_SYSTEM, "20Hz-only")
    assert all(dict(quiet.component("sensors").parameters)[f"{channel}_noise_std"] == 0.0 for channel in CHANNEL_NAMES)
    assert [c.step_size for c in quiet.components] == [c.step_size for c in base.components]


# --- the rules on hand-made results -------------------------------------------------------------------------------

def _good(twin=False):
    """Metrics within every target: 0.05 deg, 1 cm, fins' TV 0.3 rad/s (0.25 for a twin), offset -0.3 deg, the
    observers' error 5 % of e."""
    tv = 0.25 if twin else 0.3
    vehicle = {"heading_rms": math.radians(0.05), "heading_mean": math.radians(-0.3), "depth_rms": 0.01,
               "rudder_tv": tv, "stern_tv": tv, "rudder_command_tv": 2 * tv, "stern_command_tv": 2 * tv}
    planes = [{"scope": plane, "estimation_rms": 0.05, "e_rms": 1.0} for plane in ("steering", "diving")]
    return [{"scope": sensors.VEHICLE} | vehicle] + planes


def _results(changes=()):
    """SensorsResults of SMALL with _good() everywhere, then changes {(system, seed): {metric: value}} applied to
    the -sensors run of that seed (every scope that has the metric)."""
    mode = report.QUICK
    outcomes = []
    for run in sensors.sensors_runs(mode):
        rows = _good(run.variant == "twin")
        for row in rows:
            row.update({k: v for k, v in dict(changes).get((run.system, run.seed), {}).items() if k in row})
        outcomes.append({"run": run, "status": "ok", "rows": rows})
    return sensors.SensorsResults(mode, outcomes)


def _verdicts(results):
    return {claim.identifier: verdict for claim, (_, verdict) in sensors.sensors_verdicts(results)}


def test_everything_within_the_targets_holds(small_plan):
    verdicts = _verdicts(_results())
    assert set(verdicts) == {"sensors-accuracy-1deg", "sensors-accuracy-0.25deg", "sensors-accuracy-0.1deg",
                             "sensors-smooth", "sensors-estimates", "sensors-beam-offset"}
    assert set(verdicts.values()) == {"holds"}


@pytest.mark.parametrize("system, metric, value, claim", [
    (PLANE_SYSTEM, "heading_rms", math.radians(0.1), "sensors-accuracy-0.1deg"),  # strictly below the target
    (BEAM_SYSTEM, "heading_rms", math.radians(0.25), "sensors-accuracy-0.25deg"),  # LQI: 0.25 deg, no STA bound
    (BEAM_SYSTEM, "depth_rms", 0.02, "sensors-accuracy-0.25deg"),
    (PLANE_SYSTEM, "stern_tv", 0.25 * 1.5 * (1 + 1e-9), "sensors-smooth"),
    (PLANE_SYSTEM, "estimation_rms", 0.1 * (1 + 1e-9), "sensors-estimates"),
    (BEAM_SYSTEM, "heading_mean", math.radians(-0.5), "sensors-beam-offset"),
])
def test_a_miss_under_the_second_seed_fails_that_seed_only(small_plan, system, metric, value, claim):
    verdicts = _verdicts(_results({(system, SENSORS_SEED + 1): {metric: value}}))
    assert verdicts[claim] == f"holds only under seed {SENSORS_SEED} (fails under seed {SENSORS_SEED + 1})"
    assert all(v == "holds" for k, v in verdicts.items() if k != claim)


def test_the_limits_themselves_pass_where_the_rule_is_at_most(small_plan):
    verdicts = _verdicts(_results({(PLANE_SYSTEM, 1): {"rudder_tv": 0.375, "estimation_rms": 0.1},
                                   (BEAM_SYSTEM, 1): {"heading_mean": math.radians(0.49)}}))
    assert set(verdicts.values()) == {"holds"}


def test_a_failed_run_fails_its_checks_and_is_named(small_plan):
    results = _results()
    failed = results.sensors_run(BEAM_SYSTEM)
    results.outcomes[failed] = {"run": failed, "status": "failed: non-finite outputs", "rows": []}
    verdicts = _verdicts(results)
    for claim in ("sensors-accuracy-1deg", "sensors-smooth", "sensors-beam-offset"):
        assert verdicts[claim] == f"holds only under seed {SENSORS_SEED + 1} (fails under seed {SENSORS_SEED})"
    assert verdicts["sensors-estimates"] == "holds"  # the plane system's observers only
    text = "\n".join(sensors.sensors_section(results))
    assert f"- `{failed.key}`: failed: non-finite outputs" in text and "**failed, 0.05**" in text


def test_the_section_prints_the_twin_beside_every_number(small_plan):
    text = "\n".join(sensors.sensors_section(_results({(PLANE_SYSTEM, 2): {"heading_rms": math.radians(0.3)}})))
    row = next(line for line in text.splitlines() if line.startswith(f"| {PLANE_SYSTEM} |"))
    assert f"| {PLANE_SYSTEM} | {sensors.surface(PLANE_SYSTEM)} | 0.05 / **0.05, 0.3** |" in row and "| 1 / **1, 1** |" in row  # heading [deg], depth [cm]
    assert "| 0.25 / **0.3, 0.3** |" in row and "| 0.05 / **0.05, 0.05** |" in row  # fin TV, estimation ratio
    assert "(twin 0.05 deg) = 0.3 (rule: < 0.1)" in text and "(0.25 -> 0.3 rad/s) = 1.2 (rule: <= 1.5)" in text
    assert "**The paper's claims on sensors:** sensors-accuracy-1deg: holds; sensors-accuracy-0.25deg: holds only " \
           "under seed 1 (fails under seed 2)" in text


# --- the quick report, against one run reduced here --------------------------------------------------------------

def _reduced(table, after=10.0):
    """The section's numbers of a table, computed here: RMS and mean of psi - psi_r, RMS of z - z_r and the
    applied fins' sum |diff| / span over t >= after; RMS(e_y - e_hat) / RMS(e_y) over t >= 5 s."""
    t = table["time"]
    late, settled = t >= after, t >= 5.0
    heading = (table["plant.psi"] - table["reference.psi_r"])[late]
    span = t[late][-1] - t[late][0]
    return {"heading_rms": np.sqrt(np.mean(heading ** 2)), "heading_mean": np.mean(heading),
            "depth_rms": np.sqrt(np.mean((table["plant.z"] - table["reference.z_r"])[late] ** 2)),
            "rudder_tv": np.sum(np.abs(np.diff(table["plant.delta_r_applied"][late]))) / span,
            "stern_command_tv": np.sum(np.abs(np.diff(table["diving.u"][late]))) / span,
            "steering_ratio": np.sqrt(np.mean((table["plant.e_y"] - table["steering.e_hat"])[settled] ** 2))
            / np.sqrt(np.mean(table["plant.e_y"][settled] ** 2))}


def test_the_quick_report_writes_the_section(quick_report, native_fmu_dir):
    """In the session's auv-cosim report --quick (tests/conftest.py); one run of the quick plan's plane system here."""
    out = quick_report / "docs" / "report"
    plan = sensors.PLAN["quick"]
    with open(out / sensors.FOLDER / "sensors-metrics.csv") as handle:
        rows = {(r["system"], r["variant"]): r for r in csv.DictReader(handle)}
    assert len(rows) == len(sensors.sensors_runs(report.QUICK)) and {r["status"] for r in rows.values()} == {"ok"}
    assert PLANE_SYSTEM in plan.systems and plan.stop_time <= 20.0
    table = simulate(native_fmu_dir / "auv-fast2-sta-sensors.ssp", stop_time=plan.stop_time)
    mine, theirs = _reduced(table), rows[("auv-fast2-sta-sensors", "sensors")]
    for key in ("heading_rms", "heading_mean", "depth_rms", "rudder_tv", "stern_command_tv"):
        assert float(theirs[key]) == pytest.approx(mine[key], rel=1e-5), key
    assert float(theirs["steering_estimation_rms"]) / float(theirs["steering_e_rms"]) == pytest.approx(
        mine["steering_ratio"], rel=1e-4)
    # the verdicts printed are those of the CSV's numbers against the targets, computed here
    text = (out / "report.md").read_text()
    section = text.split("## With real sensors at 20 Hz")[1].split("\n## ")[0]
    sta = float(theirs["heading_rms"]) < math.radians(0.1)
    assert re.search(rf"#### sensors-accuracy-0.1deg: {'holds' if sta else 'does not hold'}\n", section)
    twin = rows[("auv-fast2-sta-fins", "twin")]
    ratio = float(theirs["rudder_tv"]) / float(twin["rudder_tv"])
    assert f"applied rudder TV / the twin's, {PLANE_SYSTEM} [sensors, seed 1]" in section
    assert ("ok" if ratio <= 1.5 else "FAIL") + f": applied rudder TV / the twin's, {PLANE_SYSTEM}" in section
    import matplotlib.image

    image = matplotlib.image.imread(out / sensors.FOLDER / f"sensors-{sensors.FIGURE_SYSTEM}.png")
    assert image.shape[0] > 300 and np.ptp(image[..., :3]) > 0.5  # not a blank canvas
    assert f"]({sensors.FOLDER}/sensors-{sensors.FIGURE_SYSTEM}.png)" in section
