"""A reusable master: one system, its FMUs extracted and instantiated once, run many times.

auv_cosim.master.simulate extracts, instantiates and frees every FMU for each run. A
Session does that once and starts every further run from fmi2Reset: the instance
is back in the "instantiated" state with every variable at its start value, then
gets the same calls a fresh instance gets from simulate (fmi2SetupExperiment,
fmi2EnterInitializationMode, the archive's parameter bindings, then the run's
own values, the exits in Element order), so a run gives the numbers simulate gives
for the archive with those parameters bound, bit for bit (tests/test_sweep.py).

Why reset, not a saved FMU state (measured, docs/sweeps.md): the FMUs refuse a state
taken with other fixed parameters (auv_cosim.fmi.slave), and a run of a sweep differs
from the last in its parameters, so a saved state could only start runs whose
parameters are those it was taken with.

Why reuse at all (measured, docs/design/sweeps-on-dask.md): pythonfmu puts the
FMU's resources/ at sys.path[0] on every fmi2Instantiate and never removes it, and
instantiating costs ~16 times a reset; reusing one instance has neither cost.

After fmi2Fatal no instance of that FMU may be called again, not even freed (FMI 2.0): the
session is then unusable (usable is False) and a new Session, a new extraction with its own
copy of the libraries, takes its place (auv_cosim.study.sweep.worker).
"""
import shutil
import tempfile
from pathlib import Path

from auv_cosim.master.plan import grid
from auv_cosim.master.recorders import TableRecorder
from auv_cosim.master.run import _extract, load_slaves, run_slaves, set_up
from auv_cosim.master.slaves import Log
from auv_cosim.master.stepping import COUPLINGS
from auv_cosim.ssp_format.reader import Parameter, SspError, read_ssp

SSV_TYPES = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
             "String": "String"}  # FMU variable type -> the SSV type of a binding that sets it


class Session:
    """One .ssp system with its FMUs extracted (at construction) and instantiated (at the first run) once.

    Use as a context manager, or call close(): it terminates and frees the instances and removes the
    extracted FMUs.
    """

    def __init__(self, archive):
        self.structure = read_ssp(Path(archive))
        self.workdir = Path(tempfile.mkdtemp(prefix="auvcosim_session_"))
        self.log = Log()
        try:
            self.slaves = load_slaves(self.structure, _extract(self.structure, self.workdir), self.log)
        except BaseException:
            shutil.rmtree(self.workdir, ignore_errors=True)
            raise
        self.by_name = {slave.name: slave for slave in self.slaves}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def parameter(self, component, name, value):
        """The binding that sets parameter name of component to value, checked against the FMU's variable."""
        slave = self.by_name.get(component)
        if slave is None:
            raise SspError(f"unknown component {component!r} (components: {', '.join(self.by_name)})")
        variable = slave.variables.get(name)
        if variable is None or variable.causality != "parameter":
            known = ", ".join(v for v, var in slave.variables.items() if var.causality == "parameter")
            raise SspError(f"{slave.label}: {name!r} is not a parameter (parameters: {known})")
        return Parameter(name, SSV_TYPES[variable.type], value, "sweep")

    def run(self, parameters=(), stop_time=None, step=None, coupling="gauss-seidel", outputs=None):
        """One run with parameters [(component, parameter, value)] set after the archive's bindings; returns the
        structured array simulate returns. A CosimError carries the rows before the failure as .partial."""
        if coupling not in COUPLINGS:
            raise SspError(f"coupling {coupling!r} is not one of {', '.join(COUPLINGS)}")
        if not self.usable:
            raise SspError(f"{self.structure.path.name}: an FMU reported fmi2Fatal in an earlier run; its instances "
                           "may not be called again (start a new Session)")
        extra = {slave.name: [] for slave in self.slaves}
        for component, name, value in parameters:
            extra[component].append(self.parameter(component, name, value))
        recorder = TableRecorder()
        self.log.messages.clear()  # an error message names this run's failure only
        self.log.claim()

        def begin(start, stop):
            for slave in self.slaves:
                self._restart(slave)
                set_up(slave, slave.component.parameters + extra[slave.name], start, stop)

        try:
            run_slaves(self.structure, self.slaves, grid(self.structure, stop_time, step), [recorder], coupling,
                       outputs, False, begin)
        except Exception as error:
            if recorder.table is not None and recorder.rows:
                error.partial = recorder.result()
            raise
        return recorder.result()

    @property
    def usable(self):
        """False once an FMU of the session reported fmi2Fatal."""
        return not any(slave.fatal for slave in self.slaves)

    def _restart(self, slave):
        """fmi2Reset of the slave's instance; a new instance the first time."""
        if slave.fmu is None:
            slave.instantiate(self.log.callbacks)
            return
        slave.initialized = False
        slave.call("fmi2Reset", slave.fmu.reset)

    def close(self):
        for slave in self.slaves:
            slave.release()
        shutil.rmtree(self.workdir, ignore_errors=True)
