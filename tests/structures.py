"""One system per structure: the committed systems (ssp/systems/*.ssd) grouped by what a system FMU's code sees.

Systems whose SSDs differ only in their name, their description and their parameters' values (the currents'
numbers: slow, fast1, fast2 of one controller and family) have one structure: the same components from the
same FMUs, the same connections, the same parameters bound (names and types), the same steps. A system FMU
(auv_cosim.builder.system_fmus) runs any of them through the same code, reading those values from its
resources/system.json; so the tests build and run the system FMU of one system per structure (35 of 62), and
the values of every system are checked against the C models by tests/test_native_crosscheck.py.
scripts/check_native_system_fmus.py runs the system FMU of every system (`auv-cosim build` writes them all), per
stop.
"""
import re
from pathlib import Path

SYSTEM_FILES = Path(__file__).resolve().parent.parent / "ssp" / "systems"
_VALUES = re.compile(r'\b(value|name|description)="[^"]*"')


def _structure(ssd):
    """The SSD's text without the system's name and description and the parameters' values."""
    text = ssd.read_text(encoding="utf-8")
    head, _, body = text.partition("<ssd:Elements>")
    return _VALUES.sub("", head), re.sub(r'\bvalue="[^"]*"', "", body)


def one_system_per_structure(preferred=()):
    """One system name per structure, sorted: of each structure the one in preferred, else the first by name."""
    groups = {}
    for ssd in sorted(SYSTEM_FILES.glob("*.ssd")):
        groups.setdefault(_structure(ssd), []).append(ssd.stem)
    return sorted(next((name for name in names if name in preferred), names[0]) for names in groups.values())
