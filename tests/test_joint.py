"""The joint adversary (navgame.policies.joint, joint_net) and its distillation (training.distill)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navgame.envs.vec import RobotVecEnv
from navgame.game.rollout import rollout
from navgame.game.scenarios import make
from navgame.policies import make_adversary
from navgame.policies.joint import (
    REFERENCE_SCALE,
    JointAdversary,
    joint_commands,
    joint_layout,
    joint_observations,
    joint_targets,
)
from training.config import ConfigError
from training.distill import DistillConfig, distill, fit, new_student
from training.teacher import Labels, teacher_labels


@pytest.fixture(scope="module")
def student():
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    model = new_student(DistillConfig(width=32, layers=2, seed=3))
    # random, not near-zero, head weights: the equivariance checks need actions that differ between slots
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return model


@pytest.fixture(scope="module")
def saved(student, tmp_path_factory):
    path = tmp_path_factory.mktemp("joint") / "joint.zip"
    student.save(path)
    return path


def _sim(scen: str, ratio: float = 4.0, seeds=(5, 6, 7)):
    sc = make(scen, speed_ratio=ratio, horizon=50)
    sim = sc.make_sim("navfn:k=10")
    s = np.asarray(seeds, np.int64)
    sim.reset(s, *sc.sample_start(s))
    for _ in range(3):  # non-zero velocities in the observation
        sim.step(make_adversary("intercept").act(sim))
    return sim


def _frame(robot, target):
    """The rotation turning target -> robot into +x, computed from the angle (independently of joint_frame)."""
    ang = np.arctan2(robot[1] - target[1], robot[0] - target[0])
    return np.array([[np.cos(ang), np.sin(ang)], [-np.sin(ang), np.cos(ang)]])


def test_observation_matches_the_table():
    sim = _sim("random:m=3")
    obs = joint_observations(sim, slots=5)
    p, s = sim.params, sim.state
    g, t = joint_layout(2)
    b = 1
    r0 = p.rho0
    R = _frame(s.robot[b], s.target[b])
    assert obs.shape == (3, g + 5 * t)
    np.testing.assert_allclose(obs[b, 0:2], R @ s.robot[b] / r0, rtol=1e-5, atol=1e-6)
    rel = obs[b, 4:6]  # target - robot, in the frame: along -x
    assert rel[0] == pytest.approx(-np.linalg.norm(s.target[b] - s.robot[b]) / r0, rel=1e-5)
    assert abs(rel[1]) < 1e-6
    np.testing.assert_allclose(
        obs[b, 6:8], R @ s.robot_velocity[b] / sim.v_robot_max[b], rtol=1e-5, atol=1e-6
    )
    assert obs[b, 9] == pytest.approx(sim.v_obstacle_max[b] / sim.v_robot_max[b])
    assert obs[b, 11] == pytest.approx(3 / 5)
    tok = obs[b, g:].reshape(5, t)
    np.testing.assert_allclose(tok[2, 2:4], R @ (s.obstacles[b, 2] - s.robot[b]) / r0, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(tok[1, 4:6], R @ (s.obstacles[b, 1] - s.target[b]) / r0, rtol=1e-5, atol=1e-6)
    assert tok[1, 6] == pytest.approx(p.obstacle_radii[1] / r0)
    assert tok[:3, -1].tolist() == [1, 1, 1] and not tok[3:].any()  # empty slots are zeros


def test_rotating_the_world_rotates_the_velocities(student):
    """The observation is in the target-robot frame: a world rotated about the workspace's centre gets the
    same observation and the rotated velocities."""
    adv = JointAdversary(student)
    sim = _sim("random:m=4")
    a = adv.act(sim)
    obs = joint_observations(sim, 8)
    th = 0.7
    Q = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    s = sim.state
    for arr in (s.robot, s.target, s.robot_velocity):
        arr[:] = arr @ Q.T
    s.obstacles[:] = s.obstacles @ Q.T
    np.testing.assert_allclose(joint_observations(sim, 8), obs, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(adv.act(sim), a @ Q.T, rtol=1e-3, atol=1e-5)


def test_relabelling_the_obstacles_permutes_their_velocities(student):
    adv = JointAdversary(student)
    sim = _sim("random:m=5")
    a = adv.act(sim)
    perm = np.array([3, 0, 4, 2, 1])
    s = sim.state
    s.obstacles[:] = s.obstacles[:, perm].copy()
    s.obstacle_velocity[:] = s.obstacle_velocity[:, perm].copy()
    # radii are equal in the random scenario, so the permuted state is a valid world of the same scenario
    b = adv.act(sim)
    np.testing.assert_allclose(b, a[:, perm], rtol=1e-4, atol=1e-6)
    assert np.abs(a[:, 0] - a[:, 1]).max() > 1e-3  # the slots do get different velocities


def test_one_model_plays_every_obstacle_count(saved):
    adv = make_adversary(f"ppo:{saved}")  # nothing else given: the zip says it is a joint model
    assert isinstance(adv, JointAdversary)
    for m in (1, 2, 6, 8):
        ep = rollout(make(f"random:m={m}", speed_ratio=3.0, horizon=40), "navfn:k=10", adv, [1, 2])
        assert ep.steps.min() > 0
    with pytest.raises(ValueError, match="8 obstacle slots, this scenario has 9"):
        rollout(make("random:m=9", horizon=5), "navfn:k=10", adv, [1])


def test_empty_slots_do_not_change_the_present_obstacles_actions(student):
    adv = JointAdversary(student)
    sim = _sim("random:m=2")
    obs = joint_observations(sim, 8)
    act = adv.actions(obs, np.ones(3, bool)).reshape(3, 8, 2)
    g, t = joint_layout(2)
    junk = obs.copy()
    tok = junk[:, g:].reshape(3, 8, t)
    tok[:, 2:, :-1] = 7.0  # garbage in the empty slots (still marked absent)
    act2 = adv.actions(junk, np.ones(3, bool)).reshape(3, 8, 2)
    np.testing.assert_allclose(act2[:, :2], act[:, :2], rtol=1e-5, atol=1e-6)


def test_robot_training_env_can_play_against_it(saved):
    env = RobotVecEnv("swarm4", n_worlds=2, adversary=f"ppo:{saved}", speed_ratio=3.0, seed=0)
    env.reset()
    for _ in range(5):
        obs, rew, done, info = env.step(np.zeros((2, 2), np.float32))
    assert np.all(np.isfinite(obs))


def test_teacher_labels_are_the_teachers_commands():
    """Labels of a deterministic feedback teacher (intercept) equal its commands over the cap, recomputed on
    an independent rollout of the same starts."""
    sc = make("fig4", horizon=30)
    seeds = np.array([11, 12], np.int64)
    ratios = np.array([2.0, 5.0])
    lab, blocked = teacher_labels(sc, "navfn:k=2", "intercept", seeds, ratios, None, 1.0, slots=4)
    sim = sc.make_sim("navfn:k=2")
    sim.reset(seeds, *sc.sample_start(seeds))
    sim.set_speed_caps(np.arange(2), v_obstacle_max=sim.v_robot_max / ratios)
    adv = make_adversary("intercept")
    adv.reset(sim)
    vel = adv.act(sim)
    sp = np.linalg.norm(vel, axis=-1, keepdims=True)  # the simulator caps each command's norm
    executed = (
        vel * np.minimum(1.0, sim.v_obstacle_max[:, None, None] / sp) / sim.v_obstacle_max[:, None, None]
    )
    s = sim.state
    for b in range(2):  # labels are in the target-robot frame
        R = _frame(s.robot[b], s.target[b])
        np.testing.assert_allclose(lab.act[b, :2], executed[b] @ R.T, rtol=1e-5, atol=1e-7)
    assert np.all(np.linalg.norm(lab.act, axis=-1) <= 1 + 1e-6)
    assert not lab.act[:, 2:].any() and lab.present[:, :2].all() and not lab.present[:, 2:].any()
    assert lab.obs.shape[0] == lab.act.shape[0] == lab.weight.shape[0]


@pytest.mark.parametrize("teacher", ["cage", "intercept", "cupguard"])
def test_reference_labels_replay_the_teachers_commands(teacher):
    """As reference points, a teacher's labels turn back into the commands the simulator executes for it
    (norms capped by hand here), over an independent rollout; a tracking teacher's (cage, cupguard) label is
    its own reference o + v dt wherever that lies in the action box, and a full-speed command (intercept)
    becomes a point far along its ray."""
    sc = make("swarm4", horizon=80)
    seeds = np.arange(6, dtype=np.int64) + 40
    sim = sc.make_sim("navfn:k=10")
    sim.reset(seeds, *sc.sample_start(seeds))
    sim.set_speed_caps(np.arange(6), v_obstacle_max=sim.v_robot_max / np.geomspace(1.0, 8.0, 6))
    adv = make_adversary(teacher)
    adv.reset(sim)
    dt, cap = sim.params.dt, sim.v_obstacle_max
    saw_far = False
    for _ in range(60):
        vel = np.asarray(adv.act(sim), np.float64)
        lab = joint_targets(sim, vel, 5, "reference")
        assert not lab[:, 4:].any() and np.abs(lab).max() <= 1.0
        got = joint_commands(sim, lab.reshape(6, 10), "reference")
        sp = np.linalg.norm(vel, axis=-1, keepdims=True)
        want = vel * np.minimum(1.0, cap[:, None, None] / np.maximum(sp, 1e-300))
        np.testing.assert_allclose(got, want, atol=1e-4 * cap.min())
        s = sim.state
        for b in range(6):
            R = _frame(s.robot[b], s.target[b])
            aim = (s.obstacles[b] + vel[b] * dt) @ R.T / REFERENCE_SCALE  # o + v dt, frame, box units
            step = np.linalg.norm(vel[b], axis=-1) * dt
            inside = (np.abs(aim) <= 1).all(-1) & (step > cap[b] * dt * 1.001)
            if teacher != "intercept":
                np.testing.assert_allclose(lab[b, :4][inside], aim[inside], atol=1e-6)
            else:
                ahead = np.linalg.norm(lab[b, :4] * REFERENCE_SCALE - s.obstacles[b] @ R.T, axis=-1)
                saw_far |= bool((ahead > 0.2).any())
        sim.step(vel)
    assert teacher != "intercept" or saw_far


def test_a_reference_model_plays_as_references(tmp_path):
    """A student saved with reference actions plays as references from ``ppo:PATH`` alone, and a bad action
    kind is a one-line config error."""
    pytest.importorskip("torch")
    model = new_student(DistillConfig(width=16, layers=1, action="reference"))
    model.save(tmp_path / "ref.zip")
    adv = make_adversary(f"ppo:{tmp_path / 'ref.zip'}")
    assert isinstance(adv, JointAdversary) and adv.action == "reference"
    sim = _sim("fig4")
    act = adv.actions(joint_observations(sim, adv.slots))
    np.testing.assert_allclose(adv.act(sim), joint_commands(sim, act, "reference"))
    with pytest.raises(ConfigError, match="action kind 'speed' is unknown"):
        DistillConfig.from_dict({"action": "speed"}, "cfg.toml")


def test_fit_learns_a_closed_form_target(student):
    """The student fits a known map of its observation (each obstacle's velocity = the unit vector from it to
    the robot), far below the error of predicting zero."""
    rng = np.random.default_rng(0)
    N, slots = 2000, 8
    model = new_student(DistillConfig(width=32, layers=1, seed=1))
    g, t = joint_layout(2)
    obs = np.zeros((N, g + slots * t), np.float32)
    tok = obs[:, g:].reshape(N, slots, t)
    m = rng.integers(1, slots + 1, N)
    present = np.arange(slots)[None] < m[:, None]
    rel = rng.uniform(-1, 1, (N, slots, 2)).astype(np.float32)
    tok[..., 2:4] = rel * present[..., None]
    tok[..., -1] = present
    target = -rel / np.linalg.norm(rel, axis=-1, keepdims=True) * present[..., None]
    data = Labels(obs, target.astype(np.float32), present, np.ones(N, np.float32))
    before, after = fit(model, data, epochs=25, batch_size=128, lr=3e-3, seed=0)
    assert before > 0.5  # about 1: the target is a unit vector per obstacle
    assert after < 0.15 * before


def test_distill_resumes_after_the_last_round(tmp_path):
    cfg = dict(
        worlds=2,
        batches=1,
        horizon=60,
        beta_decay=0.5,
        eval_episodes=1,
        eval_speed_ratios=[4.0],
        epochs=1,
        width=16,
        layers=1,
        teacher="intercept",
        scenarios="fig4",
        robots="navfn:k=2",
        eval_scenarios="fig4",
    )
    distill(DistillConfig(rounds=1, **cfg), tmp_path)
    with pytest.raises(FileExistsError, match="--resume"):
        distill(DistillConfig(rounds=1, **cfg), tmp_path)
    distill(DistillConfig(rounds=2, **cfg), tmp_path, resume=True)
    rows = (tmp_path / "rounds.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["0", "1"]
    assert (tmp_path / "round-1" / "labels.npz").is_file()
    meta = json.loads((tmp_path / "config.json").read_text())
    assert [h["from_round"] for h in meta["history"]] == [0, 1]
    (tmp_path / "round-0" / "labels.npz").write_bytes(b"junk")
    with pytest.raises(ValueError, match="unreadable.*--resume"):
        distill(DistillConfig(rounds=3, **cfg), tmp_path, resume=True)


def test_joint_env_is_the_shared_env_with_one_slot_per_world():
    """The same worlds, seeds and velocities give the same rewards, ends and states in the joint mode (one
    slot per world, slots * n actions) as in the shared mode (one slot per obstacle)."""
    from navgame.envs.vec import ObstacleVecEnv

    kw = dict(n_worlds=3, speed_ratio=3.0, seed=4, distance_shaping=1.0, overrides={"horizon": 40})
    shared = ObstacleVecEnv("fig4", **kw)
    joint = ObstacleVecEnv("fig4", joint_slots=5, **kw)
    assert joint.num_envs == 3 and joint.action_space.shape == (10,)
    shared.reset()
    obs = joint.reset()
    assert obs.shape == (3, joint.obs_dim)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(60):
        a = rng.uniform(-1, 1, (3, 2, 2)).astype(np.float32)
        _, r_s, d_s, _ = shared.step(a.reshape(6, 2))
        cap = joint.sim.v_obstacle_max[:, None, None]
        ja = joint_targets(joint.sim, a * cap, 5)  # the same commands, in the joint frame
        ja[:, 2:] = rng.uniform(-1, 1, (3, 3, 2))  # the empty slots' actions are ignored
        ja = ja.reshape(3, 10)
        _, r_j, d_j, info = joint.step(ja)
        # float32 actions through a rotation and back: equal to rounding, which the dynamics carry on
        np.testing.assert_allclose(r_j, r_s[::2], rtol=1e-3, atol=1e-3)
        np.testing.assert_array_equal(d_j, d_s[::2])
        np.testing.assert_allclose(joint.sim.state.obstacles, shared.sim.state.obstacles, atol=1e-3)
        ends += int(d_j.sum())
        for b in np.flatnonzero(d_j):
            assert info[b]["terminal_observation"].shape == (joint.obs_dim,)
    assert ends > 0
    with pytest.raises(ValueError, match="joint_slots=1 is fewer than the scenario's 2 obstacles"):
        ObstacleVecEnv("fig4", joint_slots=1)


def test_train_joint_warms_the_critic_first_then_resumes(saved, tmp_path):
    """PPO on a joint model: during the critic warm-up only the value head moves (the distilled actor is kept
    exactly); after it the actor learns; --resume continues from the checkpoint to the same total."""
    import torch
    from stable_baselines3 import PPO

    from training.joint_ppo import JointPPOConfig, train

    cfg = JointPPOConfig(
        init=str(saved),
        scenarios="fig4",
        robots="navfn:k=2",
        n_worlds=2,
        n_steps=16,
        batch_size=32,
        n_epochs=2,
        timesteps=64,
        critic_warmup=64,
        checkpoint_every=32,
        horizon=40,
        eval_episodes=1,
        eval_speed_ratios=[3.0],
        eval_scenarios="fig4",
        learning_rate=1e-3,
        log_std_init=None,
    )
    before = PPO.load(saved, device="cpu").policy.state_dict()
    model = train(cfg, tmp_path / "warm")
    after = model.policy.state_dict()
    moved = {k for k in before if not torch.equal(before[k], after[k])}
    assert moved and all(k.startswith("value_net") for k in moved), moved
    with pytest.raises(ValueError, match="already holds checkpoints.*--resume"):
        train(cfg, tmp_path / "warm")  # a fresh run would mix its checkpoints with the first run's
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        train(cfg, tmp_path / "empty", resume=True)
    model = train(cfg.replace(timesteps=128), tmp_path / "warm", resume=True)
    assert model.num_timesteps == 128
    moved = {k for k in before if not torch.equal(before[k], model.policy.state_dict()[k])}
    assert any(k.startswith("action_net") for k in moved)
    assert (tmp_path / "warm" / "model.zip").is_file()


def test_train_joint_trains_a_seed_set_from_the_command_line(saved, tmp_path, capsys):
    """``navgame train-joint --seeds 0-1``: one run per seed (each with its evaluation before and after and the
    command that reruns it), distinct weights, and the table across seeds; a second call finds both done."""
    import torch
    from stable_baselines3 import PPO

    from navgame.cli import main

    out = tmp_path / "set"
    argv = ["train-joint", "--init", str(saved), "--scenarios", "fig4", "--robots", "navfn:k=2", "--n-worlds",
            "2", "--n-steps", "16", "--batch-size", "32", "--n-epochs", "1", "--timesteps", "32", "--critic-warmup",
            "0", "--horizon", "30", "--eval-episodes", "2", "--eval-speed-ratios", "3", "--eval-scenarios", "fig4",
            "--learning-rate", "1e-3", "--seeds", "0-1", "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    table = capsys.readouterr().out
    assert "held-out evaluation of each seed's model" in table and "2 seeds" in table
    weights = []
    for s in (0, 1):
        meta = json.loads((out / f"seed-{s}" / "config.json").read_text())
        assert set(meta["eval_before"]) == set(meta["eval_after"]) == {"fig4/navfn:k=2/3"}
        assert meta["config"]["seed"] == s and "--seed" in meta["history"][0]["command"]
        weights.append(PPO.load(out / f"seed-{s}" / "model.zip", device="cpu").policy.state_dict())
    assert any(not torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert main(argv) == 0  # both seeds are done: nothing is trained again
    assert "held-out evaluation" in capsys.readouterr().out


def test_numpy_forward_is_predict(student):
    """The numpy inference path gives SB3's deterministic predict (to float32 rounding), on every obstacle
    count and with finished worlds skipped."""
    from navgame.policies.joint_net import NumpyJoint

    fast = NumpyJoint(student)
    for m in (1, 3, 8):
        sim = _sim(f"random:m={m}")
        obs = joint_observations(sim, 8)
        ref = student.predict(obs, deterministic=True)[0][:, : 2 * m]  # empty slots' actions are ignored
        np.testing.assert_allclose(fast(obs)[:, : 2 * m], ref, rtol=1e-4, atol=1e-5)
        live = np.array([True, False, True])
        got = fast(obs, live)
        np.testing.assert_allclose(got[live, : 2 * m], ref[live], rtol=1e-4, atol=1e-5)
        assert not got[~live].any() and not got[:, 2 * m :].any()


def test_numpy_forward_gives_each_world_the_same_bits_in_any_batch(student):
    """A world's joint action does not depend on which other worlds share its batch, nor on their order (the
    products and sums run in a fixed order, not BLAS's shape-dependent kernels)."""
    from navgame.policies.joint_net import NumpyJoint

    fast = NumpyJoint(student)
    sim = _sim("random:m=4", seeds=tuple(range(40, 57)))
    obs = joint_observations(sim, 8)
    full = fast(obs)
    for rows in ([3], [0, 5, 9], list(range(16, -1, -2))):
        np.testing.assert_array_equal(fast(obs[rows]), full[rows])
    live = np.zeros(obs.shape[0], bool)
    live[[1, 7]] = True
    np.testing.assert_array_equal(fast(obs, live)[live], full[live])


def test_pettingzoo_robot_env_plays_against_it(saved):
    """In the PettingZoo env with the robot as the agent, the joint model drives the obstacles (the spec goes
    there as anywhere else)."""
    from navgame.envs.pettingzoo import parallel_env

    env = parallel_env("swarm4", robot_agent=True, adversary=f"ppo:{saved}")
    obs, _ = env.reset(seed=3)
    moved = 0.0
    for _ in range(5):
        before = env.sim.state.obstacles.copy()
        obs, rew, term, trunc, info = env.step({"robot": np.zeros(2, np.float32)})
        moved += float(np.abs(env.sim.state.obstacles - before).sum())
        if any(term.values()) or any(trunc.values()):
            break
    assert moved > 0 and set(obs) == {"robot"}
