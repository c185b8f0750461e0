"""The SB3 VecEnvs over BatchSim (navgame.envs.vec) and the SuperSuit recipe."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.utils.env import ParallelEnv

from navgame.envs.concat import supersuit_vec_env
from navgame.envs.vec import ObstacleVecEnv, RobotVecEnv
from navgame.game.scenarios import make
from navgame.sim import Outcome
from navgame.sim.observations import obstacle_obs_dim, robot_obs_dim


def _rollout(env, actions):  # type: ignore[no-untyped-def]
    out = [env.reset()]
    for a in actions:
        o, r, d, _ = env.step(a)
        out += [o, r, d]
    return out


def test_obstacle_env_spaces_and_shapes() -> None:
    env = ObstacleVecEnv("swarm4", n_worlds=3, speed_ratio=3.0, seed=0)
    p = make("swarm4").params
    assert env.num_envs == 3 * p.m
    assert env.observation_space.shape == (obstacle_obs_dim(p),)
    assert env.action_space == spaces.Box(-1.0, 1.0, (p.n,), np.float32)
    obs = env.reset()
    assert obs.shape == (12, obstacle_obs_dim(p)) and obs.dtype == np.float32
    o, r, d, infos = env.step(np.zeros((12, 2), np.float32))
    assert o.shape == obs.shape and r.shape == (12,) and r.dtype == np.float32
    assert d.shape == (12,) and d.dtype == bool and len(infos) == 12
    # slot b*m+i is obstacle i of world b: own position feature
    np.testing.assert_allclose(o[5, :2], env.sim.state.obstacles[1, 1] / p.rho0, rtol=1e-6)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full((12, 2), np.nan, np.float32))


def test_step_before_reset_is_an_error() -> None:
    env = ObstacleVecEnv("fig4", n_worlds=1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((2, 2), np.float32))


def test_timeout_auto_reset_with_terminal_observation() -> None:
    env = ObstacleVecEnv("swarm4", n_worlds=2, speed_ratio=3.0, seed=1, overrides={"horizon": 5})
    env.reset()
    for _ in range(4):
        _, _, d, _ = env.step(np.zeros((8, 2), np.float32))
        assert not d.any()
    o, r, d, infos = env.step(np.zeros((8, 2), np.float32))
    assert d.all()
    np.testing.assert_array_equal(r, 0.0)  # timeout, no shaping
    for info in infos:
        assert info["TimeLimit.truncated"] is True and info["outcome"] == Outcome.TIMEOUT
        assert info["terminal_observation"].shape == (env.obs_dim,)
        assert info["terminal_observation"][-1] == pytest.approx(1.0)  # time fraction at the horizon
    assert np.all(o[:, -1] == 0.0)  # fresh episodes
    assert np.all(env.sim.state.outcome == 0) and np.all(env.sim.state.steps == 0)
    assert env.sim.state.seeds.tolist() == [1 * 2**32 + 2, 1 * 2**32 + 3]  # episode seeds from the counter


def test_capture_reward_and_shaping() -> None:
    env = ObstacleVecEnv("fig4", n_worlds=4, speed_ratio=3.0, reward_shaping=1.0, seed=0)
    env.reset()
    phi0 = env.sim.state.phi.copy()
    total = np.zeros(8)
    for _ in range(400):
        _, r, d, infos = env.step(np.zeros((8, 2), np.float32))  # static obstacles: the robot gets through
        total += r
        if d.any():
            i = int(np.flatnonzero(d)[0])
            assert infos[i]["outcome"] == Outcome.CAPTURE and infos[i]["TimeLimit.truncated"] is False
            b = i // 2
            # -1 for the capture; the shaping telescopes to phi_T - phi_0 (phi_T ~ 0 at the target)
            assert total[i] == pytest.approx(-1.0 - phi0[b], abs=0.02)
            assert r[2 * b] == r[2 * b + 1]  # shared by the world's obstacles
            break
    else:
        pytest.fail("no capture within 400 steps")


def test_determinism_per_seed() -> None:
    acts = [np.random.default_rng(0).uniform(-1, 1, (8, 2)).astype(np.float32) for _ in range(30)]
    mk = functools.partial(ObstacleVecEnv, "swarm4", 2, 3.0, None, 1.0)
    a = _rollout(mk(seed=3), acts)
    b = _rollout(mk(seed=3), acts)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = mk(seed=4).reset()
    assert not np.array_equal(a[0], c)
    env = mk(seed=4)
    env.seed(3)  # takes effect at the next reset
    np.testing.assert_array_equal(env.reset(), a[0])


def test_worlds_are_independent_across_auto_resets() -> None:
    """World 0 of a 2-world batch follows the same trajectory as alone, across world 1's auto-reset."""
    nominal = {"nominal": True}  # starts close to each other: world 1 finishes first
    two = ObstacleVecEnv("fig4", n_worlds=2, speed_ratio=3.0, seed=7, overrides=nominal)
    one = ObstacleVecEnv("fig4", n_worlds=1, speed_ratio=3.0, seed=7, overrides=nominal)
    o2, o1 = two.reset(), one.reset()
    np.testing.assert_array_equal(o2[:2], o1)
    other_reset = False
    for _ in range(300):
        o2, _, d2, _ = two.step(np.zeros((4, 2), np.float32))
        o1, _, d1, _ = one.step(np.zeros((2, 2), np.float32))
        if d1.any():
            break
        other_reset |= bool(d2[2:].any())
        np.testing.assert_array_equal(o2[:2], o1)
    assert d1.any() and d2[:2].all()
    assert other_reset, "test set-up: world 1 should finish (and restart) before world 0"


