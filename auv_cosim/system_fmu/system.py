"""The inner FMUs of one system FMU instance, run as auv-cosim's master runs a system.

The system FMU holds its system's FMUs unpacked in resources/fmus/ and, in
resources/system.json, what the project's master computed from the SSD when the FMU
was built (auv_cosim.builder.system_fmus): the components in SSD Element order, their
Real outputs (the result columns, one per output, in the CSV's order), their
connected inputs with the columns they read and the connections' factor and offset,
and their parameter bindings.

Initialisation and stepping are those of auv_cosim.master.run: every component is set
up and enters initialisation mode and gets its parameters; the components exit
initialisation mode in Element order, each after its inputs were set from the
outputs of those already exited; then each step [t_n, t_n+1], t_n = t0 + n h, runs
the master's own stepping loop (auv_cosim.master.stepping, bundled in the FMU) over
the components, in the chosen coupling, a component with a step of its own (its "factor" base steps,
the SSD's osp:StepSizeHint) once per period with its outputs held in between. The loop runs in C from the library the FMU
ships compiled for linux64 (master_loop.c), else in Python, with the same numbers.
"""
import base64
import ctypes
import math
from pathlib import Path

from auv_cosim.master.stepping import CHUNK, c_stepper, load_loop, python_stepper, reads_current_row
from auv_cosim.system_fmu.fmi2 import STATUS, FmiCallError, Instance, Library, Messages, platform_folder

SUPPORT_LIBRARY = "system_support-{platform}.so"  # master_loop.c and format_logger.c, compiled by the build
_LIBRARIES = {}  # FMU folder -> Library: an FMU's library is loaded once per process and never unloaded


class InnerFailure(Exception):
    """An inner FMU refused a call; the message names the component, its FMU, the call, the time and why."""


class Wiring:
    """The plan auv_cosim.master.stepping runs: per component its inputs and the columns of its outputs."""

    def __init__(self, components, coupling):
        self.factors = [c["factor"] for c in components]  # base steps per communication step of each component
        self.inputs = [[tuple(entry) for entry in c["inputs"]] for c in components]
        self.blocks = [(c["first_column"], [name for name, _ in c["outputs"]]) for c in components]
        self.coupling = coupling

    def reads_current_row(self, source, target):
        return reads_current_row(self.coupling, source, target)


def support_library(resources):
    """(run_steps, format_logger) of the library the FMU ships for this platform, or (None, None)."""
    path = Path(resources) / SUPPORT_LIBRARY.format(platform=platform_folder())
    if not path.is_file():
        return None, None
    try:
        run_steps = load_loop(path)
        return run_steps, ctypes.PyDLL(str(path)).format_logger
    except (OSError, AttributeError):
        return None, None


