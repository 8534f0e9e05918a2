"""Each native system as one FMU in plain C: fmus/native-system/<system>.fmu, no Python inside.

The pythonfmu system FMU of a native system (fmus/native/<system>.fmu, auv_cosim.builder.system_fmus) needs the
importer to run CPython although every FMU inside it is native. The native system FMU built here from it is the
same FMU in C: the same modelDescription.xml (variables, value references, causalities, units, descriptions,
DefaultExperiment; only the GUID, the generation tool and the list of source files change), the same inner FMUs
unpacked in resources/fmus/, and a binary compiled from auv_cosim/system_fmu/c/system_fmu.c, which loads the
inner FMUs with dlopen (LoadLibrary on Windows) and steps them with the master's own loop
(auv_cosim/master/master_loop.c, included unchanged).

What the master computes from the SSD (the pythonfmu system FMU's resources/system.json: components, result
columns, wiring with factors and offsets, bindings) becomes a generated C table, system_table.c, compiled into
the binary, not a data file read at instantiation: no parser of text runs inside the importer's process, and
the binary, its wiring and its GUID cannot come apart (the GUID is a digest of all of them). The generic code is
compiled once per build; each system compiles only its table and links (a fraction of a second).

The FMU ships sources/ (system_fmu.c, master_loop.c, the layer's values.c and headers, the generated table and
buildDescription.xml): they build its binary; the inner FMUs are resources, each with its own sources/. It
declares only the platforms every part of it has: linux64, and win64 (binaries/win64/<id>.dll, cross-compiled
with mingw-w64 as the native FMUs' win64 binaries, auv_cosim.builder.native) where the cross compiler is
installed and every inner FMU has its win64 binary.
"""
import hashlib
import importlib.resources
import json
import shutil
import subprocess
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path, PurePosixPath

from auv_cosim.builder.fmus import BuildError
from auv_cosim.builder.licenses import licence_entries
from auv_cosim.builder.native import (WIN64_COMPILE_FLAGS, WIN64_LINK_FLAGS, WIN64_SHARED, build_description, compiler,
                                      native_model_description, win64_compiler)
from auv_cosim.fmi import calling_sequence
from auv_cosim.system_fmu.slave import CONFIG

NATIVE_SYSTEM_FOLDER = "native-system"  # <fmus>/native-system/<system>.fmu, beside <fmus>/native/
GENERATION_TOOL = "auv-cosim native system FMU (C99)"
GUID_NAMESPACE = uuid.UUID("8b0f3c1e-2d4a-5e6f-9a7b-1c2d3e4f5a6b")  # uuid5 of the FMU's files
PLATFORM = "linux64"  # every native system FMU has it; win64 where it can (WIN64)
WIN64 = "win64"
SUFFIXES = {PLATFORM: ".so", WIN64: ".dll"}
# the hand-written sources of the binary, by package: the system FMU, the master's loop, the FMI layer's helpers
SOURCES = {"auv_cosim.system_fmu": ("c/system_fmu.c", "c/system_table.h"),
           "auv_cosim.master": ("master_loop.c",),
           "auv_cosim.fmi": ("c/values.c", "c/model.h", "c/layer.h", "c/fmi2Functions.h", "c/fmi2FunctionTypes.h",
                             "c/fmi2TypesPlatform.h")}
COMPILED = ("system_fmu.c", "values.c")  # the translation units besides the table (system_fmu.c includes master_loop.c)
COMPILE_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-fvisibility=hidden")
LINK_FLAGS = ("-shared", "-Wl,--no-undefined", "-Wl,--as-needed", "-ldl", "-lm")
CONFIG_RESOURCE = f"resources/{CONFIG}"  # the pythonfmu system FMU's table (auv_cosim.builder.system_fmus)
TYPE_CODES = {"Real": "TYPE_REAL", "Integer": "TYPE_INTEGER", "Boolean": "TYPE_BOOLEAN", "String": "TYPE_STRING"}


