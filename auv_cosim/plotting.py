"""The plot of one run, drawn from a plot description (matplotlib; design-time only).

Which signals a plot shows is data. Each system of the table carries its description in its .ssp
archive as resources/plot.json (format: auv_cosim.ssp.writer; written from System.plot of
auv_cosim.ssp.scenarios); read_layout reads and checks it. An archive without one (a third-party
system) gets the default layout: one panel per component and unit of the recorded outputs, the units
taken from the SSD's connectors; when that makes more than MAX_PANELS panels, the first component's
outputs only, and the figure's title says so (the CSV always has every output).

Drawing: signals in colour, each reference black dashed on top of them, marks (e.g. the fin limit)
red dash-dotted on top of both; every y axis reads "<quantity> [<unit>]", the time axis "time [s]";
a symlog axis says so in its panel's title; legends sit above their axes, off the data.
"""
import json
import math
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

from auv_cosim.ssp_format.archive import SspError, checked_entries, fmu_model_description, open_archive, read_xml
from auv_cosim.ssp_format.reader import NS, SSD_NAME
from auv_cosim.ssp.scenarios import PLOT_FORMAT, REFERENCE, SIGNAL
from auv_cosim.ssp.writer import PLOT_NAME

MAX_PLOT_BYTES = 2**20  # largest plot.json read [bytes]
MAX_PANELS = 24  # panels of one figure
MAX_LINES = 12  # lines of one panel; also the marks of one panel
MAX_PER_ROW = 4  # panels per row
MAX_TEXT = 200  # characters of a title, quantity, unit, legend or label
ROLES = (SIGNAL, REFERENCE)
SCALES = ("linear", "symlog")
UNKNOWN_UNIT = "unit not given"  # the unit of a default panel whose outputs the SSD gives no unit
SIGNAL_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
                  "tab:cyan", "tab:gray")  # no black (references) and no red (marks)
REFERENCE_DASHES = ((0, (4, 3)), (0, (1, 2)), (0, (4, 2, 1, 2)))
SIGNAL_Z, REFERENCE_Z, MARK_Z = 2, 3, 4  # drawing order: signals, then references, then marks on top
PANEL_WIDTH, PANEL_HEIGHT, HEADER = 6.4, 2.45, 0.8  # figure size per panel and for the title [in]
DPI = 100  # [dots per inch]
LEGEND_COLUMNS = 4  # legend entries per row, above each panel under its title
LEGEND_ROW = 13  # height of one legend row above a panel [points]
LEGEND_WIDTH, LEGEND_ENTRY_EXTRA = 88, 8  # characters of a legend row a panel holds; per entry, its line and gap
_UNREADABLE = (zipfile.BadZipFile, zlib.error, EOFError, OSError)


@dataclass(frozen=True)
class Line:
    """One curve of a panel."""

    column: str  # recorded "<component>.<output>"
    legend: str  # its entry in the panel's legend
    role: str  # one of ROLES: a reference is what the signals of its panel should follow


@dataclass(frozen=True)
class Mark:
    """A horizontal line across a panel, e.g. a limit."""

    value: float  # where [the panel's unit], finite
    label: str  # its entry in the panel's legend


@dataclass(frozen=True)
class Panel:
    """One axes of the figure (the fields of a panel of the description, see auv_cosim.ssp.writer)."""

    title: str  # above the axes, left
    quantity: str  # the y axis reads "<quantity> [<unit>]"
    unit: str  # of every line and mark
    lines: tuple  # (Line, ...), 1 to MAX_LINES
    marks: tuple = ()  # (Mark, ...), 0 to MAX_LINES
    scale: str = "linear"  # one of SCALES
    linear_width: float | None = None  # symlog: linear within +-linear_width [the panel's unit]

    @property
    def ylabel(self):
        return f"{self.quantity} [{self.unit}]"


