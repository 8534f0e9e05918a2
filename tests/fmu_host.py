"""A worker process that drives FMUs through fmpy, or systems through the master, for the robustness
tests, and its client.

    python tests/fmu_host.py FOLDER

extracts the FMUs into FOLDER, reads one JSON request per line on stdin and answers one JSON line on stdout:
request  {"fmu": path, "calls": [[operation, arguments...], ...]}
response {"results": [{"call": operation, "status": s, "log": [[status, message], ...],
                       "value": ...}, ...]}
Operations act on one instance of the FMU:
    ["instantiate"]                       fmi2Instantiate (a logger collects the messages)
    ["setup", start_time]                 fmi2SetupExperiment
    ["enter"], ["exit"]                   fmi2Enter/ExitInitializationMode
    ["set", {name: value}]                fmi2Set<Type> by variable name
    ["set_references", type, [vr], [value]], ["get_references", type, [vr]]
    ["get", [name, ...]]                  fmi2GetReal: value = the values
    ["get_outputs"]                       fmi2GetReal of every Real output: value = {name: value}
    ["step", t, h]                        fmi2DoStep(t, h)
    ["step_at_state_time", index, h]      fmi2DoStep(t, h) from the time t the FMU state taken (a project FMU's) holds
    ["get_state"]                         fmi2GetFMUstate: value = an index into the states taken
    ["set_state", index]                  fmi2SetFMUstate
    ["serialize", index]                  fmi2SerializeFMUstate: value = the bytes as hex
    ["deserialize", hex]                  fmi2DeSerializeFMUstate: value = a new state index
    ["set_string_bytes", vr, hex]         fmi2SetString of one value given as raw bytes (any encoding)
    ["set_null_state"]                    fmi2SetFMUstate(c, NULL)
    ["fmi", function, t]                  any fmi2 function through the bare C function, with plain arguments
                                          (see _Instance.fmi); t: the communication point of fmi2DoStep
A request {"system": path, "stop_time": T} runs the .ssp with auv_cosim.master.simulate instead:
response {"outcome": "ran", "finite": all values finite, "rows": n}, or {"outcome":
"SspError" or "CosimError", "message": ...}, or {"outcome": "unexpected", "message": ...}
for any other exception.
The status is the fmi2Status returned (0 also for warnings); the calls stop after
the first status >= fmi2Error unless the request has "go_on": true. The instance is
freed after the request. NaN and infinities travel as JSON's NaN and Infinity.
The client side, :class:`FmuHost`, keeps one worker alive across cases, restarts it
when it dies, and reports a hang (no answer within the timeout) or a crash.
"""
import json
import os
import select
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve()
ERROR = 3  # fmi2Error
FATAL = 4  # fmi2Fatal
_TAKEN = object()  # stands for the address of the FMU state a bare call gives (_Instance.fmi)


