"""Shared fixtures: the FMUs and system archives are built once per test session."""
import pytest

from ssp.fmu_build import build_all
from ssp.systems import write_archives


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """A folder holding every built FMU and every .ssp archive."""
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    write_archives(out)
    return out
