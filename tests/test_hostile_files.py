"""Malformed and hostile .ssp archives and FMUs: each is refused with a one-line error naming the file
and the problem, and nothing is written (outside the extraction folder, or at all)."""
import re
import shutil
import stat
import struct
import tempfile
import zipfile
from pathlib import Path

import pytest

from auv_cosim.ssp_format.archive import extract_fmu
from auv_cosim.ssp_format.reader import SspError, read_ssp

BASE = "benchmark-fast-ude.ssp"
FMU = "resources/UdeSmc.fmu"
SSD = "SystemStructure.ssd"
MiB = 2**20
XXE = '<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>'
LAUGHS = ('<!DOCTYPE lolz [<!ENTITY lol0 "lol">'  # &lol9; would expand to 10**9 "lol"
          + "".join(f'<!ENTITY lol{i} "{("&lol%d;" % (i - 1)) * 10}">' for i in range(1, 10)) + "]>")
DOCTYPE_REFUSED = "has a document type declaration (<!DOCTYPE ...>); DTDs and entities are not allowed"
AMPLIFICATION_REFUSED = "is not well-formed XML: Maximum entity amplification factor exceeded"  # libxml2 >= 2.11
# central directory file header (APPNOTE 4.3.12): signature, fields patched by (offset, format), then the
# name, extra field and comment lengths at 28 and the name at 46
CENTRAL = b"PK\x01\x02"
FLAGS, METHOD, UNPACKED_SIZE = (8, "<H"), (10, "<H"), (24, "<I")


def rewrite(source, target, replace=None, add=(), compression=zipfile.ZIP_DEFLATED, drop=()):
    """Copy the ZIP source to target with entries replaced ({name: bytes}), dropped, and others appended.

    add: [(ZipInfo or name, bytes)], written after the copied entries.
    """
    replace = replace or {}
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w", compression) as new:
        for info in old.infolist():
            if info.filename not in drop:
                new.writestr(info.filename, replace.get(info.filename, old.read(info)))
        for entry, data in add:
            new.writestr(entry, data)
    return target


def patch_central(path, name, field, value):
    """Overwrite one field of the central directory record of entry name (the local header keeps the truth)."""
    data = bytearray(path.read_bytes())
    start = struct.unpack_from("<I", data, len(data) - 6)[0]  # from the end record (no archive comment)
    while True:
        assert data[start:start + 4] == CENTRAL, name
        lengths = struct.unpack_from("<HHH", data, start + 28)
        if data[start + 46:start + 46 + lengths[0]] == name.encode():
            break
        start += 46 + sum(lengths)
    struct.pack_into(field[1], data, start + field[0], value)
    path.write_bytes(bytes(data))
    return path


def link(name, pointing_to):
    info = zipfile.ZipInfo(name)
    info.create_system = 3  # Unix
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, pointing_to.encode()


def with_mode(name, mode):
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = mode << 16
    return info, b""


