"""Residual learned adversaries: a PPO correction on top of a scripted base strategy (``--base SPEC``).

The composition (navgame.policies.learned: compose_residual, residual_features, PolicyAdversary with a base),
its training env (ObstacleVecEnv(base=...)), the trainer (training.adversary: TrainConfig.base,
residual_scale, the zero-initialised action mean) and the self-describing model (``navgame_residual`` in the
zip, read back by ``ppo:PATH``)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from navgame.envs.vec import ObstacleVecEnv
from navgame.game.rollout import rollout
from navgame.game.scenarios import make
from navgame.policies import Adversary, make_adversary
from navgame.policies.adversaries import clip_norm
from navgame.policies.learned import (
    RESIDUAL_ATTR,
    PolicyAdversary,
    compose_residual,
    residual_features,
    residual_of,
)
from navgame.registry import RegistryError
from navgame.sim.observations import obstacle_obs_dim
from training.adversary_config import TrainConfig
from training.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "training" / "configs" / "tiny.toml"


def _args(*argv: str):  # type: ignore[no-untyped-def]
    from navgame.cli import build_parser

    return build_parser().parse_args(["train-adversary", *argv])


class Constant(Adversary):
    """Every obstacle asks for ``gain`` times its world's cap along ``direction`` (gain > 1: more than the cap)."""

    name = "constant"

    def __init__(self, direction: tuple[float, float], gain: float) -> None:
        self.direction = np.asarray(direction, dtype=np.float64)
        self.gain = gain

    def act(self, sim):  # type: ignore[no-untyped-def]
        return np.broadcast_to(
            self.gain * sim.v_obstacle_max[:, None, None] * self.direction, sim.state.obstacles.shape
        ).copy()


def _sim(B: int = 3, ratios: tuple[float, ...] = (2.0, 3.0, 5.0)):  # type: ignore[no-untyped-def]
    sc = make("swarm4")
    sim = sc.make_sim()
    seeds = np.arange(B, dtype=np.int64)
    sim.reset(seeds, *sc.sample_start(seeds))
    sim.set_speed_caps(np.arange(B), v_obstacle_max=sc.params.v_robot_max / np.asarray(ratios[:B]))
    return sim


def _untrained_residual(path: Path, base: str, scale: float = 0.5) -> Path:
    """A fresh residual PPO model, set up as the trainer does, saved to ``path``."""
    from stable_baselines3 import PPO

    from training.adversary import make_residual

    cfg = TrainConfig(base=base, residual_scale=scale)
    env = ObstacleVecEnv("swarm4", n_worlds=1, base=base, residual_scale=scale)
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, device="cpu", seed=0)
    make_residual(model, cfg, fresh=True)
    model.save(str(path))
    return path


# ------------------------------------------------------------------------------ the composition


def test_residual_shifts_the_velocity_and_caps_its_norm() -> None:
    """A residual action of +1 moves the base's (capped) velocity by ``scale * cap`` along that axis; the sum
    is norm-capped at the cap; the observation holds the base's capped velocity over the cap."""
    sim = _sim()
    cap = sim.v_obstacle_max[:, None, None]
    B, m, n = sim.state.obstacles.shape
    # base: half the cap along x; residual +1 along y at scale 0.5 -> (0.5, 0.5) cap, inside the cap
    base = Constant((1.0, 0.0), 0.5).act(sim)
    up = np.zeros((B, m, n))
    up[..., 1] = 1.0
    v = compose_residual(base, up, 0.5, sim)
    np.testing.assert_allclose(v, np.broadcast_to(cap * np.array([0.5, 0.5]), v.shape), rtol=1e-12)
    # scale 1: (0.5, 1) cap is longer than the cap -> capped, direction kept
    v = compose_residual(base, up, 1.0, sim)
    want = cap * np.array([0.5, 1.0]) / np.hypot(0.5, 1.0)
    np.testing.assert_allclose(v, np.broadcast_to(want, v.shape), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), np.broadcast_to(cap[..., 0], (B, m)), rtol=1e-12)
    # a base asking for 3x the cap counts as the cap (what the simulator would do with it), so the residual
    # is not drowned: (1, 0.5) cap, capped
    big = Constant((1.0, 0.0), 3.0).act(sim)
    v = compose_residual(big, up, 0.5, sim)
    want = cap * np.array([1.0, 0.5]) / np.hypot(1.0, 0.5)
    np.testing.assert_allclose(v, np.broadcast_to(want, v.shape), rtol=1e-12)
    # actions beyond [-1, 1] are clipped as SB3 would
    np.testing.assert_array_equal(
        compose_residual(base, 7 * up, 0.5, sim), compose_residual(base, up, 0.5, sim)
    )
    # zero residual: the base's own command, untouched
    assert compose_residual(big, np.zeros((B, m, n)), 0.5, sim) is not big
    np.testing.assert_array_equal(compose_residual(big, np.zeros((B, m, n)), 0.5, sim), big)
    # features: capped base over the cap
    np.testing.assert_allclose(residual_features(big, sim), np.broadcast_to([1.0, 0.0], (B, m, n)), atol=1e-7)
    np.testing.assert_allclose(
        residual_features(base, sim), np.broadcast_to([0.5, 0.0], (B, m, n)), atol=1e-7
    )
    np.testing.assert_array_equal(clip_norm(base, cap), base)


