"""Edits of a system: a user's FMU in place of a component, start values, an FMU inserted on a connection.

One Edits object says what to change; edit_system() checks all of it against the system's archive and the
user's FMUs before anything runs, lists every mismatch in one SspError (one line each, all of them, not the
first only), and writes the edited system as a new .ssp archive: the original SSD edited (every other
element, unit, binding, the DefaultExperiment and the step annotation kept) and the user's FMUs stored
under resources/. The master, fmpy, libcosim and Ecos then read it as any archive, and
auv_cosim.ssp_format.reader checks and converts its units as for any archive (auv_cosim.ssp_format.units).

- replace {component: PATH.fmu}: the component runs the user's FMU. Its connectors are matched by name, or
  through map {"component.connector": "variable"} (also for its bound parameters). Checked: FMI 2.0
  co-simulation with a binary for this platform; every output of the old component another component reads
  exists on the new FMU, with causality output and the same type (missing: refused); every connected input
  exists with causality input (missing: the connection is dropped and listed, or refused when strict);
  units: the connector keeps the unit the system declares for it (the contract), and the new FMU's variable
  must convert to it (converted, listed; refused by name when it cannot); each parameter the system binds
  on the component is applied where the new FMU has a parameter of that name (after map) and type, and
  listed, one line each, where it is dropped.
- set {"component.variable": value}: a start value for a parameter, bound in the component's parameter set
  (replacing a binding of the same name), type- and range-checked against the FMU's description (the
  user's FMU where the component is replaced); an unknown name is refused naming the close matches. A value
  given as text (the command line) is read as the variable's type.
- insert {name: (PATH.fmu, "start.connector", "end.connector")}: the connection start -> end is split
  into start -> name.<input> and name.<output> -> end, the FMU's one Real input and output, or those named
  by map {"name.in": variable, "name.out": variable}. The inserted component is placed right before the end
  component in the Element order (so in Gauss-Seidel it reads the start's output of this step if the start
  steps before it, and the end reads its output of this step); its connectors declare the units of the
  connectors it sits between.

- step_of {component: seconds}: the component's own communication step, written as the OSP step-size hint
  libcosim reads on its ssd:Component (``osp:StepSizeHint value``, replacing one it had; ssp/writer.py): the
  master steps it once per period and holds its outputs in between (auv_cosim.master.run). Checked: the
  component exists, the step is a positive finite number and a whole multiple of the system's step
  (auv_cosim.master.plan.step_factors, which checks it again against the step a run takes).

Messages name the component, the connector or parameter, and the FMU file; the notes (what was dropped or
converted) come back with the written archive.
"""
import difflib
import math
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from auv_cosim.ssp_format import fmi_versions, units
from auv_cosim.ssp_format.archive import (MODEL_DESCRIPTION, SspError, checked_entries, fmu_model_description,
                                          open_archive, parse_xml, parsed_model_description, read_xml)
from auv_cosim.ssp_format.reader import NS, OSP_ANNOTATION, OSP_NAMESPACE, SSD_NAME, _float, _int, read_ssp, step_factor

SSD = f"{{{NS['ssd']}}}"
SSC = f"{{{NS['ssc']}}}"
SSV = f"{{{NS['ssv']}}}"
CONNECTOR_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
SSV_TYPE = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
            "String": "String"}  # FMU variable type -> the ssv: element its start value is bound as
INSERT_ENDS = ("in", "out")  # the map keys "<inserted>.in" and "<inserted>.out" choose its input and output
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")  # a component name an edit may add


class EditError(SspError):
    """Edits that do not fit the system: every mismatch, one per line after the first."""

    def __init__(self, problems):
        self.problems = list(problems)
        super().__init__(f"{len(self.problems)} problem{'s' if len(self.problems) > 1 else ''} with the edits: "
                         + "; ".join(self.problems))


@dataclass(frozen=True)
class Insert:
    fmu: Path  # the FMU inserted
    start: str  # "component.connector" the connection starts at (an output)
    end: str  # "component.connector" it ends at (an input)


def _pairs(value):
    return tuple(value.items()) if isinstance(value, dict) else tuple(value)


