"""`auv-cosim check` on what a user starts from and on what the project ships: the C template (docs/templates/c,
built with plain make and cc), the pythonfmu template (docs/templates/pythonfmu) and every shipped controller
(the pythonfmu FMUs of fmus/ and the native ones of fmus/native, on both planes).

Cost: the matrix here is reduced to the fastest current's nominal scenario (fast2-nominal) and short runs (the
native controllers 10 s, the pythonfmu ones 3 s, whose numbers must equal their native twins' at 3 s), on one
shared Dask worker; benchmarks/check_shipped.py runs every shipped controller over the full default matrix
(15 scenarios of 100 s)."""
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from auv_cosim.fmi import calling_sequence
from auv_cosim.master import simulate
from auv_cosim.ssp_format.edits import Edits
from auv_cosim.study.check import SELF_CHECKS, SHIPPED, measure, run_check, shipped_design
from auv_cosim.study.sweep.engine import Engine
from tests.native_support import native_folder

ROOT = Path(__file__).resolve().parents[1]
C_TEMPLATE = ROOT / "docs" / "templates" / "c"
C_TEMPLATE_FILES = ("model.c", "modelDescription.xml", "Makefile", "fmi2_calling_sequence.h")
PYTHONFMU_TEMPLATE = ROOT / "docs" / "templates" / "pythonfmu" / "controller.py"
LAYER = ROOT / "auv_cosim" / "fmi" / "c"
PYTHONFMU_WAIVERS = ("validate_fmu", "calling_sequence")  # what a pythonfmu 0.7 FMU cannot pass (docs/your-own-fmu.md)
# The criteria a shipped controller fails with its own -fins design (bound from auv-fast2-<controller>-fins) on
# fast2-nominal over 20 s, and why. signDO's observer feeds back K1 sign(sigma) (K1 = 0.32 rad steering, 0.25 rad
# diving, within 10 % and 30 % of the 0.349 rad fin limit): a discontinuous command through fins that move at
# most 0.52 rad/s with a 0.1 s lag. On steering it limit-cycles between the stops (the rate-limited rudder needs
# 1.3 s from stop to stop): |u| is on the stop most of the time while the heading still tracks within 1 deg
# (README, "The finding"); on diving it chatters, several sign changes a second, beyond twice the fin rate.
EXPECTED_FAILURES = {("SignDoSmc", "steering"): {"time_on_stop"}, ("SignDoSmc", "diving"): {"u_variation"}}
NATIVE_STOP = 20.0  # s: the criteria are measured after the 5 s transient; steering settles within 1 deg later
PYTHONFMU_STOP = 2.0  # s: enough to compare every criterion with the native twin


@pytest.fixture(scope="module")
def fmus(fmu_dir):
    native_folder(fmu_dir)  # check runs <fmus>/native
    return fmu_dir


@pytest.fixture(scope="module")
def engine():
    """One Dask worker for every check of this module (its start-up paid once)."""
    with Engine(workers=1) as running:
        yield running