@dataclass(frozen=True)
class Layout:
    """What a figure shows: the panels of a description, or (panels None) the default made from the recorded
    names and units, {column: unit} of the SSD's Real outputs. origin names the source in messages."""

    origin: str
    title: str = ""
    per_row: int = 2
    panels: tuple | None = None
    units: dict | None = None

    def panels_for(self, names):
        """(panels, note) of a run recording names: the description's, each of its columns checked against
        names, or the default layout; note says what the default leaves out ("" when nothing)."""
        if self.panels is None:
            return default_panels(names, self.units or {})
        recorded = set(names)
        for index, panel in enumerate(self.panels):
            for line in panel.lines:
                if line.column not in recorded:
                    raise SspError(f"{self.origin}: panels[{index}] ({panel.title!r}) plots {line.column!r}, which "
                                   f"the run does not record (recorded: {', '.join(names)})")
        return self.panels, ""

    def columns_for(self, names):
        """The columns the figure draws, of the recorded names: what a run keeps in memory for it."""
        panels, _ = self.panels_for(names)
        return {line.column for panel in panels for line in panel.lines}


# -- reading a description ------------------------------------------------------------------------------------

def read_layout(path):
    """The Layout of the .ssp archive at path: its resources/plot.json, else the default from its SSD's units."""
    path = Path(path)
    label = path.name
    if not path.is_file():
        raise SspError(f"{path}: no such file")
    with open_archive(path, label) as archive:
        checked_entries(archive, label)
        names = archive.namelist()
        if PLOT_NAME in names:
            return parse_description(_read_json(archive, label), f"{label}: {PLOT_NAME}")
        units = _output_units(read_xml(archive, SSD_NAME, label), archive, label) if SSD_NAME in names else {}
        return Layout(f"{label}: default layout", units=units)


def _read_json(archive, label):
    what = f"{label}: {PLOT_NAME}"
    info = archive.getinfo(PLOT_NAME)
    if info.file_size > MAX_PLOT_BYTES:
        raise SspError(f"{what} is {info.file_size} bytes, more than the {MAX_PLOT_BYTES} allowed")
    try:
        return json.loads(archive.read(info).decode("utf-8"))
    except _UNREADABLE as error:
        raise SspError(f"{what} cannot be read: {error}") from None
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise SspError(f"{what} is not UTF-8 JSON: {' '.join(str(error).split())}") from None


def _output_units(ssd, archive, label):
    """{"<component>.<output>": unit} of every Real output: the unit its SSD connector gives (the unit of
    what it is joined to, for a generic controller connector), else the unit its FMU declares."""
    units, declared = {}, {}
    for component in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        name, source = component.get("name"), component.get("source", "")
        if source not in declared and source in archive.namelist():
            variables = fmu_model_description(archive, source, label).modelVariables
            declared[source] = {v.name: v.unit for v in variables if v.causality == "output" and v.type == "Real"}
        for output, unit in declared.get(source, {}).items():
            if unit:
                units[f"{name}.{output}"] = unit
        for connector in component.iterfind("ssd:Connectors/ssd:Connector", NS):
            real = connector.find("ssc:Real", NS)
            if connector.get("kind") == "output" and real is not None and real.get("unit"):
                units[f"{name}.{connector.get('name')}"] = real.get("unit")
    return units


def parse_description(data, origin):
    """The Layout of a plot description (the decoded JSON; format in auv_cosim.ssp.writer); SspError naming
    origin (e.g. "x.ssp: resources/plot.json"), the first field out of its range, its value and the range."""
    fields = _fields(data, origin, "", required=("format", "panels"), optional=("title", "panels_per_row"))
    if fields["format"] != PLOT_FORMAT or isinstance(fields["format"], bool):
        raise SspError(f"{origin}: format = {_short(fields['format'])}: this version reads format {PLOT_FORMAT} only")
    panels = _items(fields, "panels", 1, MAX_PANELS, origin, "")
    return Layout(origin, _text(fields, "title", origin, "", ""),
                  _whole(fields, "panels_per_row", 1, MAX_PER_ROW, origin, "", 2),
                  tuple(_panel(panel, origin, f"panels[{i}]") for i, panel in enumerate(panels)))