@dataclass(frozen=True)
class Edits:
    """What to change in a system (each a dict or a tuple of (key, value) pairs); see the module's docstring."""

    replace: tuple = ()  # ((component, PATH.fmu), ...)
    map: tuple = ()  # (("component.connector", "variable"), ...)
    set: tuple = ()  # (("component.variable", value), ...): value a number, a bool, or text read as the type
    insert: tuple = ()  # ((name, Insert or (PATH.fmu, "start.connector", "end.connector")), ...)
    strict: bool = False  # refuse a replacement that drops a connected input instead of listing it
    step_of: tuple = ()  # ((component, seconds), ...): its own communication step, a number or text

    def __post_init__(self):
        object.__setattr__(self, "replace", tuple((c, Path(p)) for c, p in _pairs(self.replace)))
        object.__setattr__(self, "map", _pairs(self.map))
        object.__setattr__(self, "set", _pairs(self.set))
        object.__setattr__(self, "step_of", _pairs(self.step_of))
        object.__setattr__(self, "insert", tuple((n, i if isinstance(i, Insert) else Insert(Path(i[0]), i[1], i[2]))
                                                 for n, i in _pairs(self.insert)))

    def __bool__(self):
        return bool(self.replace or self.map or self.set or self.insert or self.step_of)

    @classmethod
    def from_arguments(cls, replace=(), map=(), set=(), insert=(), strict=False, step_of=()):
        """Edits from command-line texts: COMPONENT=PATH.fmu, COMPONENT.CONNECTOR=VARIABLE,
        COMPONENT.VARIABLE=VALUE, NAME=PATH.fmu@START.CONNECTOR:END.CONNECTOR, COMPONENT=SECONDS."""
        inserts = []
        for text in insert:
            name, fmu = _assignment(text, "--insert", "NAME=PATH.fmu@START.CONNECTOR:END.CONNECTOR")
            path, at, ends = fmu.rpartition("@")
            start, colon, end = ends.partition(":")
            if not (at and colon and "." in start and "." in end):
                raise SspError(f"--insert {text!r} is not NAME=PATH.fmu@START.CONNECTOR:END.CONNECTOR "
                               "(e.g. delay=delay.fmu@plant.psi:steering.x3)")
            inserts.append((name, Insert(Path(path), start, end)))
        return cls(replace=[_assignment(t, "--replace", "COMPONENT=PATH.fmu") for t in replace],
                   map=[_assignment(t, "--map", "COMPONENT.CONNECTOR=VARIABLE", dotted=True) for t in map],
                   set=[_assignment(t, "--set", "COMPONENT.VARIABLE=VALUE", dotted=True) for t in set],
                   insert=inserts, strict=strict,
                   step_of=[_assignment(t, "--step-of", "COMPONENT=SECONDS") for t in step_of])


def _assignment(text, option, form, dotted=False):
    key, equals, value = text.partition("=")
    if not (equals and key and value) or (dotted and "." not in key):
        raise SspError(f"{option} {text!r} is not {form}")
    return key.strip(), value.strip()


@dataclass
class EditedSystem:
    path: Path  # the edited .ssp archive
    notes: list = field(default_factory=list)  # what was dropped or converted, one line each


class _Fmu:
    """A user's FMU: its file, its model description (fmpy's) and units, checked as the archive's FMUs are."""

    def __init__(self, path, what, problems):
        self.path = Path(path)
        self.md = None
        try:
            self.md = _user_model_description(self.path, what)
        except SspError as error:
            problems.append(str(error))
            return
        if not fmi_versions.supported(self.md):
            problems.append(f"{what}: {self.path.name} is an FMI {self.md.fmiVersion} FMU; FMI 2.0 and 3.0 only")
        elif self.md.coSimulation is None:
            problems.append(f"{what}: {self.path.name} has no co-simulation interface (model exchange only)")
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.units = units.fmu_units(self.md)

    @property
    def usable(self):
        return self.md is not None and fmi_versions.supported(self.md) and self.md.coSimulation is not None

    def named(self, causalities, kinds=None):
        return [n for n, v in self.variables.items() if v.causality in causalities and (kinds is None or v.type in kinds)]


