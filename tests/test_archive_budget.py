"""The unpacking budget of an opened archive: the bytes really produced, counted across every FMU and every
file read from it, bounded by 100 times the archive's size on disk (at least 8 MiB, at most 1 GiB), whatever
its ZIP directory declares; and the reader's bounds on what a system file can make it hold."""
import io
import os
import re
import struct
import zipfile
from pathlib import Path

import pytest

from auv_cosim import cli
from auv_cosim.ssp_format import archive as archive_module
from auv_cosim.ssp_format import reader
from auv_cosim.ssp_format.archive import (MAX_RATIO, MAX_UNPACKED, RATIO_FROM, ExtractionBudget, budget_of, extract_fmu,
                                   fmu_model_description, open_archive)
from auv_cosim.ssp_format.reader import SspError, read_ssp
from tests.test_hostile_files import BASE, CENTRAL, FMU, MiB, SSD, refused, rewrite, ssd_text

SMALL_PAYLOAD = 7 * MiB + MiB // 2  # under the 8 MiB from which the declared ratio is checked: each FMU passes
SMALL_FMUS = 12
ROOT_OPEN = ('<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription '
             'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
             'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
             'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
             'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="many">')
EXPERIMENT = ('<ssd:DefaultExperiment startTime="0.0" stopTime="0.01"><ssd:Annotations>'
              '<ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
              '<osp:FixedStepAlgorithm baseStepSize="0.001"/></osp:Algorithm></ssc:Annotation>'
              '</ssd:Annotations></ssd:DefaultExperiment>')


