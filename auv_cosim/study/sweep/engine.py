"""The engine: Jobs on Dask process workers with one thread each, local or on a cluster.

Local (the default): distributed.LocalCluster(n_workers=N, threads_per_worker=1, processes=True),
N the machine's cores: pythonfmu FMUs run Python under the host's GIL, so threads give no
speed-up and processes do (measured, docs/design/sweeps-on-dask.md section 3). A
cluster: Engine(scheduler="tcp://HOST:8786") connects to `dask scheduler`, whose workers are
`dask worker tcp://HOST:8786 --nthreads 1` (same Python environment and auv-cosim on every node).

The archives travel inside a SystemPlugin (auv_cosim.study.sweep.worker), so no disk is shared.
Jobs go out in chunks of consecutive jobs of one system (a task per chunk: one scheduler round
trip per chunk), results come back as each chunk completes. A worker that dies (a crash in an
FMU's binary) is restarted by its nanny and the scheduler retries the task on another worker
(distributed.scheduler.allowed-failures, 3 by default); when that is exhausted (KilledWorker),
the chunk's jobs are retried one by one, and a job that kills its worker alone is failed.

A local cluster's workers start from a fork server where the platform has one (POSIX; Windows spawns them):
one clean process per client process that has imported distributed and the worker's modules once, and
forks each worker from there, instead of a fresh interpreter importing them again per worker (Dask's own
tests start their workers so). Measured on 2 cores, three 2-worker clusters one after the other: 7.0 s of
CPU spawned, 2.7 s forked (benchmarks/bench_cluster_start.py). The fork server starts after the Nanny has set
Dask's pre-spawn environment (OMP_NUM_THREADS=1 and the like) in this process, so it and the workers
forked from it import numpy under it, as spawned workers do; each worker then takes its Nanny's env
(TMPDIR: the cluster's folder).
"""
import hashlib
import logging
import multiprocessing
import os
import shutil
import signal
import sys
import tempfile
import threading
from pathlib import Path

from distributed import WorkerPlugin

from auv_cosim.study.sweep.worker import Outcome, SystemPlugin, run_chunk

CONNECT_TIMEOUT = 5.0  # s to reach a scheduler (the CLI probes its address first: auv_cosim.cli._scheduler)
WORKER_TIMEOUT = 30.0  # s for a scheduler's first worker to appear
# A local cluster nobody asked to watch has no dashboard; its scheduler's HTTP server (which distributed
# starts even then, on 8787 when the address is None, warning "Port 8787 is already in use" whenever another
# cluster runs) listens on a free local port instead.
QUIET_HTTP = "127.0.0.1:0"
WORKER_PRELOAD = ("distributed", "auv_cosim.study.sweep.worker")  # imported once, by the fork server


def worker_start_method():
    """How a local cluster starts its worker processes: "forkserver" where the platform has it, else "spawn"."""
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def _local_config(scratch):
    """Dask's config for a local cluster: its workers forked from a server preloading WORKER_PRELOAD, and Dask's
    temporary folder (where the scheduler puts its dask-scratch-space) the cluster's folder scratch."""
    import dask
    from distributed.utils import get_mp_context

    method = worker_start_method()
    config = dask.config.set({"distributed.worker.multiprocessing-method": method, "temporary-directory": scratch})
    if method == "forkserver":
        get_mp_context().set_forkserver_preload(list(WORKER_PRELOAD))  # after distributed has set its own list
    return config