def test_ratio_curriculum() -> None:
    env = ObstacleVecEnv("swarm4", n_worlds=32, speed_ratio=3.0, speed_ratios=[2.0, 3.0], seed=0)
    obs = env.reset()
    r = env.world_ratios
    assert set(np.unique(r)) == {2.0, 3.0}
    np.testing.assert_allclose(obs.reshape(32, 4, -1)[:, 0, -2], 1.0 / r, rtol=1e-6)
    env.step(np.ones((128, 2), np.float32))
    sp = np.linalg.norm(env.sim.state.obstacle_velocity, axis=-1)
    cap = env.sim.params.v_robot_max / r
    assert np.all(sp <= cap[:, None] + 1e-12) and np.all(sp > 0.9 * cap[:, None])
    assert env.sim.params.v_robot_max == pytest.approx(0.3)  # the robot keeps the scenario's speed
    # the keyword's former name plays the same draws, with a warning; both names is an error
    with pytest.warns(FutureWarning, match="ratios is now called speed_ratios"):
        old = ObstacleVecEnv("swarm4", n_worlds=32, speed_ratio=3.0, ratios=[2.0, 3.0], seed=0)
    old.reset()
    np.testing.assert_array_equal(old.world_ratios, r)
    with pytest.raises(TypeError, match="give speed_ratios only"):
        RobotVecEnv("swarm4", n_worlds=2, speed_ratios=[2.0], ratios=[2.0])


def test_robot_env_capture_reward() -> None:
    env = RobotVecEnv("fig4", n_worlds=2, adversary="static", speed_ratio=3.0, seed=0)
    p = make("fig4").params
    obs = env.reset()
    assert obs.shape == (2, robot_obs_dim(p)) and env.action_space.shape == (2,)
    for _ in range(400):
        # straight at the target (observation slice 2:4 is target - robot over rho0)
        rel = obs[:, 2:4]
        act = rel / np.linalg.norm(rel, axis=-1, keepdims=True)
        obs, r, d, infos = env.step(act)
        if d.any():
            i = int(np.flatnonzero(d)[0])
            out = infos[i]["outcome"]
            assert r[i] == {Outcome.CAPTURE: 1.0, Outcome.COLLISION: -1.0, Outcome.TIMEOUT: 0.0}[out]
            assert "terminal_observation" in infos[i]
            return
    pytest.fail("no episode ended")


def test_robot_env_resets_adversary_state_per_world() -> None:
    env = RobotVecEnv("fig3", n_worlds=2, seed=0, overrides={"horizon": 3})  # oscillating obstacles
    env.reset()
    start = env.adversary._start.copy()
    for _ in range(3):
        env.step(np.zeros((2, 2), np.float32))
    np.testing.assert_array_equal(env.adversary._start, env.sim.state.obstacles)  # both restarted
    assert not np.array_equal(env.adversary._start, start)


def test_step_does_not_loop_in_python_over_worlds_much() -> None:
    """A large batch steps in well under a millisecond per world (no per-world Python on the hot path)."""
    import time

    env = ObstacleVecEnv("swarm4", n_worlds=256, speed_ratio=3.0, seed=0)
    env.reset()
    a = np.zeros((1024, 2), np.float32)
    env.step(a)
    t = time.perf_counter()
    for _ in range(5):
        env.step(a)
    assert (time.perf_counter() - t) / 5 < 0.25


