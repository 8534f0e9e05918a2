"""fmpy's SSP runner (fmpy.ssp.simulation.simulate_ssp, fmpy 0.3.32) on our archives: how far its result is
from the master's, and why.

Measured failures of fmpy's runner, each asserted below:
- bindings ignored: it reads the SSD's ssd:ParameterBindings but never applies them (it applies only the
  parameter_set passed to simulate_ssp); a system binding z_0 = 0.5 runs from z = 0 in fmpy, exactly as the
  same system without the binding.
- String parameters: a parameter_set holding a String value fails with "Unsupported type: String" (its
  set_value handles Real, Integer, Enumeration and Boolean only), so no OceanCurrent profile or Reference
  mode can be set.
- stop time and step ignored: without arguments it runs 1 s at 0.01 s whatever the archive's
  DefaultExperiment and osp:FixedStepAlgorithm say (our diving system says 2 s at 1e-3 s): 100 rows.
- the wiring bug: fmpy.ssp.ssd.get_connections has no else branch, so every input connector without a
  connection is wired to the last source found (11 connections on benchmark-fast-sta as the writer used
  to write it, where the SSD has 5). The writer now lists only connected inputs and outputs: fmpy finds
  exactly the SSD's connections on every one of the 46 systems.
- it couples by Jacobi (every component steps on the outputs of the previous step), starts every connector
  at 0 and sets no input before fmi2ExitInitializationMode, labels each row with the start of its step
  although the values are those after it, and accumulates time (t += h), so it makes one step more than
  the grid when the sum falls short of the stop time (2001 rows for 2 s at 1e-3 s).

On a system whose bound parameters all equal the FMU defaults (here none are bound: the diving plane of the
AuvPlant, its current and reference and a UdeSmc controller, every FMU at its defaults), every output after
initialisation is 0, so the zero start costs nothing; after shifting fmpy's time column by one step its
rows equal the master's Jacobi rows 1..N to 1e-12 (measured: 2e-14, from the current's sine evaluated at
fmpy's accumulated times), while they differ from the master's default Gauss-Seidel rows by more than 1e-7
(the controller sees the plant one step late).
"""
import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, build_path, get_connections, read_ssd

from auv_cosim.master import simulate
from auv_cosim.ssp.scenarios import SYSTEMS, Component, System
from auv_cosim.ssp.writer import write_archive

STOP, STEP = 2.0, 1e-3  # s: the system's DefaultExperiment and step
STATES = ("q", "theta", "z")  # the diving plane's x1, x2, x3
OUTPUTS = ("plant.q", "plant.theta", "plant.z", "current.d_z", "diving.u")
AGREEMENT = 1e-12  # largest difference to the master's Jacobi run once the time column is shifted
COUPLING_GAP = 1e-7  # smallest largest difference to the master's Gauss-Seidel run


def diving_system(plant_parameters=()):
    """The diving plane at the FMUs' defaults: plant, current, reference and one UdeSmc controller."""
    components = (Component("plant", "AuvPlant", tuple(plant_parameters)), Component("current", "OceanCurrent"),
                  Component("reference", "Reference"), Component("diving", "UdeSmc"))
    connections = tuple(("plant", s, "diving", f"x{i}") for i, s in enumerate(STATES, 1))
    connections += tuple(("reference", f"{s}_r", "diving", f"x_r{i}") for i, s in enumerate(STATES, 1))
    connections += tuple(("reference", f"d{s}_r", "diving", f"dx_r{i}") for i, s in enumerate(STATES, 1))
    connections += (("diving", "u", "plant", "delta_s"), ("current", "d_z", "plant", "d_z"))
    return System("diving-defaults", "auv", "slow", components, connections, 0.0, STOP, STEP,
                  summary="NPS AUV II diving plane, every FMU at its defaults, UDE-SMC")


@pytest.fixture(scope="module")
def archive(fmu_dir, tmp_path_factory):
    return write_archive(diving_system(), fmu_dir, tmp_path_factory.mktemp("fmpy"))


@pytest.fixture(scope="module")
def fmpy_result(archive):
    return simulate_ssp(str(archive), stop_time=STOP, step_size=STEP)


def test_fmpy_equals_the_masters_jacobi_run_one_step_later(archive, fmpy_result):
    jacobi, gauss_seidel = simulate(archive, coupling="jacobi"), simulate(archive)
    steps = len(jacobi) - 1
    assert len(fmpy_result) == steps + 1  # one step more than the grid: its accumulated time ends below STOP
    assert np.allclose(fmpy_result["time"][:steps] + STEP, jacobi["time"][1:], rtol=0, atol=1e-12)
    for name in OUTPUTS:
        assert jacobi[name][0] == 0.0, name  # the master's row 0: fmpy's zero start is no deviation here
        assert np.max(np.abs(fmpy_result[name][:steps] - jacobi[name][1:])) <= AGREEMENT, name
    plant = max(np.max(np.abs(fmpy_result[n][:steps] - gauss_seidel[n][1:])) for n in ("plant.q", "diving.u"))
    assert plant > COUPLING_GAP
    assert np.max(np.abs(jacobi["plant.z"])) > 1e3 * AGREEMENT  # the plant moves: the agreement means something


def test_fmpy_ignores_the_bindings_of_the_archive(fmu_dir, tmp_path, fmpy_result):
    bound = write_archive(diving_system([("z_0", 0.5)]), fmu_dir, tmp_path)
    master = simulate(bound, stop_time=0.1)
    assert master["plant.z"][0] == 0.5
    ignored = simulate_ssp(str(bound), stop_time=0.1, step_size=STEP)
    assert np.array_equal(ignored["plant.z"], fmpy_result["plant.z"][:len(ignored)])  # as if nothing were bound


def test_fmpy_cannot_set_a_string_parameter(archive):
    strings = ParameterSet(parameters=[Parameter(name="current.profile_z", type="String", value="fast1")])
    with pytest.raises(Exception, match="Unsupported type: String"):
        simulate_ssp(str(archive), stop_time=0.01, step_size=STEP, parameter_set=strings)


def test_fmpy_ignores_the_archives_stop_time_and_step(archive):
    result = simulate_ssp(str(archive))
    assert len(result) == 100 and result["time"][1] == 0.01  # 1 s at 0.01 s, not 2 s at 1e-3 s


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_fmpy_wires_exactly_the_connections_of_the_ssd(fmu_dir, name):
    """With only connected inputs listed, fmpy's get_connections finds the SSD's connections and no others."""
    system = SYSTEMS[name]
    wired = get_connections(read_ssd(str(fmu_dir / f"{name}.ssp")).system)
    assert len(wired) == len(system.connections)
    assert {(build_path(a), build_path(b)) for a, b in wired} == {
        (f"{name}.{a}.{b}", f"{name}.{c}.{d}") for a, b, c, d in system.connections}
