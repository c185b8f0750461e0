"""Baselines: ORCA, the PPO robot, train-robot, and the analytic baselines' known failure modes."""

from __future__ import annotations

import numpy as np
import pytest

from navgame.policies.controllers import (
    GreedyController,
    NavFnController,
    PotentialFieldController,
    make_controller,
)
from navgame.sim import CAPTURE, COLLISION, TIMEOUT, BatchSim, RobotLaw, SimParams

try:
    import pyrvo  # noqa: F401

    HAVE_PYRVO = True
except ImportError:  # pragma: no cover - depends on the environment
    HAVE_PYRVO = False
needs_pyrvo = pytest.mark.skipif(not HAVE_PYRVO, reason="the ORCA baseline needs `pip install pyrvo`")


def _run_static(params: SimParams, controller, robot, obstacles, target) -> BatchSim:  # type: ignore[no-untyped-def]
    """Run B worlds with immobile obstacles to the end."""
    robot = np.atleast_2d(np.asarray(robot, float))
    B = robot.shape[0]
    sim = BatchSim(params, make_controller(controller))
    sim.reset(np.arange(B), robot, obstacles, target)
    zero = np.zeros((B, params.m, params.n))
    while not sim.done.all():
        sim.step(zero)
    return sim


# a single obstacle dead ahead of the target; the robot starts slightly off the axis (on the axis the
# navigation function's saddle holds it: a measure-zero set of starts, as the theory says)
HEAD_ON = dict(
    params=SimParams(obstacle_radii=(0.2,), target_radius=0.08, horizon=600),
    robot=(0.03, -0.7),
    obstacles=((0.0, 0.0),),
    target=(0.0, 0.6),
)

# a wall of two obstacles with a narrow gap (0.06 rho0) between robot and target
GAP_WALL = dict(
    params=SimParams(obstacle_radii=(0.2, 0.2), target_radius=0.08, horizon=600),
    obstacles=((-0.23, 0.0), (0.23, 0.0)),
    target=(0.0, 0.6),
)


# ----------------------------------------------------------------------------- ORCA


@needs_pyrvo
def test_orca_avoids_head_on_static_obstacle() -> None:
    sim = _run_static(HEAD_ON["params"], "orca", HEAD_ON["robot"], HEAD_ON["obstacles"], HEAD_ON["target"])
    s = sim.state
    assert s is not None
    assert s.outcome[0] == CAPTURE
    assert s.min_clearance[0] > 0


@needs_pyrvo
def test_make_controller_orca_options() -> None:
    from baselines.orca import ORCAController

    c = make_controller("orca:time_horizon=2,margin=0.02")
    assert isinstance(c, ORCAController) and c.law == RobotLaw.EXTERNAL
    assert c.time_horizon == 2 and c.margin == 0.02
    assert isinstance(make_controller(c.spec()), ORCAController)
    with pytest.raises(ValueError, match="unknown option"):
        make_controller("orca:horizon=2")


@needs_pyrvo
def test_orca_against_swarm_runs_batched() -> None:
    from navgame.game import scenarios
    from navgame.policies import make_adversary

    sc = scenarios.make("swarm4", speed_ratio=3, horizon=150)
    sim = sc.make_sim("orca")
    seeds = np.arange(4)
    sim.reset(seeds, *sc.sample_start(seeds))
    sim.set_speed_caps([0], v_robot_max=0.1)  # world 0 at ratio 1: ORCA must respect per-world caps
    adv = make_adversary(sc.adversary)
    adv.reset(sim)
    fastest = np.zeros(4)
    while not sim.done.all():
        v = sim.controller.velocity(sim)
        fastest = np.maximum(fastest, np.linalg.norm(v, axis=-1))
        sim.step(adv.act(sim), robot_velocity=v)
    s = sim.state
    assert s is not None
    assert np.all(np.isin(s.outcome, [CAPTURE, COLLISION, TIMEOUT]))
    assert np.all(np.isfinite(s.robot))
    assert fastest[0] <= 0.1 * (1 + 1e-5) and fastest[1:].max() > 0.1


@needs_pyrvo
def test_orca_rejects_3d() -> None:
    from navgame.game import scenarios

    sc = scenarios.make("random", n=3, m=2)
    sim = sc.make_sim("orca")
    with pytest.raises(ValueError, match="2-D"):
        sim.reset([0], *sc.sample_start([0]))


