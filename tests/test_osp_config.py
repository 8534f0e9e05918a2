"""OSP's own configuration of the systems (ssp/osp.py): <system>.OspSystemStructure.xml and the FMUs'
<model>_OspModelDescription.xml, checked against the table they come from, against OSP's published schemas, and
run by libcosim (libcosimpy's CosimExecution.from_osp_config_file) against our master.

libcosim's fixedStep algorithm is a Jacobi coupling, so its numbers are the master's with coupling="jacobi". On
the systems' own steps (1e-4 s, 1e-3 s) they agree to rounding, not bit for bit, for one reason: libcosim counts
time in integer nanoseconds and gives an FMU t = n * step_ns / 1e9, the master t0 + n * h, and the two doubles
differ in the last bit at some n (n = 3 at 1e-4 s: 300000 / 1e9 against 3 * 1e-4), which the time-dependent
current and reference pass on. On a step whose multiples are exact doubles and whole nanoseconds (2^-9 s,
2^-7 s) both grids are the same doubles, and libcosim gives the master's numbers bit for bit on every column.
libcosim has no Gauss-Seidel coupling: the master's default run differs from it by the one-step loop delay.
libcosim runs in child processes (a native crash must fail the test, not end the session).
"""
import math
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from auv_cosim import registry
from auv_cosim.importers import drivers
from auv_cosim.master import simulate
from auv_cosim.ssp import osp
from auv_cosim.ssp.scenarios import SYSTEMS
from auv_cosim.ssp_format.reader import Component, Parameter, SspError

OSP = {"o": osp.STRUCTURE_NAMESPACE}
MD = {"m": osp.MODEL_DESCRIPTION_NAMESPACE}
RUN_SYSTEMS = ("benchmark-fast-sta", "auv-fast2-mixed", "npsauv-gm-mixed")  # third-order, planes, 6-DOF
EXACT_STEP = {"benchmark": 2.0 ** -9, "auv": 2.0 ** -7, "npsauv": 2.0 ** -7}  # whole ns, exact multiples
EXACT_STEPS = 128  # steps of each run on the exact grid
OWN_STEPS = 100  # steps of each run at the system's own step
OWN_STEP_TOLERANCE = 1e-12  # |libcosim - master| / max(1, max |master|) at the system's own step (measured 1.2e-13)


def _write(system, folder, native_fmu_dir):
    return osp.write_structure(native_fmu_dir / f"{system}.ssp", folder, native_fmu_dir)


def _with_step(path, step):
    """The configuration at path with its BaseStepSize replaced by step."""
    text = re.sub(r"<BaseStepSize>[^<]*</BaseStepSize>", f"<BaseStepSize>{step!r}</BaseStepSize>", path.read_text())
    path.write_text(text)
    return path


def _outputs(system):
    return [f"{c.name}.{name}" for c in system.components
            for name, (causality, kind, _) in registry.fmu(c.fmu).interface().items()
            if causality == "output" and kind == "Real"]


def _master(path, stop_time, step, coupling="jacobi"):
    return simulate(path, stop_time=stop_time, step=step, coupling=coupling)[1:]  # libcosim has no row 0


def _columns_differing(theirs, ours, names):
    return [name for name in names if not np.array_equal(theirs[name], ours[name])]


# -- what the file says ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", RUN_SYSTEMS)
def test_the_structure_says_what_the_table_says(name, native_fmu_dir, tmp_path):
    """Simulators, sources, initial values, connections, times and step, read back from the file and compared with
    the table (auv_cosim.ssp.scenarios), not with the reader the writer uses."""
    table = SYSTEMS[name]
    path = _write(name, tmp_path, native_fmu_dir)
    root = etree.parse(str(path)).getroot()
    simulators = root.findall("o:Simulators/o:Simulator", OSP)
    assert [s.get("name") for s in simulators] == [c.name for c in table.components]
    for simulator, component in zip(simulators, table.components):
        source = tmp_path / simulator.get("source")
        assert source.resolve() == (native_fmu_dir / f"{component.fmu}.fmu").resolve()
        assert simulator.get("stepSize") is None  # the table gives no component its own step (yet)
        interface = registry.fmu(component.fmu).interface()
        written = [(v.get("variable"), etree.QName(v[0]).localname, v[0].get("value"))
                   for v in simulator.findall("o:InitialValues/o:InitialValue", OSP)]
        expected = [(p, interface[p][1], {bool: lambda b: "true" if b else "false", float: repr}.get(type(v), str)(v))
                    for p, v in component.parameters]
        assert written == expected
    joined = [tuple(x for v in c.findall("o:Variable", OSP) for x in (v.get("simulator"), v.get("name")))
              for c in root.findall("o:Connections/o:VariableConnection", OSP)]
    assert joined == list(table.connections)
    assert root.find("o:Functions", OSP) is None  # the table's connections map nothing
    times = {tag: float(root.findtext(f"o:{tag}", namespaces=OSP)) for tag in ("StartTime", "EndTime", "BaseStepSize")}
    assert times == {"StartTime": table.start_time, "EndTime": table.stop_time, "BaseStepSize": table.step_size}
    assert root.findtext("o:Algorithm", namespaces=OSP) == "fixedStep"


