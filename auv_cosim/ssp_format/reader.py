"""Read an SSP 1.0 archive (.ssp) into a flat system description.

Supported subset (anything else is refused with a message naming it):
  - one ssd:System whose Elements are FMU components (ssd:Component) stored in
    the archive, referenced by relative URIs (e.g. ``resources/Plant.fmu``);
  - ssd:Connections between component connectors, each optionally with an
    ``ssc:LinearTransformation`` (end = factor * start + offset);
  - ssd:ParameterBindings on components or on the system, inline
    (``ssd:ParameterValues/ssv:ParameterSet``) or from an .ssv file in the
    archive, with Real, Integer, Boolean, String and Enumeration values; the
    binding's ``prefix`` is prepended to every parameter name (SSP 1.0);
    system-level names are ``<component>.<variable>``;
  - ssd:DefaultExperiment startTime/stopTime, and the communication step from
    the OSP annotation ``osp:FixedStepAlgorithm baseStepSize``;
  - a component's own communication step from the OSP annotation libcosim's SSP loader reads on an
    ssd:Component (src/cosim/ssp/ssp_parser.cpp): ``ssd:Annotations/ssc:Annotation
    type="com.opensimulationplatform"/osp:StepSizeHint value="0.05"`` [s] (Component.step_size; whether it is
    a whole multiple of the base step is the master's check, auv_cosim.master.plan.step_factors);
  - units: every Real connection is checked and converted through the SSD's ssd:Units,
    the connectors' units and the FMUs' UnitDefinitions (auv_cosim.ssp_format.units); the
    conversion is folded into the connection's factor and offset, which the master applies
    (value * factor + offset);
  - ssv:Enumeration values are item names, read as the value of that item of the FMU
    variable's enumeration type;
  - files marked SSP 2.x that use SSP 1.0 features only (SSP 2.0 keeps the 1.0 namespaces);
    the SSP 2.0 features this reader finds are refused by name (TWO_ONLY_TYPES, TWO_ONLY_KINDS,
    TWO_ONLY_ELEMENTS, TWO_ONLY_IMPLEMENTATIONS).

Every check is linear in the size of the file (dictionaries and counters, no per-element scans
of other elements), each distinct .ssv is parsed once per read however often it is bound, and
the structure a file may make is bounded: at most MAX_COMPONENTS components, MAX_CONNECTORS
connectors, MAX_CONNECTIONS connections and MAX_PARAMETERS bound parameter values (each binding
of an .ssv counts its values again), refused by name with the numbers beyond that.

fmpy's own reader (fmpy.ssp.ssd) looks for ``ssd:LinearTransformation``
although SSP 1.0 puts it in the ``ssc`` namespace, so this module parses the
SSD with lxml itself; it validates against the SSP 1.0 schemas bundled with
fmpy.  The archive and its XML are read through auv_cosim.ssp_format.archive, which refuses
hostile entries, ZIP bombs, oversized XML and DTDs/entities.
"""
import functools
import math
import re
import zipfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from lxml import etree

from auv_cosim.ssp_format import units
from auv_cosim.ssp_format.archive import SspError, checked_entries, fmu_model_description, open_archive, read_xml

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
OSP_ANNOTATION = "com.opensimulationplatform"  # the namespace URI of osp: is matched by local names
OSP_NAMESPACE = "http://opensimulationplatform.com/SSP/OSPAnnotations"  # the URI the archives written here declare
FMU_TYPE = "application/x-fmu-sharedlibrary"
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
SSD_NAME = "SystemStructure.ssd"
MAX_COMPONENTS = 100_000  # components of one system, 1 to this
MAX_CONNECTORS = 500_000  # connectors of all components together
MAX_CONNECTIONS = 200_000  # connections of one system
MAX_PARAMETERS = 200_000  # parameter values bound in all, each binding of an .ssv counting its values again
SSP_NAMESPACES = frozenset(NS.values()) | {"http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
                                           "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary"}
