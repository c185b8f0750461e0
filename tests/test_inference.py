"""The fast path of learned policies (navgame.policies.inference.MeanActions) against SB3's own
``model.predict(obs, deterministic=True)``: the same actions bit for bit on the same observations, and the same
bench rows as the predict path (a reference adversary and robot controller written here, as the code was)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from baselines.ppo_robot import PPORobotController, robot_action_to_velocity
from navgame.bench.tables import csv_text, episode_rows
from navgame.game.rollout import rollout
from navgame.game.scenarios import make
from navgame.policies import make_adversary, make_controller
from navgame.policies.inference import MeanActions, PredictActions, mean_actions
from navgame.policies.learned import PolicyAdversary, load_sb3_model, residual_gated, residual_of
from navgame.sim import BatchSim
from navgame.sim.observations import obstacle_observations, robot_observations

PLAIN = "training/models/ppo_swarm4_r3.zip"
RESIDUAL = "training/models/resid_k10.zip"
ROBOT = "baselines/models/ppo_robot_swarm4.zip"
ROBOT_NF = "baselines/models/ppo_robot_nf_swarm4.zip"
GATED = "training/models/gated_portfolio.zip"


def _predict(model: Any, obs: np.ndarray) -> np.ndarray:
    act, _ = model.predict(obs, deterministic=True)
    return np.asarray(act)


def _observations(model: Any, n: int, seed: int) -> np.ndarray:
    """``n`` observations of the model's size: random ones, wide and narrow, and a few extremes."""
    d = int(model.observation_space.shape[0])
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, d)) * rng.choice([0.1, 1.0, 5.0], size=(n, 1))
    obs[:3] = np.array([0.0, 1.0, -1.0])[:, None]
    return obs.astype(np.float32)


@pytest.mark.parametrize("path", [PLAIN, RESIDUAL, ROBOT, ROBOT_NF])
def test_mean_actions_are_predicts_bit_for_bit(path: str) -> None:
    _check_bit_for_bit(load_sb3_model(path, ""), seed=len(path))


def test_mean_actions_of_a_shared_trunk_are_predicts_bit_for_bit() -> None:
    """The adversary trainer's default network (one MLP read by both heads) takes the fast path too."""
    import gymnasium
    from stable_baselines3 import PPO

    from training.adversary_config import TrainConfig
    from training.ppo import policy_kwargs

    assert TrainConfig().shared_trunk
    env = gymnasium.make("Pendulum-v1")
    model = PPO("MlpPolicy", env, policy_kwargs=policy_kwargs(TrainConfig()), seed=0, device="cpu")
    _check_bit_for_bit(model, seed=3)


def test_mean_actions_of_a_robot_trunk_over_the_geometry_layer_are_predicts_bit_for_bit() -> None:
    """The robot trainer's defaults with the geometry layer (the shared trunk reading it) take the fast path,
    on the robot's own observations."""
    from stable_baselines3 import PPO

    from baselines.robot_config import RobotTrainConfig
    from baselines.robot_env import make_env
    from training.ppo import policy_kwargs

    cfg = RobotTrainConfig(geometry_features=True, n_worlds=4)
    assert cfg.shared_trunk
    env = make_env(cfg)
    model = PPO("MlpPolicy", env, policy_kwargs=policy_kwargs(cfg), seed=0, device="cpu")
    _check_bit_for_bit(model, seed=5)
    env.close()


def _check_bit_for_bit(model: Any, seed: int) -> None:
    fast = mean_actions(model)
    assert isinstance(fast, MeanActions)
    obs = _observations(model, 520, seed=seed)
    for rows in (1, 2, 3, 4, 5, 17, 100, 400, 520):
        got = fast(obs[:rows])
        assert got.dtype == np.float32
        np.testing.assert_array_equal(got, _predict(model, obs[:rows]))
    before = obs.copy()
    rng = np.random.default_rng(1)
    for frac in (0.0, 0.05, 0.5, 0.97):
        live = rng.random(obs.shape[0]) < frac
        got = fast(obs, live)
        np.testing.assert_array_equal(got[live], _predict(model, obs)[live])
        assert np.all(got[~live] == 0.0)
    np.testing.assert_array_equal(obs, before)  # the caller's observations are not touched


