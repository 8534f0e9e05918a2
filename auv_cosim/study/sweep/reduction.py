"""A sweep run's table reduced to the report's metrics (auv_cosim.study.report.run), per scope.

The report's families (auv_cosim.study.report.plan): a benchmark system (components plant and
controller; scope "states", benchmark_metrics over the last quarter) or an AUV system
(components steering and diving; one scope per plane, plane_metrics over t >= min(5 s, half
the run)). A column is "<scope>.<metric>", the metric named as in the report's metrics.csv.
"""
import math

import numpy as np

from auv_cosim.study.run_metrics import PLANES
from auv_cosim.study.run_metrics import AUV_OUTPUTS, BENCHMARK_OUTPUTS, benchmark_metrics, plane_metrics

CONTROL = ("u_rms", "u_max", "chatter_rms", "du_sign_changes_per_s", "u_variation_per_s")
BENCHMARK_METRICS = ("last_quarter_max",) + CONTROL + ("estimation_rms", "e_rms")  # benchmark_metrics' keys
PLANE_METRICS = ("tracking_rms", "tracking_iae", "tracking_max") + CONTROL + ("over_limit", "time_over_limit",
                                                                              "estimation_rms", "e_rms")
SETTLING = ("settling_max", "settling_reference")  # the diving plane's, from the table's depth reference
ESTIMATE = "estimation_rms"  # only where the controller has an estimate e_hat


def family(outputs):
    """'benchmark', 'auv' or None for a system whose Real outputs are outputs ('<component>.<variable>')."""
    if all(name in outputs for name in BENCHMARK_OUTPUTS if not name.endswith(("sigma", "e_hat"))):
        return "benchmark"
    if all(name in outputs for name in AUV_OUTPUTS if not name.endswith(("sigma", "e_hat"))):
        return "auv"
    return None


def recorded(outputs, kind):
    """The outputs a run of this family records for its metrics (those of the report the system has)."""
    wanted = BENCHMARK_OUTPUTS if kind == "benchmark" else AUV_OUTPUTS
    return tuple(name for name in wanted if name in outputs)


def available(outputs, kind, in_table, depth_varied):
    """The metric columns a system gives: its family's, less estimation without e_hat.

    The report's diving plane reads its depth steps from the scenario table: a system not in the table
    (in_table False) gives no diving metrics, and one whose depth reference is varied (depth_varied)
    no settling times.
    """
    if kind == "benchmark":
        names = [m for m in BENCHMARK_METRICS if m != ESTIMATE or "controller.e_hat" in outputs]
        return [f"states.{m}" for m in names]
    columns = []
    for plane in PLANES:
        if plane == "diving" and not in_table:
            continue
        names = [m for m in PLANE_METRICS if m != ESTIMATE or f"{plane}.e_hat" in outputs]
        if plane == "diving" and not depth_varied:
            names += SETTLING
        columns += [f"{plane}.{m}" for m in names]
    return columns


def reduce_run(kind, system, h, stop_time, outputs, columns, table):
    """{column: value} of one run's table; ValueError when an output is not finite (the run fails).

    system: the scenario-table name (the depth steps of the settling times); h the communication step.
    """
    bad = [name for name in outputs if not np.all(np.isfinite(table[name]))]
    if bad:
        raise ValueError(f"non-finite outputs: {', '.join(bad)}")
    if kind == "benchmark":
        rows = {"states": benchmark_metrics(table, h)}
    else:
        planes = {column.split(".", 1)[0] for column in columns}
        rows = {plane: plane_metrics(table, plane, system, h, stop_time) for plane in PLANES if plane in planes}
    values = {}
    for column in columns:
        scope, metric = column.split(".", 1)
        value = rows[scope].get(metric, math.nan)
        values[column] = int(value) if isinstance(value, (bool, np.bool_)) else float(value)
    return values