class Engine:
    """A Dask client on a local cluster (workers) or an existing one (scheduler address); a context manager."""

    def __init__(self, workers=None, scheduler=None):
        self.workers = workers or os.cpu_count() or 1
        self.scheduler = scheduler
        self.cluster = None
        self.client = None
        self.plugins = {}  # archive path -> plugin name
        self.scratch = None  # a local cluster's folder: Dask's worker folders and the workers' temporary files
        self.config = None  # a local cluster's Dask config (how its workers start, its folder), restored on exit

    def __enter__(self):
        try:
            return self._start()
        except BaseException as error:  # Ctrl-C while starting: what has started is closed again
            self.__exit__(type(error), error, None)
            raise

    def _start(self):
        from distributed import Client, LocalCluster

        if self.scheduler is None:
            self.scratch = tempfile.mkdtemp(prefix="auvcosim_dask_")
            self.config = _local_config(self.scratch)
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                        dashboard_address=QUIET_HTTP, scheduler_kwargs={"dashboard": False},
                                        silence_logs=logging.ERROR, local_directory=self.scratch,
                                        env={"OMP_NUM_THREADS": "1", "TMPDIR": self.scratch})
            self.client = Client(self.cluster)
            self.client.register_plugin(InterruptsToTheClient(), name="auv-cosim-interrupts")
        else:
            self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT)
            self.client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
        return self

    def __exit__(self, kind, *exc):
        if kind is not None and issubclass(kind, KeyboardInterrupt):
            # the caller says in one line what was kept; the workers the Ctrl-C stopped too, and the futures that
            # were talking to them, would each log an error while the cluster closes (and until the process ends)
            for name in ("distributed", "asyncio"):
                logging.getLogger(name).setLevel(logging.CRITICAL)
        try:
            if self.client is not None:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            if self.config is not None:
                self.config.__exit__(None, None, None)
            if self.scratch is not None:
                shutil.rmtree(self.scratch, ignore_errors=True)
        return False

    def worker_count(self):
        """The workers the engine runs on now."""
        return len(self.client.scheduler_info(n_workers=-1)["workers"]) if self.scheduler else self.workers

    def load(self, archive):
        """Ship an .ssp archive to every worker (once per archive); the plugin name its Jobs run on."""
        archive = Path(archive)
        if archive not in self.plugins:
            data = archive.read_bytes()
            name = f"auv-cosim-{hashlib.sha256(data).hexdigest()[:16]}"
            self.client.register_plugin(SystemPlugin(name, data, archive.name), name=name)
            self.plugins[archive] = name
        return self.plugins[archive]

    def run(self, work, chunk=1, progress=True):
        """Yield the Outcome of every Job of work [(plugin name, Job)] as it completes.

        Consecutive jobs of one plugin go in chunks of up to chunk jobs per task.
        """
        from distributed import as_completed

        tasks = {}
        for plugin, jobs in _chunks(work, chunk):
            tasks[self._submit(plugin, jobs)] = (plugin, jobs)
        pending = as_completed(list(tasks))
        with _Progress(len(work), progress) as bar:
            for future in pending:
                plugin, jobs = tasks.pop(future)
                for outcome in self._outcomes(future, plugin, jobs, pending, tasks):
                    bar.done(outcome)
                    yield outcome

    def _submit(self, plugin, jobs):
        return self.client.submit(run_chunk, plugin, jobs, pure=False)

    def _outcomes(self, future, plugin, jobs, pending, tasks):
        """The chunk's Outcomes; after a KilledWorker its jobs resubmitted one by one (none yielded now)."""
        from distributed import KilledWorker

        try:
            outcomes = future.result()
        except KilledWorker as error:
            if len(jobs) > 1:
                for job in jobs:
                    retry = self._submit(plugin, [job])
                    tasks[retry] = (plugin, [job])
                    pending.add(retry)
                return []
            return [Outcome(jobs[0].key, "failed", f"the run killed its worker each time it was tried "
                                                   f"(distributed KilledWorker: {error})")]
        except Exception as error:  # the task itself failed (not a run: those are outcomes)
            return [Outcome(job.key, "failed", f"task failed: {type(error).__name__}: {error}") for job in jobs]
        finally:
            future.release()
        return outcomes


class InterruptsToTheClient(WorkerPlugin):
    """A local worker ignores SIGINT from when it has joined: Ctrl-C reaches the terminal's whole process group,
    and the client, not each worker with a traceback of its own, stops the sweep and closes the cluster. (A
    Ctrl-C in the seconds before, while the workers start, still reaches them.)"""

    def setup(self, worker=None):
        if threading.current_thread() is threading.main_thread():  # where a Nanny's worker runs its event loop
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def _chunks(work, size):
    """[(plugin, [Job])]: consecutive jobs of one plugin, at most size per chunk."""
    chunks = []
    for plugin, job in work:
        if chunks and chunks[-1][0] == plugin and len(chunks[-1][1]) < size:
            chunks[-1][1].append(job)
        else:
            chunks.append((plugin, [job]))
    return chunks


class _Progress:
    """A tqdm bar of the runs: done, failed, remaining, and tqdm's ETA (only on a terminal)."""

    def __init__(self, total, enabled):
        from tqdm import tqdm

        self.failed = 0
        self.bar = tqdm(total=total, unit="run", file=sys.stderr, disable=not (enabled and sys.stderr.isatty()))

    def __enter__(self):
        return self

    def done(self, outcome):
        self.failed += outcome.status != "ok"
        self.bar.update(1)
        self.bar.set_postfix(failed=self.failed, remaining=self.bar.total - self.bar.n, refresh=False)

    def __exit__(self, *exc):
        self.bar.close()
        return False
