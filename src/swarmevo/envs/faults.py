"""Every call into a user's env, checked: a fault is reported as the env's (docs/spec.md §4.9).

An env is someone else's code. Whatever it returns is checked before it
reaches a network or an island, and whatever it raises is reported as the
env's, in one line that names the call (``reset()``, ``step()``,
``observation_space()``, the factory) and, where there is one, the agent:

    env fault in step() (agent 'agent_1'): the reward is nan, not a finite number

The checks: ``reset`` returns ``(observations, infos)``; ``step`` returns
five dicts; every observation is numeric, has its space's shape, holds no NaN
and lies in its space (the space's own ``contains``, after a cast to the
space's dtype); every reward is a finite real number; observations and
rewards name only known agents. :class:`EnvFault` is a
:class:`~swarmevo.errors.UsageError`: the command line prints the line and
exits with code 2.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from typing import Any

import numpy as np

from swarmevo.errors import UsageError

__all__ = ["EnvFault", "call_env", "check_observation", "check_reset", "check_reward",
           "check_step"]


class EnvFault(UsageError):
    """The env (or its factory, or a user function given with it) did something wrong;
    the message names the call, the agent and what was wrong."""


def _where(call: str, agent: Any = None) -> str:
    return f"env fault in {call}" + ("" if agent is None else f" (agent {agent!r})")


def _text(err: BaseException) -> str:
    lines = str(err).strip().splitlines()
    return f"{type(err).__name__}: {lines[0]}" if lines else type(err).__name__


def call_env(call: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``; anything it raises (``SystemExit`` too: an env must not
    end the run) becomes one :class:`EnvFault` line naming ``call``. Ctrl-C passes."""
    try:
        return fn(*args, **kwargs)
    except EnvFault:
        raise
    except (Exception, SystemExit) as err:  # noqa: BLE001 - the env's fault, whatever it is
        if isinstance(err, SystemExit):
            raise EnvFault(f"{_where(call)}: it called exit ({err.code!r}); an env must "
                           "raise or return, not end the process") from None
        raise EnvFault(f"{_where(call)}: raised {_text(err)}") from None


def _kind(value: Any) -> str:
    return "None" if value is None else type(value).__name__


def check_observation(call: str, agent: Any, value: Any, space: Any) -> np.ndarray:
    """``value`` as an array of ``space``'s shape, or an :class:`EnvFault`.

    The space's own ``contains`` decides (NaN is never contained); when it says
    no, the message says why (shape, NaN, bounds)."""
    where = _where(call, agent)
    if value is None or isinstance(value, (str, bytes, dict)):
        raise EnvFault(f"{where}: the observation is {_kind(value)}, not an array")
    try:
        x = np.asarray(value)
    except (ValueError, TypeError) as err:
        raise EnvFault(f"{where}: the observation is not an array ({_text(err)})") from None
    if x.dtype.kind not in "biuf":
        raise EnvFault(f"{where}: the observation has dtype {x.dtype}, not numbers")
    try:
        if x.dtype == space.dtype:
            inside = bool(space.contains(x))
        else:
            with np.errstate(over="ignore", invalid="ignore"):  # too large: inf, not inside
                inside = bool(space.contains(np.asarray(x, dtype=space.dtype)))
    except (ValueError, TypeError, OverflowError):
        inside = False
    if inside:
        return x
    if x.shape != tuple(space.shape):
        raise EnvFault(f"{where}: the observation has shape {x.shape}, its space "
                       f"{tuple(space.shape)}")
    if x.dtype.kind == "f" and np.isnan(x).any():
        raise EnvFault(f"{where}: the observation holds NaN at index "
                       f"{int(np.flatnonzero(np.isnan(x.reshape(-1)))[0])}")
    raise EnvFault(f"{where}: the observation is outside its space {space} "
                   f"(min {float(np.min(x)):.6g}, max {float(np.max(x)):.6g})")


def check_reward(call: str, agent: Any, value: Any) -> float:
    """A finite real reward as a float, or an :class:`EnvFault`."""
    if type(value) is float and value - value == 0.0:  # the common case: finite float
        return value
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    if not isinstance(value, numbers.Real):
        raise EnvFault(f"{_where(call, agent)}: the reward is {_kind(value)} {value!r:.40}, "
                       "not a number")
    r = float(value)
    if not np.isfinite(r):
        raise EnvFault(f"{_where(call, agent)}: the reward is {r}, not a finite number")
    return r


def _dict(call: str, what: str, value: Any) -> dict:
    if not isinstance(value, dict):
        raise EnvFault(f"{_where(call)}: {what} is {_kind(value)}, not a dict of agents")
    return value


def check_reset(result: Any) -> dict:
    """The observations of ``reset()``'s ``(observations, infos)``."""
    if result is None:
        raise EnvFault(f"{_where('reset()')}: it returned None, not (observations, infos)")
    if not isinstance(result, (tuple, list)) or len(result) != 2:
        raise EnvFault(f"{_where('reset()')}: it returned {_kind(result)}, not "
                       "(observations, infos)")
    return _dict("reset()", "the observations", result[0])


def check_step(result: Any) -> tuple[dict, dict, dict, dict, dict]:
    """``step()``'s five dicts (observations, rewards, terminations, truncations, infos)."""
    if not isinstance(result, (tuple, list)) or len(result) != 5:
        got = len(result) if isinstance(result, (tuple, list)) else _kind(result)
        raise EnvFault(f"{_where('step()')}: it returned {got}"
                       f"{' values' if isinstance(got, int) else ''}, not (observations, "
                       "rewards, terminations, truncations, infos)")
    names = ("the observations", "the rewards", "the terminations", "the truncations",
             "the infos")
    return tuple(_dict("step()", n, v) for n, v in zip(names, result, strict=True))  # type: ignore[return-value]
