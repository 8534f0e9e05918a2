"""Native FMUs: the project's components as plain C99 FMI 2.0 co-simulation FMUs, with no Python at run time.

Each native FMU is made from the same FmuDescription (auv_cosim.registry) as its pythonfmu FMU, and from
that FMU's modelDescription.xml, of which only what must differ changes: the GUID, the generation tool
and the list of source files. Its variables, value references, units, ranges, descriptions and defaults
are the pythonfmu FMU's. The C sources are the shared FMI layer (auv_cosim/fmi/c/), the component folder's
``model.c`` and what it includes (its folder, then the shared pieces of each side and the vehicle:
SHARED_PACKAGES; a found x.h brings its x.c); the build adds, generated from the description,
``fmu_variables.h`` (a VR_<name> per variable) and ``fmu_variables.c`` (the table of every variable: type,
causality, start value, unit and the check of its values), the data headers the model includes, generated from
its Python data (auv_cosim.builder.c_data), and ``fmi2_calling_sequence.h``, the FMI 2.0 state table of
auv_cosim.fmi.calling_sequence that the pythonfmu FMUs' status shim is compiled with too. The FMU ships them in
``sources/`` with ``sources/buildDescription.xml`` (the source-FMU description that
fmpy.build.build_platform_binary reads) and the binary
``binaries/linux64/<id>.so``, compiled with ``gcc -std=c99 -O2 -ffp-contract=off``, and, where mingw-w64 is
installed, ``binaries/win64/<id>.dll`` cross-compiled with the same flags.

build_native(destination, python_fmus) writes ``<destination>/<FMU>.fmu`` for every FMU that has a
native model, and ``<destination>/<system>.ssp`` for every system of python_fmus whose FMUs all have one:
the same archive (same SSD, parameter values and plot description) with the FMU files replaced by the
native ones.
"""
import hashlib
import importlib.util
import json
import re
import shutil
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from auv_cosim import registry
from auv_cosim.builder import c_data
from auv_cosim.builder.fmus import BuildError, build_all
from auv_cosim.builder.licenses import licence_entries
from auv_cosim.builder.objects import INCLUDE, Objects, link_binary
from auv_cosim.fmi import calling_sequence, checks

