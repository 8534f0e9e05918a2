"""Small FMUs as a user would bring them from another tool, built with pythonfmu: controllers whose variables
are named otherwise than the project's, with other units or without the output the plant reads, and a
one-step delay. Each is a few lines of Python; the units pythonfmu cannot declare are written into the model
description afterwards (UnitDefinitions with their BaseUnit, as FMI 2.0 defines them)."""
import re
import textwrap
import zipfile
from pathlib import Path

from pythonfmu import FmuBuilder

from auv_cosim.builder.fmus import compile_shim, complete_fmu

HEADING_P = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

class {name}(Fmi2Slave):
    """A proportional heading controller: {output} = -gain * ({state} - {reference}) * scale."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = 0.5
        self.{state} = 0.0
        self.{reference} = 0.0
        self.{output} = 0.0
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("{state}", causality=Fmi2Causality.input))
        self.register_variable(Real("{reference}", causality=Fmi2Causality.input))
        self.register_variable(Real("{output}", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.{output} = -self.gain * (self.{state} - self.{reference}) * {scale}

    def do_step(self, current_time, step_size):
        self.{output} = -self.gain * (self.{state} - self.{reference}) * {scale}
        return True
'''

WATCHDOG = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

class Watchdog(Fmi2Slave):
    """HeadingP on x3, x_r3 -> u that gives up (logs an error, which the project's status shim returns as
    fmi2Error: pythonfmu alone has no way to) once the sway speed |x1| passes sway_limit."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = -2.0
        self.sway_limit = 0.1
        self.x1 = self.x3 = self.x_r3 = self.u = 0.0
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("sway_limit", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        for name in ("x1", "x3", "x_r3"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.register_variable(Real("u", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if abs(self.x1) > self.sway_limit:
            self.log(f"sway speed x1 = {self.x1} beyond sway_limit = {self.sway_limit}", Fmi2Status.error)
            return True
        self.u = -self.gain * (self.x3 - self.x_r3)
        return True
'''

DELAY = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real

class Delay(Fmi2Slave):
    """One step of delay: after the step [t_n, t_n+1], out holds the input the step started from."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.signal = 0.0
        self.delayed = 0.0
        self.register_variable(Real("signal", causality=Fmi2Causality.input))
        self.register_variable(Real("delayed", causality=Fmi2Causality.output))
        self.held = 0.0

    def exit_initialization_mode(self):
        self.delayed = self.held = self.signal

    def do_step(self, current_time, step_size):
        self.delayed, self.held = self.held, self.signal
        return True
'''

DEGREE = 0.017453292519943295  # rad per degree


def _attributes(values):
    return " ".join(f'{key}="{value!r}"' for key, value in values.items())


def _rewritten(path, edit):
    """The FMU at path with its modelDescription.xml passed through edit (text to text)."""
    with zipfile.ZipFile(path) as fmu:
        entries = {info: fmu.read(info) for info in fmu.infolist()}
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as fmu:
        for info, data in entries.items():
            fmu.writestr(info, edit(data.decode()).encode() if info.filename == "modelDescription.xml" else data)
    return Path(path)


def _with_units(path, units):
    """Rewrite the FMU at path with units {variable: (unit, BaseUnit attributes)} declared."""
    def edit(text):
        definitions = "<UnitDefinitions>" + "".join(f'<Unit name="{unit}"><BaseUnit {_attributes(base)}/></Unit>'
                                                    for unit, base in dict(units.values()).items()) + "</UnitDefinitions>"
        text = re.sub(r"(<(LogCategories|DefaultExperiment|ModelVariables)\b)", definitions + r"\1", text, count=1)
        for variable, (unit, _) in units.items():
            text = re.sub(rf'(name="{variable}".*?<Real\b)', rf'\1 unit="{unit}"', text, count=1, flags=re.S)
        return text

    return _rewritten(path, edit)


def _build(folder, name, source, units=None):
    script = Path(folder) / f"{name.lower()}.py"
    script.write_text(textwrap.dedent(source))
    path = Path(FmuBuilder.build_FMU(script, dest=folder, needsExecutionTool=False))
    return _with_units(path, units) if units else path


def _with_shim(path, folder):
    """The pythonfmu FMU at path with the project's status shim as its binary (fmi2Error for a logged error)."""
    complete_fmu(path, compile_shim(folder))
    return _rewritten(path, lambda text: re.sub(r"<UnitDefinitions\s*/>", "", text))  # none: FMI 2.0 wants 1 or more


def build_user_fmus(folder):
    """{role: path} of the user FMUs, built into folder."""
    folder = Path(folder)
    heading = dict(state="yaw", reference="yaw_ref", output="rudder", scale="1.0")
    return {
        "renamed": _build(folder, "HeadingP", HEADING_P.format(name="HeadingP", **heading)),
        "degrees": _build(folder, "HeadingPDeg", HEADING_P.format(
            name="HeadingPDeg", state="x3", reference="x_r3", output="u", scale=repr(1 / DEGREE)),
            {"u": ("deg", {"rad": 1, "factor": DEGREE})}),
        "metres": _build(folder, "HeadingPMetre", HEADING_P.format(
            name="HeadingPMetre", state="x3", reference="x_r3", output="u", scale="1.0"),
            {"u": ("m", {"m": 1})}),
        "plain": _build(folder, "PlainP", HEADING_P.format(name="PlainP", state="x3", reference="x_r3", output="u",
                                                           scale="1.0")),
        "watchdog": _with_shim(_build(folder, "Watchdog", WATCHDOG), folder),
        "delay": _build(folder, "Delay", DELAY),
    }