# -- the worker ------------------------------------------------------------------------
class _Instance:
    """One FMU instance under fmpy, with its log."""

    def __init__(self, description, slave):
        """slave: the FMU's FMU2Slave (fmpy's handle of the binary), with no instance: one per FMU for all requests,
        since fmpy takes 3 ms to set up the binary's functions for each new one."""
        from ctypes import byref

        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        from fmpy.logging import addLoggerProxy

        self.description = description
        self.variables = {v.name: v for v in description.modelVariables}
        self.log = []
        self.states = []
        self.slave = slave
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        addLoggerProxy(byref(self.callbacks))  # formats the printf-style message natively

    def _logger(self, environment, instance, status, category, message):
        self.log.append([status, message.decode("utf-8", "replace")])

    def _setter(self, kind):
        return {"Real": self.slave.setReal, "Integer": self.slave.setInteger, "Boolean": self.slave.setBoolean,
                "String": self.slave.setString}[kind]

    def _getter(self, kind):
        return {"Real": self.slave.getReal, "Integer": self.slave.getInteger, "Boolean": self.slave.getBoolean,
                "String": self.slave.getString}[kind]

    def call(self, operation, *arguments):
        slave = self.slave
        if operation == "instantiate":
            return slave.instantiate(callbacks=self.callbacks)
        if operation == "setup":
            return slave.setupExperiment(startTime=arguments[0])
        if operation == "enter":
            return slave.enterInitializationMode()
        if operation == "exit":
            return slave.exitInitializationMode()
        if operation == "set":
            for name, value in arguments[0].items():
                variable = self.variables[name]
                self._setter(variable.type)([variable.valueReference], [value])
            return None
        if operation == "set_references":
            kind, references, values = arguments
            return self._setter(kind)(references, values)
        if operation == "get_references":
            kind, references = arguments
            values = self._getter(kind)(references)
            return [value.decode("utf-8") if isinstance(value, bytes) else value for value in values]
        if operation == "get":
            return list(slave.getReal([self.variables[name].valueReference for name in arguments[0]]))
        if operation == "get_outputs":
            outputs = [v for v in self.description.modelVariables if v.causality == "output" and v.type == "Real"]
            return dict(zip((v.name for v in outputs), slave.getReal([v.valueReference for v in outputs])))
        if operation == "step":
            return slave.doStep(arguments[0], arguments[1])
        if operation == "step_at_state_time":
            payload = bytes(slave.serializeFMUstate(self.states[arguments[0]])).split(b"\n", 1)[1]
            return slave.doStep(json.loads(payload)["time"], arguments[1])
        if operation == "get_state":
            self.states.append(slave.getFMUstate())
            return len(self.states) - 1
        if operation == "set_state":
            return slave.setFMUstate(self.states[arguments[0]])
        if operation == "serialize":
            return slave.serializeFMUstate(self.states[arguments[0]]).hex()
        if operation == "deserialize":
            self.states.append(slave.deSerializeFMUstate(bytes.fromhex(arguments[0])))
            return len(self.states) - 1
        if operation in ("set_string_bytes", "set_null_state"):
            return self._raw(operation, *arguments)
        if operation == "fmi":
            return self.fmi(*arguments)
        raise ValueError(f"unknown operation {operation!r}")

    def _raw(self, operation, *arguments):
        """A call through the bare C function, past fmpy's argument conversion; raises on a status >= fmi2Error."""
        import ctypes

        from fmpy.fmi1 import FMICallException

        library, component = self.slave.dll, self.slave.component
        if operation == "set_string_bytes":
            reference, data = arguments
            status = library.fmi2SetString(ctypes.c_void_p(component), (ctypes.c_uint * 1)(reference),
                                           ctypes.c_size_t(1), (ctypes.c_char_p * 1)(bytes.fromhex(data)))
        else:
            status = library.fmi2SetFMUstate(ctypes.c_void_p(component), ctypes.c_void_p(None))
        if status >= ERROR:
            raise FMICallException(operation, status)
        return None

    def fmi(self, function, t=0.0):
        """Call the fmi2 function by its bare C symbol with plain arguments: the first Real output to get, the
        first Real input (or nothing) to set, nothing of the other types, the last FMU state taken, the status
        kinds each status function is meant for; fmi2DoStep from t by 0.1. Raises on a status >= fmi2Error."""
        import ctypes

        from fmpy.fmi1 import FMICallException

        # the FMU's binary again, whose functions have no argument types yet (fmpy set those of its handle)
        library, component = ctypes.CDLL(self.slave.dll._name), ctypes.c_void_p(self.slave.component)
        if function in ("fmi2GetTypesPlatform", "fmi2GetVersion"):
            getattr(library, function).restype = ctypes.c_char_p
            return getattr(library, function)().decode()
        status = self._fmi_call(ctypes, library, component, function, t)
        if function == "fmi2FreeInstance":
            self.slave.component = None
            return None
        if status >= ERROR:
            raise FMICallException(function, status)
        return status

    def _fmi_call(self, ctypes, library, component, function, t):
        """The status of one bare fmi2 call (see fmi)."""
        real, size, pointer = ctypes.c_double, ctypes.c_size_t, ctypes.c_void_p
        outputs = [v.valueReference for v in self.description.modelVariables if v.causality == "output"]
        inputs = [v for v in self.description.modelVariables if v.causality == "input" and v.type == "Real"]
        one = (ctypes.c_uint * 1)(outputs[0])
        values, orders, value = (real * 1)(0.0), (ctypes.c_int * 1)(1), real(0.0)
        state = self.states[-1] if self.states else pointer(None)
        call = getattr(library, function)
        if function in ("fmi2GetReal", "fmi2GetDirectionalDerivative", "fmi2GetRealOutputDerivatives",
                        "fmi2SetRealInputDerivatives"):
            arguments = {"fmi2GetReal": (one, size(1), values),
                         "fmi2GetDirectionalDerivative": (one, size(1), one, size(1), values, values)}.get(
                function, (one, size(1), orders, values))
        elif function == "fmi2SetReal":
            setting = (ctypes.c_uint * 1)(inputs[0].valueReference) if inputs else one
            arguments = (setting, size(len(inputs[:1])), (real * 1)(float(inputs[0].start) if inputs else 0.0))
        elif function.startswith(("fmi2Get", "fmi2Set")) and function[7:] in ("Integer", "Boolean", "String"):
            arguments = (one, size(0), (ctypes.c_int * 1)(0) if function[7:] != "String" else (pointer * 1)())
        else:
            arguments = self._state_arguments(ctypes, library, component, function, state, t)
        if function == "fmi2FreeInstance":
            call(component)
            return 0
        taken = pointer(None)  # the FMU state fmi2GetFMUstate and fmi2DeSerializeFMUstate give
        status = call(component, *(ctypes.byref(taken) if argument is _TAKEN else argument for argument in arguments))
        if taken.value:
            self.states.append(taken)
        return status

    def _state_arguments(self, ctypes, library, component, function, state, t):
        """The arguments after the component of the fmi2 functions that are no getter or setter of variables."""
        real, size, pointer = ctypes.c_double, ctypes.c_size_t, ctypes.c_void_p
        if function in ("fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"):
            length = size(0)
            library.fmi2SerializedFMUstateSize(component, state, ctypes.byref(length))
            data = ctypes.create_string_buffer(length.value)
            library.fmi2SerializeFMUstate(component, state, data, length)
            if function == "fmi2SerializeFMUstate":
                return state, data, length
            return data, length, _TAKEN
        status_kinds = {"fmi2GetStatus": 0, "fmi2GetRealStatus": 2, "fmi2GetIntegerStatus": 0,
                        "fmi2GetBooleanStatus": 3, "fmi2GetStringStatus": 1}
        if function in status_kinds:
            return ctypes.c_int(status_kinds[function]), ctypes.byref(real(0.0))
        if function == "fmi2GetFMUstate":
            return (_TAKEN,)
        if function == "fmi2FreeFMUstate":
            return (ctypes.byref(self.states.pop() if self.states else pointer(None)),)
        return {"fmi2SetDebugLogging": (ctypes.c_int(1), size(0), pointer(None)),
                "fmi2SetupExperiment": (ctypes.c_int(0), real(0.0), real(0.0), ctypes.c_int(0), real(0.0)),
                "fmi2SetFMUstate": (state,), "fmi2SerializedFMUstateSize": (state, ctypes.byref(size(0))),
                "fmi2DoStep": (real(t), real(0.1), ctypes.c_int(1))}.get(function, ())

    def free(self):
        if self.slave.component is not None:
            for state in self.states:
                try:
                    self.slave.freeFMUstate(state)
                except Exception:  # a state refused when taken: nothing to free
                    pass
            try:
                self.slave.terminate()
            except Exception:  # terminate after an error may fail: the instance is freed anyway
                pass
            self.slave.fmi2FreeInstance(self.slave.component)
            self.slave.component = None  # the handle serves the FMU's next instance