class System:
    """The inner FMU instances of one system FMU instance, from instantiation to free."""

    def __init__(self, config, resources, name):
        self.config = config
        self.resources = Path(resources)
        self.name = name
        self.components = config["components"]
        self.start_time, self.step_size = config["start_time"], config["step_size"]
        self.width = max(config["width"], 1)
        self.buffer = (ctypes.c_double * ((CHUNK + 1) * self.width))()  # CHUNK + 1 rows of outputs
        self.current = 0  # the outputs at the current time are buffer[current:current + width]
        self.steps_done = 0  # the current time is start_time + steps_done * step_size
        self.run_steps, format_logger = support_library(self.resources)
        self.messages = Messages(format_logger)
        self.instances = []
        self.advance = None
        self.steps = None  # base steps from the start to the stop time fmi2SetupExperiment gave (None: none given)

    # -- messages ------------------------------------------------------------------
    def _label(self, index):
        component = self.components[index]
        return f"component {component['name']!r} ({component['fmu']})"

    def _failure(self, index, call, t, status=None):
        """InnerFailure for a call of component index, with the messages it logged."""
        name = self.components[index]["name"]
        own = [(status_, text) for instance, status_, text in self.messages.entries if instance == name]
        self.messages.entries = [entry for entry in self.messages.entries if entry[0] != name]
        errors = [text for status_, text in own if status_ >= 3] or [text for _, text in own[-1:]]
        why = " | ".join(errors) or "no message logged"
        with_status = f" with {STATUS[status]}" if status is not None and 0 <= status < len(STATUS) else ""
        where = f" at t = {t!r}" if t is not None else ""
        return InnerFailure(f"{self._label(index)}: {call} failed{with_status}{where}: {why}")

    def _each(self, call, t, action):
        for index, instance in enumerate(self.instances):
            try:
                action(index, instance)
            except FmiCallError as error:
                raise self._failure(index, error.call if call is None else call, t, error.status) from None

    # -- life cycle ----------------------------------------------------------------
    def instantiate(self):
        for index, component in enumerate(self.components):
            folder = self.resources / component["folder"]
            try:
                library = _LIBRARIES.get(folder) or _LIBRARIES.setdefault(folder, Library(
                    folder, component["model_identifier"]))
                instance = Instance(library, component["name"], component["guid"], folder, self.messages,
                                    dict(component["outputs"]))
            except OSError as error:
                raise InnerFailure(f"{self._label(index)}: cannot load its binary: {error}") from None
            except FmiCallError as error:
                raise self._failure(index, error.call, None) from None
            self.instances.append(instance)

    def start(self, stop_time, parameters, coupling):
        """Set up, parameterise and initialise every component (in Element order), ready to step.

        parameters: per component, [(FMI type, value reference, value, name)] in binding order.
        """
        t0 = self.start_time
        self.steps = None if stop_time is None else math.floor((stop_time - t0) / self.step_size + 1e-6)
        self._each("fmi2SetupExperiment", t0, lambda i, instance: instance.setup_experiment(t0, stop_time))
        self._each("fmi2EnterInitializationMode", t0, lambda i, instance: instance.enter_initialization_mode())
        for index, instance in enumerate(self.instances):
            for kind, vr, value, name in parameters[index]:
                try:
                    instance.set_values(kind, [vr], [value])
                except FmiCallError as error:
                    raise self._failure(index, f"setting parameter {name} = {value!r}: fmi2Set{kind}", t0,
                                        error.status) from None
        self._initialise(t0)
        self.steps_done = 0
        self.use_coupling(coupling)

    def _initialise(self, t0):
        """Exit initialisation in Element order, feeding each component the outputs of those already exited
        (auv_cosim.master.run's order and arithmetic)."""
        self.current, row = 0, self.buffer
        for index, (instance, component) in enumerate(zip(self.instances, self.components)):
            ready = [entry for entry in component["inputs"] if entry[0] < index]
            try:
                if ready:
                    instance.set_values("Real", [vr for _, _, vr, _, _ in ready],
                                        [row[column] * factor + offset for _, column, _, factor, offset in ready])
                instance.exit_initialization_mode()
                if component["outputs"]:
                    instance.get_reals([vr for _, vr in component["outputs"]],
                                       ctypes.addressof(row) + 8 * component["first_column"])
            except FmiCallError as error:
                call = "fmi2SetReal (inputs before exitInitializationMode)" if error.call == "fmi2SetReal" \
                    else error.call
                raise self._failure(index, call, t0, error.status) from None

    def use_coupling(self, coupling):
        wiring = Wiring(self.components, coupling)
        base = ctypes.addressof(self.buffer)
        if self.run_steps is not None:
            self.advance = c_stepper(self.instances, wiring, base, self.width, self.start_time, self.step_size,
                                     self.run_steps, steps=self.steps)
        else:
            self.advance = python_stepper(self.instances, wiring, base, self.width, CHUNK + 1, self.start_time,
                                          self.step_size, steps=self.steps)

    def outputs(self):
        """The outputs at the current time, one per result column."""
        return self.buffer[self.current:self.current + self.width]

    def step(self, count):
        """Run count steps of the system; InnerFailure names the first call that failed (the outputs then
        hold those after the last complete step).

        Step n writes its row below the current one; the current row goes back to the top only when the
        buffer is full, so a step of one system step copies nothing.
        """
        width, last_row = self.width, CHUNK
        end = self.steps_done + count
        while self.steps_done < end:
            row = self.current // width
            if row == last_row:
                ctypes.memmove(self.buffer, ctypes.addressof(self.buffer) + 8 * self.current, 8 * width)
                self.current = row = 0
            n = self.steps_done
            last = min(end, n + last_row - row)
            failure = self.advance(n - row, n + 1, last)
            done = last if failure is None else failure[0] - 1
            self.current += width * (done - n)
            self.steps_done = done
            if failure is not None:
                step, index, call, status = failure
                t = self.start_time + (step - 1) * self.step_size
                if status == 4:
                    self.instances[index].fatal = True
                name = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")[call]
                raise self._failure(index, name, t + self.step_size if call == 2 else t, status)

    # -- FMU state -------------------------------------------------------------------
    def state(self):
        """The run's state: the step count, the outputs and every inner FMU's serialised state (base64)."""
        inner = []
        self._each(None, None, lambda i, instance: inner.append(base64.b64encode(instance.get_state()).decode()))
        return {"steps_done": self.steps_done, "row": self.outputs(), "inner": inner}

    def restore(self, state, coupling):
        """Set a state of state(): all inner FMUs or, when one refuses, none (each gets its state back)."""
        before = self.state() if self.advance is not None else None
        try:
            self._each(None, None, lambda i, instance: instance.set_state(base64.b64decode(state["inner"][i])))
        except InnerFailure:
            if before is not None:
                for instance, data in zip(self.instances, before["inner"]):
                    instance.set_state(base64.b64decode(data))
            raise
        self.steps_done, self.current = state["steps_done"], 0
        self.buffer[:self.width] = state["row"]
        self.use_coupling(coupling)

    def terminate(self):
        self._each("fmi2Terminate", None, lambda i, instance: instance.terminate())

    def free(self):
        for instance in self.instances:
            instance.free()
        self.instances = []
