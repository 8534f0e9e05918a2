"""Write the designs of the -fins and -sensors systems: `python -m auv_cosim.ssp.fin_designs [folder]`.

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

The -sensors systems' designs, sensors-<current>-<plane>.ssv and .txt beside them, are the same rule on
auv_cosim.ssp.scenarios.sensors_specification: the -fins specification with the controllers' 20 Hz sample
period, the AuvSensors defaults' latency and noise, and the integral sliding surface.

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
from auv_cosim.ssp.scenarios import (AUV_CURRENTS, FINS_DESIGNS, fins_design_path, fins_specification,
                                     sensors_design_path, sensors_specification)

PLANES = ("steering", "diving")


def fins_designs():
    """{(current, plane): the PlaneDesign of the -fins systems} for every AUV current and plane."""
    return {(current, plane): simulated_design(**fins_specification(current, plane))
            for current in AUV_CURRENTS for plane in PLANES}


def sensors_designs():
    """{(current, plane): the PlaneDesign of the -sensors systems} for every AUV current and plane."""
    return {(current, plane): simulated_design(**sensors_specification(current, plane))
            for current in AUV_CURRENTS for plane in PLANES}


def write_designs(directory=FINS_DESIGNS, designs=None, path=fins_design_path):
    """Write the .ssv and .txt of every design (default: fins_designs()) into directory, named by path (current,
    plane, suffix); returns the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for (current, plane), design in (designs or fins_designs()).items():
        ssv, txt = (directory / path(current, plane, suffix).name for suffix in (".ssv", ".txt"))
        paths.append(write_parameter_set(design, ssv))
        txt.write_text("\n".join(design_lines(design)) + "\n")
        paths.append(txt)
    return paths


def write_all_designs(directory=FINS_DESIGNS):
    """The -fins and the -sensors designs, written into directory; returns the paths."""
    return (write_designs(directory) + write_designs(directory, sensors_designs(), sensors_design_path))


if __name__ == "__main__":
    for written in write_all_designs(*sys.argv[1:2]):
        print(written)
    if not sys.argv[1:2]:
        sys.exit(subprocess.run([sys.executable, "-m", "auv_cosim.ssp.writer"]).returncode)