# What SSP 2.0 adds to the 1.0 formats (SSP 2.0, section 1.5 "Changes in 2.0.0"), as this reader finds it:
TWO_ONLY_TYPES = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                  "Clock")  # FMI 3.0 data types and clocks, on connectors, parameters and dictionary entries
TWO_ONLY_KINDS = ("clock", "structuralParameter", "local", "constant")  # new connector kinds
TWO_ONLY_ELEMENTS = {"Dimension": "array dimensions (ssc:Dimension)", "MetaData": "meta data (ssc:MetaData)",
                     "Signature": "digital signatures (ssc:Signature)"}
TWO_ONLY_IMPLEMENTATIONS = ("ScheduledExecution",)  # the FMI 3.0 scheduled-execution component kind
SSP1_VERSION = re.compile(r"1[.][0-9]+(-.*)?")  # the 1.0 schema's pattern of the version attribute
SSP2_VERSION = re.compile(r"2[.][0-9]+(-.*)?")


@dataclass(frozen=True)
class Connector:
    name: str
    kind: str
    type: str  # one of TYPES, or "" when the SSD gives none
    unit: str = ""  # the unit the SSD gives the connector (ssc:Real/@unit), "" when none


@dataclass(frozen=True)
class Parameter:
    name: str  # variable name inside the component
    type: str  # SSV type: Real, Integer, Boolean, String, Enumeration
    value: object  # float, int, bool or str
    origin: str  # where the value was bound, for messages


@dataclass
class Component:
    name: str
    source: str  # path of the FMU inside the archive
    connectors: dict = field(default_factory=dict)  # name -> Connector
    parameters: list = field(default_factory=list)  # [Parameter], in binding order
    step_size: float | None = None  # its own communication step [s] (osp:StepSizeHint), None: the base step


@dataclass(frozen=True)
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0

    def __str__(self):
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass
class SystemStructure:
    path: Path
    name: str
    components: list  # [Component] in SSD Element order
    connections: list  # [Connection]
    start_time: float
    stop_time: float | None
    step_size: float | None

    def component(self, name):
        by_name = self._by_name()
        if name not in by_name:
            raise SspError(f"{self.path.name}: no component {name!r} (components: {', '.join(by_name)})")
        return by_name[name]

    def _by_name(self):
        """{name: Component}, made once (again if components was changed since)."""
        cached = self.__dict__.get("_index")
        if cached is None or cached[0] != len(self.components):
            cached = self.__dict__["_index"] = (len(self.components), {c.name: c for c in self.components})
        return cached[1]


@functools.cache
def _schema(name):
    """The SSP 1.0 schema of that name, as fmpy ships it, loaded once per process."""
    import fmpy.ssp

    return etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / name))


def _parse(archive, name, label, schema_name):
    """Root element of an SSD or SSV of the archive, valid SSP 1.0 (or SSP 2.x using 1.0 features only)."""
    root = read_xml(archive, name, label)
    version = root.get("version")
    if version is not None and SSP2_VERSION.fullmatch(version):
        _refuse_two_only_features(root, f"{label}: {name} (SSP {version})")
        root.set("version", "1.0")  # SSP 2.0 keeps the 1.0 namespaces: the 1.0 schema checks the rest
    schema = _schema(schema_name)
    valid = schema.validate(root)
    if version is not None:
        root.set("version", version)
    if not valid:
        entry = schema.error_log[0]
        raise SspError(f"{label}: {name} is not valid SSP 1.0 (line {entry.line}): {entry.message}")
    return root


def _two_only_feature(element):
    """The SSP 2.0 feature element is or declares, or None."""
    name = etree.QName(element).localname
    if name in TWO_ONLY_TYPES:
        return f"the FMI 3.0 type {name}"
    if name in TWO_ONLY_ELEMENTS:
        return TWO_ONLY_ELEMENTS[name]
    if name == "Connector" and element.get("kind") in TWO_ONLY_KINDS:
        return f"connector kind {element.get('kind')!r}"
    if name == "Component" and element.get("implementation") in TWO_ONLY_IMPLEMENTATIONS:
        return f"component implementation {element.get('implementation')!r}"
    return None


