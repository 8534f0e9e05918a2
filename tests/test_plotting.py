"""The plot of a run: its description in the scenario table and in the .ssp archive, the default layout of an
archive without one, and the figure drawn (references over signals, the fin limit, units, a PNG with ink)."""
import csv
import json
import math
import re
import warnings
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from lxml import etree

from auv_cosim.cli import main
from auv_cosim.master import simulate
from auv_cosim.master import simulate_to_csv
from auv_cosim.plotting import (UNKNOWN_UNIT, build_figure, parse_description, plot, read_layout)
from auv_cosim.ssp_format.reader import NS, SspError
from auv_cosim.ssp.scenarios import PLOTS, REFERENCE, SIGNAL, SYSTEMS, with_parameters
from auv_cosim.ssp.writer import PLOT_NAME, SSD_NAME

FIN_LIMIT_DEG = 20.0  # the NPS AUV II rudder and stern-plane travel, +-20 deg (Healey & Lienard 1993)
# One system per plant family, and the mixed one (two controller FMUs); a short run of each.
SHORT_RUNS = {"benchmark-fast-sta": 0.01, "auv-fast2-sta": 0.05, "auv-fast2-mixed": 0.05, "npsauv-beam-sta": 0.05}
FIN_PANELS = ("steering.u", "diving.u")


def _columns(description):
    return [line["column"] for panel in description["panels"] for line in panel["lines"]]


def _rewrite(source, target, replace=None, drop=()):
    """Copy the ZIP source to target with entries replaced ({name: bytes}) or dropped."""
    replace = replace or {}
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as new:
        for info in old.infolist():
            if info.filename not in drop:
                new.writestr(info.filename, replace.get(info.filename, old.read(info)))
        for name, data in replace.items():
            if name not in old.namelist():
                new.writestr(name, data)
    return target


@pytest.fixture(scope="module")
def short_runs(fmu_dir, tmp_path_factory):
    """{system: (CSV header, table of every column)} of a short run of each system of SHORT_RUNS."""
    folder = tmp_path_factory.mktemp("plot_runs")
    runs = {}
    for name, stop in SHORT_RUNS.items():
        out = folder / f"{name}.csv"
        _, _, table = simulate_to_csv(fmu_dir / f"{name}.ssp", out, stop_time=stop, fmus_dir=fmu_dir,
                                      keep=lambda names: set(names))
        with open(out, newline="") as stream:
            runs[name] = (next(csv.reader(stream)), table)
    return runs


@pytest.fixture(scope="module")
def variable_units(fmu_dir):
    """{FMU: {variable: unit}} from the built FMUs' modelDescription.xml."""
    return {path.stem: {v.name: v.unit for v in read_model_description(str(path)).modelVariables}
            for path in fmu_dir.glob("*.fmu")}


@pytest.fixture(scope="module")
def output_units(fmu_dir):
    """{FMU: {output: unit}} from the built FMUs' modelDescription.xml."""
    return {path.stem: {v.name: v.unit for v in read_model_description(str(path)).modelVariables
                        if v.causality == "output"} for path in fmu_dir.glob("*.fmu")}


@pytest.fixture(scope="module")
def auv_figure(fmu_dir, short_runs):
    table = short_runs["auv-fast2-sta"][1]
    return build_figure(table, read_layout(fmu_dir / "auv-fast2-sta.ssp"), "auv-fast2-sta")


def _lines(ax, role):
    return [line for line in ax.get_lines() if (line.get_gid() or "").startswith(f"{role}:")]


# -- the description ----------------------------------------------------------------------------------------------

def test_every_family_has_a_plot_and_a_short_run():
    assert {SYSTEMS[name].family for name in SHORT_RUNS} == set(PLOTS) == {s.family for s in SYSTEMS.values()}


@pytest.mark.parametrize("name", SHORT_RUNS)
def test_description_names_only_columns_of_the_csv(name, short_runs):
    header, _ = short_runs[name]
    columns = _columns(SYSTEMS[name].plot)
    assert columns and set(columns) <= set(header[1:]), set(columns) - set(header)
    assert header[0] == "time"


