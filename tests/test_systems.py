"""The SSP 1.0 system structures: schema, FMU interfaces, the paper's numbers, importers."""
import json
import math
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd
from lxml import etree

from auv_cosim.builder.fmus import BASE_UNITS
from auv_cosim.ssp import writer as systems
from auv_cosim.cli import main
from auv_cosim.ssp.scenarios import SYSTEMS, swap_controller

SCHEMA_DIR = Path(sys.modules["fmpy"].__file__).parent / "ssp" / "schema"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",  # as in libcosim's own test data
}
# The systems the project promises (names <plant>-<current>-<controller>): the paper's, and beside them the
# LQI baseline on the AUV.
CONTROLLERS = ("signdo", "ude", "sta")
PAPER_NAMES = ({f"benchmark-{d}-{c}" for d in ("slow", "fast") for c in CONTROLLERS}
               | {f"auv-{d}-{c}" for d in ("slow", "fast1", "fast2") for c in CONTROLLERS}
               | {"auv-fast2-mixed"})
EXPECTED_NAMES = PAPER_NAMES | {f"auv-{d}-lqi" for d in ("slow", "fast1", "fast2")} | {
    f"auv-{d}-{c}-fins" for d in ("slow", "fast1", "fast2") for c in CONTROLLERS + ("lqi",)} | {
    f"npsauv-{d}-{c}" for d in ("beam", "gm", "fast1") for c in CONTROLLERS + ("lqi", "mixed")} | {
    f"auv-{d}-{c}-sensors" for d in ("slow", "fast1", "fast2") for c in CONTROLLERS + ("lqi",)} | {
    f"npsauv-beam-{c}-sensors" for c in CONTROLLERS + ("lqi",)}
FMI_TYPES = ("Real", "Integer", "Boolean", "String")
CONTROLLER_FMUS = {"SignDoSmc", "UdeSmc", "StaSmc", "LqiController"}


@pytest.fixture(scope="module")
def schema():
    return etree.XMLSchema(etree.parse(str(SCHEMA_DIR / "SystemStructureDescription.xsd")))


@pytest.fixture(scope="module")
def archives(fmu_dir):
    paths = {path.stem: path for path in fmu_dir.glob("*.ssp")}
    assert set(paths) == EXPECTED_NAMES
    return paths


def _ssd(path):
    with zipfile.ZipFile(path) as archive:
        return archive.read("SystemStructure.ssd")


@pytest.fixture(scope="module")
def documents(archives):
    return {name: etree.fromstring(_ssd(path)) for name, path in archives.items()}


@pytest.fixture(scope="module")
def interfaces(fmu_dir):
    """{fmu: {variable: fmpy ScalarVariable}} read from the built FMUs."""
    return {path.stem: {v.name: v for v in read_model_description(str(path)).modelVariables}
            for path in fmu_dir.glob("*.fmu")}


def _components(root):
    return root.findall("ssd:System/ssd:Elements/ssd:Component", NS)


def _fmu(component):
    source = component.get("source")
    assert source.startswith("resources/") and source.endswith(".fmu")
    return source[len("resources/"):-len(".fmu")]


