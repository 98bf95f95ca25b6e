# %% [markdown]
# # swarmevo in a notebook: from one island to a small arena experiment
#
# A Jupyter-friendly script: open it in Jupyter (jupytext reads the `# %%` cells) or
# run it as it is, `python examples/notebook.py` (the tests do). Everything it writes
# goes to a temporary folder, or to `$SWARMEVO_NOTEBOOK_OUT`: never into the repository.
# Runs here use `workers=1` (in this process), which needs no
# `if __name__ == "__main__":` guard; more workers from a script do.

# %%
import os
import tempfile
from pathlib import Path

import numpy as np

from swarmevo import FitnessRecord, Genome, Island, IslandParams, Network, NeuronLayout

OUT = Path(os.environ.get("SWARMEVO_NOTEBOOK_OUT") or tempfile.mkdtemp(prefix="swarmevo-"))
OUT.mkdir(parents=True, exist_ok=True)
print("writing to", OUT)

# %% [markdown]
# ## 1. One island on a toy task
# A recurrent network must tell a blinking light from a steady one (docs/spec.md §2, §3).

# %%
LAYOUT = NeuronLayout(n_inputs=1, n_outputs=1)


def score(genome: Genome, ticks: int = 30) -> float:
    total = 0.0
    for target, light in ((1.0, lambda t: float(t % 10 >= 5)), (-1.0, lambda t: 1.0)):
        net = Network(genome, layout=LAYOUT)
        outputs = [net.step([light(t)])[0] for t in range(ticks)]
        total += target * np.mean(outputs[10:])
    return float(total / 2)


rng = np.random.default_rng(0)
population = [Genome.random(rng, "H", hidden=5, layout=LAYOUT) for _ in range(10)]
first = [score(g) for g in population]
island = Island(population, IslandParams(mu=10, layout=LAYOUT), rng,
                records=[FitnessRecord(s) for s in first])
for _ in range(int(os.environ.get("SWARMEVO_NOTEBOOK_EVALUATIONS", "150"))):
    island.report(score(island.next_offspring()))
best = max(score(g) for g in island.population)
print(f"toy task: best initial {max(first):.3f}, best evolved {best:.3f}")

# %% [markdown]
# ## 2. A small arena experiment, with a logger, and its figures
# Two replicates of a short run of the paper's foraging arena (docs/spec.md §4).

# %%
from swarmevo.analysis.report import make_report  # noqa: E402
from swarmevo.experiment.loggers import CSVLogger  # noqa: E402
from swarmevo.experiment.registry import load_experiment  # noqa: E402
from swarmevo.experiment.runner import run_experiment  # noqa: E402

toml = OUT / "small.toml"
toml.write_text("""
name = "small"
seed = 5
replicates = 2
ticks = 2000
window_ticks = 1000

[arena]
n_robots = 4

[ea]
evaluation_ticks = 250

[[treatments]]
name = "H"
network = "H"

[[treatments]]
name = "P"
network = "P"
""")
log = CSVLogger(OUT / "logs")
summary = run_experiment(load_experiment(str(toml)), OUT / "small", workers=1, quiet=True,
                         loggers=[log])
log.close()
print(summary)

# %%
import warnings  # noqa: E402

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # a two-replicate run is too small for its statistics
    report = make_report(OUT / "small", formats=("png",))
figures = sorted(report.glob("*.png"))
print("report:", report / "report.md")
for f in figures:
    print("figure:", f.name)
try:  # in Jupyter, show the first figure
    from IPython import get_ipython
    from IPython.display import Image, display

    if get_ipython() is not None and figures:
        display(Image(filename=str(figures[0])))
except ImportError:
    pass