def test_policy_adversary_and_env_compose_the_same_way() -> None:
    """PolicyAdversary(base=...) with a constant action and ObstacleVecEnv(base=...) stepping the same
    action command the same velocities; the env's observation ends with the base features."""
    base = Constant((0.0, 1.0), 2.0)
    env = ObstacleVecEnv(
        "swarm4", n_worlds=3, speed_ratios=[2.0, 3.0, 5.0], seed=4, base=base, residual_scale=0.5
    )
    p = make("swarm4").params
    assert env.observation_space.shape == (obstacle_obs_dim(p) + p.n,)
    np.testing.assert_array_equal(env.observation_space.low[-p.n :], -1.0)
    np.testing.assert_array_equal(env.observation_space.high[-p.n :], 1.0)
    assert np.isinf(env.observation_space.low[0])
    obs = env.reset()
    np.testing.assert_allclose(obs[:, -2:], np.tile([0.0, 1.0], (env.num_envs, 1)), atol=1e-7)
    a = np.tile(np.array([[1.0, 0.0]], np.float32), (env.num_envs, 1))
    adv = PolicyAdversary(lambda o: np.tile([1.0, 0.0], (o.shape[0], 1)), base=base, residual_scale=0.5)
    want = adv.act(env.sim)
    cap = env.sim.v_obstacle_max[:, None, None]
    np.testing.assert_allclose(
        want, np.broadcast_to(cap * np.array([0.5, 1.0]) / np.hypot(0.5, 1.0), want.shape), rtol=1e-12
    )
    env.step(a)
    np.testing.assert_allclose(env.sim.state.obstacle_velocity, want, rtol=1e-12)


def _recorded(sc, adversary, seeds, caps):  # type: ignore[no-untyped-def]
    """The rollout's episodes and its trajectory (robot and obstacles after every step)."""
    traj: list[np.ndarray] = []

    def record(sim) -> None:  # type: ignore[no-untyped-def]
        traj.append(np.concatenate([sim.state.robot.ravel(), sim.state.obstacles.ravel()]))

    ep = rollout(sc, "navfn:k=10", adversary, seeds, v_obstacle_max=caps, on_step=record)
    return ep, np.array(traj)


def test_untrained_residual_model_plays_its_base_bit_for_bit(tmp_path: Path) -> None:
    """An untrained residual model (zero action mean) run through ``ppo:PATH`` gives exactly the base's
    episodes: the same outcomes and the same trajectories, bit for bit, at mixed per-world speed ratios."""
    sc = make("swarm4", horizon=150)
    seeds = np.arange(100, 108, dtype=np.int64)
    ratios = np.array([1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 6.0, 8.0])  # both sides of switch's threshold
    caps = sc.params.v_robot_max / ratios
    for base in ("switch", "cupguard"):
        path = _untrained_residual(tmp_path / f"{base}.zip", base)
        adv = make_adversary(f"ppo:{path}")
        assert isinstance(adv, PolicyAdversary) and adv.base_spec == base and adv.residual_scale == 0.5
        (e0, t0), (e1, t1) = (_recorded(sc, a, seeds, caps) for a in (base, adv))
        assert t0.shape == t1.shape and t0.shape[0] > 10
        np.testing.assert_array_equal(t0, t1)
        for f in ("outcome", "steps", "t", "min_clearance", "phi", "collided_with"):
            np.testing.assert_array_equal(getattr(e0, f), getattr(e1, f))