# --------------------------------------------------------------- analytic baselines


def test_potential_field_local_minimum_where_navfn_gets_through() -> None:
    """Khatib's field stalls in front of a narrow gap (a stable local minimum: every start, on or off the
    axis, ends on it); the navigation function, from the same starts, reaches the target."""
    xs = np.linspace(-0.3, 0.3, 5)
    starts = np.stack([xs, np.full_like(xs, -0.7)], axis=1)
    args = (GAP_WALL["params"], starts, GAP_WALL["obstacles"], GAP_WALL["target"])
    pf = _run_static(args[0], PotentialFieldController(), *args[1:]).state
    nf = _run_static(args[0], NavFnController(k=4), *args[1:]).state
    assert pf is not None and nf is not None
    assert np.all(nf.outcome == CAPTURE)
    assert np.all(pf.outcome == TIMEOUT)
    # stalled: all on the axis, in front of the wall (below the obstacles' centers), clear of everything
    assert np.allclose(pf.robot[:, 0], 0.0, atol=0.01)
    assert np.all(pf.robot[:, 1] < -0.15)
    assert np.all(pf.min_clearance > 0.05)


def test_greedy_collides_where_navfn_does_not() -> None:
    p, r, o, t = (HEAD_ON[k] for k in ("params", "robot", "obstacles", "target"))
    g = _run_static(p, GreedyController(), r, o, t).state
    nf = _run_static(p, NavFnController(k=10), r, o, t).state
    assert g is not None and nf is not None
    assert g.outcome[0] == COLLISION and g.collided_with[0] == 1
    assert nf.outcome[0] == CAPTURE and nf.min_clearance[0] > 0


# ------------------------------------------------------------------------- PPO robot


def test_ppo_controller_loads_shipped_model_and_runs() -> None:
    from baselines import SHIPPED_ROBOT
    from baselines.ppo_robot import PPORobotController
    from navgame.game import scenarios
    from navgame.policies import make_adversary

    if not SHIPPED_ROBOT.is_file():
        pytest.skip("the shipped model is not there yet (navgame train-robot writes it)")
    c = make_controller(f"ppo:{SHIPPED_ROBOT}")
    assert isinstance(c, PPORobotController) and c.law == RobotLaw.EXTERNAL
    sc = scenarios.make("swarm4", speed_ratio=3, horizon=60)
    sim = sc.make_sim(c)
    seeds = np.arange(3)
    sim.reset(seeds, *sc.sample_start(seeds))
    adv = make_adversary(sc.adversary)
    adv.reset(sim)
    while not sim.done.all():
        sim.step(adv.act(sim))
    s = sim.state
    assert s is not None
    assert np.all(s.steps >= 1) and np.all(np.isfinite(s.robot))
    assert np.all(np.linalg.norm(s.robot_velocity, axis=-1) <= sim.params.v_robot_max * (1 + 1e-9))


def test_ppo_missing_model_names_the_fix(tmp_path) -> None:  # type: ignore[no-untyped-def]
    missing = tmp_path / "nope.zip"
    with pytest.raises(FileNotFoundError, match="navgame train-robot"):
        make_controller(f"ppo:{missing}")
    with pytest.raises(ValueError, match="model path"):
        make_controller("ppo:")


def test_ppo_controller_rejects_wrong_scenario_size() -> None:
    from baselines import SHIPPED_ROBOT
    from navgame.game import scenarios

    if not SHIPPED_ROBOT.is_file():
        pytest.skip("the shipped model is not there yet")
    sc = scenarios.make("fig4")  # 2 obstacles; the shipped robot was trained with 4
    sim = sc.make_sim(f"ppo:{SHIPPED_ROBOT}")
    with pytest.raises(ValueError, match="train-robot"):
        sim.reset([0], *sc.sample_start([0]))


# ------------------------------------------------------------------------ train-robot


