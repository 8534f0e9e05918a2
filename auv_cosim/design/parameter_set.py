"""A plane design as an SSP 1.0 parameter set (.ssv), and binding it into a system of the table.

Format: one ``ssv:ParameterSet`` (version 1.0, the ssv:/ssc: prefixes of auv_cosim.ssp.writer)
whose ``name`` is the designed plane ("steering" or "diving"). Each parameter is named
``<group>.<variable>``:
- a group per controller the rule designs (DESIGN_GROUPS: signdo, ude, sta, lqi; the scenario table's
  controllers name theirs as their design hook, auv_cosim.ssp.scenarios.ControllerEntry.design), holding the
  parameters of that controller's FMU for the controller component of the plane (the component called after
  the plane, "steering" or "diving", when it runs that controller):
    signdo  SignDoSmc      A11..A33 [1], B1..B3 [1], S1..S3 [1], K [1/s], u_saturation, u_limit [rad],
                           K1 [rad], gain_domain = "input"
    ude     UdeSmc         the same A, B, S, K, u_saturation, u_limit, then tau [s], K2 [1/s]
    sta     StaSmc         the same, then K3 [1], K4 [1/s], gain_domain = "sigma"
    (the three SMCs, designed with --integral: integral_gain S_I [1/s] after K; without it the set names no
    integral_gain and the FMUs' default 0, the surface of eq. 12, holds)
    lqi     LqiController  A, B, Kx1..Kx3 [1], Ki [1/s], u_saturation, u_limit [rad]
  With S b = 1 the "input" and "sigma" gain domains coincide (both scale by 1); they are bound
  so that the gains mean what the design says whatever the FMUs' defaults. u_saturation is true
  and u_limit the fin limit: the commands stay within the fins.
- the group "reference", for the Reference component: <signal>_mode = "steps_limited" and the
  limits the design assumed, <signal>_rate_limit, <signal>_acceleration_limit and <signal>_jerk_time
  (= acceleration / jerk), signal "heading" for the steering plane, "depth" for diving.
- the group "plant", for the plant component: the fin the design is for, fin_actuator = true, fin_limit [rad],
  fin_rate_limit [rad/s], fin_time_constant [s] (the AuvPlant's and NpsAuv's names), so that the plant's stop and
  the controllers' u_limit come from one specification and a system bound to the set cannot clip at one angle
  onto a fin that stops at another.
Reals carry the unit of their FMU variable, defined in the set's ``ssv:Units``. The values the rule
designs (S, K, K1, tau, K2, K3, K4, Kx, Ki) are written to SIGNIFICANT_DIGITS (8) significant digits,
as the shortest text of the rounded value; the plane model (A, B), the fin limit and the reference's
limits are the specification's, written exactly. The reason: the rule's numbers come out of LAPACK
(scipy's Riccati solver, numpy's eigenvalues and solves), whose kernels differ by machine in the last
bits; with the same numpy and scipy one machine gave the LQI gain Kx1 = 0.3401557508685921 and another
0.3401557508685914 (2e-15 relative; 6e-15 the largest difference, Kx3 of the diving plane). Eight
digits are 1e5 times coarser than that, so every machine writes the same bytes (tests/test_fins_systems.py
checks that no value the -fins designs round lies within 1e-12 of a rounding boundary), and still 1e6
times finer than the vehicle's data justify (its hydrodynamic coefficients have 2 significant digits,
auv_cosim.vehicle.nps_auv2). The model, computed from those data by plain float arithmetic
(auv_cosim.plant_fmu.auv_plant.model), is the same on every machine and stays the plant's nominal model exactly.

The set's ``ssc:Annotations`` hold the design's verdict, one annotation of type VERDICT_ANNOTATION:
``<Verdict fits="true"/>``, or ``<Verdict fits="false">`` with one ``<Problem>`` per line of what does
not fit, with its numbers (auv_cosim.design.rule, PlaneDesign.problems: the budget's and the simulation's),
then, for a simulated design (auv_cosim.design.simulation), ``<Simulation plant="p'">`` with one
``<Run controller="group" stop_share=".." rate_share=".." tracking_rms=".."/>`` per designed controller
(SIMULATED_DIGITS = 4 significant digits; shares in [0, 1], the RMS in rad or m). `auv-cosim design` writes a
design that does not fit too, marked so, unless --strict.

An SSP binding cannot pick one group out of a set, so auv_cosim.ssp.scenarios.bind_design does it: for each
controller component of the system on the set's plane, the group its controller's design hook names, and the
reference group for the Reference component.
"""
from pathlib import Path

