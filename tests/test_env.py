"""The PettingZoo environment: API conformance, seeding, rewards, events, validation, fast path = reference."""

from __future__ import annotations

import warnings

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test, seed_test
from pettingzoo.test.max_cycles_test import max_cycles_test

import navgame.envs.pettingzoo as navenv
from navgame.envs.pettingzoo import ROBOT, env, parallel_env
from navgame.sim import Outcome
from navgame.sim.observations import obstacle_obs_dim, robot_obs_dim

FAR = {"obstacles": [[-0.6, 0.0], [0.6, 0.0]]}  # fig4 obstacles moved off the robot-target line


def _toward(obs: np.ndarray, lo: int, n: int = 2) -> np.ndarray:
    """Unit action along the observation slice [lo, lo + n) (a relative position)."""
    d = obs[lo : lo + n].astype(np.float64)
    return (d / np.linalg.norm(d)).astype(np.float32)


# ------------------------------------------------------------------------------------- PettingZoo tests


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"robot_agent": True}, {"robot_agent": True, "adversary": "swarm"}, {"scenario": "random", "n": 3}],
    ids=["obstacles", "obstacles+robot", "robot-vs-swarm", "random-3d"],
)
def test_parallel_api(kwargs: dict) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the api test passes reset options navgame does not know
        parallel_api_test(parallel_env(**kwargs), num_cycles=150)


def test_aec_api() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        api_test(env(scenario="fig4", robot_agent=True), num_cycles=100)


def test_seed_tests() -> None:
    parallel_seed_test(lambda: parallel_env("fig3", robot_agent=True), num_cycles=60)
    seed_test(lambda: env(scenario="fig4"), num_cycles=60)


def test_render_test() -> None:
    def fn(render_mode: str | None = None) -> object:
        return env(scenario="fig4", render_mode=render_mode, max_steps=30)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "human" under Agg: FigureCanvasAgg is non-interactive
        render_test(fn, custom_tests={"rgb_array": lambda im: im.shape == (400, 400, 3) and im.std() > 0})


def test_max_cycles() -> None:
    max_cycles_test(navenv)
    e = parallel_env("fig4", max_steps=5)
    e.reset(seed=0)
    for i in range(5):
        assert e.agents, f"episode ended early at step {i}"
        _, rew, term, trunc, info = e.step({a: np.zeros(2, np.float32) for a in e.agents})
    assert e.agents == []
    assert all(trunc.values()) and not any(term.values())
    assert info["obstacle_0"]["outcome"] == Outcome.TIMEOUT and info["obstacle_0"]["steps"] == 5
    assert rew == {"obstacle_0": 0.0, "obstacle_1": 0.0}
    with pytest.raises(RuntimeError, match="reset"):
        e.step({})


# -------------------------------------------------------------------------------------- agents, spaces


def test_agent_lists_and_spaces() -> None:
    e = parallel_env("swarm4")
    assert e.possible_agents == [f"obstacle_{j}" for j in range(4)]
    e2 = parallel_env("swarm4", robot_agent=True)
    assert e2.possible_agents == [f"obstacle_{j}" for j in range(4)] + [ROBOT]
    e3 = parallel_env("swarm4", robot_agent=True, adversary="swarm:nu1=3,nu2=5")
    assert e3.possible_agents == [ROBOT]
    e4 = parallel_env("swarm4", robot_agent=True, adversary="scenario")
    assert e4.adversary is not None and e4.adversary.name == "swarm"
    p = e2.params
    for a in e2.possible_agents:
        assert e2.observation_space(a) is e2.observation_space(a)
        assert e2.action_space(a) is e2.action_space(a)
        assert e2.action_space(a).shape == (2,)
    assert e2.observation_space("obstacle_0").shape == (obstacle_obs_dim(p),)
    assert e2.observation_space(ROBOT).shape == (robot_obs_dim(p),)
    assert e2.observation_space("obstacle_0") is not e2.observation_space("obstacle_1")
    obs, infos = e2.reset(seed=1)
    assert e2.agents == e2.possible_agents and set(obs) == set(infos) == set(e2.agents)
    for a, o in obs.items():
        assert o.dtype == np.float32 and e2.observation_space(a).contains(o)
    assert infos[ROBOT]["outcome"] == Outcome.RUNNING and infos[ROBOT]["steps"] == 0
    assert e2.state().shape == e2.state_space.shape
    with pytest.raises(KeyError, match="unknown agent"):
        e2.action_space("obstacle_9")


def test_argument_errors() -> None:
    with pytest.raises(ValueError, match="robot_agent=True"):
        parallel_env("fig4", adversary="swarm")
    with pytest.raises(TypeError, match="unknown override"):
        parallel_env("fig4", horizn=10)
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("fig4", render_mode="ansi")
    with pytest.raises(ValueError, match="unknown scenario"):
        parallel_env("fig9")