def test_mixed_adversary_picks_rows_by_seed() -> None:
    from baselines.robot_env import MixedAdversary
    from navgame.game import scenarios
    from navgame.policies import make_adversary

    sc = scenarios.make("swarm4")
    sim = sc.make_sim()
    seeds = np.arange(6)
    sim.reset(seeds, *sc.sample_start(seeds))
    mix = MixedAdversary(["static", "blocker"])
    mix.reset(sim)
    v = mix.act(sim)
    blocker = make_adversary("blocker").act(sim)
    assert np.all(v[seeds % 2 == 0] == 0.0)
    np.testing.assert_array_equal(v[seeds % 2 == 1], blocker[seeds % 2 == 1])


def test_train_robot_config_layers(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from baselines.robot_config import RobotTrainConfig
    from training.config import ConfigError, split_specs

    f = tmp_path / "c.toml"
    f.write_text(
        '[train_robot]\ntimesteps = 1000\nadversary = "swarm:nu1=3,nu2=5,blocker"\nspeed_ratios = [2, 3]\n'
    )
    cfg = RobotTrainConfig.from_toml(f)
    assert cfg.timesteps == 1000 and cfg.speed_ratios == [2.0, 3.0]
    assert cfg.adversary_list() == ["swarm:nu1=3,nu2=5", "blocker"]
    assert split_specs("swarm,blocker") == ["swarm", "blocker"]
    with pytest.raises(ConfigError, match="unknown key"):
        RobotTrainConfig.from_dict({"timestep": 3})
    with pytest.raises(ConfigError, match="integer"):
        RobotTrainConfig.from_dict({"timesteps": "many"})


def test_every_train_robot_setting_is_a_flag_read_as_the_config_reads_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The flags are the config's fields (declared once): each field has its flag, lists are comma-separated
    (specs keep their options), ``none`` clears an optional field, and a range replaces the ratio list."""
    import argparse
    import dataclasses

    from baselines.robot_config import RobotTrainConfig
    from baselines.train_robot import add_arguments, config_from_args

    p = argparse.ArgumentParser()
    add_arguments(p)
    flags = {a.dest for a in p._actions}  # noqa: SLF001 - argparse's public list of its arguments
    assert {f.name for f in dataclasses.fields(RobotTrainConfig)} <= flags
    out = str(tmp_path / "r")
    args = p.parse_args(
        ["--out", out, "--eval-adversaries", "swarm:nu1=3,nu2=5,blocker", "--horizon", "none",
         "--scenarios", "swarm4,fig4", "--ratio-range", "1,8", "--geometry-features", "--eval-speed-ratios", "2,4"]
    )  # fmt: skip
    cfg = config_from_args(args)
    assert cfg.eval_adversaries == ["swarm:nu1=3,nu2=5", "blocker"] and cfg.horizon is None
    assert cfg.scenarios == ["swarm4", "fig4"] and cfg.ratio_range == [1.0, 8.0] and cfg.speed_ratios is None
    assert cfg.geometry_features is True and cfg.eval_speed_ratios == [2.0, 4.0]
    assert config_from_args(p.parse_args(["--out", out, "--speed-ratios", "none"])).speed_ratios is None
    with pytest.warns(FutureWarning, match="--ratios is now --speed-ratios"):  # a flag's former name
        assert config_from_args(p.parse_args(["--out", out, "--ratios", "2,5"])).speed_ratios == [2.0, 5.0]
    # the recorded command reruns the same config, a --no-X switch included
    from baselines.train_robot import command_line

    cmd = command_line(p.parse_args(["--out", out, "--no-geometry-features", "--horizon", "none"]))
    assert "--no-geometry-features" in cmd and "--horizon none" in cmd
    assert config_from_args(p.parse_args(["--out", out])) == RobotTrainConfig()


def test_tiny_train_robot_run_writes_model(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    from navgame.cli import main

    out = tmp_path / "run"
    argv = ["train-robot", "--scenario", "swarm4", "--adversary", "swarm,blocker", "--speed-ratio", "3",
            "--timesteps", "256", "--n-worlds", "4", "--out", str(out), "--eval-episodes", "2"]  # fmt: skip
    cfg = tmp_path / "tiny.toml"
    cfg.write_text("n_steps = 64\nbatch_size = 64\nn_epochs = 1\nhorizon = 50\neval_speed_ratios = [3.0]\n")
    assert main(argv + ["--config", str(cfg)]) == 0
    assert (out / "model.zip").is_file()
    assert list((out / "checkpoints").glob("rl_model_*_steps.zip"))
    assert (out / "eval.csv").read_text().startswith("controller,")
    meta = json.loads((out / "config.json").read_text())
    assert meta["final_timesteps"] == 256 and meta["config"]["n_steps"] == 64
    # the run's model is a robot controller
    c = make_controller(f"ppo:{out / 'model.zip'}")
    assert c.law == RobotLaw.EXTERNAL
    # resume to a larger total continues the count
    assert (
        main(["train-robot", "--out", str(out), "--resume", "--timesteps", "512", "--eval-episodes", "0"])
        == 0
    )
    meta = json.loads((out / "config.json").read_text())
    assert meta["final_timesteps"] == 512
    assert [h["start_timesteps"] for h in meta["history"]] == [0, 256] and "benchmark_version" in meta


@pytest.mark.parametrize("controller", ["greedy", "navfn:k=10"])
def test_robot_evaluation_moves_the_target_as_the_scenario_does(controller: str) -> None:
    """The robot evaluator (train-robot's eval.csv) plays the scenario's game: on ``fig3`` the target circles,
    as in ``rollout``; same outcome and length per seed."""
    from navgame.game import scenarios
    from navgame.game.rollout import rollout
    from training.evaluate import evaluate_robot, evaluate_robots

    sc = scenarios.make("fig3", speed_ratio=3.0)
    seeds = 7_000_000_000 + np.arange(4, dtype=np.int64)
    ep = rollout(sc, controller, sc.adversary, seeds)
    (row,) = evaluate_robots([(controller, controller)], "fig3", [sc.adversary], [3.0], 4, int(seeds[0]))
    assert (row["capture"], row["collision"], row["timeout"]) == (ep.captures, ep.collisions, ep.timeouts)
    assert row["mean_steps"] == round(float(ep.steps.mean()), 1)
    for i, s in enumerate(seeds):
        one = evaluate_robot(controller, "fig3", sc.adversary, 3.0, 1, int(s))
        assert (one.captures, one.collisions, one.timeouts) == (
            int(ep.outcome[i] == CAPTURE),
            int(ep.outcome[i] == COLLISION),
            int(ep.outcome[i] == TIMEOUT),
        )
        assert one.mean_steps == ep.steps[i]


def test_train_robot_resume_with_a_changed_config_refuses_unless_override(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import json

    from navgame.cli import main

    out = tmp_path / "run"
    cfg = tmp_path / "tiny.toml"
    cfg.write_text("n_steps = 32\nbatch_size = 64\nn_epochs = 1\nhorizon = 40\nn_worlds = 2\n")
    base = ["train-robot", "--out", str(out), "--eval-episodes", "0", "--no-progress"]
    assert main([*base, "--config", str(cfg), "--timesteps", "64"]) == 0
    capsys.readouterr()
    assert main([*base, "--resume", "--speed-ratio", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "speed_ratio=3.0" in err and "--override" in err, err
    assert main([*base, "--resume", "--override", "--speed-ratio", "2", "--timesteps", "128"]) == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["final_timesteps"] == 128 and meta["config"]["speed_ratio"] == 2.0
    assert meta["history"][-1]["changed"]["speed_ratio"] == [3.0, 2.0]
    assert "--resume --override" in meta["history"][-1]["command"]


def test_train_robot_with_navfn_features_warm_start_and_safety_filter(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A robot trained with --nf-features observes phi and -grad phi under ppo:PATH too (the zip says so); the
    navfn warm start fits the policy to the navigation function's direction (checked on fresh states); the
    filtered evaluation row is there."""
    import csv
    import json

    from baselines.ppo_robot import PPORobotController
    from navgame.cli import main
    from navgame.game.scenarios import make
    from navgame.sim.observations import navfn_features, robot_obs_dim

    out = tmp_path / "run"
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(
        "n_steps = 32\nbatch_size = 64\nn_epochs = 1\nhorizon = 100\neval_speed_ratios = [2.0]\nlearning_rate = 1e-6\n"
        "imitate_k = 2.0\nimitate_samples = 4000\nimitate_epochs = 60\nimitate_rounds = 1\nlog_std_init = -3.0\n"
    )
    argv = ["train-robot", "--adversary", "static", "--ratio-range", "1,4", "--collision-penalty", "10",
            "--nf-features", "2", "--safety-layer", "0.1", "--timesteps", "128", "--n-worlds", "4",
            "--out", str(out), "--eval-episodes", "2", "--eval-adversaries", "static", "--config", str(cfg)]  # fmt: skip
    assert main(argv) == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["config"]["ratio_range"] == [1.0, 4.0] and meta["config"]["collision_penalty"] == 10.0
    rows = list(csv.DictReader((out / "eval.csv").open()))
    assert {r["controller"] for r in rows} == {"ppo", "ppo+nfsafe", "navfn"}
    ctrl = PPORobotController(out / "model.zip")
    assert ctrl.nf_k == 2.0
    scen = make("swarm4")
    assert ctrl.model.observation_space.shape == (robot_obs_dim(scen.params) + 3,)
    # the clone follows the teacher: its action is close to the direction of -grad phi at k = 2
    from navgame.game.rollout import rollout

    got = []

    def probe(sim):  # type: ignore[no-untyped-def]
        ctrl.reset(sim)
        v = ctrl.velocity(sim) / np.asarray(sim.v_robot_max)[:, None]
        got.append((v, navfn_features(sim, 2.0)[:, 1:]))

    rollout(scen, "navfn:k=2", "static", np.arange(500, 532), max_steps=1, on_step=probe)
    v, teacher = got[0]
    cos = np.sum(v * teacher, axis=1) / np.maximum(np.linalg.norm(v, axis=1), 1e-12)
    assert np.median(cos) > 0.9
    # and it runs behind the filter by spec
    assert make_controller(f"nfsafe:ppo:{out / 'model.zip'},layer=0.1").law == RobotLaw.FILTERED


@pytest.mark.parametrize(
    "flag,value,words",
    [("--safety-layer", "1.5", "safety_layer"), ("--nf-features", "0.5", "nf_features"),
     ("--collision-penalty", "-1", "collision_penalty"), ("--ratio-range", "4,1", "ratio_range")],
)  # fmt: skip
def test_train_robot_rejects_bad_new_options(tmp_path, capsys, flag, value, words) -> None:  # type: ignore[no-untyped-def]
    from navgame.cli import main

    code = main(["train-robot", "--out", str(tmp_path / "r"), flag, value, "--timesteps", "64"])
    err = capsys.readouterr().err
    assert code != 0 and words in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


def test_ship_robot_picks_the_safest_seed_on_its_own_evaluation(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    import gymnasium as gym
    from stable_baselines3 import PPO

    from baselines.ship_robot import main, ship_robot

    def row(ratio, cap, col, to, ctrl="ppo"):  # type: ignore[no-untyped-def]
        return {"controller": ctrl, "speed_ratio": ratio, "capture": cap, "collision": col, "timeout": to}

    evals = {
        0: [row(1.0, 9, 1, 0), row(2.0, 10, 0, 0)],  # 1 collision
        1: [row(0.5, 0, 9, 1), row(1.0, 5, 0, 5), row(2.0, 6, 0, 4)],  # collisions only below ratio 1
        2: [row(1.0, 3, 0, 7), row(2.0, 4, 0, 6), row(1.0, 10, 0, 0, ctrl="navfn")],  # fewer captures than 1
    }
    for sd, rows in evals.items():
        d = tmp_path / "set" / f"seed-{sd}"
        d.mkdir(parents=True)
        (d / "config.json").write_text(
            json.dumps({"command": f"navgame train-robot --seed {sd}", "eval": rows})
        )
        PPO("MlpPolicy", gym.make("CartPole-v1"), n_steps=32, batch_size=32, seed=sd, device="cpu",
            policy_kwargs={"net_arch": [8]}).save(d / "model.zip")  # fmt: skip
    card = ship_robot(tmp_path / "set", "best", dest=tmp_path / "models")
    assert card["picked"]["seed"] == 1
    x = np.random.default_rng(0).uniform(-1, 1, (32, 4)).astype(np.float32)
    shipped = PPO.load(tmp_path / "models" / "best.zip", device="cpu").predict(x, deterministic=True)[0]
    picked = PPO.load(tmp_path / "set" / "seed-1" / "model.zip", device="cpu").predict(x, deterministic=True)[
        0
    ]
    np.testing.assert_array_equal(shipped, picked)
    written = json.loads((tmp_path / "models" / "best.json").read_text())
    assert written["command"] == "navgame train-robot --seed 1" and written["seeds"]["2"]["captures"] == 7
    assert main([str(tmp_path / "nothing"), "x"]) == 2  # a clear error, no traceback


@pytest.mark.parametrize("adversary", ["intercept", "cage", "random", "swarm:nu1=3,nu2=5"])
def test_shipped_ppo_robot_behind_the_safety_filter_never_collides(adversary: str) -> None:
    """The learned-yet-safe robot: the shipped plain PPO robot behind nfsafe, against red-team adversaries at
    speed ratios 1 and 2 on starts it was not trained or picked on."""
    from baselines import SHIPPED_ROBOT
    from navgame.game import scenarios
    from navgame.game.rollout import rollout

    if not SHIPPED_ROBOT.is_file():
        pytest.skip("the shipped model is not there yet")
    for ratio in (1.0, 2.0):
        sc = scenarios.make("swarm4", speed_ratio=ratio, horizon=400)
        ep = rollout(sc, f"nfsafe:ppo:{SHIPPED_ROBOT},layer=0.1", adversary, 900_000_000 + np.arange(12))
        assert ep.collisions == 0, (adversary, ratio)


def test_shipped_plain_ppo_robot_rarely_collides_with_static_and_random_obstacles() -> None:
    """The safety bar of the plain robot: at most 5 % collisions against static and random obstacles over
    speed ratios 1-8 (the suites' sqrt-2 grid), on starts it was not trained, warm-started or picked on."""
    from baselines import SHIPPED_ROBOT
    from navgame.game import scenarios
    from navgame.game.rollout import rollout

    if not SHIPPED_ROBOT.is_file():
        pytest.skip("the shipped model is not there yet")
    collisions = episodes = 0
    for ratio in 2.0 ** (np.arange(7) / 2):
        sc = scenarios.make("swarm4", speed_ratio=float(ratio))
        for adversary in ("static", "random"):
            ep = rollout(sc, f"ppo:{SHIPPED_ROBOT}", adversary, 910_000_000 + np.arange(24))
            collisions += ep.collisions
            episodes += len(ep.seeds)
    assert collisions <= 0.05 * episodes, (collisions, episodes)


def test_geometry_features_are_the_range_sensor_readings_of_the_state() -> None:
    """GeometryFeatures, run on the plain observation, returns each obstacle's clearance, its log, the unit
    direction away and the closing speed, and the boundary's, as computed here from the simulator's state."""
    import torch
    from gymnasium import spaces

    from baselines.geometry import GeometryFeatures, geometry_dim
    from navgame.game.rollout import rollout
    from navgame.game.scenarios import make
    from navgame.sim.observations import robot_obs_dim, robot_observations

    scen = make("swarm4")
    p = scen.params
    m, n, r0 = p.m, p.n, p.rho0
    d = robot_obs_dim(p)
    ext = GeometryFeatures(spaces.Box(-2.0, 2.0, (d,)), m=m, n=n)
    assert ext.features_dim == d + geometry_dim(m, n)
    seen = []

    def probe(sim):  # type: ignore[no-untyped-def]
        if int(sim.state.steps.max()) in (0, 30):
            obs = robot_observations(sim)
            feats = ext(torch.as_tensor(obs)).numpy()
            seen.append((sim.state.robot.copy(), sim.state.obstacles.copy(), sim.state.obstacle_velocity.copy(),
                         sim.v_obstacle_max.copy(), obs, feats))  # fmt: skip

    rollout(scen, "navfn:k=10", "random", np.arange(40, 56), max_steps=31, on_step=probe)
    assert len(seen) == 2
    rad = np.asarray(p.obstacle_radii)
    for x, o, ov, vcap, obs, feats in seen:
        np.testing.assert_array_equal(feats[:, :d], obs)  # the observation passes through
        g = feats[:, d:]
        delta = x[:, None, :] - o  # robot minus obstacle, world units
        dist = np.linalg.norm(delta, axis=-1)
        clear = (dist - rad) / r0
        away = delta / dist[..., None]
        np.testing.assert_allclose(g[:, :m], clear, atol=1e-5)
        np.testing.assert_allclose(g[:, m : 2 * m], np.log(np.maximum(clear, 1e-4)), atol=1e-4)
        np.testing.assert_allclose(g[:, 2 * m : 2 * m + m * n].reshape(-1, m, n), away, atol=1e-5)
        # closing speed: the obstacles' last velocity towards the robot, over their cap
        closing = np.sum(ov / vcap[:, None, None] * away, axis=-1)
        np.testing.assert_allclose(g[:, 2 * m + m * n : 3 * m + m * n], closing, atol=1e-5)
        b = g[:, 3 * m + m * n :]
        rx = np.linalg.norm(x, axis=-1)
        np.testing.assert_allclose(b[:, 0], 1 - rx / r0, atol=1e-5)
        np.testing.assert_allclose(b[:, 2 : 2 + n], -x / rx[:, None], atol=1e-5)
    # at step 30 the random obstacles move: some closing speeds are far from zero
    assert np.abs(seen[1][5][:, d + 2 * m + m * n : d + 3 * m + m * n]).max() > 0.5


def test_geometry_features_reject_a_short_observation() -> None:
    from gymnasium import spaces

    from baselines.geometry import GeometryFeatures

    with pytest.raises(ValueError, match="needs a robot observation of at least"):
        GeometryFeatures(spaces.Box(-1.0, 1.0, (10,)), m=4, n=2)


@pytest.mark.parametrize("shared", [True, False])
def test_train_robot_with_geometry_features_runs_as_ppo_spec(tmp_path, shared) -> None:  # type: ignore[no-untyped-def]
    """`geometry_features = true` trains through the extractor (under the shared trunk, the default, or in
    the shipped robots' separate networks); the zip carries it (SB3 stores the class), so `ppo:PATH` runs
    the model in the bench with nothing else given, and its resume keeps it."""
    from baselines.geometry import GeometryFeatures
    from baselines.ppo_robot import PPORobotController
    from navgame.cli import main
    from navgame.game.rollout import rollout
    from navgame.game.scenarios import make
    from training.ppo import SharedTrunk, features_extractor

    out = tmp_path / "run"
    cfg = tmp_path / "geo.toml"
    cfg.write_text(
        "n_steps = 32\nbatch_size = 64\nn_epochs = 1\nhorizon = 50\ngeometry_features = true\n"
        f"shared_trunk = {str(shared).lower()}\n"
    )
    argv = ["train-robot", "--adversary", "random", "--timesteps", "128", "--n-worlds", "4", "--out", str(out),
            "--eval-episodes", "0", "--config", str(cfg)]  # fmt: skip
    assert main(argv) == 0
    ctrl = PPORobotController(out / "model.zip")
    assert isinstance(features_extractor(ctrl.model.policy), GeometryFeatures)
    assert isinstance(ctrl.model.policy.features_extractor, SharedTrunk) is shared
    res = rollout(make("swarm4"), f"ppo:{out / 'model.zip'}", "random", np.arange(4), max_steps=20)
    assert res.steps.shape == (4,)
    assert (
        main(["train-robot", "--out", str(out), "--resume", "--timesteps", "256", "--eval-episodes", "0"])
        == 0
    )
    assert isinstance(
        features_extractor(PPORobotController(out / "model.zip").model.policy), GeometryFeatures
    )


def test_weighted_clone_fits_the_weighted_mean_of_conflicting_labels() -> None:
    """Two labels for the same observation: the weighted MSE fit's mean action is their weighted mean
    (closed form: w1 a1 + w2 a2 over w1 + w2), not the plain mean."""
    import gymnasium as gym
    from gymnasium import spaces
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from training.imitation import clone

    class Const(gym.Env):  # type: ignore[type-arg]
        observation_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    model = PPO("MlpPolicy", DummyVecEnv([Const]), device="cpu", seed=0)
    x = np.tile(np.float32([[0.2, -0.4, 0.7]]), (400, 1))
    y = np.zeros((400, 2), np.float32)
    y[:200] = (0.8, 0.0)
    y[200:] = (0.0, -0.8)
    w = np.r_[np.full(200, 3.0), np.full(200, 1.0)]
    clone(model, x, y, epochs=300, lr=3e-3, batch=400, weights=w)
    mean = model.policy.get_distribution(model.policy.obs_to_tensor(x[:1])[0]).distribution.mean
    np.testing.assert_allclose(mean.detach().numpy()[0], [0.6, -0.2], atol=0.02)