def test_every_file_validates_against_osps_schemas(native_fmu_dir, tmp_path):
    """Every native system's structure and every model description written, each valid against the shipped XSD."""
    paths = [_write(name, tmp_path, native_fmu_dir) for name in SYSTEMS if (native_fmu_dir / f"{name}.ssp").is_file()]
    assert len(paths) == len(SYSTEMS)
    descriptions = osp.write_model_descriptions(native_fmu_dir, tmp_path)
    assert sorted(p.name for p in descriptions) == ["AuvPlant_OspModelDescription.xml",
                                                    "NpsAuv_OspModelDescription.xml",
                                                    "OceanCurrent_OspModelDescription.xml"]
    for path, kind in [(p, "structure") for p in paths] + [(p, "model description") for p in descriptions]:
        schema = osp.schema(kind)
        assert schema.validate(etree.parse(str(path))), f"{path.name}: {schema.error_log}"


def test_the_shipped_schema_is_the_one_libcosim_validates_against():
    """libcosim validates every OspSystemStructure.xml against the XSD compiled into it; the shipped copy is that
    file, byte for byte, in the installed libcosimpy."""
    library = Path(drivers.importlib.import_module("libcosimpy").__file__).parent / "libcosimc" / "libcosimc.so"
    data = library.read_bytes()
    namespace = f'targetNamespace="{osp.STRUCTURE_NAMESPACE}"'.encode()
    end = data.index(namespace)
    start = data.rindex(b"<?xml", 0, end)
    embedded = data[start:data.index(b"</xs:schema>", end) + len(b"</xs:schema>")] + b"\n"
    assert (osp.SCHEMAS / "OspSystemStructure.xsd").read_bytes() == embedded


def test_build_writes_them_beside_the_archives(native_fmu_dir, tmp_path):
    """write_osp_configs (what 'auv-cosim build' calls for fmus/ and fmus/native/): sources are the FMU files beside."""
    for fmu in ("ThirdOrderPlant", "OceanCurrent", "StaSmc"):
        (tmp_path / f"{fmu}.fmu").symlink_to(native_fmu_dir / f"{fmu}.fmu")
    shutil.copy(native_fmu_dir / "benchmark-fast-sta.ssp", tmp_path)
    written = osp.write_osp_configs(tmp_path)
    assert sorted(p.name for p in written) == ["OceanCurrent_OspModelDescription.xml",
                                               "benchmark-fast-sta.OspSystemStructure.xml"]
    root = etree.parse(str(tmp_path / "benchmark-fast-sta.OspSystemStructure.xml")).getroot()
    assert [s.get("source") for s in root.iterfind("o:Simulators/o:Simulator", OSP)] == [
        "ThirdOrderPlant.fmu", "OceanCurrent.fmu", "StaSmc.fmu"]


def test_an_fmu_that_is_not_the_archives_is_refused(native_fmu_dir, tmp_path):
    for fmu in ("ThirdOrderPlant", "OceanCurrent"):
        (tmp_path / f"{fmu}.fmu").symlink_to(native_fmu_dir / f"{fmu}.fmu")
    (tmp_path / "StaSmc.fmu").symlink_to(native_fmu_dir / "UdeSmc.fmu")
    shutil.copy(native_fmu_dir / "benchmark-fast-sta.ssp", tmp_path)
    with pytest.raises(osp.OspConfigError, match="component 'controller'.*StaSmc.fmu is not the FMU the archive holds"):
        osp.write_structure(tmp_path / "benchmark-fast-sta.ssp")
    (tmp_path / "StaSmc.fmu").unlink()
    with pytest.raises(osp.OspConfigError, match="StaSmc.fmu is missing"):
        osp.write_structure(tmp_path / "benchmark-fast-sta.ssp")
    assert not list(tmp_path.glob("*.xml*"))


def test_an_enumeration_binding_is_refused_by_name():
    component = Component("plant", "resources/X.fmu", parameters=[Parameter("mode", "Enumeration", 2, "inline")])
    root = etree.Element("root")
    with pytest.raises(osp.OspConfigError, match="parameter 'mode' is an Enumeration; OSP's format 0.1"):
        osp._initial_values(root, component, "x.ssp")


