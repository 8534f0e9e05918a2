"""OSP's own configuration of each system, beside its .ssp: ``<system>.OspSystemStructure.xml``, and
``<model>_OspModelDescription.xml`` beside each FMU whose ports the OSP interface specification's variable
groups describe.

Written from the built archive (auv_cosim.ssp_format.reader reads it, as our master does), so that the OSP file
says exactly what the SSD says:

- **Simulators**: one per ssd:Component, in Element order, named as the component, ``source`` the FMU file
  beside the configuration (``<Fmu>.fmu``, a path relative to the configuration file, checked to be the very
  FMU the archive holds) and ``stepSize`` where the component carries libcosim's step-size hint
  (``ssd:Annotations/ssc:Annotation[@type="com.opensimulationplatform"]/osp:StepSizeHint/@value``, which
  libcosim's ssp_parser reads from an SSD; a whole multiple of the base step, else refused by name).
  The table gives no component its own step yet (the multi-rate issue adds it); when the SSD writer writes the
  hint, every OSP file carries it with no change here.
- **InitialValues**: the component's parameter bindings (inline ssv:ParameterSet or .ssv, with ``prefix``, and
  the system-level ``<component>.<name>`` bindings), typed Real, Integer, Boolean or String as bound; Real
  values are written with repr, which round-trips every double. OSP's format 0.1 has no Enumeration: such a
  binding is refused by name rather than written as an Integer the FMU variable's type would not accept.
- **Connections**: a VariableConnection per ssd:Connection (start, then end), except where the connection
  maps its value (an ssc:LinearTransformation, or a unit conversion the reader folds into one): OSP's format has
  a LinearTransformation *function* (``out = offset + factor * in``, libcosim's
  cosim/function/linear_transformation.cpp), so such a connection becomes that function, named
  ``linear_<end>_<connector>``, with a SignalConnection from the start to its ``in`` and one from its ``out``
  to the end. The factor and offset are the reader's effective ones (the same numbers the master applies, as
  ``value * factor + offset``: the same double, since IEEE addition and multiplication commute).
  Variable groups are not used for the connections: the controllers' inputs are plane-agnostic (unit "1"), so
  no OSP-IS group type describes them, and a VariableGroupConnection needs the same structure on both sides.
- **StartTime, EndTime, BaseStepSize** from the DefaultExperiment and the OSP step annotation, **Algorithm**
  ``fixedStep``: libcosim's fixed-step algorithm steps every simulator from the previous communication point's
  outputs (Jacobi), as ``auv-cosim run --coupling jacobi`` does. libcosim's other algorithm, ``ecco``, adapts
  the step from the energy flowing through power bonds (pairs of effort and flow variables in both directions,
  e.g. force and velocity); these systems are signal flow (states to controllers, fin commands to the plant)
  and have none, which libcosim refuses for ecco ("No power bonds were found"), so it is not written.

The model descriptions come from each FMU's folder: ``OSP_VARIABLE_GROUPS`` in its fmu.py, a tuple of groups
``(type, name, members)``, members being variable names or nested groups; the element names are OSP-IS's
(Generic, LinearVelocity, AngularDisplacement, ShaftSpeed, ...). Every variable must be an input or an output
of the FMU, all of one causality within a group; each Variable carries its FMU unit. libcosim looks for
``<modelName>_OspModelDescription.xml`` beside the FMU file, then beside the configuration file.

Both files are written in OSP's namespaces as the default namespace (no prefix): libcosim's parsers find
elements by unprefixed tag name (getElementsByTagName, older versions and the model description) or by
namespace and local name (getElementsByTagNameNS), and an unprefixed element in OSP's namespace satisfies both. They validate against the schemas in ``osp_schemas/`` (:func:`schema`).
"""
import functools
import importlib
import math
import os
import zipfile
import zlib
from pathlib import Path

from lxml import etree

from auv_cosim import registry
from auv_cosim.ssp_format.archive import open_archive, read_xml
from auv_cosim.ssp_format.reader import NS, OSP_ANNOTATION, SSD_NAME, read_ssp

