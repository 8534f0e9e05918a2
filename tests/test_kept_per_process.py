"""What a process keeps for its later calls: the parsed model descriptions (auv_cosim.ssp_format.archive.
parsed_model_description: the same ModelDescription as fmpy reads from the FMU, a copy of its own for every caller,
kept by the document's bytes) and the compiled libraries (auv_cosim.builder.fmus.compiled_library: the same bytes
as a compile, compiled again when a file it reads changes)."""
import pickle
import shutil
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description

from auv_cosim.builder import fmus
from auv_cosim.builder.fmus import BuildError, compiled_library
from auv_cosim.ssp_format import archive
from auv_cosim.ssp_format.archive import SspError, parsed_model_description


def _document(fmu_dir, name):
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as fmu:
        return fmu.read(archive.MODEL_DESCRIPTION)


def test_each_read_is_what_fmpy_reads_from_the_fmu_and_a_copy_of_its_own(fmu_dir):
    data = _document(fmu_dir, "AuvPlant")
    first, second = parsed_model_description(data, "AuvPlant.fmu"), parsed_model_description(data, "AuvPlant.fmu")
    assert pickle.dumps(first) == pickle.dumps(second) == \
        pickle.dumps(read_model_description(str(fmu_dir / "AuvPlant.fmu"), validate=False))
    first.modelVariables[0].name = "changed"
    first.modelVariables.pop()
    third = parsed_model_description(data, "AuvPlant.fmu")
    assert pickle.dumps(third) == pickle.dumps(second)


def test_a_document_is_parsed_once_and_another_one_is_not_taken_for_it(fmu_dir, monkeypatch):
    archive._kept_description.cache_clear()
    plant, controller = _document(fmu_dir, "AuvPlant"), _document(fmu_dir, "StaSmc")
    for _ in range(3):
        assert parsed_model_description(plant, "a").modelName == "AuvPlant"
        assert parsed_model_description(controller, "b").modelName == "StaSmc"
    assert archive._kept_description.cache_info().misses == 2
    monkeypatch.setattr(archive, "KEPT_DESCRIPTION_SIZE", len(plant) - 1)  # larger documents are parsed every time
    parsed_model_description(plant, "a")
    assert archive._kept_description.cache_info().misses == 2


def test_a_document_fmpy_cannot_read_is_refused_by_name_every_time():
    for _ in range(2):
        with pytest.raises(SspError, match=r"^x.ssp: Bad.fmu: modelDescription.xml is not a model description fmpy "
                                           r"can read: "):
            parsed_model_description(b'<fmiModelDescription fmiVersion="9.9"/>', "x.ssp: Bad.fmu")


def test_an_extracted_fmu_without_its_description_is_refused_by_name(tmp_path):
    with pytest.raises(SspError, match=r"^x.ssp: A.fmu: modelDescription.xml cannot be read: "):
        archive.extracted_model_description(tmp_path, "x.ssp: A.fmu")


def _library(folder, source):
    folder.mkdir()
    output = folder / "library.so"
    command = ["gcc", "-shared", "-fPIC", "-o", str(output), str(source)]
    return compiled_library(output, command, (source.read_bytes(),), "the test library")


def test_a_library_is_compiled_once_per_command_and_sources_and_written_into_every_folder(tmp_path, monkeypatch):
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    runs = []
    real_run = fmus.subprocess.run
    monkeypatch.setattr(fmus.subprocess, "run", lambda *args, **kw: runs.append(args) or real_run(*args, **kw))
    source = tmp_path / "answer.c"
    source.write_text("int answer(void) { return 42; }\n")
    first = _library(tmp_path / "a", source)
    second = _library(tmp_path / "b", source)
    assert len(runs) == 1 and second.read_bytes() == first.read_bytes() and second.parent.name == "b"
    source.write_text("int answer(void) { return 43; }\n")
    third = _library(tmp_path / "c", source)
    assert len(runs) == 2 and third.read_bytes() != first.read_bytes()


def test_a_failed_compile_names_what_and_is_not_kept(tmp_path, monkeypatch):
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    source = tmp_path / "broken.c"
    source.write_text("int broken(void) { return }\n")
    for folder in ("a", "b"):
        with pytest.raises(BuildError, match=r"(?s)^compiling the test library failed: .*error"):
            _library(tmp_path / folder, source)


def test_a_kept_plane_response_is_the_solve_bit_for_bit_and_cannot_be_changed():
    from auv_cosim.design.loops import FREQUENCIES, plant_response
    from auv_cosim.vehicle.planes import diving_matrices, steering_matrices

    for a, b in (steering_matrices(2.0), diving_matrices(2.0), diving_matrices(1.5)):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        for w in (FREQUENCIES, np.geomspace(0.1, 0.2, 1001), np.array([0.3])):
            matrices = 1j * w[:, None, None] * np.eye(b.size) - a
            direct = np.linalg.solve(matrices, np.broadcast_to(b, (w.size, b.size))[..., None])[..., 0]
            for _ in range(2):
                kept = plant_response(a, b, w)
                assert kept.tobytes() == direct.tobytes()
            with pytest.raises(ValueError):
                kept[0, 0] = 0.0


def test_a_kept_l1_norm_is_the_computation_bit_for_bit_and_of_its_own_polynomials():
    from auv_cosim.design import bounds

    # 1 / (s + a) has h(t) = e^(-a t): ||h||_1 = 1 / a, to the trapezoid rule's error
    norms = [bounds.l1_norm(np.array([1.0]), np.array([1.0, rate])) for rate in (0.5, 2.0, 0.5)]
    assert norms[0] == norms[2] == bounds._l1_norm(np.array([1.0]), np.array([1.0, 0.5]))
    assert norms[0] == pytest.approx(2.0, rel=1e-5) and norms[1] == pytest.approx(0.5, rel=1e-5)


def test_a_freed_instances_fmpy_handle_serves_the_next_instance_of_the_same_fmu(native_fmu_dir, monkeypatch):
    from auv_cosim.master import simulate, slaves

    created = []

    class FMU2Counted(slaves.FMU2Slave):  # fmpy picks the FMI functions by the class name's "FMU2"
        def __init__(self, **kwargs):
            created.append(kwargs["modelIdentifier"])
            super().__init__(**kwargs)

    monkeypatch.setattr(slaves, "FMU2Slave", FMU2Counted)
    monkeypatch.setattr(slaves, "_IDLE_HANDLES", slaves.collections.OrderedDict())
    path = native_fmu_dir / "auv-fast2-mixed.ssp"  # the plant, the current, the reference, UDE and STA
    first = simulate(path, stop_time=0.05)
    assert len(created) == 5
    second = simulate(path, stop_time=0.05)
    assert len(created) == 5 and first.tobytes() == second.tobytes()  # no new handle, the same numbers
    monkeypatch.setattr(slaves, "KEPT_HANDLES", 1)  # only the last FMU's handles are kept
    simulate(path, stop_time=0.05)
    assert len(slaves._IDLE_HANDLES) == 1
    simulate(path, stop_time=0.05)
    assert len(created) == 5 + 4  # the kept FMU's instance found its handle, the four others did not
