"""Env faults are the env's: one line naming the call and the agent (swarmevo.envs.faults)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarmevo.algorithms.island import IslandParams
from swarmevo.envs.faults import EnvFault
from swarmevo.envs.online import EnvSpecError, evolve
from swarmevo.errors import UsageError
from swarmevo.genome import MutationParams
from tests.envs.faulty import CORPUS, Good

TESTS = Path(__file__).resolve().parent
P = IslandParams(mu=2, mutation=MutationParams(network="P"))


def test_the_corpus_is_bounded_and_broad():
    assert 20 <= len(CORPUS) <= 60


@pytest.mark.parametrize("name", list(CORPUS))
def test_every_faulty_env_is_one_line_naming_the_call_and_the_agent(name):
    factory, words = CORPUS[name]
    with pytest.raises(UsageError) as info:
        evolve(factory, evaluation_steps=3, evaluations=3, params=P, seed=0)
    text = str(info.value)
    assert "\n" not in text and len(text) < 300, text
    for w in words:
        assert w in text, (name, text)
    assert isinstance(info.value, (EnvFault, EnvSpecError)), type(info.value)


def test_the_good_env_runs_and_gets_only_finite_actions_in_its_space():
    ev = evolve(Good, evaluation_steps=3, evaluations=4, params=P, seed=0).evaluations
    assert len(ev) == 8 and np.isfinite(ev.score).all()


def test_a_transform_returning_nan_is_named_and_no_nan_reaches_the_env():
    calls = []

    def transform(obs):
        calls.append(1)
        return np.array([np.nan, 0.5]) if len(calls) > 3 else np.asarray(obs)

    with pytest.raises(UsageError, match=r"transform \(agent 'agent_\d'\).*NaN"):
        evolve(Good, evaluation_steps=3, evaluations=3, params=P, seed=0, transform=transform)


def test_spaces_are_checked_with_their_own_contains(monkeypatch):
    from gymnasium import spaces

    seen = []
    contains = spaces.Box.contains

    def spy(self, x):
        seen.append(x.shape)
        return contains(self, x)

    monkeypatch.setattr(spaces.Box, "contains", spy)
    evolve(Good, evaluation_steps=2, evaluations=1, params=P, seed=0)
    # 2 agents: a reset and 2 steps of observations, 2 steps of actions (the env's check)
    assert seen.count((2,)) == 6 and seen.count((1,)) == 4


def _cli(*args, cwd):
    # the installed script: its sys.path holds no working directory (``-m`` and ``-c`` would)
    script = Path(sys.executable).parent / "swarmevo"
    return subprocess.run([sys.executable, str(script), *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


@pytest.mark.parametrize(("factory", "words"), [
    ("faulty:factory_exits", "exit"),
    ("faulty:HugeObservations", "1000000 dimensions"),
    ("faulty:NaNReward", "nan"),
])
def test_cli_env_faults_exit_2_with_one_line(tmp_path, factory, words):
    out = tmp_path / "out"
    # the env module is found in the working directory: no PYTHONPATH entry for it
    result = _cli("evolve", "--env", factory, "--evaluation-steps", "3", "--evaluations", "2",
                  "--seed", "0", "--mu", "2", "--network", "P", "--quiet", "--out", str(out),
                  cwd=TESTS)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarmevo: error:") and words in lines[0], \
        result.stderr
    if "NaN" not in factory:  # found before the run: nothing written
        assert not out.exists()


def test_a_local_module_is_found_from_the_working_directory_and_a_missing_one_says_where(
        tmp_path):
    (tmp_path / "my_task.py").write_text(
        f"import sys\nsys.path.insert(0, {str(TESTS)!r})\nfrom faulty import Good\n"
        "def make():\n    return Good()\n")
    result = _cli("evolve", "--env", "my_task:make", "--evaluation-steps", "2",
                  "--evaluations", "2", "--seed", "0", "--mu", "2", "--network", "P",
                  "--arms", "evolution", "--quiet", "--out", str(tmp_path / "out"),
                  cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    result = _cli("evolve", "--env", "not_here_at_all:make", "--evaluation-steps", "2",
                  "--evaluations", "2", "--seed", "0", "--out", str(tmp_path / "o2"),
                  cwd=tmp_path)
    assert result.returncode == 2 and "working directory" in result.stderr, result.stderr


# ------------------------------------------------------------------ property tests

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_values = st.one_of(
    st.none(), st.booleans(), st.integers(-10**30, 10**30), st.floats(allow_nan=True),
    st.text(max_size=5), st.binary(max_size=5), st.dictionaries(st.text(max_size=2), st.integers()),
    st.lists(st.floats(allow_nan=True, width=32), max_size=4),
    st.lists(st.lists(st.integers(-3, 3), max_size=2), max_size=3))


@settings(max_examples=300, deadline=None)
@given(_values)
def test_any_reward_is_a_finite_float_or_an_env_fault(value):
    from swarmevo.envs.faults import check_reward

    try:
        r = check_reward("step()", "a", value)
    except EnvFault as err:
        assert "\n" not in str(err) and "env fault in step() (agent 'a')" in str(err)
    else:
        assert isinstance(r, float) and np.isfinite(r)


@settings(max_examples=300, deadline=None)
@given(_values)
def test_any_observation_is_in_its_space_or_an_env_fault(value):
    from gymnasium import spaces

    from swarmevo.envs.faults import check_observation

    space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    try:
        x = check_observation("reset()", "a", value, space)
    except EnvFault as err:
        assert "\n" not in str(err) and "env fault in reset() (agent 'a')" in str(err)
    else:
        assert x.shape == (2,) and not np.isnan(x.astype(float)).any()
        assert space.contains(np.asarray(x, np.float32))