def _user_model_description(path, what):
    """fmpy's ModelDescription of the FMU file at path, through auv_cosim.ssp_format.archive's checks, with its binary
    for this platform present."""
    import fmpy

    if not path.is_file():
        raise SspError(f"{what}: no such file {path}")
    if not zipfile.is_zipfile(path):
        raise SspError(f"{what}: {path} is not an FMU (not a ZIP file)")
    label = f"{what}: {path.name}"
    with open_archive(path, label) as fmu:
        checked_entries(fmu, label)
        if MODEL_DESCRIPTION not in fmu.NameToInfo:
            raise SspError(f"{label} has no {MODEL_DESCRIPTION}")
        data = fmu.read(MODEL_DESCRIPTION)
        parse_xml(data, f"{label}: {MODEL_DESCRIPTION}")  # refuses a DOCTYPE
        md = fmi_versions.in_fmi2_terms(parsed_model_description(data, label))
        if md.coSimulation is not None:
            binary = (f"binaries/{fmi_versions.binary_platform(md)}/{md.coSimulation.modelIdentifier}"
                      f"{fmpy.sharedLibraryExtension}")
            if binary not in fmu.NameToInfo:
                raise SspError(f"{label} has no binary for this platform ({binary})")
    return md


SETTABLE = ("parameter", "input")  # the causalities --set gives a start value (an input: one connected to nothing)


def _close(name, candidates):
    found = difflib.get_close_matches(name, candidates, n=3, cutoff=0.5)
    return f"did you mean {', '.join(found)}?" if found else f"known: {', '.join(candidates) or 'none'}"


def _split(dotted):
    component, _, variable = dotted.partition(".")
    return component, variable


