"""Sum the CPU seconds recorded by ``benchmarks/pytest_cpu_costs.py`` per test file, side by side.

    TEST_COSTS_DIR=/tmp/after python -m pytest -q -n auto -p benchmarks.pytest_cpu_costs
    python benchmarks/test_costs.py /tmp/after [/tmp/before]     # per file, largest first
"""
import glob
import json
import os
import sys
from collections import defaultdict


def costs_per_file(folder):
    """{test file: (tests, CPU seconds)} from every worker's JSON in ``folder``."""
    per_file = defaultdict(lambda: [0, 0.0])
    for path in glob.glob(os.path.join(folder, "*.json")):
        with open(path) as source:
            for nodeid, seconds in json.load(source).items():
                entry = per_file[nodeid.split("::")[0]]
                entry[0] += 1
                entry[1] += seconds
    return dict(per_file)


def main(after_dir, before_dir=None):
    after = costs_per_file(after_dir)
    before = costs_per_file(before_dir) if before_dir else {}
    print(f"{'file':50s} {'tests':>5s} {'CPU s':>8s}" + (f" {'before':>8s} {'ratio':>6s}" if before else ""))
    for name, (count, seconds) in sorted(after.items(), key=lambda item: -item[1][1]):
        line = f"{name:50s} {count:5d} {seconds:8.1f}"
        if before:
            old = before.get(name, (0, 0.0))[1]
            line += f" {old:8.1f} {seconds / old:6.2f}" if old else f" {'-':>8s} {'-':>6s}"
        print(line)
    total = sum(seconds for _, seconds in after.values())
    summary = f"{'total':50s} {sum(c for c, _ in after.values()):5d} {total:8.1f}"
    if before:
        old = sum(seconds for _, seconds in before.values())
        summary += f" {old:8.1f} {total / old:6.2f}"
    print(summary)


if __name__ == "__main__":
    main(*sys.argv[1:3])