# ----------------------------------------------------------------------------------- SuperSuit


class _Toy(ParallelEnv):  # type: ignore[misc]
    """A minimal PettingZoo ParallelEnv: two agents, one space each, fixed-length episodes."""

    metadata = {"name": "toy_v0", "render_modes": [], "is_parallelizable": True}
    render_mode = None

    def __init__(self) -> None:
        self.possible_agents = ["a_0", "a_1"]
        self.agents: list[str] = []
        self._rng = np.random.default_rng()

    _obs_space = spaces.Box(-1, 1, (3,), np.float32)
    _act_space = spaces.Box(-1, 1, (2,), np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def reset(self, seed=None, options=None):  # type: ignore[no-untyped-def]
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.t = 0
        return {a: self._rng.uniform(-1, 1, 3).astype(np.float32) for a in self.agents}, {
            a: {} for a in self.agents
        }

    def step(self, actions):  # type: ignore[no-untyped-def]
        self.t += 1
        obs = {a: self._rng.uniform(-1, 1, 3).astype(np.float32) for a in self.agents}
        trunc = {a: self.t >= 4 for a in self.agents}
        out = (
            obs,
            {a: 1.0 for a in self.agents},
            {a: False for a in self.agents},
            trunc,
            {a: {} for a in self.agents},
        )
        if self.t >= 4:
            self.agents = []
        return out

    def close(self) -> None:
        pass


def test_supersuit_recipe_builds_steps_and_seeds() -> None:
    pytest.importorskip("supersuit")
    v = supersuit_vec_env(_Toy(), n_copies=3, seed=5)
    assert v.num_envs == 6
    first = v.reset()
    o, r, d, infos = v.step(np.zeros((6, 2), np.float32))
    assert o.shape == (6, 3) and r.shape == (6,) and d.shape == (6,) and len(infos) == 6
    with pytest.raises(AttributeError):
        v.seed(0)  # SuperSuit's ConcatVecEnv has no seed(): the reason for set_random_seed + reset(seed)
    w = supersuit_vec_env(_Toy(), n_copies=3, seed=5)
    np.testing.assert_array_equal(w.reset(), first)


def test_supersuit_navgame_env() -> None:
    pytest.importorskip("supersuit")
    pz = pytest.importorskip("navgame.envs.pettingzoo")
    import inspect

    kw = {"scenario": "swarm4", "speed_ratio": 3.0}
    if "robot_agent" in inspect.signature(pz.parallel_env).parameters:
        kw["robot_agent"] = False
    v = supersuit_vec_env(pz.parallel_env(**kw), n_copies=2, seed=0)
    assert v.num_envs == 8
    v.reset()
    o, r, d, infos = v.step(np.zeros((8, 2), np.float32))
    assert o.shape[0] == 8 and r.shape == (8,) and len(infos) == 8


def test_obstacle_distance_shaping_pays_the_robots_distance_gain() -> None:
    """With distance_shaping = w each obstacle earns w (d_t - d_{t-1}) / rho0 per step (d: robot to target center),
    computed here from the simulator's positions before and after each step."""
    from navgame.envs.vec import ObstacleVecEnv

    env = ObstacleVecEnv("swarm4", n_worlds=3, distance_shaping=2.0, reward_shaping=0.0, seed=5)
    env.reset()
    m = env.m
    s = env.sim.state
    rho0 = env.sim.params.rho0
    for _ in range(5):
        d0 = np.linalg.norm(s.robot - s.target, axis=1) / rho0
        _obs, rew, dones, _ = env.step(np.zeros((3 * m, 2), np.float32))
        assert not dones.any()
        d1 = np.linalg.norm(s.robot - s.target, axis=1) / rho0
        np.testing.assert_allclose(rew.reshape(3, m), np.repeat((2.0 * (d1 - d0))[:, None], m, 1), atol=1e-6)
        assert np.abs(d1 - d0).min() > 0  # the robot moved: the term is not trivially zero
    with pytest.raises(ValueError, match="distance_shaping"):
        ObstacleVecEnv("swarm4", n_worlds=1, distance_shaping=float("nan"))


def test_names_that_moved_still_import_from_envs_vec_with_a_warning():
    import warnings

    import navgame.envs.vec as vec
    from navgame.envs.concat import ConcatVecEnv

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert vec.ConcatVecEnv is ConcatVecEnv
    assert any("navgame.envs.concat.ConcatVecEnv" in str(w.message) for w in caught)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        vec.nothing  # noqa: B018
