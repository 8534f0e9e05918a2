"""The per-run results table: a CSV written row by row, resumable, sorted when the sweep ends.

Columns: system, run (the run's index), one per varied parameter ("<component>.<parameter>"),
seed, one per metric ("<scope>.<metric>"), status (ok or failed), error (the failure's first
line), wall_s (the run's wall time on its worker [s]). Reals are written as the shortest text
that reads back to the same double (repr), Booleans as true/false, a metric a failed run
lacks as an empty cell.

Each row ends with a newline and is flushed as its run completes, so an interrupted sweep keeps
every finished run; opening the table again reads those rows back and the sweep skips them. A row
counts as done only when it is complete: it ends with its newline (a last line without one was cut
off mid-write, wherever the cut fell, even inside its last cell), every cell parses as its column's
type (run and seed whole numbers, a varied value of its parameter's FMU type, a metric a number or
empty, wall_s a number >= 0) and its status is ok or failed; any other row is dropped and its run
runs again. finish() rewrites the table sorted by system order and run index, so the
same sweep gives the same file whatever the worker count, the chunk size or the completion
order, apart from wall_s.
"""
import csv
import io
import math
import os
from pathlib import Path

FIXED_BEFORE = ("system", "run")
FIXED_AFTER = ("status", "error", "wall_s")
STATUSES = ("ok", "failed")  # a run's status (auv_cosim.study.sweep.worker.Outcome)


def _is_whole(text):
    try:
        int(text)
    except ValueError:
        return False
    return True


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


# what a cell of a varied parameter of each FMU type reads back as (the text cell() wrote)
VALUE_PARSES = {"Real": _is_number, "Integer": _is_whole, "Boolean": lambda text: text in ("true", "false"),
                "String": lambda text: True}


def _column_parsers(varied, metrics):
    """For each column, in order, whether a cell's text is a value of it (the format of the module docstring)."""
    return ([lambda text: text != "", lambda text: _is_whole(text) and int(text) >= 0]  # system, run
            + [VALUE_PARSES[kind] for kind in varied.values()] + [_is_whole]  # varied values, seed
            + [lambda text: text == "" or _is_number(text)] * len(metrics)
            + [lambda text: text in STATUSES, lambda text: True,  # status, error
               lambda text: _is_number(text) and math.isfinite(float(text)) and float(text) >= 0.0])  # wall_s


def cell(value):
    """The CSV text of a value."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


class ResultsTable:
    """results.csv of a sweep at path, with the given varied-parameter and metric columns."""

    def __init__(self, path, varied, metrics, systems):
        """varied: {column: FMU type (Real, Integer, Boolean or String)} of the varied parameters."""
        self.path = Path(path)
        self.columns = list(FIXED_BEFORE) + list(varied) + ["seed"] + list(metrics) + list(FIXED_AFTER)
        self.parses = _column_parsers(varied, metrics)  # one per column: does a cell's text read back
        self.systems = list(systems)
        self.rows = self._read()
        self.file = None

    def complete(self, row):
        """True if row (a list of cells) has every column, each parsed as its type, and a known status."""
        return len(row) == len(self.columns) and all(parses(text) for parses, text in zip(self.parses, row))

    def _read(self):
        """{(system, run): row as text} of the complete rows already in the file."""
        if not self.path.is_file():
            return {}
        with open(self.path, newline="") as handle:
            text = handle.read()
        records = list(csv.reader(io.StringIO(text)))
        if not text.endswith("\n"):
            records = records[:-1]  # the last line was cut off before its newline
        if not records:
            return {}
        header, rows = records[0], records[1:]
        if header != self.columns:
            raise ValueError(f"{self.path} has the columns {header}, not those of this sweep")
        return {(row[0], int(row[1])): row for row in rows if self.complete(row)}

    def done(self, system, run):
        return (system, run) in self.rows

    def add(self, values):
        """Append one run's row (a dict by column) and flush it to disk."""
        row = [cell(values.get(column)) for column in self.columns]
        if self.file is None:
            self._rewrite()  # drops a cut-off last line; writes the header of a new table
            self.file = open(self.path, "a", newline="")
            self.writer = csv.writer(self.file, lineterminator="\n")
        self.writer.writerow(row)
        self.file.flush()
        self.rows[(row[0], int(row[1]))] = row

    def _rewrite(self):
        """The table with its header and complete rows sorted (system order, run), replaced atomically."""
        order = {system: k for k, system in enumerate(self.systems)}
        temporary = self.path.with_name(f".{self.path.name}.partial")
        with open(temporary, "w", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(self.columns)
            for key in sorted(self.rows, key=lambda k: (order.get(k[0], len(order)), k[0], k[1])):
                writer.writerow(self.rows[key])
        os.replace(temporary, self.path)

    def finish(self):
        """Close the file and rewrite it sorted; returns its path."""
        if self.file is not None:
            self.file.close()
            self.file = None
        self._rewrite()
        return self.path

    def records(self):
        """The rows as dicts by column (text values), in table order."""
        order = {system: k for k, system in enumerate(self.systems)}
        keys = sorted(self.rows, key=lambda k: (order.get(k[0], len(order)), k[0], k[1]))
        return [dict(zip(self.columns, self.rows[key])) for key in keys]
