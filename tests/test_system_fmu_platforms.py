"""A system FMU declares only the platforms every part of it runs on: its binaries/<platform>/ folders are those
every inner FMU has a binary for (FMI 2.0: an FMU's binaries/ names the platforms it supports), whatever pythonfmu
writes for itself."""
import zipfile

from auv_cosim.builder.system_fmus import build_system_fmus, inner_platforms

SYSTEM = "benchmark-fast-sta"


def _platforms(archive):
    return {name.split("/")[1] for name in archive.namelist() if name.startswith("binaries/") and name.count("/") > 1}


def _inner_platforms_of(system_fmu):
    with zipfile.ZipFile(system_fmu) as archive:
        inner = [name for name in archive.namelist() if name.startswith("resources/fmus/") and name.count("/") > 3
                 and name.split("/")[3] == "binaries"]
        folders = {name.split("/")[2] for name in inner}
        return [{name.split("/")[4] for name in inner if name.split("/")[2] == folder} for folder in folders]


def test_the_native_system_fmu_declares_no_platform_its_inner_fmus_lack(native_fmu_dir, tmp_path):
    (path,) = build_system_fmus(native_fmu_dir, [SYSTEM], tmp_path)
    inner = _inner_platforms_of(path)
    assert len(inner) == 3 and all(inner)  # plant, current, controller, each with a binary
    with zipfile.ZipFile(path) as archive:
        assert _platforms(archive) == set.intersection(*inner)


def test_the_platforms_every_inner_fmu_has(tmp_path):
    for name, platforms in (("a", ("linux64", "win64")), ("b", ("linux64",))):
        for platform in platforms:
            (tmp_path / name / "binaries" / platform).mkdir(parents=True)
    (tmp_path / "c").mkdir()
    assert inner_platforms([tmp_path / "a", tmp_path / "b"]) == {"linux64"}
    assert inner_platforms([tmp_path / "a"]) == {"linux64", "win64"}
    assert inner_platforms([tmp_path / "a", tmp_path / "c"]) == set()  # an FMU without binaries runs nowhere


def test_the_native_system_fmu_builds_only_the_platforms_every_inner_fmu_has():
    """auv_cosim.builder.native_system_fmus: an inner FMU without a win64 binary leaves the system FMU without one."""
    from auv_cosim.builder.native_system_fmus import _inner_platforms

    both = ["resources/fmus/fmu0/binaries/linux64/A.so", "resources/fmus/fmu0/binaries/win64/A.dll",
            "resources/fmus/fmu0/modelDescription.xml"]
    linux = ["resources/fmus/fmu1/binaries/linux64/B.so", "resources/fmus/fmu1/sources/model.c"]
    assert _inner_platforms({"fmu0": both}) == {"linux64", "win64"}
    assert _inner_platforms({"fmu0": both, "fmu1": linux}) == {"linux64"}
