"""The package's public surface and the command line's basic contract."""

import subprocess
import sys

import swarmevo


def test_every_public_name_resolves():
    for name in swarmevo.__all__:
        assert getattr(swarmevo, name) is not None


def test_unknown_attribute_is_an_attribute_error():
    try:
        swarmevo.no_such_thing  # noqa: B018
    except AttributeError as exc:
        assert "no_such_thing" in str(exc)
    else:  # pragma: no cover
        raise AssertionError("expected AttributeError")


def test_py_typed_marker_ships():
    from importlib.resources import files

    assert files("swarmevo").joinpath("py.typed").is_file()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "swarmevo.cli", *args],
                          capture_output=True, text=True, timeout=300)


def test_cli_help_lists_the_commands():
    result = _cli("--help")
    assert result.returncode == 0
    for command in ("run", "list", "report", "bench", "render", "animate", "network"):
        assert command in result.stdout


def test_cli_unknown_option_exits_2():
    result = _cli("run", "quick", "--no-such-option")
    assert result.returncode == 2


def test_ruff_is_clean():
    """The style rules in pyproject.toml hold for the whole tree (ruff is a test dependency)."""
    import shutil
    from pathlib import Path

    ruff = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    assert ruff, "ruff is installed with the test extra"
    root = Path(__file__).resolve().parents[1]
    result = subprocess.run([ruff, "check", "src", "tests"], cwd=root,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
