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


# -- progress and what Ctrl-C keeps -------------------------------------------------
def test_progress_is_due_once_a_period():
    from swarmevo.distributed.logs import Progress

    clock = [0.0]
    p = Progress(10.0, clock=lambda: clock[0])
    seen = []
    for t in range(0, 35):
        clock[0] = float(t)
        seen.append(p.due())
    assert [t for t, d in enumerate(seen) if d] == [10, 20, 30]


def test_the_swarm_progress_line_reads_what_the_processes_write(tmp_path):
    from swarmevo.distributed.launcher import _progress_line

    assert _progress_line(tmp_path, 2) == "swarm: not started; evaluations 0, 0"
    (tmp_path / "server.log").write_text(
        "t server swarmevo.distributed.server INFO tick 120 (50 ticks/s), 2 robots live\n"
        "t server swarmevo.distributed.server INFO tick 640 (52 ticks/s), 2 robots live\n")
    (tmp_path / "robot-1.evaluations.jsonl").write_text("{}\n{}\n{}\n")
    assert _progress_line(tmp_path, 2) == "swarm: tick 640; evaluations 0, 3"


def test_ctrl_c_on_the_server_says_that_only_the_robots_keep_their_state(tmp_path):
    import signal
    import time

    from swarmevo.distributed.launcher import free_port

    p = subprocess.Popen([sys.executable, "-m", "swarmevo.cli", "arena-server", "--insecure",
                          "--bind", f"tcp://127.0.0.1:{free_port()}"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        lines = []
        deadline = time.monotonic() + 120
        while not any("arena server at" in line for line in lines):  # it logs as it goes
            assert time.monotonic() < deadline and p.poll() is None, lines
            lines.append(p.stderr.readline())
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(10)
    assert p.returncode == 130, err
    assert "the world's own state is not kept" in err and "keeps its checkpoint" in err
    assert "checkpoints are kept, run the same command" not in err
    assert '"ticks": 0' in out
