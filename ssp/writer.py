"""SSP 1.0 system structures (.ssd) and archives (.ssp) generated from auv_cosim.ssp.scenarios.

Conventions (the importers this project targets are fmpy's SSD reader, OSP
libcosim and Ecos; see their readers' behaviour below):

- ``SystemStructure.ssd`` with ``version="1.0"`` and exactly the prefixes ``ssd:``,
  ``ssc:``, ``ssv:`` and ``osp:``, all declared on the root element: libcosim
  (boost property_tree) and Ecos (pugixml) match element names as literal strings
  such as ``"ssd:Component"``, so any other prefix makes them see nothing.
- Inside the System: Elements, then Connections (the system itself has no
  Connectors and no ParameterBindings; inside each Component: Connectors, then
  ParameterBindings, as the XSD orders them).
- Every Component lists as Connectors every parameter of its FMU and those of its inputs
  and outputs that a connection joins, typed (``ssc:Real`` with a unit, ``ssc:Integer``,
  ``ssc:Boolean``, ``ssc:String``) and with ``kind`` equal to the variable's causality
  (input, output, parameter). Inputs and outputs that nothing connects are left out:
  fmpy's SSP runner (fmpy.ssp.simulation, 0.3.32) wires every input connector it finds no
  connection for to the last source it found; the master records every output of the
  FMU whatever the SSD lists, and libcosim and Ecos set parameters and read outputs by the
  FMU's variable names.
- A connector's unit is its FMU variable's, except where a connection joins a generic
  (dimensionless, "1") variable to a variable with a dimension: the generic connector
  then says the unit of the other end (a controller's x1 on the diving plane is rad/s,
  its u rad; the benchmark plant's d is the current's rad), which the reader's unit
  check accepts without conversion (auv_cosim.ssp_format.units). The units used are defined
  once in ``ssd:Units``.
- Parameters are bound per Component by ONE ParameterBinding holding an inline
  ``ssv:ParameterSet`` named :data:`PARAMETER_SET`. Inline rather than a .ssv
  under resources/: all three readers load both forms identically (libcosim's
  ssp_parser and Ecos' ssp.cpp read ``ssd:ParameterValues/ssv:ParameterSet`` or the
  file named by ``source``; fmpy's read_ssd too), and inline keeps each system in one
  self-contained file that a reader (or the project's master) parses in one go.
  libcosim applies the first parameter set of every component by default; Ecos
  applies a parameter set only when asked for it by name, hence one name for all
  components: ``EcosSimulation.init(parameter_set=PARAMETER_SET)``.
- Component sources are ``resources/<Fmu>.fmu``. The element order is the
  Gauss-Seidel order of the table (plant, current, reference, controllers).
- DefaultExperiment carries startTime and stopTime; the communication step, which
  SSP 1.0 has no attribute for, is the OSP annotation
  ``osp:Algorithm/osp:FixedStepAlgorithm/@baseStepSize`` that libcosim reads (it
  crashes on load without a step size).
- A component with its own communication step (``Component.step_size`` of the table; none of the paper's
  systems has one) carries, after its ParameterBindings, the annotation libcosim's SSP loader reads on an
  ssd:Component (src/cosim/ssp/ssp_parser.cpp: ``ssd:Annotations``, an annotation of type
  ``com.opensimulationplatform``, its child ``osp:StepSizeHint`` and that child's ``value`` in seconds)::

    <ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">
      <osp:StepSizeHint value="0.05"/></ssc:Annotation></ssd:Annotations>

  libcosim steps that component every value / baseStepSize base steps (its decimation factor), as the
  master does (auv_cosim.master.plan.step_factors); Ecos reads the same element and ceils the quotient in
  doubles, so a step is written only when all three read the same whole number from it (check_step_hint).

- Beside the SSD, ``resources/plot.json`` (:data:`PLOT_NAME`) describes the system's plot
  (auv_cosim.plotting draws it; the importers ignore a resource no component names). It is
  UTF-8 JSON of at most 1 MiB, generated from ``System.plot`` of the table (fields marked * are
  optional, with the default given; any other field is refused)::

    {"format": 1,                       version of this format
     "title": "<one line>",             * "": shown under the run's name (ours: the system's description, or
                                          its shorter title, System.title, where that is too long)
     "panels_per_row": 2,               * 2: 1 to 4, the panels filled row by row
     "panels": [                        1 to 24 panels
       {"title": "steering: heading",   * "": the panel's title
        "quantity": "psi",              the y axis reads "<quantity> [<unit>]"
        "unit": "rad",                  the unit of every line and mark of the panel
        "scale": "linear",              * "linear", or "symlog": linear within +-linear_width,
        "linear_width": 0.349,            logarithmic beyond (a finite number > 0, only with symlog)
        "lines": [                      1 to 12 lines
          {"column": "plant.psi",       a recorded "<component>.<output>"
           "legend": "psi",             * the column's output name
           "role": "signal"},           * "signal", or "reference": what the signals should follow
          ...],                           (drawn on top of them)
        "marks": [                      * []: 0 to 12 horizontal lines, e.g. the fin limit
          {"value": 0.349,              a finite number, in unit
           "label": "fin limit ..."}, ...]},
       ...]}

  Texts are at most 200 characters. A plotted run must record every column the description
  names (auv-cosim run --plot refuses it when the run starts, naming the column).

The XML is written with lxml because it keeps the namespace prefixes exactly as
declared (``nsmap`` on the root; xml.etree's prefixes are process-global state and
it renames undeclared ones to ns0, ns1, ...), pretty-prints deterministically so the
committed sources can be compared byte for byte, and is what validates them
against the SSP XSDs.
"""
import json
import math
import os
import zipfile
from pathlib import Path

