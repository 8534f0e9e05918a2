"""The master's errors: a failed run, an interrupted one, an unknown system name, an output it will not write.

Interrupted lives in auv_cosim.stop_signals, which the command line loads before anything heavy.
"""
from auv_cosim.ssp_format.reader import SspError
from auv_cosim.stop_signals import Interrupted

__all__ = ["CosimError", "Interrupted", "NotBuilt", "OutputError", "UnknownSystem"]


class UnknownSystem(SspError):
    """A system name that names no built system."""


class NotBuilt(UnknownSystem):
    """A folder of built systems, or an archive in it, that is not there: bad input (exit 2), as an unknown
    system name is for `run`."""

    def __init__(self, path, fmus_dir):
        super().__init__(f"{path} does not exist: run 'auv-cosim build --out {fmus_dir}'")



class OutputError(SspError):
    """An output file the run must not or could not write (a folder, one of its inputs, a file name too long for
    the file system, more than the free disk), found before the run starts."""



class CosimError(RuntimeError):
    """A failure while simulating: which component, when, and what the FMU logged.

    partial: the results up to the last complete step (set by simulate()).
    """

    partial = None

