"""Recorders: where the rows of a run go. A recorder is any object with these four methods:

    open(names, columns, rows, run)  before the first row: the recorded "<component>.<variable>" names,
                                     their columns in the master's buffer, the number of rows to come
                                     and the run's RunInfo (system, grid, output interval, coupling)
    write(first, times, values)      a chunk of rows: row index of the first, their times, the buffer rows
    close()                          after the last row (also after a failure, when rows were written)
    abort()                          instead of close(), when nothing worth keeping was written

simulate() keeps the rows in a TableRecorder; simulate_to_csv() streams them to a file, a CsvRecorder or a
ParquetRecorder (FORMATS), each written beside its target and renamed into place, in blocks whatever the
length of the run, so memory stays flat; a caller may pass its own recorders to
auv_cosim.master.run.run_slaves.

The CSV's values are formatted in C (csv_rows.c, compiled once like the master's loop) in the text Python's
repr gives, with the same bytes in Python where no C compiler is found.
"""
import csv
import ctypes
import io
import os
import shutil
import tempfile
from collections import namedtuple
from importlib import metadata
from pathlib import Path

import numpy as np

from auv_cosim.master.errors import OutputError
from auv_cosim.master.stepping import compiled_library
from auv_cosim.ssp_format.reader import SspError

NAME_MAX = 255  # bytes in one file name where the file system does not say (ext4, XFS, Btrfs, APFS, NTFS)
VALUE_BYTES = 25  # bytes of one CSV value at most: repr of a double takes at most 24 characters (sign, 17
#                   digits, point, "e-308": "-2.2250738585072014e-308"), then a comma or the newline
PARTIAL_SUFFIX = ".partial"
RANDOM_LETTERS = 8  # the random part of a tempfile.mkstemp name
FORMATS = ("csv", "parquet")  # the formats of a results file (simulate_to_csv's format, run's --format)
BLOCK_ROWS = 2000  # rows formatted per write of a CSV (one stepping chunk, auv_cosim.master.stepping.CHUNK)
PARQUET_VALUE_BYTES = 9  # bytes of one Parquet value at most: a plain float64 (8 bytes), page headers and what
#                           snappy adds to incompressible data (measured: 6.1 bytes on an AUV run, 8.0 uncompressed)
ROW_GROUP_VALUES = 2**21  # values per Parquet row group (16 MiB of float64): memory flat, few row groups
POWERS_FIRST, POWERS_STEP, POWERS_COUNT = -348, 1, 689  # the cached powers of ten of csv_rows.c: 10^-348..10^340
RunInfo = namedtuple("RunInfo", "system start step stop interval coupling")  # what a recorder may describe


class Recorder:
    """The recorder interface (see the module docstring); subclasses override what they need."""

    def open(self, names, columns, rows, run):
        pass

    def write(self, first, times, values):
        pass

    def close(self):
        pass

    def abort(self):
        pass


class TableRecorder(Recorder):
    """Keeps the results in a structured array: "time", then "<component>.<variable>".

    select: None (every recorded column) or a function of the recorded names giving the ones to keep.
    """

    def __init__(self, select=None):
        self.select = select
        self.table = None
        self.rows = 0

    def open(self, names, columns, rows, run):
        wanted = set(names) if self.select is None else self.select(names)
        chosen = [k for k, name in enumerate(names) if name in wanted]
        need = rows * (len(chosen) + 1) * 8
        available = _available_memory()
        if available is not None and need > 0.8 * available:
            raise SspError(f"{rows} rows of {len(chosen) + 1} columns need {need / 2**30:.1f} GiB, more than the "
                           f"{available / 2**30:.1f} GiB of memory available: record fewer outputs, or stream the "
                           "results to a CSV file (auv-cosim run)")
        self.table = np.empty(rows, dtype=[("time", np.float64)] + [(names[k], np.float64) for k in chosen])
        self.targets = [(self.table[names[k]], columns[k]) for k in chosen]

    def write(self, first, times, values):
        last = first + len(times)
        self.table["time"][first:last] = times
        for target, column in self.targets:
            target[first:last] = values[:, column]
        self.rows = last

    def close(self):
        pass

    def abort(self):
        self.table = None

    def result(self):
        return self.table[:self.rows]


