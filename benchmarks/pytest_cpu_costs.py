"""A pytest plugin that records each test's CPU time (its process and the programs it waited for).

Load it with ``-p benchmarks.pytest_cpu_costs`` and set ``TEST_COSTS_DIR`` to a folder; every process
(each xdist worker) writes ``<worker>.json`` there: ``{nodeid: cpu_seconds}``, setup and teardown
included. ``python benchmarks/test_costs.py DIR [BASELINE_DIR]`` sums them per file, side by side.
CPU time, not wall time: on a shared machine the wall time says more about the neighbours than the test.
"""
import json
import os
import resource

import pytest

_costs = {}


def _cpu_seconds():
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    start = _cpu_seconds()
    yield
    _costs[item.nodeid] = _cpu_seconds() - start


def pytest_sessionfinish(session):
    folder = os.environ.get("TEST_COSTS_DIR")
    if not folder:
        return
    os.makedirs(folder, exist_ok=True)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    with open(os.path.join(folder, f"{worker}.json"), "w") as out:
        json.dump(_costs, out, indent=0)
