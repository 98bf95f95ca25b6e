"""The worked example: an island evolves a blink detector, and clearly improves."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "blink_task.py"


@pytest.fixture(scope="module")
def blink():
    spec = importlib.util.spec_from_file_location("blink_task", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_scores_separate_a_detector_from_a_constant(blink):
    from swarmevo import Genome, LinkGene

    layout = blink.LAYOUT
    silent = Genome(layout=layout)  # output stays at motor 0: no information
    assert blink.score(silent) == 0.0
    # light -> output weight -1: steady gives motor -1 (right, +1); blinking gives -1
    # while lit and 0 while dark (mean -0.5): (1 - 0.5) / 2
    inverter = Genome((), [LinkGene(layout.input_ids[0], layout.output_ids[0], -1.0)],
                      layout=layout)
    assert blink.score(inverter) == pytest.approx(0.25)


@pytest.mark.parametrize("seed", [0, 3])
def test_evolution_clearly_improves_on_the_initial_population(blink, seed):
    before, after = blink.evolve(evaluations=300, seed=seed)
    assert before < 0.5
    assert after > 0.9 and after - before > 0.4
