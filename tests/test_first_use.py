"""What a new user meets first: the licences in the wheel and in every FMU, the README's fmpy recipes on a
system FMU, the units a system FMU gives its outputs, and the messages of a first mistake."""
import re
import subprocess
import sys
import tomllib
import warnings
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy.util import fmu_info

from auv_cosim.builder.licenses import LICENSE_FOLDER
from auv_cosim.builder.system_fmus import build_system_fmus
from auv_cosim.cli import main
from tests.native_support import native_folder

ROOT = Path(__file__).resolve().parent.parent
SYSTEM = "auv-slow-sta"
LICENCES = {"auv-cosim-MIT.txt": ROOT / "LICENSE", "fmi2-headers-BSD-2-Clause.txt": ROOT / "auv_cosim/fmi/c/LICENSE.txt"}


@pytest.fixture(scope="module")
def system_fmu(fmu_dir, tmp_path_factory):
    return build_system_fmus(fmu_dir, [SYSTEM], tmp_path_factory.mktemp("system_fmu"))[0]


# -- licences -------------------------------------------------------------------------------------------------

def test_the_licences_are_the_projects_mit_and_the_fmi_headers_bsd():
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    header = (ROOT / "auv_cosim/fmi/c/fmi2Functions.h").read_text()
    for line in ("Modelica Association Project \"FMI\"", "Redistributions in binary form must reproduce"):
        assert line in header and line in (ROOT / "auv_cosim/fmi/c/LICENSE.txt").read_text()
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and set(project["license-files"]) == {"LICENSE", "auv_cosim/fmi/c/LICENSE.txt"}


def _licences(path):
    with zipfile.ZipFile(path) as archive:
        return {name[len(LICENSE_FOLDER) + 1:]: archive.read(name).decode() for name in archive.namelist()
                if name.startswith(LICENSE_FOLDER + "/")}


def test_every_fmu_ships_the_licences(fmu_dir, system_fmu):
    native = sorted(native_folder(fmu_dir).glob("*.fmu"))
    pythonfmu = sorted(fmu_dir.glob("*.fmu")) + [system_fmu]
    assert len(native) >= 9 and len(pythonfmu) >= 10
    for path in native + pythonfmu:
        shipped = _licences(path)
        for name, source in LICENCES.items():
            assert shipped.get(name) == source.read_text(), (path.name, name)
        assert ("pythonfmu-MIT.txt" in shipped) == (path in pythonfmu), path.name
        if path in pythonfmu:
            assert "NTNU" in shipped["pythonfmu-MIT.txt"]


# -- a system FMU in fmpy, as the README shows it -----------------------------------------------------------

def test_a_system_fmus_fin_commands_have_the_unit_of_the_fins_they_drive(system_fmu, fmu_dir):
    units = {v.name: v.unit for v in fmpy.read_model_description(str(system_fmu)).modelVariables}
    plant = {v.name: v.unit for v in fmpy.read_model_description(str(fmu_dir / "AuvPlant.fmu")).modelVariables}
    assert units["steering.u"] == plant["delta_r"] == "rad" and units["diving.u"] == plant["delta_s"] == "rad"


def test_the_readmes_parameter_listing_shows_the_parameters_fmpy_info_does_not(system_fmu):
    readme = (ROOT / "README.md").read_text()
    listing = re.search(r'^python -c "(.*)"\s+# its parameters$', readme, re.MULTILINE).group(1)
    code = listing.replace("fmus/auv-fast2-sta.fmu", str(system_fmu))
    shown = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    info = fmu_info(str(system_fmu))  # what `fmpy info` prints
    for name in ("plant.uncertainty", "coupling", "steering.K3"):
        assert re.search(rf"^\s+{re.escape(name)}\s+parameter", shown, re.MULTILINE), name
        assert name + " " not in info  # `fmpy info` (fmpy.dump's defaults) lists inputs and outputs only


# -- a first mistake ------------------------------------------------------------------------------------------

def test_a_component_fmu_given_to_run_says_what_it_is(fmu_dir, system_fmu, capsys):
    assert main(["run", str(fmu_dir / "StaSmc.fmu"), "--fmus", str(fmu_dir)]) == 2
    err = capsys.readouterr().err
    assert "an FMU (modelDescription.xml" in err and "not an SSP system" in err and "fmpy simulate" in err, err
    beside = system_fmu.with_suffix(".ssp")
    beside.write_bytes((fmu_dir / f"{SYSTEM}.ssp").read_bytes())
    assert main(["run", str(system_fmu)]) == 2
    assert f"give its system archive {beside}" in capsys.readouterr().err


def test_report_and_run_before_build_both_exit_2(tmp_path, capsys):
    missing = tmp_path / "not-built"
    assert main(["run", SYSTEM, "--fmus", str(missing)]) == 2
    assert main(["report", "--quick", "--fmus", str(missing), "--out", str(tmp_path / "report")]) == 2
    err = capsys.readouterr().err
    assert f"FMU folder {missing} does not exist: run 'auv-cosim build --out {missing}'" in err, err


def test_a_local_cluster_starts_no_dashboard_on_8787(socket_on_8787):
    from auv_cosim.study.sweep import Engine

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with Engine(workers=1) as engine:
            assert engine.client.scheduler_info()["services"]["dashboard"] != 8787  # its HTTP server: a free port
    assert not [w for w in caught if "8787" in str(w.message)], [str(w.message) for w in caught]


@pytest.fixture
def socket_on_8787():
    """Port 8787 taken, as by another cluster's dashboard (if another process holds it already, that one)."""
    import socket

    held = socket.socket()
    try:
        held.bind(("127.0.0.1", 8787))
        held.listen()
    except OSError:
        pass
    yield
    held.close()


# -- what the README's examples write -------------------------------------------------------------------------

def test_what_the_readmes_examples_write_is_ignored_by_git():
    examples = "\n".join(re.findall(r"^```\w*\n(.*?)^```", (ROOT / "README.md").read_text(), re.MULTILINE | re.DOTALL))
    written = re.findall(r"--(?:out|plot|output-file) (\S+)|write_html\(\"([^\"]+)\"\)", examples)
    paths = {a or b for a, b in written} | {"results/auv-fast2-sta.csv", "sweep/results.csv"}  # run's, sweep's defaults
    paths = {p for p in paths if not p.startswith("docs/") and "SYSTEM" not in p}  # the report's own folder is kept
    assert {"results/auv-fast2-sta.png", "sweeps/uncertainty", "auv-fast2-sta.csv", "auv-fast2-sta.html"} <= paths
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    ignored = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index", *sorted(paths)],
                             capture_output=True, text=True).stdout.split()
    assert sorted(ignored) == sorted(paths)


def test_design_says_when_its_defaults_leave_the_observers_nothing_to_do(capsys):
    assert main(["design", "--plane", "diving"]) == 0
    assert "observers get zero gains" in capsys.readouterr().out
    assert main(["design", "--plane", "diving", "--current", "slow", "--current-scale", "0.1", "--uncertainty", "0.2"]) == 0
    assert "observers get zero gains" not in capsys.readouterr().out  # the example the note gives fits
