"""Shared fixtures: the FMUs and system archives are built once per test session."""
import pytest

from auv_cosim.builder.fmus import build_all
from auv_cosim.ssp.writer import write_archives


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """A folder holding every built FMU and every .ssp archive."""
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    write_archives(out)
    return out