def _refuse_two_only_features(root, what):
    """SspError listing the SSP 2.0 features of root (outside annotations, whose content is free), with the
    line of the first use of each."""
    found = {}
    pending = [root]
    while pending:
        element = pending.pop()
        if not isinstance(element.tag, str) or etree.QName(element).namespace not in SSP_NAMESPACES:
            continue
        if etree.QName(element).localname == "Annotation":
            continue
        feature = _two_only_feature(element)
        if feature is not None:
            found[feature] = min(found.get(feature, element.sourceline), element.sourceline)
        pending.extend(element)
    if found:
        listed = ", ".join(f"{feature} (line {line})" for feature, line in sorted(found.items(), key=lambda f: f[1]))
        raise SspError(f"{what} uses SSP 2.0 features this reader does not support: {listed}; "
                       "SSP 2.x files are read when they use SSP 1.0 features only")


# The lexical forms of XML Schema's xs:double and xs:int (ASCII digits only, surrounding whitespace collapsed):
# Python's float() and int() also take "1_000", full-width or other Unicode digits, which no SSP file may hold.
XSD_DOUBLE = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?|[+-]?INF|NaN")
XSD_INT = re.compile(r"[+-]?[0-9]+")
INT32 = (-2 ** 31, 2 ** 31 - 1)  # xs:int, which an FMI 2.0 Integer (a C int) is


def _float(text, what):
    """A finite xs:double: every number the SSD or an SSV gives (times, step, factors, Real values) must be one."""
    if not (isinstance(text, str) and XSD_DOUBLE.fullmatch(text.strip(" \t\n\r"))):
        raise SspError(f"{what} = {text!r} is not a number (an xs:double such as 1.5e-3)")
    value = float(text)
    if not math.isfinite(value):
        raise SspError(f"{what} = {text!r} is not a finite number")
    return value


def _int(text, what):
    """An xs:int: an integer in 32 bits, as an FMI 2.0 Integer is (a larger one would wrap in the FMU)."""
    if not (isinstance(text, str) and XSD_INT.fullmatch(text.strip(" \t\n\r"))):
        raise SspError(f"{what} = {text!r} is not an integer")
    value = int(text)
    if not INT32[0] <= value <= INT32[1]:
        raise SspError(f"{what} = {text!r} does not fit an Integer of 32 bits ({INT32[0]} to {INT32[1]})")
    return value


def _value(kind, text, what):
    """A parameter value of an SSV type, parsed as its XML Schema type wherever it is written (SSD or SSV)."""
    if kind == "Real":
        return _float(text, what)
    if kind == "Integer":
        return _int(text, what)
    if kind == "Enumeration":
        return text  # an item name, resolved against the FMU's enumeration type (_enumeration_value)
    if kind == "Boolean":
        if text in ("true", "1"):
            return True
        if text in ("false", "0"):
            return False
        raise SspError(f"{what} = {text!r} is not a Boolean (true, false, 1, 0)")
    return "" if text is None else text


def parameter_values(root, label):
    """[(name, type, value)] of an ssv:ParameterSet element (an Enumeration value is its item name)."""
    values = []
    for parameter in root.findall("ssv:Parameters/ssv:Parameter", NS):
        name = parameter.get("name")
        for kind in TYPES:
            entry = parameter.find(f"ssv:{kind}", NS)
            if entry is not None:
                values.append((name, kind, _value(kind, entry.get("value"), f"{label}: parameter {name!r}")))
                break
        else:
            child = next(iter(parameter), None)
            kind = etree.QName(child).localname if child is not None else "nothing"
            raise SspError(f"{label}: parameter {name!r} has unsupported type {kind}")
    return values