def _physical_unit(system, panel, line, units):
    """The unit of a line's column: its FMU's, or for the plane-agnostic controllers (unit "1") the unit of the
    plant input their u drives, or of the true value in the panel that their estimate follows."""
    component, output = line["column"].split(".")
    unit = units[system.component(component).fmu][output]
    if system.component(component).controller is None or unit == panel["unit"]:
        return unit
    if output == "u":
        (end, variable), = [(e, c) for s, o, e, c in system.connections if (s, o) == (component, "u")]
        return units[system.component(end).fmu][variable]
    truths = [other for other in panel["lines"] if other["role"] == REFERENCE
              and system.component(other["column"].split(".")[0]).controller is None]
    assert line["role"] == SIGNAL and truths, (system.name, line["column"])
    return _physical_unit(system, panel, truths[0], units)


def test_every_system_plots_outputs_of_its_components_in_their_units(output_units, variable_units):
    """Each line is an output of its component's FMU, in the unit of the panel (see _physical_unit)."""
    for system in SYSTEMS.values():
        for panel in system.plot["panels"]:
            for line in panel["lines"]:
                component, output = line["column"].split(".")
                assert output in output_units[system.component(component).fmu], (system.name, line["column"])
                assert _physical_unit(system, panel, line, variable_units) == panel["unit"], (system.name, line)


def test_a_panel_is_left_out_only_when_the_fmus_have_none_of_its_signals(output_units):
    for system in SYSTEMS.values():
        outputs = {f"{c.name}.{o}" for c in system.components for o in output_units[c.fmu]}
        expected = [panel.title for panel in PLOTS[system.family]
                    if any(role == SIGNAL and column in outputs for column, _, role in panel.lines)]
        assert [panel["title"] for panel in system.plot["panels"]] == expected, system.name


def test_a_reference_is_what_a_signal_of_its_panel_follows():
    for family, panels in PLOTS.items():
        for panel in panels:
            roles = [role for _, _, role in panel.lines]
            assert set(roles) <= {SIGNAL, REFERENCE} and SIGNAL in roles, (family, panel.title)
    auv = {panel.lines[-1][0]: panel.lines[0][0] for panel in PLOTS["auv"] if panel.lines[-1][2] == REFERENCE}
    assert auv == {"reference.psi_r": "plant.psi", "reference.z_r": "plant.z",
                   "plant.e_y": "steering.e_hat", "plant.e_z": "diving.e_hat"}


def test_each_sliding_variable_has_its_own_panel():
    for family, panels in PLOTS.items():
        sigmas = [[column for column, _, _ in panel.lines if column.endswith(".sigma")] for panel in panels]
        assert all(len(found) <= 1 for found in sigmas), family
        assert sum(len(found) for found in sigmas) == (1 if family == "benchmark" else 2)  # one per plane


def test_fin_limit_marks_follow_the_plants_fin_limit():
    system = SYSTEMS["auv-fast2-sta"]
    for limit in (math.radians(FIN_LIMIT_DEG), 0.25):
        described = system.plot if limit != 0.25 else with_parameters(system, {"plant": {"fin_limit": 0.25}},
                                                                      "x").plot
        fins = [p for p in described["panels"] if p["lines"][0]["column"] in FIN_PANELS]
        assert len(fins) == 2
        for panel in fins:
            assert sorted(m["value"] for m in panel["marks"]) == pytest.approx([-limit, limit], abs=1e-3)
            assert panel["scale"] == "symlog" and panel["linear_width"] == pytest.approx(limit, abs=1e-3)
            assert panel["unit"] == "rad"


# -- the archive ----------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["benchmark-slow-ude", "auv-slow-signdo", "auv-fast2-mixed"])
def test_archive_carries_the_description_and_the_plot_reads_it(name, fmu_dir):
    path = fmu_dir / f"{name}.ssp"
    with zipfile.ZipFile(path) as archive:
        stored = json.loads(archive.read(PLOT_NAME).decode("utf-8"))
        assert archive.namelist()[0] == SSD_NAME
    assert stored == json.loads(json.dumps(SYSTEMS[name].plot))
    layout = read_layout(path)
    assert [line.column for panel in layout.panels for line in panel.lines] == _columns(stored)
    assert [panel.title for panel in layout.panels] == [panel["title"] for panel in stored["panels"]]
    assert layout.title == SYSTEMS[name].description


