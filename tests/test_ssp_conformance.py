"""SSP 1.0 conformance of the reader: enumeration values by item name, SSP 2.x files that use 1.0 features only,
and units of connections checked and converted (SSP 1.0 ssc:Units, FMI 2.0 UnitDefinitions), with the
project's generic controllers declaring the units they are joined to."""
import math
import zipfile

import numpy as np
import pytest
from lxml import etree

from auv_cosim.master import simulate
from auv_cosim.ssp_format import units
from auv_cosim.ssp_format.reader import NS, read_ssp
from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.ssp.writer import SOURCES, fmu_interface
from tests.test_hostile_files import BASE, FMU, SSD, refused, rewrite

AUV = "auv-slow-ude.ssp"
ENUMERATION_TYPE = ('<TypeDefinitions><SimpleType name="Weather"><Enumeration><Item name="calm" value="1"/>'
                    '<Item name="storm" value="7"/><Item name="fog" value="-3"/></Enumeration></SimpleType>'
                    '</TypeDefinitions>')
ENUMERATION_VARIABLE = ('<ScalarVariable name="weather" valueReference="9001" causality="parameter" '
                        'variability="fixed" initial="exact"><Enumeration declaredType="Weather" start="1"/>'
                        '</ScalarVariable>')


def document(fmu_dir, name):
    with zipfile.ZipFile(fmu_dir / name) as archive:
        return etree.fromstring(archive.read(SSD))


def with_document(fmu_dir, tmp_path, name, root, replace=None):
    data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    return rewrite(fmu_dir / name, tmp_path / "edited.ssp", {SSD: data, **(replace or {})})


def connector(root, component, name):
    (found,) = root.xpath(f"ssd:System/ssd:Elements/ssd:Component[@name='{component}']/ssd:Connectors/"
                          f"ssd:Connector[@name='{name}']/ssc:Real", namespaces=NS)
    return found


def add_unit(root, name, **base):
    unit = etree.SubElement(root.find("ssd:Units", NS), f"{{{NS['ssc']}}}Unit", name=name)
    etree.SubElement(unit, f"{{{NS['ssc']}}}BaseUnit", {k: str(v) for k, v in base.items()})


def connection(structure, end_element, end_connector):
    (found,) = [c for c in structure.connections if (c.end_element, c.end_connector) == (end_element, end_connector)]
    return found


# -- ssv:Enumeration -------------------------------------------------------------------------------------
def enumeration_archive(fmu_dir, tmp_path, value):
    """benchmark-fast-ude.ssp whose controller FMU has an enumeration parameter 'weather' (items calm = 1,
    storm = 7, fog = -3), bound to value by name."""
    with zipfile.ZipFile(fmu_dir / "UdeSmc.fmu") as fmu:
        text = fmu.read("modelDescription.xml").decode()
    text = text.replace("</UnitDefinitions>", "</UnitDefinitions>" + ENUMERATION_TYPE, 1)
    text = text.replace("</ModelVariables>", ENUMERATION_VARIABLE + "</ModelVariables>", 1)
    controller_fmu = rewrite(fmu_dir / "UdeSmc.fmu", tmp_path / "UdeSmc.fmu", {"modelDescription.xml": text.encode()})
    root = document(fmu_dir, BASE)
    (parameters,) = root.xpath("ssd:System/ssd:Elements/ssd:Component[@name='controller']/ssd:ParameterBindings/"
                               "ssd:ParameterBinding/ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters",
                               namespaces=NS)
    parameter = etree.SubElement(parameters, f"{{{NS['ssv']}}}Parameter", name="weather")
    etree.SubElement(parameter, f"{{{NS['ssv']}}}Enumeration", value=value)
    return with_document(fmu_dir, tmp_path, BASE, root, {FMU: controller_fmu.read_bytes()})


@pytest.mark.parametrize("item, value", [("calm", 1), ("storm", 7), ("fog", -3)])
def test_an_enumeration_value_is_read_by_its_item_name(fmu_dir, tmp_path, item, value):
    structure = read_ssp(enumeration_archive(fmu_dir, tmp_path, item))
    (bound,) = [p for p in structure.component("controller").parameters if p.name == "weather"]
    assert (bound.type, bound.value) == ("Enumeration", value)


def test_an_unknown_enumeration_item_is_refused_listing_the_items(fmu_dir, tmp_path):
    refused(lambda: read_ssp(enumeration_archive(fmu_dir, tmp_path, "7")),
            "edited.ssp: component 'controller' inline parameter set: parameter 'weather' = '7' is not an item "
            "of the enumeration 'Weather' (items: calm, storm, fog)")


def test_an_enumeration_bound_to_a_variable_of_another_type_is_refused(fmu_dir, tmp_path):
    root = document(fmu_dir, BASE)
    (value,) = root.xpath("//ssd:Component[@name='controller']//ssv:Parameter[@name='K']/ssv:Real", namespaces=NS)
    value.tag = f"{{{NS['ssv']}}}Enumeration"
    refused(lambda: read_ssp(with_document(fmu_dir, tmp_path, BASE, root)),
            "parameter 'K' = '5.0' is an ssv:Enumeration, but 'K' is no Enumeration variable of component "
            "'controller'")


