"""The plant and controller contracts: a controller written outside the project, in one file, through the
contract alone, is built by the project's build, wired into a system of the scenario table's form and run by
the master; its numbers are the closed-form sampled loop."""
import sys
import textwrap

import numpy as np
import pytest
from scipy.linalg import expm

from auv_cosim import registry
from auv_cosim.builder.fmus import build_fmu, compile_shim
from auv_cosim.master import simulate
from auv_cosim.plant_fmu.third_order_plant import model as third_order
from auv_cosim.ssp.scenarios import Component, System
from auv_cosim.ssp.writer import write_archive
from auv_cosim.study.monolithic import simulate_monolithic

# u = -(k1 x1 + k2 x2 + k3 x3) on x - x_r places the poles of x''' = u at -1, -1.5, -2:
# (s + 1)(s + 1.5)(s + 2) = s^3 + 4.5 s^2 + 6.5 s + 3
GAINS = (3.0, 6.5, 4.5)
THROWAWAY = '''
"""A throwaway controller: u = -k . (x - x_r), written against the controller contract only."""
from auv_cosim.controller_fmu.common.controller import Controller, plane_inputs
from auv_cosim.fmi.description import FmuDescription, real_input, real_output, real_parameter
from auv_cosim.fmi.slave import ModelSlave


class StateFeedback(Controller):
    def __init__(self, gains):
        self.gains = gains

    def sample(self, inputs):
        error = [x - x_r for x, x_r in zip(inputs[0:3], inputs[3:6])]
        u = -sum(k * e for k, e in zip(self.gains, error))
        return u, error[0]

    def advance(self, h):
        pass

    def save(self):
        return []

    def restore(self, state):
        pass


FMU = FmuDescription(
    "ThrowawayFeedback", "State feedback u = -k (x - x_r), a contract test", "controller",
    tuple(real_parameter(f"k{i}", 0.0, "1", f"gain on x{i} - x_r{i}") for i in (1, 2, 3))
    + tuple(real_input(name, 0.0, "1", f"plane input {name}") for name in plane_inputs(3))
    + (real_output("u", 0.0, "1", "command"), real_output("error1", 0.0, "1", "x1 - x_r1")),
    lambda p: StateFeedback((p["k1"], p["k2"], p["k3"])))


class ThrowawayFeedback(ModelSlave):
    fmu = FMU
'''


@pytest.fixture
def throwaway(tmp_path, monkeypatch):
    """The throwaway controller as a module outside the project, added to the registry for this test only."""
    (tmp_path / "throwaway_feedback_slave.py").write_text(textwrap.dedent(THROWAWAY))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_ADDED_MODULES", [])
    registry.fmus.cache_clear()
    assert registry.add_slave_module("throwaway_feedback_slave") == ["ThrowawayFeedback"]
    yield registry.fmu("ThrowawayFeedback")
    sys.modules.pop("throwaway_feedback_slave", None)
    registry.fmus.cache_clear()


def closed_loop(h, steps, x0):
    """x_{n+1} = (Phi - Gamma K) x_n: the plant held over each step with u_n = -K x_n (Gauss-Seidel order)."""
    a, b = np.array(third_order.A), np.array(third_order.B)
    augmented = np.zeros((4, 4))
    augmented[:3, :3], augmented[:3, 3] = a * h, b * h
    e = expm(augmented)
    phi, gamma = e[:3, :3], e[:3, 3]
    step = phi - np.outer(gamma, GAINS)
    states = [np.array(x0)]
    for _ in range(steps):
        states.append(step @ states[-1])
    return np.array(states)


def test_a_throwaway_controller_runs_in_a_system(throwaway, fmu_dir, tmp_path):
    built = tmp_path / "fmus"
    built.mkdir()
    for fmu in ("ThirdOrderPlant", "OceanCurrent"):
        (built / f"{fmu}.fmu").write_bytes((fmu_dir / f"{fmu}.fmu").read_bytes())
    build_fmu("ThrowawayFeedback", built, compile_shim(tmp_path))
    system = System(
        "benchmark-none-throwaway", "benchmark", "none",
        (Component("plant", "ThirdOrderPlant"), Component("current", "OceanCurrent", (("profile_y", "none"),)),
         Component("controller", "ThrowawayFeedback", tuple((f"k{i}", k) for i, k in enumerate(GAINS, start=1)))),
        tuple(("plant", x, "controller", x) for x in ("x1", "x2", "x3"))
        + (("controller", "u", "plant", "u"), ("current", "d_y", "plant", "d")),
        0.0, 5.0, 1e-2, "Third-order benchmark (32), no disturbance, a throwaway state feedback")
    archive = write_archive(system, built)
    result = simulate(archive)
    expected = closed_loop(1e-2, 500, third_order.X0)
    states = np.column_stack([result[f"plant.x{i}"] for i in (1, 2, 3)])
    assert np.max(np.abs(states - expected)) <= 1e-12 * np.max(np.abs(expected))
    assert np.allclose(result["controller.u"], -expected @ np.array(GAINS), rtol=1e-12, atol=1e-14)
    assert np.array_equal(result["controller.error1"], result["plant.x1"])
    assert abs(states[-1]).max() < 0.2  # the poles -1, -1.5, -2 have pulled x from 1 to near 0 in 5 s
    monolithic = simulate_monolithic(archive)  # the same factory, no FMI
    differing = [name for name in result.dtype.names if not np.array_equal(monolithic[name], result[name])]
    assert not differing, differing


def test_a_controller_module_without_a_slave_is_refused(tmp_path, monkeypatch):
    (tmp_path / "no_fmu_here.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_ADDED_MODULES", [])
    with pytest.raises(ValueError, match="defines no ModelSlave class"):
        registry.add_slave_module("no_fmu_here")