def zeros(archive, name, size):
    """Append a deflated run of size zero bytes: it packs about 1000 times smaller."""
    with archive.open(name, "w") as out:
        for _ in range(size // MiB):
            out.write(bytes(MiB))


def refused(call, *words):
    """The one-line SspError message of call(); every word must appear in it (a tuple: one of its words)."""
    with pytest.raises(SspError) as error:
        call()
    message = str(error.value)
    assert "\n" not in message
    for word in words:
        assert any(choice in message for choice in (word if isinstance(word, tuple) else (word,))), (word, message)
    return message


def entities_refused(what):
    """A document with entities is refused for its DOCTYPE, or by libxml2 while it reads the DTD."""
    return f"{what} {DOCTYPE_REFUSED}", f"{what} {AMPLIFICATION_REFUSED}"


def ssd_text(fmu_dir):
    with zipfile.ZipFile(fmu_dir / BASE) as archive:
        return archive.read(SSD).decode()


def with_doctype(text, doctype, entity):
    """text (an XML document with a declaration) with doctype after the declaration and entity after the root tag."""
    declaration, _, rest = text.partition("?>")
    root_tag, _, body = rest.partition(">")
    return f"{declaration}?>{doctype}{root_tag}>{entity}{body}"


# -- the outer .ssp (read_ssp) -----------------------------------------------------------------------
LEAVING = [("/tmp/evil.txt", "absolute path"), ("C:/evil.txt", "drive letter"),
           ("resources\\..\\..\\evil.txt", "backslash"), ("resources/../../evil.txt", "'..' component")]


@pytest.mark.parametrize("name, reason", LEAVING, ids=[reason for _, reason in LEAVING])
def test_ssp_entry_leaving_the_folder(fmu_dir, tmp_path, name, reason):
    path = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", add=[(zipfile.ZipInfo(name), b"owned")])
    refused(lambda: read_ssp(path), f"bad.ssp: entry {name!r} would leave the extraction folder ({reason})")


def test_ssp_symbolic_link(fmu_dir, tmp_path):
    path = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", add=[link("resources/passwd", "/etc/passwd")])
    refused(lambda: read_ssp(path), "bad.ssp: entry 'resources/passwd' is a symbolic link")


def test_ssp_device_entry(fmu_dir, tmp_path):
    path = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", add=[with_mode("resources/fifo", stat.S_IFIFO | 0o644)])
    refused(lambda: read_ssp(path), "bad.ssp: entry 'resources/fifo' is not a plain file or folder (mode 0o10644)")


def test_ssp_second_ssd(fmu_dir, tmp_path):
    other = ssd_text(fmu_dir).replace('stopTime="40.0"', 'stopTime="1.0"')
    with pytest.warns(UserWarning, match="Duplicate name"):
        path = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", add=[(SSD, other.encode())])
    refused(lambda: read_ssp(path), "bad.ssp: entry 'SystemStructure.ssd' appears twice")


@pytest.mark.parametrize("field, value, problem", [
    (FLAGS, 0x1, "entry 'SystemStructure.ssd' is encrypted"),
    (METHOD, 9, "entry 'SystemStructure.ssd' uses compression method 9, which cannot be read"),  # Deflate64
], ids=["encrypted", "deflate64"])
def test_ssp_unreadable_entry(fmu_dir, tmp_path, field, value, problem):
    path = patch_central(Path(shutil.copy(fmu_dir / BASE, tmp_path / "bad.ssp")), SSD, field, value)
    refused(lambda: read_ssp(path), f"bad.ssp: {problem}")


def test_ssp_zip_bomb(fmu_dir, tmp_path):
    path = shutil.copy(fmu_dir / BASE, tmp_path / "bomb.ssp")
    with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as archive:
        zeros(archive, "resources/zeros.bin", 200 * MiB)
    refused(lambda: read_ssp(path), "bomb.ssp: unpacks to 200.", "more than 100 times its packed size (a ZIP bomb?)")


def test_ssp_declaring_a_huge_entry(fmu_dir, tmp_path):
    path = rewrite(fmu_dir / BASE, tmp_path / "huge.ssp", add=[("resources/table.bin", b"\x01" * 1000)])
    patch_central(path, "resources/table.bin", UNPACKED_SIZE, 2**31)
    refused(lambda: read_ssp(path), "huge.ssp: unpacks to 2.0 GiB, more than the 1.0 GiB allowed")


def test_ssp_oversized_ssd(fmu_dir, tmp_path):
    text = ssd_text(fmu_dir)
    padding = 17 * MiB - len(text.encode()) - len("<!---->")
    big = text.replace("<ssd:System ", f"<!--{'x' * padding}--><ssd:System ", 1).encode()
    assert len(big) == 17 * MiB
    path = rewrite(fmu_dir / BASE, tmp_path / "big.ssp", {SSD: big}, compression=zipfile.ZIP_STORED)
    refused(lambda: read_ssp(path), "big.ssp: SystemStructure.ssd is 17.0 MiB, more than the 16.0 MiB allowed")


def test_ssp_corrupt_ssd(fmu_dir, tmp_path):
    path = rewrite(fmu_dir / BASE, tmp_path / "crc.ssp", compression=zipfile.ZIP_STORED)
    data = path.read_bytes()
    path.write_bytes(data.replace(b'stopTime="40.0"', b'stopTime="90.0"', 1))  # the stored SSD, not its CRC
    refused(lambda: read_ssp(path), "crc.ssp: SystemStructure.ssd cannot be read: Bad CRC-32")


def test_ssp_corrupt_directory(fmu_dir, tmp_path):
    end_record = (fmu_dir / BASE).read_bytes()[-22:]  # the end of central directory record, no comment
    path = tmp_path / "bad.ssp"
    path.write_bytes(b"junk" * 100 + end_record)
    assert zipfile.is_zipfile(path)
    refused(lambda: read_ssp(path), "bad.ssp: corrupt ZIP file (")


def test_ssp_invalid_xml(fmu_dir, tmp_path):
    path = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", {SSD: ssd_text(fmu_dir)[:-40].encode()})
    refused(lambda: read_ssp(path), "bad.ssp: SystemStructure.ssd is not well-formed XML:")


@pytest.mark.parametrize("doctype, entity", [(XXE, "&e;"), (LAUGHS, "&lol9;")], ids=["xxe", "billion laughs"])
def test_ssd_with_entities(fmu_dir, tmp_path, doctype, entity):
    hostile = with_doctype(ssd_text(fmu_dir), doctype, entity).encode()
    path = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", {SSD: hostile})
    message = refused(lambda: read_ssp(path), entities_refused("bad.ssp: SystemStructure.ssd"))
    assert "root:" not in message and "lollol" not in message


def test_ssv_with_entities(fmu_dir, tmp_path):
    """An external parameter set is parsed with the same care; first a benign one proves the binding is read."""
    text = re.sub(r"<ssd:ParameterBinding>.*?</ssd:ParameterBinding>",  # the first is the current's
                  '<ssd:ParameterBinding source="resources/current.ssv"/>', ssd_text(fmu_dir), count=1, flags=re.S)
    ssv = ('<?xml version="1.0" encoding="UTF-8"?><ssv:ParameterSet '
           'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">'
           '<ssv:Parameters><ssv:Parameter name="bias_y"><ssv:Real value="0.125"/></ssv:Parameter>'
           '</ssv:Parameters></ssv:ParameterSet>')
    good = rewrite(fmu_dir / BASE, tmp_path / "good.ssp", {SSD: text.encode()}, [("resources/current.ssv", ssv)])
    current = read_ssp(good).component("current")
    assert [(p.name, p.value, p.origin) for p in current.parameters] == [("bias_y", 0.125, "resources/current.ssv")]
    bad = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", {SSD: text.encode()},
                  [("resources/current.ssv", with_doctype(ssv, XXE, "&e;"))])
    refused(lambda: read_ssp(bad), f"bad.ssp: resources/current.ssv {DOCTYPE_REFUSED}")


