"""Cost per macro step of the same .ssp in four masters, and the floor of the FMU calls themselves.

    python benchmarks/bench_master.py [--fmus DIR] [--systems NAME ...] [--seconds S ...]

Masters: ours (auv_cosim.master), fmpy.ssp.simulation.simulate_ssp, Ecos (ecospy) and
OSP libcosim (libcosimpy). Each run is a fresh child process; its cost per step
is (wall(T) - wall(T/5)) / (steps(T) - steps(T/5)), which removes loading and
initialisation from every tool alike; each wall time is the fastest of --repeats runs
(the machine may be shared). The floor is the sum over the system's
FMUs of what one step costs when an FMU is driven alone in a loop through
fmpy's FMU2Slave: doStep only, and setReal(its connected inputs) + doStep +
getReal(its outputs). A tool that fails on a system is reported with the
reason and the run continues.

Targets: ours / Ecos <= 1.0 and ours / floor(set+doStep+get) <= 1.25.
"""
import argparse
import ctypes
import io
import json
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TOOLS = ("ours", "fmpy", "ecos", "libcosim")
DEFAULT_SYSTEMS = {"benchmark-fast-sta": 4.0, "auv-slow-sta": 20.0}  # name -> simulated seconds


def _run_ours(path, stop, step):
    from auv_cosim.master import simulate

    simulate(path, stop_time=stop, step=step)


def _run_fmpy(path, stop, step):
    from fmpy.ssp.simulation import simulate_ssp

    simulate_ssp(str(path), stop_time=stop, step_size=step)


def _run_ecos(path, stop, step):
    ctypes.CDLL(f"{sys.prefix}/lib/libtbb.so.12", mode=ctypes.RTLD_GLOBAL)
    import ecospy

    from auv_cosim.importers.drivers import ssp_parameter_set_names

    ecospy.EcosLib.set_log_level("warn")
    names = ssp_parameter_set_names(path)
    with ecospy.EcosSimulation(ssp_path=str(path), step_size=step) as simulation:
        if not simulation.init(0.0, names[0] if len(names) == 1 else None):
            raise RuntimeError(f"init failed: {ecospy.EcosLib.get_last_error()}")
        simulation.step(round(stop / step))  # all steps in one call: no Python overhead per step
        simulation.terminate()


def _run_libcosim(path, stop, step):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(path), step_size=round(step * 1e9))
    if not execution.step(round(stop / step)):  # all steps in one call: no Python overhead per step
        from libcosimpy._internal import get_last_error_message

        raise RuntimeError(f"step failed: {get_last_error_message()}")


def _run_floor(path, stop, step):
    """Per FMU of the system: µs per doStep alone and per setReal + doStep + getReal (fmpy FMU2Slave)."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    from auv_cosim.ssp_format.reader import read_ssp

    structure = read_ssp(path)
    steps = round(stop / step)
    costs = {}
    with tempfile.TemporaryDirectory() as folder, zipfile.ZipFile(path) as archive:
        for component in structure.components:
            target = Path(folder) / component.name
            zipfile.ZipFile(io.BytesIO(archive.read(component.source))).extractall(target)
            md = read_model_description(str(target))
            variables = {v.name: v for v in md.modelVariables}
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(target),
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=component.name)
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            for p in component.parameters:
                setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean,
                          "String": fmu.setString}[variables[p.name].type]
                setter([variables[p.name].valueReference], [p.value])
            fmu.exitInitializationMode()
            inputs = [variables[c.end_connector].valueReference for c in structure.connections
                      if c.end_element == component.name]
            values = [0.0] * len(inputs)
            outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
            began = time.perf_counter()
            for n in range(steps):
                fmu.doStep(n * step, step)
            do_step = (time.perf_counter() - began) / steps
            began = time.perf_counter()
            for n in range(steps, 2 * steps):
                if inputs:
                    fmu.setReal(inputs, values)
                fmu.doStep(n * step, step)
                fmu.getReal(outputs)
            full = (time.perf_counter() - began) / steps
            raw = _raw_calls(fmu, inputs, outputs, steps, step)
            fmu.terminate()
            fmu.fmi2FreeInstance(fmu.component)  # no dlclose of the pythonfmu library (see auv_cosim.master.slaves)
            costs[component.name] = (do_step * 1e6, full * 1e6, raw * 1e6)
    return costs


def _raw_calls(fmu, inputs, outputs, steps, step):
    """s per setReal + doStep + getReal through ctypes prototypes on the FMU's library (no fmpy wrappers)."""
    from auv_cosim.master.slaves import _c_do_step, _c_status_call, _raw

    set_real, get_real, do_step = (_raw(fmu, "fmi2SetReal", _c_status_call), _raw(fmu, "fmi2GetReal", _c_status_call),
                                   _raw(fmu, "fmi2DoStep", _c_do_step))
    in_vrs = (ctypes.c_uint * max(len(inputs), 1))(*inputs)
    out_vrs = (ctypes.c_uint * max(len(outputs), 1))(*outputs)
    in_values = (ctypes.c_double * max(len(inputs), 1))()
    out_values = (ctypes.c_double * max(len(outputs), 1))()
    c, n_in, n_out = fmu.component, len(inputs), len(outputs)
    a_in, a_out, a_vin, a_vout = (ctypes.addressof(x) for x in (in_vrs, out_vrs, in_values, out_values))
    began = time.perf_counter()
    for n in range(2 * steps, 3 * steps):
        if n_in:
            set_real(c, a_in, n_in, a_vin)
        do_step(c, n * step, step, 1)
        get_real(c, a_out, n_out, a_vout)
    return (time.perf_counter() - began) / steps


