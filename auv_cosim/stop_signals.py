"""Stop signals during a run: recorded where they arrive, acted on where nothing is half-done.

SIGINT (Ctrl-C), SIGTERM (a scheduler cancelling a job) and SIGHUP (a closed terminal) are the signals a
user or a scheduler sends to stop a run. Left to their defaults, SIGINT raises KeyboardInterrupt wherever
the main thread happens to be (inside a Python FMU, which pythonfmu turns into fmi2Fatal; between creating
a temporary file and the code that removes it; in the cleanup after a first Ctrl-C), and SIGTERM and SIGHUP
end the process with no cleanup at all. While a StopRequests is active, each of them only records the
first signal; the master calls check() at its check points (between chunks of steps, between the stages of
setting a run up), which raises Interrupted there. The cleanup after it (removing the temporary CSV and the
extracted FMUs, freeing the instances) then runs with every later signal recorded and ignored.

This module imports nothing of the project, so that `auv-cosim run` installs the handlers before it
loads numpy, fmpy and the master (about 0.5 s on a loaded machine during which a signal would still have
its default effect).
"""
import signal
import threading

STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                     if hasattr(signal, name))  # Windows has no SIGHUP


class Interrupted(KeyboardInterrupt):
    """A stop signal ended the run where nothing was half-done: SIGINT (Ctrl-C), SIGTERM or SIGHUP (a
    scheduler, a closed terminal), acted on between two chunks of steps or two stages of setting the run up.

    signum: the signal (the first one, when several arrived); partial: the rows up to there (set by simulate()).
    """

    partial = None

    def __init__(self, message, signum=signal.SIGINT):
        super().__init__(message)
        self.signum = signum


class StopRequests:
    """Context manager recording the stop signals while active; check(where) raises Interrupted after one.

    Nested StopRequests share the outermost one's record, so a signal is acted on once, by the innermost
    check that follows it. Signals are delivered to the main thread only: in another thread it records
    nothing and check() never raises. A signal the process ignores (SIG_IGN, e.g. SIGHUP under nohup)
    stays ignored.
    """

    _outermost = None  # the active StopRequests of the main thread, if any

    def __init__(self):
        self.signum = None  # first stop signal received, or None
        self.previous = {}  # signal -> handler to restore on exit (outermost instance only)
        self.root = self

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        if StopRequests._outermost is not None:
            self.root = StopRequests._outermost
            return self
        for signum in STOP_SIGNALS:
            if signal.getsignal(signum) is not signal.SIG_IGN:
                self.previous[signum] = signal.signal(signum, self._record)
        StopRequests._outermost = self
        return self

    def _record(self, signum, frame):
        if self.signum is None:
            self.signum = signum

    def check(self, where):
        """Raise Interrupted when a stop signal arrived; where: what the run was doing ("at t = 1.5", ...)."""
        signum = self.root.signum
        if signum is None:
            return
        if signum == signal.SIGINT:
            raise Interrupted(f"interrupted {where}", signum)
        raise Interrupted(f"interrupted by {signal.Signals(signum).name} {where}", signum)

    def __exit__(self, *exc):
        if StopRequests._outermost is self:
            for signum, handler in self.previous.items():  # None: a handler installed outside Python
                signal.signal(signum, signal.SIG_DFL if handler is None else handler)
            StopRequests._outermost = None
        return False
