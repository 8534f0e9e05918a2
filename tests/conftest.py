"""Shared fixtures: the FMUs (and system archives) are built once per test session."""
import pytest

from ssp.fmu_build import build_all


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """A folder holding every built FMU and, once systems exist, every .ssp archive."""
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    try:
        from ssp.systems import write_archives
    except ImportError:
        return out
    write_archives(out)
    return out
