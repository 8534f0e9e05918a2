"""Safe reading of the ZIP archives of a system (.ssp, and the .fmu files inside) and of their XML.

Before anything is read from an archive every entry is checked: its path must stay inside
the extraction folder (no absolute path, drive letter, backslash or '..' component), it must
be a plain file or folder (no symbolic link or device), appear once, not be encrypted and use
a compression method zipfile reads; declared sizes above MAX_UNPACKED, or above MAX_RATIO
times the declared packed size for archives unpacking to more than RATIO_FROM, are refused
up front.

Declared sizes can lie, and many small FMUs can each stay within them, so the bound that holds
is a count: every byte unpacked from one opened archive (each FMU copied out of it, every file
of every FMU extracted, every SSD, SSV and model description read from it) is counted as it is
produced, in chunks of CHUNK bytes, against one ExtractionBudget per opened archive:
MAX_RATIO times the archive's size on disk, at least RATIO_FROM, at most MAX_UNPACKED. The
chunk that would pass the budget is not written. Our own archives unpack, in a run, to 5.2 to 5.3
times their size (measured on the 46 systems: the reader's pass, which copies out every FMU and
reads its model description, 1.1 to 1.2 times; the master's extraction 4.1); an FMU unpacks at a
ratio of at most 3.1, a whole .ssp at 1.05, and their largest XML file is 30 KiB.

XML is parsed without DTD loading, entity substitution or network access, and a document
with a DOCTYPE is refused outright: SSP and FMI files have none, and a DTD is how external
entities and entity expansion ("billion laughs") get in.  Every error is an SspError whose
one-line message names the archive, the entry and the problem.
"""
import functools
import hashlib
import io
import lzma
import os
import pickle
import re
import shutil
import stat
import tempfile
import weakref
import zipfile
import zlib
from contextlib import contextmanager
from pathlib import Path

from lxml import etree

from auv_cosim.ssp_format.fmi_versions import binary_platform, in_fmi2_terms

MiB = 2**20
MAX_UNPACKED = 1024 * MiB  # bytes [B]: the most one opened archive may unpack in total (declared or counted)
MAX_RATIO = 100  # unpacked bytes per packed byte, 1 to inf: the most an archive may unpack ...
RATIO_FROM = 8 * MiB  # bytes [B]: ... once it unpacks to more than this
MAX_XML = 16 * MiB  # bytes [B]: an SSD, SSV or modelDescription.xml read into memory
MODEL_DESCRIPTION = "modelDescription.xml"
KEPT_DESCRIPTIONS = 64  # parsed model descriptions a process keeps (parsed_model_description), 0 to inf
KEPT_DESCRIPTION_SIZE = 1 * MiB  # bytes [B]: larger ones are parsed at every read (ours: 13 to 47 KiB)
# The binary is binaries/<platform>/<modelIdentifier>.so: no separator, no "..", nothing but a plain name
MODEL_IDENTIFIER = re.compile(r"(?!\.\.?$)[A-Za-z0-9_.-]+")
SAFE_XML = dict(resolve_entities=False, no_network=True, load_dtd=False)
READABLE_METHODS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED, zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA)
ENCRYPTED_FLAG = 0x1
CHUNK = 64 * 1024  # bytes [B] unpacked and counted at a time
_DRIVE = re.compile(r"[A-Za-z]:")
_UNREADABLE = (zipfile.BadZipFile, zlib.error, lzma.LZMAError, EOFError, OSError)
_UNITS = ((2**30, "GiB"), (2**20, "MiB"), (2**10, "KiB"))


class SspError(ValueError):
    """A malformed, hostile or unsupported system; the message names the offending file and part."""


class ExtractionBudget:
    """The bytes one opened archive may unpack, counted as they are produced (not as the archive declares).

    limit: MAX_RATIO times the archive's size on disk, at least RATIO_FROM, at most MAX_UNPACKED.
    """

    def __init__(self, label, packed):
        self.label = label  # the archive, in messages
        self.packed = packed  # bytes [B] of the archive on disk, >= 0
        self.limit = min(MAX_UNPACKED, max(RATIO_FROM, MAX_RATIO * packed))  # bytes [B] it may unpack
        self.used = 0  # bytes [B] unpacked so far, 0 to limit

    def describe(self):
        return (f"the budget of {self.label}: {_size(self.limit)} ({MAX_RATIO} times its {_size(self.packed)} "
                f"on disk, at least {_size(RATIO_FROM)}, at most {_size(MAX_UNPACKED)})")

    def spend(self, count, what):
        """Count count more bytes unpacked for what; SspError, before they are used, if they pass the budget."""
        if self.used + count > self.limit:
            raise SspError(f"{what}: unpacking stopped at {_size(self.used + count)}, past {self.describe()}")
        self.used += count


