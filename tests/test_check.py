"""`auv-cosim check`: a user's controller on the scenario matrix, judged for CI (auv_cosim.study.check). Short
runs on one Dask worker, the systems native; the user FMUs are tests/user_fmus.py's."""
import math
from xml.etree import ElementTree as ET

import pytest

from auv_cosim.cli import main
from auv_cosim.study.check import CRITERIA, SCENARIOS, chosen_scenarios, limits_for
from auv_cosim.ssp_format.reader import SspError
from tests.native_support import native_folder
from tests.user_fmus import build_user_fmus


@pytest.fixture(scope="module")
def user_fmus(tmp_path_factory):
    return build_user_fmus(tmp_path_factory.mktemp("check_fmus"))


@pytest.fixture(scope="module")
def fmus(fmu_dir):
    native_folder(fmu_dir)  # check runs <fmus>/native
    return fmu_dir


def _cases(path):
    return {(case.get("classname"), case.get("name")): case for case in ET.parse(path).getroot()}


def test_the_matrix_and_its_options():
    assert len(SCENARIOS) == 15 and len({s.name for s in SCENARIOS}) == 15
    assert {(s.uncertainty, s.seed) for s in SCENARIOS} == {(0.0, 0), (0.2, 0), (-0.2, 0), (0.2, 1), (0.2, 2)}
    assert [s.name for s in chosen_scenarios(["fast2-*", "slow-nominal"])] == [
        "fast2-nominal", "fast2-plus20", "fast2-minus20", "fast2-random20-seed1", "fast2-random20-seed2", "slow-nominal"]
    with pytest.raises(SspError, match="'fast3-\\*' matches no scenario"):
        chosen_scenarios(["fast3-*"])
    assert limits_for("steering", ["tracking_rms=0.5"])["tracking_rms"] == 0.5
    assert "settling" not in limits_for("steering", []) and "settling" in limits_for("diving", [])
    with pytest.raises(SspError, match="--limit 'fmi=0'"):
        limits_for("diving", ["fmi=0"])
    assert {c.name for c in CRITERIA} == {"tracking_rms", "u_max", "time_on_stop", "u_variation", "settling",
                                          "finite", "fmi"}


def test_a_diverging_controller_fails_with_its_numbers(fmus, user_fmus, tmp_path, capsys):
    """Positive feedback on depth (u = -gain (z - z_r) with gain 2): the depth runs away, tracking RMS far above
    0.1 m and the command beyond the fins; exit 1, each failure with its value and limit in the JUnit XML."""
    junit = tmp_path / "check.xml"
    code = main(["check", str(user_fmus["plain"]), "--plane", "diving", "--set", "gain=2", "--scenarios",
                 "slow-nominal", "--stop-time", "6", "--workers", "1", "--fmus", str(fmus), "--junit", str(junit),
                 "--out", str(tmp_path / "summary")])
    error = capsys.readouterr().err
    assert code == 1
    cases = _cases(junit)
    rms = cases[("check.slow-nominal", "tracking_rms")].find("failure").get("message")
    name, _, rest = rms.partition(" = ")
    value, relation, limit = rest.split()
    assert (name, relation, float(limit)) == ("tracking_rms", ">", 0.1) and float(value) > 0.15
    assert "FAIL slow-nominal u_max: u_max = " in error
    assert cases[("check.slow-nominal", "fmi")].find("failure") is None
    assert (tmp_path / "summary" / "summary.md").read_text().count("**") >= 2
    assert (tmp_path / "summary" / "worst.png").stat().st_size > 1000


