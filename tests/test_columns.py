"""Result column names: unique and unambiguous for any component and variable names, unchanged for ours.

The rule (auv_cosim.master.plan.column_name): "<component>.<variable>", the component written quoted when
its name holds a "." or a '"' (each '"' doubled); a third-party FMU's dotted variable a.b in component c and
variable b in component c.a would otherwise both be c.a.b.
"""
import csv
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description

from auv_cosim.master import simulate, simulate_to_csv
from auv_cosim.master.plan import column_name, split_column
from auv_cosim.ssp_format.reader import SspError, read_ssp
from tests.test_master import build_plain_pythonfmu, ssd

RAMP_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Ramps(Fmi2Slave):
    """Outputs a.b = k t and b = -k t at the end of each step (and k t0, -k t0 after initialisation)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.t, self.u = 1.0, 0.0, 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))  # unused: the SSD needs a connection
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("a.b", causality=Fmi2Causality.output, getter=lambda: self.k * self.t))
        self.register_variable(Real("b", causality=Fmi2Causality.output, getter=lambda: -self.k * self.t))

    def do_step(self, current_time, step_size):
        self.t = current_time + step_size
        return True
'''
GAINS = {"c": 1.0, "c.a": 10.0, 'q"x': 100.0}  # component -> k
H, STEPS = 0.01, 20
PAPER_SYSTEMS = [f"benchmark-{c}-{k}" for c in ("slow", "fast") for k in ("signdo", "ude", "sta")] + \
    [f"auv-{c}-{k}" for c in ("slow", "fast1", "fast2") for k in ("signdo", "ude", "sta")] + ["auv-fast2-mixed"]


@pytest.fixture(scope="module")
def ramps_ssp(tmp_path_factory):
    """Components c, c.a and q"x of one third-party FMU with outputs a.b and b."""
    folder = tmp_path_factory.mktemp("ramps")
    fmu = build_plain_pythonfmu(folder, "thirdparty_dotted_ramps", RAMP_SLAVE, "Ramps")
    components = [(name, "Ramps", [("u", "input"), ("a.b", "output"), ("b", "output")], [("k", "Real", k)])
                  for name, k in GAINS.items()]
    with zipfile.ZipFile(folder / "ramps.ssp", "w") as archive:
        archive.writestr("SystemStructure.ssd", ssd(components, [("c", "b", "c.a", "u")], 0.0, STEPS * H, H))
        archive.write(fmu, "resources/Ramps.fmu")
    return folder / "ramps.ssp"


EXPECTED = ["c.a.b", "c.b", '"c.a".a.b', '"c.a".b', '"q""x".a.b', '"q""x".b']


def test_columns_of_dotted_names_are_unique_and_hold_their_own_values(ramps_ssp):
    result = simulate(ramps_ssp)
    assert result.dtype.names == ("time", *EXPECTED)
    t = np.arange(STEPS + 1) * H
    for name in EXPECTED:
        component, variable = split_column(name)
        sign = 1.0 if variable == "a.b" else -1.0
        assert np.allclose(result[name], sign * GAINS[component] * t, rtol=0, atol=1e-12), name


def test_the_csv_header_reads_back_to_each_component_and_variable(ramps_ssp, tmp_path):
    out = tmp_path / "ramps.csv"
    simulate_to_csv(ramps_ssp, out)
    with open(out, newline="") as file:
        header = next(csv.reader(file))
    assert header == ["time", *EXPECTED]
    assert out.read_text().splitlines()[0] == 'time,c.a.b,c.b,"""c.a"".a.b","""c.a"".b","""q""""x"".a.b","""q""""x"".b"'
    pairs = [split_column(name) for name in header[1:]]
    assert pairs == [(c, v) for c in GAINS for v in ("a.b", "b")]
    assert all(column_name(c, v) == name for (c, v), name in zip(pairs, header[1:]))


def test_outputs_are_chosen_by_the_same_rule(ramps_ssp):
    result = simulate(ramps_ssp, outputs=['"c.a".b', "c.a.b"])
    assert result.dtype.names == ("time", '"c.a".b', "c.a.b")
    assert result['"c.a".b'][-1] == pytest.approx(-10.0 * STEPS * H) and result["c.a.b"][-1] == pytest.approx(
        STEPS * H)
    for wrong, words in (('"c.a.b', "has no closing quote"), ('"c.a"b', "must be followed by '.'"),
                         ("nodot", "is not <component>.<variable>"), ('"c.a".a', "'c.a' has no Real output 'a'")):
        with pytest.raises(SspError, match=words):
            simulate(ramps_ssp, outputs=[wrong])


@pytest.mark.parametrize("component, variable", [("c", "a.b"), ("c.a", "b"), ('q"x', 'y"z'), ('"', '.'),
                                                 ("plant", "x1"), ('a"".b', '"".c')])
def test_split_column_undoes_column_name(component, variable):
    assert split_column(column_name(component, variable)) == (component, variable)


def test_the_paper_systems_keep_their_headers(fmu_dir, tmp_path):
    """Our component names hold no "." or '"': every header stays time, then <component>.<variable>."""
    for name in PAPER_SYSTEMS:
        structure = read_ssp(fmu_dir / f"{name}.ssp")
        expected = ["time"]
        with zipfile.ZipFile(structure.path) as archive:
            for component in structure.components:
                with archive.open(component.source) as fmu:
                    description = read_model_description(fmu, validate=False)
                expected += [f"{component.name}.{v.name}" for v in description.modelVariables
                             if v.causality == "output" and v.type == "Real"]
        out = tmp_path / f"{name}.csv"
        simulate_to_csv(name, out, stop_time=structure.start_time + structure.step_size, fmus_dir=fmu_dir)
        assert out.read_text().splitlines()[0] == ",".join(expected), name