def test_the_contracts_do_not_assume_sliding_mode_or_a_linear_plant():
    """The plant and controller bases and the FMI layer name no sliding surface, observer or linear map
    in their code (docstrings and comments may explain the project's own models)."""
    import ast
    import inspect

    from auv_cosim.controller_fmu.common import controller
    from auv_cosim.fmi import description, slave
    from auv_cosim.plant_fmu.common import plant

    for module in (plant, controller, description, slave):
        tree = ast.parse(inspect.getsource(module))
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                    and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
                body[0] = ast.Pass()  # drop the docstring
        code = ast.unparse(tree)
        for word in ("sigma", "sliding", "observer", "expm", "zoh", "LinearPlant"):
            assert word not in code, f"{module.__name__} mentions {word!r} in its code"


def _throwaway_gains(family, plane):
    return tuple((f"k{i}", k) for i, k in enumerate(GAINS, start=1))


@pytest.fixture
def table_with_throwaway(throwaway, monkeypatch):
    """The scenario table with one more CONTROLLERS line for the throwaway controller (default families, no
    design hook), rebuilt from scratch: what a user adding a controller to the table gets."""
    from auv_cosim.ssp import scenarios

    entry = scenarios.ControllerEntry("ThrowawayFeedback", "throwaway state feedback", _throwaway_gains)
    monkeypatch.setitem(scenarios.CONTROLLERS, "throwaway", entry)
    monkeypatch.setitem(scenarios.CONTROLLER_TITLES, "throwaway", entry.title)
    table = scenarios.SystemTable()
    monkeypatch.setattr(scenarios, "SYSTEMS", table)
    return scenarios, table


def test_a_controller_joins_the_table_with_one_line_and_gets_the_default_families_only(table_with_throwaway):
    scenarios, table = table_with_throwaway
    mine = sorted(name for name in table if name.endswith("-throwaway"))
    assert mine == sorted([f"benchmark-{c}-throwaway" for c in scenarios.BENCHMARK_CURRENTS]
                          + [f"auv-{c}-throwaway" for c in scenarios.AUV_CURRENTS])
    assert not [name for name in table if "throwaway-fins" in name or name.startswith("npsauv-") and "throwaway"
                in name]  # no design hook: no -fins or npsauv systems
    assert table.problems == {}
    assert len(table) == 62 + len(mine)  # the shipped systems are all still there


def test_a_table_controller_runs_on_the_benchmark_as_the_closed_form_says(table_with_throwaway, fmu_dir, tmp_path):
    """benchmark-slow-throwaway: x_{n+1} = (Phi - Gamma K) x_n + Gamma d_n with d_n = sin(0.2 t_n), the current held
    over each step (the OceanCurrent's value at the step's start)."""
    from dataclasses import replace

    scenarios, table = table_with_throwaway
    built = tmp_path / "fmus"
    built.mkdir()
    for fmu in ("ThirdOrderPlant", "OceanCurrent"):
        (built / f"{fmu}.fmu").write_bytes((fmu_dir / f"{fmu}.fmu").read_bytes())
    build_fmu("ThrowawayFeedback", built, compile_shim(tmp_path))
    system = replace(table["benchmark-slow-throwaway"], stop_time=0.5)
    result = simulate(write_archive(system, built))
    h, steps = system.step_size, round(system.stop_time / system.step_size)
    a, b = np.array(third_order.A), np.array(third_order.B)
    augmented = np.zeros((4, 4))
    augmented[:3, :3], augmented[:3, 3] = a * h, b * h
    e = expm(augmented)
    phi, gamma = e[:3, :3], e[:3, 3]
    x = [np.array(third_order.X0)]
    for n in range(steps):
        x.append((phi - np.outer(gamma, GAINS)) @ x[-1] + gamma * np.sin(0.2 * n * h))
    states = np.column_stack([result[f"plant.x{i}"] for i in (1, 2, 3)])
    assert np.max(np.abs(states - np.array(x))) <= 1e-10


def test_a_design_hook_naming_a_missing_group_breaks_only_its_own_systems(throwaway, monkeypatch, capsys):
    from auv_cosim import cli
    from auv_cosim.ssp import scenarios

    entry = scenarios.ControllerEntry("ThrowawayFeedback", "throwaway", _throwaway_gains, ("auv",), design="mine")
    monkeypatch.setitem(scenarios.CONTROLLERS, "throwaway", entry)
    monkeypatch.setitem(scenarios.CONTROLLER_TITLES, "throwaway", entry.title)
    table = scenarios.SystemTable()
    monkeypatch.setattr(scenarios, "SYSTEMS", table)
    broken = sorted(table.problems)
    assert broken == sorted(f"auv-{c}-throwaway-{kind}" for c in scenarios.AUV_CURRENTS
                            for kind in ("fins", "sensors"))  # a -sensors system is built from its -fins twin
    for message in table.problems.values():
        assert "design group 'mine'" in message and "python -m auv_cosim.ssp.fin_designs" in message
    with pytest.raises(scenarios.TableError, match="design group 'mine'"):
        table["auv-slow-throwaway-fins"]
    assert "auv-slow-throwaway" in table and "auv-slow-sta-fins" in table
    monkeypatch.setattr("auv_cosim.ssp.writer.SYSTEMS", table)
    assert cli.main(["list"]) in (0, None)
    out, err = capsys.readouterr()
    assert "auv-slow-throwaway " in out and "auv-slow-sta-fins" in out
    assert err.count("auv-cosim list: left out system auv-") == len(broken)