# ----------------------------------------------------------------------------------- rewards and events


def test_capture_navfn_robot_zero_sum() -> None:
    e = parallel_env("fig4", speed_ratio=10.0)
    e.reset(seed=0)
    still = {a: np.zeros(2, np.float32) for a in e.agents}
    for _ in range(400):
        _, rew, term, trunc, info = e.step(still)
        if not e.agents:
            break
    assert info["obstacle_0"]["outcome"] == Outcome.CAPTURE
    assert all(term.values()) and not any(trunc.values())
    assert rew == {"obstacle_0": -1.0, "obstacle_1": -1.0}


def test_capture_robot_agent_zero_sum() -> None:
    e = parallel_env("fig4", robot_agent=True, speed_ratio=5.0)
    obs, _ = e.reset(seed=0, options=FAR)
    while e.agents:
        acts = {a: np.zeros(2, np.float32) for a in e.agents}
        acts[ROBOT] = _toward(obs[ROBOT], 2)  # the target, relative to the robot
        obs, rew, term, _, info = e.step(acts)
    assert info[ROBOT]["outcome"] == Outcome.CAPTURE and all(term.values())
    assert rew[ROBOT] == 1.0
    assert all(rew[a] == -rew[ROBOT] for a in e.obstacle_agents)


def test_collision_reported() -> None:
    e = parallel_env("fig4", robot_agent=True, collision_reward=2.0)
    obs, _ = e.reset(seed=3)
    steps = 0
    while e.agents:
        acts = {a: np.zeros(2, np.float32) for a in e.agents}  # the robot stands still
        acts["obstacle_0"] = _toward(obs["obstacle_0"], 2)  # the robot, relative to obstacle 0
        obs, rew, term, _, info = e.step(acts)
        steps += 1
    inf = info[ROBOT]
    assert inf["outcome"] == Outcome.COLLISION and inf["collided_with"] == 1  # obstacle 0
    assert all(term.values()) and inf["phi"] == 1.0 and inf["steps"] == steps
    assert inf["min_clearance"] <= 1e-8  # contact distance (navgame.sim.batch._CONTACT * rho0)
    assert rew == {"obstacle_0": 2.0, "obstacle_1": 2.0, ROBOT: -1.0}


def test_boundary_collision() -> None:
    e = parallel_env("fig4", robot_agent=True, adversary="static")
    e.reset(seed=0)
    while e.agents:
        _, rew, _, _, info = e.step({ROBOT: np.array([0.0, -1.0], np.float32)})
    assert info[ROBOT]["outcome"] == Outcome.COLLISION and info[ROBOT]["collided_with"] == 0
    assert rew == {ROBOT: -1.0}


def test_shaping_is_zero_sum_and_potential_based() -> None:
    s = 3.0
    e = parallel_env("fig4", robot_agent=True, reward_shaping=s, max_steps=60)
    obs, info = e.reset(seed=5)
    phi0 = info[ROBOT]["phi"]
    rng = np.random.default_rng(0)
    total = 0.0
    while e.agents:
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in e.agents}
        obs, rew, term, trunc, info = e.step(acts)
        for a in e.obstacle_agents:
            assert rew[a] == -rew[ROBOT]
        total += rew["obstacle_0"]
    event = {Outcome.CAPTURE: -1.0, Outcome.COLLISION: 1.0}.get(info[ROBOT]["outcome"], 0.0)
    assert total == pytest.approx(s * (info[ROBOT]["phi"] - phi0) + event, abs=1e-9)


# ------------------------------------------------------------------------------------------ validation


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.array([np.nan, 0.0], np.float32), "NaN or inf"),
        (np.array([np.inf, 0.0]), "NaN or inf"),
        (np.zeros(3, np.float32), "shape"),
        (np.zeros((1, 2), np.float32), "shape"),
        ("left", "shape"),
    ],
)
def test_bad_actions(bad: object, match: str) -> None:
    e = parallel_env("fig4", robot_agent=True)
    e.reset(seed=0)
    for victim in ("obstacle_1", ROBOT):
        acts = {a: np.zeros(2, np.float32) for a in e.agents}
        acts[victim] = bad
        with pytest.raises(ValueError, match=match) as exc:
            e.step(acts)
        assert victim in str(exc.value)
    assert e.sim.state.steps[0] == 0  # nothing was stepped
    e.step({a: [0.1, 0.2] for a in e.agents})  # lists are fine


