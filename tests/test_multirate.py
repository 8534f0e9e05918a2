"""The multi-rate master: a component with its own communication step (osp:StepSizeHint on its ssd:Component).

A component stepped every m base steps does one doStep of m h per period and its outputs are held in between
(auv_cosim.master.run). Checked against the closed form of a held signal, between the C and the Python loop,
against libcosim on the same archive, inside the system FMU, and for the refusals. Native FMUs, short runs.
"""
import math
import zipfile

import fmpy
import numpy as np
import pytest
from lxml import etree

from auv_cosim.builder.native_system_fmus import build_native_system_fmus
from auv_cosim.builder.system_fmus import build_system_fmus
from auv_cosim.cli import main
from auv_cosim.importers import drivers as importers
from auv_cosim.master import simulate, stepping
from auv_cosim.ssp import writer
from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.ssp_format.edits import Edits, EditError, edit_system
from auv_cosim.ssp_format.reader import SspError, read_ssp

SYSTEM = "benchmark-slow-sta"  # plant, current (d = sin(0.2 t), eq. 49), controller
H = SYSTEMS[SYSTEM].step_size  # 1e-4 s, the base step
CONTROLLER_EVERY = 10  # the controller at 10 h = 0.001 s
CURRENT_EVERY = 7  # the current at 7 h = 0.0007 s: periods that do not line up with the controller's
STEPS = 555  # neither period divides the run: both last periods are left unbegun
STOP = STEPS * H
NAMES = ["plant.x1", "plant.x2", "plant.x3", "current.d_y", "controller.u"]


def _edited(native_fmu_dir, folder, **steps):
    return edit_system(native_fmu_dir / f"{SYSTEM}.ssp", Edits(step_of=steps), folder / f"{SYSTEM}-multirate.ssp").path


@pytest.fixture(scope="module")
def archive(native_fmu_dir, tmp_path_factory):
    return _edited(native_fmu_dir, tmp_path_factory.mktemp("multirate"), controller=0.001, current=0.0007)


@pytest.fixture(scope="module")
def runs(archive):
    return {coupling: simulate(archive, stop_time=STOP, coupling=coupling, outputs=NAMES)
            for coupling in ("gauss-seidel", "jacobi")}


def _sample_steps(every, steps=STEPS):
    """Per row n: the base step k <= n whose outputs it holds, the last communication point of a component
    stepped every `every` base steps (a period ending after the run is not begun: its rows hold the last one)."""
    n = np.arange(steps + 1)
    return np.minimum(n // every * every, (steps // every) * every)


def test_the_hint_is_read_from_the_ssd_as_libcosim_reads_it(archive):
    with zipfile.ZipFile(archive) as opened:
        ssd = opened.read("SystemStructure.ssd")
    root = etree.fromstring(ssd)
    (hint,) = root.xpath("//ssd:Component[@name='controller']/ssd:Annotations/ssc:Annotation"
                         "[@type='com.opensimulationplatform']/osp:StepSizeHint",
                         namespaces={**writer.NAMESPACES})
    assert hint.prefix == "osp" and hint.get("value") == "0.001"  # libcosim matches the literal "osp:"
    steps = {c.name: c.step_size for c in read_ssp(archive).components}
    assert steps == {"plant": None, "current": 0.0007, "controller": 0.001}


def test_a_slower_component_holds_its_outputs_between_its_communication_points(runs):
    """The current at 7 h: row n holds d = sin(0.2 t_k) of the last communication point t_k <= t_n (eq. 49)."""
    for table in runs.values():
        held_at = table["time"][0] + _sample_steps(CURRENT_EVERY) * H
        np.testing.assert_allclose(table["current.d_y"], np.sin(0.2 * held_at), rtol=0, atol=1e-15)
        assert len(np.unique(table["current.d_y"][:CURRENT_EVERY])) == 1  # held, not followed
        assert table["current.d_y"][CURRENT_EVERY] == pytest.approx(math.sin(0.2 * CURRENT_EVERY * H), abs=1e-15)


def test_the_controller_steps_once_per_period_and_the_plant_sees_its_held_command(runs, native_fmu_dir):
    table = runs["gauss-seidel"]
    u = table["controller.u"]
    changes = np.flatnonzero(np.diff(u)) + 1  # rows where u changes: the ends of its periods only
    assert set(changes) <= set(range(CONTROLLER_EVERY, STEPS + 1, CONTROLLER_EVERY)) and len(changes) >= 50
    single = simulate(native_fmu_dir / f"{SYSTEM}.ssp", stop_time=STOP, outputs=NAMES)
    assert np.max(np.abs(single["plant.x1"] - table["plant.x1"])) > 1e-9  # the hold reaches the plant


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_the_python_loop_gives_the_c_loops_rows_bit_for_bit(archive, runs, monkeypatch, coupling):
    assert stepping._loop_library() is not None  # the rows of `runs` came from the C loop
    monkeypatch.setattr(stepping, "_LOOP", None)  # as without a C compiler: the Python loop
    python = simulate(archive, stop_time=STOP, coupling=coupling, outputs=NAMES)
    for name in python.dtype.names:
        assert np.array_equal(python[name], runs[coupling][name]), name


def test_libcosim_gives_the_same_rows(archive, runs):
    """libcosim reads the same hint (decimation factor hint / base step) and transfers a slower simulator's
    outputs when its period ends, as the master holds them: the master's Jacobi rows (libcosim's scheme) at
    rounding. Its rows start after the first step."""
    theirs = importers.run_isolated(importers.run_ssp_libcosim, str(archive), STOP, H, NAMES)
    ours = runs["jacobi"][1:]
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-12)
    for name in NAMES:
        tolerance = 1e-10 if name == "controller.u" else 1e-12  # as tests/test_importers.py: |u| ~ 60
        assert np.max(np.abs(theirs[name] - ours[name])) <= tolerance, name
    assert len(np.unique(theirs["controller.u"][:CONTROLLER_EVERY - 1])) == 1  # held there too