def test_an_fmi_error_fails_its_scenario_and_the_rest_is_reported(fmus, user_fmus, tmp_path):
    """Watchdog raises fmi2Error once the sway speed passes 0.1 m/s, which the fast1 current reaches within 4 s
    and the slow one does not: fast1 fails naming the call and the time, slow is measured."""
    junit = tmp_path / "check.xml"
    code = main(["check", str(user_fmus["watchdog"]), "--plane", "steering", "--scenarios", "slow-nominal,fast1-nominal",
                 "--stop-time", "4", "--workers", "1", "--fmus", str(fmus), "--junit", str(junit)])
    assert code == 1
    cases = _cases(junit)
    failure = cases[("check.fast1-nominal", "fmi")].find("failure").get("message")
    assert "component 'steering' (Watchdog.fmu): fmi2DoStep failed with fmi2Error at t = " in failure
    assert 0.0 < float(failure.split("at t = ")[1].split(":")[0]) < 4.0
    assert cases[("check.slow-nominal", "fmi")].find("failure") is None
    measured = cases[("check.slow-nominal", "u_max")]
    text = (measured.find("system-out") if measured.find("failure") is None else measured.find("failure")).text
    assert math.isfinite(float(text.split(" = ")[1].split()[0]))
    assert len([k for k in cases if k[0] == "check.fast1-nominal"]) == 6  # every criterion of the failed scenario


def test_a_shipped_controller_passes(fmus, tmp_path):
    """The native STA-SMC of the -fins systems, checked as a user's FMU on the diving plane (its -fins design bound
    by name), passes every criterion and self-check."""
    junit = tmp_path / "check.xml"
    assert main(["check", str(fmus / "native" / "StaSmc.fmu"), "--plane", "diving", "--scenarios", "fast2-nominal",
                 "--stop-time", "20", "--workers", "1", "--fmus", str(fmus), "--junit", str(junit)]) == 0
    cases = _cases(junit)
    assert all(case.find("failure") is None for case in cases.values())
    assert {("check.fmu", n) for n in ("validate_fmu", "deterministic", "calling_sequence", "state_restore")} <= set(cases)


def test_the_calling_sequence_probe_finds_an_fmu_that_checks_no_state(fmus, user_fmus):
    """A plain pythonfmu FMU runs fmi2DoStep before initialisation and after fmi2Terminate (FMI 2.0.4, 4.2.4
    forbids both); the native controllers refuse every forbidden state change probed."""
    from auv_cosim.study.check import _probes

    (plain,) = _probes(user_fmus["plain"])  # declares no FMU state: no state_restore verdict
    assert not plain.passed and "fmi2DoStep in instantiated" in plain.message and "fmi2DoStep in terminated" in plain.message
    native = {v.criterion: v for v in _probes(fmus / "native" / "LqiController.fmu")}
    assert native["calling_sequence"].passed and native["state_restore"].passed
    assert native["calling_sequence"].message.endswith("all 15 forbidden state changes refused")


def test_bad_input_exits_2_before_any_run(fmus, user_fmus, capsys):
    assert main(["check", str(user_fmus["renamed"]), "--plane", "steering", "--fmus", str(fmus)]) == 2
    error = capsys.readouterr().err
    assert "output u that plant.delta_r reads is not a variable of the FMU (its outputs: rudder" in error


def test_the_pythonfmu_template_tracks_within_the_fins(fmus, tmp_path):
    """docs/templates/pythonfmu/controller.py, built as a user would, passes every criterion on the steering
    plane under the fastest current; as a plain pythonfmu FMU it fails two self-checks only, which --waive
    reports without failing the check: pythonfmu checks no calling sequence and lists no InitialUnknowns (which
    fmpy's validate_fmu asks for)."""
    from pathlib import Path

    from pythonfmu import FmuBuilder

    source = Path(__file__).resolve().parents[1] / "docs" / "templates" / "pythonfmu" / "controller.py"
    (tmp_path / "controller.py").write_text(source.read_text())
    fmu = FmuBuilder.build_FMU(tmp_path / "controller.py", dest=tmp_path, needsExecutionTool=False)
    junit = tmp_path / "check.xml"
    assert main(["check", str(fmu), "--plane", "steering", "--scenarios", "fast2-nominal", "--stop-time", "20",
                 "--workers", "1", "--fmus", str(fmus), "--junit", str(junit), "--waive", "validate_fmu",
                 "--waive", "calling_sequence"]) == 0
    cases = _cases(junit)
    assert not [key for key, case in cases.items() if case.find("failure") is not None]
    waived = [key for key, case in cases.items() if case.find("skipped") is not None]
    assert waived == [("check.fmu", "validate_fmu"), ("check.fmu", "calling_sequence")]