_BUDGETS = weakref.WeakKeyDictionary()  # opened ZipFile -> its ExtractionBudget


def budget_of(archive, label):
    """The ExtractionBudget of an opened archive (one per ZipFile object, made on first use)."""
    budget = _BUDGETS.get(archive)
    if budget is None:
        budget = _BUDGETS[archive] = ExtractionBudget(label, _size_on_disk(archive))
    return budget


def _size_on_disk(archive):
    """Bytes of the file an opened ZipFile reads: its real size, whatever its directory declares."""
    stream = archive.fp
    position = stream.tell()
    size = stream.seek(0, os.SEEK_END)
    stream.seek(position)
    return size


def _copy_counted(stream, out, budget, what):
    """Copy stream to out in chunks, each counted against budget before it is written."""
    while chunk := stream.read(CHUNK):
        budget.spend(len(chunk), what)
        out.write(chunk)


def _size(count):
    for scale, unit in _UNITS:
        if count >= scale:
            return f"{count / scale:.1f} {unit}"
    return f"{count} B"


def _one_line(error):
    return " ".join(str(error).split())


def _entry_parts(info, what):
    """Path components of one entry below the extraction folder; SspError for a hostile entry."""
    name = info.filename
    components = name.split("/")
    for leaves, reason in ((name.startswith("/"), "absolute path"), (_DRIVE.match(name), "drive letter"),
                           ("\\" in name, "backslash"), (".." in components, "'..' component")):
        if leaves:
            raise SspError(f"{what}: entry {name!r} would leave the extraction folder ({reason})")
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise SspError(f"{what}: entry {name!r} is a symbolic link")
    if stat.S_IFMT(mode) not in (0, stat.S_IFREG, stat.S_IFDIR):
        raise SspError(f"{what}: entry {name!r} is not a plain file or folder (mode {mode:#o})")
    if info.flag_bits & ENCRYPTED_FLAG:
        raise SspError(f"{what}: entry {name!r} is encrypted")
    if info.compress_type not in READABLE_METHODS:
        raise SspError(f"{what}: entry {name!r} uses compression method {info.compress_type}, "
                       "which cannot be read")
    return tuple(part for part in components if part not in ("", "."))


def _check_sizes(unpacked, packed, what):
    if unpacked > MAX_UNPACKED:
        raise SspError(f"{what}: unpacks to {_size(unpacked)}, more than the {_size(MAX_UNPACKED)} allowed")
    if unpacked > RATIO_FROM and unpacked > MAX_RATIO * packed:
        raise SspError(f"{what}: unpacks to {_size(unpacked)} from {_size(packed)}, more than {MAX_RATIO} "
                       "times its packed size (a ZIP bomb?)")


def checked_entries(archive, what):
    """[(ZipInfo, path components)] of every entry of archive; SspError if the archive is hostile.

    what names the archive in messages, e.g. "bench.ssp" or "bench.ssp: resources/Plant.fmu".
    """
    entries, seen = [], set()
    for info in archive.infolist():
        parts = _entry_parts(info, what)
        path = "/".join(parts)
        if path in seen:
            raise SspError(f"{what}: entry {info.filename!r} appears twice")
        seen.add(path)
        entries.append((info, parts))
    _check_sizes(sum(info.file_size for info in archive.infolist()),
                 sum(info.compress_size for info in archive.infolist()), what)
    return entries


def open_archive(source, what):
    """zipfile.ZipFile of source (a path or a binary file); SspError if its directory cannot be read."""
    try:
        return zipfile.ZipFile(source)
    except (zipfile.BadZipFile, ValueError, OSError) as error:
        raise SspError(f"{what}: corrupt ZIP file ({_one_line(error)})") from None


def _refuse_doctype(element, what):
    docinfo = element.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None:
        raise SspError(f"{what} has a document type declaration (<!DOCTYPE ...>); "
                       "DTDs and entities are not allowed")


def parse_xml(data, what):
    """Root element of the XML document data (bytes); SspError if malformed or if it has a DOCTYPE."""
    try:
        root = etree.fromstring(data, etree.XMLParser(**SAFE_XML))
    except etree.XMLSyntaxError as error:
        raise SspError(f"{what} is not well-formed XML: {_one_line(error)}") from None
    _refuse_doctype(root, what)
    return root