def test_every_archive_carries_a_plot_description_the_plot_reads(fmu_dir):
    titles = {name: read_layout(fmu_dir / f"{name}.ssp").title for name in SYSTEMS}  # SspError if one is too long
    assert all(title and len(title) <= 200 for title in titles.values())
    assert titles["auv-fast2-sta-fins"].startswith("NPS AUV II planes with real fins")


def test_the_plot_follows_the_archive_not_the_table(fmu_dir, short_runs, tmp_path):
    own = {"format": 1, "panels": [{"title": "depth only", "quantity": "z", "unit": "m",
                                    "lines": [{"column": "plant.z"}, {"column": "reference.z_r",
                                                                      "role": "reference"}]}]}
    path = _rewrite(fmu_dir / "auv-fast2-sta.ssp", tmp_path / "own.ssp",
                    {PLOT_NAME: json.dumps(own).encode()})
    figure = build_figure(short_runs["auv-fast2-sta"][1], read_layout(path), "own")
    (ax,) = figure.axes
    assert ax.get_title(loc="left") == "depth only" and ax.get_ylabel() == "z [m]"
    assert [line.get_label() for line in ax.get_lines()] == ["z", "z_r"]  # the legend defaults to the output


def test_archive_without_description_plots_one_panel_per_component_and_unit(fmu_dir, output_units, tmp_path):
    path = _rewrite(fmu_dir / "auv-fast2-ude.ssp", tmp_path / "third-party.ssp", drop=(PLOT_NAME,))
    layout = read_layout(path)
    assert layout.panels is None
    table = simulate(path, stop_time=0.02, fmus_dir=fmu_dir)
    figure = build_figure(table, layout, "third party")
    fmus = {c.name: c.fmu for c in SYSTEMS["auv-fast2-ude"].components}
    joined = _connector_units(path)  # a generic controller output says the unit of what it drives
    assert joined["steering.u"] == "rad" and output_units["UdeSmc"]["u"] == "1"
    drawn = []
    for ax in figure.axes:
        columns = [line.get_gid().split(":", 1)[1] for line in _lines(ax, SIGNAL)]
        components = {column.split(".")[0] for column in columns}
        assert len(components) == 1, columns
        units = {joined.get(column) or output_units[fmus[column.split(".")[0]]][column.split(".")[1]]
                 for column in columns}
        assert len(units) == 1 and ax.get_ylabel() == f"outputs [{units.pop()}]"
        assert ax.get_title(loc="left") == f"{components.pop()} outputs"
        drawn += columns
    assert sorted(drawn) == sorted(table.dtype.names[1:])  # every output, once
    assert [ax for ax in figure.axes if ax.get_xlabel() == "time [s]"]
    assert _png_ink(plot(table, tmp_path / "third-party.png", "third party", layout)) > 0.05


def _connector_units(path):
    """{"component.output": unit} of the output connectors of the archive's SSD that give a unit."""
    with zipfile.ZipFile(path) as archive:
        ssd = etree.fromstring(archive.read(SSD_NAME))
    return {f"{c.get('name')}.{k.get('name')}": k[0].get("unit")
            for c in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)
            for k in c.iterfind("ssd:Connectors/ssd:Connector", NS) if k.get("kind") == "output" and k[0].get("unit")}


def test_archive_without_units_in_its_ssd_plots_with_the_fmus_units(fmu_dir, output_units, tmp_path):
    with zipfile.ZipFile(fmu_dir / "benchmark-fast-signdo.ssp") as archive:
        ssd = re.sub(rb' unit="[^"]*"', b"", archive.read(SSD_NAME))
    path = _rewrite(fmu_dir / "benchmark-fast-signdo.ssp", tmp_path / "bare.ssp", {SSD_NAME: ssd}, (PLOT_NAME,))
    table = simulate(path, stop_time=0.001, fmus_dir=fmu_dir)
    labels = {ax.get_ylabel() for ax in build_figure(table, read_layout(path), "bare").axes}
    fmus = {c.name: c.fmu for c in SYSTEMS["benchmark-fast-signdo"].components}
    expected = {output_units[fmus[c.split(".")[0]]][c.split(".")[1]] for c in table.dtype.names[1:]}
    assert labels == {f"outputs [{unit}]" for unit in expected} and f"outputs [{UNKNOWN_UNIT}]" not in labels


# -- the figure -----------------------------------------------------------------------------------------------------

