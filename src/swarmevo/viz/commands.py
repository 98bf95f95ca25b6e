"""The ``render``, ``animate`` and ``network`` commands as plain functions.

``swarmevo.cli`` is a thin typer layer over these: each keyword argument is one
command-line option. Everything the user can get wrong (a missing or malformed
file, an index out of range, a treatment the experiment does not have, a
stride that hides blinking, MP4 without ffmpeg, an ``--out`` that cannot be
written, a genome too large to draw) raises :class:`UsageError` (a
:class:`swarmevo.errors.UsageError`) with a one-line message, which
the CLI prints before exiting with code 2.

Controllers (docs/spec.md §5.1: robot i starts from island i): with a
population file, robot i runs the fittest member (Formula 2 fitness) of island
i (island i mod n_islands, as the runner cycles them); without one, the
treatment's own starting population (a file or ``prepared:P/H``) when it
exists, else robot i runs a random initial genome (docs/spec.md §2: ``Genome.random``,
H by default, the treatment's network type when one is given) drawn from ``seed``.
Arena settings and schedule come from ``experiment``/``treatment`` (an
experiment name or TOML file, as for ``swarmevo run``); without them, the
default arena (docs/spec.md §4) with every station red blinking from tick 0 (the
preparation schedule, docs/spec.md §5).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarmevo.errors import UsageError
from swarmevo.io.files import save_figure

# Drawing bounds of ``swarmevo network`` (ours; docs/design.md "Genome"): evolved
# genomes have tens of hidden neurons and hundreds of links; a drawing of these
# many takes seconds, a drawing of the largest loadable genome would take hours.
MAX_DRAWN_HIDDEN = 1000
MAX_DRAWN_LINKS = 10_000


@dataclass(frozen=True)
class Entry:
    """One genome read from a file, with where it came from."""

    genome: Any
    fitness: float | None  # Formula 2 (docs/spec.md §3 step 4); None for a bare genome file
    island: int | None
    position: int  # index within its island (0 for a genome file)
    layout: Any  # the file's NeuronLayout


# -- files ----------------------------------------------------------------------------


def read_entries(path: str | Path) -> list[list[Entry]]:
    """A genome file or a population file as islands of entries (``swarmevo.io`` formats).

    A genome file (format ``swarmevo-genome``) reads as one island of one
    entry; a population file (``swarmevo-population``) as its islands.
    Malformed files raise :class:`UsageError` with io's one-line reason.
    """
    from swarmevo import io
    from swarmevo.genome import NeuronLayout

    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    try:
        data = io.read_document(path, f"{path}: not a genome or population file")
    except io.GenomeFormatError as err:
        raise UsageError(_first_line(err)) from None
    kind = data.get("format") if isinstance(data, dict) else None
    try:
        if kind == io.POPULATION_FORMAT:
            pop = io.population_from_dict(data, where=f"population file {path}")
            return [[Entry(m.genome, float(m.record.fitness), i, k, pop.layout)
                     for k, m in enumerate(members)] for i, members in enumerate(pop.islands)]
        # anything else is read as a genome file, so io names what is wrong with it
        genome = io.genome_from_dict(data, where=f"genome file {path}")
        return [[Entry(genome, None, None, 0, NeuronLayout())]]
    except io.GenomeFormatError as err:
        raise UsageError(_first_line(err)) from None


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def best_members(islands: list[list[Entry]]) -> list[Entry]:
    """The fittest member of each island (first one on ties; unknown fitness counts lowest)."""
    if not islands:
        raise UsageError("the population file holds no islands")
    best = []
    for members in islands:
        if not members:
            raise UsageError("the population has an empty island")
        best.append(max(members, key=lambda m: (-np.inf if m.fitness is None else m.fitness,
                                                -m.position)))
    return best


def pick_entry(islands: list[list[Entry]], index: int | None) -> Entry:
    """Member ``index`` counting through all islands in file order; None: the fittest."""
    flat = [m for members in islands for m in members]
    if not flat:
        raise UsageError("the file holds no genomes")
    if index is None:
        order = max(range(len(flat)), key=lambda k: (
            -np.inf if flat[k].fitness is None else flat[k].fitness, -k))
        return flat[order]
    if not 0 <= index < len(flat):
        raise UsageError(f"index {index} is out of range: the file holds {len(flat)} "
                         f"genome{'s' if len(flat) != 1 else ''} (0..{len(flat) - 1})")
    return flat[index]


# -- arena set-up ---------------------------------------------------------------------


@dataclass
class Setup:
    """What a render/animate run needs: the arena settings, schedule and controllers."""

    config: Any
    schedule: list
    genomes: list
    label: str


def make_setup(*, experiment: str | None = None, treatment: str | None = None,
               population: str | Path | None = None, seed: int = 0) -> Setup:
    """Resolve the options shared by ``render`` and ``animate`` (see module docstring)."""
    from swarmevo.algorithms.registry import start_island
    from swarmevo.arena.config import ArenaConfig
    from swarmevo.arena.schedule import Change
    from swarmevo.genome import Genome

    if seed < 0:
        raise UsageError(f"seed must be >= 0, got {seed}")
    network, hidden, label = "H", 5, "default arena"
    schedule: list = [Change(tick=0, mode="red_blinking")]
    config = None
    if experiment is not None:
        from swarmevo.experiment.registry import load_experiment

        try:
            exp = load_experiment(experiment)
            config = exp.arena_config
        except ValueError as err:
            raise UsageError(_first_line(err)) from None
        names = [t.name for t in exp.treatments]
        if treatment is None:
            chosen = exp.treatments[0]
        elif treatment in names:
            chosen = exp.treatments[names.index(treatment)]
        else:
            raise UsageError(f"experiment {exp.name!r} has no treatment {treatment!r}; "
                             f"it has: {', '.join(names)}")
        if chosen.schedule:
            schedule = list(chosen.schedule)
        network, hidden = chosen.network, exp.ea.initial_hidden
        label = f"{exp.name} / {chosen.name}"
        if population is None and chosen.population != "random":
            population = _treatment_population(exp, chosen)
            if population is None:
                label += " (its starting population is not there yet)"
    elif treatment is not None:
        raise UsageError("--treatment needs --experiment")
    if config is None:
        config = ArenaConfig()
    n_robots = int(config.n_robots)
    if population is not None:
        islands = read_entries(population)
        # robot i runs island i, cycling when there are fewer islands than robots,
        # as the runner does when it builds islands from a starting population
        best = best_members(islands)
        genomes = [best[start_island(r, len(best))].genome for r in range(n_robots)]
        label += f", best of {Path(population).name}"
    else:
        rng = np.random.default_rng(seed)
        genomes = [Genome.random(rng, network=network, hidden=hidden) for _ in range(n_robots)]
        label += f", random {network} genomes"
    return Setup(config=config, schedule=schedule, genomes=genomes, label=label)


def _treatment_population(exp: Any, chosen: Any) -> Path | None:
    """The starting population file of a treatment (docs/spec.md §5), if it exists yet."""
    if chosen.population.startswith("prepared:"):
        from swarmevo.experiment.populations import prepared_path

        path = prepared_path(Path(exp.prepared_dir), chosen.network)
    else:
        path = Path(chosen.population)
    return path if path.is_file() else None


def make_batch(setup: Setup, seed: int = 0) -> Any:
    """One arena (``ArenaBatch``, docs/design.md "Arena") running the setup's controllers."""
    from swarmevo.arena.batch import ArenaBatch

    try:
        batch = ArenaBatch(setup.config, [seed], [setup.schedule])
    except ValueError as err:  # impossible arenas, bad schedules
        raise UsageError(_first_line(err)) from None
    batch.set_genomes([setup.genomes])
    return batch


