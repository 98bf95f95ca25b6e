"""What a robot brain installs: swarmevo without extras (pyproject.toml, docs/design.md).

The heavy dependencies are extras. Without them the on-board algorithms import
and a robot process runs; a part that needs an extra says which, in one line.
The processes here run with a ``sitecustomize`` that makes every extra's
package impossible to import, as on a machine where only the core is installed.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

from swarmevo._extras import EXTRA_OF

ROOT = Path(__file__).resolve().parents[2]
CORE = {"numpy", "numba", "llvmlite", "pydantic", "msgpack", "pyzmq"}

_BLOCKER = textwrap.dedent(f"""
    import importlib.abc, sys
    BLOCKED = {sorted(EXTRA_OF)!r}

    class _NotInstalled(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
            return None

    sys.meta_path.insert(0, _NotInstalled())
""")


def _requirement_name(req: str) -> str:
    for stop in "<>=[; ":
        req = req.split(stop)[0]
    return req.strip().lower()


def test_the_core_is_what_a_robot_brain_runs():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert {_requirement_name(r) for r in project["dependencies"]} == CORE
    extras = project["optional-dependencies"]
    installed_by_extras = {_requirement_name(r) for reqs in extras.values() for r in reqs}
    # every package the extras table names is installed by some extra
    pip_name = {"PIL": "pillow", "tomli_w": "tomli-w", "neat": "neat-python",
                "imageio_ffmpeg": "imageio-ffmpeg", "dask": "dask[distributed]",
                "mlflow": "mlflow-skinny"}
    for module in EXTRA_OF:
        assert _requirement_name(pip_name.get(module, module)) in installed_by_extras, module


def _run(tmp_path: Path, code: str, timeout: float = 300) -> subprocess.CompletedProcess:
    site = tmp_path / "site"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(_BLOCKER)
    env = {"PYTHONPATH": f"{site}:{ROOT / 'src'}", "PATH": "/usr/bin:/bin",
           "HOME": str(Path.home())}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=timeout, cwd=tmp_path)


def test_the_algorithms_import_without_extras(tmp_path):
    out = _run(tmp_path, textwrap.dedent("""
        import numpy as np
        import pandas  # noqa: F401
    """))
    assert out.returncode != 0 and "No module named 'pandas'" in out.stderr  # the blocker works
    out = _run(tmp_path, textwrap.dedent("""
        import numpy as np
        from swarmevo.algorithms import Island, IslandParams, make_robot  # noqa: F401
        from swarmevo.algorithms.settings import EASettings
        import swarmevo.io, swarmevo.distributed.api  # noqa: F401
        island = Island.random(IslandParams(mu=3), np.random.default_rng(0))
        genome = island.next_offspring()
        island.report(1.0)
        print("ok", len(genome) > 0)
    """))
    assert out.returncode == 0 and out.stdout.split() == ["ok", "True"], out.stderr


# What the server and a robot process compile, in one process: the arena's observations
# and step, a network's step. The robot timeouts below measure the protocol, so the
# kernels are compiled first, one at a time, not by three processes at once (which on
# a loaded machine with a cold cache can take longer than any such timeout).
_WARM = textwrap.dedent("""
    import numpy as np
    from swarmevo.arena.batch import ArenaBatch
    from swarmevo.arena.config import ArenaConfig
    from swarmevo.genome import Genome
    from swarmevo.network import Network

    b = ArenaBatch(ArenaConfig(n_robots=2, migration_range=3.0, migration_grace=100), [1])
    obs = b.observations()[0]
    b.step_actions(np.zeros((1, 2, 2)))
    net = Network(Genome.random(np.random.default_rng(0), "H", hidden=5))
    net.step(obs[0])
    print("warm")
""")


@pytest.mark.slow  # three processes, a short lockstep run
def test_a_robot_process_runs_without_extras(tmp_path):
    warm = _run(tmp_path, _WARM, timeout=1800)
    assert warm.returncode == 0 and warm.stdout.split() == ["warm"], warm.stderr[-3000:]
    out = _run(tmp_path, textwrap.dedent(f"""
        from pathlib import Path
        from swarmevo.distributed.launcher import Swarm

        arena = {{"n_robots": 2, "migration_range": 3.0, "migration_grace": 100}}
        with Swarm(Path({str(tmp_path / 'swarm')!r})) as s:
            s.start_server(seed=1, ticks=400, robots=2, arena=arena, robot_timeout=300.0)
            for k in range(2):
                s.start_robot(k, seed=k + 1, idle_timeout=300.0,
                              ea={{"evaluation_ticks": 100, "mu": 4}})
            code = s.wait_server(600)
            for p in s.robots.values():
                p.wait(300)
            print(code, sorted(p.returncode for p in s.robots.values()))
    """), timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split("\n")[-2] == "0 [0, 0]", out.stdout + out.stderr[-3000:]


def test_a_missing_extra_is_one_line_naming_it(tmp_path):
    out = _run(tmp_path, "import swarmevo.analysis")
    assert out.returncode != 0
    assert "pip install 'swarmevo[analysis]'" in out.stderr
    assert "MissingExtraError" in out.stderr  # also an ImportError: raised at the import
    out = _run(tmp_path, "import sys; sys.argv = ['swarmevo', 'list']\n"
                         "from swarmevo.__main__ import main\nmain()")
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        "swarmevo: error: the swarmevo command needs the package 'typer', which comes with "
        "the 'cli' extra: pip install 'swarmevo[cli]'"]