def source_files():
    """{file name in sources/: its path} of the hand-written sources."""
    files = {}
    for package, names in SOURCES.items():
        root = importlib.resources.files(package)
        for name in names:
            files[PurePosixPath(name).name] = Path(str(root / name))
    return files


# -- the table --------------------------------------------------------------------------------------------
def _c(text):
    return json.dumps(text)


def _array(kind, name, values):
    """A static C array (one dummy element when empty, as C99 allows no empty array)."""
    items = ", ".join(values) if values else "0"
    return f"static const {kind} {name}[] = {{{items}}};"


def _real(value):
    return repr(float(value))


def _parameter_entry(name, kind, start, component, vr):
    real = _real(start) if kind == "Real" else "0.0"
    integer = str(int(start)) if kind in ("Integer", "Boolean") else "0"
    string = _c(start) if kind == "String" else "NULL"
    return f"    {{{_c(name)}, {TYPE_CODES[kind]}, {real}, {integer}, {string}, {component}, {vr}u}},"


def table_source(config, identifier, guid):
    """system_table.c: the SystemInfo of a system from its system.json (auv_cosim.builder.system_fmus)."""
    lines = [f"/* Generated by auv_cosim/builder/native_system_fmus.py for the system {config['system']}. */",
             '#include "system_table.h"', ""]
    entries = []
    for index, component in enumerate(config["components"]):
        inputs = component["inputs"]  # [source, column, vr, factor, offset], sorted by vr
        arrays = {"output_vrs": ("unsigned int", [f"{vr}u" for _, vr in component["outputs"]]),
                  "input_vrs": ("unsigned int", [f"{entry[2]}u" for entry in inputs]),
                  "input_sources": ("int", [str(entry[0]) for entry in inputs]),
                  "input_columns": ("long", [str(entry[1]) for entry in inputs]),
                  "input_factors": ("double", [_real(entry[3]) for entry in inputs]),
                  "input_offsets": ("double", [_real(entry[4]) for entry in inputs])}
        for field, (kind, values) in arrays.items():
            lines.append(_array(kind, f"c{index}_{field}", values))
        entries.append(f"    {{{_c(component['name'])}, {_c(component['fmu'])}, {_c(component['folder'])}, "
                       f"{_c(component['model_identifier'])}, {_c(component['guid'])}, {component['first_column']}, "
                       f"{len(component['outputs'])}, c{index}_output_vrs, {len(inputs)}, c{index}_input_vrs, "
                       f"c{index}_input_sources, c{index}_input_columns, c{index}_input_factors, "
                       f"c{index}_input_offsets, {int(component.get('factor', 1))}L}},")
    parameters = [_parameter_entry("coupling", "String", "gauss-seidel", -1, 0)]
    parameters += [_parameter_entry(name, kind, start, component, vr)
                   for name, kind, _, start, _, component, vr in config["parameters"]]
    outputs = [_c(name) for name, _, _ in config["outputs"]] or ["NULL"]
    lines += ["", "static const ComponentInfo components[] = {", *entries, "};", "",
              "static const char *const output_names[] = {" + ", ".join(outputs) + "};", "",
              "static const ParameterInfo parameters[] = {", *parameters, "};", "",
              f"const SystemInfo system_info = {{{_c(config['system'])}, {_c(identifier)}, {_c(guid)}, "
              f"{_real(config['start_time'])}, {_real(config['stop_time'])}, {_real(config['step_size'])}, "
              f"{len(config['outputs'])}, {len(config['components'])}, components, output_names, "
              f"{len(parameters)}, parameters}};", ""]
    return "\n".join(lines)


def _check_layout(config, model_description):
    """The table indexes the outputs and parameters by value reference: outputs 0..n-1, coupling, then the
    parameters, in the model description's order."""
    root = ET.fromstring(model_description)
    found = [(v.get("name"), int(v.get("valueReference"))) for v in root.iter("ScalarVariable")]
    names = [name for name, _, _ in config["outputs"]] + ["coupling"] + [p[0] for p in config["parameters"]]
    if found != [(name, vr) for vr, name in enumerate(names)]:
        raise BuildError(f"{config['system']}: the system FMU's variables are not its outputs, coupling and "
                         "parameters with value references 0, 1, ... (auv_cosim.system_fmu.slave)")
    if config["width"] != len(config["outputs"]):
        raise BuildError(f"{config['system']}: result columns that are no outputs of the system FMU")


