"""Shared fixtures: every kind of artifact (the FMUs and system archives, the native FMUs and systems, the system
FMUs) is built once per test session, for all its pytest-xdist workers (tests/shared_builds.py), and every
temporary file of the session lands in the session's own base temporary folder."""
import multiprocessing.util
import tempfile

import pytest

from auv_cosim import cli
from auv_cosim.builder.fmi3 import build_fmi3
from auv_cosim.builder.fmus import build_all
from auv_cosim.builder.system_fmus import build_system_fmus
from auv_cosim.ssp.writer import write_archives
from auv_cosim.study import report
from tests.fmu_host import FmuHost
from tests.native_support import native_folder
from tests.shared_builds import built_once, session_folder
from tests.structures import one_system_per_structure


@pytest.fixture(scope="session", autouse=True)
def session_temporary_folder(tmp_path_factory):
    """TMPDIR (and tempfile's folder) for this process's tests, the programs they start and the FMUs they
    extract: a folder of the session's base temporary folder, so that nothing is left in the machine's /tmp
    and concurrent sessions never touch each other's files."""
    folder = tmp_path_factory.mktemp("tmp")
    # multiprocessing's own folder (the fork server's socket: auv_cosim.study.sweep.engine) lives until the process
    # exits, after pytest has removed a passing session's folders; made first, it is in the machine's TMPDIR,
    # and multiprocessing removes it at exit
    multiprocessing.util.get_temp_dir()
    patch = pytest.MonkeyPatch()
    patch.setenv("TMPDIR", str(folder))
    patch.setattr(tempfile, "tempdir", str(folder))
    yield folder
    patch.undo()


def _build_fmus_and_archives(folder):
    build_all(folder)
    write_archives(folder)


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """A folder holding every built FMU and every .ssp archive."""
    return built_once(session_folder(tmp_path_factory) / "fmus", _build_fmus_and_archives)


@pytest.fixture(scope="session")
def native_fmu_dir(fmu_dir):
    """<fmu_dir>/native: every native FMU and the native variant of every system whose FMUs all have one."""
    return native_folder(fmu_dir)


# the systems whose pythonfmu system FMU the tests build: every kind of component FMU is inside one of them
# (the benchmark's plant, the linear AUV, the 6-DOF vehicle, the current, the reference, every controller)
PYTHONFMU_SYSTEM_FMUS = ("auv-fast2-mixed", "auv-fast2-sta", "auv-fast2-sta-fins", "auv-slow-signdo-fins",
                         "benchmark-fast-sta", "npsauv-gm-ude")


# the systems whose system FMU of native FMUs the tests build: one per structure (tests/structures.py), among them
# those the native C system FMUs are built from (tests/test_native_system_fmus.py, tests/test_native_win64.py)
NATIVE_SYSTEM_FMUS = one_system_per_structure(preferred=("benchmark-fast-sta", "auv-fast2-sta-fins", "auv-fast2-mixed",
                                                         "npsauv-gm-ude", "auv-fast2-lqi-sensors"))


@pytest.fixture(scope="session")
def fmi3_fmu_dir(tmp_path_factory):
    """A folder holding the FMI 3.0 FMU of every component with a native model (auv_cosim.builder.fmi3)."""
    return built_once(session_folder(tmp_path_factory) / "fmi3", build_fmi3)


@pytest.fixture(scope="session")
def system_fmu_dir(fmu_dir, tmp_path_factory):
    """A folder holding <system>.fmu, the system FMU of pythonfmu FMUs, for the systems PYTHONFMU_SYSTEM_FMUS."""
    return built_once(session_folder(tmp_path_factory) / "system_fmus",
                      lambda folder: build_system_fmus(fmu_dir, PYTHONFMU_SYSTEM_FMUS, destination=folder))


@pytest.fixture(scope="session")
def native_system_fmu_dir(native_fmu_dir, tmp_path_factory):
    """A folder holding <system>.fmu, the system FMU of native FMUs, for each system of NATIVE_SYSTEM_FMUS: the
    system FMU steps and wires its inner FMUs the same way whatever they are, at a fraction of the cost."""
    return built_once(session_folder(tmp_path_factory) / "native_system_fmus",
                      lambda folder: build_system_fmus(native_fmu_dir, NATIVE_SYSTEM_FMUS, destination=folder))


def _write_quick_report(folder, fmu_dir):
    readme = folder / "README.md"
    readme.write_text("# Project\n\n" + report.README_BEGIN + "\n" + report.README_END + "\n")
    code = cli.main(["report", "--quick", "--native", "--out", str(folder / "docs" / "report"), "--fmus", str(fmu_dir),
                     "--jobs", "2", "--readme", str(readme)])
    assert code == 0, f"auv-cosim report --quick exited {code}"


@pytest.fixture(scope="session")
def quick_report(fmu_dir, native_fmu_dir, tmp_path_factory):
    """A folder holding README.md (with empty report markers) and docs/report/, as `auv-cosim report --quick
    --native --readme README.md` writes them: once per session for the tests of every section. On the native
    FMUs, which give the pythonfmu FMUs' numbers bit for bit (tests/test_native_crosscheck.py)."""
    return built_once(session_folder(tmp_path_factory) / "quick_report",
                      lambda folder: _write_quick_report(folder, fmu_dir))


@pytest.fixture(scope="module")
def host():
    """A child process that runs FMU calls (tests/fmu_host.py), so that a crash fails the test, not the session."""
    worker = FmuHost(timeout=60.0)
    yield worker
    worker.close()