def test_every_reference_is_drawn_above_the_signals_of_its_panel(auv_figure):
    references = 0
    for ax in auv_figure.axes:
        signals, drawn = _lines(ax, SIGNAL), _lines(ax, REFERENCE)
        assert signals, ax.get_title(loc="left")
        for reference in drawn:
            assert reference.get_zorder() > max(signal.get_zorder() for signal in signals)
            assert reference.get_linestyle() != "-" and reference.get_color() == "black"
        references += len(drawn)
    assert references == 4  # psi_r, z_r, and the true e_y, e_z under their estimates


def test_fin_limit_marked_at_20_degrees_on_both_fin_panels(auv_figure):
    fins = [ax for ax in auv_figure.axes if any(line.get_gid() == f"{SIGNAL}:{column}" for line in ax.get_lines()
                                                for column in FIN_PANELS)]
    assert len(fins) == 2
    for ax in fins:
        marks = [line for line in ax.get_lines() if line.get_gid() == "mark"]
        values = sorted(line.get_ydata()[0] for line in marks)
        assert values == pytest.approx([-math.radians(FIN_LIMIT_DEG), math.radians(FIN_LIMIT_DEG)], abs=1e-3)
        low, high = ax.get_ylim()
        assert low < values[0] and values[1] < high  # inside the axis: visible
        assert all(mark.get_zorder() > line.get_zorder() for mark in marks for line in _lines(ax, SIGNAL))
        assert ax.get_yscale() == "symlog" and "fin limit" in " ".join(t.get_text() for t in ax.get_legend().texts)


def test_a_fin_panel_draws_its_whole_range_and_marks_the_peak(auv_figure, short_runs):
    """The log axis beyond the fin limit must not hide how far the command goes: the axis ends at the largest
    |u| and a marker sits on it (before, the axis stopped at a decade and only the legend gave the peak)."""
    table = short_runs["auv-fast2-sta"][1]
    for column in FIN_PANELS:
        ax = next(ax for ax in auv_figure.axes if any(line.get_gid() == f"{SIGNAL}:{column}" for line in ax.get_lines()))
        peak = float(abs(table[column]).max())
        low, high = ax.get_ylim()
        assert -low >= peak and high >= peak and high <= 1.05 * peak
        marker = next(line for line in ax.get_lines() if line.get_gid() == f"peak:{column}")
        assert abs(marker.get_ydata()[0]) == peak


@pytest.mark.parametrize("name", ["auv-fast2-sta", "npsauv-beam-sta"])
def test_the_legends_fit_their_panels(name, fmu_dir, short_runs, tmp_path):
    """The npsauv fin panels have two commands with their peaks and the fin limit: in one row that legend is wider
    than its panel and matplotlib's constrained layout collapses (it warns and draws the panels squeezed)."""
    figure = build_figure(short_runs[name][1], read_layout(fmu_dir / f"{name}.ssp"), name)
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message="constrained_layout not applied")
        figure.savefig(tmp_path / "plot.png", dpi=50)


def test_every_axis_has_a_unit_and_the_time_axis_is_in_seconds(auv_figure):
    for ax in auv_figure.axes:
        assert re.fullmatch(r".+ \[[^\]]+\]", ax.get_ylabel()), ax.get_ylabel()
    bottom = [ax for ax in auv_figure.axes if ax.get_xlabel()]
    assert len(bottom) == 2 and {ax.get_xlabel() for ax in bottom} == {"time [s]"}


def _png_ink(path):
    """Fraction of the PNG's pixels that are not white."""
    import matplotlib.image

    pixels = matplotlib.image.imread(str(path))[..., :3]
    return float(np.mean(pixels.min(axis=-1) < 0.95))


def test_run_command_writes_a_png_with_the_signals_and_the_fin_limit(fmu_dir, tmp_path):
    png = tmp_path / "first.png"
    assert main(["run", "auv-fast2-sta", "--fmus", str(fmu_dir), "--stop-time", "2", "--plot", str(png),
                 "--out", str(tmp_path / "first.csv")]) == 0
    import matplotlib.colors
    import matplotlib.image

    pixels = matplotlib.image.imread(str(png))[..., :3]
    assert _png_ink(png) > 0.05

    def share(colour):
        return float(np.mean(np.abs(pixels - matplotlib.colors.to_rgb(colour)).max(axis=-1) < 0.08))
    assert share("tab:blue") > 0.01 and share("tab:red") > 1e-4 and share("black") > 1e-3