from fmpy import read_model_description
from lxml import etree

from auv_cosim import registry
from auv_cosim.builder import fmus as fmu_build
from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.ssp_format.reader import NS, OSP_ANNOTATION, OSP_NAMESPACE, SSD_NAME, SspError, step_factor

NAMESPACES = {**NS, "osp": OSP_NAMESPACE}
PARAMETER_SET = "default"
PLOT_NAME = "resources/plot.json"
SOURCES = Path(__file__).resolve().parent / "systems"


class SystemStructureError(ValueError):
    """A system of the table does not fit its FMUs; the message names the culprit."""


def _tag(prefix, name):
    return f"{{{NAMESPACES[prefix]}}}{name}"


def _sub(parent, prefix, tag, **attributes):
    return etree.SubElement(parent, _tag(prefix, tag), attributes)


def fmu_interface(fmu):
    """{variable: (causality, type, unit or None)} of an FMU, in declaration order, from its description
    (auv_cosim.registry), so the sources can be generated without building; write_archives checks the built
    FMUs against it."""
    try:
        return registry.fmu(fmu).interface()
    except registry.UnknownFmu as error:
        raise SystemStructureError(str(error)) from None


def _value_text(fmu, name, kind, value):
    """The ssv value attribute of a bound parameter, checked against the FMU's type."""
    ok = {"Real": isinstance(value, (int, float)) and not isinstance(value, bool),
          "Integer": isinstance(value, int) and not isinstance(value, bool),
          "Boolean": isinstance(value, bool), "String": isinstance(value, str)}[kind]
    if not ok:
        raise SystemStructureError(f"{fmu}.{name} is {kind} but the table binds {value!r}")
    if kind == "Real":
        return repr(float(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return str(value)


def _ssp_unit(unit):
    """The unit as an SSD may declare it: itself, or None for a unit without SI base-unit exponents (the sensors'
    bias random walks, per sqrt(s): auv_cosim.builder.fmus.BASE_UNITS), which an ssc:Unit cannot define (SSP 1.0
    SystemStructureCommon.xsd: its BaseUnit, of integer exponents, is required); its connector then declares no
    unit (optional in SSP 1.0) and the FMU's model description keeps it."""
    return unit if unit is not None and fmu_build.BASE_UNITS[unit] is not None else None


def _component(elements, component, connector_units):
    """The ssd:Component of a component of the table; connector_units: {(component, connector): unit} of the
    connected inputs and outputs (connector_units), the only inputs and outputs listed."""
    interface = fmu_interface(component.fmu)
    node = _sub(elements, "ssd", "Component", name=component.name, source=component.source)
    connectors = _sub(node, "ssd", "Connectors")
    for name, (causality, kind, unit) in interface.items():
        if causality == "parameter":
            written = _ssp_unit(unit)
        elif causality in ("input", "output") and (component.name, name) in connector_units:
            written = connector_units[(component.name, name)]
        else:
            continue
        connector = _sub(connectors, "ssd", "Connector", name=name, kind=causality)
        _sub(connector, "ssc", kind, **({"unit": written} if written else {}))
    if component.parameters:
        binding = _sub(_sub(node, "ssd", "ParameterBindings"), "ssd", "ParameterBinding")
        parameter_set = _sub(_sub(binding, "ssd", "ParameterValues"), "ssv", "ParameterSet",
                             version="1.0", name=PARAMETER_SET)
        parameters = _sub(parameter_set, "ssv", "Parameters")
        for name, value in component.parameters:
            causality, kind, _ = interface.get(name, (None, None, None))
            if causality != "parameter":
                raise SystemStructureError(f"component {component.name!r}: {component.fmu} has no parameter {name!r}")
            _sub(_sub(parameters, "ssv", "Parameter", name=name), "ssv", kind,
                 value=_value_text(component.fmu, name, kind, value))
    if component.step_size is not None:
        annotation = _sub(_sub(node, "ssd", "Annotations"), "ssc", "Annotation", type=OSP_ANNOTATION)
        _sub(annotation, "osp", "StepSizeHint", value=repr(float(component.step_size)))


def check_step_hint(component, step_size):
    """SystemStructureError unless the component's own step (if any) is a whole multiple of the system's step
    step_size [s] that the master, libcosim and Ecos read as the same number of base steps: Ecos ceils the
    quotient in doubles (0.07 / 0.01 = 7.000000000000001 steps every 8, measured), libcosim divides whole
    nanoseconds."""
    if component.step_size is None:
        return
    try:
        factor = step_factor(component.name, component.step_size, step_size)
    except SspError as error:
        raise SystemStructureError(str(error)) from None
    if math.ceil(component.step_size / step_size) != factor or \
            round(component.step_size * 1e9) != factor * round(step_size * 1e9):
        raise SystemStructureError(f"component {component.name!r}: communication step {component.step_size!r} s "
                                   f"over the system's step {step_size!r} s is {component.step_size / step_size!r} "
                                   f"in doubles: Ecos would ceil it to {math.ceil(component.step_size / step_size)} "
                                   f"base steps, libcosim take whole nanoseconds; choose a step that gives all "
                                   f"{factor}")


def _check_connection(system, start, start_connector, end, end_connector):
    for element, connector, causality in ((start, start_connector, "output"), (end, end_connector, "input")):
        interface = fmu_interface(system.component(element).fmu)
        if interface.get(connector, (None,))[0] != causality:
            raise SystemStructureError(f"system {system.name!r}: {element}.{connector} is not an {causality} "
                              f"of {system.component(element).fmu}")


def _generic(unit):
    """True for a dimensionless unit ("1"): the unit of the project's plane-agnostic variables."""
    return unit is not None and fmu_build.BASE_UNITS[unit] == {}


def connector_units(system):
    """{(component, connector): unit} of every connected input and output of a system: the FMU variable's
    unit, or, for a generic variable joined to one with a dimension, that variable's unit."""
    fmus = {c.name: c.fmu for c in system.components}
    found = {}
    for start, start_connector, end, end_connector in system.connections:
        _check_connection(system, start, start_connector, end, end_connector)
        ends = ((start, start_connector), (end, end_connector))
        start_unit, end_unit = (fmu_interface(fmus[e])[c][2] for e, c in ends)
        if _generic(start_unit) and not _generic(end_unit):
            start_unit = end_unit
        elif _generic(end_unit) and not _generic(start_unit):
            end_unit = start_unit
        for key, unit in zip(ends, (start_unit, end_unit)):
            if found.setdefault(key, unit) != unit:
                raise SystemStructureError(f"system {system.name!r}: {key[0]}.{key[1]} is connected to units "
                                           f"{found[key]!r} and {unit!r}")
    return found


def system_document(system):
    """The SystemStructureDescription element of one system of the table."""
    root = etree.Element(_tag("ssd", "SystemStructureDescription"), nsmap=NAMESPACES,
                         name=system.name, version="1.0", generationTool="auv-cosim")
    node = _sub(root, "ssd", "System", name=system.name, description=system.description)
    elements = _sub(node, "ssd", "Elements")
    units = connector_units(system)
    for component in system.components:
        check_step_hint(component, system.step_size)
        _component(elements, component, units)
    connections = _sub(node, "ssd", "Connections")
    for start, start_connector, end, end_connector in system.connections:
        _sub(connections, "ssd", "Connection", startElement=start, startConnector=start_connector,
             endElement=end, endConnector=end_connector)
    parameter_units = {unit for c in system.components for causality, _, unit in fmu_interface(c.fmu).values()
                       if causality == "parameter"}
    used = sorted({_ssp_unit(unit) for unit in parameter_units | set(units.values())} - {None})
    unit_definitions = _sub(root, "ssd", "Units")
    for unit in used:
        _sub(_sub(unit_definitions, "ssc", "Unit", name=unit), "ssc", "BaseUnit", **fmu_build.BASE_UNITS[unit])
    experiment = _sub(root, "ssd", "DefaultExperiment",
                      startTime=repr(float(system.start_time)), stopTime=repr(float(system.stop_time)))
    annotation = _sub(_sub(experiment, "ssd", "Annotations"), "ssc", "Annotation", type=OSP_ANNOTATION)
    _sub(_sub(annotation, "osp", "Algorithm"), "osp", "FixedStepAlgorithm",
         baseStepSize=repr(float(system.step_size)))
    return root


def ssd_bytes(system):
    """The SystemStructure.ssd of a system, as written to the sources and archives."""
    return etree.tostring(system_document(system), pretty_print=True, xml_declaration=True, encoding="UTF-8")


def plot_bytes(system):
    """The resources/plot.json of a system: its plot description (format in the module docstring)."""
    return (json.dumps(system.plot, indent=1, ensure_ascii=False) + "\n").encode("utf-8")


def _system(name):
    if name not in SYSTEMS:
        raise SystemStructureError(f"unknown system {name!r}; 'auv-cosim list' shows the systems")
    return SYSTEMS[name]


def write_sources(directory=SOURCES):
    """Write <system>.ssd for every system into directory (default ssp/systems); returns the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for system in SYSTEMS.values():
        path = directory / f"{system.name}.ssd"
        path.write_bytes(ssd_bytes(system))
        paths.append(path)
    return paths


def check_fmu(fmu_path, fmu):
    """Raise SystemStructureError unless the built FMU has exactly the interface the sources declare."""
    built = {v.name: (v.causality, v.type, v.unit) for v in read_model_description(str(fmu_path)).modelVariables}
    if built != fmu_interface(fmu):
        raise SystemStructureError(f"{fmu_path} does not match the FMU sources: rebuild it with 'auv-cosim build'")


def write_archive(system, fmus_dir, directory=None):
    """Write <directory>/<name>.ssp: the .ssd at the root, the FMUs it uses and its plot.json under resources/.

    system: a name of the table or a System (e.g. from swap_controller); the FMUs are taken
    from fmus_dir, which is also the default directory.
    """
    system = _system(system) if isinstance(system, str) else system
    fmus_dir = Path(fmus_dir)
    fmus = list(dict.fromkeys(c.fmu for c in system.components))
    for fmu in fmus:
        path = fmus_dir / f"{fmu}.fmu"
        if not path.is_file():
            raise SystemStructureError(f"{path} is missing: build the FMUs first ('auv-cosim build')")
        check_fmu(path, fmu)
    target = Path(directory or fmus_dir) / f"{system.name}.ssp"
    partial = target.with_name(target.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(SSD_NAME, ssd_bytes(system))
        archive.writestr(PLOT_NAME, plot_bytes(system))
        for fmu in fmus:  # stored: an FMU is a ZIP already, which deflating again shrinks by 3 %
            archive.write(fmus_dir / f"{fmu}.fmu", f"resources/{fmu}.fmu", zipfile.ZIP_STORED)
    os.replace(partial, target)
    return target


def write_archives(fmus_dir):
    """Write <system>.ssp for every system into fmus_dir, from the FMUs built there; returns the paths."""
    return [write_archive(name, fmus_dir) for name in SYSTEMS]


def list_systems():
    """[(name, one-line description)] of every system, for 'auv-cosim list'."""
    return [(system.name, system.description) for system in SYSTEMS.values()]


if __name__ == "__main__":  # python -m auv_cosim.ssp.writer: regenerate the committed sources
    for written in write_sources():
        print(written)