class _Editor:
    """One edit of one archive: the parsed structure, the SSD tree, the problems and the notes."""

    def __init__(self, source, edits):
        self.source = Path(source)
        self.edits = edits
        self.structure = read_ssp(self.source)
        self.problems = []
        self.notes = []
        with open_archive(self.source, self.source.name) as archive:
            self.root = read_xml(archive, SSD_NAME, self.source.name)
        self.elements = {e.get("name"): e for e in self.root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)}
        self.connections = self.root.find("ssd:System/ssd:Connections", NS)
        self.unit_table = units.ssd_units(self.root, NS, self.source.name)
        self.user_fmus = {}  # component -> _Fmu of a replaced or inserted component
        self.archive_mds = {}  # component -> ModelDescription of an unedited component's FMU (for --set)
        self.added = {}  # archive entry -> the FMU file stored there

    # -- replace --------------------------------------------------------------------------------------------
    def replace(self, component, path):
        what = f"--replace {component}"
        if component not in self.elements:
            self.problems.append(f"{what}: the system has no component {component!r} "
                                 f"({_close(component, list(self.elements))})")
            return
        fmu = self.user_fmus[component] = _Fmu(path, what, self.problems)
        if not fmu.usable:
            return
        renames = {c: v for (key, v) in self.edits.map for c_, c in [_split(key)] if c_ == component}
        element = self.elements[component]
        reads = {}  # output connector -> the inputs reading it
        feeds = {}  # input connector -> its connection elements
        for connection in self.connections:
            if connection.get("startElement") == component:
                reads.setdefault(connection.get("startConnector"), []).append(connection)
            if connection.get("endElement") == component:
                feeds.setdefault(connection.get("endConnector"), []).append(connection)
        known = {c.get("name") for c in element.iterfind("ssd:Connectors/ssd:Connector", NS)} | {
            p.name for p in self.structure.component(component).parameters}
        for connector in list(element.iterfind("ssd:Connectors/ssd:Connector", NS)):
            self._replace_connector(component, fmu, element, connector, renames, reads, feeds)
        self._replace_bindings(component, fmu, element, renames)
        for key in renames:
            if key not in known:
                self.problems.append(f"--map {component}.{key}={renames[key]}: {component!r} has no connector or "
                                     f"bound parameter {key!r}")
        connected = set(reads) | set(feeds)
        for name in fmu.named(("input",)):
            if name not in {renames.get(c, c) for c in connected}:
                self.notes.append(f"{component}: input {name!r} of {fmu.path.name} is connected to nothing "
                                  "(it keeps its start value)")
        element.set("source", self._store(fmu.path))

    def _replace_connector(self, component, fmu, element, connector, renames, reads, feeds):
        name = connector.get("name")
        kind = connector.get("kind")
        new = renames.get(name, name)
        variable = fmu.variables.get(new)
        typed = next((child for child in connector if child.tag in {SSC + t for t in CONNECTOR_TYPES}), None)
        kind_type = etree.QName(typed).localname if typed is not None else ""
        where = f"--replace {component}={fmu.path.name}"
        shown = new if new == name else f"{new!r} (mapped from {name!r})"
        if kind == "output" and name in reads:
            readers = ", ".join(f"{c.get('endElement')}.{c.get('endConnector')}" for c in reads[name])
            if variable is None:
                self.problems.append(f"{where}: output {shown} that {readers} reads is not a variable of the FMU "
                                     f"(its outputs: {', '.join(fmu.named(('output',))) or 'none'}; --map "
                                     f"{component}.{name}=VARIABLE names another)")
                return
            if variable.causality != "output" or (kind_type and variable.type != kind_type):
                self.problems.append(f"{where}: {shown}, which {readers} reads, is {variable.causality} "
                                     f"{variable.type} in the FMU; it must be an output {kind_type or 'variable'}")
                return
        elif kind == "input" and name in feeds:
            sources = ", ".join(f"{c.get('startElement')}.{c.get('startConnector')}" for c in feeds[name])
            fits = variable is not None and variable.causality == "input" and (not kind_type or variable.type == kind_type)
            if not fits:
                found = f"{fmu.path.name} has no variable {new!r}" if variable is None else \
                    f"is {variable.causality} {variable.type} in the FMU"
                if self.edits.strict or variable is not None:
                    self.problems.append(f"{where}: input {shown}, fed by {sources}, {found}"
                                         + (" (--strict)" if variable is None else ""))
                    return
                self.notes.append(f"{component}: input {name!r} (from {sources}) dropped: {found}")
                for connection in feeds[name]:
                    self.connections.remove(connection)
                element.find("ssd:Connectors", NS).remove(connector)
                return
        elif variable is None or variable.causality != kind or (kind_type and variable.type != kind_type):
            element.find("ssd:Connectors", NS).remove(connector)  # a declaration the new FMU has no use for
            return
        if new != name:
            connector.set("name", new)
            for connection in reads.get(name, []):
                connection.set("startConnector", new)
            for connection in feeds.get(name, []):
                connection.set("endConnector", new)
        if kind_type == "Real":
            self._check_unit(component, fmu, variable, typed, f"{where}: {shown}")

    def _check_unit(self, component, fmu, variable, typed, where):
        """The new FMU variable's unit against the unit the system declares on the connector: converted (noted)
        or refused by name."""
        declared = self.unit_table.get(typed.get("unit")) if typed.get("unit") else None
        fmu_unit = units.variable_unit(variable, fmu.units)
        try:
            _, (factor, offset) = units.connector_side(declared, fmu_unit, where)
        except SspError as error:
            self.problems.append(str(error))
            return
        if (factor, offset) != units.IDENTITY:
            self.notes.append(f"{component}.{variable.name}: {fmu_unit.name!r} converted to the system's "
                              f"{declared.name!r} (x {factor:.9g}{f' + {offset:.9g}' if offset else ''})")

    def _replace_bindings(self, component, fmu, element, renames):
        for parameter in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            if parameter.get("source") is not None:
                self.problems.append(f"--replace {component}: its parameters are bound from {parameter.get('source')}, "
                                     "which edits do not rewrite (bind them inline)")
                return
        for entry in list(element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/"
                                           "ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS)):
            name = entry.get("name")
            new = renames.get(name, name)
            variable = fmu.variables.get(new)
            kind = etree.QName(entry[0]).localname
            if variable is None or variable.causality != "parameter" or SSV_TYPE[variable.type] != (
                    "Integer" if kind == "Enumeration" else kind):
                value = entry[0].get("value")
                found = "no such variable" if variable is None else f"{variable.causality} {variable.type} there"
                self.notes.append(f"{component}: parameter {name} = {value} dropped ({found} in {fmu.path.name})")
                entry.getparent().remove(entry)
            elif new != name:
                entry.set("name", new)

    def _store(self, path):
        """The archive entry the FMU file goes to: resources/<name>.fmu, numbered when the name is taken."""
        taken = {c.source for c in self.structure.components} | set(self.added)
        for path_ in self.added:
            if self.added[path_] == path:
                return path_
        entry, k = f"resources/{path.name}", 1
        while entry in taken:
            entry, k = f"resources/{path.stem}-{k}.fmu", k + 1
        self.added[entry] = path
        return entry

    # -- insert ---------------------------------------------------------------------------------------------
    def insert(self, name, insertion):
        what = f"--insert {name}"
        if not NAME.fullmatch(name) or name in self.elements:
            self.problems.append(f"{what}: {name!r} is " + ("already a component" if name in self.elements
                                                            else "not a component name (letters, digits, _ and -)"))
            return
        start_element, start_connector = _split(insertion.start)
        end_element, end_connector = _split(insertion.end)
        connection = next((c for c in self.connections
                           if (c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                               c.get("endConnector")) == (start_element, start_connector, end_element, end_connector)),
                          None)
        if connection is None:
            known = [f"{c.get('startElement')}.{c.get('startConnector')}:{c.get('endElement')}.{c.get('endConnector')}"
                     for c in self.connections]
            self.problems.append(f"{what}: no connection {insertion.start} -> {insertion.end} "
                                 f"({_close(f'{insertion.start}:{insertion.end}', known)})")
            return
        fmu = self.user_fmus[name] = _Fmu(insertion.fmu, what, self.problems)
        if not fmu.usable:
            return
        chosen = {}
        for end, causality in zip(INSERT_ENDS, ("input", "output")):
            named = dict(self.edits.map).get(f"{name}.{end}")
            candidates = fmu.named((causality,), ("Real",))
            if named is not None and named not in candidates:
                self.problems.append(f"{what}: --map {name}.{end}={named}: {fmu.path.name} has no Real {causality} "
                                     f"{named!r} ({_close(named, candidates)})")
            elif named is None and len(candidates) != 1:
                self.problems.append(f"{what}: {fmu.path.name} has {len(candidates)} Real {causality}s "
                                     f"({', '.join(candidates) or 'none'}); name one with --map {name}.{end}=VARIABLE")
            else:
                chosen[end] = named or candidates[0]
        if len(chosen) < 2:
            return
        self._add_component(name, fmu, chosen, connection)

    def _add_component(self, name, fmu, chosen, connection):
        start_unit = self._connector_unit(connection.get("startElement"), connection.get("startConnector"))
        end_unit = self._connector_unit(connection.get("endElement"), connection.get("endConnector"))
        element = etree.Element(SSD + "Component", name=name, source=self._store(fmu.path))
        connectors = etree.SubElement(element, SSD + "Connectors")
        for variable, kind, unit in ((chosen["in"], "input", start_unit), (chosen["out"], "output", end_unit)):
            connector = etree.SubElement(connectors, SSD + "Connector", name=variable, kind=kind)
            typed = etree.SubElement(connector, SSC + "Real")
            if unit:
                typed.set("unit", unit)
            self._check_unit(name, fmu, fmu.variables[variable], typed, f"--insert {name}={fmu.path.name}: {variable}")
        before = self.elements[connection.get("endElement")]
        before.addprevious(element)
        self.elements[name] = element
        second = etree.Element(SSD + "Connection", startElement=name, startConnector=chosen["out"],
                               endElement=connection.get("endElement"), endConnector=connection.get("endConnector"))
        connection.set("endElement", name)
        connection.set("endConnector", chosen["in"])
        connection.addnext(second)

    def _connector_unit(self, component, connector):
        for entry in self.elements[component].iterfind("ssd:Connectors/ssd:Connector", NS):
            if entry.get("name") == connector:
                typed = entry.find("ssc:Real", NS)
                return typed.get("unit") if typed is not None else None
        return None

    # -- set ------------------------------------------------------------------------------------------------
    def set(self, dotted, value):
        component, name = _split(dotted)
        what = f"--set {dotted}"
        if component not in self.elements:
            self.problems.append(f"{what}: the system has no component {component!r} "
                                 f"({_close(component, list(self.elements))})")
            return
        variables = self._variables(component)
        if variables is None:
            return
        settable = [n for n, v in variables.items() if v.causality in SETTABLE]
        variable = variables.get(name)
        if variable is None or variable.causality not in SETTABLE:
            found = "is no variable" if variable is None else f"is {variable.causality}, not a parameter or input"
            self.problems.append(f"{what}: {name!r} {found} of {component!r} ({_close(name, settable)})")
            return
        feeds = [f"{c.get('startElement')}.{c.get('startConnector')}" for c in self.connections
                 if c.get("endElement") == component and c.get("endConnector") == name]
        if feeds:
            self.problems.append(f"{what}: input {name!r} of {component!r} is fed by {', '.join(feeds)}, which sets it "
                                 "before every step: a start value would never act (only an input connected to "
                                 "nothing keeps one)")
            return
        try:
            typed = start_value(variable, value, what)
        except SspError as error:
            self.problems.append(str(error))
            return
        self._bind(component, name, SSV_TYPE[variable.type], typed)

    def _variables(self, component):
        """{name: variable} of the component's FMU (the user's where it is replaced or inserted)."""
        if component in self.user_fmus:
            fmu = self.user_fmus[component]
            return fmu.variables if fmu.usable else None
        if component not in self.archive_mds:
            source = self.structure.component(component).source
            with open_archive(self.source, self.source.name) as archive:
                self.archive_mds[component] = fmu_model_description(archive, source, self.source.name)
        return {v.name: v for v in self.archive_mds[component].modelVariables}

    def _bind(self, component, name, kind, value):
        element = self.elements[component]
        text = ("true" if value else "false") if kind == "Boolean" else repr(value) if kind == "Real" else str(value)
        for entry in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/"
                                      "ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS):
            if entry.get("name") == name:
                entry.remove(entry[0])
                etree.SubElement(entry, SSV + kind, value=text)
                return
        parameters = element.find("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/ssv:ParameterSet/"
                                  "ssv:Parameters", NS)
        if parameters is None:
            bindings = element.find("ssd:ParameterBindings", NS)
            if bindings is None:
                bindings = etree.Element(SSD + "ParameterBindings")
                annotations = element.find("ssd:Annotations", NS)  # the XSD puts Annotations last
                element.insert(len(element) if annotations is None else element.index(annotations), bindings)
            values = etree.SubElement(etree.SubElement(bindings, SSD + "ParameterBinding"), SSD + "ParameterValues")
            parameter_set = etree.SubElement(values, SSV + "ParameterSet", version="1.0", name="edits")
            parameters = etree.SubElement(parameter_set, SSV + "Parameters")
        entry = etree.SubElement(parameters, SSV + "Parameter", name=name)
        etree.SubElement(entry, SSV + kind, value=text)

    # -- step_of --------------------------------------------------------------------------------------------
    def step_of(self, component, value):
        """The component's own communication step [s] as its osp:StepSizeHint (replacing one it had)."""
        seconds = self._step_seconds(component, value, f"--step-of {component}")
        if seconds is None:
            return
        element = self.elements[component]
        for old in element.xpath("ssd:Annotations/ssc:Annotation[@type=$kind][*[local-name()='StepSizeHint']]",
                                 namespaces=NS, kind=OSP_ANNOTATION):
            old.getparent().remove(old)
        annotations = element.find("ssd:Annotations", NS)
        if annotations is None:
            annotations = etree.SubElement(element, SSD + "Annotations")
        annotation = etree.SubElement(annotations, SSC + "Annotation", type=OSP_ANNOTATION)
        etree.SubElement(annotation, f"{{{OSP_NAMESPACE}}}StepSizeHint", nsmap={"osp": OSP_NAMESPACE},
                         value=repr(seconds))

    def _step_seconds(self, component, value, what):
        """value as a component's communication step [s], checked (a problem listed and None when it is wrong)."""
        if component not in self.elements:
            self.problems.append(f"{what}: the system has no component {component!r} "
                                 f"({_close(component, list(self.elements))})")
            return None
        try:
            seconds = _float(value, what) if isinstance(value, str) else float(value)
        except (SspError, TypeError, ValueError) as error:
            self.problems.append(str(error) if isinstance(error, SspError) else f"{what} = {value!r} is not a number")
            return None
        if not (math.isfinite(seconds) and seconds > 0.0):
            self.problems.append(f"{what} = {seconds!r} s: a communication step must be a positive finite number")
            return None
        if self.structure.step_size is not None:
            try:
                step_factor(component, seconds, self.structure.step_size)
            except SspError as error:
                self.problems.append(f"{what}: {error}")
                return None
        return seconds

    # -- writing --------------------------------------------------------------------------------------------
    def write(self, out, name):
        self.root.set("name", name)
        self.root.find("ssd:System", NS).set("name", name)
        used = {e.get("source") for e in self.elements.values()}
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(out.name + ".partial")
        try:
            with open_archive(self.source, self.source.name) as original, \
                    zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
                archive.writestr(SSD_NAME, etree.tostring(self.root, xml_declaration=True, encoding="UTF-8"))
                for info in original.infolist():
                    resource = info.filename.endswith(".fmu")
                    if info.filename != SSD_NAME and (not resource or info.filename in used):
                        archive.writestr(info, original.read(info))
                for entry, path in self.added.items():  # an FMU: a ZIP already, stored as the writer stores it
                    archive.write(path, entry, zipfile.ZIP_STORED if entry.endswith(".fmu") else None)
            partial.replace(out)
        finally:
            partial.unlink(missing_ok=True)
        return out


def start_value(variable, value, what):
    """value (text, or a number or bool) as a start value of the FMU variable: its type, within its range."""
    kind = variable.type
    if isinstance(value, str):
        text = value
        if kind == "Real":
            value = _float(text, what)
        elif kind in ("Integer", "Enumeration"):
            value = _int(text, what)
        elif kind == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise SspError(f"{what} = {text!r}: {variable.name!r} is Boolean (true, false, 1, 0)")
            value = text in ("true", "1")
    elif kind == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool):
        value = float(value)
    elif not ((kind in ("Integer", "Enumeration") and isinstance(value, int) and not isinstance(value, bool))
              or (kind == "Boolean" and isinstance(value, bool))):
        raise SspError(f"{what} = {value!r}: {variable.name!r} is {kind}")
    if kind == "Real" and not math.isfinite(value):
        raise SspError(f"{what} = {value!r} is not a finite number")
    if kind in ("Real", "Integer", "Enumeration"):
        low, high = _range(variable)
        if (low is not None and value < low) or (high is not None and value > high):
            raise SspError(f"{what} = {value!r} is outside {variable.name!r}'s range [{low}, {high}]"
                           f"{f' {variable.unit}' if variable.unit else ''}")
    return value


