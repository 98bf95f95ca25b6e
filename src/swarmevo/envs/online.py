"""Online evolution on any PettingZoo task: one island per agent (docs/spec.md §2, §3).

``evolve(env_fn, evaluation_steps=..., evaluations=..., seed=...)`` runs the
paper's algorithm on any PettingZoo ``ParallelEnv`` whose agents all have the
same ``Box`` observation space and the same ``Box`` action space:

- every agent is a robot with its own :class:`~swarmevo.algorithms.island.Island`; the
  neuron layout comes from the spaces (inputs = observation size, outputs =
  action size);
- **observations** become network inputs in [0, 1]: a component with finite
  bounds ``[lo, hi]`` is scaled ``(x - lo) / (hi - lo)`` and clipped; a
  component with an infinite bound is squashed (our choice): both bounds
  infinite, the logistic function ``1 / (1 + exp(-x))``; only ``lo`` finite,
  ``1 - exp(-(x - lo))``; only ``hi`` finite, ``exp(-(hi - x))``. A user
  ``transform(observation) -> inputs`` replaces all of this (its output is
  used as it is; docs/spec.md §2 expects inputs in [0, 1]);
- **motor outputs** ``2 phi - 1`` in [-1, 1] (docs/spec.md §2) are
  scaled to the action bounds, ``lo + (m + 1) (hi - lo) / 2``; bounds of
  exactly [-1, 1] take ``m`` itself; a component with an infinite bound
  takes ``m`` clipped to the bounds. Actions have the space's shape and dtype;
- **evaluation**: evaluation periods of ``evaluation_steps`` steps are
  aligned across agents (docs/spec.md §4.2, "Time"); the reward an
  agent gets in a period, summed, is its offspring's performance score
  (docs/spec.md §3.1, step 3). The networks are packed
  (:func:`swarmevo.network.pack`) and stepped by the compiled
  :func:`swarmevo.network.net_step`, exact to :class:`swarmevo.network.Network`;
  activations start at 0 with every new offspring (docs/spec.md §2);
- **continuous life**: when any agent terminates or is truncated, the env is
  reset (with a seed drawn from the run's seed) and the run goes on: the
  evaluation period continues, the networks keep their activations. An agent
  missing from the observations (an env that removes agents) gets inputs 0,
  sends no action and scores nothing until it is back;
- **migration**: after each step, ``encounter(env, infos)`` may return pairs of
  agent names that meet; a pair migrates (docs/spec.md §3.4)
  unless either agent migrated within the last ``grace`` steps (default: one
  evaluation period); pairs are taken in the order returned, a robot that
  migrated at this step skips its later pairs, as in the arena kernel. The
  migrations of a period are applied at its end, in step order, before the
  fitness update (the runner's default, docs/spec.md §3.4;
  ``migration_timing="period_end"``: after survivor selection);
- **initial population**: with ``initial_score=None`` (the default) every
  initial member is evaluated once before the cycle starts (the first ``mu``
  evaluations of every robot; no migration then) and that score is its own
  score: right for any sign of reward. A number gives every initial member
  ``FitnessRecord(initial_score)`` unevaluated instead; ``0.0`` is what the
  island and the experiment runner use (docs/spec.md §3), right when
  rewards are never negative, as in the arena.

Everything random comes from one ``numpy.random.SeedSequence(seed)``: the
initial genomes, each island's generator, and the seed of every env reset.
Nothing reads or changes global random state.

The result holds one row per robot and evaluation with the columns of the
runner's ``evaluations.parquet`` (:data:`swarmevo.experiment.storage.EVALUATION_DTYPES`):
``treatment`` is the env's name (``env.metadata["name"]``, or ``treatment=``),
``replicate`` is ``replicate=`` (default 0), ``robot`` the agent's index in
``env.possible_agents``, ``tick`` the step (counted over the whole life,
resets included) at which the evaluation began.

:func:`random_controllers` runs the same loop with a fresh random genome
(docs/spec.md §1.5, initial genomes) for every evaluation and no
evolution: the baseline at the same budget.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarmevo._jit import njit
from swarmevo.algorithms.island import FitnessRecord, Island, IslandParams
from swarmevo.errors import UsageError
from swarmevo.genome import Genome, NeuronLayout
from swarmevo.network import net_step, pack

__all__ = [
    "EnvSpecError",
    "OnlineResult",
    "arena_encounter",
    "check_env",
    "evolve",
    "evolve_to_folder",
    "load_factory",
    "positions_encounter",
    "random_controllers",
]

EncounterFn = Callable[[Any, dict], Iterable[tuple[Hashable, Hashable]]]
_NEVER = -(1 << 62)


class EnvSpecError(UsageError):
    """The env cannot be evolved on (not a ParallelEnv, wrong or mismatched spaces)."""


@dataclass
class OnlineResult:
    """What a run leaves: the evaluation records and the final islands.

    ``evaluations`` is a DataFrame with the columns and dtypes of
    ``EVALUATION_DTYPES``; ``islands[i]`` is agent ``agents[i]``'s island
    (empty for :func:`random_controllers`). ``steps`` counts env steps,
    ``seconds`` the wall time of the loop (env, networks and islands).
    """

    evaluations: Any
    islands: list[Island]
    agents: list[str]
    layout: NeuronLayout
    params: IslandParams
    steps: int
    resets: int
    seconds: float

    @property
    def robot_steps_per_second(self) -> float:
        return self.steps * len(self.agents) / self.seconds if self.seconds > 0 else math.nan


# ---------------------------------------------------------------------- spaces

def _box(space: Any, agent: Any, what: str):
    from gymnasium import spaces

    if not isinstance(space, spaces.Box):
        raise EnvSpecError(f"agent {agent!r}: the {what} space is {type(space).__name__}, "
                           f"evolve needs a Box {what} space ({space})")
    if space.shape is None or int(np.prod(space.shape)) < 1:
        raise EnvSpecError(f"agent {agent!r}: the {what} space {space} is empty")
    return space


def _same_box(a: Any, b: Any) -> bool:
    return (a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a.low, b.low)
            and np.array_equal(a.high, b.high))


def check_env(env: Any) -> tuple[list[str], Any, Any]:
    """``(agents, observation_space, action_space)`` of an env ``evolve`` can use.

    Raises :class:`EnvSpecError` with one line saying what is wrong.
    """
    from pettingzoo.utils.env import ParallelEnv

    if not isinstance(env, ParallelEnv):
        raise EnvSpecError(f"the factory returned {type(env).__name__}, not a PettingZoo "
                           "ParallelEnv (an AEC env can be converted with "
                           "pettingzoo.utils.conversions.aec_to_parallel)")
    agents = list(getattr(env, "possible_agents", None) or [])
    if not agents:
        raise EnvSpecError(f"{type(env).__name__} has no possible_agents")
    obs = _box(env.observation_space(agents[0]), agents[0], "observation")
    act = _box(env.action_space(agents[0]), agents[0], "action")
    if not np.issubdtype(act.dtype, np.floating):
        raise EnvSpecError(f"agent {agents[0]!r}: the action space {act} has dtype {act.dtype}; "
                           "evolve needs a floating-point Box")
    for a in agents[1:]:
        o = _box(env.observation_space(a), a, "observation")
        if not _same_box(o, obs):
            raise EnvSpecError(f"agents {agents[0]!r} and {a!r} have different observation "
                               f"spaces ({obs} and {o}); evolve needs one space for all agents")
        s = _box(env.action_space(a), a, "action")
        if not _same_box(s, act):
            raise EnvSpecError(f"agents {agents[0]!r} and {a!r} have different action "
                               f"spaces ({act} and {s}); evolve needs one space for all agents")
    return agents, obs, act


class _Inputs:
    """Observation -> network inputs in [0, 1] (see the module docstring)."""

    def __init__(self, space: Any, transform: Callable[[np.ndarray], Any] | None) -> None:
        self.transform = transform
        lo = np.asarray(space.low, np.float64).reshape(-1)
        hi = np.asarray(space.high, np.float64).reshape(-1)
        self.size = lo.shape[0]
        self.lo, self.hi = lo, hi
        flo, fhi = np.isfinite(lo), np.isfinite(hi)
        self.both = flo & fhi
        self.none = ~flo & ~fhi
        self.lo_only = flo & ~fhi
        self.hi_only = ~flo & fhi
        span = np.where(self.both, hi - lo, 1.0)
        self.span = np.where(span > 0, span, 1.0)
        self.simple = bool(self.both.all())

    def __call__(self, obs: Any) -> np.ndarray:
        if self.transform is not None:
            return np.asarray(self.transform(obs), np.float64).reshape(-1)
        x = np.asarray(obs, np.float64).reshape(-1)
        if self.simple:
            return np.clip((x - self.lo) / self.span, 0.0, 1.0)
        out = np.empty_like(x)
        b = self.both
        out[b] = np.clip((x[b] - self.lo[b]) / self.span[b], 0.0, 1.0)
        n = self.none
        out[n] = 1.0 / (1.0 + np.exp(-x[n]))
        m = self.lo_only
        out[m] = 1.0 - np.exp(-np.maximum(x[m] - self.lo[m], 0.0))
        m = self.hi_only
        out[m] = np.exp(-np.maximum(self.hi[m] - x[m], 0.0))
        return out


class _Actions:
    """Motor commands in [-1, 1] -> actions in the space (see the module docstring)."""

    def __init__(self, space: Any) -> None:
        self.shape, self.dtype = space.shape, space.dtype
        lo = np.asarray(space.low, np.float64).reshape(-1)
        hi = np.asarray(space.high, np.float64).reshape(-1)
        self.size = lo.shape[0]
        finite = np.isfinite(lo) & np.isfinite(hi)
        self.identity = bool(np.all(lo == -1.0) and np.all(hi == 1.0))
        self.finite = finite
        self.lo, self.hi = lo, hi
        self.half = np.where(finite, (hi - lo) / 2.0, 1.0)
        self.base = np.where(finite, lo, 0.0)

    def __call__(self, m: np.ndarray) -> np.ndarray:
        if self.identity:
            a = m
        else:
            a = np.where(self.finite, self.base + (m + 1.0) * self.half,
                         np.clip(m, self.lo, self.hi))
        return np.asarray(a, dtype=self.dtype).reshape(self.shape)


# -------------------------------------------------------------------- networks

@njit(cache=True, nogil=True)
def _step_nets(nets, inputs, out, scratch):
    """One tick of every packed network (``nets``: ``PackedNetworks.arrays()``), on
    this thread (few networks: no prange)."""
    for k in range(nets[0].shape[0] - 1):
        net_step(k, inputs[k], out[k], *nets, scratch)


# ------------------------------------------------------------------------ loop

def _reset_seed(rng: np.random.Generator) -> int:
    return int(rng.integers(2**31 - 1))


def _env_name(env: Any) -> str:
    meta = getattr(env, "metadata", None) or {}
    name = meta.get("name") if isinstance(meta, dict) else None
    return str(name) if name else type(env).__name__


def _check_int(value: Any, what: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise UsageError(f"{what} must be an integer >= {low}, got {value!r}")
    return int(value)


def _migrate(islands: list[Island], pairs: list[tuple[int, int]]) -> None:
    """Each pair swaps one uniformly chosen member with its record (docs/spec.md §3.4)."""
    for i, j in pairs:
        ti, tj = islands[i].emigrant(), islands[j].emigrant()
        islands[i].immigrate(tj.genome, tj.record, ti)
        islands[j].immigrate(ti.genome, ti.record, tj)


def _run(env_fn: Callable[[], Any], *, evaluation_steps: int, evaluations: int,
         params: IslandParams | None, seed: int | np.random.SeedSequence | None,
         encounter: EncounterFn | None, on_evaluation: Callable[[dict], Any] | None,
         grace: int | None, transform: Callable[[np.ndarray], Any] | None, hidden: int,
         initial_score: float | None, treatment: str | None, replicate: int,
         evolving: bool, migration_timing: str = "encounter") -> OnlineResult:
    import pandas as pd

    from swarmevo.experiment.storage import EVALUATION_DTYPES, frame

    steps_per_eval = _check_int(evaluation_steps, "evaluation_steps", 1)
    n_evals = _check_int(evaluations, "evaluations", 1)
    hidden = _check_int(hidden, "hidden", 0)
    grace = steps_per_eval if grace is None else _check_int(grace, "grace", 0)
    if migration_timing not in ("encounter", "period_end"):
        raise UsageError(f"migration_timing must be 'encounter' or 'period_end', "
                         f"got {migration_timing!r}")
    params = IslandParams() if params is None else params
    if not isinstance(params, IslandParams):
        raise UsageError("params must be an IslandParams")
    if initial_score is not None:
        initial_score = float(initial_score)
        if not math.isfinite(initial_score):
            raise UsageError("initial_score must be a finite number or None")
    if seed is None:
        raise UsageError("seed is required: a run is reproducible only from its seed")
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    pop_seq, island_seq, env_seq = root.spawn(3)
    env_rng = np.random.default_rng(env_seq)

    env = env_fn()
    try:
        agents, obs_space, act_space = check_env(env)
        n = len(agents)
        index = {a: i for i, a in enumerate(agents)}
        to_inputs, to_action = _Inputs(obs_space, transform), _Actions(act_space)
        name = _env_name(env) if treatment is None else str(treatment)
        obs, _ = env.reset(seed=_reset_seed(env_rng))
        resets = 1
        n_in = to_inputs(obs_space.sample() if not obs else next(iter(obs.values()))).shape[0]
        if n_in < 1:
            raise UsageError("the observation transform returned no inputs")
        layout = NeuronLayout(n_in, to_action.size, params.layout.id_space)
        params = dataclasses.replace(params, layout=layout)
        m = params.mutation

        pop_rngs = [np.random.default_rng(s) for s in pop_seq.spawn(n)]
        island_seqs = island_seq.spawn(n)

        def random_genome(rng: np.random.Generator) -> Genome:
            return Genome.random(rng, m.network, hidden, layout,
                                 weight_range=m.init_weight_range, bias_range=m.init_bias_range)

        islands: list[Island] = []
        initial: list[list[Genome]] = []
        initial_scores: list[list[float]] = [[] for _ in range(n)]
        if evolving:
            initial = [[random_genome(r) for _ in range(params.mu)] for r in pop_rngs]
            if initial_score is not None:
                islands = [Island(initial[i], params, island_seqs[i],
                                  [FitnessRecord(initial_score)] * params.mu) for i in range(n)]
        rows: dict[str, list] = {k: [] for k in EVALUATION_DTYPES}
        last_mig = np.full(n, _NEVER, np.int64)
        inputs = np.zeros((n, n_in), np.float64)
        motors = np.zeros((n, to_action.size), np.float64)
        step = 0
        started = time.perf_counter()
        for e in range(n_evals):
            in_cycle = bool(islands)
            if not evolving:
                active = [random_genome(r) for r in pop_rngs]
            elif in_cycle:
                active = [isl.next_offspring() for isl in islands]
            else:
                active = [initial[i][e] for i in range(n)]
            nets = pack(active, layout)
            arrays = nets.arrays()
            scratch = np.zeros(nets.max_neurons, np.float64)
            scores = np.zeros(n, np.float64)
            pairs: list[tuple[int, int]] = []
            t0 = step
            for _ in range(steps_per_eval):
                live = [a for a in agents if a in obs]
                inputs[:] = 0.0
                for a in live:
                    inputs[index[a]] = to_inputs(obs[a])
                _step_nets(arrays, inputs, motors, scratch)
                actions = {a: to_action(motors[index[a]]) for a in live}
                obs, rewards, terms, truncs, infos = env.step(actions)
                for a, r in rewards.items():
                    if a in index:
                        scores[index[a]] += float(r)
                if encounter is not None and in_cycle:
                    for pa, pb in encounter(env, infos) or ():
                        if pa not in index or pb not in index:
                            raise UsageError(f"encounter returned an unknown agent in "
                                             f"({pa!r}, {pb!r})")
                        i, j = index[pa], index[pb]
                        if i == j or step - last_mig[i] < grace or step - last_mig[j] < grace:
                            continue
                        last_mig[i] = last_mig[j] = step
                        pairs.append((i, j))
                step += 1
                if any(terms.values()) or any(truncs.values()) or not getattr(env, "agents", 1):
                    obs, _ = env.reset(seed=_reset_seed(env_rng))
                    resets += 1
            # migrations of the period in step order: before the fitness update
            # ("encounter", the same as at each encounter's step: an island does
            # nothing meanwhile) or after survivor selection ("period_end")
            if migration_timing == "encounter":
                _migrate(islands, pairs)
            for i in range(n):
                genome, score = active[i], float(scores[i])
                info = islands[i].last_offspring if in_cycle else None
                if in_cycle:
                    islands[i].report(score)
                elif evolving:
                    initial_scores[i].append(score)
                sim = None if info is None else info.mate_similarity
                record = {
                    "treatment": name, "replicate": int(replicate), "robot": i, "tick": t0,
                    "score": score, "genome_size": len(genome), "hidden": genome.n_nodes,
                    "recombinant": bool(info is not None and info.recombinant),
                    "mate_similarity": math.nan if sim is None else float(sim),
                    "migrations": islands[i].migrations if in_cycle else 0,
                }
                for k, v in record.items():
                    rows[k].append(v)
                if on_evaluation is not None:
                    on_evaluation(record)
            if migration_timing == "period_end":
                _migrate(islands, pairs)
            if evolving and not islands and e + 1 == params.mu:
                islands = [Island(initial[i], params, island_seqs[i],
                                  [FitnessRecord(s) for s in initial_scores[i]])
                           for i in range(n)]
        seconds = time.perf_counter() - started
    finally:
        close = getattr(env, "close", None)
        if close is not None:
            close()
    if evolving and not islands:  # fewer evaluations than mu: the evaluated part is known
        islands = [Island(initial[i], params, island_seqs[i],
                          [FitnessRecord(s) for s in initial_scores[i]]
                          + [FitnessRecord(0.0)] * (params.mu - len(initial_scores[i])))
                   for i in range(n)]
    evals = frame(pd.DataFrame(rows) if rows["robot"] else {}, EVALUATION_DTYPES)
    return OnlineResult(evals, islands, agents, layout, params, step, resets, seconds)


def evolve(env_fn: Callable[[], Any], *, evaluation_steps: int, evaluations: int,
           params: IslandParams | None = None, seed: int | np.random.SeedSequence,
           encounter: EncounterFn | None = None,
           on_evaluation: Callable[[dict], Any] | None = None, grace: int | None = None,
           transform: Callable[[np.ndarray], Any] | None = None, hidden: int = 5,
           initial_score: float | None = None, treatment: str | None = None,
           replicate: int = 0, migration_timing: str = "encounter") -> OnlineResult:
    """Online evolution (docs/spec.md §3) of one island per agent of ``env_fn()``.

    ``env_fn`` makes a PettingZoo ``ParallelEnv`` (called once). ``evaluations``
    evaluation periods of ``evaluation_steps`` steps each are run (all robots
    evaluate at once). ``params`` are the island's settings (docs/spec.md
    §3; its layout's ``n_inputs`` / ``n_outputs`` are replaced by the
    spaces' sizes); ``hidden`` hidden neurons in the initial genomes
    (docs/spec.md §1.5; ignored for perceptrons). ``encounter(env,
    infos)`` returns pairs of agent names that may migrate; ``grace`` steps
    (default ``evaluation_steps``) must pass after a robot's migration before
    it migrates again; ``migration_timing`` is when a period's migrations are
    applied: ``"encounter"`` (before the fitness update) or ``"period_end"``
    (after survivor selection), docs/spec.md §3.4. ``on_evaluation(record)``
    is called with every row as it is made. See the module docstring for inputs, actions, resets, the initial
    population (``initial_score``) and the result's columns.
    """
    return _run(env_fn, evaluation_steps=evaluation_steps, evaluations=evaluations,
                params=params, seed=seed, encounter=encounter, on_evaluation=on_evaluation,
                grace=grace, transform=transform, hidden=hidden, initial_score=initial_score,
                treatment=treatment, replicate=replicate, evolving=True,
                migration_timing=migration_timing)


def random_controllers(env_fn: Callable[[], Any], *, evaluation_steps: int, evaluations: int,
                       params: IslandParams | None = None,
                       seed: int | np.random.SeedSequence,
                       on_evaluation: Callable[[dict], Any] | None = None,
                       transform: Callable[[np.ndarray], Any] | None = None, hidden: int = 5,
                       treatment: str | None = None, replicate: int = 0) -> OnlineResult:
    """The baseline: every evaluation every robot runs a fresh random network.

    The genomes are drawn as ``evolve``'s initial ones are (docs/spec.md
    §1.5; ``params.mutation`` gives the network type and
    value ranges); nothing evolves and nothing migrates. Same loop, same
    columns, same budget as :func:`evolve`.
    """
    return _run(env_fn, evaluation_steps=evaluation_steps, evaluations=evaluations,
                params=params, seed=seed, encounter=None, on_evaluation=on_evaluation,
                grace=None, transform=transform, hidden=hidden, initial_score=None,
                treatment=treatment, replicate=replicate, evolving=False)


def load_factory(spec: str) -> Callable[..., Any]:
    """``"package.module:function"`` -> the function (a usage error if it is not there)."""
    import importlib

    module_name, sep, attr = str(spec).partition(":")
    if not sep or not module_name or not attr:
        raise UsageError(f"{spec!r} is not MODULE:NAME (e.g. mpe2.simple_spread_v4:parallel_env)")
    try:
        module = importlib.import_module(module_name)
    except Exception as err:  # noqa: BLE001 - a broken module too: one line, not a traceback
        text = str(err).strip().splitlines()
        raise UsageError(f"cannot import module {module_name!r}: {type(err).__name__}: "
                         f"{text[0] if text else ''}") from None
    obj: Any = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise UsageError(f"module {module_name!r} has no attribute {attr!r}") from None
    if not callable(obj):
        raise UsageError(f"{spec} is not callable")
    return obj


def positions_encounter(positions: Callable[[Any], Sequence], distance: float) -> EncounterFn:
    """An ``encounter`` function: agents whose positions are within ``distance``.

    ``positions(env)`` gives one 2-D (or n-D) position per agent in
    ``env.possible_agents`` order; pairs ``(i, j)``, ``i < j``, in order.
    """
    d2 = float(distance) ** 2

    def encounter(env: Any, infos: dict) -> list[tuple[str, str]]:
        p = np.asarray(positions(env), np.float64)
        diff = p[:, None, :] - p[None, :, :]
        near = np.triu(np.einsum("ijk,ijk->ij", diff, diff) <= d2, k=1)
        if not near.any():
            return []
        names = env.possible_agents
        return [(names[i], names[j]) for i, j in zip(*np.nonzero(near), strict=True)]

    return encounter


def arena_encounter(env: Any, infos: dict) -> list[tuple[str, str]]:
    """Migration encounters of swarmevo's arena env (docs/spec.md §3.4):
    robots within ``migration_range`` (centre to centre) after the step."""
    base = getattr(env, "unwrapped", env)
    pose = base._batch.array("pose")[0]  # the env exposes no positions publicly
    return positions_encounter(lambda _env: pose[:, :2], base.config.migration_range)(env, infos)


# ------------------------------------------------------------------ the command

def evolve_to_folder(env: str, out: str | Path, *, evaluation_steps: int, evaluations: int,
                     seed: int, kwargs: str | None = None, params: IslandParams | None = None,
                     hidden: int = 5, encounter: str | None = None, grace: int | None = None,
                     initial_score: float | None = None, quiet: bool = False,
                     stream: Any = None) -> dict[str, Any]:
    """``swarmevo evolve``: run :func:`evolve` and write the results folder.

    ``env`` is ``MODULE:FACTORY``, called with the JSON object ``kwargs``;
    ``encounter`` an optional ``MODULE:FUNCTION``. Writes, each atomically:
    ``evaluations.parquet`` (the runner's columns), ``populations.json`` (the
    final islands, a ``swarmevo-population`` file of :mod:`swarmevo.io`; island
    ``i`` = agent ``i`` of ``metadata.agents``) and ``settings.json`` (what was
    asked for). Progress: a rich bar on a terminal, plain lines otherwise.
    Returns a summary. Bad input raises :class:`UsageError` (one line).
    """
    import json

    from swarmevo.experiment.progress import Progress
    from swarmevo.experiment.storage import atomic_write_json, atomic_write_parquet
    from swarmevo.io import population_to_dict

    try:
        kw = {} if kwargs is None else json.loads(kwargs)
    except json.JSONDecodeError as err:
        raise UsageError(f"--kwargs is not valid JSON: {err}") from None
    if not isinstance(kw, dict):
        raise UsageError(f"--kwargs must be a JSON object, got {type(kw).__name__}")
    factory = load_factory(env)
    meet = None if encounter is None else load_factory(encounter)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out} exists and is not a folder")
    _check_int(evaluation_steps, "--evaluation-steps", 1)
    _check_int(evaluations, "--evaluations", 1)
    state: dict[str, Any] = {}

    def make() -> Any:
        try:
            made = factory(**kw)
        except Exception as err:  # noqa: BLE001 - whatever the factory raises, one line
            text = str(err).strip().splitlines()
            raise UsageError(f"{env}(**kwargs) failed: {type(err).__name__}: "
                             f"{text[0] if text else ''}") from None
        n = len(check_env(made)[0])
        state["n"] = n
        state["progress"] = Progress(
            f"evolve {env}", 1, 0, {"evolve": n}, evaluations * evaluation_steps * n,
            quiet=quiet, stream=stream, log_seconds=10.0)
        state["progress"].report("evolve", 0)
        return made

    def progress(record: dict) -> None:
        if record["robot"] == state["n"] - 1:
            state["progress"].report("evolve", record["tick"] + evaluation_steps)

    try:
        result = evolve(make, evaluation_steps=evaluation_steps, evaluations=evaluations,
                        params=params, seed=seed, encounter=meet, on_evaluation=progress,
                        grace=grace, hidden=hidden, initial_score=initial_score)
    except BaseException:
        if "progress" in state:
            state["progress"].close()
        raise
    state["progress"].runs_finished(1)
    ev = result.evaluations
    n_last = min(len(ev), 10 * len(result.agents))
    summary = {
        "env": env, "agents": len(result.agents), "evaluations": evaluations,
        "steps": result.steps, "resets": result.resets,
        "mean_score_first": float(ev.score.iloc[:n_last].mean()),
        "mean_score_last": float(ev.score.iloc[-n_last:].mean()),
        "robot_steps_per_second": round(result.robot_steps_per_second, 1),
        "out": str(out),
    }
    from swarmevo import __version__

    settings = {"format": "swarmevo-evolve-settings", "version": 1, "env": env, "kwargs": kw,
                "evaluation_steps": evaluation_steps, "evaluations": evaluations,
                "seed": seed, "hidden": hidden, "encounter": encounter,
                "grace": evaluation_steps if grace is None else grace,
                "initial_score": initial_score, "params": result.params.to_dict(),
                "swarmevo": __version__}
    metadata = {"env": env, "kwargs": kw, "seed": seed, "agents": result.agents,
                "evaluations": evaluations, "evaluation_steps": evaluation_steps,
                "steps": result.steps}
    atomic_write_parquet(out / "evaluations.parquet", ev)
    atomic_write_json(out / "populations.json",
                      population_to_dict(result.islands, metadata, result.layout), pretty=False)
    atomic_write_json(out / "settings.json", settings)
    state["progress"].close(f"wrote {out} ({len(ev)} evaluations, "
                            f"{summary['robot_steps_per_second']:,.0f} robot-steps/s)")
    return summary