# -- an FMU inside the .ssp (extract_fmu) ------------------------------------------------------------
def fmu_in_ssp(fmu_dir, tmp_path, replace=None, add=(), compression=zipfile.ZIP_DEFLATED, drop=()):
    """bad.ssp holding, at FMU, the UdeSmc FMU rewritten as asked; both archives use compression."""
    fmu = rewrite(fmu_dir / "UdeSmc.fmu", tmp_path / "UdeSmc.fmu", replace, add, compression, drop)
    return rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", {FMU: fmu.read_bytes()}, compression=compression)


def extraction_refused(ssp, tmp_path, *words, member=FMU):
    """Message of extract_fmu refusing member of ssp; the run folder stays empty and no sentinel appears."""
    run = tmp_path / "run"
    run.mkdir()
    with zipfile.ZipFile(ssp) as archive:
        message = refused(lambda: extract_fmu(archive, member, run / "fmu0", "bad.ssp"), *words)
    assert list(run.iterdir()) == []
    assert not (tmp_path / "sentinel.txt").exists()
    return message


def test_fmu_extracts_every_entry_unchanged(fmu_dir, tmp_path):
    with zipfile.ZipFile(fmu_dir / BASE) as archive:
        target = extract_fmu(archive, FMU, tmp_path / "run" / "fmu0", BASE)
    with zipfile.ZipFile(fmu_dir / "UdeSmc.fmu") as fmu:
        files = [info for info in fmu.infolist() if not info.is_dir()]
        assert sorted(p.relative_to(target).as_posix() for p in target.rglob("*") if p.is_file()) == sorted(
            info.filename for info in files)
        for info in files:
            assert (target / info.filename).read_bytes() == fmu.read(info)


FMU_LEAVING = [("../../sentinel.txt", "'..' component"), ("..\\..\\sentinel.txt", "backslash"),
               ("C:/sentinel.txt", "drive letter"), ("{tmp}/sentinel.txt", "absolute path")]


@pytest.mark.parametrize("name, reason", FMU_LEAVING, ids=[reason for _, reason in FMU_LEAVING])
def test_fmu_entry_leaving_the_folder(fmu_dir, tmp_path, name, reason):
    name = name.format(tmp=tmp_path)
    ssp = fmu_in_ssp(fmu_dir, tmp_path, add=[(zipfile.ZipInfo(name), b"owned")])
    extraction_refused(ssp, tmp_path, f"bad.ssp: {FMU}: entry {name!r} would leave the extraction folder ({reason})")


