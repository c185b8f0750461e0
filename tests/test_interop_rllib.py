"""Recipe: RLlib (new API stack) PPO on navgame through ``ParallelPettingZooEnv``, one shared policy.

Needs the ``rllib`` extra (``ray[default]`` plus RLlib's own dependencies, *without* ``ray[rllib]``'s
``gymnasium==1.2.2`` pin; see INTEROP.md). Two PPO iterations on a tiny batch, local env runner, 2 CPUs.
"""

from __future__ import annotations

import math
import os
import time

import pytest

pytest.importorskip("ray.rllib", exc_type=ImportError)

from navgame.envs import parallel_env  # noqa: E402

ENV_NAME = "navgame_swarm4_rllib"


def _make_env(config: dict):  # type: ignore[no-untyped-def]
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(
        parallel_env(config.get("scenario", "swarm4"), max_steps=config.get("max_steps", 100))
    )


@pytest.fixture(scope="module")
def ray_session():  # type: ignore[no-untyped-def]
    import ray

    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    yield ray
    ray.shutdown()


def test_ppo_shared_policy_two_iterations(ray_session) -> None:  # type: ignore[no-untyped-def]
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    register_env(ENV_NAME, _make_env)
    config = (
        PPOConfig()
        .environment(ENV_NAME, env_config={"scenario": "swarm4", "max_steps": 100})
        .framework("torch")
        .env_runners(num_env_runners=0, num_envs_per_env_runner=1, rollout_fragment_length="auto")
        .learners(num_learners=0)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, episode, **kw: "shared")
        .training(train_batch_size_per_learner=400, minibatch_size=100, num_epochs=1, lr=3e-4)
        .rl_module(model_config={"fcnet_hiddens": [32, 32]})
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        t0 = time.perf_counter()
        for _ in range(2):
            result = algo.train()
        wall = time.perf_counter() - t0
    finally:
        algo.stop()
    env_steps = result["num_env_steps_sampled_lifetime"]
    assert env_steps >= 800, result.keys()
    learner = result["learners"]["shared"]
    assert math.isfinite(learner["total_loss"])
    print(f"2 PPO iterations: {wall:.1f} s, {env_steps} env steps")


def test_ppo_single_agent_gym_env(ray_session) -> None:  # type: ignore[no-untyped-def]
    """RLlib's single-agent env runner (gymnasium vector envs) on the registered robot env: the part of RLlib
    most exposed to the gymnasium version (RLlib 2.61 pins 1.2.2, this runs 1.4)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    from navgame.envs import RobotEnv

    register_env("navgame_robot_rllib", lambda cfg: RobotEnv("swarm4", max_steps=100))
    config = (
        PPOConfig()
        .environment("navgame_robot_rllib")
        .env_runners(num_env_runners=0, num_envs_per_env_runner=2)
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=400, minibatch_size=100, num_epochs=1)
        .rl_module(model_config={"fcnet_hiddens": [32, 32]})
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        result = algo.train()
    finally:
        algo.stop()
    assert result["num_env_steps_sampled_lifetime"] >= 400
    assert math.isfinite(result["learners"]["default_policy"]["total_loss"])
