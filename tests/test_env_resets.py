"""Resets of the PettingZoo env with its default (sampled) starts: the same seed gives the same start as the
scenario's own ``sample_start([seed])`` (what reset computed before starts were sampled a block at a time),
whatever order the seeds come in, and ``reset()`` without a seed keeps drawing the same episode seeds."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils import seeding

from navgame.envs.pettingzoo import parallel_env


def _reference(env, seed: int):  # type: ignore[no-untyped-def]
    return env.unwrapped.scenario.sample_start(np.array([seed], np.int64))


def _state(env):  # type: ignore[no-untyped-def]
    s = env.unwrapped.sim.state
    return s.robot.copy(), s.obstacles.copy(), s.target.copy()


@pytest.mark.parametrize("scenario", ["fig4", "swarm4"])
def test_seeded_resets_give_each_seed_its_own_start(scenario: str) -> None:
    env = parallel_env(scenario)
    rng = np.random.default_rng(0)
    order = list(range(0, 100)) + list(rng.integers(0, 10**6, 20)) + [5, 6, 7, 99, 100, 101, 3, 2, 1]
    order += list(range(10**9, 10**9 + 40))
    for seed in order:
        env.reset(seed=int(seed))
        for got, want in zip(_state(env), _reference(env, int(seed))):
            np.testing.assert_array_equal(got, want)
        assert env.unwrapped.episode_seed == seed


def test_unseeded_resets_after_a_seeded_one_draw_the_same_episode_seeds() -> None:
    env = parallel_env("fig4")
    env.reset(seed=11)
    env.reset(seed=12)
    want = seeding.np_random(12)[0].integers(0, 2**31 - 1, size=32)
    for w in want[:10]:
        env.reset()
        assert env.unwrapped.episode_seed == int(w)
        for got, ref in zip(_state(env), _reference(env, int(w))):
            np.testing.assert_array_equal(got, ref)


def test_a_block_sampled_start_plays_as_a_lone_one() -> None:
    """reset(seed=40) right after reset(seed=39) (a block of starts) and on a fresh env (one start): the same
    observations step after step."""

    def run(warm: bool) -> list[np.ndarray]:
        env = parallel_env("fig4")
        if warm:
            env.reset(seed=39)
        obs, _ = env.reset(seed=40)
        out = [np.concatenate([obs[a] for a in env.agents])]
        for _ in range(5):
            obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
            out.append(np.concatenate([obs[a] for a in env.agents]))
        return out

    for a, b in zip(run(True), run(False)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("scenario", ["swarm4", "random"])
def test_vecenv_restarts_give_each_episode_seed_its_own_start(scenario: str) -> None:
    """The VecEnvs' worlds restart (one, two, several at a time, starts served from blocks) at exactly the
    start ``scenario.sample_start([seed])`` gives their episode seed alone: seed ``s * 2**32 + e`` for the
    run's ``e``-th episode, worlds restarting in index order."""
    from navgame.envs.vec import ObstacleVecEnv

    B = 5
    env = ObstacleVecEnv(scenario, n_worlds=B, seed=3, overrides={"horizon": 7})
    env.reset()
    base, episode = 3 * 2**32, B
    rng = np.random.default_rng(1)
    restarted = 0
    for _ in range(60):
        _, _, dones, _ = env.step(rng.uniform(-1, 1, (env.num_envs, 2)).astype(np.float32))
        worlds = np.flatnonzero(dones.reshape(B, -1)[:, 0])
        s = env.sim.state
        for b in worlds:
            want = env.scenario.sample_start(np.array([base + episode], np.int64))
            for got, ref in zip((s.robot[b], s.obstacles[b], s.target[b]), want, strict=True):
                np.testing.assert_array_equal(got, ref[0])
            episode += 1
        restarted += len(worlds)
    assert restarted >= 20


def test_seed_blocks_leave_an_unplaceable_seed_to_its_own_episode() -> None:
    """A block that holds a seed whose start cannot be placed does not fail the seeds before it: they get
    their own starts, and only the unplaceable seed's own episode raises."""
    from navgame.core.world import InvalidWorldError
    from navgame.game.starts import SeedBlocks

    calls: list[int] = []

    def sample(seeds: np.ndarray):  # type: ignore[no-untyped-def]
        calls.append(len(seeds))
        if (seeds == 110).any():
            raise InvalidWorldError("seed 110 cannot be placed")
        f = seeds.astype(np.float64)
        return f[:, None] * np.ones(2), f[:, None, None] * np.ones((1, 3, 2)), -f[:, None] * np.ones(2)

    blocks = SeedBlocks(sample, block=16)
    for s in range(100, 110):
        r, o, t = blocks(s)
        np.testing.assert_array_equal(r, [[s, s]])
        np.testing.assert_array_equal(t, [[-s, -s]])
        assert o.shape == (1, 3, 2)
    with pytest.raises(InvalidWorldError):
        blocks(110)
    assert calls.count(16) == 1, "a failing block is not sampled again seed after seed"
    r, *_ = blocks.run(np.arange(120, 123))
    np.testing.assert_array_equal(r[:, 0], [120, 121, 122])


def test_seeded_resets_seed_each_agents_spaces_as_gymnasium_does() -> None:
    """After ``reset(seed=s)`` every agent's action and observation space samples what a gymnasium ``Box`` seeded
    with the same seed at once samples (agent i: ``s + i`` and ``s + 1000 + i``), whether or not it was
    sampled in between, and a space seeded by hand (``seed(7)``, ``seed(None)``) behaves as a Box."""
    import copy
    import pickle

    from gymnasium.spaces import Box

    env = parallel_env("fig4")
    for s in (3, 4, 10**6):
        env.reset(seed=s)
        for i, a in enumerate(env.possible_agents):
            for space, off in ((env.action_space(a), 0), (env.observation_space(a), 1000)):
                eager = Box(space.low, space.high, space.shape, space.dtype)
                eager.seed(s + off + i)
                for _ in range(3):
                    np.testing.assert_array_equal(space.sample(), eager.sample())
    space = env.action_space(env.possible_agents[0])
    space.seed(7)
    twin = copy.deepcopy(space)
    again = pickle.loads(pickle.dumps(space))
    eager = Box(-1.0, 1.0, space.shape, np.float32, seed=7)
    want = eager.sample()
    for sp in (space, twin, again):
        np.testing.assert_array_equal(sp.sample(), want)
    space.seed(None)  # an unseeded generator: still a working Box
    assert space.contains(space.sample()) and isinstance(space, Box) and space == eager
