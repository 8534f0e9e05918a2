"""A small fmpy-based driver for one FMU instance, used by the FMU tests."""
import shutil

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class FmuInstance:
    """One instantiated co-simulation FMU, addressed by variable name."""

    _count = 0

    def __init__(self, path, start_time=0.0, **parameters):
        FmuInstance._count += 1
        self.description = read_model_description(str(path))
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.slave = FMU2Slave(guid=self.description.guid, unzipDirectory=extract(str(path)),
                               modelIdentifier=self.description.coSimulation.modelIdentifier,
                               instanceName=f"{path.stem}{FmuInstance._count}")
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        self.set(**parameters)

    def set(self, **values):
        for name, value in values.items():
            variable = self.variables[name]
            setter = {"Real": self.slave.setReal, "Integer": self.slave.setInteger,
                      "Boolean": self.slave.setBoolean, "String": self.slave.setString}[variable.type]
            setter([variable.valueReference], [value])

    def get(self, *names):
        return self.slave.getReal([self.variables[name].valueReference for name in names])

    def initialize(self, **inputs):
        self.set(**inputs)
        self.slave.exitInitializationMode()
        return self

    def step(self, t, h, **inputs):
        self.set(**inputs)
        self.slave.doStep(t, h)

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.slave.unzipDirectory, ignore_errors=True)
