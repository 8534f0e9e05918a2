"""`--native` on the command line: run and sweep take the native variant of a system from <fmus>/native.

The reference is the same command without --native (the pythonfmu FMUs): the native FMUs give the same
numbers bit for bit (tests/test_native_crosscheck.py), so the CSVs must be the same bytes.
"""
import csv
import zipfile

from auv_cosim.cli import main
from tests.native_support import native_folder


def test_run_native_writes_the_same_csv(fmu_dir, tmp_path):
    native_folder(fmu_dir)
    for variant, extra in (("python", []), ("native", ["--native"])):
        code = main(["run", "auv-fast2-sta-fins", "--fmus", str(fmu_dir), "--stop-time", "2.0",
                     "--out", str(tmp_path / f"{variant}.csv")] + extra)
        assert code == 0
    assert (tmp_path / "native.csv").read_bytes() == (tmp_path / "python.csv").read_bytes()


def test_run_native_without_native_systems_names_the_folder(tmp_path, capsys):
    (tmp_path / "fmus").mkdir()
    assert main(["run", "auv-fast2-sta", "--native", "--fmus", str(tmp_path / "fmus")]) == 2
    message = capsys.readouterr().err
    assert "unknown system 'auv-fast2-sta'" in message and str(tmp_path / "fmus" / "native") in message


def test_sweep_native_gives_the_same_metrics(fmu_dir, tmp_path):
    native_folder(fmu_dir)
    tables = {}
    for variant, extra in (("python", []), ("native", ["--native"])):
        out = tmp_path / variant
        code = main(["sweep", "benchmark-fast-sta", "--fmus", str(fmu_dir), "--vary", "controller.K=grid(4,6,2)",
                     "--stop-time", "1.0", "--workers", "1", "--out", str(out)] + extra)
        assert code == 0
        with open(out / "results.csv", newline="") as handle:
            tables[variant] = [{k: v for k, v in row.items() if "wall" not in k} for row in csv.DictReader(handle)]
    assert tables["native"] == tables["python"] and len(tables["python"]) == 2


def test_a_native_system_as_one_fmu_in_fmpy(fmu_dir, tmp_path):
    """The system FMU built from a native system: its inner FMUs are the C ones, the numbers the master's."""
    import fmpy
    import numpy as np

    from auv_cosim.builder.system_fmus import build_system_fmus
    from auv_cosim.master import simulate

    native = native_folder(fmu_dir)
    (path,) = build_system_fmus(native, ["auv-fast2-sta"], destination=tmp_path)
    with zipfile.ZipFile(path) as archive:
        assert "auv cosim native" in archive.read("resources/fmus/fmu0/modelDescription.xml").decode().lower() \
            .replace("-", " ")
    ours = simulate(fmu_dir / "auv-fast2-sta.ssp", stop_time=0.5)
    theirs = fmpy.simulate_fmu(str(path), stop_time=0.5, output_interval=1e-3)
    assert [name for name in ours.dtype.names if not np.array_equal(ours[name], theirs[name])] == []