# -- the model descriptions ----------------------------------------------------------------------------------------
def test_the_model_descriptions_name_real_ports_with_their_units(native_fmu_dir):
    for fmu in ("AuvPlant", "NpsAuv", "OceanCurrent"):
        interface = registry.fmu(fmu).interface()
        root = osp.model_description_document(fmu)
        for variable in root.iter(f"{{{osp.MODEL_DESCRIPTION_NAMESPACE}}}Variable"):
            causality, _, unit = interface[variable.get("ref")]
            assert causality in ("input", "output") and variable.get("unit") == unit
        assert osp.model_description_name(native_fmu_dir / f"{fmu}.fmu") == f"{fmu}_OspModelDescription.xml"
    plant = osp.model_description_document("AuvPlant")
    heading = plant.find("m:VariableGroups/m:Generic[@name='steering_state']/m:AngularDisplacement/m:Variable", MD)
    assert (heading.get("ref"), heading.get("unit")) == ("psi", "rad")
    assert osp.model_description_document("StaSmc") is None  # plane-agnostic ports: no OSP-IS quantity fits


def test_a_group_naming_a_parameter_or_mixing_causalities_is_refused(monkeypatch):
    monkeypatch.setattr(osp, "variable_groups", lambda fmu: (("AngularDisplacement", "limit", ("fin_limit",)),))
    with pytest.raises(osp.OspConfigError, match="'limit' names 'fin_limit', which is no input or output"):
        osp.model_description_document("AuvPlant")
    monkeypatch.setattr(osp, "variable_groups", lambda fmu: (("AngularDisplacement", "rudder", ("delta_r", "psi")),))
    with pytest.raises(osp.OspConfigError, match="'rudder' mixes inputs and outputs"):
        osp.model_description_document("AuvPlant")


# -- libcosim runs them ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def libcosim_runs(native_fmu_dir, tmp_path_factory):
    """{(system, kind): rows} from one child process: each system's configuration on the exact grid ("exact"), and
    its configuration and its .ssp at the system's own step ("osp", "ssp")."""
    folder = tmp_path_factory.mktemp("osp_runs")
    (folder / "exact").mkdir()
    runs, keys = [], []
    for name in RUN_SYSTEMS:
        table = SYSTEMS[name]
        names = _outputs(table)
        step = EXACT_STEP[table.family]
        exact = _with_step(_write(name, folder / "exact", native_fmu_dir), step)
        runs.append(("osp", str(exact), EXACT_STEPS * step, step, names))
        own = _write(name, folder, native_fmu_dir)
        for kind, path in (("osp", own), ("ssp", native_fmu_dir / f"{name}.ssp")):
            runs.append((kind, str(path), OWN_STEPS * table.step_size, table.step_size, names))
        keys += [(name, "exact"), (name, "osp"), (name, "ssp")]
    return dict(zip(keys, drivers.run_isolated(drivers.run_libcosim_many, runs)))


@pytest.mark.parametrize("name", RUN_SYSTEMS)
def test_libcosim_gives_the_masters_jacobi_numbers_bit_for_bit_on_an_exact_grid(name, libcosim_runs, native_fmu_dir):
    table = SYSTEMS[name]
    step = EXACT_STEP[table.family]
    theirs = libcosim_runs[(name, "exact")]
    ours = _master(native_fmu_dir / f"{name}.ssp", EXACT_STEPS * step, step)
    names = _outputs(table)
    assert np.array_equal(theirs["time"], ours["time"])
    assert _columns_differing(theirs, ours, names) == []
    # the other coupling: Gauss-Seidel sees the plant one step earlier, which libcosim cannot do
    gauss_seidel = _master(native_fmu_dir / f"{name}.ssp", EXACT_STEPS * step, step, "gauss-seidel")
    moved = [n for n in names if np.ptp(ours[n]) > 0.0]
    assert moved and set(_columns_differing(theirs, gauss_seidel, moved)) >= {
        n for n in moved if n.startswith(("plant.x", "plant.psi", "plant.z", "plant.v", "plant.q"))}


