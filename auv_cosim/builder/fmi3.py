"""FMI 3.0 co-simulation FMUs: every component with a native model also as a plain C99 FMI 3.0 FMU.

Each is made from the component's one FmuDescription (auv_cosim.registry) and from the same C as its FMI 2.0
native FMU (auv_cosim.builder.native): the folder's ``model.c`` and what it includes, the FMI 2.0 layer and
its generated variable table, and on top ``fmi3_layer.c`` (auv_cosim/fmi/c/), which gives each fmi3 function
by its FMI 2.0 twin. So the numbers, the checks, the state machine and the FMU state are the FMI 2.0 FMU's,
and no model exists twice. The model description says the same in FMI 3.0's terms: the same variables,
value references, descriptions, units (UnitDefinitions), starts, causalities and variabilities, Real as
Float64, Integer as Int32; the independent variable ``time`` FMI 3.0 asks for, at the value reference after
the last variable; the DefaultExperiment; canGetAndSetFMUState and canSerializeFMUState.

The FMU ships ``binaries/x86_64-linux/<id>.so``, compiled with the native FMUs' flags and the linker's version
script ``fmi3_exports.map`` (only the fmi3 functions are exported), ``sources/`` with
``buildDescription.xml`` (a binary built from it by another tool, fmpy.build for one, exports the FMI 2.0
layer's functions too, which no FMI 3.0 importer looks for), and the licences of the project and of the
FMI 2.0 and 3.0 headers; and ``binaries/x86_64-windows/<id>.dll`` where mingw-w64 is installed (the native FMUs'
win64 flags; mingw-w64 exports what the FMI 2.0 headers' dllexport names, so every object but the FMI 3.0 layer's
loses its export directives, the ``.drectve`` section, and the DLL exports the fmi3 functions only).
Beside the FMUs, build_fmi3 writes each system's FMI 3.0 variant (<system>.ssp, the native archive with the FMI
3.0 FMUs inside), which our master runs (auv_cosim.master.fmi3_slave).
"""
import hashlib
import shutil
import subprocess
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from auv_cosim import registry
from auv_cosim.builder import native
from auv_cosim.builder.fmus import BASE_UNITS, BuildError
from auv_cosim.builder.licenses import licence_entries
from auv_cosim.builder.objects import Objects
from auv_cosim.fmi import calling_sequence
from auv_cosim.fmi.slave import ModelSlave

FMI3_FILES = ("fmi3_layer.c", "fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h", "fmi3_exports.map")
PLATFORM = "x86_64-linux"  # FMI 3.0's platform tuple of binaries/
WINDOWS = "x86_64-windows"  # ... of the win64 binary
WIN64_OBJCOPY = "x86_64-w64-mingw32-objcopy"  # mingw-w64's binutils, beside its gcc
GENERATION_TOOL = "auv-cosim native FMI 3.0 (C99)"
TOKEN_NAMESPACE = uuid.UUID("6b0f3e1c-2d4a-5e8b-9c71-0a3f5d2e7b14")  # instantiation tokens: uuid5 of the files
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
TIME = "time"  # the independent variable
LOG_CATEGORIES = (("logStatusWarning", "Log messages with fmi3Warning status."),
                  ("logStatusDiscard", "Log messages with fmi3Discard status."),
                  ("logStatusError", "Log messages with fmi3Error status."),
                  ("logStatusFatal", "Log messages with fmi3Fatal status."),
                  ("logAll", "Log all messages."))


def time_reference(description):
    """The value reference of the independent variable time: one past the FMU's variables (0, 1, ...)."""
    return len(description.variables)


def _start_text(variable):
    if variable.type == "Real":
        return repr(float(variable.start))
    if variable.type == "Boolean":
        return "true" if variable.start else "false"
    return str(int(variable.start)) if variable.type == "Integer" else None


def _variable(parent, variable, vr):
    """One ModelVariables element: the FMI 2.0 FMU's ScalarVariable in FMI 3.0's form."""
    attributes = {"name": variable.name, "valueReference": str(vr), "description": variable.description,
                  "causality": variable.causality}
    if variable.causality == "parameter":
        attributes.update(variability="tunable" if variable.tunable else "fixed", initial="exact")
    elif variable.type == "Real":
        attributes["variability"] = "continuous"
    else:
        attributes["variability"] = "discrete"
    if variable.causality == "output":
        attributes["initial"] = "calculated"  # computed in initialisation mode: no start
    elif variable.type != "String":
        attributes["start"] = _start_text(variable)
    if variable.unit is not None:
        attributes["unit"] = variable.unit
    element = ET.SubElement(parent, FMI3_TYPES[variable.type], attributes)
    if variable.type == "String" and variable.causality != "output":
        ET.SubElement(element, "Start", value=str(variable.start))


