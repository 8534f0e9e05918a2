"""Build the project's FMUs with pythonfmu and complete what pythonfmu leaves out.

For each FMU of auv_cosim.registry, its slave module (its folder's ``fmu.py``) and the runtime modules of
auv_cosim.fmi, auv_cosim.vehicle, auv_cosim.plant_fmu and auv_cosim.controller_fmu it imports, directly or
through them (their folders kept), are bundled under names unique to that FMU (``auvcosim_<fmu>`` and the
package ``auvcosim_<fmu>_lib``), because all pythonfmu FMUs in one process share one interpreter and import by module name. After pythonfmu has
written the FMU, the build adds units (UnitDefinitions and ``unit`` attributes)
and replaces the Linux binary by the status shim that returns fmi2Error, and adds the licences
(documentation/licenses/).
"""
import ast
import importlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
from pythonfmu import FmuBuilder

from auv_cosim import registry
from auv_cosim.builder.licenses import licence_entries
from auv_cosim.fmi.calling_sequence import c_header

SHIM_SOURCE = Path(__file__).resolve().parents[1] / "fmi" / "c" / "fmi2_status_shim.c"
# the packages whose modules an FMU bundles (those it imports): the FMI layer and the plain-Python models and laws
RUNTIME_PACKAGES = ("auv_cosim.fmi", "auv_cosim.vehicle", "auv_cosim.plant_fmu", "auv_cosim.controller_fmu")


# unit -> FMI 2.0 BaseUnit exponents; None: a unit with no BaseUnit (FMI 2.0.3, section 2.2.2: BaseUnit is
# optional; its exponents are integers, so the sensors' bias random walks, per sqrt(s), have none)
BASE_UNITS = {
    "1": {},
    "s": {"s": "1"},
    "1/s": {"s": "-1"},
    "m": {"m": "1"},
    "m/s": {"m": "1", "s": "-1"},
    "m/s2": {"m": "1", "s": "-2"},
    "rad": {"rad": "1"},
    "rad/s": {"rad": "1", "s": "-1"},
    "rad/s2": {"rad": "1", "s": "-2"},
    "kg/m3": {"kg": "1", "m": "-3"},
    "m/sqrt(s)": None,
    "m/s/sqrt(s)": None,
    "rad/sqrt(s)": None,
    "rad/s/sqrt(s)": None,
}

_IMPORT = re.compile(r"^(\s*)from auv_cosim(\.(?:fmi|vehicle|plant_fmu|controller_fmu)(?:\.\w+)*) import ", re.MULTILINE)
_ANY_PROJECT_IMPORT = re.compile(r"^\s*(?:from|import) auv_cosim\b", re.MULTILINE)


class BuildError(RuntimeError):
    pass


def bundle_name(fmu):
    return f"auvcosim_{fmu.lower()}"


def _rewrite(source, library, origin):
    text = _IMPORT.sub(lambda m: f"{m.group(1)}from {library}{m.group(2) or ''} import ", source)
    leftover = _ANY_PROJECT_IMPORT.search(text)
    if leftover:
        raise BuildError(f"{origin}: import form {leftover.group(0).strip()!r} cannot be bundled; "
                         "use 'from <package>[.<module>] import ...'")
    return text


def _runtime_modules():
    """{path inside the bundled package: source path} of every module of RUNTIME_PACKAGES, their folders kept
    (auv_cosim.plant_fmu.auv_plant.model -> plant_fmu/auv_plant/model.py)."""
    modules = {}
    for package in RUNTIME_PACKAGES:
        folder = Path(importlib.import_module(package).__file__).parent
        for path in sorted(folder.rglob("*.py")):
            if "__pycache__" not in path.parts:
                modules[Path(package.split(".", 1)[1]) / path.relative_to(folder)] = path
    return modules


def _module_name(inside):
    """The module a path inside the bundled package stands for: plant_fmu/common/__init__.py ->
    auv_cosim.plant_fmu.common."""
    parts = inside.with_suffix("").parts
    return ".".join(("auv_cosim", *(parts[:-1] if parts[-1] == "__init__" else parts)))


def _bundled_modules(script):
    """The runtime modules (_runtime_modules) the slave module script imports, directly or through them, with the
    __init__.py of every package on their way: an FMU ships the code it runs, not every component's."""
    runtime = _runtime_modules()
    inside_of = {_module_name(inside): inside for inside in runtime}
    wanted, pending = set(), [Path(script)]
    while pending:
        for node in ast.walk(ast.parse(pending.pop().read_text())):
            if not (isinstance(node, ast.ImportFrom) and node.level == 0 and node.module):
                continue
            for name in (node.module, *(f"{node.module}.{alias.name}" for alias in node.names)):
                parts = name.split(".")
                for end in range(2, len(parts) + 1):  # the module and every package it is in
                    module = ".".join(parts[:end])
                    if module in inside_of and module not in wanted:
                        wanted.add(module)
                        pending.append(runtime[inside_of[module]])
    return {inside_of[module]: runtime[inside_of[module]] for module in sorted(wanted)}


_COMPILED = {}  # what a library was compiled from -> its bytes (compiled_library)


def compiled_library(output, command, inputs, what):
    """The library output, written by the compiler command (a list) from inputs (the bytes of every file it reads:
    with the command, whatever folder output is in, what makes it): compiled once per process, its bytes written
    again at every later call (a process that builds many FMUs or systems, as the tests and `auv-cosim check` do,
    compiles it once); BuildError naming what if the compiler fails."""
    folder = str(output.parent)
    key = (tuple("<folder>" + part[len(folder):] if part == folder or part.startswith(folder + os.sep) else part
                 for part in map(str, command)), inputs)
    if key not in _COMPILED:
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise BuildError(f"compiling {what} failed: {result.stderr.strip()}")
        _COMPILED[key] = output.read_bytes()
    else:
        output.write_bytes(_COMPILED[key])
    return output