# -- the binary ------------------------------------------------------------------------------------------
def _run(command, what):
    result = subprocess.run([str(part) for part in command], capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"compiling {what} failed: {result.stderr.strip()}")


def toolchains(win64=None):
    """{platform: (compiler, compile flags, link flags)}: linux64, and win64 with win64 (default: when mingw-w64
    is installed)."""
    chains = {PLATFORM: (compiler(), COMPILE_FLAGS, LINK_FLAGS)}
    if win64 is None:
        win64 = win64_compiler() is not None
    if win64:
        if win64_compiler() is None:
            raise BuildError("native system FMUs: no x86_64-w64-mingw32-gcc for the win64 binaries (apt-get install "
                             "gcc-mingw-w64-x86-64)")
        chains[WIN64] = (win64_compiler(), WIN64_COMPILE_FLAGS, (*WIN64_SHARED, *WIN64_LINK_FLAGS))  # native FMUs'
    return chains


def compile_common(folder, win64=None):
    """sources/ without a table, and per platform (toolchains) the objects every native system FMU links
    (compiled once per build): (sources, {platform: (toolchain, objects)})."""
    folder = Path(folder)
    sources = folder / "sources"
    sources.mkdir(parents=True)
    for name, path in source_files().items():
        shutil.copyfile(path, sources / name)
    (sources / "fmi2_calling_sequence.h").write_text(calling_sequence.c_header())
    platforms = {}
    for platform, chain in toolchains(win64).items():
        objects = []
        for name in COMPILED:
            output = folder / f"{Path(name).stem}-{platform}.o"
            _run([chain[0], *chain[1], "-I", sources, "-c", "-o", output, sources / name], f"{name} for {platform}")
            objects.append(output)
        platforms[platform] = (chain, objects)
    return sources, platforms


def _inner_fmus(archive):
    """{folder under resources/fmus/: its files} of a system FMU; BuildError unless each is native with a
    linux64 binary (no pythonfmu inside)."""
    folders = {}
    for name in archive.namelist():
        parts = PurePosixPath(name).parts
        if len(parts) > 3 and parts[:2] == ("resources", "fmus"):
            folders.setdefault(parts[2], []).append(name)
    for folder, names in folders.items():
        binaries = [name for name in names if PurePosixPath(name).parts[3:4] == ("binaries",)]
        if any("pythonfmu" in name for name in names) or not any(f"/binaries/{PLATFORM}/" in n for n in binaries):
            raise BuildError(f"{archive.filename}: its FMU in resources/fmus/{folder} is not a native FMU with a "
                             f"{PLATFORM} binary: a native system FMU holds native FMUs only (build it from "
                             "fmus/native/<system>.fmu)")
    return folders


def _inner_platforms(folders):
    """The platforms every inner FMU has a binary for ({folder: its files}, as _inner_fmus gives them)."""
    found = [{PurePosixPath(name).parts[4] for name in names
              if len(PurePosixPath(name).parts) > 5 and PurePosixPath(name).parts[3] == "binaries"}
             for names in folders.values()]
    return set.intersection(*found) if found else set()


def _guid(identifier, description, sources, table_without_guid, inner):
    """uuid5 of everything the binary and its wiring are made of."""
    root = ET.fromstring(description)
    for attribute in ("guid", "generationDateAndTime"):
        root.attrib.pop(attribute, None)
    digest = hashlib.sha256(ET.tostring(root) + table_without_guid.encode())
    for path in sorted(Path(sources).iterdir()):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    for name, data in inner:
        digest.update(name.encode() + b"\0" + data)
    return str(uuid.uuid5(GUID_NAMESPACE, f"{identifier}:{digest.hexdigest()}"))


