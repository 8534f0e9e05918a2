"""Monolithic simulation of a project system: the same model code, no FMI.

From the .ssp it takes only the description: the components (recognised by the
modelName of their FMU), the parameter values (the FMU's declared start values
overridden by the SSD's parameter bindings) and the connections. It then builds
each component's model with the factory of its FMU description (auv_cosim.registry:
the very factory the FMU slave calls) and steps them in SSD Element order with the
master's semantics (auv_cosim.master): t_n = t0 + n h, row n holds the values at
t_n, components exit initialisation in Element order, Gauss-Seidel components see
the outputs at t_n+1 of those already stepped, Jacobi components see only outputs
at t_n; a connection end receives factor * start + offset.

What a comparison with it can catch: everything between the models and the
numbers of a co-simulation - the FMI layer (variable declarations, value
references, parameter binding and checks, initialisation order, held inputs,
state after doStep), the build (bundling, units), the SSD writer and reader
(connections, linear transformations, parameter sets) and the master (coupling,
time grid, recording). What it cannot catch: a wrong model or control law. It
runs the same model code, so a sign error in a law, a wrong gain, a missing
(S B)^-1 or a wrongly signed uncertainty gives the same wrong numbers on both
sides. Those are caught only by the closed-form and physics tests of every model
and law (tests/test_models.py, tests/test_laws.py) and by the convergence tests
against solve_ivp of the continuous loop (tests/test_master.py).
"""
import io
import zipfile

import numpy as np

from auv_cosim import registry
from auv_cosim.master import resolve_system
from auv_cosim.master.plan import grid
from auv_cosim.master.stepping import COUPLINGS
from auv_cosim.ssp_format.archive import open_archive, read_xml
from auv_cosim.ssp_format.reader import SspError, read_ssp

_CASTS = {"Real": float, "Integer": int, "Boolean": lambda text: text in ("true", "1"), "String": str}


def model_description_defaults(archive, source):
    """(modelName, {parameter: start}, {input: start}) of the FMU stored at source in the archive."""
    with open_archive(io.BytesIO(archive.read(source)), source) as fmu:
        root = read_xml(fmu, "modelDescription.xml", source)
    parameters, inputs = {}, {}
    for variable in root.iter("ScalarVariable"):
        kind = next(iter(variable))
        cast = _CASTS.get(kind.tag)
        if cast is None or kind.get("start") is None:
            continue
        target = {"parameter": parameters, "input": inputs}.get(variable.get("causality"))
        if target is not None:
            target[variable.get("name")] = cast(kind.get("start"))
    return root.get("modelName"), parameters, inputs


def build_models(structure):
    """[(name, FmuDescription, model, [input start values])] in Element order, with the system's parameters.

    Each model is built by its FMU's own factory (auv_cosim.registry), from the FMU's declared start
    values overridden by the SSD's parameter bindings and checked as the FMU checks them.
    """
    models = []
    with zipfile.ZipFile(structure.path) as archive:
        for component in structure.components:
            model_name, parameters, inputs = model_description_defaults(archive, component.source)
            try:
                fmu = registry.fmu(model_name)
            except registry.UnknownFmu:
                raise SspError(f"component {component.name!r}: FMU {model_name!r} is not a project model "
                               f"({', '.join(registry.fmus())}); the monolithic simulation covers project systems "
                               "only") from None
            for parameter in component.parameters:
                if parameter.name not in parameters:
                    raise SspError(f"component {component.name!r}: {model_name} has no parameter {parameter.name!r}")
                parameters[parameter.name] = parameter.value
            fmu.check_parameters(parameters)
            models.append((component.name, fmu, fmu.model(parameters), [inputs[v.name] for v in fmu.inputs]))
    return models


def simulate_monolithic(system, stop_time=None, step=None, coupling="gauss-seidel", fmus_dir="fmus"):
    """Structured array like auv_cosim.master.simulate (every output of every component), without FMI."""
    if coupling not in COUPLINGS:
        raise SspError(f"coupling {coupling!r} is not one of {', '.join(COUPLINGS)}")
    structure = read_ssp(resolve_system(system, fmus_dir))
    t0, h, steps = grid(structure, stop_time, step)
    models = build_models(structure)
    order = {name: i for i, (name, _, _, _) in enumerate(models)}
    ports = {name: {v.name: k for k, v in enumerate(fmu.inputs)} for name, fmu, _, _ in models}
    feeds = {name: [] for name, _, _, _ in models}  # target -> [(source, output, input index, factor, offset)]
    for c in structure.connections:
        feeds[c.end_element].append((c.start_element, c.start_connector, ports[c.end_element][c.end_connector],
                                     c.factor, c.offset))
    columns = [(name, v.name) for name, fmu, _, _ in models for v in fmu.outputs]
    data = np.empty((steps + 1, len(columns)))
    latest = {}  # (component, output) -> value

    def record(name, fmu, values):
        for variable, value in zip(fmu.outputs, values):
            latest[(name, variable.name)] = value

    for i, (name, fmu, model, inputs) in enumerate(models):
        for source, output, port, factor, offset in feeds[name]:
            if order[source] < i:
                inputs[port] = latest[(source, output)] * factor + offset
        record(name, fmu, model.start(t0, tuple(inputs)))
    data[0] = [latest[column] for column in columns]
    gauss_seidel = coupling == "gauss-seidel"
    for n in range(1, steps + 1):
        t = t0 + (n - 1) * h
        seen = latest if gauss_seidel else dict(latest)
        for name, fmu, model, inputs in models:
            for source, output, port, factor, offset in feeds[name]:
                inputs[port] = seen[(source, output)] * factor + offset
            record(name, fmu, model.step(t, h, tuple(inputs)))
        data[n] = [latest[column] for column in columns]
    table = np.empty(steps + 1, dtype=[("time", np.float64)] + [(f"{c}.{o}", np.float64) for c, o in columns])
    table["time"] = t0 + np.arange(steps + 1) * h
    for k, (component, output) in enumerate(columns):
        table[f"{component}.{output}"] = data[:, k]
    return table
