"""The master's errors: a failed run, an interrupted one, an unknown system name, an output it will not write."""
import signal

from auv_cosim.ssp.reader import SspError


class UnknownSystem(SspError):
    """A system name that names no built system."""



class OutputError(SspError):
    """An output file the run must not or could not write (a folder, one of its inputs, a file name too long for
    the file system, more than the free disk), found before the run starts."""



class Interrupted(KeyboardInterrupt):
    """A stop signal ended the run where nothing was half-done: SIGINT (Ctrl-C), SIGTERM or SIGHUP (a
    scheduler, a closed terminal), acted on between two chunks of steps or two stages of setting the run up.

    signum: the signal (the first one, when several arrived); partial: the rows up to there (set by simulate()).
    """

    partial = None

    def __init__(self, message, signum=signal.SIGINT):
        super().__init__(message)
        self.signum = signum



class CosimError(RuntimeError):
    """A failure while simulating: which component, when, and what the FMU logged.

    partial: the results up to the last complete step (set by simulate()).
    """

    partial = None