def _resolve(base, uri, what, archive, label):
    """Path inside the archive of a relative URI in the SSD."""
    if uri is None:
        raise SspError(f"{label}: {what} has no source")
    if "://" in uri or uri.startswith("/"):
        raise SspError(f"{label}: {what} source {uri!r} must be a relative path inside the archive")
    path = str(PurePosixPath(base) / uri) if base else uri
    parts = []
    for part in path.split("/"):
        if part == "..":
            if parts:
                parts.pop()
        elif part not in ("", "."):
            parts.append(part)
    path = "/".join(parts)
    if path not in archive.NameToInfo:
        raise SspError(f"{label}: {what} source {uri!r} is not in the archive")
    return path


class _Reading:
    """What one read of an archive keeps: its parsed .ssv files and the counts the limits bound."""

    def __init__(self, archive, label):
        self.archive = archive
        self.label = label
        self.parameter_sets = {}  # .ssv path -> [(name, type, value)], each file parsed once
        self.parameters = 0  # parameter values bound so far, 0 to MAX_PARAMETERS

    def parameter_set(self, path):
        if path not in self.parameter_sets:
            root = _parse(self.archive, path, self.label, "SystemStructureParameterValues.xsd")
            self.parameter_sets[path] = parameter_values(root, f"{self.label}: {path}")
        return self.parameter_sets[path]

    def bind(self, count, where):
        self.parameters += count
        if self.parameters > MAX_PARAMETERS:
            raise SspError(f"{self.label}: {where}: more than {MAX_PARAMETERS} parameter values bound "
                           f"({self.parameters} so far); the limit bounds the memory a system file can take")

    def bindings(self, element, where):
        """[(full name, type, value, origin)] of the ParameterBindings on one element."""
        found = []
        for binding in element.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            prefix = binding.get("prefix", "")
            if binding.find("ssd:ParameterMapping", NS) is not None:
                raise SspError(f"{self.label}: {where}: parameter mappings (ssd:ParameterMapping) are not supported")
            source = binding.get("source")
            if source is not None:
                origin = _resolve("", source, f"{where} parameter binding", self.archive, self.label)
                values = self.parameter_set(origin)
            else:
                origin = f"{where} inline parameter set"
                values = [value for parameter_set in binding.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
                          for value in parameter_values(parameter_set, f"{self.label}: {origin}")]
            self.bind(len(values), where)
            found.extend((prefix + name, kind, value, origin) for name, kind, value in values)
        return found


CONNECTOR_TYPES = frozenset(f"{{{NS['ssc']}}}{kind}" for kind in TYPES + ("Binary",))  # ssc:Real ... ssc:Binary


def _connectors(element):
    """{name: Connector} of an element's ssd:Connectors, each connector's children looked at once."""
    connectors = {}
    for connector in element.iterfind("ssd:Connectors/ssd:Connector", NS):
        kind, unit = "", ""
        for typed in connector:
            if typed.tag in CONNECTOR_TYPES:
                kind = etree.QName(typed).localname
                unit = typed.get("unit", "") if kind == "Real" else ""
        connectors[connector.get("name")] = Connector(connector.get("name"), connector.get("kind"), kind, unit)
    return connectors


def _step_size(experiment, label):
    if experiment is None:
        return None
    found = experiment.xpath(
        "ssd:Annotations/ssc:Annotation[@type=$kind]/*[local-name()='Algorithm']/*[local-name()='FixedStepAlgorithm']",
        namespaces=NS, kind=OSP_ANNOTATION)
    if not found:
        return None
    algorithm = found[0]
    return _float(algorithm.get("baseStepSize"), f"{label}: osp:FixedStepAlgorithm baseStepSize")


def _step_size_hint(element, name, label):
    """The osp:StepSizeHint value [s] of an ssd:Component (None without one); SspError when it is no positive
    finite number."""
    found = element.xpath("ssd:Annotations/ssc:Annotation[@type=$kind]/*[local-name()='StepSizeHint']",
                          namespaces=NS, kind=OSP_ANNOTATION)
    if not found:
        return None
    what = f"{label}: component {name!r}: osp:StepSizeHint value"
    value = _float(found[0].get("value"), what)
    if not (math.isfinite(value) and value > 0.0):
        raise SspError(f"{what} {value!r} must be a positive finite number [s]")
    return value