def test_fmu_symbolic_link_then_file_through_it(fmu_dir, tmp_path):
    ssp = fmu_in_ssp(fmu_dir, tmp_path, add=[link("resources/out", str(tmp_path)),
                                             (zipfile.ZipInfo("resources/out/sentinel.txt"), b"owned")])
    extraction_refused(ssp, tmp_path, f"bad.ssp: {FMU}: entry 'resources/out' is a symbolic link")


def test_fmu_zip_bomb(fmu_dir, tmp_path):
    fmu = shutil.copy(fmu_dir / "UdeSmc.fmu", tmp_path / "UdeSmc.fmu")
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as archive:
        zeros(archive, "resources/zeros.bin", 200 * MiB)
    ssp = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", {FMU: fmu.read_bytes()})
    extraction_refused(ssp, tmp_path, f"bad.ssp: {FMU}: unpacks to 200.", "more than 100 times its packed size")


def test_fmu_declared_larger_than_allowed(fmu_dir, tmp_path):
    ssp = patch_central(Path(shutil.copy(fmu_dir / BASE, tmp_path / "bad.ssp")), FMU, UNPACKED_SIZE, 2**31 + 2**30)
    extraction_refused(ssp, tmp_path, f"bad.ssp: {FMU}: unpacks to 3.0 GiB, more than the 1.0 GiB allowed")


@pytest.mark.parametrize("doctype, entity", [(XXE, "&e;"), (LAUGHS, "&lol9;")], ids=["xxe", "billion laughs"])
def test_fmu_model_description_with_entities(fmu_dir, tmp_path, doctype, entity):
    with zipfile.ZipFile(fmu_dir / "UdeSmc.fmu") as fmu:
        text = fmu.read("modelDescription.xml").decode()
    ssp = fmu_in_ssp(fmu_dir, tmp_path, {"modelDescription.xml": with_doctype(text, doctype, entity).encode()})
    extraction_refused(ssp, tmp_path, entities_refused(f"bad.ssp: {FMU}: modelDescription.xml"))


def test_fmu_model_description_without_root_in_its_first_16_mib(fmu_dir, tmp_path):
    comments = ("<!--" + "x" * (MiB - 7) + "-->") * 17
    ssp = fmu_in_ssp(fmu_dir, tmp_path, {"modelDescription.xml": f"<?xml version='1.0'?>{comments}<a/>".encode()},
                     compression=zipfile.ZIP_STORED)
    extraction_refused(ssp, tmp_path, f"bad.ssp: {FMU}: modelDescription.xml has no root element in its first 16.0 MiB")


def test_fmu_model_description_not_xml(fmu_dir, tmp_path):
    ssp = fmu_in_ssp(fmu_dir, tmp_path, {"modelDescription.xml": b"\x7fELF not xml"})
    extraction_refused(ssp, tmp_path, f"bad.ssp: {FMU}: modelDescription.xml is not well-formed XML:")


def test_fmu_without_model_description(fmu_dir, tmp_path):
    ssp = fmu_in_ssp(fmu_dir, tmp_path, drop=["modelDescription.xml"])
    extraction_refused(ssp, tmp_path, f"bad.ssp: {FMU} has no modelDescription.xml")


def test_fmu_not_a_zip(fmu_dir, tmp_path):
    ssp = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", {FMU: b"MZ not a zip"})
    extraction_refused(ssp, tmp_path, f"bad.ssp: {FMU} is not an FMU (not a ZIP file)")


def test_fmu_missing(fmu_dir, tmp_path):
    extraction_refused(fmu_dir / BASE, tmp_path, "bad.ssp: resources/Nope.fmu: no such entry in the archive",
                       member="resources/Nope.fmu")


def test_fmu_corrupt_last_entry_leaves_nothing(fmu_dir, tmp_path):
    """The damage is found only after the other entries were written: they are removed again."""
    payload = b"intact payload " * 100
    fmu = rewrite(fmu_dir / "UdeSmc.fmu", tmp_path / "UdeSmc.fmu", add=[("resources/zz.bin", payload)],
                  compression=zipfile.ZIP_STORED)
    data = fmu.read_bytes()
    ssp = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", {FMU: data.replace(payload, b"broken" + payload[6:])})
    extraction_refused(ssp, tmp_path, f"bad.ssp: {FMU}: entry 'resources/zz.bin' cannot be extracted: Bad CRC-32")


