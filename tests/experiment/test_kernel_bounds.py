"""The compiled kernels in a bounds-checked build (Numba's ``NUMBA_BOUNDSCHECK=1``,
its own cache folder) over a short run and a restored checkpoint: no index
leaves its array, and the bits are those of the normal build.

Bounds checking works in the ``_nrt=False`` kernels (swarmevo._jit): an index
out of range raises IndexError (in a ``prange`` region Numba reports it as a
SystemError); the liveness check below makes sure the build really checks. The
8-lane network steps (swarmevo.network._simd) are LLVM IR of their own, which
Numba's bounds checks do not reach: their indices come from the lanes that
``network.packed.group_lanes`` derives from checked arrays (never read from a
checkpoint), and :func:`test_restored_lanes_stay_inside_their_arrays` checks
those indices against the arrays they address.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from swarmevo.experiment import load_experiment, run_experiment

from .helpers import assert_same_results, stop_after_one_evaluation, write_tiny

pytestmark = pytest.mark.slow  # compiles every kernel again, bounds-checked

_SCRIPT = r"""
import sys
from pathlib import Path

import numba
import numpy as np

assert numba.config.BOUNDSCHECK, "NUMBA_BOUNDSCHECK is not on"
sys.path.insert(0, sys.argv[1])  # the tests folder, for experiment.helpers
from experiment.helpers import stop_after_one_evaluation
from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.experiment import load_experiment, run_experiment
from swarmevo.genome import Genome

exp = load_experiment(sys.argv[2])
work = Path(sys.argv[3])
run_experiment(exp, work / "full", workers=1, quiet=True, batch_size=3)
stop_after_one_evaluation(exp, work / "full", work / "resumed", which=(0, 1))
run_experiment(exp, work / "resumed", workers=1, quiet=True)

# the build checks: an occupant no loader bounded is caught at its first use
config = ArenaConfig()
batch = ArenaBatch(config, [1], [])
rng = np.random.default_rng(1)
batch.set_genomes([[Genome.random(rng, "H", hidden=3) for _ in range(config.n_robots)]])
state = batch.state_dict()
state["state"]["occupant"][0, 0] = config.n_robots + 5
try:
    ArenaBatch.from_state_dict(state).run(1)
except IndexError as err:
    print("caught:", err)
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bounds")
    toml = write_tiny(folder, ticks=5000)
    exp = load_experiment(toml)
    ref = folder / "ref"
    run_experiment(exp, ref, workers=1, quiet=True, batch_size=3)
    return exp, toml, ref, folder


def test_bounds_checked_kernels_run_and_resume_with_the_same_bits(tiny, tmp_path):
    exp, toml, ref, _ = tiny
    tests = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    res = subprocess.run([sys.executable, "-c", _SCRIPT, tests, str(toml), str(tmp_path)],
                         env=env, capture_output=True, text=True, timeout=1800)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "caught: index is out of bounds" in res.stdout, res.stdout
    assert_same_results(tmp_path / "full", ref)
    assert_same_results(tmp_path / "resumed", ref)


def test_restored_lanes_stay_inside_their_arrays(tiny, tmp_path):
    """What the 8-lane steps index, for the networks of a restored checkpoint:
    every block's steps inside the lane arrays, every input step's source an
    input of its group, every other step's source a lane of its group, and a
    dense block's 8-wide reads inside ``w`` where the dense step takes them."""
    from swarmevo.experiment.worker import BatchRunner

    exp, _, ref, _ = tiny
    results, batches = stop_after_one_evaluation(exp, ref, tmp_path / "s")
    arena = BatchRunner(exp, batches[0], results).arena
    nets, R = arena._nets, arena.n_robots
    blk_start, blk_ptr = nets.blk_start, nets.blk_ptr
    assert blk_start[0] == 0 and (np.diff(blk_start) >= 0).all()
    assert (np.diff(blk_ptr) >= 0).all() and 8 * blk_ptr[-1] <= nets.lane_src.shape[0]
    assert nets.lane_w.shape == nets.lane_src.shape and nets.lane_row.shape[0] == 8 * blk_start[-1]
    for g in range(blk_start.shape[0] - 1):
        b0, b1 = int(blk_start[g]), int(blk_start[g + 1])
        lanes = 8 * (b1 - b0)
        group_neurons = nets.node_start[min((g + 1) * R, nets.node_start.shape[0] - 1)] - \
            nets.node_start[g * R]
        rows = nets.lane_row[8 * b0:8 * b1]
        assert ((rows == -1) | ((rows >= 0) & (rows < group_neurons))).all()
        for b in range(b0, b1):
            pre = nets.lane_src[8 * blk_ptr[2 * b]:8 * blk_ptr[2 * b + 1]]
            rec = nets.lane_src[8 * blk_ptr[2 * b + 1]:8 * blk_ptr[2 * b + 2]]
            assert ((pre >= 0) & (pre < 12 * R)).all()
            assert ((rec >= 0) & (rec < lanes)).all()
    # the scratch the steps use is the size they need
    from swarmevo.network.packed import group_scratch_size

    assert arena._params.net_scratch == group_scratch_size(nets.node_start, blk_start)
    assert arena._scratch.shape[1] >= arena._params.net_scratch