# -- SSP 2.x -----------------------------------------------------------------------------------------------
def test_an_ssp_2_file_with_1_0_features_reads_as_its_1_0_twin(fmu_dir, tmp_path):
    root = document(fmu_dir, BASE)
    root.set("version", "2.0")
    two = read_ssp(with_document(fmu_dir, tmp_path, BASE, root))
    one = read_ssp(fmu_dir / BASE)
    assert two.connections == one.connections and two.stop_time == one.stop_time
    assert [(c.name, c.connectors, c.parameters) for c in two.components] == \
           [(c.name, c.connectors, c.parameters) for c in one.components]


def test_ssp_2_features_are_refused_by_name_with_their_lines(fmu_dir, tmp_path):
    root = document(fmu_dir, BASE)
    root.set("version", "2.0")
    real = connector(root, "plant", "u")
    real.tag = f"{{{NS['ssc']}}}Float64"
    real.getparent().set("kind", "structuralParameter")
    etree.SubElement(real.getparent(), f"{{{NS['ssc']}}}Dimension", size="3")
    (plant,) = root.xpath("//ssd:Component[@name='plant']", namespaces=NS)
    plant.set("implementation", "ScheduledExecution")
    annotation = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation", NS)
    etree.SubElement(annotation, f"{{{NS['ssc']}}}Float32")  # inside an annotation: free content, not a feature
    path = with_document(fmu_dir, tmp_path, BASE, root)
    message = refused(lambda: read_ssp(path), "edited.ssp: SystemStructure.ssd (SSP 2.0) uses SSP 2.0 features "
                                              "this reader does not support: ")
    for feature in ("the FMI 3.0 type Float64 (line ", "connector kind 'structuralParameter' (line ",
                    "array dimensions (ssc:Dimension) (line ", "component implementation 'ScheduledExecution' (line "):
        assert feature in message
    assert "Float32" not in message and message.endswith("SSP 2.x files are read when they use SSP 1.0 features only")


def test_a_version_that_is_neither_1_nor_2_is_still_refused(fmu_dir, tmp_path):
    root = document(fmu_dir, BASE)
    root.set("version", "3.0")
    refused(lambda: read_ssp(with_document(fmu_dir, tmp_path, BASE, root)),
            "edited.ssp: SystemStructure.ssd is not valid SSP 1.0 (line")


# -- units ---------------------------------------------------------------------------------------------
def test_the_conversions_follow_the_ssp_unit_model():
    """value in base units = factor * value + offset: degC -> degF is 1.8 x + 32, km/h -> m/s is x / 3.6."""
    celsius = units.Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15)
    fahrenheit = units.Unit("degF", (0, 0, 0, 0, 1, 0, 0, 0), 5 / 9, 273.15 - 32 * 5 / 9)
    factor, offset = units.conversion(celsius, fahrenheit)
    assert factor == pytest.approx(1.8, rel=1e-15) and offset == pytest.approx(32.0, rel=1e-12)
    kmh = units.Unit("km/h", (0, 1, -1, 0, 0, 0, 0, 0), 1 / 3.6)
    ms = units.Unit("m/s", (0, 1, -1, 0, 0, 0, 0, 0))
    assert units.conversion(kmh, ms) == (1 / 3.6, 0.0) and units.conversion(ms, ms) == units.IDENTITY
    assert not units.compatible(ms, units.Unit("rad/s", (0, 0, -1, 0, 0, 0, 0, 1)))


def test_generic_connectors_declared_dimensionless_are_refused_against_the_plant(fmu_dir, tmp_path):
    """The SSDs as the writer wrote them before: the controllers' connectors said "1" to the plant's m/s and rad."""
    root = document(fmu_dir, AUV)
    for name in ("x1", "x2", "x3"):
        connector(root, "steering", name).set("unit", "1")
    refused(lambda: read_ssp(with_document(fmu_dir, tmp_path, AUV, root)),
            "edited.ssp: connection plant.v -> steering.x1: incompatible units: start 'm/s' (m^1 s^-1), "
            "end '1' (dimensionless)")


def test_a_compatible_unit_is_converted_and_composed_with_the_linear_transformation(fmu_dir, tmp_path):
    """plant.z in m into a controller input declared in cm: 100 z; with ssc:LinearTransformation 2 x + 3, applied
    after the unit conversion (SystemStructureCommon.xsd): 200 z + 3."""
    root = document(fmu_dir, AUV)
    add_unit(root, "cm", m=1, factor=0.01)
    connector(root, "diving", "x3").set("unit", "cm")
    converted = connection(read_ssp(with_document(fmu_dir, tmp_path, AUV, root)), "diving", "x3")
    assert (converted.factor, converted.offset) == (100.0, 0.0)
    (wire,) = root.xpath("//ssd:Connection[@endElement='diving'][@endConnector='x3']", namespaces=NS)
    etree.SubElement(wire, f"{{{NS['ssc']}}}LinearTransformation", factor="2", offset="3")
    converted = connection(read_ssp(with_document(fmu_dir, tmp_path, AUV, root)), "diving", "x3")
    assert (converted.factor, converted.offset) == (200.0, 3.0)


