"""One robot for every obstacle count: padded nearest-first observations, the concatenated VecEnv, and a PPO
robot trained over several scenarios that runs as ``ppo:PATH`` on any of them."""

from __future__ import annotations

import numpy as np
import pytest

from navgame.game.scenarios import make
from navgame.sim.observations import pad_robot_observations, robot_obs_layout, robot_observations


def _sim(name: str, seeds: np.ndarray, **overrides):  # type: ignore[no-untyped-def]
    scen = make(name, **overrides)
    sim = scen.make_sim()
    sim.reset(seeds, *scen.sample_start(seeds))
    return scen, sim


UNEQUAL = {"obstacle_radii": (0.05, 0.2, 0.1, 0.15)}


@pytest.mark.parametrize(
    ("name", "slots", "overrides"),
    [("random:m=3", 6, {}), ("random:m=6", 6, {}), ("random:m=6", 2, {}), ("random:m=4", 6, UNEQUAL),
     ("random:m=4", 3, UNEQUAL)],
)  # fmt: skip
def test_padded_observation_lists_the_nearest_obstacles_first_then_phantoms_beyond_the_wall(
    name: str, slots: int, overrides: dict[str, tuple[float, ...]]
) -> None:
    """Checked against the state itself: slot j holds the obstacle of j-th smallest clearance |o - x| - rho
    (positions, velocities, radii of the same obstacle, radii unequal too), the empty slots a phantom at rest,
    radius 0, farther than the wall and outside the workspace; the other numbers are the unpadded
    observation's."""
    seeds = np.arange(12)
    scen, sim = _sim(name, seeds, **overrides)
    rng = np.random.default_rng(0)
    sim.state.obstacle_velocity[:] = rng.uniform(-1, 1, sim.state.obstacle_velocity.shape) * 0.1
    p = scen.params
    m, n = p.m, p.n
    raw = robot_observations(sim)
    obs = robot_observations(sim, slots=slots)
    lay = robot_obs_layout(slots, n)
    assert obs.shape == (len(seeds), lay["time"].stop)
    s = sim.state
    radii = np.asarray(sim.obstacle_radii)
    for b in range(len(seeds)):
        clear = np.linalg.norm(s.obstacles[b] - s.robot[b], axis=1) - radii
        order = np.argsort(clear)
        rel = obs[b, lay["obstacles"]].reshape(slots, n)
        vel = obs[b, lay["velocities"]].reshape(slots, n)
        rad = obs[b, lay["radii"]]
        keep = min(m, slots)
        for j in range(keep):
            o = order[j]
            np.testing.assert_allclose(rel[j], (s.obstacles[b, o] - s.robot[b]) / p.rho0, atol=1e-6)
            np.testing.assert_allclose(vel[j], s.obstacle_velocity[b, o] / sim.v_obstacle_max[b], atol=1e-6)
            assert rad[j] == pytest.approx(radii[o] / p.rho0)
        wall = p.rho0 - np.linalg.norm(s.robot[b])
        for j in range(keep, slots):
            assert rad[j] == 0 and not vel[j].any()
            assert np.linalg.norm(rel[j]) * p.rho0 > wall  # farther than the wall
            assert np.linalg.norm(s.robot[b] / p.rho0 + rel[j]) > 1.0  # outside the workspace
    np.testing.assert_array_equal(obs[:, : 2 * n], raw[:, : 2 * n])
    src = robot_obs_layout(m, n)
    np.testing.assert_array_equal(obs[:, lay["target_radius"].start :], raw[:, src["target_radius"].start :])


def test_padded_observation_does_not_depend_on_the_obstacles_order() -> None:
    """Relabelling the obstacles of a world leaves its padded observation unchanged (the unpadded one
    changes)."""
    seeds = np.arange(6)
    _, sim = _sim("random:m=4", seeds, **UNEQUAL)
    a = robot_observations(sim, slots=6)
    perm = np.array([2, 0, 3, 1])
    relabelled = make(
        "random:m=4", obstacle_radii=tuple(np.asarray(UNEQUAL["obstacle_radii"])[perm])
    ).make_sim()
    s = sim.state
    relabelled.reset(seeds, s.robot, s.obstacles[:, perm], s.target)
    b = robot_observations(relabelled, slots=6)
    np.testing.assert_array_equal(a, b)