@pytest.fixture(scope="module")
def c_template_fmu(tmp_path_factory):
    """The C template built as a user builds it: the folder copied, `make` with the clone's FMI layer."""
    folder = tmp_path_factory.mktemp("c_template")
    for name in C_TEMPLATE_FILES:
        shutil.copyfile(C_TEMPLATE / name, folder / name)
    if shutil.which("make") is None:
        pytest.skip("no make on this machine: the C template's build is make and cc")
    zip_tool = [] if shutil.which("zip") else [f"ZIP={sys.executable} -m zipfile -c"]  # the Makefile's fallback
    result = subprocess.run(["make", f"LAYER={LAYER}", *zip_tool], cwd=folder, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "warning" not in result.stderr  # -Wall -Wextra
    return folder / "Controller.fmu"


def _verdicts(result):
    return {(v.scenario, v.criterion): v for v in result.verdicts}


def _failed(result):
    return {v.criterion for v in result.verdicts if not (v.passed or v.waived)}


def test_the_c_templates_calling_sequence_header_is_the_projects_table():
    """fmi2_calling_sequence.h is shipped in the template (a user builds without Python): it must be what
    auv_cosim/fmi/calling_sequence.py generates."""
    assert (C_TEMPLATE / "fmi2_calling_sequence.h").read_text() == calling_sequence.c_header()


def test_the_c_template_builds_with_make_and_its_description_matches_its_table(c_template_fmu):
    """fmpy's validate_fmu finds nothing; every variable of modelDescription.xml reads back, by its value
    reference and type, the start value the XML declares (the C table of model.c agrees with it)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(c_template_fmu)) == []
    md = read_model_description(str(c_template_fmu))
    unzipped = extract(str(c_template_fmu))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="Controller", instanceName="t")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        starts = [(v.valueReference, float(v.start)) for v in md.modelVariables if v.causality != "output"]
        assert [fmu.getReal([vr])[0] for vr, _ in starts] == [start for _, start in starts]
        assert [v.name for v in md.modelVariables][-1] == "u" and len(starts) == 27
        fmu.setReal([md.modelVariables[12].valueReference], [0.0])  # S1..S3 = 0: S.B = 0, no equivalent control
        fmu.setReal([md.modelVariables[14].valueReference], [0.0])
        with pytest.raises(Exception):
            fmu.exitInitializationMode()
    finally:
        fmu.fmi2FreeInstance(fmu.component)
        shutil.rmtree(unzipped, ignore_errors=True)


def test_the_c_template_passes_check_without_waivers(c_template_fmu, fmus, engine):
    """Built without Python on the project's FMI layer, the template passes every criterion and every self-check,
    the FMI 2.0 calling sequence and the saved and restored state included."""
    result = run_check(c_template_fmu, "steering", ["fast2-nominal"], NATIVE_STOP, fmus_dir=fmus / "native",
                       engine=engine, worst_table=False)
    verdicts = _verdicts(result)
    assert not _failed(result), [v.message for v in result.verdicts if not v.passed]
    assert {("fmu", name) for name in SELF_CHECKS} <= set(verdicts)
    assert verdicts[("fmu", "calling_sequence")].message.endswith("all 15 forbidden state changes refused")


def test_the_c_template_is_the_pythonfmu_template_in_c(c_template_fmu, fmus, tmp_path):
    """Both templates write the same law operation for operation: in place of the steering controller of the
    native auv-fast2-sta-fins, the rudder command of one is the other's, bit for bit, at every step of 5 s."""
    from pythonfmu import FmuBuilder

    script = tmp_path / "controller_twin.py"  # its own module name: the other tests' template imports "controller"
    script.write_text(PYTHONFMU_TEMPLATE.read_text())
    python_fmu = FmuBuilder.build_FMU(script, dest=tmp_path, needsExecutionTool=False)
    system = fmus / "native" / "auv-fast2-sta-fins.ssp"
    tables = [simulate(system, stop_time=5.0, edits=Edits(replace={"steering": str(fmu)}))
              for fmu in (c_template_fmu, python_fmu)]
    c_u, python_u = (table["steering.u"] for table in tables)
    assert len(c_u) == 5001 and np.array_equal(c_u, python_u)
    assert 0.01 < np.max(np.abs(c_u)) <= 0.349  # the law acts, within the fins


@pytest.mark.parametrize("plane", ("steering", "diving"))
@pytest.mark.parametrize("controller", tuple(SHIPPED))
def test_every_shipped_native_controller_with_its_fins_design(fmus, engine, controller, plane):
    """Each native controller of fmus/native, with its -fins design, on the vehicle with its fins: every
    self-check passes, and only the criteria EXPECTED_FAILURES names (with the physical reason) fail."""
    result = run_check(fmus / "native" / f"{controller}.fmu", plane, ["fast2-nominal"], NATIVE_STOP,
                       sets=shipped_design(fmus / "native", controller, plane), fmus_dir=fmus / "native", engine=engine,
                       worst_table=False)
    verdicts = _verdicts(result)
    assert _failed(result) == EXPECTED_FAILURES.get((controller, plane), set()), \
        [v.message for v in result.verdicts if not v.passed]
    assert verdicts[("fast2-nominal", "tracking_rms")].passed  # every -fins design tracks (README, The finding)
    if controller == "SignDoSmc" and plane == "steering":
        assert verdicts[("fast2-nominal", "time_on_stop")].value > 0.5
    if controller == "SignDoSmc" and plane == "diving":
        assert verdicts[("fast2-nominal", "time_on_stop")].passed  # chatter within the fins, not on the stop


@pytest.mark.parametrize("plane", ("steering", "diving"))
@pytest.mark.parametrize("controller", tuple(SHIPPED))
def test_every_shipped_pythonfmu_controller_measures_as_its_native_twin(fmus, engine, controller, plane):
    """Each pythonfmu controller of fmus/, with its -fins design, passes the self-checks a pythonfmu FMU can pass
    (the two PYTHONFMU_WAIVERS reported, not counted) and measures on every criterion exactly what its native twin
    measures on the same scenario (the native FMUs compute the same numbers, docs/native.md), over a short run; the
    twin runs in this process (auv_cosim.master.simulate of the same edits, measured by check's own measure). The
    pythonfmu StaSmc runs beside the base system's native StaSmc on the other plane: one worker loads both (a native
    FMU imports no Python)."""
    design = shipped_design(fmus / "native", controller, plane)
    python = run_check(fmus / f"{controller}.fmu", plane, ["fast2-nominal"], PYTHONFMU_STOP, sets=design,
                       fmus_dir=fmus / "native", engine=engine, waive=PYTHONFMU_WAIVERS, worst_table=False)
    verdicts = _verdicts(python)
    assert {v.criterion for v in python.verdicts if v.waived} <= set(PYTHONFMU_WAIVERS)
    assert verdicts[("fmu", "deterministic")].passed and verdicts[("fmu", "state_restore")].passed
    twin = Edits(replace={plane: str(fmus / "native" / f"{controller}.fmu")},
                 set={**{f"{plane}.{name}": value for name, value in design}, "plant.uncertainty": "0.0",
                      "plant.uncertainty_seed": "0"})
    table = simulate(fmus / "native" / "auv-fast2-sta-fins.ssp", stop_time=PYTHONFMU_STOP, edits=twin)
    native = measure(plane, f"{plane}.u", "auv-fast2-sta-fins", 1e-3, PYTHONFMU_STOP, table)
    assert native["finite"] == 1.0
    for name, value in native.items():
        if name in ("digest", "finite", "fmi") or value is None:
            continue
        verdict = verdicts[("fast2-nominal", name)]
        assert verdict.value == value, (name, verdict.message, value)
    assert verdicts[("fast2-nominal", "fmi")].passed and verdicts[("fast2-nominal", "finite")].passed