def zeros_entry(archive, name, size):
    with archive.open(name, "w") as out:
        for _ in range(size // MiB):
            out.write(bytes(MiB))
        out.write(bytes(size % MiB))


def small_fmu(fmu_dir):
    """An FMU of a few KiB that fmpy reads and the checks accept (UdeSmc's description, a placeholder binary)
    and that unpacks to SMALL_PAYLOAD more: under every declared-size limit on its own."""
    with zipfile.ZipFile(fmu_dir / "UdeSmc.fmu") as real:
        description = real.read("modelDescription.xml")
    data = io.BytesIO()
    with zipfile.ZipFile(data, "w", zipfile.ZIP_DEFLATED) as fmu:
        fmu.writestr("modelDescription.xml", description)
        fmu.writestr("binaries/linux64/UdeSmc.so", b"not loaded: the budget stops the run before")
        zeros_entry(fmu, "resources/zeros.bin", SMALL_PAYLOAD)
    return data.getvalue()


def many_small_fmus(fmu_dir, path):
    """An .ssp of SMALL_FMUS components, each its own small FMU: about 150 KiB unpacking to 90 MiB."""
    fmu = small_fmu(fmu_dir)
    components = "".join(f'<ssd:Component name="c{i}" source="resources/F{i}.fmu"/>' for i in range(SMALL_FMUS))
    text = f'{ROOT_OPEN}<ssd:System name="many"><ssd:Elements>{components}</ssd:Elements></ssd:System>' \
           f'{EXPERIMENT}</ssd:SystemStructureDescription>'
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as ssp:
        ssp.writestr(SSD, text)
        for i in range(SMALL_FMUS):
            ssp.writestr(f"resources/F{i}.fmu", fmu)
    return path


def bytes_under(folder):
    return sum(p.stat().st_size for p in Path(folder).rglob("*") if p.is_file())


def test_the_budget_is_100_times_the_size_on_disk_within_8_mib_and_1_gib():
    assert ExtractionBudget("a", 1000).limit == RATIO_FROM  # a small archive may still unpack 8 MiB
    assert ExtractionBudget("a", 3 * MiB).limit == MAX_RATIO * 3 * MiB
    assert ExtractionBudget("a", 40 * MiB).limit == MAX_UNPACKED


def test_many_small_fmus_pass_each_limit_but_not_the_archives_budget(fmu_dir, tmp_path):
    """Each FMU declares 7.5 MiB, below the 8 MiB from which ratios are checked; twelve of them from one opened
    archive, as the master extracts them, stop at its budget, and no more than the budget is written."""
    path = many_small_fmus(fmu_dir, tmp_path / "many.ssp")
    packed = path.stat().st_size
    assert packed < 300 * 1024 and SMALL_FMUS * SMALL_PAYLOAD > max(RATIO_FROM, MAX_RATIO * packed)
    run = tmp_path / "run"
    run.mkdir()
    with open_archive(path, "many.ssp") as archive:
        with pytest.raises(SspError) as error:
            for i in range(SMALL_FMUS):
                extract_fmu(archive, f"resources/F{i}.fmu", run / f"fmu{i}", "many.ssp")
        budget = budget_of(archive, "many.ssp")
    message = str(error.value)
    assert message.startswith("many.ssp: resources/F")
    assert ": entry 'resources/zeros.bin': unpacking stopped at" in message
    assert f"past the budget of many.ssp: {archive_module._size(budget.limit)} (100 times its" in message
    assert budget.limit == max(RATIO_FROM, MAX_RATIO * packed) and budget.used <= budget.limit
    assert bytes_under(run) <= budget.limit  # the chunk that would pass the budget is not written


def test_many_small_fmus_through_the_command_line_exit_2(fmu_dir, tmp_path, capsys):
    path = many_small_fmus(fmu_dir, tmp_path / "many.ssp")
    out = tmp_path / "results" / "many.csv"
    assert cli.main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("auv-cosim run: many.ssp: resources/F") and "past the budget of many.ssp" in err
    assert err.count("\n") == 1 and not out.parent.exists()


def patch_central_sizes(data, name, compressed):
    """data (a ZIP) with the central-directory compressed size of entry name set to compressed."""
    data = bytearray(data)
    start = struct.unpack_from("<I", data, len(data) - 6)[0]
    while data[start + 46:start + 46 + struct.unpack_from("<H", data, start + 28)[0]] != name.encode():
        assert data[start:start + 4] == CENTRAL
        start += 46 + sum(struct.unpack_from("<HHH", data, start + 28))
    struct.pack_into("<I", data, start + 20, compressed)
    return bytes(data)


def lying_fmu(fmu_dir, tmp_path):
    """UdeSmc.fmu with 200 MiB of zeros (200 KiB deflated) whose directory declares 2.5 MiB packed, so every
    declared ratio stays under 100; 3 MiB of stored zeros follow it, so that zipfile's reads past the real
    data find bytes, and the outer deflate packs them to nothing."""
    fmu = tmp_path / "UdeSmc.fmu"
    rewrite(fmu_dir / "UdeSmc.fmu", fmu)
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as archive:
        zeros_entry(archive, "resources/zeros.bin", 200 * MiB)
        archive.writestr(zipfile.ZipInfo("resources/pad.bin"), bytes(3 * MiB))  # stored
    return patch_central_sizes(fmu.read_bytes(), "resources/zeros.bin", 5 * MiB // 2)


def test_lying_compressed_sizes_are_caught_by_the_count(fmu_dir, tmp_path):
    data = lying_fmu(fmu_dir, tmp_path)
    with zipfile.ZipFile(io.BytesIO(data)) as fmu:
        declared = fmu.getinfo("resources/zeros.bin")
        assert declared.file_size == 200 * MiB and declared.file_size <= MAX_RATIO * declared.compress_size
        assert sum(i.file_size for i in fmu.infolist()) < MAX_RATIO * sum(i.compress_size for i in fmu.infolist())
    ssp = rewrite(fmu_dir / BASE, tmp_path / "lying.ssp", {FMU: data})
    packed = ssp.stat().st_size
    assert 200 * MiB > MAX_RATIO * packed  # what the entry really unpacks to passes the archive's budget
    run = tmp_path / "run"
    run.mkdir()
    with zipfile.ZipFile(ssp) as archive:
        message = refused(lambda: extract_fmu(archive, FMU, run / "fmu0", "lying.ssp"),
                          f"lying.ssp: {FMU}: entry 'resources/zeros.bin': unpacking stopped at",
                          "past the budget of lying.ssp")
        assert budget_of(archive, "lying.ssp").used <= MAX_RATIO * packed
    assert "100 times its" in message and list(run.iterdir()) == []


def test_our_archives_unpack_to_less_than_6_times_their_size(fmu_dir, tmp_path):
    """The reader's pass (every FMU's description) and the master's extraction, each from its own opened archive
    (measured on the 46 systems: 5.16 to 5.31 times, far inside the budget of 100)."""
    for name in ("benchmark-fast-ude", "auv-fast2-mixed", "npsauv-beam-mixed"):
        path = fmu_dir / f"{name}.ssp"
        sources = sorted({c.source for c in read_ssp(path).components})
        used = 0
        with open_archive(path, path.name) as archive:
            for source in sources:
                fmu_model_description(archive, source, path.name)
            used += budget_of(archive, path.name).used
        with open_archive(path, path.name) as archive:
            for i, source in enumerate(sources):
                extract_fmu(archive, source, tmp_path / name / f"fmu{i}", path.name)
            used += budget_of(archive, path.name).used
        assert used < 6 * path.stat().st_size, (name, used / path.stat().st_size)


def test_an_xml_file_is_counted_too(fmu_dir, tmp_path):
    """The SSD read from the archive counts against its budget (here a budget smaller than the SSD)."""
    path = fmu_dir / BASE
    with open_archive(path, BASE) as archive:
        budget = budget_of(archive, BASE)
        budget.limit = 1000
        refused(lambda: archive_module.read_xml(archive, SSD, BASE),
                f"{BASE}: {SSD}: unpacking stopped at", f"past the budget of {BASE}")


# -- the reader's own bounds ---------------------------------------------------------------------------
def ssv(count):
    parameters = "".join(f'<ssv:Parameter name="p{i}"><ssv:Real value="{i}.5"/></ssv:Parameter>' for i in range(count))
    return ('<?xml version="1.0" encoding="UTF-8"?><ssv:ParameterSet '
            'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">'
            f'<ssv:Parameters>{parameters}</ssv:Parameters></ssv:ParameterSet>')


def bound_many_times(fmu_dir, tmp_path, values, times):
    """benchmark-fast-ude.ssp whose current binds resources/many.ssv (values parameters) times more times."""
    text = ssd_text(fmu_dir)
    bindings = '<ssd:ParameterBinding source="resources/many.ssv"/>' * times
    text = text.replace("<ssd:ParameterBinding>", bindings + "<ssd:ParameterBinding>", 1)
    return rewrite(fmu_dir / BASE, tmp_path / "bound.ssp", {SSD: text.encode()}, [("resources/many.ssv", ssv(values))])


def test_an_ssv_bound_many_times_is_parsed_once(fmu_dir, tmp_path, monkeypatch):
    path = bound_many_times(fmu_dir, tmp_path, 50, 200)
    parsed = []
    original = reader._parse
    monkeypatch.setattr(reader, "_parse", lambda archive, name, *rest: parsed.append(name) or original(
        archive, name, *rest))
    current = read_ssp(path).component("current")
    assert parsed.count("resources/many.ssv") == 1
    from_file = [p for p in current.parameters if p.origin == "resources/many.ssv"]
    assert len(from_file) == 200 * 50
    assert [(p.name, p.value) for p in from_file[:50]] == [(f"p{i}", i + 0.5) for i in range(50)]


def test_too_many_bound_values_are_refused_with_the_numbers(fmu_dir, tmp_path):
    values = 1000
    times = reader.MAX_PARAMETERS // values + 1
    path = bound_many_times(fmu_dir, tmp_path, values, times)
    refused(lambda: read_ssp(path), f"bound.ssp: component 'current': more than {reader.MAX_PARAMETERS} "
                                    f"parameter values bound ({values * times} so far)")


@pytest.mark.parametrize("limit, words", [("MAX_COMPONENTS", "components"), ("MAX_CONNECTIONS", "connections"),
                                          ("MAX_CONNECTORS", "connectors")])
def test_structures_beyond_the_limits_are_refused_by_name(fmu_dir, monkeypatch, limit, words):
    structure = read_ssp(fmu_dir / BASE)
    counts = {"components": len(structure.components), "connections": len(structure.connections),
              "connectors": sum(len(c.connectors) for c in structure.components)}
    monkeypatch.setattr(reader, limit, counts[words] - 1)
    refused(lambda: read_ssp(fmu_dir / BASE),
            f"{BASE}: {counts[words]} {words}, more than the {counts[words] - 1} allowed")


def test_inputs_connected_twice_are_listed_once(fmu_dir, tmp_path):
    text = ssd_text(fmu_dir)
    connection = re.search(r"<ssd:Connection [^>]*/>", text).group(0)
    text = text.replace(connection, connection * 1000, 1)
    path = rewrite(fmu_dir / BASE, tmp_path / "twice.ssp", {SSD: text.encode()})
    message = refused(lambda: read_ssp(path), "twice.ssp: inputs connected more than once: ")
    assert message.count(",") == 0  # one input, named once


def test_the_budget_counts_what_the_archive_holds_not_its_name(tmp_path):
    """A budget belongs to one opened archive object: a second opening starts from zero."""
    path = tmp_path / "a.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("x", os.urandom(10))
    with open_archive(path, "a.zip") as first, open_archive(path, "a.zip") as second:
        budget_of(first, "a.zip").spend(100, "a.zip: x")
        assert budget_of(first, "a.zip").used == 100 and budget_of(second, "a.zip").used == 0
