"""Sums of floats in one defined order, the same on every Python: left to right from 0.0.

CPython 3.12 changed the built-in sum() of floats to Neumaier's compensated summation (its changelog:
"sum() now uses Neumaier summation"), so sum() gives other last bits on 3.12 and later than on 3.11, and
the pythonfmu models no longer matched the native C models (native/models/), which add left to right,
bit for bit. Every sum of floats on the models' run-time path (plant_fmu, controller_fmu) is this one:
0.0, then each value added in turn, as sum() adds on 3.11, so the numbers of 3.11 stay exactly as they
were and hold on every version (tests/test_python_versions.py). The FMI layer's finiteness fast path
(``isfinite(sum(inputs))``, auv_cosim.fmi.slave) keeps sum(): its running sum is the plain one on every
version, so whether it is finite does not depend on the version.
"""


def left_to_right_sum(values):
    """0.0 + values[0] + values[1] + ..., each addition rounded in turn (module docstring); values: floats."""
    total = 0.0
    for value in values:
        total += value
    return total
