"""Our master runs FMI 3.0 co-simulation FMUs (auv_cosim.master.fmi3_slave) beside FMI 2.0 ones: a user's FMI 3.0
controller put into one of our scenarios with --replace gives the FMI 2.0 run's numbers bit for bit, in the C
loop and in the Python loop, Gauss-Seidel and Jacobi. The FMI 3.0 FMU is this project's (auv_cosim.builder.fmi3):
the same C model as the FMI 2.0 native FMU it replaces, so any difference is the FMI 3.0 path's."""
import numpy as np
import pytest

import auv_cosim.master.stepping
from auv_cosim import cli
from auv_cosim.master import simulate
from auv_cosim.master.fmi3_slave import Fmi3Slave, slave_for
from auv_cosim.ssp_format.edits import Edits

SYSTEM = "auv-fast2-signdo-fins"  # steering and diving: SignDoSmc
STOP = 1.0  # s: 1000 steps


def test_replace_with_an_fmi3_controller_gives_the_fmi2_csv_byte_for_byte(native_fmu_dir, fmi3_fmu_dir, tmp_path):
    fmus = native_fmu_dir.parent
    common = ["run", SYSTEM, "--fmus", str(fmus), "--native", "--stop-time", str(STOP)]
    assert cli.main([*common, "--out", str(tmp_path / "fmi2.csv")]) == 0
    assert cli.main([*common, "--replace", f"steering={fmi3_fmu_dir / 'SignDoSmc.fmu'}",
                     "--out", str(tmp_path / "fmi3.csv")]) == 0
    fmi2 = (tmp_path / "fmi2.csv").read_bytes()
    assert (tmp_path / "fmi3.csv").read_bytes() == fmi2
    table = np.genfromtxt(tmp_path / "fmi2.csv", delimiter=",", names=True)
    assert np.ptp(table["steeringsigma"]) > 0 and len(table) == 1001  # the controller's outputs move


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("loop", ["C", "Python"])
def test_a_system_mixing_fmi2_and_fmi3_components(native_fmu_dir, fmi3_fmu_dir, monkeypatch, coupling, loop):
    if loop == "Python":
        monkeypatch.setattr(auv_cosim.master.stepping, "_LOOP", None)  # the loop without a C compiler
    path = native_fmu_dir / f"{SYSTEM}.ssp"
    fmi2 = simulate(str(path), stop_time=STOP, coupling=coupling)
    both = Edits(replace={"steering": str(fmi3_fmu_dir / "SignDoSmc.fmu"),
                          "diving": str(fmi3_fmu_dir / "SignDoSmc.fmu")})
    mixed = simulate(str(path), stop_time=STOP, coupling=coupling, edits=both)
    assert mixed.dtype.names == fmi2.dtype.names
    for name in fmi2.dtype.names:
        assert np.array_equal(mixed[name].view(np.uint64), fmi2[name].view(np.uint64)), name
    assert np.ptp(fmi2["diving.sigma"]) > 0


def test_an_fmi3_fmus_error_reaches_the_run_in_its_words(native_fmu_dir, fmi3_fmu_dir):
    edits = Edits(replace={"steering": str(fmi3_fmu_dir / "SignDoSmc.fmu")}, set={"steering.K": -1.0})
    with pytest.raises(Exception) as caught:
        simulate(str(native_fmu_dir / f"{SYSTEM}.ssp"), stop_time=STOP, edits=edits)
    text = str(caught.value)
    assert "component 'steering'" in text and "K = -1.0 must be positive" in text


def test_slave_for_picks_by_fmi_version(native_fmu_dir, fmi3_fmu_dir, tmp_path):
    from fmpy import extract

    from auv_cosim.master.slaves import Log, Slave

    class Component:
        name, source, connectors, parameters = "c", "SignDoSmc.fmu", {}, []

    log = Log()
    fmi3 = slave_for(Component, extract(str(fmi3_fmu_dir / "SignDoSmc.fmu"), str(tmp_path / "3")), log)
    fmi2 = slave_for(Component, extract(str(native_fmu_dir / "SignDoSmc.fmu"), str(tmp_path / "2")), log)
    assert type(fmi3) is Fmi3Slave and type(fmi2) is Slave
    assert fmi3.variables["u"].type == fmi2.variables["u"].type == "Real"  # Float64, in the SSD's terms


def test_check_refuses_an_fmi3_controller_by_name(fmi3_fmu_dir, capsys):
    """auv-cosim check's own FMI checks are FMI 2.0's: an FMI 3.0 FMU exits 2 in one line, before any run."""
    code = cli.main(["check", str(fmi3_fmu_dir / "SignDoSmc.fmu"), "--plane", "steering"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert lines[-1] == ("auv-cosim check: SignDoSmc.fmu is an FMI 3.0 FMU: check's own FMI checks are FMI 2.0's, so "
                         "it judges FMI 2.0 FMUs only (auv-cosim run --replace runs an FMI 3.0 controller)")


def test_a_systems_fmi3_variant_runs_with_the_native_numbers(native_fmu_dir, fmi3_fmu_dir, tmp_path):
    """build_fmi3's system archives (auv-cosim build writes fmus/fmi3/<system>.ssp): every FMU inside is FMI 3.0."""
    import shutil
    import zipfile

    from auv_cosim.builder.fmi3 import write_fmi3_archives

    native = tmp_path / "native"
    native.mkdir()
    shutil.copy(native_fmu_dir / f"{SYSTEM}.ssp", native)
    folder = tmp_path / "fmi3"
    folder.mkdir()
    for fmu in fmi3_fmu_dir.glob("*.fmu"):
        shutil.copy(fmu, folder)
    (archive,) = write_fmi3_archives(folder, native)
    with zipfile.ZipFile(archive) as ssp:
        inner = [name for name in ssp.namelist() if name.endswith(".fmu")]
        assert inner and all(b'fmiVersion="3.0"' in zipfile.ZipFile(ssp.open(name)).read("modelDescription.xml")
                             for name in inner)
    fmi3 = simulate(str(archive), stop_time=0.2)
    fmi2 = simulate(str(native_fmu_dir / f"{SYSTEM}.ssp"), stop_time=0.2)
    for name in fmi2.dtype.names:
        assert np.array_equal(fmi3[name].view(np.uint64), fmi2[name].view(np.uint64)), name