from lxml import etree

from auv_cosim import registry
from auv_cosim.builder.fmus import BASE_UNITS
from auv_cosim.design.errors import DesignError
from auv_cosim.design.rule import SIGNALS
from auv_cosim.ssp_format.reader import NS

REFERENCE_GROUP = "reference"
PLANT_GROUP = "plant"
PLANT_FMU = "AuvPlant"  # whose variables (names, units) the plant group declares; NpsAuv's fin has the same
SCHEMA = "SystemStructureParameterValues.xsd"
SAFE_XML = dict(resolve_entities=False, no_network=True, load_dtd=False)
SIGNIFICANT_DIGITS = 8  # of every value the rule designs (module docstring: the machines' LAPACK kernels)
VERDICT_ANNOTATION = "auv_cosim.design.verdict"  # the ssc:Annotation type of the design's verdict
SIMULATED_DIGITS = 4  # significant digits of the simulation's measures in the verdict


def rounded(value):
    """A designed value as the set holds it: rounded to SIGNIFICANT_DIGITS (module docstring)."""
    return float(f"{float(value):.{SIGNIFICANT_DIGITS}g}")


def _designed(values):
    """[(variable, value)] with the Reals rounded (module docstring); Booleans and Strings as they are."""
    return [(name, value if isinstance(value, (bool, str)) else rounded(value)) for name, value in values]


def _plane_model(design):
    spec = design.spec
    values = [(f"A{i + 1}{j + 1}", float(spec.a[i][j])) for i in range(3) for j in range(3)]
    return values + [(f"B{i + 1}", float(spec.b[i])) for i in range(3)]


def _limits(design):
    return [("u_saturation", True), ("u_limit", design.spec.fin_limit)]


def _smc(design, observer):
    surface = [(f"S{i + 1}", v) for i, v in enumerate(design.smc.surface)] + [("K", design.smc.k)]
    if design.spec.integral:
        surface.append(("integral_gain", design.smc.integral_gain))
    return _plane_model(design) + _designed(surface) + _limits(design) + _designed(observer)


DESIGN_GROUPS = {  # group -> (its FMU, its parameters from a PlaneDesign), in the order the set lists them
    "signdo": ("SignDoSmc", lambda d: _smc(d, [("K1", d.k1), ("gain_domain", "input")])),
    "ude": ("UdeSmc", lambda d: _smc(d, [("tau", d.smc.tau), ("K2", d.smc.k2)])),
    "sta": ("StaSmc", lambda d: _smc(d, [("K3", d.k3), ("K4", d.k4), ("gain_domain", "sigma")])),
    "lqi": ("LqiController", lambda d: (_plane_model(d) + _designed([(f"Kx{i + 1}", k) for i, k in enumerate(d.lqi.kx)]
                                                                    + [("Ki", d.lqi.ki)]) + _limits(d))),
}


def reference_parameters(design):
    """The Reference FMU's parameters of the designed plane's signal: 'steps_limited' within the limits."""
    spec = design.spec
    if spec.plane not in SIGNALS:
        return []
    signal, limits = SIGNALS[spec.plane], spec.reference
    return [(f"{signal}_mode", "steps_limited"), (f"{signal}_rate_limit", limits.rate),
            (f"{signal}_acceleration_limit", limits.acceleration),
            (f"{signal}_jerk_time", limits.acceleration / limits.jerk)]


def plant_parameters(design):
    """The plant's fin actuator the design is for: on, with the specification's stop, rate and lag."""
    spec = design.spec
    return [("fin_actuator", True), ("fin_limit", spec.fin_limit), ("fin_rate_limit", spec.fin_rate),
            ("fin_time_constant", spec.fin_lag)]


def parameter_groups(design):
    """{group: [(variable, value)]}: every group of DESIGN_GROUPS, the reference and the plant."""
    groups = {group: parameters(design) for group, (_, parameters) in DESIGN_GROUPS.items()}
    reference = reference_parameters(design)
    if reference:
        groups[REFERENCE_GROUP] = reference
    groups[PLANT_GROUP] = plant_parameters(design)
    return groups


def _fmu_of(group):
    return {REFERENCE_GROUP: "Reference", PLANT_GROUP: PLANT_FMU}.get(group) or DESIGN_GROUPS[group][0]