def read_xml(archive, name, label):
    """Root element of the XML entry name of a checked archive named label; at most MAX_XML bytes are read,
    counted against the archive's budget as they are unpacked."""
    what = f"{label}: {name}"
    info = archive.getinfo(name)
    if info.file_size > MAX_XML:
        raise SspError(f"{what} is {_size(info.file_size)}, more than the {_size(MAX_XML)} allowed for an XML file")
    return parse_xml(_read_counted(archive, info, budget_of(archive, label), what), what)


def _read_counted(archive, info, budget, what):
    """The bytes of entry info, unpacked chunk by chunk against budget; SspError past MAX_XML bytes."""
    data = bytearray()
    try:
        with archive.open(info) as stream:
            while chunk := stream.read(CHUNK):
                budget.spend(len(chunk), what)
                data += chunk
                if len(data) > MAX_XML:
                    raise SspError(f"{what} unpacks to more than the {_size(MAX_XML)} allowed for an XML file")
    except _UNREADABLE as error:
        raise SspError(f"{what} cannot be read: {_one_line(error)}") from None
    return bytes(data)


def _check_model_description(fmu, budget, what):
    """Parse modelDescription.xml up to its root start tag, which follows any DOCTYPE, and refuse a DOCTYPE."""
    what = f"{what}: {MODEL_DESCRIPTION}"
    parser = etree.XMLPullParser(events=("start",), **SAFE_XML)
    fed = 0
    try:
        with fmu.open(MODEL_DESCRIPTION) as stream:
            while chunk := stream.read(CHUNK):
                budget.spend(len(chunk), what)
                parser.feed(chunk)
                for _, root in parser.read_events():
                    _refuse_doctype(root, what)
                    return
                fed += len(chunk)
                if fed > MAX_XML:
                    raise SspError(f"{what} has no root element in its first {_size(MAX_XML)}")
        _refuse_doctype(parser.close(), what)
    except etree.XMLSyntaxError as error:
        raise SspError(f"{what} is not well-formed XML: {_one_line(error)}") from None
    except _UNREADABLE as error:
        raise SspError(f"{what} cannot be read: {_one_line(error)}") from None


def _extract(fmu, entries, target, budget, what):
    for info, parts in entries:
        path = target.joinpath(*parts)
        try:
            if info.is_dir():
                path.mkdir(parents=True, exist_ok=True)
            else:
                path.parent.mkdir(parents=True, exist_ok=True)
                with fmu.open(info) as stream, open(path, "xb") as out:
                    _copy_counted(stream, out, budget, f"{what}: entry {info.filename!r}")
        except _UNREADABLE as error:
            raise SspError(f"{what}: entry {info.filename!r} cannot be extracted: {_one_line(error)}") from None


@contextmanager
def _opened_fmu(archive, member, label):
    """(the FMU stored as member of archive, opened and checked, its checked entries, the archive's budget).

    The FMU is copied out of archive into a temporary file, counted against the budget of archive;
    its entries are checked like any archive's (checked_entries), and its modelDescription.xml must
    be there and have no DOCTYPE, since fmpy parses it with entity substitution on.
    """
    what = f"{label}: {member}"
    budget = budget_of(archive, label)
    with tempfile.TemporaryFile() as copy:
        _copy_member(archive, member, copy, what, budget)
        if not zipfile.is_zipfile(copy):
            raise SspError(f"{what} is not an FMU (not a ZIP file)")
        with open_archive(copy, what) as fmu:
            entries = checked_entries(fmu, what)
            if MODEL_DESCRIPTION not in fmu.NameToInfo:
                raise SspError(f"{what} has no {MODEL_DESCRIPTION}")
            _check_model_description(fmu, budget, what)
            yield fmu, entries, budget


def extract_fmu(archive: zipfile.ZipFile, member: str, target: Path, label: str) -> Path:
    """Extract the FMU stored as member of archive into the new folder target; returns target.

    Every byte copied and extracted counts against the budget of archive (budget_of), shared by
    every FMU extracted from it and every file read from it. label names archive in messages,
    which read "<label>: <member>...: <problem>". On error target is removed.
    """
    what = f"{label}: {member}"
    target = Path(target)
    with _opened_fmu(archive, member, label) as (fmu, entries, budget):
        target.mkdir(parents=True)
        try:
            _extract(fmu, entries, target, budget, what)
            check_fmu_files(target, what)
        except BaseException:
            shutil.rmtree(target, ignore_errors=True)
            raise
    return target


def _copy_member(archive, member, out, what, budget):
    """Copy the bytes of the entry member of archive to out (a writable), its declared sizes checked and every
    byte counted against budget; SspError naming what when it is missing or unreadable."""
    try:
        info = archive.getinfo(member)
    except KeyError:
        raise SspError(f"{what}: no such entry in the archive") from None
    _check_sizes(info.file_size, info.compress_size, what)
    try:
        with archive.open(info) as stream:
            _copy_counted(stream, out, budget, what)
    except _UNREADABLE as error:
        raise SspError(f"{what} cannot be read: {_one_line(error)}") from None