@pytest.mark.parametrize("name", RUN_SYSTEMS)
def test_at_the_systems_own_step_libcosim_agrees_with_its_ssp_run_and_with_the_master(name, libcosim_runs,
                                                                                      native_fmu_dir):
    """The configuration and the .ssp give libcosim the same system: the same bits. Against the master: the time
    grid (module docstring) within OWN_STEP_TOLERANCE."""
    table = SYSTEMS[name]
    names = _outputs(table)
    theirs, ssp = libcosim_runs[(name, "osp")], libcosim_runs[(name, "ssp")]
    assert _columns_differing(theirs, ssp, names + ["time"]) == []
    ours = _master(native_fmu_dir / f"{name}.ssp", OWN_STEPS * table.step_size, table.step_size)
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-15)
    for column in names:
        scale = max(1.0, float(np.max(np.abs(ours[column]))))
        assert float(np.max(np.abs(theirs[column] - ours[column]))) <= OWN_STEP_TOLERANCE * scale, column


def test_libcosims_ecco_algorithm_refuses_these_systems(native_fmu_dir, tmp_path):
    """Why the file says fixedStep: libcosim's other algorithm needs power bonds, which signal-flow systems lack."""
    path = _write("benchmark-fast-sta", tmp_path, native_fmu_dir)
    parameters = {"SafetyFactor": 0.8, "StepSize": 1e-4, "MinimumStepSize": 1e-5, "MaximumStepSize": 1e-3,
                  "MinimumChangeRate": 0.2, "MaximumChangeRate": 1.5, "ProportionalGain": 0.2, "IntegralGain": 0.15,
                  "RelativeTolerance": 1e-6, "AbsoluteTolerance": 1e-6}
    ecco = "<EccoConfiguration>" + "".join(f"<{k}>{v!r}</{k}>" for k, v in parameters.items()) + "</EccoConfiguration>"
    text = path.read_text().replace("<Algorithm>fixedStep</Algorithm>", "<Algorithm>ecco</Algorithm>")
    path.write_text(text.replace("</Connections>", "</Connections>" + ecco))
    assert osp.schema("structure").validate(etree.parse(str(path)))
    with pytest.raises(drivers.ImporterError, match="No power bonds were found"):
        drivers.run_isolated(drivers.run_osp_libcosim, str(path), 1e-3, 1e-4, ["plant.x1"])


# -- what the table does not have yet: a linear map on a connection, a component's own step -------------------------
def _variant(ssp_path, target, edit):
    """A copy of an archive whose SystemStructure.ssd is edit(ssd text)."""
    with zipfile.ZipFile(ssp_path) as source, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as copy:
        for info in source.infolist():
            data = source.read(info)
            copy.writestr(info, edit(data.decode()).encode() if info.filename == "SystemStructure.ssd" else data)
    return target


def _linear(text):
    connection = ('<ssd:Connection startElement="current" startConnector="d_y" endElement="plant" '
                  'endConnector="d"/>')
    assert connection in text
    return text.replace(connection, connection[:-2] + '><ssc:LinearTransformation factor="0.5" offset="0.25"/>'
                                                       '</ssd:Connection>')


def _step_hint(value):
    """An edit giving the controller component osp:StepSizeHint value (a number, or any text)."""
    text_value = value if isinstance(value, str) else repr(value)

    def edit(text):
        head, tail = text.split('<ssd:Component name="controller"', 1)
        end = tail.index("</ssd:Component>")
        annotation = (f'<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
                      f'<osp:StepSizeHint value="{text_value}"/></ssc:Annotation></ssd:Annotations>')
        return head + '<ssd:Component name="controller"' + tail[:end] + annotation + tail[end:]
    return edit


def test_a_linear_transformation_becomes_an_osp_function_with_the_masters_numbers(native_fmu_dir, tmp_path):
    for fmu in ("ThirdOrderPlant", "OceanCurrent", "StaSmc"):
        (tmp_path / f"{fmu}.fmu").symlink_to(native_fmu_dir / f"{fmu}.fmu")
    archive = _variant(native_fmu_dir / "benchmark-fast-sta.ssp", tmp_path / "mapped.ssp", _linear)
    path = _with_step(osp.write_structure(archive), EXACT_STEP["benchmark"])
    root = etree.parse(str(path)).getroot()
    assert osp.schema("structure").validate(root), osp.schema("structure").error_log
    (function,) = root.findall("o:Functions/o:LinearTransformation", OSP)
    assert (function.get("name"), function.get("factor"), function.get("offset")) == ("linear_plant_d", "0.5", "0.25")
    signals = [(c.find("o:Signal", OSP).get("name"), c.find("o:Variable", OSP).get("simulator"),
                c.find("o:Variable", OSP).get("name")) for c in root.findall("o:Connections/o:SignalConnection", OSP)]
    assert signals == [("in", "current", "d_y"), ("out", "plant", "d")]
    step = EXACT_STEP["benchmark"]
    names = ["plant.x1", "plant.x3", "plant.e", "controller.u", "current.d_y"]
    theirs = drivers.run_isolated(drivers.run_osp_libcosim, str(path), EXACT_STEPS * step, step, names)
    ours = _master(archive, EXACT_STEPS * step, step)
    assert _columns_differing(theirs, ours, names) == []
    plain = _master(native_fmu_dir / "benchmark-fast-sta.ssp", EXACT_STEPS * step, step)
    assert _columns_differing(theirs, plain, ["plant.x3"]) == ["plant.x3"]  # the map acts


