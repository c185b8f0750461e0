"""The checks of a multi-agent action dict (the PettingZoo env's ``step``): every live agent has an action of
the right shape, no other agent has one, and every number is finite; each failure a one-line ValueError that
names the agent and the fix."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NoReturn

import numpy as np

__all__ = ["checked_action", "raise_bad_keys", "nonfinite_error"]


def checked_action(actions: dict[str, Any], agent: str, shape: tuple[int, ...], live: Sequence[str]) -> Any:
    """``actions[agent]`` as an array of ``shape`` (converted if it is a list or another array type)."""
    try:
        a = actions[agent]
    except KeyError:
        raise ValueError(
            f"no action for agent {agent!r}: step() needs one action for every live agent (env.agents = {live})"
        ) from None
    if getattr(a, "shape", None) != shape:
        try:
            arr = np.asarray(a, dtype=np.float64)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != shape:
            raise ValueError(
                f"action for agent {agent!r} must be an array of shape {shape} (a velocity over the speed "
                f"cap, see env.action_space({agent!r})), got {a!r}"
            )
        return arr
    return a


def raise_bad_keys(actions: dict[str, Any], live: Sequence[str]) -> NoReturn:
    """The error for an action dict whose agents are not the live ones."""
    missing = [a for a in live if a not in actions]
    extra = [a for a in actions if a not in live]
    if missing:
        raise ValueError(
            f"no action for agent(s) {missing}: step() needs one action for every live agent (env.agents = {live})"
        )
    raise ValueError(f"actions for unknown or finished agent(s) {extra}; the live agents are {list(live)}")


def nonfinite_error(who: str) -> ValueError:
    """The error for an action of ``who`` with NaN or inf (to raise)."""
    return ValueError(f"action for {who} contains NaN or inf; pass finite numbers (in [-1, 1])")
