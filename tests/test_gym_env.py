"""The Gymnasium single-agent env (the robot against an adversary): the env checker on every registered id,
the episode-end convention of navgame.game.rules, rewards, seeding, and SB3 on it."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from navgame.envs import ENV_IDS, RobotEnv
from navgame.sim import CAPTURE, COLLISION, TIMEOUT


@pytest.mark.parametrize("env_id", sorted(ENV_IDS.values()))
def test_env_checker_passes(env_id: str) -> None:
    env = gymnasium.make(env_id, render_mode="rgb_array", max_steps=20)
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_make_with_module_prefix_and_bounds_hold() -> None:
    env = gymnasium.make("navgame.envs:navgame/Robot-fig4-v0", max_steps=200)
    obs, info = env.reset(seed=3)
    space = env.observation_space
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    rng = np.random.default_rng(0)
    for _ in range(200):
        assert space.contains(obs), obs
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32) * 50)  # beyond the box
        if term or trunc:
            break
    assert info["outcome"] in (CAPTURE, COLLISION, TIMEOUT)


def test_timeout_is_truncation_and_blocked() -> None:
    env = RobotEnv("swarm4", max_steps=8)
    env.reset(seed=0)
    for i in range(8):
        _, r, term, trunc, info = env.step(np.zeros(2, np.float32))  # standing still: blocked
        if i < 7:
            assert not (term or trunc)
    assert trunc and not term and r == 0.0 and info["outcome"] == TIMEOUT


def test_capture_rewards_plus_one_and_terminates() -> None:
    env = RobotEnv("fig4", adversary="static", max_steps=600)
    obs, _ = env.reset(seed=1)
    n = env.params.n
    for _ in range(600):
        rel = obs[n : 2 * n]  # target - robot over rho0
        obs, r, term, trunc, info = env.step((rel / np.linalg.norm(rel)).astype(np.float32))
        if term or trunc:
            break
    assert term and info["outcome"] in (CAPTURE, COLLISION)
    assert r == (1.0 if info["outcome"] == CAPTURE else -1.0)


def test_same_seed_same_episode() -> None:
    def run() -> list[float]:
        env = RobotEnv("swarm4", adversary="swarm:nu1=3,nu2=5", max_steps=30)
        obs, _ = env.reset(seed=11)
        out = [float(obs.sum())]
        for _ in range(30):
            obs, *_ = env.step(np.array([0.3, 0.8], np.float32))
            out.append(float(obs.sum()))
        return out

    assert run() == run()


def test_sb3_ppo_runs_on_it() -> None:
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", RobotEnv("swarm4", max_steps=50), n_steps=64, batch_size=32, n_epochs=1, seed=0,
                device="cpu")  # fmt: skip
    model.learn(128)
    assert model.num_timesteps >= 128
