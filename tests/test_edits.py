"""Edits of a system (auv_cosim.ssp_format.edits): a user's FMU in place of a controller, start values, an FMU inserted on
a connection, and the edited system exported. The user FMUs (tests/user_fmus.py) are pythonfmu FMUs of a few
lines; the rest of each system is native, the runs a fraction of a second long."""
import warnings

import numpy as np
import pytest

from auv_cosim.cli import main
from auv_cosim.master import simulate
from auv_cosim.master.run import EditNote
from auv_cosim.ssp import scenarios, writer
from auv_cosim.ssp_format.edits import EditError, Edits, edit_system
from auv_cosim.ssp_format.reader import read_ssp
from tests.native_support import native_folder
from tests.user_fmus import DEGREE, build_user_fmus

STOP = 0.5  # s of simulated time per run (500 steps)
RENAMED = {"steering.x3": "yaw", "steering.x_r3": "yaw_ref", "steering.u": "rudder"}
PAPER_STEERING_PARAMETERS = [f"A{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)] + ["B1", "B2", "B3", "S1", "S2", "S3",
                                                                                "K", "K3", "K4", "gain_domain"]


@pytest.fixture(scope="module")
def user_fmus(tmp_path_factory):
    return build_user_fmus(tmp_path_factory.mktemp("user_fmus"))


@pytest.fixture(scope="module")
def sta(fmu_dir):
    """The native auv-slow-sta archive: STA-SMC on both planes."""
    return native_folder(fmu_dir) / "auv-slow-sta.ssp"


def test_a_controller_with_other_names_runs_through_map(sta, user_fmus):
    """HeadingP's rudder = -gain (yaw - yaw_ref), wired through --map to plant.psi and reference.psi_r: in the
    Gauss-Seidel order the controller, stepped after the plant and the reference, applies that law to their
    outputs of the same row; the paper's bindings and the inputs it lacks are listed as dropped; the diving
    plane, decoupled from steering, runs as before."""
    edits = Edits(replace={"steering": user_fmus["renamed"]}, map=RENAMED, set={"steering.gain": 0.7})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        table = simulate(sta, stop_time=STOP, edits=edits)
    notes = [str(w.message) for w in caught if w.category is EditNote]
    assert np.array_equal(table["steering.rudder"], -0.7 * (table["plant.psi"] - table["reference.psi_r"]))
    assert abs(table["steering.rudder"]).max() > 0.0  # the heading error is not zero all along
    dropped_inputs = {n.split("'")[1] for n in notes if "input" in n and "dropped" in n}
    assert dropped_inputs == {"x1", "x2", "x_r1", "x_r2", "dx_r1", "dx_r2", "dx_r3"}
    dropped_parameters = [n.split()[2] for n in notes if n.startswith("steering: parameter")]
    assert sorted(dropped_parameters) == sorted(PAPER_STEERING_PARAMETERS)
    original = simulate(sta, stop_time=STOP, outputs=["plant.z", "diving.u"])
    assert np.array_equal(table["plant.z"], original["plant.z"])
    assert np.array_equal(table["diving.u"], original["diving.u"])


def test_a_command_in_degrees_is_converted_to_the_plants_radians(sta, user_fmus, tmp_path):
    """HeadingPDeg commands the same physical rudder angle in deg: converted through the FMU's BaseUnit, the
    plant moves as under HeadingP in rad (to rounding)."""
    degrees = edit_system(sta, Edits(replace={"steering": user_fmus["degrees"]}), tmp_path / "deg-test.ssp")
    assert any("'deg' converted to the system's 'rad'" in note for note in degrees.notes)
    in_degrees = simulate(degrees.path, stop_time=STOP)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EditNote)
        in_radians = simulate(sta, stop_time=STOP, edits=Edits(replace={"steering": user_fmus["renamed"]}, map=RENAMED))
    assert np.allclose(in_degrees["steering.u"] * DEGREE, in_radians["steering.rudder"], rtol=1e-12, atol=1e-15)
    assert np.allclose(in_degrees["plant.psi"], in_radians["plant.psi"], rtol=1e-9, atol=1e-15)
    assert abs(in_radians["plant.psi"]).max() > 1e-6


def test_a_command_in_metres_is_refused_by_name(sta, user_fmus, tmp_path):
    with pytest.raises(EditError, match=r"HeadingPMetre.fmu: u: the connector's unit 'rad' .* does not convert to "
                                        r"its FMU variable's unit 'm'"):
        edit_system(sta, Edits(replace={"steering": user_fmus["metres"]}), tmp_path / "metres.ssp")
    assert not (tmp_path / "metres.ssp").exists()


def test_every_mismatch_is_named_in_one_exit_2_message(sta, user_fmus, capsys, tmp_path):
    """Without --map HeadingP lacks the output the plant reads; with a misspelt --set and an unknown component
    too, all three are named in the one line the command exits 2 with, before any step."""
    code = main(["run", str(sta), "--stop-time", "0.1", "--out", str(tmp_path / "run.csv"),
                 "--replace", f"steering={user_fmus['renamed']}", "--set", "plant.uncertanty=0.1",
                 "--set", "rudder.gain=1"])
    error = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(error) == 1
    assert error[0].startswith("auv-cosim run: 3 problems with the edits: ")
    assert "output u that plant.delta_r reads is not a variable of the FMU (its outputs: rudder; --map steering.u" in error[0]
    assert "--set plant.uncertanty: 'uncertanty' is no variable of 'plant' (did you mean uncertainty" in error[0]
    assert "the system has no component 'rudder'" in error[0]
    assert not (tmp_path / "run.csv").exists()


