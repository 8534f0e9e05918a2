"""The -fins systems: the AUV planes on a vehicle with real fins, every controller designed by one rule.

Each number below is measured by a co-simulation through auv_cosim.master and compared with a physical
limit (the fin's stops), a target fixed before the simulation (the acceptance targets of the fins issue)
or a second simulation of the same system (anti-windup off, explicit STA); the designs are compared
with what the rule writes when run again.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from auv_cosim.design.parameter_set import parameter_groups, read_parameter_set
from auv_cosim.master import simulate
from auv_cosim.vehicle import nps_auv2
from auv_cosim.plant_fmu.ocean_current.model import PROFILES
from auv_cosim.ssp.fin_designs import PLANES, fins_designs, write_designs
from auv_cosim.ssp.scenarios import AUV_CURRENTS, FINS_CURRENT_PEAK, FINS_DESIGNS, SYSTEMS, fins_design_path, \
    with_parameters
from auv_cosim.ssp.writer import write_archive

CONTROLLERS = ("signdo", "ude", "sta", "lqi")
FINS = [f"auv-{current}-{controller}-fins" for current in AUV_CURRENTS for controller in CONTROLLERS]
FIN_LIMIT = nps_auv2.FIN_LIMIT  # rad
AFTER = 10.0  # s: the acceptance targets hold after the first 10 s
HEADING_TARGET, DEPTH_TARGET = math.radians(1.0), 0.1  # rad, m: RMS for every controller
STA_HEADING_TARGET, STA_DEPTH_TARGET = math.radians(0.25), 0.02  # rad, m: RMS for STA
# The hardest current of each controller (the largest heading and depth RMS of the 100 s runs under either
# uncertainty form, measured for the fins issue): 100 s each, so one current per controller fits the CI budget.
ACCEPTANCE_CASES = (("fast2", "signdo"), ("fast1", "ude"), ("slow", "sta"), ("slow", "lqi"))
SEEDED = 1  # uncertainty_seed of the per-coefficient form (0: every coefficient scaled by 1 + p)
WINDUP_STEP = -10.0  # m, z positive up: an unshaped 10 m dive
WINDUP_START, WINDUP_STOP = 10.0, 80.0  # s: the default depth step time; one step only, then settle
RECOVERY = 5.0  # s after the stern plane leaves saturation
BAND = 0.02  # of the step
# Relative: 150 times the largest difference measured between two machines' LAPACK kernels in the rule's gains (same
# numpy and scipy: 6e-15, LQI Kx3 of the diving plane; Kx1 of steering 0.3401557508685921 against ...914)
KERNEL_NOISE = 1e-12


def _run(fmu_dir, tmp_path, name, stop, overrides=None, outputs=None):
    """The table's system (with overrides, as a derived archive) simulated for stop seconds at its step, on the FMUs
    of fmu_dir: the tests below pass the native ones, which give the pythonfmu FMUs' numbers bit for bit
    (tests/test_native_crosscheck.py), since they check the systems, not pythonfmu."""
    archive = fmu_dir / f"{name}.ssp"
    if overrides:
        archive = write_archive(with_parameters(SYSTEMS[name], overrides, f"{name}-variant"), fmu_dir, tmp_path)
    return simulate(archive, stop_time=stop, fmus_dir=fmu_dir, outputs=outputs)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


# --- the designs and what the systems bind ------------------------------------------------------------------

@pytest.fixture(scope="module")
def designs():
    """The designs of the -fins systems as the rule gives them on this machine, each with the verdict's simulation
    (about 3 s of CPU each)."""
    return fins_designs()


def _perturbed(design, factor):
    """The design with every gain the rule computes scaled by factor, as another machine's kernels might give it."""
    smc, lqi = design.smc, design.lqi
    smc = replace(smc, surface=tuple(v * factor for v in smc.surface), k=smc.k * factor, tau=smc.tau * factor,
                  k2=smc.k2 * factor)
    lqi = replace(lqi, kx=tuple(v * factor for v in lqi.kx), ki=lqi.ki * factor)
    return replace(design, smc=smc, k1=design.k1 * factor, k3=design.k3 * factor, k4=design.k4 * factor, lqi=lqi)