def _check_out(out: str | Path, suffixes: tuple[str, ...]) -> Path:
    out = Path(out)
    if out.suffix.lower() not in suffixes:
        raise UsageError(f"--out {out}: use one of {', '.join(suffixes)}")
    if out.exists() and out.is_dir():
        raise UsageError(f"--out {out} is a folder, give a file name")
    for parent in out.parents:  # the first one that exists must be a folder
        if parent.exists():
            if not parent.is_dir():
                raise UsageError(f"--out {out}: {parent} is a file, not a folder")
            break
    return out


def _save(fig: Any, out: Path, **kwargs: Any) -> None:
    """``fig.savefig`` into ``out``, folders made; an unwritable place is a usage error."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        save_figure(fig, out, **kwargs)
    except OSError as err:
        raise UsageError(f"--out {out}: cannot write it ({err.strerror or err})") from None


# -- the three commands ---------------------------------------------------------------


def render(*, out: str | Path, experiment: str | None = None, treatment: str | None = None,
           population: str | Path | None = None, seed: int = 0, tick: int = 0,
           px_per_m: float | None = None) -> Path:
    """``swarmevo render``: a snapshot like Fig. 6 of the arena at tick ``tick``."""
    from swarmevo.viz.scene import PX_PER_M, draw_scene

    out = _check_out(out, (".png", ".svg", ".pdf", ".jpg"))
    if tick < 0:
        raise UsageError(f"--tick must be >= 0, got {tick}")
    setup = make_setup(experiment=experiment, treatment=treatment, population=population,
                       seed=seed)
    batch = make_batch(setup, seed)
    if tick:
        batch.run(tick)
    scene = dict(batch.scene(0))
    scene["scores"] = [float(s) for s in np.asarray(batch.scores)[0]]
    scene["dispensed"] = float(np.asarray(batch.dispensed)[0])
    fig = draw_scene(scene, px_per_m=px_per_m or PX_PER_M, title=setup.label)
    _save(fig, out, dpi=fig.dpi)
    return out


def animate(*, out: str | Path, ticks: int, experiment: str | None = None,
            treatment: str | None = None, population: str | Path | None = None, seed: int = 0,
            tick: int = 0, stride: int = 1, fps: float | None = None,
            trail: int | None = 100) -> Path:
    """``swarmevo animate``: a GIF (or MP4 with ffmpeg) of ``ticks`` ticks from tick ``tick``."""
    from swarmevo.viz import clips as anim

    out = _check_out(out, (".gif", ".mp4"))
    if ticks < 1 or stride < 1 or tick < 0:
        raise UsageError(f"need --ticks >= 1, --stride >= 1, --tick >= 0 "
                         f"(got {ticks}, {stride}, {tick})")
    if out.suffix.lower() == ".mp4" and not anim.mp4_available():
        raise UsageError("MP4 needs the ffmpeg program, which was not found; use --out x.gif")
    setup = make_setup(experiment=experiment, treatment=treatment, population=population,
                       seed=seed)
    batch = make_batch(setup, seed)
    if tick:
        batch.run(tick)
    try:
        anim.animate(batch, ticks, out, stride=stride, fps=fps, trail=trail, title=setup.label,
                     blink_period=int(setup.config.blink_period))
    except anim.AnimationError as err:
        raise UsageError(_first_line(err)) from None
    except OSError as err:
        raise UsageError(f"--out {out}: cannot write it ({err.strerror or err})") from None
    return out


def network(file: str | Path, *, out: str | Path, index: int | None = None,
            dpi: float = 80.0) -> Path:
    """``swarmevo network``: draw one genome of a genome or population file (Fig. 3).

    ``index`` counts the genomes of a population file through all islands in
    file order (island 0's members first); without it, the fittest genome.
    """
    from swarmevo.viz.network import draw_network

    out = _check_out(out, (".png", ".svg", ".pdf", ".jpg"))
    member = pick_entry(read_entries(file), index)
    g = member.genome
    if g.n_nodes > MAX_DRAWN_HIDDEN or g.n_links > MAX_DRAWN_LINKS:
        raise UsageError(f"{file}: the genome has {g.n_nodes} hidden neurons and {g.n_links} "
                         f"links, too many to draw (at most {MAX_DRAWN_HIDDEN} and "
                         f"{MAX_DRAWN_LINKS})")
    where = "" if member.island is None else f"island {member.island}, member {member.position}"
    fit = "" if member.fitness is None else f", fitness {member.fitness:g}"
    fig = draw_network(member.genome, member.layout, title=f"{Path(file).name} {where}{fit}".strip())
    _save(fig, out, dpi=dpi)  # 80 dpi keeps a 130-link drawing under 200 KB
    return out