def test_padding_keeps_appended_features_and_rejects_bad_shapes() -> None:
    seeds = np.arange(3)
    _, sim = _sim("fig4", seeds)
    with_nf = robot_observations(sim, nf_k=2.0)
    padded = robot_observations(sim, nf_k=2.0, slots=4)
    np.testing.assert_array_equal(padded[:, -3:], with_nf[:, -3:])
    with pytest.raises(ValueError, match="has >= "):
        pad_robot_observations(with_nf[:, :5], 2, 2, 4)
    with pytest.raises(ValueError, match=r"\(B, d\)"):
        pad_robot_observations(with_nf[0], 2, 2, 4)


def test_concat_vec_env_gives_each_scenario_its_own_episode_seeds_and_checks_spaces() -> None:
    from navgame.envs.concat import ConcatVecEnv
    from navgame.envs.vec import RobotVecEnv

    a = RobotVecEnv("fig4", n_worlds=3, adversary="static", obstacle_slots=6)
    b = RobotVecEnv("random:m=6", n_worlds=2, adversary="static", obstacle_slots=6)
    env = ConcatVecEnv([a, b])
    env.seed(5)
    obs = env.reset()
    assert obs.shape == (5, a.obs_dim) and env.num_envs == 5
    seeds = np.concatenate([s.state.seeds for s in env.sims])
    assert len(set(seeds.tolist())) == 5
    obs2, rew, dones, infos = env.step(np.zeros((5, 2), np.float32))
    assert obs2.shape == obs.shape and rew.shape == (5,) and len(infos) == 5
    assert env.get_attr("obstacle_slots", [0, 4]) == [6, 6]
    with pytest.raises(ValueError, match="common obstacle_slots"):
        ConcatVecEnv([RobotVecEnv("fig4", n_worlds=2), RobotVecEnv("swarm4", n_worlds=2)])
    with pytest.raises(ValueError, match="obstacle_slots must be >= 1"):
        RobotVecEnv("fig4", n_worlds=2, obstacle_slots=0)
    with pytest.raises(IndexError, match="slots 0 to 4"):
        env.get_attr("obstacle_slots", [5])
    # without seed(): the envs' episodes are distinct too (two envs of one scenario do not replay each other)
    twin = ConcatVecEnv([RobotVecEnv("fig4", n_worlds=2, obstacle_slots=2) for _ in range(2)])
    twin.reset()
    assert len({int(x) for sim in twin.sims for x in sim.state.seeds}) == 4