def _bindings(component):
    """{name: (type, value text)} of a component's inline parameter set."""
    values = {}
    for parameter in component.findall("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/"
                                       "ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS):
        (entry,) = list(parameter)
        values[parameter.get("name")] = (etree.QName(entry).localname, entry.get("value"))
    return values


def _real(component, name):
    kind, text = _bindings(component)[name]
    assert kind == "Real"
    return float(text)


def _element(root, name):
    (component,) = [c for c in _components(root) if c.get("name") == name]
    return component


def test_every_ssd_validates_against_the_ssp_1_0_schema(documents, schema):
    for name, root in documents.items():
        assert schema.validate(root), f"{name}: {schema.error_log}"
        assert root.get("version") == "1.0"


def test_literal_prefixes_declared_on_the_root(archives, documents):
    for name, root in documents.items():
        assert root.nsmap == NS, name
        assert _ssd(archives[name]).split(b"?>", 1)[1].lstrip().startswith(b"<ssd:SystemStructureDescription ")
        for element in root.iter(etree.Element):
            assert element.prefix in NS and element.nsmap == NS, f"{name}: {element.tag}"


def test_element_order_and_default_experiment(documents):
    order = ["Connectors", "ParameterBindings", "Elements", "Connections"]
    for name, root in documents.items():
        system = [etree.QName(child).localname for child in root.find("ssd:System", NS)]
        assert system == sorted(system, key=order.index), name
        for component in _components(root):
            children = [etree.QName(child).localname for child in component]
            hint = ["Annotations"] if name.endswith("-sensors") and _fmu(component) in CONTROLLER_FMUS else []
            assert children in (["Connectors"] + hint, ["Connectors", "ParameterBindings"] + hint), f"{name}: {children}"
        names = [c.get("name") for c in _components(root)]
        controllers = [c.get("name") for c in _components(root) if _fmu(c) in CONTROLLER_FMUS]
        assert names == [n for n in ("plant", "current", "reference", "sensors") if n in names] + controllers, name
        experiment = root.find("ssd:DefaultExperiment", NS)
        (algorithm,) = experiment.findall("ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']/"
                                          "osp:Algorithm/osp:FixedStepAlgorithm", NS)
        # Section 3.2.4 runs 40 s and needs h = 1e-4 for its claims; section 6 runs 100 s at 1e-3.
        expected = (40.0, 1e-4) if name.startswith("benchmark-") else (100.0, 1e-3)
        assert float(experiment.get("startTime")) == 0.0
        assert (float(experiment.get("stopTime")), float(algorithm.get("baseStepSize"))) == expected, name


def joined_units(root, interfaces, fmus, component):
    """{connector: unit} of the connected inputs and outputs of component: its FMU variable's unit, or the
    unit at the other end of the connection when its own is the generic "1" (auv_cosim.ssp_format.units)."""
    units = {}
    for connection in root.findall("ssd:System/ssd:Connections/ssd:Connection", NS):
        ends = [(connection.get(f"{side}Element"), connection.get(f"{side}Connector")) for side in ("start", "end")]
        own = [interfaces[fmus[e]][c].unit for e, c in ends]
        for (element, name), mine, other in zip(ends, own, reversed(own)):
            if element == component:
                units[name] = other if mine == "1" else mine
    return units


def test_connectors_and_connections_match_the_fmus(documents, interfaces):
    for name, root in documents.items():
        unit_names = {u.get("name") for u in root.findall("ssd:Units/ssc:Unit", NS)}
        fmus = {c.get("name"): _fmu(c) for c in _components(root)}
        for component in _components(root):
            variables = interfaces[_fmu(component)]
            declared = {}
            joined = joined_units(root, interfaces, fmus, component.get("name"))
            for connector in component.findall("ssd:Connectors/ssd:Connector", NS):
                variable = variables[connector.get("name")]
                (kind,) = list(connector)
                assert connector.get("kind") == variable.causality, f"{name}: {connector.get('name')}"
                assert etree.QName(kind).localname == variable.type
                unit = joined.get(variable.name, variable.unit)
                if unit is not None and BASE_UNITS[unit] is None:  # no SI exponents: no ssc:Unit can define it
                    unit = None
                assert kind.get("unit") == unit and (unit is None or unit in unit_names)
                declared[variable.name] = connector
            # every parameter, and the inputs and outputs a connection joins (fmpy wires unconnected inputs)
            assert set(declared) == {v for v, d in variables.items() if d.causality == "parameter"} | set(joined)
        ends = []
        for connection in root.findall("ssd:System/ssd:Connections/ssd:Connection", NS):
            start = interfaces[fmus[connection.get("startElement")]][connection.get("startConnector")]
            end = interfaces[fmus[connection.get("endElement")]][connection.get("endConnector")]
            assert (start.causality, end.causality) == ("output", "input"), name
            assert start.type == end.type == "Real"
            assert connection.get("startElement") != connection.get("endElement")
            ends.append((connection.get("endElement"), connection.get("endConnector")))
        assert len(ends) == len(set(ends)), f"{name}: an input is driven twice"
        # Closed loop: every plant input and every controller state input is driven, but the NpsAuv's bow planes
        # and propeller, which stay at their defaults (no bow planes, the propeller at trim: no surge loop).
        held = {"delta_b", "delta_bp", "delta_bs", "n"} if fmus["plant"] == "NpsAuv" else set()
        plant_inputs = {v for v, d in interfaces[fmus["plant"]].items() if d.causality == "input"} - held
        assert {c for e, c in ends if e == "plant"} == plant_inputs, name
        for controller in (c for c, fmu in fmus.items() if fmu in CONTROLLER_FMUS):
            driven = {c for e, c in ends if e == controller}
            expected = {"x1", "x2", "x3"} | ({"x_r1", "x_r2", "x_r3", "dx_r1", "dx_r2", "dx_r3"}
                                            if name.startswith(("auv-", "npsauv-")) else set())
            assert driven == expected, f"{name}: {controller}"


def test_bound_parameters_exist_with_their_type(documents, interfaces):
    parse = {"Real": float, "Integer": int, "Boolean": {"true": True, "false": False}.__getitem__, "String": str}
    for name, root in documents.items():
        for component in _components(root):
            sets = component.findall("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/"
                                     "ssv:ParameterSet", NS)
            assert [s.get("name") for s in sets] in ([], [systems.PARAMETER_SET])
            for parameter, (kind, text) in _bindings(component).items():
                variable = interfaces[_fmu(component)][parameter]
                assert variable.causality == "parameter", f"{name}: {parameter}"
                assert variable.type == kind, f"{name}: {component.get('name')}.{parameter}"
                value = parse[kind](text)
                assert not isinstance(value, float) or math.isfinite(value)


def test_the_papers_numbers_reach_the_systems(documents):
    """Values as printed in the paper (sections 3.2.4 and 6) and in the design notes' A, b."""
    steering_a = ((-0.27172, -0.64536, 0), (-0.05489, -0.57255, 0), (0, 1, 0))
    steering_b, diving_b = (0.12521, -0.15352, 0), (-0.20775, 0, 0)
    diving_a = ((-0.99855, -0.0663, 0), (1, 0, 0), (0, 1.8288, 0))
    benchmark_a, benchmark_b = ((0, 1, 0), (0, 0, 1), (0, 0, 0)), (0, 0, 1)
    observers = {"SignDoSmc": {"K1": 1.0}, "UdeSmc": {"tau": 0.1, "K2": 5.0}, "StaSmc": {"K3": 0.2, "K4": 5.0}}
    for name, root in documents.items():
        if name not in PAPER_NAMES:
            continue
        benchmark = name.startswith("benchmark-")
        planes = {"controller": (benchmark_a, benchmark_b, (1.0, 0.96, 0.2))} if benchmark else {
            "steering": (steering_a, steering_b, (0.017, 0.082, 0.051)),
            "diving": (diving_a, diving_b, (0.016, 0.065, 0.039))}
        for element, (a, b, s) in planes.items():
            component = _element(root, element)
            for i in range(3):
                assert _real(component, f"B{i + 1}") == pytest.approx(b[i], abs=1e-5)
                assert _real(component, f"S{i + 1}") == s[i]
                for j in range(3):
                    assert _real(component, f"A{i + 1}{j + 1}") == pytest.approx(a[i][j], abs=1e-5)
            assert _real(component, "K") == 5.0
            gains = dict(observers[_fmu(component)])
            if benchmark and "K1" in gains:
                gains["K1"] = 2.0  # section 3.2.4: K1 = 2 on the benchmark
            for gain, value in gains.items():
                assert _real(component, gain) == value, f"{name}: {element}.{gain}"
            domain = {"SignDoSmc": "input", "StaSmc": "sigma"}.get(_fmu(component))
            assert _bindings(component).get("gain_domain", ("String", None))[1] == domain
        current = _bindings(_element(root, "current"))
        tag = name.split("-")[1]
        if benchmark:
            assert current == {"profile_y": ("String", {"slow": "slow", "fast": "benchmark_fast"}[tag])}
            assert _fmu(_element(root, "plant")) == "ThirdOrderPlant"
        else:
            assert current == {"profile_y": ("String", tag), "profile_z": ("String", tag)}
            plant = _element(root, "plant")
            assert _real(plant, "uncertainty") == 0.2  # "20 % uncertainty in hydrodynamic parameters"
            for plane, element in (("y", "steering"), ("z", "diving")):
                for i in range(3):
                    assert _real(plant, f"S_{plane}{i + 1}") == _real(_element(root, element), f"S{i + 1}")
    mixed = documents["auv-fast2-mixed"]
    assert (_fmu(_element(mixed, "steering")), _fmu(_element(mixed, "diving"))) == ("UdeSmc", "StaSmc")


def test_committed_sources_are_what_the_table_generates(tmp_path):
    generated = {path.name: path.read_bytes() for path in systems.write_sources(tmp_path)}
    committed = {path.name: path.read_bytes() for path in systems.SOURCES.iterdir()}
    assert set(committed) == set(generated) == {f"{name}.ssd" for name in EXPECTED_NAMES}
    stale = [name for name in generated if committed[name] != generated[name]]
    assert not stale, f"regenerate with python -m auv_cosim.ssp.writer: {stale}"


def _without(root, component_name):
    """The document with one component removed and the system names blanked."""
    copy = etree.fromstring(etree.tostring(root))
    for element in (copy, copy.find("ssd:System", NS)):
        element.attrib.pop("name")
        element.attrib.pop("description", None)
    (component,) = [c for c in _components(copy) if c.get("name") == component_name]
    component.getparent().replace(component, etree.Element("removed"))
    return etree.tostring(copy)


@pytest.mark.parametrize("original, component, controller, name", [
    ("auv-slow-sta", "steering", "signdo", "auv-slow-mixed"),
    ("auv-fast1-signdo", "diving", "ude", "auv-fast1-mixed"),
    ("benchmark-fast-ude", "controller", "sta", "benchmark-fast-sta"),
])
def test_swapping_a_controller_changes_that_component_only(original, component, controller, name):
    system = SYSTEMS[original]
    derived = swap_controller(system, component, controller)
    assert derived.name == name
    before, after = (etree.fromstring(systems.ssd_bytes(s)) for s in (system, derived))
    assert _without(before, component) == _without(after, component)
    old, new = _element(before, component), _element(after, component)
    fmu = {"signdo": "SignDoSmc", "ude": "UdeSmc", "sta": "StaSmc"}[controller]
    assert (_fmu(old), _fmu(new)) == (_fmu(old), fmu) and _fmu(old) != fmu
    common = [f"A{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)] + [f"{m}{i}" for m in "BS" for i in (1, 2, 3)] + ["K"]
    old_values, new_values = _bindings(old), _bindings(new)
    assert {p: new_values[p] for p in common} == {p: old_values[p] for p in common}
    specific = {"SignDoSmc": {"K1", "gain_domain"}, "UdeSmc": {"tau", "K2"}, "StaSmc": {"K3", "K4", "gain_domain"}}
    assert set(new_values) - set(common) == specific[fmu]
    if original in SYSTEMS and name in SYSTEMS:  # swapping to a system of the table gives that system
        assert derived == SYSTEMS[name]
    assert swap_controller(derived, component, system.component(component).controller) == system


def test_swapping_rejects_what_is_not_a_controller_swap():
    with pytest.raises(ValueError, match="'plant'.*not a controller"):
        swap_controller(SYSTEMS["auv-slow-sta"], "plant", "ude")
    with pytest.raises(ValueError, match="unknown controller 'pid'"):
        swap_controller(SYSTEMS["auv-slow-sta"], "diving", "pid")
    with pytest.raises(KeyError, match="no component 'rudder'"):
        swap_controller(SYSTEMS["auv-slow-sta"], "rudder", "ude")


def test_fmpy_reads_every_archive(archives):
    for name, path in archives.items():
        ssd = read_ssd(str(path))  # also validates against the SSP 1.0 schema
        system = SYSTEMS[name]
        assert ssd.version == "1.0" and ssd.system.name == name
        assert [e.name for e in ssd.system.elements] == [c.name for c in system.components]
        assert len(ssd.system.connections) == len(system.connections)
        for element, component in zip(ssd.system.elements, system.components):
            bound = [p.name for b in element.parameterBindings for s in b.parameterValues for p in s.parameters]
            assert bound == [p for p, _ in component.parameters]


def test_each_archive_holds_exactly_the_fmus_it_references(archives, fmu_dir):
    for name, path in archives.items():
        sources = {c.get("source") for c in _components(etree.fromstring(_ssd(path)))}
        with zipfile.ZipFile(path) as archive:
            assert set(archive.namelist()) == {"SystemStructure.ssd", "resources/plot.json"} | sources, name
            for source in sources:
                assert archive.read(source) == (fmu_dir / source[len("resources/"):]).read_bytes()


def test_archives_refuse_missing_or_foreign_fmus(fmu_dir, tmp_path):
    with pytest.raises(systems.SystemStructureError, match="ThirdOrderPlant.fmu is missing"):
        systems.write_archive("benchmark-slow-sta", tmp_path)
    for fmu in ("ThirdOrderPlant", "OceanCurrent"):
        shutil.copy(fmu_dir / f"{fmu}.fmu", tmp_path)
    shutil.copy(fmu_dir / "UdeSmc.fmu", tmp_path / "StaSmc.fmu")
    with pytest.raises(systems.SystemStructureError, match="StaSmc.fmu does not match"):
        systems.write_archive("benchmark-slow-sta", tmp_path)
    with pytest.raises(systems.SystemStructureError, match="unknown system 'auv-slow-pid'"):
        systems.write_archive("auv-slow-pid", tmp_path)
    assert not list(tmp_path.glob("*.ssp*"))


def test_cli_lists_every_system(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    listed = {line.split()[0]: line.split(None, 1)[1] for line in lines}
    assert set(listed) == EXPECTED_NAMES and len(lines) == len(EXPECTED_NAMES)
    assert "5 sin(1.2 t)" in listed["benchmark-fast-sta"] and "STA-SMC" in listed["benchmark-fast-sta"]
    assert "2 + 5 sin(1.8 t - pi/2)" in listed["auv-fast2-mixed"]
    assert "UDE-SMC (26) steering" in listed["auv-fast2-mixed"] and "STA-SMC (31) diving" in listed["auv-fast2-mixed"]


# -- third-party importers, each in a child process (a native crash must fail the test, not end the run) --
STEPS = 20
IMPORTER_PROBE = {
    "libcosim": """
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        log_output_level(CosimLogLevel.ERROR)
        execution = CosimExecution.from_ssp_file(PATH, step_size=round(STEP * 1e9))
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        ok = execution.step(STEPS)
        slaves = {s.name.decode(): s.index for s in execution.slave_infos()}
        def get(element, variable):
            index = slaves[element]
            (ref,) = [v.reference for v in execution.slave_variables(index) if v.name.decode() == variable]
            return observer.last_real_values(index, [ref])[0]
        time = execution.status().current_time * 1e-9
    """,
    "ecos": """
        import ctypes
        ctypes.CDLL(f"{sys.prefix}/lib/libtbb.so.12", mode=ctypes.RTLD_GLOBAL)
        from ecospy import EcosSimulation
        simulation = EcosSimulation(ssp_path=PATH, step_size=STEP)
        ok = simulation.init(parameter_set=PARAMETER_SET)
        time = simulation.step(STEPS)
        def get(element, variable):
            return simulation.get_real(f"{element}::{variable}")
    """,
}
PROBED = {"benchmark-fast-sta": ("controller", ["S2", "K3"], "plant", ["x1", "u"]),
          "auv-fast2-mixed": ("steering", ["S2", "tau"], "plant", ["uncertainty", "d_y", "psi"])}


def _probe(importer, path, step):
    name = path.stem
    controller, controller_variables, plant, plant_variables = PROBED[name]
    script = "import json, sys\n" + textwrap.dedent(IMPORTER_PROBE[importer]) + textwrap.dedent(f"""
        values = {{e + "." + v: get(e, v) for e, vs in (({controller!r}, {controller_variables!r}),
                                                        ({plant!r}, {plant_variables!r}),
                                                        ("current", ["d_y"])) for v in vs}}
        print(json.dumps({{"ok": bool(ok), "time": time, "values": values}}))
    """)
    script = script.replace("PATH", repr(str(path))).replace("STEPS", str(STEPS)).replace("STEP", repr(step))
    script = script.replace("PARAMETER_SET", repr(systems.PARAMETER_SET))
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, f"{importer} on {name}: exit {result.returncode}\n{result.stderr[-2000:]}"
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("importer", ["libcosim", "ecos"])
@pytest.mark.parametrize("name", sorted(PROBED))
def test_third_party_importers_load_and_step(importer, name, archives):
    step = SYSTEMS[name].step_size
    outcome = _probe(importer, archives[name], step)
    assert outcome["ok"]
    assert outcome["time"] == pytest.approx(STEPS * step, rel=1e-9)
    values = outcome["values"]
    t = outcome["time"]
    if name.startswith("benchmark"):
        # Parameters applied: benchmark surface and STA gain, not the FMU defaults (diving plane).
        assert (values["controller.S2"], values["controller.K3"]) == (0.96, 0.2)
        assert values["current.d_y"] == pytest.approx(5 * math.sin(1.2 * t), abs=1e-9)  # 5 sin(1.2 t)
        assert abs(values["plant.x1"] - 1.0) < 0.01 and math.isfinite(values["plant.u"])  # x0 = [1 1 1]
    else:
        assert (values["steering.S2"], values["steering.tau"]) == (0.082, 0.1)
        assert values["plant.uncertainty"] == 0.2
        assert values["current.d_y"] == pytest.approx(2 + 5 * math.sin(1.8 * t - math.pi / 2), abs=1e-9)
        assert math.isfinite(values["plant.psi"])


def test_a_swapped_system_is_written_and_runs(fmu_dir, tmp_path):
    """Swap the UDE of auv-slow-ude's diving plane for STA, write the archive, co-simulate it:
    the steering plane (unchanged component) runs exactly as in the original system, the
    diving plane now runs STA and behaves like the diving plane of auv-slow-sta."""
    from auv_cosim.master import simulate

    derived = swap_controller(SYSTEMS["auv-slow-ude"], "diving", "sta")
    path = systems.write_archive(derived, fmu_dir, tmp_path)
    assert path == tmp_path / "auv-slow-mixed.ssp"
    names = ["plant.psi", "steering.u", "plant.z", "diving.u"]
    swapped = simulate(path, stop_time=2.0, outputs=names)
    ude = simulate("auv-slow-ude", stop_time=2.0, outputs=names, fmus_dir=fmu_dir)
    sta = simulate("auv-slow-sta", stop_time=2.0, outputs=names, fmus_dir=fmu_dir)
    # the planes are decoupled: each follows its own controller alone
    assert np.array_equal(swapped["plant.psi"], ude["plant.psi"])
    assert np.array_equal(swapped["steering.u"], ude["steering.u"])
    assert np.array_equal(swapped["plant.z"], sta["plant.z"])
    assert np.array_equal(swapped["diving.u"], sta["diving.u"])
    assert not np.array_equal(swapped["diving.u"], ude["diving.u"])


def test_parameter_overrides_make_a_variant():
    from auv_cosim.ssp.scenarios import with_parameters

    variant = with_parameters(SYSTEMS["auv-slow-sta"], {"plant": {"fin_saturation": True, "uncertainty": 0.1}},
                              "auv-slow-sta-clamped")
    plant = dict(variant.component("plant").parameters)
    assert plant["fin_saturation"] is True and plant["uncertainty"] == 0.1
    assert variant.components[1:] == SYSTEMS["auv-slow-sta"].components[1:]
    with pytest.raises(KeyError, match="rudder"):
        with_parameters(SYSTEMS["auv-slow-sta"], {"rudder": {"K": 1.0}}, "x")


def test_swapping_in_a_fins_system_takes_the_fin_design_and_no_table_name():
    """A -fins system's controller swapped for another takes that controller's fin design (the component of its
    -fins sibling), not the paper's gains; a derived name never takes another table system's name."""
    derived = swap_controller(SYSTEMS["auv-fast2-sta-fins"], "steering", "ude")
    assert derived.name == "auv-fast2-mixed-fins" and derived.name not in SYSTEMS
    assert derived.component("steering") == SYSTEMS["auv-fast2-ude-fins"].component("steering")
    assert derived.component("steering") != SYSTEMS["auv-fast2-ude"].component("steering")
    assert derived.component("diving") == SYSTEMS["auv-fast2-sta-fins"].component("diving")
    other = swap_controller(SYSTEMS["auv-fast2-sta"], "steering", "signdo")  # auv-fast2-mixed is STA with UDE
    assert other.name == "auv-fast2-sta-steering-signdo"