STEP_TOLERANCE = 1e-9  # relative: a step hint within this of a whole multiple of the base step is that multiple
MAX_FACTOR = 10**9  # base steps per component step at most: the most steps a run takes (auv_cosim.master.plan)


def step_factor(component, hint, h):
    """Base steps of h [s] per communication step hint [s] of the named component (None: 1).

    The hint must be a whole multiple of h within STEP_TOLERANCE (relative: decimal steps such as 0.05 / 0.001
    are 50 only to rounding), else SspError naming the component. Never rounded: libcosim floors a
    non-multiple with a warning (src/cosim/algorithm/fixed_step_algorithm.cpp, calculate_decimation_factor)
    and Ecos and Vico ceil it (max(1, ceil(hint / base step)): ecos/algorithm/fixed_step_algorithm.cpp,
    calculateDecimationFactor), so one archive would be two systems.
    """
    if hint is None:
        return 1
    ratio = hint / h
    if not ratio <= MAX_FACTOR:
        raise SspError(f"component {component!r}: communication step {hint!r} s is {ratio:.3g} of the system's "
                       f"steps {h!r} s, more than the {MAX_FACTOR:.0e} a run takes (check the units of both)")
    factor = round(ratio)
    if factor < 1 or abs(ratio - factor) > STEP_TOLERANCE * max(1.0, ratio):
        raise SspError(f"component {component!r}: communication step {hint!r} s is not a whole multiple of the "
                       f"system's step {h!r} s ({ratio:.6g} steps): choose a multiple of the step")
    return factor


def _over_limit(count, limit, what, label):
    if count > limit:
        raise SspError(f"{label}: {count} {what}, more than the {limit} allowed (the limit bounds the memory "
                       "a system file can take)")


def _twice(names):
    """The names that appear more than once, sorted (one pass over names)."""
    return sorted(name for name, count in Counter(names).items() if count > 1)


def _not_a_system(path):
    """What to do with an FMU given where an .ssp system is expected."""
    beside = path.with_suffix(".ssp")
    system = (f"its system archive {beside}" if beside.is_file()
              else "a system's .ssp archive or name (auv-cosim list)")
    return (f"{path}: an FMU (modelDescription.xml, no {SSD_NAME}), not an SSP system: simulate it with fmpy "
            f"(fmpy simulate {path}), or give {system}")


def read_ssp(path):
    """SystemStructure of the .ssp archive at path; SspError for anything wrong or unsupported."""
    path = Path(path)
    label = path.name
    if not path.is_file():
        raise SspError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        raise SspError(f"{path}: not an SSP archive (not a ZIP file)")
    with open_archive(path, label) as archive:
        checked_entries(archive, label)
        if SSD_NAME not in archive.NameToInfo:
            if "modelDescription.xml" in archive.NameToInfo:
                raise SspError(_not_a_system(path))
            raise SspError(f"{path}: no {SSD_NAME} at the root of the archive")
        root = _parse(archive, SSD_NAME, label, "SystemStructureDescription.xsd")
        system = root.find("ssd:System", NS)
        if system.find("ssd:Elements/ssd:System", NS) is not None:
            raise SspError(f"{label}: nested systems are not supported (flatten the system)")
        if system.find("ssd:Elements/ssd:SignalDictionaryReference", NS) is not None:
            raise SspError(f"{label}: signal dictionaries are not supported")
        reading = _Reading(archive, label)
        components = _components(system, reading)
        by_name = {c.name: c for c in components}
        for full, kind, value, origin in reading.bindings(system, "system"):
            owner, _, variable = full.partition(".")
            if owner not in by_name or not variable:
                raise SspError(f"{label}: {origin}: parameter {full!r} names no component "
                               f"(expected <component>.<variable>; components: {', '.join(by_name)})")
            by_name[owner].parameters.append(Parameter(variable, kind, value, origin))
        elements = system.findall("ssd:Connections/ssd:Connection", NS)
        _over_limit(len(elements), MAX_CONNECTIONS, "connections", label)
        by_source = {source: _Fmu(fmu_model_description(archive, source, label))
                     for source in dict.fromkeys(c.source for c in components)}
        fmus = {c.name: by_source[c.source] for c in components}
        for component in components:
            component.parameters = [_enumeration_value(p, component, fmus[component.name], label)
                                    for p in component.parameters]
        ssd_units = units.ssd_units(root, NS, label)
        connections = [_connection(e, by_name, fmus, ssd_units, label) for e in elements]
        twice = _twice(f"{c.end_element}.{c.end_connector}" for c in connections)
        if twice:
            raise SspError(f"{label}: inputs connected more than once: {', '.join(twice)}")
        experiment = root.find("ssd:DefaultExperiment", NS)
        start = 0.0 if experiment is None else _float(experiment.get("startTime", "0"), f"{label}: startTime")
        stop = None if experiment is None or experiment.get("stopTime") is None else _float(
            experiment.get("stopTime"), f"{label}: stopTime")
        return SystemStructure(path, root.get("name") or path.stem, components, connections, start, stop,
                               _step_size(experiment, label))


