"""A small benchmark, run and published once per test process (the mini definition
of tests/experiment/test_benchmark.py, the paper's algorithm only)."""

from __future__ import annotations

import pytest

from swarmevo.experiment.benchmark import load_definition, run_benchmark
from tests.experiment.test_benchmark import write_mini
from tools.publish_benchmark import publish_benchmark


@pytest.fixture(scope="session")
def mini_published(tmp_path_factory):
    """(folder holding ``run/`` (full) and ``pub/`` (published), the definition)."""
    tmp = tmp_path_factory.mktemp("mini-benchmark")
    d = load_definition(str(write_mini(tmp)))
    run_benchmark(d, tmp / "run", algorithms=["paper"], workers=1, quiet=True,
                  say=lambda s: None)
    publish_benchmark(tmp / "run", tmp / "pub")
    return tmp, d