# -- through the master and the command line -------------------------------------------------------
@pytest.mark.parametrize("hostile", ["fmu entry leaving", "ssd with entities"])
def test_the_command_line_refuses_a_hostile_archive_with_exit_2_and_writes_nothing(fmu_dir, tmp_path, capsys,
                                                                                   hostile):
    from auv_cosim import cli

    sentinel = Path(tempfile.gettempdir()) / f"sentinel-{tmp_path.name}.txt"  # where the master's fmu0/../.. is
    if hostile == "fmu entry leaving":
        ssp = fmu_in_ssp(fmu_dir, tmp_path, add=[(zipfile.ZipInfo(f"../../{sentinel.name}"), b"owned")])
        words = f"bad.ssp: {FMU}: entry '../../{sentinel.name}' would leave the extraction folder ('..' component)"
    else:
        with zipfile.ZipFile(fmu_dir / BASE) as archive:
            text = archive.read(SSD).decode()
        ssp = rewrite(fmu_dir / BASE, tmp_path / "bad.ssp", {SSD: with_doctype(text, XXE, "&e;").encode()})
        words = f"bad.ssp: {SSD} {DOCTYPE_REFUSED}"
    out = tmp_path / "results" / "bad.csv"
    assert cli.main(["run", str(ssp), "--out", str(out), "--plot", str(tmp_path / "bad.png")]) == 2
    err = capsys.readouterr().err
    assert err == f"auv-cosim run: {words}\n"
    assert not out.parent.exists() and not (tmp_path / "bad.png").exists()
    assert not sentinel.exists()


@pytest.mark.parametrize("identifier", ["../../../../lib/x86_64-linux-gnu/libz", "/usr/lib/x86_64-linux-gnu/libz",
                                        "..", "sub/UdeSmc"])
def test_a_model_identifier_that_leaves_the_fmu_is_refused(fmu_dir, tmp_path, capsys, identifier):
    """The binary is binaries/linux64/<modelIdentifier>.so: a '..' or a path would load a library from elsewhere
    (libz.so.1 was loaded); the run is refused with exit 2 before anything is loaded or written."""
    from auv_cosim import cli

    with zipfile.ZipFile(fmu_dir / "UdeSmc.fmu") as fmu:
        text = fmu.read("modelDescription.xml").decode()
    assert 'modelIdentifier="UdeSmc"' in text
    ssp = fmu_in_ssp(fmu_dir, tmp_path, {"modelDescription.xml": text.replace(
        'modelIdentifier="UdeSmc"', f'modelIdentifier="{identifier}"').encode()})
    out = tmp_path / "results" / "bad.csv"
    assert cli.main(["run", str(ssp), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"modelIdentifier {identifier!r} is not a plain file name" in err and err.count("\n") == 1
    assert not out.parent.exists()


def _model_description(fmu_dir):
    with zipfile.ZipFile(fmu_dir / "UdeSmc.fmu") as fmu:
        return fmu.read("modelDescription.xml").decode()


@pytest.mark.parametrize("damage, words", [
    (lambda md: {"modelDescription.xml": md[:len(md) // 2].encode()},
     "modelDescription.xml is not a model description fmpy can read"),
    (lambda md: {"modelDescription.xml": md.replace('valueReference="0"', 'valueReference="abc"', 1).encode()},
     "modelDescription.xml is not a model description fmpy can read"),
    (lambda md: {"modelDescription.xml": re.sub(r"<Real [^>]*/>", "", md, count=1).encode()},
     "modelDescription.xml is not a model description fmpy can read"),  # a variable without a type
    (lambda md: {"modelDescription.xml": re.sub(r' guid="[^"]*"', "", md, count=1).encode()},
     "modelDescription.xml has no guid"),
    ("drop binary", "has no binary for this platform (binaries/linux64/UdeSmc.so)"),
], ids=["truncated", "value reference not a number", "variable without a type", "no guid", "no binary"])
def test_a_malformed_fmu_is_refused_as_a_malformed_system_file(fmu_dir, tmp_path, capsys, damage, words):
    """Exit 2, one line naming the archive and the FMU, and no results folder left behind."""
    from auv_cosim import cli

    md = _model_description(fmu_dir)
    if damage == "drop binary":
        ssp = fmu_in_ssp(fmu_dir, tmp_path, drop=["binaries/linux64/UdeSmc.so"])
    else:
        ssp = fmu_in_ssp(fmu_dir, tmp_path, damage(md))
    out = tmp_path / "results" / "bad.csv"
    assert cli.main(["run", str(ssp), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"auv-cosim run: bad.ssp: {FMU}") and words in err and err.count("\n") == 1, err
    assert not out.parent.exists()
