"""Hostile system files against the reader and the extraction: bytes unpacked against the budget, and how the
time to check a system file grows with its size.

    python benchmarks/bench_archives.py [--fmus fmus] [--largest 100000]

Part 1, a campaign of hostile archives (many small FMUs, lying compressed sizes, deep XML, many connections
and duplicate connections, one .ssv bound many times), each read and extracted as a run does (read_ssp, then
every FMU extracted from a second opened archive): per archive the outcome, the most bytes either opened
archive unpacked, its budget (100 times its size on disk, at least 8 MiB, at most 1 GiB) and the time. Every
archive must stay within its budget (the script exits 1 otherwise).

Part 2, checking time against size: synthetic SSDs with 1e3 to --largest connections, components and
bindings (and duplicate connections, refused), read_ssp timed for each (the best of 3 runs), and the
exponent of time against count fitted by least squares on log-log axes: linear is about 1, quadratic 2.
"""
import argparse
import io
import math
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from auv_cosim.ssp_format import archive as archive_module
from auv_cosim.ssp_format.archive import SspError, extract_fmu, open_archive
from auv_cosim.ssp_format.reader import read_ssp

MiB = 2**20
ROOT_OPEN = ('<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription '
             'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
             'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
             'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="b">'
             '<ssd:System name="b">')
ROOT_CLOSE = "</ssd:System></ssd:SystemStructureDescription>"
INPUTS = ("x1", "x2", "x3", "x_r1", "x_r2", "x_r3", "dx_r1", "dx_r2", "dx_r3")  # of the UdeSmc FMU
CONNECTORS = "".join(f'<ssd:Connector name="{x}" kind="input"/>' for x in INPUTS) + \
    '<ssd:Connector name="u" kind="output"/>'


class BudgetRecorder:
    """Records every ExtractionBudget made while active (budget_of is wrapped), to report the bytes unpacked."""

    def __init__(self):
        self.budgets = []
        self.original = archive_module.budget_of

    def __enter__(self):
        def recording(archive, label):
            budget = self.original(archive, label)
            if all(budget is not seen for seen in self.budgets):
                self.budgets.append(budget)
            return budget
        archive_module.budget_of = recording
        return self

    def __exit__(self, *exc):
        archive_module.budget_of = self.original
        return False


def ssd_archive(path, body, fmu, extra=()):
    """An .ssp of the SSD ROOT_OPEN + body + ROOT_CLOSE, the FMU file fmu as resources/F.fmu and extra entries."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as ssp:
        ssp.writestr("SystemStructure.ssd", ROOT_OPEN + body + ROOT_CLOSE)
        ssp.write(fmu, "resources/F.fmu")
        for name, data in extra:
            ssp.writestr(name, data)
    return path


def components(count, connectors=""):
    inside = f"<ssd:Connectors>{connectors}</ssd:Connectors>" if connectors else ""
    return "".join(f'<ssd:Component name="c{i}" source="resources/F.fmu">{inside}</ssd:Component>'
                   for i in range(count))


def chained(connections):
    """Elements and connections: ceil(connections / 9) UdeSmc components, each driving the next one's 9 inputs."""
    count = connections // len(INPUTS) + 2
    wires = [f'<ssd:Connection startElement="c{k // len(INPUTS)}" startConnector="u" '
             f'endElement="c{k // len(INPUTS) + 1}" endConnector="{INPUTS[k % len(INPUTS)]}"/>'
             for k in range(connections)]
    return f"<ssd:Elements>{components(count, CONNECTORS)}</ssd:Elements><ssd:Connections>{''.join(wires)}" \
           "</ssd:Connections>"


def duplicated(connections):
    """connections connections all into c1.x1."""
    wires = '<ssd:Connection startElement="c0" startConnector="u" endElement="c1" endConnector="x1"/>' * connections
    return f"<ssd:Elements>{components(2, CONNECTORS)}</ssd:Elements><ssd:Connections>{wires}</ssd:Connections>"