def compile_shim(directory):
    """Compile the status shim into directory; returns the path of the library."""
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        raise BuildError("no C compiler (gcc or cc) found: needed to build the FMUs' status shim")
    output = Path(directory) / "fmi2_status_shim.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    table = c_header()
    (Path(directory) / "fmi2_calling_sequence.h").write_text(table)  # the table the shim keeps
    command = [compiler, "-shared", "-fPIC", "-O2", "-Wall", "-Wl,-z,nodelete", "-I", str(headers), "-I",
               str(directory), "-o", str(output), str(SHIM_SOURCE), "-ldl", "-lpthread"]
    return compiled_library(output, command, (SHIM_SOURCE.read_bytes(), table), "the status shim")


def _complete_model_description(xml_bytes):
    root = ET.fromstring(xml_bytes)
    units = sorted({real.get("unit") for real in root.iter("Real") if real.get("unit")})
    unknown = [unit for unit in units if unit not in BASE_UNITS]
    if unknown:
        raise BuildError(f"units without a BaseUnit definition: {', '.join(unknown)}")
    definitions = ET.Element("UnitDefinitions")
    for unit in units:
        element = ET.SubElement(definitions, "Unit", name=unit)
        if BASE_UNITS[unit] is not None:
            ET.SubElement(element, "BaseUnit", BASE_UNITS[unit])
    root.insert(list(root).index(root.find("CoSimulation")) + 1, definitions)
    structure = root.find("ModelStructure")
    outputs = structure.find("Outputs")
    if outputs is not None:  # outputs are initial="calculated": they are initial unknowns too
        unknowns = ET.Element("InitialUnknowns")
        for output in outputs:
            ET.SubElement(unknowns, "Unknown", index=output.get("index"))
        structure.insert(list(structure).index(outputs) + 1, unknowns)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


GUID_RESOURCE = "auv_cosim_guid"  # resources/<this>: the GUID the FMU was built with, which the shim checks


def complete_fmu(fmu_path, shim, keep=lambda name: True):
    """Rewrite a pythonfmu FMU archive with units, the status shim as its Linux binary, the licences
    (auv_cosim.builder.licenses), and its GUID as the resource GUID_RESOURCE, against which the shim checks the
    GUID fmi2Instantiate is given (pythonfmu checks none; FMI 2.0, fmi2Instantiate: the FMU checks that its
    modelDescription.xml belongs to its binary); the entries whose name keep refuses are left out."""
    with zipfile.ZipFile(fmu_path) as archive:
        entries = [(info, archive.read(info.filename)) for info in archive.infolist()]
        description = ET.fromstring(archive.read("modelDescription.xml"))
    identifier = description.find("CoSimulation").get("modelIdentifier")
    linux_binary = f"binaries/linux64/{identifier}.so"
    with zipfile.ZipFile(fmu_path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(f"resources/{GUID_RESOURCE}", description.get("guid"))
        for info, data in entries:
            if not keep(info.filename):
                continue
            if info.filename == "modelDescription.xml":
                data = _complete_model_description(data)
            if info.filename == linux_binary:
                archive.writestr("binaries/linux64/libpythonfmu-export.so", data)
                data = shim.read_bytes()
            archive.writestr(info.filename, data)
        for name, text in licence_entries(pythonfmu=True).items():
            archive.writestr(name, text)


def build_fmu(fmu, destination, shim):
    """Build one FMU into destination/<fmu>.fmu and return its path."""
    script = Path(importlib.import_module(registry.slave_module(fmu)).__file__)
    name = bundle_name(fmu)
    library = f"{name}_lib"
    with tempfile.TemporaryDirectory(prefix="auvcosim_build_") as temp:
        temp = Path(temp)
        package = temp / library
        package.mkdir()
        (package / "__init__.py").write_text(f'"""Runtime modules of the {fmu} FMU (bundled copy)."""\n')
        for inside, path in _bundled_modules(script).items():
            (package / inside).parent.mkdir(parents=True, exist_ok=True)
            (package / inside).write_text(_rewrite(path.read_text(), library, path))
        slave = temp / f"{name}.py"
        slave.write_text(_rewrite(script.read_text(), library, script))
        fmu_path = build_with_pythonfmu(slave, Path(destination) / f"{fmu}.fmu", [package], library)
    complete_fmu(fmu_path, shim)
    return fmu_path


def build_with_pythonfmu(script, target, project_files, library):
    """pythonfmu's build of the slave module script (with the bundled package library among project_files) into
    target, declaring what the project's slaves do; afterwards the build's modules and sys.path entry are gone
    again, so that the next FMU's bundled copies are imported afresh. Returns the FMU's path."""
    module, folder = script.stem, str(script.parent)
    try:
        return Path(FmuBuilder.build_FMU(script, dest=target, project_files=project_files, needsExecutionTool=False,
                                         canGetAndSetFMUstate=True, canSerializeFMUstate=True))
    finally:
        for name in [m for m in sys.modules if m == module or m.startswith(library)]:
            del sys.modules[name]
        while folder in sys.path:
            sys.path.remove(folder)
        importlib.invalidate_caches()


def build_all(destination, names=None):
    """Build the named FMUs (default: all) into destination; returns their paths."""
    destination = Path(destination)
    destination.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="auvcosim_shim_") as temp:
        shim = compile_shim(temp)
        return [build_fmu(fmu, destination, shim) for fmu in (names or registry.fmus())]