def test_committed_designs_are_what_the_rule_writes(tmp_path, designs):
    generated = {path.name: path.read_bytes() for path in write_designs(tmp_path, designs)}
    committed = {path.name: path.read_bytes() for path in FINS_DESIGNS.glob("fins-*")}  # sensors-*: test_sensors_designs
    assert set(committed) == set(generated) == {fins_design_path(c, p, s).name for c in AUV_CURRENTS
                                                for p in PLANES for s in (".ssv", ".txt")}
    stale = [name for name in generated if committed[name] != generated[name]]
    assert not stale, f"regenerate with python -m auv_cosim.ssp.fin_designs: {stale}"


def test_a_design_is_written_the_same_whatever_the_last_digits_of_its_gains(designs):
    """Every machine writes the committed bytes: no gain of a -fins design is within KERNEL_NOISE of a rounding
    boundary of the .ssv's digits, so gains that differ by that much give the same parameter set."""
    for key, design in designs.items():
        written = parameter_groups(design)
        for factor in (1.0 - KERNEL_NOISE, 1.0 + KERNEL_NOISE):
            moved = {group: [(name, value) for (name, value), (_, mine) in zip(values, written[group]) if value != mine]
                     for group, values in parameter_groups(_perturbed(design, factor)).items()}
            assert not any(moved.values()), (key, factor, moved)


@pytest.mark.parametrize("name", FINS)
def test_a_fins_system_binds_its_design_the_fins_and_the_scaled_current(name):
    _, current, controller, _ = name.split("-")
    system = SYSTEMS[name]
    plant = dict(system.component("plant").parameters)
    assert (plant["fin_actuator"], plant["fin_limit"], plant["fin_rate_limit"], plant["fin_time_constant"]) == \
        (True, 0.349, 0.52, 0.1)
    assert plant["uncertainty"] == 0.2 and plant.get("uncertainty_seed", 0) == 0
    for plane in PLANES:
        bound = dict(system.component(plane).parameters)
        _, groups = read_parameter_set(fins_design_path(current, plane, ".ssv"))
        assert all(bound[k] == v for k, v in groups[controller].items())
        assert bound["u_saturation"] is True and bound["u_limit"] == FIN_LIMIT
        assert bound.get("anti_windup", True) is True
        assert bound.get("discretisation") == ("implicit" if controller == "sta" else None)
    # the current keeps the paper profile's frequency and reaches 0.175 rad, sampled over a period of each
    paper_bias, paper_amplitude, paper_omega, paper_phase = PROFILES[AUV_CURRENTS[current][0]]
    values = dict(system.component("current").parameters)
    t = np.linspace(0.0, 2 * math.pi / paper_omega, 200001)
    for tag in ("y", "z"):
        d = values[f"bias_{tag}"] + values[f"amplitude_{tag}"] * np.sin(values[f"omega_{tag}"] * t
                                                                        + values[f"phase_{tag}"])
        paper = paper_bias + paper_amplitude * np.sin(paper_omega * t + paper_phase)
        assert values[f"profile_{tag}"] == "sine" and np.max(np.abs(d)) == pytest.approx(0.175, rel=1e-6)
        assert np.allclose(d / FINS_CURRENT_PEAK, paper / np.max(np.abs(paper)), atol=1e-12)
    reference = dict(system.component("reference").parameters)
    assert reference["depth_mode"] == "steps_limited" and "heading_mode" not in reference
    assert "scaled" in system.description and "does not fit" in system.description


# --- within the fins ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", FINS)
def test_the_fins_and_the_commands_stay_within_the_limit(native_fmu_dir, name):
    outputs = ["steering.u", "diving.u", "plant.delta_r_applied", "plant.delta_s_applied"]
    table = simulate(native_fmu_dir / f"{name}.ssp", stop_time=15.0, fmus_dir=native_fmu_dir, outputs=outputs)
    for column in outputs:
        assert np.max(np.abs(table[column])) <= FIN_LIMIT * (1 + 1e-12), column
    # the limit binds (the rudder meets it in the start-up, the vehicle at rest while the heading turns)
    assert np.max(np.abs(table["steering.u"])) == pytest.approx(FIN_LIMIT, rel=1e-12)


