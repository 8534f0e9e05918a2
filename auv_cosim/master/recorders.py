"""Recorders: where the rows of a run go. A recorder is any object with these four methods:

    open(names, columns, steps)   before the first row: the recorded "<component>.<variable>" names,
                                  their columns in the master's buffer, and the number of steps to come
    write(first, times, values)   a chunk of rows: row index of the first, their times, the buffer rows
    close()                       after the last row (also after a failure, when rows were written)
    abort()                       instead of close(), when nothing worth keeping was written

simulate() keeps the rows in a TableRecorder, simulate_to_csv() streams them with a CsvRecorder; a caller
may pass its own recorders to auv_cosim.master.run.run_system (e.g. auv_cosim.plotting's).
"""
import csv
import io
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from auv_cosim.master.errors import OutputError
from auv_cosim.ssp_format.reader import SspError

NAME_MAX = 255  # bytes in one file name where the file system does not say (ext4, XFS, Btrfs, APFS, NTFS)
VALUE_BYTES = 25  # bytes of one CSV value at most: repr of a double takes at most 24 characters (sign, 17
#                   digits, point, "e-308": "-2.2250738585072014e-308"), then a comma or the newline
PARTIAL_SUFFIX = ".partial"
RANDOM_LETTERS = 8  # the random part of a tempfile.mkstemp name


class Recorder:
    """The recorder interface (see the module docstring); subclasses override what they need."""

    def open(self, names, columns, steps):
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

    def open(self, names, columns, steps):
        wanted = set(names) if self.select is None else self.select(names)
        chosen = [k for k, name in enumerate(names) if name in wanted]
        need = (steps + 1) * (len(chosen) + 1) * 8
        available = _available_memory()
        if available is not None and need > 0.8 * available:
            raise SspError(f"{steps + 1} rows of {len(chosen) + 1} columns need {need / 2**30:.1f} GiB, more than the "
                           f"{available / 2**30:.1f} GiB of memory available: record fewer outputs, or stream the "
                           "results to a CSV file (auv-cosim run)")
        self.table = np.empty(steps + 1, dtype=[("time", np.float64)] + [(names[k], np.float64) for k in chosen])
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


class CsvRecorder(Recorder):
    """Streams the rows to a temporary file beside path; close() renames it into place.

    The header is time, then the column names (auv_cosim.master.plan.column_name); every value is written
    as the shortest text that reads back to the same double. open() refuses a file that would need more
    than the free disk (csv_bytes).
    """

    def __init__(self, path):
        self.path = Path(path)
        self.file = None
        self.rows = 0

    def open(self, names, columns, steps):
        self.columns = columns
        header = _header_line(names)
        folder = _existing_folder(self.path.parent)
        need, free = csv_bytes(steps + 1, len(names) + 1, header), shutil.disk_usage(folder).free
        if need > free:
            raise OutputError(f"results file {self.path}: {steps + 1} rows of {len(names) + 1} columns need up to "
                              f"{_size(need)} ({VALUE_BYTES} bytes a value at most), more than the {_size(free)} "
                              f"free in {folder}: shorten the run or free the disk")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        prefix = _temporary_prefix(self.path.name, _name_max(self.path.parent))
        handle, temporary = tempfile.mkstemp(dir=self.path.parent, prefix=prefix, suffix=PARTIAL_SUFFIX)
        self.temporary = Path(temporary)
        self.file = os.fdopen(handle, "w", newline="")
        self.file.write(header)

    def write(self, first, times, values):
        block = np.column_stack((times, values[:, self.columns])).tolist()
        self.file.write("".join([",".join(map(repr, row)) + "\n" for row in block]))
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
    """Refuse (OutputError) an output folder of several files (report, sweep) that holds a symbolic link, at
    any depth, leading out of it: the command writes its files by name into the folder and its subfolders,
    and would write through the link onto a file it did not write."""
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
