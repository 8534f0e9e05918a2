"""The worker side of the engine: each system's FMUs extracted once per worker process, its instances reused.

SystemPlugin (a distributed.WorkerPlugin) carries one .ssp archive's bytes to every worker, also
to one that joins or is restarted later, so the workers need no shared disk. Its setup writes
the archive to a worker-local temporary file and opens a Session on it
(auv_cosim.master.session: the FMUs extracted once; instantiated at the first run, then reset
per run). A task, run_chunk, runs Jobs one after the other on a Session of the plugin; each task
takes its own Session from the plugin's pool, so two tasks never share an instance (with
--nthreads 1, the recommended setting, there is one Session per system and worker).

Rules measured in docs/design/sweeps-on-dask.md section 3: pythonfmu imports an FMU's
slave module once per process and the first import wins, so a worker never runs two pythonfmu
builds importing one module (refused here by their GUIDs: restart the workers after a rebuild; a native
FMU imports no module and may run beside a pythonfmu FMU of the same name); FMU objects are
ctypes handles and never leave the process; the task functions live in this installed module.
"""
import os
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from distributed import WorkerPlugin, get_worker

from auv_cosim.master.session import Session

_BUILDS = {}  # pythonfmu slave module -> (modelName, GUID) of the build this process loaded (one build per module)
_BUILDS_LOCK = threading.Lock()


@dataclass(frozen=True)
class Job:
    """One run: its key (returned as is), parameters [(component, parameter, value)], stop time and step
    (None: the system's), the recorded outputs (None: every Real output), the reduction reduce(table) (a
    picklable function of the table: a module-level function or a functools.partial of one) and whether
    the full table comes back."""

    key: object
    parameters: tuple = ()
    stop_time: float = None
    step: float = None
    outputs: tuple = None
    reduce: object = None
    keep_table: bool = False


@dataclass
class Outcome:
    """What came of a Job: status "ok" or "failed", the error's text, the reduction's result, the table if
    kept, and the wall time [s] of the run on its worker."""

    key: object
    status: str
    error: str = ""
    result: object = None
    table: object = None
    wall: float = 0.0


class BuildConflict(RuntimeError):
    """A worker asked to load a second build of an FMU whose first build it already runs."""


def _slave_module(slave):
    """The Python module a pythonfmu FMU imports into the process (its resources/slavemodule.txt), or None for an
    FMU that runs no Python (a native one: its library is loaded from its own extracted folder, no conflict)."""
    path = Path(slave.unzip_dir) / "resources" / "slavemodule.txt"
    return path.read_text().strip() if path.is_file() else None


def _claim_builds(session):
    """Record the GUIDs of the session's pythonfmu FMUs by the module each imports; BuildConflict if another build
    importing the same module was loaded before (pythonfmu keeps the first import)."""
    with _BUILDS_LOCK:
        for slave in session.slaves:
            module = _slave_module(slave)
            if module is None:
                continue
            model, guid = slave.md.modelName, slave.md.guid
            known_model, known = _BUILDS.setdefault(module, (model, guid))
            if known != guid:
                raise BuildConflict(f"this worker (pid {os.getpid()}) already runs another build of FMU {known_model} "
                                    f"(GUID {known}, now {guid} of {model}, both importing module {module}); pythonfmu "
                                    "keeps the first one loaded: restart the workers after a rebuild")


class SystemPlugin(WorkerPlugin):
    """One system's archive on every worker, with a pool of Sessions on it (see the module docstring)."""

    def __init__(self, name, archive_bytes, label):
        self.name = name  # "auv-cosim-<sha256 of the archive, 16 hex digits>"
        self.archive_bytes = archive_bytes
        self.label = label  # the archive's file name, for messages

    def setup(self, worker=None):
        self.directory = Path(tempfile.mkdtemp(prefix=f"auvcosim_worker_{os.getpid()}_"))
        self.path = self.directory / self.label
        self.path.write_bytes(self.archive_bytes)
        self.lock = threading.Lock()
        self.sessions = []  # teardown closes these, also after a setup that failed
        self.idle = [self._open()]
        self.sessions = list(self.idle)

    def _open(self):
        session = Session(self.path)
        try:
            _claim_builds(session)
        except BuildConflict:
            session.close()
            raise
        return session

    def acquire(self):
        """A Session no other task uses (a new one if every one is busy)."""
        with self.lock:
            if self.idle:
                return self.idle.pop()
        session = self._open()
        with self.lock:
            self.sessions.append(session)
        return session

    def release(self, session):
        """Back to the pool; a session that saw fmi2Fatal is closed instead (a new one replaces it)."""
        with self.lock:
            if session.usable:
                self.idle.append(session)
                return
            self.sessions.remove(session)
        session.close()

    def teardown(self, worker=None):
        for session in self.sessions:
            session.close()
        shutil.rmtree(self.directory, ignore_errors=True)


def execute(session, job):
    """Run one Job on a Session; never raises for a failing run (its error is the outcome)."""
    began = time.perf_counter()
    try:
        table = session.run(job.parameters, stop_time=job.stop_time, step=job.step, outputs=job.outputs)
        result = job.reduce(table) if job.reduce is not None else None
    except Exception as error:  # an FMU error, a refused value, a non-finite output: a measured outcome
        return Outcome(job.key, "failed", str(error) or type(error).__name__, wall=time.perf_counter() - began)
    return Outcome(job.key, "ok", result=result, table=table if job.keep_table else None,
                   wall=time.perf_counter() - began)


def run_chunk(plugin_name, jobs):
    """The task: every Job of the chunk on one Session of the plugin; their Outcomes in order."""
    plugin = get_worker().plugins[plugin_name]
    session = plugin.acquire()
    try:
        return [execute(session, job) for job in jobs]
    finally:
        plugin.release(session)
