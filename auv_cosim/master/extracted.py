"""The FMUs this process's runs have extracted, kept for the next run of the same FMU.

A run (auv_cosim.master.run.simulate) extracts every FMU of its system through auv_cosim.ssp_format.archive's
checks. Run again, or another system with the same FMU, it would extract the same bytes again: about 50 ms of
the 130 ms a five-component pythonfmu system takes to set up (its FMUs hold about 40 files each), and each
extraction's libraries loaded once more, since they are never unloaded (auv_cosim/fmi/c/fmi2_status_shim.c).
So a run looks each FMU up by the SHA-256 of its bytes (read within the archive's size checks and budget) and
uses the folder an earlier run of this process extracted and checked from the same bytes.

The folders live in one temporary folder of the process, removed once no run uses them: by a command as it
ends, before its stop-signal handlers go (auv_cosim.cli; a SIGTERM after them would end the process by its
default action, which runs no atexit function), else when the process exits (atexit). Either removal runs
under StopRequests, so a second signal (a Ctrl-C after a SIGHUP) is recorded instead of cutting it short.
At most MAX_FMUS FMUs are kept; a run extracts the others into its own temporary folder, as before.
Sessions (auv_cosim.master.session), which keep their instances, extract their own.
"""
import atexit
import itertools
import os
import shutil
import tempfile
import threading
from pathlib import Path

from auv_cosim.ssp_format.archive import budget_of, extract_fmu, fmu_digest
from auv_cosim.stop_signals import StopRequests

MAX_FMUS = 64  # FMUs kept per process (each about 1 MB on disk)
PREFIX = "auvcosim_fmus_"  # of the process's folder, in the temporary folder


class ExtractedFmus:
    """{SHA-256 of an FMU's bytes: (the folder it was extracted to, the bytes that unpacked)}, for one process."""

    def __init__(self):
        self.folders = {}
        self.numbers = itertools.count()
        self.root = None
        self.lock = threading.Lock()

    def folder(self, archive, member, spare, label):
        """The checked folder of the FMU stored as member of archive (extract_fmu's arguments): an earlier run's,
        else extracted now (into this process's folder, or into spare, a new folder path, once MAX_FMUS are
        kept). A kept folder counts against the budget of archive what its extraction unpacked, so that an
        archive may use no more than it could unpack (many copies of one FMU are refused as before)."""
        digest = fmu_digest(archive, member, label)
        budget = budget_of(archive, label)
        with self.lock:
            known = self.folders.get(digest)
            if known is not None and known[0].is_dir():
                budget.spend(known[1], f"{label}: {member}")
                return known[0]
            if len(self.folders) >= MAX_FMUS:
                return extract_fmu(archive, member, spare, label)
            before = budget.used
            folder = extract_fmu(archive, member, self._root() / f"fmu{next(self.numbers)}", label)
            self.folders[digest] = (folder, budget.used - before)
            return folder

    def _root(self):
        if self.root is None or not self.root.is_dir():
            self.root = Path(tempfile.mkdtemp(prefix=PREFIX))
            atexit.register(_remove, self.root, os.getpid())
        return self.root

    def remove(self):
        """Remove the kept folders now; a later run extracts anew."""
        with self.lock:
            if self.root is not None:
                _remove(self.root, os.getpid())
            self.folders.clear()
            self.root = None


def _remove(folder, owner):
    if os.getpid() == owner and folder.is_dir():  # not in a forked child, whose parent still uses it
        with StopRequests():  # a stop signal now is recorded and dropped: the process is ending
            shutil.rmtree(folder, ignore_errors=True)


EXTRACTED = ExtractedFmus()