def _panel(data, origin, path):
    fields = _fields(data, origin, path, required=("quantity", "unit", "lines"),
                     optional=("title", "scale", "linear_width", "marks"))
    scale = _text(fields, "scale", origin, path, "linear")
    if scale not in SCALES:
        raise SspError(f"{origin}: {_field(path, 'scale')} = {scale!r} is not one of {', '.join(SCALES)}")
    width = None
    if scale == "symlog":
        width = _number(fields, "linear_width", origin, path)
        if width <= 0.0:
            raise SspError(f"{origin}: {_field(path, 'linear_width')} = {width!r} must be > 0")
    elif "linear_width" in fields:
        raise SspError(f"{origin}: {_field(path, 'linear_width')} = {_short(fields['linear_width'])} is allowed "
                       "only with scale 'symlog'")
    lines = _items(fields, "lines", 1, MAX_LINES, origin, path)
    marks = _items(fields, "marks", 0, MAX_LINES, origin, path, [])
    return Panel(_text(fields, "title", origin, path, ""), _text(fields, "quantity", origin, path),
                 _text(fields, "unit", origin, path),
                 tuple(_line(line, origin, f"{path}.lines[{i}]") for i, line in enumerate(lines)),
                 tuple(_mark(mark, origin, f"{path}.marks[{i}]") for i, mark in enumerate(marks)), scale, width)


def _line(data, origin, path):
    fields = _fields(data, origin, path, required=("column",), optional=("legend", "role"))
    column = _text(fields, "column", origin, path)
    component, _, output = column.partition(".")
    if not component or not output:
        raise SspError(f"{origin}: {_field(path, 'column')} = {column!r} is not of the form '<component>.<output>'")
    role = _text(fields, "role", origin, path, SIGNAL)
    if role not in ROLES:
        raise SspError(f"{origin}: {_field(path, 'role')} = {role!r} is not one of {', '.join(ROLES)}")
    return Line(column, _text(fields, "legend", origin, path, output), role)


def _mark(data, origin, path):
    fields = _fields(data, origin, path, required=("value", "label"))
    return Mark(_number(fields, "value", origin, path), _text(fields, "label", origin, path))


def _field(path, name):
    """The JSON path of field name of the object at path ("" for the top level)."""
    return f"{path}.{name}" if path else name


def _fields(data, origin, path, required, optional=()):
    """data, a JSON object with every required field and no field outside required + optional."""
    where = path or "the plot description"
    if not isinstance(data, dict):
        raise SspError(f"{origin}: {where} = {_short(data)} is not a JSON object")
    missing = [name for name in required if name not in data]
    if missing:
        raise SspError(f"{origin}: {where} has no {missing[0]!r} (required: {', '.join(required)})")
    unknown = [name for name in data if name not in required + optional]
    if unknown:
        raise SspError(f"{origin}: {where} has an unknown field {_short(unknown[0])} "
                       f"(fields: {', '.join(required + optional)})")
    return data


def _text(fields, name, origin, path, default=None):
    value = fields.get(name, default)
    if not isinstance(value, str) or len(value) > MAX_TEXT:
        raise SspError(f"{origin}: {_field(path, name)} = {_short(value)} is not a text of at most {MAX_TEXT} "
                       "characters")
    return value