def test_ecos_reads_the_same_hint_but_shows_a_period_s_end_from_its_start(archive):
    """Ecos (ecospy 0.7.2) steps the current at the same instants (every 7 base steps, doStep of 7 h), but makes
    the outputs of doStep(t_k, 7 h), those at t_k + 7 h, visible from t_k + h on: row n holds
    sin(0.2 t) at the END of the period running at t_n, up to 6 base steps ahead of the row's time (and its
    last period runs past the stop time). FMI 2.0 gives a doStep's outputs the time at its end, so the master
    (and libcosim) hold them from there; Ecos looks ahead by one period less one base step."""
    theirs = importers.run_isolated(importers.run_ssp_ecos, str(archive), STOP, H, ["current.d_y"])
    n = np.arange(1, STEPS + 1)
    ahead = -(-n // CURRENT_EVERY) * CURRENT_EVERY  # the end of the period that holds step n
    np.testing.assert_allclose(theirs["current.d_y"], np.sin(0.2 * ahead * H), rtol=0, atol=1e-15)


@pytest.mark.parametrize("kind", ["pythonfmu", "native"])
def test_the_system_fmu_steps_the_same_way(archive, runs, tmp_path, kind):
    """fmpy running the system FMU of the archive (pythonfmu, and the native one in C built from it): every step,
    and doSteps of 3 h that cut across the periods."""
    (path,) = build_system_fmus(archive.parent, [archive.stem], destination=tmp_path / "pythonfmu")
    if kind == "native":
        (path,) = build_native_system_fmus(path.parent, tmp_path / "native", [archive.stem])
    ours = simulate(archive, stop_time=STOP)
    for interval in (H, 3 * H):
        theirs = fmpy.simulate_fmu(str(path), stop_time=STOP, output_interval=interval)
        stride = round(interval / H)
        for name in NAMES:
            assert np.array_equal(theirs[name][:-1], ours[name][:-1:stride][:len(theirs) - 1]), (interval, name)
            assert theirs[name][-1] == ours[name][-1], (interval, name)


def test_a_system_of_the_table_with_a_step_of_its_own_is_written_with_the_hint(tmp_path):
    """The table's optional per-component step reaches the SSD (schema-valid) and the reader; without it, none."""
    from dataclasses import replace

    system = SYSTEMS[SYSTEM]
    components = tuple(replace(c, step_size=CONTROLLER_EVERY * H) if c.name == "controller" else c
                       for c in system.components)
    document = writer.ssd_bytes(replace(system, components=components))
    root = etree.fromstring(document)
    schema = etree.XMLSchema(etree.parse(str(_ssd_schema())))
    schema.assertValid(root)
    assert document.count(b"osp:StepSizeHint") == 1
    assert b"StepSizeHint" not in writer.ssd_bytes(system)


def _ssd_schema():
    from pathlib import Path

    return Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"


@pytest.mark.parametrize("value, expected", [
    ("0.00015", "component 'controller': communication step 0.00015 s is not a whole multiple of the system's "
                "step 0.0001 s (1.5 steps)"),
    ("0", "--step-of controller = 0.0 s: a communication step must be a positive finite number"),
    ("1e300", "component 'controller': communication step 1e+300 s is 1e+304 of the system's steps 0.0001 s, "
              "more than the 1e+09 a run takes"),
    ("-0.001", "--step-of controller = -0.001 s: a communication step must be a positive finite number"),
])
def test_a_bad_step_is_refused_by_name(native_fmu_dir, tmp_path, capsys, value, expected):
    out = tmp_path / "x.csv"
    code = main(["run", SYSTEM, "--fmus", str(native_fmu_dir), "--stop-time", "0.001", "--out", str(out),
                 "--step-of", f"controller={value}"])
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2 and expected in error and not out.exists()


def test_an_unknown_component_is_refused_by_name(native_fmu_dir, tmp_path):
    with pytest.raises(EditError, match=r"--step-of contoller: the system has no component 'contoller'.*controller"):
        _edited(native_fmu_dir, tmp_path, contoller=1e-3)


def test_the_master_checks_the_hint_against_the_step_a_run_takes(archive):
    """The archive's 7 h is 7e-4 s: a multiple of 1e-4 (its step) but not of a run's --step 3e-4."""
    with pytest.raises(SspError, match=r"component 'current': communication step 0.0007 s is not a whole "
                                       r"multiple of the system's step 0.0003 s"):
        simulate(archive, stop_time=0.003, step=3e-4)


@pytest.mark.parametrize("value, expected", [("-0.001", "must be a positive finite number"),
                                             ("0", "must be a positive finite number"),
                                             ("fast", "is not a number")])
def test_a_bad_hint_in_an_ssd_is_refused_by_name(archive, tmp_path, value, expected):
    bad = tmp_path / "bad.ssp"
    with zipfile.ZipFile(archive) as source, zipfile.ZipFile(bad, "w") as target:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == "SystemStructure.ssd":
                data = data.replace(b'StepSizeHint value="0.001"', f'StepSizeHint value="{value}"'.encode())
            target.writestr(info, data)
    with pytest.raises(SspError, match=rf"component 'controller': osp:StepSizeHint value.*{expected}"):
        read_ssp(bad)


def test_ecos_ceils_the_quotient_in_doubles(native_fmu_dir, tmp_path):
    """0.07 s over a base step of 0.01 s is 7.000000000000001 in doubles: Ecos steps the current every 8 base steps
    (its calculateDecimationFactor ceils), the master every 7 (to 1e-9 relative) as libcosim does (nanoseconds)."""
    path = _edited(native_fmu_dir, tmp_path, current=0.07)
    theirs = importers.run_isolated(importers.run_ssp_ecos, str(path), 0.5, 0.01, ["current.d_y"])
    ours = simulate(path, stop_time=0.5, step=0.01, outputs=["current.d_y"])
    assert list(np.flatnonzero(np.diff(ours["current.d_y"])) + 1) == [7, 14, 21, 28, 35, 42, 49]
    assert list(np.flatnonzero(np.diff(theirs["current.d_y"])) + 1) == [8, 16, 24, 32, 40, 48]  # rows from t = h


@pytest.mark.parametrize("step, system_step, problem", [
    (0.07, 0.01, "is 7.000000000000001 in doubles: Ecos would ceil it to 8 base steps"),
    (0.015, 0.01, "is not a whole multiple of the system's step 0.01 s"),
])
def test_the_writer_refuses_a_step_the_tools_would_read_differently(step, system_step, problem):
    """Ecos ceils hint / base step in doubles (measured: 0.07 over 0.01 steps every 8 base steps, the master and
    libcosim every 7): the table's steps must give all three one factor."""
    from dataclasses import replace

    system = SYSTEMS[SYSTEM]
    components = tuple(replace(c, step_size=step) if c.name == "controller" else c for c in system.components)
    with pytest.raises(writer.SystemStructureError, match=problem):
        writer.ssd_bytes(replace(system, components=components, step_size=system_step))