class FileRecorder(Recorder):
    """A results file streamed to a temporary file beside path; close() renames it into place, abort() removes
    it. open() refuses a file that would need more than the free disk (a subclass's bound)."""

    def __init__(self, path):
        self.path = Path(path)
        self.file = None
        self.rows = 0

    def _create(self, need, bound):
        """The temporary file, open for binary writing, after checking need bytes (bound: how) against the disk."""
        folder = _existing_folder(self.path.parent)
        free = shutil.disk_usage(folder).free
        if need > free:
            raise OutputError(f"results file {self.path}: {self.expected_rows} rows of {self.expected_columns} columns "
                              f"need up to {_size(need)} ({bound}), more than the {_size(free)} free in {folder}: "
                              "shorten the run or free the disk")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        prefix = _temporary_prefix(self.path.name, _name_max(self.path.parent))
        handle, temporary = tempfile.mkstemp(dir=self.path.parent, prefix=prefix, suffix=PARTIAL_SUFFIX)
        self.temporary = Path(temporary)
        self.file = os.fdopen(handle, "wb")

    def _written(self, first, times):
        self.rows = first + len(times)
        self.last_time = float(times[-1])

    def close(self):
        self.file.flush()
        os.fsync(self.file.fileno())
        self.file.close()
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.temporary, 0o666 & ~umask)  # mkstemp's 0600 would hide the results from the group
        os.replace(self.temporary, self.path)

    def abort(self):
        if self.file is not None:
            self.file.close()
            self.temporary.unlink(missing_ok=True)


class CsvRecorder(FileRecorder):
    """A CSV: the header is time, then the column names (auv_cosim.master.plan.column_name); every value is
    the shortest text that reads back to the same double, as Python's repr writes it (format_rows), a block
    of BLOCK_ROWS rows per write."""

    def open(self, names, columns, rows, run):
        self.columns = np.asarray(columns, dtype=np.int64)
        header = _header_line(names)
        self.expected_rows, self.expected_columns = rows, len(names) + 1
        self._create(csv_bytes(rows, len(names) + 1, header), f"{VALUE_BYTES} bytes a value at most")
        self.file.write(header.encode("utf-8"))
        self.text = ctypes.create_string_buffer(BLOCK_ROWS * (len(names) + 1) * VALUE_BYTES)

    def write(self, first, times, values):
        values = np.ascontiguousarray(values, dtype=np.float64)
        for k in range(0, len(times), BLOCK_ROWS):
            block = values[k:k + BLOCK_ROWS]
            size = format_rows(times[k:k + BLOCK_ROWS], block, self.columns, self.text)
            self.file.write(memoryview(self.text)[:size])
        self._written(first, times)


