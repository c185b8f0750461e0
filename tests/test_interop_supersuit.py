"""Recipe: SuperSuit's ``normalize_obs_v0`` on navgame, and PettingZoo's API tests without infinite-bound
warnings.

``normalize_obs_v0`` maps each Box observation to ``(obs - low) / (high - low)`` and refuses infinite bounds
(``AssertionError: Box observation_space of environment has infinite bounds!``). navgame's observation
spaces are finite and true (:func:`navgame.obs.obstacle_obs_bounds`, :func:`navgame.obs.robot_obs_bounds`),
so the normalized observations lie in [0, 1].
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

supersuit = pytest.importorskip("supersuit")

from pettingzoo.test import api_test, parallel_api_test  # noqa: E402
from pettingzoo.test.state_test import state_test  # noqa: E402

from navgame.envs import env as aec_env  # noqa: E402
from navgame.envs import parallel_env  # noqa: E402


@pytest.mark.parametrize(
    "kwargs", [{}, {"robot_agent": True}, {"robot_agent": True, "adversary": "scenario"}]
)
def test_normalize_obs_wraps_and_steps(kwargs: dict) -> None:
    env = supersuit.normalize_obs_v0(parallel_env("swarm4", max_steps=60, **kwargs))
    rng = np.random.default_rng(0)
    for ep in range(2):
        obs, _ = env.reset(seed=ep)
        steps = 0
        while env.agents:
            for o in obs.values():
                assert o.dtype == np.float32 and np.isfinite(o).all()
                assert (o >= 0.0).all() and (o <= 1.0).all()
            obs, *_ = env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
            steps += 1
        assert steps >= 1
    for a in env.possible_agents:
        sp = env.observation_space(a)
        assert (sp.low == 0).all() and (sp.high == 1).all()


def _bound_warnings(caught: list[warnings.WarningMessage]) -> list[str]:
    return [str(w.message) for w in caught if "infinity" in str(w.message) or "infinite" in str(w.message)]


def test_api_tests_do_not_warn_about_infinite_bounds() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(parallel_env("swarm4", max_steps=40), num_cycles=60)
        parallel_api_test(parallel_env("swarm4", robot_agent=True, max_steps=40), num_cycles=60)
        api_test(aec_env(scenario="swarm4", max_steps=40), num_cycles=60)  # this one checked the bounds
        state_test(aec_env(scenario="swarm4", max_steps=40), aec_env(scenario="swarm4", max_steps=40))
    assert _bound_warnings(caught) == []


def test_training_throughput_peer_builds() -> None:
    """``benchmarks/train_throughput.py --side robot --check-peers`` builds the SuperSuit peer of the robot
    trainer (the same game through navgame's PettingZoo env) without error."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "train_throughput.py"
    spec = importlib.util.spec_from_file_location("train_throughput", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--side", "robot", "--check-peers"]) == 0