LAYER = "auv_cosim.fmi"  # the FMI 2.0 layer in C, in its c/ folder, beside the Python layer
LAYER_FILES = ("fmi2_layer.c", "values.c", "fmu_state.c", "layer.h", "model.h", "fmi2Functions.h",
               "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
# where a model's #include "x.h" is looked for, after its own folder: the shared pieces of each side and the
# vehicle; a found x.h brings its x.c beside it. The generated headers are written by the build.
SHARED_PACKAGES = ("auv_cosim.plant_fmu.common", "auv_cosim.controller_fmu.common", "auv_cosim.vehicle")
GENERATED_HEADERS = frozenset({"fmu_variables.h", "fmi2_calling_sequence.h"} | set(c_data.GENERATORS))
COMPILE_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-fvisibility=hidden")  # of an object (-c)
LINK_FLAGS = ("-shared", "-Wl,--no-undefined", "-lm")
WIN64_COMPILER = "x86_64-w64-mingw32-gcc"  # mingw-w64 (Debian: gcc-mingw-w64-x86-64)
WIN64_COMPILE_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off")  # of an object (-c)
WIN64_SHARED = ("-shared", "-static-libgcc", "-s")  # a DLL needing KERNEL32.dll and msvcrt.dll only, stripped
WIN64_FLAGS = (*WIN64_COMPILE_FLAGS, *WIN64_SHARED)
WIN64_LINK_FLAGS = ("-lm",)
GENERATION_TOOL = "auv-cosim native (C99)"
GUID_NAMESPACE = uuid.UUID("3f1c2a52-7b0e-5d7e-9a43-6f1d2b8c9e10")  # the native FMUs' GUIDs: uuid5 of their files
C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
TYPE_CODES = {"Real": "TYPE_REAL", "Integer": "TYPE_INTEGER", "Boolean": "TYPE_BOOLEAN", "String": "TYPE_STRING"}
CAUSALITY_CODES = {"parameter": "CAUSALITY_PARAMETER", "input": "CAUSALITY_INPUT", "output": "CAUSALITY_OUTPUT"}
SIMPLE_CHECKS = {checks.finite: "CHECK_FINITE", checks.positive: "CHECK_POSITIVE",
                 checks.non_negative: "CHECK_NON_NEGATIVE", checks.non_negative_integer: "CHECK_NON_NEGATIVE_INTEGER"}


def package_folder(package):
    """The folder of an importable package (a clone's or the installed one)."""
    return Path(importlib.util.find_spec(package).submodule_search_locations[0])


def component_folder(fmu):
    """The folder of the FMU's component (the package of its fmu.py), where its model.c is."""
    return package_folder(registry.slave_module(fmu).rpartition(".")[0])


def native_fmus():
    """The FMUs of the project that have a native model (a model.c in their folder), in registry order."""
    return [name for name in registry.fmus() if (component_folder(name) / "model.c").is_file()]


def compiler():
    """The C compiler the build uses (gcc, else cc); BuildError if there is none."""
    found = shutil.which("gcc") or shutil.which("cc")
    if found is None:
        raise BuildError("no C compiler (gcc or cc) found: needed to build the native FMUs")
    return found


# -- the variable table, from the FMU description ------------------------------------------------------
def _c_string(text):
    return json.dumps(text) if text is not None else "NULL"


def _closure(check):
    """The variables a check function closes over (open_interval's low and high, one_of's choices)."""
    return dict(zip(check.__code__.co_freevars, (cell.cell_contents for cell in check.__closure__ or ())))


def _check_fields(fmu, variable):
    """(check, low, high, choices) of a variable's check, as C initialisers; BuildError for an unknown check."""
    check = variable.check
    if check is None:
        return "CHECK_NONE", "0.0", "0.0", None
    if check in SIMPLE_CHECKS:
        return SIMPLE_CHECKS[check], "0.0", "0.0", None
    qualname = getattr(check, "__qualname__", "")
    if qualname == "open_interval.<locals>.check":
        bounds = _closure(check)
        return "CHECK_OPEN_INTERVAL", repr(float(bounds["low"])), repr(float(bounds["high"])), None
    if qualname == "one_of.<locals>.check":
        return "CHECK_ONE_OF", "0.0", "0.0", sorted(_closure(check)["choices"])
    raise BuildError(f"FMU {fmu}: variable {variable.name} has a check ({qualname or check!r}) that the native "
                     "layer does not know: add it to auv_cosim/fmi/c/values.c and auv_cosim/builder/native.py")


def _model_variables(model_description):
    """[(name, value reference)] of the modelDescription's ScalarVariables, in order."""
    root = ET.fromstring(model_description)
    return [(v.get("name"), int(v.get("valueReference"))) for v in root.iter("ScalarVariable")]


def _check_layout(fmu, description, model_description):
    """The native layer indexes values by value reference: the references must be 0, 1, ... in declaration
    order, every name a C identifier, and the modelDescription's variables those of the description."""
    declared = [(v.name, i) for i, v in enumerate(description.variables)]
    found = _model_variables(model_description)
    if found != declared:
        raise BuildError(f"FMU {fmu}: the variables of its modelDescription.xml are not those of its description "
                         "in declaration order with value references 0, 1, ...")
    bad = [v.name for v in description.variables if not C_NAME.match(v.name)]
    if bad:
        raise BuildError(f"FMU {fmu}: variable names that are no C identifiers: {', '.join(bad)}")


def variables_header(description):
    """fmu_variables.h: VR_<name> for every variable of the FMU."""
    lines = [f"/* Generated by auv_cosim/builder/native.py from the FMU description of {description.name}. */",
             "#ifndef FMU_VARIABLES_H", "#define FMU_VARIABLES_H", "", '#include "model.h"', ""]
    lines += [f"#define VR_{v.name} {vr}" for vr, v in enumerate(description.variables)]
    lines += [f"#define INPUT_COUNT {len(description.inputs)}", f"#define OUTPUT_COUNT {len(description.outputs)}",
              "", "#endif", ""]
    return "\n".join(lines)


def _variable_entry(description, vr, variable, arrays):
    check, low, high, choices = _check_fields(description.name, variable)
    string_choices = integer_choices = "NULL"
    if choices is not None:
        array = f"choices_{variable.name}"
        if variable.type == "String":
            arrays.append(f"static const char *const {array}[] = {{{', '.join(_c_string(c) for c in choices)}}};")
            string_choices = array
        else:
            arrays.append(f"static const int {array}[] = {{{', '.join(str(int(c)) for c in choices)}}};")
            integer_choices = array
    real_start = repr(float(variable.start)) if variable.type == "Real" else "0.0"
    integer_start = str(int(variable.start)) if variable.type in ("Integer", "Boolean") else "0"
    string_start = _c_string(variable.start) if variable.type == "String" else "NULL"
    return (f"    {{{_c_string(variable.name)}, {vr}, {TYPE_CODES[variable.type]}, "
            f"{CAUSALITY_CODES[variable.causality]}, {int(variable.tunable)}, {real_start}, {integer_start}, "
            f"{string_start}, {_c_string(variable.unit)}, {check}, {low}, {high}, {string_choices}, "
            f"{integer_choices}, {len(choices or ())}}},")


def variables_source(description, guid):
    """fmu_variables.c: the FmuInfo of the FMU (identifier, GUID, the table of its variables)."""
    arrays, entries = [], []
    for vr, variable in enumerate(description.variables):
        entries.append(_variable_entry(description, vr, variable, arrays))
    return "\n".join([f"/* Generated by auv_cosim/builder/native.py from the FMU description of {description.name}. */",
                      '#include "fmu_variables.h"', "", *arrays, "",
                      "static const VariableInfo variables[] = {", *entries, "};", "",
                      f"const FmuInfo fmu_info = {{{_c_string(description.name)}, {_c_string(guid)}, variables, "
                      f"{len(description.variables)}}};", ""])


# -- the FMU ---------------------------------------------------------------------------------------------
def _source_files(fmu):
    """{file name in sources/: path} of the FMU's hand-written C files: the layer's, the model's model.c and what it
    includes (found in its folder, then SHARED_PACKAGES; each found x.h with its x.c), transitively."""
    layer = package_folder(LAYER) / "c"
    search = [component_folder(fmu)] + [package_folder(package) for package in SHARED_PACKAGES]
    files = {name: layer / name for name in LAYER_FILES}
    pending = [component_folder(fmu) / "model.c"]
    while pending:
        path = pending.pop()
        if not path.is_file():
            raise BuildError(f"native FMU {fmu}: source file {path} is missing")
        if files.setdefault(path.name, path) != path:
            raise BuildError(f"native FMU {fmu}: two source files are named {path.name}: {files[path.name]}, {path}")
        for header in INCLUDE.findall(path.read_text()):
            if header in files or header in GENERATED_HEADERS:
                continue
            found = next((folder / header for folder in search if (folder / header).is_file()), None)
            if found is None:
                raise BuildError(f"native FMU {fmu}: {path.name} includes {header!r}, which is in none of "
                                 f"{', '.join(str(folder) for folder in search)}")
            pending.append(found)
            if found.with_suffix(".c").is_file() and found.with_suffix(".c").name not in files:
                pending.append(found.with_suffix(".c"))
    return files


def _data_headers(files):
    """The generated data headers (auv_cosim.builder.c_data) the FMU's C files include."""
    return c_data.data_headers({name for path in files.values() for name in INCLUDE.findall(path.read_text())})


def _guid(fmu, model_description, files):
    """A GUID that changes whenever the variables, the state table or a source file change: uuid5 of them."""
    root = ET.fromstring(model_description)
    for attribute in ("guid", "generationDateAndTime"):
        root.attrib.pop(attribute, None)
    digest = hashlib.sha256(ET.tostring(root) + calling_sequence.c_header().encode())
    for name, text in sorted(_data_headers(files).items()):
        digest.update(name.encode() + b"\0" + text.encode())
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name].read_bytes())
    return str(uuid.uuid5(GUID_NAMESPACE, f"{fmu}:{digest.hexdigest()}"))