def _components(system, reading):
    """[Component] of the system's Elements, each with its connectors and bindings, names unique."""
    label = reading.label
    elements = system.findall("ssd:Elements/ssd:Component", NS)
    _over_limit(len(elements), MAX_COMPONENTS, "components", label)
    components, connectors = [], 0
    for element in elements:
        name = element.get("name")
        kind = element.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise SspError(f"{label}: component {name!r} has type {kind!r}; only FMUs ({FMU_TYPE}) are supported")
        if element.get("implementation", "any") not in ("any", "CoSimulation"):
            raise SspError(f"{label}: component {name!r} asks for implementation "
                           f"{element.get('implementation')!r}; only co-simulation is supported")
        source = _resolve("", element.get("source"), f"component {name!r}", reading.archive, label)
        component = Component(name, source, _connectors(element), step_size=_step_size_hint(element, name, label))
        connectors += len(component.connectors)
        _over_limit(connectors, MAX_CONNECTORS, "connectors", label)
        for full, kind, value, origin in reading.bindings(element, f"component {name!r}"):
            component.parameters.append(Parameter(full, kind, value, origin))
        components.append(component)
    if not components:
        raise SspError(f"{label}: the system has no components")
    duplicates = _twice(c.name for c in components)
    if duplicates:
        raise SspError(f"{label}: component names used twice: {', '.join(duplicates)}")
    return components


class _Fmu:
    """What the reader needs of a component's FMU: its variables by name and its units."""

    def __init__(self, model_description):
        self.variables = {v.name: v for v in model_description.modelVariables}
        self.units = units.fmu_units(model_description)


def _enumeration_value(parameter, component, fmu, label):
    """parameter, an Enumeration bound by item name, with the value of that item in the FMU variable's type."""
    if parameter.type != "Enumeration":
        return parameter
    what = f"{label}: {parameter.origin}: parameter {parameter.name!r} = {parameter.value!r}"
    variable = fmu.variables.get(parameter.name)
    declared = getattr(variable, "declaredType", None)
    if variable is None or variable.type != "Enumeration" or declared is None:
        raise SspError(f"{what} is an ssv:Enumeration, but {parameter.name!r} is no Enumeration variable of "
                       f"component {component.name!r}")
    items = {item.name: item.value for item in declared.items}
    if parameter.value not in items:
        raise SspError(f"{what} is not an item of the enumeration {declared.name!r} (items: {', '.join(items)})")
    return Parameter(parameter.name, parameter.type, _int(str(items[parameter.value]), what), parameter.origin)