def _unit_definitions(root, description):
    units = sorted({v.unit for v in description.variables if v.unit} | {"s"})
    unknown = [unit for unit in units if unit not in BASE_UNITS]
    if unknown:
        raise BuildError(f"FMU {description.name}: units without a BaseUnit definition: {', '.join(unknown)}")
    definitions = ET.SubElement(root, "UnitDefinitions")
    for unit in units:
        element = ET.SubElement(definitions, "Unit", name=unit)
        if BASE_UNITS[unit] is not None:  # a unit without SI exponents (FMI 3.0, 2.4.3: BaseUnit is optional)
            ET.SubElement(element, "BaseUnit", BASE_UNITS[unit])


def model_description(description, token):
    """The FMI 3.0 modelDescription.xml of an FMU description, with its instantiation token."""
    names = [v.name for v in description.variables]
    if TIME in names:
        raise BuildError(f"FMU {description.name}: a variable is named {TIME!r}, the name of FMI 3.0's independent "
                         "variable here")
    root = ET.Element("fmiModelDescription", fmiVersion="3.0", modelName=description.name,
                      description=description.summary, author=ModelSlave.author, version=ModelSlave.version,
                      license=ModelSlave.license, generationTool=GENERATION_TOOL, instantiationToken=token,
                      variableNamingConvention="structured")
    ET.SubElement(root, "CoSimulation", modelIdentifier=description.name, needsExecutionTool="false",
                  canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUState="true",
                  canSerializeFMUState="true", providesDirectionalDerivatives="false",
                  providesAdjointDerivatives="false", providesPerElementDependencies="false",
                  canHandleVariableCommunicationStepSize="true", maxOutputDerivativeOrder="0",
                  providesIntermediateUpdate="false", mightReturnEarlyFromDoStep="false",
                  canReturnEarlyAfterIntermediateUpdate="false", hasEventMode="false",
                  providesEvaluateDiscreteStates="false")
    _unit_definitions(root, description)
    categories = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=name, description=text)
    if description.experiment is not None:
        experiment = description.experiment
        ET.SubElement(root, "DefaultExperiment", startTime=repr(float(experiment.start)),
                      stopTime=repr(float(experiment.stop)), stepSize=repr(float(experiment.step)))
    variables = ET.SubElement(root, "ModelVariables")
    for vr, variable in enumerate(description.variables):
        _variable(variables, variable, vr)
    ET.SubElement(variables, "Float64", name=TIME, valueReference=str(time_reference(description)),
                  description="simulation time", causality="independent", variability="continuous", unit="s")
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [str(vr) for vr, v in enumerate(description.variables) if v.causality == "output"]
    for vr in outputs:
        ET.SubElement(structure, "Output", valueReference=vr)
    for vr in outputs:  # initial="calculated": initial unknowns too
        ET.SubElement(structure, "InitialUnknown", valueReference=vr)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _source_files(fmu):
    """{file name in sources/: path}: the FMI 2.0 native FMU's hand-written C files and the FMI 3.0 layer's."""
    files = native._source_files(fmu)
    layer = native.package_folder(native.LAYER) / "c"
    files.update({name: layer / name for name in FMI3_FILES})
    return files


def _token(fmu, files):
    """An instantiation token that changes whenever the description, the state table or a source file changes."""
    description = registry.fmu(fmu)
    digest = hashlib.sha256(model_description(description, "").replace(b'instantiationToken=""', b""))
    digest.update(calling_sequence.c_header().encode())
    for name, text in sorted(native._data_headers(files).items()):
        digest.update(name.encode() + b"\0" + text.encode())
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name].read_bytes())
    return "{" + str(uuid.uuid5(TOKEN_NAMESPACE, f"{fmu}:{digest.hexdigest()}")) + "}"


def write_sources(fmu, folder):
    """The FMU's sources/ in folder (hand-written and generated files, buildDescription.xml); returns its
    instantiation token."""
    description = registry.fmu(fmu)
    bad = [v.name for v in description.variables if not native.C_NAME.match(v.name)]
    if bad:
        raise BuildError(f"FMU {fmu}: variable names that are no C identifiers: {', '.join(bad)}")
    files = _source_files(fmu)
    token = _token(fmu, files)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name, path in files.items():
        shutil.copyfile(path, folder / name)
    (folder / "fmu_variables.h").write_text(native.variables_header(description))
    for name, text in native._data_headers(files).items():
        (folder / name).write_text(text)
    (folder / "fmu_variables.c").write_text(native.variables_source(description, token))
    (folder / "fmi2_calling_sequence.h").write_text(calling_sequence.c_header())
    c_files = sorted(path.name for path in folder.glob("*.c"))
    (folder / "buildDescription.xml").write_bytes(native.build_description(fmu, c_files))
    return token