def native_model_description(model_description, guid, c_files, generation_tool=GENERATION_TOOL):
    """The pythonfmu FMU's modelDescription.xml with what a native FMU changes: its GUID, its generation tool
    and the FMI 2.0 list of source files of its co-simulation interface."""
    root = ET.fromstring(model_description)
    root.set("guid", guid)
    root.set("generationTool", generation_tool)
    co_simulation = root.find("CoSimulation")
    for old in co_simulation.findall("SourceFiles"):
        co_simulation.remove(old)
    sources = ET.SubElement(co_simulation, "SourceFiles")
    for name in c_files:
        ET.SubElement(sources, "File", name=name)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_description(fmu, c_files):
    """sources/buildDescription.xml: the source-FMU description fmpy builds a binary from."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=fmu)
    file_set = ET.SubElement(configuration, "SourceFileSet", language="C99")
    for name in c_files:
        ET.SubElement(file_set, "SourceFile", name=name)
    ET.SubElement(configuration, "Library", name="m")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def compile_binary(sources, output, objects=None, win64=False, link_flags=None):
    """Compile every .c file of the folder sources into the shared library output (linux64, or win64 with
    mingw-w64), each file through objects (auv_cosim.builder.objects: the files the build's FMUs share compiled
    once); link_flags: instead of the platform's; returns output."""
    if win64:
        return link_binary(sources, output, win64_compiler(), WIN64_COMPILE_FLAGS,
                           link_flags or (*WIN64_SHARED, *WIN64_LINK_FLAGS), objects)
    return link_binary(sources, output, compiler(), COMPILE_FLAGS, link_flags or LINK_FLAGS, objects)