def build_native_system_fmu(system_fmu, destination, common):
    """destination/<system>.fmu, the native system FMU of the pythonfmu system FMU at system_fmu (whose inner
    FMUs are native); common: compile_common's (sources, {platform: (toolchain, objects)}). Its binaries are
    those of the platforms of common that every inner FMU has. Returns its path."""
    sources, platforms = common
    with zipfile.ZipFile(system_fmu) as archive:
        description = archive.read("modelDescription.xml")
        config = json.loads(archive.read(CONFIG_RESOURCE))
        folders = _inner_fmus(archive)
        inner = [(name, archive.read(name)) for names in folders.values() for name in names]
        platforms = {platform: built for platform, built in platforms.items() if platform in _inner_platforms(folders)}
        records = [(name, archive.read(name)) for name in archive.namelist()
                   if name.startswith("resources/ssp/") and not name.endswith("/")]
    _check_layout(config, description)
    identifier = ET.fromstring(description).find("CoSimulation").get("modelIdentifier")
    guid = _guid(identifier, description, sources, table_source(config, identifier, ""), inner)
    with tempfile.TemporaryDirectory(prefix="auvcosim_native_system_") as temp:
        temp = Path(temp)
        table = temp / "system_table.c"
        table.write_text(table_source(config, identifier, guid))
        binaries = {}
        for platform, ((cc, flags, link_flags), objects) in platforms.items():
            table_object = temp / f"system_table-{platform}.o"
            _run([cc, *flags, "-I", sources, "-c", "-o", table_object, table], f"{identifier}'s table for {platform}")
            binary = binaries[platform] = temp / platform / f"{identifier}{SUFFIXES[platform]}"
            binary.parent.mkdir()
            _run([cc, *flags, "-o", binary, *objects, table_object, *link_flags], f"{binary.name}")
        c_files = sorted(COMPILED + (table.name,))  # master_loop.c is included by system_fmu.c
        path = Path(destination) / f"{config['system']}.fmu"
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as fmu:
            fmu.writestr("modelDescription.xml", native_model_description(description, guid, c_files, GENERATION_TOOL))
            for platform, binary in binaries.items():
                fmu.write(binary, f"binaries/{platform}/{binary.name}")
            for name, data in inner + records:
                fmu.writestr(name, data)
            for file in sorted(Path(sources).iterdir()):
                fmu.write(file, f"sources/{file.name}")
            fmu.write(table, f"sources/{table.name}")
            fmu.writestr("sources/buildDescription.xml", _build_description(identifier, c_files))
            for name, text in licence_entries(pythonfmu=False).items():
                fmu.writestr(name, text)
    return path


def _build_description(identifier, c_files):
    """sources/buildDescription.xml: the native FMUs' (auv_cosim.builder.native) with libdl beside libm."""
    root = ET.fromstring(build_description(identifier, c_files))
    configuration = root.find("BuildConfiguration")
    ET.SubElement(configuration, "Library", name="dl")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_native_system_fmus(directory, destination, systems=None, win64=None):
    """One native system FMU per pythonfmu system FMU of directory (default: every <name>.fmu there that holds
    resources/system.json and native inner FMUs), into destination; win64: also the Windows binary of each whose
    inner FMUs all have theirs (default: when mingw-w64 is installed). Returns their paths."""
    directory, destination = Path(directory), Path(destination)
    destination.mkdir(parents=True, exist_ok=True)
    if systems:
        paths = [directory / f"{name}.fmu" for name in systems]
    else:
        paths = [path for path in sorted(directory.glob("*.fmu")) if _is_system_fmu(path)]
    with tempfile.TemporaryDirectory(prefix="auvcosim_native_system_common_") as temp:
        common = compile_common(temp, win64)
        return [build_native_system_fmu(path, destination, common) for path in paths]


def _is_system_fmu(path):
    with zipfile.ZipFile(path) as archive:
        return CONFIG_RESOURCE in archive.namelist()
