"""docs/spec.md §3.7: (mu+1)-online, rule by rule and with fixed seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmevo.algorithms.mu1online import SIGMA_MAX, SIGMA_MIN, Mu1Online, Mu1OnlineParams
from swarmevo.genome import Genome


def robot(**kw) -> Mu1Online:
    return Mu1Online.random(Mu1OnlineParams(**kw), 0)


def test_reevaluation_averages_a_members_scores():
    r = robot(reevaluation=1.0, mu=3)
    seen = {}
    for score in (10.0, 20.0, 30.0, 40.0, 50.0, 60.0):
        g = r.next_offspring()
        assert r.reevaluating and g in r.population
        k = r.population.index(g)
        seen.setdefault(k, []).append(score)
        assert r.report(score) is None
    for k, scores in seen.items():
        assert r.fitness[k] == pytest.approx(np.mean(scores))
    assert r.serials == (0, 1, 2)  # nothing was replaced


def test_an_offspring_replaces_the_worst_only_when_better():
    r = robot(reevaluation=0.0, mu=4)
    for k, s in enumerate((5.0, 1.0, 7.0, 3.0)):  # give the members known fitness
        r._sum[k], r._count[k] = s, 1
    child = r.next_offspring()
    assert r.report(1.0) is None  # equal to the worst: not better
    assert child not in r.population
    child = r.next_offspring()
    assert r.report(2.0) == 1 and r.population[1] == child and r.fitness[1] == 2.0
    assert r.serials[1] == 4


def test_the_topology_never_changes():
    r = robot(reevaluation=0.1)
    base = r.population[0]
    rng = np.random.default_rng(1)
    for _ in range(200):
        r.next_offspring()
        r.report(float(rng.uniform(0, 10)))
    for g in r.population:
        assert np.array_equal(g.node_ids, base.node_ids)
        assert np.array_equal(g.link_src, base.link_src)
        assert np.array_equal(g.link_dst, base.link_dst)
    with pytest.raises(ValueError, match="topology"):
        Mu1Online([base, Genome.random(rng, "H")], Mu1OnlineParams(mu=2), 0)


def test_averaging_crossover_and_self_adapted_step_size():
    # replaying the generator: the child's values are exactly the parents' mean
    # plus sigma' * z, sigma' = mean sigma * exp(tau * z0), tau = 1 / sqrt(n)
    for seed in range(50):
        r = Mu1Online.random(Mu1OnlineParams(reevaluation=0.0), seed)
        pop, sig = r.population, r.sigmas
        g = np.random.Generator(np.random.PCG64())
        g.bit_generator.state = r.state().generator
        child = r.next_offspring()
        g.random()
        f = r.fitness
        picks = []
        for _ in range(2):  # binary tournaments, ties to the first drawn
            i, j = int(g.integers(10)), int(g.integers(10))
            picks.append(i if f[i] >= f[j] else j)
        a, b = picks
        w = 0.5 * (pop[a].link_weight + pop[b].link_weight)
        bias = 0.5 * (pop[a].node_bias + pop[b].node_bias)
        n = w.shape[0] + bias.shape[0]
        tau = 1.0 / math.sqrt(n)
        sigma = 0.5 * (sig[a] + sig[b]) * math.exp(tau * g.standard_normal())
        z = g.standard_normal(n)
        assert r._pending[3] == sigma
        np.testing.assert_array_equal(child.link_weight, w + sigma * z[:w.shape[0]])
        np.testing.assert_array_equal(child.node_bias, bias + sigma * z[w.shape[0]:])


def test_mutation_steps_are_normal_with_fixed_seeds():
    steps = []
    for seed in range(300):
        r = Mu1Online.random(Mu1OnlineParams(reevaluation=0.0, crossover=False), seed)
        g = r.next_offspring()
        steps.append(np.log(r._pending[3]))
    steps = np.array(steps)
    # log sigma' = log 1 + tau z0: mean 0, sd tau
    n = g.link_weight.shape[0] + g.node_bias.shape[0]
    assert abs(steps.mean()) < 4 / math.sqrt(n * len(steps))
    assert steps.std() * math.sqrt(n) == pytest.approx(1.0, abs=0.15)


def test_sigma_stays_in_its_bounds():
    r = robot(reevaluation=0.0, sigma_init=SIGMA_MIN)
    for _ in range(300):
        r.next_offspring()
        r.report(1e9)  # always replaces: sigma random-walks from its lower bound
    assert all(SIGMA_MIN <= s <= SIGMA_MAX for s in r.sigmas)


def test_state_round_trip_continues_bit_identically():
    a = robot()
    rng = np.random.default_rng(5)
    for _ in range(7):
        a.next_offspring()
        a.report(float(rng.uniform(0, 5)))
    a.next_offspring()  # pending
    b = Mu1Online.from_state(a.state())
    for r in (a, b):
        r.report(3.0)
        for _ in range(5):
            r.next_offspring()
            r.report(2.0)
    assert a.population == b.population and a.fitness == b.fitness
    assert a.sigmas == b.sigmas and a.serials == b.serials


def test_bad_settings_and_use():
    for kw, msg in (({"mu": 1}, "mu"), ({"reevaluation": 1.5}, "reevaluation"),
                    ({"sigma_init": 0.0}, "sigma_init")):
        with pytest.raises(ValueError, match=msg):
            Mu1OnlineParams(**kw)
    r = robot()
    with pytest.raises(RuntimeError):
        r.report(1.0)
    r.next_offspring()
    with pytest.raises(RuntimeError):
        r.next_offspring()
    with pytest.raises(ValueError):
        r.report(float("inf"))