def test_env_with_zero_actions_plays_the_base() -> None:
    """The training env stepping zero actions plays the base exactly: each world's first episode ends as
    the base's rollout from the same seed and ratio does."""
    from navgame.envs.batch import LogUniform

    env = ObstacleVecEnv(
        "swarm4", n_worlds=4, speed_ratios=LogUniform(1.5, 6.0), seed=2, base="switch",
        overrides={"horizon": 80}, controller="navfn:k=10",
    )  # fmt: skip
    env.reset()
    seeds = env.sim.state.seeds.copy()
    caps = env.sim.v_obstacle_max.copy()
    first: dict[int, dict] = {}
    while len(first) < env.n_worlds:
        _, _, d, infos = env.step(np.zeros((env.num_envs, 2), np.float32))
        for b in range(env.n_worlds):
            if d[b * env.m] and b not in first:
                first[b] = infos[b * env.m]
    ep = rollout(make("swarm4", horizon=80), "navfn:k=10", "switch", seeds, v_obstacle_max=caps)
    assert [first[b]["outcome"] for b in range(4)] == ep.outcome.tolist()
    assert [first[b]["steps"] for b in range(4)] == ep.steps.tolist()
    assert [first[b]["phi"] for b in range(4)] == ep.phi.tolist()


def test_a_per_world_reset_reaches_a_residuals_base() -> None:
    """A residual's base with per-world state (oscillate) is reset only in the worlds that restart."""
    from navgame.sim import reset_hook

    sc = make("fig3")
    sim = sc.make_sim()
    seeds = np.arange(2, dtype=np.int64)
    sim.reset(seeds, *sc.sample_start(seeds))
    adv = PolicyAdversary(lambda o: np.zeros((o.shape[0], 2)), base="oscillate")
    adv.reset(sim)
    assert adv.base is not None
    start = adv.base._start.copy()  # noqa: SLF001 - the oscillating adversary's per-world state
    sim.step(np.ones_like(sim.state.obstacles))
    reset_hook(adv, sim, np.array([True, False]))
    now = adv.base._start  # noqa: SLF001
    np.testing.assert_array_equal(now[1], start[1])
    np.testing.assert_array_equal(now[0], sim.state.obstacles[0])


# ----------------------------------------------------------------------------------- training


def test_tiny_residual_training_writes_a_self_describing_model(tmp_path: Path) -> None:
    """``navgame train-adversary --base switch --residual-scale 0.3`` writes checkpoints and a model whose zip
    stores the base; it loads as ``ppo:PATH`` with that base; resume keeps it; the fresh policy was the base."""
    from stable_baselines3 import PPO

    from training.adversary import run
    from training.evaluate import evaluate_adversary
    from training.runs import latest_checkpoint

    out = tmp_path / "run"
    argv = ["--config", str(TINY), "--base", "switch", "--residual-scale", "0.3", "--ratio-range", "2,8"]
    assert run(_args(*argv, "--timesteps", "200", "--out", str(out), "--no-progress")) == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["config"]["base"] == "switch" and meta["config"]["residual_scale"] == 0.3
    assert "--base switch --residual-scale 0.3" in meta["command"]
    for f in (out / "model.zip", latest_checkpoint(out)):
        assert f is not None
        with zipfile.ZipFile(f) as z:
            data = json.loads(z.read("data"))
        assert data[RESIDUAL_ATTR] == {"base": "switch", "scale": 0.3}
    model = PPO.load(str(out / "model.zip"), device="cpu")
    assert residual_of(model) == ("switch", 0.3)
    assert model.observation_space.shape == (obstacle_obs_dim(make("swarm4").params) + 2,)
    adv = make_adversary(f"ppo:{out / 'model.zip'}")
    assert isinstance(adv, PolicyAdversary) and adv.base_spec == "switch" and adv.residual_scale == 0.3
    res = evaluate_adversary(adv, "swarm4", 3.0, episodes=3, seed=0, horizon=20, robot="navfn:k=10")
    assert res.episodes == 3

    # resume: the checkpoint's attribute survives into the resumed model
    assert run(_args("--timesteps", "384", "--out", str(out), "--resume", "--no-progress")) == 0
    model = PPO.load(str(out / "model.zip"), device="cpu")
    assert model.num_timesteps == 384 and residual_of(model) == ("switch", 0.3)