def test_missing_and_unknown_agents() -> None:
    e = parallel_env("fig4")
    e.reset(seed=0)
    with pytest.raises(ValueError, match="obstacle_1"):
        e.step({"obstacle_0": np.zeros(2)})
    with pytest.raises(ValueError, match="robot"):
        e.step({"obstacle_0": np.zeros(2), "obstacle_1": np.zeros(2), "robot": np.zeros(2)})
    with pytest.raises(ValueError, match="obstacle_1"):
        e.step({"obstacle_0": np.zeros(2), "obstacle_2": np.zeros(2)})


# -------------------------------------------------------------------------------------------- seeding


def _trajectory(e: navenv.NavGameParallelEnv, seed: int | None, n: int = 40) -> list:
    obs, infos = e.reset(seed=seed)
    rng = np.random.default_rng(11)
    out = [(obs, infos)]
    for _ in range(n):
        if not e.agents:
            break
        out.append(e.step({a: rng.uniform(-1, 1, e.params.n).astype(np.float32) for a in e.agents}))
    return out


def _same(a: object, b: object) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    return a == b or (a != a and b != b)


def test_same_seed_same_episode() -> None:
    e1, e2 = parallel_env("fig3", robot_agent=True), parallel_env("fig3", robot_agent=True)
    assert _same(_trajectory(e1, 7), _trajectory(e2, 7))
    assert e1.episode_seed == 7
    assert not _same(_trajectory(e1, 8)[0], _trajectory(e2, 9)[0])
    # unseeded resets after a seeded one are reproducible too
    e1.reset(seed=3)
    e2.reset(seed=3)
    assert _same(_trajectory(e1, None), _trajectory(e2, None))
    assert e1.episode_seed == e2.episode_seed != 3
    # unseeded starts are sampled in blocks: each is the start of its episode seed alone
    for _ in range(40):
        e1.reset()
        r, o, t = e1.scenario.sample_start([e1.episode_seed])
        s = e1.sim.state
        assert np.array_equal(s.robot, r) and np.array_equal(s.obstacles, o) and np.array_equal(s.target, t)


def test_options_override_start() -> None:
    e = parallel_env("fig4")
    with pytest.warns(UserWarning, match="ignored"):
        obs, _ = e.reset(seed=0, options={"obstacles": [[-0.6, 0.0], [0.6, 0.0]], "bogus": 1})
    assert np.allclose(e.sim.state.obstacles[0], [[-0.6, 0.0], [0.6, 0.0]])
    assert np.allclose(obs["obstacle_0"][:2], [-0.6, 0.0])


# ------------------------------------------------------------------- the env is BatchSim + navgame.sim.observations


@pytest.mark.parametrize("scenario", ["fig4", "swarm4", "sphero_lab"])
def test_env_is_a_thin_adapter_over_batchsim(scenario: str) -> None:
    """Stepping the env equals stepping a BatchSim of one world with the same velocities, and its
    observations are the positions recomputed by hand (independent of navgame.sim.observations)."""
    e = parallel_env(scenario)
    obs, _ = e.reset(seed=3)
    sc = e.scenario
    sim = sc.make_sim()
    sim.reset([3], *sc.sample_start([3]))
    p = sc.params
    rng = np.random.default_rng(5)
    for _ in range(60):
        if not e.agents:
            break
        acts = {a: rng.uniform(-1, 1, p.n).astype(np.float32) for a in e.agents}
        obs, rewards, term, trunc, infos = e.step(acts)
        sim.step(np.stack([acts[a] for a in e.obstacle_agents])[None].astype(np.float64) * p.v_obstacle_max)
        s = sim.state
        assert np.array_equal(e.sim.state.robot, s.robot) and np.array_equal(
            e.sim.state.obstacles, s.obstacles
        )
        for i, a in enumerate(e.obstacle_agents):
            o = obs[a]
            np.testing.assert_allclose(o[: p.n], s.obstacles[0, i] / p.rho0, rtol=1e-6, atol=1e-7)
            np.testing.assert_allclose(
                o[p.n : 2 * p.n], (s.robot[0] - s.obstacles[0, i]) / p.rho0, rtol=1e-6, atol=1e-7
            )
            np.testing.assert_allclose(
                o[2 * p.n : 3 * p.n], (s.target[0] - s.obstacles[0, i]) / p.rho0, rtol=1e-6, atol=1e-7
            )
        assert infos[e.obstacle_agents[0]]["outcome"] == int(s.outcome[0])


def test_render_rgb_and_contours() -> None:
    e = parallel_env("fig4", render_mode="rgb_array", render_contours=True)
    e.reset(seed=0)
    for _ in range(3):
        e.step({a: np.zeros(2, np.float32) for a in e.agents})
    im = e.render()
    assert im.shape == (400, 400, 3) and im.dtype == np.uint8
    e.close()
    with pytest.warns(UserWarning, match="render_mode"):
        assert parallel_env("fig4").render() is None  # no render_mode: a warning, no image
