"""Artifacts built once per test session, however many processes (pytest-xdist workers) the session runs.

The session's folder is the one its processes share: with pytest-xdist, the controller's base temporary
folder (each worker's own is a subfolder of it); in a session of one process, that process's. pytest keeps
it for the session's lifetime under a lock of its own, so concurrent sessions never remove each other's,
and removes it after a session that passed (tmp_path_retention_policy = "failed", pyproject.toml).
"""
import os
import shutil
import tempfile
from pathlib import Path

from filelock import FileLock


def session_folder(tmp_path_factory):
    """The folder every process of this test session shares."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def built_once(target, build):
    """The folder target, made by build(folder) once for all processes: the first process to get here builds
    into a fresh folder beside target and renames it into place, while the others wait on the lock beside
    target; a target that exists is complete. A build that fails leaves nothing, and the next process tries
    again (and fails with its own error)."""
    target = Path(target)
    with FileLock(target.parent / f".{target.name}.lock"):
        if not target.is_dir():
            partial = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
            try:
                build(partial)
            except BaseException:
                shutil.rmtree(partial, ignore_errors=True)
                raise
            partial.rename(target)
    return target
