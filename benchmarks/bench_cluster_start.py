"""The CPU a local Dask cluster's start costs, its workers spawned (a fresh interpreter each) against forked from
the fork server (auv_cosim.study.sweep.engine), side by side.

    python benchmarks/bench_cluster_start.py [--clusters 3] [--workers 2]

Each way runs in a fresh process that starts --clusters local clusters one after the other (auv_cosim's Engine,
each with --workers workers, each worker running one task that imports the sweep's worker module) and stops
them. The CPU is the machine's busy time over the run (/proc/stat: user, nice, system, irq, softirq), since
the forked workers are the fork server's children, not the benchmark's: run it on an otherwise idle machine.
Linux only. Prints the CPU and wall time of each way and their ratio.
"""
import argparse
import subprocess
import sys
import time

CHILD = """
import sys
from auv_cosim.study.sweep import engine
engine.worker_start_method = lambda: sys.argv[1]
def imported(_):
    import auv_cosim.study.sweep.worker
    return 0
for _ in range(int(sys.argv[2])):
    with engine.Engine(workers=int(sys.argv[3])) as running:
        running.client.gather(running.client.map(imported, range(running.workers), pure=False))
"""


def busy_seconds():
    """The machine's busy CPU time so far [s] (/proc/stat, all cores)."""
    with open("/proc/stat") as stat:
        fields = [int(value) for value in stat.readline().split()[1:]]
    user, nice, system, _idle, _iowait, irq, softirq = fields[:7]
    return (user + nice + system + irq + softirq) / 100.0  # USER_HZ


def measure(method, clusters, workers):
    """(machine CPU [s], wall [s]) of starting and stopping clusters local clusters with workers each."""
    cpu, wall = busy_seconds(), time.perf_counter()
    subprocess.run([sys.executable, "-c", CHILD, method, str(clusters), str(workers)], check=True)
    return busy_seconds() - cpu, time.perf_counter() - wall


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clusters", type=int, default=3, help="clusters started one after the other (default 3)")
    parser.add_argument("--workers", type=int, default=2, help="workers per cluster (default 2)")
    args = parser.parse_args(argv)
    spawned = measure("spawn", args.clusters, args.workers)
    forked = measure("forkserver", args.clusters, args.workers)
    print(f"{args.clusters} clusters of {args.workers} workers, one after the other")
    print(f"{'':12s} {'CPU s':>7s} {'wall s':>7s}")
    for name, (cpu, wall) in (("spawn", spawned), ("forkserver", forked)):
        print(f"{name:12s} {cpu:7.2f} {wall:7.2f}")
    print(f"ratio forkserver/spawn: CPU {forked[0] / spawned[0]:.2f}, wall {forked[1] / spawned[1]:.2f}")


if __name__ == "__main__":
    main()
