"""Cost of the NpsAuv plant per communication step at h = 1e-3 against AuvPlant's, side by side in one run.

    python benchmarks/bench_npsauv.py [--fmus DIR] [--seconds S] [--repeats N]

Three measurements, each the fastest of --repeats, AuvPlant and NpsAuv alternating:
1. the component models alone (plain Python, no FMI): step(t, h, inputs) with new inputs every step;
2. the FMUs through fmpy's FMU2Slave: setReal(the inputs a system connects) + doStep + getReal(every Real
   output);
3. the closed loop, per step: auv-fast2-sta of the scenario table against the same system with NpsAuv as
   the plant (its z_up on the diving controller's x3, the OceanCurrent's Vc, beta_c, wc on the plant
   instead of d_y, d_z, the fins clamped to +-20 deg: the paper's linear-plane gains stall the unlimited
   6-DOF vehicle), run by the master; cost per step = (wall(S) - wall(S/5)) / steps, which removes
   loading and initialisation.
Target: the closed-loop ratio npsauv / auv under 4, i.e. a 100 s npsauv run under 4x the wall time of the
matching auv run. The FMUs are built into a temporary folder unless --fmus names a folder holding them.
"""
import argparse
import math
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
H = 1e-3  # s, the AUV systems' communication step


def _inputs(fmu, k):
    """Inputs of step k: small varying fin commands; every other input at its start value."""
    values = [v.start for v in fmu.inputs]
    for i, v in enumerate(fmu.inputs):
        if v.name in ("delta_r", "delta_s", "d_y", "d_z"):
            values[i] = 0.05 * math.sin(0.01 * k + i)
    return values


def model_cost(name, steps):
    """µs per step(t, h, inputs) of the FMU's component model with its default parameters."""
    from auv_cosim import registry

    fmu = registry.fmu(name)
    model = fmu.build()
    model.start(0.0, _inputs(fmu, 0))
    inputs = [_inputs(fmu, k) for k in range(steps)]
    began = time.perf_counter()
    for k, values in enumerate(inputs):
        model.step(k * H, H, values)
    return (time.perf_counter() - began) / steps * 1e6


def fmu_cost(path, connected, steps):
    """µs per setReal(connected inputs) + doStep + getReal(every Real output) through fmpy."""
    import shutil

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(str(path))
    variables = {v.name: v for v in description.modelVariables}
    folder = extract(str(path))
    slave = FMU2Slave(guid=description.guid, unzipDirectory=folder,
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName=path.stem)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    inputs = [variables[name].valueReference for name in connected]
    outputs = [v.valueReference for v in description.modelVariables if v.causality == "output" and v.type == "Real"]
    began = time.perf_counter()
    for k in range(steps):
        slave.setReal(inputs, [0.05 * math.sin(0.01 * k + i) for i in range(len(inputs))])
        slave.doStep(k * H, H)
        slave.getReal(outputs)
    cost = (time.perf_counter() - began) / steps * 1e6
    slave.terminate()
    slave.fmi2FreeInstance(slave.component)  # no dlclose of the pythonfmu library (see auv_cosim.master.slaves)
    shutil.rmtree(folder, ignore_errors=True)
    return cost


def npsauv_system(system):
    """The auv system with NpsAuv as its plant, wired as the design note and plant_fmu/npsauv/fmu.py PLANE_OUTPUTS say."""
    from auv_cosim.plant_fmu.npsauv.fmu import PLANE_OUTPUTS
    from auv_cosim.ssp.scenarios import Component

    components = tuple(Component("plant", "NpsAuv", (("fin_saturation", True),)) if c.name == "plant" else c
                       for c in system.components)
    connections = []
    for start, start_connector, end, end_connector in system.connections:
        if start == "current":
            continue  # d_y, d_z: the 6-DOF plant takes the water velocity instead
        if start == "plant" and start_connector == "z":
            start_connector = PLANE_OUTPUTS["diving"][2]
        connections.append((start, start_connector, end, end_connector))
    connections += [("current", name, "plant", name) for name in ("Vc", "beta_c", "wc")]
    return replace(system, name=system.name.replace("auv-", "npsauv-", 1), components=components,
                   connections=tuple(connections), summary=f"{system.description}, on the 6-DOF NpsAuv")


def loop_cost(archive, seconds, repeats):
    """µs per closed-loop step: (wall(seconds) - wall(seconds / 5)) / steps, each the fastest of repeats."""
    from auv_cosim.master import simulate

    walls = []
    for stop in (seconds / 5, seconds):
        runs = []
        for _ in range(repeats):
            began = time.perf_counter()
            simulate(archive, stop_time=stop)
            runs.append(time.perf_counter() - began)
        walls.append(min(runs))
    return (walls[1] - walls[0]) / (round(seconds / H) - round(seconds / 5 / H)) * 1e6, walls[1]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmus", type=Path, help="folder holding the built FMUs (default: build them)")
    parser.add_argument("--seconds", type=float, default=20.0, help="closed-loop run length (default 20 s)")
    parser.add_argument("--steps", type=int, default=20000, help="steps of the model and FMU loops")
    parser.add_argument("--repeats", type=int, default=3, help="measurements per case; the fastest counts")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from auv_cosim.builder.fmus import build_all
    from auv_cosim.ssp.scenarios import SYSTEMS
    from auv_cosim.ssp.writer import write_archive

    with tempfile.TemporaryDirectory() as folder:
        fmus = args.fmus or Path(folder)
        if args.fmus is None:
            build_all(fmus)
        print(f"h = {H:g} s; each figure the fastest of {args.repeats}")
        models = {name: min(model_cost(name, args.steps) for _ in range(args.repeats))
                  for name in ("AuvPlant", "NpsAuv")}
        print(f"component model step:  AuvPlant {models['AuvPlant']:7.1f} us   NpsAuv {models['NpsAuv']:7.1f} us   "
              f"ratio {models['NpsAuv'] / models['AuvPlant']:.1f}")
        connected = {"AuvPlant": ("delta_r", "delta_s", "d_y", "d_z"),
                     "NpsAuv": ("delta_r", "delta_s", "Vc", "beta_c", "wc")}
        slaves = {name: min(fmu_cost(fmus / f"{name}.fmu", inputs, args.steps) for _ in range(args.repeats))
                  for name, inputs in connected.items()}
        print(f"FMU set + doStep + get: AuvPlant {slaves['AuvPlant']:7.1f} us   NpsAuv {slaves['NpsAuv']:7.1f} us   "
              f"ratio {slaves['NpsAuv'] / slaves['AuvPlant']:.1f}")
        auv = SYSTEMS["auv-fast2-sta"]
        loops = {}
        for system in (auv, npsauv_system(auv)):
            archive = write_archive(system, fmus, Path(folder))
            loops[system.name] = loop_cost(archive, args.seconds, args.repeats)
        (auv_step, auv_wall), (nps_step, nps_wall) = loops.values()
        ratio = nps_step / auv_step
        print(f"closed loop per step:   {auv.name} {auv_step:7.1f} us   npsauv-fast2-sta {nps_step:7.1f} us   "
              f"ratio {ratio:.2f} (target < 4; walls of {args.seconds:g} s runs {auv_wall:.2f} s and {nps_wall:.2f} s)")
        print(f"a 100 s run, extrapolated: auv {auv_step * 1e-1:.1f} s, npsauv {nps_step * 1e-1:.1f} s")


if __name__ == "__main__":
    main()