STRUCTURE_NAMESPACE = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
STRUCTURE_VERSION = "0.1"  # the only version OspSystemStructure.xsd 0.1.1 allows (fixed)
MODEL_DESCRIPTION_NAMESPACE = "https://open-simulation-platform.com/OspModelDescription/1.0.0"
MODEL_DESCRIPTION_VERSION = "1.0"  # fixed by OspModelDescription.xsd (OSP-IS 1.0.0)
STRUCTURE_SUFFIX = ".OspSystemStructure.xml"  # <system>.OspSystemStructure.xml beside <system>.ssp
MODEL_DESCRIPTION_SUFFIX = "_OspModelDescription.xml"  # <modelName>_OspModelDescription.xml beside the FMU
SCHEMAS = Path(__file__).resolve().parent / "osp_schemas"
SCHEMA_FILES = {"structure": "OspSystemStructure.xsd", "model description": "OspModelDescription.xsd"}
ALGORITHM = "fixedStep"
INITIAL_TYPES = ("Real", "Integer", "Boolean", "String")  # the InitialValue types of OSP's format 0.1
STEP_TOLERANCE = 1e-9  # relative: a step-size hint within this of a whole multiple of the base step is one


class OspConfigError(ValueError):
    """A system or FMU that OSP's configuration cannot say honestly; the message names what and why."""


@functools.cache
def schema(kind):
    """The lxml XMLSchema of "structure" (OspSystemStructure.xsd) or "model description" (OspModelDescription.xsd)."""
    return etree.XMLSchema(file=str(SCHEMAS / SCHEMA_FILES[kind]))


def _element(parent, tag, namespace=STRUCTURE_NAMESPACE, **attributes):
    return etree.SubElement(parent, f"{{{namespace}}}{tag}", attributes)


def _number(value):
    """A double as xs:double text that reads back as the same double."""
    return repr(float(value))


# -- the system structure ---------------------------------------------------------------------------------------
def _checked_step(label, component, hint, base):
    """The hint as a simulator's stepSize: a positive whole multiple of the base step (libcosim steps a
    simulator every stepSize / baseStepSize base steps)."""
    ratio = hint / base if math.isfinite(hint) and hint > 0.0 else 0.0
    if ratio < 1.0 - STEP_TOLERANCE or abs(ratio - round(ratio)) > STEP_TOLERANCE * ratio:
        raise OspConfigError(f"{label}: component {component!r}: step-size hint {hint!r} s is no whole multiple "
                             f"of the base step {base!r} s")
    return hint


@functools.lru_cache(maxsize=256)
def _crc32(path, size, mtime_ns):
    """CRC-32 of a file (as its ZIP entry records it), once per file version (size and mtime in the key)."""
    with path.open("rb") as handle:
        return zlib.crc32(handle.read())


def _source(archive, label, component, configuration_folder, fmu_folder):
    """The FMU file of a component beside the configuration, relative to it; the same bytes as the archive's."""
    path = Path(fmu_folder) / Path(component.source).name
    if not path.is_file():
        raise OspConfigError(f"{label}: component {component.name!r}: {path} is missing (the OSP configuration "
                             "names the FMU files beside it; build them with 'auv-cosim build')")
    stat = path.stat()
    if _crc32(path.resolve(), stat.st_size, stat.st_mtime_ns) != archive.getinfo(component.source).CRC:
        raise OspConfigError(f"{label}: component {component.name!r}: {path} is not the FMU the archive holds "
                             f"({component.source}); rebuild with 'auv-cosim build'")
    return Path(os.path.relpath(path, configuration_folder)).as_posix()


def _initial_values(simulator, component, label):
    if not component.parameters:
        return
    values = _element(simulator, "InitialValues")
    for parameter in component.parameters:
        if parameter.type not in INITIAL_TYPES:
            raise OspConfigError(f"{label}: component {component.name!r}: parameter {parameter.name!r} is an "
                                 f"{parameter.type}; OSP's format {STRUCTURE_VERSION} has initial values of the types "
                                 f"{', '.join(INITIAL_TYPES)} only")
        text = {"Real": _number, "Boolean": lambda v: "true" if v else "false"}.get(parameter.type, str)
        typed = _element(_element(values, "InitialValue", variable=parameter.name), parameter.type)
        typed.set("value", text(parameter.value))


def _variable(parent, tag, simulator, name):
    _element(parent, tag, simulator=simulator, name=name)