def _serve(request, extracted, folder):
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    path = request["fmu"]
    if path not in extracted:
        description = read_model_description(path)
        unzipped = extract(path, unzipdir=str(folder / str(len(extracted))))
        slave = FMU2Slave(guid=description.guid, unzipDirectory=unzipped, instanceName="instance",
                          modelIdentifier=description.coSimulation.modelIdentifier)
        extracted[path] = (description, slave)
    instance = _Instance(*extracted[path])
    results = []
    try:
        for operation, *arguments in request["calls"]:
            before = len(instance.log)
            result = {"call": operation, "status": 0, "value": None}
            try:
                value = instance.call(operation, *arguments)
                result["value"] = value if isinstance(value, (int, float, str, list, dict)) else None
            except FMICallException as error:
                result["status"] = error.status
            result["log"] = instance.log[before:]
            results.append(result)
            if result["status"] >= ERROR and not request.get("go_on"):
                break
    finally:
        instance.free()
    return {"results": results}


def _serve_system(request):
    import numpy as np

    from auv_cosim.master import CosimError, simulate
    from auv_cosim.ssp_format.reader import SspError

    try:
        table = simulate(request["system"], stop_time=request.get("stop_time"))
    except (SspError, CosimError) as error:
        return {"outcome": type(error).__name__, "message": str(error)}
    except Exception as error:
        return {"outcome": "unexpected", "message": f"{type(error).__name__}: {error}"}
    finite = all(bool(np.isfinite(table[name]).all()) for name in table.dtype.names)
    return {"outcome": "ran", "finite": finite, "rows": len(table)}


