"""Write the designs of the -fins systems: `python -m auv_cosim.ssp.fin_designs [folder]`.

One design per AUV current of the table and plane, by the one rule of auv_cosim.design.rule, from
auv_cosim.ssp.scenarios.fins_specification (the paper current scaled to a 0.175 rad peak, 20 %
uncertainty, the rule's fins, reference limits and margins). Each is written as two generated files
(default folder: auv_cosim.ssp.scenarios.FINS_DESIGNS, i.e. ssp/designs/), which the scenario table
reads so that it never designs at import:

- fins-<current>-<plane>.ssv: the parameter set with its verdict (auv_cosim.design.parameter_set.
  write_parameter_set: the designed gains to 8 significant digits, so that every machine writes the
  same bytes);
- fins-<current>-<plane>.txt: what `auv-cosim design` prints for it (auv_cosim.design.text), the
  worst-case verdict in its last line(s). A design that does not fit still gives the gains: the rule
  sets them whatever the verdict, and the systems use them.

Without a folder, the command then regenerates the committed .ssd files of every system
(`python -m auv_cosim.ssp.writer`, in a fresh interpreter: the scenario table binds the designs as they
are on disk when it is imported). Run it after a change of the rule or of the specification; the tests
compare both with what they write (tests/test_fins_systems.py, tests/test_systems.py).
"""
import subprocess
import sys
from pathlib import Path

from auv_cosim.design.parameter_set import write_parameter_set
from auv_cosim.design.simulation import simulated_design
from auv_cosim.design.text import design_lines
from auv_cosim.ssp.scenarios import AUV_CURRENTS, FINS_DESIGNS, fins_design_path, fins_specification

PLANES = ("steering", "diving")


def fins_designs():
    """{(current, plane): the PlaneDesign of the -fins systems} for every AUV current and plane."""
    return {(current, plane): simulated_design(**fins_specification(current, plane))
            for current in AUV_CURRENTS for plane in PLANES}


def write_designs(directory=FINS_DESIGNS, designs=None):
    """Write the .ssv and .txt of every design (default: fins_designs()) into directory; returns the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for (current, plane), design in (designs or fins_designs()).items():
        ssv, txt = (directory / fins_design_path(current, plane, suffix).name for suffix in (".ssv", ".txt"))
        paths.append(write_parameter_set(design, ssv))
        txt.write_text("\n".join(design_lines(design)) + "\n")
        paths.append(txt)
    return paths


if __name__ == "__main__":
    for written in write_designs(*sys.argv[1:2]):
        print(written)
    if not sys.argv[1:2]:
        sys.exit(subprocess.run([sys.executable, "-m", "auv_cosim.ssp.writer"]).returncode)
