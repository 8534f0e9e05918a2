"""`--set COMPONENT.VARIABLE=VALUE` on an input: a start value for an input connected to nothing (it holds for the
whole run), type-checked against the FMU's description; an input a connection feeds is refused by name (the
connection sets it before every step, a start value would never act), by the edits and by the master for an
archive that binds one."""
import numpy as np
import pytest

from auv_cosim.cli import main
from auv_cosim.master import simulate
from auv_cosim.ssp_format.edits import Edits, EditError, _Editor
from auv_cosim.ssp_format.reader import SspError, read_ssp
from tests.native_support import native_folder

STOP = 10.0  # s: the benchmark's sliding mode settles within about 5 s


@pytest.fixture(scope="module")
def native(fmu_dir):
    return native_folder(fmu_dir)


def _settled(table, name):
    return float(np.mean(table[name][table["time"] >= 0.75 * STOP]))


def test_a_reference_input_set_moves_the_equilibrium_where_the_surface_says(native):
    """benchmark-fast-sta regulates the chain of integrators x1' = x2, x2' = x3, x3' = u + d to zero: its controller's
    reference inputs are connected to nothing. With x_r3 = 0.5 set, the STA-SMC drives sigma = S (x - x_r) to zero
    and the plant rests (x2 = x3 = 0), so x1 settles at S3 x_r3 / S1 (S from the archive's bindings); unset, at 0."""
    system = native / "benchmark-fast-sta.ssp"
    surface = {p.name: p.value for p in read_ssp(system).component("controller").parameters if p.name[0] == "S"}
    unset = simulate(system, stop_time=STOP)
    moved = simulate(system, stop_time=STOP, edits=Edits(set={"controller.x_r3": 0.5}))
    expected = surface["S3"] * 0.5 / surface["S1"]
    assert expected == pytest.approx(0.1)
    assert _settled(moved, "plant.x1") == pytest.approx(expected, abs=1e-3)
    assert abs(_settled(moved, "plant.x2")) < 1e-3 and abs(_settled(moved, "plant.x3")) < 1e-3
    assert abs(_settled(unset, "plant.x1")) < 1e-3


@pytest.mark.parametrize("assignment, message", [
    ("controller.x3=0.5", "--set controller.x3: input 'x3' of 'controller' is fed by plant.x3, which sets it before "
                          "every step: a start value would never act"),
    ("controller.x_r3=abc", "--set controller.x_r3 = 'abc' is not a number"),
    ("controller.x_r3=1e999", "--set controller.x_r3 = '1e999' is not a finite number"),
    ("controller.x_r3x=1", "'x_r3x' is no variable of 'controller' (did you mean x_r3, dx_r3, x_r2?)"),
    ("controller.u=1", "'u' is output, not a parameter or input of 'controller'"),
])
def test_a_bad_input_start_value_exits_2_naming_it(native, capsys, assignment, message):
    assert main(["run", "benchmark-fast-sta", "--native", "--fmus", str(native.parent), "--set", assignment,
                 "--stop-time", "0.01"]) == 2
    error = capsys.readouterr().err.strip()
    assert message in error and len(error.splitlines()) == 1


def test_check_refuses_a_start_value_for_a_connected_input(native, capsys):
    """In check, --set names the user's FMU's own variables: every input of the contract is connected."""
    assert main(["check", str(native / "StaSmc.fmu"), "--plane", "diving", "--set", "x3=1.0", "--fmus",
                 str(native.parent)]) == 2
    assert "input 'x3' of 'diving' is fed by plant.z" in capsys.readouterr().err


def test_the_master_refuses_an_archive_binding_a_connected_input(native, tmp_path):
    """An archive (written by hand, or by another tool) whose ParameterBinding sets an input that a connection
    feeds: refused before any FMU is loaded, naming the input, the binding and the connection."""
    editor = _Editor(native / "auv-fast2-sta-fins.ssp", Edits())
    editor._bind("steering", "x3", "Real", 0.5)
    archive = editor.write(tmp_path / "bound-input.ssp", "bound-input")
    with pytest.raises(SspError, match="component 'steering' \\(StaSmc.fmu\\): input 'x3' is bound .* but fed by "
                                       "plant.psi, which sets it before every step"):
        simulate(archive, stop_time=0.01)
    with pytest.raises(EditError, match="fed by reference.psi_r"):
        from auv_cosim.ssp_format.edits import edit_system

        edit_system(native / "auv-fast2-sta-fins.ssp", Edits(set={"steering.x_r3": 0.1}), tmp_path / "refused.ssp")