def _end(components, fmus, ssd_units, element_name, connector_name, where):
    """(connector unit or None, map from the FMU variable's value to the connector's) of one connection end."""
    connector = components[element_name].connectors[connector_name]
    declared = None
    if connector.unit:
        declared = ssd_units.get(connector.unit)
        if declared is None:
            raise SspError(f"{where}: connector {element_name}.{connector_name} has unit {connector.unit!r}, "
                           f"which the SSD's ssd:Units does not define (defined: {', '.join(ssd_units) or 'none'})")
    fmu = fmus[element_name]
    variable = fmu.variables.get(connector_name)
    fmu_unit = None if variable is None else units.variable_unit(variable, fmu.units)
    return units.connector_side(declared, fmu_unit, f"{where}: connector {element_name}.{connector_name}")


LINEAR_TRANSFORMATION = f"{{{NS['ssc']}}}LinearTransformation"
CONNECTION_TYPES = ("Real", "Integer", "Boolean", "")  # "": an untyped connector (the FMU variable's type)
OTHER_TRANSFORMATIONS = frozenset(f"{{{NS['ssc']}}}{kind}MappingTransformation"
                                  for kind in ("Boolean", "Integer", "Enumeration"))


def _connection(element, components, fmus, ssd_units, label):
    start_element, end_element = element.get("startElement"), element.get("endElement")
    start_connector, end_connector = element.get("startConnector"), element.get("endConnector")
    text = f"{start_element}.{start_connector} -> {end_element}.{end_connector}"
    if start_element is None or end_element is None:
        raise SspError(f"{label}: connection {text}: connections to system connectors are not supported")
    for element_name, connector, role, kinds in ((start_element, start_connector, "start", ("output",)),
                                                 (end_element, end_connector, "end", ("input",))):
        if element_name not in components:
            raise SspError(f"{label}: connection {text}: unknown component {element_name!r} "
                           f"(components: {', '.join(components)})")
        connectors = components[element_name].connectors
        if connector not in connectors:
            raise SspError(f"{label}: connection {text}: component {element_name!r} has no connector "
                           f"{connector!r} (connectors: {', '.join(connectors) or 'none'})")
        if connectors[connector].kind not in kinds:
            raise SspError(f"{label}: connection {text}: {role} connector {element_name}.{connector} is "
                           f"{connectors[connector].kind!r}, must be {' or '.join(kinds)}")
        if connectors[connector].type not in CONNECTION_TYPES:
            raise SspError(f"{label}: connection {text}: connector {element_name}.{connector} has type "
                           f"{connectors[connector].type}; connections join Real, Integer or Boolean connectors")
    types = {components[e].connectors[c].type for e, c in ((start_element, start_connector),
                                                            (end_element, end_connector))} - {""}
    if len(types) > 1:
        raise SspError(f"{label}: connection {text}: joins a {' and a '.join(sorted(types))} connector (SSP "
                       "converts no type)")
    transformation = units.IDENTITY
    for child in element:  # at most one transformation, and annotations (SSP 1.0 schema)
        if child.tag == LINEAR_TRANSFORMATION and types & {"Integer", "Boolean"}:
            raise SspError(f"{label}: connection {text}: ssc:LinearTransformation applies to Real connections "
                           f"only, this one is {types.pop()}")
        if child.tag == LINEAR_TRANSFORMATION:
            transformation = (_float(child.get("factor", "1"), f"{label}: connection {text}: factor"),
                              _float(child.get("offset", "0"), f"{label}: connection {text}: offset"))
        elif child.tag in OTHER_TRANSFORMATIONS:
            raise SspError(f"{label}: connection {text}: ssc:{etree.QName(child).localname} is not supported")
    where = f"{label}: connection {text}"
    suppress = element.get("suppressUnitConversion") in ("true", "1")
    factor, offset = units.connection_map(_end(components, fmus, ssd_units, start_element, start_connector, where),
                                          _end(components, fmus, ssd_units, end_element, end_connector, where),
                                          transformation, suppress, where)
    for number, name in ((factor, "factor"), (offset, "offset")):
        if not math.isfinite(number):
            raise SspError(f"{where}: the effective {name} (unit conversion and transformation) is {number!r}, "
                           "not a finite number")
    return Connection(start_element, start_connector, end_element, end_connector, factor, offset)
