"""Robot processes take the runner's ``[ea]`` settings (docs/spec.md §3, §6, §7) and
build their robot once, as the runner does; every input mistake is one line."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from swarmevo.algorithms.settings import EASettings
from swarmevo.distributed.api import parse_keys, robot_settings
from swarmevo.errors import ConfigError, SwarmError, UsageError


def test_an_experiment_files_ea_table_a_bare_table_and_keys(tmp_path):
    exp = tmp_path / "exp.toml"
    exp.write_text('name = "x"\n[ea]\nmu = 6\nsimilarity_window = [0.1, 1.0]\n'
                   'survivor_ties = "replace"\n')
    bare = tmp_path / "ea.toml"
    bare.write_text("mu = 7\noutput_bias = -0.25\n")
    plain = tmp_path / "plain.toml"
    plain.write_text('name = "x"\nseed = 3\n')
    got = robot_settings(exp)
    assert (got.mu, got.similarity_window, got.survivor_ties) == (6, (0.1, 1.0), "replace")
    assert robot_settings(bare).output_bias == -0.25
    assert robot_settings(plain) == EASettings()  # an experiment file without [ea]
    assert robot_settings(exp, mu=8).mu == 8  # a key over the file
    assert robot_settings(got) == got and robot_settings({"mu": 3}).mu == 3


@pytest.mark.parametrize(("ea", "keys", "message"), [
    (None, {"mux": 3}, "mux: unknown key"),
    (None, {"mu": "six"}, "mu:"),
    (None, {"mu": 0}, "mu"),
    (None, {"migration_timing": "period_end"}, "migration_timing"),
    ("missing.toml", {}, "cannot be read"),
    ("bad.toml", {}, "not valid TOML"),
])
def test_settings_mistakes_are_one_line_config_errors(tmp_path, ea, keys, message):
    (tmp_path / "bad.toml").write_text("mu = = 3\n")
    with pytest.raises(ConfigError, match=message) as err:
        robot_settings(None if ea is None else tmp_path / ea, **keys)
    assert "\n" not in str(err.value)


def test_set_values_are_toml_values_or_text():
    assert parse_keys(["mu=6", "similarity_window=[0.1, 1.0]", "survivor_ties=replace",
                       "structural_rate = 0.5"]) == {
        "mu": 6, "similarity_window": [0.1, 1.0], "survivor_ties": "replace",
        "structural_rate": 0.5}
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_keys(["mu"])


def test_distributed_input_errors_are_usage_errors():
    from swarmevo.distributed.security import check_address

    with pytest.raises(SwarmError):
        check_address("tcp://127.0.0.1", "--connect", bind=False)
    assert issubclass(SwarmError, UsageError) and issubclass(ConfigError, UsageError)


def test_the_robot_is_built_once(monkeypatch, tmp_path):
    """A robot process makes its robot once, after it knows its index (no
    throw-away robot to check the inputs), through the runner's make_robot."""
    from swarmevo.algorithms import registry
    from swarmevo.distributed.api import robot
    from tests.distributed.test_resume import PERIOD, PhaseServer

    made = []
    real = registry.make_robot

    def counting(*args, **kwargs):
        made.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(registry, "make_robot", counting)
    server = PhaseServer(2 * PERIOD)
    server.start()
    try:
        summary = robot(connect=server.address, insecure=True, seed=1, algorithm="monee",
                        ea={"mu": 4, "evaluation_ticks": PERIOD}, idle_timeout=60.0)
    finally:
        server.done.wait(30)
        server.close()
    assert server.error is None and summary["evaluations"] == 2
    assert made == ["monee"]


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "swarmevo.cli", *args], capture_output=True,
                          text=True, timeout=120, env=dict(os.environ, PYTHONUNBUFFERED="1"))


@pytest.mark.parametrize(("args", "message"), [
    (["robot", "--insecure", "--set", "mu=0"], "[ea]: mu"),
    (["robot", "--insecure", "--set", "nope=1"], "nope: unknown key"),
    (["robot", "--insecure", "--ea", "{tmp}/missing.toml"], "cannot be read"),
    (["robot", "--insecure", "--algorithm", "neat"], "--algorithm must be one of"),
    (["swarm", "--insecure", "--out", "{tmp}/s", "--set", "mu=x"], "[ea]: mu"),
    (["keys", "--out", "{tmp}/k", "--name", "server"], "robot names must be unique"),
])
def test_distributed_command_mistakes_exit_2_with_one_line(tmp_path, args, message):
    r = cli(*[a.format(tmp=tmp_path) for a in args])
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("swarmevo: error:") and r.stderr.count("\n") == 1, r.stderr
    assert message in r.stderr
    assert not (tmp_path / "s" / "server.log").exists()


def test_swarm_refuses_a_checkpoint_of_other_settings_before_starting_anything(tmp_path):
    from swarmevo.distributed.api import treatment_settings
    from swarmevo.distributed.brain import save_checkpoint
    from swarmevo.distributed.launcher import swarm
    from tests.distributed.conftest import make_robot

    out = tmp_path / "s"
    out.mkdir()
    save_checkpoint(out / "robot-1.checkpoint.json", make_robot("paper", 1, mu=4), 0,
                    treatment_settings(robot_settings(mu=4), "paper", "H", True, True))
    with pytest.raises(SwarmError, match="ea.mu"):
        swarm(robots=2, out=out, insecure=True, ea={"mu": 5})
    assert not (out / "server.log").exists()