# -- bad descriptions ------------------------------------------------------------------------------------------------

GOOD_PANEL = {"quantity": "z", "unit": "m", "lines": [{"column": "plant.z"}]}


@pytest.mark.parametrize("description, message", [
    ({"format": 2, "panels": [GOOD_PANEL]}, "d: format = 2: this version reads format 1 only"),
    ({"format": 1, "panels": []}, "d: panels = [] is not a list of 1 to 24 entries"),
    ({"format": 1, "panels": [GOOD_PANEL], "panels_per_row": 9}, "d: panels_per_row = 9 is not a whole number "
                                                                 "from 1 to 4"),
    ({"format": 1, "panels": [{**GOOD_PANEL, "lines": [{"column": "plant.z", "role": "truth"}]}]},
     "d: panels[0].lines[0].role = 'truth' is not one of signal, reference"),
    ({"format": 1, "panels": [{**GOOD_PANEL, "lines": [{"column": "z"}]}]},
     "d: panels[0].lines[0].column = 'z' is not of the form '<component>.<output>'"),
    ({"format": 1, "panels": [{**GOOD_PANEL, "quantity": "x" * 201}]},
     ("d: panels[0].quantity = 'xxx", "x... is not a text of at most 200 characters")),
    ({"format": 1, "panels": [{**GOOD_PANEL, "scale": "symlog"}]},
     "d: panels[0].linear_width = None is not a finite number"),
    ({"format": 1, "panels": [{**GOOD_PANEL, "scale": "symlog", "linear_width": -1}]},
     "d: panels[0].linear_width = -1.0 must be > 0"),
    ({"format": 1, "panels": [{**GOOD_PANEL, "linear_width": 1}]},
     "d: panels[0].linear_width = 1 is allowed only with scale 'symlog'"),
    ({"format": 1, "panels": [{**GOOD_PANEL, "marks": [{"value": float("nan"), "label": "x"}]}]},
     "d: panels[0].marks[0].value = nan is not a finite number"),
    ({"format": 1, "panels": [{**GOOD_PANEL, "mark": []}]}, "d: panels[0] has an unknown field 'mark'"),
    ({"format": 1, "panels": [{"unit": "m", "lines": []}]}, "d: panels[0] has no 'quantity'"),
    ([1], "d: the plot description = [1] is not a JSON object"),
])
def test_a_bad_description_is_refused_naming_the_field_and_its_range(description, message):
    with pytest.raises(SspError) as error:
        parse_description(description, "d")
    parts = message if isinstance(message, tuple) else (message,)
    assert all(part in str(error.value) for part in parts) and "\n" not in str(error.value), str(error.value)


def test_run_command_refuses_a_description_of_columns_not_recorded(fmu_dir, tmp_path, capsys):
    wrong = {"format": 1, "panels": [{"quantity": "depth", "unit": "m", "lines": [{"column": "plant.depth"}]}]}
    path = _rewrite(fmu_dir / "auv-fast2-sta.ssp", tmp_path / "wrong.ssp", {PLOT_NAME: json.dumps(wrong).encode()})
    assert main(["run", str(path), "--stop-time", "0.01", "--plot", str(tmp_path / "w.png"),
                 "--out", str(tmp_path / "w.csv")]) == 2
    message = capsys.readouterr().err.strip()
    assert len(message.splitlines()) == 1
    assert ("wrong.ssp: resources/plot.json: panels[0] ('') plots 'plant.depth', which the run does not record"
            in message)
    assert not (tmp_path / "w.png").exists() and not (tmp_path / "w.csv").exists()


def test_run_command_refuses_a_plot_file_that_is_not_json(fmu_dir, tmp_path, capsys):
    path = _rewrite(fmu_dir / "auv-fast2-sta.ssp", tmp_path / "broken.ssp", {PLOT_NAME: b"{\"format\": 1,"})
    assert main(["run", str(path), "--stop-time", "0.01", "--plot", str(tmp_path / "b.png"),
                 "--out", str(tmp_path / "b.csv")]) == 2
    assert "broken.ssp: resources/plot.json is not UTF-8 JSON" in capsys.readouterr().err