def write_sources(fmu, folder, model_description):
    """The FMU's sources/ in folder (hand-written and generated files, buildDescription.xml); returns
    (GUID, the names of its .c files)."""
    description = registry.fmu(fmu)
    _check_layout(fmu, description, model_description)
    files = _source_files(fmu)
    guid = _guid(fmu, model_description, files)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name, path in files.items():
        shutil.copyfile(path, folder / name)
    (folder / "fmu_variables.h").write_text(variables_header(description))
    for name, text in _data_headers(files).items():  # the model's data, generated from its Python data
        (folder / name).write_text(text)
    (folder / "fmu_variables.c").write_text(variables_source(description, guid))
    (folder / "fmi2_calling_sequence.h").write_text(calling_sequence.c_header())
    c_files = sorted(path.name for path in folder.glob("*.c"))
    (folder / "buildDescription.xml").write_bytes(build_description(fmu, c_files))
    return guid, c_files


def win64_compiler():
    """The mingw-w64 cross compiler, or None if it is not installed."""
    return shutil.which(WIN64_COMPILER)


def build_native_fmu(fmu, destination, python_fmu, win64=None, objects=None):
    """Build destination/<fmu>.fmu from the model description of the pythonfmu FMU at python_fmu; with win64
    (default: when mingw-w64 is installed) also its binaries/win64/<fmu>.dll; objects: the build's Objects."""
    if win64 is None:
        win64 = win64_compiler() is not None
    with zipfile.ZipFile(python_fmu) as archive:
        model_description = archive.read("modelDescription.xml")
    with tempfile.TemporaryDirectory(prefix="auvcosim_native_") as temp:
        sources = Path(temp) / "sources"
        guid, c_files = write_sources(fmu, sources, model_description)
        binary = compile_binary(sources, Path(temp) / f"{fmu}.so", objects)
        if win64:
            if win64_compiler() is None:
                raise BuildError(f"native FMU {fmu}: no {WIN64_COMPILER} for the win64 binary (apt-get install "
                                 "gcc-mingw-w64-x86-64)")
            dll = compile_binary(sources, Path(temp) / f"{fmu}.dll", objects, win64=True)
        path = Path(destination) / f"{fmu}.fmu"
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("modelDescription.xml", native_model_description(model_description, guid, c_files))
            archive.write(binary, f"binaries/linux64/{fmu}.so")
            if win64:
                archive.write(dll, f"binaries/win64/{fmu}.dll")
            for file in sorted(sources.iterdir()):
                archive.write(file, f"sources/{file.name}")
            for name, text in licence_entries(pythonfmu=False).items():
                archive.writestr(name, text)
    return path


def _fmus_of_archive(ssp):
    """The FMU names (file stems) an .ssp archive holds in resources/."""
    with zipfile.ZipFile(ssp) as archive:
        return {Path(name).stem for name in archive.namelist()
                if name.startswith("resources/") and name.endswith(".fmu")}


def write_native_archive(ssp, native_folder, destination):
    """destination/<system>.ssp: the archive ssp with each resources/<FMU>.fmu replaced by the native one."""
    target = Path(destination) / Path(ssp).name
    with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        for info in source.infolist():
            name = info.filename
            if name.startswith("resources/") and name.endswith(".fmu"):
                archive.write(Path(native_folder) / Path(name).name, name, zipfile.ZIP_STORED)  # a ZIP already
            else:
                archive.writestr(info, source.read(name))
    return target


def build_native(destination="fmus/native", python_fmus="fmus", win64=None):
    """Every native FMU into destination, and a native variant of every system of python_fmus whose FMUs all
    exist natively; the pythonfmu FMUs that are missing from python_fmus are built there first. win64: also
    the Windows binaries (default: when mingw-w64 is installed). Returns the paths written (FMUs, then
    archives)."""
    destination, python_fmus = Path(destination), Path(python_fmus)
    destination.mkdir(parents=True, exist_ok=True)
    names = native_fmus()
    missing = [name for name in names if not (python_fmus / f"{name}.fmu").is_file()]
    if missing:
        build_all(python_fmus, missing)
    with tempfile.TemporaryDirectory(prefix="auvcosim_objects_") as folder:
        objects = Objects(folder)
        written = [build_native_fmu(name, destination, python_fmus / f"{name}.fmu", win64, objects) for name in names]
    for ssp in sorted(python_fmus.glob("*.ssp")):
        if _fmus_of_archive(ssp) <= set(names):
            written.append(write_native_archive(ssp, destination, destination))
    return written