def worker(folder):
    """Answer requests until stdin closes; the protocol has stdout to itself."""
    protocol = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # anything else written to stdout (an FMU, a library) goes to stderr
    extracted = {}
    for line in sys.stdin:
        try:
            request = json.loads(line)
            answer = _serve_system(request) if "system" in request else _serve(request, extracted, folder)
        except Exception as error:  # a broken request is the client's bug: report it, keep serving
            answer = {"error": f"{type(error).__name__}: {error}"}
        protocol.write(json.dumps(answer) + "\n")
        protocol.flush()


# -- the client ------------------------------------------------------------------------
class HostFailure(AssertionError):
    """The worker crashed or hung on a request."""


class FmuHost:
    """A worker process kept alive across requests; a crash or hang fails that request only."""

    def __init__(self, timeout=20.0):
        self.timeout = timeout
        self.process = None
        self.stderr = None
        self.folder = tempfile.TemporaryDirectory(prefix="fmu_host_")  # the extracted FMUs, whatever happens

    def _start(self):
        if self.stderr is not None:
            self.stderr.close()
        self.stderr = tempfile.TemporaryFile(mode="w+")
        workspace = tempfile.mkdtemp(dir=self.folder.name)
        self.process = subprocess.Popen([sys.executable, str(HERE), workspace], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, stderr=self.stderr, text=True, cwd=HERE.parent.parent)

    def alive(self):
        return self.process is not None and self.process.poll() is None

    def _exchange(self, message, what):
        """The worker's answer to message; HostFailure (naming what) if it crashes or does not answer in time."""
        if not self.alive():
            self._start()
        try:
            self.process.stdin.write(json.dumps(message) + "\n")
            self.process.stdin.flush()
            ready, _, _ = select.select([self.process.stdout], [], [], self.timeout)
            line = self.process.stdout.readline() if ready else None
        except BrokenPipeError:  # it died before reading the request
            line = ""
        if not line:
            hung = line is None
            if hung:
                self.process.kill()
            code = self.process.wait()
            self.process = None
            self.stderr.seek(0)
            tail = " | ".join(self.stderr.read().strip().splitlines()[-5:])
            failure = f"hung (no answer in {self.timeout} s)" if hung else f"crashed (exit code {code})"
            raise HostFailure(f"the FMU host {failure} on {what}: {tail}")
        answer = json.loads(line)
        if "error" in answer:
            raise ValueError(f"bad request to the FMU host: {answer['error']}")
        return answer

    def request(self, fmu, calls, go_on=False):
        """The results of the calls; HostFailure if the worker crashes or does not answer in time."""
        message = {"fmu": str(fmu), "calls": calls, "go_on": go_on}
        return self._exchange(message, f"{Path(fmu).name} {calls}")["results"]

    def simulate(self, system, stop_time=None):
        """The outcome of running the .ssp system (see the module docstring); HostFailure as for request."""
        return self._exchange({"system": str(system), "stop_time": stop_time}, f"system {system}")

    def close(self):
        if self.alive():
            self.process.stdin.close()
            self.process.wait(timeout=10)
        self.process = None
        if self.stderr is not None:
            self.stderr.close()
        self.folder.cleanup()


def run_calls(parameters=None, inputs=None, steps=(), start_time=0.0):
    """The calls of a whole run: instantiate, set up, parameters and inputs, initialise, then
    for each (h, inputs) of steps: set the inputs, doStep from the accumulated time, get the outputs."""
    calls = [["instantiate"], ["setup", start_time], ["enter"], ["set", dict(parameters or {})],
             ["set", dict(inputs or {})], ["exit"], ["get_outputs"]]
    t = start_time
    for h, step_inputs in steps:
        calls += [["set", dict(step_inputs)], ["step", t, h], ["get_outputs"]]
        t += h
    return calls


def initialised_calls(parameters=None, steps=()):
    """Instantiate, set up at 0, set the parameters, initialise, then each doStep (t, h) of steps."""
    calls = [["instantiate"], ["setup", 0.0], ["enter"], ["set", dict(parameters or {})], ["exit"]]
    return calls + [["step", t, h] for t, h in steps]


if __name__ == "__main__":
    worker(Path(sys.argv[1]))