class ParquetRecorder(FileRecorder):
    """A Parquet file (pyarrow): typed float64 columns with the CSV's names, key-value metadata naming the
    system, the step, the output interval, the coupling and the project's version (parquet_metadata), rows
    gathered into row groups of ROW_GROUP_VALUES values so memory stays flat however long the run. Plain
    encoding, snappy-compressed (pandas' default codec): dictionary encoding cost five times the CPU of the
    whole write on an AUV run for a file 20% larger (1e5 steps, 40 columns: 0.36 s and 29.8 MB against 0.08 s
    and 24.4 MB)."""

    def open(self, names, columns, rows, run):
        import pyarrow
        import pyarrow.parquet

        self.columns = list(columns)
        self.expected_rows, self.expected_columns = rows, len(names) + 1
        schema = pyarrow.schema([pyarrow.field(name, pyarrow.float64()) for name in ["time", *names]],
                                metadata=parquet_metadata(run))
        self._create(rows * (len(names) + 1) * PARQUET_VALUE_BYTES + 2**16,
                     f"{PARQUET_VALUE_BYTES} bytes a value at most")
        try:
            self.writer = pyarrow.parquet.ParquetWriter(self.file, schema, use_dictionary=False)
        except BaseException:
            super().abort()
            raise
        self.group = np.empty((len(names) + 1, max(1, min(rows, ROW_GROUP_VALUES // (len(names) + 1)))))
        self.filled = 0

    def write(self, first, times, values):
        done = 0
        while done < len(times):
            take = min(len(times) - done, self.group.shape[1] - self.filled)
            self.group[0, self.filled:self.filled + take] = times[done:done + take]
            self.group[1:, self.filled:self.filled + take] = values[done:done + take, self.columns].T
            self.filled += take
            done += take
            if self.filled == self.group.shape[1]:
                self._flush()
        self._written(first, times)

    def _flush(self):
        """The gathered rows as one row group."""
        import pyarrow

        if self.filled:
            arrays = [pyarrow.array(column[:self.filled]) for column in self.group]
            self.writer.write_batch(pyarrow.RecordBatch.from_arrays(arrays, schema=self.writer.schema))
            self.filled = 0

    def close(self):
        self._flush()
        self.writer.close()
        super().close()

    def abort(self):
        if self.file is not None:
            self.writer.close()
        super().abort()


def parquet_metadata(run):
    """The key-value metadata of a Parquet results file: the system, the grid, the output interval [s], the
    coupling and the version of auv-cosim that wrote it, each as text (floats as repr)."""
    return {"auv_cosim.system": run.system, "auv_cosim.start_time": repr(run.start), "auv_cosim.step": repr(run.step),
            "auv_cosim.stop_time": repr(run.stop), "auv_cosim.output_interval": repr(run.interval),
            "auv_cosim.coupling": run.coupling, "auv_cosim.version": metadata.version("auv-cosim")}


def recorder_for(path, file_format):
    """The recorder that writes a results file at path in file_format (FORMATS); SspError for another format."""
    if file_format not in FORMATS:
        raise SspError(f"format {file_format!r} is not one of {', '.join(FORMATS)}")
    return (CsvRecorder if file_format == "csv" else ParquetRecorder)(path)


def cached_powers():
    """The cached powers of ten csv_rows.c's Grisu3 scales by: for k = POWERS_FIRST, + POWERS_STEP, ..., the
    64-bit significand f (2^63 <= f < 2^64) nearest to 10^k / 2^e and its binary exponent e, in exact
    integer arithmetic (no tie can occur: 10^k / 2^e is never an odd multiple of 1/2 here)."""
    significands, exponents = [], []
    for k in range(POWERS_FIRST, POWERS_FIRST + POWERS_STEP * POWERS_COUNT, POWERS_STEP):
        numerator, denominator = (10**k, 1) if k >= 0 else (1, 10**-k)
        e = numerator.bit_length() - denominator.bit_length() - 64  # 10^k / 2^e within a factor 2 of 2^64
        while True:
            scaled_numerator = numerator << max(-e, 0)
            scaled_denominator = denominator << max(e, 0)
            f = (2 * scaled_numerator + scaled_denominator) // (2 * scaled_denominator)  # rounded to nearest
            if f >= 2**64:
                e += 1
            elif f < 2**63:
                e -= 1
            else:
                break
        significands.append(f)
        exponents.append(e)
    return significands, exponents


def _load_csv_rows(path):
    """format_rows of a compiled csv_rows.c at path, its cached powers set."""
    library = ctypes.CDLL(str(path))
    significands, exponents = cached_powers()
    library.set_cached_powers.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int]
    if library.set_cached_powers((ctypes.c_uint64 * POWERS_COUNT)(*significands),
                                 (ctypes.c_int * POWERS_COUNT)(*exponents), POWERS_COUNT, POWERS_FIRST, POWERS_STEP):
        raise OSError(f"{path}: the cached powers were refused")
    function = library.format_rows
    function.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_long,
                         ctypes.c_void_p]
    function.restype = ctypes.c_long
    return function


def _csv_rows():
    """format_rows of auv_cosim/master/csv_rows.c, compiled once per content hash; None without a C compiler."""
    global _CSV_ROWS
    if _CSV_ROWS is False:
        _CSV_ROWS = compiled_library("csv_rows.c", _load_csv_rows)
    return _CSV_ROWS


_CSV_ROWS = False  # not looked for yet


def format_rows(times, values, columns, text):
    """CSV lines of times[r], then values[r, columns] (values: C-contiguous float64, columns: int64) into the
    ctypes buffer text (VALUE_BYTES a value); the bytes written. In C (csv_rows.c), else the same bytes from
    Python's repr."""
    function = _csv_rows()
    if function is not None:
        times = np.ascontiguousarray(times, dtype=np.float64)
        return function(times.ctypes.data, values.ctypes.data, values.shape[1] if values.ndim == 2 else 0,
                        len(times), columns.ctypes.data, len(columns), text)
    block = np.column_stack((times, values[:, columns])).tolist()
    data = "".join([",".join(map(repr, row)) + "\n" for row in block]).encode("ascii")
    ctypes.memmove(text, data, len(data))
    return len(data)


def csv_bytes(rows, columns, header):
    """Upper bound of the bytes of a CSV of rows x columns values (VALUE_BYTES each) under the header line."""
    return rows * columns * VALUE_BYTES + len(header.encode("utf-8"))


def _size(count):
    """A byte count for a message: in GB (1e9 bytes) from 0.1 GB, else in bytes."""
    return f"{count / 1e9:.1f} GB" if count >= 1e8 else f"{count} bytes"


def check_output(path, inputs=(), role="results file"):
    """Refuse (OutputError) an output path before a run: a folder, one of the inputs (also through a symbolic
    or a hard link: the same device and inode), a name longer than the file system allows, a parent that is
    no writable folder. role names the output in the message."""
    path = Path(path)
    folder = _existing_folder(path.parent)
    if not folder.is_dir():
        raise OutputError(f"{role} {path}: {folder} is a file, not a folder")
    size, limit = len(os.fsencode(path.name)), _name_max(folder)
    if size > limit:  # first: the checks below would fail on the name with ENAMETOOLONG
        raise OutputError(f"{role} {path}: its name is {size} bytes long, more than the {limit} bytes the file "
                          "system allows in a name")
    if path.is_dir():
        raise OutputError(f"{role} {path}: is a folder; give the name of a file in it")
    for source in inputs:
        if _same_file(path, Path(source)):
            raise OutputError(f"{role} {path}: is the same file as {source}, which the run needs; choose another name")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{role} {path}: the folder {folder} is not writable")


def check_out_folder(out, option="--out"):
    """Refuse (OutputError) an output folder of several files (report, sweep, check --out) that holds a symbolic
    link, at any depth, leading out of it: the command writes its files by name into the folder and its
    subfolders, and would write through the link onto a file it did not write. Within the folder a command
    overwrites only the files it wrote there before (written_files, refuse_foreign) and deletes none."""
    out = Path(out)
    if not out.is_dir():
        return
    root = out.resolve()
    for folder, folders, files in os.walk(out):  # does not follow links to folders: each is checked below
        for name in folders + files:
            path = Path(folder) / name
            if path.is_symlink() and not path.resolve().is_relative_to(root):
                raise OutputError(f"{option} {out}: {path} is a symbolic link to {os.readlink(path)}, outside "
                                  f"the output folder, which would be written through: remove it or give another "
                                  f"{option}")


WRITTEN = ".auv-cosim-written"  # in an output folder of several files: the ones the command wrote there


def written_files(out):
    """The files the commands wrote into the output folder out, as its WRITTEN list names them (paths relative to
    out, '/'-separated); empty without the list."""
    path = Path(out) / WRITTEN
    if not path.is_file():
        return frozenset()
    return frozenset(line for line in path.read_text(encoding="utf-8").splitlines() if line)


def refuse_foreign(out, names, option="--out", kept=None):
    """Refuse (OutputError) to write a file of names (relative to out) that is there and that no command wrote:
    one the WRITTEN list of out does not name (a user's own report.md, say) is never overwritten. kept: where
    the command's new files are instead, for the message."""
    owned = written_files(out)
    for name in names:
        target = Path(out) / name
        if (target.exists() or target.is_symlink()) and name not in owned:
            where = f"; the new files are kept in {kept}" if kept is not None else ""
            raise OutputError(f"{option} {out}: {target} is there and was not written by auv-cosim (not listed in "
                              f"{Path(out) / WRITTEN}), so it is not overwritten{where}: move it away or give another "
                              f"{option}")


def record_written(out, paths):
    """Add paths (files inside out) to the WRITTEN list of out, which is replaced as a whole (never written
    through a link)."""
    out = Path(out)
    names = written_files(out) | {Path(p).relative_to(out).as_posix() for p in paths}
    temporary = out / f"{WRITTEN}.partial"
    if temporary.is_symlink():
        temporary.unlink()
    temporary.write_text("".join(f"{name}\n" for name in sorted(names)), encoding="utf-8")
    os.replace(temporary, out / WRITTEN)


def _same_file(a, b):
    """True when paths a and b are one file: the same device and inode, or the same path once resolved."""
    try:
        one, other = os.stat(a), os.stat(b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)
    return (one.st_dev, one.st_ino) == (other.st_dev, other.st_ino)


def _existing_folder(folder):
    """folder, or its nearest ancestor that exists (the one a new file's folders would be created in)."""
    folder = Path(os.path.abspath(folder))
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def _name_max(folder):
    """Bytes a file name may have in folder (or in its nearest existing ancestor)."""
    try:
        limit = os.pathconf(_existing_folder(folder), "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return NAME_MAX
    return limit if limit > 0 else NAME_MAX  # -1: no limit given


def _temporary_prefix(name, limit):
    """The prefix "." + name + "." of the temporary file, name cut short enough that the whole temporary name
    (prefix, mkstemp's random letters, PARTIAL_SUFFIX) fits in limit bytes whenever name itself does."""
    room = limit - 2 - RANDOM_LETTERS - len(PARTIAL_SUFFIX)
    while len(os.fsencode(name)) > room:
        name = name[:-1]
    return f".{name}."


def _header_line(names):
    """The CSV header: time, then the recorded names, quoted by the csv module's rules where needed."""
    text = io.StringIO()
    csv.writer(text, lineterminator="\n").writerow(["time", *names])
    return text.getvalue()


def _available_memory():
    """Bytes of physical memory available now, or None where the system does not say."""
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None