def test_suppress_unit_conversion_applies_the_transformation_instead(fmu_dir, tmp_path):
    root = document(fmu_dir, AUV)
    for name in ("x1", "x2", "x3"):
        connector(root, "steering", name).set("unit", "1")
    for wire in root.xpath("//ssd:Connection[@endElement='steering']", namespaces=NS):
        wire.set("suppressUnitConversion", "true")
    (wire,) = root.xpath("//ssd:Connection[@endConnector='x1'][@endElement='steering']", namespaces=NS)
    etree.SubElement(wire, f"{{{NS['ssc']}}}LinearTransformation", factor="0.5")
    wired = connection(read_ssp(with_document(fmu_dir, tmp_path, AUV, root)), "steering", "x1")
    assert (wired.factor, wired.offset) == (0.5, 0.0)


def test_a_connector_unit_must_be_defined_in_the_ssd(fmu_dir, tmp_path):
    root = document(fmu_dir, AUV)
    connector(root, "diving", "x3").set("unit", "furlong")
    refused(lambda: read_ssp(with_document(fmu_dir, tmp_path, AUV, root)),
            "edited.ssp: connection plant.z -> diving.x3: connector diving.x3 has unit 'furlong', which the SSD's "
            "ssd:Units does not define (defined: ")


def test_a_connector_unit_must_convert_to_its_fmu_variables_unit(fmu_dir, tmp_path):
    """plant.q is rad/s in the AuvPlant FMU, not generic: its connector cannot say m."""
    root = document(fmu_dir, AUV)
    connector(root, "plant", "q").set("unit", "m")
    refused(lambda: read_ssp(with_document(fmu_dir, tmp_path, AUV, root)),
            "edited.ssp: connection plant.q -> diving.x1: connector plant.q: the connector's unit 'm' (m^1) does "
            "not convert to its FMU variable's unit 'rad/s' (s^-1 rad^1)")


def test_every_connection_of_our_systems_converts_with_factor_1_and_offset_0(fmu_dir):
    for name in SYSTEMS:
        structure = read_ssp(fmu_dir / f"{name}.ssp")
        assert {(c.factor, c.offset) for c in structure.connections} == {(1.0, 0.0)}, name
        assert all(math.copysign(1.0, c.offset) == 1.0 for c in structure.connections), name  # +0.0, not -0.0


def test_generic_controller_connectors_say_the_units_they_are_joined_to():
    """In the committed SSDs every connected input and output has the unit of the FMU variable at the other end
    when its own FMU variable is generic ("1"), else its own unit."""
    for name, system in SYSTEMS.items():
        root = etree.parse(str(SOURCES / f"{name}.ssd")).getroot()
        fmus = {c.name: c.fmu for c in system.components}
        for start, start_connector, end, end_connector in system.connections:
            start_unit = fmu_interface(fmus[start])[start_connector][2]
            end_unit = fmu_interface(fmus[end])[end_connector][2]
            expected_start = end_unit if start_unit == "1" else start_unit
            expected_end = start_unit if end_unit == "1" else end_unit
            assert connector(root, start, start_connector).get("unit") == expected_start, (name, start_connector)
            assert connector(root, end, end_connector).get("unit") == expected_end, (name, end_connector)
        plane = [c for c in system.components if c.controller is not None]
        if system.family == "auv":
            assert connector(root, plane[-1].name, "x1").get("unit") == "rad/s", name  # diving: q


def test_the_master_applies_a_unit_conversion_as_the_equivalent_transformation(fmu_dir, tmp_path):
    """The benchmark controller's x1 declared in cm against the plant's x1 declared in m runs bit for bit as the
    same system without units and an ssc:LinearTransformation of factor 100 on that connection."""
    root = document(fmu_dir, BASE)
    add_unit(root, "m", m=1)
    add_unit(root, "cm", m=1, factor=0.01)
    connector(root, "plant", "x1").set("unit", "m")
    connector(root, "controller", "x1").set("unit", "cm")
    converted = simulate(with_document(fmu_dir, tmp_path, BASE, root), stop_time=0.05)
    root = document(fmu_dir, BASE)
    (wire,) = root.xpath("//ssd:Connection[@endElement='controller'][@endConnector='x1']", namespaces=NS)
    etree.SubElement(wire, f"{{{NS['ssc']}}}LinearTransformation", factor="100.0")
    transformed = simulate(with_document(fmu_dir, tmp_path, BASE, root), stop_time=0.05)
    assert converted.dtype == transformed.dtype
    assert all(np.array_equal(converted[n], transformed[n]) for n in converted.dtype.names)
    plain = simulate(fmu_dir / BASE, stop_time=0.05)
    assert not np.array_equal(plain["controller.u"], converted["controller.u"])  # the factor changed the run
