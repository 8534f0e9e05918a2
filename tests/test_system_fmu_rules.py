"""The system FMU on what no shipped system exercises: connections with a factor and an offset, parameters
bound twice, and the stop time of fmi2SetupExperiment at the boundary, on the fast path and the normal one.

The system is the native benchmark-fast-sta with its SSD edited (SSP 1.0):
- plant.x1 -> controller.x1 through ssc:LinearTransformation factor 2, offset 0.25, and current.d_y ->
  plant.d through factor -0.5, offset 0.1 (end = factor * start + offset, SSP 1.0 section 5.3.3);
- plant.x1_0 bound by two .ssv files (0.3, then -0.4) and controller.K inline (5.0) then by an .ssv (7.0):
  the bindings of an element are applied in order, so the last one gives the value (as auv_cosim.ssp_format.reader
  and the master read them).
The reference is the project's master (auv_cosim.master.simulate, what `auv-cosim run` writes) on the same
archive, and the SSD's own numbers.
"""
import re
import zipfile

import fmpy
import numpy as np
import pytest

from auv_cosim.builder.system_fmus import build_system_fmus
from auv_cosim.master import simulate
from tests.native_support import Driven, native_folder

NAME = "transform-and-bindings"
H = 1e-4  # s: the benchmark's step
X1_FACTOR, X1_OFFSET = 2.0, 0.25  # plant.x1 -> controller.x1
D_FACTOR, D_OFFSET = -0.5, 0.1  # current.d_y -> plant.d
X1_0, K = -0.4, 7.0  # the last bindings of plant.x1_0 (0.3 first) and controller.K (5.0 inline first)
S = (1.0, 0.96, 0.2)  # the benchmark's sliding surface, bound inline in the SSD
FMI_ERROR = 3


def _parameter_set(name, kind, value):
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet '
            'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="set">'
            f'<ssv:Parameters><ssv:Parameter name="{name}"><ssv:{kind} value="{value!r}"/></ssv:Parameter>'
            '</ssv:Parameters></ssv:ParameterSet>\n')


def _binding(source):
    return f'<ssd:ParameterBinding source="{source}"/>'


def _edited(ssd):
    """The SSD of benchmark-fast-sta renamed, with the two transformations and the double bindings."""
    replacements = [
        ('name="benchmark-fast-sta"', f'name="{NAME}"', 2),  # the structure and its system
        ('<ssd:Connection startElement="plant" startConnector="x1" endElement="controller" endConnector="x1"/>',
         '<ssd:Connection startElement="plant" startConnector="x1" endElement="controller" endConnector="x1">'
         f'<ssc:LinearTransformation factor="{X1_FACTOR!r}" offset="{X1_OFFSET!r}"/></ssd:Connection>', 1),
        ('<ssd:Connection startElement="current" startConnector="d_y" endElement="plant" endConnector="d"/>',
         '<ssd:Connection startElement="current" startConnector="d_y" endElement="plant" endConnector="d">'
         f'<ssc:LinearTransformation factor="{D_FACTOR!r}" offset="{D_OFFSET!r}"/></ssd:Connection>', 1),
        # the plant's element has connectors only: its two bindings follow them
        ('</ssd:Connectors>\n      </ssd:Component>\n      <ssd:Component name="current"',
         '</ssd:Connectors>\n        <ssd:ParameterBindings>' + _binding("resources/first.ssv")
         + _binding("resources/second.ssv") + '</ssd:ParameterBindings>\n      </ssd:Component>\n'
         '      <ssd:Component name="current"', 1),
        # the controller's inline binding (the last element's) is followed by an .ssv
        ('</ssd:ParameterBinding>\n        </ssd:ParameterBindings>\n      </ssd:Component>\n    </ssd:Elements>',
         '</ssd:ParameterBinding>\n' + _binding("resources/gains.ssv") + '</ssd:ParameterBindings>\n'
         '      </ssd:Component>\n    </ssd:Elements>', 1),
    ]
    for old, new, count in replacements:
        assert ssd.count(old) == count, old
        ssd = ssd.replace(old, new)
    assert '<ssv:Parameter name="K">\n                    <ssv:Real value="5.0"/>' in ssd  # the inline K
    return ssd


@pytest.fixture(scope="module")
def edited(fmu_dir, tmp_path_factory):
    """(the edited .ssp, its system FMU)."""
    folder = tmp_path_factory.mktemp("system_fmu_rules")
    source, ssp = native_folder(fmu_dir) / "benchmark-fast-sta.ssp", folder / f"{NAME}.ssp"
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as copy:
        for info in original.infolist():
            data = original.read(info)
            copy.writestr(info, _edited(data.decode()) if info.filename == "SystemStructure.ssd" else data)
        copy.writestr("resources/first.ssv", _parameter_set("x1_0", "Real", 0.3))
        copy.writestr("resources/second.ssv", _parameter_set("x1_0", "Real", X1_0))
        copy.writestr("resources/gains.ssv", _parameter_set("K", "Real", K))
    (fmu,) = build_system_fmus(folder, [NAME], folder / "fmu")
    return ssp, fmu