# --- the acceptance targets ---------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", (0, SEEDED), ids=("uniform", "per-coefficient"))
@pytest.mark.parametrize("current, controller", ACCEPTANCE_CASES)
def test_acceptance_targets_after_the_first_10_s(native_fmu_dir, tmp_path, current, controller, seed):
    name = f"auv-{current}-{controller}-fins"
    overrides = {"plant": {"uncertainty_seed": seed}} if seed else None
    table = _run(native_fmu_dir, tmp_path, name, 100.0, overrides,
                 ["plant.psi", "reference.psi_r", "plant.z", "reference.z_r"])
    after = table["time"] >= AFTER
    heading = _rms(table["plant.psi"][after] - table["reference.psi_r"][after])
    depth = _rms(table["plant.z"][after] - table["reference.z_r"][after])
    assert heading < HEADING_TARGET and depth < DEPTH_TARGET, (heading, depth)
    if controller == "sta":
        assert heading < STA_HEADING_TARGET and depth < STA_DEPTH_TARGET, (heading, depth)


# --- windup: a dive that holds the stern plane at its stop ----------------------------------------------------

def _recovery(table):
    """(seconds the stern plane is saturated, the time after it last leaves saturation until z stays within 2 %
    of the step; inf if z never stays within)."""
    t, z, saturated = table["time"], table["plant.z"], table["plant.delta_s_saturated"] > 0.5
    after = t >= WINDUP_START
    left = t[after & saturated].max()
    outside = after & (np.abs(z - WINDUP_STEP) > BAND * abs(WINDUP_STEP))
    if outside[-1]:
        return float(np.mean(saturated[after]) * (t[-1] - WINDUP_START)), math.inf
    return float(np.mean(saturated[after]) * (t[-1] - WINDUP_START)), float(t[outside].max() - left)


def _dive(fmu_dir, tmp_path, controller, extra=None):
    overrides = {"reference": {"depth_mode": "steps", "depth_amplitude": WINDUP_STEP, "depth_period": 0.0}}
    overrides.update(extra or {})
    return _run(fmu_dir, tmp_path, f"auv-fast2-{controller}-fins", WINDUP_STOP, overrides,
                ["plant.z", "plant.delta_s_saturated"])


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_back_within_2_percent_5_s_after_the_fins_leave_saturation(native_fmu_dir, tmp_path, controller):
    saturated, recovery = _recovery(_dive(native_fmu_dir, tmp_path, controller))
    assert saturated > 5.0  # the step saturates the stern plane for several seconds
    assert recovery <= RECOVERY, (saturated, recovery)


def test_without_anti_windup_ude_does_not_recover(native_fmu_dir, tmp_path):
    """The same dive with UDE's integral running free behind the clamp: the rule above then fails."""
    saturated, recovery = _recovery(_dive(native_fmu_dir, tmp_path, "ude", {"diving": {"anti_windup": False}}))
    assert recovery > RECOVERY, (saturated, recovery)


# --- implicit STA ---------------------------------------------------------------------------------------------

def _sta_variation(fmu_dir, tmp_path, discretisation):
    """(TV(diving.u) per second, depth RMS) after 10 s of auv-fast2-sta-fins over 40 s at h = 1e-3.

    diving.u, the command, is the signal the discretisation acts on; the applied fin passes the lag and the
    0.52 rad/s rate limit, which bound its variation whatever the command does."""
    options = {"discretisation": discretisation}
    table = _run(fmu_dir, tmp_path, "auv-fast2-sta-fins", 40.0, {"steering": options, "diving": options},
                 ["diving.u", "plant.z", "reference.z_r"])
    t = table["time"]
    after = t >= AFTER
    variation = np.sum(np.abs(np.diff(table["diving.u"][after]))) / (t[after][-1] - t[after][0])
    return variation, _rms(table["plant.z"][after] - table["reference.z_r"][after])


@pytest.mark.xfail(strict=True, reason="measured at h = 1e-3 on auv-fast2-sta-fins (40 s, after 10 s): TV(diving.u) "
                   "0.495 rad/s implicit against 0.490 explicit (ratio 0.99, not >= 10; depth RMS 0.60 mm against "
                   "0.82 mm): with the fin actuator the variation comes from the loop through the lag and the rate "
                   "limit, not from the discretisation (with an ideal fin 0.151 against 0.284 rad/s, ratio 1.9)")
def test_implicit_sta_varies_the_fin_ten_times_less_than_explicit(native_fmu_dir, tmp_path):
    implicit, implicit_rms = _sta_variation(native_fmu_dir, tmp_path, "implicit")
    explicit, explicit_rms = _sta_variation(native_fmu_dir, tmp_path, "explicit")
    assert implicit_rms <= explicit_rms
    assert explicit >= 10.0 * implicit, (implicit, explicit)