def test_fresh_residual_policy_is_zero_with_small_log_std(tmp_path: Path) -> None:
    """The trainer's fresh residual policy: deterministic action exactly 0, log std -1.5 unless given."""
    from training import ppo
    from training.adversary import make_env, make_residual

    cfg = TrainConfig.from_toml(TINY).replace(base="cage")
    env = make_env(cfg)
    model = ppo.open_model(cfg, env, tmp_path, None)
    make_residual(model, cfg, fresh=True)
    assert float(model.policy.log_std.detach().max()) == pytest.approx(-1.5)
    obs = env.reset()
    act, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(act, 0.0)
    assert TrainConfig(base="cage", log_std_init=-0.5).initial_log_std() == -0.5
    assert TrainConfig().initial_log_std() == 0.0


# --------------------------------------------------------------------------------- bad inputs


def test_bad_residual_inputs_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from navgame.cli import main

    with pytest.raises(ConfigError, match="base='nosuch' is not an adversary spec: unknown adversary"):
        TrainConfig.from_dict({"base": "nosuch"})
    with pytest.raises(ConfigError, match="unknown option.*'foo'"):
        TrainConfig.from_dict({"base": "switch:foo=1"})
    for bad in (0.0, -0.5, float("inf")):
        with pytest.raises(ConfigError, match="out of range: residual_scale"):
            TrainConfig.from_dict({"base": "switch", "residual_scale": bad})
    with pytest.raises(ConfigError, match="exclude each other"):
        TrainConfig.from_dict({"base": "switch", "imitate": "intercept"})
    with pytest.raises(ConfigError, match="base must be a spec string"):
        TrainConfig.from_dict({"base": 3})
    for argv, says in (
        (["--base", "nosuch"], "unknown adversary 'nosuch'"),
        (["--base", "switch", "--residual-scale", "0"], "residual_scale=0.0"),
        (["--base", "switch", "--imitate", "intercept"], "exclude each other"),
    ):
        out = tmp_path / "x"
        assert main(["train-adversary", *argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and "\n" not in err, err
        assert not out.exists()
    with pytest.raises(RegistryError, match="unknown adversary 'nosuch'"):
        ObstacleVecEnv("swarm4", n_worlds=1, base="nosuch")
    with pytest.raises(ValueError, match="residual_scale must be a finite number > 0"):
        ObstacleVecEnv("swarm4", n_worlds=1, base="switch", residual_scale=0.0)
    with pytest.raises(ValueError, match="residual_scale must be a finite number > 0"):
        PolicyAdversary(lambda o: o, base="switch", residual_scale=-1.0)


def test_obs_dim_mismatch_and_malformed_attribute_read_well(tmp_path: Path) -> None:
    path = _untrained_residual(tmp_path / "m.zip", "intercept")
    adv = make_adversary(f"ppo:{path}")
    with pytest.raises(ValueError) as err:
        rollout(make("fig4"), None, adv, np.arange(2))  # 2 obstacles; the model saw 4
    msg = str(err.value)
    assert "with 4 obstacles" in msg and "residual on 'intercept'" in msg and "2 obstacles in 2-D" in msg, msg

    class Fake:
        navgame_residual = {"base": "switch"}

    with pytest.raises(ValueError, match="malformed navgame_residual"):
        PolicyAdversary(Fake())
    Fake.navgame_residual = {"base": "nosuch", "scale": 0.5}
    with pytest.raises(ValueError, match="residual on base 'nosuch'.*unknown adversary"):
        PolicyAdversary(Fake())


# --------------------------------------------------------------------------------- gated residuals

CHEAP_PORTFOLIO = "portfolio:members=intercept+cage,replan=0"


def test_tiny_gated_training_stores_the_gate_and_plays_the_base_where_it_blocks(tmp_path: Path) -> None:
    """``--residual-gate`` on a portfolio base: the run's command and config say so, the model's zip stores
    ``"gate": true``, ``ppo:PATH`` plays it gated, and in the training env the correction is zero exactly in the
    worlds the portfolio forecasts a block (the obstacles move at the base's own velocity there)."""
    from stable_baselines3 import PPO

    from navgame.policies.learned import residual_gated
    from training.adversary import run

    out = tmp_path / "run"
    argv = ["--config", str(TINY), "--base", CHEAP_PORTFOLIO, "--residual-gate", "--ratio-range", "2,4"]
    assert run(_args(*argv, "--timesteps", "100", "--out", str(out), "--no-progress")) == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["config"]["residual_gate"] is True and "--residual-gate" in meta["command"]
    with zipfile.ZipFile(out / "model.zip") as z:
        assert json.loads(z.read("data"))[RESIDUAL_ATTR] == {
            "base": CHEAP_PORTFOLIO,
            "scale": 0.5,
            "gate": True,
        }
    model = PPO.load(str(out / "model.zip"), device="cpu")
    assert residual_gated(model)
    adv = make_adversary(f"ppo:{out / 'model.zip'}")
    assert isinstance(adv, PolicyAdversary) and adv.gate and adv.base_spec == CHEAP_PORTFOLIO

    env = ObstacleVecEnv(
        "swarm4", n_worlds=6, speed_ratios=[2.0, 4.0], seed=3, base=CHEAP_PORTFOLIO, residual_gate=True
    )
    env.reset()
    pf = env.base
    assert pf is not None
    blocked = np.asarray(pf.blocked).copy()
    assert blocked.shape == (6,) and blocked.any() and not blocked.all()  # the case discriminates
    base_v = clip_norm(
        np.asarray(pf.act(env.sim)), env.sim.v_obstacle_max[:, None, None]
    )  # planned: no replan
    env.step(np.ones((env.num_envs, 2), np.float32))
    v = env.sim.state.obstacle_velocity
    cap = env.sim.v_obstacle_max[:, None, None]
    want = np.where(blocked[:, None, None], base_v, clip_norm(base_v + 0.5 * cap, cap))
    np.testing.assert_allclose(v, want, rtol=1e-12, atol=1e-15)


def test_a_residual_plays_on_another_base_with_its_own_scale_and_gate(tmp_path: Path) -> None:
    """``ppo:PATH,base=SPEC`` replaces a residual model's base and keeps its scale; a plain model refuses it."""
    path = _untrained_residual(tmp_path / "m.zip", "switch", scale=0.3)
    adv = make_adversary(f"ppo:{path},base=cupguard")
    assert isinstance(adv, PolicyAdversary) and adv.base_spec == "cupguard" and adv.residual_scale == 0.3
    assert not adv.gate and adv.spec() == f"ppo:{path},base=cupguard"
    sc = make("swarm4", horizon=80)
    seeds = np.arange(5, dtype=np.int64)
    e0, e1 = rollout(sc, "navfn:k=10", "cupguard", seeds), rollout(sc, "navfn:k=10", adv, seeds)
    np.testing.assert_array_equal(e0.t, e1.t)  # untrained: the new base, bit for bit
    with pytest.raises(ValueError, match="needs a residual model"):
        make_adversary("ppo:training/models/ppo_swarm4_r3.zip,base=cupguard")
    with pytest.raises(ValueError, match="gated residual needs a base that forecasts"):
        PolicyAdversary(lambda o: o, base="cupguard", gate=True)
    with pytest.raises(ValueError, match="a gated residual needs a base"):
        PolicyAdversary(lambda o: o, gate=True)


def test_bad_gate_inputs_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from navgame.cli import main

    with pytest.raises(ConfigError, match="residual_gate needs a base"):
        TrainConfig.from_dict({"residual_gate": True})
    with pytest.raises(ConfigError, match="residual_gate: a gated residual needs a base that forecasts"):
        TrainConfig.from_dict({"base": "switch", "residual_gate": True})
    with pytest.raises(ConfigError, match="block_reward needs residual_gate"):
        TrainConfig.from_dict({"base": "portfolio", "block_reward": 1.0})
    with pytest.raises(ValueError, match="residual_gate needs a base"):
        ObstacleVecEnv("swarm4", n_worlds=1, residual_gate=True)
    with pytest.raises(ValueError, match="forecasts blocks"):
        ObstacleVecEnv("swarm4", n_worlds=1, base="cage", residual_gate=True)
    out = tmp_path / "x"
    assert main(["train-adversary", "--base", "cage", "--residual-gate", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "forecasts blocks" in err and "\n" not in err, err
    assert not out.exists()


def test_block_reward_ends_a_training_world_where_the_portfolio_finds_a_block() -> None:
    """``block_reward``: a world whose re-plan finds a block ends there, paid; the worlds the portfolio blocks
    from the start play to the horizon, unpaid; every other world plays on to its capture. Checked against the plain
    portfolio played to the end from the same starts (independent rollouts): a paid world is indeed blocked, an
    unpaid one is captured at the same time."""
    from navgame.sim import CAPTURE

    spec, B, horizon = "portfolio:members=cage+intercept,replan=20", 16, 300  # start 14: found on re-plan
    env = ObstacleVecEnv(
        "swarm4", n_worlds=B, speed_ratio=2.83, controller="navfn:k=2", overrides={"horizon": horizon},
        base=spec, residual_gate=True, block_reward=2.0, seed=0,
    )  # fmt: skip
    env.reset()
    assert env.base is not None
    blocked0 = np.asarray(env.base.blocked).copy()
    ended = np.full(B, -1)
    paid = np.zeros(B)
    for t in range(1, horizon + 1):
        _, r, d, _ = env.step(np.zeros((env.num_envs, 2), np.float32))
        r, d = r.reshape(B, 4), d.reshape(B, 4)
        assert np.all(d == d[:, :1]) and np.all(r == r[:, :1])
        new = d[:, 0] & (ended < 0)
        ended[new], paid[new] = t, r[new, 0]
        if np.all(ended >= 0):
            break
    assert np.all(ended >= 0)
    np.testing.assert_array_equal(ended[blocked0], horizon)
    np.testing.assert_array_equal(paid[blocked0], 0.0)
    ref = rollout(make("swarm4", speed_ratio=2.83, horizon=horizon), "navfn:k=2", spec, np.arange(B))
    flipped = ~blocked0 & (paid == 2.0)
    assert flipped.any() and (~blocked0 & ~flipped).any()  # the case discriminates
    assert np.all(ref.outcome[flipped | blocked0] != CAPTURE)
    rest = ~blocked0 & ~flipped
    np.testing.assert_array_equal(ref.outcome[rest], CAPTURE)
    np.testing.assert_array_equal(paid[rest], -1.0)
    np.testing.assert_array_equal(ref.steps[rest], ended[rest])


def test_a_plugin_reset_without_a_mask_still_runs_and_says_how_to_fix_it() -> None:
    """An adversary written before per-world resets (``reset(self, sim)``) is reset with the whole batch, and
    a partial reset warns once, naming the fix; one with a mask gets only the restarted rows."""
    from navgame.policies import Adversary
    from navgame.sim import reset_hook

    class Old(Adversary):
        name = "old"

        def reset(self, sim):  # type: ignore[no-untyped-def]
            self.calls = getattr(self, "calls", 0) + 1

    class New(Adversary):
        name = "new"

        def reset(self, sim, mask=None):  # type: ignore[no-untyped-def]
            self.mask = mask

    sc = make("fig3")
    sim = sc.make_sim()
    seeds = np.arange(3, dtype=np.int64)
    sim.reset(seeds, *sc.sample_start(seeds))
    old, new = Old(), New()
    reset_hook(old, sim)  # a full reset: no warning
    with pytest.warns(
        UserWarning, match=r"'old'.*reset\(sim\) without a mask.*reset\(self, sim, mask=None\)"
    ):
        reset_hook(old, sim, np.array([True, False, False]))
    assert old.calls == 2
    mask = np.array([False, True, False])
    reset_hook(new, sim, mask)
    assert new.mask is mask


def test_a_reset_hook_with_keyword_only_mask_gets_it() -> None:
    """``reset(self, sim, *, mask=None)`` and ``reset(self, sim, **kw)`` are mask-aware hooks too."""
    from navgame.policies import Adversary
    from navgame.sim import reset_hook

    class KwOnly(Adversary):
        def reset(self, sim, *, mask=None):  # type: ignore[no-untyped-def]
            self.mask = mask

    class Kwargs(Adversary):
        def reset(self, sim, **kw):  # type: ignore[no-untyped-def]
            self.mask = kw["mask"]

    sc = make("fig3")
    sim = sc.make_sim()
    seeds = np.arange(2, dtype=np.int64)
    sim.reset(seeds, *sc.sample_start(seeds))
    mask = np.array([True, False])
    for adv in (KwOnly(), Kwargs()):
        reset_hook(adv, sim, mask)
        assert adv.mask is mask  # type: ignore[attr-defined]
