"""What the tests of the native FMUs share: building them once per session, and driving one FMU through fmpy
with its messages recorded."""
import functools
import random
import tempfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from auv_cosim.builder.native import build_native
from auv_cosim.master.slaves import Log
from tests.shared_builds import built_once

FMI_ERROR = 3
# fmpy's logger proxy (fmpy.logging.addLoggerProxy, which formats the variadic message in C) forwards to one
# Python logger per process, the one set up last: every Log made here records into MESSAGES, instances told
# apart by name, and is kept alive, so that whichever is current (a master's run may set up its own in
# between) its callback exists
MESSAGES = []
_LOGS = []


@functools.lru_cache(maxsize=None)
def native_folder(fmu_dir):
    """<fmu_dir>/native with every native FMU and native system, built once per session (for all its processes)
    from the session's pythonfmu FMUs; the fixture native_fmu_dir (tests/conftest.py) returns it."""
    return built_once(Path(fmu_dir) / "native", lambda folder: build_native(folder, fmu_dir))


# the FMUs extracted for Driven, in one folder removed when the test session ends (the libraries stay loaded
# until then, so not earlier)
_EXTRACTED = tempfile.TemporaryDirectory(prefix="auvcosim_native_test_")


@functools.lru_cache(maxsize=None)
def _extracted(path):
    return extract(str(path), tempfile.mkdtemp(dir=_EXTRACTED.name)), read_model_description(str(path))


class Driven:
    """One instance of an FMU in fmpy, with its log, its model description and its variables by name."""

    def __init__(self, path, name="fmu"):
        self.unzipped, self.md = _extracted(Path(path))
        self.name = name
        self.first_message = len(MESSAGES)
        log = Log()
        log.messages = MESSAGES
        _LOGS.append(log)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipped,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(False, log.callbacks, False)
        self.variables = {v.name: v for v in self.md.modelVariables}

    def vr(self, name):
        return self.variables[name].valueReference

    def names(self, causality):
        return [v.name for v in self.md.modelVariables if v.causality == causality]

    def status(self, call, *args):
        """The FMI status of a call of the FMU2Slave method call (0 when it returned fmi2OK)."""
        try:
            getattr(self.fmu, call)(*args)
        except Exception as error:
            return getattr(error, "status", -1)
        return 0

    def errors(self):
        """The error messages this instance logged."""
        return [text for instance, status, text in MESSAGES[self.first_message:]
                if status >= FMI_ERROR and instance == self.name]

    def set(self, name, value):
        """Set one variable by name, with the setter of its type."""
        kind = self.variables[name].type
        setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
                  "String": self.fmu.setString}[kind]
        setter([self.vr(name)], [value])

    def initialise(self, parameters=(), start=0.0):
        self.fmu.setupExperiment(startTime=start)
        self.fmu.enterInitializationMode()
        for name, value in dict(parameters).items():
            self.set(name, value)
        return self.status("exitInitializationMode")

    def outputs(self):
        return self.fmu.getReal([self.vr(n) for n in self.names("output")])

    def free(self):
        self.fmu.fmi2FreeInstance(self.fmu.component)  # without fmpy's dlclose (pythonfmu libraries stay loaded)


def recorded_inputs(count, steps, seed, scale=3.0):
    """steps rows of count input values, uniform in (-scale, scale), from a seeded generator."""
    rng = random.Random(seed)
    return [[rng.uniform(-scale, scale) for _ in range(count)] for _ in range(steps)]


def run(path, parameters=(), inputs=(), h=1e-3, start=0.0, name="fmu"):
    """The outputs after initialisation and after each step of one run with the recorded inputs."""
    driven = Driven(path, name)
    try:
        assert driven.initialise(parameters, start) == 0, driven.errors()
        rows = [driven.outputs()]
        input_vrs = [driven.vr(n) for n in driven.names("input")]
        for n, row in enumerate(inputs):
            if input_vrs:
                driven.fmu.setReal(input_vrs, row)
            driven.fmu.doStep(start + n * h, h)
            rows.append(driven.outputs())
        return rows
    finally:
        driven.free()