def _bit_for_bit(ours, theirs):
    assert theirs.dtype.names == ours.dtype.names
    return [name for name in ours.dtype.names if not np.array_equal(ours[name], theirs[name])]


# -- a LinearTransformation with a factor and an offset (28.1) ------------------------------------------------

def test_initial_values_and_first_steps_follow_factor_and_offset_as_the_master(edited):
    ssp, fmu = edited
    ours = simulate(ssp, stop_time=3 * H)
    theirs = fmpy.simulate_fmu(str(fmu), stop_time=3 * H, output_interval=H)
    assert len(theirs) == len(ours) == 4
    assert _bit_for_bit(ours, theirs) == []  # every column at t = 0 and after each step
    # the SSD's numbers: the controller saw x1 * 2 + 0.25 at initialisation, sigma = S x of what it saw
    first = theirs[0]
    seen = (X1_FACTOR * first["plant.x1"] + X1_OFFSET, first["plant.x2"], first["plant.x3"])
    assert first["controller.sigma"] == pytest.approx(float(np.dot(S, seen)), abs=1e-12)
    without_offset = (X1_FACTOR * first["plant.x1"], first["plant.x2"], first["plant.x3"])
    assert abs(first["controller.sigma"] - np.dot(S, without_offset)) > 0.2  # S1 * 0.25: the offset matters


# -- a parameter bound twice (28.3) -----------------------------------------------------------------------------

def test_a_parameter_bound_twice_takes_its_last_binding_in_the_fmu_and_its_results(edited):
    ssp, fmu = edited
    md = fmpy.read_model_description(str(fmu))
    starts = {v.name: float(v.start) for v in md.modelVariables if v.name in ("plant.x1_0", "controller.K")}
    assert starts == {"plant.x1_0": X1_0, "controller.K": K}
    ours = simulate(ssp, stop_time=20 * H)
    theirs = fmpy.simulate_fmu(str(fmu), stop_time=20 * H, output_interval=H)
    assert theirs["plant.x1"][0] == X1_0
    assert _bit_for_bit(ours, theirs) == []
    first_k = fmpy.simulate_fmu(str(fmu), stop_time=20 * H, output_interval=H, start_values={"controller.K": 5.0})
    assert not np.array_equal(first_k["controller.u"], theirs["controller.u"])  # the binding K = 7 is in use


# -- the stop time of fmi2SetupExperiment (28.2) -----------------------------------------------------------------

def _steps(fmu, stop_steps, step_steps, count, name):
    """Statuses of count doSteps of step_steps system steps each, after a setupExperiment with the stop time
    stop_steps system steps, and the instance's error messages."""
    driven = Driven(fmu, name)
    try:
        driven.fmu.setupExperiment(startTime=0.0, stopTime=stop_steps * H)
        driven.fmu.enterInitializationMode()
        driven.fmu.exitInitializationMode()
        statuses = []
        for n in range(count):
            statuses.append(driven.status("doStep", n * step_steps * H, step_steps * H))
            if statuses[-1]:
                break
        return statuses, driven.errors()
    finally:
        driven.free()


def _names_both_times(message, end_steps, stop_steps):
    """'doStep ... ends at END s, after the stop time STOP s set by fmi2SetupExperiment'."""
    found = re.search(r"ends at (\S+) s, after the stop time (\S+) s", message)
    assert found, message
    return (float(found.group(1)) == pytest.approx(end_steps * H, rel=1e-12)
            and float(found.group(2)) == stop_steps * H)


@pytest.mark.parametrize("stop_steps, step_steps", [(2, 2), (6, 2), (3, 1), (6, 3)])
def test_a_step_ending_exactly_at_the_stop_time_is_allowed(edited, stop_steps, step_steps):
    """The first doStep (the normal path), then the same step again (the fast path), up to the stop time."""
    statuses, errors = _steps(edited[1], stop_steps, step_steps, stop_steps // step_steps, f"at{stop_steps}")
    assert statuses == [0] * (stop_steps // step_steps) and errors == []


@pytest.mark.parametrize("stop_steps, step_steps, refused_at", [
    (2, 3, 0),  # the first doStep, on the normal path, would end one system step past the stop time
    (5, 2, 2),  # the third, a repeated step (the fast path), would end at 6 steps: one past the stop time
    (7, 2, 3),  # the same after two repeated steps
    (3, 1, 3),  # a step of one system step starting at the stop time
])
def test_a_step_one_inner_step_past_the_stop_time_is_fmi2error_naming_both_times(edited, stop_steps, step_steps,
                                                                                 refused_at):
    statuses, errors = _steps(edited[1], stop_steps, step_steps, refused_at + 1, f"past{stop_steps}")
    assert statuses == [0] * refused_at + [FMI_ERROR]
    assert len(errors) == 1 and _names_both_times(errors[0], (refused_at + 1) * step_steps, stop_steps), errors
