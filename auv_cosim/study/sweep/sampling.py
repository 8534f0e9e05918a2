"""The runs of a sweep: which values each run gets, and its seed, fixed by its index alone.

Seeds (numpy SeedSequence, docs/design/sweeps-on-dask.md section 4.2): run i draws from
its own stream, the child SeedSequence(root, spawn_key=(i,)) (the i-th child that
SeedSequence(root).spawn(n) gives, for any n >= i + 1); its seed, the value a `seed`
distribution passes to an FMU, is that child's first 32-bit word mapped into [1, 2^31 - 1]
(a positive C int: 0 means "no seed" to the plants). So a run's values depend on the root
seed and its index only, never on the worker count, the chunk size, the completion order
or the number of runs.

Sampling:
    factorial  every combination of the grid and choice values (in --vary order, the last one
               fastest), each repeated `runs` times; uniform, normal and seed distributions draw
               per run. Run index = combination index * runs + repetition.
    random     `runs` runs, every parameter drawn (grid and choice: one of their values, uniformly).
"""
import itertools
from dataclasses import dataclass

import numpy as np

SAMPLINGS = ("factorial", "random")
SEED_RANGE = 2**31 - 1  # seeds lie in [1, SEED_RANGE]


@dataclass(frozen=True)
class Sample:
    """One run: its index, the value of each varied parameter (in --vary order) and its seed."""

    index: int
    values: tuple
    seed: int


def stream(root, index):
    """(seed, numpy Generator) of run index: the child SeedSequence(root, spawn_key=(index,))."""
    child = np.random.SeedSequence(root, spawn_key=(index,))
    seed = int(child.generate_state(1)[0]) % SEED_RANGE + 1
    return seed, np.random.default_rng(child)


def run_count(varies, sampling, runs):
    """How many runs the sweep has."""
    if sampling == "random":
        return runs
    combinations = 1
    for vary in varies:
        if vary.factorial:
            combinations *= len(vary.arguments)
    return combinations * runs


def samples(varies, sampling, runs, root):
    """Every Sample of the sweep, by index."""
    if sampling == "random":
        return [_drawn(varies, i, root, {}) for i in range(runs)]
    axes = [k for k, vary in enumerate(varies) if vary.factorial]
    grid = itertools.product(*(varies[k].arguments for k in axes))
    result = []
    for combination_index, combination in enumerate(grid):
        fixed = dict(zip(axes, combination))
        result += [_drawn(varies, combination_index * runs + r, root, fixed) for r in range(runs)]
    return result


def _drawn(varies, index, root, fixed):
    """Sample index: the fixed values where given, the others drawn from the run's stream in --vary order."""
    seed, rng = stream(root, index)
    values = tuple(fixed[k] if k in fixed else vary.draw(rng, seed) for k, vary in enumerate(varies))
    return Sample(index, values, seed)