def test_robot_trained_over_scenarios_plays_every_obstacle_count(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """`scenarios = [...]` trains one policy on all of them; its zip records the slots, so `ppo:PATH` runs on
    2, 4 and 6 obstacles with nothing else given, its action ignores the obstacles' labels, and the final
    evaluation has rows for every scenario."""
    from baselines.ppo_robot import PPORobotController
    from navgame.cli import main
    from navgame.game.rollout import rollout
    from training.ppo import features_extractor

    out = tmp_path / "run"
    cfg = tmp_path / "multi.toml"
    cfg.write_text(
        'scenarios = ["fig4", "random:m=6", "swarm4"]\nn_steps = 32\nbatch_size = 64\nn_epochs = 1\n'
        'horizon = 50\ngeometry_features = true\neval_speed_ratios = [2.0]\neval_adversaries = ["static"]\n'
    )
    argv = ["train-robot", "--adversary", "random", "--timesteps", "192", "--n-worlds", "6", "--out", str(out),
            "--eval-episodes", "2", "--config", str(cfg)]  # fmt: skip
    assert main(argv) == 0
    ctrl = PPORobotController(out / "model.zip")
    assert ctrl.slots == 6
    assert features_extractor(ctrl.model.policy).m == 6
    for name in ("fig4", "swarm4", "random:m=6"):
        res = rollout(make(name), f"ppo:{out / 'model.zip'}", "random", np.arange(3), max_steps=10)
        assert res.steps.shape == (3,)
    _, sim = _sim("random:m=4", np.arange(4))
    ctrl.reset(sim)
    v1 = ctrl.velocity(sim)
    sim.state.obstacles[:] = sim.state.obstacles[:, [3, 1, 0, 2]]
    ctrl.reset(sim)
    np.testing.assert_allclose(ctrl.velocity(sim), v1, atol=1e-6)
    import csv

    rows = list(csv.DictReader(open(out / "eval.csv")))
    assert {r["scenario"] for r in rows} == {"fig4", "random:m=6", "swarm4"}


@pytest.mark.parametrize(
    ("text", "words"),
    [('scenarios = ["fig4", "nowhere"]', "nowhere"), ('scenarios = "fig4"', "scenarios must be a list"),
     ("obstacle_slots = -1", "obstacle_slots"), ('init_model = "missing/model.zip"', "no PPO model"),
     ('init_model = "baselines/models/ppo_robot_swarm4.json"', "not an SB3 model"),
     ('scenarios = ["swarm4", "random:n=3"]', "same dimension n"),
     ('scenarios = ["swarm4", "fig4", "random"]\nn_worlds = 2', "n_worlds (2) must be at least")],
)  # fmt: skip
def test_train_robot_rejects_bad_scenario_options_in_one_line(
    tmp_path, capsys, text: str, words: str
) -> None:  # type: ignore[no-untyped-def]
    from navgame.cli import main

    cfg = tmp_path / "bad.toml"
    cfg.write_text(text + "\n")
    code = main(["train-robot", "--out", str(tmp_path / "r"), "--config", str(cfg), "--timesteps", "64"])
    err = capsys.readouterr().err
    assert code != 0 and words in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    ("toml", "names"),
    [
        # the swarm4-only robot in a run over several scenarios (other obstacle slots)
        ('scenarios = ["fig4", "swarm4"]\ngeometry_features = true\nn_steps = 32\nbatch_size = 64\n',
         "navgame_obstacle_slots = None, this run 4"),
        # the shipped robot (separate policy and value networks) at the trainer's defaults (a shared trunk)
        ('geometry_features = true\nnet_arch = [256, 256]\nactivation = "tanh"\n',
         "shared_trunk = False, this run True"),
    ],
)  # fmt: skip
def test_init_model_of_another_robot_is_refused(tmp_path, capsys, toml: str, names: str) -> None:  # type: ignore[no-untyped-def]
    """Fine-tuning a robot of another observation or network layout names the mismatch before any work."""
    from navgame.cli import main

    cfg = tmp_path / "run.toml"
    cfg.write_text(toml + 'init_model = "baselines/models/ppo_robot_swarm4.zip"\n')
    code = main(["train-robot", "--out", str(tmp_path / "r"), "--config", str(cfg), "--timesteps", "64",
                 "--n-worlds", "4", "--eval-episodes", "0"])  # fmt: skip
    err = capsys.readouterr().err
    assert code != 0 and names in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("scenario", ["fig4", "random:m=2", "random:m=6"])
def test_shipped_multi_scenario_robot_rarely_collides_with_static_and_random_obstacles(scenario: str) -> None:
    """The safety bar on the scenarios beyond swarm4: the shipped multi-scenario robot collides in at most 5 %
    of episodes against static and random obstacles at ratios 1-8, on starts it was not trained, warm-started
    or picked on (and it beats standing still: it captures in most of them)."""
    from navgame.game.rollout import rollout
    from navgame.policies.learned import PACKAGE_ROOT

    model = PACKAGE_ROOT / "baselines" / "models" / "ppo_robot_multi.zip"
    collisions = captures = episodes = 0
    for ratio in (1.0, 2.0, 4.0, 8.0):
        sc = make(scenario, speed_ratio=ratio)
        for adversary in ("static", "random"):
            ep = rollout(sc, f"ppo:{model}", adversary, 920_000_000 + np.arange(16))
            collisions += ep.collisions
            captures += ep.captures
            episodes += len(ep.seeds)
    assert collisions <= 0.05 * episodes, (collisions, episodes)
    assert captures >= 0.5 * episodes, (captures, episodes)
