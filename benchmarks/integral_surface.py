"""The steady heading and depth errors of the three SMCs with and without the integral sliding surface (issue 22).

Runs each auv-fast2-<smc>-fins system (and npsauv-beam-<smc>, the 6-DOF vehicle in a 0.5 m/s beam current) on
the native FMUs twice: as built (the plain surface of the committed -fins design), and with the controllers'
parameters of the same rule's design with --integral (auv_cosim.design.rule, integral=True) set on the steering
and diving components. Prints the RMS of psi - psi_r [deg] and z - z_r [mm] after 10 s, the mean
psi - psi_r over the last 20 s (the steady offset) and the rudder's total variation per second after
10 s; LQI's systems beside them. Needs `auv-cosim build`; about 10 s per system.

    python benchmarks/integral_surface.py [--stop-time 100]
"""
import argparse
import csv
import math
import subprocess
import sys
import tempfile
from pathlib import Path

from auv_cosim.design.parameter_set import parameter_groups
from auv_cosim.design.rule import plane_design
from auv_cosim.ssp.scenarios import fins_specification

SMCS = ("signdo", "ude", "sta")
SETTLED = 10.0  # s: the RMS is taken after it (as the numbers)
STEADY = 20.0  # s: the last seconds the mean offset is taken over


def integral_settings(group):
    """--set arguments: the integral design's parameters of the group for the steering and diving components."""
    settings = []
    for plane in ("steering", "diving"):
        design = plane_design(**fins_specification("fast2", plane), integral=True)
        for name, value in parameter_groups(design)[group]:
            text = ("true" if value else "false") if isinstance(value, bool) else value if isinstance(value, str) \
                else repr(float(value))
            settings += ["--set", f"{plane}.{name}={text}"]
    return settings


def _column(rows, header, suffix):
    names = [name for name in header if name.endswith(suffix)]
    return [float(row[header.index(names[0])]) for row in rows]


def measure(system, settings, stop_time, folder):
    out = Path(folder) / f"{system}-{len(settings)}.csv"
    subprocess.run(["auv-cosim", "run", system, "--native", "--stop-time", str(stop_time), "--out", str(out),
                    *settings], check=True, capture_output=True)
    with out.open() as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = list(reader)
    time = _column(rows, header, "time")
    psi_error = [a - b for a, b in zip(_column(rows, header, ".psi"), _column(rows, header, "reference.psi_r"))]
    depth = "plant.z_up" if "plant.z_up" in header else ".z"  # NpsAuv: the depth in the controllers' coordinates
    z_error = [a - b for a, b in zip(_column(rows, header, depth), _column(rows, header, "reference.z_r"))]
    rudder = _column(rows, header, "plant.delta_r_applied")
    settled = [k for k, t in enumerate(time) if t >= SETTLED]
    steady = [k for k, t in enumerate(time) if t >= time[-1] - STEADY]
    rms = lambda e: math.sqrt(sum(e[k] ** 2 for k in settled) / len(settled))
    variation = sum(abs(rudder[k] - rudder[k - 1]) for k in settled[1:]) / (time[settled[-1]] - time[settled[0]])
    return (math.degrees(rms(psi_error)), 1e3 * rms(z_error),
            math.degrees(sum(psi_error[k] for k in steady) / len(steady)), variation)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=100.0)
    args = parser.parse_args(argv)
    print("system                   surface    heading RMS [deg]  depth RMS [mm]  mean heading error, last 20 s [deg]"
          "  rudder TV [rad/s]")
    with tempfile.TemporaryDirectory() as folder:
        for group in SMCS:
            settings = integral_settings(group)
            for system in (f"auv-fast2-{group}-fins", f"npsauv-beam-{group}"):
                for label, extra in (("plain", []), ("integral", settings)):
                    heading, depth, offset, variation = measure(system, extra, args.stop_time, folder)
                    print(f"{system:24s} {label:10s} {heading:17.4f} {depth:15.2f} {offset:+12.4f} {variation:12.3f}")
        for system in ("auv-fast2-lqi-fins", "npsauv-beam-lqi"):  # the baseline whose integral removes it
            heading, depth, offset, variation = measure(system, [], args.stop_time, folder)
            print(f"{system:24s} {'LQI':10s} {heading:17.4f} {depth:15.2f} {offset:+12.4f} {variation:12.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