def bound(bindings):
    """One component binding resources/p.ssv bindings times."""
    binding = '<ssd:ParameterBinding source="resources/p.ssv"/>' * bindings
    return (f'<ssd:Elements><ssd:Component name="c0" source="resources/F.fmu"><ssd:Connectors>{CONNECTORS}'
            f'</ssd:Connectors><ssd:ParameterBindings>{binding}</ssd:ParameterBindings></ssd:Component>'
            '</ssd:Elements>')


def ssv(values):
    parameters = "".join(f'<ssv:Parameter name="K"><ssv:Real value="{i}.5"/></ssv:Parameter>' for i in range(values))
    return ('<?xml version="1.0" encoding="UTF-8"?><ssv:ParameterSet '
            'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">'
            f'<ssv:Parameters>{parameters}</ssv:Parameters></ssv:ParameterSet>')


def zeros(archive, name, size):
    with archive.open(name, "w") as out:
        for _ in range(size // MiB):
            out.write(bytes(MiB))
        out.write(bytes(size % MiB))


def small_fmu(real_fmu, payload):
    """An FMU of a few KiB (the real FMU's description, a placeholder binary) unpacking to payload more bytes."""
    with zipfile.ZipFile(real_fmu) as real:
        description = real.read("modelDescription.xml")
    data = io.BytesIO()
    with zipfile.ZipFile(data, "w", zipfile.ZIP_DEFLATED) as fmu:
        fmu.writestr("modelDescription.xml", description)
        fmu.writestr("binaries/linux64/UdeSmc.so", b"placeholder")
        zeros(fmu, "resources/zeros.bin", payload)
    return data.getvalue()


def many_small_fmus(path, real_fmu, count=40):
    fmu = small_fmu(real_fmu, 7 * MiB)
    body = "<ssd:Elements>" + "".join(f'<ssd:Component name="c{i}" source="resources/F{i}.fmu"/>'
                                      for i in range(count)) + "</ssd:Elements>"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as ssp:
        ssp.writestr("SystemStructure.ssd", ROOT_OPEN + body + ROOT_CLOSE)
        for i in range(count):
            ssp.writestr(f"resources/F{i}.fmu", fmu)
    return path


def lying_fmu(real_fmu, payload):
    """real_fmu with payload zeros whose central directory declares payload / 80 packed bytes, and stored zeros
    after them for zipfile to read past the real data."""
    data = io.BytesIO(Path(real_fmu).read_bytes())
    with zipfile.ZipFile(data, "a", zipfile.ZIP_DEFLATED) as fmu:
        zeros(fmu, "resources/zeros.bin", payload)
        fmu.writestr(zipfile.ZipInfo("resources/pad.bin"), bytes(payload // 60))
    raw = bytearray(data.getvalue())
    start = int.from_bytes(raw[-6:-2], "little")
    while raw[start + 46:start + 46 + int.from_bytes(raw[start + 28:start + 30], "little")] != b"resources/zeros.bin":
        start += 46 + sum(int.from_bytes(raw[start + k:start + k + 2], "little") for k in (28, 30, 32))
    raw[start + 20:start + 24] = (payload // 80).to_bytes(4, "little")
    return bytes(raw)


def run_like_the_master(path):
    """(outcome, most bytes unpacked by one opened archive, its budget, seconds): read_ssp, then every FMU
    extracted from a second opened archive."""
    began = time.perf_counter()
    with BudgetRecorder() as recorder, tempfile.TemporaryDirectory() as folder:
        try:
            structure = read_ssp(path)
            with open_archive(path, path.name) as archive:
                for i, source in enumerate(dict.fromkeys(c.source for c in structure.components)):
                    extract_fmu(archive, source, Path(folder) / f"fmu{i}", path.name)
            outcome = "read and extracted"
        except SspError as error:
            outcome = f"refused: {str(error)[:110]}"
    worst = max(recorder.budgets, key=lambda b: b.used / b.limit) if recorder.budgets else None
    return outcome, (worst.used if worst else 0), (worst.limit if worst else 0), time.perf_counter() - began


def campaign(fmus, folder):
    real = Path(fmus) / "UdeSmc.fmu"
    lying = folder / "lying.ssp"
    with zipfile.ZipFile(lying, "w", zipfile.ZIP_DEFLATED) as ssp:
        ssp.writestr("SystemStructure.ssd", f"{ROOT_OPEN}<ssd:Elements>{components(1)}</ssd:Elements>{ROOT_CLOSE}")
        ssp.writestr("resources/F.fmu", lying_fmu(real, 300 * MiB))
    deep = "<ssd:Annotations><ssc:Annotation type='x'>" + "<a>" * 5000 + "</a>" * 5000 + \
           "</ssc:Annotation></ssd:Annotations>"
    return [
        ("40 small FMUs of 7 MiB each", many_small_fmus(folder / "small.ssp", real)),
        ("300 MiB declaring 3.75 MiB packed", lying),
        ("XML nested 5000 deep", ssd_archive(folder / "deep.ssp", "<ssd:Elements>" + components(1)
                                             + "</ssd:Elements>" + deep, real)),
        ("100000 connections", ssd_archive(folder / "connections.ssp", chained(100_000), real)),
        ("100000 duplicate connections", ssd_archive(folder / "duplicates.ssp", duplicated(100_000), real)),
        ("one .ssv of 1000 values bound 200 times", ssd_archive(folder / "bound.ssp", bound(200), real,
                                                                [("resources/p.ssv", ssv(1000))])),
    ]


def timed(path, repeats=3):
    best = math.inf
    for _ in range(repeats):
        began = time.perf_counter()
        try:
            read_ssp(path)
        except SspError:
            pass
        best = min(best, time.perf_counter() - began)
    return best


def exponent(counts, seconds):
    """Least-squares slope of log(seconds) against log(counts)."""
    x = [math.log(c) for c in counts]
    y = [math.log(s) for s in seconds]
    mx, my = sum(x) / len(x), sum(y) / len(y)
    return sum((a - mx) * (b - my) for a, b in zip(x, y)) / sum((a - mx) ** 2 for a in x)


def scaling(fmus, folder, largest):
    real = Path(fmus) / "UdeSmc.fmu"
    counts = [c for c in (1_000, 3_000, 10_000, 30_000, 100_000, 300_000) if c <= largest]
    shapes = {"connections": lambda n: (chained(n), ()),
              "duplicate connections": lambda n: (duplicated(n), ()),
              "components": lambda n: ("<ssd:Elements>" + components(n) + "</ssd:Elements>", ()),
              "bindings": lambda n: (bound(n), [("resources/p.ssv", ssv(1))])}
    print(f"\n{'elements':24s} " + " ".join(f"{c:>9d}" for c in counts) + "   exponent")
    for shape, make in shapes.items():
        seconds = []
        for count in counts:
            body, extra = make(count)
            seconds.append(timed(ssd_archive(folder / f"{shape}-{count}.ssp".replace(" ", "-"), body, real, extra)))
        print(f"{shape:24s} " + " ".join(f"{s:8.3f}s" for s in seconds) + f"   {exponent(counts, seconds):8.2f}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", default="fmus", help="folder with the built FMUs (auv-cosim build)")
    parser.add_argument("--largest", type=int, default=100_000, help="largest element count timed")
    args = parser.parse_args(argv)
    within = True
    with tempfile.TemporaryDirectory(prefix="bench_archives_") as temp:
        folder = Path(temp)
        print(f"{'hostile archive':42s} {'on disk':>9s} {'unpacked':>9s} {'budget':>9s} {'time':>7s}  outcome")
        for name, path in campaign(args.fmus, folder):
            outcome, used, limit, seconds = run_like_the_master(path)
            within &= used <= limit
            print(f"{name:42s} {path.stat().st_size / MiB:8.2f}M {used / MiB:8.2f}M {limit / MiB:8.1f}M "
                  f"{seconds:6.2f}s  {outcome}")
        scaling(args.fmus, folder, args.largest)
    print("\nevery archive within its budget" if within else "\nAN ARCHIVE PASSED ITS BUDGET")
    return 0 if within else 1


if __name__ == "__main__":
    sys.exit(main())