def child(tool, path, stop, step):
    """Run one tool in this process; print JSON {wall} or {floor} or {error}."""
    sys.path.insert(0, str(ROOT))
    try:
        if tool == "floor":
            print(json.dumps({"floor": _run_floor(path, stop, step)}))
            return
        runner = globals()[f"_run_{tool}"]
        began = time.perf_counter()
        runner(path, stop, step)
        print(json.dumps({"wall": time.perf_counter() - began}))
    except Exception as error:  # reported by the parent, the benchmark goes on
        print(json.dumps({"error": f"{type(error).__name__}: {' '.join(str(error).split())[:200]}"}))


def spawn(tool, path, stop, step):
    command = [sys.executable, __file__, "--child", tool, str(path), repr(stop), repr(step)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=1800)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if not lines:
        tail = " | ".join(done.stderr.strip().splitlines()[-3:])
        return {"error": f"child died (exit {done.returncode}): {tail}"}
    return json.loads(lines[-1])


def measure(tool, path, seconds, step, repeats):
    """µs per macro step, from two horizons, each the fastest of repeats runs; or the reason it failed."""
    short, long = seconds / 5, seconds
    walls = []
    for stop in (short, long):
        runs = [spawn(tool, path, stop, step) for _ in range(repeats)]
        failed = [run["error"] for run in runs if "error" in run]
        if failed:
            return None, failed[0]
        walls.append(min(run["wall"] for run in runs))
    steps = round(long / step) - round(short / step)
    return (walls[1] - walls[0]) / steps * 1e6, None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus", help="folder of the built .ssp archives")
    parser.add_argument("--systems", nargs="+", default=list(DEFAULT_SYSTEMS))
    parser.add_argument("--seconds", nargs="+", type=float, help="simulated seconds per system")
    parser.add_argument("--tools", nargs="+", default=list(TOOLS), choices=TOOLS)
    parser.add_argument("--repeats", type=int, default=3, help="runs per horizon; the fastest counts (default 3)")
    args = parser.parse_args(argv)
    seconds = args.seconds or [DEFAULT_SYSTEMS.get(name, 2.0) for name in args.systems]
    sys.path.insert(0, str(ROOT))
    from auv_cosim.ssp_format.reader import read_ssp

    for name, horizon in zip(args.systems, seconds):
        path = args.fmus / f"{name}.ssp"
        structure = read_ssp(path)
        step = structure.step_size
        print(f"\n{name}: {len(structure.components)} FMUs, h = {step:g} s, {horizon:g} s simulated "
              f"({round(horizon / step)} steps; cost per step from {horizon / 5:g} s and {horizon:g} s runs)")
        floor = spawn("floor", path, min(horizon, 20000 * step), step)
        if "error" in floor:
            print(f"  floor: failed: {floor['error']}")
            floor_do = floor_full = floor_raw = None
        else:
            per = floor["floor"]
            floor_do = sum(do for do, _, _ in per.values())
            floor_full = sum(full for _, full, _ in per.values())
            floor_raw = sum(raw for _, _, raw in per.values())
            details = ", ".join(f"{c} {do:.1f}/{full:.1f}/{raw:.1f}" for c, (do, full, raw) in per.items())
            print(f"  floor per FMU, us: doStep / set+doStep+get (FMU2Slave) / set+doStep+get (raw ctypes): {details}")
            print(f"  floor sum: doStep {floor_do:.1f} us, set+doStep+get {floor_full:.1f} us (FMU2Slave), "
                  f"{floor_raw:.1f} us (raw ctypes)")
        costs = {}
        for tool in args.tools:
            cost, error = measure(tool, path, horizon, step, args.repeats)
            costs[tool] = cost
            if error:
                print(f"  {tool:9s} failed: {error}")
        ours = costs.get("ours")
        print(f"  {'master':9s} {'us/step':>9s} {'ours/it':>8s}")
        for tool, cost in costs.items():
            if cost is not None:
                ratio = f"{ours / cost:8.2f}" if ours else "       -"
                print(f"  {tool:9s} {cost:9.1f} {ratio}")
        if ours and floor_do:
            print(f"  ours / floor(doStep) = {ours / floor_do:.2f}, ours / floor(set+doStep+get) = "
                  f"{ours / floor_full:.2f}  (target <= 1.25), ours / raw-ctypes floor = {ours / floor_raw:.2f}")
        if ours and costs.get("ecos"):
            print(f"  ours / Ecos = {ours / costs['ecos']:.2f}  (target <= 1.0)")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(sys.argv[2], Path(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5]))
    else:
        main()