def _kind(value):
    return "Boolean" if isinstance(value, bool) else "String" if isinstance(value, str) else "Real"


def _text(value):
    return ("true" if value else "false") if isinstance(value, bool) else value if isinstance(value, str) \
        else repr(float(value))


def _verdict(design, tag):
    """The ssc:Annotations element holding the design's verdict (module docstring)."""
    annotations = etree.Element(tag("ssv", "Annotations"))
    annotation = etree.SubElement(annotations, tag("ssc", "Annotation"), type=VERDICT_ANNOTATION)
    verdict = etree.SubElement(annotation, "Verdict", fits="true" if design.feasible else "false")
    for problem in design.problems:
        etree.SubElement(verdict, "Problem").text = problem
    simulation = design.simulation
    if simulation is not None:
        simulated = etree.SubElement(verdict, "Simulation", plant=_short(simulation.plant))
        for run in simulation.runs:
            etree.SubElement(simulated, "Run", controller=run.controller, stop_share=_short(run.stop_share),
                             rate_share=_short(run.rate_share), tracking_rms=_short(run.tracking_rms))
    return annotations


def _short(value):
    """A measured number as the verdict writes it: SIMULATED_DIGITS significant digits."""
    return f"{value:.{SIMULATED_DIGITS}g}"


def parameter_set(design):
    """The ssv:ParameterSet element of a design (module docstring)."""
    tag = lambda prefix, name: f"{{{NS[prefix]}}}{name}"
    root = etree.Element(tag("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]},
                         version="1.0", name=design.spec.plane,
                         description=f"auv-cosim design of the {design.spec.plane} plane (auv_cosim.design.rule)")
    parameters = etree.SubElement(root, tag("ssv", "Parameters"))
    units = set()
    for group, values in parameter_groups(design).items():
        interface = registry.fmu(_fmu_of(group)).interface()
        for variable, value in values:
            causality, kind, unit = interface[variable]
            if causality != "parameter" or kind != _kind(value):
                raise DesignError(f"{_fmu_of(group)}.{variable} is a {kind} {causality}, not the {_kind(value)} "
                                  "parameter the design writes")
            entry = etree.SubElement(etree.SubElement(parameters, tag("ssv", "Parameter"), name=f"{group}.{variable}"),
                                     tag("ssv", kind), value=_text(value))
            if kind == "Real":
                entry.set("unit", unit)
                units.add(unit)
    definitions = etree.SubElement(root, tag("ssv", "Units"))
    for unit in sorted(units):
        etree.SubElement(etree.SubElement(definitions, tag("ssc", "Unit"), name=unit), tag("ssc", "BaseUnit"),
                         BASE_UNITS[unit])
    root.append(_verdict(design, tag))
    return root


def schema():
    """The SSP 1.0 schema of .ssv files, as fmpy ships it (the one auv_cosim.ssp_format.reader validates against)."""
    import fmpy.ssp

    return etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / SCHEMA))


def write_parameter_set(design, path):
    """Write the design's .ssv at path (checked against the SSP 1.0 schema); returns the path."""
    root = parameter_set(design)
    schema().assertValid(root)
    path = Path(path)
    path.write_bytes(etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8"))
    return path


def _value(kind, text, name):
    if kind == "Real":
        return float(text)
    if kind == "Boolean":
        return text in ("true", "1")
    if kind == "String":
        return text
    raise DesignError(f"parameter {name!r} has the type {kind}: a design set holds Real, Boolean and String")


def read_parameter_set(path):
    """(plane, {group: {variable: value}}) of a design's .ssv; DesignError if it is not a valid one."""
    try:
        root = etree.parse(str(path), etree.XMLParser(**SAFE_XML)).getroot()
    except (OSError, etree.XMLSyntaxError) as error:
        raise DesignError(f"{path}: not a readable XML file ({error})") from None
    checker = schema()
    if not checker.validate(root):
        raise DesignError(f"{path}: not a valid SSP 1.0 parameter set: {checker.error_log[0].message}")
    groups = {}
    for parameter in root.findall("ssv:Parameters/ssv:Parameter", NS):
        name, entry = parameter.get("name"), parameter[0]
        group, _, variable = name.partition(".")
        if not variable:
            raise DesignError(f"{path}: parameter {name!r} is not named <group>.<variable>")
        groups.setdefault(group, {})[variable] = _value(etree.QName(entry).localname, entry.get("value"), name)
    return root.get("name"), groups