def test_mean_actions_on_simulated_observations() -> None:
    """Real observations of a running batch (obstacles with their residual features, the robot's)."""
    sc = make("swarm4", speed_ratio=4.0)
    sim = sc.make_sim()
    seeds = np.arange(40)
    sim.reset(seeds, *sc.sample_start(seeds))
    adv = make_adversary("swarm:nu1=3,nu2=5")
    adv.reset(sim)
    for _ in range(30):
        sim.step(adv.act(sim))
    obs_o = obstacle_observations(sim).reshape(-1, 18)
    plain = load_sb3_model(PLAIN, "")
    np.testing.assert_array_equal(MeanActions(plain)(obs_o), _predict(plain, obs_o))
    robot = load_sb3_model(ROBOT, "")
    obs_r = robot_observations(sim)
    np.testing.assert_array_equal(MeanActions(robot)(obs_r), _predict(robot, obs_r))


def test_stochastic_policies_keep_predict() -> None:
    model = load_sb3_model(PLAIN, "")
    assert isinstance(mean_actions(model, deterministic=False), PredictActions)
    with pytest.raises(ValueError, match="PredictActions"):
        MeanActions(object())


# ---------------------------------------------------------------- the predict path, as it was


def predict_adversary(path: str, base: str | None = None) -> PolicyAdversary:
    """``ppo:PATH[,base=SPEC]`` through ``model.predict`` (the policy as a callable, its residual explicit)."""
    model = load_sb3_model(path, "")
    stored = residual_of(model)
    if stored is None:
        return PolicyAdversary(lambda o: _predict(model, o), name=f"ppo:{path}")
    return PolicyAdversary(
        lambda o: _predict(model, o),
        name=f"ppo:{path}",
        base=stored[0] if base is None else base,
        residual_scale=stored[1],
        gate=residual_gated(model),
    )


class PredictRobot(PPORobotController):
    """The PPO robot's velocity as it was computed through ``model.predict``."""

    def velocity(self, sim: BatchSim) -> np.ndarray:
        s = sim.state
        cur = s.obstacle_velocity.copy()
        prev = self._prev_ov
        if prev is None or prev.shape != cur.shape:
            prev = np.zeros_like(cur)
        prev[s.steps == 0] = 0.0
        s.obstacle_velocity[:] = prev
        try:
            obs = robot_observations(sim, self.nf_k, self.slots)
        finally:
            s.obstacle_velocity[:] = cur
        self._prev_ov = cur
        action, _ = self.model.predict(obs, deterministic=True)
        v = robot_action_to_velocity(np.asarray(action).reshape(obs.shape[0], sim.params.n), sim.v_robot_max)
        v[sim.done] = 0.0
        return v


def _rows(ctrl: Any, adv: Any, ctrl_spec: str, adv_spec: str, episodes: int, **overrides: Any) -> str:
    sc = make("swarm4", speed_ratio=4.0, **overrides)
    eps = np.arange(episodes, dtype=np.int64)
    ep = rollout(sc, ctrl, adv, eps)
    return csv_text(None, episode_rows(ctrl_spec, adv_spec, "swarm4", np.full(episodes, 4.0), eps, ep))


@pytest.mark.parametrize(
    "ctrl, adv",
    [
        (f"ppo:{ROBOT}", "cage"),
        (f"ppo:{ROBOT_NF}", "swarm:nu1=3,nu2=5"),
        ("navfn:k=10", f"ppo:{RESIDUAL}"),
        ("navfn:k=2", f"ppo:{PLAIN}"),
    ],
)
def test_bench_rows_unchanged(ctrl: str, adv: str) -> None:
    """A bench slice (swarm4, ratio 4, full horizon): the same rows by the fast path and by predict."""
    fast_ctrl, ref_ctrl = (
        (PPORobotController(ctrl[4:]), PredictRobot(ctrl[4:])) if ctrl.startswith("ppo:") else (ctrl, ctrl)
    )
    fast_adv, ref_adv = (
        (make_adversary(adv), predict_adversary(adv[4:])) if adv.startswith("ppo:") else (adv, adv)
    )
    fast = _rows(fast_ctrl, fast_adv, ctrl, adv, 24)
    assert fast == _rows(ref_ctrl, ref_adv, ctrl, adv, 24)
    assert fast.count("\n") == 24


