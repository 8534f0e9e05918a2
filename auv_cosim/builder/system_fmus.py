"""Each system as one FMI 2.0 co-simulation FMU: fmus/<system>.fmu, beside its .ssp.

The FMU holds, under resources/: the system's FMUs unpacked (fmus/), its SSP
archive's files (ssp/: the SSD, parameter sets and plot), system.json (what the
project's master computes from the SSD before a run: components, result columns,
wiring, bindings; see auv_cosim.system_fmu.system), the runtime (auv_cosim.system_fmu
and the master's stepping loop, bundled under names unique to the FMU, since all
pythonfmu FMUs in one process share one interpreter), and the master's C loop
compiled for linux64 (system_support-linux64.so, so that no compiler is needed where
the FMU runs; elsewhere the same loop runs in Python). Then the build completes the
FMU as it does every FMU (units, the status shim as the Linux binary).
"""
import importlib
import json
import re
import shutil
import tempfile
import zipfile
from pathlib import Path, PurePosixPath

from auv_cosim.builder.fmus import BuildError, build_with_pythonfmu, compile_shim, compiled_library, complete_fmu
from auv_cosim.master.plan import Plan, outputs_wanted
from auv_cosim.master.run import _extract, load_slaves
from auv_cosim.master.slaves import Log
from auv_cosim.ssp_format.reader import read_ssp
from auv_cosim.system_fmu.system import SUPPORT_LIBRARY

RUNTIME = {  # bundled module -> its source module
    "stepping": "auv_cosim.master.stepping",
    "calling_sequence": "auv_cosim.fmi.calling_sequence",
    "checks": "auv_cosim.fmi.checks",
    "fmu_state": "auv_cosim.fmi.fmu_state",
    "model_slave": "auv_cosim.fmi.slave",
    "fmi2": "auv_cosim.system_fmu.fmi2",
    "system": "auv_cosim.system_fmu.system",
    "slave": "auv_cosim.system_fmu.slave",
}
PACKAGES = ("auv_cosim.fmi",)  # packages whose bundled modules are imported by name from the package
_RUNTIME_IMPORT = re.compile(r"^from (auv_cosim\.[\w.]+) import ", re.MULTILINE)
FMI_TYPE = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean", "String": "String"}


def class_name(system):
    """The FMU's model identifier: the system name in CamelCase, 'System' appended (benchmark-fast-sta ->
    BenchmarkFastStaSystem)."""
    words = [word for word in re.split(r"[^0-9A-Za-z]+", system) if word]
    name = "".join(word[:1].upper() + word[1:] for word in words) + "System"
    return name if name[0].isalpha() else "System" + name


def _bundle(package, library):
    """The runtime modules, their project imports rewritten to the bundled package."""
    package.mkdir()
    (package / "__init__.py").write_text('"""Runtime of a system FMU (bundled copy of auv_cosim modules)."""\n')
    origins = {source: f".{stem}" for stem, source in RUNTIME.items()}
    origins.update({package: "" for package in PACKAGES})  # from auv_cosim.fmi import fmu_state
    for stem, source in RUNTIME.items():
        text = Path(importlib.import_module(source).__file__).read_text()

        def rewrite(match):
            if match.group(1) not in origins:
                raise BuildError(f"{source}: imports {match.group(1)}, which a system FMU does not bundle")
            return f"from {library}{origins[match.group(1)]} import "

        (package / f"{stem}.py").write_text(_RUNTIME_IMPORT.sub(rewrite, text))


def compile_support(directory):
    """master_loop.c and format_logger.c compiled into the library a system FMU ships for linux64."""
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        raise BuildError("no C compiler (gcc or cc) found: needed to build the system FMUs' stepping loop")
    output = Path(directory) / SUPPORT_LIBRARY.format(platform="linux64")
    sources = [Path(importlib.import_module("auv_cosim.master.stepping").__file__).with_name("master_loop.c"),
               Path(importlib.import_module("auv_cosim.system_fmu").__file__).with_name("format_logger.c")]
    return compiled_library(output, [compiler, "-shared", "-fPIC", "-O2", "-ffp-contract=off", "-o", str(output)]
                            + [str(s) for s in sources], tuple(s.read_bytes() for s in sources),
                            "the system FMUs' stepping loop")


def _output_unit(slave, variable):
    """The unit the SSD gives the output's connector (for a generic controller: the unit of what it is joined
    to, e.g. rad for a fin command), else the one its FMU declares."""
    connector = slave.component.connectors.get(variable.name)
    return (connector.unit if connector is not None and connector.unit else variable.unit) or ""