def _run(command, what):
    result = subprocess.run([str(part) for part in command], capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"{what} failed: {result.stderr.strip()}")


def compile_win64(sources, output):
    """The win64 DLL of the FMU's sources, exporting the fmi3 functions only: each .c compiled with the native
    FMUs' win64 flags, the export directives (.drectve) of every object but fmi3_layer's removed, then linked."""
    cc, objcopy = native.win64_compiler(), shutil.which(WIN64_OBJCOPY)
    if cc is None or objcopy is None:
        raise BuildError(f"{Path(output).name}: no {native.WIN64_COMPILER} and {WIN64_OBJCOPY} for the win64 binary "
                         "(apt-get install gcc-mingw-w64-x86-64)")
    objects = []
    for source in sorted(Path(sources).glob("*.c")):
        obj = Path(output).parent / f"{source.stem}.win64.o"
        _run([cc, *native.WIN64_COMPILE_FLAGS, "-I", sources, "-c", "-o", obj, source], f"compiling {source.name}")
        if source.name != "fmi3_layer.c":
            _run([objcopy, "--remove-section", ".drectve", obj], f"{WIN64_OBJCOPY} {obj.name}")
        objects.append(obj)
    _run([cc, *native.WIN64_FLAGS, "-o", output, *objects, *native.WIN64_LINK_FLAGS], f"linking {Path(output).name}")
    return Path(output)


def build_fmi3_fmu(fmu, destination, win64=None, objects=None):
    """Build destination/<fmu>.fmu, the FMI 3.0 co-simulation FMU of a component with a native model; with win64
    (default: when mingw-w64 is installed) also its binaries/x86_64-windows/<fmu>.dll; objects: the build's
    Objects (auv_cosim.builder.objects)."""
    if win64 is None:
        win64 = native.win64_compiler() is not None and shutil.which(WIN64_OBJCOPY) is not None
    with tempfile.TemporaryDirectory(prefix="auvcosim_fmi3_") as temp:
        sources = Path(temp) / "sources"
        token = write_sources(fmu, sources)
        link_flags = (*native.LINK_FLAGS, f"-Wl,--version-script={sources / 'fmi3_exports.map'}")
        binary = native.compile_binary(sources, Path(temp) / f"{fmu}.so", objects, link_flags=link_flags)
        dll = compile_win64(sources, Path(temp) / f"{fmu}.dll") if win64 else None
        path = Path(destination) / f"{fmu}.fmu"
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("modelDescription.xml", model_description(registry.fmu(fmu), token))
            archive.write(binary, f"binaries/{PLATFORM}/{fmu}.so")
            if dll is not None:
                archive.write(dll, f"binaries/{WINDOWS}/{fmu}.dll")
            for file in sorted(sources.iterdir()):
                archive.write(file, f"sources/{file.name}")
            for name, text in licence_entries(pythonfmu=False, fmi3=True).items():
                archive.writestr(name, text)
    return path


def build_fmi3(destination="fmus/fmi3", names=None, systems_from=None, win64=None):
    """The FMI 3.0 FMU of every component with a native model (or of names) into destination and, with
    systems_from (a folder of .ssp archives, e.g. fmus/native), the FMI 3.0 variant of each of its systems
    whose FMUs all exist here: the same archive with each resources/<FMU>.fmu replaced by the FMI 3.0 one.
    win64: also the Windows binaries (default: when mingw-w64 is installed). Returns the paths written (FMUs, then
    archives)."""
    destination = Path(destination)
    destination.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="auvcosim_objects_") as folder:
        objects = Objects(folder)
        written = [build_fmi3_fmu(name, destination, win64, objects) for name in names or native.native_fmus()]
    return written + (write_fmi3_archives(destination, systems_from) if systems_from else [])


def write_fmi3_archives(folder, systems_from):
    """folder/<system>.ssp for each archive of systems_from whose FMUs are all in folder (FMI 3.0 FMUs): the same
    archive with each resources/<FMU>.fmu replaced by folder/<FMU>.fmu. Returns the paths written."""
    names = {path.stem for path in Path(folder).glob("*.fmu")}
    return [native.write_native_archive(ssp, folder, folder) for ssp in sorted(Path(systems_from).glob("*.ssp"))
            if native._fmus_of_archive(ssp) <= names]