def _number(fields, name, origin, path):
    value = fields.get(name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SspError(f"{origin}: {_field(path, name)} = {_short(value)} is not a finite number")
    return float(value)


def _whole(fields, name, low, high, origin, path, default):
    value = fields.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise SspError(f"{origin}: {_field(path, name)} = {_short(value)} is not a whole number from {low} to {high}")
    return value


def _items(fields, name, low, high, origin, path, default=None):
    value = fields.get(name, default)
    if not isinstance(value, list) or not low <= len(value) <= high:
        raise SspError(f"{origin}: {_field(path, name)} = {_short(value)} is not a list of {low} to {high} entries")
    return value


def _short(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# -- the default layout ---------------------------------------------------------------------------------------

def default_panels(names, units):
    """(panels, note): one panel per component and unit of the recorded names (at most MAX_LINES lines each;
    more go to further panels), or the first component's only when that makes more than MAX_PANELS."""
    groups = {}
    for name in names:
        groups.setdefault((name.partition(".")[0], units.get(name, UNKNOWN_UNIT)), []).append(name)
    panels = [panel for (component, unit), group in groups.items() for panel in _default_group(component, unit, group)]
    total = len(panels)
    if total <= MAX_PANELS:
        return tuple(panels), ""
    first = names[0].partition(".")[0]
    shown = [panel for panel in panels if panel.lines[0].column.partition(".")[0] == first][:MAX_PANELS]
    return tuple(shown), (f"default layout: {len(shown)} of the {total} panels of the outputs ({first}'s); "
                          "the CSV has every output")


def _default_group(component, unit, columns):
    """The panels of one component's outputs in one unit, MAX_LINES lines each."""
    chunks = [columns[start:start + MAX_LINES] for start in range(0, len(columns), MAX_LINES)]
    return [Panel(f"{component} outputs" + (f" ({k + 1}/{len(chunks)})" if len(chunks) > 1 else ""), "outputs",
                  unit, tuple(Line(column, column.partition(".")[2], SIGNAL) for column in chunk))
            for k, chunk in enumerate(chunks)]


# -- drawing ---------------------------------------------------------------------------------------------------

def build_figure(table, layout, title):
    """The matplotlib Figure of a run: table is the recorded structured array ("time", then the columns)."""
    from matplotlib.figure import Figure

    panels, note = layout.panels_for(list(table.dtype.names[1:]))
    per_row = min(layout.per_row, len(panels))
    rows = -(-len(panels) // per_row)
    figure = Figure(figsize=(PANEL_WIDTH * per_row, PANEL_HEIGHT * rows + HEADER), layout="constrained")
    axes = figure.subplots(rows, per_row, squeeze=False, sharex=True)
    for ax, panel in zip(axes.flat, panels):
        _draw_panel(ax, table, panel)
    _label_time(axes, len(panels))
    figure.suptitle("\n".join(_plain(text) for text in (title, layout.title, note) if text), fontsize="medium")
    return figure


def _draw_panel(ax, table, panel):
    time = table["time"]
    colours = iter(SIGNAL_COLOURS * (1 + len(panel.lines) // len(SIGNAL_COLOURS)))
    dashes = iter(REFERENCE_DASHES * (1 + len(panel.lines) // len(REFERENCE_DASHES)))
    for line in panel.lines:
        if line.role == REFERENCE:
            style = dict(color="black", linestyle=next(dashes), linewidth=1.2, zorder=REFERENCE_Z)
        else:
            style = dict(color=next(colours), linewidth=1.6, zorder=SIGNAL_Z)
        values = table[line.column]
        legend = line.legend
        if panel.scale == "symlog":  # a log axis makes the largest value hard to read: the legend gives it
            legend += f", max |{line.legend}| = {float(abs(values).max()):.3g} {panel.unit}"
        ax.plot(time, values, label=_plain(legend), gid=f"{line.role}:{line.column}", **style)
    if panel.scale == "symlog":
        _mark_peaks(ax, table, panel)
    labelled = set()
    for mark in panel.marks:
        ax.axhline(mark.value, color="tab:red", linestyle="-.", linewidth=1.3, zorder=MARK_Z, gid="mark",
                   label="_nolegend_" if mark.label in labelled else _plain(mark.label))
        labelled.add(mark.label)
    title = panel.title
    if panel.scale == "symlog":
        _symlog(ax, panel.linear_width)
        title += f"  (y: linear within \u00b1{panel.linear_width:g} {panel.unit}, log beyond)"
    labels = [text for text in ax.get_legend_handles_labels()[1]]
    columns = _legend_columns(labels)
    rows = -(-len(labels) // columns)
    ax.set_title(_plain(title), loc="left", fontsize="medium", pad=4 + LEGEND_ROW * rows)
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncols=columns, fontsize="small",
              frameon=False, borderaxespad=0.1, handlelength=2.5)
    ax.set_ylabel(_plain(panel.ylabel))
    ax.grid(True, alpha=0.3)


def _legend_columns(labels):
    """Legend entries per row: up to LEGEND_COLUMNS, fewer where a row of them would be wider than its panel (a
    wider legend collapses the figure's constrained layout)."""
    columns = max(1, min(LEGEND_COLUMNS, len(labels)))
    while columns > 1 and sum(sorted(map(len, labels))[-columns:]) + LEGEND_ENTRY_EXTRA * columns > LEGEND_WIDTH:
        columns -= 1
    return columns


def _mark_peaks(ax, table, panel):
    """A triangle on the largest |value| of each signal of a symlog panel, where a log axis makes a peak hard
    to read (the legend gives its value, the axis ends at it: _symlog)."""
    for line in panel.lines:
        if line.role == SIGNAL:
            values = table[line.column]
            at = int(abs(values).argmax())
            ax.plot(table["time"][at], values[at], marker="v" if values[at] > 0 else "^", color="black",
                    markersize=6, linestyle="none", zorder=MARK_Z, gid=f"peak:{line.column}", label="_nolegend_")


def _symlog(ax, width):
    """A symlog y axis, linear within +-width, ticked at 0, +-width, the powers of ten beyond it and the
    largest |value| drawn, where the axis ends (so that the whole range shows and is labelled)."""
    from matplotlib.ticker import FixedLocator, NullLocator

    ax.set_yscale("symlog", linthresh=width)
    top = max([abs(value) for line in ax.get_lines() if (line.get_gid() or "").startswith((f"{SIGNAL}:", f"{REFERENCE}:"))
               for value in (min(line.get_ydata()), max(line.get_ydata()))] + [width])
    decades = [10.0 ** k for k in range(math.floor(math.log10(width)) + 1, math.ceil(math.log10(top)) + 1)
               if 3.0 * width < 10.0 ** k < top / 3.0]  # none closer than a factor 3 to the ends: labels would touch
    ticks = [width] + decades + ([float(f"{top:.3g}")] if top > 2.0 * width else [])
    ax.set_ylim(-top * 1.02, top * 1.02)  # symmetric: the fin limits sit alike on both sides
    ax.yaxis.set_major_locator(FixedLocator([-t for t in reversed(ticks)] + [0.0] + ticks))
    ax.yaxis.set_major_formatter("{x:g}")
    ax.yaxis.set_minor_locator(NullLocator())


def _label_time(axes, count):
    """"time [s]" and tick labels under the lowest panel of each column; the empty places removed."""
    rows, per_row = axes.shape
    for index in range(count, rows * per_row):
        axes.flat[index].remove()
    for column in range(per_row):
        bottom = axes[(count - 1 - column) // per_row][column] if column < count else None
        if bottom is not None:
            bottom.xaxis.set_tick_params(labelbottom=True)
            bottom.set_xlabel("time [s]")


def _plain(text):
    """text shown as written: a '$' would start matplotlib's math mode."""
    return text.replace("$", r"\$")


def check_plot_path(path):
    """Refuse (SspError, before a run) a plot path whose suffix names no format matplotlib writes."""
    from matplotlib.figure import Figure

    formats = Figure().canvas.get_supported_filetypes()
    suffix = Path(path).suffix.lower().removeprefix(".")
    if suffix not in formats:
        raise SspError(f"plot {path}: {f'.{suffix} is not a format matplotlib writes' if suffix else 'the name has no suffix'}; "
                       f"end the name in one of {', '.join('.' + name for name in sorted(formats))}")


def plot(table, path, title, layout=None):
    """Write the PNG of a run at path (see build_figure); layout: read_layout of its archive (default: the
    default layout without units)."""
    figure = build_figure(table, layout or Layout("default layout"), title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI)
    return path
