"""Every component FMU declares a DefaultExperiment, and an importer given the FMU alone runs it.

The expected horizon and step come from the table of systems (auv_cosim.ssp.scenarios),
not from the FMUs: each FMU's DefaultExperiment must be that of a system it is part of,
the AUV systems' for every FMU that serves them, the benchmark's for the third-order plant.
"""
import math
from collections import defaultdict

import fmpy
import pytest

from auv_cosim.registry import fmus
from auv_cosim.ssp.scenarios import SYSTEMS

FMUS = tuple(fmus())
AUV = (0.0, 100.0, 1e-3)  # section 6 of the paper: the AUV runs [s]
BENCHMARK = (0.0, 40.0, 1e-4)  # section 3.2.4: the benchmark runs [s]
FMPY_ARGUMENTS = {"AuvSensors": {"output_interval": 0.1, "start_values": {
    f"{channel}_sample_period": 0.1 for channel in ("v", "r", "psi", "q", "theta", "z")}}}


def _experiments_of_systems():
    """{FMU name: {(start, stop, step) of every system that holds it}}."""
    experiments = defaultdict(set)
    for system in SYSTEMS.values():
        for component in system.components:
            experiments[component.fmu].add((system.start_time, system.stop_time, system.step_size))
    return experiments


@pytest.mark.parametrize("name", FMUS)
def test_default_experiment_is_that_of_the_systems_the_fmu_serves(fmu_dir, name):
    experiment = fmpy.read_model_description(str(fmu_dir / f"{name}.fmu")).defaultExperiment
    assert experiment is not None, f"{name}.fmu has no DefaultExperiment"
    declared = (float(experiment.startTime), float(experiment.stopTime), float(experiment.stepSize))
    assert declared in _experiments_of_systems()[name]
    assert declared == (BENCHMARK if name == "ThirdOrderPlant" else AUV)


@pytest.mark.parametrize("name", FMUS)
def test_fmpy_simulates_each_fmu_alone_over_its_default_experiment(fmu_dir, name):
    """fmpy.simulate_fmu(path) with no argument: from the start to the stop time, every output finite. But
    AuvSensors, which counts its latency and sample period in base steps and so refuses (fmi2Error, naming the
    step) a step other than its first: fmpy's default output interval, the DefaultExperiment's step doubled until
    there are at most 1000 rows (0.128 s for the AUV's 100 s at 1 ms), leaves a last step of 0.032 s. It gets an
    output interval that divides the horizon and sample periods of that interval (FMPY_ARGUMENTS)."""
    result = fmpy.simulate_fmu(str(fmu_dir / f"{name}.fmu"), **FMPY_ARGUMENTS.get(name, {}))
    start, stop, _ = BENCHMARK if name == "ThirdOrderPlant" else AUV
    assert result["time"][0] == start and result["time"][-1] == pytest.approx(stop, abs=1e-9)
    for column in result.dtype.names:
        assert all(math.isfinite(value) for value in result[column]), column


def test_fmpys_default_output_interval_is_refused_by_the_sensor(fmu_dir):
    with pytest.raises(Exception, match="fmi2DoStep"):
        fmpy.simulate_fmu(str(fmu_dir / "AuvSensors.fmu"), start_values=FMPY_ARGUMENTS["AuvSensors"]["start_values"])


def test_the_third_order_plant_alone_holds_its_initial_state(fmu_dir):
    """u = d = 0 when nothing drives the inputs: x1' = x2, x2' = x3, x3' = 0 (eq. 32) from the x0 the model
    description declares, over the 40 s horizon: x1 = x1_0 + x2_0 t + x3_0 t^2 / 2, x3 = x3_0."""
    result = fmpy.simulate_fmu(str(fmu_dir / "ThirdOrderPlant.fmu"), output=["x1", "x2", "x3"])
    initial = [float(v.start) for v in fmpy.read_model_description(str(fmu_dir / "ThirdOrderPlant.fmu"))
               .modelVariables if v.name in ("x1_0", "x2_0", "x3_0")]
    x1, x2, x3 = initial
    expected_x1 = x1 + x2 * result["time"] + x3 * result["time"] ** 2 / 2
    assert list(result["x1"]) == pytest.approx(list(expected_x1), abs=1e-9)
    assert set(result["x3"]) == {x3}