def function_name(connection):
    """The LinearTransformation function of a connection that maps its value."""
    return f"linear_{connection.end_element}_{connection.end_connector}"


def _connections(root, system, label):
    """Functions (the linear maps) and Connections of the structure, in connection order."""
    mapped = [c for c in system.connections if (c.factor, c.offset) != (1.0, 0.0)]
    names = {c.name for c in system.components}
    if mapped:
        functions = _element(root, "Functions")
        for connection in mapped:
            name = function_name(connection)
            if name in names:
                raise OspConfigError(f"{label}: the function of connection {connection} would be named {name!r}, "
                                     "which a component already is")
            _element(functions, "LinearTransformation", name=name, factor=_number(connection.factor),
                     offset=_number(connection.offset))
    connections = _element(root, "Connections")
    for connection in system.connections:
        if (connection.factor, connection.offset) == (1.0, 0.0):
            joined = _element(connections, "VariableConnection")
            _variable(joined, "Variable", connection.start_element, connection.start_connector)
            _variable(joined, "Variable", connection.end_element, connection.end_connector)
            continue
        for signal, element, connector in (("in", connection.start_element, connection.start_connector),
                                           ("out", connection.end_element, connection.end_connector)):
            joined = _element(connections, "SignalConnection")
            _element(joined, "Signal", function=function_name(connection), name=signal)
            _variable(joined, "Variable", element, connector)


def structure_document(ssp_path, configuration_folder=None, fmu_folder=None):
    """The OspSystemStructure element of the system of an .ssp archive.

    configuration_folder: where the file will be (default: beside the archive); fmu_folder: where the FMU files
    are (default: beside the archive), named in ``source`` relative to the configuration folder.
    """
    ssp_path = Path(ssp_path)
    configuration_folder = Path(configuration_folder or ssp_path.parent)
    fmu_folder = Path(fmu_folder or ssp_path.parent)
    label = ssp_path.name
    system = read_ssp(ssp_path)
    if system.step_size is None or system.stop_time is None:
        raise OspConfigError(f"{label}: the SSD gives no {'step (osp:FixedStepAlgorithm baseStepSize)' if system.step_size is None else 'stop time'}, "
                             "which the OSP configuration needs")
    hints = {c.name: c.step_size for c in system.components if c.step_size is not None}  # the reader's osp:StepSizeHint
    root = etree.Element(f"{{{STRUCTURE_NAMESPACE}}}OspSystemStructure", nsmap={None: STRUCTURE_NAMESPACE},
                         version=STRUCTURE_VERSION)
    root.append(etree.Comment(f" {system.name}: written by auv-cosim from {label} (ssp/osp.py) "))
    for tag, value in (("StartTime", system.start_time), ("EndTime", system.stop_time),
                       ("BaseStepSize", system.step_size)):
        _element(root, tag).text = _number(value)
    _element(root, "Algorithm").text = ALGORITHM
    simulators = _element(root, "Simulators")
    with zipfile.ZipFile(ssp_path) as archive:
        for component in system.components:
            simulator = _element(simulators, "Simulator", name=component.name,
                                 source=_source(archive, label, component, configuration_folder, fmu_folder))
            if component.name in hints:
                simulator.set("stepSize", _number(_checked_step(label, component.name, hints[component.name],
                                                                system.step_size)))
            _initial_values(simulator, component, label)
    _connections(root, system, label)
    return root


def _bytes(root):
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def write_structure(ssp_path, directory=None, fmu_folder=None):
    """Write <directory>/<system>.OspSystemStructure.xml (default directory: beside the archive); returns its path."""
    ssp_path = Path(ssp_path)
    directory = Path(directory or ssp_path.parent)
    target = directory / f"{ssp_path.stem}{STRUCTURE_SUFFIX}"
    data = _bytes(structure_document(ssp_path, directory, fmu_folder))
    partial = target.with_name(target.name + ".partial")
    partial.write_bytes(data)
    os.replace(partial, target)
    return target


# -- the model descriptions ---------------------------------------------------------------------------------------
def variable_groups(fmu):
    """OSP_VARIABLE_GROUPS of an FMU's fmu.py, or () when its ports have no OSP-IS description."""
    module = importlib.import_module(registry.fmu(fmu).slave.__module__)
    return getattr(module, "OSP_VARIABLE_GROUPS", ())