def system_config(structure, slaves, folders):
    """system.json: what the master computes from the SSD, for a run inside the FMU."""
    plan = Plan(structure, slaves, outputs_wanted(slaves, None), "gauss-seidel", structure.step_size)
    if plan.discrete is not None:
        raise BuildError(f"{structure.path.name}: Integer and Boolean connections are not supported in a system "
                         "FMU yet (its stepping loop passes Real values only); run the .ssp with auv-cosim run")
    components, outputs, parameters = [], [], []
    for index, slave in enumerate(slaves):
        first, names = plan.blocks[index]
        md = slave.md
        components.append({"name": slave.name, "fmu": PurePosixPath(slave.source).name,
                           "folder": folders[slave.source], "model_identifier": md.coSimulation.modelIdentifier,
                           "guid": md.guid, "first_column": first, "factor": plan.factors[index],
                           "outputs": [[name, slave.variables[name].valueReference] for name in names],
                           "inputs": [list(entry) for entry in plan.inputs[index]]})
        for name in names:
            variable = slave.variables[name]
            outputs.append([f"{slave.name}.{name}", _output_unit(slave, variable), variable.description or name])
        bound = {}
        for parameter in slave.component.parameters:  # a later binding wins, as when the master sets them in order
            bound[parameter.name] = parameter
        for name, parameter in bound.items():
            variable = slave.parameter_variable(parameter)
            description = f"{slave.name}: {variable.description or name} (bound in {parameter.origin})"
            parameters.append([f"{slave.name}.{name}", FMI_TYPE[variable.type], variable.unit or "",
                               parameter.value, description, index, variable.valueReference])
    names = [name for name, _, _ in outputs] + ["coupling"] + [entry[0] for entry in parameters]
    if len(set(names)) != len(names):
        raise BuildError(f"{structure.path.name}: the system FMU's variable names are not unique")
    h, stop = structure.step_size, structure.stop_time
    summary = (f"{len(slaves)} components ({', '.join(f'{s.name}: {PurePosixPath(s.source).stem}' for s in slaves)}), "
               f"{len(structure.connections)} connections, step {h!r} s, stop time {stop!r} s")
    return {"format": 1, "system": structure.name, "summary": summary, "start_time": structure.start_time,
            "stop_time": stop, "step_size": h, "width": plan.width, "components": components, "outputs": outputs,
            "parameters": parameters}


def _copy_archive_files(ssp_path, target):
    """Every file of the .ssp that is not an FMU, for the record: the SSD, parameter sets, plot."""
    with zipfile.ZipFile(ssp_path) as archive:
        for info in archive.infolist():
            if not info.is_dir() and not info.filename.lower().endswith(".fmu"):
                path = target / PurePosixPath(info.filename)
                if ".." in PurePosixPath(info.filename).parts:
                    raise BuildError(f"{ssp_path.name}: entry {info.filename!r} leaves the archive")
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(archive.read(info))


def build_system_fmu(ssp_path, destination, shim, support):
    """Write destination/<system>.fmu for the system archive ssp_path; returns its path."""
    ssp_path = Path(ssp_path)
    structure = read_ssp(ssp_path)
    identifier = class_name(structure.name)
    module, library = f"auvsys_{identifier.lower()}", f"auvsys_{identifier.lower()}_lib"
    with tempfile.TemporaryDirectory(prefix="auvcosim_system_fmu_") as temp:
        temp = Path(temp)
        staged = temp / "fmus"
        staged.mkdir()
        unzipped = _extract(structure, staged)
        platforms = inner_platforms(unzipped.values())
        folders = {source: f"fmus/{folder.name}" for source, folder in unzipped.items()}
        slaves = load_slaves(structure, unzipped, Log())
        if not all(s.md.coSimulation.canGetAndSetFMUstate and s.md.coSimulation.canSerializeFMUstate
                   for s in slaves):
            raise BuildError(f"{ssp_path.name}: every FMU must get, set and serialise its state for the system "
                             "FMU to do so")
        config = temp / "system.json"
        config.write_text(json.dumps(system_config(structure, slaves, folders), indent=1), encoding="utf-8")
        archive_files = temp / "ssp"
        _copy_archive_files(ssp_path, archive_files)
        _bundle(temp / library, library)
        script = temp / f"{module}.py"
        script.write_text(f'"""The system {structure.name} as one FMU (written by auv_cosim.builder.system_fmus)."""\n'
                          f"from {library}.slave import SystemSlave\n\n"
                          "# pythonfmu 0.7 releases a reference to this module's namespace at each fmi2Instantiate\n"
                          "# before the slave's constructor adds one back (auv_cosim.system_fmu.slave): this one\n"
                          "# keeps the namespace alive through the first\n"
                          "_NAMESPACE = [globals()]\n\n\n"
                          f"class {identifier}(SystemSlave):\n"
                          f'    """The system {structure.name}; everything else comes from resources/system.json."""\n')
        path = build_with_pythonfmu(script, Path(destination) / f"{structure.name}.fmu",
                                    [temp / library, staged, config, archive_files, support], library)
    complete_fmu(path, shim, keep=lambda name: _platform_of(name) in (None, *platforms))
    return path


def inner_platforms(folders):
    """The platforms (binaries/<platform>/) that every extracted inner FMU has a binary for."""
    found = [{entry.name for entry in (Path(folder) / "binaries").iterdir() if entry.is_dir()}
             if (Path(folder) / "binaries").is_dir() else set() for folder in folders]
    return set.intersection(*found) if found else set()


def _platform_of(name):
    """The platform of a top-level binaries/<platform>/... entry, else None: a system FMU declares (by its
    binaries/<platform>/ folders) only the platforms every inner FMU runs on, whatever pythonfmu writes (its own
    win64 binary too)."""
    parts = PurePosixPath(name).parts
    return parts[1] if len(parts) > 2 and parts[0] == "binaries" else None


def build_system_fmus(directory, systems=None, destination=None):
    """One FMU per system archive in directory (default: every <name>.ssp there), written to destination
    (default: beside the archives); returns their paths."""
    directory = Path(directory)
    destination = directory if destination is None else Path(destination)
    destination.mkdir(parents=True, exist_ok=True)
    archives = [directory / f"{name}.ssp" for name in systems] if systems else sorted(directory.glob("*.ssp"))
    with tempfile.TemporaryDirectory(prefix="auvcosim_system_shim_") as temp:
        shim, support = compile_shim(temp), compile_support(temp)
        return [build_system_fmu(path, destination, shim, support) for path in archives]