def test_strict_refuses_what_would_be_dropped(sta, user_fmus, tmp_path):
    with pytest.raises(EditError) as refused:
        edit_system(sta, Edits(replace={"steering": user_fmus["renamed"]}, map=RENAMED, strict=True),
                    tmp_path / "strict.ssp")
    assert len(refused.value.problems) == 7
    assert all("HeadingP.fmu has no variable" in problem and problem.endswith("(--strict)")
               for problem in refused.value.problems)


def test_a_one_step_delay_inserted_before_the_controller(sta, user_fmus):
    """Delay between plant.psi and the controller's yaw: the controller sees the heading one step late, so
    rudder_n = -gain (psi_{n-1} - psi_r,n) (and at the start, the heading at the start)."""
    edits = Edits(replace={"steering": user_fmus["renamed"]}, map=RENAMED,
                  insert={"delay": (user_fmus["delay"], "plant.psi", "steering.yaw")})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EditNote)
        table = simulate(sta, stop_time=STOP, edits=edits)
    psi, psi_r, rudder = table["plant.psi"], table["reference.psi_r"], table["steering.rudder"]
    assert np.array_equal(table["delay.delayed"][1:], psi[:-1]) and table["delay.delayed"][0] == psi[0]
    assert np.array_equal(rudder[1:], -0.5 * (psi[:-1] - psi_r[1:]))
    assert not np.array_equal(rudder[1:], -0.5 * (psi[1:] - psi_r[1:]))  # without the delay it would be this


def test_set_gives_what_the_same_value_bound_in_the_archive_gives(fmu_dir, tmp_path):
    """--set plant.uncertainty=0.1 on auv-slow-sta against an archive the writer binds 0.1 in."""
    bound = scenarios.with_parameters(scenarios.SYSTEMS["auv-slow-sta"], {"plant": {"uncertainty": 0.1}},
                                      "auv-slow-sta-p10")
    archive = writer.write_archive(bound, fmu_dir, tmp_path)
    set_by_edit = simulate("auv-slow-sta", fmus_dir=fmu_dir, stop_time=0.3, edits=Edits(set={"plant.uncertainty": "0.1"}))
    assert set_by_edit.dtype.names == simulate(archive, stop_time=0.0).dtype.names
    expected = simulate(archive, stop_time=0.3)
    assert all(np.array_equal(set_by_edit[name], expected[name]) for name in expected.dtype.names)
    original = simulate("auv-slow-sta", fmus_dir=fmu_dir, stop_time=0.3, outputs=["plant.psi"])
    assert not np.array_equal(original["plant.psi"], expected["plant.psi"])


def test_an_exported_system_gives_the_csv_of_the_edited_run(sta, user_fmus, tmp_path, capsys):
    edits = ["--replace", f"steering={user_fmus['renamed']}", "--map", "steering.x3=yaw", "--map",
             "steering.x_r3=yaw_ref", "--map", "steering.u=rudder", "--set", "steering.gain=0.3", "--set",
             "diving.K=4", "--insert", f"delay={user_fmus['delay']}@plant.psi:steering.yaw"]
    assert main(["export", str(sta), "--out", str(tmp_path / "mine.ssp")] + edits) == 0
    assert main(["run", str(sta), "--stop-time", "0.2", "--out", str(tmp_path / "edited.csv")] + edits) == 0
    assert main(["run", str(tmp_path / "mine.ssp"), "--stop-time", "0.2", "--out", str(tmp_path / "exported.csv")]) == 0
    assert (tmp_path / "edited.csv").read_bytes() == (tmp_path / "exported.csv").read_bytes()
    structure = read_ssp(tmp_path / "mine.ssp")
    assert structure.name == "mine"
    assert [c.name for c in structure.components] == ["plant", "current", "reference", "delay", "steering", "diving"]
    assert {(p.name, p.value) for p in structure.component("steering").parameters} == {("gain", 0.3)}
    notes = capsys.readouterr().err
    assert "note: steering: input 'x1' (from plant.v) dropped" in notes


def test_export_fmu_writes_the_edited_system_as_one_fmu(sta, tmp_path):
    """--fmu: the edited system as one FMU beside the .ssp, its parameters the edited bindings (the start value of
    diving.K is the --set one, not the archive's 5)."""
    from fmpy import read_model_description

    assert main(["export", str(sta), "--set", "diving.K=4", "--out", str(tmp_path / "k4.ssp"), "--fmu"]) == 0
    variables = {v.name: v for v in read_model_description(str(tmp_path / "k4.fmu")).modelVariables}
    assert float(variables["diving.K"].start) == 4.0 and float(variables["steering.K"].start) != 4.0