@functools.cache
def group_types():
    """OSP-IS's variable group types in the order its schema's sequences take them (VariableGroupsType; a
    Generic group holds its Variables first, then groups in the same order)."""
    xs = {"xs": "http://www.w3.org/2001/XMLSchema"}
    root = etree.parse(str(SCHEMAS / SCHEMA_FILES["model description"])).getroot()
    return tuple(root.xpath("xs:complexType[@name='VariableGroupsType']/xs:sequence/xs:element/@name", namespaces=xs))


def _ordered(members, fmu, name):
    """Variables first, then groups by OSP-IS type order (a stable sort: the table's order within a type)."""
    types = group_types()
    for member in members:
        if not isinstance(member, str) and member[0] not in types:
            raise OspConfigError(f"{fmu}: variable group {name!r} holds a {member[0]!r}, which is no OSP-IS group "
                                 f"type ({', '.join(types)})")
    return sorted(members, key=lambda m: -1 if isinstance(m, str) else types.index(m[0]))


def _group(parent, group, interface, fmu, causalities):
    kind, name, members = group
    node = _element(parent, kind, MODEL_DESCRIPTION_NAMESPACE, name=name)
    for member in _ordered(members, fmu, name):
        if not isinstance(member, str):
            _group(node, member, interface, fmu, causalities)
            continue
        causality, _, unit = interface.get(member, (None, None, None))
        if causality not in ("input", "output"):
            raise OspConfigError(f"{fmu}: variable group {name!r} names {member!r}, which is no input or output "
                                 f"of {fmu}")
        causalities.add(causality)
        variable = _element(node, "Variable", MODEL_DESCRIPTION_NAMESPACE, ref=member)
        if unit:
            variable.set("unit", unit)


def model_description_document(fmu):
    """The OspModelDescription element of an FMU of the project, or None when it has no variable groups."""
    groups = variable_groups(fmu)
    if not groups:
        return None
    interface = registry.fmu(fmu).interface()
    root = etree.Element(f"{{{MODEL_DESCRIPTION_NAMESPACE}}}OspModelDescription",
                         nsmap={None: MODEL_DESCRIPTION_NAMESPACE}, version=MODEL_DESCRIPTION_VERSION)
    node = _element(root, "VariableGroups", MODEL_DESCRIPTION_NAMESPACE)
    for group in _ordered(groups, fmu, "VariableGroups"):
        causalities = set()
        _group(node, group, interface, fmu, causalities)
        if len(causalities) > 1:
            raise OspConfigError(f"{fmu}: variable group {group[1]!r} mixes inputs and outputs")
    return root


def model_description_name(fmu_path):
    """<modelName>_OspModelDescription.xml of an FMU file: the name libcosim looks for (its modelName)."""
    with zipfile.ZipFile(fmu_path) as archive:
        model_name = etree.fromstring(archive.read("modelDescription.xml")).get("modelName")
    return f"{model_name}{MODEL_DESCRIPTION_SUFFIX}"


def write_model_descriptions(fmu_folder, directory=None):
    """Write <modelName>_OspModelDescription.xml for every FMU of the project in fmu_folder that has variable
    groups, into directory (default: beside the FMUs); returns the paths."""
    fmu_folder = Path(fmu_folder)
    directory = Path(directory or fmu_folder)
    written = []
    for fmu in registry.fmus():
        path = fmu_folder / f"{fmu}.fmu"
        root = model_description_document(fmu)
        if root is None or not path.is_file():
            continue
        target = directory / model_description_name(path)
        target.write_bytes(_bytes(root))
        written.append(target)
    return written


def write_osp_configs(folder):
    """Beside the .ssp of every system of the table in folder: <system>.OspSystemStructure.xml; beside the FMUs their
    OspModelDescription files. Returns the paths (what 'auv-cosim build' writes for fmus/ and fmus/native/)."""
    from auv_cosim.ssp.scenarios import SYSTEMS

    folder = Path(folder)
    written = write_model_descriptions(folder)
    written += [write_structure(folder / f"{name}.ssp") for name in SYSTEMS if (folder / f"{name}.ssp").is_file()]
    return written