def fmu_digest(archive, member, label):
    """The SHA-256 (hex) of the bytes of the FMU stored as member of archive, read within the same size checks and
    budget of archive as extract_fmu reads them."""
    digest = hashlib.sha256()
    _copy_member(archive, member, _Hashing(digest), f"{label}: {member}", budget_of(archive, label))
    return digest.hexdigest()


class _Hashing:
    """A file-like sink that feeds what is written to it into a hashlib object."""

    def __init__(self, digest):
        self.write = digest.update


def fmu_model_description(archive, member, label):
    """fmpy's ModelDescription of the FMU stored as member of archive, read without extracting the FMU
    (its copy and its modelDescription.xml count against the budget of archive, as in extract_fmu)."""
    what = f"{label}: {member}"
    with _opened_fmu(archive, member, label) as (fmu, _, budget):
        data = _read_counted(fmu, fmu.getinfo(MODEL_DESCRIPTION), budget, f"{what}: {MODEL_DESCRIPTION}")
    return in_fmi2_terms(parsed_model_description(data, what))  # an FMI 3.0 FMU's Float64, Int32 as Real, Integer


def extracted_model_description(folder, what):
    """fmpy's ModelDescription (as fmpy reads it: FMI 3.0 types kept) of the FMU extracted into folder."""
    try:
        data = (Path(folder) / MODEL_DESCRIPTION).read_bytes()
    except OSError as error:
        raise SspError(f"{what}: {MODEL_DESCRIPTION} cannot be read: {_one_line(error)}") from None
    return parsed_model_description(data, what)


def parsed_model_description(data, what):
    """fmpy's ModelDescription of the bytes of a modelDescription.xml, a new object at every call; SspError naming
    what if fmpy cannot read it. A run reads each FMU's description three times (the system's reader, the check of
    the extracted FMU, the master's slaves) and a process runs many systems of the same FMUs: the parse of each
    distinct document of at most KEPT_DESCRIPTION_SIZE bytes is kept (pickled: every caller gets its own copy to
    change), the last KEPT_DESCRIPTIONS of them."""
    try:
        pickled = _parse_model_description(data) if len(data) > KEPT_DESCRIPTION_SIZE else _kept_description(data)
    except Exception as error:  # fmpy raises what its parser meets: one line naming the file instead
        raise SspError(f"{what}: {MODEL_DESCRIPTION} is not a model description fmpy can read: "
                       f"{_one_line(error)}") from None
    return pickle.loads(pickled)


def _parse_model_description(data):
    """The pickled ModelDescription fmpy reads from data (handed to fmpy as the one file of a ZIP in memory: fmpy
    reads an FMU, a folder or a file); fmpy's exception if it cannot."""
    from fmpy import read_model_description

    document = io.BytesIO()
    with zipfile.ZipFile(document, "w", zipfile.ZIP_STORED) as fmu:
        fmu.writestr(MODEL_DESCRIPTION, data)
    return pickle.dumps(read_model_description(document, validate=False))


_kept_description = functools.lru_cache(maxsize=KEPT_DESCRIPTIONS)(_parse_model_description)  # errors are not kept


def check_fmu_files(folder, what):
    """Refuse an extracted FMU that an importer could not load as it stands: a modelDescription.xml that fmpy
    cannot read, an FMI 2.0 FMU without a GUID, a modelIdentifier that is no plain file name (its binary
    would be loaded from outside binaries/<platform>/), or a co-simulation binary missing for this platform."""
    import fmpy

    md = in_fmi2_terms(extracted_model_description(folder, what))
    if md.fmiVersion == "2.0" and not md.guid:
        raise SspError(f"{what}: {MODEL_DESCRIPTION} has no guid")
    if md.coSimulation is None:
        return  # the master refuses it by name (no co-simulation)
    identifier = md.coSimulation.modelIdentifier
    if not MODEL_IDENTIFIER.fullmatch(identifier or ""):
        raise SspError(f"{what}: modelIdentifier {identifier!r} is not a plain file name (letters, digits, '_', '-', "
                       "'.', not '..'): its binary would be loaded from outside binaries/<platform>/ of the FMU")
    platform = binary_platform(md)
    binary = Path(folder) / "binaries" / platform / f"{identifier}{fmpy.sharedLibraryExtension}"
    if not binary.is_file():
        raise SspError(f"{what} has no binary for this platform (binaries/{platform}/{binary.name})")