def _range(variable):
    declared = variable.declaredType
    low = variable.min if variable.min is not None else getattr(declared, "min", None)
    high = variable.max if variable.max is not None else getattr(declared, "max", None)
    parse = float if variable.type == "Real" else int
    return (None if low is None else parse(low)), (None if high is None else parse(high))


def edit_system(source, edits, out, name=None):
    """Write the system of the .ssp at source with edits applied as the .ssp out (named name, default out's
    stem); EditError listing every problem, before anything is written. Returns an EditedSystem with the
    notes (what was dropped or converted)."""
    editor = _Editor(source, edits)
    for component, path in edits.replace:
        editor.replace(component, path)
    for inserted, insertion in edits.insert:
        editor.insert(inserted, insertion)
    for dotted, value in edits.set:
        editor.set(dotted, value)
    for component, seconds in edits.step_of:
        editor.step_of(component, seconds)
    for key, _ in edits.map:
        owner = _split(key)[0]
        if owner not in dict(edits.replace) and owner not in dict(edits.insert):
            editor.problems.append(f"--map {key}: {owner!r} is neither replaced nor inserted")
    if editor.problems:
        raise EditError(editor.problems)
    path = editor.write(out, name or Path(out).stem)
    try:
        read_ssp(path)  # what only the whole edited system shows (a unit no connector declared, ...)
    except SspError as error:
        path.unlink()
        raise EditError([str(error)]) from None
    return EditedSystem(path, editor.notes)