def test_a_step_size_hint_becomes_the_simulators_step(native_fmu_dir, tmp_path):
    """The multi-rate hook: a component's osp:StepSizeHint (libcosim's SSP annotation) is its Simulator's stepSize;
    libcosim then runs the configuration as it runs the archive, the controller stepping every 8 base steps."""
    for fmu in ("ThirdOrderPlant", "OceanCurrent", "StaSmc"):
        (tmp_path / f"{fmu}.fmu").symlink_to(native_fmu_dir / f"{fmu}.fmu")
    step = SYSTEMS["benchmark-fast-sta"].step_size
    archive = _variant(native_fmu_dir / "benchmark-fast-sta.ssp", tmp_path / "slow.ssp", _step_hint(8 * step))
    path = osp.write_structure(archive)
    controller = etree.parse(str(path)).find("o:Simulators/o:Simulator[@name='controller']", OSP)
    assert float(controller.get("stepSize")) == 8 * step
    names = ["plant.x1", "controller.u"]
    theirs, ssp = drivers.run_isolated(drivers.run_libcosim_many, [
        ("osp", str(path), 64 * step, step, names), ("ssp", str(archive), 64 * step, step, names)])
    assert _columns_differing(theirs, ssp, names) == []
    changes = np.nonzero(np.diff(theirs["controller.u"]))[0] + 1  # rows where u took a new value
    assert len(changes) >= 4 and all(row % 8 == changes[0] % 8 for row in changes)
    for hint, error, message in ((2.5 * step, osp.OspConfigError, "step-size hint .* no whole multiple"),
                                 (-8 * step, SspError, "osp:StepSizeHint value -0.0008 must be a positive finite"),
                                 ("fast", SspError, "osp:StepSizeHint value")):
        odd = _variant(native_fmu_dir / "benchmark-fast-sta.ssp", tmp_path / "odd.ssp", _step_hint(hint))
        with pytest.raises(error, match=f"component 'controller': {message}"):  # the SSP reader's, or OSP's own
            osp.write_structure(odd)


def test_variable_group_connections_find_the_model_descriptions(native_fmu_dir, tmp_path):
    """The model descriptions as libcosim reads them: the current's disturbance and water-current groups joined to
    the plant's by one VariableGroupConnection each give the bits of the plain connections."""
    runs, expected = [], []
    osp.write_model_descriptions(native_fmu_dir, tmp_path)
    for name, group, plant_group in (("auv-fast2-mixed", "plane_disturbances", "plane_disturbances"),
                                     ("npsauv-gm-mixed", "water_current", "water_current")):
        plain = _write(name, tmp_path, native_fmu_dir)
        text = plain.read_text()
        variables = {"plane_disturbances": ("d_y", "d_z"), "water_current": ("Vc", "beta_c", "wc")}[group]
        for variable in variables:
            text, count = re.subn(rf'\s*<VariableConnection>\s*<Variable simulator="current" name="{variable}"/>\s*'
                                  rf'<Variable simulator="plant" name="{variable}"/>\s*</VariableConnection>', "", text)
            assert count == 1, variable
        grouped = (f'<VariableGroupConnection><VariableGroup simulator="current" name="{group}"/>'
                   f'<VariableGroup simulator="plant" name="{plant_group}"/></VariableGroupConnection>')
        grouped_path = tmp_path / f"{name}-grouped.xml"
        grouped_path.write_text(text.replace("</Connections>", grouped + "</Connections>"))
        assert osp.schema("structure").validate(etree.parse(str(grouped_path)))
        step = SYSTEMS[name].step_size
        names = ["plant.psi", "plant.q", "steering.u", "diving.u"]
        runs += [("osp", str(plain), 20 * step, step, names), ("osp", str(grouped_path), 20 * step, step, names)]
        expected.append(names)
    results = drivers.run_isolated(drivers.run_libcosim_many, runs)
    for (plain, grouped), names in zip(zip(results[::2], results[1::2]), expected):
        assert _columns_differing(grouped, plain, names) == []
        assert np.ptp(plain["plant.psi"]) > 0.0 and all(math.isfinite(v) for v in plain["diving.u"])
