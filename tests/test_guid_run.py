"""A system whose FMU's modelDescription.xml does not belong to its binary (another GUID) does not run: FMI 2.0's
fmi2Instantiate checks the GUID it is given, the project's FMUs against the one they were built with, and
`auv-cosim run` exits 1 naming the component, the GUIDs and the call, before any step."""
import io
import re
import zipfile

from auv_cosim import cli

FOREIGN = "{00000000-0000-0000-0000-000000000000}"


def _with_foreign_guid(source, target, fmu_name):
    with zipfile.ZipFile(source) as archive, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as out:
        for info in archive.infolist():
            data = archive.read(info.filename)
            if info.filename.endswith(fmu_name):
                inner, buffer = zipfile.ZipFile(io.BytesIO(data)), io.BytesIO()
                with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as rewritten:
                    for entry in inner.infolist():
                        content = inner.read(entry.filename)
                        if entry.filename == "modelDescription.xml":
                            content = re.sub(rb'guid="[^"]*"', f'guid="{FOREIGN}"'.encode(), content, count=1)
                        rewritten.writestr(entry, content)
                data = buffer.getvalue()
            out.writestr(info, data)
    return target


def test_a_foreign_guid_in_a_systems_fmu_exits_1_naming_it(fmu_dir, tmp_path, capsys):
    archive = _with_foreign_guid(fmu_dir / "benchmark-fast-sta.ssp", tmp_path / "foreign-guid.ssp", "StaSmc.fmu")
    assert cli.main(["run", str(archive), "--stop-time", "0.01", "--out", str(tmp_path / "r.csv")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("auv-cosim run: component 'controller' (StaSmc.fmu)")
    assert "fmi2Instantiate" in err[0] and FOREIGN in err[0] and "do not belong together" in err[0]
    assert not (tmp_path / "r.csv").exists()  # nothing stepped, nothing written


def test_the_same_archive_with_its_own_guid_runs(fmu_dir, tmp_path):
    assert cli.main(["run", str(fmu_dir / "benchmark-fast-sta.ssp"), "--stop-time", "0.01", "--out",
                     str(tmp_path / "r.csv")]) in (0, None)
    assert (tmp_path / "r.csv").is_file()