def test_gated_residual_rows_unchanged() -> None:
    """The gated residual on portfolio_snare (slow: two episodes, a short horizon)."""
    spec = f"ppo:{GATED},base=portfolio_snare"
    fast = _rows("navfn:k=10", make_adversary(spec), "navfn:k=10", spec, 2, horizon=150)
    ref = _rows("navfn:k=10", predict_adversary(GATED, "portfolio_snare"), "navfn:k=10", spec, 2, horizon=150)
    assert fast == ref


# ---------------------------------------------------------------- the residual's arithmetic, as it was in numpy


def _clip_norm(v: np.ndarray, cap: np.ndarray) -> np.ndarray:
    sp = np.sqrt(np.sum(v * v, axis=-1, keepdims=True))
    return v * np.where(sp > cap, cap / np.where(sp > 0, sp, 1.0), 1.0)


def _features_numpy(base: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    cap = vmax[:, None, None]
    return np.clip(_clip_norm(base, cap) / np.maximum(cap, 1e-300), -1.0, 1.0).astype(np.float32)


def _compose_numpy(
    base: np.ndarray, act: np.ndarray, scale: float, vmax: np.ndarray, gate: Any
) -> np.ndarray:
    cap = vmax[:, None, None]
    delta = float(scale) * np.clip(np.asarray(act, dtype=np.float64), -1.0, 1.0) * cap
    if gate is not None:
        delta = np.where(np.asarray(gate, bool)[:, None, None], delta, 0.0)
    v = _clip_norm(_clip_norm(base, cap) + delta, cap)
    return np.where(np.any(delta != 0.0, axis=-1, keepdims=True), v, base)


@pytest.mark.parametrize("n", [2, 3])
def test_residual_kernels_are_the_numpy_expressions(n: int) -> None:
    from types import SimpleNamespace

    from navgame.policies.learned import compose_residual, residual_features

    rng = np.random.default_rng(n)
    B, m = 300, 4
    vmax = rng.uniform(0.01, 0.3, B)
    vmax[:3] = [0.0, 1e-310, 0.3]
    base = rng.normal(size=(B, m, n)) * rng.choice([0.001, 0.1, 1.0], size=(B, m, 1))
    base[5, 1] = 0.0
    act = rng.normal(size=(B, m, n)) * 1.5
    act[7] = 0.0
    act[8, 2, 0] = -0.0
    sim = SimpleNamespace(v_obstacle_max=vmax)
    np.testing.assert_array_equal(residual_features(base, sim), _features_numpy(base, vmax))  # type: ignore[arg-type]
    gate = rng.random(B) < 0.5
    for g in (None, gate):
        got = compose_residual(base, act, 0.5, sim, g)  # type: ignore[arg-type]
        np.testing.assert_array_equal(got, _compose_numpy(base, act, 0.5, vmax, g))
    f32 = act.astype(np.float32)
    got = compose_residual(base, f32, 0.3, sim)  # type: ignore[arg-type]
    np.testing.assert_array_equal(got, _compose_numpy(base, f32, 0.3, vmax, None))


def test_a_played_ppo_robot_can_be_forecast():
    """The portfolio and the union forecast on deep copies of the game, the robot's controller included: a PPO
    robot that has run (and so holds its fast inference path) copies, and the copy acts as the original."""
    import copy

    sc = make("swarm4", speed_ratio=4.0, horizon=150)
    seeds = 777_000_000 + np.arange(3)
    alone = rollout(sc, "ppo:baselines/models/ppo_robot_swarm4.zip", "cage", seeds)
    union = rollout(sc, "ppo:baselines/models/ppo_robot_swarm4.zip", "union:members=cage", seeds)
    np.testing.assert_array_equal(union.outcome, alone.outcome)
    np.testing.assert_array_equal(union.min_clearance, alone.min_clearance)
    ctrl = make_controller("ppo:baselines/models/ppo_robot_swarm4.zip")
    sim = sc.make_sim(ctrl)
    sim.reset(seeds, *sc.sample_start(seeds))
    first = ctrl.velocity(sim)
    twin = copy.deepcopy(sim)
    np.testing.assert_array_equal(twin.controller.velocity(twin), first)
